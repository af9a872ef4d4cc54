"""The config schema of a transport run: `RunConfig`, what ``bedsim run CONFIG.toml`` reads.

A run config holds the ``[bed]`` (an inline `BedSpec`, or ``{path = "..."}`` naming a
stored bed file) and the ``[fluid]`` of `SettleConfig`, beside its own tables:

- ``[flow]``: the bed shear stress, in Pa or as a Shields number, and the saltation layer.
- ``[collisions]``: restitution, collision rule and the speed that dislodges a grain.
- ``[shelter]``: the length of the wake cones.
- ``[run]``: duration, output interval, time step and seed.
- ``[scene]``: what is simulated, ``kind = "transport"`` (default) or ``"saltation"``.
- ``[output]``: which grains' trajectories and which snapshots are recorded.

All quantities are SI. `config_model_for` tells a run config from a settle config.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag, ValidationError, model_validator

from bedsim.config.base import StrictModel, cross_field_error, replace_default, require_exactly_one
from bedsim.codes import STANDARD_GRAVITY
from bedsim.config.models import BedSpec, CollisionModel, FluidSpec, SettleConfig

__all__ = [
    "BedFileRef",
    "FlowSpec",
    "CollisionSpec",
    "ShelterSpec",
    "RunSpec",
    "TransportScene",
    "SaltationScene",
    "OutputSpec",
    "RunConfig",
    "RUN_TABLES",
    "STANDARD_GRAVITY",
    "DEFAULT_SCENE_KIND",
    "config_model_for",
]


DEFAULT_SCENE_KIND = "transport"
"""The scene of a run config whose ``[scene]`` table (or its ``kind``) is left out."""


class BedFileRef(StrictModel):
    """``[bed]`` given as ``{path = "..."}``: a bed stored by ``bedsim settle``."""

    path: Path = Field(
        strict=False,
        description="Stored bed file written by bedsim settle, e.g. runs/beds/HASH.nc (1)",
    )
    bed_hash: str | None = Field(
        None,
        pattern=r"^[0-9a-f]{16}$",
        description="Bed hash the file must carry (16 hex digits); unset: any bed (1)",
    )


def _bed_form(value: Any) -> str:
    """Discriminator of ``[bed]``: "file" for a table with a ``path`` key, else "spec"."""
    if isinstance(value, BedFileRef) or (isinstance(value, dict) and "path" in value):
        return "file"
    return "spec"


_SHEAR_STRESS = ("shear_stress", "Pa")
_TAU_STAR = ("tau_star", "1")


class FlowSpec(StrictModel):
    """``[flow]``: the bed shear stress driving the run and the saltation layer's start.

    Exactly one of `shear_stress` and `tau_star` is set; giving `tau_star` in a file
    clears the default `shear_stress`, giving both is an error.
    """

    shear_stress: float | None = Field(
        10.0,
        gt=0.0,
        le=10000.0,
        description="Bed shear stress tau_0 driving the flow; unset when tau_star is given (Pa)",
        json_schema_extra={"constraint": "exactly one of shear_stress and tau_star"},
    )
    tau_star: float | None = Field(
        None,
        gt=0.0,
        le=10.0,
        description=(
            "Shields number tau* = tau_0 / ((rho_s - rho_f) g d50), instead of "
            "shear_stress (1)"
        ),
        json_schema_extra={"constraint": "exactly one of shear_stress and tau_star"},
    )
    initial_layer_velocity: float | None = Field(
        None,
        ge=0.0,
        le=100.0,
        description=(
            "Saltation-layer velocity U_s at t = 0; unset = the static-bed equilibrium "
            "value (m s-1)"
        ),
    )
    layer_thickness_floor: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description="Smallest saltation-layer thickness h_s; unset = the bed's d50 (m)",
    )

    @model_validator(mode="before")
    @classmethod
    def _tau_star_replaces_shear_stress(cls, data: Any) -> Any:
        """A given tau_star clears the default shear_stress; both given is an error."""
        return replace_default(data, _SHEAR_STRESS, _TAU_STAR)

    @model_validator(mode="after")
    def _one_stress_is_set(self) -> FlowSpec:
        """Exactly one of shear_stress and tau_star."""
        require_exactly_one(self, _SHEAR_STRESS, _TAU_STAR)
        return self

    def shear_stress_pa(
        self,
        grain_density: float,
        d50: float,
        fluid_density: float,
        gravity: float = STANDARD_GRAVITY,
    ) -> float:
        """The bed shear stress tau_0 (Pa); a tau_star is converted by
        tau_0 = tau* (rho_s - rho_f) g d50.

        grain_density rho_s and fluid_density rho_f (kg m-3), d50 (m), gravity g (m s-2).
        """
        if self.shear_stress is not None:
            return self.shear_stress
        assert self.tau_star is not None
        return self.tau_star * _shields_stress_scale(grain_density, d50, fluid_density, gravity)

    def tau_star_value(
        self,
        grain_density: float,
        d50: float,
        fluid_density: float,
        gravity: float = STANDARD_GRAVITY,
    ) -> float:
        """The Shields number tau* (1); a shear_stress is converted by
        tau* = tau_0 / ((rho_s - rho_f) g d50). Arguments as in `shear_stress_pa`."""
        if self.tau_star is not None:
            return self.tau_star
        assert self.shear_stress is not None
        return self.shear_stress / _shields_stress_scale(grain_density, d50, fluid_density, gravity)


def _shields_stress_scale(
    grain_density: float, d50: float, fluid_density: float, gravity: float
) -> float:
    """(rho_s - rho_f) g d50 (Pa): the stress at which tau* = 1. Raises ValueError unless
    it is positive (grains denser than the fluid, d50 > 0, g > 0)."""
    scale = (grain_density - fluid_density) * gravity * d50
    if not scale > 0.0:
        raise ValueError(
            f"(rho_s - rho_f) g d50 = {scale!r} Pa must be > 0: grain_density "
            f"{grain_density!r} must exceed fluid_density {fluid_density!r} (kg m-3)"
        )
    return scale


class CollisionSpec(StrictModel):
    """``[collisions]``: grain-grain collisions during the run and entrainment by impact."""

    restitution: float = Field(
        0.5,
        ge=0.0,
        le=1.0,
        description="Restitution coefficient of momentum Rn in grain collisions (1)",
    )
    model: CollisionModel = Field(
        "newton",
        description=(
            "Mobile-mobile collision rule: newton (momentum-conserving: the relative normal "
            "velocity reversed and scaled by Rn) or heald2004 (paper eq. 2.2 as printed, which "
            "loses (1 - Rn) of the pair's normal momentum) (1)"
        ),
    )
    impact_threshold: float = Field(
        0.05,
        ge=0.0,
        le=10.0,
        description=(
            "Impact speed above which a static grain struck out of its pocket is "
            "dislodged (m s-1)"
        ),
    )
    rest_speed: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description=(
            "Approach speed below which a contact is plastic and a held grain deposits; "
            "unset: 3 g' x 2 ms (0.0308 for quartz in water), at any step. The engine "
            "raises it to 3 g' time_step where that is larger (m s-1)"
        ),
    )


class ShelterSpec(StrictModel):
    """``[shelter]``: the wake cone each grain casts downstream (sheltering)."""

    length: float = Field(
        8.0,
        ge=0.0,
        le=64.0,
        description="Wake cone length l in grain diameters (1)",
    )
    exposure_height: float | None = Field(
        None,
        ge=0.0,
        le=1.0,
        description=(
            "Where a grain's exposure E is evaluated: this many radii above its centre, 1 its "
            "top; unset: the centre (eq. 2.5 as stated), as 0 (1)"
        ),
    )
    casters: Literal["all", "exposed"] | None = Field(
        None,
        description=(
            "Which grains cast wakes: all, every grain; exposed, only those that feel the "
            "flow (moving grains and static surface grains); unset: all (1)"
        ),
    )
    exposure_scales: Literal["velocity", "drag"] | None = Field(
        None,
        description=(
            "What a grain's exposure E scales: velocity, the fluid velocity it sees, E U_s "
            "(the paper's sec. 2e; drag ~ E^2 at high Re); drag, its drag at the layer's "
            "velocity U_s (eq. 2.1 as printed, drag ~ E); unset: velocity (1)"
        ),
    )


class RunSpec(StrictModel):
    """``[run]``: how long to run, how often to record, the step and the seed."""

    duration: float = Field(
        200.0,
        gt=0.0,
        le=1.0e6,
        description="Simulated time of the run (s)",
        json_schema_extra={"constraint": "a whole multiple of output_interval"},
    )
    output_interval: float = Field(
        0.05,
        gt=0.0,
        description="Interval between recorded diagnostics (transport rate, layer velocity) (s)",
        json_schema_extra={"constraint": "at most duration, a whole multiple of time_step"},
    )
    time_step: float = Field(
        2.0e-3,
        gt=0.0,
        le=0.01,
        description="Integration time step (s)",
    )
    seed: int = Field(
        0,
        ge=0,
        le=2**63 - 1,
        description="Seed of the random generator of the run (1)",
    )

    @model_validator(mode="after")
    def _output_interval_fits(self) -> RunSpec:
        """time_step <= output_interval <= duration."""
        if self.output_interval > self.duration:
            raise cross_field_error(
                "output_interval",
                self.output_interval,
                f"must be <= duration = {self.duration!r} (s)",
            )
        if self.output_interval < self.time_step:
            raise cross_field_error(
                "output_interval",
                self.output_interval,
                f"must be >= time_step = {self.time_step!r} (s)",
            )
        for name, value, unit in (("output_interval", self.output_interval, self.time_step),
                                  ("duration", self.duration, self.output_interval)):
            if not whole_multiple(value, unit):
                of = "time_step" if name == "output_interval" else "output_interval"
                raise cross_field_error(name, value, f"must be a whole multiple of {of} = {unit!r} (s)")
        return self


MULTIPLE_TOLERANCE = 1e-9
"""Relative slack when checking that one interval is a whole multiple of another (1)."""


def whole_multiple(value: float, unit: float) -> bool:
    """True when ``value`` is a whole number (>= 1) of ``unit``s, to MULTIPLE_TOLERANCE."""
    count = round(value / unit)
    return count >= 1 and abs(value - count * unit) <= MULTIPLE_TOLERANCE * value


_SCENE_KIND_DESCRIPTION = (
    "What is simulated: transport (the flow over the whole bed) or saltation (single "
    "grains released over the fixed bed in a fixed layer velocity) (1)"
)


class TransportScene(StrictModel):
    """``[scene]`` with ``kind = "transport"`` (the default): bedload transport."""

    kind: Literal["transport"] = Field(DEFAULT_SCENE_KIND, description=_SCENE_KIND_DESCRIPTION)


class SaltationScene(StrictModel):
    """``[scene]`` with ``kind = "saltation"``: single grains hop over a fixed bed."""

    kind: Literal["saltation"] = Field(description=_SCENE_KIND_DESCRIPTION)
    layer_velocity: float = Field(
        0.8,
        gt=0.0,
        le=100.0,
        description="Fixed saltation-layer velocity U_s that drives the released grains (m s-1)",
    )
    grain_diameters: list[Annotated[float, Field(ge=1e-5, le=0.1)]] = Field(
        default_factory=lambda: [0.004],
        min_length=1,
        max_length=100,
        description="Diameters of the grains released, one trajectory each (m)",
    )
    release_height: float = Field(
        0.004,
        ge=0.0,
        le=1.0,
        description="Release height above the top of the highest bed grain (m)",
    )
    trajectory_interval: float = Field(
        0.002,
        gt=0.0,
        le=1.0,
        description="Interval between recorded points of each trajectory (s)",
        json_schema_extra={"constraint": "a whole multiple of run.time_step"},
    )


def _scene_kind(value: Any) -> str:
    """Discriminator of ``[scene]``: its ``kind``, "transport" when left out.

    An unknown kind is passed on as written; pydantic then refuses it as a tag that
    matches no scene, which `bedsim.config.io` reports as ``scene.kind = ...: must be
    one of "transport", "saltation"``.
    """
    if isinstance(value, dict):
        return str(value.get("kind", DEFAULT_SCENE_KIND))
    return str(getattr(value, "kind", DEFAULT_SCENE_KIND))


class OutputSpec(StrictModel):
    """``[output]``: what a run records besides the diagnostics."""

    trajectory_grains: list[Annotated[int, Field(ge=0)]] = Field(
        default_factory=list,
        description="Indices of bed grains whose trajectories are recorded (1)",
    )
    trajectory_interval: float = Field(
        0.002,
        gt=0.0,
        description="Interval between recorded points of those trajectories (s)",
        json_schema_extra={"constraint": "a whole multiple of run.time_step"},
    )
    snapshot_interval: float | None = Field(
        None,
        gt=0.0,
        description="Interval between snapshots of every grain; unset = no snapshots (s)",
        json_schema_extra={"constraint": "a whole multiple of run.time_step"},
    )


class RunConfig(StrictModel):
    """What ``bedsim run`` reads: the bed, the fluid, the flow and how to run."""

    bed: Annotated[
        Annotated[BedSpec, Tag("spec")] | Annotated[BedFileRef, Tag("file")],
        Discriminator(_bed_form),
    ] = Field(
        default_factory=BedSpec,
        description='The bed: a bed spec to settle, or a stored bed file {path = "..."}',
    )
    fluid: FluidSpec = Field(default_factory=FluidSpec, description="The fluid")
    flow: FlowSpec = Field(default_factory=FlowSpec, description="The driving flow")
    collisions: CollisionSpec = Field(
        default_factory=CollisionSpec, description="Grain collisions"
    )
    shelter: ShelterSpec = Field(default_factory=ShelterSpec, description="Sheltering")
    run: RunSpec = Field(default_factory=RunSpec, description="Duration, step and seed")
    scene: Annotated[
        Annotated[TransportScene, Tag("transport")]
        | Annotated[SaltationScene, Tag("saltation")],
        Discriminator(_scene_kind),
    ] = Field(default_factory=TransportScene, description="What is simulated")
    output: OutputSpec = Field(default_factory=OutputSpec, description="What is recorded")

    @model_validator(mode="after")
    def _sampling_fits_the_step(self) -> RunConfig:
        """Trajectory (when any are recorded) and snapshot intervals are whole multiples
        of run.time_step."""
        dt = self.run.time_step
        checks = [("output.snapshot_interval", self.output.snapshot_interval)]
        if self.output.trajectory_grains:
            checks.append(("output.trajectory_interval", self.output.trajectory_interval))
        if isinstance(self.scene, SaltationScene):
            checks.append(("scene.trajectory_interval", self.scene.trajectory_interval))
        for name, value in checks:
            if value is not None and not whole_multiple(value, dt):
                raise cross_field_error(name, value, f"must be a whole multiple of run.time_step = {dt!r} (s)")
        return self

    @model_validator(mode="after")
    def _inline_bed_settles(self) -> RunConfig:
        """An inline bed passes the rules of `SettleConfig` with this fluid (grains sink)."""
        try:
            self.settle_config()
        except ValidationError as error:
            detail = error.errors(include_url=False)[0]
            context = detail.get("ctx") or {}
            raise cross_field_error(
                context.get("field", ""),
                context.get("value", detail["input"]),
                context.get("allowed", detail["msg"]),
            ) from None
        return self

    def settle_config(self) -> SettleConfig | None:
        """The `SettleConfig` of an inline bed (its [bed] and [fluid]); None for a bed file."""
        if isinstance(self.bed, BedFileRef):
            return None
        return SettleConfig(bed=self.bed, fluid=self.fluid)


RUN_TABLES = tuple(name for name in RunConfig.model_fields if name not in SettleConfig.model_fields)
"""The tables only a run config has: flow, collisions, shelter, run, scene, output."""


def config_model_for(data: Any) -> type[RunConfig | SettleConfig]:
    """The model a parsed TOML mapping is meant as: `RunConfig` if it has any of
    `RUN_TABLES`, else `SettleConfig`."""
    if isinstance(data, dict) and any(name in data for name in RUN_TABLES):
        return RunConfig
    return SettleConfig
