"""Building the settled bed (docs/model.md: grains and the bed): grains rained in batches into still water.

Grains, sized by the truncated log-normal of the spec, are released at rest from random
non-overlapping positions in a slab just above the highest grain, fall under weight and
drag, rebound (eq. 2.2/2.3) and come to rest where their supports hold them (sec. 6).
A grain whose centre reaches the plane z = 0 is captured there (half its volume below
the plane), which builds the irregular foundation. The next batch is released once
three quarters of the previous one have come to rest. A batch holds at most
``bed.settling.batch_size`` grains and at most MAX_BATCH_LAYERS layers of d50 grains
over the box (``release_batch_size``): a batch many layers deep in a narrow box lands as
a dense pile of moving grains, each in a train of contacts every step, and settles at a
crawl. With ``bed.depth`` instead of a
grain count, batches are released until the bed, once at rest, is at least that deep
(``bedsim.bed.diagnostics.bed_depth``), so it may end up to one batch deeper.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from statistics import NormalDist

import numpy as np

from bedsim.bed.arrays import STATE_STATIC, BedArrays, carried_counts
from bedsim.bed.diagnostics import bed_depth, bed_diagnostics
from bedsim.config.models import SettleConfig
from bedsim.engine.contacts import COLLISION_MODEL_CODES
from bedsim.engine.drag import DRAG_LAW_CODES
from bedsim.engine.state import MOBILE, counters_dict, make_grains, make_physics
from bedsim.engine.step import release, run_grain_steps
from bedsim.errors import BedsimError

RELEASE_SOLID_FRACTION = 0.08
"""Solid fraction of a freshly released batch (1): dilute, so grains fall freely."""
STEPS_PER_CALL = 25
"""Steps run in compiled code between two looks from Python (progress, next batch)."""
MAX_BATCH_LAYERS = 2.0
"""Most grain layers (Lx Ly / d50^2 grains each) released in one batch (1)."""
MAX_SETTLE_TIME_PER_BATCH = 30.0
"""Simulated seconds (s) a batch may take to come to rest before settling gives up."""
PARTIAL_JAMS_AFTER = 15.0
"""Simulated seconds (s) after which a batch still moving brings its wedged grains to
rest even beside a creeping neighbour (``make_physics(partial_jams=True)``). A batch
of the paper's bed comes to rest in about 0.3 s; one that has not after fifty times
that holds a group of grains wedged so that each one's contacts drive the next, with
one member creeping over the others, which the jam rule for whole groups never ends
(seed 4 of the paper's bed stalled so before)."""


def sample_diameters(grains, count, rng):
    """Diameters (m), float64 (count,), from the truncated log-normal of ``grains``.

    Inverse transform: u ~ U(F(d_min), F(d_max)), d = d50 sigma_g^z(u), with F the
    log-normal CDF of median d50 and geometric standard deviation sigma_g. Every
    transcendental is the C library's scalar one (``math``, ``statistics``): numpy's
    array exp dispatches on the CPU (AVX-512 machines use SVML, others the C library)
    and differs in the last bit, which settling amplifies into another bed.
    """
    if grains.sigma_g == 1.0:
        return np.full(count, grains.d50)
    ln_sigma = math.log(grains.sigma_g)
    unit = NormalDist()
    lo = unit.cdf(math.log(grains.d_min / grains.d50) / ln_sigma)
    hi = unit.cdf(math.log(grains.d_max / grains.d50) / ln_sigma)
    u = lo + (hi - lo) * rng.random(count)
    u = np.clip(u, 1e-300, 1.0 - 1e-16)
    z = np.array([unit.inv_cdf(v) for v in u])
    scale = np.array([math.exp(ln_sigma * v) for v in z])
    return np.clip(grains.d50 * scale, grains.d_min, grains.d_max)


def expected_grain_volume(grains):
    """Mean grain volume (m^3) of the untruncated log-normal: (pi/6) d50^3 exp(4.5 ln^2 sigma_g)."""
    return math.pi / 6.0 * grains.d50**3 * math.exp(4.5 * math.log(grains.sigma_g) ** 2)


def release_batch_size(bed) -> int:
    """Grains released in one batch for ``bed`` (a BedSpec): its settling.batch_size, at
    most MAX_BATCH_LAYERS layers of d50 grains over the box, and at least one grain."""
    layers = int(MAX_BATCH_LAYERS * bed.length_x * bed.length_y / bed.grains.d50**2)
    return max(1, min(bed.settling.batch_size, layers))


def settle_bed(
    config: SettleConfig, progress: Callable[[int, int], None] | None = None, *, histogram: list | None = None
) -> tuple[BedArrays, dict[str, float]]:
    """Settle the bed of ``config`` and return its arrays and diagnostics.

    progress(n_at_rest, n_expected) is called as grains come to rest; n_expected is the
    grain count, or for a depth-targeted bed an estimate of the final count that is
    refined as the bed grows. Diagnostics: see
    ``bedsim.bed.diagnostics.bed_diagnostics``, plus simulated_time_s, wall_time_s,
    steps and the engine's event counters. ``histogram``, when given, is extended with the
    counts of moving grain-steps by events in the step (``engine.state.event_bin_labels``).
    """
    started = time.perf_counter()
    bed, fluid = config.bed, config.fluid
    lx, ly = bed.length_x, bed.length_y
    area = lx * ly
    rng = np.random.default_rng(bed.seed)
    mean_volume = expected_grain_volume(bed.grains)
    if bed.grain_count is not None:
        n_total = bed.grain_count
        target_depth = None
    else:
        target_depth = bed.depth
        n_total = int(math.ceil(1.3 * target_depth * area * 0.66 / mean_volume)) + release_batch_size(bed)
    # the final grain count, for progress: exact for a grain count; for a depth, first from
    # a solid fraction of 0.6, then from the depth each batch at rest has reached
    expected_total = n_total if target_depth is None else int(math.ceil(target_depth * area * 0.6 / mean_volume))
    diameters = sample_diameters(bed.grains, n_total, rng)
    batch = min(release_batch_size(bed), n_total)
    slab = max(2.0 * bed.grains.d_max, batch * mean_volume / (area * RELEASE_SOLID_FRACTION))
    expected_height = n_total * mean_volume / (area * 0.55) + 2.0 * slab + 2.0 * bed.grains.d_max
    grains = make_grains(np.zeros((n_total, 3)), diameters, bed.grains.density, lx, ly,
                         in_play=np.zeros(n_total, dtype=bool), height=expected_height)
    physics = make_physics(
        time_step=bed.settling.time_step,
        restitution=bed.settling.restitution,
        collision_model=COLLISION_MODEL_CODES[bed.settling.collision_model],
        grain_density=bed.grains.density,
        fluid_density=fluid.density,
        viscosity=fluid.kinematic_viscosity,
        drag_law=DRAG_LAW_CODES[fluid.drag_law],
        added_mass=fluid.added_mass_coefficient,
        capture_on_plane=True,
        smallest_diameter=float(diameters.min()),
    )
    dt = bed.settling.time_step
    released = 0
    steps = 0
    batch_steps = 0
    max_batch_steps = int(MAX_SETTLE_TIME_PER_BATCH / dt)
    partial_after_steps = int(PARTIAL_JAMS_AFTER / dt)
    stalled_physics = physics._replace(partial_jams=True)
    d_max = bed.grains.d_max
    while True:
        n_mobile = int(grains.n_mobile[0])
        more = released < n_total
        if more and target_depth is not None and n_mobile == 0 and released > 0:
            settled = grains.in_play
            depth, _, _ = bed_depth(grains.pos[settled, 2], grains.diameter[settled], area, d_max)
            if depth >= target_depth:
                more = False
            elif depth > 2.0 * d_max:
                expected_total = max(released, int(math.ceil(released * target_depth / depth)))
        stalling = batch_steps > partial_after_steps
        if more and n_mobile <= batch // 4:
            in_play = grains.in_play
            top = float(grains.pos[in_play, 2].max()) if released else 0.0
            base = top + d_max if released else d_max
            want = min(batch, n_total - released)
            candidates = np.column_stack((
                rng.random(8 * want) * lx,
                rng.random(8 * want) * ly,
                base + rng.random(8 * want) * slab,
            ))
            placed, _ = release(grains, released, candidates, want)
            released += int(placed)
            batch_steps = 0
            continue
        if n_mobile == 0 and not more:
            break
        stop_below = batch // 4 + 1 if more else 1
        taken = int(run_grain_steps(grains, stalled_physics if stalling else physics, STEPS_PER_CALL, stop_below))
        steps += taken
        batch_steps += taken
        if batch_steps > max_batch_steps:
            raise BedsimError(
                f"settling stalled: {int(grains.n_mobile[0])} grains still moving after "
                f"{MAX_SETTLE_TIME_PER_BATCH:g} s of simulated time in one batch of {batch} "
                f"(bed.settling.batch_size); a smaller batch or a larger box settles in shallower layers"
            )
        if progress is not None:
            at_rest = released - int(grains.n_mobile[0])
            progress(at_rest, max(expected_total, at_rest))
    n = released
    pos = grains.pos[:n].copy()
    pos[:, 0] %= lx
    pos[:, 1] %= ly
    arrays = BedArrays(
        x=pos[:, 0].copy(),
        y=pos[:, 1].copy(),
        z=pos[:, 2].copy(),
        diameter=grains.diameter[:n].copy(),
        state=np.full(n, STATE_STATIC, dtype=np.int8),
        supports=grains.supports[:n].copy(),
        surface=(carried_counts(grains.supports[:n], grains.pos[:n, 2]) == 0),
    )
    assert not np.any(grains.state[:n] == MOBILE)
    diagnostics = bed_diagnostics(arrays, lx, ly, d_max)
    diagnostics["batch_size"] = batch
    diagnostics["simulated_time_s"] = steps * dt
    diagnostics["steps"] = steps
    diagnostics["wall_time_s"] = time.perf_counter() - started
    for name, value in counters_dict(grains).items():
        if name != "steps":
            diagnostics[f"events_{name}"] = value
    if histogram is not None:
        histogram.extend(int(c) for c in grains.event_histogram)
    if progress is not None:
        progress(n, n)
    return arrays, diagnostics
