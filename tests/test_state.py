"""The engine state is declared once (engine.fields): the named tuples, the fresh arrays,
the slots of the fixed-length arrays, the trajectory columns and the checkpoints all
agree with their declarations."""

import numpy as np
import pytest

from bedsim.engine.cells import Geometry
from bedsim.engine.fields import Slot, build_state, checkpointed
from bedsim.engine.state import (
    COUNTER_NAMES,
    GRAIN_FIELDS,
    LOSS_PARTS,
    N_COUNTERS,
    N_MOMENTUM,
    Counter,
    Grains,
    Momentum,
    PHYSICS_FIELDS,
    Physics,
)
from bedsim.engine.surface_flow import FLOW_FIELDS, Accumulator, SurfaceFlow, make_surface_flow
from bedsim.engine.transport import TrackColumn
from bedsim.errors import BedsimError
from bedsim.output.variables import RUN_VARIABLES, TRAJECTORY_VARIABLES
from bedsim.physics_checks.scenes import TRACK
from bedsim.run.checkpoint import load_checkpoint, save_checkpoint
from bedsim.run.diagnostics import LOSS_VARIABLES
from bedsim.run.writers import TRACK_COLUMNS

from engine_helpers import physics, scene

pytestmark = pytest.mark.contract

DECLARED = ((Grains, GRAIN_FIELDS), (SurfaceFlow, FLOW_FIELDS), (Physics, PHYSICS_FIELDS))
IDENTITY = {"config_hash": "test"}


def _state(n=5):
    """A small Grains and SurfaceFlow of ``n`` grains in a row on the plane."""
    positions = [(0.005 + 0.006 * k, 0.02, 0.002) for k in range(n)]
    grains = scene(positions, [0.004] * n, [k % 2 for k in range(n)])
    flow = make_surface_flow(n, applied_stress=2.0, fluid_density=1000.0, area=0.04**2, thickness_floor=0.002,
                             shelter_length=32.0, d_max=0.004, entrainable=np.ones(n, dtype=bool))
    return grains, flow


@pytest.mark.parametrize("state_type, fields", DECLARED, ids=["grains", "flow", "physics"])
def test_the_named_tuple_is_its_declaration(state_type, fields):
    assert state_type._fields == tuple(field.name for field in fields)
    for field in fields:
        assert field.units and field.meaning, field.name


def test_a_fresh_state_holds_what_is_declared():
    grains, flow = _state()
    sizes = {"n": 5, "cells": grains.head.size}
    for state, fields in ((grains, GRAIN_FIELDS), (flow, FLOW_FIELDS), (physics(), PHYSICS_FIELDS)):
        for field in fields:
            value = getattr(state, field.name)
            if not field.is_array:
                assert field.dtype is None or type(value) is field.dtype, field.name
                continue
            assert value.dtype == field.dtype and value.shape == field.sized(sizes), field.name
            assert value.flags.c_contiguous and value.flags.writeable, field.name
            if field.fill is not None:
                assert np.all(value == field.fill), field.name


def test_a_state_is_built_only_from_its_declared_arrays():
    grains, _ = _state()
    given = {field.name: getattr(grains, field.name) for field in GRAIN_FIELDS if field.fill is None}
    sizes = {"n": 5, "cells": grains.head.size}
    built = build_state(Grains, GRAIN_FIELDS, sizes, given)
    assert built.pos is not grains.pos and np.array_equal(built.pos, grains.pos)
    with pytest.raises(ValueError, match="missing"):
        build_state(Grains, GRAIN_FIELDS, sizes, {k: v for k, v in given.items() if k != "mass"})
    with pytest.raises(ValueError, match="unknown"):
        build_state(Grains, GRAIN_FIELDS, sizes, {**given, "vel": grains.vel})
    with pytest.raises(ValueError, match="declared"):
        build_state(Grains, GRAIN_FIELDS, sizes, {**given, "pos": grains.pos[:, :2]})


