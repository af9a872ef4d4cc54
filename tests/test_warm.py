"""The suite's steps are shared out between the test processes, each compiled once."""

from __future__ import annotations

import pytest

import itertools

from warm import SUITE_FEATURES, _cost, _group, _stability_features, _units, share

pytestmark = pytest.mark.contract


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_the_shares_cover_every_step_once(workers):
    shares = [share(k, workers) for k in range(workers)]
    units = [unit for part in shares for unit in part]
    expected = {"settle", *SUITE_FEATURES, *_stability_features()}
    assert len(units) == len(set(units)) and set(units) == expected


def test_two_processes_finish_no_later_than_with_each_drift_compiled_once():
    shares = [share(k, 2) for k in range(2)]
    assert shares[0][0] == "settle" or shares[1][0] == "settle"  # settling first, then its drift's steps
    groups = list(dict.fromkeys(_group(unit) for unit in _units()))
    whole = min(max(_cost([u for u in _units() if (_group(u) in chosen) == side]) for side in (True, False))
                for n in range(len(groups) + 1) for chosen in map(set, itertools.combinations(groups, n)))
    longest = max(_cost(part) for part in shares)
    assert longest <= whole
    assert longest < _cost(_units()), "the second process takes no work"
