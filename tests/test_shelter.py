"""Sheltering geometry (docs/model.md: sheltering and exposure, paper eq. 2.5) and the cell-grid evaluation."""

import numpy as np
import pytest

from bedsim.engine.surface_flow import make_surface_flow
from bedsim.engine.shelter import exposure_at, exposure_brute_force, mark_wake

from engine_helpers import scene

pytestmark = pytest.mark.physics
D = 0.004
ELL = 8.0
WAKE = ELL * D


def exposures(positions, diameters, length=0.2):
    g = scene(positions, diameters, [False] * len(diameters), length=length, height=0.02)
    e = np.array([exposure_at(g.pos, g.diameter, g.in_play, g.head, g.nxt, g.cell, g.geometry, g.dims, i,
                              ELL, max(diameters), 0.0, False, g.in_play, g.state)
                  for i in range(len(diameters))])
    return e, g


def test_a_grain_on_the_axis_at_distance_xi_gets_xi_over_l():
    for xi in (0.1 * WAKE, 0.5 * WAKE, 0.9 * WAKE):
        e, _ = exposures([(0.05, 0.1, 0.01), (0.05 + xi, 0.1, 0.01)], [D, D])
        assert e[1] == pytest.approx(xi / WAKE)
        assert e[0] == 1.0  # nothing upstream of the first
    e, _ = exposures([(0.05, 0.1, 0.01), (0.05 + 1.01 * WAKE, 0.1, 0.01)], [D, D])
    assert e[1] == 1.0  # beyond the apex


def test_two_wakes_in_a_row_multiply():
    e, _ = exposures([(0.05, 0.1, 0.01), (0.05 + 0.25 * WAKE, 0.1, 0.01), (0.05 + 0.5 * WAKE, 0.1, 0.01)], [D] * 3)
    assert e[2] == pytest.approx(0.5 * 0.25)


def test_beside_the_cone_the_flow_is_unscaled():
    xi = 0.5 * WAKE
    radius_there = 0.5 * D * (1 - 0.5)
    e, _ = exposures([(0.05, 0.1, 0.01), (0.05 + xi, 0.1 + 1.01 * radius_there, 0.01)], [D, D])
    assert e[1] == 1.0
    e, _ = exposures([(0.05, 0.1, 0.01), (0.05 + xi, 0.1, 0.01 + 0.99 * radius_there)], [D, D])
    assert e[1] == pytest.approx(0.5)


def test_wakes_reach_across_the_periodic_seam():
    length = 0.1
    xi = 0.5 * WAKE
    e, _ = exposures([(length - 0.25 * xi, 0.05, 0.01), (0.75 * xi, 0.05, 0.01)], [D, D], length=length)
    assert e[1] == pytest.approx(0.5)
    e, _ = exposures([(length - 0.25 * xi, length - 0.0004, 0.01), (0.75 * xi, 0.0004, 0.01)], [D, D], length=length)
    assert e[1] == pytest.approx(0.5)  # and across the y seam, 0.8 mm off axis (cone radius 1 mm)


def test_a_wake_longer_than_the_box_shelters_each_grain_once():
    # a 16 mm box under 8 d wakes of 4 mm grains, 32 mm long. A's wake reaches B
    # (xi = 4 mm), and through the seam B again (20 mm) and A's own place (16 mm); it is
    # cut at one period, so B is sheltered once and A not by itself. A lies 12 mm
    # behind B, inside B's wake.
    length = 0.5 * WAKE
    xi = 0.125 * WAKE
    e, _ = exposures([(0.004, 0.008, 0.01), (0.004 + xi, 0.008, 0.01)], [D, D], length=length)
    assert e[1] == pytest.approx(xi / WAKE)  # not also (xi + length) / WAKE
    assert e[0] == pytest.approx((length - xi) / WAKE)  # not also length / WAKE, from itself


@pytest.mark.parametrize("shelter_length", [0.0, 4.0, 8.0, 16.0, 32.0])
def test_cell_grid_exposure_equals_the_all_pairs_product(shelter_length):
    rng = np.random.default_rng(2)
    n, length = 700, 0.06
    d = rng.uniform(0.002, 0.008, n)
    pos = np.column_stack((rng.uniform(0, length, n), rng.uniform(0, length, n), rng.uniform(0, 0.02, n)))
    g = scene(pos, d, [False] * n, length=length, height=0.03)
    got = np.array([exposure_at(g.pos, g.diameter, g.in_play, g.head, g.nxt, g.cell, g.geometry, g.dims, i,
                                shelter_length, d.max(), 0.0, False, g.in_play, g.state) for i in range(n)])
    want = exposure_brute_force(g.pos, g.diameter, length, length, shelter_length)
    assert got == pytest.approx(want, rel=1e-12, abs=1e-15)
    if shelter_length > 0:
        assert (want < 1).mean() > 0.05


