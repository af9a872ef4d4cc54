"""``bedsim check stability``: stiff and extreme scenes, each checked for failure.

Every case settles its own small bed (or shares the base one), runs a short stretch of
its scene, and checks at every output interval and at the end that:

- every position, velocity, exposure and U_s is finite;
- no two grains overlap by more than 0.1 % of the smaller diameter, and no grain is
  below the plane (an event-driven step cannot tunnel, so an overlap or a grain below
  the plane is how tunnelling would show);
- no grain is lost: every grain is in play, inside the periodic box, static or listed
  as moving, and the counts add up;
- no collision gained kinetic energy (the engine's energy audit counts any that does,
  counter ``energy_gains``);
- U_s stays finite, non-negative and below RUNAWAY_FACTOR times the larger of u* and
  the bed's own static balance velocity (no runaway). The scale is the bed's: where
  long wakes shelter nearly every static grain, the few exposed ones carry tau_0 only
  at a U_s far above 100 u* (the model's answer, which differs from bed to bed by
  an order of magnitude), and a runaway of the layer's update would grow without
  bound from there;
- the streamwise momentum budget of the moving grains closes to round-off.

The engine never sub-steps: the drag update is exponential and the layer update
linearly implicit, both stable for any step, so no case needs smaller steps. What it
does choose is the plastic and rest speed: at a step above 2 ms it raises the config's
to 3 g' dt, a few steps of free fall (``engine.state.make_physics``), and the report
says so for the case. Halted grains (a train of more than 1000 contacts in one step) and
jammed groups brought to rest are reported, not failed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bedsim.engine.bed_checks import overlapping_pairs
from bedsim.engine.cells import Geometry
from bedsim.run.simulation import Callback

__all__ = ["CASES", "StabilityCase", "CaseResult", "run_case", "check_stability", "OVERLAP_LIMIT"]

OVERLAP_LIMIT = 1e-3
"""Largest overlap allowed, relative to the smaller diameter of the pair (1)."""
RUNAWAY_FACTOR = 10.0
"""U_s above this many times its scale, the larger of the friction velocity
sqrt(tau_0 / rho_f) and the static bed's balance velocity, is a runaway (1)."""
BUDGET_TOLERANCE = 1e-9
"""Largest momentum-budget residual relative to the drag supply (1)."""

BASE_BED = {"grain_count": 600, "length_x": 0.03, "length_y": 0.03, "settling": {"batch_size": 100}}
"""The small bed most cases share: 600 paper grains (2-8 mm) in a 30 mm box."""


@dataclass(frozen=True)
class StabilityCase:
    """One scene: the bed it stands on, the run spec tables, and how long it runs."""

    name: str
    what: str
    bed: dict[str, Any] = field(default_factory=lambda: dict(BASE_BED))
    run: dict[str, Any] = field(default_factory=dict)
    duration: float = 0.5  # simulated (s)


def _grains(d, density=2650.0):
    return {"d_min": d, "d_max": d, "d50": d, "sigma_g": 1.0, "density": density}


