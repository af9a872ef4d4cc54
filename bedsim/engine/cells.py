"""Uniform cell grid over the periodic domain, as doubly linked lists of grains.

The plan (x, y) is periodic with ncx x ncy cells of size hx = Lx / ncx >= d_max, and
hy likewise; ncx, ncy >= 3 so that the 3 x 3 neighbourhood holds no cell twice. In z
there are ncz layers of height hz >= d_max starting at z = 0; the bottom layer extends
down and the top layer up without limit, so every grain has a cell. Two grains can
touch only if their cells are neighbours, which makes the 27-cell scan exact.

Arrays: head int64 (ncx*ncy*ncz,) first grain of each cell or -1; nxt, prv int64 (n,)
links; cell int64 (n,) the cell of each grain or -1. geometry float64 (5,), by
``Geometry``: hx, hy, hz, Lx, Ly (m); dims int64 (3,): ncx, ncy, ncz.
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.engine.fields import Slot
from bedsim.engine.jit import kernel
from bedsim.engine.stack import stack_vector


class Geometry(Slot):
    """The entries of the grid's geometry array (``Grains.geometry``)."""

    HX = 0, "m", "cell edge along x, Lx / ncx"
    HY = 1, "m", "cell edge along y, Ly / ncy"
    HZ = 2, "m", "cell height (the smallest admissible edge, at least d_max)"
    LX = 3, "m", "domain length along x (periodic)"
    LY = 4, "m", "domain length along y (periodic)"


def make_grid(length_x, length_y, cell_size, height, n_grains):
    """Allocate an empty grid for a domain ``length_x`` x ``length_y`` (m).

    cell_size: the smallest admissible cell edge (m), at least the largest diameter;
    height: expected top of the grains (m), which sets the number of z layers.
    Returns (head, nxt, prv, cell, geometry, dims).
    """
    ncx = int(math.floor(length_x / cell_size))
    ncy = int(math.floor(length_y / cell_size))
    if ncx < 3 or ncy < 3:
        raise ValueError("the domain must be at least 3 cell sizes long and wide")
    ncz = max(3, int(math.ceil(height / cell_size)) + 1)
    geometry = np.empty(len(Geometry))
    geometry[Geometry.HX], geometry[Geometry.HY], geometry[Geometry.HZ] = length_x / ncx, length_y / ncy, cell_size
    geometry[Geometry.LX], geometry[Geometry.LY] = length_x, length_y
    dims = np.array([ncx, ncy, ncz], dtype=np.int64)
    head = np.full(ncx * ncy * ncz, -1, dtype=np.int64)
    nxt = np.full(n_grains, -1, dtype=np.int64)
    prv = np.full(n_grains, -1, dtype=np.int64)
    cell = np.full(n_grains, -1, dtype=np.int64)
    return head, nxt, prv, cell, geometry, dims


@kernel
def cell_of_position(x, y, z, geometry, dims):
    """Cell index of a point (m); x and y are wrapped into the periodic domain."""
    ncx, ncy, ncz = dims[0], dims[1], dims[2]
    ix = int(math.floor(x / geometry[Geometry.HX])) % ncx
    iy = int(math.floor(y / geometry[Geometry.HY])) % ncy
    iz = int(math.floor(z / geometry[Geometry.HZ]))
    if iz < 0:
        iz = 0
    if iz > ncz - 1:
        iz = ncz - 1
    return (iz * ncy + iy) * ncx + ix


