"""The bed surface: which static grains the flow reaches, and how much drag each can bear (docs/model.md: entrainment and deposition).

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

The surface itself: a surface grain is static, entrainable, carries no grain and has no
static grain over it (``is_surface_grain``); the list is built once (``rebuild_surface``)
and kept up to date around every grain that comes or goes (``refresh_column``). Grains
whose hold range or exposure must be computed again are flagged (``flag``; with
sheltering, everything downstream of a grain that came, went or began or ceased to cast
a wake: ``flag_downstream``).
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.engine.cells import MAX_STRIP_LENGTH, STRIP_CELLS, Geometry, cell_coordinates, streamwise_cells
from bedsim.engine.contacts import MAX_CONTACTS, cone_fit, is_held
from bedsim.engine.deposition import static_contacts
from bedsim.engine.geometry import minimum_image
from bedsim.engine.jit import kernel
from bedsim.engine.stack import stack_matrix, stack_vector
from bedsim.engine.state import STATIC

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
    force = stack_vector(3, np.float64)
    force[:] = 0.0
    force[2] = -weight
    chosen = stack_vector(3, np.int64)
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
        target = stack_vector(3, np.float64)
        target[:] = 0.0
        target[0] = -1.0
        lam = stack_vector(3, np.float64)
        residual = cone_fit(normals, m, target, chosen, lam)
        if residual <= UNBOUNDED_TOLERANCE:
            hi = np.inf
    return lo, hi


@kernel
def hold_range(g, p, i):
    """(a_lo, a_hi) (m/s^2): the streamwise drag accelerations under which the static
    contacts of grain ``i`` (and the plane) hold it, per ``streamwise_hold_range``;
    drag per unit fluid mass of the grain's volume outside that range entrains it."""
    normals = stack_matrix(MAX_CONTACTS, 3, np.float64)
    owners = stack_vector(MAX_CONTACTS, np.int64)
    m = static_contacts(g, p, i, normals, owners)
    return streamwise_hold_range(normals, m, -p.buoyancy[2] * p.inertia, p.hold_tolerance)


COLUMN_DEPTH = 2
"""Cell layers (each d_max deep) below a grain that came or went in which surface
membership is looked at again (1): a grain deeper than that under it is covered by
others too."""


@kernel
def flag(f, j, hold, exposure):
    """Mark grain ``j`` for a new hold limit and/or exposure at the next update."""
    if hold:
        f.hold_dirty[j] = True
    if exposure:
        f.exposure_dirty[j] = True
    if not f.dirty_listed[j]:
        f.dirty_listed[j] = True
        f.dirty[f.n_dirty[0]] = j
        f.n_dirty[0] += 1


@kernel
def flag_downstream(g, f, c):
    """Flag for a new exposure every grain that grain ``c``'s wake can reach (with
    sheltering): c came, went or began or ceased to cast a wake."""
    if f.features.sheltering is not None and f.shelter_length > 0.0:
        reach = int(math.ceil(f.shelter_length * g.diameter[c] / g.geometry[Geometry.HX]))
        if min(reach + 2, g.dims[0]) > MAX_STRIP_LENGTH:
            raise ValueError("a wake longer than cells.MAX_STRIP_LENGTH cells")
        cells = stack_vector(STRIP_CELLS, np.int64)
        m = streamwise_cells(g.cell[c], g.dims, 1, reach, cells)
        for q in range(m):
            j = g.head[cells[q]]
            while j >= 0:
                flag(f, j, False, True)
                j = g.nxt[j]


