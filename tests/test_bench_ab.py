"""``python -m bedsim.bench_ab``: one engine against another, in turns, as ratios. Its
timing child runs a side's own code, times turns from one copied state, and starts
each from the same grains; the table's ratio is this / base of the fastest times."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from bedsim.bench_ab import ROOT, measure, ratio_row
from bedsim.config.run_models import RunConfig
from cli_helpers import numba_cache_base
from fault_helpers import FLOW, TINY_BED

pytestmark = pytest.mark.contract


def test_the_timing_child_times_its_turns_from_one_state_of_the_checkout_it_runs_in(tiny_beds: Path):
    config = RunConfig.model_validate(tomllib.loads(TINY_BED + FLOW)).model_dump(mode="json")
    job = {"config": config, "runs_dir": str(tiny_beds), "spin_up_steps": 20, "steps": 10, "turns": 3}
    first, second = (measure(ROOT, Path(numba_cache_base()), job) for _ in range(2))
    assert len(first["times"]) == 3 and all(t > 0 for t in first["times"])
    # every turn starts from the copied state, and every child from the same stored bed
    assert first["moving"] == second["moving"]


def test_the_child_reports_a_failure_with_its_last_line(tiny_beds: Path, tmp_path: Path):
    job = {"config": {"bed": {"path": str(tmp_path / "missing.nc")}}, "runs_dir": str(tiny_beds),
           "spin_up_steps": 1, "steps": 1, "turns": 1}
    with pytest.raises(RuntimeError, match="missing.nc"):
        measure(ROOT, Path(numba_cache_base()), job)


def test_a_row_gives_each_round_s_fastest_turn_and_the_ratio_of_the_fastest():
    base = [{"times": [1.2, 1.0, 1.1], "moving": 422}, {"times": [0.9, 1.3], "moving": 422}]
    this = [{"times": [0.6, 0.7], "moving": 422}, {"times": [0.45, 0.5], "moving": 422}]
    assert ratio_row("small", base, this) == ["small", "1.000 / 0.900", "0.600 / 0.450", "422 / 422", "0.50"]
    moved = ratio_row("small", base, [{"times": [0.9], "moving": 456}])
    assert moved[3] == "422 / 456"  # another run: the change did not keep the runs bit for bit
