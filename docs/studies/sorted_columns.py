"""Study, not for main: would static grains sorted by height in each cell make a prediction cheaper?

On one spun-up state of a bed (SMALL=1: the 100 mm bed at tau* 0.6; SMALL=0: the paper
bed at 40 Pa; newton), every moving grain's earliest contact with another grain is found
two ways, from the state at the start of a drift (every grain at t_local = 0):

- ``scan_cells``: the engine's candidate loop (``prediction.predict``'s), over the 27
  cells' linked lists;
- ``scan_sorted``: the same arithmetic per candidate, over per-cell arrays: the moving
  grains of each cell, then its static grains from the highest down, stopping at the
  first static grain too low to be met before the drift ends (along z, by the margins of
  docs/dense-transport-speed.md: 1.01 drifts and 0.1 um), below which every one is lower
  still.

Both must give the same partner and time for every contact within the drift. Printed:
the candidates each tests per grain, and the time of a pass over every moving grain
(fastest of ROUNDS, the two in turns). The arrays are built once, outside the timing:
keeping them up to date in a run is not measured here.
"""

import os
import time

import numpy as np
from numba import njit

from bedsim.engine.cells import Geometry, neighbour_cells
from bedsim.engine.geometry import contact_time, minimum_image
from bedsim.engine.stack import stack_vector
from bedsim.engine.state import MOBILE
from study_scene import spun_up_scene

MARGIN, FACTOR = 1e-7, 1.01


@njit
def candidate_time(pos, vel, diameter, j, xi, yi, zi, ux, uy, uz, ri, lx, ly, mobile, eps):
    if mobile:
        xj, yj, zj = pos[j, 0], pos[j, 1], pos[j, 2]  # h = 0 at a drift's start
        wx, wy, wz = vel[j, 0] - ux, vel[j, 1] - uy, vel[j, 2] - uz
    else:
        xj, yj, zj = pos[j, 0], pos[j, 1], pos[j, 2]
        wx, wy, wz = -ux, -uy, -uz
    return contact_time(minimum_image(xj - xi, lx), minimum_image(yj - yi, ly), zj - zi,
                        wx, wy, wz, ri + 0.5 * diameter[j], eps)


@njit
def scan_cells(pos, vel, diameter, state, head, nxt, cell, dims, geometry, i, eps, out):
    lx, ly = geometry[Geometry.LX], geometry[Geometry.LY]
    xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
    ux, uy, uz = vel[i, 0], vel[i, 1], vel[i, 2]
    ri = 0.5 * diameter[i]
    best, partner, tested = np.inf, -1, 0
    nb = stack_vector(27, np.int64)
    m = neighbour_cells(cell[i], dims, nb)
    for q in range(m):
        j = head[nb[q]]
        while j >= 0:
            if j != i:
                tested += 1
                t = candidate_time(pos, vel, diameter, j, xi, yi, zi, ux, uy, uz, ri, lx, ly,
                                   state[j] == MOBILE, eps)
                if t < best or (t == best and j < partner):
                    best, partner = t, j
            j = nxt[j]
    out[0] = best
    out[1] = partner
    return tested


@njit
def scan_sorted(pos, vel, diameter, cell, dims, geometry, i, eps, r_max, span,
                m_start, m_grain, s_start, s_grain, s_z, out):
    lx, ly = geometry[Geometry.LX], geometry[Geometry.LY]
    xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
    ux, uy, uz = vel[i, 0], vel[i, 1], vel[i, 2]
    ri = 0.5 * diameter[i]
    floor = zi - (ri + r_max + MARGIN + span * max(-uz, 0.0))  # lower static centres cannot be met
    best, partner, tested = np.inf, -1, 0
    nb = stack_vector(27, np.int64)
    m = neighbour_cells(cell[i], dims, nb)
    for q in range(m):
        c = nb[q]
        for k in range(m_start[c], m_start[c + 1]):
            j = m_grain[k]
            if j != i:
                tested += 1
                t = candidate_time(pos, vel, diameter, j, xi, yi, zi, ux, uy, uz, ri, lx, ly, True, eps)
                if t < best or (t == best and j < partner):
                    best, partner = t, j
        for k in range(s_start[c], s_start[c + 1]):
            if s_z[k] < floor:
                break
            j = s_grain[k]
            tested += 1
            t = candidate_time(pos, vel, diameter, j, xi, yi, zi, ux, uy, uz, ri, lx, ly, False, eps)
            if t < best or (t == best and j < partner):
                best, partner = t, j
    out[0] = best
    out[1] = partner
    return tested