CASES = (
    StabilityCase("baseline", "the small bed at tau* = 0.23", run={"flow": {"tau_star": 0.23}}),
    StabilityCase(
        "fine sand", "d = 0.2 mm: drag relaxes in about 7 ms, under the 10 ms step",
        bed={"grain_count": 600, "length_x": 0.0024, "length_y": 0.0024, "grains": _grains(0.0002),
             "settling": {"batch_size": 100}},
        run={"flow": {"tau_star": 0.3}, "run": {"time_step": 0.01, "output_interval": 0.05}}),
    StabilityCase(
        "light grains", "rho_s = 1050 kg m-3 (s = 1.05)",
        bed={**BASE_BED, "grain_count": 300, "grains": {"density": 1050.0}}, run={"flow": {"tau_star": 0.3}}),
    StabilityCase("Rn = 0", "perfectly plastic collisions",
                  run={"flow": {"tau_star": 0.23}, "collisions": {"restitution": 0.0}}),
    StabilityCase("Rn = 1", "elastic collisions",
                  run={"flow": {"tau_star": 0.23}, "collisions": {"restitution": 1.0}}),
    StabilityCase("tau* = 1.5", "far above threshold", run={"flow": {"tau_star": 1.5}}),
    StabilityCase("no shelter", "shelter length 0",
                  run={"flow": {"tau_star": 0.23}, "shelter": {"length": 0.0}}),
    StabilityCase("long wakes", "shelter length 32 d (wakes longer than the box)",
                  run={"flow": {"tau_star": 0.23}, "shelter": {"length": 32.0}}),
    StabilityCase("single grain", "one 4 mm grain saltating at U_s = 0.8 m/s",
                  run={"scene": {"kind": "saltation", "layer_velocity": 0.8, "grain_diameters": [0.004]}},
                  duration=2.0),
    StabilityCase(
        "one grain deep", "a bed of one layer of 4 mm grains on the plane",
        bed={"grain_count": 50, "length_x": 0.03, "length_y": 0.03, "grains": _grains(0.004),
             "settling": {"batch_size": 50}},
        run={"flow": {"tau_star": 0.3}}),
    StabilityCase("largest step", "run.time_step = 0.01 s, the largest allowed",
                  run={"flow": {"tau_star": 0.23}, "run": {"time_step": 0.01, "output_interval": 0.05}}),
    StabilityCase(
        "collapsed layer", "h_s floor 0.1 mm and U_s(0) = 0: the stiffest layer",
        run={"flow": {"tau_star": 0.23, "layer_thickness_floor": 1e-4, "initial_layer_velocity": 0.0}}),
)


@dataclass
class CaseResult:
    """What one case measured, and what failed (empty: it passed)."""

    name: str
    what: str
    failures: list[str]
    wall_time_s: float
    figures: dict[str, float]

    @property
    def passed(self) -> bool:
        """True when no check failed."""
        return not self.failures


def _config(case: StabilityCase):
    """The RunConfig of a case."""
    from bedsim.config.run_models import RunConfig

    tables = {key: dict(value) for key, value in case.run.items()}
    run = {"output_interval": 0.05, **tables.pop("run", {})}
    run["duration"] = case.duration
    return RunConfig.model_validate({"bed": case.bed, "run": run, **tables})


def _check_state(scene, failures: list[str], where: str) -> float:
    """Append what is wrong with the engine state to ``failures``; returns the largest
    relative overlap."""
    g, f = scene.grains, scene.flow
    n = g.diameter.size
    if not (np.all(np.isfinite(g.pos)) and np.all(np.isfinite(g.vel)) and np.all(np.isfinite(g.exposure))):
        failures.append(f"{where}: NaN or Inf in positions, velocities or exposures")
        return math.inf
    lx, ly = g.geometry[Geometry.LX], g.geometry[Geometry.LY]
    if not g.in_play.all():
        failures.append(f"{where}: a grain left play")
    if np.any(g.pos[:, 0] < 0) or np.any(g.pos[:, 0] > lx) or np.any(g.pos[:, 1] < 0) or np.any(g.pos[:, 1] > ly):
        failures.append(f"{where}: a grain left the periodic box")
    if np.any(g.pos[:, 2] < -1e-9):
        failures.append(f"{where}: a grain went through the plane z = 0")
    listed = g.mobile[: g.n_mobile[0]]
    if np.unique(listed).size != listed.size or np.count_nonzero(g.state == 1) != listed.size \
            or np.count_nonzero(g.state == 0) + listed.size != n:
        failures.append(f"{where}: the grain count does not add up")
    pairs, overlap = overlapping_pairs(g.pos, g.diameter, lx, ly)
    worst = 0.0
    if len(pairs):
        smaller = np.minimum(g.diameter[pairs[:, 0]], g.diameter[pairs[:, 1]])
        worst = float(np.max(overlap / smaller))
        if worst > OVERLAP_LIMIT:
            failures.append(f"{where}: overlap {worst:.2e} of the smaller diameter (limit {OVERLAP_LIMIT:g})")
    u = g.layer_velocity[0]
    if scene.features.coupled_flow is not None:
        scale = max(math.sqrt(f.applied_stress / f.fluid_density), scene.equilibrium_layer_velocity)
        if not math.isfinite(u) or u < 0.0 or u > RUNAWAY_FACTOR * scale:
            failures.append(f"{where}: U_s = {float(u):.4g} m/s runs away or is negative "
                            f"(limit {RUNAWAY_FACTOR:g} x {scale:.4g} m/s)")
    return worst


