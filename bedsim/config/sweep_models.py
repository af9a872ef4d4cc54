"""The config schema of a sweep: `SweepConfig`, what ``bedsim sweep SWEEP.toml`` reads.

A sweep file holds two tables:

- ``[base]``: a whole run spec (every table of a `RunConfig`: ``[base.bed]``,
  ``[base.flow]``, ``[base.run]``, ...), the run that every swept run starts from.
- ``[sweep]``: lists of values, each optional, and the folder of the runs::

      [sweep]
      tau_star = [0.05, 0.1, 0.2]   # or shear_stress = [...] (Pa), not both
      restitution = [0.2, 0.5]
      shelter_length = [4.0, 8.0]   # shelter.length, in grain diameters
      seed = [0, 1]                 # run.seed: only the saltation scene draws from it
      time_step = [0.002, 0.001]    # run.time_step (s), for a step-size study
      bed_seed = [1, 2, 3]          # bed.seed: replicates, each over its own settled bed
      out = "runs/sweeps/fig10"      # default runs/sweep-<sweep hash>

The runs are the cartesian product of the lists given, in the order of `SWEPT_FIELDS`
(the first list varies slowest), each list in the order written; a list left out keeps
the base's value. `bedsim.sweep.expand.expand` turns a sweep into its runs. All runs
share the base's ``[bed]`` and ``[fluid]``, hence one stored bed, except that each
``bed_seed`` settles its own bed (the base's bed spec with that seed), which is how a
transport run is replicated: a transport run draws no random numbers, so ``seed``
alone gives the same run again under another id.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, ValidationInfo, field_validator, model_validator

from bedsim.config.base import StrictModel, cross_field_error
from bedsim.config.introspect import unit_of
from bedsim.config.io import spec_hash
from bedsim.config.models import BedSpec
from bedsim.config.run_models import (
    CollisionSpec,
    FlowSpec,
    RunConfig,
    RunSpec,
    ShelterSpec,
)
from bedsim.textformat import toml_value

__all__ = ["SweepSpec", "SweepConfig", "SWEPT_FIELDS", "SWEEP_FOLDER_PREFIX", "sweep_hash"]

SWEPT_FIELDS: dict[str, tuple[str, str]] = {
    "tau_star": ("flow", "tau_star"),
    "shear_stress": ("flow", "shear_stress"),
    "restitution": ("collisions", "restitution"),
    "shelter_length": ("shelter", "length"),
    "seed": ("run", "seed"),
    "time_step": ("run", "time_step"),
    "bed_seed": ("bed", "seed"),
}
"""Each ``[sweep]`` list and the run config field (table, key) it sets, in product order."""

SWEEP_FOLDER_PREFIX = "sweep-"
"""A sweep without ``out`` goes to runs/<prefix><sweep hash>."""


def _items_like(model, name: str) -> Any:
    """The item type of a swept list: the field ``name`` of ``model`` with its bounds."""
    field = model.model_fields[name]
    plain = int if field.annotation is int else float
    return Annotated[(plain, *field.metadata)]


def _values(description: str, constraint: str = "unique values") -> Any:
    """The Field of a swept list: unset, or at least one value."""
    return Field(None, min_length=1, description=description, json_schema_extra={"constraint": constraint})


class SweepSpec(StrictModel):
    """``[sweep]``: the values to sweep (each list optional) and the runs' folder."""

    tau_star: list[_items_like(FlowSpec, "tau_star")] | None = _values(
        "Shields numbers tau* of the runs, each replacing the base's flow stress (1)",
        "unique values; not together with shear_stress")
    shear_stress: list[_items_like(FlowSpec, "shear_stress")] | None = _values(
        "Bed shear stresses tau_0 of the runs, each replacing the base's flow stress (Pa)",
        "unique values; not together with tau_star")
    restitution: list[_items_like(CollisionSpec, "restitution")] | None = _values(
        "Restitution coefficients Rn of the runs (collisions.restitution) (1)")
    shelter_length: list[_items_like(ShelterSpec, "length")] | None = _values(
        "Wake cone lengths of the runs (shelter.length), in grain diameters (1)")
    seed: list[_items_like(RunSpec, "seed")] | None = _values(
        "Random seeds of the runs (run.seed; a transport run draws none: replicate with bed_seed) (1)")
    time_step: list[_items_like(RunSpec, "time_step")] | None = _values(
        "Integration steps of the runs (run.time_step), for step-size studies (s)")
    bed_seed: list[_items_like(BedSpec, "seed")] | None = _values(
        "Seeds of the settled beds (bed.seed), one stored bed each: replicates of every run (1)",
        "unique values; the base's [bed] must be a bed spec, not a bed file")
    out: Path | None = Field(
        None,
        strict=False,
        description="Folder of the sweep, one subfolder per run id; unset = runs/sweep-<sweep hash> (1)",
    )

    @field_validator(*SWEPT_FIELDS, mode="after")
    @classmethod
    def _values_are_unique(cls, values: list[float] | None, info: ValidationInfo) -> list[float] | None:
        """No value twice in one list (it would be the same run twice)."""
        if values is not None:
            repeated = next((v for i, v in enumerate(values) if v in values[:i]), None)
            if repeated is not None:
                unit = unit_of(cls.model_fields[info.field_name])
                raise cross_field_error("", values, f"must hold each value once: {toml_value(repeated)} "
                                                    f"is given twice ({unit})")
        return values

    @model_validator(mode="after")
    def _one_stress_is_swept(self) -> SweepSpec:
        """tau_star and shear_stress exclude each other."""
        if self.tau_star is not None and self.shear_stress is not None:
            raise cross_field_error("shear_stress", self.shear_stress,
                                    "must not be given together with tau_star: sweep one of "
                                    "tau_star (1) and shear_stress (Pa)")
        return self

    def swept(self) -> dict[str, list[Any]]:
        """The lists given, by name, in product order."""
        return {name: getattr(self, name) for name in SWEPT_FIELDS if getattr(self, name) is not None}


class SweepConfig(StrictModel):
    """What ``bedsim sweep`` reads: a base run spec and the lists of values to sweep."""

    base: RunConfig = Field(default_factory=RunConfig, description="The run every swept run starts from")
    sweep: SweepSpec = Field(default_factory=SweepSpec, description="The values swept and the folder")

    @model_validator(mode="after")
    def _bed_seed_needs_a_bed_spec(self) -> SweepConfig:
        """bed_seed settles beds from the base's bed spec: a bed file has no spec to reseed."""
        if self.sweep.bed_seed is not None and not isinstance(self.base.bed, BedSpec):
            raise cross_field_error("sweep.bed_seed", self.sweep.bed_seed,
                                    "needs [base.bed] to be a bed spec (grain_count, seed, ...), "
                                    "not a bed file: a stored bed cannot be settled again with another seed")
        return self

    def folder(self) -> Path:
        """The sweep folder: ``[sweep] out``, else runs/sweep-<sweep hash>."""
        if self.sweep.out is not None:
            return self.sweep.out
        return Path("runs") / f"{SWEEP_FOLDER_PREFIX}{sweep_hash(self)}"

    def identity(self) -> SweepConfig:
        """This sweep without its ``out``: two specs of one sweep have the same identity."""
        return self.model_copy(update={"sweep": self.sweep.model_copy(update={"out": None})})


def sweep_hash(sweep: SweepConfig) -> str:
    """Content hash (16 hex digits) of the normalised sweep spec, its ``out`` left aside."""
    return spec_hash(sweep.identity())
