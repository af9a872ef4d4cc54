"""Compiling the suite's scene steps once, shared out between the test processes.

Most of a fresh suite's time is numba compiling the steps of its scenes: one per set
of compiled-in processes (``engine.features``), a minute or two each on one core.
Run in several processes (``pytest -n``), every process would compile every step its
tests need, most of them twice. Instead, before any test runs, each process compiles
its share of the steps into the shared numba cache and waits for the others; every
test then loads its step from the cache.

A share is a group of steps with the same grain-engine switches (they share one
compiled drift, ``engine.features``); groups go to processes longest first. A step
left out of the list is still compiled by the test that needs it, only later.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from bedsim.bed.arrays import BedArrays
from bedsim.config.models import BedSpec, SettleConfig, SettlingSpec
from bedsim.engine.features import grain_switches, make_features

SUITE_FEATURES = (
    make_features(energy_audit=False),  # transport runs: the default step
    make_features(sheltering=False, energy_audit=False),  # shelter length 0
    make_features(coupled_flow=False, impact_entrainment=False, mobile_collisions=False,
                  energy_audit=False),  # saltation, one grain
    make_features(coupled_flow=False, impact_entrainment=False, energy_audit=False),  # several grains
    make_features(coupled_flow=False),  # the general step of the saltation scenes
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
    """The steps ``bedsim check stability`` compiles: each case's, with the energy audit."""
    from bedsim.numerical_checks.stability import CASES, _config
    from bedsim.run.scene import scene_features

    return [scene_features(_config(case), energy_audit=True) for case in CASES]


def _groups() -> list[tuple[float, str, list]]:
    """(estimated seconds, name, steps) per grain-switch group, settling in the group
    of the general step (its drift is the general one); longest first."""
    features = list(dict.fromkeys([*SUITE_FEATURES, *_stability_features()]))
    settling = grain_switches(make_features())
    groups: dict = {}
    for f in features:
        groups.setdefault(grain_switches(f), []).append(f)
    groups.setdefault(settling, [])
    out = []
    for switches, steps in groups.items():
        with_settling = switches == settling
        cost = SETTLE_COST if with_settling else 0.0
        for k in range(len(steps)):
            cost += NEXT_STEP_COST if with_settling or k > 0 else FIRST_STEP_COST
        out.append((cost, repr(switches), (["settle"] if with_settling else []) + steps))
    return sorted(out, key=lambda item: (-item[0], item[1]))


def share(worker: int, workers: int) -> list:
    """The steps (``"settle"`` or a Features) that process ``worker`` of ``workers`` compiles.
    A process that pytest-xdist started to replace a crashed one (``worker`` >= ``workers``)
    takes the share of the one it replaces, from the cache its work left."""
    worker %= workers
    loads = [0.0] * workers
    shares: list[list] = [[] for _ in range(workers)]
    for cost, _, units in _groups():
        k = loads.index(min(loads))
        loads[k] += cost
        shares[k].extend(units)
    return shares[worker]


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
