"""Config contract: paper defaults, strictness, normalised TOML round trips, hashes."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from pydantic import Field, ValidationError

from bedsim.atomic import atomic_output, is_leftover, remove_leftovers
from bedsim.config.base import StrictModel, table_models
from bedsim.config.introspect import iter_fields, unit_of
from bedsim.config.io import (
    bed_spec_hash,
    load_config,
    normalised_toml,
    spec_hash,
    validate_config,
    write_text_atomic,
)
from bedsim.config.models import BedSpec, FluidSpec, GrainSpec, SettleConfig, SettlingSpec
from bedsim.config.reference import config_reference_markdown
from bedsim.errors import ConfigError

pytestmark = pytest.mark.contract

REPO = Path(__file__).resolve().parents[1]
PAPER_BED = REPO / "configs" / "paper_bed.toml"


def _tables(model: type = SettleConfig, prefix: str = "") -> list[str]:
    """Dotted paths of every table in the schema ("" = top level)."""
    found = [prefix]
    for name, info in model.model_fields.items():
        for sub in table_models(info.annotation):
            found += _tables(sub, f"{prefix}{name}.")
    return found


def _nest(dotted: str, leaf: dict) -> dict:
    """{"a": {"b": leaf}} for "a.b."."""
    data = leaf
    for part in reversed([p for p in dotted.split(".") if p]):
        data = {part: data}
    return data


def test_defaults_are_the_papers_bed() -> None:
    cfg = SettleConfig()
    bed, grains, settling, fluid = cfg.bed, cfg.bed.grains, cfg.bed.settling, cfg.fluid
    assert (bed.grain_count, bed.depth) == (50000, None)
    assert (bed.length_x, bed.length_y, bed.seed) == (0.2, 0.2, 20040615)
    assert grains.density == 2650.0
    assert (grains.d_min, grains.d50, grains.d_max, grains.sigma_g) == (0.002, 0.004, 0.008, 1.33)
    assert (settling.batch_size, settling.restitution) == (1000, 0.5)
    assert (settling.collision_model, settling.time_step) == ("heald2004", 2.0e-3)
    assert (fluid.density, fluid.kinematic_viscosity) == (1000.0, 1.0e-6)
    assert (fluid.drag_law, fluid.added_mass_coefficient) == ("clift_gauvin", 0.5)


def test_paper_bed_file_is_the_default() -> None:
    assert load_config(PAPER_BED) == SettleConfig()


def test_paper_bed_file_sets_every_field() -> None:
    data = tomllib.loads(PAPER_BED.read_text())
    for dotted, _owner, _name, _info in iter_fields(SettleConfig):
        if dotted == "bed.depth":
            continue
        node = data
        for part in dotted.split("."):
            assert part in node, f"{dotted} missing from {PAPER_BED.name}"
            node = node[part]


ROUND_TRIP_CONFIGS = [
    SettleConfig(),
    SettleConfig(bed=BedSpec(depth=0.08)),
    SettleConfig(
        bed=BedSpec(
            grain_count=200,
            length_x=0.05,
            length_y=0.03,
            seed=7,
            grains=GrainSpec(density=2500, d_min=0.001, d_max=0.002, d50=0.0015, sigma_g=1.0),
            settling=SettlingSpec(batch_size=10, restitution=0.0, collision_model="newton"),
        ),
        fluid=FluidSpec(density=1020.0, kinematic_viscosity=1.3e-6, drag_law="stokes"),
    ),
]


@pytest.mark.parametrize("cfg", ROUND_TRIP_CONFIGS)
def test_normalised_toml_round_trips(cfg: SettleConfig, tmp_path: Path) -> None:
    text = normalised_toml(cfg)
    assert validate_config(tomllib.loads(text)) == cfg
    path = tmp_path / "cfg.toml"
    write_text_atomic(path, text)
    again = load_config(path)
    assert again == cfg
    assert normalised_toml(again) == text
    assert spec_hash(again) == spec_hash(cfg)


def test_depth_clears_grain_count_and_is_omitted_when_unset() -> None:
    by_depth = SettleConfig(bed=BedSpec(depth=0.08))
    assert by_depth.bed.grain_count is None
    assert "grain_count" not in normalised_toml(by_depth)
    assert "depth" not in normalised_toml(SettleConfig())


def test_hash_is_stable_under_reformatting() -> None:
    plain = """
