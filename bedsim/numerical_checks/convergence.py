"""``bedsim converge``: error against run time.

Three ladders of time steps, each against a converged reference:

- **settling**: one 4 mm grain falling from rest in still water for 0.512 s; error of
  its height and velocity against a run at 10 us;
- **saltation**: one 4 mm grain in a uniform flow of 0.8 m/s released 10 mm above the
  plane, bouncing on it (Rn = 0.5) for 0.128 s; error of its position (x, z);
- **transport start** (given a run config): phi over the first START_HORIZON of the
  coupled run, from the stored bed at rest, against a run at START_REFERENCE_STEP. The
  coupled run is deterministic but chaotic: runs at two steps part within a few
  collision times (tens of ms), so only this short horizon converges with the step,
  and it does so at first order (entrainment is tested, and the layer updated, once a
  step);
- **transport** (given a run config): mean phi of the coupled run at each step, set
  beside its batch-means standard error; the finest step is the reference. Past the
  horizon above a run at another step is in effect another replicate, so this ladder
  measures a bias within statistical noise (replicate beds: ``bedsim converge
  --from-series``);

and the statistical side: the standard error of phi against the simulated duration
(and so against wall time) of one run, which should fall as duration^-1/2.
Observed order between rungs: log(e_1 / e_2) / log(dt_1 / dt_2).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

__all__ = ["Rung", "single_grain_ladder", "transport_start_ladder", "transport_ladder", "duration_ladder",
           "replicate_duration_ladder", "observed_orders", "fitted_order", "DEFAULT_STEPS",
           "START_STEPS", "START_HORIZON", "START_REFERENCE_STEP"]

DEFAULT_STEPS = (0.008, 0.004, 0.002, 0.001, 0.0005)
"""Time steps of the single-grain ladders (s)."""
REFERENCE_STEP = 1e-5
"""Step of the single-grain references (s)."""
START_STEPS = (0.002, 0.001, 0.0005, 0.00025, 0.000125)
"""Time steps of the transport-start ladder (s)."""
START_REFERENCE_STEP = 3.125e-5
"""Step of the transport-start reference (s): four times finer than the finest rung, so
that the error of that rung, measured against it, is not much understated."""
START_HORIZON = 0.01
"""Length of the transport-start ladder's run (s): a whole number of every step, and
shorter than the time in which runs at two steps part."""
SETTLING_TIME = 0.512
"""Length of the settling ladder's run (s): a whole number of every step of the ladder."""
SALTATION_TIME = 0.128
"""Length of the saltation ladder's run (s), a whole number of every step: a bounce on
the plane, before the grain settles into sliding along it (frictionless) with a plastic
contact every step."""


@dataclass(frozen=True)
class Rung:
    """One step of a ladder: the step (s), the wall time (s), the error and extras."""

    time_step: float
    wall_time_s: float
    error: float
    extra: dict


def _single_grain(scene: str, dt: float) -> tuple[np.ndarray, float, int]:
    """Final (x, z, u, w) of one grain after the scene's time at step ``dt``; wall time
    (s); plane contacts."""
    from bedsim.engine.contacts import MODEL_HEALD2004
    from bedsim.engine.drag import DRAG_CLIFT_GAUVIN
    from bedsim.engine.state import make_grains, make_physics
    from bedsim.engine.step import run_grain_steps

    d = 0.004
    if scene == "settling":
        start, duration, flow = (0.02, 0.02, 0.5), SETTLING_TIME, 0.0
    else:
        start, duration, flow = (0.02, 0.02, 0.01), SALTATION_TIME, 0.8
    g = make_grains(np.array([start]), np.array([d]), 2650.0, 0.04, 0.04,
                    state=np.array([1], dtype=np.int8), height=0.6)
    g.layer_velocity[0] = flow
    p = make_physics(time_step=dt, restitution=0.5, collision_model=MODEL_HEALD2004, grain_density=2650.0,
                     fluid_density=1000.0, viscosity=1.0e-6, drag_law=DRAG_CLIFT_GAUVIN)
    steps = round(duration / dt)
    started = time.perf_counter()
    run_grain_steps(g, p, steps, 0)
    wall = time.perf_counter() - started
    return np.array([g.pos[0, 0], g.pos[0, 2], g.vel[0, 0], g.vel[0, 2]]), wall, int(g.counters[2])


