"""The event loop of a step's drift (docs/model.md: collisions; entrainment and deposition; time stepping).

During the drift of a step every moving grain travels in a straight line at the
velocity the half-kick gave it. Each moving grain's next event is predicted exactly
(``prediction``) and kept in an indexed heap (``event_queue``); ``drift`` handles the
events in time order, so grains neither overlap nor tunnel, whatever the step. Each
grain has its own clock (``t_local``) and is moved up to the current time only when it
takes part in an event; a predicted event is dropped when the partner's ``count`` has
changed since. What an event does is elsewhere: collisions in ``collisions``, slow
contacts in ``enduring`` and ``deposition``; a grain caught in more than p.max_events
events in one step is halted (``halt``), and the jam rule (``jam``) reads the motion
of each rule window that ``drift`` books.
"""

from __future__ import annotations

import numpy as np

from bedsim.engine.cells import Geometry
from bedsim.engine.collisions import collide_moving, collide_static, hit_obstacle
from bedsim.engine.deposition import deposit_during_drift
from bedsim.engine.event_queue import queue_clear, queue_top
from bedsim.engine.geometry import drift_to, minimum_image
from bedsim.engine.jam import STUCK_MOTION
from bedsim.engine.jit import kernel
from bedsim.engine.prediction import cross_cell, note_events, schedule
from bedsim.engine.profile import S_EVENTS, tick, tock
from bedsim.engine.stack import stack_vector
from bedsim.engine.state import (
    Counter,
    EVENT_CELL,
    EVENT_PLANE,
    MOBILE,
    Momentum,
    PLANE,
)


@kernel
def halt(g, p, i):
    """Stop grain ``i``: it is caught in a train of more than p.max_events contacts in
    this step (counted in Counter.EVENT_CAP_HITS; the stability check reports it)."""
    g.momentum[Momentum.LOSS_HALTS] += p.momentum_scale * g.mass[i] * g.vel[i, 0]
    g.vel[i, 0] = 0.0
    g.vel[i, 1] = 0.0
    g.vel[i, 2] = 0.0
    g.count[i] += 1
    g.counters[Counter.EVENT_CAP_HITS] += 1


@kernel
def drift(g, p, duration):
    """Move every mobile grain through ``duration`` seconds, handling events in time order.

    On entry every mobile grain is at t_local = 0; on exit at t_local = 0 again with
    positions advanced by ``duration``. Deposited grains leave the mobile list. The
    step count g.counters[Counter.STEPS] places the drift in its rule window (p.window_steps
    steps, about REST_TIME): at the window's end every moving grain's motion over the
    window, and whether it was halted in any of its steps, update its stuck count for
    the jam rule.
    """
    start = tick(p)
    n_mob = g.n_mobile[0]
    window_steps = p.window_steps
    position = g.counters[Counter.STEPS] % window_steps
    window_end = position == window_steps - 1
    queue_clear(g.heap, g.heap_where, g.heap_size)
    if position == 0 and window_steps > 1:
        g.events_peak[:] = 0
    for k in range(n_mob):
        i = g.mobile[k]
        g.t_local[i] = 0.0
        g.events_in_step[i] = 0
        if position == 0:
            g.drift_start[i, 0] = g.pos[i, 0]
            g.drift_start[i, 1] = g.pos[i, 1]
            g.drift_start[i, 2] = g.pos[i, 2]
        schedule(g, p, i, 0.0)
    while True:
        i = queue_top(g.heap, g.heap_size)
        if i < 0:
            break
        t = g.ev_time[i]
        if not t < duration:
            break
        drift_to(g, i, t)
        partner = g.ev_partner[i]
        if partner >= 0 and g.count[partner] != g.ev_partner_count[i]:
            g.counters[Counter.STALE_EVENTS] += 1
            schedule(g, p, i, t)
            continue
        g.events_in_step[i] += 1
        deposited = False
        if partner >= 0:
            if g.state[partner] == MOBILE:
                collide_moving(g, p, i, partner, t)
                if g.events_in_step[partner] > p.max_events:
                    halt(g, p, partner)
                schedule(g, p, partner, t)
            else:
                deposited = collide_static(g, p, i, partner, t)
        elif partner == EVENT_PLANE:
            g.counters[Counter.PLANE_COLLISIONS] += 1
            if p.capture_on_plane:
                g.pos[i, 2] = 0.0
                owners = stack_vector(1, np.int64)
                owners[0] = PLANE
                chosen = stack_vector(3, np.int64)
                chosen[0], chosen[1], chosen[2] = 0, -1, -1
                deposit_during_drift(g, p, i, owners, chosen, t)
                g.counters[Counter.DEPOSITIONS] += 1
                deposited = True
            else:
                deposited = hit_obstacle(g, p, i, 0.0, 0.0, -1.0, t)
                g.count[i] += 1
        elif partner == EVENT_CELL:
            g.events_in_step[i] -= 1
            g.counters[Counter.CELL_CROSSINGS] += 1
            cross_cell(g, i)
        if deposited:
            continue
        if g.events_in_step[i] > p.max_events:
            halt(g, p, i)
        schedule(g, p, i, t)
    # bring every mobile grain to the end of the drift; drop deposited grains from the list
    kept = 0
    for k in range(g.n_mobile[0]):
        i = g.mobile[k]
        if g.state[i] == MOBILE:
            drift_to(g, i, duration)
            g.t_local[i] = 0.0
            note_events(g, i)
            if window_end:
                dx = minimum_image(g.pos[i, 0] - g.drift_start[i, 0], g.geometry[Geometry.LX])
                dy = minimum_image(g.pos[i, 1] - g.drift_start[i, 1], g.geometry[Geometry.LY])
                dz = g.pos[i, 2] - g.drift_start[i, 2]
                still = dx * dx + dy * dy + dz * dz < (STUCK_MOTION * g.diameter[i]) ** 2
                halted = max(g.events_in_step[i], g.events_peak[i]) > p.max_events
                g.stuck[i] = g.stuck[i] + 1 if (still or halted) else 0
            else:
                g.events_peak[i] = max(g.events_peak[i], g.events_in_step[i])
            g.mobile[kept] = i
            kept += 1
    g.n_mobile[0] = kept
    tock(p, S_EVENTS, start)
