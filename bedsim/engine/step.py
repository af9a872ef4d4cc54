"""One kick-drift-kick step of the grains alone (``grain_step``: settling and the
single-grain ladders, no bed surface and no coupled flow; the coupled step is
``transport.transport_step``), its loop (``run_grain_steps``), the half-kick both
steps share (``kick_all``) and the release of settling grains (``release``).

Strang splitting: half a step of weight + drag (``drag.kick_velocity``, positions
fixed), a full step of straight-line drift with time-ordered collisions
(``drift.drift``), then the second half-kick. Each part is second-order accurate
and stable for any dt / tau_p, so the step is too for smooth flight.
"""

from __future__ import annotations

import numpy as np

from bedsim.engine.cells import Geometry, cell_insert, cell_of_position, neighbour_cells
from bedsim.engine.drag import drag_inertia, exposed_flow, kick_velocity
from bedsim.engine.drift import drift
from bedsim.engine.enduring import resolve_enduring_contacts
from bedsim.engine.geometry import minimum_image
from bedsim.engine.jam import deposit_slow_clusters
from bedsim.engine.jit import kernel
from bedsim.engine.stack import stack_vector
from bedsim.engine.state import Counter, MOBILE, Momentum


@kernel
def kick_all(g, p, h):
    """Half-kick: advance every mobile grain's velocity by ``h`` seconds of weight and drag.

    The exposure E enters as p.exposure_scales_drag reads it (``drag.exposed_flow``):
    the fluid velocity E U_s (default), or the velocity U_s with the drag scaled by E,
    integrated as the unscaled drag with inertia (s + Cm) / E (``drag.drag_inertia``).
    The streamwise momentum the drag gives the grains is added to g.momentum[Momentum.SUPPLY]
    (weight has no streamwise part, so the whole change of u_x is drag).
    """
    uf = stack_vector(3, np.float64)
    uf[:] = 0.0
    supply = 0.0
    for k in range(g.n_mobile[0]):
        i = g.mobile[k]
        velocity, scale = exposed_flow(g.exposure[i], g.layer_velocity[0], p.exposure_scales_drag)
        uf[0] = velocity
        before = g.vel[i, 0]
        kick_velocity(g.vel[i], uf, h, g.diameter[i], p.viscosity, p.buoyancy, drag_inertia(p.inertia, scale),
                      p.drag_law)
        supply += g.mass[i] * (g.vel[i, 0] - before)
    g.momentum[Momentum.SUPPLY] += p.momentum_scale * supply


@kernel
def grain_step(g, p):
    """Advance the grains by one time step p.time_step (s)."""
    h = 0.5 * p.time_step
    kick_all(g, p, h)
    resolve_enduring_contacts(g, p)
    drift(g, p, p.time_step)
    deposit_slow_clusters(g, p, g.scratch_flags)
    kick_all(g, p, h)
    g.counters[Counter.STEPS] += 1


@kernel
def run_grain_steps(g, p, max_steps, stop_below_mobile):
    """Run up to ``max_steps`` steps; stop early once fewer than ``stop_below_mobile``
    grains move. Returns the number of steps taken."""
    k = 0
    while k < max_steps and g.n_mobile[0] >= stop_below_mobile:
        grain_step(g, p)
        k += 1
    return k


@kernel
def release(g, first, candidates, n_wanted):
    """Release grains ``first``, ``first + 1``, ... at rest at candidate centres.

    candidates: float64 (m, 3) positions (m) tried in order; a candidate that would
    overlap a grain in play is skipped. Released grains become MOBILE and enter the
    grid. Returns (grains released, candidates used).
    """
    lx, ly = g.geometry[Geometry.LX], g.geometry[Geometry.LY]
    nb = stack_vector(27, np.int64)
    placed = 0
    c_used = 0
    while placed < n_wanted and c_used < candidates.shape[0]:
        x, y, z = candidates[c_used, 0], candidates[c_used, 1], candidates[c_used, 2]
        c_used += 1
        i = first + placed
        ri = 0.5 * g.diameter[i]
        c = cell_of_position(x, y, z, g.geometry, g.dims)
        m = neighbour_cells(c, g.dims, nb)
        free = True
        for q in range(m):
            j = g.head[nb[q]]
            while j >= 0 and free:
                dx = minimum_image(g.pos[j, 0] - x, lx)
                dy = minimum_image(g.pos[j, 1] - y, ly)
                dz = g.pos[j, 2] - z
                s = ri + 0.5 * g.diameter[j]
                if dx * dx + dy * dy + dz * dz < s * s:
                    free = False
                j = g.nxt[j]
            if not free:
                break
        if not free:
            continue
        g.pos[i, 0] = x
        g.pos[i, 1] = y
        g.pos[i, 2] = z
        g.vel[i, :] = 0.0
        g.t_local[i] = 0.0
        g.state[i] = MOBILE
        g.in_play[i] = True
        cell_insert(g.head, g.nxt, g.prv, g.cell, i, c)
        g.mobile[g.n_mobile[0]] = i
        g.n_mobile[0] += 1
        placed += 1
    return placed, c_used
