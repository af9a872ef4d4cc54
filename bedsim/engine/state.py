"""The engine's state: one structure of flat arrays, and the physical parameters.

Both are named tuples, which numba passes to compiled code as they are; the arrays
inside are mutated in place. The arrays are declared once, in ``GRAIN_FIELDS``
(``engine.fields``), and the slots of the counters and momentum accumulators in the
``Counter`` and ``Momentum`` enums. Units are SI throughout.
"""

from __future__ import annotations

import math

from collections import namedtuple

import numpy as np

# the state and support codes, re-exported here for the kernels
from bedsim.codes import MAX_SUPPORTS, MOBILE, NO_SUPPORT, PLANE, STATIC  # noqa: F401
from bedsim.codes import STANDARD_GRAVITY, carried_counts
from bedsim.engine.cells import Geometry, fill_grid, make_grid
from bedsim.engine.features import EVERYTHING, grain_switches
from bedsim.engine.fields import CELL, GRAIN, Field, Slot, build_state

# ev_partner codes other than a grain index
EVENT_NONE = -1
EVENT_PLANE = -2
EVENT_CELL = -3


class Counter(Slot):
    """The counters (int64) the engine adds to in ``Grains.counters``, one index each; the
    lower-case member names are their names everywhere else (``COUNTER_NAMES``: run.nc,
    summary.json, the benchmarks)."""

    GRAIN_COLLISIONS = 0, "1", "collisions between two moving grains"
    STATIC_COLLISIONS = 1, "1", "collisions of a moving grain with a static one"
    PLANE_COLLISIONS = 2, "1", "collisions with the plane z = 0"
    PLASTIC_CONTACTS = 3, "1", "contacts approached slower than the plastic speed, in the drift"
    DEPOSITIONS = 4, "1", "grains that came to rest"
    CELL_CROSSINGS = 5, "1", "moves of a grain into the next cell"
    EVENT_CAP_HITS = 6, "1", "grains halted by the per-step event cap"
    STALE_EVENTS = 7, "1", "predicted events dropped because the partner had changed"
    STEPS = 8, "1", "steps taken"
    ENTRAINMENTS_DRAG = 9, "1", "static grains entrained by the flow's drag"
    ENTRAINMENTS_IMPACT = 10, "1", "static grains dislodged by an impact"
    JAMMED_DEPOSITS = 11, "1", "grains of jammed groups brought to rest where they were"
    ENERGY_GAINS = 12, "1", "collisions or solves that gained kinetic energy (the energy audit)"
    ENDURING_CONTACTS = 13, "1", "slow contacts solved together before the drifts"
    CONTACT_SWEEPS = 14, "1", "projected Gauss-Seidel sweeps of those solves"


N_COUNTERS = len(Counter)
COUNTER_NAMES = tuple(member.name.lower() for member in Counter)
"""The counters' names, in index order."""


class Momentum(Slot):
    """The streamwise momentum accumulators in ``Grains.momentum``, one index each: what
    the moving grains gain from drag in the half-kicks, and where they lose it (every
    member but SUPPLY is a part of the loss; run.nc's ``tau_<name>``). Momentum counts
    the added mass: M = m (s + Cm) / s."""

    SUPPLY = 0, "kg m s-1", "gained from the fluid's drag"
    LOSS_BED = 1, "kg m s-1", ("given to the static bed and the plane: rebounds, resting contacts, "
                               "contact solves, impacts")
    LOSS_PAIRS = 2, "kg m s-1", ("lost in mobile-mobile collisions (eq. 2.2 as printed; zero at "
                                 "round-off under newton)")
    LOSS_DEPOSITION = 3, "kg m s-1", "carried away by grains that come to rest"
    LOSS_HALTS = 4, "kg m s-1", "removed by the event cap's halts"


N_MOMENTUM = len(Momentum)
LOSS_PARTS = tuple(member for member in Momentum if member is not Momentum.SUPPLY)
"""The accumulators that together make the moving grains' momentum loss."""

N_EVENT_BINS = 12
"""Bins of g.event_histogram: a grain-step of n events counts in bin n.bit_length()
(0; 1; 2-3; 4-7; ...; 512-1023), the last holding 1024 and more (``event_bin_labels``)."""

