"""Predicting each moving grain's next event inside a step (docs/model.md: collisions; time stepping).

During the drift every moving grain travels in a straight line at the velocity the
half-kick gave it. Its next event, whichever comes first of a contact with another
grain, the plane z = 0 or leaving its cell, is found exactly (a quadratic in time,
``geometry.contact_time``) by ``predict`` and kept in the event queue
(``event_queue``) by ``schedule``. A grain that changes between static and moving
makes the moving grains around it look again (``repredict_around``); a grain reaching
a wall of its cell moves into the next cell (``cross_cell``); ``note_events`` counts a
grain's events of the step.
"""

from __future__ import annotations

import numpy as np

from bedsim.engine.cells import Geometry, cell_coordinates, cell_insert, cell_remove, neighbour_cells
from bedsim.engine.event_queue import queue_set
from bedsim.engine.geometry import drift_to, contact_time, minimum_image
from bedsim.engine.jit import kernel
from bedsim.engine.profile import S_EVENTS, S_PREDICT, S_QUEUE, book, tick
from bedsim.engine.stack import stack_vector
from bedsim.engine.state import EVENT_CELL, EVENT_NONE, EVENT_PLANE, MOBILE


@kernel
def predict(g, p, i, now):
    """Find grain ``i``'s next event after ``now`` (s) and store it in ev_*; i is at ``now``.

    Of two grains met at the same instant (to the last bit) the lower index is the
    partner, so the event does not depend on the order in which the cells and their
    lists are walked. A grain met at the same instant as the plane or a cell wall
    comes first."""
    geo = g.geometry
    lx, ly = geo[Geometry.LX], geo[Geometry.LY]
    xi, yi, zi = g.pos[i, 0], g.pos[i, 1], g.pos[i, 2]
    ux, uy, uz = g.vel[i, 0], g.vel[i, 1], g.vel[i, 2]
    ri = 0.5 * g.diameter[i]
    best = np.inf
    partner = EVENT_NONE
    axis = 0
    nb = stack_vector(27, np.int64)
    m = neighbour_cells(g.cell[i], g.dims, nb)
    for q in range(m):
        j = g.head[nb[q]]
        while j >= 0:
            if j != i:
                if g.state[j] == MOBILE:
                    h = now - g.t_local[j]
                    xj = g.pos[j, 0] + g.vel[j, 0] * h
                    yj = g.pos[j, 1] + g.vel[j, 1] * h
                    zj = g.pos[j, 2] + g.vel[j, 2] * h
                    wx = g.vel[j, 0] - ux
                    wy = g.vel[j, 1] - uy
                    wz = g.vel[j, 2] - uz
                else:
                    xj = g.pos[j, 0]
                    yj = g.pos[j, 1]
                    zj = g.pos[j, 2]
                    wx = -ux
                    wy = -uy
                    wz = -uz
                rx = minimum_image(xj - xi, lx)
                ry = minimum_image(yj - yi, ly)
                rz = zj - zi
                t = contact_time(rx, ry, rz, wx, wy, wz, ri + 0.5 * g.diameter[j], p.approach_epsilon)
                # the earliest contact; of contacts at the same instant, the lowest index
                if now + t < best or (now + t == best and j < partner):
                    best = now + t
                    partner = j
            j = g.nxt[j]
    # the plane z = 0, reached by the centre
    if uz < 0.0:
        t = zi / -uz if zi > 0.0 else 0.0
        if now + t < best:
            best = now + t
            partner = EVENT_PLANE
    # leaving the cell
    c = g.cell[i]
    ncz = g.dims[2]
    ix, iy, iz = cell_coordinates(c, g.dims)
    if ux > 0.0:
        t = max(((ix + 1) * geo[Geometry.HX] - xi) / ux, 0.0)
        if now + t < best:
            best, partner, axis = now + t, EVENT_CELL, 1
    elif ux < 0.0:
        t = max((xi - ix * geo[Geometry.HX]) / -ux, 0.0)
        if now + t < best:
            best, partner, axis = now + t, EVENT_CELL, 0
    if uy > 0.0:
        t = max(((iy + 1) * geo[Geometry.HY] - yi) / uy, 0.0)
        if now + t < best:
            best, partner, axis = now + t, EVENT_CELL, 3
    elif uy < 0.0:
        t = max((yi - iy * geo[Geometry.HY]) / -uy, 0.0)
        if now + t < best:
            best, partner, axis = now + t, EVENT_CELL, 2
    if uz > 0.0 and iz < ncz - 1:
        t = max(((iz + 1) * geo[Geometry.HZ] - zi) / uz, 0.0)
        if now + t < best:
            best, partner, axis = now + t, EVENT_CELL, 5
    elif uz < 0.0 and iz > 0:
        t = max((zi - iz * geo[Geometry.HZ]) / -uz, 0.0)
        if now + t < best:
            best, partner, axis = now + t, EVENT_CELL, 4
    g.ev_time[i] = best
    g.ev_partner[i] = partner
    g.ev_axis[i] = axis
    if partner >= 0:
        g.ev_partner_count[i] = g.count[partner]


