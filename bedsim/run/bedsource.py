"""The bed a run stands on: the shared stored copy of its spec (runs/beds/<bed hash>.nc,
settled once under a lock when missing, from its settle checkpoint when a settle
stopped), or a bed file the config names. ``bedsim settle`` and ``bedsim run``/``sweep``
share the cache through `cached_bed`."""

from __future__ import annotations

import os
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bedsim.bed.arrays import BedArrays
from bedsim.bed.diagnostics import worst_overlap
from bedsim.bed.store import bed_cache_path, read_bed, write_bed
from bedsim.config.io import bed_spec_hash, validate_config
from bedsim.config.models import BedSpec, SettleConfig
from bedsim.errors import BedFileError, BedsimError
from bedsim.locks import waiting_lock
from bedsim.pause import pause_point
from bedsim.run import DEFAULT_CHECKPOINT_EVERY
from bedsim.run.settle_checkpoint import SettleCheckpoints, settle_checkpoint_path, take_up
from bedsim.write_errors import reported_write_errors

__all__ = ["obtain_bed", "StoredBed", "cached_bed", "CachedBed", "check_cache_folder", "settle_into",
           "read_settled_bed"]

Say = Callable[[str], None]


class StoredBed:
    """A loaded bed: its arrays, the spec it was settled from, its hash and file."""

    def __init__(self, arrays: BedArrays, spec: BedSpec, bed_hash: str, path: Path, built: bool):
        self.arrays = arrays
        self.spec = spec
        self.bed_hash = bed_hash
        self.path = path
        self.built = built


@dataclass(frozen=True)
class CachedBed:
    """The shared stored bed of a settle config: its file, arrays and attributes; built
    (settled now), with the settling diagnostics, or loaded (reused, diagnostics None)."""

    path: Path
    arrays: BedArrays
    attributes: dict[str, Any]
    built: bool
    diagnostics: dict[str, Any] | None


