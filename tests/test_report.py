"""The analysis of a collected series (bedsim.report.series) and its Markdown report,
on tables built by hand whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from bedsim.laws import phi_meyer_peter_mueller_1948
from bedsim.report.series import (
    high_stress_slope,
    law_ratios,
    log_slopes,
    sensitivity,
    sensitivity_lines,
    series_points,
    step_study,
    transport_threshold,
)
from bedsim.report.table import series_report

PAPER_SEED = 20040615


def table(rows: list[tuple[float, float, float, int, float]], stderr: float = 0.01) -> xr.Dataset:
    """A collected series of (tau*, Rn, shelter length, bed seed, phi) rows; phi_stderr
    is ``stderr`` times phi, the wall time 30 s a run."""
    tau, rn, length, seed, phi = map(np.array, zip(*rows, strict=True))
    columns = {"tau_star": tau, "shear_stress": 64.7 * tau, "restitution": rn, "shelter_length": length,
               "bed_seed": seed.astype(np.int64), "phi_mean": phi, "phi_stderr": stderr * phi,
               "wall_time_s": np.full(tau.size, 30.0), "run_id": np.array([f"r{k}" for k in range(tau.size)])}
    return xr.Dataset({name: ("run", values) for name, values in columns.items()})


def power_law(tau: float) -> float:
    """phi = 3 tau*^1.7 (1)."""
    return 3.0 * tau ** 1.7


def test_replicate_beds_make_one_point_with_their_standard_error() -> None:
    series = table([(0.2, 0.5, 8.0, 1, 0.30), (0.2, 0.5, 8.0, 2, 0.36), (0.2, 0.5, 8.0, 3, 0.33),
                    (0.4, 0.5, 8.0, 1, 0.80), (0.2, 0.7, 8.0, 1, 9.0)])
    low, high = series_points(series, restitution=0.5, shelter_length=8.0)
    assert low.tau_star == 0.2 and low.replicates == 3 and low.error_from == "beds"
    assert low.phi_mean == pytest.approx(0.33)
    assert low.phi_error == pytest.approx(np.std([0.30, 0.36, 0.33], ddof=1) / math.sqrt(3))
    assert low.phi_runs == {1: 0.30, 2: 0.36, 3: 0.33}
    assert high.replicates == 1 and high.error_from == "batch means"
    assert high.phi_error == pytest.approx(0.01 * 0.80), "one bed: the run's own batch-means error"
    only_bed_two = series_points(series, restitution=0.5, bed_seeds=[2])
    assert [p.phi_mean for p in only_bed_two] == [0.36]


def test_transport_starts_above_the_last_still_point() -> None:
    # a flicker at 0.04 does not count: transport starts where it stays above the floor
    phi = {0.03: 0.0, 0.04: 3e-4, 0.05: 0.0, 0.06: 5e-5, 0.08: 2e-3, 0.1: 1e-2}
    points = series_points(table([(t, 0.5, 8.0, 1, p) for t, p in phi.items()]))
    assert transport_threshold(points) == (0.06, 0.08)
    assert transport_threshold(points, floor=1e-5) == (0.05, 0.06)
    moving = series_points(table([(t, 0.5, 8.0, 1, 1e-3) for t in (0.1, 0.2)]))
    assert transport_threshold(moving) == (None, 0.1)
    still = series_points(table([(t, 0.5, 8.0, 1, 0.0) for t in (0.1, 0.2)]))
    assert transport_threshold(still) == (0.2, None)


def test_a_power_law_has_its_exponent_as_every_slope() -> None:
    taus = (0.03, 0.1, 0.3, 0.45, 0.6)
    points = series_points(table([(t, 0.5, 8.0, 1, power_law(t)) for t in taus]))
    slopes = log_slopes(points)
    assert [(a, b) for a, b, _ in slopes] == list(zip(taus, taus[1:], strict=False))
    assert all(s == pytest.approx(1.7) for _, _, s in slopes)
    slope, used = high_stress_slope(points)
    assert used == 3 and slope == pytest.approx(1.7)
    assert math.isnan(high_stress_slope(points, tau_from=0.59)[0]), "one point gives no slope"


def test_the_ratio_to_a_law_is_one_where_the_model_is_that_law() -> None:
    taus = (0.03, 0.1, 0.3)
    points = series_points(table([(t, 0.5, 8.0, 1, float(phi_meyer_peter_mueller_1948(t))) for t in taus]))
    ratio = law_ratios(points, ["meyer_peter_mueller_1948"])["meyer_peter_mueller_1948"]
    assert math.isnan(ratio[0]), "both give no transport below the law's threshold"
    np.testing.assert_allclose(ratio[1:], 1.0)
    moving = series_points(table([(0.03, 0.5, 8.0, 1, 1e-3)]))
    assert math.isinf(law_ratios(moving, ["meyer_peter_mueller_1948"])["meyer_peter_mueller_1948"][0])


def test_sensitivity_compares_the_values_at_common_tau_star_over_one_bed() -> None:
    rows = [(0.1, 0.2, 8.0, PAPER_SEED, 0.02), (0.1, 0.5, 8.0, PAPER_SEED, 0.03),
            (0.1, 0.7, 8.0, PAPER_SEED, 0.04), (0.2, 0.5, 8.0, PAPER_SEED, 0.2),  # 0.2: Rn 0.5 only
            (0.1, 0.5, 8.0, 1, 5.0),  # another bed: left out
            (0.1, 0.2, 16.0, PAPER_SEED, 7.0)]  # another shelter length: left out
    (row,) = sensitivity(table(rows), "restitution", {"shelter_length": 8.0}, PAPER_SEED)
    assert row.tau_star == 0.1 and row.phi == {0.2: 0.02, 0.5: 0.03, 0.7: 0.04}
    assert row.spread == pytest.approx((0.04 - 0.02) / 0.03)
    with pytest.raises(ValueError, match="restitution, shelter_length"):
        sensitivity(table(rows), "density", {}, PAPER_SEED)


def test_sensitivity_over_several_beds_is_the_mean_over_the_beds_run_at_every_value() -> None:
    rows = [(0.1, 0.2, 8.0, 7, 0.02), (0.1, 0.2, 8.0, 8, 0.04), (0.1, 0.2, 8.0, 9, 0.9),
            (0.1, 0.7, 8.0, 7, 0.05), (0.1, 0.7, 8.0, 8, 0.07),  # bed 9 not run at Rn 0.7: left out
            (0.2, 0.2, 8.0, 7, 0.1), (0.2, 0.7, 8.0, 8, 0.3)]  # 0.2: no bed run at both values
    (row,) = sensitivity(table(rows), "restitution", {"shelter_length": 8.0}, [7, 8, 9])
    assert row.tau_star == 0.1 and row.beds == (7, 8)
    assert row.phi == pytest.approx({0.2: 0.03, 0.7: 0.06})
    assert row.errors == pytest.approx({0.2: 0.01, 0.7: 0.01})
    assert row.spread == pytest.approx(0.03 / 0.045) and row.ratio == pytest.approx(2.0)
    (one,) = sensitivity(table(rows), "restitution", {"shelter_length": 8.0}, 7)
    assert one.phi == {0.2: 0.02, 0.7: 0.05} and math.isnan(one.errors[0.2]) and one.beds == (7,)
    text = series_report(table(rows + [(0.1, 0.5, 8.0, 7, 0.03), (0.1, 0.5, 8.0, 8, 0.05)]), bed_seed=[7, 8, 9])
    assert "### Sensitivity to restitution (shelter_length = 8; mean of beds 7, 8)" in text
    assert "| 0.1 | 0.03 ± 0.01 | 0.04 ± 0.01 | 0.06 ± 0.01 | 69 % | 2 | 2 |" in text


def test_the_sensitivity_figure_s_lines_take_the_beds_the_report_compares() -> None:
    rows = [(0.1, 0.2, 8.0, 7, 0.02), (0.1, 0.2, 8.0, 8, 0.04), (0.1, 0.2, 8.0, 9, 0.9),
            (0.1, 0.7, 8.0, 7, 0.05), (0.1, 0.7, 8.0, 8, 0.07),  # bed 9 not run at Rn 0.7
            (0.3, 0.2, 8.0, 7, 0.5), (0.3, 0.2, 8.0, 9, 0.7)]  # 0.3: Rn 0.2 only
    lines = sensitivity_lines(table(rows), "restitution", {"shelter_length": 8.0}, [7, 8, 9])
    low, only = lines[0.2]
    (high,) = lines[0.7]
    (row,) = sensitivity(table(rows), "restitution", {"shelter_length": 8.0}, [7, 8, 9])
    assert low.phi_runs == {7: 0.02, 8: 0.04} and low.phi_mean == pytest.approx(row.phi[0.2])
    assert low.phi_error == pytest.approx(row.errors[0.2]) and high.phi_mean == pytest.approx(row.phi[0.7])
    assert only.tau_star == 0.3 and only.phi_mean == pytest.approx(0.6), "not run at every value: its own beds"


def test_the_report_states_threshold_slope_ratios_and_sensitivities() -> None:
    taus = (0.03, 0.05, 0.1, 0.3, 0.45, 0.6)
    rows = [(t, 0.5, 8.0, seed, power_law(t) if t > 0.05 else 0.0) for t in taus for seed in (PAPER_SEED, 1)]
    rows += [(t, rn, 8.0, PAPER_SEED, 1.1 * power_law(t)) for t in (0.1, 0.3) for rn in (0.2, 0.7)]
    rows += [(0.05, rn, 8.0, PAPER_SEED, 0.0) for rn in (0.2, 0.7)]
    text = series_report(table(rows), bed_seed=PAPER_SEED)
    assert "| 0.05 | 0 | 0 | 0 | – (φ ≤ 0.0001 for all) |" in text, "no spread where nothing moves"
    spread = (1.1 - 1.0) / ((1.1 + 1.0 + 1.1) / 3)
    assert f"| {1.1 * power_law(0.1):.4g} | {100 * spread:.0f} % |" in text
    assert "Transport starts between τ* = 0.05" in text and "and τ* = 0.1 " in text
    assert "over τ* ≥ 0.3 (3 points) is 1.70" in text
    assert "| 0.3 | 19.4 | " + f"{power_law(0.3):.4g}" + " | 0 (2) |" in text, "two equal beds: no spread"
    assert "### Sensitivity to restitution" in text and "| 0.1 | " in text
    assert "Sensitivity to shelter_length" not in text, "no shelter length was varied"
    with pytest.raises(ValueError, match="no run with restitution 0.9"):
        series_report(table(rows), restitution=0.9, bed_seed=PAPER_SEED)


def stepped(rows: list[tuple[float, int, float, float]]) -> xr.Dataset:
    """A series of (tau*, bed seed, time step (s), phi) rows at Rn 0.5 and l = 8."""
    series = table([(t, 0.5, 8.0, seed, phi) for t, seed, _, phi in rows])
    return series.assign(time_step=("run", np.array([dt for _, _, dt, _ in rows])))


def first_order(dt: float, offset: float) -> float:
    """phi = 0.2 + offset - 5 dt: first order in the step, each bed offset (1)."""
    return 0.2 + offset - 5.0 * dt


def test_the_step_study_pairs_each_bed_with_its_own_finest_run_and_reads_the_order() -> None:
    offsets = {PAPER_SEED: 0.0, 1: 0.03, 2: -0.02}  # beds far apart: pairing must cancel them
    steps = (0.004, 0.002, 0.001)
    rows = [(0.2, seed, dt, first_order(dt, off)) for seed, off in offsets.items() for dt in steps]
    rows.append((0.2, 3, 0.004, 9.0))  # a bed run at one step only: left out
    rungs = step_study(stepped(rows))
    assert [r.time_step for r in rungs] == [0.004, 0.002, 0.001]
    coarse, middle, finest = rungs
    assert set(coarse.phi_runs) == set(offsets), "only the beds run at every step"
    for rung in rungs:
        expected = -5.0 * (rung.time_step - 0.001)
        assert rung.change_mean == pytest.approx(expected, abs=1e-12)
        assert rung.change_error == pytest.approx(0.0, abs=1e-12), "the bed offsets cancel"
        assert all(v == pytest.approx(expected, abs=1e-12) for v in rung.change.values())
    assert coarse.order == pytest.approx(1.0, abs=1e-9)
    assert math.isnan(middle.order) and math.isnan(finest.order)
    assert coarse.phi_error == pytest.approx(np.std([0.0, 0.03, -0.02], ddof=1) / math.sqrt(3))


def test_a_step_run_over_more_beds_pairs_every_bed_it_shares_with_the_finest_step() -> None:
    # beds 3 and 4 run only at 4 ms and 1 ms: they count in the 4 ms rung, not the 2 ms one
    offsets = {PAPER_SEED: 0.0, 1: 0.03, 2: -0.02, 3: 0.05, 4: -0.04}
    rows = [(0.15, seed, dt, first_order(dt, off)) for seed, off in offsets.items() for dt in (0.004, 0.001)]
    rows += [(0.15, seed, 0.002, first_order(0.002, offsets[seed])) for seed in (PAPER_SEED, 1, 2)]
    coarse, middle, finest = step_study(stepped(rows))
    assert set(coarse.phi_runs) == set(offsets) and set(finest.phi_runs) == set(offsets)
    assert set(middle.phi_runs) == {PAPER_SEED, 1, 2}
    assert coarse.change_mean == pytest.approx(-0.015, abs=1e-12) and coarse.change_error == pytest.approx(0.0)
    assert coarse.order == pytest.approx(1.0, abs=1e-9), "the order comes from paired changes"
    values = [first_order(0.004, off) for off in offsets.values()]
    assert coarse.phi_spread == pytest.approx(np.std(values, ddof=1))
    assert coarse.phi_error == pytest.approx(np.std(values, ddof=1) / math.sqrt(5))


def test_a_second_order_step_dependence_reads_order_two() -> None:
    rows = [(0.3, seed, dt, 0.4 + 0.01 * seed + 50.0 * dt * dt)
            for seed in (1, 2) for dt in (0.004, 0.002, 0.001, 0.0005)]
    rungs = step_study(stepped(rows))
    assert rungs[0].order == pytest.approx(2.0, abs=1e-6) and rungs[1].order == pytest.approx(2.0, abs=1e-6)


def test_points_and_sensitivities_take_the_main_step_and_the_report_adds_the_step_table() -> None:
    rows = [(t, seed, 0.002, power_law(t)) for t in (0.1, 0.2, 0.3) for seed in (PAPER_SEED, 1)]
    rows += [(0.2, seed, 0.001, 1.5 * power_law(0.2)) for seed in (PAPER_SEED, 1)]
    series = stepped(rows)
    points = series_points(series, restitution=0.5, shelter_length=8.0)
    assert [p.phi_mean for p in points] == pytest.approx([power_law(t) for t in (0.1, 0.2, 0.3)]), \
        "the 1 ms runs are not replicates of the 2 ms ones"
    text = series_report(series, bed_seed=PAPER_SEED)
    assert "### φ against the time step" in text
    change = 1.0 - 1.5
    assert f"| 0.2 | 2 | {power_law(0.2):.4f} | 0.0000 (2) | {change * power_law(0.2):+.4f} ± 0.0000 |" in text
    assert "| 0.2 | 1 | " in text and "(reference)" in text
    assert "At τ* = 0.2 the 2 ms step moves φ by" in text
    assert "step study" not in series_report(table([(0.2, 0.5, 8.0, 1, 0.2)]), bed_seed=1).lower()


def test_the_step_study_pairs_a_run_only_with_one_that_differs_in_the_step_alone() -> None:
    # the bed's 2 ms run at Rn 0.7 (a sensitivity run) has no 0.5 ms partner: left out
    rows = [(0.2, rn, 8.0, seed, phi) for rn, seed, phi in
            ((0.5, PAPER_SEED, 0.22), (0.7, PAPER_SEED, 0.30), (0.5, 1, 0.21),
             (0.5, PAPER_SEED, 0.23), (0.5, 1, 0.20))]
    series = table(rows).assign(time_step=("run", np.array([0.002, 0.002, 0.002, 0.0005, 0.0005])))
    coarse, finest = step_study(series)
    assert coarse.change == pytest.approx({PAPER_SEED: -0.01, 1: 0.01})
    assert coarse.phi_runs == pytest.approx({PAPER_SEED: 0.22, 1: 0.21})


def test_the_report_bounds_the_step_change_by_students_t_over_the_paired_beds() -> None:
    changes = {PAPER_SEED: -0.010, 1: 0.004, 2: -0.006, 3: -0.002}  # 2 ms minus 0.5 ms, by bed
    coarse = {PAPER_SEED: 0.20, 1: 0.23, 2: 0.21, 3: 0.22}
    rows = [(0.2, seed, 0.002, phi) for seed, phi in coarse.items()]
    rows += [(0.2, seed, 0.0005, coarse[seed] - changes[seed]) for seed in coarse]
    rows.append((0.3, PAPER_SEED, 0.002, 0.35))  # so that 2 ms is the series' main step
    text = series_report(stepped(rows), bed_seed=PAPER_SEED)
    mean = np.mean(list(changes.values()))
    half = 3.182446 * np.std(list(changes.values()), ddof=1) / 2.0  # t(0.975, 3) s / sqrt(4)
    spread = np.std(list(coarse.values()), ddof=1)
    expected = (f"its 95 % interval (Student's t, 3 degrees of freedom) is {mean - half:+.4f} to "
                f"{mean + half:+.4f}, up to {max(abs(mean - half), abs(mean + half)) / spread:.2f} "
                f"of one run's statistical error")
    assert expected in text