OVERLAP_PER_STEP = 1e-4
"""Most overlap, in smallest diameters, that the at-rest approach speed may add per step (1)."""
APPROACH_EPSILON_FACTOR = 5e-4
"""Touching grains approaching slower than this times g' dt are taken as at rest (1)."""
PLASTIC_SPEED_FLOOR = 0.01
"""Least plastic and rest speed at any step (m/s): for light grains, where g' is small."""
REST_TIME = 2.0e-3
"""Time of free fall that sets the default rest speed, 3 g' REST_TIME (s): the default
step, so that the rest speed of a run at 2 ms is what its step alone gives."""

_F8, _I8, _I4, _I1, _B = np.float64, np.int64, np.int32, np.int8, np.bool_

GRAIN_FIELDS = (
    Field("pos", _F8, (GRAIN, 3), "m", "centre position at the grain's local time"),
    Field("vel", _F8, (GRAIN, 3), "m s-1", "velocity", 0.0),
    Field("t_local", _F8, (GRAIN,), "s", "time within the step at which pos holds", 0.0),
    Field("diameter", _F8, (GRAIN,), "m", "diameter"),
    Field("mass", _F8, (GRAIN,), "kg", "mass"),
    Field("state", _I1, (GRAIN,), "1", "STATIC or MOBILE; grains not yet released are STATIC and not in the grid"),
    Field("in_play", _B, (GRAIN,), "1", "released into the domain"),
    Field("supports", _I4, (GRAIN, MAX_SUPPORTS), "1", "grains (or PLANE) a static grain rests on; NO_SUPPORT"),
    Field("n_carried", _I4, (GRAIN,), "1", "grains resting on this one"),
    Field("count", _I8, (GRAIN,), "1", "changes of trajectory or state, for event validation", 0),
    Field("ev_time", _F8, (GRAIN,), "s", "time of the next event", np.inf),
    Field("ev_partner", _I8, (GRAIN,), "1", "partner grain of the next event, or an EVENT_* code", EVENT_NONE),
    Field("ev_partner_count", _I8, (GRAIN,), "1", "partner's count when the event was predicted", 0),
    Field("ev_axis", _I8, (GRAIN,), "1", "for a cell crossing: 2 axis + (1 if upward)", 0),
    Field("events_in_step", _I8, (GRAIN,), "1", "events handled for the grain this step", 0),
    Field("events_peak", _I8, (GRAIN,), "1", "most events handled for it in one earlier step of this rule window", 0),
    Field("heap", _I8, (GRAIN,), "1", "event queue: grains in heap order", 0),
    Field("heap_where", _I8, (GRAIN,), "1", "each grain's position in the heap, -1 when not queued", -1),
    Field("heap_size", _I8, (1,), "1", "grains queued", 0),
    Field("mobile", _I8, (GRAIN,), "1", "indices of moving grains, first n_mobile[0] used"),
    Field("n_mobile", _I8, (1,), "1", "moving grains"),
    Field("head", _I8, (CELL,), "1", "cell grid: first grain of each cell, -1 when empty"),
    Field("nxt", _I8, (GRAIN,), "1", "cell grid: next grain in the grain's cell, -1 at the end"),
    Field("prv", _I8, (GRAIN,), "1", "cell grid: previous grain in the grain's cell, -1 at the start"),
    Field("cell", _I8, (GRAIN,), "1", "cell grid: the grain's cell, -1 when not in the grid"),
    Field("geometry", _F8, (len(Geometry),), "m", "cell edges hx, hy, hz and domain lengths Lx, Ly, by Geometry"),
    Field("dims", _I8, (3,), "1", "cells along x, y and z: ncx, ncy, ncz"),
    Field("exposure", _F8, (GRAIN,), "1", "flow exposure E in [0, 1]", 1.0),
    Field("layer_velocity", _F8, (1,), "m s-1", "saltation-layer fluid velocity U_s", 0.0),
    Field("counters", _I8, (N_COUNTERS,), "1", "event counters, by Counter", 0),
    Field("scratch_flags", _B, (GRAIN,), "1", "scratch marks, all False between uses", False,
          checkpointed=False),
    Field("momentum", _F8, (N_MOMENTUM,), "kg m s-1", "streamwise momentum accumulators, by Momentum", 0.0),
    Field("changed", _I8, (GRAIN,), "1", "grains that deposited or were entrained since the last look", 0),
    Field("n_changed", _I8, (1,), "1", "grains listed in changed", 0),
    Field("changed_flags", _B, (GRAIN,), "1", "True for the grains listed in changed", False),
    Field("stuck", _I8, (GRAIN,), "1",
          "consecutive rule windows in which the grain was halted or all but still", 0),
    Field("drift_start", _F8, (GRAIN, 3), "m", "position at the start of the rule window", 0.0),
    Field("event_histogram", _I8, (N_EVENT_BINS,), "1",
          "moving grain-steps by events in the step (event_bin_labels)", 0),
)
"""The grain engine's state, one declaration per array (``engine.fields``): the
``Grains`` fields in order, their dtypes, shapes, units and meanings, what a fresh
state holds (``make_grains`` computes the rest) and what a checkpoint keeps."""

