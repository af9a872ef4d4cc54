"""The jam rule for a slow group in which one member creeps while the others are
wedged: with partial jams (settling, once a batch will not come to rest) the wedged
members come to rest where they are, and the creeping one is held by them."""

import pytest

from bedsim.engine.jam import STUCK_WINDOWS, deposit_slow_clusters
from bedsim.engine.state import MOBILE, STATIC, counters_dict

from engine_helpers import physics, scene

pytestmark = pytest.mark.physics

D = 0.004


def _stuck_grain_under_a_free_one():
    """Two touching 4 mm grains at rest in the water, one on top of the other: the lower
    stuck for STUCK_WINDOWS windows, the upper not. Neither touches the bed."""
    g = scene([(0.02, 0.02, 0.01), (0.02, 0.02, 0.01 + D)], [D, D], [True, True])
    g.stuck[0] = STUCK_WINDOWS
    return g


def test_a_creeping_member_keeps_a_group_from_the_jam_rule_for_whole_groups():
    g = _stuck_grain_under_a_free_one()
    assert deposit_slow_clusters(g, physics(dt=2e-3), g.scratch_flags) == 0
    assert list(g.state) == [MOBILE, MOBILE] and counters_dict(g)["jammed_deposits"] == 0


def test_with_partial_jams_the_stuck_member_rests_and_then_holds_the_other():
    g = _stuck_grain_under_a_free_one()
    deposited = deposit_slow_clusters(g, physics(dt=2e-3, partial_jams=True), g.scratch_flags)
    counts = counters_dict(g)
    assert deposited == 2 and list(g.state) == [STATIC, STATIC]
    assert counts["jammed_deposits"] == 1 and counts["depositions"] == 2
    assert g.supports[1, 0] == 0, "the upper grain rests on the one that was stuck"
    assert g.n_mobile[0] == 0 and not g.scratch_flags.any()


def test_partial_jams_leave_a_group_with_no_stuck_member_alone():
    g = _stuck_grain_under_a_free_one()
    g.stuck[0] = STUCK_WINDOWS - 1
    assert deposit_slow_clusters(g, physics(dt=2e-3, partial_jams=True), g.scratch_flags) == 0
    assert list(g.state) == [MOBILE, MOBILE]
