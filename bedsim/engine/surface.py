"""Static grains under the flow: how much drag each surface grain can bear (docs/model.md: entrainment and deposition).

A static grain at rest feels its submerged weight and the drag of the local flow
u_f = E U_s along +x. Per unit fluid mass of its volume that force is
(a, 0, -(s - 1) g) with a = (3 Cd / (4 d)) u_f^2 (``drag.drag_acceleration_factor``),
or a = E (3 Cd / (4 d)) U_s^2 when the exposure scales the drag
(``drag.resting_drag_push``). The hold range is a range of a, so it holds under
either reading; the entrainment test compares each reading's drag with it.
Its frictionless contacts hold it while minus that force lies in the cone of their
normals. The cone is convex, so the accelerations a >= 0 it holds form
a segment [a_lo, a_hi] (a_lo > 0 for a grain that leans downstream on a neighbour and
needs the push to stay): ``hold_range`` finds both ends in closed form, once per grain
and again only when a neighbour comes or goes, and the per-step entrainment test is a
comparison of the drag with them.
"""

from __future__ import annotations

import numpy as np

from bedsim.engine.contacts import MAX_CONTACTS, cone_fit, is_held
from bedsim.engine.resting import static_contacts
from bedsim.engine.jit import kernel

UNBOUNDED_TOLERANCE = 1e-9
"""Relative residual below which -x is taken to lie in the contact cone (1)."""


@kernel
def streamwise_hold_range(normals, m, weight, tolerance):
    """The streamwise pushes a (m/s^2) under which contacts hold a grain of submerged
    weight ``weight`` (m/s^2, per unit fluid mass of its volume): (a_lo, a_hi).

    normals: float64 (K, 3) unit normals from each contact to the grain (rows 0..m-1).
    The ray (-a, 0, weight), a >= 0, meets the convex cone of the normals in a segment
    [a_lo, a_hi]: a_lo = 0 when the contacts hold the grain without flow (to within
    ``tolerance`` (1), relative, as in ``contacts.is_held``), a_hi = inf when the
    direction -x lies in the cone (no push can dislodge the grain). The finite ends lie
    on a face spanned by two normals: for each pair (k, l), solve
    lam n_k + mu n_l + a e_x = weight e_z and keep a when lam, mu, a >= 0 (a face cone
    lies inside the whole cone, so each such a is held and the ends are among them).
    Returns (inf, -1) when no push a >= 0 is held.
    """
    force = np.zeros(3)
    force[2] = -weight
    chosen = np.empty(3, dtype=np.int64)
    lo = np.inf
    hi = -1.0
    if is_held(normals, m, force, tolerance, chosen):
        lo = 0.0
        hi = 0.0
    for k in range(m):
        ak0, ak1, ak2 = normals[k, 0], normals[k, 1], normals[k, 2]
        for q in range(k + 1, m):
            al0, al1, al2 = normals[q, 0], normals[q, 1], normals[q, 2]
            # the y and z rows give lam and mu; the x row then gives a
            det = ak1 * al2 - ak2 * al1
            if abs(det) < 1e-12:
                continue
            lam = -weight * al1 / det
            mu = weight * ak1 / det
            a = -(lam * ak0 + mu * al0)
            if lam >= 0.0 and mu >= 0.0 and a >= 0.0:
                lo = min(lo, a)
                hi = max(hi, a)
        # one contact alone carrying the grain: n_k parallel to (-a, 0, weight)
        if abs(ak1) < 1e-12 and ak2 > 0.0 and ak0 <= 0.0:
            a = -weight * ak0 / ak2
            lo = min(lo, a)
            hi = max(hi, a)
    if hi >= 0.0:
        target = np.zeros(3)
        target[0] = -1.0
        residual, _ = cone_fit(normals, m, target, chosen)
        if residual <= UNBOUNDED_TOLERANCE:
            hi = np.inf
    return lo, hi


@kernel
def hold_range(g, p, i):
    """(a_lo, a_hi) (m/s^2): the streamwise drag accelerations under which the static
    contacts of grain ``i`` (and the plane) hold it, per ``streamwise_hold_range``;
    drag per unit fluid mass of the grain's volume outside that range entrains it."""
    normals = np.empty((MAX_CONTACTS, 3))
    owners = np.empty(MAX_CONTACTS, dtype=np.int64)
    m = static_contacts(g, p, i, normals, owners)
    return streamwise_hold_range(normals, m, -p.buoyancy[2] * p.inertia, p.hold_tolerance)
