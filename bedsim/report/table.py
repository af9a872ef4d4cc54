"""The Markdown report of a collected tau* series (``bedsim report``): the figure-10
table (phi, its error over replicate beds, the local log-log slope and the ratio of the
model's phi to every registered law at each tau*), where transport starts, the
high-stress slope, and the restitution and shelter-length sensitivities (figures 11-12).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from bedsim.report.series import (
    HIGH_STRESS_FROM,
    MATCH,
    PHI_FLOOR,
    Sensitivity,
    high_stress_slope,
    law_ratios,
    log_slopes,
    select_runs,
    sensitivity,
    series_points,
    transport_threshold,
)
from bedsim.textformat import markdown_table

__all__ = ["series_report"]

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


def _sensitivity_table(rows: list[Sensitivity], parameter: str, floor: float) -> str:
    """phi at each tau* for each value of ``parameter``, and their relative spread."""
    values = sorted({value for row in rows for value in row.phi})
    header = ["τ*", *(f"{parameter} = {v:g}" for v in values), "(max − min) / mean"]
    body = [[f"{row.tau_star:g}", *(_phi_text(row.phi[v]) for v in values), _spread_text(row, floor)]
            for row in rows]
    return markdown_table(header, body)


def series_report(series: xr.Dataset, *, restitution: float = 0.5, shelter_length: float = 8.0,
                  bed_seed: int, floor: float = PHI_FLOOR) -> str:
    """The Markdown report of ``series`` (the table ``bedsim collect`` writes).

    The figure-10 series is the runs at ``restitution`` and ``shelter_length`` over
    every bed; the sensitivities hold one of them and vary the other over the bed of
    ``bed_seed``. ``floor``: phi at or below which a run counts as no transport (1).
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
    runs = select_runs(series, restitution=restitution, shelter_length=shelter_length)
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
            lines += [f"### Sensitivity to {parameter} ({held}; bed seed {bed_seed})", "",
                      _sensitivity_table(rows, parameter, floor)]
    return "\n".join(lines)
