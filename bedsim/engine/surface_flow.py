"""The state a run adds to the grain engine: the bed surface and the flow over it, and
the run's tallies.

``SurfaceFlow`` is a named tuple of scalars and arrays that the transport step
(``bedsim.engine.transport``) mutates in place beside ``Grains``, declared once in
``FLOW_FIELDS`` (``engine.fields``); the slots of its interval sums are ``Accumulator``. Units
are SI.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from bedsim.engine.features import EVERYTHING, flow_switches
from bedsim.engine.fields import GRAIN, Field, Slot, build_state


class Accumulator(Slot):
    """The sums over the steps of one output interval in ``SurfaceFlow.acc``, one index
    each, added at the end of every step and read and reset by the caller."""

    STEPS = 0, "1", "steps summed"
    VOLUME_FLUX = 1, "m2 s-1", "sum over moving grains of V u_x, per unit bed area"
    N_MOBILE = 2, "1", "moving grains"
    MOBILE_UX = 3, "m s-1", "sum over moving grains of u_x"
    LAYER_VELOCITY = 4, "m s-1", "saltation-layer fluid velocity U_s"
    LAYER_THICKNESS = 5, "m", "saltation-layer thickness h_s"
    DRAG_TOTAL = 6, "Pa", "streamwise drag on every grain that feels the flow, per unit bed area"
    DRAG_MOBILE = 7, "Pa", "the part of it on moving grains"


_F8, _I8, _B = np.float64, np.int64, np.bool_

FLOW_FIELDS = (
    Field("applied_stress", float, None, "Pa", "applied fluid shear stress tau_0"),
    Field("fluid_density", float, None, "kg m-3", "fluid density rho_f"),
    Field("area", float, None, "m2", "bed area A = Lx Ly"),
    Field("thickness_floor", float, None, "m", "least saltation-layer thickness h_s"),
    Field("shelter_length", float, None, "1", "wake length l, in diameters"),
    Field("exposure_height", float, None, "1", "where E is evaluated: this many radii above a grain's centre"),
    Field("exposed_casters", bool, None, "1", "only grains that feel the flow (moving, static surface) cast wakes"),
    Field("d_max", float, None, "m", "largest diameter, for the wake reach"),
    Field("entrainable", _B, (GRAIN,), "1", "grains that may leave the bed"),
    Field("hold_lower", _F8, (GRAIN,), "m s-2", "a_lo of a static surface grain (engine.surface)", np.inf),
    Field("hold_upper", _F8, (GRAIN,), "m s-2", "a_hi of a static surface grain", -1.0),
    Field("surface", _I8, (GRAIN,), "1", "static entrainable surface grains; first n_surface[0]", 0),
    Field("n_surface", _I8, (1,), "1", "grains listed in surface", 0),
    Field("in_surface", _B, (GRAIN,), "1", "listed in surface", False),
    Field("surface_where", _I8, (GRAIN,), "1", "position in surface, -1 when not listed", -1),
    Field("by_height", _I8, (GRAIN,), "1", "positions in surface in increasing height", 0),
    Field("surface_dirty", _B, (1,), "1", "the list changed since by_height was sorted", True),
    Field("wake_list", _I8, (GRAIN,), "1", "surface grains inside a moving grain's wake after the drift", 0),
    Field("n_wake", _I8, (1,), "1", "grains listed in wake_list", 0),
    Field("wake_listed", _B, (GRAIN,), "1", "listed in wake_list", False),
    Field("hold_dirty", _B, (GRAIN,), "1", "a* must be recomputed", False),
    Field("exposure_dirty", _B, (GRAIN,), "1", "E must be recomputed", False),
    Field("dirty", _I8, (GRAIN,), "1", "grains flagged in hold_dirty or exposure_dirty; first n_dirty[0]", 0),
    Field("n_dirty", _I8, (1,), "1", "grains listed in dirty", 0),
    Field("dirty_listed", _B, (GRAIN,), "1", "listed in dirty", False),
    Field("layer_thickness", _F8, (1,), "m", "saltation-layer thickness h_s"),
    Field("drag_sum", _F8, (1,), "N", "last sum of streamwise drag", 0.0),
    Field("acc", _F8, (len(Accumulator),), "1", "interval sums, by Accumulator (units there)", 0.0),
    Field("scratch_z", _F8, (GRAIN,), "m", "scratch heights of surface grains", 0.0, checkpointed=False),
    Field("scratch_f", _F8, (GRAIN,), "N", "scratch drags of surface grains", 0.0, checkpointed=False),
    Field("features", None, None, "1", "engine.features.FlowSwitches: coupled flow and sheltering compiled in or out",
          checkpointed=False),
)
"""The run's state beside ``Grains``, one declaration per field (``engine.fields``):
the ``SurfaceFlow`` fields in order, what a fresh one holds and what a checkpoint keeps
(its numbers are checked against the run's own)."""

SurfaceFlow = namedtuple("SurfaceFlow", [field.name for field in FLOW_FIELDS])
"""The bed surface, the flow over it and the run's tallies: the fields of ``FLOW_FIELDS``."""


def make_surface_flow(n, *, applied_stress, fluid_density, area, thickness_floor, shelter_length, d_max,
              entrainable, exposure_height=0.0, exposed_casters=False, features=EVERYTHING):
    """A fresh ``SurfaceFlow`` for ``n`` grains. entrainable: bool (n,) grains that may move.

    applied_stress (Pa), fluid_density (kg/m^3), area (m^2), thickness_floor (m),
    shelter_length (diameters), d_max (m), exposure_height (radii above a grain's centre
    where its exposure is evaluated, 0 the centre, 1 its top), exposed_casters (only the
    grains that feel the flow cast wakes; False: every grain). features: the processes compiled into the
    step (``engine.features``, default every one); the flow keeps its own switches,
    coupled flow and sheltering. Every hold limit and the surface list are marked for
    computing at the first step; every other array starts as ``FLOW_FIELDS`` declares it.
    """
    return build_state(SurfaceFlow, FLOW_FIELDS, {GRAIN: n}, dict(
        applied_stress=applied_stress, fluid_density=fluid_density, area=area,
        thickness_floor=thickness_floor, shelter_length=shelter_length, exposure_height=exposure_height,
        exposed_casters=exposed_casters, d_max=d_max, entrainable=entrainable,
        layer_thickness=[float(thickness_floor)], features=flow_switches(features)))
