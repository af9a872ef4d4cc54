"""Settling always finishes: a matrix of boxes, batch sizes, grain sizes and seeds, each
settled within a bounded number of steps, sound, and with (almost) no event past the
per-step cap; a settle that cannot finish stops with one line saying what to change."""

from __future__ import annotations

import pytest

from bedsim.bed import settle
from bedsim.bed.settle import settle_bed
from bedsim.bench import events_of
from bedsim.config.models import SettleConfig
from bedsim.errors import BedsimError

pytestmark = pytest.mark.physics

SPHERES_6MM = {"d_min": 0.006, "d_max": 0.006, "d50": 0.006, "sigma_g": 1.0, "density": 2500.0}
MATRIX = {
    # a 100 mm box in batches of 250 (5,578 grains): 8.2 M capped events, 1.8 % overlap
    # and a grain unheld before enduring contacts were solved
    "100 mm box, depth 30 mm, seed 7": {"depth": 0.03, "length_x": 0.1, "length_y": 0.1, "seed": 7,
                                        "settling": {"batch_size": 250}},
    # the default batch of 1,000 in a 40 mm box (cut to 200, two layers): it crawled before
    "2,000 grains in 40 mm": {"grain_count": 2000, "length_x": 0.04, "length_y": 0.04},
    "600 grains in 30 mm, seed 1": {"grain_count": 600, "length_x": 0.03, "length_y": 0.03, "seed": 1,
                                    "settling": {"batch_size": 100}},
    "600 grains in 30 mm, the default batch cut to two layers": {"grain_count": 600, "length_x": 0.03,
                                                                 "length_y": 0.03, "seed": 2},
    "1,200 glass spheres of 6 mm in 60 mm": {"grain_count": 1200, "length_x": 0.06, "length_y": 0.06,
                                             "grains": SPHERES_6MM, "seed": 3},
    "50 grains of 4 mm on the plane": {"grain_count": 50, "length_x": 0.03, "length_y": 0.03,
                                       "grains": {"d_min": 0.004, "d_max": 0.004, "d50": 0.004,
                                                  "sigma_g": 1.0}},
}
SECONDS_PER_BATCH = 2.0
"""Most simulated settling time a batch may take here (s): one comes to rest in 0.3-1 s."""


@pytest.mark.parametrize("spec", MATRIX.values(), ids=MATRIX.keys())
def test_each_bed_settles_soundly_within_a_bounded_number_of_steps(spec):
    config = SettleConfig.model_validate({"bed": spec})
    bed, diagnostics = settle_bed(config)
    batches = -(-bed.n_grains // diagnostics["batch_size"])
    assert diagnostics["simulated_time_s"] <= SECONDS_PER_BATCH * batches
    assert diagnostics["max_overlap_fraction"] <= 1e-3
    assert diagnostics["n_unheld"] == 0
    assert diagnostics["events_event_cap_hits"] <= 1e-3 * events_of(diagnostics)


def test_a_settle_that_cannot_finish_stops_with_one_line_saying_what_to_change(monkeypatch):
    monkeypatch.setattr(settle, "MAX_SETTLE_TIME_PER_BATCH", 0.05)  # no batch comes to rest so soon
    config = SettleConfig.model_validate({"bed": MATRIX["600 grains in 30 mm, seed 1"]})
    with pytest.raises(BedsimError) as stopped:
        settle_bed(config)
    message = str(stopped.value)
    assert "\n" not in message and "settling stalled" in message and "bed.settling.batch_size" in message