def check_cache_folder(folder: Path) -> None:
    """Refuse a bed cache folder that exists as a file or cannot be created or written."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise BedsimError(f"cannot create bed folder {folder}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise BedsimError(f"cannot write bed folder {folder}: {probe} is not writable")


def settle_into(settle_config: SettleConfig, target: Path, progress=None, *, resume: bool = False,
                checkpoint_every: float = DEFAULT_CHECKPOINT_EVERY, say: Say = lambda _: None) -> tuple[BedArrays, dict[str, Any]]:
    """Settle ``settle_config``'s bed and write it to file ``target`` atomically; return
    its arrays and diagnostics (with wall_time_s, s, before a resume included).

    A settle checkpoint beside ``target`` (``run.settle_checkpoint``) of the same bed
    and engine is taken up, a settle stopped before going on where it stopped; one that
    cannot be is refused (BedsimError) with ``resume``, else said, removed and settled
    from the start. The checkpoint is written every ``checkpoint_every`` wall seconds
    (0: after every compiled call of the steps) and on a SIGINT or SIGTERM, which then
    stops the settle (`bedsim.interrupt.Interrupted`); it is removed once the bed is
    stored. A failed write is a one-line BedsimError."""
    started = time.perf_counter()
    checkpoint = settle_checkpoint_path(target)
    settling = take_up(settle_config, checkpoint, resume, say)
    checkpoints = SettleCheckpoints(checkpoint, checkpoint_every, f"settling bed {bed_spec_hash(settle_config)}")
    bed, diagnostics = settling.run(progress, between=checkpoints)
    diagnostics = {**diagnostics}
    diagnostics.setdefault("wall_time_s", time.perf_counter() - started)
    with reported_write_errors(target):
        write_bed(target, bed, settle_config, diagnostics)
    checkpoint.unlink(missing_ok=True)
    return bed, diagnostics


def _settle_and_store(settle_config: SettleConfig, target: Path, say: Say, progress, resume: bool,
                      checkpoint_every: float) -> dict[str, Any]:
    """`settle_into` the shared cache entry ``target``, saying so; return the diagnostics."""
    pause_point("settle")
    say(f"bedsim: settling bed {bed_spec_hash(settle_config)} (stored once, then shared)")
    return settle_into(settle_config, target, progress, resume=resume, checkpoint_every=checkpoint_every,
                       say=say)[1]


MAX_OVERLAP = 0.01
"""Largest overlap of two grains of a bed a run stands on, as a fraction of the smaller
diameter (1); settled beds hold at most about 1e-7, so more is a damaged or made-up bed."""


def read_settled_bed(path: Path, expected_hash: str | None) -> tuple[BedArrays, dict[str, Any]]:
    """`read_bed`, refusing also (BedFileError) a bed whose grains overlap by more than
    MAX_OVERLAP, which no settle leaves and the engine would blow apart."""
    arrays, attributes = read_bed(path, expected_hash=expected_hash)
    box = tomllib.loads(str(attributes["bed_spec"]))["bed"]  # normalised: every field present
    overlap = worst_overlap(arrays, box["length_x"], box["length_y"])
    if overlap > MAX_OVERLAP:
        raise BedFileError(path, f"has grains overlapping by {overlap:.3g} of the smaller diameter "
                                 f"(more than {MAX_OVERLAP:g}): not a settled bed")
    return arrays, attributes


def _usable(target: Path, bed_hash: str, say: Say) -> tuple[BedArrays, dict[str, Any]] | None:
    """The stored bed at ``target`` if it is there and sound; None (saying why when it is
    there but unusable) otherwise."""
    if not target.exists():
        return None
    try:
        return read_settled_bed(target, bed_hash)
    except BedFileError as error:
        say(f"bedsim: stored bed unusable, settling it again: {error}")
        return None


def cached_bed(settle_config: SettleConfig, runs_dir: str | Path = "runs", *, say: Say = lambda _: None,
               progress=None, resume: bool = False, checkpoint_every: float = DEFAULT_CHECKPOINT_EVERY) -> CachedBed:
    """The shared bed of ``settle_config`` in runs_dir/beds/<bed hash>.nc: loaded when it
    is stored and sound, else settled and stored first (`settle_into`: from its settle
    checkpoint when one is there; ``resume`` and ``checkpoint_every`` as there).

    Settling holds the lock file .<bed hash>.nc.lock beside it: a second process that
    needs the same bed meanwhile waits (saying so in one line) and then loads the bed
    the first one stored, so a bed is built once however many runs and sweeps ask.
    """
    bed_hash = bed_spec_hash(settle_config)
    target = bed_cache_path(settle_config, runs_dir)
    found = _usable(target, bed_hash, lambda _: None)
    if found is not None:
        return CachedBed(target, found[0], found[1], False, None)
    check_cache_folder(target.parent)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BedsimError(f"cannot create bed folder {target.parent}: {error.strerror or error}") from None
    lock = target.with_name(f".{target.name}.lock")
    with waiting_lock(lock, lambda holder: f"bedsim: bed {bed_hash} is being settled by {holder}: "
                                           f"waiting for it to be stored in {target}", say):
        found = _usable(target, bed_hash, say)
        if found is not None:
            return CachedBed(target, found[0], found[1], False, None)
        diagnostics = _settle_and_store(settle_config, target, say, progress, resume, checkpoint_every)
    arrays, attributes = read_bed(target, expected_hash=bed_hash)
    return CachedBed(target, arrays, attributes, True, diagnostics)


def obtain_bed(config, runs_dir: str | Path = "runs", *, say: Say = lambda _: None,
               progress=None, checkpoint_every: float = DEFAULT_CHECKPOINT_EVERY) -> StoredBed:
    """Load the bed of run config ``config``.

    An inline ``[bed]`` spec is read from runs/beds/<bed hash>.nc, settled and stored
    there first when missing or unusable (`cached_bed`); a stored file built from
    another spec is refused by its hash; a settle stopped before goes on from its
    checkpoint, written every ``checkpoint_every`` wall seconds. ``[bed] path = ...``
    loads that file as it is and takes the spec from it. progress(done, total) reports
    settling.
    """
    settle_config = config.settle_config()
    if settle_config is not None:
        bed = cached_bed(settle_config, runs_dir, say=say, progress=progress, checkpoint_every=checkpoint_every)
        return StoredBed(bed.arrays, settle_config.bed, bed_spec_hash(settle_config), bed.path, bed.built)
    path = Path(config.bed.path)
    arrays, attributes = read_settled_bed(path, config.bed.bed_hash)
    try:
        stored = validate_config(tomllib.loads(str(attributes["bed_spec"])), SettleConfig, str(path))
    except (KeyError, tomllib.TOMLDecodeError) as error:
        raise BedFileError(path, f"holds no readable bed_spec attribute ({error})") from None
    return StoredBed(arrays, stored.bed, str(attributes.get("bed_hash", "")), path, False)