[bed]
grain_count = 1000
seed = 3
[bed.grains]
density = 2650.0
d50 = 0.004
[fluid]
density = 1000.0
"""
    reformatted = """
# same bed, other spelling
fluid = { density = 1000 }
[bed]
seed = 3                      # ints for floats, keys reordered, inline tables
grains = { d50 = 4e-3, density = 2650 }
grain_count = 1_000
"""
    a = validate_config(tomllib.loads(plain))
    b = validate_config(tomllib.loads(reformatted))
    assert a == b
    assert normalised_toml(a) == normalised_toml(b)
    assert spec_hash(a) == spec_hash(b)
    assert bed_spec_hash(a) == bed_spec_hash(b)
    assert len(spec_hash(a)) == 16 and int(spec_hash(a), 16) >= 0


def test_hash_changes_with_any_value() -> None:
    base = SettleConfig()
    assert spec_hash(SettleConfig(bed=BedSpec(seed=1))) != spec_hash(base)
    assert spec_hash(SettleConfig(fluid=FluidSpec(drag_law="stokes"))) != spec_hash(base)
    assert bed_spec_hash(base) == spec_hash(base)


def test_ints_are_taken_for_floats_and_stored_as_floats() -> None:
    cfg = validate_config({"bed": {"grains": {"density": 2650}}})
    assert isinstance(cfg.bed.grains.density, float)


@pytest.mark.parametrize("table", _tables())
def test_unknown_keys_are_rejected_at_every_level(table: str) -> None:
    with pytest.raises(ConfigError) as caught:
        validate_config(_nest(table, {"no_such_key": 1}), source="x.toml")
    message = str(caught.value)
    assert message.startswith(f"x.toml: {table}no_such_key: unknown key (allowed: ")
    assert "\n" not in message


@pytest.mark.parametrize(
    "value", [True, "0.004", float("nan"), float("inf"), -float("inf"), [0.004], {"a": 1}]
)
def test_floats_reject_bools_strings_and_non_finite(value: object) -> None:
    with pytest.raises(ConfigError, match=r"bed\.grains\.d50 = .*: must be a finite number"):
        validate_config({"bed": {"grains": {"d50": value}}})


def test_ints_reject_floats_and_bools() -> None:
    for value in (1000.0, True, "1000"):
        with pytest.raises(ConfigError, match=r"bed\.grain_count = .*: must be an integer"):
            validate_config({"bed": {"grain_count": value}})


def test_models_are_frozen() -> None:
    cfg = SettleConfig()
    with pytest.raises(ValidationError):
        cfg.bed.grains.d50 = 0.003  # type: ignore[misc]


def test_every_field_description_ends_with_a_unit() -> None:
    for dotted, _owner, _name, info in iter_fields(SettleConfig):
        assert unit_of(info), f"{dotted}: description lacks '(unit)'"


def test_a_field_without_unit_cannot_be_declared() -> None:
    with pytest.raises(TypeError, match="must end with its unit"):

        class Unitless(StrictModel):  # noqa: F841
            speed: float = Field(1.0, description="A speed without unit")


def test_reference_lists_every_field_with_unit_and_default() -> None:
    table = config_reference_markdown(SettleConfig)
    rows = {line.split("|")[1].strip(): line for line in table.splitlines()[2:]}
    for dotted, _owner, _name, info in iter_fields(SettleConfig):
        assert f"`{dotted}`" in rows, dotted
    assert "| `bed.grains.d50` | m | `0.004` |" in rows["`bed.grains.d50`"]
    assert "kg m-3" in rows["`fluid.density`"]


def test_write_text_atomic_replaces_and_leaves_no_temporaries(tmp_path: Path) -> None:
    target = tmp_path / "a.toml"
    write_text_atomic(target, "x = 1\n")
    write_text_atomic(target, "x = 2\n")
    assert target.read_text() == "x = 2\n"
    assert [p.name for p in tmp_path.iterdir()] == ["a.toml"]


def test_an_atomic_write_flushes_the_file_before_its_rename_and_the_folder_after(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Durable as well as atomic: the bytes reach the disk before the name points at
    them, and the folder entry after the rename (else a power loss can leave the old
    file, or an empty name, after a write that returned)."""
    import os

    import bedsim.atomic as atomic

    events: list[tuple[str, str]] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd: int) -> None:
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        real_fsync(fd)

    def replace(source, target) -> None:
        events.append(("rename", str(target)))
        real_replace(source, target)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    monkeypatch.setattr(atomic.os, "replace", replace)
    target = tmp_path / "a.toml"
    write_text_atomic(target, "x = 1\n")
    assert [kind for kind, _ in events] == ["fsync", "rename", "fsync"]
    assert Path(events[0][1]).name.startswith(".a.toml.")
    assert events[1][1] == str(target) and events[2][1] == str(tmp_path)