class _StateChecks(Callback):
    """``_check_state`` at t = 0 and after every interval, the largest overlap in
    ``worst``; stops the simulation at the first failure."""

    def __init__(self, scene, output_interval: float, failures: list[str]):
        self.scene = scene
        self.output_interval = output_interval
        self.failures = failures
        self.worst = _check_state(scene, failures, "t = 0")

    def interval(self, sim, record) -> None:
        """Check the state at the end of the interval."""
        where = f"t = {sim.intervals_done * self.output_interval:g} s"
        self.worst = max(self.worst, _check_state(self.scene, self.failures, where))
        if self.failures:
            sim.stop()


_BEDS: dict[str, Any] = {}
"""Beds settled in this process, by their normalised spec: cases on the same bed share it."""


def run_case(case: StabilityCase) -> CaseResult:
    """Settle the case's bed, run its scene, check it; returns the result."""
    from bedsim.bed.settle import settle_bed
    from bedsim.config.io import normalised_toml
    from bedsim.config.models import SettleConfig
    from bedsim.engine.state import Counter, counters_dict
    from bedsim.run.diagnostics import Tallies, collision_count, entrainment_count, momentum_budget
    from bedsim.run.scene import build_scene
    from bedsim.run.simulation import Simulation

    started = time.perf_counter()
    config = _config(case)
    settle = config.settle_config()
    assert settle is not None
    key = normalised_toml(settle)
    if key not in _BEDS:
        _BEDS[key] = settle_bed(SettleConfig.model_validate(settle.model_dump()))[0]
    scene = build_scene(config, _BEDS[key], settle.bed)
    g, p = scene.grains, scene.physics
    failures: list[str] = []
    checks = _StateChecks(scene, config.run.output_interval, failures)
    start = Tallies.of(scene)
    Simulation.over(scene, config.run.duration, config.run.output_interval, callbacks=[checks]).run()
    budget = momentum_budget(start, Tallies.of(scene))
    supply, residual = budget["supply"], budget["residual"]
    if abs(residual) > BUDGET_TOLERANCE * max(abs(supply), 1e-300):
        failures.append(f"momentum budget residual {residual:.3e} kg m/s against a supply of {supply:.3e}")
    counts = counters_dict(g)
    if g.counters[Counter.ENERGY_GAINS]:
        failures.append(f"{counts['energy_gains']} collisions gained kinetic energy")
    figures = {
        "grains": float(g.diameter.size),
        "tau_star": scene.tau_star,
        "moving_at_end": float(g.n_mobile[0]),
        "max_overlap": checks.worst,
        "layer_velocity": float(g.layer_velocity[0]),
        "collisions": float(collision_count(g.counters)),
        "entrainments": float(entrainment_count(g.counters)),
        "halted": float(counts["event_cap_hits"]),
        "jammed_deposits": float(counts["jammed_deposits"]),
        "time_step": p.time_step,
        "rest_speed": p.plastic_speed,
        "rest_speed_raised": float(scene.rest_speed_raised),
    }
    return CaseResult(case.name, case.what, failures, time.perf_counter() - started, figures)


def check_stability(names: list[str] | None = None) -> list[CaseResult]:
    """Run every case (or those named); returns their results."""
    chosen = [case for case in CASES if names is None or case.name in names]
    return [run_case(case) for case in chosen]
