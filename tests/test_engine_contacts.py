"""Collision rules (eqs. 2.2, 2.3), plastic contacts and the frictionless hold test."""

import numpy as np
import pytest

from bedsim.engine.contacts import (
    MODEL_HEALD2004,
    MODEL_NEWTON,
    collide_mobile_pair,
    collide_with_static,
    is_held,
    project_to_contacts,
)

pytestmark = pytest.mark.physics


@pytest.fixture
def rng(request):
    """A generator of the test's own, seeded from its name: the same draws whichever
    tests run and however the processes share them."""
    return np.random.default_rng(list(request.node.name.encode()))


def random_unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def kinetic(ma, ua, mb, ub):
    return 0.5 * ma * ua @ ua + 0.5 * mb * ub @ ub


def test_heald2004_matches_printed_equations():
    # head-on along x: A (1 kg, 2 m/s) on B (3 kg, -1 m/s), Rn = 0.5
    ua, ub, n = np.array([2.0, 0.5, 0.0]), np.array([-1.0, 0.0, 0.3]), np.array([1.0, 0.0, 0.0])
    collide_mobile_pair(ua, ub, 1.0, 3.0, n, 0.5, MODEL_HEALD2004, False)
    uaf = ((1 - 3) * 2.0 + 2 * 3 * -1.0) / 4  # = -2.5
    ubf = ((3 - 1) * -1.0 + 2 * 1 * 2.0) / 4  # = 0.5
    assert ua == pytest.approx([0.5 * uaf, 0.5, 0.0])
    assert ub == pytest.approx([0.5 * ubf, 0.0, 0.3])


@pytest.mark.parametrize("model", [MODEL_HEALD2004, MODEL_NEWTON])
def test_pair_collisions_never_gain_energy_and_newton_conserves_momentum(model, rng):
    for _ in range(2000):
        ma, mb = rng.uniform(0.1, 10.0, size=2)
        ua, ub = rng.normal(size=3), rng.normal(size=3)
        n = random_unit(rng)
        rn = rng.uniform(0.0, 1.0)
        before_e = kinetic(ma, ua, mb, ub)
        before_p = ma * ua + mb * ub
        ta, tb = ua - (ua @ n) * n, ub - (ub @ n) * n
        collide_mobile_pair(ua, ub, ma, mb, n, rn, model, False)
        assert kinetic(ma, ua, mb, ub) <= before_e * (1 + 1e-12)
        assert ua - (ua @ n) * n == pytest.approx(ta, abs=1e-12)  # frictionless
        assert ub - (ub @ n) * n == pytest.approx(tb, abs=1e-12)
        if model == MODEL_NEWTON:
            assert ma * ua + mb * ub == pytest.approx(before_p, abs=1e-12)


def test_heald2004_elastic_limit_conserves_energy_and_loses_momentum_for_rn_below_one():
    ua, ub, n = np.array([1.0, 0, 0]), np.array([0.0, 0, 0]), np.array([1.0, 0, 0])
    collide_mobile_pair(ua, ub, 1.0, 1.0, n, 1.0, MODEL_HEALD2004, False)
    assert ua == pytest.approx([0, 0, 0]) and ub == pytest.approx([1, 0, 0])
    ua, ub = np.array([1.0, 0, 0]), np.array([0.0, 0, 0])
    collide_mobile_pair(ua, ub, 1.0, 1.0, n, 0.5, MODEL_HEALD2004, False)
    assert ua[0] + ub[0] == pytest.approx(0.5)  # lab-frame momentum lost, as the paper says


def test_plastic_pair_removes_relative_normal_velocity_conserving_momentum(rng):
    ua, ub, n = np.array([0.3, 0.1, -0.2]), np.array([-0.1, 0.0, 0.05]), random_unit(rng)
    p0 = 2.0 * ua + 5.0 * ub
    collide_mobile_pair(ua, ub, 2.0, 5.0, n, 0.5, MODEL_HEALD2004, True)
    assert (ua - ub) @ n == pytest.approx(0.0, abs=1e-15)
    assert 2.0 * ua + 5.0 * ub == pytest.approx(p0)


