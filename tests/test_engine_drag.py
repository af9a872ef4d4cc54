"""Drag laws and the stiff-stable velocity update (docs/model.md: forces between collisions)."""

import math

import numpy as np
import pytest

from bedsim.engine.drag import (
    DRAG_CLIFT_GAUVIN,
    DRAG_SCHILLER_NAUMANN,
    DRAG_STOKES,
    clift_gauvin_cd_re,
    drag_cd_re,
    drag_coefficient,
    drag_inertia,
    kick_velocity,
    resting_drag_push,
    terminal_velocity,
)
from bedsim.engine.layer import streamwise_drag
from bedsim.engine.state import Momentum
from bedsim.engine.step import kick_all
from tests.engine_helpers import WATER, physics, scene

pytestmark = pytest.mark.physics
S, CM, NU, G = 2.65, 0.5, 1.0e-6, 9.81
BUOY = np.array([0.0, 0.0, -(S - 1) * G / (S + CM)])


def test_drag_laws_match_published_values():
    assert drag_coefficient(1.0, DRAG_STOKES) == pytest.approx(24.0)
    assert drag_coefficient(100.0, DRAG_SCHILLER_NAUMANN) == pytest.approx(0.24 * (1 + 0.15 * 100**0.687))
    assert drag_coefficient(5000.0, DRAG_SCHILLER_NAUMANN) == pytest.approx(0.44)
    # Clift & Gauvin at Re = 1e4: 24e-4 (1 + 0.15 * 559.8) = 0.20394; 1e4^-1.16 = 2.2909e-5,
    # 0.42 / (1 + 0.97363) = 0.21278; sum 0.41672
    assert drag_coefficient(1.0e4, DRAG_CLIFT_GAUVIN) == pytest.approx(0.41672, rel=1e-4)


@pytest.mark.parametrize("re", [1e-3, 0.7, 12.0, 480.0, 2.5e4, 3e5])
def test_clift_gauvin_from_its_powers_is_the_published_law(re):
    # Cd = 24/Re (1 + 0.15 Re^0.687) + 0.42 / (1 + 42500 Re^-1.16), from the two powers;
    # drag_cd_re takes them and is the same arithmetic, bit for bit
    cd_re, slope = clift_gauvin_cd_re(re, re**0.687, re**1.16)
    assert cd_re / re == pytest.approx(24.0 / re * (1.0 + 0.15 * re**0.687) + 0.42 / (1.0 + 42500.0 * re**-1.16),
                                       rel=1e-13)
    assert (cd_re, slope) == drag_cd_re(re, DRAG_CLIFT_GAUVIN)  # whose slope the next test checks


@pytest.mark.parametrize("law", [DRAG_STOKES, DRAG_SCHILLER_NAUMANN, DRAG_CLIFT_GAUVIN])
def test_derivative_of_cd_re_is_consistent(law):
    for re in (0.5, 3.0, 80.0, 700.0, 3000.0):
        h = 1e-6 * re
        numeric = (drag_cd_re(re + h, law)[0] - drag_cd_re(re - h, law)[0]) / (2 * h)
        assert drag_cd_re(re, law)[1] == pytest.approx(numeric, rel=1e-5)
        assert drag_cd_re.py_func(re, law) == pytest.approx(drag_cd_re(re, law))


@pytest.mark.parametrize("law", [DRAG_STOKES, DRAG_SCHILLER_NAUMANN, DRAG_CLIFT_GAUVIN])
@pytest.mark.parametrize("diameter", [0.0002, 0.002, 0.008])
def test_settling_reaches_the_terminal_velocity_of_its_drag_law(law, diameter):
    ws = terminal_velocity(diameter, S, NU, G, law)
    relaxation = ws / -BUOY[2]  # time scale of the approach to ws (s)
    u, uf = np.zeros(3), np.zeros(3)
    for _ in range(4000):
        kick_velocity(u, uf, 0.01 * relaxation, diameter, NU, BUOY, S + CM, law)
    assert -u[2] == pytest.approx(ws, rel=5e-3)
    assert u[0] == 0.0 and u[1] == 0.0


