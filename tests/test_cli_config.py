"""CLI contract: exit codes, one-line errors on stderr, results on stdout, no stray files."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from bedsim.bed.arrays import MAX_SUPPORTS, STATE_STATIC, SUPPORT_NONE, SUPPORT_PLANE, BedArrays
from bedsim.bed.store import bed_cache_path, read_bed
from bedsim.cli import app

from cli_helpers import assert_one_line_error
from bedsim.config.io import bed_spec_hash, load_config, validate_config
from bedsim.config.models import SettleConfig

pytestmark = pytest.mark.contract

runner = CliRunner()

BAD_CONFIGS: list[tuple[str, str, str]] = [
    # (id, TOML text, what the message must name)
    ("unknown top-level key", "[flw]\ntau = 1.0\n", "flw: unknown key"),
    ("unknown nested key", "[bed.grains]\nd5O = 0.004\n", "bed.grains.d5O: unknown key"),
    ("unknown bed key", "[bed]\ngrainz = 5\n", "bed.grainz: unknown key"),
    ("d50 negative", "[bed.grains]\nd50 = -0.004\n", "bed.grains.d50 = -0.004: must be"),
    ("d_min above d_max", "[bed.grains]\nd_min = 0.009\n", "bed.grains.d_min = 0.009"),
    ("sigma_g below 1", "[bed.grains]\nsigma_g = 0.9\n", "bed.grains.sigma_g = 0.9"),
    ("Rn above 1", "[bed.settling]\nrestitution = 1.5\n", "bed.settling.restitution = 1.5"),
    ("negative time step", "[bed.settling]\ntime_step = -1e-3\n", "bed.settling.time_step"),
    ("grain_count zero", "[bed]\ngrain_count = 0\n", "bed.grain_count = 0"),
    ("grain_count and depth", "[bed]\ngrain_count = 10\ndepth = 0.05\n", "bed.depth = 0.05"),
    (
        "grains lighter than fluid",
        "[bed.grains]\ndensity = 1100.0\n[fluid]\ndensity = 1200.0\n",
        "bed.grains.density = 1100.0: must exceed fluid.density",
    ),
    ("length_x below 3 d_max", "[bed]\nlength_x = 0.02\n", "bed.length_x = 0.02: must be >= 3"),
    ("string for a float", '[fluid]\ndensity = "1000"\n', 'fluid.density = "1000"'),
    ("bool for a float", "[fluid]\ndensity = true\n", "fluid.density = true"),
    ("nan", "[bed.grains]\nd50 = nan\n", "bed.grains.d50 = nan"),
    ("inf", "[fluid]\nkinematic_viscosity = inf\n", "fluid.kinematic_viscosity = inf"),
    ("bad drag law", '[fluid]\ndrag_law = "newton"\n', 'fluid.drag_law = "newton": must be one of'),
    ("table given a value", "bed = 3\n", "bed = 3: must be a table"),
    ("invalid TOML", "[bed\ngrain_count = 5\n", "invalid TOML"),
]


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh cwd with an empty runs/ folder."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").mkdir()
    return tmp_path


def synthetic_bed(config: SettleConfig) -> BedArrays:
    """A tiny valid bed in `config`'s domain: grains on the plane, one grain on top."""
    n = config.bed.grain_count or 4
    d = config.bed.grains.d50
    x = np.linspace(0.0, config.bed.length_x, n, endpoint=False)
    supports = np.full((n, MAX_SUPPORTS), SUPPORT_NONE, dtype=np.int32)
    supports[:, 0] = SUPPORT_PLANE
    z = np.full(n, 0.5 * d)
    supports[-1, 0] = 0
    z[-1] = 1.5 * d
    surface = np.ones(n, dtype=bool)
    surface[0] = False
    return BedArrays(
        x=x,
        y=np.full(n, 0.5 * config.bed.length_y),
        z=z,
        diameter=np.full(n, d),
        state=np.full(n, STATE_STATIC, dtype=np.int8),
        supports=supports,
        surface=surface,
    )


@pytest.fixture
def fake_settle(monkeypatch: pytest.MonkeyPatch) -> list[SettleConfig]:
    """Stand in for the settle loop (``bedsim.bed.settle.Settling``, as
    ``bedsim.run.settle_checkpoint.take_up`` makes it): record each settle, return a tiny bed."""
    import bedsim.run.settle_checkpoint

    calls: list[SettleConfig] = []

    class Settling:
        def __init__(self, config: SettleConfig) -> None:
            self.config = config

        def run(self, progress: Callable[[int, int], None] | None = None, *, between=None,
                histogram=None) -> tuple[BedArrays, dict[str, float]]:
            calls.append(self.config)
            bed = synthetic_bed(self.config)
            for done in range(bed.n_grains + 1):
                if progress is not None:
                    progress(done, bed.n_grains)
            return bed, {"depth_m": 0.012, "solid_fraction": 0.6}

    monkeypatch.setattr(bedsim.run.settle_checkpoint, "Settling", Settling)
    return calls


