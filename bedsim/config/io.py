"""Loading, normalising and hashing configs.

- `load_config` reads a TOML file into a strict model; every failure (no file, bad TOML,
  unknown key, bad value) becomes ONE `ConfigError` line naming the file, the dotted
  field path, the offending value and what is allowed, with its unit.
  `load_run_or_settle_config` does the same, taking the model from the file's tables.
- `normalised_toml` writes a config with every field present and defaults filled, in the
  models' declaration order, so that configs that mean the same thing print the same.
- `spec_hash` / `bed_spec_hash` are content hashes of that text: ``2650`` and ``2650.0``,
  or keys in another order, hash the same.
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from typing import Any, TypeVar

import tomli_w
from pydantic import BaseModel, ValidationError

from bedsim.atomic import write_text_atomic
from bedsim.config.base import CROSS_FIELD_ERROR_TYPE, table_models
from bedsim.config.introspect import (
    allowed_text,
    discriminator_key,
    item_allowed_text,
    resolve_location,
    tagged_table_models,
)
from bedsim.config.models import BedSpec, SettleConfig
from bedsim.config.run_models import RunConfig, config_model_for
from bedsim.errors import ConfigError
from bedsim.textformat import toml_value

__all__ = [
    "load_config",
    "load_run_or_settle_config",
    "validate_config",
    "config_error",
    "config_dict",
    "normalised_toml",
    "spec_hash",
    "bed_spec_toml",
    "bed_spec_hash",
    "write_text_atomic",
    "HASH_LENGTH",
]

ModelT = TypeVar("ModelT", bound=BaseModel)

HASH_LENGTH = 16
"""Hex digits kept of a sha256 content hash."""

_TYPE_MISMATCH_ERRORS = {"model_type", "model_attributes_type", "dict_type"}


def load_config(path: str | os.PathLike[str], model: type[ModelT] = SettleConfig) -> ModelT:
    """Read TOML file `path` and validate it as `model` (default `SettleConfig`).

    Raises ConfigError (one line) for a missing or unreadable file, invalid TOML, an
    unknown key at any level, or any value that the model refuses.
    """
    source = os.fspath(path)
    return validate_config(_read_toml(source), model, source)


def load_run_or_settle_config(path: str | os.PathLike[str]) -> RunConfig | SettleConfig:
    """Read TOML file `path` as a `RunConfig` if it has a run table (``[flow]``,
    ``[run]``, ``[scene]``, ...; see `config_model_for`), else as a `SettleConfig`.

    Raises ConfigError (one line) as `load_config` does.
    """
    source = os.fspath(path)
    data = _read_toml(source)
    return validate_config(data, config_model_for(data), source)


MAX_CONFIG_BYTES = 1 << 20
"""Largest config file read (bytes): a real one is a few kB, so a larger one is a mistake."""


def _read_toml(source: str) -> dict[str, Any]:
    """The parsed TOML file `source`; ConfigError (one line) if it cannot be read or parsed,
    is larger than MAX_CONFIG_BYTES, nests too deeply for the parser or sets nothing."""
    try:
        with open(source, "rb") as handle:
            raw = handle.read(MAX_CONFIG_BYTES + 1)
        if len(raw) > MAX_CONFIG_BYTES:
            raise ConfigError.unreadable(source, f"is larger than {MAX_CONFIG_BYTES} bytes: not a bedsim config")
        data = tomllib.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise ConfigError.missing_file(source) from None
    except IsADirectoryError:
        raise ConfigError.unreadable(source, "is a directory, not a TOML file") from None
    except PermissionError:
        raise ConfigError.unreadable(source, "permission denied") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError.invalid_toml(source, str(error)) from None
    except UnicodeDecodeError as error:
        raise ConfigError.invalid_toml(source, f"not UTF-8 text ({error.reason})") from None
    except RecursionError:
        raise ConfigError.invalid_toml(source, "arrays or tables nested too deeply") from None
    if not data:
        # an empty file would silently mean every default: the paper's 50,000-grain bed
        # and a 200 s run, hours of work nobody asked for
        raise ConfigError.unreadable(
            source, "sets nothing (empty, or comments only); for the paper's defaults in full use "
            "configs/paper_bed.toml (settle) or configs/transport.toml (run)")
    return data


def validate_config(
    data: Any, model: type[ModelT] = SettleConfig, source: str = "<config>"
) -> ModelT:
    """Validate a parsed-TOML mapping as `model`; refusals become one ConfigError line.

    source: the file name (or a label) that starts the message.
    """
    try:
        return model.model_validate(data)
    except ValidationError as error:
        raise config_error(error, model, source) from None


def config_error(error: ValidationError, model: type[BaseModel], source: str) -> ConfigError:
    """Translate the first error of a pydantic ValidationError into a ConfigError."""
    details = error.errors(include_url=False)
    first = details[0]
    location = resolve_location(model, first["loc"])
    dotted = location.dotted or "(top level)"
    kind = first["type"]
    context = first.get("ctx") or {}

    if kind == "extra_forbidden":
        keys = list(location.owner.model_fields) if location.owner else []
        return ConfigError.unknown_key(source, dotted, keys)
    if kind == CROSS_FIELD_ERROR_TYPE:
        field = ".".join(p for p in (location.dotted, context["field"]) if p)
        return ConfigError(source, field, context["value"], context["allowed"])
    if kind == "missing":
        allowed = allowed_text(location.field) if location.field else "a value"
        return ConfigError.missing_key(source, dotted, allowed)
    if kind == "union_tag_invalid" and location.field is not None:
        key = discriminator_key(location.field.annotation)
        if key is not None and isinstance(first["input"], dict):
            tags = [tag for tag, _ in tagged_table_models(location.field.annotation)]
            allowed = "must be one of " + ", ".join(toml_value(tag) for tag in tags)
            return ConfigError(source, f"{dotted}.{key}", first["input"].get(key), allowed)
    if kind in _TYPE_MISMATCH_ERRORS:
        tables = table_models(location.field.annotation) if location.field else [model]
        keys = " | ".join(", ".join(table.model_fields) for table in tables)
        allowed = f"must be a table (keys: {keys})" if keys else "must be a table"
        return ConfigError(source, dotted, first["input"], allowed)
    if location.field is not None and location.item:
        allowed = "must be " + item_allowed_text(location.field)
    elif location.field is not None:
        allowed = "must be " + allowed_text(location.field)
    else:
        allowed = first["msg"]
    return ConfigError(source, dotted, first["input"], allowed)


def config_dict(cfg: BaseModel) -> dict[str, Any]:
    """A config as plain TOML-ready data: every field, defaults filled, None omitted."""
    return cfg.model_dump(mode="json", exclude_none=True)


def normalised_toml(cfg: BaseModel) -> str:
    """The canonical TOML text of a config (stable key order, every non-None field)."""
    return tomli_w.dumps(config_dict(cfg))


def _short_sha256(text: str) -> str:
    """First HASH_LENGTH hex digits of the sha256 of `text` (UTF-8)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:HASH_LENGTH]


def spec_hash(cfg: BaseModel) -> str:
    """Content hash of a whole config: 16 hex digits of sha256(normalised_toml(cfg))."""
    return _short_sha256(normalised_toml(cfg))


def bed_spec_toml(cfg: BaseModel) -> str:
    """The canonical TOML of only the ``[bed]`` and ``[fluid]`` tables of a config.

    This text identifies a settled bed; it is stored in every bed file. Raises TypeError
    if `cfg` has no inline bed spec (e.g. a run config that points at a bed file).
    """
    bed = getattr(cfg, "bed", None)
    fluid = getattr(cfg, "fluid", None)
    if not isinstance(bed, BedSpec) or fluid is None:
        raise TypeError(f"{type(cfg).__name__} holds no [bed] spec and [fluid] to hash")
    return normalised_toml(SettleConfig(bed=bed, fluid=fluid))


def bed_spec_hash(cfg: BaseModel) -> str:
    """Hash (16 hex digits) of the ``[bed]`` and ``[fluid]`` tables: the bed's identity."""
    return _short_sha256(bed_spec_toml(cfg))
