"""How the engine's state is declared: one record per field, one member per slot.

``Grains`` (``engine.state``) and ``SurfaceFlow`` (``engine.surface_flow``) are named
tuples built from tables of `Field` records, as a Landlab component declares its
fields: the tuple's field order, the arrays a fresh state starts with, the dtype and
shape every given array must have, and what a checkpoint keeps
(``bedsim.run.checkpoint``) all come from the table. The slots of the engine's
fixed-length arrays (counters, momentum accumulators, interval sums, trajectory
columns) are `Slot` enums: each member is its index, with its units and meaning.
Compiled code reads a member as an integer constant (``g.counters[Counter.STEPS]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

GRAIN = "n"
"""Shape symbol of a field: one entry per grain."""
CELL = "cells"
"""Shape symbol of a field: one entry per cell of the grid."""


class Slot(IntEnum):
    """Base of the enums that name the slots of a fixed-length engine array: a member
    is its index, declared as ``NAME = index, units, meaning`` (units UDUNITS, "1"
    for a count)."""

    def __new__(cls, value: int, units: str, meaning: str):
        member = int.__new__(cls, value)
        member._value_ = value
        member.units = units
        member.meaning = meaning
        return member


@dataclass(frozen=True)
class Field:
    """One field of an engine state tuple.

    dtype: the numpy dtype of an array; ``float`` or ``bool`` for a number;
    None for the compiled-in switches (a named tuple of types). shape: an array's
    shape, each entry an int or a symbol (GRAIN, CELL); None for a number or the
    switches. units: UDUNITS ("1" for indices, codes, flags and counts). fill: the
    value every entry of a fresh array holds; None when the array is computed and
    given to the builder by keyword (numbers and switches are always given).
    checkpointed: a checkpoint keeps it, an array to restore, a number to check
    against the run's own; scratch arrays (dead between steps) and the switches
    (from the config) are not kept.
    """

    name: str
    dtype: Any
    shape: tuple | None
    units: str
    meaning: str
    fill: Any = None
    checkpointed: bool = True

    @property
    def is_array(self) -> bool:
        """Whether the field holds a numpy array."""
        return self.shape is not None

    def sized(self, sizes: dict[str, int]) -> tuple[int, ...]:
        """The array's shape with its symbols replaced by ``sizes`` (symbol to count)."""
        return tuple(sizes[entry] if isinstance(entry, str) else entry for entry in self.shape)


def build_state(state_type, fields: tuple[Field, ...], sizes: dict[str, int], given: dict[str, Any]):
    """A ``state_type`` (named tuple of ``fields``' names, in order): each field with a
    fill made fresh, each other one taken from ``given`` (arrays copied to their
    declared dtype, C order; numbers converted to theirs). ``sizes``: symbol to count.
    ValueError for a given array of another shape, a missing or an unknown name."""
    unknown = set(given) - {field.name for field in fields if field.fill is None}
    missing = {field.name for field in fields if field.fill is None} - set(given)
    if unknown or missing:
        raise ValueError(f"{state_type.__name__}: missing {sorted(missing)}, unknown {sorted(unknown)}")
    values = {}
    for field in fields:
        if not field.is_array:
            value = given[field.name]
            values[field.name] = value if field.dtype is None else field.dtype(value)
            continue
        shape = field.sized(sizes)
        if field.fill is not None:
            values[field.name] = np.full(shape, field.fill, dtype=field.dtype)
            continue
        value = np.array(given[field.name], dtype=field.dtype, order="C")
        if value.shape != shape:
            raise ValueError(f"{state_type.__name__}.{field.name}: shape {value.shape}, declared {shape}")
        values[field.name] = value
    return state_type(**values)


def checkpointed(fields: tuple[Field, ...]) -> tuple[Field, ...]:
    """The fields of ``fields`` that a checkpoint keeps."""
    return tuple(field for field in fields if field.checkpointed)