Grains = namedtuple("Grains", [field.name for field in GRAIN_FIELDS])
"""The grain engine's state: the arrays of ``GRAIN_FIELDS``, mutated in place."""

PHYSICS_FIELDS = (
    Field("time_step", float, None, "s", "the step dt"),
    Field("restitution", float, None, "1", "restitution coefficient Rn"),
    Field("collision_model", int, None, "1", "contacts.MODEL_* code"),
    Field("plastic_speed", float, None, "m s-1", "approach speed below which a contact is plastic, and "
          "the speed below which a held grain deposits: the rest speed"),
    Field("contact_gap", float, None, "m", "surface gap counted as touching in a resting contact"),
    Field("contact_gap_relative", float, None, "1", "cap on that gap, relative to the pair's sum of radii"),
    Field("hold_tolerance", float, None, "1", "relative residual accepted by the hold test"),
    Field("viscosity", float, None, "m2 s-1", "kinematic viscosity nu"),
    Field("inertia", float, None, "1", "s + Cm"),
    Field("relative_density", float, None, "1", "s"),
    Field("buoyancy", np.float64, (3,), "m s-2", "reduced gravity (s - 1) g / (s + Cm), downward"),
    Field("drag_law", int, None, "1", "drag.DRAG_* code"),
    Field("exposure_scales_drag", bool, None, "1",
          "the exposure E scales the drag (eq. 2.1 as printed), not the fluid velocity"),
    Field("capture_on_plane", bool, None, "1", "settling: a grain reaching z = 0 stays there"),
    Field("partial_jams", bool, None, "1", "a slow group's members stuck for STUCK_WINDOWS windows rest on their own"),
    Field("max_events", int, None, "1", "events per grain per step before the grain is halted for the step"),
    Field("window_steps", int, None, "1", "steps in a rule window of the jam rule, about rest_time"),
    Field("approach_epsilon", float, None, "m s-1", "approach speed of touching grains taken as zero"),
    Field("impact_threshold", float, None, "m s-1",
          "speed above which a struck surface grain is dislodged; inf: never"),
    Field("momentum_scale", float, None, "1", "(s + Cm) / s: momentum with added mass per unit grain momentum"),
    Field("features", None, None, "1", "engine.features.GrainSwitches: the grain engine's processes compiled in"),
)
"""The grain engine's physical and numerical parameters, one declaration each
(``engine.fields``); ``make_physics`` computes them."""

Physics = namedtuple("Physics", [field.name for field in PHYSICS_FIELDS])
"""The parameters of ``PHYSICS_FIELDS``, read by every kernel."""


