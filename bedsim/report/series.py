"""What a collected tau* series says: its points (replicates merged), where transport
starts, the slope of log phi against log tau*, the ratio to each transport law, and the
spread of phi over a swept parameter.

Pure functions of the table that ``bedsim collect`` writes (an xarray Dataset along
``run``); no plotting and no I/O. Everything is dimensionless.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from bedsim.laws import evaluate_laws

__all__ = ["SeriesPoint", "series_points", "select_runs", "transport_threshold", "log_slopes",
           "high_stress_slope", "law_ratios", "Sensitivity", "sensitivity", "PHI_FLOOR",
           "PAPER_LAWS", "HIGH_STRESS_FROM", "PARAMETERS", "MATCH"]

PHI_FLOOR = 1.0e-4
"""phi below which a run counts as no transport (1): about one 4 mm grain moving on and
on at 0.4 m/s over the paper's 0.2 m x 0.2 m bed."""

HIGH_STRESS_FROM = 0.3
"""The high-stress slope is fitted over the points at and above this tau* (1)."""

PAPER_LAWS = ("meyer_peter_mueller_1948", "einstein_brown_1950", "bagnold_1956", "yalin_1963")
"""The laws of the paper's figure 10 (keys of `bedsim.laws.TRANSPORT_LAWS`); Einstein's
is the Einstein-Brown fit to his bedload function."""

PARAMETERS = ("restitution", "shelter_length")
"""The run parameters a series may sweep beside tau* (columns of the collected table)."""

MATCH = 1e-9
"""Two parameter values closer than this are the same value (1)."""


@dataclass(frozen=True)
class SeriesPoint:
    """One tau* of a series: its runs' phi merged.

    tau_star: the Shields number (1); phi_mean: the mean of the runs' phi (1);
    phi_error: the standard error of that mean (1): across the replicate beds when
    there are two or more (``error_from`` "beds"), else the run's batch-means
    standard error (``error_from`` "batch means"); phi_runs: each run's phi, by bed seed.
    """

    tau_star: float
    phi_mean: float
    phi_error: float
    error_from: str
    phi_runs: dict[int, float]

    @property
    def replicates(self) -> int:
        """How many runs (beds) the point merges."""
        return len(self.phi_runs)


def select_runs(series: xr.Dataset, **values: float | Iterable[int] | None) -> np.ndarray:
    """The indices of the rows of ``series`` whose columns equal ``values`` (a value of
    None selects every row; ``bed_seed`` may be a collection of seeds)."""
    keep = np.ones(series.sizes["run"], dtype=bool)
    for name, value in values.items():
        if value is None:
            continue
        column = series[name].values
        if name == "bed_seed":
            seeds = {int(value)} if isinstance(value, (int, np.integer)) else {int(v) for v in value}
            keep &= np.isin(column, list(seeds))
        else:
            keep &= np.abs(column.astype(float) - float(value)) <= MATCH
    return np.flatnonzero(keep)


def series_points(series: xr.Dataset, *, restitution: float | None = None,
                  shelter_length: float | None = None,
                  bed_seeds: Iterable[int] | None = None) -> list[SeriesPoint]:
    """The points of ``series`` with the given restitution and shelter length (None:
    any) over the given bed seeds (None: all), one per tau*, in increasing tau*.

    Runs of one tau* over several beds are replicates: their mean and its standard
    error across beds make the point. A run whose phi is NaN (no equilibrium) is left out.
    """
    rows = select_runs(series, restitution=restitution, shelter_length=shelter_length,
                       bed_seed=bed_seeds)
    tau = series["tau_star"].values[rows]
    phi = series["phi_mean"].values[rows]
    stderr = series["phi_stderr"].values[rows]
    seeds = series["bed_seed"].values[rows]
    points = []
    for value in np.unique(np.round(tau, 12)):
        at = np.flatnonzero((np.abs(tau - value) <= MATCH) & np.isfinite(phi))
        if at.size == 0:
            continue
        runs = {int(seeds[k]): float(phi[k]) for k in at}
        if at.size >= 2:
            error = float(np.std(phi[at], ddof=1) / math.sqrt(at.size))
            source = "beds"
        else:
            error = float(stderr[at[0]]) if np.isfinite(stderr[at[0]]) else 0.0
            source = "batch means"
        points.append(SeriesPoint(float(value), float(np.mean(phi[at])), error, source, runs))
    return points