@kernel
def cell_coordinates(c, dims):
    """(ix, iy, iz) of cell index ``c`` in a grid of ``dims`` = (ncx, ncy, ncz)."""
    ncx, ncy = dims[0], dims[1]
    return c % ncx, (c // ncx) % ncy, c // (ncx * ncy)


@kernel
def cell_insert(head, nxt, prv, cell, grain, c):
    """Put ``grain`` at the front of cell ``c``."""
    first = head[c]
    nxt[grain] = first
    prv[grain] = -1
    if first >= 0:
        prv[first] = grain
    head[c] = grain
    cell[grain] = c


@kernel
def cell_remove(head, nxt, prv, cell, grain):
    """Unlink ``grain`` from its cell."""
    c = cell[grain]
    if c < 0:
        return
    p = prv[grain]
    q = nxt[grain]
    if p >= 0:
        nxt[p] = q
    else:
        head[c] = q
    if q >= 0:
        prv[q] = p
    nxt[grain] = -1
    prv[grain] = -1
    cell[grain] = -1


MAX_STRIP_LENGTH = 66
"""Most cells along x of a strip that a kernel walks (1): a wake of at most 64
diameters (``shelter.length``'s bound), over cells at least d_max long, and a cell
either side. Kernels keep the strip's cells in a buffer on their stack of
``STRIP_CELLS`` entries (``engine.stack``) and refuse a longer one."""
STRIP_CELLS = 9 * MAX_STRIP_LENGTH
"""Entries of the buffer of a strip's cells: 3 x 3 columns of MAX_STRIP_LENGTH (1)."""


@kernel
def streamwise_cells(c, dims, behind, ahead, out):
    """Fill ``out`` with the cells from ``behind`` cells upstream (-x) to ``ahead`` cells
    downstream (+x) of cell ``c``, one cell either side in y and z; returns how many.

    Each cell appears once: the x span is cut to one period (ncx cells). ``out`` needs
    9 * min(behind + ahead + 1, ncx) entries.
    """
    ncx, ncy, ncz = dims[0], dims[1], dims[2]
    ix, iy, iz = cell_coordinates(c, dims)
    span = behind + ahead + 1
    if span > ncx:
        span = ncx
    m = 0
    for dz in range(-1, 2):
        jz = iz + dz
        if jz < 0 or jz >= ncz:
            continue
        for dy in range(-1, 2):
            jy = (iy + dy) % ncy
            for k in range(span):
                jx = (ix - behind + k) % ncx
                out[m] = (jz * ncy + jy) * ncx + jx
                m += 1
    return m


@kernel
def wake_strip(c, y, z, geometry, dims, behind, ahead, out):
    """Cells that a wake reaching at most half a cell across can touch: ``behind`` cells
    upstream to ``ahead`` downstream of cell ``c`` in x, and in y and z the cell and the
    neighbour nearer to the point (y, z) (m) inside it; returns how many.

    A wake cone's radius is at most d_max / 2 and cells are at least d_max across, so a
    point and a wake that contains it (or a point and a grain whose wake contains it)
    are within half a cell in y and z: 2 x 2 columns suffice, not 3 x 3. ``out`` needs
    4 * min(behind + ahead + 1, ncx) entries.
    """
    ncx, ncy, ncz = dims[0], dims[1], dims[2]
    ix, iy, iz = cell_coordinates(c, dims)
    side_y = 1 if y - iy * geometry[Geometry.HY] >= 0.5 * geometry[Geometry.HY] else -1
    side_z = 1 if z - iz * geometry[Geometry.HZ] >= 0.5 * geometry[Geometry.HZ] else -1
    span = behind + ahead + 1
    if span > ncx:
        span = ncx
    m = 0
    for a in range(2):
        jz = iz + a * side_z
        if jz < 0 or jz >= ncz:
            continue
        for b in range(2):
            jy = (iy + b * side_y) % ncy
            for k in range(span):
                jx = (ix - behind + k) % ncx
                out[m] = (jz * ncy + jy) * ncx + jx
                m += 1
    return m


@kernel
def neighbour_cells(c, dims, out):
    """Fill ``out`` (int64 (27,)) with the cells around cell ``c``; returns how many."""
    return streamwise_cells(c, dims, 1, 1, out)


@kernel
def fill_grid(head, nxt, prv, cell, pos, active, geometry, dims):
    """Insert every grain with ``active[i]`` into the grid at its position ``pos`` (m)."""
    head[:] = -1
    nxt[:] = -1
    prv[:] = -1
    cell[:] = -1
    for i in range(pos.shape[0]):
        if active[i]:
            c = cell_of_position(pos[i, 0], pos[i, 1], pos[i, 2], geometry, dims)
            cell_insert(head, nxt, prv, cell, i, c)


@kernel(allocates=True)
def pairs_within(pos, radius, active, head, nxt, cell, geometry, dims, gap):
    """All pairs (i < j) of active grains whose surfaces are closer than ``gap`` (m).

    pos float64 (n, 3) (m), radius float64 (n,) (m). Returns int64 (k, 2); periodic in x, y.
    """
    lx, ly = geometry[Geometry.LX], geometry[Geometry.LY]
    out = np.empty((16, 2), dtype=np.int64)
    k = 0
    nb = stack_vector(27, np.int64)
    for i in range(pos.shape[0]):
        if not active[i]:
            continue
        m = neighbour_cells(cell[i], dims, nb)
        for q in range(m):
            j = head[nb[q]]
            while j >= 0:
                if j > i:
                    dx = pos[j, 0] - pos[i, 0]
                    dy = pos[j, 1] - pos[i, 1]
                    dz = pos[j, 2] - pos[i, 2]
                    dx -= lx * round(dx / lx)
                    dy -= ly * round(dy / ly)
                    s = radius[i] + radius[j] + gap
                    if dx * dx + dy * dy + dz * dz < s * s:
                        if k == out.shape[0]:
                            bigger = np.empty((2 * k, 2), dtype=np.int64)
                            bigger[:k] = out[:k]
                            out = bigger
                        out[k, 0] = i
                        out[k, 1] = j
                        k += 1
                j = nxt[j]
    return out[:k].copy()
