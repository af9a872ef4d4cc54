"""The Simulation: the clock and the loop around one scene (the Oceananigans split).

The scene (``run.scene.Scene``, the model) holds the engine state and advances by whole
time steps. The Simulation owns everything around that:

- the clock: the step count, the time (steps x the scene's time step, s) and the stop;
- output intervals of ``interval_steps`` steps: after each, ``run.diagnostics.IntervalSums``
  turns the engine's interval sums into one record, and each callback (``Callback``:
  the run record, checks, progress, interrupts, checkpoints; ``run.callbacks``) is
  given it in turn;
- writers on their own schedules inside an interval: trajectories sampled in the
  compiled loop every so many steps, snapshots of the bed every so many steps
  (``run.writers``);
- stops inside an interval: where a callback looks between steps (``Callback.inside``:
  a run's interrupts), the interval's steps are taken in pieces of about PIECE_SECONDS
  of wall time, and a callback may cut the interval short after any piece; the run
  then stops at that step (``Callback.cut_short``: a checkpoint, from which a resumed
  run finishes the interval bit for bit). Pieces change no result: a step carries
  nothing from the compiled call it was taken in.

Everything that advances a scene goes through it: ``bedsim run`` (``run.folder``), the
convergence and stability checks, the benchmarks and the sweep's warm-up.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

from bedsim.run.diagnostics import IntervalSums

__all__ = ["Callback", "Simulation", "PIECE_SECONDS"]

PIECE_SECONDS = 0.25
"""Wall time (s) of the pieces an interval is taken in when a callback looks between steps."""


class Callback:
    """What a Simulation calls: ``start`` once as ``run`` begins, ``interval`` after each
    output interval with its record. Both do nothing here; a callback overrides either."""

    def start(self, sim: Simulation) -> None:
        """Called once before ``sim`` takes its first step of a ``run``."""

    def interval(self, sim: Simulation, record: dict[str, Any]) -> None:
        """Called after each output interval, with its record (``IntervalSums.sample``)."""

    def inside(self, sim: Simulation) -> None:
        """Called between two pieces of an interval (see the module's docstring); it
        may set ``sim.stopping`` to cut the interval short. A callback that overrides
        it makes the Simulation take its intervals in pieces."""

    def cut_short(self, sim: Simulation) -> None:
        """Called when the interval was cut short at ``sim.step`` (no record is sampled)."""


def whole_steps(duration: float, output_interval: float, time_step: float) -> tuple[int, int]:
    """(steps per output interval, output intervals) of a run of ``duration`` (s) written
    every ``output_interval`` (s) at ``time_step`` (s): the interval the nearest whole
    number of steps, at least one, and the duration the nearest whole number of those
    intervals, at least one (a config's own checks make both exact)."""
    steps = max(1, round(output_interval / time_step))
    return steps, max(1, round(duration / (steps * time_step)))


class Simulation:
    """A scene advanced in output intervals of ``interval_steps`` time steps up to step
    ``stop_step`` (a whole number of intervals), starting at step ``step`` (0, or where
    a resumed run stopped, which may be inside an interval: the scene's interval sums
    then hold that interval's steps so far, and are not reset).

    trajectories: a writer that samples the tracked grains inside the compiled loop
    (``advance(sim, n_steps)``); snapshots: a writer of the whole bed every
    ``snapshots.every`` steps (``write(sim)``); each also has ``start(sim)``, the record
    at t = 0, called when a run starts from step 0 (``run.writers``). callbacks:
    ``Callback`` objects, called in order. A callback that notices an interrupt sets
    ``stopping`` to the signal's number; one that ends the run early calls ``stop``.
    """

    def __init__(self, scene, *, interval_steps: int, stop_step: int, step: int = 0,
                 trajectories=None, snapshots=None, callbacks: Iterable[Callback] = ()):
        if interval_steps < 1 or stop_step < 0 or stop_step % interval_steps or not 0 <= step <= stop_step:
            raise ValueError(f"the stop step {stop_step} must be a whole number of intervals of "
                             f"{interval_steps} >= 1 steps, and the start step {step} between 0 and it")
        self.scene = scene
        self.interval_steps = int(interval_steps)
        self.stop_step = int(stop_step)
        self.step = int(step)
        self.sums = IntervalSums(scene, partial=step % interval_steps != 0)
        self.trajectories = trajectories
        self.snapshots = snapshots
        self.callbacks = list(callbacks)
        self.stopping: int | None = None
        self._looking = [c for c in self.callbacks if type(c).inside is not Callback.inside]
        self._piece = 1  # steps in the next piece; grows to about PIECE_SECONDS of wall time

    @classmethod
    def over(cls, scene, duration: float, output_interval: float, **options) -> Simulation:
        """A simulation of ``duration`` (s) from step 0, in output intervals of
        ``output_interval`` (s), both as ``whole_steps`` rounds them to the scene's time
        step; ``options``: the writers and callbacks of the constructor."""
        steps, intervals = whole_steps(duration, output_interval, scene.physics.time_step)
        return cls(scene, interval_steps=steps, stop_step=steps * intervals, **options)

    @classmethod
    def stretch(cls, scene, n_steps: int, callbacks: Iterable[Callback] = ()) -> Simulation:
        """A simulation of ``n_steps`` steps as one interval (none when 0)."""
        return cls(scene, interval_steps=max(1, n_steps), stop_step=n_steps, callbacks=callbacks)

    @property
    def time_step(self) -> float:
        """The scene's time step (s)."""
        return self.scene.physics.time_step

    @property
    def time(self) -> float:
        """Simulated time reached (s)."""
        return self.step * self.time_step

    @property
    def stop_time(self) -> float:
        """Simulated time at which the simulation stops (s)."""
        return self.stop_step * self.time_step

    @property
    def intervals_done(self) -> int:
        """Output intervals completed (1)."""
        return self.step // self.interval_steps

    @property
    def interval_count(self) -> int:
        """Output intervals from t = 0 to the stop (1)."""
        return self.stop_step // self.interval_steps

    @property
    def finished(self) -> bool:
        """True once the stop step is reached."""
        return self.step >= self.stop_step

    def stop(self) -> None:
        """End the simulation at the step reached (a callback's way to stop it early)."""
        self.stop_step = self.step

    def run(self) -> None:
        """Advance to the stop step, interval by interval (see the module's docstring)."""
        for writer in (self.trajectories, self.snapshots):
            if writer is not None and self.step == 0:
                writer.start(self)
        for callback in self.callbacks:
            callback.start(self)
        while not self.finished:
            if not self._advance_interval():
                for callback in self.callbacks:
                    callback.cut_short(self)
                return
            record = self.sums.sample()
            for callback in self.callbacks:
                callback.interval(self, record)

    def _advance_interval(self) -> bool:
        """Take the current output interval's remaining steps, stopping for each
        snapshot on the way (and between pieces, when a callback looks); returns False
        when a callback cut it short."""
        end = (self.step // self.interval_steps + 1) * self.interval_steps
        while self.step < end:
            chunk = end - self.step
            if self.snapshots is not None:
                chunk = min(chunk, self.snapshots.every - self.step % self.snapshots.every)
            if self._looking:
                chunk = min(chunk, self._piece)
            started = time.perf_counter()
            if self.trajectories is not None:
                self.trajectories.advance(self, chunk)
            else:
                self.scene.advance(chunk)
            self.step += chunk
            if self.snapshots is not None and self.step % self.snapshots.every == 0:
                self.snapshots.write(self)
            if self._looking and self.step < end:
                per_step = (time.perf_counter() - started) / chunk
                self._piece = max(1, min(10 * self._piece, int(PIECE_SECONDS / max(per_step, 1e-9))))
                for callback in self._looking:
                    callback.inside(self)
                if self.stopping is not None:
                    return False
        return True