def test_static_rebound_is_equation_2_3(rng):
    for _ in range(500):
        u, n, rn = rng.normal(size=3), random_unit(rng), rng.uniform()
        un = u @ n
        v = u.copy()
        collide_with_static(v, n, rn)
        assert v @ n == pytest.approx(-rn * un)
        assert v - (v @ n) * n == pytest.approx(u - un * n)
        assert v @ v <= u @ u * (1 + 1e-12)


def pocket_normals():
    return np.array([[0.5 * np.cos(a), 0.5 * np.sin(a), np.sqrt(0.75)] for a in (0.0, 2.1, 4.2)])


def test_hold_test_pocket_two_supports_and_plane():
    chosen = np.empty(3, dtype=np.int64)
    weight = np.array([0.0, 0.0, -1.0])
    assert is_held(pocket_normals(), 3, weight, 1e-9, chosen) and sorted(chosen) == [0, 1, 2]
    assert not is_held(pocket_normals(), 2, weight, 1e-9, chosen)
    assert is_held(np.array([[0.0, 0.0, 1.0]]), 1, weight, 1e-9, chosen)
    # a strong enough streamwise drag tips the grain out of the pocket
    assert not is_held(pocket_normals(), 3, np.array([5.0, 0.0, -1.0]), 1e-9, chosen)


def test_hold_needs_more_force_to_tip_a_deeper_pocket():
    chosen = np.empty(3, dtype=np.int64)

    def tipping_drag(depth_angle):
        normals = np.array([[np.sin(depth_angle) * np.cos(a), np.sin(depth_angle) * np.sin(a),
                             np.cos(depth_angle)] for a in (np.pi, np.pi / 3, -np.pi / 3)])
        lo, hi = 0.0, 100.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            held = is_held(normals, 3, np.array([mid, 0.0, -1.0]), 1e-9, chosen)
            lo, hi = (mid, hi) if held else (lo, mid)
        return lo

    # tan of the pivot angle: shallow pocket tips at a smaller drag/weight ratio
    assert tipping_drag(0.3) < tipping_drag(0.6) < tipping_drag(0.9)


def test_projection_is_the_nearest_non_approaching_velocity(rng):
    normals = pocket_normals()
    for _ in range(300):
        u = rng.normal(size=3)
        v = u.copy()
        project_to_contacts(v, normals, 3)
        assert np.all(normals @ v >= -1e-12)
        # no feasible velocity is closer (sampled)
        for _ in range(50):
            w = v + 0.05 * rng.normal(size=3)
            if np.all(normals @ w >= 0):
                assert np.linalg.norm(w - u) >= np.linalg.norm(v - u) - 1e-12
    v = np.array([0.0, 0.0, -1.0])
    assert project_to_contacts(v, normals, 3) == pytest.approx(0.0, abs=1e-12)


def test_impact_dislodges_a_grain_only_when_hit_out_of_its_pocket_hard_enough():
    from bedsim.engine.contacts import impact_on_static

    supports = pocket_normals()  # B sits in a pocket: supports below it
    ub = np.zeros(3)
    # a hard, rising blow (A below-upstream of B, moving up and downstream): B leaves
    n = np.array([0.6, 0.0, 0.8])
    ua = np.array([1.0, 0.0, 0.8])
    momentum = 1.0 * ua
    assert impact_on_static(ua, 1.0, 1.0, n, 0.5, MODEL_NEWTON, supports, 3, 0.05, ub)
    assert ub @ n > 0.05 and np.all(supports @ ub >= 0.0)
    assert ua + ub == pytest.approx(momentum)  # the newton finite-mass rule conserves momentum
    # the same blow, gentle: absorbed by the bed, A rebounds by eq. 2.3
    ua = np.array([0.01, 0.0, 0.008])
    assert not impact_on_static(ua, 1.0, 1.0, n, 0.5, MODEL_NEWTON, supports, 3, 0.05, ub)
    assert np.all(ub == 0.0) and ua @ n == pytest.approx(-0.5 * (0.01 * 0.6 + 0.008 * 0.8))
    # a hard blow from above drives B into its supports: absorbed
    n = np.array([0.0, 0.0, -1.0])
    ua = np.array([0.0, 0.0, -2.0])
    assert not impact_on_static(ua, 1.0, 1.0, n, 0.5, MODEL_HEALD2004, supports, 3, 0.05, ub)
    assert ua[2] == pytest.approx(1.0) and np.all(ub == 0.0)
