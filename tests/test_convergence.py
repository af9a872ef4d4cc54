"""`bedsim converge`: the error falls with the step at the scheme's order."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from bedsim.bed.settle import settle_bed
from bedsim.bed.store import write_bed
from bedsim.cli import app
from bedsim.config.models import SettleConfig
from bedsim.config.run_models import RunConfig
from bedsim.numerical_checks.convergence import (
    START_STEPS,
    duration_ladder,
    fitted_order,
    observed_orders,
    replicate_duration_ladder,
    single_grain_ladder,
    transport_ladder,
    transport_start_ladder,
)
from bedsim.run.bedsource import obtain_bed

pytestmark = pytest.mark.physics


def test_settling_converges_at_second_order():
    rungs = single_grain_ladder("settling")
    orders = observed_orders(rungs)[1:]
    assert all(1.9 < order < 2.1 for order in orders), orders
    assert rungs[-1].error < 1e-6  # m, at 0.5 ms


def test_a_bouncing_grain_converges_at_least_at_first_order():
    rungs = single_grain_ladder("saltation")
    # the same bounces as the reference (at 8 ms the plastic speed, 3 g' dt, ends the last early)
    assert all(r.extra["plane_contacts"] == r.extra["reference_plane_contacts"] for r in rungs[1:])
    assert fitted_order(rungs) >= 1.0
    assert rungs[-1].error < rungs[0].error / 5


def test_the_standard_error_falls_as_the_square_root_of_duration():
    rng = np.random.default_rng(3)
    x = np.zeros(40_000)
    for k in range(1, x.size):  # AR(1), a = 0.9, about phi's autocorrelation
        x[k] = 0.9 * x[k - 1] + rng.normal()
    rows = duration_ladder(0.2 + 0.01 * x, 0.05, 100.0)
    assert -0.75 < rows[-1]["exponent"] < -0.25
    assert rows[-1]["wall_time_s"] == pytest.approx(100.0, rel=0.01)


def ar1(rng, n: int, a: float = 0.9) -> np.ndarray:
    """An AR(1) series of n values with coefficient a and unit innovations."""
    x = np.zeros(n)
    noise = rng.normal(size=n)
    for k in range(1, n):
        x[k] = a * x[k - 1] + noise[k]
    return x


def test_replicates_give_the_error_of_the_mean_and_see_what_one_run_cannot():
    rng = np.random.default_rng(5)
    runs = [(0.2 + 0.01 * ar1(rng, 8000), 0.05) for _ in range(24)]
    rows = replicate_duration_ladder(runs)
    # AR(1): var of the mean of n values ~ sigma^2 (1 + a) / ((1 - a) n), sigma^2 = 1 / (1 - a^2)
    n = rows[-1]["duration_s"] / 0.05
    one_run = 0.01 * math.sqrt(1.0 / (1 - 0.81) * 1.9 / 0.1 / n)
    assert rows[-1]["batch_stderr"] == pytest.approx(one_run, rel=0.3)
    assert rows[-1]["between_stderr"] == pytest.approx(one_run / math.sqrt(len(runs)), rel=0.4)
    assert -0.8 < rows[-1]["between_stderr_exponent"] < -0.3
    # each run offset by its own constant (a memory longer than any run): one run's
    # batch means still fall as duration^-1/2, the spread across runs does not fall
    offset = [(phi + 0.01 * rng.normal(), interval) for phi, interval in runs]
    rows = replicate_duration_ladder(offset)
    assert -0.8 < rows[-1]["batch_stderr_exponent"] < -0.3
    assert rows[-1]["between_stderr_exponent"] > -0.2
    spread = rows[-1]["between_stderr"] * math.sqrt(len(runs))  # one run's error, as the runs see it
    assert spread > 3 * rows[-1]["batch_stderr"], "one run's batch means miss the offset"
    with pytest.raises(ValueError, match="at least two"):
        replicate_duration_ladder(runs[:1])


@pytest.fixture(scope="module")
def three_beds(small_bed, tmp_path_factory):
    """The session's small bed and two more of its spec (seeds 1 and 2), as bed files."""
    paths = [small_bed.path]
    for seed in (1, 2):
        config = SettleConfig.model_validate({"bed": {**small_bed.spec.model_dump(), "seed": seed}})
        arrays, diagnostics = settle_bed(config)
        paths.append(tmp_path_factory.mktemp("beds") / f"seed{seed}.nc")
        write_bed(paths[-1], arrays, config, diagnostics)
    return paths


