"""What a stretch of a run measured, computed in one place from the engine's tallies.

The engine keeps running tallies: per-step interval sums in ``SurfaceFlow.acc`` (by
``surface_flow.Accumulator``), cumulative counters in ``Grains.counters`` (by ``state.Counter``)
and cumulative streamwise momentum exchanges in ``Grains.momentum`` (by ``state.Momentum``,
kg m/s).
Everything a run reports over an interval, and every total over a whole run, is made
here from those: the transport rate phi, the momentum budget and its parts, the
counts of collisions, entrainments and depositions. ``bedsim run``, the convergence
and stability checks and the benchmarks all read them from here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bedsim.engine.surface_flow import Accumulator
from bedsim.engine.state import LOSS_PARTS, Counter, Momentum
from bedsim.engine.transport import mobile_momentum_x

__all__ = ["LOSS_VARIABLES", "SUMS_STATE", "Tallies", "IntervalSums", "momentum_budget", "collision_count",
           "entrainment_count"]

LOSS_VARIABLES = {f"tau_{part.name.lower()}": part for part in LOSS_PARTS}
"""The parts of tau_collision_loss (run.nc's tau_loss_bed, ...), each from its engine
accumulator (``state.LOSS_PARTS``)."""

SUMS_STATE = ("momentum", "counters", "mobile_momentum", "mobile_ux_sum", "grain_steps", "steps")
"""IntervalSums attributes that a checkpoint keeps (as ``sampler_<name>``)."""


def collision_count(counters: np.ndarray) -> int:
    """Collisions of moving grains with moving grains, static grains and the plane (1),
    from a vector of engine counters (``Grains.counters`` or a difference of two)."""
    return int(counters[Counter.GRAIN_COLLISIONS] + counters[Counter.STATIC_COLLISIONS] + counters[Counter.PLANE_COLLISIONS])


def entrainment_count(counters: np.ndarray) -> int:
    """Entrainments by drag and by impact (1), from a vector of engine counters."""
    return int(counters[Counter.ENTRAINMENTS_DRAG] + counters[Counter.ENTRAINMENTS_IMPACT])


@dataclass(frozen=True)
class Tallies:
    """The engine's cumulative tallies at one moment: the momentum exchanges (kg m/s,
    by ``state.Momentum``), the counters (1, by ``state.Counter``) and the streamwise momentum of the
    moving grains, added mass included (kg m/s)."""

    momentum: np.ndarray
    counters: np.ndarray
    mobile_momentum: float

    @classmethod
    def of(cls, scene) -> Tallies:
        """Copies of ``scene``'s tallies now."""
        g = scene.grains
        return cls(g.momentum.copy(), g.counters.copy(), mobile_momentum_x(g, scene.physics))


def momentum_budget(before: Tallies, after: Tallies, scale: float = 1.0) -> dict[str, float]:
    """The streamwise momentum budget of the moving grains between two tallies, each
    figure times ``scale`` (1: kg m/s; 1 / (area x duration): Pa).

    Returns supply (gained from the drag), the loss parts (``LOSS_VARIABLES``), their
    sum ``loss``, ``change`` (of the moving grains' momentum) and ``residual`` =
    supply - loss - change, which closes to round-off.
    """
    d_m = after.momentum - before.momentum
    supply = d_m[Momentum.SUPPLY] * scale
    parts = {name: d_m[index] * scale for name, index in LOSS_VARIABLES.items()}
    loss = sum(parts.values())
    change = (after.mobile_momentum - before.mobile_momentum) * scale
    return {"supply": supply, **parts, "loss": loss, "change": change, "residual": supply - loss - change}


class IntervalSums:
    """Turns the engine's interval sums into one record of ``RUN_VARIABLES`` per
    interval, and keeps the run's totals: steps, and the sums over steps of the moving
    grains and of their u_x.

    Made at the start of a simulation: the interval sums (``SurfaceFlow.acc``) start from zero
    there, unless it starts inside an interval (``partial``: a run resumed from a
    checkpoint written inside one, whose sums of the interval so far the scene holds).
    """

    def __init__(self, scene, partial: bool = False):
        self.scene = scene
        self.area = scene.flow.area
        self.dt = scene.physics.time_step
        self.phi_scale = scene.phi_scale
        if not partial:
            scene.flow.acc[:] = 0.0
        start = Tallies.of(scene)
        self.momentum = start.momentum
        self.counters = start.counters
        self.mobile_momentum = start.mobile_momentum
        self.mobile_ux_sum = 0.0  # sum over steps and moving grains of u_x (m/s)
        self.grain_steps = 0.0  # sum over steps of the moving-grain count (1)
        self.steps = 0  # steps sampled (1)

    def saved(self) -> dict[str, Any]:
        """What a checkpoint keeps of these sums (``SUMS_STATE``)."""
        return {name: getattr(self, name) for name in SUMS_STATE}

    def restore(self, saved: Mapping[str, np.ndarray]) -> None:
        """Take up the sums ``saved`` (as read back from a checkpoint: arrays, or 0-d arrays for numbers)."""
        for name in SUMS_STATE:
            value = saved[name]
            setattr(self, name, value.copy() if value.ndim else value.item())

    @property
    def tallies(self) -> Tallies:
        """The tallies at the end of the last interval sampled."""
        return Tallies(self.momentum, self.counters, self.mobile_momentum)

    def sample(self) -> dict[str, float | int]:
        """The record of the interval just run (SI units, see ``RUN_VARIABLES``);
        resets the interval sums."""
        scene = self.scene
        acc = scene.flow.acc
        steps = acc[Accumulator.STEPS]
        duration = steps * self.dt
        per_area_time = 1.0 / (self.area * duration)
        now = Tallies.of(scene)
        budget = momentum_budget(self.tallies, now, per_area_time)
        d_c = now.counters - self.counters
        q = acc[Accumulator.VOLUME_FLUX] / steps
        coupled = scene.features.coupled_flow is not None
        record = {
            "transport_rate": q,
            "mass_transport_rate": scene.grain_density * q,
            "phi": q / self.phi_scale,
            "n_mobile": acc[Accumulator.N_MOBILE] / steps,
            "mobile_velocity_x": (acc[Accumulator.MOBILE_UX] / acc[Accumulator.N_MOBILE]
                                  if acc[Accumulator.N_MOBILE] > 0 else math.nan),
            "layer_velocity": acc[Accumulator.LAYER_VELOCITY] / steps,
            "layer_thickness": acc[Accumulator.LAYER_THICKNESS] / steps if coupled else math.nan,
            "tau_applied": scene.applied_stress if coupled else math.nan,
            "tau_drag_total": acc[Accumulator.DRAG_TOTAL] / steps if coupled else math.nan,
            "tau_drag_mobile": budget["supply"],
            "tau_collision_loss": budget["loss"],
            **{name: budget[name] for name in LOSS_VARIABLES},
            "mobile_momentum_rate": budget["change"],
            "momentum_budget_residual": budget["residual"],
            "entrainments_drag": int(d_c[Counter.ENTRAINMENTS_DRAG]),
            "entrainments_impact": int(d_c[Counter.ENTRAINMENTS_IMPACT]),
            "depositions": int(d_c[Counter.DEPOSITIONS]),
            "collisions": collision_count(d_c),
        }
        self.momentum = now.momentum
        self.counters = now.counters
        self.mobile_momentum = now.mobile_momentum
        self.mobile_ux_sum += acc[Accumulator.MOBILE_UX]
        self.grain_steps += acc[Accumulator.N_MOBILE]
        self.steps += int(steps)
        acc[:] = 0.0
        return record
