"""Time-ordered collision events: no overlap or tunnelling at any step, capture, rest, wrap."""

import numpy as np
import pytest

from bedsim.engine.cells import fill_grid, make_grid, pairs_within
from bedsim.engine.state import MOBILE, PLANE, STATIC, counters_dict
from bedsim.engine.step import grain_step, run_grain_steps

from engine_helpers import physics, pocket_of_three, scene

pytestmark = pytest.mark.physics


def centre_distance(g, i, j):
    d = g.pos[j] - g.pos[i]
    lx, ly = g.geometry[3], g.geometry[4]
    d[0] -= lx * round(d[0] / lx)
    d[1] -= ly * round(d[1] / ly)
    return float(np.linalg.norm(d))


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 4e-3, 1e-2])
@pytest.mark.parametrize("restitution", [0.0, 0.5, 1.0])
def test_grain_dropped_onto_a_grain_never_overlaps(dt, restitution):
    d = 0.004
    # a 4 mm grain dropped from 30 mm onto a static 6 mm grain, slightly off axis
    g = scene([(0.02, 0.02, 0.0), (0.0205, 0.0199, 0.03)], [0.006, d], [False, True])
    p = physics(dt=dt, restitution=restitution)
    sigma = 0.5 * (0.006 + d)
    min_gap = np.inf
    for _ in range(int(0.3 / dt)):
        grain_step(g, p)
        min_gap = min(min_gap, centre_distance(g, 0, 1) - sigma)
    assert min_gap > -1e-9 * sigma
    assert counters_dict(g)["static_collisions"] >= 1


def test_fast_grain_does_not_tunnel_through_a_thin_wall_of_grains_at_a_huge_step():
    # a 2 mm grain at 5 m/s straight at a static grain 10 mm away in a 40 mm periodic
    # box, with a step that carries it 50 mm: it hits at x = 18 mm, flies back 36 mm
    # around the periodic box, hits the grain's other side at x = 22 mm and ends at 28 mm
    g = scene([(0.02, 0.02, 0.01), (0.01, 0.02, 0.01)], [0.002, 0.002], [False, True])
    p = physics(dt=1e-2, restitution=1.0)
    g.vel[1] = [5.0, 0.0, 0.0]
    from bedsim.engine.drift import drift

    drift(g, p, p.time_step)
    assert g.pos[1, 0] == pytest.approx(0.028, abs=1e-12)
    assert g.vel[1, 0] == pytest.approx(5.0)
    assert counters_dict(g)["static_collisions"] == 2


def test_grain_dropped_into_a_pocket_of_three_comes_to_rest_held_by_them():
    d = 0.004
    base, rest_height, supports = pocket_of_three(d)
    g = scene(base + [(0.0201, 0.0199, rest_height + 1e-4)], [d] * 4, [False, False, False, True],
              supports=supports, height=0.03)
    p = physics(dt=1e-3)
    run_grain_steps(g, p, 2000, 1)
    assert g.state[3] == STATIC
    assert sorted(g.supports[3]) == [0, 1, 2]
    assert g.n_carried[:3].tolist() == [1, 1, 1]
    for j in range(3):
        gap = centre_distance(g, 3, j) - d
        assert -1e-9 * d < gap < 1e-3 * d
    assert g.pos[3, 2] == pytest.approx(rest_height, abs=2e-3 * d)


def test_plane_captures_in_settling_and_reflects_otherwise():
    g = scene([(0.02, 0.02, 0.01)], [0.004], [True])
    run_grain_steps(g, physics(dt=1e-3, capture_on_plane=True), 1000, 1)
    assert g.state[0] == STATIC and g.pos[0, 2] == 0.0 and g.supports[0, 0] == PLANE
    g = scene([(0.02, 0.02, 0.01)], [0.004], [True])
    p = physics(dt=1e-3, restitution=0.5)
    for _ in range(200):
        grain_step(g, p)
        assert g.pos[0, 2] >= -1e-15  # the centre never passes the plane
    assert counters_dict(g)["plane_collisions"] >= 2  # it bounced


