"""configs/bench_yade.toml, the scene of the YADE comparison (``bedsim.bench_yade``), is
the scene it names: 1,265 glass spheres of 6 mm in a 60 x 60 mm cell, newton
collisions, at the benchmark's two Shields numbers over one bed."""

import numpy as np
import pytest

from bedsim.bed.settle import settle_bed
from bedsim.bench_yade import CONFIG, TAU_STARS, config_at
from bedsim.config.io import bed_spec_hash, load_run_or_settle_config
from bedsim.run.scene import build_scene

pytestmark = pytest.mark.contract


def test_the_yade_config_builds_its_scene_at_each_benchmarked_tau_star():
    shipped = load_run_or_settle_config(CONFIG)
    assert shipped.flow.tau_star == 0.5 and shipped.collisions.model == "newton"
    configs = [config_at(t) for t in TAU_STARS]
    assert len({bed_spec_hash(c.settle_config()) for c in [shipped, *configs]}) == 1  # one bed
    spec = shipped.settle_config().bed
    assert (spec.length_x, spec.length_y, spec.grains.density) == (0.06, 0.06, 2500.0)
    bed, _ = settle_bed(shipped.settle_config())
    assert bed.n_grains == 1265
    assert np.all(bed.diameter == 0.006)
    for tau_star, config in zip(TAU_STARS, configs):
        scene = build_scene(config, bed, spec)
        assert scene.tau_star == pytest.approx(tau_star, rel=1e-12)
        assert scene.grains.pos.shape[0] == 1265
