"""The config reference table (markdown), generated from the models for docs/configuration.md."""

from __future__ import annotations

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from bedsim.config.introspect import (
    allowed_values,
    bounds_text,
    constraint_of,
    description_of,
    iter_field_forms,
    kind_text,
    toml_value,
    unit_of,
)
from bedsim.config.models import SettleConfig
from bedsim.textformat import markdown_table

__all__ = ["config_reference_markdown"]


def config_reference_markdown(model: type[BaseModel] = SettleConfig) -> str:
    """A markdown table of every field of `model`: key, unit, default, allowed, description.

    Keys are dotted TOML paths ("bed.grains.d50" is ``d50`` in table ``[bed.grains]``).
    Unit "1" means dimensionless; "-" marks a field that takes one of a set of names.
    A table that takes one of several forms lists each form's fields, and their
    descriptions end with the form, e.g. '(only where scene.kind = "saltation")'.
    """
    rows = []
    for dotted, _owner, _name, info, form in iter_field_forms(model):
        if info.default is PydanticUndefined and info.default_factory is None:
            default = "(required)"
        elif info.default_factory is not None:
            default = toml_value(info.default_factory())
        else:
            default = toml_value(info.default)
        allowed = kind_text(info)
        bounds = bounds_text(info)
        if bounds:
            allowed += " " + bounds
        constraint = constraint_of(info)
        if constraint:
            allowed += "; " + constraint
        row = (
            f"`{dotted}`",
            "-" if allowed_values(info) is not None else unit_of(info),
            f"`{default}`",
            allowed,
            description_of(info) + (f" (only {form})" if form else ""),
        )
        rows.append(list(row))
    return markdown_table(["key", "unit", "default", "allowed", "description"], rows)
