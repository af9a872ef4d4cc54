"""What a collected tau* series says: its points (replicates merged), where transport
starts, the slope of log phi against log tau*, the ratio to each transport law, the
spread of phi over a swept parameter, and how phi moves with the time step.

A series may hold runs at several time steps (a step study beside the figure-10 runs):
the points and sensitivities take the runs at its main step, the step most of the
selected runs share, and ``step_study`` compares the steps.

Pure functions of the table that ``bedsim collect`` writes (an xarray Dataset along
``run``); no plotting and no I/O. Everything is dimensionless.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import xarray as xr

from bedsim.laws import evaluate_laws
from bedsim.stats import standard_error_of_mean

__all__ = ["SeriesPoint", "series_points", "select_runs", "transport_threshold", "log_slopes",
           "high_stress_slope", "law_ratios", "Sensitivity", "sensitivity", "sensitivity_lines", "PHI_FLOOR",
           "PAPER_LAWS", "HIGH_STRESS_FROM", "PARAMETERS", "MATCH", "main_step", "StepRung",
           "step_study"]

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


def _mean_and_error(values: Sequence[float]) -> tuple[float, float]:
    """The mean of ``values`` and its standard error (NaN for fewer than two)."""
    return float(np.mean(np.asarray(values, dtype=float))), standard_error_of_mean(values)


def main_step(series: xr.Dataset, rows: np.ndarray) -> np.ndarray:
    """Of the rows ``rows`` of ``series``, those at its main time step: the step most of
    them share (the smallest of equally common ones). All of them where the table has
    no time_step column (a series collected before it had one: a single step)."""
    if "time_step" not in series or rows.size == 0:
        return rows
    steps = np.round(series["time_step"].values[rows].astype(float), 12)
    values, counts = np.unique(steps, return_counts=True)
    return rows[np.abs(steps - values[np.argmax(counts)]) <= MATCH * values[np.argmax(counts)]]


def series_points(series: xr.Dataset, *, restitution: float | None = None,
                  shelter_length: float | None = None,
                  bed_seeds: Iterable[int] | None = None) -> list[SeriesPoint]:
    """The points of ``series`` with the given restitution and shelter length (None:
    any) over the given bed seeds (None: all), at the main time step of those runs
    (``main_step``), one per tau*, in increasing tau*.

    Runs of one tau* over several beds are replicates: their mean and its standard
    error across beds make the point. A run whose phi is NaN (no equilibrium) is left out.
    """
    rows = main_step(series, select_runs(series, restitution=restitution, shelter_length=shelter_length,
                                         bed_seed=bed_seeds))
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
        mean, error = _mean_and_error(phi[at])
        source = "beds"
        if at.size < 2:
            error = float(stderr[at[0]]) if np.isfinite(stderr[at[0]]) else 0.0
            source = "batch means"
        points.append(SeriesPoint(float(value), mean, error, source, runs))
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
    """phi at one tau* for each value of a swept parameter, over one bed or several.

    tau_star (1); phi: phi by parameter value (1), the mean over ``beds`` where several;
    errors: its standard error across the beds by value (1; NaN over one bed); beds:
    the seeds of the beds run at every value; spread: (max - min) / mean of the phi
    (1), NaN when their mean is 0; ratio: max / min of the phi (1), inf when the
    smallest is 0 and another is not, NaN when all are 0.
    """

    tau_star: float
    phi: dict[float, float]
    spread: float
    errors: dict[float, float] = field(default_factory=dict)
    beds: tuple[int, ...] = ()
    ratio: float = math.nan


def sensitivity(series: xr.Dataset, parameter: str, base: dict[str, float],
                bed_seed: int | Iterable[int]) -> list[Sensitivity]:
    """phi against each value of ``parameter`` (a name in `PARAMETERS`) at every tau*
    where every value was run, over the bed of ``bed_seed`` or the beds of several
    seeds (at each tau*, those run at every value: each value's phi is then its mean
    over them), the other parameters held at ``base`` (e.g. {"shelter_length": 8.0}
    for the restitution figure), at the main time step of those runs."""
    if parameter not in PARAMETERS:
        raise ValueError(f"parameter must be one of {', '.join(PARAMETERS)}, not {parameter!r}")
    rows = main_step(series, select_runs(series, bed_seed=bed_seed, **base))
    values = np.unique(np.round(series[parameter].values[rows].astype(float), 9))
    by_tau: dict[float, dict[float, dict[int, float]]] = {}
    for k in rows:
        phi = float(series["phi_mean"].values[k])
        if math.isfinite(phi):
            tau = round(float(series["tau_star"].values[k]), 12)
            value = round(float(series[parameter].values[k]), 9)
            by_tau.setdefault(tau, {}).setdefault(value, {})[int(series["bed_seed"].values[k])] = phi
    result = []
    for tau in sorted(by_tau):
        runs = by_tau[tau]
        if len(runs) < values.size or values.size < 2:
            continue
        beds = sorted(set.intersection(*(set(by_bed) for by_bed in runs.values())))
        if not beds:
            continue
        ordered = {}
        errors = {}
        for value in sorted(runs):
            ordered[value], errors[value] = _mean_and_error([runs[value][bed] for bed in beds])
        mean = float(np.mean(list(ordered.values())))
        high, low = max(ordered.values()), min(ordered.values())
        spread = (high - low) / mean if mean > 0 else math.nan
        ratio = high / low if low > 0 else (math.inf if high > 0 else math.nan)
        result.append(Sensitivity(tau, ordered, spread, errors, tuple(beds), ratio))
    return result


def sensitivity_lines(series: xr.Dataset, parameter: str, base: dict[str, float],
                      bed_seeds: Iterable[int]) -> dict[float, list[SeriesPoint]]:
    """One line of points (``series_points``) per value of ``parameter``, the others held
    at ``base``, over the beds of ``bed_seeds``. At each tau* where every value was run
    (the rows of ``sensitivity``) each point is the mean over the beds run at every
    value there, as the report compares them; elsewhere over the value's own beds."""
    values = sorted({round(float(v), 9) for v in series[parameter].values})  # keyed as ``sensitivity`` keys them
    lines = {v: series_points(series, bed_seeds=bed_seeds, **base, **{parameter: v}) for v in values}
    common = {row.tau_star: row for row in sensitivity(series, parameter, base, list(bed_seeds))}
    for value, points in lines.items():
        for k, point in enumerate(points):
            row = common.get(round(point.tau_star, 12))
            if row is None or len(row.beds) < 2 or set(point.phi_runs) == set(row.beds):
                continue
            runs = {bed: point.phi_runs[bed] for bed in row.beds}
            points[k] = SeriesPoint(point.tau_star, row.phi[value], row.errors[value], "beds", runs)
    return {value: points for value, points in lines.items() if points}


