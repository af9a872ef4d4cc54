"""The Markdown report of a collected tau* series (``bedsim report``): the figure-10
table (phi, its error over replicate beds, the local log-log slope and the ratio of the
model's phi to every registered law at each tau*), where transport starts, the
high-stress slope, the restitution and shelter-length sensitivities (figures 11-12),
and the step study where the series holds runs at several time steps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import xarray as xr

from bedsim.report.series import (
    HIGH_STRESS_FROM,
    MATCH,
    PHI_FLOOR,
    Sensitivity,
    StepRung,
    high_stress_slope,
    law_ratios,
    log_slopes,
    main_step,
    select_runs,
    sensitivity,
    series_points,
    step_study,
    transport_threshold,
)
from bedsim.stats import student_t_quantile
from bedsim.textformat import markdown_table

__all__ = ["series_report", "step_section", "STEP_CONFIDENCE"]

STEP_CONFIDENCE = 0.95
"""Confidence of the interval given for the step's change of phi over the paired beds."""

SHORT_NAMES = {
    "meyer_peter_mueller_1948": "MPM",
    "einstein_brown_1950": "Einstein-Brown",
    "einstein_1950_probabilistic": "Einstein prob.",
    "bagnold_1956": "Bagnold",
    "yalin_1963": "Yalin",
    "wong_parker_2006": "W&P",
    "wong_parker_2006_alternative": "W&P 3/2",
    "fernandez_luque_van_beek_1976": "FL&vB",
    "nielsen_1992": "Nielsen",
    "camenen_larson_2005": "C&L",
}
"""Column heads of the law ratios (any law missing here is headed by its key)."""


def _ratio_text(ratio: float) -> str:
    """A model/law ratio: 3 significant digits; "law 0" where the law gives none."""
    if math.isnan(ratio):
        return "–"
    if math.isinf(ratio):
        return "law 0"
    return f"{ratio:.3g}"


def _phi_text(phi: float) -> str:
    return "0" if phi == 0 else f"{phi:.4g}"


def _spread_text(row: Sensitivity, floor: float) -> str:
    """The relative spread of a sensitivity row; none where no value transports."""
    if max(row.phi.values()) <= floor:
        return f"– (φ ≤ {floor:g} for all)"
    return "–" if math.isnan(row.spread) else f"{100 * row.spread:.0f} %"


def _ratio_of(row: Sensitivity, floor: float) -> str:
    """max / min of a sensitivity row's phi; none where no value transports."""
    if max(row.phi.values()) <= floor or math.isnan(row.ratio):
        return "–"
    return "∞" if math.isinf(row.ratio) else f"{row.ratio:.2g}"


def _phi_with_error(row: Sensitivity, value: float) -> str:
    """A value's phi, with its standard error across the beds where there are several."""
    error = row.errors.get(value, math.nan)
    text = _phi_text(row.phi[value])
    return text if math.isnan(error) else f"{text} ± {error:.2g}"


def _sensitivity_table(rows: list[Sensitivity], parameter: str, floor: float) -> str:
    """phi at each tau* for each value of ``parameter`` (± the standard error across the
    beds, where several), their relative spread and their max / min."""
    values = sorted({value for row in rows for value in row.phi})
    several = any(len(row.beds) > 1 for row in rows)
    header = ["τ*", *(f"{parameter} = {v:g}" for v in values), "(max − min) / mean", "max / min",
              *(["beds"] if several else [])]
    body = [[f"{row.tau_star:g}", *(_phi_with_error(row, v) for v in values), _spread_text(row, floor),
             _ratio_of(row, floor), *([str(len(row.beds))] if several else [])]
            for row in rows]
    return markdown_table(header, body)


def _signed(value: float, error: float) -> str:
    """A signed change with its error, to 2 significant digits of the error."""
    return f"{value:+.4f} ± {error:.4f}" if math.isfinite(error) else f"{value:+.4f}"


def _step_table(rungs: list[StepRung]) -> str:
    """One row per tau* and step: phi over the beds, its change against the smallest
    step (mean and by bed), the observed order and the wall time of a run."""
    header = ["τ*", "step (ms)", "φ", "± (beds)", "φ − φ(finest step)", "by bed seed", "observed order",
              "wall per run (s, mean)"]
    body = []
    for rung in rungs:
        finest = rung.reference
        body.append([
            f"{rung.tau_star:g}", f"{1e3 * rung.time_step:g}", f"{rung.phi_mean:.4f}",
            f"{rung.phi_error:.4f} ({len(rung.phi_runs)})",
            "(reference)" if finest else _signed(rung.change_mean, rung.change_error),
            "" if finest else ", ".join(f"{seed}: {v:+.4f}" for seed, v in rung.change.items()),
            "–" if math.isnan(rung.order) else f"{rung.order:.2f}", f"{rung.wall_time_s:.0f}",
        ])
    return markdown_table(header, body)