@pytest.mark.parametrize("slots", [Counter, Momentum, Accumulator, TrackColumn, Geometry])
def test_each_slot_has_an_index_units_and_a_meaning(slots):
    assert issubclass(slots, Slot)
    assert [int(member) for member in slots] == list(range(len(slots)))
    for member in slots:
        assert member.units and member.meaning, member.name


def test_the_fixed_length_arrays_have_one_entry_per_slot():
    grains, flow = _state()
    assert grains.counters.size == N_COUNTERS == len(Counter) == len(COUNTER_NAMES)
    assert grains.momentum.size == N_MOMENTUM == len(Momentum)
    assert flow.acc.size == len(Accumulator)
    assert grains.geometry.size == len(Geometry)
    lx, ly = grains.geometry[Geometry.LX], grains.geometry[Geometry.LY]
    assert grains.geometry[Geometry.HX] * grains.dims[0] == pytest.approx(lx, rel=1e-15)
    assert grains.geometry[Geometry.HY] * grains.dims[1] == pytest.approx(ly, rel=1e-15)


def test_the_loss_parts_are_every_momentum_slot_but_the_supply_and_each_a_stored_variable():
    assert set(LOSS_PARTS) == set(Momentum) - {Momentum.SUPPLY}
    stored = {variable.name: variable for variable in RUN_VARIABLES}
    assert set(LOSS_VARIABLES.values()) == set(LOSS_PARTS)
    for name in LOSS_VARIABLES:
        assert stored[name].units == "Pa", name


def test_the_track_columns_are_the_trajectory_variables():
    assert TRACK_COLUMNS == tuple(column.name.lower() for column in TrackColumn)
    assert set(TRACK_COLUMNS) == {variable.name for variable in TRAJECTORY_VARIABLES}
    assert TRACK == {name: k for k, name in enumerate(TRACK_COLUMNS)}
    units = {variable.name: variable.units for variable in TRAJECTORY_VARIABLES}
    for column in TrackColumn:
        if units[column.name.lower()] is not None:  # the state is a flag variable, with no units
            assert units[column.name.lower()] == column.units, column.name


def test_a_checkpoint_keeps_and_restores_exactly_the_declared_fields(tmp_path):
    rng = np.random.default_rng(7)
    grains, flow = _state()
    for state, fields in ((grains, GRAIN_FIELDS), (flow, FLOW_FIELDS)):
        for field in fields:
            if field.is_array:  # every array changed from its fresh value
                value = getattr(state, field.name)
                value[...] = ~value if value.dtype == bool else rng.integers(3, 9, value.shape)
    path = tmp_path / "checkpoint.npz"
    save_checkpoint(path, grains, flow, {"intervals": 3}, IDENTITY)
    with np.load(path) as stored:
        entries = set(stored.files)
    for prefix, fields in (("grains.", GRAIN_FIELDS), ("flow.", FLOW_FIELDS)):
        assert {name[len(prefix):] for name in entries if name.startswith(prefix)} == {
            field.name for field in checkpointed(fields)}
    fresh_grains, fresh_flow = _state()
    loop = load_checkpoint(path, fresh_grains, fresh_flow, IDENTITY)
    assert int(loop["intervals"]) == 3
    for saved, restored, fields in ((grains, fresh_grains, GRAIN_FIELDS), (flow, fresh_flow, FLOW_FIELDS)):
        for field in fields:
            if field.is_array:
                same = np.array_equal(getattr(saved, field.name), getattr(restored, field.name))
                assert same == field.checkpointed, field.name


def test_a_checkpoint_of_other_numbers_is_refused(tmp_path):
    grains, flow = _state()
    path = tmp_path / "checkpoint.npz"
    save_checkpoint(path, grains, flow, {}, IDENTITY)
    other = flow._replace(applied_stress=3.0)
    with pytest.raises(BedsimError, match=r"applied_stress differs"):
        load_checkpoint(path, grains, other, IDENTITY)
