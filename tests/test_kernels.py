"""Direct tests of the compiled kernels that runs reach only through whole steps
(issue 20, point 4: every kernel a run uses has a test that calls it).

Each test checks a rule on a small scene: a closed form, an invariant or a brute-force
comparison. ``tests/test_layout.py`` keeps every kernel named by some test.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from scipy.optimize import nnls

from bedsim.engine.cells import (
    cell_coordinates,
    cell_insert,
    cell_of_position,
    cell_remove,
    make_grid,
    neighbour_cells,
    streamwise_cells,
)
from bedsim.engine.collisions import collide_moving, collide_static, hit_obstacle
from bedsim.engine.contacts import (
    MAX_CONTACTS,
    MODEL_HEALD2004,
    MODEL_NEWTON,
    collide_mobile_pair,
    collide_with_static,
    cone_fit,
)
from bedsim.engine.deposition import (
    deposit,
    deposit_during_drift,
    note_changed,
    release_static,
    resting_contact,
    static_contacts,
    touching_contacts,
)
from bedsim.engine.drag import (
    DRAG_CLIFT_GAUVIN,
    DRAG_SCHILLER_NAUMANN,
    DRAG_STOKES,
    drag_coefficient,
    drag_rates,
    exposed_flow,
    phi1,
)
from bedsim.engine.drift import halt
from bedsim.engine.enduring import (
    gather_group,
    kinetic_energy,
    list_contacts_of,
    plastic_group,
    resolve_enduring_contacts,
    solve_contacts,
    solve_group,
)
from bedsim.engine.event_queue import queue_clear, queue_remove, queue_set, queue_top
from bedsim.engine.features import make_features
from bedsim.engine.geometry import contact_time, drift_to, minimum_image, periodic_offset
from bedsim.engine.jam import deposit_members
from bedsim.engine.prediction import cross_cell, note_events, repredict_around, schedule
from bedsim.engine.shelter import exposure_brute_force, mark_wakes, wake_factor
from bedsim.engine.state import (
    MOBILE,
    N_EVENT_BINS,
    NO_SUPPORT,
    PLANE,
    STATIC,
    Counter,
    Momentum,
    carried_counts,
    make_grains,
)
from bedsim.engine.step import release
from bedsim.engine.surface import (
    flag_downstream,
    hold_range,
    is_surface_grain,
    rebuild_surface,
    refresh_column,
    set_surface,
    streamwise_hold_range,
)
from bedsim.engine.surface_flow import Accumulator, make_surface_flow
from bedsim.engine.transport import (
    HOLD_MARGIN,
    accumulate,
    flow_and_entrainment,
    mark_around,
    prepare,
    run_transport_steps,
    run_transport_steps_tracking,
    update_flagged,
)

from engine_helpers import WATER, physics, pocket_of_three, scene

pytestmark = pytest.mark.physics


@pytest.fixture
def rng(request):
    """A generator of the test's own, seeded from its name."""
    return np.random.default_rng(list(request.node.name.encode()))


def periodic_separation(g, i, j):
    """Centre of j minus centre of i, by minimum image in x and y (m)."""
    d = g.pos[j] - g.pos[i]
    lx, ly = g.geometry[3], g.geometry[4]
    d[0] -= lx * round(d[0] / lx)
    d[1] -= ly * round(d[1] / ly)
    return d


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


# ---------------------------------------------------------------- geometry


def test_minimum_image_is_the_shortest_of_the_periodic_separations(rng):
    for length in (0.04, 0.1, 1.0):
        for d in np.concatenate((rng.uniform(-length, length, 2000), [0.0, 0.5 * length, -0.5 * length])):
            got = minimum_image(d, length)
            images = [d - length, d, d + length]
            assert abs(got) == min(abs(x) for x in images)
            assert got in images
            assert abs(got) <= 0.5 * length


def test_periodic_offset_is_python_modulo_to_the_bit(rng):
    for length in (0.04, 0.1, 3.0):
        values = np.concatenate((rng.uniform(-length, length, 2000), rng.uniform(-5 * length, 5 * length, 500),
                                 [0.0, -0.0, -1e-300, 1e-300, length, -length, 2 * length]))
        for d in values:
            got = periodic_offset(d, length)
            want = d % length
            assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want), d
            assert 0.0 <= got <= length


def test_drift_to_moves_a_grain_along_its_line_to_the_time_asked():
    g = scene([(0.01, 0.02, 0.03)], [0.004], [True])
    g.vel[0] = (0.3, -0.2, 0.1)
    g.t_local[0] = 1e-4
    start = g.pos[0].copy()
    drift_to(g, 0, 7e-4)
    assert g.pos[0] == pytest.approx(start + g.vel[0] * 6e-4, rel=1e-15)
    assert g.t_local[0] == 7e-4
    drift_to(g, 0, 7e-4)  # no time passes: nothing moves
    assert g.pos[0] == pytest.approx(start + g.vel[0] * 6e-4, rel=1e-15)


def test_contact_time_is_the_first_root_of_the_quadratic(rng):
    met = 0
    for _ in range(3000):
        r = rng.normal(size=3)
        w = rng.normal(size=3)
        sigma = rng.uniform(0.1, 0.9) * np.linalg.norm(r)
        t = contact_time(*r, *w, sigma, 1e-9)
        b, ww, c = r @ w, w @ w, r @ r - sigma**2
        disc = b * b - ww * c
        if b < 0 and disc > 0:
            want = (-b - math.sqrt(disc)) / ww
            assert t == pytest.approx(want, rel=1e-9)
            assert np.linalg.norm(r + w * t) == pytest.approx(sigma, rel=1e-9)  # touching then
            met += 1
        else:
            assert t == np.inf  # receding, or passing by
    assert met > 200


def test_contact_time_when_receding_grazing_or_already_touching():
    inf = np.inf
    # receding, and approaching along a line that only grazes (b^2 = |w|^2 c exactly)
    assert contact_time(2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1e-9) == inf
    assert contact_time(2.0, 1.0, 0.0, -1.0, 0.0, 0.0, 1.0, 1e-9) == inf
    assert contact_time(2.0, 1.0, 0.0, -1.0, 0.0, 0.0, 1.0 + 1e-6, 1e-9) < inf  # just inside the graze
    # touching (or overlapping) and approaching faster than epsilon: at once; slower: never
    assert contact_time(1.0, 0.0, 0.0, -1e-3, 0.0, 0.0, 1.0, 1e-4) == 0.0
    assert contact_time(0.9, 0.0, 0.0, -1e-3, 0.0, 0.0, 1.0, 1e-4) == 0.0
    assert contact_time(1.0, 0.0, 0.0, -1e-5, 0.0, 0.0, 1.0, 1e-4) == inf
    assert contact_time(0.9, 0.0, 0.0, 1e-3, 0.0, 0.0, 1.0, 1e-4) == inf  # overlapping, separating


# ---------------------------------------------------------------- event queue


