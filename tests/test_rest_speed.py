"""The plastic and rest speed is the model's, not the step's: the same contact has the
same outcome at every step up to 2 ms, and only a larger step raises the speed."""

import json

import pytest

from bedsim.config.run_models import RunConfig
from bedsim.engine.state import counters_dict, default_rest_speed
from bedsim.engine.step import grain_step
from bedsim.errors import ConfigError
from bedsim.run.scene import build_scene

from engine_helpers import WATER, physics, scene

pytestmark = pytest.mark.physics

QUARTZ_REST_SPEED = 3.0 * (1.65 * 9.81 / 3.15) * 2e-3
"""3 g' x 2 ms for quartz in water with Cm = 0.5 (m/s)."""


def _contact_outcome(dt: float, approach_speed: float) -> tuple[dict[str, int], float]:
    """One step of a 4 mm grain 1 um above a static one, falling onto it at ``approach_speed``:
    the engine's counters and the grain's vertical velocity after it (m/s)."""
    d = 0.004
    g = scene([(0.02, 0.02, 0.01), (0.02, 0.02, 0.01 + d + 1e-6)], [d, d], [False, True])
    g.vel[1] = [0.0, 0.0, -approach_speed]
    rest = default_rest_speed(WATER["grain_density"], WATER["fluid_density"])
    grain_step(g, physics(dt=dt, rest_speed=rest))
    return counters_dict(g), float(g.vel[1, 2])


def test_the_default_rest_speed_is_three_g_prime_times_two_milliseconds():
    assert default_rest_speed(2650.0, 1000.0) == pytest.approx(QUARTZ_REST_SPEED, rel=1e-12)
    assert default_rest_speed(2650.0, 1000.0) == pytest.approx(0.0308, abs=1e-4)


@pytest.mark.parametrize("dt", [2e-3, 1e-3, 5e-4, 2.5e-4])
def test_a_slow_contact_is_plastic_and_a_fast_one_rebounds_at_every_step_up_to_2_ms(dt):
    # 0.02 m/s lies between the default rest speed (0.031) and what 3 g' dt alone gives
    # below 1.3 ms (under 0.02): a step-bound threshold would make it an impact there
    # slow: plastic, solved before the drift where the 1 um gap is within the touching
    # tolerance (engine.enduring), else as a plastic event in the drift
    slow, slow_vz = _contact_outcome(dt, 0.02)
    assert slow["enduring_contacts"] == 1 or slow["plastic_contacts"] == 1
    assert slow["depositions"] == 1 and slow_vz == 0.0  # at rest on top of its support
    fast, fast_vz = _contact_outcome(dt, 0.05)
    assert fast["static_collisions"] == 1 and fast["plastic_contacts"] == fast["enduring_contacts"] == 0
    assert fast_vz > 0.0  # on its way up after the rebound


def _run_config(small_bed, dt: float, **collisions) -> RunConfig:
    return RunConfig.model_validate({
        "bed": {"path": str(small_bed.path)}, "flow": {"shear_stress": 15.0},
        "collisions": collisions, "run": {"time_step": dt, "duration": 0.2, "output_interval": 0.01},
    })


@pytest.mark.parametrize("dt", [2e-3, 1e-3, 5e-4])
def test_a_run_at_any_step_up_to_2_ms_keeps_the_default_rest_speed(small_bed, dt):
    built = build_scene(_run_config(small_bed, dt), small_bed.arrays, small_bed.spec)
    assert built.physics.plastic_speed == pytest.approx(QUARTZ_REST_SPEED, rel=1e-12)
    assert built.physics.plastic_speed == built.model_rest_speed
    assert not built.rest_speed_raised


def test_a_step_above_2_ms_raises_the_rest_speed_to_three_g_prime_dt_and_says_so(small_bed):
    built = build_scene(_run_config(small_bed, 5e-3), small_bed.arrays, small_bed.spec)
    assert built.physics.plastic_speed == pytest.approx(QUARTZ_REST_SPEED * 2.5, rel=1e-12)
    assert built.rest_speed_raised


