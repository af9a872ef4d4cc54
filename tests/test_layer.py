"""The saltation-layer fluid over a frozen bed (docs/model.md: the saltation-layer fluid)."""

import numpy as np
import pytest

from bedsim.engine.drag import DRAG_CLIFT_GAUVIN
from bedsim.engine.layer import (
    layer_velocity_step,
    merged_thickness,
    static_bed_drag,
    static_bed_layer_velocity,
    streamwise_drag,
)

pytestmark = pytest.mark.physics
RHO, NU = 1000.0, 1.0e-6


def frozen_bed(n=3000, seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.002, 0.008, n), rng.uniform(0.0, 1.0, n) ** 2


@pytest.mark.parametrize("tau0", [1.0, 10.0, 40.0])
def test_layer_velocity_converges_to_the_static_bed_root_with_drag_balancing_tau0(tau0):
    d, e = frozen_bed()
    area = 0.04
    root = static_bed_layer_velocity(d, e, tau0, area, RHO, NU, DRAG_CLIFT_GAUVIN)
    s, slope = static_bed_drag(d, e, root, RHO, NU, DRAG_CLIFT_GAUVIN)
    assert s / area == pytest.approx(tau0, rel=1e-10)
    relaxation = RHO * 0.004 * area / slope  # the layer's response time near the root (s)
    for dt in (0.01 * relaxation, relaxation, 100.0 * relaxation):  # stable at any step
        u = 0.0
        for _ in range(int(min(20000, 30 * relaxation / dt + 200))):
            s, ds = static_bed_drag(d, e, u, RHO, NU, DRAG_CLIFT_GAUVIN)
            u = layer_velocity_step(u, dt, tau0, RHO, 0.004, s, ds, area)
            assert np.isfinite(u) and u >= 0.0
        s, _ = static_bed_drag(d, e, u, RHO, NU, DRAG_CLIFT_GAUVIN)
        assert u == pytest.approx(root, rel=1e-3)
        assert s / area == pytest.approx(tau0, rel=1e-3)


def test_drag_slope_matches_finite_difference():
    for ux in (0.0, 0.2, 1.5):
        f1, slope = streamwise_drag(0.004, 0.7, ux, 0.05, -0.1, 0.9, RHO, NU, DRAG_CLIFT_GAUVIN)
        h = 1e-6
        fp, _ = streamwise_drag(0.004, 0.7, ux, 0.05, -0.1, 0.9 + h, RHO, NU, DRAG_CLIFT_GAUVIN)
        fm, _ = streamwise_drag(0.004, 0.7, ux, 0.05, -0.1, 0.9 - h, RHO, NU, DRAG_CLIFT_GAUVIN)
        assert slope == pytest.approx((fp - fm) / (2 * h), rel=1e-6)


def test_with_the_exposure_scaling_the_drag_the_slope_matches_and_the_root_balances_tau0():
    for ux in (0.0, 0.2, 1.5):
        f1, slope = streamwise_drag(0.004, 0.7, ux, 0.05, -0.1, 0.9, RHO, NU, DRAG_CLIFT_GAUVIN, True)
        h = 1e-6
        fp, _ = streamwise_drag(0.004, 0.7, ux, 0.05, -0.1, 0.9 + h, RHO, NU, DRAG_CLIFT_GAUVIN, True)
        fm, _ = streamwise_drag(0.004, 0.7, ux, 0.05, -0.1, 0.9 - h, RHO, NU, DRAG_CLIFT_GAUVIN, True)
        assert slope == pytest.approx((fp - fm) / (2 * h), rel=1e-6)
        full, _ = streamwise_drag(0.004, 1.0, ux, 0.05, -0.1, 0.9, RHO, NU, DRAG_CLIFT_GAUVIN)
        assert f1 == pytest.approx(0.7 * full, rel=1e-14)  # E times the drag of an exposed grain
    d, e = frozen_bed()
    root = static_bed_layer_velocity(d, e, 10.0, 0.04, RHO, NU, DRAG_CLIFT_GAUVIN, True)
    s, _ = static_bed_drag(d, e, root, RHO, NU, DRAG_CLIFT_GAUVIN, True)
    assert s / 0.04 == pytest.approx(10.0, rel=1e-10)
    # E >= E^2 Cd(E Re) / Cd(Re) for a drag whose Cd Re grows with Re: the bed grips harder
    assert root < static_bed_layer_velocity(d, e, 10.0, 0.04, RHO, NU, DRAG_CLIFT_GAUVIN)


NONE = np.zeros(0)


def layer_thickness(z, drag, floor):
    """h_s of one sorted list of heights, by the run's kernel (no moving grains)."""
    return merged_thickness(z, drag, z.size, NONE, NONE, floor)


def test_layer_thickness_is_the_5_to_95_percent_drag_span():
    z = np.linspace(0.0, 0.099, 100)  # equal drag on 100 heights 1 mm apart
    drag = np.ones(100)
    assert layer_thickness(z, drag, 0.0) == pytest.approx(0.089, abs=1.1e-3)
    drag[:50] = 0.0  # only the upper half pulls: the span shrinks to its 5-95 %
    assert layer_thickness(z, drag, 0.0) == pytest.approx(0.045, abs=1.1e-3)
    assert layer_thickness(z, np.zeros(100), 0.004) == 0.004  # floor
    assert layer_thickness(np.full(10, 0.05), np.ones(10), 0.004) == 0.004


def test_static_and_moving_heights_merge_as_one_sorted_list():
    rng = np.random.default_rng(3)
    z = np.sort(rng.uniform(0.0, 0.05, 60))
    drag = rng.uniform(-0.2, 1.0, 60)  # a few grains pushed upstream: they do not count
    moving = rng.random(60) < 0.3
    merged = merged_thickness(z[~moving], drag[~moving], int((~moving).sum()), z[moving], drag[moving], 0.0)
    assert merged == layer_thickness(z, drag, 0.0)
    assert merged > 0.02
