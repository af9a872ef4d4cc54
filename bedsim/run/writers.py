"""The scheduled writers of ``bedsim run``: run.nc, trajectories.nc and snapshots.nc.

``Plan`` maps a run's config onto step counts; ``Outputs`` creates (or, for a resumed
run, reopens) the files; ``RunRecord`` (a ``Callback``) appends one record to run.nc
after every output interval and keeps in memory what the summary needs;
``TrajectoryWriter`` samples the tracked grains inside the compiled loop, and
``SnapshotWriter`` writes every grain every so many steps (both with the state at
t = 0 first).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bedsim.config.io import normalised_toml, spec_hash
from bedsim.engine.cells import Geometry
from bedsim.engine.transport import TrackColumn
from bedsim.output.timeseries import TimeSeriesWriter, truncate_records
from bedsim.output.variables import (
    RUN_VARIABLES,
    SNAPSHOT_VARIABLES,
    TRAJECTORY_VARIABLES,
    summary_placeholders,
)
from bedsim.run.diagnostics import LOSS_VARIABLES
from bedsim.run.scene import Scene
from bedsim.run.simulation import Callback, whole_steps

__all__ = ["Plan", "Outputs", "RunRecord", "TrajectoryWriter", "SnapshotWriter", "SERIES", "TRACK_COLUMNS",
           "grain_record"]

SERIES = ("time", "phi", "layer_velocity", "n_mobile", "tau_drag_mobile", "tau_collision_loss",
          *LOSS_VARIABLES, "momentum_budget_residual")
"""The record variables the summary needs, kept in memory as the run goes."""

TRACK_COLUMNS = tuple(column.name.lower() for column in TrackColumn)
"""Columns of the buffer ``Scene.advance_tracking`` fills, in order: the engine's
``TrackColumn``, each the trajectory variable of its name."""
if set(TRACK_COLUMNS) != {variable.name for variable in TRAJECTORY_VARIABLES}:
    raise RuntimeError(f"the engine's track columns {TRACK_COLUMNS} are not the trajectory variables")


@dataclass(frozen=True)
class Plan:
    """How a run's steps map onto its outputs (all counts of time steps)."""

    steps_per_interval: int
    n_intervals: int
    steps_per_sample: int  # trajectory sampling
    snapshot_steps: int  # 0: no snapshots

    @classmethod
    def of(cls, config, scene: Scene) -> Plan:
        """The plan of ``config`` (a RunConfig) for ``scene``'s time step."""
        dt = scene.physics.time_step
        steps_per_interval, n_intervals = whole_steps(config.run.duration, config.run.output_interval, dt)
        trajectory_interval = (config.scene.trajectory_interval if scene.kind == "saltation"
                               else config.output.trajectory_interval)
        return cls(
            steps_per_interval,
            n_intervals,
            max(1, round(trajectory_interval / dt)),
            max(1, round(config.output.snapshot_interval / dt)) if config.output.snapshot_interval else 0,
        )

    @property
    def stop_step(self) -> int:
        """The step at which the run ends (1)."""
        return self.n_intervals * self.steps_per_interval


def _column(rows: np.ndarray, variable) -> np.ndarray:
    """One trajectory variable (a ``Variable``) of a recorded buffer (samples x tracked
    grains x TRACK_COLUMNS), in its stored dtype."""
    values = rows[..., TrackColumn[variable.name.upper()]]
    return values.astype(np.int32) if variable.dtype == "i4" else values.copy()


def grain_record(scene: Scene, which: np.ndarray, names) -> dict[str, np.ndarray]:
    """Positions (m), velocities (m/s), diameters (m), states, surface flags and exposures
    of grains ``which`` (int64 indices), the variables ``names`` only."""
    g = scene.grains
    lx, ly = g.geometry[Geometry.LX], g.geometry[Geometry.LY]
    columns = {
        "x": np.mod(g.pos[which, 0], lx),
        "y": np.mod(g.pos[which, 1], ly),
        "z": g.pos[which, 2].copy(),
        "u": g.vel[which, 0].copy(),
        "v": g.vel[which, 1].copy(),
        "w": g.vel[which, 2].copy(),
        "diameter": g.diameter[which].copy(),
        "state": g.state[which].astype(np.int32),
        "surface": scene.flow.in_surface[which].astype(np.int32),
        "exposure": g.exposure[which].copy(),
    }
    return {name: columns[name] for name in names}


