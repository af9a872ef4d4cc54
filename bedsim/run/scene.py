"""The model of a run: the engine state of one scene (grains from the stored bed,
physics, flow), which advances itself by whole time steps (``Scene.advance``); the
clock, the outputs and the callbacks are the Simulation's (``run.simulation``).

``transport``: every grain of the bed may move; the flow is coupled (eq. 2.4),
entrainment by drag and by impact and deposition all act.
``saltation``: the bed is frozen and the flow fixed at the scene's U_s; only the
grains the scene releases above the bed move (no fluid feedback, no bed entrainment).

``scene_features`` chooses what the compiled step contains (``engine.features``), so a
scene pays nothing for a process it cannot use: the saltation scene has no coupled
flow and no entrainment by impact (its bed is frozen; a released grain that comes to
rest is still entrained again by drag); shelter length 0 leaves out the sheltering code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from bedsim import compile_ahead
from bedsim.bed.arrays import BedArrays
from bedsim.compile_ahead import StepCompile
from bedsim.config.run_models import STANDARD_GRAVITY
from bedsim.engine.contacts import COLLISION_MODEL_CODES
from bedsim.engine.drag import DRAG_LAW_CODES
from bedsim.engine.drift import drift
from bedsim.engine.enduring import resolve_enduring_contacts
from bedsim.engine.features import Features, combined, make_features
from bedsim.engine.jam import deposit_slow_clusters
from bedsim.engine.layer import static_bed_layer_velocity
from bedsim.engine.shelter import (
    mark_previous_wakes,
    mark_wakes,
    update_mobile_exposures,
)
from bedsim.engine.state import (
    MOBILE,
    REST_TIME,
    STATIC,
    Grains,
    Physics,
    default_rest_speed,
    make_grains,
    make_physics,
)
from bedsim.engine.step import kick_all
from bedsim.engine.surface_flow import SurfaceFlow, make_surface_flow
from bedsim.engine.transport import (
    _NO_RECORDS,
    accumulate,
    flow_and_entrainment,
    prepare,
    process_changed,
    run_transport_steps,
    run_transport_steps_tracking,
    update_flagged,
)

GRID_HEADROOM_DIAMETERS = 25.0
"""Cell layers above the bed's top, in largest diameters: room for saltating grains (1)."""


@dataclass
class Scene:
    """The engine state of one run and what it was built from."""

    grains: Grains
    physics: Physics
    flow: SurfaceFlow
    kind: str
    applied_stress: float  # tau_0 (Pa)
    tau_star: float  # (1)
    d50: float  # (m)
    grain_density: float  # (kg/m^3)
    tracked: np.ndarray  # int64 grain indices whose trajectories are recorded
    initial_layer_velocity: float  # U_s(0) (m/s)
    equilibrium_layer_velocity: float  # static-bed root (m/s), NaN when not computed
    model_rest_speed: float  # the rest speed the config asks for, before the step's bound (m/s)
    step_compile: StepCompile | None = None  # the step's compile on two cores, to finish before the first step

    @property
    def phi_scale(self) -> float:
        """sqrt((s - 1) g d50^3) (m^2/s): the volume flux per unit width at phi = 1."""
        s = self.grain_density / self.flow.fluid_density
        return math.sqrt((s - 1.0) * STANDARD_GRAVITY * self.d50**3)

    @property
    def rest_speed_raised(self) -> bool:
        """True when the engine raised the plastic and rest speed above the config's: to
        3 g' dt at a step above 2 ms (or to the 0.01 m/s floor), to stay stable."""
        return self.physics.plastic_speed > self.model_rest_speed

    @property
    def features(self) -> Features:
        """The processes compiled into this scene's step (``engine.features``)."""
        return combined(self.physics.features, self.flow.features)

    def _compiled(self) -> None:
        """Finish the step's compile on two cores, if one was started (``bedsim.compile_ahead``)."""
        if self.step_compile is not None:
            self.step_compile.finish()
            self.step_compile = None

    def advance(self, n_steps: int) -> None:
        """Take ``n_steps`` transport steps of ``physics.time_step`` (s) each, in compiled code."""
        self._compiled()
        run_transport_steps(self.grains, self.physics, self.flow, n_steps)

    def advance_tracking(self, first_step: int, n_steps: int, every: int, out: np.ndarray) -> None:
        """Take ``n_steps`` steps after step number ``first_step``, and after each step
        whose number is a multiple of ``every`` put the tracked grains' x, y, z (m), u,
        v, w (m/s), state and exposure (1) into the next row of ``out``, float64
        (rows, tracked, len(TrackColumn)) (``engine.transport.TrackColumn``)."""
        self._compiled()
        run_transport_steps_tracking(self.grains, self.physics, self.flow, first_step, n_steps, every, self.tracked, out)


def scene_features(config) -> Features:
    """What the step of ``config`` (a RunConfig) needs."""
    saltation = config.scene.kind == "saltation"
    return make_features(
        coupled_flow=not saltation,
        impact_entrainment=not saltation,
        sheltering=config.shelter.length > 0.0,
    )


def rest_speed(config, grain_density: float) -> float:
    """The run's plastic and rest speed before the step's bound (m/s): ``collisions.rest_speed``,
    or 3 g' x 2 ms (at least 0.01 m/s) for the run's grains (kg m-3) and fluid when unset."""
    if config.collisions.rest_speed is not None:
        return float(config.collisions.rest_speed)
    fluid = config.fluid
    return default_rest_speed(grain_density, fluid.density, fluid.added_mass_coefficient)