def test_a_rest_speed_from_the_config_is_used_as_given(small_bed):
    built = build_scene(_run_config(small_bed, 1e-3, rest_speed=0.05), small_bed.arrays, small_bed.spec)
    assert built.physics.plastic_speed == 0.05 and not built.rest_speed_raised


@pytest.mark.parametrize("bad", ["0.0", "-0.01", "2.0", "nan", "inf"])
def test_a_rest_speed_outside_its_range_is_refused_in_one_line(small_bed, tmp_path, bad):
    from bedsim.config.io import load_config

    path = tmp_path / "bad.toml"
    path.write_text(f'[bed]\npath = "{small_bed.path}"\n[collisions]\nrest_speed = {bad}\n')
    with pytest.raises(ConfigError) as refused:
        load_config(path, RunConfig)
    message = str(refused.value)
    assert "\n" not in message and str(path) in message and "collisions.rest_speed" in message


def test_the_run_summary_records_the_rest_speed(small_bed, tmp_path):
    from bedsim.run.folder import run_scene

    summary = run_scene(_run_config(small_bed, 5e-3), tmp_path / "run")
    assert json.loads((tmp_path / "run" / "summary.json").read_text()) == json.loads(json.dumps(summary))
    assert summary["rest_speed_m_s"] == pytest.approx(QUARTZ_REST_SPEED * 2.5, rel=1e-12)
    assert summary["rest_speed_raised_by_step"] is True


def test_config_errors_name_the_field(small_bed, tmp_path):
    from bedsim.config.io import load_config

    path = tmp_path / "bad.toml"
    path.write_text(f'[bed]\npath = "{small_bed.path}"\n[collisions]\nrest_speed = 0.0\n')
    with pytest.raises(ConfigError) as refused:
        load_config(path, RunConfig)
    message = str(refused.value)
    assert str(path) in message and "collisions.rest_speed" in message and "\n" not in message


def test_the_contact_tolerances_keep_their_two_millisecond_size_at_smaller_steps(small_bed):
    at = {dt: build_scene(_run_config(small_bed, dt), small_bed.arrays, small_bed.spec).physics
          for dt in (2e-3, 1e-3, 5e-4, 5e-3)}
    for dt in (1e-3, 5e-4):
        assert at[dt].contact_gap == at[2e-3].contact_gap
        assert at[dt].approach_epsilon == at[2e-3].approach_epsilon
    assert at[5e-3].contact_gap == pytest.approx(6.25 * at[2e-3].contact_gap, rel=1e-12)
    settling = physics(dt=5e-4)  # no rest time: settling keeps tolerances of its own step
    assert settling.contact_gap == pytest.approx(at[2e-3].contact_gap / 16, rel=1e-12)


def test_resting_grains_do_not_chatter_through_more_events_at_a_small_step(small_bed):
    # tolerances that shrank with the step made resting grains chatter: on this bed at
    # tau* = 0.3, 377 times the events per simulated second at 0.125 ms as at 2 ms, with
    # grains halted
    from bedsim.run.diagnostics import collision_count
    from bedsim.run.simulation import Simulation

    rate = {}
    for dt in (2e-3, 1.25e-4):
        built = build_scene(_run_config(small_bed, dt), small_bed.arrays, small_bed.spec)
        Simulation.stretch(built, round(0.1 / dt)).run()
        counts = counters_dict(built.grains)
        events = collision_count(built.grains.counters)
        rate[dt] = events / 0.1
        # enduring contacts are solved, not replayed: the cap is a safety net, touched by
        # under 0.1 % of the events on any bed (none on the beds measured)
        assert counts["event_cap_hits"] <= 1e-3 * events
    assert rate[1.25e-4] < 10 * rate[2e-3]
