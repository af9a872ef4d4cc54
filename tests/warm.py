"""Compiling the suite's scene steps once, shared out between the test processes.

Most of a fresh suite's time is numba compiling the steps of its scenes: one per set
of compiled-in processes (``engine.features``), a minute or two each on one core.
Run in several processes (``pytest -n``), every process would compile every step its
tests need, most of them twice. Instead, before any test runs, each process compiles
its share of the steps into the shared numba cache and waits for the others; every
test then loads its step from the cache.

Steps with the same grain-engine switches share one compiled drift (``engine.features``),
so a process that compiles two of them pays for the drift once; the steps are shared
out so that the longest share is as short as it can be. A step left out of the list
is still compiled by the test that needs it, only later.
"""

from __future__ import annotations

import itertools
import os
import time
from pathlib import Path

import numpy as np

from bedsim.bed.arrays import BedArrays
from bedsim.config.models import BedSpec, SettleConfig, SettlingSpec
from bedsim.engine.features import grain_switches, make_features

SUITE_FEATURES = (
    make_features(),  # transport runs: the default step
    make_features(sheltering=False),  # shelter length 0
    make_features(coupled_flow=False, impact_entrainment=False),  # the saltation scenes
    make_features(coupled_flow=False),  # the general step of the saltation scenes (test_features)
)
"""The steps of the suite's scenes besides those of the stability cases (``_stability_features``)."""

# Compile times on one core, measured with numba's compile events (cold cache): the
# settling step 105 s; then the default transport step 130 s, 35 s of it kernels every
# step shares; then the step without sheltering, whose drift that compiled, 52 s.
SETTLE_COST = 105.0
"""Seconds to compile the settling step."""
FIRST_STEP_COST = 95.0
"""Seconds to compile a scene's step whose drift is not yet compiled."""
NEXT_STEP_COST = 50.0
"""Seconds to compile a scene's step whose drift another step of its group compiled."""

WAIT_LIMIT = 1800.0
"""Seconds a process waits for the others before it goes on without them."""

_BOX = BedSpec(grain_count=100, length_x=0.03, length_y=0.03, settling=SettlingSpec(batch_size=50))
"""A small box of the paper's grains: the bed spec of the steps compiled here."""


def _stability_features():
    """The steps ``bedsim check stability`` compiles: each case's."""
    from bedsim.numerical_checks.stability import CASES, _config
    from bedsim.run.scene import scene_features

    return [scene_features(_config(case)) for case in CASES]


def _units() -> list:
    """Every step the suite compiles: ``"settle"``, then each distinct Features."""
    return ["settle", *dict.fromkeys([*SUITE_FEATURES, *_stability_features()])]


def _group(unit):
    """The grain switches of ``unit``'s drift (settling's is the general one)."""
    return grain_switches(make_features() if unit == "settle" else unit)


def _cost(units) -> float:
    """Estimated seconds for one process to compile ``units``, settling first: each
    group's first step pays for its drift, unless settling compiled that drift."""
    cost = SETTLE_COST if "settle" in units else 0.0
    compiled = {_group("settle")} if "settle" in units else set()
    for unit in units:
        if unit == "settle":
            continue
        cost += NEXT_STEP_COST if _group(unit) in compiled else FIRST_STEP_COST
        compiled.add(_group(unit))
    return cost


def share(worker: int, workers: int) -> list:
    """The steps (``"settle"`` or a Features) that process ``worker`` of ``workers`` compiles:
    of every way to share the steps out, the one whose longest share is shortest (a
    group's steps may go to several processes, each compiling its drift). A process
    that pytest-xdist started to replace a crashed one (``worker`` >= ``workers``)
    takes the share of the one it replaces, from the cache its work left."""
    units = _units()
    best = None
    for owners in itertools.product(range(workers), repeat=len(units)):
        shares = [[unit for unit, owner in zip(units, owners) if owner == k] for k in range(workers)]
        longest = max(_cost(part) for part in shares)
        if best is None or longest < best[0]:
            best = (longest, shares)
    return best[1][worker % workers]


def _lattice_bed(spec: BedSpec) -> BedArrays:
    """One layer of d50 grains on the plane in a square lattice over the box of ``spec``."""
    from bedsim.bed.arrays import SUPPORT_NONE, SUPPORT_PLANE

    d = spec.grains.d50
    across = int(spec.length_x // d)
    along = int(spec.length_y // d)
    x, y = np.meshgrid((np.arange(across) + 0.5) * spec.length_x / across,
                       (np.arange(along) + 0.5) * spec.length_y / along, indexing="ij")
    n = x.size
    supports = np.full((n, 3), SUPPORT_NONE, dtype=np.int32)
    supports[:, 0] = SUPPORT_PLANE
    return BedArrays(x=x.ravel(), y=y.ravel(), z=np.full(n, 0.5 * d), diameter=np.full(n, d),
                     state=np.zeros(n, dtype=np.int8), supports=supports, surface=np.ones(n, dtype=bool))


def compile_step(unit) -> None:
    """Compile (or load from the cache) what the suite calls for ``unit``: the settling
    step for ``"settle"``, else the transport step of that Features with its set-up."""
    if unit == "settle":
        from bedsim.bed.settle import settle_bed

        settle_bed(SettleConfig(bed=_BOX))
        return
    from bedsim.config.run_models import RunConfig
    from bedsim.sweep.execute import compile_scene

    config = RunConfig.model_validate({"bed": _BOX.model_dump(), "flow": {"tau_star": 0.2}})
    compile_scene(config, _lattice_bed(_BOX), _BOX, unit)


def compile_share_and_wait(worker: int, workers: int, folder: Path) -> None:
    """Compile this process's share, then wait (at most WAIT_LIMIT s) until every other
    process has compiled its own; each marks it done in ``folder``, shared by the run."""
    folder.mkdir(exist_ok=True)
    try:
        for unit in share(worker, workers):
            compile_step(unit)
    finally:
        (folder / f"{worker}.done").touch()
    deadline = time.monotonic() + WAIT_LIMIT
    while time.monotonic() < deadline:
        if all((folder / f"{k}.done").exists() for k in range(workers)):
            return
        time.sleep(0.5)


def xdist_worker() -> tuple[int, int] | None:
    """(this worker, workers) under pytest-xdist, else None."""
    name = os.environ.get("PYTEST_XDIST_WORKER")
    if not name:
        return None
    return int(name.removeprefix("gw")), int(os.environ["PYTEST_XDIST_WORKER_COUNT"])
