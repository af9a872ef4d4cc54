"""The series benchmark: the longest-first projection, the grouping of a sweep's runs by
everything but the bed, and the command end to end on a tiny sweep."""

from __future__ import annotations

from pathlib import Path

import pytest

from bedsim.bench_series import distinct_runs, main, projected_wall_s
from fault_helpers import tiny_sweep_toml


def test_each_run_goes_in_turn_to_the_first_free_worker() -> None:
    # 5 and 4 start; 3 joins the 4 (free first), then 3 the 5, then 3 the 4 + 3
    assert projected_wall_s([5.0, 4.0, 3.0, 3.0, 3.0], 2) == 10.0
    assert projected_wall_s([3.0, 3.0, 3.0, 4.0, 5.0], 2) == 11.0, "the order handed out counts"
    assert projected_wall_s([5.0, 4.0, 3.0, 3.0, 3.0], 1) == 18.0
    assert projected_wall_s([3.0, 5.0], 4) == 5.0
    assert projected_wall_s([], 2) == 0.0
    with pytest.raises(ValueError, match="at least 1"):
        projected_wall_s([1.0], 0)


def test_replicate_beds_are_one_measurement(tmp_path: Path) -> None:
    text = tiny_sweep_toml("out").replace("tau_star = [0.25, 0.3]", "tau_star = [0.25, 0.3]\nbed_seed = [3, 4, 5]")
    (tmp_path / "s.toml").write_text(text)
    groups, order = distinct_runs(tmp_path / "s.toml")
    assert [(count, swept) for _config, count, swept in groups] == [(3, {"tau_star": 0.25}), (3, {"tau_star": 0.3})]
    assert all(config.bed.seed == 3 for config, _count, _swept in groups), "measured over the first bed"
    assert order == [(("tau_star", 0.3),)] * 3 + [(("tau_star", 0.25),)] * 3, "the sweep's order: highest stress first"


def test_the_command_measures_each_run_and_projects_the_sweep(tmp_path: Path, tiny_beds: Path,
                                                              monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    monkeypatch.chdir(tiny_beds.parent)
    (tmp_path / "s.toml").write_text(tiny_sweep_toml(str(tmp_path / "out")))
    assert main([str(tmp_path / "s.toml"), "--spin-up", "0.02", "--measured", "0.02"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| tau_star = ")]
    assert [row.split(" | ")[0] for row in rows] == ["| tau_star = 0.25", "| tau_star = 0.3"]
    assert all(float(row.split(" | ")[4]) > 0 for row in rows), "a CPU cost per simulated second"
    assert "- 2 runs, " in out and "on 2 workers, in the sweep's order" in out
    assert not (tmp_path / "out").exists(), "a measurement writes no run"