def _released_grains(bed: BedArrays, diameters, release_height, length_x, length_y, rng):
    """Centres (m) of grains released at rest above the bed, spread evenly across y."""
    top = float(np.max(bed.z + 0.5 * bed.diameter))
    count = len(diameters)
    pos = np.empty((count, 3))
    for k, d in enumerate(diameters):
        pos[k, 0] = rng.random() * length_x
        pos[k, 1] = (k + 0.5) / count * length_y
        pos[k, 2] = top + release_height + 0.5 * d
    return pos


def compile_plan(grains, physics, flow, tracked):
    """``compile_ahead.start``'s arguments for a transport scene's step: its loop, the
    drift (the helper's), and the kernels the step calls besides the drift, in the
    order it calls them, each with the argument types the step gives it."""
    g, p, f = grains, physics, flow
    real, last_pass = numba.types.float64, numba.types.literal(False)  # update_flagged is typed on its literal
    # the wakes' kernels too where sheltering is compiled out: numba types both arms of
    # an ``is None`` test (so compiles what they call) before the optimiser drops one
    ahead = [(kick_all, (g, p, real)), (mark_previous_wakes, (g, f)), (resolve_enduring_contacts, (g, p)),
             (deposit_slow_clusters, (g, p, g.scratch_flags)), (process_changed, (g, p, f)), (mark_wakes, (g, f)),
             (update_flagged, (g, p, f, last_pass)), (update_mobile_exposures, (g, f)),
             (flow_and_entrainment, (g, p, f)), (accumulate, (g, f))]
    return run_transport_steps_tracking, (g, p, f, 0, 1, 2, tracked, _NO_RECORDS), (drift, (g, p, real)), ahead


def build_scene(config, bed: BedArrays, bed_spec, *, features: Features | None = None) -> Scene:
    """Engine state for ``config`` (a RunConfig) over ``bed``, whose spec (BedSpec) is ``bed_spec``.

    The step contains ``features`` (default ``scene_features(config)``, no optional
    diagnostic).
    """
    fluid = config.fluid
    if features is None:
        features = scene_features(config)
    grains_spec = bed_spec.grains
    d50 = grains_spec.d50
    rho_s = grains_spec.density
    lx, ly = bed_spec.length_x, bed_spec.length_y
    scene_spec = config.scene
    saltation = scene_spec.kind == "saltation"
    rng = np.random.default_rng(config.run.seed)
    pos = bed.positions()
    diameter = bed.diameter.astype(float)
    n_bed = diameter.shape[0]
    supports = bed.supports.astype(np.int32)
    state = np.full(n_bed, STATIC, dtype=np.int8)
    tracked = np.asarray(config.output.trajectory_grains, dtype=np.int64)
    if saltation:
        extra = np.asarray(scene_spec.grain_diameters, dtype=float)
        released = _released_grains(bed, extra, scene_spec.release_height, lx, ly, rng)
        pos = np.vstack((pos, released))
        diameter = np.concatenate((diameter, extra))
        supports = np.vstack((supports, np.full((extra.size, 3), -1, dtype=np.int32)))
        state = np.concatenate((state, np.full(extra.size, MOBILE, dtype=np.int8)))
        tracked = np.concatenate((tracked, np.arange(n_bed, n_bed + extra.size)))
    d_max = float(diameter.max())
    height = float(pos[:, 2].max()) + GRID_HEADROOM_DIAMETERS * d_max
    grains = make_grains(pos, diameter, rho_s, lx, ly, state=state, supports=supports, height=height)
    model_rest_speed = rest_speed(config, rho_s)
    physics = make_physics(
        time_step=config.run.time_step,
        restitution=config.collisions.restitution,
        collision_model=COLLISION_MODEL_CODES[config.collisions.model],
        grain_density=rho_s,
        fluid_density=fluid.density,
        viscosity=fluid.kinematic_viscosity,
        drag_law=DRAG_LAW_CODES[fluid.drag_law],
        added_mass=fluid.added_mass_coefficient,
        impact_threshold=math.inf if saltation else config.collisions.impact_threshold,
        rest_speed=model_rest_speed,
        rest_time=REST_TIME,
        smallest_diameter=float(diameter.min()),
        exposure_scales_drag=config.shelter.exposure_scales == "drag",
        features=features,
    )
    n = diameter.shape[0]
    entrainable = np.ones(n, dtype=bool)
    if saltation:
        entrainable[:n_bed] = False
        stress = 0.0
    else:
        stress = config.flow.shear_stress_pa(rho_s, d50, fluid.density)
    floor = config.flow.layer_thickness_floor or d50
    flow = make_surface_flow(n, applied_stress=stress, fluid_density=fluid.density, area=lx * ly,
                     thickness_floor=floor, shelter_length=config.shelter.length, d_max=d_max, entrainable=entrainable,
                     exposure_height=config.shelter.exposure_height or 0.0,
                     exposed_casters=config.shelter.casters == "exposed", features=features)
    step_compile = compile_ahead.start(*compile_plan(grains, physics, flow, tracked))
    prepare(grains, physics, flow)
    tau_star = stress / ((rho_s - fluid.density) * STANDARD_GRAVITY * d50)
    equilibrium = math.nan
    if saltation:
        u0 = scene_spec.layer_velocity
    else:
        surface = flow.surface[: flow.n_surface[0]]
        equilibrium = float(static_bed_layer_velocity(
            grains.diameter[surface], grains.exposure[surface], stress, lx * ly, fluid.density,
            fluid.kinematic_viscosity, DRAG_LAW_CODES[fluid.drag_law], physics.exposure_scales_drag))
        u0 = config.flow.initial_layer_velocity
        if u0 is None:
            u0 = equilibrium
    grains.layer_velocity[0] = u0
    return Scene(grains, physics, flow, scene_spec.kind, stress, tau_star, d50, rho_s, tracked,
                 float(u0), equilibrium, model_rest_speed, step_compile)