def transport_threshold(points: Sequence[SeriesPoint], floor: float = PHI_FLOOR) -> tuple[float | None, float | None]:
    """Where transport starts: (the highest tau* with phi <= floor, the lowest tau*
    above it with phi > floor from which every higher point also has phi > floor).

    Either end is None when the series does not reach it: (None, t) if every point
    transports, (t, None) if none does beyond t.
    """
    tau = [p.tau_star for p in points]
    moving = [p.phi_mean > floor for p in points]
    start = len(points)
    while start > 0 and moving[start - 1]:
        start -= 1
    below = tau[start - 1] if start > 0 else None
    above = tau[start] if start < len(points) else None
    return below, above


def log_slopes(points: Sequence[SeriesPoint], floor: float = PHI_FLOOR) -> list[tuple[float, float, float]]:
    """The local slope d log phi / d log tau* between neighbouring points that both
    transport (phi > floor): (tau* from, tau* to, slope) each."""
    moving = [p for p in points if p.phi_mean > floor]
    return [(a.tau_star, b.tau_star, math.log(b.phi_mean / a.phi_mean) / math.log(b.tau_star / a.tau_star))
            for a, b in zip(moving, moving[1:])]


def high_stress_slope(points: Sequence[SeriesPoint], tau_from: float = HIGH_STRESS_FROM,
                      floor: float = PHI_FLOOR) -> tuple[float, int]:
    """The least-squares slope of log phi against log tau* over the points with tau* >=
    tau_from that transport, and how many points it used; (NaN, n) with fewer than two."""
    chosen = [p for p in points if p.tau_star >= tau_from - MATCH and p.phi_mean > floor]
    if len(chosen) < 2:
        return math.nan, len(chosen)
    x = np.log([p.tau_star for p in chosen])
    y = np.log([p.phi_mean for p in chosen])
    return float(np.polyfit(x, y, 1)[0]), len(chosen)


def law_ratios(points: Sequence[SeriesPoint], names: Iterable[str] | None = None) -> dict[str, np.ndarray]:
    """The model's phi over each law's phi at each point's tau*, by law key (all
    registered laws by default); inf where a law gives 0 and the model does not, NaN
    where both give 0."""
    tau = np.array([p.tau_star for p in points])
    phi = np.array([p.phi_mean for p in points])
    ratios = {}
    for name, law in evaluate_laws(tau, names).items():
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios[name] = phi / law
    return ratios


@dataclass(frozen=True)
class Sensitivity:
    """phi at one tau* for each value of a swept parameter, over one bed.

    tau_star (1); phi: phi by parameter value (1); spread: (max - min) / mean of those
    phi (1), NaN when their mean is 0.
    """

    tau_star: float
    phi: dict[float, float]
    spread: float


def sensitivity(series: xr.Dataset, parameter: str, base: dict[str, float], bed_seed: int) -> list[Sensitivity]:
    """phi against each value of ``parameter`` (a name in `PARAMETERS`) at every tau*
    where every value was run, over the bed of ``bed_seed``, the other parameters held
    at ``base`` (e.g. {"shelter_length": 8.0} for the restitution figure)."""
    if parameter not in PARAMETERS:
        raise ValueError(f"parameter must be one of {', '.join(PARAMETERS)}, not {parameter!r}")
    rows = select_runs(series, bed_seed=bed_seed, **base)
    values = np.unique(np.round(series[parameter].values[rows].astype(float), 9))
    by_tau: dict[float, dict[float, float]] = {}
    for k in rows:
        phi = float(series["phi_mean"].values[k])
        if math.isfinite(phi):
            tau = round(float(series["tau_star"].values[k]), 12)
            by_tau.setdefault(tau, {})[round(float(series[parameter].values[k]), 9)] = phi
    result = []
    for tau in sorted(by_tau):
        phi = by_tau[tau]
        if len(phi) < values.size or values.size < 2:
            continue
        ordered = {value: phi[value] for value in sorted(phi)}
        mean = float(np.mean(list(ordered.values())))
        spread = (max(ordered.values()) - min(ordered.values())) / mean if mean > 0 else math.nan
        result.append(Sensitivity(tau, ordered, spread))
    return result
