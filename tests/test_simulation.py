"""The Simulation: its clock, its callbacks and writers, and the interval totals it
reports (``run.simulation``, ``run.diagnostics``)."""

from __future__ import annotations

import numpy as np
import pytest

from bedsim.config.run_models import RunConfig
from bedsim.engine.state import Counter
from bedsim.engine.surface_flow import Accumulator
from bedsim.run.callbacks import KeepSeries
from bedsim.run.diagnostics import (
    LOSS_VARIABLES,
    Tallies,
    collision_count,
    entrainment_count,
    momentum_budget,
)
from bedsim.run.scene import build_scene
from bedsim.run.simulation import Callback, Simulation, whole_steps
from bedsim.run.writers import TRACK_COLUMNS, Plan, grain_record

STATE = ("pos", "vel", "state", "supports", "layer_velocity", "momentum", "counters", "exposure")
"""Grains arrays that two runs of one scene must share bit for bit."""


def _scene(small_bed, **output):
    config = RunConfig.model_validate({"bed": {"path": str(small_bed.path)}, "flow": {"shear_stress": 20.0},
                                       "output": output})
    return build_scene(config, small_bed.arrays, small_bed.spec)


class _Log(Callback):
    """Remembers when it was called: ("start", step) and ("interval", step, time)."""

    def __init__(self):
        self.calls = []

    def start(self, sim):
        self.calls.append(("start", sim.step))

    def interval(self, sim, record):
        self.calls.append(("interval", sim.step, sim.time))


def test_the_clock_counts_steps_and_intervals_and_calls_back_after_each(small_bed):
    sc = _scene(small_bed)
    log = _Log()
    sim = Simulation(sc, interval_steps=5, stop_step=20, callbacks=[log])
    assert (sim.interval_count, sim.intervals_done, sim.finished) == (4, 0, False)
    assert sim.stop_time == 20 * sc.physics.time_step
    sim.run()
    dt = sc.physics.time_step
    assert log.calls == [("start", 0), *(("interval", k, k * dt) for k in (5, 10, 15, 20))]
    assert (sim.step, sim.intervals_done, sim.finished) == (20, 4, True)
    assert sim.sums.steps == 20
    assert int(sc.grains.counters[Counter.STEPS]) == 20  # the engine's own step count


def test_a_schedule_that_is_not_whole_intervals_is_refused(small_bed):
    sc = _scene(small_bed)
    for interval, stop, step in ((0, 10, 0), (3, 10, 0), (5, 10, 15), (5, 10, -1)):
        with pytest.raises(ValueError, match="whole number of intervals"):
            Simulation(sc, interval_steps=interval, stop_step=stop, step=step)
    Simulation(sc, interval_steps=5, stop_step=10, step=3)  # a run resumed inside an interval


def test_a_simulation_over_a_duration_rounds_as_a_run_s_plan_does(small_bed):
    # whole numbers of steps per interval and of intervals, each at least one; float
    # quotients just below a whole number (0.3 / 0.1) round to it
    assert whole_steps(1.0, 0.05, 0.002) == (25, 20)
    assert whole_steps(0.3, 0.1, 0.002) == (50, 3)
    assert whole_steps(0.01, 0.05, 0.002) == (25, 1)
    assert whole_steps(0.01, 0.0001, 0.002) == (1, 5)
    sc = _scene(small_bed)
    sim = Simulation.over(sc, 0.1, 0.02, callbacks=[_Log()])
    assert (sim.interval_steps, sim.stop_step, sim.step) == (10, 50, 0)
    assert sim.stop_time == pytest.approx(0.1, rel=1e-12)
    config = RunConfig.model_validate({"bed": {"path": str(small_bed.path)}, "flow": {"shear_stress": 20.0},
                                       "run": {"duration": 0.3, "output_interval": 0.1}})
    plan = Plan.of(config, sc)
    assert (plan.steps_per_interval, plan.stop_step) == (
        Simulation.over(sc, 0.3, 0.1).interval_steps, Simulation.over(sc, 0.3, 0.1).stop_step) == (50, 150)


class _Looks(Callback):
    """Looks between the pieces of each interval (so that it is taken in pieces); with
    ``cut_at``, cuts the interval short at the first piece that ends at or after it."""

    def __init__(self, cut_at=None):
        self.looked, self.cut_at, self.cut = [], cut_at, []

    def inside(self, sim):
        self.looked.append(sim.step)
        if self.cut_at is not None and sim.step >= self.cut_at:
            sim.stopping = 2

    def cut_short(self, sim):
        self.cut.append(sim.step)