def single_grain_ladder(scene: str, steps=DEFAULT_STEPS) -> list[Rung]:
    """The settling or saltation ladder: error (m) of the grain's position against the
    reference, with its velocity error (m/s) and plane contacts as extras."""
    reference, _, ref_contacts = _single_grain(scene, REFERENCE_STEP)
    rungs = []
    for dt in steps:
        state, wall, contacts = _single_grain(scene, dt)
        # x is periodic: compare the shortest separation
        dx = (state[0] - reference[0] + 0.02) % 0.04 - 0.02
        position = math.hypot(dx, state[1] - reference[1])
        velocity = math.hypot(state[2] - reference[2], state[3] - reference[3])
        rungs.append(Rung(dt, wall, position, {"velocity_error_m_s": velocity, "plane_contacts": contacts,
                                                "reference_plane_contacts": ref_contacts}))
    return rungs


def observed_orders(rungs: list[Rung]) -> list[float]:
    """Observed order between consecutive rungs (NaN for the first, or a zero error)."""
    orders = [math.nan]
    for a, b in zip(rungs, rungs[1:]):
        if a.error > 0 and b.error > 0:
            orders.append(math.log(a.error / b.error) / math.log(a.time_step / b.time_step))
        else:
            orders.append(math.nan)
    return orders


def fitted_order(rungs: list[Rung]) -> float:
    """Least-squares slope of log(error) against log(step) over the rungs: the order of
    the error's envelope when single rungs scatter (collisions inside a step)."""
    kept = [r for r in rungs if r.error > 0]
    if len(kept) < 2:
        return math.nan
    return float(np.polyfit(np.log([r.time_step for r in kept]), np.log([r.error for r in kept]), 1)[0])


def _coupled_phi(config, bed, dt: float, interval: float, intervals: int) -> tuple[np.ndarray, float]:
    """phi (1) of each of ``intervals`` output intervals of ``interval`` (s) of ``config``
    (a RunConfig) over ``bed`` (a StoredBed) at step ``dt``, from the bed at rest; and the
    wall time (s) of the stepping."""
    from bedsim.config.run_models import RunConfig
    from bedsim.run.callbacks import KeepSeries
    from bedsim.run.scene import build_scene
    from bedsim.run.simulation import Simulation

    data = config.model_dump(mode="json", exclude_none=True)
    data["run"].update(time_step=dt, output_interval=interval, duration=interval * intervals)
    cfg = RunConfig.model_validate(data)
    scene = build_scene(cfg, bed.arrays, bed.spec)
    kept = KeepSeries("phi")
    sim = Simulation.over(scene, interval * intervals, interval, callbacks=[kept])
    started = time.perf_counter()
    sim.run()
    return np.asarray(kept.series["phi"], dtype=float), time.perf_counter() - started


def transport_start_ladder(config, bed, steps=START_STEPS, reference_step=START_REFERENCE_STEP,
                           horizon=START_HORIZON) -> list[Rung]:
    """phi over the first ``horizon`` (s) of ``config`` (a RunConfig) over ``bed`` (a
    StoredBed), from the bed at rest, at each step of ``steps`` (s): its error against
    the run at ``reference_step``, with phi and the reference as extras."""
    reference, _ = _coupled_phi(config, bed, reference_step, horizon, 1)
    rungs = []
    for dt in sorted(steps, reverse=True):
        phi, wall = _coupled_phi(config, bed, dt, horizon, 1)
        rungs.append(Rung(dt, wall, abs(float(phi[0] - reference[0])),
                          {"phi": float(phi[0]), "phi_reference": float(reference[0])}))
    return rungs


