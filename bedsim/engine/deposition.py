"""Grains joining and leaving the bed (docs/model.md: entrainment and deposition).

What touches a grain (``touching_contacts``, ``static_contacts``) and the force it must
be held against (``hold_force``); a slow contact with the bed during the drift, which
deposits the grain when it is slow and held (``resting_contact``,
``deposit_during_drift``); deposition itself with its support bookkeeping
(``deposit``) and release (``release_static``). The list of grains that changed
(``note_changed``) tells the bed surface what to look at again.
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.engine.cells import Geometry, neighbour_cells
from bedsim.engine.contacts import MAX_CONTACTS, is_held, project_to_contacts
from bedsim.engine.drag import resting_drag_push
from bedsim.engine.enduring import plastic_group
from bedsim.engine.event_queue import queue_remove
from bedsim.engine.geometry import minimum_image
from bedsim.engine.jit import kernel
from bedsim.engine.prediction import note_events, repredict_around
from bedsim.engine.stack import stack_matrix, stack_vector
from bedsim.engine.state import (
    Counter,
    Momentum,
    MOBILE,
    NO_SUPPORT,
    PLANE,
    STATIC,
)


@kernel
def touching_contacts(g, p, i, members, normals, owners):
    """Grains touching grain ``i`` that are static or flagged in ``members`` (and the plane).

    Fills normals (from each contact to i) and owners like ``static_contacts``; returns
    how many.
    """
    geo = g.geometry
    xi, yi, zi = g.pos[i, 0], g.pos[i, 1], g.pos[i, 2]
    ri = 0.5 * g.diameter[i]
    m = 0
    nb = stack_vector(27, np.int64)
    nc = neighbour_cells(g.cell[i], g.dims, nb)
    for q in range(nc):
        j = g.head[nb[q]]
        while j >= 0:
            if j != i and (g.state[j] == STATIC or members[j]) and m < MAX_CONTACTS:
                rx = minimum_image(xi - g.pos[j, 0], geo[Geometry.LX])
                ry = minimum_image(yi - g.pos[j, 1], geo[Geometry.LY])
                rz = zi - g.pos[j, 2]
                dist = math.sqrt(rx * rx + ry * ry + rz * rz)
                sigma = ri + 0.5 * g.diameter[j]
                gap = min(p.contact_gap, p.contact_gap_relative * sigma)
                if dist - sigma <= gap and dist > 0.0:
                    normals[m, 0] = rx / dist
                    normals[m, 1] = ry / dist
                    normals[m, 2] = rz / dist
                    owners[m] = j
                    m += 1
            j = g.nxt[j]
    if zi <= min(p.contact_gap, p.contact_gap_relative * ri) and m < MAX_CONTACTS:
        normals[m, 0] = 0.0
        normals[m, 1] = 0.0
        normals[m, 2] = 1.0
        owners[m] = PLANE
        m += 1
    return m


@kernel
def static_contacts(g, p, i, normals, owners):
    """Static grains (and the plane) touching grain ``i``; returns how many.

    normals: float64 (MAX_CONTACTS, 3) unit normals from each obstacle to grain i;
    owners: int64 (MAX_CONTACTS,) the obstacle's index or PLANE. Touching means a
    surface gap below min(contact_gap, contact_gap_relative * sum of radii).
    Uses g.scratch_flags, which is all False outside ``deposit_slow_clusters``.
    """
    return touching_contacts(g, p, i, g.scratch_flags, normals, owners)


@kernel
def hold_force(g, p, i, out):
    """Force on a grain at rest, per unit fluid mass of its volume (m/s^2), into ``out`` (3,).

    Submerged weight (s - 1) g plus the drag of the flow on a grain at rest
    (``drag.resting_drag_push``: (3 Cd / (4 d)) |u_f| u_f at u_f = E U_s, or E times the
    drag at U_s when p.exposure_scales_drag).
    """
    out[0] = resting_drag_push(g.exposure[i], g.layer_velocity[0], g.diameter[i], p.viscosity, p.drag_law,
                               p.exposure_scales_drag)
    out[1] = 0.0
    out[2] = p.buoyancy[2] * p.inertia


@kernel
def note_changed(g, i):
    """List grain ``i`` in g.changed (once) after it deposited or was entrained."""
    if not g.changed_flags[i]:
        g.changed_flags[i] = True
        g.changed[g.n_changed[0]] = i
        g.n_changed[0] += 1


@kernel
def deposit(g, p, i, owners, chosen):
    """Make grain ``i`` static where it is, held by ``owners[chosen]`` (docs/model.md: entrainment and deposition).

    Every holding contact becomes a support of ``i``; a support whose centre lies below
    i's centre carries i (n_carried), so a grain leaning on a neighbour beside or above
    it does not bury that neighbour. The streamwise momentum the grain still had is
    booked as a deposition loss.
    """
    g.momentum[Momentum.LOSS_DEPOSITION] += p.momentum_scale * g.mass[i] * g.vel[i, 0]
    note_changed(g, i)
    g.state[i] = STATIC
    g.vel[i, 0] = 0.0
    g.vel[i, 1] = 0.0
    g.vel[i, 2] = 0.0
    g.count[i] += 1
    for k in range(3):
        g.supports[i, k] = -1
        if chosen[k] >= 0:
            s = owners[chosen[k]]
            g.supports[i, k] = s
            if s >= 0 and g.pos[s, 2] < g.pos[i, 2]:
                g.n_carried[s] += 1
    queue_remove(g.heap, g.heap_where, g.heap_size, g.ev_time, i)


@kernel
def release_static(g, j):
    """Grain ``j`` leaves the bed: it becomes MOBILE and joins the mobile list.

    Its supports stop carrying it (a support that no longer carries any grain is a
    surface grain again) and its support slots are cleared; the static grains that lean
    on it from beside or below (it carries none: only a grain nothing rests on leaves the
    bed) lose it as a support, so a static grain's supports are always static. Its
    velocity is left as it is (zero for entrainment by drag). The caller predicts its
    events; ``transport.mark_around`` later renews the neighbours' hold limits from the
    contacts they have.
    """
    for k in range(3):
        s = g.supports[j, k]
        if s >= 0 and g.pos[s, 2] < g.pos[j, 2]:
            g.n_carried[s] -= 1
        g.supports[j, k] = NO_SUPPORT
    nb = stack_vector(27, np.int64)
    m = neighbour_cells(g.cell[j], g.dims, nb)
    for q in range(m):
        k = g.head[nb[q]]
        while k >= 0:
            if g.state[k] == STATIC:
                for slot in range(3):
                    if g.supports[k, slot] == j:
                        g.supports[k, slot] = NO_SUPPORT
            k = g.nxt[k]
    g.state[j] = MOBILE
    g.count[j] += 1
    g.events_in_step[j] = 0
    # a grain that came to rest earlier in this drift is still listed until the drift ends
    listed = False
    for k in range(g.n_mobile[0]):
        if g.mobile[k] == j:
            listed = True
            break
    if not listed:
        g.mobile[g.n_mobile[0]] = j
        g.n_mobile[0] += 1
    note_changed(g, j)


@kernel
def resting_contact(g, p, i, now):
    """Plastic contact of grain ``i`` with the bed: remove every approach to the static
    grains and plane it touches (together with the moving grains touching it,
    ``plastic_group``), then deposit it if it is slow and held.

    Returns True when the grain deposited.
    """
    g.counters[Counter.PLASTIC_CONTACTS] += 1
    # i's contacts with the bed, for the projection and the hold test: the group solve
    # changes velocities only
    normals = stack_matrix(MAX_CONTACTS, 3, np.float64)
    owners = stack_vector(MAX_CONTACTS, np.int64)
    m = static_contacts(g, p, i, normals, owners)
    if plastic_group(g, p, i, now) == 1:
        # alone: the exact projection onto its contacts with the bed
        before = g.vel[i, 0]
        project_to_contacts(g.vel[i], normals, m)
        g.momentum[Momentum.LOSS_BED] += p.momentum_scale * g.mass[i] * (before - g.vel[i, 0])
    speed = math.sqrt(g.vel[i, 0] ** 2 + g.vel[i, 1] ** 2 + g.vel[i, 2] ** 2)
    if speed <= p.plastic_speed and m > 0:
        force = stack_vector(3, np.float64)
        hold_force(g, p, i, force)
        chosen = stack_vector(3, np.int64)
        if is_held(normals, m, force, p.hold_tolerance, chosen):
            deposit_during_drift(g, p, i, owners, chosen, now)
            g.counters[Counter.DEPOSITIONS] += 1
            return True
    return False


@kernel
def deposit_during_drift(g, p, i, owners, chosen, now):
    """``deposit`` inside a drift at time ``now`` (s): the moving grains around ``i``
    predicted their events while it moved, and one of them may now reach it sooner
    than its own next event, so each of them looks again."""
    note_events(g, i)
    deposit(g, p, i, owners, chosen)
    repredict_around(g, p, i, now)