def test_stokes_drag_is_integrated_exactly_at_any_step():
    d = 0.0005
    k = 18.0 * NU / (d * d * (S + CM))
    g_eff = -BUOY[2]
    for h in (1e-5, 1e-3, 0.1):
        u = np.zeros(3)
        kick_velocity(u, np.zeros(3), h, d, NU, BUOY, S + CM, DRAG_STOKES)
        exact = -(g_eff / k) * (1 - math.exp(-k * h))
        assert u[2] == pytest.approx(exact, rel=1e-12)


def test_nonlinear_drag_update_is_second_order():
    d, uf = 0.004, np.array([0.8, 0.0, 0.0])

    def velocity_after(h, total=0.05):
        u = np.zeros(3)
        for _ in range(int(round(total / h))):
            kick_velocity(u, uf, h, d, NU, BUOY, S + CM, DRAG_CLIFT_GAUVIN)
        return u

    ref = velocity_after(1e-6)
    errors = [np.linalg.norm(velocity_after(h) - ref) for h in (4e-3, 2e-3, 1e-3)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert min(orders) > 1.8


def test_stiff_fine_grain_update_is_stable_and_monotone():
    d = 0.0002  # fine sand: relaxation time ~3 ms, steps of 3x and 300x that
    ws = terminal_velocity(d, S, NU, G, DRAG_CLIFT_GAUVIN)
    for h in (1e-2, 1.0):
        u = np.array([0.0, 0.0, 0.0])
        history = []
        for _ in range(50):
            kick_velocity(u, np.zeros(3), h, d, NU, BUOY, S + CM, DRAG_CLIFT_GAUVIN)
            history.append(-u[2])
        assert np.all(np.isfinite(history))
        # the first step, linearised at rest where drag is Stokes drag, may overshoot
        # towards the Stokes settling speed (bounded by it); from there the approach is
        # monotone (Newton-like on the drag curve), never oscillating
        stokes_speed = -BUOY[2] * (S + CM) * d * d / (18 * NU)
        assert max(history) <= stokes_speed
        steps = np.diff(history)
        assert np.all(steps[1:] <= 1e-15)
        assert history[-1] == pytest.approx(ws, rel=1e-6)


# the exposure scaling the drag (shelter.exposure_scales = "drag", eq. 2.1 as printed)


@pytest.mark.parametrize("law", [DRAG_STOKES, DRAG_CLIFT_GAUVIN])
@pytest.mark.parametrize("exposure", [0.2, 0.6])
def test_a_drag_scaled_by_e_settles_where_e_times_the_drag_bears_the_weight(law, exposure):
    d = 0.002
    # E Cd Re Re = (s - 1) g 4 d^3 / (3 nu^2): the terminal speed of the drag law under g / E
    ws = terminal_velocity(d, S, NU, G / exposure, law)
    assert ws > terminal_velocity(d, S, NU, G, law)
    relaxation = ws / -BUOY[2]
    u = np.zeros(3)
    for _ in range(4000):
        kick_velocity(u, np.zeros(3), 0.01 * relaxation, d, NU, BUOY, drag_inertia(S + CM, exposure), law)
    assert -u[2] == pytest.approx(ws, rel=5e-3)


def test_a_stokes_drag_scaled_by_e_is_integrated_exactly_and_vanishes_at_e_zero():
    d = 0.0005
    g_eff = -BUOY[2]
    for exposure in (0.25, 1.0):
        k = exposure * 18.0 * NU / (d * d * (S + CM))
        for h in (1e-5, 1e-3, 0.1):
            u = np.zeros(3)
            kick_velocity(u, np.zeros(3), h, d, NU, BUOY, drag_inertia(S + CM, exposure), DRAG_STOKES)
            assert u[2] == pytest.approx(-(g_eff / k) * (1 - math.exp(-k * h)), rel=1e-12)
    # fully sheltered: no drag at all, free fall in still water, streamwise speed kept
    u = np.array([0.3, 0.0, 0.0])
    kick_velocity(u, np.array([0.9, 0.0, 0.0]), 0.01, d, NU, BUOY, drag_inertia(S + CM, 0.0), DRAG_CLIFT_GAUVIN)
    assert u[0] == pytest.approx(0.3, abs=1e-15) and u[2] == pytest.approx(-g_eff * 0.01, rel=1e-15)


@pytest.mark.parametrize("scales_drag", [False, True])
def test_each_reading_of_the_exposure_drives_a_grain_towards_its_own_fluid_velocity(scales_drag):
    """Stokes drag, no weight, a grain at rest in a layer at U_s: u_x = u_f (1 - exp(-s k t))
    with (u_f, s) = (E U_s, 1) when E scales the velocity, (U_s, E) when it scales the drag.
    The kicks book the momentum they give as the supply."""
    d, exposure, u_s, h = 0.004, 0.3, 0.5, 0.7
    g = scene([(0.02, 0.02, 0.03)], [d], [True])
    p = physics(law=DRAG_STOKES, exposure_scales_drag=scales_drag)._replace(buoyancy=np.zeros(3))
    g.exposure[0] = exposure
    g.layer_velocity[0] = u_s
    kick_all(g, p, h)
    k = 18.0 * NU / (d * d * (S + CM))
    fluid, scale = (u_s, exposure) if scales_drag else (exposure * u_s, 1.0)
    assert g.vel[0, 0] == pytest.approx(fluid * (1 - math.exp(-scale * k * h)), rel=1e-12)
    assert g.momentum[Momentum.SUPPLY] == pytest.approx(p.momentum_scale * g.mass[0] * g.vel[0, 0], rel=1e-14)


@pytest.mark.parametrize("scales_drag", [False, True])
def test_the_fluid_loses_the_drag_the_kick_gives_under_either_reading(scales_drag):
    """The flow's drag on a moving grain (``streamwise_drag``, what eq. 2.4 takes from the
    layer) is the rate at which the kick gives the grain momentum, added mass included."""
    d, exposure, u_s = 0.004, 0.4, 0.8
    p = physics(exposure_scales_drag=scales_drag)
    g = scene([(0.02, 0.02, 0.03)], [d], [True])
    g.vel[0] = (0.2, 0.03, -0.1)
    g.exposure[0] = exposure
    g.layer_velocity[0] = u_s
    force, _ = streamwise_drag(d, exposure, *g.vel[0], u_s, WATER["fluid_density"], NU, DRAG_CLIFT_GAUVIN,
                               scales_drag)
    h = 1e-7
    kick_all(g, p, h)
    assert g.momentum[Momentum.SUPPLY] / h == pytest.approx(force, rel=1e-5)
    # the two readings differ: drag ~ E (U_s - u) |U_s - u| against (E U_s - u) |E U_s - u|
    other, _ = streamwise_drag(d, exposure, *g.vel[0], u_s, WATER["fluid_density"], NU, DRAG_CLIFT_GAUVIN,
                               not scales_drag)
    assert abs(other - force) > 0.1 * abs(force)


@pytest.mark.parametrize("scales_drag", [False, True])
def test_the_push_on_a_grain_at_rest_is_the_flow_s_drag_on_it_per_unit_fluid_mass(scales_drag):
    d, u_s = 0.004, 0.7
    volume = math.pi / 6.0 * d**3
    for exposure in (0.0, 0.3, 1.0):
        force, _ = streamwise_drag(d, exposure, 0.0, 0.0, 0.0, u_s, WATER["fluid_density"], NU,
                                   DRAG_CLIFT_GAUVIN, scales_drag)
        push = resting_drag_push(exposure, u_s, d, NU, DRAG_CLIFT_GAUVIN, scales_drag)
        assert push == pytest.approx(force / (WATER["fluid_density"] * volume), rel=1e-13, abs=1e-300)
    full = resting_drag_push(1.0, u_s, d, NU, DRAG_CLIFT_GAUVIN, scales_drag)
    half = resting_drag_push(0.5, u_s, d, NU, DRAG_CLIFT_GAUVIN, scales_drag)
    if scales_drag:
        assert half == pytest.approx(0.5 * full, rel=1e-14)  # drag ~ E
    else:
        assert 0.25 * full < half < 0.5 * full  # drag ~ E^2 Cd(E Re): between E^2 and E at this Re