@pytest.mark.parametrize("height", [0.0, 1.0])
def test_a_grain_s_wake_marks_every_surface_exposure_it_changes(height):
    # the run's own marking (shelter.mark_wake), every grain taken as a surface grain
    rng = np.random.default_rng(4)
    n, length = 500, 0.06
    d = rng.uniform(0.002, 0.008, n)
    pos = np.column_stack((rng.uniform(0, length, n), rng.uniform(0, length, n), rng.uniform(0, 0.02, n)))
    g = scene(pos, d, [False] * n, length=length, height=0.03)
    f = make_surface_flow(n, applied_stress=0.0, fluid_density=1000.0, area=length**2, thickness_floor=0.004,
                  shelter_length=ELL, d_max=d.max(), entrainable=np.ones(n, dtype=bool), exposure_height=height)
    f.in_surface[:] = True
    before = exposure_brute_force(g.pos, g.diameter, length, length, ELL, height)
    mark_wake(g, f, 0)
    after = exposure_brute_force(g.pos[1:], g.diameter[1:], length, length, ELL, height)  # grain 0 gone
    changed = np.flatnonzero(np.abs(after - before[1:]) > 0) + 1
    assert changed.size > 0 and f.exposure_dirty[changed].all()
    assert f.n_wake[0] == np.count_nonzero(f.wake_listed), "each marked grain listed once"


def test_with_exposed_casters_only_moving_and_surface_grains_shelter():
    # three grains in a row along the flow: the middle one buried (not a surface grain,
    # static) shelters the last only when every grain casts a wake
    positions = [(0.05, 0.1, 0.01), (0.05 + 0.25 * WAKE, 0.1, 0.01), (0.05 + 0.5 * WAKE, 0.1, 0.01)]
    g = scene(positions, [D, D, D], [False] * 3, length=0.2, height=0.02)
    in_surface = np.array([True, False, True])
    every, exposed = (exposure_at(g.pos, g.diameter, g.in_play, g.head, g.nxt, g.cell, g.geometry, g.dims, 2,
                                  ELL, D, 0.0, only, in_surface, g.state) for only in (False, True))
    assert every == pytest.approx(0.25 * 0.5)  # sheltered by both
    assert exposed == pytest.approx(0.5)  # by the surface grain only
    want = exposure_brute_force(g.pos, g.diameter, 0.2, 0.2, ELL, casters=in_surface)
    assert exposed == pytest.approx(want[2])


@pytest.mark.parametrize("casters", [None, "exposed"])
def test_a_run_keeps_every_exposure_that_feels_the_flow_up_to_date(small_bed, casters):
    # after steps of transport, the exposure of every moving and static surface grain is
    # the all-pairs product over the grains that cast wakes now: no change was missed
    from bedsim.config.run_models import RunConfig
    from bedsim.engine.state import MOBILE
    from bedsim.engine.transport import run_transport_steps
    from bedsim.run.scene import build_scene

    config = RunConfig.model_validate({"bed": {"path": str(small_bed.path)}, "flow": {"shear_stress": 20.0},
                                       "shelter": {"casters": casters}})
    sc = build_scene(config, small_bed.arrays, small_bed.spec)
    g, f = sc.grains, sc.flow
    run_transport_steps(g, sc.physics, f, 150)
    mobile = g.state == MOBILE
    feel = (f.in_surface | mobile) & g.in_play
    assert mobile.sum() > 0
    lx, ly = g.geometry[3], g.geometry[4]
    want = exposure_brute_force(g.pos, g.diameter, lx, ly, config.shelter.length,
                                casters=None if casters is None else feel)
    assert g.exposure[feel] == pytest.approx(want[feel], rel=1e-12, abs=1e-15)
    if casters == "exposed":
        every = exposure_brute_force(g.pos, g.diameter, lx, ly, config.shelter.length)
        assert np.any(every[feel] < want[feel])  # buried grains did shelter some
