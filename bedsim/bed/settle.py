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

The loop is a `Settling`, whose state between two compiled calls (the grains, the
random generator, the counters) can be saved and restored, so that a stopped settle
goes on bit for bit (``bedsim.run.settle_checkpoint`` keeps it in a file).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from statistics import NormalDist

import numba
import numpy as np

from bedsim import compile_ahead
from bedsim.bed.arrays import STATE_STATIC, BedArrays, carried_counts
from bedsim.bed.diagnostics import bed_depth, bed_diagnostics
from bedsim.config.models import SettleConfig
from bedsim.engine.contacts import COLLISION_MODEL_CODES
from bedsim.engine.drag import DRAG_LAW_CODES
from bedsim.engine.drift import drift
from bedsim.engine.enduring import resolve_enduring_contacts
from bedsim.engine.jam import deposit_slow_clusters
from bedsim.engine.state import MOBILE, counters_dict, make_grains, make_physics
from bedsim.engine.step import kick_all, release, run_grain_steps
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
    """Settle the bed of ``config`` and return its arrays and diagnostics
    (``Settling.run``, from the start)."""
    return Settling(config).run(progress, histogram=histogram)


LOOP_STATE = ("released", "steps", "batch_steps", "expected_total", "wall_time_s", "rng")
"""What ``Settling.saved`` holds beside the grains: the grains released, steps taken in
all and in the batch under way, the expected final count (progress), the wall time
spent (s) and the random generator's state (JSON text of ``bit_generator.state``)."""


def compile_plan(grains, physics):
    """``compile_ahead.start``'s arguments for the settling step: its loop, the drift
    (the helper's), and the kernels the loop calls besides the drift, the release of
    new grains first, each with the argument types it is called with."""
    g, p = grains, physics
    real = numba.types.float64
    ahead = [(release, (g, 0, np.empty((1, 3)), 1)), (kick_all, (g, p, real)), (resolve_enduring_contacts, (g, p)),
             (deposit_slow_clusters, (g, p, g.scratch_flags))]
    return run_grain_steps, (g, p, 1, 1), (drift, (g, p, real)), ahead


