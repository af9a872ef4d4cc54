"""One bed per seed and one run per config, on every machine (docs/reproducibility.md).

The digests below were recorded once; a machine that settles another bed or runs
another run fails here, on CI of whatever machine it is, instead of in a figure.
"""

from __future__ import annotations


import numpy as np
import pytest

from bedsim.bed.settle import settle_bed
from bedsim.bench import arrays_digest
from bedsim.config.models import BedSpec, SettleConfig, SettlingSpec
from bedsim.config.run_models import RunConfig
from bedsim.digests import digest_of
from bedsim.engine.transport import run_transport_steps
from bedsim.run.scene import build_scene
from bedsim.run.simulation import Simulation

pytestmark = pytest.mark.physics

REFERENCE_BED = SettleConfig(
    bed=BedSpec(grain_count=400, length_x=0.03, length_y=0.03, seed=11, settling=SettlingSpec(batch_size=100))
)
"""400 paper grains (2-8 mm) in a 30 x 30 mm box, from seed 11."""
BED_DIGEST = "07785ad2f7e84327"
"""``bench.arrays_digest`` of REFERENCE_BED (positions, diameters, supports)."""
RUN_DIGEST = "92c93e81df8c63a0"
"""``state_digest`` after 0.2 s at tau* = 0.3 over REFERENCE_BED (run seed 0), default
collision model (newton)."""

TRANSCENDENTALS = ("exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "power", "float_power",
                   "cbrt", "sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh")
"""numpy functions whose array loops dispatch on the CPU (SVML on AVX-512 machines)."""


def state_digest(grains) -> str:
    """``digests.digest_of`` the grains' positions, velocities, states, supports,
    U_s, momentum and counters."""
    names = ("pos", "vel", "state", "supports", "layer_velocity", "momentum", "counters")
    return digest_of([getattr(grains, name) for name in names])


@pytest.fixture(scope="module")
def reference_bed():
    return settle_bed(REFERENCE_BED)[0]


def test_the_reference_bed_settles_to_its_recorded_digest(reference_bed):
    assert arrays_digest(reference_bed) == BED_DIGEST, "this machine settles another bed from the same seed"


def test_a_run_over_it_ends_in_its_recorded_state(reference_bed):
    config = RunConfig.model_validate({"bed": REFERENCE_BED.bed.model_dump(), "flow": {"tau_star": 0.3}})
    sc = build_scene(config, reference_bed, REFERENCE_BED.bed)
    run_transport_steps(sc.grains, sc.physics, sc.flow, 100)
    assert int(sc.grains.counters.sum()) > 100, "grains moved and collided"
    assert state_digest(sc.grains) == RUN_DIGEST, "this machine runs another run from the same bed and config"


def test_the_same_run_through_a_simulation_ends_in_the_same_state(reference_bed):
    """In output intervals of 0.05 s, as ``bedsim run`` takes them, with their records."""
    config = RunConfig.model_validate({"bed": REFERENCE_BED.bed.model_dump(), "flow": {"tau_star": 0.3}})
    sc = build_scene(config, reference_bed, REFERENCE_BED.bed)
    Simulation(sc, interval_steps=25, stop_step=100).run()
    assert state_digest(sc.grains) == RUN_DIGEST


def test_the_bed_does_not_hang_on_numpy_s_cpu_dispatched_functions(reference_bed, monkeypatch):
    # every numpy transcendental made one ulp larger, as another CPU's SIMD code may
    # round it: the bed must not change (the kernels, compiled by now, call the C library)
    def one_ulp_up(function):
        def perturbed(*args, **kwargs):
            result = function(*args, **kwargs)
            return np.nextafter(result, np.inf) if np.issubdtype(np.asarray(result).dtype, np.floating) else result
        return perturbed

    for name in TRANSCENDENTALS:
        monkeypatch.setattr(np, name, one_ulp_up(getattr(np, name)))
    assert np.exp(0.0) > 1.0  # the perturbation is in force
    again, _ = settle_bed(REFERENCE_BED)
    assert arrays_digest(again) == arrays_digest(reference_bed)
