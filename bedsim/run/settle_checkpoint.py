"""Checkpoints of a settle: a half-settled bed kept, so that an interrupted or killed
settle goes on where it stopped (docs/reliability.md).

A settle checkpoint sits beside the bed it will become, ``.<bed file name>.settle.npz``
(``runs/beds/.<bed hash>.nc.settle.npz`` for the shared cache, written under the bed's
lock). It is a run checkpoint of the grains alone (``run.checkpoint``: the fields the
engine declares checkpointed, a sha256 of its entries, the bedsim version and the
engine's source hash) with the settle loop's state (``bed.settle.LOOP_STATE``: grains
released, steps, the random generator) and the bed hash in place of a run's config
hash. It is written between two compiled calls of the settle's steps, every
``checkpoint_every`` wall seconds and when a SIGINT or SIGTERM came, and removed once
the bed is stored. The settle loop is deterministic, so a settle taken up from its
checkpoint stores the bed (arrays and diagnostics, but for the wall time) of a settle
that was never stopped.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from bedsim import interrupt
from bedsim.bed.settle import LOOP_STATE, Settling
from bedsim.config.io import bed_spec_hash
from bedsim.config.models import SettleConfig
from bedsim.errors import BedsimError
from bedsim.interrupt import Interrupted
from bedsim.pause import pause_point
from bedsim.run.checkpoint import load_checkpoint, save_checkpoint, writer_identity
from bedsim.write_errors import reported_write_errors

__all__ = ["settle_checkpoint_path", "SettleCheckpoints", "take_up"]

SUFFIX = ".settle.npz"
"""End of a settle checkpoint's name: ``.<bed file name>.settle.npz``."""
REMEDY = "remove it, or settle without --resume, to settle from the start"
"""What the error of a settle checkpoint that ``--resume`` cannot take up tells the user to do."""
SET_ASIDE = "removed; settling from the start"
"""What becomes of a settle checkpoint that a settle without ``--resume`` cannot take up."""


def settle_checkpoint_path(target: Path) -> Path:
    """The settle checkpoint of the bed file ``target``: hidden, beside it."""
    return target.with_name(f".{target.name}{SUFFIX}")


def _identity(settling: Settling) -> dict[str, str]:
    """What a checkpoint of ``settling`` must have been written by: its bed hash, the
    bedsim version and the engine's source hash."""
    return writer_identity(bed_spec_hash(settling.config), name="bed_hash")


class SettleCheckpoints:
    """``Settling.run``'s ``between``: after every compiled call of the steps, the
    test-only pause point ``settle-call``, then a checkpoint at ``path`` when ``every``
    wall seconds have passed since the last one (0: after every call) or a signal came
    (``bedsim.interrupt``), after which it stops the settle (``Interrupted``, naming
    ``what``, e.g. "settling bed abc")."""

    def __init__(self, path: Path, every: float, what: str):
        self.path = path
        self.every = every
        self.what = what
        self.last = time.perf_counter()

    def __call__(self, settling: Settling) -> None:
        """Look, checkpoint and stop as due."""
        pause_point("settle-call")
        signum = interrupt.requested()
        now = time.perf_counter()
        if signum is None and now - self.last < self.every:
            return
        with reported_write_errors(self.path):
            save_checkpoint(self.path, settling.grains, None, settling.saved(now), _identity(settling))
        self.last = now
        if signum is not None:
            raise Interrupted(signum, f"{self.what} stopped with {settling.at_rest} of "
                                      f"{max(settling.expected_total, settling.at_rest)} grains at rest, "
                                      f"checkpoint {self.path} written")


def take_up(config: SettleConfig, path: Path, strict: bool, say: Callable[[str], None]) -> Settling:
    """The settle loop of ``config``, restored from the settle checkpoint at ``path``
    when there is one, else at its start. A checkpoint that is damaged, edited or of
    another bed, engine or bedsim is refused in one line (BedsimError) when ``strict``
    (``--resume``), and otherwise said in one line and removed, and the settle starts
    from the start (the bed is the same either way)."""
    settling = Settling(config)
    if not path.exists():
        if strict:
            say(f"bedsim: no settle checkpoint {path}: settling from the start")
        return settling
    remedy = REMEDY if strict else SET_ASIDE
    try:
        loop = load_checkpoint(path, settling.grains, None, _identity(settling), owner="settle", remedy=remedy)
        missing = [name for name in LOOP_STATE if name not in loop]
        if missing:
            raise BedsimError(f"checkpoint {path} holds no settle state ({missing[0]} missing): {remedy}")
        try:
            settling.restore(loop)
        except (ValueError, TypeError) as error:
            raise BedsimError(f"checkpoint {path} holds a settle state that cannot be taken up ({error}): "
                              f"{remedy}") from None
    except BedsimError as error:
        if strict:
            raise
        say(f"bedsim: settle {error}")
        path.unlink(missing_ok=True)
        return Settling(config)  # the grains may hold part of the checkpoint
    say(f"bedsim: resuming the settle of bed {bed_spec_hash(config)} from {path} "
        f"({settling.at_rest} grains at rest)")
    return settling