def test_the_coupled_run_converges_at_first_order_over_its_first_ten_milliseconds(three_beds):
    # the whole coupled step (drag, the layer, sheltering, entrainment, collisions) from
    # the bed at rest: entrainment is tested and the layer updated once a step, so first
    # order. One bed's rungs scatter (observed orders 0.48-1.49 between rungs, fitted
    # 0.94-1.05 over five beds), so the order is fitted per bed and judged over three.
    fitted, coarsest, reference = [], [], []
    for path in three_beds:
        config = RunConfig.model_validate({"bed": {"path": str(path)}, "flow": {"tau_star": 0.3}})
        rungs = transport_start_ladder(config, obtain_bed(config))
        assert [r.time_step for r in rungs] == sorted(START_STEPS, reverse=True)
        errors = [r.error for r in rungs]
        assert errors[-1] < errors[0] / 4, errors  # 16 times the step
        fitted.append(fitted_order(rungs))
        assert 0.7 < fitted[-1] < 1.4, errors
        coarsest.append(errors[0])
        reference.append(rungs[0].extra["phi_reference"])
    assert 0.85 < np.mean(fitted) < 1.2, fitted
    assert sum(coarsest) < 0.5 * sum(reference)


def test_the_transport_ladder_reports_phi_beside_its_standard_error(small_bed):
    config = RunConfig.model_validate({"bed": {"path": str(small_bed.path)}, "flow": {"tau_star": 0.3},
                                       "run": {"duration": 1.0}})
    started = time.perf_counter()
    rungs = transport_ladder(config, [0.004, 0.002], obtain_bed(config))
    elapsed = time.perf_counter() - started
    assert [r.time_step for r in rungs] == [0.004, 0.002]
    assert 0.0 < sum(r.wall_time_s for r in rungs) <= elapsed
    assert rungs[-1].error == 0.0
    for r in rungs:
        assert math.isfinite(r.extra["phi_mean"]) and r.extra["phi_mean"] > 0
        assert math.isfinite(r.extra["phi_stderr"])


def test_the_command_prints_both_single_grain_tables():
    result = CliRunner().invoke(app, ["converge"])
    assert result.exit_code == 0, result.stderr
    assert "Settling" in result.stdout and "Saltation" in result.stdout
    assert result.stdout.count("| 0.0005 |") == 2


def test_the_command_sets_replicate_runs_side_by_side(tmp_path, small_bed):
    folders = []
    for restitution in (0.5, 0.6):
        config = tmp_path / f"r{restitution}.toml"
        config.write_text(f'[bed]\npath = "{small_bed.path}"\n[flow]\ntau_star = 0.3\n'
                          f"[collisions]\nrestitution = {restitution}\n"
                          "[run]\nduration = 1.0\noutput_interval = 0.01\n")
        folder = tmp_path / f"run{restitution}"
        assert CliRunner().invoke(app, ["run", str(config), "--out", str(folder)]).exit_code == 0
        folders.append(folder)
    result = CliRunner().invoke(app, ["converge", "--from-run", str(folders[0]), "--from-run", str(folders[1])])
    assert result.exit_code == 0, result.stderr
    assert result.stdout.count("Statistics: standard error of phi against duration") == 2
    assert "Statistics across the 2 runs" in result.stdout and "stderr across runs" in result.stdout


def test_the_command_reads_the_step_study_from_a_collected_series(tmp_path, small_bed):
    for dt in (0.002, 0.001):
        config = tmp_path / f"dt{dt}.toml"
        config.write_text(f'[bed]\npath = "{small_bed.path}"\n[flow]\ntau_star = 0.3\n'
                          f"[run]\nduration = 0.5\noutput_interval = 0.01\ntime_step = {dt}\n")
        assert CliRunner().invoke(app, ["run", str(config), "--out", str(tmp_path / f"run{dt}")]).exit_code == 0
    series = tmp_path / "series.nc"
    collected = CliRunner().invoke(app, ["collect", str(tmp_path / "run0.002"), str(tmp_path / "run0.001"),
                                         "-o", str(series)])
    assert collected.exit_code == 0, collected.stderr
    result = CliRunner().invoke(app, ["converge", "--from-series", str(series)])
    assert result.exit_code == 0, result.stderr
    assert "### φ against the time step" in result.stdout
    assert "| 0.3 | 2 | " in result.stdout and "| 0.3 | 1 | " in result.stdout and "(reference)" in result.stdout
    one_step = tmp_path / "one.nc"
    assert CliRunner().invoke(app, ["collect", str(tmp_path / "run0.002"), "-o", str(one_step)]).exit_code == 0
    refused = CliRunner().invoke(app, ["converge", "--from-series", str(one_step)])
    assert refused.exit_code == 2 and "two or more time steps" in refused.stderr