def make_physics(
    *,
    time_step,
    restitution,
    collision_model,
    grain_density,
    fluid_density,
    viscosity,
    drag_law,
    added_mass=0.5,
    gravity=STANDARD_GRAVITY,
    capture_on_plane=False,
    partial_jams=False,
    plastic_speed_floor=PLASTIC_SPEED_FLOOR,
    rest_speed=None,
    rest_time=None,
    contact_gap_relative=1e-3,
    hold_tolerance=1e-7,
    max_events=1000,
    impact_threshold=np.inf,
    smallest_diameter=None,
    exposure_scales_drag=False,
    features=EVERYTHING,
):
    """Physical and numerical parameters for the engine (SI units).

    The plastic (resting-contact) speed is max(plastic_speed_floor, rest_speed, 3 g' dt)
    with g' = (s - 1) g / (s + Cm): a contact approached no slower than it is an impact, a
    slower one a resting contact (docs/model.md: collisions); the same speed is the rest speed
    below which a held grain deposits. rest_speed (m/s) is the model's own threshold
    and does not move with the step (``default_rest_speed`` gives the runs' default);
    3 g' dt, a few steps of free fall, is the least the integrator needs: a slower
    threshold would let a resting grain bounce ever faster on its supports within a
    step. None (settling) leaves only the step's bound. With t_c = max(dt, rest_time)
    (dt when rest_time is None), a resting contact counts every static grain within
    min(g' t_c^2, contact_gap_relative * (r_a + r_b)) of touching: at least the distance
    a grain at rest falls in one step, so that a grain gliding in a pocket from one
    support to the next is seen touching all of them. Touching grains approaching
    slower than APPROACH_EPSILON_FACTOR g' t_c are taken as at rest relative to each
    other: this ends the geometric train of ever smaller plastic contacts in a pile
    within a few dozen events, while the overlap it allows grows by at most that speed
    times dt per step. rest_time (s; runs give REST_TIME) keeps both tolerances, like
    the rest speed, the same at every step below it: were they to shrink with the step,
    a smaller step would change the contact model, and resting grains would chatter
    through ever more events (the first 0.08 s of a run at 0.125 ms took 369 s with
    tolerances tied to the step, 4 s without). For the same reason the jam rule
    (``jam.deposit_slow_clusters``) looks at the grains' motion over rule windows of
    ``window_steps`` steps, the whole number of steps nearest rest_time (one step at
    and above it, and whenever rest_time is None): counted in steps, it jammed grains
    four times as soon, and at four times the speed, at 0.5 ms as at 2 ms. The halt of
    a grain after max_events events in one step (``drift.halt``) stays a bound on the
    work of a step: a grain resting on its supports has a contact or so each step, so
    its events in a fixed time grow as 1/dt, and a cap per window would halt resting
    grains at small steps.
    smallest_diameter (m): when given, that approach speed is also at most
    OVERLAP_PER_STEP * smallest_diameter / dt, so that for fine grains at a large step
    the overlap it allows stays a small fraction of a diameter.
    partial_jams: the jam rule brings to rest the stuck members of a slow group even
    while another member still creeps (``jam.deposit_slow_clusters``); settling
    turns it on for a batch that will not come to rest.
    impact_threshold (m/s): a static surface grain struck hard enough to leave its pocket
    faster than this is dislodged (entrainment by impact, docs/model.md: entrainment and deposition); inf never.
    exposure_scales_drag: a grain's exposure E scales its drag, E (3 Cd / (4 d)) |u_r| u_r
    with u_r = U_s e_x - u (eq. 2.1 as printed); False: E scales the fluid velocity it
    sees, u_r = E U_s e_x - u (the paper's sec. 2e; ``drag.exposed_flow``).
    features: the optional processes compiled into the step (``engine.features``;
    default every one); Physics keeps the grain engine's switches, ``make_surface_flow`` the flow's.
    """
    s = grain_density / fluid_density
    inertia = s + added_mass
    g_eff = reduced_gravity(grain_density, fluid_density, added_mass, gravity)
    plastic = max(plastic_speed_floor, 3.0 * g_eff * time_step)
    if rest_speed is not None:
        plastic = max(plastic, rest_speed)
    contact_time = time_step if rest_time is None else max(time_step, rest_time)
    window_steps = 1 if rest_time is None else max(1, round(rest_time / time_step))
    epsilon = APPROACH_EPSILON_FACTOR * g_eff * contact_time
    if smallest_diameter is not None:
        epsilon = min(epsilon, OVERLAP_PER_STEP * smallest_diameter / time_step)
    return build_state(Physics, PHYSICS_FIELDS, {}, dict(
        time_step=time_step,
        restitution=restitution,
        collision_model=collision_model,
        plastic_speed=plastic,
        contact_gap=g_eff * contact_time**2,
        contact_gap_relative=contact_gap_relative,
        hold_tolerance=hold_tolerance,
        viscosity=viscosity,
        inertia=inertia,
        relative_density=s,
        buoyancy=[0.0, 0.0, -g_eff],
        drag_law=drag_law,
        exposure_scales_drag=exposure_scales_drag,
        capture_on_plane=capture_on_plane,
        partial_jams=partial_jams,
        max_events=max_events,
        window_steps=window_steps,
        approach_epsilon=max(epsilon, 1e-12),
        impact_threshold=impact_threshold,
        momentum_scale=inertia / s,
        features=grain_switches(features),
    ))