def test_periodic_wrap_and_collision_across_the_seam():
    length = 0.04
    # static grain just inside x = 0; mobile grain just inside x = L moving +x
    g = scene([(0.001, 0.02, 0.01), (length - 0.004, 0.02, 0.01)], [0.004, 0.004],
              [False, True], length=length)
    p = physics(dt=1e-3, restitution=1.0)
    p = p._replace(buoyancy=np.zeros(3), viscosity=1e-30, drag_law=0)  # no weight, no drag
    g.vel[1] = [0.5, 0.0, 0.0]
    for _ in range(20):
        grain_step(g, p)
        assert centre_distance(g, 0, 1) > 0.004 * (1 - 1e-9)
    assert g.vel[1, 0] < 0  # rebounded off the grain on the other side of the seam
    # and a free grain leaving at x = L comes back in at x = 0
    g = scene([(length - 0.001, 0.02, 0.01)], [0.004], [True], length=length)
    p = physics(dt=1e-3)._replace(buoyancy=np.zeros(3), viscosity=1e-30, drag_law=0)
    g.vel[0] = [1.0, 0.3, 0.0]
    for _ in range(30):
        grain_step(g, p)
    assert 0.0 <= g.pos[0, 0] < length
    assert g.pos[0, 0] == pytest.approx((length - 0.001 + 0.03) % length, rel=1e-6)


def test_cell_grid_finds_exactly_the_pairs_brute_force_finds():
    rng = np.random.default_rng(3)
    n, lx, ly = 600, 0.05, 0.04
    diameter = rng.uniform(0.002, 0.008, n)
    pos = np.column_stack((rng.uniform(0, lx, n), rng.uniform(0, ly, n), rng.uniform(0, 0.03, n)))
    head, nxt, prv, cell, geometry, dims = make_grid(lx, ly, diameter.max(), 0.02, n)
    fill_grid(head, nxt, prv, cell, pos, np.ones(n, dtype=bool), geometry, dims)
    found = {tuple(p) for p in pairs_within(pos, 0.5 * diameter, np.ones(n, dtype=bool), head, nxt,
                                             cell, geometry, dims, 0.0)}
    d = pos[None, :, :] - pos[:, None, :]
    d[..., 0] -= lx * np.round(d[..., 0] / lx)
    d[..., 1] -= ly * np.round(d[..., 1] / ly)
    dist = np.linalg.norm(d, axis=2)
    sigma = 0.5 * (diameter[None, :] + diameter[:, None])
    brute = {(i, j) for i, j in zip(*np.nonzero(dist < sigma)) if i < j}
    assert found == brute and len(brute) > 50


def test_a_falling_pile_of_grains_never_overlaps():
    rng = np.random.default_rng(11)
    n = 60
    diameter = rng.uniform(0.002, 0.006, n)
    pos = np.column_stack((rng.uniform(0, 0.03, n), rng.uniform(0, 0.03, n), np.linspace(0.005, 0.08, n)))
    g = scene(pos, diameter, [True] * n, length=0.03, height=0.09)
    p = physics(dt=2e-3, capture_on_plane=True)
    for _ in range(400):
        grain_step(g, p)
    pairs = pairs_within(g.pos, 0.5 * g.diameter, np.ones(n, dtype=bool), g.head, g.nxt, g.cell,
                         g.geometry, g.dims, 0.0)
    for i, j in pairs:
        assert centre_distance(g, i, j) > 0.5 * (g.diameter[i] + g.diameter[j]) * (1 - 1e-3)
    assert np.all(g.pos[:, 2] >= 0.0)
    assert np.all(g.state == STATIC) or np.sum(g.state == MOBILE) < n



@pytest.mark.parametrize("lower", ["below", "above"])
def test_of_two_grains_met_at_the_same_instant_the_lower_index_is_the_partner(lower):
    # a grain moving along x meets two static grains placed mirror-wise about its line,
    # at the same instant to the last bit (every coordinate a multiple of 2**-10 m);
    # swapping the two swaps the cells their lists are walked in, and either way the
    # partner is the lower index (prediction.predict)
    from bedsim.engine.prediction import predict

    unit = 2.0**-10  # m
    y = 20 * unit
    offsets = (-3 * unit, 3 * unit) if lower == "below" else (3 * unit, -3 * unit)
    g = scene([(20 * unit, y + offsets[0], y), (20 * unit, y + offsets[1], y), (17 * unit, y, y)],
              [4 * unit] * 3, [False, False, True])
    g.vel[2, 0] = 1.0
    predict(g, physics(), 2, 0.0)
    assert g.ev_partner[2] == 0
    assert g.ev_time[2] == pytest.approx((3 - 7**0.5) * unit, rel=1e-9)  # contact at dx = sqrt(4**2 - 3**2) units