def test_only_the_temporaries_of_killed_writes_of_a_file_are_its_leftovers(tmp_path: Path) -> None:
    target = tmp_path / "a.toml"
    with pytest.raises(KeyboardInterrupt), atomic_output(target) as temporary:
        temporary.write_text("x = 1\n")
        kept = tmp_path / f"{temporary.name}.kept"  # what a SIGKILL would leave
        kept.write_bytes(temporary.read_bytes())
        raise KeyboardInterrupt
    kept.rename(tmp_path / kept.name.removesuffix(".kept"))
    others = [tmp_path / name for name in (".b.toml.0123456789ab.tmp", "a.toml.0123456789ab.tmp",
                                            ".a.toml.0123.tmp", "notes.txt")]
    for other in others:
        other.write_text("mine\n")
    [leftover] = [p for p in tmp_path.iterdir() if is_leftover(p, "a.toml")]
    assert leftover.name.startswith(".a.toml.") and is_leftover(others[0])
    assert not any(is_leftover(p) for p in others[1:])
    remove_leftovers(target)
    assert not leftover.exists() and all(p.exists() for p in others)


def test_error_paths_through_a_discriminated_union_name_the_intended_form() -> None:
    """A later run config holds [bed] as a spec or {path = ...}: paths must stay clean."""
    from typing import Annotated, Any

    from pydantic import Discriminator, Tag

    class StoredBed(StrictModel):
        path: str = Field(description="Stored bed file (path)")

    def form(value: Any) -> str:
        if isinstance(value, StoredBed) or (isinstance(value, dict) and "path" in value):
            return "file"
        return "spec"

    class RunLike(StrictModel):
        bed: Annotated[
            Annotated[BedSpec, Tag("spec")] | Annotated[StoredBed, Tag("file")],
            Discriminator(form),
        ] = Field(default_factory=BedSpec, description="The bed")
        fluid: FluidSpec = Field(default_factory=FluidSpec, description="The fluid")

    cases = {
        "bed.path = 3: must be a string (path)": {"bed": {"path": 3}},
        "bed.grains.d50 = -1: must be a finite number": {"bed": {"grains": {"d50": -1}}},
        "bed.pth: unknown key (allowed: grain_count,": {"bed": {"pth": "x"}},
    }
    for expected, data in cases.items():
        with pytest.raises(ConfigError) as caught:
            validate_config(data, RunLike, "run.toml")
        assert str(caught.value).startswith(f"run.toml: {expected}"), str(caught.value)
    assert validate_config({"bed": {"path": "b.nc"}}, RunLike).bed == StoredBed(path="b.nc")
    assert bed_spec_hash(RunLike()) == bed_spec_hash(SettleConfig())


@pytest.mark.parametrize("path", sorted((REPO / "configs").rglob("*.toml")),
                         ids=lambda p: str(p.relative_to(REPO / "configs")))
def test_every_shipped_config_is_valid(path: Path) -> None:
    from bedsim.config.io import load_run_or_settle_config
    from bedsim.config.sweep_models import SweepConfig
    from bedsim.sweep.expand import expand

    if "sweep" in tomllib.loads(path.read_text()):
        assert expand(load_config(path, SweepConfig)), f"{path.name} sweeps no run"
    else:
        load_run_or_settle_config(path)
