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
nor h_s is formed. ``drift`` leaves out impact entrainment, mobile-mobile collisions
and the energy audit in the same way (the grain engine's switches, ``p.features``).
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.engine.cells import cell_coordinates, neighbour_cells, streamwise_cells, wake_strip
from bedsim.engine.drift import drift
from bedsim.engine.geometry import minimum_image, periodic_offset
from bedsim.engine.flow import (
    A_DRAG_MOBILE,
    A_DRAG_TOTAL,
    A_LAYER_THICKNESS,
    A_LAYER_VELOCITY,
    A_MOBILE_UX,
    A_N_MOBILE,
    A_STEPS,
    A_VOLUME_FLUX,
)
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
from bedsim.engine.resting import deposit_slow_clusters, release_static, resolve_enduring_contacts
from bedsim.engine.shelter import exposure_at, wake_factor
from bedsim.engine.state import C_ENTRAIN_DRAG, C_STEPS, MOBILE, STATIC
from bedsim.engine.step import kick_all
from bedsim.engine.surface import hold_range


HOLD_MARGIN = 1.0 + 1e-6
"""A push beyond the hold range by less than this factor does not entrain (1): the
deposition test accepts the same small residual, so a grain just deposited stays."""


COLUMN_DEPTH = 2
"""Cell layers (each d_max deep) below a grain that came or went in which surface
membership is looked at again (1): a grain deeper than that under it is covered by
others too."""


@kernel
def flag(f, j, hold, exposure):
    """Mark grain ``j`` for a new hold limit and/or exposure at the next update."""
    if hold:
        f.hold_dirty[j] = True
    if exposure:
        f.exposure_dirty[j] = True
    if not f.dirty_listed[j]:
        f.dirty_listed[j] = True
        f.dirty[f.n_dirty[0]] = j
        f.n_dirty[0] += 1


@kernel
def mark_wake(g, f, source):
    """Flag the static surface grains inside grain ``source``'s wake cone for new exposure."""
    if f.shelter_length <= 0.0:
        return
    d = g.diameter[source]
    reach = int(math.ceil(f.shelter_length * d / g.geometry[0]))
    cells = np.empty(9 * (reach + 1), dtype=np.int64)
    lx, ly = g.geometry[3], g.geometry[4]
    xs, ys, zs = g.pos[source, 0], g.pos[source, 1], g.pos[source, 2]
    lift = 0.5 * f.exposure_height
    if lift == 0.0:
        m = wake_strip(g.cell[source], ys, zs, g.geometry, g.dims, 0, reach, cells)
    else:
        # a grain's centre lies up to a radius below the point where its exposure is taken
        m = streamwise_cells(g.cell[source], g.dims, 0, reach, cells)
    half = 0.5 * d
    for q in range(m):
        j = g.head[cells[q]]
        while j >= 0:
            dz = g.pos[j, 2] + lift * g.diameter[j] - zs
            # a grain farther than d / 2 off the axis in z or y is outside the cone
            if f.in_surface[j] and not f.wake_listed[j] and -half <= dz <= half:
                dy = minimum_image(g.pos[j, 1] - ys, ly)
                if -half <= dy <= half:
                    xi = periodic_offset(g.pos[j, 0] - xs, lx)
                    if wake_factor(xi, math.sqrt(dy * dy + dz * dz), d, f.shelter_length) < 1.0:
                        flag(f, j, False, True)
                        f.wake_listed[j] = True
                        f.wake_list[f.n_wake[0]] = j
                        f.n_wake[0] += 1
            j = g.nxt[j]


@kernel
def mark_wakes(g, f):
    """``mark_wake`` for every moving grain, after the drift; the grains found are kept
    in f.wake_list (each once) for ``mark_previous_wakes``."""
    for k in range(g.n_mobile[0]):
        mark_wake(g, f, g.mobile[k])


@kernel
def mark_previous_wakes(g, f):
    """Before the drift: flag again the grains that lay in the wakes of the moving
    grains after the last drift. Positions have not changed since, so these are the
    grains in the wakes where the moving grains are now, whose exposure changes as
    they move away. Grains that started moving since are booked by ``mark_around``."""
    for k in range(f.n_wake[0]):
        j = f.wake_list[k]
        f.wake_listed[j] = False
        if f.in_surface[j]:
            flag(f, j, False, True)
    f.n_wake[0] = 0


@kernel
def mark_around(g, p, f, c):
    """Grain ``c`` deposited or left the bed: its static neighbours need new hold limits,
    the grains downstream new exposures, and the grains below it (whose cover and
    load it changed) a new look at whether they are surface grains."""
    refresh_column(g, f, c)
    nb = np.empty(27, dtype=np.int64)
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
def flag_downstream(g, f, c):
    """Flag for a new exposure every grain that grain ``c``'s wake can reach (with
    sheltering): c came, went or began or ceased to cast a wake."""
    if f.features.sheltering is not None and f.shelter_length > 0.0:
        reach = int(math.ceil(f.shelter_length * g.diameter[c] / g.geometry[0]))
        cells = np.empty(9 * (reach + 2), dtype=np.int64)
        m = streamwise_cells(g.cell[c], g.dims, 1, reach, cells)
        for q in range(m):
            j = g.head[cells[q]]
            while j >= 0:
                flag(f, j, False, True)
                j = g.nxt[j]


@kernel
def process_changed(g, p, f):
    """Book every grain listed in g.changed (deposited or entrained) and clear the list."""
    for k in range(g.n_changed[0]):
        c = g.changed[k]
        mark_around(g, p, f, c)
        g.changed_flags[c] = False
    g.n_changed[0] = 0


@kernel
def covered(g, i):
    """True when a static grain lies over grain ``i``: its centre is above i's top and
    its disc in plan view (of its own radius) covers the vertical through i's centre.
    A neighbour beside i, even a higher one, does not cover it."""
    ncx, ncy, ncz = g.dims[0], g.dims[1], g.dims[2]
    ix, iy, iz = cell_coordinates(g.cell[i], g.dims)
    lx, ly = g.geometry[3], g.geometry[4]
    xi, yi = g.pos[i, 0], g.pos[i, 1]
    top = g.pos[i, 2] + 0.5 * g.diameter[i]
    for jz in range(iz, ncz):
        for dy in range(-1, 2):
            jy = (iy + dy) % ncy
            for dx in range(-1, 2):
                jx = (ix + dx) % ncx
                j = g.head[(jz * ncy + jy) * ncx + jx]
                while j >= 0:
                    if j != i and g.state[j] == STATIC and g.pos[j, 2] > top:
                        rx = minimum_image(g.pos[j, 0] - xi, lx)
                        ry = minimum_image(g.pos[j, 1] - yi, ly)
                        r = 0.5 * g.diameter[j]
                        if rx * rx + ry * ry < r * r:
                            return True
                    j = g.nxt[j]
    return False


@kernel
def is_surface_grain(g, f, i):
    """A bed-surface grain: static, entrainable, nothing rests on it (paper sec. 2a) and
    no static grain lies over it (``covered``): a grain caged inside the packing with
    nothing resting on it is buried all the same, and the flow does not reach it."""
    if not (g.in_play[i] and g.state[i] == STATIC and f.entrainable[i] and g.n_carried[i] == 0):
        return False
    return not covered(g, i)


@kernel
def set_surface(g, f, i, on):
    """Add grain ``i`` to the surface list (flagged for a hold range and an exposure) or
    remove it."""
    if on and not f.in_surface[i]:
        f.in_surface[i] = True
        f.surface_where[i] = f.n_surface[0]
        f.surface[f.n_surface[0]] = i
        f.n_surface[0] += 1
        f.surface_dirty[0] = True
        flag(f, i, True, True)
        if f.exposed_casters:
            flag_downstream(g, f, i)  # it casts a wake now
    elif not on and f.in_surface[i]:
        f.in_surface[i] = False
        k = f.surface_where[i]
        last = f.surface[f.n_surface[0] - 1]
        f.surface[k] = last
        f.surface_where[last] = k
        f.surface_where[i] = -1
        f.n_surface[0] -= 1
        f.surface_dirty[0] = True
        if f.exposed_casters and g.state[i] == STATIC:
            flag_downstream(g, f, i)  # buried, it casts no wake any more


@kernel
def refresh_column(g, f, c):
    """Grain ``c`` came or went: look again at grain c and at every static grain in the
    3 x 3 cell columns down to COLUMN_DEPTH layers below it (its supports lose or gain
    its load; those under it lose or gain its cover)."""
    set_surface(g, f, c, is_surface_grain(g, f, c))
    ncx, ncy = g.dims[0], g.dims[1]
    ix, iy, iz = cell_coordinates(g.cell[c], g.dims)
    for jz in range(max(0, iz - COLUMN_DEPTH), iz + 1):
        for dy in range(-1, 2):
            jy = (iy + dy) % ncy
            for dx in range(-1, 2):
                jx = (ix + dx) % ncx
                j = g.head[(jz * ncy + jy) * ncx + jx]
                while j >= 0:
                    if g.state[j] == STATIC and f.entrainable[j]:
                        set_surface(g, f, j, is_surface_grain(g, f, j))
                    j = g.nxt[j]


@kernel
def rebuild_surface(g, f):
    """Decide every grain's surface membership afresh (before the first step)."""
    for i in range(g.diameter.shape[0]):
        set_surface(g, f, i, is_surface_grain(g, f, i))


@kernel
def sort_by_height(g, f):
    """Order f.by_height (positions in the surface list) by grain height, when stale."""
    if not f.surface_dirty[0]:
        return
    ns = f.n_surface[0]
    for k in range(ns):
        f.scratch_z[k] = g.pos[f.surface[k], 2]
    order = np.argsort(f.scratch_z[:ns])
    for k in range(ns):
        f.by_height[k] = order[k]
    f.surface_dirty[0] = False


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
def update_mobile_exposures(g, f):
    """Exposure of every moving grain at its present position."""
    if f.shelter_length <= 0.0:
        return
    for k in range(g.n_mobile[0]):
        i = g.mobile[k]
        g.exposure[i] = exposure_at(g.pos, g.diameter, g.in_play, g.head, g.nxt, g.cell, g.geometry,
                                    g.dims, i, f.shelter_length, f.d_max, f.exposure_height,
                                    f.exposed_casters, f.in_surface, g.state)


@kernel
def prepare(g, p, f):
    """Build the surface list and every exposure and hold limit before the first step."""
    rebuild_surface(g, f)
    for k in range(g.n_mobile[0]):
        flag(f, g.mobile[k], False, True)
    update_flagged(g, p, f, True)
    if f.features.sheltering is not None:
        mark_wakes(g, f)


@kernel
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
        f.acc[A_DRAG_TOTAL] += total / f.area
        f.acc[A_DRAG_MOBILE] += mobile_drag / f.area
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
            g.counters[C_ENTRAIN_DRAG] += 1


@kernel
def accumulate(g, f):
    """Add the end-of-step transport, layer and grain counts to the interval sums."""
    flux = 0.0
    ux = 0.0
    for k in range(g.n_mobile[0]):
        i = g.mobile[k]
        flux += math.pi / 6.0 * g.diameter[i] ** 3 * g.vel[i, 0]
        ux += g.vel[i, 0]
    f.acc[A_STEPS] += 1.0
    f.acc[A_VOLUME_FLUX] += flux / f.area
    f.acc[A_N_MOBILE] += g.n_mobile[0]
    f.acc[A_MOBILE_UX] += ux
    f.acc[A_LAYER_VELOCITY] += g.layer_velocity[0]
    f.acc[A_LAYER_THICKNESS] += f.layer_thickness[0]


@kernel(inline="always")
def transport_step(g, p, f):
    """Advance grains, bed and flow by one time step p.time_step (s); the processes in
    p.features and f.features only (see the module docstring).

    Inlined into ``advance_recording`` as numba IR, so that a scene compiles one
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
    g.counters[C_STEPS] += 1
    tock(p, S_ACCUMULATE, t)


@kernel
def advance_recording(g, p, f, first_step, n_steps, every, tracked, out):
    """Run ``n_steps`` transport steps after step ``first_step``, recording the grains
    ``tracked`` (int64 (k,)) after every step whose number is a multiple of ``every``.

    out: float64 (samples, k, 8) receives x, y, z (m), u, v, w (m/s), state and
    exposure (1), one row per recorded step in order. Returns how many were recorded.
    """
    rows = 0
    lx, ly = g.geometry[3], g.geometry[4]
    for k in range(1, n_steps + 1):
        transport_step(g, p, f)
        if (first_step + k) % every == 0:
            for q in range(tracked.shape[0]):
                i = tracked[q]
                out[rows, q, 0] = g.pos[i, 0] % lx
                out[rows, q, 1] = g.pos[i, 1] % ly
                out[rows, q, 2] = g.pos[i, 2]
                out[rows, q, 3] = g.vel[i, 0]
                out[rows, q, 4] = g.vel[i, 1]
                out[rows, q, 5] = g.vel[i, 2]
                out[rows, q, 6] = g.state[i]
                out[rows, q, 7] = g.exposure[i]
            rows += 1
    return rows


_NOTHING_TRACKED = np.empty(0, dtype=np.int64)
_NO_RECORDS = np.empty((0, 0, 8))


def advance_transport(g, p, f, n_steps):
    """Run ``n_steps`` transport steps, recording nothing.

    The loop of ``advance_recording`` with no grain tracked: a scene then compiles one
    loop over its step, not two, each with the whole step inlined.
    """
    advance_recording(g, p, f, 0, n_steps, n_steps + 1, _NOTHING_TRACKED, _NO_RECORDS)


@kernel
def mobile_momentum_x(g, p):
    """Streamwise momentum of the moving grains, added mass included (kg m/s)."""
    total = 0.0
    for k in range(g.n_mobile[0]):
        i = g.mobile[k]
        total += g.mass[i] * g.vel[i, 0]
    return p.momentum_scale * total
