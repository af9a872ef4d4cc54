"""The coupled transport step: conservation, bookkeeping, sheltering and entrainment."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bedsim.bed.arrays import carried_counts
from bedsim.config.run_models import RunConfig
from bedsim.engine.bed_checks import overlapping_pairs
from bedsim.engine.contacts import is_held
from bedsim.engine.drag import DRAG_CLIFT_GAUVIN, drag_acceleration_factor
from bedsim.engine.features import make_features
from bedsim.engine.surface_flow import make_surface_flow
from bedsim.engine.shelter import exposure_brute_force
from bedsim.engine.state import MOBILE, STATIC, counters_dict
from bedsim.engine.surface import streamwise_hold_range
from bedsim.engine.transport import run_transport_steps, mobile_momentum_x, prepare, process_changed
from bedsim.run.scene import build_scene
from tests.engine_helpers import WATER, physics, pocket_of_three, scene

pytestmark = pytest.mark.physics

WEIGHT = (2.65 - 1.0) * 9.81  # submerged weight per unit fluid mass of quartz (m/s^2)


def _scene(small_bed, shear_stress, **tables):
    config = RunConfig.model_validate(
        {"bed": {"path": str(small_bed.path)}, "flow": {"shear_stress": shear_stress}, **tables}
    )
    return build_scene(config, small_bed.arrays, small_bed.spec)


def _transported(small_bed, **tables):
    """The small bed after 0.6 s of transport at 20 Pa (tau* = 0.31), with budget tallies."""
    sc = _scene(small_bed, 20.0, **tables)
    g, p, f = sc.grains, sc.physics, sc.flow
    start_momentum = mobile_momentum_x(g, p)
    tallies = g.momentum.copy()
    run_transport_steps(g, p, f, 300)
    return sc, start_momentum, tallies


@pytest.fixture(scope="module")
def transported(small_bed):
    """``_transported`` under the defaults (newton collisions)."""
    return _transported(small_bed)


@pytest.fixture(scope="module", params=["newton", "heald2004"])
def transported_by_model(request, small_bed, transported):
    """``_transported`` under each collision model (newton: the defaults' run, shared)."""
    if request.param == "newton":
        return request.param, *transported
    return request.param, *_transported(small_bed, collisions={"model": request.param})


def test_without_flow_nothing_is_entrained_and_the_layer_stays_at_its_root(small_bed):
    sc = _scene(small_bed, 1e-6)
    g, p, f = sc.grains, sc.physics, sc.flow
    before = g.pos.copy()
    run_transport_steps(g, p, f, 200)
    counts = counters_dict(g)
    assert counts["entrainments_drag"] == counts["entrainments_impact"] == 0
    assert g.n_mobile[0] == 0 and np.array_equal(g.pos, before)
    assert g.layer_velocity[0] == pytest.approx(sc.equilibrium_layer_velocity, rel=1e-9)


def test_grains_are_conserved_and_the_bookkeeping_stays_exact(transported_by_model, small_bed):
    _, sc, _, _ = transported_by_model
    g = sc.grains
    n = small_bed.arrays.n_grains
    counts = counters_dict(g)
    assert counts["entrainments_drag"] + counts["entrainments_impact"] > 0  # something moved
    assert g.in_play.all() and np.all(np.isfinite(g.pos)) and np.all(np.isfinite(g.vel))
    listed = g.mobile[: g.n_mobile[0]]
    assert np.unique(listed).size == listed.size
    assert set(listed.tolist()) == set(np.flatnonzero(g.state == MOBILE).tolist())
    assert np.count_nonzero(g.state == STATIC) + listed.size == n
    assert np.all(g.supports[g.state == MOBILE] == -1)
    held = g.supports[g.state == STATIC]
    listed_supports = held[held >= 0]
    assert np.all(g.state[listed_supports] == STATIC), "a static grain leans on a grain that left the bed"
    assert np.array_equal(g.n_carried, carried_counts(g.supports, g.pos[:, 2]).astype(np.int32))
    assert np.all(g.pos[:, 2] >= -1e-12)
    pairs, overlap = overlapping_pairs(g.pos, g.diameter, g.geometry[3], g.geometry[4])
    smaller = np.minimum(g.diameter[pairs[:, 0]], g.diameter[pairs[:, 1]])
    assert np.all(overlap <= 1e-3 * smaller)


def test_the_streamwise_momentum_budget_closes_to_round_off(transported_by_model):
    model, sc, start_momentum, tallies = transported_by_model
    g, p = sc.grains, sc.physics
    supply, bed, pairs, deposition, halts = g.momentum - tallies
    change = mobile_momentum_x(g, p) - start_momentum
    assert supply > 0.0
    assert abs(supply - (bed + pairs + deposition + halts) - change) <= 1e-12 * supply
    assert bed > 0.0 and deposition != 0.0, "the bed takes momentum and grains come to rest"
    assert counters_dict(g)["grain_collisions"] > 0, "moving grains met"
    if model == "newton":
        assert abs(pairs) <= 1e-12 * supply, "momentum-conserving collisions lose nothing"
    else:
        assert pairs > 1e-3 * supply, "eq. 2.2 as printed removes part of each pair's momentum"


def test_incremental_exposure_equals_the_all_pairs_product(transported):
    sc, _, _ = transported
    g, f = sc.grains, sc.flow
    exact = exposure_brute_force(g.pos, g.diameter, g.geometry[3], g.geometry[4], f.shelter_length)
    feel = f.in_surface | (g.state == MOBILE)
    assert feel.sum() > 20
    np.testing.assert_allclose(g.exposure[feel], exact[feel], rtol=0, atol=1e-12)


def test_exposure_raised_to_the_grain_tops_equals_its_all_pairs_product(small_bed):
    sc = _scene(small_bed, 20.0, shelter={"exposure_height": 1.0})
    g, p, f = sc.grains, sc.physics, sc.flow
    run_transport_steps(g, p, f, 100)
    exact = exposure_brute_force(g.pos, g.diameter, g.geometry[3], g.geometry[4], f.shelter_length, 1.0)
    centre = exposure_brute_force(g.pos, g.diameter, g.geometry[3], g.geometry[4], f.shelter_length)
    feel = f.in_surface | (g.state == MOBILE)
    assert feel.sum() > 20 and np.count_nonzero(g.state == MOBILE) > 0
    np.testing.assert_allclose(g.exposure[feel], exact[feel], rtol=0, atol=1e-12)
    assert np.any(np.abs(exact[feel] - centre[feel]) > 1e-3), "the raised point sees other wakes"


def test_surface_list_holds_exactly_the_grains_nothing_rests_on_or_lies_over(transported):
    sc, _, _ = transported
    g, f = sc.grains, sc.flow
    # grains entrained in a step are booked at the start of the next (process_changed):
    # book those of the last step, so that the list is checked as every step sees it
    process_changed(g, sc.physics, f)
    lx, ly = g.geometry[3], g.geometry[4]
    static = np.flatnonzero(g.state == STATIC)
    expected = np.zeros(g.state.size, dtype=bool)
    for i in static[g.n_carried[static] == 0]:
        dx = (g.pos[static, 0] - g.pos[i, 0] + 0.5 * lx) % lx - 0.5 * lx
        dy = (g.pos[static, 1] - g.pos[i, 1] + 0.5 * ly) % ly - 0.5 * ly
        above = g.pos[static, 2] > g.pos[i, 2] + 0.5 * g.diameter[i]
        over = above & (dx * dx + dy * dy < (0.5 * g.diameter[static]) ** 2)
        expected[i] = not over.any()
    assert np.array_equal(f.in_surface, expected)
    assert f.n_surface[0] == expected.sum()


def _pocket_normals(tilt, count=3):
    """Unit normals from ``count`` supports to a grain, each tilted ``tilt`` (rad) from vertical."""
    normals = np.zeros((16, 3))
    for k in range(count):
        a = 2 * math.pi * k / count
        normals[k] = (math.sin(tilt) * math.cos(a), math.sin(tilt) * math.sin(a), math.cos(tilt))
    return normals


def test_hold_range_ends_are_where_the_hold_test_flips():
    chosen = np.empty(3, dtype=np.int64)
    for tilt in (0.3, 0.5, 0.7):
        normals = _pocket_normals(tilt)
        lo, hi = streamwise_hold_range(normals, 3, WEIGHT, 1e-7)
        assert lo == 0.0 and 0.0 < hi < np.inf
        assert is_held(normals, 3, np.array([0.999 * hi, 0.0, -WEIGHT]), 1e-9, chosen)
        assert not is_held(normals, 3, np.array([1.001 * hi, 0.0, -WEIGHT]), 1e-9, chosen)


def test_a_deeper_pocket_needs_more_drag_to_entrain():
    limits = [streamwise_hold_range(_pocket_normals(t), 3, WEIGHT, 1e-7)[1] for t in (0.2, 0.4, 0.6, 0.8)]
    assert np.all(np.diff(limits) > 0)


def test_a_grain_leaning_downstream_is_held_only_within_a_band_of_push():
    # two contacts in the x-z plane, both downstream of the grain (normals point upstream-up):
    # the push must press the grain onto them, between W tan(a) and W tan(b)
    a, b = 0.3, 0.6
    normals = np.zeros((16, 3))
    normals[0] = (-math.sin(a), 0.0, math.cos(a))
    normals[1] = (-math.sin(b), 0.0, math.cos(b))
    lo, hi = streamwise_hold_range(normals, 2, WEIGHT, 1e-7)
    assert lo == pytest.approx(WEIGHT * math.tan(a), rel=1e-12)
    assert hi == pytest.approx(WEIGHT * math.tan(b), rel=1e-12)
    # a contact straight downstream at the grain's height: no push can move it
    normals[2] = (-1.0, 0.0, 0.0)
    assert streamwise_hold_range(normals, 3, WEIGHT, 1e-7)[1] == np.inf


def _critical_velocity(limit, d):
    """Fluid speed (m/s) whose drag per unit fluid mass on a grain at rest is ``limit``."""
    lo, hi = 0.0, 10.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        push = drag_acceleration_factor(mid, d, WATER["viscosity"], DRAG_CLIFT_GAUVIN) * mid
        lo, hi = (mid, hi) if push < limit else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("factor, entrained", [(0.99, False), (1.01, True)])
def test_drag_entrains_a_grain_exactly_beyond_its_hold_range(factor, entrained):
    d = 0.004
    base, rest_height, supports = pocket_of_three(d)
    supports[3] = (0, 1, 2)
    g = scene(base + [(0.02, 0.02, rest_height)], [d] * 4, [False] * 4, supports=supports)
    p = physics(dt=1e-3)
    f = make_surface_flow(4, applied_stress=0.0, fluid_density=1000.0, area=0.04**2, thickness_floor=d,
                  shelter_length=0.0, d_max=d, entrainable=[False, False, False, True],
                  features=make_features(coupled_flow=False))  # U_s stays where it is set
    prepare(g, p, f)
    assert f.n_surface[0] == 1 and f.surface[0] == 3
    hi = f.hold_upper[3]
    normals = np.zeros((16, 3))
    normals[:3] = (0.02, 0.02, rest_height) - np.asarray(base)
    normals[:3] /= np.linalg.norm(normals[:3], axis=1)[:, None]
    assert hi == pytest.approx(streamwise_hold_range(normals, 3, WEIGHT, 1e-7)[1], rel=1e-12)
    g.layer_velocity[0] = factor * _critical_velocity(hi, d)
    run_transport_steps(g, p, f, 1)
    assert (counters_dict(g)["entrainments_drag"] == 1) == entrained
    assert bool(g.state[3] == MOBILE) == entrained


@pytest.mark.parametrize("scales_drag", [False, True])
@pytest.mark.parametrize("factor, entrained", [(0.99, False), (1.01, True)])
def test_a_sheltered_grain_is_entrained_where_its_reading_of_the_exposure_puts_the_drag(
        scales_drag, factor, entrained):
    """E = 0.5 on the pocket grain: the hold limit is reached at U_s = u_c / E when E scales
    the velocity, and where E times the drag at U_s reaches it when E scales the drag."""
    d, exposure = 0.004, 0.5
    base, rest_height, supports = pocket_of_three(d)
    supports[3] = (0, 1, 2)
    g = scene(base + [(0.02, 0.02, rest_height)], [d] * 4, [False] * 4, supports=supports)
    p = physics(dt=1e-3, exposure_scales_drag=scales_drag)
    f = make_surface_flow(4, applied_stress=0.0, fluid_density=1000.0, area=0.04**2, thickness_floor=d,
                  shelter_length=0.0, d_max=d, entrainable=[False, False, False, True],
                  features=make_features(coupled_flow=False))
    prepare(g, p, f)
    g.exposure[3] = exposure  # nothing comes or goes, so nothing recomputes it
    hi = f.hold_upper[3]
    critical = _critical_velocity(hi / exposure, d) if scales_drag else _critical_velocity(hi, d) / exposure
    g.layer_velocity[0] = factor * critical
    run_transport_steps(g, p, f, 1)
    assert (counters_dict(g)["entrainments_drag"] == 1) == entrained
    assert g.exposure[3] == exposure


@pytest.fixture(scope="module")
def transported_drag(small_bed):
    """``_transported`` with the exposure scaling the drag (shelter.exposure_scales = "drag")."""
    return _transported(small_bed, shelter={"exposure_scales": "drag"})


def test_with_the_exposure_scaling_the_drag_the_momentum_budget_closes_to_round_off(transported_drag):
    sc, start_momentum, tallies = transported_drag
    g, p = sc.grains, sc.physics
    assert p.exposure_scales_drag
    supply, bed, pairs, deposition, halts = g.momentum - tallies
    change = mobile_momentum_x(g, p) - start_momentum
    assert supply > 0.0 and counters_dict(g)["entrainments_drag"] > 0
    assert abs(supply - (bed + pairs + deposition + halts) - change) <= 1e-12 * supply
    assert abs(pairs) <= 1e-12 * supply


def test_with_the_exposure_scaling_the_drag_the_run_starts_where_the_static_bed_bears_tau0(small_bed):
    """The start U_s is the static-bed root of the reading: E x drag at U_s summed over
    the surface is tau_0 A, and it lies below the default reading's root (E^2 against E)."""
    from bedsim.engine.layer import static_bed_drag

    velocity = _scene(small_bed, 20.0)
    drag = _scene(small_bed, 20.0, shelter={"exposure_scales": "drag"})
    f, g = drag.flow, drag.grains
    surface = f.surface[: f.n_surface[0]]
    total, _ = static_bed_drag(g.diameter[surface], g.exposure[surface], drag.equilibrium_layer_velocity,
                               1000.0, WATER["viscosity"], DRAG_CLIFT_GAUVIN, True)
    assert total / f.area == pytest.approx(20.0, rel=1e-10)
    assert drag.equilibrium_layer_velocity < velocity.equilibrium_layer_velocity
    assert g.layer_velocity[0] == drag.equilibrium_layer_velocity


def test_the_exposure_scaling_the_velocity_when_asked_is_the_default_bit_for_bit(small_bed):
    runs = [_scene(small_bed, 20.0), _scene(small_bed, 20.0, shelter={"exposure_scales": "velocity"})]
    for sc in runs:
        run_transport_steps(sc.grains, sc.physics, sc.flow, 60)
    a, b = (sc.grains for sc in runs)
    assert a.n_mobile[0] > 0
    for name in ("pos", "vel", "state", "exposure", "layer_velocity", "momentum", "counters"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def _deposition_push(scales_drag, exposure=0.3, u_s=0.7, d=0.004):
    """The streamwise push the deposition test (``deposition.hold_force``) sees on a grain at
    rest, and the one the reading gives (``drag.resting_drag_push``) (m/s^2)."""
    from bedsim.engine.drag import resting_drag_push
    from bedsim.engine.deposition import hold_force

    g = scene([(0.02, 0.02, 0.01)], [d], [True])
    p = physics(exposure_scales_drag=scales_drag)
    g.exposure[0] = exposure
    g.layer_velocity[0] = u_s
    out = np.empty(3)
    hold_force(g, p, 0, out)
    return out[0], resting_drag_push(exposure, u_s, d, p.viscosity, p.drag_law, scales_drag)


def test_the_deposition_test_feels_the_drag_of_the_default_reading():
    seen, wanted = _deposition_push(False)
    assert seen == wanted


def test_the_deposition_test_feels_the_drag_of_the_drag_reading():
    seen, wanted = _deposition_push(True)
    assert seen == pytest.approx(wanted, rel=1e-14)