def test_intervals_taken_in_pieces_move_the_grains_as_in_one_call(small_bed):
    whole, pieces = _scene(small_bed), _scene(small_bed)
    looks = _Looks()
    kept = [KeepSeries("phi", "layer_velocity"), KeepSeries("phi", "layer_velocity")]
    Simulation(whole, interval_steps=40, stop_step=80, callbacks=[kept[0]]).run()
    Simulation(pieces, interval_steps=40, stop_step=80, callbacks=[looks, kept[1]]).run()
    assert looks.looked[0] == 1 and len(looks.looked) >= 2, "the first piece is one step"
    assert all(step % 40 for step in looks.looked), "looked at between steps inside an interval only"
    for name in STATE:
        assert np.array_equal(getattr(whole.grains, name), getattr(pieces.grains, name)), name
    assert kept[0].series == kept[1].series


def test_an_interval_cut_short_stops_at_that_step_with_its_sums_so_far(small_bed):
    sc = _scene(small_bed)
    looks, log = _Looks(cut_at=1), _Log()
    sim = Simulation(sc, interval_steps=40, stop_step=80, callbacks=[looks, log])
    sim.run()
    assert looks.cut == [1] and sim.step == 1 and not sim.finished
    assert log.calls == [("start", 0)], "no interval record"
    assert sc.flow.acc[Accumulator.STEPS] == 1, "the interval's sums hold its one step"


def test_a_callback_can_stop_the_simulation(small_bed):
    class StopAtTen(Callback):
        def interval(self, sim, record):
            if sim.step >= 10:
                sim.stop()

    log = _Log()
    sim = Simulation(_scene(small_bed), interval_steps=5, stop_step=40, callbacks=[StopAtTen(), log])
    sim.run()
    assert sim.step == 10 and sim.finished
    assert [call[1] for call in log.calls] == [0, 5, 10]


class _Snapshots:
    """A snapshot writer that remembers the steps it was called at."""

    def __init__(self, every):
        self.every = every
        self.steps = []

    def start(self, sim):
        self.steps.append(("start", sim.step))

    def write(self, sim):
        self.steps.append(sim.step)


class _Trajectories:
    """A trajectory writer that records through the scene and keeps the rows."""

    def __init__(self, every):
        self.every = every
        self.rows = []

    def start(self, sim):
        pass

    def advance(self, sim, n_steps):
        rows = (sim.step + n_steps) // self.every - sim.step // self.every
        out = np.empty((rows, sim.scene.tracked.size, len(TRACK_COLUMNS)))
        sim.scene.advance_tracking(sim.step, n_steps, self.every, out)
        self.rows.extend(out)


def test_intervals_snapshots_and_trajectories_leave_the_run_as_one_stretch_does(small_bed):
    one = _scene(small_bed)
    Simulation.stretch(one, 60).run()
    other = _scene(small_bed, trajectory_grains=[3, 250], trajectory_interval=0.006)
    snapshots, tracks = _Snapshots(7), _Trajectories(3)
    sim = Simulation(other, interval_steps=12, stop_step=60, snapshots=snapshots, trajectories=tracks)
    sim.run()
    for name in STATE:
        assert np.array_equal(getattr(one.grains, name), getattr(other.grains, name)), name
    assert snapshots.steps == [("start", 0), 7, 14, 21, 28, 35, 42, 49, 56]
    assert len(tracks.rows) == 20  # steps 3, 6, ..., 60
    # the last sample is the state at the end, column for column as the writers name them
    now = grain_record(other, other.tracked, TRACK_COLUMNS)
    for k, name in enumerate(TRACK_COLUMNS):
        assert np.array_equal(tracks.rows[-1][:, k], now[name].astype(float)), name


def test_the_interval_records_add_up_to_the_run_s_totals(small_bed):
    sc = _scene(small_bed)
    start = Tallies.of(sc)
    kept = KeepSeries("collisions", "entrainments_drag", "entrainments_impact", "tau_drag_mobile",
                      "tau_collision_loss", "momentum_budget_residual", *LOSS_VARIABLES)
    sim = Simulation(sc, interval_steps=25, stop_step=150, callbacks=[kept])
    sim.run()
    end = Tallies.of(sc)
    counters = end.counters - start.counters
    assert sum(kept.series["collisions"]) == collision_count(counters) > 0
    assert (sum(kept.series["entrainments_drag"]) + sum(kept.series["entrainments_impact"])
            == entrainment_count(counters) > 0)
    # each record in Pa: the interval's momentum over area x duration
    scale = 1.0 / (sc.flow.area * 25 * sc.physics.time_step)
    budget = momentum_budget(start, end)
    assert sum(kept.series["tau_drag_mobile"]) == pytest.approx(budget["supply"] * scale, rel=1e-12)
    for name in LOSS_VARIABLES:
        assert sum(kept.series[name]) == pytest.approx(budget[name] * scale, rel=1e-9, abs=1e-12)
    assert abs(budget["residual"]) < 1e-12 * budget["supply"]
    assert max(map(abs, kept.series["momentum_budget_residual"])) < 1e-9
