"""Run config contract: defaults, forms of [bed] and [scene], tau* in Pa, one-line errors."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bedsim.cli import app
from bedsim.config.introspect import iter_fields, unit_of
from bedsim.config.io import load_config, normalised_toml, spec_hash, validate_config
from bedsim.config.models import BedSpec, SettleConfig
from bedsim.config.reference import config_reference_markdown
from bedsim.config.run_models import (
    BedFileRef,
    FlowSpec,
    RunConfig,
    SaltationScene,
    TransportScene,
    config_model_for,
)
from bedsim.errors import ConfigError

from cli_helpers import assert_one_line_error

pytestmark = pytest.mark.contract

runner = CliRunner()

FULL_RUN = """
[bed]
grain_count = 2000
length_x = 0.05
length_y = 0.04
seed = 11

[bed.grains]
density = 2500
d_min = 0.003
d_max = 0.005
d50 = 0.004
sigma_g = 1.1

[fluid]
density = 1000
drag_law = "schiller_naumann"

[flow]
tau_star = 0.08
initial_layer_velocity = 0.3
layer_thickness_floor = 0.002

[collisions]
restitution = 0.4
model = "newton"
impact_threshold = 0.1

[shelter]
length = 6

[run]
duration = 20
output_interval = 0.1
time_step = 1e-3
seed = 5

[scene]
kind = "saltation"
layer_velocity = 1.2
grain_diameters = [0.003, 0.006]
release_height = 0.002
trajectory_interval = 0.002