@dataclass(frozen=True)
class StepRung:
    """One time step of a step study at one tau*, over the beds run both at this step
    and at the study's smallest step (every bed run at the smallest, for that one).

    tau_star (1); time_step (s); phi_runs: each bed's phi, by bed seed (1); phi_mean and
    phi_error: their mean and its standard error across the beds (1); phi_spread: their
    standard deviation, the statistical error of one run's phi (1); change: by bed,
    phi at this step minus phi at the study's smallest step (1); change_mean and
    change_error: their mean and its standard error across the beds (1; 0 for the
    smallest step itself); order: the observed order from this rung and the next two,
    log(d_k / d_k+1) / log(dt_k / dt_k+1) with d_k = change_mean(dt_k) -
    change_mean(dt_k+1), each change paired (NaN for the two smallest steps);
    wall_time_s: the mean wall time of its runs (s); reference: True for the smallest step.
    """

    tau_star: float
    time_step: float
    phi_runs: dict[int, float]
    phi_mean: float
    phi_error: float
    phi_spread: float
    change: dict[int, float]
    change_mean: float
    change_error: float
    order: float
    wall_time_s: float
    reference: bool


def step_study(series: xr.Dataset, *, restitution: float | None = None,
               shelter_length: float | None = None) -> list[StepRung]:
    """How phi moves with the time step: at every tau* run at two or more steps, one
    rung per step (largest first), each bed's phi set against its own run at the
    smallest step (paired, so that the spread between beds cancels). A rung takes every
    bed run at its step and at the smallest one, so a step run over more beds than the
    others keeps them all. A run is paired only with a run that differs from it in the
    step alone: runs of another restitution or shelter length (None: any) make a study
    of their own. Empty when the series has no time_step column or one step."""
    if "time_step" not in series:
        return []
    rows = select_runs(series, restitution=restitution, shelter_length=shelter_length)
    tau = np.round(series["tau_star"].values[rows].astype(float), 12)
    steps = series["time_step"].values[rows].astype(float)
    phi = series["phi_mean"].values[rows].astype(float)
    seeds = series["bed_seed"].values[rows]
    wall = series["wall_time_s"].values[rows].astype(float)
    held = np.column_stack([tau] + [np.round(series[name].values[rows].astype(float), 12)
                                    for name in ("restitution", "shelter_length") if name in series])
    study: list[StepRung] = []
    for same in np.unique(held, axis=0):
        value = same[0]
        at = np.flatnonzero(np.all(np.abs(held - same) <= MATCH, axis=1) & np.isfinite(phi))
        by_step: dict[float, dict[int, tuple[float, float]]] = {}
        for k in at:
            by_step.setdefault(round(float(steps[k]), 12), {})[int(seeds[k])] = (float(phi[k]), float(wall[k]))
        if len(by_step) < 2:
            continue
        finest_dt = min(by_step)
        finest = by_step[finest_dt]
        rungs = []
        for dt in sorted(by_step, reverse=True):
            beds = sorted(set(by_step[dt]) & set(finest))
            if not beds:
                continue
            runs = {bed: by_step[dt][bed][0] for bed in beds}
            change = {bed: runs[bed] - finest[bed][0] for bed in beds}
            phi_mean, phi_error = _mean_and_error(list(runs.values()))
            change_mean, change_error = _mean_and_error(list(change.values()))
            spread = phi_error * math.sqrt(len(beds))
            rungs.append(StepRung(float(value), dt, runs, phi_mean, phi_error, spread, change, change_mean,
                                  0.0 if dt == finest_dt else change_error, math.nan,
                                  float(np.mean([by_step[dt][bed][1] for bed in beds])), dt == finest_dt))
        if len(rungs) < 2:
            continue
        # successive differences of the paired changes: their ratio gives the order
        # without a converged reference (Richardson)
        for k in range(len(rungs) - 2):
            coarse = rungs[k].change_mean - rungs[k + 1].change_mean
            fine = rungs[k + 1].change_mean - rungs[k + 2].change_mean
            if coarse != 0.0 and fine != 0.0:
                order = math.log(abs(coarse / fine)) / math.log(rungs[k].time_step / rungs[k + 1].time_step)
                rungs[k] = replace(rungs[k], order=order)
        study += rungs
    return study