def reduced_gravity(grain_density, fluid_density, added_mass=0.5, gravity=STANDARD_GRAVITY):
    """g' = (s - 1) g / (s + Cm) (m/s^2): a grain's acceleration from rest in still
    fluid, with s = grain_density / fluid_density (kg m-3)."""
    s = grain_density / fluid_density
    return (s - 1.0) * gravity / (s + added_mass)


def default_rest_speed(grain_density, fluid_density, added_mass=0.5, gravity=STANDARD_GRAVITY):
    """The default plastic and rest speed of a run (m/s): 3 g' REST_TIME, at least
    PLASTIC_SPEED_FLOOR (0.0308 m/s for quartz in water); densities in kg m-3."""
    return max(PLASTIC_SPEED_FLOOR, 3.0 * reduced_gravity(grain_density, fluid_density, added_mass, gravity)
               * REST_TIME)


def make_grains(pos, diameter, grain_density, length_x, length_y, *, state=None, in_play=None,
                supports=None, height=None):
    """Build the engine state from centre positions (float64 (n, 3), m) and diameters (m).

    state: int8 (n,) (default all STATIC); in_play: bool (n,) grains present in the domain
    (default all); supports: int32 (n, 3) (default none). The cell edge is the largest
    diameter; ``height`` (m) sizes the z layers (default the highest grain + 2 cells).
    Every other array starts as ``GRAIN_FIELDS`` declares it.
    """
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    diameter = np.ascontiguousarray(diameter, dtype=np.float64)
    n = diameter.shape[0]
    state = np.zeros(n, dtype=np.int8) if state is None else np.asarray(state, dtype=np.int8)
    in_play = np.ones(n, dtype=bool) if in_play is None else np.ascontiguousarray(in_play, dtype=bool)
    if supports is None:
        supports = np.full((n, MAX_SUPPORTS), NO_SUPPORT, dtype=np.int32)
    supports = np.asarray(supports, dtype=np.int32)
    cell_size = float(diameter.max())
    if height is None:
        height = float(pos[:, 2].max()) + 2 * cell_size if n else cell_size
    head, nxt, prv, cell, geometry, dims = make_grid(length_x, length_y, cell_size, height, n)
    fill_grid(head, nxt, prv, cell, pos, in_play, geometry, dims)
    # the C library's pow, as numba's kernels use: numpy's array power dispatches on the
    # CPU (SVML on AVX-512) and would give other masses, and so other runs, elsewhere
    mass = grain_density * np.pi / 6.0 * np.array([math.pow(d, 3) for d in diameter])
    mobile = np.flatnonzero((state == MOBILE) & in_play).astype(np.int64)
    mobile_buf = np.zeros(n, dtype=np.int64)
    mobile_buf[: mobile.size] = mobile
    return build_state(Grains, GRAIN_FIELDS, {GRAIN: n, CELL: head.size}, dict(
        pos=pos, diameter=diameter, mass=mass, state=state, in_play=in_play, supports=supports,
        n_carried=carried_counts(supports, pos[:, 2]), mobile=mobile_buf, n_mobile=[mobile.size],
        head=head, nxt=nxt, prv=prv, cell=cell, geometry=geometry, dims=dims))


def event_bin_labels() -> list[str]:
    """The ranges of events per grain-step that g.event_histogram counts: "0", "1",
    "2-3", "4-7", ..., "1024+"."""
    labels = ["0"]
    for k in range(1, N_EVENT_BINS):
        lo, hi = 2 ** (k - 1), 2**k - 1
        labels.append(f"{lo}+" if k == N_EVENT_BINS - 1 else (f"{lo}" if lo == hi else f"{lo}-{hi}"))
    return labels


def counters_dict(grains):
    """The engine's event counters as a plain dict of ints."""
    return {name: int(grains.counters[k]) for k, name in enumerate(COUNTER_NAMES)}
