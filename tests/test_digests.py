"""``python -m bedsim.digests``, the check that an engine change moved nothing: its cases
are valid runs over one bed, and its digest sees a change of one bit."""

from types import SimpleNamespace

import numpy as np
import pytest

from bedsim.config.io import bed_spec_hash
from bedsim.digests import CASES, EXPECTED, state_digest

pytestmark = pytest.mark.contract


def _state(n=4):
    rng = np.random.default_rng(1)
    grains = SimpleNamespace(pos=rng.random((n, 3)), vel=rng.random((n, 3)), state=np.zeros(n, np.int8),
                             supports=np.full((n, 3), -1, np.int32), layer_velocity=np.array([0.7]),
                             momentum=np.zeros(5), counters=np.zeros(15, np.int64), exposure=np.ones(n))
    return grains, SimpleNamespace(acc=np.zeros(8))


def test_every_case_is_a_run_over_the_one_bed_and_has_its_expected_digest():
    from bedsim.digests import case_configs

    configs = case_configs()
    assert list(configs) == [name for name, _ in CASES] == list(EXPECTED)
    assert len({bed_spec_hash(c.settle_config()) for c in configs.values()}) == 1
    assert {c.collisions.model for c in configs.values()} == {"heald2004", "newton"}


def test_the_digest_sees_one_bit_of_one_velocity():
    grains, flow = _state()
    before = state_digest(grains, flow)
    assert state_digest(grains, flow) == before
    grains.vel[2, 1] = np.nextafter(grains.vel[2, 1], 2.0)
    assert state_digest(grains, flow) != before
    grains, flow = _state()
    flow.acc[3] = 1e-300
    assert state_digest(grains, flow) != before
