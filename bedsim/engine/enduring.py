"""Enduring contacts: grains resting on, jammed among or sliding over their neighbours.

The model (docs/model.md: collisions) makes a contact approached slower than the plastic speed plastic:
the relative normal velocity is set to zero. Between two steps a grain at rest on its
supports gains g' dt of approach from the kick, and a grain in a pile of moving grains
passes it on to the grains under it. Resolved one contact at a time, as events, a pile
of touching grains converges only geometrically: every plastic contact between two of
them drives the lower one back into its own supports, and the train of ever smaller
contacts can run to the per-step event cap (``drift.halt``).

So the slow contacts of a group of touching grains are solved together, as one
problem: the contact impulses lambda_c >= 0 leave no contact approaching, with
lambda_c = 0 wherever the contact would separate anyway (a linear complementarity
problem, Moreau's contact dynamics). A contact is a pair of touching grains (surface
gap within the tolerance of ``touching_contacts``), at least one of them moving,
approaching slower than p.plastic_speed; a faster approach is an impact, left to the
event loop and its restitution. Projected Gauss-Seidel solves it: each sweep applies,
contact by contact, the plastic impulse of that contact alone and takes back impulse
a contact no longer needs. Every such update lowers the kinetic energy, and between two
moving grains conserves momentum; the impulses of static grains and the plane go into
the bed (booked as collision loss). The sweeps stop once none changes a velocity by
more than SWEEP_TOLERANCE * p.approach_epsilon (below which touching grains count as
at rest), or after MAX_SWEEPS; what is left, the drift's events resolve. A train of
plastic events converges to the same velocities: the contact law is the same, solved
in a few passes over an array instead of a storm of predicted events.

Two entry points: ``resolve_enduring_contacts`` solves every slow contact of the moving
grains before the drift (the approach each step's kick gives); during the drift,
``plastic_group`` solves a plastic contact together with the moving grains touching it
(the approach an impact drives into a pile): ``gather_group`` finds the group and
``solve_group`` solves it.
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.engine.cells import Geometry, neighbour_cells
from bedsim.engine.contacts import ENERGY_TOLERANCE, MAX_CONTACTS
from bedsim.engine.geometry import drift_to, minimum_image
from bedsim.engine.jit import kernel
from bedsim.engine.prediction import schedule
from bedsim.engine.stack import stack_vector
from bedsim.engine.state import (
    Counter,
    Momentum,
    MOBILE,
    PLANE,
    STATIC,
)

MAX_SWEEPS = 200
"""Most projected Gauss-Seidel sweeps in one solve (1)."""


SWEEP_TOLERANCE = 0.1
"""A sweep that changes no velocity by more than this times p.approach_epsilon ends
the solve (1)."""


MAX_GROUP = 512
"""Most grains in a group solved during the drift (1)."""


@kernel
def list_contacts_of(g, p, i, flags, first, second, normal, count):
    """Append grain ``i``'s slow touching contacts to the contact list; returns the new count.

    i is a moving grain at the current time. Its contacts are those of
    ``touching_contacts`` (static grains, the plane, and the moving grains flagged in
    ``flags``; at most MAX_CONTACTS), a pair of moving grains listed once (from its
    lower index), the plane only where it reflects (not in settling, where it
    captures), and of those only the ones approached slower than p.plastic_speed.
    first[c] = i, second[c] = the other grain or PLANE, normal[c] the unit normal from
    i to it. (The scan is ``touching_contacts``'s own, written out: it skips a pair
    listed from its other grain before any arithmetic, the step's costliest loop.)
    """
    lx, ly = g.geometry[Geometry.LX], g.geometry[Geometry.LY]
    nb = stack_vector(27, np.int64)
    xi, yi, zi = g.pos[i, 0], g.pos[i, 1], g.pos[i, 2]
    ri = 0.5 * g.diameter[i]
    listed = 0
    m = neighbour_cells(g.cell[i], g.dims, nb)
    for q in range(m):
        j = g.head[nb[q]]
        while j >= 0:
            if j != i and listed < MAX_CONTACTS and (g.state[j] == STATIC or (flags[j] and j > i)):
                rx = minimum_image(g.pos[j, 0] - xi, lx)
                ry = minimum_image(g.pos[j, 1] - yi, ly)
                rz = g.pos[j, 2] - zi
                dist = math.sqrt(rx * rx + ry * ry + rz * rz)
                sigma = ri + 0.5 * g.diameter[j]
                if dist > 0.0 and dist - sigma <= min(p.contact_gap, p.contact_gap_relative * sigma):
                    nx, ny, nz = rx / dist, ry / dist, rz / dist
                    wn = -(g.vel[i, 0] * nx + g.vel[i, 1] * ny + g.vel[i, 2] * nz)
                    if g.state[j] == MOBILE:
                        wn += g.vel[j, 0] * nx + g.vel[j, 1] * ny + g.vel[j, 2] * nz
                    if -wn <= p.plastic_speed:
                        first[count] = i
                        second[count] = j
                        normal[count, 0] = nx
                        normal[count, 1] = ny
                        normal[count, 2] = nz
                        count += 1
                        listed += 1
            j = g.nxt[j]
    if not p.capture_on_plane and zi <= min(p.contact_gap, p.contact_gap_relative * ri) \
            and g.vel[i, 2] >= -p.plastic_speed:
        first[count] = i
        second[count] = PLANE
        normal[count, 0] = 0.0
        normal[count, 1] = 0.0
        normal[count, 2] = -1.0
        count += 1
    return count


@kernel
def kinetic_energy(g, grains, n):
    """Twice the kinetic energy of ``grains[:n]`` (kg m^2/s^2)."""
    total = 0.0
    for k in range(n):
        i = grains[k]
        total += g.mass[i] * (g.vel[i, 0] ** 2 + g.vel[i, 1] ** 2 + g.vel[i, 2] ** 2)
    return total


@kernel(allocates=True)
def solve_contacts(g, p, first, second, normal, count):
    """Projected Gauss-Seidel over the contact list (see the module docstring).

    Updates the moving grains' velocities in place, books the streamwise momentum the
    static grains and the plane take in g.momentum[Momentum.LOSS_BED], and counts the
    contacts and sweeps. Returns the number of sweeps.
    """
    impulse = np.zeros(count)
    tolerance = SWEEP_TOLERANCE * p.approach_epsilon
    loss = 0.0
    sweeps = 0
    while sweeps < MAX_SWEEPS:
        sweeps += 1
        largest = 0.0
        for c in range(count):
            i = first[c]
            j = second[c]
            nx, ny, nz = normal[c, 0], normal[c, 1], normal[c, 2]
            wn = -(g.vel[i, 0] * nx + g.vel[i, 1] * ny + g.vel[i, 2] * nz)
            inverse = 1.0 / g.mass[i]
            moving = j >= 0 and g.state[j] == MOBILE
            if moving:
                wn += g.vel[j, 0] * nx + g.vel[j, 1] * ny + g.vel[j, 2] * nz
                inverse += 1.0 / g.mass[j]
            if wn >= 0.0 and impulse[c] == 0.0:
                continue
            new = max(0.0, impulse[c] - wn / inverse)
            d = new - impulse[c]
            if d == 0.0:
                continue
            impulse[c] = new
            ux = g.vel[i, 0]
            g.vel[i, 0] -= d / g.mass[i] * nx
            g.vel[i, 1] -= d / g.mass[i] * ny
            g.vel[i, 2] -= d / g.mass[i] * nz
            loss += g.mass[i] * (ux - g.vel[i, 0])
            if moving:
                ux = g.vel[j, 0]
                g.vel[j, 0] += d / g.mass[j] * nx
                g.vel[j, 1] += d / g.mass[j] * ny
                g.vel[j, 2] += d / g.mass[j] * nz
                loss += g.mass[j] * (ux - g.vel[j, 0])
            change = abs(d) * inverse
            if change > largest:
                largest = change
        if largest <= tolerance:
            break
    g.momentum[Momentum.LOSS_BED] += p.momentum_scale * loss
    g.counters[Counter.ENDURING_CONTACTS] += count
    g.counters[Counter.CONTACT_SWEEPS] += sweeps
    return sweeps


@kernel(allocates=True)
def resolve_enduring_contacts(g, p):
    """Before the drift: make every slow touching contact of the moving grains plastic,
    all at once. Returns the number of contacts solved."""
    n_mob = g.n_mobile[0]
    capacity = n_mob * (MAX_CONTACTS + 1)
    if capacity == 0:
        return 0
    first = np.empty(capacity, dtype=np.int64)
    second = np.empty(capacity, dtype=np.int64)
    normal = np.empty((capacity, 3))
    for k in range(n_mob):
        g.scratch_flags[g.mobile[k]] = True
    count = 0
    for k in range(n_mob):
        count = list_contacts_of(g, p, g.mobile[k], g.scratch_flags, first, second, normal, count)
    for k in range(n_mob):
        g.scratch_flags[g.mobile[k]] = False
    if count == 0:
        return 0
    before = kinetic_energy(g, g.mobile, n_mob)
    solve_contacts(g, p, first, second, normal, count)
    if kinetic_energy(g, g.mobile, n_mob) > before * (1.0 + ENERGY_TOLERANCE):
        g.counters[Counter.ENERGY_GAINS] += 1
    return count


@kernel
def gather_group(g, p, seed, t, members, flags, speed_limit2):
    """The moving grains touching ``seed``, directly or through one another, that move
    no faster than sqrt(speed_limit2) (m/s; np.inf: any), at most MAX_GROUP: moved to
    time ``t`` (s) into ``members``, ``seed`` first, and flagged in ``flags`` (bool (n,)),
    which the caller clears. Touching: a surface gap within
    min(p.contact_gap, p.contact_gap_relative * sum of radii). Returns how many."""
    lx, ly = g.geometry[Geometry.LX], g.geometry[Geometry.LY]
    nb = stack_vector(27, np.int64)
    drift_to(g, seed, t)
    members[0] = seed
    flags[seed] = True
    size = 1
    q = 0
    while q < size:
        i = members[q]
        q += 1
        m = neighbour_cells(g.cell[i], g.dims, nb)
        for c in range(m):
            j = g.head[nb[c]]
            while j >= 0:
                if g.state[j] == MOBILE and not flags[j] and size < MAX_GROUP:
                    w = g.vel[j]
                    if w[0] * w[0] + w[1] * w[1] + w[2] * w[2] <= speed_limit2:
                        h = t - g.t_local[j]
                        rx = minimum_image(g.pos[i, 0] - (g.pos[j, 0] + w[0] * h), lx)
                        ry = minimum_image(g.pos[i, 1] - (g.pos[j, 1] + w[1] * h), ly)
                        rz = g.pos[i, 2] - (g.pos[j, 2] + w[2] * h)
                        sigma = 0.5 * (g.diameter[i] + g.diameter[j])
                        gap = min(p.contact_gap, p.contact_gap_relative * sigma)
                        if math.sqrt(rx * rx + ry * ry + rz * rz) - sigma <= gap:
                            drift_to(g, j, t)
                            members[size] = j
                            flags[j] = True
                            size += 1
                j = g.nxt[j]
    return size


@kernel(allocates=True)
def solve_group(g, p, members, size):
    """During the drift: solve the slow contacts of the group ``members[:size]`` from
    ``gather_group`` together (the module docstring), and clear its flags.

    The members whose velocity changed are moved to the front of ``members`` and have
    their ``count`` raised (their predicted events, and those of grains that predicted
    one with them, are stale). Returns how many changed.
    """
    capacity = size * (MAX_CONTACTS + 1)
    first = np.empty(capacity, dtype=np.int64)
    second = np.empty(capacity, dtype=np.int64)
    normal = np.empty((capacity, 3))
    count = 0
    for k in range(size):
        count = list_contacts_of(g, p, members[k], g.scratch_flags, first, second, normal, count)
    for k in range(size):
        g.scratch_flags[members[k]] = False
    if count == 0:
        return 0
    old = np.empty((size, 3))
    for k in range(size):
        for a in range(3):
            old[k, a] = g.vel[members[k], a]
    before = kinetic_energy(g, members, size)
    solve_contacts(g, p, first, second, normal, count)
    if kinetic_energy(g, members, size) > before * (1.0 + ENERGY_TOLERANCE):
        g.counters[Counter.ENERGY_GAINS] += 1
    changed = 0
    for k in range(size):
        i = members[k]
        if g.vel[i, 0] != old[k, 0] or g.vel[i, 1] != old[k, 1] or g.vel[i, 2] != old[k, 2]:
            g.count[i] += 1
            members[k] = members[changed]
            members[changed] = i
            changed += 1
    return changed


@kernel
def plastic_group(g, p, i, now):
    """A plastic contact of grain ``i`` at ``now`` (s): the slow contacts of the moving grains touching it, directly or through one another,
    are solved together (``solve_group``) and the members whose velocity
    changed, other than i, look again for their next event. Returns the size of the
    group; a group of 1 (i alone) is left to the caller."""
    members = stack_vector(MAX_GROUP, np.int64)
    size = gather_group(g, p, i, now, members, g.scratch_flags, np.inf)
    if size == 1:
        g.scratch_flags[i] = False
        return 1
    changed = solve_group(g, p, members, size)
    for k in range(changed):
        j = members[k]
        if j != i:
            schedule(g, p, j, now)
    return size