def _files_under(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*"))


@pytest.mark.parametrize(
    ("text", "names"), [c[1:] for c in BAD_CONFIGS], ids=[c[0] for c in BAD_CONFIGS]
)
@pytest.mark.parametrize("command", ["config check", "settle"])
def test_bad_config_exits_2_with_one_line(
    workdir: Path, fake_settle: list, command: str, text: str, names: str
) -> None:
    (workdir / "bad.toml").write_text(text)
    result = runner.invoke(app, [*command.split(), "bad.toml"])
    assert result.exit_code == 2, result.output
    assert_one_line_error(result.stderr, "bad.toml: ", names)
    assert result.stdout == ""
    assert _files_under(workdir) == [workdir / "bad.toml", workdir / "runs"]
    assert fake_settle == []


@pytest.mark.parametrize("command", ["config check", "settle"])
def test_missing_config_file(workdir: Path, fake_settle: list, command: str) -> None:
    result = runner.invoke(app, [*command.split(), "nope.toml"])
    assert result.exit_code == 2
    assert_one_line_error(result.stderr, "nope.toml: no such file")
    assert _files_under(workdir) == [workdir / "runs"]


def test_config_check_prints_normalised_toml(workdir: Path) -> None:
    (workdir / "good.toml").write_text("[bed]\ndepth = 0.05\nseed = 4\n[fluid]\ndensity = 1000\n")
    result = runner.invoke(app, ["config", "check", "good.toml"])
    assert result.exit_code == 0, result.output
    printed = validate_config(tomllib.loads(result.stdout))
    assert printed == load_config("good.toml")
    assert printed.bed.depth == 0.05 and printed.bed.grain_count is None
    assert "valid" in result.stderr
    assert _files_under(workdir) == [workdir / "good.toml", workdir / "runs"]


def test_config_reference_prints_markdown() -> None:
    result = runner.invoke(app, ["config", "reference"])
    assert result.exit_code == 0
    assert result.stdout.startswith("| key | unit | default | allowed | description |")
    assert "`bed.grains.d50`" in result.stdout


def test_usage_errors_exit_2(workdir: Path) -> None:
    assert runner.invoke(app, ["config", "check"]).exit_code == 2
    assert runner.invoke(app, ["settle", "--no-such-option"]).exit_code == 2
    assert runner.invoke(app, ["no-such-command"]).exit_code == 2


SMALL_BED = "[bed]\ngrain_count = 5\nlength_x = 0.03\nlength_y = 0.03\n"


def test_settle_writes_the_shared_bed_then_reuses_it(workdir: Path, fake_settle: list) -> None:
    (workdir / "small.toml").write_text(SMALL_BED)
    config = load_config("small.toml")
    expected = bed_cache_path(config)

    started = time.perf_counter()
    first = runner.invoke(app, ["settle", "small.toml"])
    elapsed = time.perf_counter() - started
    assert first.exit_code == 0, first.output
    assert first.stdout.strip() == str(expected)
    assert "settling" in first.stderr and "settled 5 grains" in first.stderr
    bed, attributes = read_bed(expected, expected_hash=bed_spec_hash(config))
    assert bed.n_grains == 5 and attributes["diagnostic_solid_fraction"] == 0.6
    assert len(fake_settle) == 1

    second = runner.invoke(app, ["settle", "small.toml", "--json"])
    assert second.exit_code == 0, second.output
    assert len(fake_settle) == 1, "a stored bed must not be settled again"
    record = json.loads(second.stdout)
    assert record["path"] == str(expected) and record["reused"] is True
    assert record["bed_hash"] == bed_spec_hash(config)
    diagnostics = record["diagnostics"]
    assert 0.0 < diagnostics.pop("wall_time_s") <= elapsed, "the stored settle's wall time"
    assert diagnostics == {"depth_m": 0.012, "solid_fraction": 0.6}
    assert "reusing" in second.stderr


def test_settle_rebuilds_a_damaged_shared_bed(workdir: Path, fake_settle: list) -> None:
    (workdir / "small.toml").write_text(SMALL_BED)
    target = bed_cache_path(load_config("small.toml"))
    target.parent.mkdir(parents=True)
    target.write_text("damaged")
    result = runner.invoke(app, ["settle", "small.toml"])
    assert result.exit_code == 0, result.output
    assert "settling it again" in result.stderr
    read_bed(target)
    assert len(fake_settle) == 1


def test_settle_out_refuses_to_overwrite(workdir: Path, fake_settle: list) -> None:
    (workdir / "small.toml").write_text(SMALL_BED)
    out = workdir / "bed.nc"
    out.write_text("precious")
    refused = runner.invoke(app, ["settle", "small.toml", "--out", "bed.nc"])
    assert refused.exit_code == 2
    assert_one_line_error(refused.stderr, "bed.nc exists", "--overwrite")
    assert out.read_text() == "precious" and fake_settle == []

    replaced = runner.invoke(
        app, ["settle", "small.toml", "--out", "bed.nc", "--overwrite", "--json"]
    )
    assert replaced.exit_code == 0, replaced.output
    assert json.loads(replaced.stdout)["path"] == "bed.nc"
    read_bed(out)
    assert _files_under(workdir / "runs") == []


def test_settle_out_into_missing_folder_is_refused(workdir: Path, fake_settle: list) -> None:
    (workdir / "small.toml").write_text(SMALL_BED)
    result = runner.invoke(app, ["settle", "small.toml", "--out", "no/such/bed.nc"])
    assert result.exit_code == 2
    assert_one_line_error(result.stderr, "does not exist")
    assert fake_settle == []


def test_real_console_entry_reports_one_line(tmp_path: Path) -> None:
    (tmp_path / "bad.toml").write_text("[bed.grains]\nd50 = -0.004\n")
    result = subprocess.run(
        [sys.executable, "-m", "bedsim", "config", "check", "bad.toml"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert result.stdout == ""
    assert_one_line_error(result.stderr, "bad.toml: bed.grains.d50 = -0.004: must be")
