"""The suite's steps are shared out between the test processes, each compiled once."""

from __future__ import annotations

import pytest

from bedsim.engine.features import grain_switches
from warm import SUITE_FEATURES, _stability_features, share

pytestmark = pytest.mark.contract


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_the_shares_cover_every_step_once(workers):
    shares = [share(k, workers) for k in range(workers)]
    units = [unit for part in shares for unit in part]
    expected = {"settle", *SUITE_FEATURES, *_stability_features()}
    assert len(units) == len(set(units)) and set(units) == expected


def test_steps_that_share_a_drift_go_to_one_process():
    first, second = ({grain_switches(u) for u in share(k, 2) if u != "settle"} for k in (0, 1))
    assert first and second and not first & second