@kernel
def schedule(g, p, i, now):
    """Predict grain ``i``'s next event after ``now`` (s; i is at ``now``) and put it in
    the event queue, or re-time it there."""
    start = tick(p)  # timed here, not inside predict: the hook there slowed the plain step
    predict(g, p, i, now)
    book(p, S_PREDICT, S_EVENTS, start)
    start = tick(p)
    queue_set(g.heap, g.heap_where, g.heap_size, g.ev_time, i)
    book(p, S_QUEUE, S_EVENTS, start)


@kernel
def repredict_around(g, p, i, now):
    """Every moving grain near grain ``i`` looks again for its next event after ``now``
    (s): i changed between static and moving, which their predictions assumed."""
    nb = stack_vector(27, np.int64)
    m = neighbour_cells(g.cell[i], g.dims, nb)
    for q in range(m):
        k = g.head[nb[q]]
        while k >= 0:
            if g.state[k] == MOBILE:
                drift_to(g, k, now)
                schedule(g, p, k, now)
            k = g.nxt[k]


@kernel
def cross_cell(g, i):
    """Move grain ``i`` (on a face of its cell) into the next cell; wrap x and y periodically."""
    geo = g.geometry
    ncx, ncy = g.dims[0], g.dims[1]
    c = g.cell[i]
    ix, iy, iz = cell_coordinates(c, g.dims)
    axis = g.ev_axis[i]
    if axis == 1:
        ix += 1
        g.pos[i, 0] = ix * geo[Geometry.HX]
        if ix == ncx:
            ix = 0
            g.pos[i, 0] = 0.0
    elif axis == 0:
        g.pos[i, 0] = ix * geo[Geometry.HX]
        ix -= 1
        if ix < 0:
            ix = ncx - 1
            g.pos[i, 0] = geo[Geometry.LX]
    elif axis == 3:
        iy += 1
        g.pos[i, 1] = iy * geo[Geometry.HY]
        if iy == ncy:
            iy = 0
            g.pos[i, 1] = 0.0
    elif axis == 2:
        g.pos[i, 1] = iy * geo[Geometry.HY]
        iy -= 1
        if iy < 0:
            iy = ncy - 1
            g.pos[i, 1] = geo[Geometry.LY]
    elif axis == 5:
        iz += 1
    else:
        iz -= 1
    cell_remove(g.head, g.nxt, g.prv, g.cell, i)
    cell_insert(g.head, g.nxt, g.prv, g.cell, i, (iz * ncy + iy) * ncx + ix)


@kernel
def note_events(g, i):
    """Count grain ``i``'s events of this step in g.event_histogram (``state.N_EVENT_BINS``)."""
    n = g.events_in_step[i]
    b = 0
    while n > 0 and b < g.event_histogram.size - 1:
        n >>= 1
        b += 1
    g.event_histogram[b] += 1