@kernel
def covered(g, i):
    """True when a static grain lies over grain ``i``: its centre is above i's top and
    its disc in plan view (of its own radius) covers the vertical through i's centre.
    A neighbour beside i, even a higher one, does not cover it."""
    ncx, ncy, ncz = g.dims[0], g.dims[1], g.dims[2]
    ix, iy, iz = cell_coordinates(g.cell[i], g.dims)
    lx, ly = g.geometry[Geometry.LX], g.geometry[Geometry.LY]
    xi, yi = g.pos[i, 0], g.pos[i, 1]
    top = g.pos[i, 2] + 0.5 * g.diameter[i]
    for jz in range(iz, ncz):
        for dy in range(-1, 2):
            jy = (iy + dy) % ncy
            for dx in range(-1, 2):
                jx = (ix + dx) % ncx
                j = g.head[(jz * ncy + jy) * ncx + jx]
                while j >= 0:
                    if j != i and g.state[j] == STATIC and g.pos[j, 2] > top:
                        rx = minimum_image(g.pos[j, 0] - xi, lx)
                        ry = minimum_image(g.pos[j, 1] - yi, ly)
                        r = 0.5 * g.diameter[j]
                        if rx * rx + ry * ry < r * r:
                            return True
                    j = g.nxt[j]
    return False


@kernel
def is_surface_grain(g, f, i):
    """A bed-surface grain: static, entrainable, nothing rests on it (paper sec. 2a) and
    no static grain lies over it (``covered``): a grain caged inside the packing with
    nothing resting on it is buried all the same, and the flow does not reach it."""
    if not (g.in_play[i] and g.state[i] == STATIC and f.entrainable[i] and g.n_carried[i] == 0):
        return False
    return not covered(g, i)


@kernel
def set_surface(g, f, i, on):
    """Add grain ``i`` to the surface list (flagged for a hold range and an exposure) or
    remove it."""
    if on and not f.in_surface[i]:
        f.in_surface[i] = True
        f.surface_where[i] = f.n_surface[0]
        f.surface[f.n_surface[0]] = i
        f.n_surface[0] += 1
        f.surface_dirty[0] = True
        flag(f, i, True, True)
        if f.exposed_casters:
            flag_downstream(g, f, i)  # it casts a wake now
    elif not on and f.in_surface[i]:
        f.in_surface[i] = False
        k = f.surface_where[i]
        last = f.surface[f.n_surface[0] - 1]
        f.surface[k] = last
        f.surface_where[last] = k
        f.surface_where[i] = -1
        f.n_surface[0] -= 1
        f.surface_dirty[0] = True
        if f.exposed_casters and g.state[i] == STATIC:
            flag_downstream(g, f, i)  # buried, it casts no wake any more


@kernel
def refresh_column(g, f, c):
    """Grain ``c`` came or went: look again at grain c and at every static grain in the
    3 x 3 cell columns down to COLUMN_DEPTH layers below it (its supports lose or gain
    its load; those under it lose or gain its cover)."""
    set_surface(g, f, c, is_surface_grain(g, f, c))
    ncx, ncy = g.dims[0], g.dims[1]
    ix, iy, iz = cell_coordinates(g.cell[c], g.dims)
    for jz in range(max(0, iz - COLUMN_DEPTH), iz + 1):
        for dy in range(-1, 2):
            jy = (iy + dy) % ncy
            for dx in range(-1, 2):
                jx = (ix + dx) % ncx
                j = g.head[(jz * ncy + jy) * ncx + jx]
                while j >= 0:
                    if g.state[j] == STATIC and f.entrainable[j]:
                        set_surface(g, f, j, is_surface_grain(g, f, j))
                    j = g.nxt[j]


@kernel
def rebuild_surface(g, f):
    """Decide every grain's surface membership afresh (before the first step)."""
    for i in range(g.diameter.shape[0]):
        set_surface(g, f, i, is_surface_grain(g, f, i))


@kernel(allocates=True)
def sort_by_height(g, f):
    """Order f.by_height (positions in the surface list) by grain height, when stale."""
    if not f.surface_dirty[0]:
        return
    ns = f.n_surface[0]
    for k in range(ns):
        f.scratch_z[k] = g.pos[f.surface[k], 2]
    order = np.argsort(f.scratch_z[:ns])
    for k in range(ns):
        f.by_height[k] = order[k]
    f.surface_dirty[0] = False
