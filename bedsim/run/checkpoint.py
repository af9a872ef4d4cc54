"""Checkpoints of a run: everything needed to continue it bit for bit.

A checkpoint holds the engine state that its declarations mark as checkpointed
(``GRAIN_FIELDS`` and ``FLOW_FIELDS``: every array but the scratch ones, and the flow's
numbers, which must equal the resumed run's own), the sampler's running tallies and the
loop's position (the step reached, records written to each output file). It is one
``.npz`` file written to a temporary name and renamed, so
a run killed while writing keeps the previous checkpoint. It also holds a sha256 of
every array it holds and what wrote it (the config hash, the bedsim version and the
hash of the engine's source), so a damaged or edited checkpoint, or one of another
config or engine, is refused with one line instead of resuming wrongly. The engine is
deterministic, so a run resumed from a checkpoint writes the same records as a run
that was never stopped. A settle's checkpoint is the same file of the grains alone, its
loop state and its bed hash (``run.settle_checkpoint``).
"""

from __future__ import annotations

import hashlib
import io
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from bedsim.atomic import atomic_output
from bedsim.engine.fields import checkpointed
from bedsim.engine.surface_flow import FLOW_FIELDS, SurfaceFlow
from bedsim.engine.state import GRAIN_FIELDS, Grains
from bedsim.errors import BedsimError
from bedsim.pause import pause_point

__all__ = ["CHECKPOINT_NAME", "save_checkpoint", "read_checkpoint", "load_checkpoint", "writer_identity"]

CHECKPOINT_NAME = "checkpoint.npz"
"""File name of a run's checkpoint inside its folder."""

_GRAINS = "grains."
_FLOW = "flow."
_LOOP = "loop."
_META = "meta."
CHECKSUM = _META + "sha256"
"""The entry holding the sha256 of every other entry."""


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    """sha256 over the entries' names, dtypes, shapes and bytes, in name order."""
    digest = hashlib.sha256()
    for name in sorted(arrays):
        if name == CHECKSUM:
            continue
        value = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{value.dtype.str}|{value.shape}|".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


def writer_identity(config_hash: str, name: str = "config_hash") -> dict[str, str]:
    """What a checkpoint must have been written by to be resumed: the run's config hash
    (a settle's: its bed hash, ``name="bed_hash"``), the bedsim version and the hash of
    the engine's source files."""
    import bedsim
    from bedsim.engine.jit import _engine_source_hash

    return {name: config_hash, "bedsim_version": bedsim.__version__, "engine_source": _engine_source_hash()}


def _kept(grains: Grains, flow: SurfaceFlow | None):
    """(entry name, declared field, value) of every field of ``grains`` and ``flow``
    (None: a settle, which has no flow) that a checkpoint keeps (``Field.checkpointed``)."""
    states = ((_GRAINS, grains, GRAIN_FIELDS),) + (((_FLOW, flow, FLOW_FIELDS),) if flow is not None else ())
    return [(prefix + field.name, field, getattr(state, field.name))
            for prefix, state, fields in states for field in checkpointed(fields)]


def _fits(field, saved: np.ndarray, value) -> bool:
    """Whether ``saved`` can be restored into the array ``value`` (same shape and dtype),
    or equals the number ``value``."""
    if field.is_array:
        return saved.shape == value.shape and saved.dtype == value.dtype
    return saved.item() == value


def save_checkpoint(path: str | os.PathLike[str], grains: Grains, flow: SurfaceFlow | None, loop: dict[str, Any],
                    identity: dict[str, str]) -> None:
    """Write the engine state (``flow`` None: the grains only), ``loop`` (names to
    numbers, text or arrays) and ``identity`` (`writer_identity`) with their checksum
    to ``path`` atomically."""
    target = Path(path)
    arrays: dict[str, np.ndarray] = {}
    for key, _field, value in _kept(grains, flow):
        arrays[key] = np.asarray(value)
    for name, value in loop.items():
        arrays[_LOOP + name] = np.asarray(value)
    for name, value in identity.items():
        arrays[_META + name] = np.asarray(value)
    arrays[CHECKSUM] = np.asarray(_checksum(arrays))
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    data = buffer.getvalue()
    with atomic_output(target, rename_pause="checkpoint-rename") as temporary:
        with open(temporary, "wb") as handle:
            handle.write(data[: len(data) // 2])
            handle.flush()
            pause_point("checkpoint-write")
            handle.write(data[len(data) // 2 :])


RUN_REMEDY = "run again with --overwrite"
"""What the error of a checkpoint a run cannot resume from tells the user to do."""


def read_checkpoint(path: str | os.PathLike[str], identity: dict[str, str], *, owner: str = "run",
                    remedy: str = RUN_REMEDY) -> dict[str, np.ndarray]:
    """Every entry of the checkpoint at ``path``, once it is known whole (its checksum)
    and written for ``identity`` (`writer_identity`: config, bedsim version, engine);
    BedsimError (one line, naming the ``owner``, "run" or "settle", and ending in
    ``remedy``) otherwise."""
    source = Path(path)
    try:
        with np.load(source, allow_pickle=False) as data:
            stored = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
        detail = " ".join(str(error).split()) or type(error).__name__
        raise BedsimError(f"checkpoint {source} is not readable (truncated or damaged?): {detail}: "
                          f"{remedy}") from None
    if CHECKSUM not in stored or str(stored[CHECKSUM]) != _checksum(stored):
        raise BedsimError(f"checkpoint {source} is damaged or was edited (its sha256 does not match its "
                          f"contents): {remedy}")
    for name, wanted in identity.items():
        found = str(stored.get(_META + name, "none"))
        if found != wanted:
            raise BedsimError(f"checkpoint {source} was written with {name} {found}, this {owner} has {wanted}: "
                              f"{remedy}")
    return stored


def load_checkpoint(path: str | os.PathLike[str], grains: Grains, flow: SurfaceFlow | None,
                    identity: dict[str, str], *, owner: str = "run", remedy: str | None = None) -> dict[str, np.ndarray]:
    """Restore ``grains`` and ``flow`` (None: a settle's grains only) in place from the
    checkpoint at ``path``; return the loop state. The checkpoint must pass
    `read_checkpoint` (``owner`` and ``remedy`` as there) and hold the same array
    shapes; BedsimError (one line) otherwise, before anything is restored."""
    source = Path(path)
    stored = read_checkpoint(source, identity, owner=owner, remedy=remedy or RUN_REMEDY)
    kept = _kept(grains, flow)
    for key, field, value in kept:
        saved = stored.get(key)
        if saved is None or not _fits(field, saved, value):
            raise BedsimError(f"checkpoint {source} was written by another {owner} ({field.name} differs)"
                              + (f": {remedy}" if remedy else ""))
    for key, field, value in kept:
        if field.is_array:
            value[...] = stored[key]
    return {name[len(_LOOP):]: value for name, value in stored.items() if name.startswith(_LOOP)}
