"""Callbacks of a Simulation (``run.simulation.Callback``), each called after every
output interval in the order it is listed: the series kept in memory, and those of
``bedsim run``: the instability check, the test-only pause point, interrupts (noticed,
then acted on), progress and checkpoints.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from bedsim import interrupt
from bedsim.errors import BedsimError
from bedsim.interrupt import Interrupted
from bedsim.pause import pause_point
from bedsim.run.checkpoint import save_checkpoint
from bedsim.run.diagnostics import SUMS_STATE
from bedsim.run.simulation import Callback
from bedsim.run.writers import SERIES

__all__ = ["KeepSeries", "StopWhenUnstable", "PausePoint", "NoticeInterrupts", "StopWhenInterrupted", "ReportProgress",
           "WallClock", "Checkpoints", "ResumePoint", "resume_point"]

Describe = Callable[[Any, bool], str]
"""Where a stopped simulation stopped and what it kept: describe(sim, checkpoint written)."""


class KeepSeries(Callback):
    """Keeps the record variables ``names`` of every interval: ``series[name]`` a list."""

    def __init__(self, *names: str):
        self.series: dict[str, list] = {name: [] for name in names}

    def interval(self, sim, record: dict[str, Any]) -> None:
        """Append the interval's values."""
        for name, values in self.series.items():
            values.append(record[name])


class StopWhenUnstable(Callback):
    """Raises BedsimError (naming ``path``) at the first interval whose phi or U_s is not finite."""

    def __init__(self, path: Path):
        self.path = path

    def interval(self, sim, record: dict[str, Any]) -> None:
        """Check ``record``."""
        if not all(math.isfinite(record[name]) for name in ("phi", "layer_velocity")):
            raise BedsimError(f"{self.path}: the run went unstable at t = {sim.time:g} s "
                              f"(phi = {record['phi']}, U_s = {record['layer_velocity']})")


class PausePoint(Callback):
    """The test-only pause points (``bedsim.pause``) ``name`` after every interval and
    ``inside`` between two pieces of one."""

    def __init__(self, name: str, inside: str):
        self.name = name
        self.inside_name = inside

    def interval(self, sim, record: dict[str, Any]) -> None:
        """Pause here when the tests ask for it."""
        pause_point(self.name)

    def inside(self, sim) -> None:
        """Pause here when the tests ask for it."""
        pause_point(self.inside_name)


class NoticeInterrupts(Callback):
    """A SIGINT or SIGTERM (``bedsim.interrupt``): one received before the first step
    stops at once (nothing kept); one received later sets ``sim.stopping`` after the
    piece of steps under way (``Simulation``: about PIECE_SECONDS of wall time) or at
    the end of an interval before the last, acted on by ``Checkpoints`` and
    ``StopWhenInterrupted``."""

    def __init__(self, describe: Describe):
        self.describe = describe

    def start(self, sim) -> None:
        """Stop now if a signal came already."""
        interrupt.check(lambda: self.describe(sim, False))

    def interval(self, sim, record: dict[str, Any]) -> None:
        """Note a signal received by now."""
        sim.stopping = interrupt.requested() if not sim.finished else None

    def inside(self, sim) -> None:
        """Note a signal received by now: the interval is cut short."""
        sim.stopping = interrupt.requested()


class StopWhenInterrupted(Callback):
    """Raises ``Interrupted`` after an interval at which an interrupt was noticed, or
    once one cut an interval short."""

    def __init__(self, describe: Describe):
        self.describe = describe

    def interval(self, sim, record: dict[str, Any]) -> None:
        """Stop if ``sim.stopping``."""
        self._stop_if_noticed(sim)

    def cut_short(self, sim) -> None:
        """Stop."""
        self._stop_if_noticed(sim)

    def _stop_if_noticed(self, sim) -> None:
        """Raise ``Interrupted`` if ``sim.stopping``."""
        if sim.stopping is not None:
            raise Interrupted(sim.stopping, self.describe(sim, True))


class ReportProgress(Callback):
    """progress(intervals done, intervals in all) after every interval."""

    def __init__(self, progress: Callable[[int, int], None]):
        self.progress = progress

    def interval(self, sim, record: dict[str, Any]) -> None:
        """Report."""
        self.progress(sim.intervals_done, sim.interval_count)


class WallClock:
    """A run's wall time (s): ``before`` (spent before a resume) plus the time since ``started``
    (a ``time.perf_counter`` reading)."""

    def __init__(self, started: float, before: float = 0.0):
        self.started = started
        self.before = before

    def elapsed(self, now: float | None = None) -> float:
        """The run's wall time at ``now`` (default: now) (s)."""
        return self.before + (time.perf_counter() if now is None else now) - self.started


class Checkpoints(Callback):
    """A checkpoint at ``path`` after an interval before the last, when ``every`` wall
    seconds have passed since the last one (0: after every interval) or an interrupt
    was noticed, and where an interrupt cut an interval short. It holds the step, the
    engine state (with the sums of an interval under way), the interval sums, the
    summary's series, the records of every open file and the wall time
    (``resume_point`` reads them back)."""

    def __init__(self, path: Path, every: float, identity: dict[str, str], record, outputs, clock: WallClock):
        self.path = path
        self.every = every
        self.identity = identity
        self.record = record
        self.outputs = outputs
        self.clock = clock
        self.last = time.perf_counter()

    def interval(self, sim, record: dict[str, Any]) -> None:
        """Write a checkpoint when one is due."""
        if sim.finished or (sim.stopping is None and time.perf_counter() - self.last < self.every):
            return
        self._write(sim)

    def cut_short(self, sim) -> None:
        """Write a checkpoint at ``sim.step``, inside its interval."""
        self._write(sim)

    def _write(self, sim) -> None:
        """Write the checkpoint of ``sim`` at its step."""
        now = time.perf_counter()
        loop = {"step": sim.step, "wall_time_s": self.clock.elapsed(now)}
        loop.update({"sampler_" + name: value for name, value in sim.sums.saved().items()})
        loop.update({"series_" + name: np.asarray(self.record.series[name], dtype=float) for name in SERIES})
        loop.update({"records_" + name: count for name, count in self.outputs.records().items()})
        save_checkpoint(self.path, sim.scene.grains, sim.scene.flow, loop, self.identity)
        self.last = now


class ResumePoint(NamedTuple):
    """Where a checkpoint left a run: the step reached (inside an interval, after an
    interrupt), wall time spent (s), the interval sums (``IntervalSums.restore``), the
    summary's series and the records written to each output file."""

    step: int
    wall_time_s: float
    sums: dict[str, np.ndarray]
    series: dict[str, list]
    records: dict[str, int]


def resume_point(state: dict[str, np.ndarray], source: Path | str = "checkpoint") -> ResumePoint:
    """The ResumePoint in the loop state of a checkpoint (``load_checkpoint``), as
    ``Checkpoints`` wrote it; ``source`` names the file in the error of one that holds no step."""
    prefix = "records_"
    if "step" not in state:
        raise BedsimError(f"checkpoint {source} holds no step (written by an earlier bedsim): start the run "
                          "again with --overwrite")
    return ResumePoint(int(state["step"]), float(state["wall_time_s"]),
                       {name: state["sampler_" + name] for name in SUMS_STATE},
                       {name: state["series_" + name].tolist() for name in SERIES},
                       {name[len(prefix):]: int(value) for name, value in state.items() if name.startswith(prefix)})