[output]
trajectory_grains = [0, 17]
trajectory_interval = 0.01
snapshot_interval = 1
"""


def _load(text: str, tmp_path: Path, name: str = "run.toml") -> RunConfig:
    path = tmp_path / name
    path.write_text(text)
    return load_config(path, RunConfig)


def test_defaults_validate() -> None:
    cfg = RunConfig()
    assert cfg.bed == BedSpec() and cfg.scene == TransportScene()
    assert (cfg.flow.shear_stress, cfg.flow.tau_star) == (10.0, None)
    assert (cfg.flow.initial_layer_velocity, cfg.flow.layer_thickness_floor) == (None, None)
    assert (cfg.collisions.restitution, cfg.collisions.model) == (0.5, "newton")
    assert cfg.collisions.impact_threshold == 0.05 and cfg.shelter.length == 8.0
    assert (cfg.run.duration, cfg.run.output_interval) == (200.0, 0.05)
    assert (cfg.run.time_step, cfg.run.seed) == (2.0e-3, 0)
    assert cfg.output.trajectory_grains == [] and cfg.output.snapshot_interval is None
    assert validate_config({}, RunConfig) == cfg
    assert cfg.settle_config() == SettleConfig()


def test_full_file_round_trips_through_normalised_toml(tmp_path: Path) -> None:
    cfg = _load(FULL_RUN, tmp_path)
    assert isinstance(cfg.scene, SaltationScene) and cfg.scene.grain_diameters == [0.003, 0.006]
    assert cfg.output.trajectory_grains == [0, 17] and cfg.shelter.length == 6.0
    text = normalised_toml(cfg)
    again = _load(text, tmp_path, "normalised.toml")
    assert again == cfg
    assert normalised_toml(again) == text
    assert spec_hash(again) == spec_hash(cfg)
    assert spec_hash(cfg) != spec_hash(RunConfig())


def test_bed_file_form_parses_and_round_trips(tmp_path: Path) -> None:
    cfg = _load('[bed]\npath = "runs/beds/abc.nc"\n[run]\nseed = 2\n', tmp_path)
    assert cfg.bed == BedFileRef(path=Path("runs/beds/abc.nc"))
    assert cfg.settle_config() is None
    text = normalised_toml(cfg)
    assert tomllib.loads(text)["bed"] == {"path": "runs/beds/abc.nc"}
    assert spec_hash(_load(text, tmp_path, "again.toml")) == spec_hash(cfg)


def test_tau_star_clears_shear_stress_and_converts_to_pa() -> None:
    cfg = validate_config({"flow": {"tau_star": 0.1}}, RunConfig)
    assert (cfg.flow.shear_stress, cfg.flow.tau_star) == (None, 0.1)
    assert "shear_stress" not in normalised_toml(cfg)
    # tau_0 = tau* (rho_s - rho_f) g d50 = 0.1 * 1650 * 9.81 * 0.004 = 6.4746 Pa
    stress = cfg.flow.shear_stress_pa(grain_density=2650.0, d50=0.004, fluid_density=1000.0)
    assert stress == pytest.approx(6.4746, rel=1e-12)
    by_pa = FlowSpec(shear_stress=6.4746)
    assert by_pa.shear_stress_pa(2650.0, 0.004, 1000.0) == 6.4746
    assert by_pa.tau_star_value(2650.0, 0.004, 1000.0) == pytest.approx(0.1, rel=1e-12)
    assert cfg.flow.tau_star_value(2650.0, 0.004, 1000.0) == 0.1
    with pytest.raises(ValueError, match="must exceed fluid_density"):
        cfg.flow.shear_stress_pa(1000.0, 0.004, 1000.0)


def test_saltation_scene_parses_with_its_defaults() -> None:
    cfg = validate_config({"scene": {"kind": "saltation"}}, RunConfig)
    assert cfg.scene == SaltationScene(kind="saltation")
    assert (cfg.scene.layer_velocity, cfg.scene.grain_diameters) == (0.8, [0.004])
    assert (cfg.scene.release_height, cfg.scene.trajectory_interval) == (0.004, 0.002)
    assert tomllib.loads(normalised_toml(cfg))["scene"]["kind"] == "saltation"
    assert validate_config({"scene": {}}, RunConfig).scene == TransportScene()


BAD_RUNS: list[tuple[str, str, str]] = [
    # (id, TOML text, the message after "run.toml: ")
    (
        "shear stress zero",
        "[flow]\nshear_stress = 0\n",
        "flow.shear_stress = 0: must be a finite number > 0 and <= 10000 (Pa)",
    ),
    (
        "shear stress nan",
        "[flow]\nshear_stress = nan\n",
        "flow.shear_stress = nan: must be a finite number > 0 and <= 10000 (Pa)",
    ),
    (
        "shear stress and tau_star",
        "[flow]\nshear_stress = 5.0\ntau_star = 0.1\n",
        "flow.tau_star = 0.1: must not be given together with shear_stress: set exactly "
        "one of shear_stress (Pa) and tau_star (1)",
    ),
    (
        "restitution above 1",
        "[collisions]\nrestitution = 1.5\n",
        "collisions.restitution = 1.5: must be a finite number >= 0 and <= 1 (1)",
    ),
    (
        "restitution below 0",
        "[collisions]\nrestitution = -0.1\n",
        "collisions.restitution = -0.1: must be a finite number >= 0 and <= 1 (1)",
    ),
    (
        "negative shelter length",
        "[shelter]\nlength = -1.0\n",
        "shelter.length = -1.0: must be a finite number >= 0 and <= 64 (1)",
    ),
    (
        "unknown exposure reading",
        '[shelter]\nexposure_scales = "lift"\n',
        'shelter.exposure_scales = "lift": must be one of "velocity", "drag"',
    ),
    (
        "output interval above duration",
        "[run]\nduration = 1.0\noutput_interval = 2.0\n",
        "run.output_interval = 2.0: must be <= duration = 1.0 (s)",
    ),
    (
        "output interval below time step",
        "[run]\noutput_interval = 1e-3\n",
        "run.output_interval = 0.001: must be >= time_step = 0.002 (s)",
    ),
    (
        "output interval not a whole number of steps",
        "[run]\noutput_interval = 0.005\n",
        "run.output_interval = 0.005: must be a whole multiple of time_step = 0.002 (s)",
    ),
    (
        "duration not a whole number of output intervals",
        "[run]\nduration = 1.01\n",
        "run.duration = 1.01: must be a whole multiple of output_interval = 0.05 (s)",
    ),
    (
        "trajectory interval not a whole number of steps",
        "[output]\ntrajectory_grains = [1]\ntrajectory_interval = 0.003\n",
        "output.trajectory_interval = 0.003: must be a whole multiple of run.time_step = 0.002 (s)",
    ),
    (
        "unknown scene kind",
        '[scene]\nkind = "dune"\n',
        'scene.kind = "dune": must be one of "transport", "saltation"',
    ),
    (
        "bed path with an extra key",
        '[bed]\npath = "runs/beds/abc.nc"\ngrain_count = 5\n',
        "bed.grain_count: unknown key (allowed: path, bed_hash)",
    ),
    ("bed path not a string", "[bed]\npath = 3\n", "bed.path = 3: must be a file path string (1)"),
    (
        "inline bed spec",
        "[bed.grains]\nd50 = -0.004\n[run]\nseed = 1\n",
        "bed.grains.d50 = -0.004: must be a finite number >= 1e-05 and <= 0.1 (m)",
    ),
    (
        "grains lighter than fluid",
        "[bed.grains]\ndensity = 1100.0\n[fluid]\ndensity = 1200.0\n",
        "bed.grains.density = 1100.0: must exceed fluid.density = 1200.0 (kg m-3)",
    ),
    (
        "saltation grain too large",
        '[scene]\nkind = "saltation"\ngrain_diameters = [0.004, 0.5]\n',
        "scene.grain_diameters[1] = 0.5: must be a finite number >= 1e-05 and <= 0.1 (m)",
    ),
    (
        "no saltation grains",
        '[scene]\nkind = "saltation"\ngrain_diameters = []\n',
        "scene.grain_diameters = []: must be a list of 1 to 100 items, each a finite "
        "number >= 1e-05 and <= 0.1 (m)",
    ),
    (
        "saltation key in a transport scene",
        "[scene]\nlayer_velocity = 1.0\n",
        "scene.layer_velocity: unknown key (allowed: kind)",
    ),
    (
        "negative trajectory grain",
        "[output]\ntrajectory_grains = [3, -1]\n",
        "output.trajectory_grains[1] = -1: must be an integer >= 0 (1)",
    ),
]


@pytest.mark.parametrize(
    ("text", "expected"), [c[1:] for c in BAD_RUNS], ids=[c[0] for c in BAD_RUNS]
)
def test_bad_run_config_names_file_field_value_and_range(
    text: str, expected: str, tmp_path: Path
) -> None:
    path = tmp_path / "run.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_config(path, RunConfig)
    message = str(caught.value)
    assert message.startswith(f"{path}: {expected}"), message
    assert "\n" not in message


def test_every_run_field_has_a_unit_and_a_reference_row() -> None:
    table = config_reference_markdown(RunConfig)
    rows = {line.split("|")[1].strip(): line for line in table.splitlines()[2:]}
    for dotted, _owner, _name, info in iter_fields(RunConfig):
        assert unit_of(info), f"{dotted}: description lacks '(unit)'"
        assert f"`{dotted}`" in rows, dotted
    assert len(rows) == len(table.splitlines()) - 2, "a key is listed twice"
    assert '(only in the "file" form of [bed])' in rows["`bed.path`"]
    assert '(only in the "spec" form of [bed])' in rows["`bed.grains.d50`"]
    assert 'one of "transport", "saltation"' in rows["`scene.kind`"]
    assert '`"transport"`' in rows["`scene.kind`"]
    assert '(only where scene.kind = "saltation")' in rows["`scene.layer_velocity`"]
    assert "| `flow.shear_stress` | Pa | `10.0` |" in rows["`flow.shear_stress`"]


def test_config_model_is_chosen_by_the_tables() -> None:
    assert config_model_for({"bed": {}, "fluid": {}}) is SettleConfig
    for table in ("flow", "collisions", "shelter", "run", "scene", "output"):
        assert config_model_for({"bed": {}, table: {}}) is RunConfig


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_config_check_prints_a_run_config(workdir: Path) -> None:
    (workdir / "run.toml").write_text("[flow]\ntau_star = 0.05\n[run]\nduration = 10\n")
    result = runner.invoke(app, ["config", "check", "run.toml"])
    assert result.exit_code == 0, result.output
    printed = tomllib.loads(result.stdout)
    assert printed["flow"] == {"tau_star": 0.05}
    assert validate_config(printed, RunConfig) == load_config("run.toml", RunConfig)
    assert "valid" in result.stderr and "bed hash" in result.stderr


def test_config_check_of_a_bed_file_run_names_the_file(workdir: Path) -> None:
    (workdir / "run.toml").write_text('[bed]\npath = "runs/beds/abc.nc"\n[shelter]\nlength = 4\n')
    result = runner.invoke(app, ["config", "check", "run.toml"])
    assert result.exit_code == 0, result.output
    assert tomllib.loads(result.stdout)["bed"] == {"path": "runs/beds/abc.nc"}
    assert "bed file runs/beds/abc.nc" in result.stderr


def test_config_check_refuses_a_bad_run_config(workdir: Path) -> None:
    (workdir / "bad.toml").write_text('[scene]\nkind = "dune"\n')
    result = runner.invoke(app, ["config", "check", "bad.toml"])
    assert result.exit_code == 2, result.output
    assert_one_line_error(result.stderr, 'bad.toml: scene.kind = "dune": must be one of')
    assert result.stdout == ""


DEFAULT_RUN_HASH = "6023a9f8fb8fe81a"
"""spec_hash of the default run config (newton collisions, the paper's bed)."""
DEFAULT_BED_HASH = "45744197e87ae040"
"""bed_spec_hash of the default bed: the paper's, the key of every stored copy of it."""


def test_the_default_configs_keep_their_hashes():
    """A stored bed and a finished run are found again by these hashes. A new option
    that defaults to a value (not to unset) would change them and orphan every stored
    bed, run and sweep; change them only with the physics of a default."""
    from bedsim.config.io import bed_spec_hash

    assert bed_spec_hash(SettleConfig()) == DEFAULT_BED_HASH
    assert spec_hash(RunConfig()) == DEFAULT_RUN_HASH
