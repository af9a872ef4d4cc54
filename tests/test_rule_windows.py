"""The jam rule counts in rule windows of about REST_TIME (2 ms), so that it acts the
same in time at every step and a smaller step does not jam grains sooner; a resting
contact costs no event at any step, so the cap on one step's events never halts it."""

import pytest

from bedsim.engine.contacts import MODEL_HEALD2004
from bedsim.engine.drag import DRAG_CLIFT_GAUVIN
from bedsim.engine.jam import STUCK_WINDOWS
from bedsim.engine.state import REST_TIME, counters_dict, make_physics
from bedsim.engine.step import grain_step

from engine_helpers import physics, scene

pytestmark = pytest.mark.physics

JAM_TIME = STUCK_WINDOWS * REST_TIME
"""Time a group must stay stuck before the jam rule brings it to rest (s): 1 s."""


@pytest.mark.parametrize(("dt", "windows"), [(5e-3, 1), (2e-3, 1), (1e-3, 2), (5e-4, 4), (1.25e-4, 16),
                                             (3e-4, 7)])
def test_a_rule_window_is_the_whole_number_of_steps_nearest_the_rest_time(dt, windows):
    assert physics(dt=dt, rest_time=REST_TIME).window_steps == windows


def test_without_a_rest_time_a_window_is_one_step():
    # settling and the single-grain ladders keep their own step's rules
    assert physics(dt=5e-4).window_steps == 1


def _grain_sliding_on_the_plane(layer_velocity=0.3):
    """A 4 mm grain resting on the plane z = 0 under a flow of ``layer_velocity`` (m/s):
    the plane cannot hold it against the drag, and every step's half-kick of weight
    presses it onto the plane again."""
    g = scene([(0.02, 0.02, 0.0)], [0.004], [True])
    g.layer_velocity[0] = layer_velocity
    return g


def _still_grain(dt):
    """A 4 mm grain in open water, barely heavier than it (s - 1 = 1e-9): it sinks about
    1e-11 m in a rule window, far below STUCK_MOTION d (4e-7 m), and touches nothing
    that could hold it, so it is stuck in every window and only the jam rule can bring
    it to rest. Returns the grains and the engine parameters at step ``dt``."""
    g = scene([(0.02, 0.02, 0.02)], [0.004], [True])
    p = make_physics(time_step=dt, restitution=0.5, collision_model=MODEL_HEALD2004, drag_law=DRAG_CLIFT_GAUVIN,
                     grain_density=1000.000001, fluid_density=1000.0, viscosity=1e-6, rest_time=REST_TIME)
    return g, p


@pytest.mark.parametrize("dt", [2e-3, 1e-3, 5e-4])
def test_a_stuck_grain_is_jammed_after_the_same_time_at_every_step(dt):
    # counted in steps, it would come to rest after 0.25 s at 0.5 ms
    g, p = _still_grain(dt)
    steps = 0
    while g.n_mobile[0] and steps * dt < 2.0 * JAM_TIME:
        grain_step(g, p)
        steps += 1
    assert counters_dict(g)["jammed_deposits"] == 1
    assert steps * dt == pytest.approx(JAM_TIME, abs=1e-9)


@pytest.mark.parametrize("dt", [2e-3, 5e-4])
def test_a_stuck_grain_counts_one_a_window_not_a_step(dt):
    g, p = _still_grain(dt)
    windows = 50
    for _ in range(windows * p.window_steps):
        grain_step(g, p)
    assert g.stuck[0] == windows


@pytest.mark.parametrize("dt", [2e-3, 5e-4, 1.25e-4])
def test_a_resting_contact_costs_no_event_at_any_step(dt):
    # the plane's contact is solved before each drift (engine.enduring), one contact a
    # step: no event, so a cap of no event at all never halts the sliding grain
    g = _grain_sliding_on_the_plane()
    p = physics(dt=dt, rest_time=REST_TIME, max_events=0)
    steps = round(0.05 / dt)
    for _ in range(steps):
        grain_step(g, p)
    counts = counters_dict(g)
    assert counts["enduring_contacts"] == steps
    assert counts["plane_collisions"] == counts["event_cap_hits"] == 0
    assert g.pos[0, 2] == 0.0 and g.vel[0, 0] > 0.05  # on the plane, carried by the flow
