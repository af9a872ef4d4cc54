"""Contact rules between frictionless spheres (Heald et al. 2004, eqs. 2.2, 2.3; docs/model.md: collisions; entrainment and deposition).

All velocities change only along the contact normal. Normals ``n`` point from grain A's
centre to grain B's centre (or, for a support, from the support to the grain held).
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.engine.jit import kernel
from bedsim.engine.stack import stack_matrix, stack_vector

MODEL_HEALD2004 = 0
MODEL_NEWTON = 1
COLLISION_MODEL_CODES = {"heald2004": MODEL_HEALD2004, "newton": MODEL_NEWTON}

MAX_CONTACTS = 16
"""Most contacts of one grain that a contact rule looks at (1)."""
ENERGY_TOLERANCE = 1e-12
"""Relative round-off allowed before a collision counts as gaining kinetic energy (1)."""


@kernel
def collide_mobile_pair(ua, ub, ma, mb, n, restitution, model, plastic):
    """Velocities after a collision of two moving grains; ``ua``, ``ub`` updated in place.

    ua, ub: float64 (3,) velocities (m/s); ma, mb: masses (kg); n: float64 (3,) unit
    normal from A to B; restitution: Rn in [0, 1] (1); model: MODEL_HEALD2004 (eq. 2.2:
    elastic exchange of normal velocities, each then scaled by Rn, which loses momentum
    in the lab frame) or MODEL_NEWTON (relative normal velocity reversed and scaled by
    Rn, momentum conserved); plastic: True for a resting contact (relative normal
    velocity set to zero, momentum conserved).
    Returns the change of A's streamwise momentum plus B's (kg m/s): zero for newton.
    """
    uan = ua[0] * n[0] + ua[1] * n[1] + ua[2] * n[2]
    ubn = ub[0] * n[0] + ub[1] * n[1] + ub[2] * n[2]
    mt = ma + mb
    if plastic:
        common = (ma * uan + mb * ubn) / mt
        da = common - uan
        db = common - ubn
    elif model == MODEL_HEALD2004:
        uaf = ((ma - mb) * uan + 2.0 * mb * ubn) / mt
        ubf = ((mb - ma) * ubn + 2.0 * ma * uan) / mt
        da = restitution * uaf - uan
        db = restitution * ubf - ubn
    else:
        rel = uan - ubn
        da = -(1.0 + restitution) * mb / mt * rel
        db = (1.0 + restitution) * ma / mt * rel
    for k in range(3):
        ua[k] += da * n[k]
        ub[k] += db * n[k]
    return (ma * da + mb * db) * n[0]


@kernel
def collide_with_static(ua, n, restitution):
    """Rebound of a moving grain off an immobile one or the plane (eq. 2.3); ``ua`` in place.

    n: float64 (3,) unit normal from the moving grain towards the obstacle; the normal
    velocity is reversed and scaled by Rn: v = u - (1 + Rn) (u . n) n.
    Returns the normal speed before impact (m/s).
    """
    un = ua[0] * n[0] + ua[1] * n[1] + ua[2] * n[2]
    for k in range(3):
        ua[k] -= (1.0 + restitution) * un * n[k]
    return un


@kernel
def _solve_small(g, rhs, m, x):
    """Solve the m x m (m <= 3) symmetric system g x = rhs into ``x`` (float64 (3,),
    zero past m); returns whether it is solvable."""
    x[:] = 0.0
    if m == 1:
        if g[0, 0] <= 1e-14:
            return False
        x[0] = rhs[0] / g[0, 0]
        return True
    if m == 2:
        det = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
        if abs(det) <= 1e-12:
            return False
        x[0] = (rhs[0] * g[1, 1] - g[0, 1] * rhs[1]) / det
        x[1] = (g[0, 0] * rhs[1] - g[1, 0] * rhs[0]) / det
        return True
    a = g
    det = (
        a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1])
        - a[0, 1] * (a[1, 0] * a[2, 2] - a[1, 2] * a[2, 0])
        + a[0, 2] * (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0])
    )
    if abs(det) <= 1e-12:
        return False
    b = stack_matrix(3, 3, np.float64)
    for c in range(3):
        for r in range(3):
            for q in range(3):
                b[r, q] = a[r, q]
        for r in range(3):
            b[r, c] = rhs[r]
        x[c] = (
            b[0, 0] * (b[1, 1] * b[2, 2] - b[1, 2] * b[2, 1])
            - b[0, 1] * (b[1, 0] * b[2, 2] - b[1, 2] * b[2, 0])
            + b[0, 2] * (b[1, 0] * b[2, 1] - b[1, 1] * b[2, 0])
        ) / det
    return True


@kernel
def cone_fit(normals, m, target, chosen, best_lam):
    """Best non-negative combination of contact normals for a target vector.

    normals: float64 (K, 3) unit normals (rows 0..m-1 used); target: float64 (3,).
    Finds lambda >= 0 on a subset S of at most 3 normals minimising
    |sum_S lambda_k n_k - target| (Caratheodory: 3 suffice in 3-D), by enumerating the
    subsets. chosen: int64 (3,) receives the indices of S (-1 padded), best_lam
    (float64 (3,)) their lambdas (0 padded). Returns the residual.
    """
    best_res = math.sqrt(target[0] ** 2 + target[1] ** 2 + target[2] ** 2)
    best_lam[:] = 0.0
    for k in range(3):
        chosen[k] = -1
    idx = stack_vector(3, np.int64)
    g = stack_matrix(3, 3, np.float64)
    g[:, :] = 0.0
    lam = stack_vector(3, np.float64)
    rhs = stack_vector(3, np.float64)
    rhs[:] = 0.0
    for size in range(1, min(m, 3) + 1):
        # enumerate combinations of `size` indices out of m
        for a in range(m):
            for b in range(a + 1 if size > 1 else a, m if size > 1 else a + 1):
                for c in range(b + 1 if size > 2 else b, m if size > 2 else b + 1):
                    idx[0] = a
                    idx[1] = b
                    idx[2] = c
                    for r in range(size):
                        nr = normals[idx[r]]
                        rhs[r] = nr[0] * target[0] + nr[1] * target[1] + nr[2] * target[2]
                        for q in range(size):
                            nq = normals[idx[q]]
                            g[r, q] = nr[0] * nq[0] + nr[1] * nq[1] + nr[2] * nq[2]
                    if not _solve_small(g, rhs, size, lam):
                        continue
                    feasible = True
                    for r in range(size):
                        if lam[r] < 0.0:
                            feasible = False
                    if not feasible:
                        continue
                    e0 = -target[0]
                    e1 = -target[1]
                    e2 = -target[2]
                    for r in range(size):
                        nr = normals[idx[r]]
                        e0 += lam[r] * nr[0]
                        e1 += lam[r] * nr[1]
                        e2 += lam[r] * nr[2]
                    res = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
                    if res < best_res - 1e-15:
                        best_res = res
                        for r in range(3):
                            best_lam[r] = lam[r] if r < size else 0.0
                            chosen[r] = idx[r] if r < size else -1
    return best_res


@kernel
def is_held(normals, m, force, tolerance, chosen):
    """Frictionless hold test (docs/model.md: entrainment and deposition): can the contacts balance ``force``?

    normals: float64 (K, 3) unit normals from each support to the grain (rows 0..m-1);
    force: float64 (3,) total force on the grain (N), e.g. submerged weight + drag.
    The grain is held while -force = sum lambda_k n_k with lambda_k >= 0, to within
    ``tolerance`` * |force|. chosen: int64 (3,) receives the carrying contacts (those
    with lambda_k > 0), -1 padded. Returns True when held.
    """
    target = stack_vector(3, np.float64)
    for k in range(3):
        target[k] = -force[k]
    fmag = math.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2)
    if m == 0:
        for k in range(3):
            chosen[k] = -1
        return fmag == 0.0
    lam = stack_vector(3, np.float64)
    res = cone_fit(normals, m, target, chosen, lam)
    for k in range(3):
        if chosen[k] >= 0 and lam[k] <= 0.0:
            chosen[k] = -1
    return res <= tolerance * fmag


@kernel
def project_to_contacts(u, normals, m):
    """Plastic multi-contact: the nearest velocity to ``u`` that approaches no contact.

    u: float64 (3,) velocity (m/s), replaced in place by the Euclidean projection onto
    the cone {v : v . n_k >= 0} (n_k: float64 (K, 3) unit normals from each obstacle to
    the grain, rows 0..m-1). Solved exactly via the dual: v = u + sum mu_k n_k with
    mu >= 0 the best cone fit of -u's violating part. Returns |v| (m/s).
    """
    violated = False
    for k in range(m):
        if u[0] * normals[k, 0] + u[1] * normals[k, 1] + u[2] * normals[k, 2] < 0.0:
            violated = True
    if violated:
        # The projection onto the cone C = {v: v.n >= 0} is u minus the projection of u
        # onto the polar cone C° = {-sum mu n, mu >= 0}: v = u + sum mu n with
        # mu = argmin |u + sum mu n| over mu >= 0 (Moreau decomposition).
        chosen = stack_vector(3, np.int64)
        target = stack_vector(3, np.float64)
        for k in range(3):
            target[k] = -u[k]
        lam = stack_vector(3, np.float64)
        cone_fit(normals, m, target, chosen, lam)
        for r in range(3):
            if chosen[r] >= 0:
                for k in range(3):
                    u[k] += lam[r] * normals[chosen[r], k]
        # round-off: remove any residual approach
        for k in range(m):
            un = u[0] * normals[k, 0] + u[1] * normals[k, 1] + u[2] * normals[k, 2]
            if un < 0.0:
                for q in range(3):
                    u[q] -= un * normals[k, q]
    return math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)


@kernel
def impact_on_static(ua, ma, mb, n, restitution, model, support_normals, m, dislodge_speed, ub):
    """A moving grain A hits a static grain B: dislodge B, or rebound off the bed.

    Entrainment by impact (docs/model.md: entrainment and deposition). The finite-mass collision (``model``, Rn)
    is computed with B at rest. The part of the velocity it gives B that drives B into
    its supports (unit normals ``support_normals[:m]`` from each support to B) goes into
    the bed: what is left is the nearest velocity that approaches no support
    (``project_to_contacts``), with which B would roll or fly out of its pocket. If that
    exceeds ``dislodge_speed`` (m/s), B is dislodged: ``ub`` receives it, ``ua`` A's
    finite-mass rebound, and the result is True. Otherwise the bed absorbs the blow: A
    rebounds by eq. 2.3, ``ub`` is zero, and the result is False.
    ua, ub, n: float64 (3,) (m/s; n from A to B); ma, mb (kg).
    """
    va = stack_vector(3, np.float64)
    for k in range(3):
        va[k] = ua[k]
    vb = stack_vector(3, np.float64)
    vb[:] = 0.0
    collide_mobile_pair(va, vb, ma, mb, n, restitution, model, False)
    if project_to_contacts(vb, support_normals, m) > dislodge_speed:
        for k in range(3):
            ua[k] = va[k]
            ub[k] = vb[k]
        return True
    collide_with_static(ua, n, restitution)
    for k in range(3):
        ub[k] = 0.0
    return False