class TrajectoryWriter:
    """The tracked grains of a scene into trajectories.nc every ``every`` steps,
    sampled inside the compiled loop."""

    def __init__(self, writer: TimeSeriesWriter, every: int):
        self.writer = writer
        self.every = every
        self.names = [v.name for v in TRAJECTORY_VARIABLES]

    def start(self, sim) -> None:
        """The record at t = 0."""
        self.writer.append(0.0, grain_record(sim.scene, sim.scene.tracked, self.names))

    def advance(self, sim, n_steps: int) -> None:
        """Advance ``sim``'s scene ``n_steps`` steps from ``sim.step``, appending the samples."""
        step, every = sim.step, self.every
        rows = (step + n_steps) // every - step // every
        buffer = np.empty((rows, sim.scene.tracked.size, len(TRACK_COLUMNS)))
        sim.scene.advance_tracking(step, n_steps, every, buffer)
        first = (step // every + 1) * every
        self.writer.append_block((first + every * np.arange(rows)) * sim.time_step,
                                 {variable.name: _column(buffer, variable) for variable in TRAJECTORY_VARIABLES})


class SnapshotWriter:
    """Every grain of a scene into snapshots.nc every ``every`` steps."""

    def __init__(self, writer: TimeSeriesWriter, every: int):
        self.writer = writer
        self.every = every
        self.names = [v.name for v in SNAPSHOT_VARIABLES]

    def start(self, sim) -> None:
        """The record at t = 0."""
        self.write(sim)

    def write(self, sim) -> None:
        """The record at ``sim``'s time."""
        everyone = np.arange(sim.scene.grains.diameter.size)
        self.writer.append(sim.time, grain_record(sim.scene, everyone, self.names))


class RunRecord(Callback):
    """Appends each interval's record to run.nc at the interval's end time, and keeps
    the SERIES variables in memory (``series``: name to list) for the summary."""

    def __init__(self, writer: TimeSeriesWriter, series: dict[str, list] | None = None):
        self.writer = writer
        self.series = series if series is not None else {name: [] for name in SERIES}

    def interval(self, sim, record: dict[str, Any]) -> None:
        """Write ``record`` at ``sim.time`` (s)."""
        t = sim.time
        self.writer.append(t, record)
        self.series["time"].append(t)
        for name in SERIES[1:]:
            self.series[name].append(record[name])


class Outputs:
    """The open output files of a run: run.nc, and trajectories.nc / snapshots.nc when asked."""

    def __init__(self, run, tracks, snapshots):
        self.run = run
        self.tracks = tracks
        self.snapshots = snapshots

    @classmethod
    def create(cls, out_dir: Path, config, scene: Scene, bed, plan: Plan, command: str | None) -> Outputs:
        """Create every output file of a fresh run (closing any already made on failure)."""
        dt = scene.physics.time_step
        attributes = {
            **summary_placeholders(),
            "tau_star": scene.tau_star,
            "shear_stress": scene.applied_stress,
            "scene": scene.kind,
            "bed_hash": bed.bed_hash,
            "config_hash": spec_hash(config),
            "run_config": normalised_toml(config),
            "time_step": dt,
            "output_interval": plan.steps_per_interval * dt,
        }
        made = cls(None, None, None)
        try:
            made.run = TimeSeriesWriter.create(out_dir / "run.nc", RUN_VARIABLES, attributes=attributes,
                                               title="bedsim bedload transport run", command=command)
            if scene.tracked.size:
                made.tracks = TimeSeriesWriter.create(
                    out_dir / "trajectories.nc", TRAJECTORY_VARIABLES,
                    fixed_dims={"tracked": int(scene.tracked.size)},
                    attributes={"tracked_grains": ",".join(str(int(i)) for i in scene.tracked),
                                "domain_length_x": float(scene.grains.geometry[Geometry.LX]),
                                "domain_length_y": float(scene.grains.geometry[Geometry.LY])},
                    title="bedsim grain trajectories", command=command)
            if plan.snapshot_steps:
                made.snapshots = TimeSeriesWriter.create(
                    out_dir / "snapshots.nc", SNAPSHOT_VARIABLES,
                    fixed_dims={"grain": int(scene.grains.diameter.size)},
                    attributes={"domain_length_x": float(scene.grains.geometry[Geometry.LX]),
                                "domain_length_y": float(scene.grains.geometry[Geometry.LY])},
                    title="bedsim bed snapshots", command=command)
        except BaseException:
            made.close()
            raise
        return made

    @classmethod
    def reopen(cls, out_dir: Path, records: dict[str, int]) -> Outputs:
        """Reopen the files of a resumed run, cut back to the records of its checkpoint."""
        made = cls(None, None, None)
        try:
            for attribute, name, variables in (("run", "run.nc", RUN_VARIABLES),
                                                ("tracks", "trajectories.nc", TRAJECTORY_VARIABLES),
                                                ("snapshots", "snapshots.nc", SNAPSHOT_VARIABLES)):
                if attribute in records:
                    truncate_records(out_dir / name, records[attribute])
                    setattr(made, attribute, TimeSeriesWriter.open_append(out_dir / name, variables))
        except BaseException:
            made.close()
            raise
        return made

    def records(self) -> dict[str, int]:
        """Records written to each open file."""
        return {name: writer.records() for name, writer in
                (("run", self.run), ("tracks", self.tracks), ("snapshots", self.snapshots))
                if writer is not None}

    def scheduled(self, plan: Plan) -> dict[str, Any]:
        """The Simulation's writers of the open files: ``trajectories`` and
        ``snapshots`` (each None when that file is not written)."""
        return {
            "trajectories": None if self.tracks is None else TrajectoryWriter(self.tracks, plan.steps_per_sample),
            "snapshots": None if self.snapshots is None else SnapshotWriter(self.snapshots, plan.snapshot_steps),
        }

    def close(self) -> None:
        """Close every open file."""
        for writer in (self.run, self.tracks, self.snapshots):
            if writer is not None:
                writer.close()
