"""Config models (SI, units in every description), TOML load/dump, normalisation, hashes.

Modules: ``base`` (the strict base every model inherits), ``models`` (what ``bedsim
settle`` reads: the bed, its grains, the fluid, settling), ``run_models`` (what
``bedsim run`` reads: flow, shelter, collisions, scene, run, outputs), ``sweep_models``
(what ``bedsim sweep`` reads), ``io`` (reading TOML files into models with one-line
errors, normalised TOML and the spec hashes), ``introspect`` (units, allowed values and
locations of fields, for the errors and the reference) and ``reference`` (the
generated table of docs/configuration.md).
"""

from bedsim.config.io import (
    bed_spec_hash,
    bed_spec_toml,
    load_config,
    load_run_or_settle_config,
    normalised_toml,
    spec_hash,
    validate_config,
    write_text_atomic,
)
from bedsim.config.models import BedSpec, FluidSpec, GrainSpec, SettleConfig, SettlingSpec
from bedsim.config.reference import config_reference_markdown
from bedsim.config.run_models import (
    BedFileRef,
    CollisionSpec,
    FlowSpec,
    OutputSpec,
    RunConfig,
    RunSpec,
    SaltationScene,
    ShelterSpec,
    TransportScene,
    config_model_for,
)

__all__ = [
    "BedFileRef",
    "BedSpec",
    "CollisionSpec",
    "FlowSpec",
    "FluidSpec",
    "GrainSpec",
    "OutputSpec",
    "RunConfig",
    "RunSpec",
    "SaltationScene",
    "SettleConfig",
    "SettlingSpec",
    "ShelterSpec",
    "TransportScene",
    "bed_spec_hash",
    "bed_spec_toml",
    "config_model_for",
    "config_reference_markdown",
    "load_config",
    "load_run_or_settle_config",
    "normalised_toml",
    "spec_hash",
    "validate_config",
    "write_text_atomic",
]
