"""Checks of a packed bed: overlaps, support equilibrium, solid fraction (pure numerics)."""

from __future__ import annotations


import numpy as np

from bedsim.engine.cells import fill_grid, make_grid, pairs_within
from bedsim.engine.contacts import is_held
from bedsim.engine.geometry import support_normals
from bedsim.engine.jit import kernel
from bedsim.engine.stack import stack_matrix, stack_vector


def overlapping_pairs(pos, diameter, length_x, length_y, gap=0.0):
    """Pairs of grains closer than touching + ``gap`` (m), found with the cell grid.

    pos float64 (n, 3) (m), diameter float64 (n,) (m). Returns (pairs int64 (k, 2),
    overlap float64 (k,) = sum of radii - centre distance (m), positive when overlapping).
    """
    n = diameter.shape[0]
    cell_size = float(diameter.max())
    head, nxt, prv, cell, geometry, dims = make_grid(length_x, length_y, cell_size,
                                                     float(pos[:, 2].max()) + cell_size, n)
    active = np.ones(n, dtype=bool)
    fill_grid(head, nxt, prv, cell, pos, active, geometry, dims)
    pairs = pairs_within(pos, 0.5 * diameter, active, head, nxt, cell, geometry, dims, gap)
    d = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    d[:, 0] -= length_x * np.round(d[:, 0] / length_x)
    d[:, 1] -= length_y * np.round(d[:, 1] / length_y)
    dist = np.sqrt((d * d).sum(axis=1))
    overlap = 0.5 * (diameter[pairs[:, 0]] + diameter[pairs[:, 1]]) - dist
    return pairs, overlap


@kernel(allocates=True)
def unheld_grains(pos, diameter, supports, length_x, length_y, tolerance):
    """Grains whose recorded supports cannot hold them under their submerged weight.

    Frictionless equilibrium (docs/model.md: entrainment and deposition): the upward unit vector must be a
    non-negative combination of the normals from each support (grain index, or PLANE
    for z = 0) to the grain, to within ``tolerance``. Returns an int64 array of the
    failing grains.
    """
    n = diameter.shape[0]
    bad = np.empty(n, dtype=np.int64)
    nbad = 0
    normals = stack_matrix(3, 3, np.float64)
    force = np.array([0.0, 0.0, -1.0])
    chosen = stack_vector(3, np.int64)
    for i in range(n):
        m = support_normals(pos, supports, i, length_x, length_y, normals)
        if not is_held(normals, m, force, tolerance, chosen):
            bad[nbad] = i
            nbad += 1
    return bad[:nbad].copy()


def slab_solid_volume(z, radius, bottom, top):
    """Volume (m^3) of each sphere (centre height z, radius, m) inside bottom <= z' <= top (m)."""
    lo = np.clip(bottom - z, -radius, radius)
    hi = np.clip(top - z, -radius, radius)
    cap = lambda u: radius * radius * u - u * u * u / 3.0  # noqa: E731  (no array pow: see state.make_grains)
    return np.pi * (cap(hi) - cap(lo))


def solid_fraction_profile(z, diameter, area, dz):
    """Horizontally averaged solid fraction in slabs of thickness ``dz`` (m) from z = 0.

    Returns (slab centres float64 (k,) (m), solid fraction float64 (k,) (1)); ``area``
    is the bed's plan area Lx Ly (m^2).
    """
    radius = 0.5 * diameter
    top = float((z + radius).max())
    edges = np.arange(0.0, top + dz, dz)
    fraction = np.empty(edges.size - 1)
    for k in range(edges.size - 1):
        near = np.abs(z - 0.5 * (edges[k] + edges[k + 1])) < radius + dz
        fraction[k] = slab_solid_volume(z[near], radius[near], edges[k], edges[k + 1]).sum() / (area * dz)
    return 0.5 * (edges[:-1] + edges[1:]), fraction
