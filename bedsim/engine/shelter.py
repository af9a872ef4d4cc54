"""Sheltering: each grain's conical wake and the exposure of a grain to the flow.

Heald et al. (2004) sec. 2e and eq. 2.5, docs/model.md: sheltering and exposure. Every grain i casts a cone
downstream (+x): base the grain's cross-section at its centre (radius d_i / 2), apex at
distance L_i = l d_i (l = ``shelter_length`` in diameters). A point p at streamwise
distance xi = x_p - x_i in (0, L_i) and radial distance rho from the axis is inside
when rho <= (d_i / 2)(1 - xi / L_i); there the wake scales the flow by f_i = xi / L_i,
elsewhere f_i = 1. The exposure is the product E(p) = prod_{i != p} f_i(p), evaluated at
grain centres. x and y are periodic; a wake longer than the domain is cut at one
period (xi is taken in [0, Lx)).

In a run only the exposures that can have changed are computed again: every moving
grain's, each step (``update_mobile_exposures``), and those of the static surface
grains a moving grain's wake reaches after the drift or reached before it
(``mark_wakes``, ``mark_previous_wakes``), which are flagged for the update
(``surface.flag``).
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.codes import MOBILE
from bedsim.engine.cells import (
    MAX_STRIP_LENGTH,
    STRIP_CELLS,
    Geometry,
    cell_coordinates,
    streamwise_cells,
    wake_strip,
)
from bedsim.engine.geometry import minimum_image, periodic_offset
from bedsim.engine.jit import kernel
from bedsim.engine.stack import stack_vector
from bedsim.engine.surface import flag


@kernel
def wake_factor(xi, rho, diameter, shelter_length):
    """Flow scaling f (1) at streamwise distance ``xi`` (m) downstream of a grain's centre
    and radial distance ``rho`` (m) from its axis; 1 outside the cone."""
    wake = shelter_length * diameter
    if xi <= 0.0 or xi >= wake:
        return 1.0
    if rho > 0.5 * diameter * (1.0 - xi / wake):
        return 1.0
    return xi / wake


@kernel
def exposure_at(pos, diameter, in_play, head, nxt, cell, geometry, dims, target, shelter_length, d_max,
                height, exposed_casters, in_surface, state):
    """Exposure E (1) of grain ``target``: the product of the wakes of every grain upstream,
    at the point ``height`` radii above its centre (0: the centre, as eq. 2.5 is stated).

    exposed_casters: False, every grain in play casts a wake; True, only the grains that
    feel the flow do, moving grains (``state`` MOBILE) and static surface grains
    (``in_surface``, bool (n,)).

    Scans the cells upstream of the target's cell that a wake of length l d_max can
    reach (each cell once, so a long wake wraps at most one period), and in y and z
    the target's cell and its nearer neighbour (``cells.wake_strip``). pos float64 (n, 3) (m), diameter (m), cell grid as in ``cells``.
    """
    if shelter_length <= 0.0:
        return 1.0
    lx, ly = geometry[Geometry.LX], geometry[Geometry.LY]
    reach = int(math.ceil(shelter_length * d_max / geometry[Geometry.HX]))
    if min(reach + 1, dims[0]) > MAX_STRIP_LENGTH:
        raise ValueError("a wake longer than cells.MAX_STRIP_LENGTH cells")
    cells = stack_vector(STRIP_CELLS, np.int64)
    xp, yp = pos[target, 0], pos[target, 1]
    zp = pos[target, 2] + height * 0.5 * diameter[target]
    c = cell[target]
    if height != 0.0:
        # the cell column of the raised point (at most one cell above the centre's)
        ix, iy, iz = cell_coordinates(c, dims)
        iz = min(max(int(zp / geometry[Geometry.HZ]), 0), dims[2] - 1)
        c = (iz * dims[1] + iy) * dims[0] + ix
    m = wake_strip(c, yp, zp, geometry, dims, reach, 0, cells)
    exposure = 1.0
    for q in range(m):
        j = head[cells[q]]
        while j >= 0:
            # a wake's cone lies within half the grain's diameter of its axis, so a grain
            # farther off than that in z or y leaves f = 1 (exactly: rho >= |dz|, |dy|)
            half = 0.5 * diameter[j]
            ddz = zp - pos[j, 2]
            if -half <= ddz <= half and j != target and in_play[j] and (
                    not exposed_casters or in_surface[j] or state[j] == MOBILE):
                ddy = minimum_image(yp - pos[j, 1], ly)
                if -half <= ddy <= half:
                    xi = periodic_offset(xp - pos[j, 0], lx)
                    exposure *= wake_factor(xi, math.sqrt(ddy * ddy + ddz * ddz), diameter[j], shelter_length)
            j = nxt[j]
    return exposure


def exposure_brute_force(pos, diameter, length_x, length_y, shelter_length, height=0.0, casters=None):
    """Exposure (1) of every grain, at ``height`` radii above its centre, by the all-pairs
    product (numpy; for checking). casters: bool (n,) the grains that cast wakes (None:
    every grain)."""
    n = diameter.shape[0]
    xi = (pos[:, None, 0] - pos[None, :, 0]) % length_x  # [p, i]
    dy = pos[:, None, 1] - pos[None, :, 1]
    dy -= length_y * np.round(dy / length_y)
    dz = (pos[:, None, 2] + 0.5 * height * diameter[:, None]) - pos[None, :, 2]
    rho = np.sqrt(dy * dy + dz * dz)
    wake = shelter_length * diameter[None, :]
    inside = (xi > 0) & (xi < wake) & (rho <= 0.5 * diameter[None, :] * (1 - xi / np.where(wake > 0, wake, 1)))
    f = np.where(inside, xi / np.where(wake > 0, wake, 1), 1.0)
    f[np.arange(n), np.arange(n)] = 1.0
    if casters is not None:
        f[:, ~np.asarray(casters, dtype=bool)] = 1.0
    return f.prod(axis=1)


@kernel
def mark_wake(g, f, source):
    """Flag the static surface grains inside grain ``source``'s wake cone for new exposure."""
    if f.shelter_length <= 0.0:
        return
    d = g.diameter[source]
    reach = int(math.ceil(f.shelter_length * d / g.geometry[Geometry.HX]))
    if min(reach + 1, g.dims[0]) > MAX_STRIP_LENGTH:
        raise ValueError("a wake longer than cells.MAX_STRIP_LENGTH cells")
    cells = stack_vector(STRIP_CELLS, np.int64)
    lx, ly = g.geometry[Geometry.LX], g.geometry[Geometry.LY]
    xs, ys, zs = g.pos[source, 0], g.pos[source, 1], g.pos[source, 2]
    lift = 0.5 * f.exposure_height
    if lift == 0.0:
        m = wake_strip(g.cell[source], ys, zs, g.geometry, g.dims, 0, reach, cells)
    else:
        # a grain's centre lies up to a radius below the point where its exposure is taken
        m = streamwise_cells(g.cell[source], g.dims, 0, reach, cells)
    half = 0.5 * d
    for q in range(m):
        j = g.head[cells[q]]
        while j >= 0:
            dz = g.pos[j, 2] + lift * g.diameter[j] - zs
            # a grain farther than d / 2 off the axis in z or y is outside the cone
            if f.in_surface[j] and not f.wake_listed[j] and -half <= dz <= half:
                dy = minimum_image(g.pos[j, 1] - ys, ly)
                if -half <= dy <= half:
                    xi = periodic_offset(g.pos[j, 0] - xs, lx)
                    if wake_factor(xi, math.sqrt(dy * dy + dz * dz), d, f.shelter_length) < 1.0:
                        flag(f, j, False, True)
                        f.wake_listed[j] = True
                        f.wake_list[f.n_wake[0]] = j
                        f.n_wake[0] += 1
            j = g.nxt[j]


