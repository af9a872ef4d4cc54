"""Checkpoints of a run: everything needed to continue it bit for bit.

A checkpoint holds every array of the engine state (``Grains`` and ``Flow``), the
sampler's running tallies and the loop's position (intervals done, records written to
each output file). It is one ``.npz`` file written to a temporary name and renamed, so
a run killed while writing keeps the previous checkpoint. The engine is
deterministic, so a run resumed from a checkpoint writes the same records as a run
that was never stopped.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Any

import numpy as np

from bedsim.engine.flow import Flow
from bedsim.engine.state import Grains
from bedsim.errors import BedsimError

__all__ = ["CHECKPOINT_NAME", "save_checkpoint", "load_checkpoint"]

CHECKPOINT_NAME = "checkpoint.npz"
"""File name of a run's checkpoint inside its folder."""

_GRAINS = "grains."
_FLOW = "flow."
_LOOP = "loop."


def _state_items(state):
    """(name, value) of the arrays and numbers of a Grains or Flow: its state. The
    switches of the compiled step (``Flow.features``) come from the config, not the run."""
    return [(name, value) for name, value in state._asdict().items() if not isinstance(value, tuple)]


def save_checkpoint(path: str | os.PathLike[str], grains: Grains, flow: Flow, loop: dict[str, Any]) -> None:
    """Write the engine state and ``loop`` (names to numbers or arrays) to ``path`` atomically."""
    target = Path(path)
    arrays: dict[str, np.ndarray] = {}
    for name, value in _state_items(grains):
        arrays[_GRAINS + name] = np.asarray(value)
    for name, value in _state_items(flow):
        arrays[_FLOW + name] = np.asarray(value)
    for name, value in loop.items():
        arrays[_LOOP + name] = np.asarray(value)
    temporary = target.with_name(f".{target.name}.{secrets.token_hex(6)}.tmp")
    try:
        with open(temporary, "wb") as handle:
            np.savez(handle, **arrays)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def load_checkpoint(path: str | os.PathLike[str], grains: Grains, flow: Flow) -> dict[str, np.ndarray]:
    """Restore ``grains`` and ``flow`` in place from the checkpoint at ``path``; return
    the loop state. The engine state must come from the same config and bed (same
    array shapes); BedsimError (one line) otherwise or for an unreadable file."""
    source = Path(path)
    try:
        with np.load(source) as data:
            stored = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError) as error:
        raise BedsimError(f"checkpoint {source} is not readable: {error}") from None
    for prefix, state in ((_GRAINS, grains), (_FLOW, flow)):
        for name, value in _state_items(state):
            key = prefix + name
            if not isinstance(value, np.ndarray):
                if key not in stored or stored[key].item() != value:
                    raise BedsimError(f"checkpoint {source} was written by another run ({name} differs)")
                continue
            saved = stored.get(key)
            if saved is None or saved.shape != value.shape or saved.dtype != value.dtype:
                raise BedsimError(f"checkpoint {source} was written by another run ({name} differs)")
            value[...] = saved
    return {name[len(_LOOP):]: value for name, value in stored.items() if name.startswith(_LOOP)}
