"""What a collision event does to the grains it involves (docs/model.md: collisions; entrainment and deposition).

The rules on velocities are ``contacts``'; here they act on the grain arrays inside
the drift: two moving grains meet (``collide_moving``: a collision by
p.collision_model, or a plastic contact solved with the grains touching it); a moving
grain meets a static grain (``collide_static``) or the plane (``hit_obstacle``): it
rebounds by eq. 2.3, comes to rest (``deposition.resting_contact``), or, with
p.features.impact_entrainment, dislodges a surface grain (``strike_surface_grain``).
A collision that gains kinetic energy is counted (``Counter.ENERGY_GAINS``, the
energy audit; ``pair_energy``).
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.engine.cells import Geometry
from bedsim.engine.contacts import (
    ENERGY_TOLERANCE,
    collide_mobile_pair,
    collide_with_static,
    impact_on_static,
)
from bedsim.engine.deposition import release_static, resting_contact
from bedsim.engine.enduring import plastic_group
from bedsim.engine.geometry import drift_to, minimum_image, support_normals
from bedsim.engine.jit import kernel
from bedsim.engine.prediction import repredict_around, schedule
from bedsim.engine.stack import stack_matrix, stack_vector
from bedsim.engine.state import (
    Counter,
    Momentum,
    STATIC,
)


@kernel
def pair_energy(g, i, j):
    """Twice the kinetic energy of grains i and j (kg m^2/s^2)."""
    return (g.mass[i] * (g.vel[i, 0] ** 2 + g.vel[i, 1] ** 2 + g.vel[i, 2] ** 2)
            + g.mass[j] * (g.vel[j, 0] ** 2 + g.vel[j, 1] ** 2 + g.vel[j, 2] ** 2))


@kernel
def hit_obstacle(g, p, i, nx, ny, nz, now):
    """Grain ``i`` meets a static grain or the plane along unit normal n (towards it).

    Faster than the plastic speed it rebounds by eq. 2.3; slower, the contact is a
    resting one (``resting_contact``). Returns True when the grain deposited.
    """
    un = g.vel[i, 0] * nx + g.vel[i, 1] * ny + g.vel[i, 2] * nz
    if un > p.plastic_speed:
        n = stack_vector(3, np.float64)
        n[0] = nx
        n[1] = ny
        n[2] = nz
        before = g.vel[i, 0]
        collide_with_static(g.vel[i], n, p.restitution)
        g.momentum[Momentum.LOSS_BED] += p.momentum_scale * g.mass[i] * (before - g.vel[i, 0])
        return False
    return resting_contact(g, p, i, now)


@kernel
def strike_surface_grain(g, p, i, j, nx, ny, nz, now):
    """Moving grain ``i`` hits static grain ``j`` along unit normal n (i to j) at ``now`` (s).

    Entrainment by impact (docs/model.md: entrainment and deposition): when j is a surface grain (nothing rests on
    it), the blow is faster than the plastic speed, and the finite-mass collision would
    send j out of its pocket faster than p.impact_threshold, j is dislodged with that
    velocity and i rebounds by the finite-mass rule; returns True. Otherwise nothing
    changes and the caller applies eq. 2.3 (returns False). Compiled in only with
    p.features.impact_entrainment.
    """
    if p.features.impact_entrainment is None:
        return False
    if not p.impact_threshold < np.inf or g.n_carried[j] != 0 or g.state[j] != STATIC:
        return False
    un = g.vel[i, 0] * nx + g.vel[i, 1] * ny + g.vel[i, 2] * nz
    if un <= p.plastic_speed:
        return False
    normals = stack_matrix(3, 3, np.float64)
    m = support_normals(g.pos, g.supports, j, g.geometry[Geometry.LX], g.geometry[Geometry.LY], normals)
    n = stack_vector(3, np.float64)
    n[0] = nx
    n[1] = ny
    n[2] = nz
    va = stack_vector(3, np.float64)
    for k in range(3):
        va[k] = g.vel[i, k]
    ub = stack_vector(3, np.float64)
    ub[:] = 0.0
    if not impact_on_static(va, g.mass[i], g.mass[j], n, p.restitution, p.collision_model,
                            normals, m, p.impact_threshold, ub):
        return False
    g.momentum[Momentum.LOSS_BED] += p.momentum_scale * (
        g.mass[i] * (g.vel[i, 0] - va[0]) - g.mass[j] * ub[0]
    )
    energy = g.mass[i] * (va[0] ** 2 + va[1] ** 2 + va[2] ** 2) + g.mass[j] * (ub[0] ** 2 + ub[1] ** 2 + ub[2] ** 2)
    if energy > g.mass[i] * (g.vel[i, 0] ** 2 + g.vel[i, 1] ** 2 + g.vel[i, 2] ** 2) * (1.0 + ENERGY_TOLERANCE):
        g.counters[Counter.ENERGY_GAINS] += 1
    g.vel[i, 0] = va[0]
    g.vel[i, 1] = va[1]
    g.vel[i, 2] = va[2]
    release_static(g, j)
    g.vel[j, 0] = ub[0]
    g.vel[j, 1] = ub[1]
    g.vel[j, 2] = ub[2]
    g.t_local[j] = now
    g.counters[Counter.ENTRAINMENTS_IMPACT] += 1
    schedule(g, p, j, now)
    repredict_around(g, p, j, now)
    return True


@kernel
def collide_moving(g, p, i, j, t):
    """Moving grains ``i`` and ``j`` meet at ``t`` (s); i is there, j is moved there.

    Approached slower than p.plastic_speed the contact is plastic and the touching
    grains around it are solved together (``enduring.plastic_group``); faster, the pair
    collides by p.collision_model (``contacts.collide_mobile_pair``), the momentum it
    loses booked in Momentum.LOSS_PAIRS. Both grains' counts and j's events of the step go up;
    the caller applies the event cap to j and predicts its next event.
    """
    drift_to(g, j, t)
    rx = minimum_image(g.pos[j, 0] - g.pos[i, 0], g.geometry[Geometry.LX])
    ry = minimum_image(g.pos[j, 1] - g.pos[i, 1], g.geometry[Geometry.LY])
    rz = g.pos[j, 2] - g.pos[i, 2]
    dist = math.sqrt(rx * rx + ry * ry + rz * rz)
    n = stack_vector(3, np.float64)
    n[0] = rx / dist
    n[1] = ry / dist
    n[2] = rz / dist
    rel = (g.vel[i, 0] - g.vel[j, 0]) * n[0] + (g.vel[i, 1] - g.vel[j, 1]) * n[1] + (
        g.vel[i, 2] - g.vel[j, 2]
    ) * n[2]
    if rel <= p.plastic_speed:
        # a plastic contact: the group of touching grains around it at once
        g.counters[Counter.PLASTIC_CONTACTS] += 1
        plastic_group(g, p, i, t)
    else:
        before = pair_energy(g, i, j)
        gained = collide_mobile_pair(
            g.vel[i], g.vel[j], g.mass[i], g.mass[j], n, p.restitution, p.collision_model, False,
        )
        if pair_energy(g, i, j) > before * (1.0 + ENERGY_TOLERANCE):
            g.counters[Counter.ENERGY_GAINS] += 1
        g.momentum[Momentum.LOSS_PAIRS] -= p.momentum_scale * gained
    g.count[i] += 1
    g.count[j] += 1
    g.events_in_step[j] += 1
    g.counters[Counter.GRAIN_COLLISIONS] += 1


@kernel
def collide_static(g, p, i, j, t):
    """Moving grain ``i`` meets static grain ``j`` at ``t`` (s): j is dislodged by the
    blow (``strike_surface_grain``) or i rebounds or comes to rest on the bed
    (``hit_obstacle``). Returns True when i deposited."""
    rx = minimum_image(g.pos[j, 0] - g.pos[i, 0], g.geometry[Geometry.LX])
    ry = minimum_image(g.pos[j, 1] - g.pos[i, 1], g.geometry[Geometry.LY])
    rz = g.pos[j, 2] - g.pos[i, 2]
    dist = math.sqrt(rx * rx + ry * ry + rz * rz)
    g.counters[Counter.STATIC_COLLISIONS] += 1
    deposited = False
    if not strike_surface_grain(g, p, i, j, rx / dist, ry / dist, rz / dist, t):
        deposited = hit_obstacle(g, p, i, rx / dist, ry / dist, rz / dist, t)
    g.count[i] += 1
    return deposited
