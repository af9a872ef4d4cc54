"""The transport report: the moving grains' speed and number against tau*, beside flume data.

Transport runs with the default physics over one small bed of paper grains
(TRANSPORT_BED), one run of DURATION seconds at each Shields stress of TAU_STARS. Each
run goes through the Simulation of every run (``bedsim.run.simulation``), one record
every output interval, and its figures are means over the equilibrium part of phi (MSER-5, ``bedsim.stats``):

- the mean streamwise velocity of the moving grains V, weighted by how many move in
  each interval, as V / sqrt(R g d50);
- the areal number density of moving grains n (1/m^2), as n d50^2;
- phi, U_s and the share of tau_0 carried by the moving grains' drag.

What is set beside them, as a report without a verdict (the small bed's statistics and
the model's own onset make a pass/fail on one bed meaningless):

- V against Sklar & Dietrich's (2004) hop velocity law at the transport stage
  tau*/tau*c - 1, with tau*c the paper's onset 0.07. Their grains saltated; bedsim's
  moving grains include those rolling and those rocking in their pockets before they
  deposit, so bedsim's mean is expected below a saltation velocity. Flume measurements
  of uniform gravel (Fernandez Luque & van Beek 1976; Lajeunesse et al. 2010) found the
  mean velocity of the moving grains rising linearly with the shear velocity u* from a
  threshold, that is with sqrt(tau*) in V / sqrt(R g d): the report gives the
  least-squares line of V / sqrt(R g d50) on sqrt(tau*), its slope and the tau* where it
  gives V = 0;
- n d50^2 against tau* - tau*c: Lajeunesse, Malverti & Charru (2010) measured with
  uniform gravel in a turbulent flume that the areal density of moving grains rises in
  proportion to the excess Shields stress. The report gives the least-squares line
  through bedsim's points (its slope and where it crosses n = 0, the onset it implies)
  and how far the points lie from it.

The coefficients of the flume fits are not reproduced here: the report compares the
form (a straight line and the onset it implies), docs/physics-checks.md says why.

Invariants the test suite holds at a tiny size: every figure finite, and more grains
moving at the higher stress.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from bedsim.codes import STANDARD_GRAVITY
from bedsim.physics_checks.references import HEALD_2004_ONSET, SKLAR_DIETRICH_VELOCITY
from bedsim.physics_checks.rows import Comparison, reported
from bedsim.physics_checks.scenes import settled_bed

__all__ = ["TRANSPORT_BED", "TAU_STARS", "DURATION", "transport_run", "transport_rows", "fitted_line"]

TRANSPORT_BED = {"depth": 0.025, "length_x": 0.06, "length_y": 0.06, "seed": 1, "settling": {"batch_size": 200}}
"""A 60 x 60 mm bed, 25 mm deep (about 1,000 paper grains of 2-8 mm), the first bed of
the transport regression test (tests/test_physics_regression.py)."""
TAU_STARS = (0.1, 0.15, 0.2, 0.3, 0.45, 0.6)
"""The Shields stresses of the runs (1)."""
DURATION = 20.0
"""Simulated time of each run (s)."""


def transport_run(tau_star: float, bed=None, *, duration: float = DURATION, seed: int = 0) -> dict[str, float]:
    """One transport run at ``tau_star`` over ``bed`` ((arrays, spec); default
    TRANSPORT_BED) for ``duration`` s; its equilibrium means: "velocity" V (m/s),
    "density" n (1/m^2), "phi" (1), "layer_velocity" U_s (m/s), "mobile_share" of tau_0
    (1), "start" of the equilibrium (s), and "d50" (m), "relative_density" (1)."""
    from bedsim.config.run_models import RunConfig
    from bedsim.run.scene import build_scene
    from bedsim.run.simulation import Callback, Simulation
    from bedsim.stats import summarise_transport

    arrays, spec = bed or settled_bed(TRANSPORT_BED)
    config = RunConfig.model_validate({"bed": spec.model_dump(), "flow": {"tau_star": tau_star},
                                       "run": {"duration": duration, "output_interval": 0.05, "seed": seed}})
    scene = build_scene(config, arrays, spec)
    records = []

    class Keep(Callback):
        def interval(self, sim, record):
            records.append(record)

    sim = Simulation.over(scene, duration, config.run.output_interval, callbacks=[Keep()])
    interval = sim.interval_steps * scene.physics.time_step
    sim.run()
    phi = np.array([r["phi"] for r in records])
    times = interval * np.arange(1, phi.size + 1)
    start = summarise_transport(phi, times, interval)["equilibrium_start_index"]
    kept = records[start:]
    moving = np.array([r["n_mobile"] for r in kept])
    speed = np.nan_to_num(np.array([r["mobile_velocity_x"] for r in kept]))
    area = scene.flow.area
    return {
        "velocity": float(np.sum(moving * speed) / np.sum(moving)) if moving.sum() > 0 else math.nan,
        "density": float(np.mean(moving) / area),
        "phi": float(np.mean(phi[start:])),
        "layer_velocity": float(np.mean([r["layer_velocity"] for r in kept])),
        "mobile_share": float(np.mean([r["tau_drag_mobile"] for r in kept]) / scene.applied_stress),
        "start": float(start * interval),
        "d50": scene.d50,
        "relative_density": scene.grain_density / scene.flow.fluid_density,
    }


def fitted_line(x, y) -> tuple[float, float, float]:
    """The least-squares line y = slope (x - x0) through the points: (slope, x0, rms
    distance of the points from it, in y); NaN with fewer than two points."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 2:
        return math.nan, math.nan, math.nan
    slope, intercept = np.polyfit(x, y, 1)
    residual = y - (slope * x + intercept)
    return float(slope), float(-intercept / slope) if slope else math.nan, float(np.sqrt(np.mean(residual**2)))