@njit
def pass_cells(pos, vel, diameter, state, head, nxt, cell, dims, geometry, mobile, eps, results):
    tested = 0
    out = np.empty(2)
    for k in range(mobile.size):
        tested += scan_cells(pos, vel, diameter, state, head, nxt, cell, dims, geometry, mobile[k], eps, out)
        results[k, 0], results[k, 1] = out[0], out[1]
    return tested


@njit
def pass_sorted(pos, vel, diameter, cell, dims, geometry, mobile, eps, r_max, span,
                m_start, m_grain, s_start, s_grain, s_z, results):
    tested = 0
    out = np.empty(2)
    for k in range(mobile.size):
        tested += scan_sorted(pos, vel, diameter, cell, dims, geometry, mobile[k], eps, r_max, span,
                              m_start, m_grain, s_start, s_grain, s_z, out)
        results[k, 0], results[k, 1] = out[0], out[1]
    return tested


def columns(g):
    """Per-cell arrays (CSR): the moving grains, and the static grains highest first."""
    n_cells = g.head.size
    grains = np.flatnonzero(g.cell >= 0)
    moving = grains[g.state[grains] == MOBILE]
    static = grains[g.state[grains] != MOBILE]
    moving = moving[np.argsort(g.cell[moving], kind="stable")]
    static = static[np.lexsort((-g.pos[static, 2], g.cell[static]))]
    m_start = np.searchsorted(g.cell[moving], np.arange(n_cells + 1)).astype(np.int64)
    s_start = np.searchsorted(g.cell[static], np.arange(n_cells + 1)).astype(np.int64)
    return m_start, moving.astype(np.int64), s_start, static.astype(np.int64), g.pos[static, 2].copy()


def main():
    rounds = int(os.environ.get("ROUNDS", "5"))
    sc, small = spun_up_scene()
    g, p = sc.grains, sc.physics
    mobile = g.mobile[: g.n_mobile[0]].copy()
    assert np.all(g.t_local[mobile] == 0.0)
    r_max = 0.5 * g.diameter[g.cell >= 0].max()
    span = FACTOR * p.time_step
    cols = columns(g)
    a = np.empty((mobile.size, 2))
    b = np.empty((mobile.size, 2))
    args_cells = (g.pos, g.vel, g.diameter, g.state, g.head, g.nxt, g.cell, g.dims, g.geometry, mobile,
                  p.approach_epsilon, a)
    args_sorted = (g.pos, g.vel, g.diameter, g.cell, g.dims, g.geometry, mobile, p.approach_epsilon, r_max,
                   span, *cols, b)
    n_cells = pass_cells(*args_cells)
    n_sorted = pass_sorted(*args_sorted)
    within = a[:, 0] < p.time_step
    same = np.array_equal(a[within], b[within]) and np.all(b[~within, 0] >= p.time_step)
    best = {"cells": np.inf, "sorted": np.inf}
    for _ in range(rounds):
        for name, fn, args in (("cells", pass_cells, args_cells), ("sorted", pass_sorted, args_sorted)):
            t = time.perf_counter()
            for _ in range(10):
                fn(*args)
            best[name] = min(best[name], (time.perf_counter() - t) / 10)
    per = 1e9 / mobile.size
    print(f"{'100 mm bed, tau* 0.6' if small else 'paper bed, 40 Pa'}: {mobile.size} moving grains, "
          f"{within.sum()} with a contact within the drift; same contacts: {same}")
    print(f"candidates per grain: cells {n_cells / mobile.size:.1f}, sorted {n_sorted / mobile.size:.1f}")
    print(f"ns per grain: cells {best['cells'] * per:.0f}, sorted {best['sorted'] * per:.0f} "
          f"({best['sorted'] / best['cells']:.2f})")


if __name__ == "__main__":
    main()
