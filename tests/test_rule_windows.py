"""The jam rule counts in rule windows of about REST_TIME (2 ms), so that it acts the
same in time at every step and a smaller step does not jam grains sooner; the halt
after too many events stays a bound on one step's work."""

import pytest

from bedsim.engine.drift import STUCK_WINDOWS
from bedsim.engine.state import REST_TIME, counters_dict
from bedsim.engine.step import step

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
    presses it onto the plane again (one contact event per step)."""
    g = scene([(0.02, 0.02, 0.0)], [0.004], [True])
    g.layer_velocity[0] = layer_velocity
    return g


@pytest.mark.parametrize("dt", [2e-3, 1e-3, 5e-4])
def test_a_stuck_grain_is_jammed_after_the_same_time_at_every_step(dt):
    # max_events = 0 halts the grain at its every contact, so it is stuck in every
    # window and never held: only the jam rule brings it to rest, after STUCK_WINDOWS
    # windows. Counted in steps, it would come to rest after 0.25 s at 0.5 ms.
    g = _grain_sliding_on_the_plane()
    p = physics(dt=dt, rest_time=REST_TIME, max_events=0)
    steps = 0
    while g.n_mobile[0] and steps * dt < 2.0 * JAM_TIME:
        step(g, p)
        steps += 1
    counts = counters_dict(g)
    assert counts["jammed_deposits"] == 1 and counts["event_cap_hits"] >= steps
    assert steps * dt == pytest.approx(JAM_TIME, abs=1e-9)


@pytest.mark.parametrize("dt", [2e-3, 5e-4, 1.25e-4])
def test_a_resting_contact_each_step_is_never_halted_at_any_step(dt):
    # a grain on the plane has a contact every step, so its events in 2 ms grow as
    # 1/dt (16 at 0.125 ms); the cap counts per step, and a cap of 3 never halts it
    g = _grain_sliding_on_the_plane()
    p = physics(dt=dt, rest_time=REST_TIME, max_events=3)
    for _ in range(round(0.05 / dt)):
        step(g, p)
    counts = counters_dict(g)
    assert counts["plane_collisions"] >= round(0.05 / dt)
    assert counts["event_cap_hits"] == 0


@pytest.mark.parametrize("dt", [2e-3, 5e-4])
def test_a_halted_grain_is_stuck_for_one_count_a_window_not_a_step(dt):
    # halted at its every contact (max_events = 0), the grain's stuck count grows by one
    # a window (2 ms) at every step
    g = _grain_sliding_on_the_plane()
    p = physics(dt=dt, rest_time=REST_TIME, max_events=0)
    windows = 50
    for _ in range(windows * p.window_steps):
        step(g, p)
    assert g.stuck[0] == windows
