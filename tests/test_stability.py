"""Every stiff and extreme scene of `bedsim check stability` passes, at small size."""

from __future__ import annotations

import dataclasses

import pytest
from typer.testing import CliRunner

from bedsim.cli import app
from bedsim.engine.state import REST_TIME
from bedsim.numerical_checks import stability
from bedsim.numerical_checks.stability import CASES, CaseResult, run_case

pytestmark = pytest.mark.physics


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_stability_case_passes(case):
    result = run_case(case)
    assert result.passed, result.failures
    assert result.figures["max_overlap"] <= stability.OVERLAP_LIMIT
    # the engine raises the rest speed to 3 g' dt only where the step exceeds 2 ms
    assert result.figures["rest_speed_raised"] == (result.figures["time_step"] > REST_TIME)


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("name", ["baseline", "long wakes", "tau* = 1.5", "Rn = 1"])
def test_the_cases_pass_on_other_beds_of_their_spec(name, seed):
    # the checks are invariants: they hold on any bed the case's spec can settle to
    case = next(c for c in CASES if c.name == name)
    result = run_case(dataclasses.replace(case, bed={**case.bed, "seed": seed}))
    assert result.passed, result.failures


def test_the_check_fails_loudly(monkeypatch):
    def broken(case):
        return CaseResult(case.name, case.what, ["t = 0.1 s: NaN or Inf in positions"], 0.0,
                          {k: 0.0 for k in ("grains", "tau_star", "max_overlap", "collisions",
                                            "entrainments", "halted", "jammed_deposits")})

    monkeypatch.setattr(stability, "run_case", broken)
    result = CliRunner().invoke(app, ["check", "stability", "--case", "baseline"])
    assert result.exit_code == 1
    assert "FAIL: t = 0.1 s: NaN or Inf in positions" in result.stdout
    assert "1 stability case(s) failed" in result.stderr


def test_an_unknown_case_is_a_usage_error():
    result = CliRunner().invoke(app, ["check", "stability", "--case", "dune"])
    assert result.exit_code == 2 and "must be one of" in result.stderr
