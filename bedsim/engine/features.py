"""Which processes a scene's compiled step contains (docs/model.md: time stepping).

A scene pays only for what it uses: a process it does not use is compiled out of the
step, not skipped by an ``if`` at run time. ``Features`` names the optional processes;
``bedsim.run.scene`` chooses them from the run config, and they travel to the kernels
in ``Physics`` and ``SurfaceFlow`` (below).

How they are compiled out. Each switch is either ``ON`` (True) or ``OFF`` (None), and
kernels test it only as ``x is not None`` (or ``is None``). Numba types a None as its
own type ``none``, so two switch sets give two argument *types*, and every kernel that
takes them is compiled once per set. In each specialisation ``x is None`` compares
types, not values: it is a constant, and the optimiser deletes the branch it rules out
together with every call in it (the tests read the machine code's LLVM to check). Each
specialisation is a separate signature of the same kernel, so ``cache=True`` stores it
on disk like any other signature and a fresh process finds it again.

Where the switches travel. A kernel is specialised on every switch its arguments can
see, so each part of the engine sees only its own: the grain engine's switches
(``GrainSwitches``: impact entrainment) travel as
``Physics.features`` (``p.features``), the flow's (``FlowSwitches``: coupled flow,
sheltering) as ``SurfaceFlow.features`` (``f.features``). The drift and the collisions take no
``SurfaceFlow``, so scenes that differ only in the flow's switches (shelter length 0, say)
share one compiled drift, the largest part of a step to compile.

Why not a factory of closures (``build_step(flags)`` capturing plain booleans)? Numba
keys a cached closure on its captured values, which works for booleans, but a step
built from specialised sub-kernels must capture those kernels, and a dispatcher
pickles differently in every process: the cache then never hits (checked with numba
0.68: each fresh process compiled again and added an entry). Types need neither.

The switches (True: the process is in the step):

- ``coupled_flow``: U_s and h_s follow the saltation-layer balance, eq. 2.4. Off: U_s
  stays at its starting value and no drag sum, height sort or layer update is done.
- ``impact_entrainment``: a static grain struck hard enough is dislodged
  (docs/model.md: entrainment and deposition). Off: every blow on a static grain follows eq. 2.3 (a frozen bed).
- ``sheltering``: wakes and exposure (eq. 2.5). Off: every exposure stays 1.

Not switches, because leaving them out saves compiling, not running
(docs/compiling.md): collisions between moving grains, which a scene of one moving grain
never reaches, and the energy audit, which counts collisions and contact solves that gain
kinetic energy (counter ``energy_gains``, read by ``bedsim check stability``) in every
run, at no cost that a timing resolves. Each switch doubles the steps a set of scenes
compiles; these two made the suite compile nine steps instead of five.

One more grain switch is not a process and not in ``Features``: ``profile``
(``GrainSwitches.profile``), off in every scene. ``make bench`` turns it on, as the
float64 array of ``engine.profile`` that the step's parts add their cycles to.
"""

from __future__ import annotations

from collections import namedtuple

ON = True
"""A switch that is on (numba type ``boolean``)."""
OFF = None
"""A switch that is off (numba type ``none``)."""

FEATURE_NAMES = ("coupled_flow", "impact_entrainment", "sheltering")

GRAIN_SWITCH_NAMES = ("impact_entrainment",)
FLOW_SWITCH_NAMES = ("coupled_flow", "sheltering")

Features = namedtuple("Features", FEATURE_NAMES)
GrainSwitches = namedtuple("GrainSwitches", (*GRAIN_SWITCH_NAMES, "profile"))
FlowSwitches = namedtuple("FlowSwitches", FLOW_SWITCH_NAMES)


def make_features(*, coupled_flow=True, impact_entrainment=True, sheltering=True) -> Features:
    """A ``Features`` from plain booleans (each True: the process is compiled in)."""
    flags = (coupled_flow, impact_entrainment, sheltering)
    return Features(*(ON if flag else OFF for flag in flags))


EVERYTHING = make_features()
"""Every process compiled in: the general step (and the engine's default)."""


def grain_switches(features: Features) -> GrainSwitches:
    """The switches of ``features`` that the grain engine reads (``Physics.features``),
    with the profile off."""
    return GrainSwitches(*(getattr(features, name) for name in GRAIN_SWITCH_NAMES), profile=OFF)


def flow_switches(features: Features) -> FlowSwitches:
    """The switches of ``features`` that the flow and the bed surface read (``SurfaceFlow.features``)."""
    return FlowSwitches(*(getattr(features, name) for name in FLOW_SWITCH_NAMES))


def combined(grain: GrainSwitches, flow: FlowSwitches) -> Features:
    """The ``Features`` of a scene from the switches of its physics and of its flow."""
    return Features(**{name: getattr(grain, name) for name in GRAIN_SWITCH_NAMES}, **flow._asdict())


def describe(features: Features) -> dict[str, bool]:
    """The switches as plain booleans, by name."""
    return {name: value is not OFF for name, value in zip(FEATURE_NAMES, features)}