def step_section(series: xr.Dataset, *, restitution: float | None = None,
                 shelter_length: float | None = None) -> str | None:
    """The step study of ``series`` as a Markdown section (``report.series.step_study``):
    its table and, at each tau*, the main step's change against the finest set beside
    the error of phi's mean across beds and one run's statistical error (the spread
    of phi between beds) at the main step, with the change's 95 % interval (Student's t
    over the paired beds) against that error. None when no tau* was run at two steps."""
    rungs = step_study(series, restitution=restitution, shelter_length=shelter_length)
    if not rungs:
        return None
    rows = main_step(series, select_runs(series, restitution=restitution, shelter_length=shelter_length))
    main = float(series["time_step"].values[rows[0]])
    lines = ["### φ against the time step (each bed against its own run at the smallest step)", "",
             "φ − φ(finest step) is paired: each bed's φ at the step minus its φ at the smallest "
             "step, then the mean and its standard error across the beds. The observed order "
             "comes from the differences of φ between successive steps.", "",
             _step_table(rungs)]
    for rung in rungs:
        if abs(rung.time_step - main) <= MATCH * main and not rung.reference:
            moved = (f"- At τ* = {rung.tau_star:g} the {1e3 * main:g} ms step moves φ by "
                     f"{_signed(rung.change_mean, rung.change_error)} against the smallest step")
            if math.isfinite(rung.phi_error) and rung.phi_error > 0:
                moved += (f": {abs(rung.change_mean) / rung.phi_error:.2f} of the error of φ's mean over "
                          f"its {len(rung.phi_runs)} beds at {1e3 * main:g} ms ({rung.phi_error:.4f}), "
                          f"{abs(rung.change_mean) / rung.phi_spread:.2f} of one run's statistical error "
                          f"(the spread of φ between beds, {rung.phi_spread:.4f})")
                if len(rung.change) >= 2 and math.isfinite(rung.change_error):
                    half = student_t_quantile(STEP_CONFIDENCE, len(rung.change) - 1) * rung.change_error
                    low, high = rung.change_mean - half, rung.change_mean + half
                    moved += (f"; its {100 * STEP_CONFIDENCE:g} % interval (Student's t, {len(rung.change) - 1} "
                              f"degrees of freedom) is {low:+.4f} to {high:+.4f}, up to "
                              f"{max(abs(low), abs(high)) / rung.phi_spread:.2f} of one run's statistical error")
            lines.append(moved + ".")
    lines.append("")
    return "\n".join(lines)


def series_report(series: xr.Dataset, *, restitution: float = 0.5, shelter_length: float = 8.0,
                  bed_seed: int | Sequence[int], floor: float = PHI_FLOOR) -> str:
    """The Markdown report of ``series`` (the table ``bedsim collect`` writes).

    The figure-10 series is the runs at ``restitution`` and ``shelter_length`` over
    every bed; the sensitivities hold one of them and vary the other over the bed of
    ``bed_seed`` (or the mean over the beds of several seeds). ``floor``: phi at or
    below which a run counts as no transport (1).
    """
    points = series_points(series, restitution=restitution, shelter_length=shelter_length)
    if not points:
        raise ValueError(f"the series holds no run with restitution {restitution:g} and shelter "
                         f"length {shelter_length:g}")
    ratios = law_ratios(points)
    slopes = {b: s for _, b, s in log_slopes(points, floor)}
    stress = series["shear_stress"].values
    tau_all = series["tau_star"].values
    header = ["τ*", "τ0 (Pa)", "φ", "± (beds)", *(SHORT_NAMES.get(k, k) for k in ratios), "local slope"]
    body = []
    for k, point in enumerate(points):
        at = np.flatnonzero(np.abs(tau_all - point.tau_star) <= MATCH)
        body.append([
            f"{point.tau_star:g}", f"{float(stress[at[0]]):.3g}", _phi_text(point.phi_mean),
            f"{point.phi_error:.2g} ({point.replicates})",
            *(_ratio_text(float(ratios[name][k])) for name in ratios),
            f"{slopes[point.tau_star]:.2f}" if point.tau_star in slopes else "",
        ])
    below, above = transport_threshold(points, floor)
    first_moving = next((p.tau_star for p in points if p.phi_mean > 0), None)
    slope, used = high_stress_slope(points, HIGH_STRESS_FROM, floor)
    seeds = sorted({seed for p in points for seed in p.phi_runs})
    runs = main_step(series, select_runs(series, restitution=restitution, shelter_length=shelter_length))
    wall = float(np.nansum(series["wall_time_s"].values[runs]))
    lines = [
        f"### φ against τ* (R_n = {restitution:g}, ℓ = {shelter_length:g} d; "
        f"{len(points)} values of τ*, {len(seeds)} beds: seeds {', '.join(map(str, seeds))})",
        "",
        "φ is the mean over the beds of each run's mean over its equilibrium part; ± is the "
        "standard error of that mean across the beds (the batch-means error of the one run "
        "where a point has one bed). The law columns are the model's φ over the law's φ "
        "(\"law 0\": the law gives no transport there). The local slope is "
        "d log φ / d log τ* from the previous point.",
        "",
        markdown_table(header, body),
        f"- Transport starts between τ* = {below if below is not None else '(below the series)'} "
        f"(φ ≤ {floor:g}) and τ* = {above if above is not None else '(above the series)'} "
        f"(φ > {floor:g} there and above); the first τ* with any transport at all is "
        f"{first_moving if first_moving is not None else '(none)'}.",
        f"- The least-squares slope of log φ against log τ* over τ* ≥ {HIGH_STRESS_FROM:g} "
        f"({used} points) is {slope:.2f}.",
        f"- The {len(runs)} runs took {wall / 60:.1f} min of wall time in all (one core each).",
        "",
    ]
    for parameter, base in (("restitution", {"shelter_length": shelter_length}),
                            ("shelter_length", {"restitution": restitution})):
        rows = sensitivity(series, parameter, base, bed_seed)
        if rows:
            held = ", ".join(f"{k} = {v:g}" for k, v in base.items())
            seeds = sorted({bed for row in rows for bed in row.beds})
            beds = f"bed seed {seeds[0]}" if len(seeds) == 1 else f"mean of beds {', '.join(map(str, seeds))}"
            lines += [f"### Sensitivity to {parameter} ({held}; {beds})", "",
                      _sensitivity_table(rows, parameter, floor)]
    steps = step_section(series, restitution=restitution, shelter_length=shelter_length)
    if steps is not None:
        lines += ["", steps]
    return "\n".join(lines)
