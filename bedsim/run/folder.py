"""``bedsim run``: a scene over a stored bed, into a run folder.

``run_scene`` decides at the start what the folder's files become: refused, replaced
(``overwrite``), continued from a checkpoint or left as a finished run (``resume``);
it locks the folder, builds the scene (the model, ``run.scene``) and runs it in a
``run.simulation.Simulation`` with the run's writers (``run.writers``: run.nc, one
record per output interval, synced, so that a killed run keeps every completed
interval; trajectories.nc and snapshots.nc when asked for) and callbacks
(``run.callbacks``: the instability check, interrupts, progress, checkpoints). At the
end the summary (``run.summary``: equilibrium start, mean phi and its batch-means
standard error, cost) goes into run.nc's global attributes and DIR/summary.json.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

from bedsim.atomic import write_text_atomic
from bedsim.config.io import normalised_toml, spec_hash
from bedsim.errors import BedsimError, OutputExistsError
from bedsim.locks import folder_lock
from bedsim.run.bedsource import obtain_bed
from bedsim.run.callbacks import (
    Checkpoints,
    NoticeInterrupts,
    PausePoint,
    ReportProgress,
    StopWhenInterrupted,
    StopWhenUnstable,
    WallClock,
    resume_point,
)
from bedsim.run import DEFAULT_CHECKPOINT_EVERY
from bedsim.run.checkpoint import CHECKPOINT_NAME, load_checkpoint, read_checkpoint, writer_identity
from bedsim.run.scene import Scene, build_scene
from bedsim.run.simulation import Simulation
from bedsim.run.summary import RUN_ATTRIBUTES, run_summary
from bedsim.run.writers import Outputs, Plan, RunRecord
from bedsim.textformat import json_safe
from bedsim.write_errors import reported_write_errors

__all__ = ["run_scene", "RUN_FILES"]

RUN_FILES = ("run.nc", "trajectories.nc", "snapshots.nc", "config.toml", "summary.json",
             "checkpoint.npz")
"""What a run folder holds (the last three files only when asked for or at the end)."""

Say = Callable[[str], None]


def _check_run_folder(out_dir: Path, overwrite: bool) -> None:
    """Refuse a folder that is a file, or that holds a run, unless told to replace it."""
    if out_dir.exists() and not out_dir.is_dir():
        raise BedsimError(f"{out_dir} is a file: give a folder for --out")
    existing = out_dir / "run.nc"
    if existing.exists() and not overwrite:
        raise OutputExistsError(existing)


def _clear_run_folder(out_dir: Path) -> None:
    """Remove the files of an earlier run in ``out_dir``."""
    for name in RUN_FILES:
        (out_dir / name).unlink(missing_ok=True)


def _resumable(out_dir: Path, config) -> bool:
    """True when ``out_dir`` holds an unfinished run of ``config`` with a checkpoint;
    refuses a folder holding a run of another config."""
    if not (out_dir / "run.nc").exists():
        return False
    stored = out_dir / "config.toml"
    if stored.exists() and stored.read_text(encoding="utf-8") != normalised_toml(config):
        raise BedsimError(f"{out_dir} holds a run of another config (see {stored}): "
                          f"give another --out, or --overwrite to replace it")
    return (out_dir / CHECKPOINT_NAME).exists()


def run_scene(config, out_dir: str | Path, *, overwrite: bool = False, resume: bool = False,
              checkpoint_every: float = DEFAULT_CHECKPOINT_EVERY, runs_dir: str | Path = "runs",
              say: Say = lambda _: None, progress=None, bed_progress=None,
              command: str | None = None) -> dict[str, Any]:
    """Run ``config`` (a RunConfig) into folder ``out_dir``; return the summary.

    Refuses (OutputExistsError) a folder that already holds a run.nc unless
    ``overwrite`` (start again) or ``resume``: continue an unfinished run of the same
    config from its last checkpoint (written every ``checkpoint_every`` s of wall time,
    0 after every output interval), or return a finished run's summary; a run killed
    before its first checkpoint starts again. progress(done, total) reports output
    intervals; bed_progress the settling of a bed that is not stored yet (from its
    settle checkpoint when a settle stopped, checkpointing as often). The summary's
    wall_time_s is the run's own: from the bed loaded (or settled) to the summary.

    The folder is locked (``bedsim.locks.folder_lock``) from its creation to the end:
    a second run or sweep writing into it is refused (FolderBusyError). Under
    ``bedsim.interrupt.stops_cleanly`` a SIGINT or SIGTERM ends the current output
    interval, writes a checkpoint and raises ``Interrupted``.
    """
    out_dir = Path(out_dir)
    if overwrite and resume:
        raise BedsimError("--overwrite and --resume exclude each other")
    if out_dir.exists() and not out_dir.is_dir():
        raise BedsimError(f"{out_dir} is a file: give a folder for --out")
    finished = _finished_summary(out_dir, config, resume, say)
    if finished is not None:
        return finished
    if resume:
        if _resumable(out_dir, config):  # refuses a folder holding another config's run
            # a damaged or foreign checkpoint is refused before the bed and scene are built
            read_checkpoint(out_dir / CHECKPOINT_NAME, writer_identity(spec_hash(config)))
    else:
        _check_run_folder(out_dir, overwrite)
    bed = obtain_bed(config, runs_dir, say=say, progress=bed_progress, checkpoint_every=checkpoint_every)
    started = time.perf_counter()
    n_bed = bed.arrays.n_grains
    outside = [i for i in config.output.trajectory_grains if i >= n_bed]
    if outside:
        raise BedsimError(f"output.trajectory_grains: grain {outside[0]} is not in bed file "
                          f"{bed.path}: must be an index from 0 to {n_bed - 1} (1)")
    scene = build_scene(config, bed.arrays, bed.spec)
    plan = Plan.of(config, scene)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BedsimError(f"cannot create run folder {out_dir}: {error.strerror or error}") from None
    with folder_lock(out_dir, "run folder"):
        # decided again under the lock: another process may have written here meanwhile
        finished = _finished_summary(out_dir, config, resume, say)
        if finished is not None:
            return finished
        continuing = resume and _resumable(out_dir, config)
        if not resume:
            _check_run_folder(out_dir, overwrite)
        with reported_write_errors(f"run folder {out_dir}"):
            return _run_locked(config, scene, plan, bed, out_dir, continuing, started, checkpoint_every,
                               say, progress, command)


def _finished_summary(out_dir: Path, config, resume: bool, say: Say) -> dict[str, Any] | None:
    """With ``resume``, the summary of the finished run of ``config`` in ``out_dir``
    (refusing a folder holding another config's run); None when there is none."""
    if not (resume and (out_dir / "summary.json").exists()):
        return None
    _resumable(out_dir, config)  # refuses a folder holding another config's run
    say(f"bedsim: {out_dir} holds a finished run: nothing to do")
    return json.loads((out_dir / "summary.json").read_text(encoding="utf-8"))



def _stopped_at(out_dir: Path, sim: Simulation, checkpoint: bool) -> str:
    """What an interrupted run keeps, for the one-line message."""
    kept = (f"checkpoint {out_dir / CHECKPOINT_NAME} written" if checkpoint else
            "no checkpoint yet (it starts again)" if sim.time == 0 else f"checkpoint {out_dir / CHECKPOINT_NAME} kept")
    return f"run stopped at t = {sim.time:g} s of {sim.stop_time:g} s, {kept}"


def _run_locked(config, scene: Scene, plan: Plan, bed, out_dir: Path, continuing: bool, started: float,
                checkpoint_every: float, say: Say, progress, command: str | None) -> dict[str, Any]:
    """The body of `run_scene`, with the run folder locked: start or continue the run,
    write its summary, remove its checkpoint."""
    identity = writer_identity(spec_hash(config))
    resumed = None
    if continuing:
        resumed = resume_point(load_checkpoint(out_dir / CHECKPOINT_NAME, scene.grains, scene.flow, identity),
                               out_dir / CHECKPOINT_NAME)
        outputs = Outputs.reopen(out_dir, resumed.records)
    else:
        _clear_run_folder(out_dir)
        write_text_atomic(out_dir / "config.toml", normalised_toml(config))
        outputs = Outputs.create(out_dir, config, scene, bed, plan, command)
    try:
        clock = WallClock(started, resumed.wall_time_s if resumed else 0.0)
        record = RunRecord(outputs.run, resumed.series if resumed else None)
        stopped_at = partial(_stopped_at, out_dir)
        callbacks = [record, StopWhenUnstable(out_dir / "run.nc"), PausePoint("interval", inside="piece"),
                     NoticeInterrupts(stopped_at),
                     Checkpoints(out_dir / CHECKPOINT_NAME, checkpoint_every, identity, record, outputs, clock),
                     *([ReportProgress(progress)] if progress is not None else []),
                     StopWhenInterrupted(stopped_at)]
        sim = Simulation(scene, interval_steps=plan.steps_per_interval, stop_step=plan.stop_step,
                         step=resumed.step if resumed else 0,
                         callbacks=callbacks, **outputs.scheduled(plan))
        if resumed:
            sim.sums.restore(resumed.sums)
            say(f"bedsim: resuming {out_dir} at t = {sim.time:g} s")
        sim.run()
        summary = run_summary(config, scene, sim.sums, record.series, clock.elapsed(), bed, out_dir)
        outputs.run.set_attributes(**{attribute: summary.get(name, math.nan) for attribute, name in RUN_ATTRIBUTES})
    finally:
        outputs.close()
    write_text_atomic(out_dir / "summary.json", json.dumps(json_safe(summary), indent=1) + "\n")
    (out_dir / CHECKPOINT_NAME).unlink(missing_ok=True)
    return summary