def transport_ladder(config, steps, bed) -> list[Rung]:
    """Mean phi of ``config`` (a RunConfig) over ``bed`` (a StoredBed) at each step; the
    error is against the finest step, its standard error is an extra. The output
    interval becomes the smallest multiple of the coarsest step at least the config's
    (every step must divide it), the duration a whole number of those intervals."""
    from bedsim.config.run_models import whole_multiple
    from bedsim.errors import BedsimError
    from bedsim.stats import summarise_transport

    ladder = sorted(steps, reverse=True)
    coarsest = ladder[0]
    interval = coarsest * math.ceil(config.run.output_interval / coarsest - 1e-9)
    if not all(whole_multiple(interval, dt) for dt in ladder):
        raise BedsimError(f"time steps {ladder}: each must divide the output interval {interval:g} s "
                          f"(a whole multiple of the coarsest step)")
    intervals = max(1, round(config.run.duration / interval))
    results = []
    for dt in ladder:
        phi, wall = _coupled_phi(config, bed, dt, interval, intervals)
        stats = summarise_transport(phi, interval * np.arange(1, intervals + 1), interval)
        results.append((dt, wall, stats))
    finest = results[-1][2]["phi_mean"]
    return [Rung(dt, wall, abs(stats["phi_mean"] - finest),
                 {"phi_mean": stats["phi_mean"], "phi_stderr": stats["phi_stderr"],
                  "equilibrium_start_s": stats["equilibrium_start_s"]})
            for dt, wall, stats in results]


def duration_ladder(phi: np.ndarray, output_interval: float, wall_time_s: float,
                    fractions=(0.125, 0.25, 0.5, 1.0)) -> list[dict]:
    """Standard error of phi from the first fraction of a run's series (after the
    run's own equilibrium start), against the simulated duration and the wall time it
    cost (pro rata). Returns one dict per fraction, with the fitted exponent of stderr
    against duration in the last (ideal: -0.5)."""
    from bedsim.stats import batch_means, equilibrium_start

    start = equilibrium_start(phi).index
    tail = phi[start:]
    rows = []
    for fraction in fractions:
        count = max(20, int(round(fraction * tail.size)))
        estimate = batch_means(tail[:count])
        duration = count * output_interval
        rows.append({"duration_s": duration, "wall_time_s": wall_time_s * (start + count) / phi.size,
                     "phi_mean": estimate.mean, "phi_stderr": estimate.stderr})
    rows[-1]["exponent"] = _duration_exponent(rows, "phi_stderr")
    return rows


def _duration_exponent(rows: list[dict], key: str) -> float:
    """The least-squares slope of log rows[key] against log duration (NaN where an
    error is 0 or not finite)."""
    x = np.log([r["duration_s"] for r in rows])
    with np.errstate(divide="ignore"):
        y = np.log([r[key] for r in rows])
    return float(np.polyfit(x, y, 1)[0]) if np.all(np.isfinite(y)) else math.nan


def replicate_duration_ladder(runs: list[tuple[np.ndarray, float]], fractions=(0.125, 0.25, 0.5, 1.0)) -> list[dict]:
    """The standard error of phi against simulated duration from replicate runs of one
    scene (e.g. over different beds), each given as (phi series, output interval (s)).

    For each fraction of the shortest equilibrium part, every run's mean over that much
    of its own equilibrium part (after its MSER-5 start); then their mean, the mean of
    the runs' own batch-means errors, and the standard error across the runs,
    std(ddof=1) / sqrt(n), which is what the replicates say the error is. The last row
    also holds the fitted exponents of both errors against duration (ideal: -0.5).
    """
    from bedsim.stats import batch_means, equilibrium_start, standard_error_of_mean

    if len(runs) < 2:
        raise ValueError("replicate_duration_ladder needs at least two runs")
    if len({interval for _, interval in runs}) != 1:
        raise ValueError("the replicate runs must share one output interval")
    tails = []
    for phi, interval in runs:
        start = equilibrium_start(phi).index
        tails.append((phi[start:], interval))
    shortest = min(tail.size for tail, _ in tails)
    rows = []
    for fraction in fractions:
        count = max(20, int(round(fraction * shortest)))
        means = [float(np.mean(tail[:count])) for tail, _ in tails]
        stderrs = [batch_means(tail[:count]).stderr for tail, _ in tails]
        rows.append({"duration_s": count * tails[0][1], "phi_mean": float(np.mean(means)),
                     "batch_stderr": float(np.mean(stderrs)),
                     "between_stderr": standard_error_of_mean(means)})
    for key in ("batch_stderr", "between_stderr"):
        rows[-1][f"{key}_exponent"] = _duration_exponent(rows, key)
    return rows
