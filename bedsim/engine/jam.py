"""The jam rule: slow groups of grains that hold one another come to rest together (docs/model.md: entrainment and deposition).

A slow grain pressed between static grains and other slow moving grains may be held by
none of them alone, so no grain of the group would ever deposit on its own; after the
drift, ``deposit_slow_clusters`` finds such groups and brings to rest the members that
hold one another, and, after STUCK_WINDOWS rule windows in which every member was stuck,
the whole group where it is. ``drift`` books each grain's motion over a rule window.
"""

from __future__ import annotations

import numpy as np

from bedsim.engine.contacts import MAX_CONTACTS, is_held
from bedsim.engine.deposition import deposit, hold_force, touching_contacts
from bedsim.engine.enduring import MAX_GROUP, gather_group
from bedsim.engine.jit import kernel
from bedsim.engine.stack import stack_matrix, stack_vector
from bedsim.engine.state import Counter, MOBILE

STUCK_WINDOWS = 500
"""Consecutive rule windows (p.window_steps steps, about REST_TIME: 1 s in all) in
which every grain of a slow group is stuck (halted, or moved less than STUCK_MOTION of
its diameter) after which the group comes to rest where it is (1)."""


STUCK_MOTION = 1e-4
"""Displacement in one rule window, in diameters, below which a moving grain is stuck (1)."""


@kernel
def deposit_members(g, p, cluster, size, members, jammed, normals, owners, chosen, force):
    """Bring to rest, in group order, the members of ``cluster[:size]`` flagged in
    ``members``, each on its best-fitting contacts among the static grains, the plane
    and the other flagged members (held or not: the caller has struck off the unheld
    ones, or they are jammed). ``jammed`` counts them in Counter.JAMMED_DEPOSITS too.
    normals, owners, chosen, force: scratch as in ``touching_contacts``, ``is_held``.
    Returns the number of grains deposited."""
    deposited = 0
    for q in range(size):
        i = cluster[q]
        if members[i]:
            m = touching_contacts(g, p, i, members, normals, owners)
            hold_force(g, p, i, force)
            is_held(normals, m, force, p.hold_tolerance, chosen)
            deposit(g, p, i, owners, chosen)
            g.counters[Counter.DEPOSITIONS] += 1
            if jammed:
                g.counters[Counter.JAMMED_DEPOSITS] += 1
            deposited += 1
    return deposited


@kernel(allocates=True)
def deposit_slow_clusters(g, p, members):
    """Deposit jammed groups of slow grains that hold one another (docs/model.md: entrainment and deposition).

    A slow grain pressed between static grains and other slow moving grains may not be
    held by the static ones alone, nor may its neighbours, so no grain of the group
    would ever deposit on its own. For each group of touching slow moving grains (at
    most MAX_GROUP), the members that cannot be held against their own submerged
    weight and drag by the static grains, the plane and the other remaining members
    they touch are struck off, repeatedly, until every remaining member is held; those
    come to rest together. The lowest remaining member always rests on static grains
    or the plane (a grain cannot be held by grains above it alone), so the group stands
    on the bed. A group whose every grain has been stuck (halted, or all but still) for
    STUCK_WINDOWS rule windows running is jammed: the event-driven contacts cannot move it (frictionless grains wedged so
    that each contact drives the next), so it comes to rest where it is, each member
    on its best-fitting contacts, held or not (counted in Counter.JAMMED_DEPOSITS; the bed's
    n_unheld diagnostic reports such grains). With p.partial_jams (settling, for a
    batch that will not come to rest) the stuck members of a group come to rest so even
    while another member creeps, and the others may then be held by them
    (``deposit_members``). members: bool (n,) scratch, all False on entry and
    exit. Returns the number of grains deposited.
    """
    n_mob = g.n_mobile[0]
    cluster = np.empty(MAX_GROUP, dtype=np.int64)
    normals = stack_matrix(MAX_CONTACTS, 3, np.float64)
    owners = stack_vector(MAX_CONTACTS, np.int64)
    chosen = stack_vector(3, np.int64)
    force = stack_vector(3, np.float64)
    rest2 = p.plastic_speed * p.plastic_speed
    deposited = 0
    # events_in_step doubles as the "seen in this sweep" mark (reset at the next drift)
    for k in range(n_mob):
        seed = g.mobile[k]
        if g.state[seed] != MOBILE or g.events_in_step[seed] < 0:
            continue
        v = g.vel[seed]
        if v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > rest2:
            continue
        # drift's end: every moving grain is at t_local = 0
        size = gather_group(g, p, seed, 0.0, cluster, members, rest2)
        for q in range(size):
            g.events_in_step[cluster[q]] = -1
        jammed = np.bool_(True)
        for q in range(size):
            if g.stuck[cluster[q]] < STUCK_WINDOWS:
                jammed = False
        if not jammed and p.partial_jams:
            # the members stuck beside a creeping one rest first, on static grains, the
            # plane and each other; the others may then be held by them
            for q in range(size):
                members[cluster[q]] = g.stuck[cluster[q]] >= STUCK_WINDOWS
            deposited += deposit_members(g, p, cluster, size, members, np.bool_(True), normals, owners, chosen,
                                         force)
            for q in range(size):
                members[cluster[q]] = g.state[cluster[q]] == MOBILE
        changed = not jammed
        while changed:
            changed = False
            for q in range(size):
                i = cluster[q]
                if not members[i]:
                    continue
                m = touching_contacts(g, p, i, members, normals, owners)
                hold_force(g, p, i, force)
                if m == 0 or not is_held(normals, m, force, p.hold_tolerance, chosen):
                    members[i] = False
                    changed = True
        # deposit the held members, each on its static or held contacts
        deposited += deposit_members(g, p, cluster, size, members, jammed, normals, owners, chosen, force)
        for q in range(size):
            members[cluster[q]] = False
    if deposited:
        kept = 0
        for k in range(n_mob):
            i = g.mobile[k]
            if g.state[i] == MOBILE:
                g.mobile[kept] = i
                kept += 1
        g.n_mobile[0] = kept
    return deposited
