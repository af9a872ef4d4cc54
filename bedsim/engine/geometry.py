"""Periodic geometry of moving spheres: separations across the periodic box, the time
until two spheres touch, a grain's straight drift line within a step, and the normals
from a grain's supports to it."""

from __future__ import annotations

import math

import numpy as np

from bedsim.codes import PLANE
from bedsim.engine.jit import kernel


@kernel
def minimum_image(d, length):
    """Shortest periodic separation (m) for a raw separation ``d`` in a period ``length``."""
    if d > 0.5 * length:
        return d - length
    if d < -0.5 * length:
        return d + length
    return d


@kernel
def periodic_offset(d, length):
    """``d % length`` (m) as Python defines it, in [0, length): without the library's
    fmod for the usual |d| < length, where fmod is d itself and the result d, or
    d + length for d < 0 (and +0.0 for a zero)."""
    if -length < d < length:
        if d < 0.0:
            return d + length
        if d == 0.0:
            return 0.0
        return d
    return d % length


@kernel
def drift_to(g, i, t):
    """Move grain ``i`` along its straight drift line to time ``t`` within the step (s)."""
    h = t - g.t_local[i]
    if h != 0.0:
        g.pos[i, 0] += g.vel[i, 0] * h
        g.pos[i, 1] += g.vel[i, 1] * h
        g.pos[i, 2] += g.vel[i, 2] * h
    g.t_local[i] = t


@kernel
def contact_time(rx, ry, rz, wx, wy, wz, sigma, epsilon):
    """Time (s) until two spheres touch, or inf.

    r: B's centre minus A's (m); w: B's velocity minus A's (m/s); sigma: sum of radii
    (m). Touching or overlapping spheres that approach collide at once (0); spheres
    that separate, or approach slower than ``epsilon`` (m/s), never.
    """
    b = rx * wx + ry * wy + rz * wz
    if b >= 0.0:
        return np.inf
    rr = rx * rx + ry * ry + rz * rz
    c = rr - sigma * sigma
    if c <= 0.0:
        if -b > epsilon * math.sqrt(rr):
            return 0.0
        return np.inf
    ww = wx * wx + wy * wy + wz * wz
    disc = b * b - ww * c
    if disc <= 0.0:
        return np.inf
    return c / (-b + math.sqrt(disc))


@kernel
def support_normals(pos, supports, i, length_x, length_y, normals):
    """Unit normals (from each support to grain ``i``) of i's recorded supports; returns how many.

    pos float64 (n, 3) (m); supports int (n, k): grain indices, PLANE for z = 0, or
    negative for none; the box's periods ``length_x``, ``length_y`` (m); normals float64
    (k, 3), filled in order.
    """
    m = 0
    for k in range(supports.shape[1]):
        s = supports[i, k]
        if s == PLANE:
            normals[m, 0] = 0.0
            normals[m, 1] = 0.0
            normals[m, 2] = 1.0
            m += 1
        elif s >= 0:
            rx = minimum_image(pos[i, 0] - pos[s, 0], length_x)
            ry = minimum_image(pos[i, 1] - pos[s, 1], length_y)
            rz = pos[i, 2] - pos[s, 2]
            dist = math.sqrt(rx * rx + ry * ry + rz * rz)
            normals[m, 0] = rx / dist
            normals[m, 1] = ry / dist
            normals[m, 2] = rz / dist
            m += 1
    return m