def transport_rows(tau_stars=TAU_STARS, bed=None, *, duration: float = DURATION) -> Iterator[Comparison]:
    """The transport report's rows, yielded as each run of ``tau_stars`` ends, then the
    lines through the densities and the velocities."""
    densities, velocities = [], []
    a, b = SKLAR_DIETRICH_VELOCITY
    tau_c = HEALD_2004_ONSET
    velocity_source = f"Sklar & Dietrich (2004) hop velocity, tau*c = {tau_c:g}"
    for tau_star in tau_stars:
        run = transport_run(tau_star, bed, duration=duration)
        d50 = run["d50"]
        scale = math.sqrt((run["relative_density"] - 1.0) * STANDARD_GRAVITY * d50)
        case = f"tau* = {tau_star:g}"
        stage = tau_star / tau_c - 1.0
        densities.append(run["density"] * d50**2)
        velocities.append(run["velocity"] / scale)
        yield reported("transport", case, "moving grains' velocity / sqrt(R g d50) (1)", velocities[-1],
                       a * stage**b if stage > 0 else math.nan, velocity_source)
        yield reported("transport", case, "moving grains per area x d50^2 (1)", densities[-1], math.nan,
                       "Lajeunesse et al. (2010): rises as tau* - tau*c (line below)")
        yield reported("transport", case, "phi (1)", run["phi"], math.nan, "-")
        yield reported("transport", case, "U_s (m/s)", run["layer_velocity"], math.nan, "-")
        yield reported("transport", case, "share of tau_0 on moving grains (1)", run["mobile_share"],
                       math.nan, "-")
    span = f"tau* {min(tau_stars):g}-{max(tau_stars):g}"
    slope, onset, spread = fitted_line(tau_stars, densities)
    yield reported("transport", span, "slope of n d50^2 on tau* (1)", slope, math.nan,
                   "Lajeunesse et al. (2010): linear in tau* - tau*c")
    yield reported("transport", span, "tau* where that line gives n = 0 (1)", onset, tau_c,
                   "Heald et al. (2004): onset near 0.07")
    yield reported("transport", span, "rms distance of n d50^2 from the line (1)", spread, math.nan, "-")
    slope, onset, spread = fitted_line(np.sqrt(tau_stars), velocities)
    yield reported("transport", span, "slope of V / sqrt(R g d50) on sqrt(tau*) (1)", slope, math.nan,
                   "Fernandez Luque & van Beek (1976), Lajeunesse et al. (2010): linear in u*")
    yield reported("transport", span, "tau* where that line gives V = 0 (1)",
                   onset**2 if onset > 0 else math.nan, tau_c, "Heald et al. (2004): onset near 0.07")
    yield reported("transport", span, "rms distance of V / sqrt(R g d50) from the line (1)", spread, math.nan, "-")
