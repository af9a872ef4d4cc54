"""The state a run adds to the grain engine: the bed surface and the flow over it, and
the run's tallies.

``SurfaceFlow`` is a named tuple of scalars and arrays that the transport step
(``bedsim.engine.transport``) mutates in place beside ``Grains``. Units are SI.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from bedsim.engine.features import EVERYTHING, flow_switches

# f.acc[...]: sums over the steps of one output interval, read and reset by the caller
A_STEPS = 0  # steps summed (1)
A_VOLUME_FLUX = 1  # sum over moving grains of V u_x, per unit bed area (m^2/s)
A_N_MOBILE = 2  # moving grains (1)
A_MOBILE_UX = 3  # sum over moving grains of u_x (m/s)
A_LAYER_VELOCITY = 4  # U_s (m/s)
A_LAYER_THICKNESS = 5  # h_s (m)
A_DRAG_TOTAL = 6  # streamwise drag on every grain that feels the flow, per unit area (Pa)
A_DRAG_MOBILE = 7  # the part of it on moving grains (Pa)
N_ACC = 8

SurfaceFlow = namedtuple(
    "SurfaceFlow",
    [
        "applied_stress",  # tau_0 (Pa)
        "fluid_density",  # rho_f (kg/m^3)
        "area",  # bed area A = Lx Ly (m^2)
        "thickness_floor",  # least h_s (m)
        "shelter_length",  # l, wake length in diameters (1)
        "exposure_height",  # where E is evaluated: this many radii above a grain's centre (1)
        "exposed_casters",  # only grains that feel the flow (moving, static surface) cast wakes
        "d_max",  # largest diameter, for the wake reach (m)
        "entrainable",  # bool (n,) grains that may leave the bed
        "hold_lower",  # float64 (n,) a_lo of a static surface grain (m/s^2), see engine.surface
        "hold_upper",  # float64 (n,) a_hi (m/s^2)
        "surface",  # int64 (n,) static entrainable surface grains; first n_surface[0]
        "n_surface",  # int64 (1,)
        "in_surface",  # bool (n,) listed in ``surface``
        "surface_where",  # int64 (n,) position in ``surface``, -1 when not listed
        "by_height",  # int64 (n,) positions in ``surface`` in increasing height
        "surface_dirty",  # bool (1,) the list changed since ``by_height`` was sorted
        "wake_list",  # int64 (n,) surface grains inside a moving grain's wake after the drift
        "n_wake",  # int64 (1,)
        "wake_listed",  # bool (n,) listed in ``wake_list``
        "hold_dirty",  # bool (n,) a* must be recomputed
        "exposure_dirty",  # bool (n,) E must be recomputed
        "dirty",  # int64 (n,) grains flagged in hold_dirty or exposure_dirty; first n_dirty[0]
        "n_dirty",  # int64 (1,)
        "dirty_listed",  # bool (n,)
        "layer_thickness",  # float64 (1,) h_s (m)
        "drag_sum",  # float64 (1,) last sum of streamwise drag (N)
        "acc",  # float64 (N_ACC,) interval sums
        "scratch_z",  # float64 (n,)
        "scratch_f",  # float64 (n,)
        "features",  # engine.features.FlowSwitches: coupled flow and sheltering compiled in or out
    ],
)


def make_surface_flow(n, *, applied_stress, fluid_density, area, thickness_floor, shelter_length, d_max,
              entrainable, exposure_height=0.0, exposed_casters=False, features=EVERYTHING):
    """A fresh ``SurfaceFlow`` for ``n`` grains. entrainable: bool (n,) grains that may move.

    applied_stress (Pa), fluid_density (kg/m^3), area (m^2), thickness_floor (m),
    shelter_length (diameters), d_max (m), exposure_height (radii above a grain's centre
    where its exposure is evaluated, 0 the centre, 1 its top), exposed_casters (only the
    grains that feel the flow cast wakes; False: every grain). features: the processes compiled into the
    step (``engine.features``, default every one); the flow keeps its own switches,
    coupled flow and sheltering. Every hold limit and the surface list are marked for
    computing at the first step.
    """
    def ints():
        return np.zeros(n, dtype=np.int64)

    def flags():
        return np.zeros(n, dtype=bool)

    return SurfaceFlow(
        applied_stress=float(applied_stress),
        fluid_density=float(fluid_density),
        area=float(area),
        thickness_floor=float(thickness_floor),
        shelter_length=float(shelter_length),
        exposure_height=float(exposure_height),
        exposed_casters=bool(exposed_casters),
        d_max=float(d_max),
        entrainable=np.asarray(entrainable, dtype=bool).copy(),
        hold_lower=np.full(n, np.inf),
        hold_upper=np.full(n, -1.0),
        surface=ints(),
        n_surface=np.zeros(1, dtype=np.int64),
        in_surface=flags(),
        surface_where=np.full(n, -1, dtype=np.int64),
        by_height=ints(),
        surface_dirty=np.ones(1, dtype=bool),
        wake_list=ints(),
        n_wake=np.zeros(1, dtype=np.int64),
        wake_listed=flags(),
        hold_dirty=flags(),
        exposure_dirty=flags(),
        dirty=ints(),
        n_dirty=np.zeros(1, dtype=np.int64),
        dirty_listed=flags(),
        layer_thickness=np.array([float(thickness_floor)]),
        drag_sum=np.zeros(1),
        acc=np.zeros(N_ACC),
        scratch_z=np.zeros(n),
        scratch_f=np.zeros(n),
        features=flow_switches(features),
    )
