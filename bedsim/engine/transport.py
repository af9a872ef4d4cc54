"""One step of coupled bedload transport (docs/model.md) over a stored bed.

The step is the kick-drift-kick of ``engine.step`` with the bed and the flow in the
loop, in this order::

    half-kick of the moving grains (weight + drag at u_f = E U_s, or E x drag at U_s)
    flag the surface grains in the wakes of the moving grains (kept from the last step)
    drift with time-ordered collisions (entrainment by impact, deposition)
    deposit jammed groups of slow grains
    bookkeeping of the grains that left or joined the bed: hold ranges and exposure of
        their neighbours, surface membership of the grains below them
    flag the surface grains in the wakes of the moving grains (where they are now)
    recompute the flagged exposures and hold limits, and every moving grain's exposure
    drag on every grain that feels the flow: its sum drives U_s (eq. 2.4), its 5-95 %
        heights give h_s, and a static surface grain whose drag exceeds what its
        contacts bear is entrained
    half-kick of the moving grains

Only the grains that can feel the flow (moving grains and static surface grains) cost
anything per step; buried grains are obstacles in the cell grid and nothing else.

What a scene does not use is compiled out (``engine.features``; the flow's switches
are carried in ``f.features``): without ``sheltering`` no wake is marked and no
exposure computed; without ``coupled_flow`` U_s stays fixed and neither the drag sum
nor h_s is formed. ``drift`` leaves out impact entrainment in the same way (the grain
engine's switch, ``p.features``).
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.engine.cells import Geometry, neighbour_cells
from bedsim.engine.deposition import release_static
from bedsim.engine.drift import drift
from bedsim.engine.enduring import resolve_enduring_contacts
from bedsim.engine.fields import Slot
from bedsim.engine.jam import deposit_slow_clusters
from bedsim.engine.jit import kernel
from bedsim.engine.layer import layer_velocity_step, merged_thickness, streamwise_drag
from bedsim.engine.profile import (
    S_ACCUMULATE,
    S_ENDURING,
    S_FLUID,
    S_JAM,
    S_KICK,
    S_SHELTER,
    S_SURFACE,
    book,
    tick,
    tock,
)
from bedsim.engine.shelter import exposure_at, mark_previous_wakes, mark_wakes, update_mobile_exposures
from bedsim.engine.stack import stack_vector
from bedsim.engine.state import Counter, MOBILE, STATIC
from bedsim.engine.step import kick_all
from bedsim.engine.surface import flag, flag_downstream, hold_range, rebuild_surface, refresh_column, sort_by_height
from bedsim.engine.surface_flow import Accumulator

HOLD_MARGIN = 1.0 + 1e-6
"""A push beyond the hold range by less than this factor does not entrain (1): the
deposition test accepts the same small residual, so a grain just deposited stays."""


@kernel
def mark_around(g, p, f, c):
    """Grain ``c`` deposited or left the bed: its static neighbours need new hold limits,
    the grains downstream new exposures, and the grains below it (whose cover and
    load it changed) a new look at whether they are surface grains."""
    refresh_column(g, f, c)
    nb = stack_vector(27, np.int64)
    m = neighbour_cells(g.cell[c], g.dims, nb)
    for q in range(m):
        j = g.head[nb[q]]
        while j >= 0:
            if g.state[j] == STATIC:
                flag(f, j, True, False)
            j = g.nxt[j]
    flag_downstream(g, f, c)
    flag(f, c, True, True)


@kernel
def process_changed(g, p, f):
    """Book every grain listed in g.changed (deposited or entrained) and clear the list."""
    for k in range(g.n_changed[0]):
        c = g.changed[k]
        mark_around(g, p, f, c)
        g.changed_flags[c] = False
    g.n_changed[0] = 0


@kernel
def update_flagged(g, p, f, moving_too):
    """Recompute the flagged exposures (surface grains, and moving grains when
    ``moving_too``; with sheltering) and hold limits. A step leaves the moving grains'
    exposures to ``update_mobile_exposures``, which computes every one of them next."""
    for k in range(f.n_dirty[0]):
        j = f.dirty[k]
        if f.features.sheltering is not None and f.exposure_dirty[j] and (
                f.in_surface[j] or (moving_too and g.state[j] == MOBILE)):
            start = tick(p)
            g.exposure[j] = exposure_at(g.pos, g.diameter, g.in_play, g.head, g.nxt, g.cell, g.geometry,
                                        g.dims, j, f.shelter_length, f.d_max, f.exposure_height,
                                        f.exposed_casters, f.in_surface, g.state)
            book(p, S_SHELTER, S_SURFACE, start)
        if f.hold_dirty[j] and f.in_surface[j]:
            lo, hi = hold_range(g, p, j)
            f.hold_lower[j] = lo
            f.hold_upper[j] = hi
        f.exposure_dirty[j] = False
        f.hold_dirty[j] = False
        f.dirty_listed[j] = False
    f.n_dirty[0] = 0


@kernel
def prepare(g, p, f):
    """Build the surface list and every exposure and hold limit before the first step."""
    rebuild_surface(g, f)
    for k in range(g.n_mobile[0]):
        flag(f, g.mobile[k], False, True)
    update_flagged(g, p, f, True)
    if f.features.sheltering is not None:
        mark_wakes(g, f)


@kernel(allocates=True)
def flow_and_entrainment(g, p, f):
    """Drag on every grain that feels the flow; U_s and h_s from it (eq. 2.4) when the
    flow is coupled (f.features.coupled_flow; otherwise only the drag on the static
    surface grains); entrainment by drag of static surface grains (docs/model.md: the saltation-layer fluid; entrainment and deposition).
    The exposure enters every drag as p.exposure_scales_drag reads it (``layer.streamwise_drag``),
    as in the kicks, so the fluid loses what the grains gain."""
    u_s = g.layer_velocity[0]
    rho = f.fluid_density
    total = 0.0
    slope = 0.0
    ns = f.n_surface[0]
    for k in range(ns):
        i = f.surface[k]
        force, dforce = streamwise_drag(g.diameter[i], g.exposure[i], 0.0, 0.0, 0.0, u_s, rho,
                                        p.viscosity, p.drag_law, p.exposure_scales_drag)
        f.scratch_f[k] = force
        total += force
        slope += dforce
    if f.features.coupled_flow is not None:
        nm = g.n_mobile[0]
        z_mob = np.empty(nm)
        f_mob = np.empty(nm)
        mobile_drag = 0.0
        for k in range(nm):
            i = g.mobile[k]
            force, dforce = streamwise_drag(g.diameter[i], g.exposure[i], g.vel[i, 0], g.vel[i, 1],
                                            g.vel[i, 2], u_s, rho, p.viscosity, p.drag_law,
                                            p.exposure_scales_drag)
            z_mob[k] = g.pos[i, 2]
            f_mob[k] = force
            mobile_drag += force
            slope += dforce
        total += mobile_drag
        f.drag_sum[0] = total
        f.acc[Accumulator.DRAG_TOTAL] += total / f.area
        f.acc[Accumulator.DRAG_MOBILE] += mobile_drag / f.area
        sort_by_height(g, f)
        z_static = np.empty(ns)
        f_static = np.empty(ns)
        for k in range(ns):
            q = f.by_height[k]
            z_static[k] = g.pos[f.surface[q], 2]
            f_static[k] = f.scratch_f[q]
        order = np.argsort(z_mob)
        f.layer_thickness[0] = merged_thickness(z_static, f_static, ns, z_mob[order], f_mob[order],
                                                f.thickness_floor)
        u_new = layer_velocity_step(u_s, p.time_step, f.applied_stress, rho, f.layer_thickness[0], total,
                                    slope, f.area)
        g.layer_velocity[0] = max(u_new, 0.0)
    # entrainment by drag: per unit fluid mass of its volume, the drag on grain i is F / (rho V)
    for k in range(ns):
        i = f.surface[k]
        if g.state[i] != STATIC:
            continue
        push = f.scratch_f[k] / (rho * math.pi / 6.0 * g.diameter[i] ** 3)
        if push > f.hold_upper[i] * HOLD_MARGIN or push < f.hold_lower[i] / HOLD_MARGIN:
            release_static(g, i)
            g.t_local[i] = 0.0
            g.counters[Counter.ENTRAINMENTS_DRAG] += 1


@kernel
def accumulate(g, f):
    """Add the end-of-step transport, layer and grain counts to the interval sums."""
    flux = 0.0
    ux = 0.0
    for k in range(g.n_mobile[0]):
        i = g.mobile[k]
        flux += math.pi / 6.0 * g.diameter[i] ** 3 * g.vel[i, 0]
        ux += g.vel[i, 0]
    f.acc[Accumulator.STEPS] += 1.0
    f.acc[Accumulator.VOLUME_FLUX] += flux / f.area
    f.acc[Accumulator.N_MOBILE] += g.n_mobile[0]
    f.acc[Accumulator.MOBILE_UX] += ux
    f.acc[Accumulator.LAYER_VELOCITY] += g.layer_velocity[0]
    f.acc[Accumulator.LAYER_THICKNESS] += f.layer_thickness[0]


@kernel(inline="always")
def transport_step(g, p, f):
    """Advance grains, bed and flow by one time step p.time_step (s); the processes in
    p.features and f.features only (see the module docstring).

    Inlined into ``run_transport_steps_tracking`` as numba IR, so that a scene compiles one
    top-level function, not two each holding the whole step."""
    h = 0.5 * p.time_step
    t = tick(p)
    kick_all(g, p, h)
    t = tock(p, S_KICK, t)
    if f.features.sheltering is not None:
        mark_previous_wakes(g, f)
        t = tock(p, S_SHELTER, t)
    resolve_enduring_contacts(g, p)
    tock(p, S_ENDURING, t)
    drift(g, p, p.time_step)  # books its own parts
    t = tick(p)
    deposit_slow_clusters(g, p, g.scratch_flags)
    t = tock(p, S_JAM, t)
    process_changed(g, p, f)
    t = tock(p, S_SURFACE, t)
    if f.features.sheltering is not None:
        mark_wakes(g, f)
        t = tock(p, S_SHELTER, t)
    update_flagged(g, p, f, False)
    t = tock(p, S_SURFACE, t)
    if f.features.sheltering is not None:
        update_mobile_exposures(g, f)
        t = tock(p, S_SHELTER, t)
    flow_and_entrainment(g, p, f)
    t = tock(p, S_FLUID, t)
    kick_all(g, p, h)
    t = tock(p, S_KICK, t)
    accumulate(g, f)
    g.counters[Counter.STEPS] += 1
    tock(p, S_ACCUMULATE, t)


class TrackColumn(Slot):
    """The columns of the buffer ``run_transport_steps_tracking`` fills, one index each;
    the lower-case member names are the trajectory variables they become
    (``output.variables.TRAJECTORY_VARIABLES``). A grain's state (a code) and exposure
    are stored as float64 like the rest."""

    X = 0, "m", "streamwise position of the centre, wrapped into [0, Lx)"
    Y = 1, "m", "cross-stream position of the centre, wrapped into [0, Ly)"
    Z = 2, "m", "height of the centre above the plane z = 0"
    U = 3, "m s-1", "streamwise velocity"
    V = 4, "m s-1", "cross-stream velocity"
    W = 5, "m s-1", "vertical velocity"
    STATE = 6, "1", "STATIC or MOBILE"
    EXPOSURE = 7, "1", "flow exposure E"


@kernel
def run_transport_steps_tracking(g, p, f, first_step, n_steps, every, tracked, out):
    """Run ``n_steps`` transport steps after step ``first_step``, recording the grains
    ``tracked`` (int64 (k,)) after every step whose number is a multiple of ``every``.

    out: float64 (samples, k, len(TrackColumn)) receives the ``TrackColumn`` columns,
    x, y, z (m), u, v, w (m/s), state and exposure (1), one row per recorded step in
    order. Returns how many were recorded.
    """
    rows = 0
    lx, ly = g.geometry[Geometry.LX], g.geometry[Geometry.LY]
    for k in range(1, n_steps + 1):
        transport_step(g, p, f)
        if (first_step + k) % every == 0:
            for q in range(tracked.shape[0]):
                i = tracked[q]
                out[rows, q, TrackColumn.X] = g.pos[i, 0] % lx
                out[rows, q, TrackColumn.Y] = g.pos[i, 1] % ly
                out[rows, q, TrackColumn.Z] = g.pos[i, 2]
                out[rows, q, TrackColumn.U] = g.vel[i, 0]
                out[rows, q, TrackColumn.V] = g.vel[i, 1]
                out[rows, q, TrackColumn.W] = g.vel[i, 2]
                out[rows, q, TrackColumn.STATE] = g.state[i]
                out[rows, q, TrackColumn.EXPOSURE] = g.exposure[i]
            rows += 1
    return rows


_NOTHING_TRACKED = np.empty(0, dtype=np.int64)
_NO_RECORDS = np.empty((0, 0, len(TrackColumn)))


def run_transport_steps(g, p, f, n_steps):
    """Run ``n_steps`` transport steps, recording nothing.

    The loop of ``run_transport_steps_tracking`` with no grain tracked: a scene then compiles one
    loop over its step, not two, each with the whole step inlined.
    """
    run_transport_steps_tracking(g, p, f, 0, n_steps, n_steps + 1, _NOTHING_TRACKED, _NO_RECORDS)


@kernel
def mobile_momentum_x(g, p):
    """Streamwise momentum of the moving grains, added mass included (kg m/s)."""
    total = 0.0
    for k in range(g.n_mobile[0]):
        i = g.mobile[k]
        total += g.mass[i] * g.vel[i, 0]
    return p.momentum_scale * total