def _heap_is_consistent(heap, where, size, key, queued):
    n = size[0]
    assert n == len(queued)
    assert set(heap[:n].tolist()) == set(queued)
    for s in range(n):
        assert where[heap[s]] == s
        if s > 0:
            parent = heap[(s - 1) // 2]
            assert (key[parent], parent) <= (key[heap[s]], heap[s])
    assert all(where[k] == -1 for k in range(where.size) if k not in queued)


def test_event_queue_orders_like_a_sorted_list_over_random_operations(rng):
    n = 40
    heap = np.zeros(n, dtype=np.int64)
    where = np.full(n, -1, dtype=np.int64)
    size = np.zeros(1, dtype=np.int64)
    key = np.full(n, np.inf)
    queued = {}
    for step in range(3000):
        op = rng.integers(0, 10)
        grain = int(rng.integers(0, n))
        if op < 6:  # insert, or re-time an entry in place (ties by index: few distinct keys)
            key[grain] = float(rng.integers(0, 12))
            queue_set(heap, where, size, key, grain)
            queued[grain] = key[grain]
        elif op < 9:
            queue_remove(heap, where, size, key, grain)
            queued.pop(grain, None)
        elif step % 7 == 0:
            queue_clear(heap, where, size)
            queued.clear()
        _heap_is_consistent(heap, where, size, key, queued)
        want = min(queued, key=lambda k: (queued[k], k)) if queued else -1
        assert queue_top(heap, size) == want
    # emptied from the top, it gives the order heapq gives
    for grain in range(n):
        key[grain] = float(rng.integers(0, 12))
        queue_set(heap, where, size, key, grain)
    reference = [(key[k], k) for k in range(n)]
    heapq.heapify(reference)
    while size[0]:
        top = queue_top(heap, size)
        assert (key[top], top) == heapq.heappop(reference)
        queue_remove(heap, where, size, key, top)
    assert queue_top(heap, size) == -1 and not reference


# ---------------------------------------------------------------- cells


@pytest.mark.parametrize("length_x, length_y", [(0.012, 0.012), (0.05, 0.034)])
def test_a_point_lies_in_the_cell_it_is_given_and_cell_coordinates_invert_the_index(rng, length_x, length_y):
    head, nxt, prv, cell, geometry, dims = make_grid(length_x, length_y, 0.004, 0.02, 10)
    hx, hy, hz = geometry[:3]
    ncx, ncy, ncz = dims
    for c in range(ncx * ncy * ncz):
        ix, iy, iz = cell_coordinates(c, dims)
        assert 0 <= ix < ncx and 0 <= iy < ncy and 0 <= iz < ncz
        assert (iz * ncy + iy) * ncx + ix == c
    for x, y, z in zip(rng.uniform(-2 * length_x, 3 * length_x, 3000), rng.uniform(-2 * length_y, 3 * length_y, 3000),
                       rng.uniform(-0.01, 0.05, 3000)):
        ix, iy, iz = cell_coordinates(cell_of_position(x, y, z, geometry, dims), dims)
        assert ix * hx <= x % length_x < (ix + 1) * hx
        assert iy * hy <= y % length_y < (iy + 1) * hy
        # the bottom layer reaches down and the top one up without limit
        assert iz == min(max(int(math.floor(z / hz)), 0), ncz - 1)


def _cell_list(head, nxt, prv, c):
    out, previous, j = [], -1, head[c]
    while j >= 0:
        assert prv[j] == previous
        out.append(int(j))
        previous, j = j, nxt[j]
    return out


def test_cell_lists_insert_at_the_front_and_unlink_anywhere(rng):
    n = 30
    head, nxt, prv, cell, geometry, dims = make_grid(0.02, 0.02, 0.004, 0.01, n)
    cells = head.size
    model = {c: [] for c in range(cells)}
    for _ in range(2000):
        grain = int(rng.integers(0, n))
        if cell[grain] < 0:
            c = int(rng.integers(0, cells))
            cell_insert(head, nxt, prv, cell, grain, c)
            model[c].insert(0, grain)
        elif rng.random() < 0.7:
            model[int(cell[grain])].remove(grain)
            cell_remove(head, nxt, prv, cell, grain)
            assert cell[grain] == -1 and nxt[grain] == -1 and prv[grain] == -1
            cell_remove(head, nxt, prv, cell, grain)  # not in a cell: nothing changes
        for c in range(cells):
            assert _cell_list(head, nxt, prv, c) == model[c]
            assert all(cell[k] == c for k in model[c])
    assert sum(len(v) for v in model.values()) == np.count_nonzero(cell >= 0)


def _brute_cells(c, dims, behind, ahead):
    ncx, ncy, ncz = dims
    ix, iy, iz = c % ncx, (c // ncx) % ncy, c // (ncx * ncy)
    span = min(behind + ahead + 1, ncx)
    return {(jz * ncy + (iy + dy) % ncy) * ncx + (ix - behind + k) % ncx
            for jz in range(iz - 1, iz + 2) if 0 <= jz < ncz for dy in (-1, 0, 1) for k in range(span)}


@pytest.mark.parametrize("length", [0.012, 0.02])  # 3 and 5 cells across
def test_neighbour_and_streamwise_cells_list_each_cell_once_and_wrap(rng, length):
    head, nxt, prv, cell, geometry, dims = make_grid(length, length, 0.004, 0.012, 1)
    out = np.empty(9 * 12, dtype=np.int64)
    for c in range(head.size):
        m = neighbour_cells(c, dims, out)
        listed = out[:m].tolist()
        assert len(listed) == len(set(listed)) == len(_brute_cells(c, dims, 1, 1))
        assert set(listed) == _brute_cells(c, dims, 1, 1)
        iz = c // (dims[0] * dims[1])
        assert m == (18 if iz in (0, dims[2] - 1) else 27)
        behind, ahead = int(rng.integers(0, 4)), int(rng.integers(0, 8))
        m = streamwise_cells(c, dims, behind, ahead, out)
        listed = out[:m].tolist()
        assert len(listed) == len(set(listed)) and set(listed) == _brute_cells(c, dims, behind, ahead)


def test_every_grain_within_a_cell_width_lies_in_the_neighbour_cells(rng):
    n, length = 400, 0.02
    pos = np.column_stack((rng.uniform(0, length, n), rng.uniform(0, length, n), rng.uniform(0, 0.02, n)))
    head, nxt, prv, cell, geometry, dims = make_grid(length, length, 0.004, 0.012, n)
    for i in range(n):
        cell_insert(head, nxt, prv, cell, i, cell_of_position(*pos[i], geometry, dims))
    out = np.empty(27, dtype=np.int64)
    close = 0
    for i in range(n):
        m = neighbour_cells(cell[i], dims, out)
        found = {k for c in out[:m] for k in _cell_list(head, nxt, prv, c)}
        d = pos - pos[i]
        d[:, :2] -= length * np.round(d[:, :2] / length)
        near = set(np.flatnonzero(np.all(np.abs(d) < geometry[:3], axis=1)).tolist())
        assert near <= found
        close += len(near) - 1
    assert close > n


# ---------------------------------------------------------------- drag


@pytest.mark.parametrize("law", [DRAG_STOKES, DRAG_SCHILLER_NAUMANN, DRAG_CLIFT_GAUVIN])
def test_drag_rates_are_the_drag_law_and_its_jacobian(law):
    nu, inertia = WATER["viscosity"], 2.65 + 0.5
    for d in (0.0003, 0.002, 0.008):
        for speed in (1e-4, 0.01, 0.1, 0.45, 2.2):  # Re clear of Schiller-Naumann's kink at 1000
            k, alpha, beta = drag_rates(speed, d, nu, inertia, law)
            re = speed * d / nu
            # k u_r is the drag acceleration (3 Cd / (4 d)) |u_r| u_r / (s + Cm) (docs/model.md, eq. 2.1)
            assert k * speed == pytest.approx(0.75 * drag_coefficient(re, law) * speed**2 / (d * inertia), rel=1e-12)
            assert alpha == k
            # along u_r the Jacobian is d(k(w) w)/dw
            h = 1e-6 * speed
            numeric = (drag_rates(speed + h, d, nu, inertia, law)[0] * (speed + h)
                       - drag_rates(speed - h, d, nu, inertia, law)[0] * (speed - h)) / (2 * h)
            assert alpha + beta == pytest.approx(numeric, rel=1e-6)
            if law == DRAG_STOKES:
                assert beta == 0.0


def test_phi1_is_expm1_over_z_and_continuous_through_zero():
    for z in (-50.0, -3.0, -0.1, 1e-3, 0.7, 5.0):
        assert phi1(z) == pytest.approx((math.exp(z) - 1.0) / z, rel=1e-12)
    # near zero, on either side of where the kernel switches to its series: 1 + z/2 + z^2/6
    for z in (-1e-6, -1.01e-8, -0.99e-8, -1e-9, 0.0, 1e-9, 0.99e-8, 1.01e-8, 1e-6):
        assert phi1(z) == pytest.approx(1.0 + 0.5 * z + z * z / 6.0, rel=1e-15, abs=0)
    assert phi1(-1e6) == pytest.approx(1e-6, rel=1e-12)  # stiff: phi1(-x) -> 1/x


def test_exposed_flow_gives_each_reading_of_the_exposure():
    for exposure in (0.0, 0.3, 1.0):
        assert exposed_flow(exposure, 0.8, False) == (exposure * 0.8, 1.0)  # the wake slows the fluid
        assert exposed_flow(exposure, 0.8, True) == (0.8, exposure)  # E scales the drag (eq. 2.1 as printed)
    assert exposed_flow(1.0, 0.8, False) == exposed_flow(1.0, 0.8, True)


# ---------------------------------------------------------------- shelter


def test_wake_factor_is_the_cone_of_equation_2_5(rng):
    for _ in range(3000):
        d, ell = rng.uniform(0.001, 0.008), rng.choice([2.0, 8.0, 16.0])
        length = ell * d
        xi, rho = rng.uniform(-0.2 * length, 1.2 * length), rng.uniform(0, 0.6 * d)
        inside = 0.0 < xi < length and rho <= 0.5 * d * (1.0 - xi / length)
        assert wake_factor(xi, rho, d, ell) == (xi / length if inside else 1.0)
    assert wake_factor(0.5 * 8 * 0.004, 0.0, 0.004, 8.0) == 0.5  # on the axis half way: f = 1/2


def _surface_flow(n, length, d_max, shelter_length=8.0, features=None, **extra):
    options = {} if features is None else {"features": features}
    return make_surface_flow(n, applied_stress=0.0, fluid_density=1000.0, area=length**2, thickness_floor=d_max,
                             shelter_length=shelter_length, d_max=d_max, entrainable=np.ones(n, dtype=bool),
                             **options, **extra)


def test_mark_wakes_lists_exactly_the_surface_grains_in_a_moving_grain_s_wake(rng):
    n, length, ell = 400, 0.06, 8.0
    d = rng.uniform(0.002, 0.008, n)
    pos = np.column_stack((rng.uniform(0, length, n), rng.uniform(0, length, n), rng.uniform(0, 0.02, n)))
    moving = rng.random(n) < 0.1
    g = scene(pos, d, moving, length=length, height=0.03)
    f = _surface_flow(n, length, d.max(), ell)
    f.in_surface[:] = (~moving) & (rng.random(n) < 0.7)
    mark_wakes(g, f)
    xi = (pos[None, :, 0] - pos[:, None, 0]) % length  # [source, grain]
    dy = pos[None, :, 1] - pos[:, None, 1]
    dy -= length * np.round(dy / length)
    rho = np.hypot(dy, pos[None, :, 2] - pos[:, None, 2])
    wake = ell * d[:, None]
    inside = (xi > 0) & (xi < wake) & (rho <= 0.5 * d[:, None] * (1 - xi / wake))
    want = inside[moving].any(axis=0) & f.in_surface
    listed = f.wake_list[: f.n_wake[0]]
    assert want.sum() > 5
    assert np.unique(listed).size == listed.size and set(listed.tolist()) == set(np.flatnonzero(want).tolist())
    assert np.array_equal(f.wake_listed, want) and f.exposure_dirty[want].all()


# ---------------------------------------------------------------- contacts


def test_cone_fit_finds_the_least_residual_of_nonnegative_normals(rng):
    chosen = np.empty(3, dtype=np.int64)
    close = 0
    for _ in range(1500):
        m = int(rng.integers(1, 7))
        normals = np.zeros((MAX_CONTACTS, 3))
        for k in range(m):
            normals[k] = unit(rng.normal(size=3))
        target = rng.normal(size=3)
        lam = np.empty(3)
        residual = cone_fit(normals, m, target, chosen, lam)
        _, want = nnls(normals[:m].T, target)  # three normals suffice in 3-D (Caratheodory)
        # never below the optimum; above it by the round-off of the normal equations, which
        # grows as the square of the chosen normals' condition number: within the hold
        # test's tolerance (1e-7 of the force), and for almost every draw to round-off
        size = np.linalg.norm(target)
        assert want - 1e-12 * size <= residual <= want + 1e-7 * size
        close += residual <= want + 1e-12 * size
        used = [k for k in chosen if k >= 0]
        assert len(set(used)) == len(used) and np.all(lam >= 0)
        fit = sum(lam[r] * normals[chosen[r]] for r in range(3) if chosen[r] >= 0)
        assert np.linalg.norm(fit - target) == pytest.approx(residual, rel=1e-9, abs=1e-12)
    assert close >= 0.99 * 1500


# ---------------------------------------------------------------- collisions


@pytest.mark.parametrize("model", [MODEL_HEALD2004, MODEL_NEWTON])
def test_collide_moving_applies_the_pair_rule_and_books_the_momentum_it_loses(model, rng):
    t, sigma = 3e-4, 0.5 * (0.004 + 0.005)
    p = physics(restitution=0.6, model=model)
    for _ in range(20):
        n = unit(rng.normal(size=3))
        ui, uj = 0.3 * rng.normal(size=3), 0.3 * rng.normal(size=3)
        if (ui - uj) @ n < 2 * p.plastic_speed:
            uj -= (2 * p.plastic_speed - (ui - uj) @ n) * n  # an impact, faster than the plastic speed
        at_i = np.array([0.02, 0.02, 0.02])
        # i is at its place of time t, j still at its place of time 0; they touch at t
        g = scene([at_i, at_i + sigma * n - uj * t], [0.004, 0.005], [True, True])
        g.vel[0], g.vel[1], g.t_local[0] = ui, uj, t
        ma, mb = g.mass
        want_i, want_j = ui.copy(), uj.copy()
        collide_mobile_pair(want_i, want_j, ma, mb, n, 0.6, model, False)
        p_before = ma * ui + mb * uj
        collide_moving(g, p, 0, 1, t)
        assert g.pos[1] == pytest.approx(at_i + sigma * n, abs=1e-15) and g.t_local[1] == t
        assert g.vel[0] == pytest.approx(want_i, rel=1e-9, abs=1e-15)
        assert g.vel[1] == pytest.approx(want_j, rel=1e-9, abs=1e-15)
        rel_before, rel_after = (ui - uj) @ n, (g.vel[0] - g.vel[1]) @ n
        change = ma * g.vel[0] + mb * g.vel[1] - p_before
        if model == MODEL_NEWTON:
            assert rel_after == pytest.approx(-0.6 * rel_before, rel=1e-9)
            assert change == pytest.approx(np.zeros(3), abs=1e-15 * np.abs(p_before).max())
        assert -g.momentum[Momentum.LOSS_PAIRS] == pytest.approx(p.momentum_scale * change[0], rel=1e-9,
                                                                 abs=1e-12 * np.abs(p_before).max())
        assert g.counters[Counter.GRAIN_COLLISIONS] == 1 and g.count.tolist() == [1, 1]
        assert g.events_in_step[1] == 1 and g.counters[Counter.ENERGY_GAINS] == 0


def test_collide_moving_slower_than_the_plastic_speed_leaves_the_pair_touching_at_rest_relative():
    d = 0.004
    p = physics()
    g = scene([(0.02, 0.02, 0.02), (0.02 + d, 0.02, 0.02)], [d, d], [True, True])
    g.vel[0] = (0.5 * p.plastic_speed, 0.01, 0.0)
    g.vel[1] = (-0.2 * p.plastic_speed, 0.0, 0.02)
    momentum = g.mass @ g.vel
    energy = kinetic_energy(g, np.arange(2), 2)
    collide_moving(g, p, 0, 1, 0.0)
    assert g.vel[0, 0] - g.vel[1, 0] == pytest.approx(0.0, abs=1e-3 * p.approach_epsilon)
    assert g.vel[0, 1:] == pytest.approx([0.01, 0.0]) and g.vel[1, 1:] == pytest.approx([0.0, 0.02])
    assert g.mass @ g.vel == pytest.approx(momentum, rel=1e-14)
    assert kinetic_energy(g, np.arange(2), 2) < energy
    assert g.counters[Counter.PLASTIC_CONTACTS] == 1


def test_collide_static_and_hit_obstacle_rebound_by_equation_2_3(rng):
    d = 0.004
    p = physics(restitution=0.5)
    for _ in range(20):
        n = unit(rng.normal(size=3))  # from the moving grain to the static one
        g = scene([(0.02, 0.02, 0.02), (0.02, 0.02, 0.02) + d * n], [d, d], [True, False])
        u = 0.5 * unit(rng.normal(size=3))
        u += (0.3 - u @ n) * n  # approaching at 0.3 m/s
        g.vel[0] = u
        want = u.copy()
        collide_with_static(want, n, 0.5)
        assert not collide_static(g, p, 0, 1, 0.0)
        assert g.vel[0] == pytest.approx(want, rel=1e-14)
        assert g.vel[0] @ n == pytest.approx(-0.5 * 0.3, rel=1e-12)
        assert g.momentum[Momentum.LOSS_BED] == pytest.approx(p.momentum_scale * g.mass[0] * (u[0] - want[0]),
                                                              rel=1e-12, abs=1e-20)
        assert g.counters[Counter.STATIC_COLLISIONS] == 1 and g.count[0] == 1 and g.state[1] == STATIC
    # the plane, met along (0, 0, -1)
    g = scene([(0.02, 0.02, 0.0)], [d], [True])
    g.vel[0] = (0.1, 0.0, -0.4)
    assert not hit_obstacle(g, p, 0, 0.0, 0.0, -1.0, 0.0)
    assert g.vel[0] == pytest.approx([0.1, 0.0, 0.2])


def test_a_slow_grain_meeting_the_plane_rests_on_it_unless_it_slides_on():
    p = physics()
    g = scene([(0.02, 0.02, 0.0)], [0.004], [True])
    g.vel[0] = (0.0, 0.3 * p.plastic_speed, -0.5 * p.plastic_speed)
    assert hit_obstacle(g, p, 0, 0.0, 0.0, -1.0, 0.0)
    assert g.state[0] == STATIC and g.supports[0].tolist() == [PLANE, NO_SUPPORT, NO_SUPPORT]
    assert not g.vel.any() and g.counters[Counter.DEPOSITIONS] == 1
    g = scene([(0.02, 0.02, 0.0)], [0.004], [True])
    g.vel[0] = (0.1, 0.0, -0.5 * p.plastic_speed)  # the contact is plastic, the grain slides on
    assert not hit_obstacle(g, p, 0, 0.0, 0.0, -1.0, 0.0)
    assert g.state[0] == MOBILE and g.vel[0] == pytest.approx([0.1, 0.0, 0.0], abs=1e-17)


def rest_height_of(d):
    """Height (m) of a grain of diameter d resting in a pocket of three like it."""
    return pocket_of_three(d)[1]


def _pocket_scene(d=0.004, mobile=True, extra=(), extra_mobile=None):
    """Grain 3 at rest height in a pocket of three (``pocket_of_three``), moving or resting
    on them, and ``extra`` grains (static unless ``extra_mobile``); returns (grains, rest height)."""
    base, rest_height, supports = pocket_of_three(d)
    positions = base + [(0.02, 0.02, rest_height), *extra]
    flags = [False, False, False, mobile, *(extra_mobile or [False] * len(extra))]
    n = len(positions)
    rows = np.full((n, 3), NO_SUPPORT, dtype=np.int32)
    rows[:4] = supports
    if not mobile:
        rows[3] = (0, 1, 2)
    return scene(positions, [d] * n, flags, supports=rows, height=0.03), rest_height


def test_a_slow_grain_in_a_pocket_of_three_is_held_and_deposited_on_all_three():
    g, _ = _pocket_scene()
    p = physics()
    g.vel[3] = (0.002, -0.001, -0.5 * p.plastic_speed)
    assert collide_static(g, p, 3, 0, 0.0)
    assert g.state[3] == STATIC and sorted(g.supports[3].tolist()) == [0, 1, 2]
    assert g.n_carried[:4].tolist() == [1, 1, 1, 0] and not g.vel[3].any()
    assert g.counters[Counter.DEPOSITIONS] == 1 and g.changed[: g.n_changed[0]].tolist() == [3]
    # the same through resting_contact, the hold test of a slow contact
    g, _ = _pocket_scene()
    g.vel[3] = (0.0, 0.0, -0.1 * p.plastic_speed)
    assert resting_contact(g, p, 3, 0.0)
    assert sorted(g.supports[3].tolist()) == [0, 1, 2]
    # against the pull of a strong flow the pocket does not hold it
    g, _ = _pocket_scene()
    g.layer_velocity[0] = 3.0
    g.vel[3] = (0.0, 0.0, -0.1 * p.plastic_speed)
    assert not resting_contact(g, p, 3, 0.0)
    assert g.state[3] == MOBILE


# ---------------------------------------------------------------- deposition


def test_touching_and_static_contacts_find_the_grains_within_the_gap_and_the_plane():
    d = 0.004
    p = physics()
    gap = min(p.contact_gap, p.contact_gap_relative * d)
    centre = np.array([0.002, 0.02, 1e-6])  # within the gap of the plane
    directions = [unit(v) for v in [(-1, 0, 0.2), (0, 1, 0.3), (0, -1, 0.1), (1, 0, 0.4), (0.3, 0.3, 1), (0, 0, 1)]]
    gaps = [0.0, 0.5 * gap, -1e-6, 2.0 * gap, 0.9 * gap, 0.0]  # the first across the x seam
    positions = [centre] + [centre + (d + s) * n for n, s in zip(directions, gaps)]
    positions = [(x % 0.04, y, z) for x, y, z in positions]
    mobile = [True, False, False, False, False, False, True]  # the last, touching, moves
    g = scene(positions, [d] * 7, mobile)
    normals = np.empty((MAX_CONTACTS, 3))
    owners = np.empty(MAX_CONTACTS, dtype=np.int64)
    m = static_contacts(g, p, 0, normals, owners)
    assert sorted(owners[:m].tolist()) == [PLANE, 1, 2, 3, 5]  # 4 too far; 6 moves; the plane within the gap
    for k in range(m):
        if owners[k] == PLANE:
            assert normals[k].tolist() == [0.0, 0.0, 1.0]
        else:
            assert normals[k] == pytest.approx(unit(-periodic_separation(g, 0, owners[k])), abs=1e-12)
    members = np.zeros(7, dtype=bool)
    members[6] = True
    m = touching_contacts(g, p, 0, members, normals, owners)
    assert sorted(owners[:m].tolist()) == [PLANE, 1, 2, 3, 5, 6]


def test_note_changed_lists_each_grain_once():
    g = scene([(0.01, 0.01, 0.01), (0.03, 0.03, 0.01), (0.02, 0.02, 0.02)], [0.004] * 3, [True] * 3)
    for i in (2, 0, 2, 2, 1, 0):
        note_changed(g, i)
    assert g.changed[: g.n_changed[0]].tolist() == [2, 0, 1]
    assert g.changed_flags.tolist() == [True, True, True]


def test_deposit_books_supports_their_load_and_the_momentum_it_carried():
    d = 0.004
    # grain 3 rests on 0 (below it) and leans on 4 (beside it, higher)
    positions = [(0.02, 0.02, 0.0), (0.01, 0.01, 0.0), (0.03, 0.01, 0.0), (0.02, 0.02, d), (0.02 + d, 0.02, d + 1e-4)]
    g = scene(positions, [d] * 5, [False, False, False, True, False])
    p = physics()
    g.vel[3] = (0.01, 0.002, -0.003)
    g.ev_time[3] = 1e-4
    queue_set(g.heap, g.heap_where, g.heap_size, g.ev_time, 3)
    owners = np.array([4, PLANE, 0, 1], dtype=np.int64)
    chosen = np.array([2, 0, -1], dtype=np.int64)
    deposit(g, p, 3, owners, chosen)
    assert g.state[3] == STATIC and not g.vel[3].any()
    assert g.supports[3].tolist() == [0, 4, NO_SUPPORT]
    assert g.n_carried.tolist() == [1, 0, 0, 0, 0]  # 4 lies higher: 3 leans on it, it carries nothing
    assert np.array_equal(g.n_carried, carried_counts(g.supports, g.pos[:, 2]))
    assert g.momentum[Momentum.LOSS_DEPOSITION] == pytest.approx(p.momentum_scale * g.mass[3] * 0.01, rel=1e-15)
    assert g.heap_where[3] == -1 and g.heap_size[0] == 0 and g.count[3] == 1
    assert g.changed[: g.n_changed[0]].tolist() == [3]


def test_release_static_frees_a_grain_and_its_supports_and_lists_it_once():
    d = 0.004
    g, _ = _pocket_scene(mobile=False, extra=[(0.02 - d, 0.02, rest_height_of(d))])
    g.supports[4] = (3, PLANE, NO_SUPPORT)  # 4 leans on 3 from beside
    g.n_carried[:] = carried_counts(g.supports, g.pos[:, 2])
    assert g.n_carried[:4].tolist() == [1, 1, 1, 0]
    release_static(g, 3)
    assert g.state[3] == MOBILE and g.supports[3].tolist() == [NO_SUPPORT] * 3
    assert g.n_carried.tolist() == [0] * 5
    assert 3 not in g.supports[4] and g.supports[4, 1] == PLANE
    assert g.mobile[: g.n_mobile[0]].tolist() == [3] and g.changed[: g.n_changed[0]].tolist() == [3]
    # a grain deposited earlier in the same drift is still listed: it is not listed twice
    g.state[3] = STATIC
    release_static(g, 3)
    assert g.mobile[: g.n_mobile[0]].tolist() == [3]


def test_deposit_during_drift_makes_the_moving_grains_around_look_again():
    d = 0.004
    # grain 4 falls towards the pocket's grain 3, which was moving off sideways when 4 predicted
    gap = 0.1 * d
    g, _ = _pocket_scene(extra=[(0.02, 0.02, rest_height_of(d) + d + gap)], extra_mobile=[True])
    p = physics()
    g.vel[3] = (1.0, 0.0, 0.0)
    g.vel[4] = (0.0, 0.0, -0.2)
    schedule(g, p, 4, 0.0)
    assert g.ev_partner[4] != 3
    g.vel[3] = 0.0
    g.events_in_step[3] = 5
    deposit_during_drift(g, p, 3, np.array([0, 1, 2], dtype=np.int64), np.array([0, 1, 2], dtype=np.int64), 0.0)
    assert g.state[3] == STATIC and sorted(g.supports[3].tolist()) == [0, 1, 2]
    assert g.ev_partner[4] == 3 and g.heap_where[4] >= 0
    assert g.ev_time[4] == pytest.approx(gap / 0.2, rel=1e-9)
    assert g.event_histogram[(5).bit_length()] == 1  # its events of the step are counted


# ---------------------------------------------------------------- drift, jam


def test_halt_stops_a_grain_and_books_the_momentum_it_had():
    g = scene([(0.02, 0.02, 0.02)], [0.004], [True])
    p = physics()
    g.vel[0] = (0.3, -0.1, 0.2)
    halt(g, p, 0)
    assert not g.vel.any() and g.count[0] == 1 and g.counters[Counter.EVENT_CAP_HITS] == 1
    assert g.momentum[Momentum.LOSS_HALTS] == pytest.approx(p.momentum_scale * g.mass[0] * 0.3, rel=1e-15)


def test_deposit_members_rests_a_jammed_group_on_the_plane_and_on_one_another():
    d = 0.004
    # 0 on the plane, 1 on top of 0, 2 apart (not a member): 1 deposits first, onto member 0
    g = scene([(0.02, 0.02, 0.0), (0.02, 0.02, d), (0.03, 0.03, 0.0)], [d] * 3, [True, True, True])
    p = physics()
    g.vel[:] = 1e-4
    members = np.array([True, True, False])
    cluster = np.array([1, 0], dtype=np.int64)
    normals = np.empty((MAX_CONTACTS, 3))
    owners = np.empty(MAX_CONTACTS, dtype=np.int64)
    chosen = np.empty(3, dtype=np.int64)
    force = np.empty(3)
    assert deposit_members(g, p, cluster, 2, members, True, normals, owners, chosen, force) == 2
    assert g.state.tolist() == [STATIC, STATIC, MOBILE]
    assert g.supports[1].tolist() == [0, NO_SUPPORT, NO_SUPPORT] and g.n_carried[0] == 1
    assert g.supports[0].tolist() == [PLANE, NO_SUPPORT, NO_SUPPORT]
    assert g.counters[Counter.DEPOSITIONS] == g.counters[Counter.JAMMED_DEPOSITS] == 2


# ---------------------------------------------------------------- enduring contacts


def _touching_block(rng, static_floor, nx=3, ny=3, nz=2, d=0.004):
    """Grains on a cubic lattice of spacing d (each touching its six neighbours), moving
    slowly at random; on a floor of static grains when ``static_floor``."""
    base = np.array([0.01, 0.01, 0.01])
    positions = [base + d * np.array([i, j, k]) for i in range(nx) for j in range(ny) for k in range(nz)]
    mobile = [True] * len(positions)
    if static_floor:  # one static grain under each of the lowest, touching it along a tilted normal
        below = d * unit((0.3, 0.0, -1.0))
        positions += [base + d * np.array([i, j, 0]) + below for i in range(nx) for j in range(ny)]
        mobile += [False] * (nx * ny)
    g = scene(positions, [d] * len(positions), mobile, height=0.04)
    p = physics()
    moving = np.flatnonzero(mobile)
    g.vel[moving] = rng.uniform(-0.4, 0.4, (moving.size, 3)) * p.plastic_speed
    return g, p, moving


def _approaches(g, first, second, normal, count):
    """Normal relative velocity of each listed contact (negative: approaching) (m/s)."""
    out = []
    for c in range(count):
        i, j = first[c], second[c]
        w = -(g.vel[i] @ normal[c])
        if j >= 0 and g.state[j] == MOBILE:
            w += g.vel[j] @ normal[c]
        out.append(w)
    return np.array(out)


def _slow_contacts(g, p, moving):
    """The slow touching contacts of the grains ``moving``, listed as the solve before the
    drift lists them: (first, second, normal, count)."""
    cap = moving.size * (MAX_CONTACTS + 1)
    first, second = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
    normal = np.empty((cap, 3))
    g.scratch_flags[moving] = True
    count = 0
    for i in moving:
        count = list_contacts_of(g, p, i, g.scratch_flags, first, second, normal, count)
    g.scratch_flags[:] = False
    return first, second, normal, count


@pytest.mark.parametrize("static_floor", [False, True])
def test_solve_contacts_leaves_no_contact_approaching_gains_no_energy_and_keeps_momentum(rng, static_floor):
    g, p, moving = _touching_block(rng, static_floor)
    first, second, normal, count = _slow_contacts(g, p, moving)
    pairs = {tuple(sorted((int(a), int(b)))) for a, b in zip(first[:count], second[:count])}
    assert len(pairs) == count, "a pair is listed once"
    assert count == 12 + 12 + 9 + (9 if static_floor else 0)  # the 3 x 3 x 2 block's bonds, the floor's
    assert np.any(_approaches(g, first, second, normal, count) < 0)
    energy = kinetic_energy(g, moving, moving.size)
    assert energy == pytest.approx(float(g.mass[moving] @ (g.vel[moving] ** 2).sum(axis=1)), rel=1e-14)
    momentum = g.mass[moving] @ g.vel[moving]
    sweeps = solve_contacts(g, p, first, second, normal, count)
    assert np.all(_approaches(g, first, second, normal, count) >= -p.approach_epsilon)
    assert kinetic_energy(g, moving, moving.size) <= energy
    change = g.mass[moving] @ g.vel[moving] - momentum
    if static_floor:
        assert g.momentum[Momentum.LOSS_BED] == pytest.approx(-p.momentum_scale * change[0], rel=1e-9, abs=1e-18)
    else:
        assert change == pytest.approx(np.zeros(3), abs=1e-15 * np.abs(momentum).max() + 1e-20)
    assert g.counters[Counter.ENDURING_CONTACTS] == count and g.counters[Counter.CONTACT_SWEEPS] == sweeps >= 1


def test_resolve_enduring_contacts_solves_the_slow_contacts_and_leaves_an_impact_to_the_events(rng):
    g, p, moving = _touching_block(rng, True)
    first, second, normal, count = _slow_contacts(g, p, moving)
    assert np.any(_approaches(g, first, second, normal, count) < 0)
    energy = kinetic_energy(g, moving, moving.size)
    solved = resolve_enduring_contacts(g, p)
    assert solved == count == 12 + 12 + 9 + 9 and not g.scratch_flags.any()
    assert np.all(_approaches(g, first, second, normal, count) >= -p.approach_epsilon)
    assert kinetic_energy(g, moving, moving.size) <= energy and g.counters[Counter.ENERGY_GAINS] == 0
    # an impact: two touching grains closing faster than the plastic speed keep their velocities
    d = 0.004
    g = scene([(0.02, 0.02, 0.02), (0.02 + d, 0.02, 0.02)], [d, d], [True, True])
    g.vel[0, 0], g.vel[1, 0] = p.plastic_speed, -p.plastic_speed
    assert resolve_enduring_contacts(g, p) == 0 and g.vel[:, 0].tolist() == [p.plastic_speed, -p.plastic_speed]


def test_gather_group_finds_the_touching_component_within_the_speed_limit(rng):
    d = 0.004
    # a chain 0-1-2-3 of touching grains, 4 touching 3 but fast, 5 apart; all moving
    positions = [(0.01 + k * d, 0.02, 0.02) for k in range(4)] + [(0.01 + 3 * d, 0.02 + d, 0.02), (0.03, 0.035, 0.02)]
    g = scene(positions, [d] * 6, [True] * 6)
    p = physics()
    g.vel[:] = 0.001
    g.vel[4] = (0.5, 0.0, 0.0)
    members = np.empty(16, dtype=np.int64)
    flags = np.zeros(6, dtype=bool)
    start = g.pos.copy()
    size = gather_group(g, p, 1, 1e-4, members, flags, 0.01**2)
    assert sorted(members[:size].tolist()) == [0, 1, 2, 3] and members[0] == 1
    assert flags.tolist() == [True] * 4 + [False, False]
    # the members, and only they, are moved to the time of the contact
    assert g.t_local.tolist() == [1e-4] * 4 + [0.0, 0.0]
    assert g.pos[:4] == pytest.approx(start[:4] + 1e-4 * g.vel[:4], rel=1e-15)
    assert np.array_equal(g.pos[4:], start[4:])
    flags[:] = False
    size = gather_group(g, p, 1, 1e-4, members, flags, np.inf)
    assert sorted(members[:size].tolist()) == [0, 1, 2, 3, 4]  # 4 still touches 3 at that time


def test_solve_group_and_plastic_group_stop_the_approach_within_a_group():
    d = 0.004
    p = physics()
    g = scene([(0.01 + k * d, 0.02, 0.02) for k in range(3)] + [(0.035, 0.035, 0.02)], [d] * 4, [True] * 4)
    g.vel[:, 0] = (0.5 * p.plastic_speed, 0.0, -0.5 * p.plastic_speed, 0.0)  # the chain closes up
    members = np.empty(512, dtype=np.int64)
    size = gather_group(g, p, 0, 0.0, members, g.scratch_flags, np.inf)
    momentum = g.mass @ g.vel
    changed = solve_group(g, p, members, size)
    assert size == 3 and changed == 3 and set(members[:changed].tolist()) == {0, 1, 2}
    assert not g.scratch_flags.any() and g.count.tolist() == [1, 1, 1, 0]
    assert np.diff(g.vel[:3, 0]) == pytest.approx([0.0, 0.0], abs=p.approach_epsilon)
    assert g.mass @ g.vel == pytest.approx(momentum, abs=1e-18)
    # plastic_group: the same solve, and a grain touching nothing is left to its caller
    g.vel[:, 0] = (0.5 * p.plastic_speed, 0.0, -0.5 * p.plastic_speed, 0.0)
    assert plastic_group(g, p, 0, 0.0) == 3 and np.diff(g.vel[:3, 0]) == pytest.approx([0, 0], abs=p.approach_epsilon)
    assert g.heap_where[2] >= 0, "the changed member looks again for its next event"
    g.vel[3] = (0.1, 0.0, 0.0)
    assert plastic_group(g, p, 3, 0.0) == 1 and g.vel[3, 0] == 0.1 and not g.scratch_flags.any()


# ---------------------------------------------------------------- prediction


def test_schedule_predicts_the_contact_and_queues_it_once():
    d, gap = 0.004, 0.0005
    # the gap closes before grain 1 reaches the floor of its cell (z = 12 mm)
    g = scene([(0.02, 0.02, 0.0102), (0.02, 0.02, 0.0102 + d + gap)], [d, d], [False, True])
    p = physics()
    g.vel[1] = (0.0, 0.0, -0.1)
    schedule(g, p, 1, 0.0)
    assert g.ev_partner[1] == 0 and g.ev_time[1] == pytest.approx(gap / 0.1, rel=1e-9)
    assert queue_top(g.heap, g.heap_size) == 1
    g.vel[1] = (0.0, 0.0, -0.2)  # re-timed in place, not queued twice
    schedule(g, p, 1, 1e-3)
    assert g.heap_size[0] == 1 and g.ev_time[1] == pytest.approx(1e-3 + gap / 0.2, rel=1e-9)
    g.vel[1] = (0.0, 0.0, 0.0)  # at rest: no event
    schedule(g, p, 1, 0.0)
    assert g.ev_time[1] == np.inf and g.heap_size[0] == 1


def test_repredict_around_renews_the_predictions_of_the_moving_grains_nearby():
    d, gap = 0.004, 0.0005
    g = scene([(0.02, 0.02, 0.0102), (0.02, 0.02, 0.0102 + d + gap), (0.035, 0.035, 0.0102)], [d] * 3,
              [False, True, True], length=0.06)
    p = physics()
    g.vel[1] = (0.0, 0.0, -0.1)
    g.vel[2] = (0.0, 0.0, -0.1)
    g.ev_time[1:] = 123.0
    repredict_around(g, p, 0, 2e-3)
    assert g.t_local[1] == 2e-3 and g.pos[1, 2] == pytest.approx(0.0102 + d + gap - 2e-4, rel=1e-12)
    assert g.ev_partner[1] == 0 and g.ev_time[1] == pytest.approx(2e-3 + (gap - 2e-4) / 0.1, rel=1e-9)
    assert g.ev_time[2] == 123.0, "a grain beyond the neighbour cells is left alone"


@pytest.mark.parametrize("axis", range(6))
def test_cross_cell_moves_a_grain_into_the_next_cell_and_wraps_at_the_box_edges(axis):
    d, length = 0.004, 0.02
    g = scene([(0.01, 0.01, 0.01)], [d], [True], length=length, height=0.02)
    hx, hy, hz = g.geometry[:3]
    ncx, ncy, ncz = g.dims
    direction = np.zeros(3)
    direction[axis // 2] = 1.0 if axis % 2 else -1.0
    for start in ((0, 0, 1), (ncx - 1, ncy - 1, 1), (2, 1, 1)):  # the box's corners, then inside
        ix, iy, iz = start
        # on the face the grain is leaving through
        face = np.array([(ix + 0.5) * hx, (iy + 0.5) * hy, (iz + 0.5) * hz])
        face[axis // 2] = (start[axis // 2] + (1 if axis % 2 else 0)) * g.geometry[axis // 2]
        old = cell_of_position(*((ix + 0.5) * hx, (iy + 0.5) * hy, (iz + 0.5) * hz), g.geometry, g.dims)
        cell_remove(g.head, g.nxt, g.prv, g.cell, 0)
        cell_insert(g.head, g.nxt, g.prv, g.cell, 0, old)
        g.pos[0] = face
        g.ev_axis[0] = axis
        cross_cell(g, 0)
        beyond = g.pos[0] + 1e-9 * direction
        assert g.cell[0] == cell_of_position(*beyond, g.geometry, g.dims) != old
        assert g.head[g.cell[0]] == 0 and g.head[old] == -1
        assert 0.0 <= g.pos[0, 0] <= length and 0.0 <= g.pos[0, 1] <= length
        assert abs(minimum_image(g.pos[0, 0] - face[0], length)) < 1e-15
        assert abs(minimum_image(g.pos[0, 1] - face[1], length)) < 1e-15 and g.pos[0, 2] == face[2]


def test_note_events_counts_a_grain_step_in_the_bin_of_its_events_bit_length():
    g = scene([(0.02, 0.02, 0.02)], [0.004], [True])
    for n in (0, 1, 2, 3, 4, 7, 8, 1023, 1024, 5000):
        g.events_in_step[0] = n
        before = g.event_histogram.copy()
        note_events(g, 0)
        expected = np.zeros(N_EVENT_BINS, dtype=np.int64)
        expected[min(int(n).bit_length(), N_EVENT_BINS - 1)] = 1
        assert np.array_equal(g.event_histogram - before, expected), n


# ---------------------------------------------------------------- step


def test_release_places_grains_at_the_free_candidates_only():
    d = 0.004
    n = 5
    pos = np.array([(0.02, 0.02, 0.01)] + [(0.0, 0.0, 0.0)] * 4)
    in_play = np.array([True, False, False, False, False])
    g = make_grains(pos, np.full(n, d), WATER["grain_density"], 0.04, 0.04, in_play=in_play, height=0.05)
    candidates = np.array([(0.021, 0.02, 0.011),  # overlaps grain 0
                           (0.03, 0.03, 0.02),
                           (0.0315, 0.03, 0.02),  # overlaps the grain just released
                           (0.039, 0.001, 0.02),  # free, by the corner
                           (0.001, 0.002, 0.021),  # overlaps that one across both seams
                           (0.01, 0.03, 0.03)])
    placed, used = release(g, 1, candidates, 3)
    assert (placed, used) == (3, 6)
    assert g.pos[1:4].tolist() == [list(candidates[1]), list(candidates[3]), list(candidates[5])]
    assert g.state[1:4].tolist() == [MOBILE] * 3 and g.in_play[:4].all() and not g.in_play[4]
    assert g.mobile[: g.n_mobile[0]].tolist() == [1, 2, 3]
    for i in range(1, 4):
        assert g.cell[i] == cell_of_position(*g.pos[i], g.geometry, g.dims)
    assert g.cell[4] == -1
    placed, used = release(g, 4, candidates[:1], 1)  # no candidate left free
    assert (placed, used) == (0, 1) and not g.in_play[4]


# ---------------------------------------------------------------- surface


def test_is_surface_grain_on_a_hand_built_column():
    d = 0.004
    # 0: covered by 1 (over it, not resting on it); 2: beside 1, lower than it, not covered;
    # 3: carries 4; 5 moves; 6 is not entrainable; 7 not in play
    positions = [(0.01, 0.01, 0.0), (0.0105, 0.01, 0.0065), (0.0145, 0.01, 0.002), (0.025, 0.025, 0.0),
                 (0.025, 0.025, d), (0.032, 0.01, 0.01), (0.032, 0.032, 0.0), (0.005, 0.032, 0.0)]
    supports = np.full((8, 3), NO_SUPPORT, dtype=np.int32)
    supports[[0, 2, 3, 6, 7], 0] = PLANE
    supports[4, 0] = 3
    state = np.array([STATIC] * 5 + [MOBILE] + [STATIC] * 2, dtype=np.int8)
    in_play = np.array([True] * 7 + [False])
    g = make_grains(np.array(positions), np.full(8, d), WATER["grain_density"], 0.04, 0.04, state=state,
                    in_play=in_play, supports=supports, height=0.03)
    f = _surface_flow(8, 0.04, d)
    f.entrainable[6] = False
    surface = [bool(is_surface_grain(g, f, i)) for i in range(8)]
    assert surface == [False, True, True, False, True, False, False, False]


def test_set_surface_keeps_the_list_and_its_positions_consistent(rng):
    n = 40
    g = scene(np.column_stack((rng.uniform(0, 0.04, n), rng.uniform(0, 0.04, n), rng.uniform(0, 0.01, n))),
              [0.004] * n, [False] * n)
    f = _surface_flow(n, 0.04, 0.004)
    model = set()
    for _ in range(400):
        i, on = int(rng.integers(0, n)), bool(rng.integers(0, 2))
        set_surface(g, f, i, on)
        if on and i not in model:
            assert f.hold_dirty[i] and f.exposure_dirty[i] and f.dirty_listed[i]
        (model.add if on else model.discard)(i)
        listed = f.surface[: f.n_surface[0]].tolist()
        assert sorted(listed) == sorted(model) and np.array_equal(np.flatnonzero(f.in_surface), sorted(model))
        assert all(f.surface_where[j] == k for k, j in enumerate(listed))
    dirty = f.dirty[: f.n_dirty[0]]
    assert np.unique(dirty).size == dirty.size


def _brute_surface(g, f):
    lx, ly = g.geometry[3], g.geometry[4]
    static = np.flatnonzero((g.state == STATIC) & g.in_play)
    out = np.zeros(g.state.size, dtype=bool)
    for i in static:
        if g.n_carried[i] or not f.entrainable[i]:
            continue
        dx = (g.pos[static, 0] - g.pos[i, 0] + 0.5 * lx) % lx - 0.5 * lx
        dy = (g.pos[static, 1] - g.pos[i, 1] + 0.5 * ly) % ly - 0.5 * ly
        over = (g.pos[static, 2] > g.pos[i, 2] + 0.5 * g.diameter[i]) & (dx * dx + dy * dy
                                                                          < (0.5 * g.diameter[static]) ** 2)
        out[i] = not over.any()
    return out


def test_rebuild_and_refresh_column_keep_the_surface_the_definition_picks(rng):
    # grains within two cell layers of the plane, some resting on a lower grain of their column
    n, length = 300, 0.03
    d = rng.uniform(0.002, 0.006, n)
    pos = np.column_stack((rng.uniform(0, length, n), rng.uniform(0, length, n), rng.uniform(0, 0.008, n)))
    supports = np.full((n, 3), NO_SUPPORT, dtype=np.int32)
    for i in range(n):
        dx = (pos[:, 0] - pos[i, 0] + 0.5 * length) % length - 0.5 * length
        dy = (pos[:, 1] - pos[i, 1] + 0.5 * length) % length - 0.5 * length
        lower = np.flatnonzero((pos[:, 2] < pos[i, 2]) & (np.hypot(dx, dy) < 0.5 * d.max()))
        if lower.size and rng.random() < 0.5:
            supports[i, 0] = lower[0]
    g = make_grains(pos, d, WATER["grain_density"], length, length, supports=supports, height=0.03)
    f = _surface_flow(n, length, d.max())
    f.entrainable[rng.random(n) < 0.05] = False
    rebuild_surface(g, f)
    want = _brute_surface(g, f)
    assert 20 < want.sum() < n - 20 and np.array_equal(f.in_surface, want)
    # grains leave the bed: the columns around them are looked at again
    for c in rng.choice(n, 25, replace=False):
        release_static(g, c)  # its supports lose its load
        refresh_column(g, f, c)
        assert np.array_equal(f.in_surface, _brute_surface(g, f)), c
        assert sorted(f.surface[: f.n_surface[0]].tolist()) == np.flatnonzero(f.in_surface).tolist()


def test_hold_range_of_a_grain_in_its_pocket_is_the_range_of_its_contact_normals():
    g, _ = _pocket_scene(mobile=False)
    p = physics()
    base = g.pos[:3]
    normals = np.zeros((MAX_CONTACTS, 3))
    normals[:3] = (g.pos[3] - base) / np.linalg.norm(g.pos[3] - base, axis=1)[:, None]
    weight = -p.buoyancy[2] * p.inertia
    assert hold_range(g, p, 3) == pytest.approx(streamwise_hold_range(normals, 3, weight, p.hold_tolerance),
                                                rel=1e-12)
    lo, hi = hold_range(g, p, 3)
    assert lo == 0.0 and 0.0 < hi < np.inf
    # grain 0's contacts (the plane, its neighbours, the grain on it) all lie upstream or level
    assert hold_range(g, p, 0) == (0.0, 0.0), "frictionless contacts behind a grain bear no push"


@pytest.mark.parametrize("sheltering", [True, False])
def test_flag_downstream_flags_every_grain_whose_exposure_the_grain_changes(rng, sheltering):
    n, length, ell = 300, 0.06, 8.0
    d = rng.uniform(0.002, 0.008, n)
    pos = np.column_stack((rng.uniform(0, length, n), rng.uniform(0, length, n), rng.uniform(0, 0.02, n)))
    g = scene(pos, d, [False] * n, length=length, height=0.03)
    f = _surface_flow(n, length, d.max(), ell, features=make_features(sheltering=sheltering))
    changed = 0
    for c in rng.choice(n, 10, replace=False):
        f.exposure_dirty[:] = False
        flag_downstream(g, f, c)
        keep = np.arange(n) != c
        with_c = exposure_brute_force(pos, d, length, length, ell)[keep]
        without_c = exposure_brute_force(pos[keep], d[keep], length, length, ell)
        affected = np.flatnonzero(keep)[np.abs(with_c - without_c) > 1e-12]
        changed += affected.size
        if sheltering:
            assert f.exposure_dirty[affected].all()
        else:
            assert not f.exposure_dirty.any()
    assert changed > 10


# ---------------------------------------------------------------- transport


def _pocket_flow(g, shelter_length=0.0, features=None):
    n = g.state.size
    return make_surface_flow(n, applied_stress=0.0, fluid_density=1000.0, area=0.04**2, thickness_floor=0.004,
                             shelter_length=shelter_length, d_max=0.004, entrainable=np.ones(n, dtype=bool),
                             features=make_features(coupled_flow=False) if features is None else features)


def test_mark_around_a_grain_that_landed_renews_the_surface_below_and_the_neighbours_hold_limits():
    g, _ = _pocket_scene()
    p = physics()
    f = _pocket_flow(g)
    prepare(g, p, f)
    assert sorted(f.surface[: f.n_surface[0]].tolist()) == [0, 1, 2] and f.n_dirty[0] == 0
    deposit(g, p, 3, np.array([0, 1, 2], dtype=np.int64), np.array([0, 1, 2], dtype=np.int64))
    mark_around(g, p, f, 3)
    assert f.surface[: f.n_surface[0]].tolist() == [3] and np.array_equal(f.in_surface, _brute_surface(g, f))
    assert f.hold_dirty[:4].all() and f.exposure_dirty[3]
    update_flagged(g, p, f, False)
    assert (f.hold_lower[3], f.hold_upper[3]) == hold_range(g, p, 3)
    assert f.n_dirty[0] == 0 and not (f.hold_dirty | f.exposure_dirty | f.dirty_listed).any()


def test_update_flagged_recomputes_the_flagged_exposures_and_only_those():
    d = 0.004
    # three grains in a row along the flow, all on the plane: the last two sheltered
    positions = [(0.005, 0.02, 0.0), (0.005 + 2 * d, 0.02, 0.0), (0.005 + 4 * d, 0.02, 0.0)]
    g = scene(positions, [d] * 3, [False] * 3, length=0.1)  # no wake reaches across the seam
    p = physics()
    f = _pocket_flow(g, shelter_length=8.0)
    rebuild_surface(g, f)
    g.exposure[:] = 0.123
    f.exposure_dirty[:] = False
    f.exposure_dirty[[0, 2]] = True
    update_flagged(g, p, f, False)
    want = exposure_brute_force(g.pos, g.diameter, 0.1, 0.1, 8.0)
    assert g.exposure[0] == want[0] == 1.0 and g.exposure[2] == pytest.approx(want[2], rel=1e-12)
    assert want[2] < 1.0 and g.exposure[1] == 0.123, "an unflagged exposure is left as it was"
    assert (f.hold_lower[0], f.hold_upper[0]) == hold_range(g, p, 0)


@pytest.mark.parametrize("end", ["upper", "lower"])
@pytest.mark.parametrize("beyond", [False, True])
def test_flow_and_entrainment_releases_a_surface_grain_whose_drag_leaves_its_hold_range(end, beyond):
    g, _ = _pocket_scene(mobile=False)
    p = physics()
    f = _pocket_flow(g)
    f.entrainable[:3] = False
    prepare(g, p, f)
    assert f.surface[: f.n_surface[0]].tolist() == [3]
    g.layer_velocity[0] = 0.3
    flow_and_entrainment(g, p, f)  # with the range as it is: held
    assert g.state[3] == STATIC
    push = f.scratch_f[0] / (1000.0 * math.pi / 6.0 * g.diameter[3] ** 3)
    assert push > 0.0
    margin = HOLD_MARGIN * (1 + 1e-6) if beyond else HOLD_MARGIN / (1 + 1e-6)
    if end == "upper":
        f.hold_lower[3], f.hold_upper[3] = 0.0, push / margin
    else:
        f.hold_lower[3], f.hold_upper[3] = push * margin, np.inf  # it needs more push to stay
    flow_and_entrainment(g, p, f)
    assert (g.state[3] == MOBILE) == beyond
    assert g.counters[Counter.ENTRAINMENTS_DRAG] == int(beyond)
    if beyond:
        assert g.mobile[: g.n_mobile[0]].tolist() == [3] and g.n_carried[:3].tolist() == [0, 0, 0]


def test_flow_and_entrainment_sums_the_drag_and_moves_the_layer_towards_its_balance():
    from bedsim.engine.layer import streamwise_drag

    for stress, sign in ((1e-3, -1.0), (50.0, 1.0)):  # below and above what the drag bears
        g, _ = _pocket_scene(mobile=False, extra=[(0.01, 0.01, 0.01)], extra_mobile=[True])
        p = physics()
        g.vel[4] = (0.2, 0.0, -0.05)
        f = _pocket_flow(g, features=make_features(sheltering=False))._replace(applied_stress=stress)
        prepare(g, p, f)
        g.layer_velocity[0] = 0.2
        flow_and_entrainment(g, p, f)
        assert g.state[3] == STATIC
        want = sum(streamwise_drag(g.diameter[i], g.exposure[i], *g.vel[i], 0.2, 1000.0, p.viscosity, p.drag_law,
                                   False)[0] for i in [*f.surface[: f.n_surface[0]], 4])
        assert f.drag_sum[0] == pytest.approx(want, rel=1e-12)
        assert f.acc[Accumulator.DRAG_TOTAL] == pytest.approx(want / f.area, rel=1e-12)
        assert math.copysign(1.0, g.layer_velocity[0] - 0.2) == sign
        assert f.layer_thickness[0] >= f.thickness_floor


def test_accumulate_adds_the_end_of_step_sums():
    d = 0.004
    g = scene([(0.01, 0.01, 0.01), (0.02, 0.02, 0.02), (0.03, 0.03, 0.0)], [d, 0.002, d], [True, True, False])
    f = _pocket_flow(g)
    g.vel[0, 0], g.vel[1, 0] = 0.3, -0.1
    g.layer_velocity[0] = 0.7
    f.layer_thickness[0] = 0.01
    for steps in (1, 2):
        accumulate(g, f)
        volumes = math.pi / 6.0 * np.array([d, 0.002]) ** 3
        assert f.acc[Accumulator.STEPS] == steps and f.acc[Accumulator.N_MOBILE] == 2 * steps
        assert f.acc[Accumulator.VOLUME_FLUX] == pytest.approx(steps * volumes @ [0.3, -0.1] / f.area, rel=1e-14)
        assert f.acc[Accumulator.MOBILE_UX] == pytest.approx(steps * 0.2, rel=1e-14)
        assert f.acc[Accumulator.LAYER_VELOCITY] == pytest.approx(steps * 0.7)
        assert f.acc[Accumulator.LAYER_THICKNESS] == pytest.approx(steps * 0.01)


def test_tracking_records_the_tracked_grains_every_few_steps_and_moves_them_as_an_untracked_run():
    # a grain falling past a pocket, under the step of the saltation scenes' general features
    runs = []
    for _ in range(2):
        g, _ = _pocket_scene(mobile=False, extra=[(0.01, 0.035, 0.012)], extra_mobile=[True])
        p = physics()
        f = _pocket_flow(g)
        prepare(g, p, f)
        g.layer_velocity[0] = 0.2
        runs.append((g, p, f))
    (g, p, f), (h, q, e) = runs
    tracked = np.array([4, 3], dtype=np.int64)
    out = np.full((4, 2, 8), np.nan)
    rows = run_transport_steps_tracking(g, p, f, 5, 10, 3, tracked, out)
    run_transport_steps(h, q, e, 10)
    assert rows == 4  # steps 6, 9, 12 and 15 of 6-15
    assert np.array_equal(g.pos, h.pos) and np.array_equal(g.vel, h.vel)
    last = out[3]
    assert last[0, :3].tolist() == [g.pos[4, 0] % 0.04, g.pos[4, 1] % 0.04, g.pos[4, 2]]
    assert last[:, 3:6].tolist() == g.vel[[4, 3]].tolist()
    assert last[:, 6].tolist() == [MOBILE, STATIC] and last[:, 7].tolist() == g.exposure[[4, 3]].tolist()
    assert np.all(np.diff(out[:, 0, 2]) < 0), "the grain falls"
    assert np.all(out[:, 1, :6] == out[0, 1, :6]), "the pocket grain stays"
