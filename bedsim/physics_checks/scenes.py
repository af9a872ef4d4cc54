"""The beds and scenes the physics checks stand on, built in memory (nothing is written).

A bed is settled once per process for each spec (`settled_bed`); a single-grain scene is
the saltation scene of a run config (`single_grain_scene`): the bed frozen, the flow
fixed, one released grain moving. Each grain's path is recorded at every step
(`record_steps`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bedsim.bed.arrays import BedArrays
from bedsim.config.models import BedSpec
from bedsim.engine.transport import TrackColumn
from bedsim.numerical_checks.stability import BASE_BED

__all__ = ["CHECK_BED", "settled_bed", "single_grain_scene", "record_steps", "TRACK"]

CHECK_BED: dict[str, Any] = dict(BASE_BED)
"""The small bed the settling check releases its grains over: the base bed of ``bedsim
check stability``, 600 paper grains (2-8 mm) in a 30 mm box."""

TRACK = {column.name.lower(): column for column in TrackColumn}
"""Columns of a recorded path (``engine.transport.TrackColumn``), by name: position (m),
velocity (m/s), state code and exposure (1)."""

_BEDS: dict[str, tuple[BedArrays, BedSpec]] = {}
"""Beds settled in this process, by their normalised spec."""


def settled_bed(bed: dict[str, Any]) -> tuple[BedArrays, BedSpec]:
    """The bed of the ``[bed]`` table ``bed``, settled in memory once per process: (arrays, spec)."""
    from bedsim.bed.settle import settle_bed
    from bedsim.config.io import normalised_toml
    from bedsim.config.models import SettleConfig

    settle = SettleConfig.model_validate({"bed": bed})
    key = normalised_toml(settle)
    if key not in _BEDS:
        _BEDS[key] = (settle_bed(settle)[0], settle.bed)
    return _BEDS[key]


def single_grain_scene(bed: tuple[BedArrays, BedSpec], diameter: float, layer_velocity: float,
                       release_height: float, *, seed: int = 0, run: dict[str, Any] | None = None,
                       fluid: dict[str, Any] | None = None):
    """The saltation scene of one grain of ``diameter`` (m) released ``release_height`` (m)
    above the top of the frozen ``bed`` ((arrays, spec)) in a fixed layer velocity
    ``layer_velocity`` (m/s; 0: still water); seed places it along x; ``run`` and
    ``fluid`` hold further ``[run]`` and ``[fluid]`` fields (time_step, drag_law, ...).
    Returns the engine Scene."""
    from bedsim.config.run_models import RunConfig
    from bedsim.run.scene import build_scene

    arrays, spec = bed
    config = RunConfig.model_validate({
        "bed": spec.model_dump(),
        "run": {"duration": 1.0, "output_interval": 0.05, "seed": seed, **(run or {})},
        "fluid": fluid or {},
        # the scene's layer velocity must be > 0: still water is set on the built scene
        "scene": {"kind": "saltation", "layer_velocity": layer_velocity or 1.0,
                  "grain_diameters": [diameter], "release_height": release_height},
    })
    scene = build_scene(config, arrays, spec)
    scene.grains.layer_velocity[0] = layer_velocity
    return scene


def record_steps(scene, steps: int) -> np.ndarray:
    """Run ``steps`` steps of ``scene``, recording its released grain after each:
    float64 (steps, len(TRACK)), columns TRACK (x taken modulo the box)."""
    from bedsim.engine.transport import run_transport_steps_tracking

    out = np.zeros((steps, scene.tracked.size, len(TRACK)))
    rows = run_transport_steps_tracking(scene.grains, scene.physics, scene.flow, 0, steps, 1, scene.tracked, out)
    return out[:rows, 0, :]