class Settling:
    """The settle loop of ``config`` (its bed and fluid): the grains, the random
    generator and the loop's counters, which together say where the loop stands.

    ``run`` drives it to the end. Between two compiled calls of its steps the state is
    whole: ``saved`` then returns the loop's part of it (``LOOP_STATE``) and, with the
    checkpointed fields of ``grains`` (``engine.state.GRAIN_FIELDS``), a fresh
    ``Settling`` of the same config given to ``restore`` continues bit for bit where
    the saved one stood (``bedsim.run.settle_checkpoint`` writes and reads them).
    """

    def __init__(self, config: SettleConfig):
        self.config = config
        self.started = time.perf_counter()
        self.wall_before = 0.0
        bed, fluid = config.bed, config.fluid
        self.area = bed.length_x * bed.length_y
        self.rng = np.random.default_rng(bed.seed)
        self.mean_volume = expected_grain_volume(bed.grains)
        if bed.grain_count is not None:
            self.n_total = bed.grain_count
            self.target_depth = None
        else:
            self.target_depth = bed.depth
            self.n_total = (int(math.ceil(1.3 * self.target_depth * self.area * 0.66 / self.mean_volume))
                            + release_batch_size(bed))
        # the final grain count, for progress: exact for a grain count; for a depth, first from
        # a solid fraction of 0.6, then from the depth each batch at rest has reached
        self.expected_total = (self.n_total if self.target_depth is None
                               else int(math.ceil(self.target_depth * self.area * 0.6 / self.mean_volume)))
        diameters = sample_diameters(bed.grains, self.n_total, self.rng)
        self.batch = min(release_batch_size(bed), self.n_total)
        self.slab = max(2.0 * bed.grains.d_max, self.batch * self.mean_volume / (self.area * RELEASE_SOLID_FRACTION))
        expected_height = (self.n_total * self.mean_volume / (self.area * 0.55) + 2.0 * self.slab
                           + 2.0 * bed.grains.d_max)
        self.grains = make_grains(np.zeros((self.n_total, 3)), diameters, bed.grains.density, bed.length_x,
                                  bed.length_y, in_play=np.zeros(self.n_total, dtype=bool), height=expected_height)
        self.physics = make_physics(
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
        self.released = 0
        self.steps = 0
        self.batch_steps = 0

    @property
    def at_rest(self) -> int:
        """Grains released and at rest."""
        return self.released - int(self.grains.n_mobile[0])

    def wall_time(self, now: float | None = None) -> float:
        """Wall time (s) spent settling, before a resume included, at ``now`` (``time.perf_counter``)."""
        return self.wall_before + (time.perf_counter() if now is None else now) - self.started

    def saved(self, now: float | None = None) -> dict[str, int | float | str]:
        """The loop's state (``LOOP_STATE``), between two compiled calls."""
        return {"released": self.released, "steps": self.steps, "batch_steps": self.batch_steps,
                "expected_total": self.expected_total, "wall_time_s": self.wall_time(now),
                "rng": json.dumps(self.rng.bit_generator.state)}

    def restore(self, loop: dict) -> None:
        """Take up the loop state ``loop`` (``saved``'s entries; the grains restored
        beside it). KeyError or ValueError when an entry is missing or malformed."""
        self.released, self.steps, self.batch_steps, self.expected_total = (
            int(loop[name]) for name in ("released", "steps", "batch_steps", "expected_total"))
        if not 0 <= self.released <= self.n_total:
            raise ValueError(f"released = {self.released} of {self.n_total} grains")
        self.wall_before = float(loop["wall_time_s"])
        self.started = time.perf_counter()
        state = json.loads(str(loop["rng"]))
        if not isinstance(state, dict) or state.get("bit_generator") != type(self.rng.bit_generator).__name__:
            raise ValueError("the random generator's state is of another generator")
        self.rng.bit_generator.state = state

    def run(self, progress: Callable[[int, int], None] | None = None, *,
            between: Callable[[Settling], None] | None = None,
            histogram: list | None = None) -> tuple[BedArrays, dict[str, float]]:
        """Settle to the end; return the bed's arrays and diagnostics.

        progress(n_at_rest, n_expected) is called as grains come to rest; n_expected is the
        grain count, or for a depth-targeted bed an estimate of the final count that is
        refined as the bed grows. between(self) is called after every compiled call of the
        steps, where the state is whole (a checkpoint, a look for an interrupt).
        Diagnostics: see ``bedsim.bed.diagnostics.bed_diagnostics``, plus
        simulated_time_s, wall_time_s (s, before a resume included), steps and the engine's
        event counters. ``histogram``, when given, is extended with the counts of moving
        grain-steps by events in the step (``engine.state.event_bin_labels``).
        """
        bed = self.config.bed
        grains, batch, rng = self.grains, self.batch, self.rng
        lx, ly, d_max = bed.length_x, bed.length_y, bed.grains.d_max
        dt = bed.settling.time_step
        max_batch_steps = int(MAX_SETTLE_TIME_PER_BATCH / dt)
        partial_after_steps = int(PARTIAL_JAMS_AFTER / dt)
        stalled_physics = self.physics._replace(partial_jams=True)
        step_compile = compile_ahead.start(*compile_plan(grains, self.physics))
        if step_compile is not None:
            step_compile.finish()
        while True:
            n_mobile = int(grains.n_mobile[0])
            more = self.released < self.n_total
            if more and self.target_depth is not None and n_mobile == 0 and self.released > 0:
                settled = grains.in_play
                depth, _, _ = bed_depth(grains.pos[settled, 2], grains.diameter[settled], self.area, d_max)
                if depth >= self.target_depth:
                    more = False
                elif depth > 2.0 * d_max:
                    self.expected_total = max(self.released,
                                              int(math.ceil(self.released * self.target_depth / depth)))
            stalling = self.batch_steps > partial_after_steps
            if more and n_mobile <= batch // 4:
                in_play = grains.in_play
                top = float(grains.pos[in_play, 2].max()) if self.released else 0.0
                base = top + d_max if self.released else d_max
                want = min(batch, self.n_total - self.released)
                candidates = np.column_stack((
                    rng.random(8 * want) * lx,
                    rng.random(8 * want) * ly,
                    base + rng.random(8 * want) * self.slab,
                ))
                placed, _ = release(grains, self.released, candidates, want)
                self.released += int(placed)
                self.batch_steps = 0
                continue
            if n_mobile == 0 and not more:
                break
            stop_below = batch // 4 + 1 if more else 1
            taken = int(run_grain_steps(grains, stalled_physics if stalling else self.physics, STEPS_PER_CALL,
                                        stop_below))
            self.steps += taken
            self.batch_steps += taken
            if self.batch_steps > max_batch_steps:
                raise BedsimError(
                    f"settling stalled: {int(grains.n_mobile[0])} grains still moving after "
                    f"{MAX_SETTLE_TIME_PER_BATCH:g} s of simulated time in one batch of {batch} "
                    f"(bed.settling.batch_size); a smaller batch or a larger box settles in shallower layers"
                )
            if between is not None:
                between(self)
            if progress is not None:
                progress(self.at_rest, max(self.expected_total, self.at_rest))
        return self._finished(progress, histogram)

    def _finished(self, progress, histogram) -> tuple[BedArrays, dict[str, float]]:
        """The settled bed's arrays and diagnostics, once every grain is at rest."""
        bed, grains = self.config.bed, self.grains
        lx, ly = bed.length_x, bed.length_y
        n = self.released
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
        diagnostics = bed_diagnostics(arrays, lx, ly, bed.grains.d_max)
        diagnostics["batch_size"] = self.batch
        diagnostics["simulated_time_s"] = self.steps * bed.settling.time_step
        diagnostics["steps"] = self.steps
        diagnostics["wall_time_s"] = self.wall_time()
        for name, value in counters_dict(grains).items():
            if name != "steps":
                diagnostics[f"events_{name}"] = value
        if histogram is not None:
            histogram.extend(int(c) for c in grains.event_histogram)
        if progress is not None:
            progress(n, n)
        return arrays, diagnostics