@kernel
def mark_wakes(g, f):
    """``mark_wake`` for every moving grain, after the drift; the grains found are kept
    in f.wake_list (each once) for ``mark_previous_wakes``."""
    for k in range(g.n_mobile[0]):
        mark_wake(g, f, g.mobile[k])


@kernel
def mark_previous_wakes(g, f):
    """Before the drift: flag again the grains that lay in the wakes of the moving
    grains after the last drift. Positions have not changed since, so these are the
    grains in the wakes where the moving grains are now, whose exposure changes as
    they move away. Grains that started moving since are booked by ``mark_around``."""
    for k in range(f.n_wake[0]):
        j = f.wake_list[k]
        f.wake_listed[j] = False
        if f.in_surface[j]:
            flag(f, j, False, True)
    f.n_wake[0] = 0


@kernel
def update_mobile_exposures(g, f):
    """Exposure of every moving grain at its present position."""
    if f.shelter_length <= 0.0:
        return
    for k in range(g.n_mobile[0]):
        i = g.mobile[k]
        g.exposure[i] = exposure_at(g.pos, g.diameter, g.in_play, g.head, g.nxt, g.cell, g.geometry,
                                    g.dims, i, f.shelter_length, f.d_max, f.exposure_height,
                                    f.exposed_casters, f.in_surface, g.state)
