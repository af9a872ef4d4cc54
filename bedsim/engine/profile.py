"""Where a step's time goes: the processor's cycle counter read around each part of a
transport step, compiled in only for ``make bench`` (docs/performance.md: the profile).

The switch is ``Physics.features.profile``: OFF (None) in every run, so ``tick`` is the
constant 0 and ``tock`` is empty, and the optimiser deletes both with their arguments
(a run's compiled step holds no counter read); ON it is a float64 (N_SECTIONS,) array
into which each part adds the cycles it took. The parts are exclusive: a part that
calls another (an event that predicts) books only its own cycles (``book``), so they
add up to the step. Cycles are the time-stamp counter's (``llvm.readcyclecounter``), which runs
at a constant rate on this machine kind's processors; ``bench_profile`` converts them
to seconds against the wall clock of the whole stretch.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

from bedsim.engine.jit import kernel

S_KICK = 0  # the half-kicks: weight and drag on the moving grains
S_ENDURING = 1  # the slow contacts solved before the drift (enduring.resolve_enduring_contacts)
S_PREDICT = 2  # predicting events: the 27-cell scans, the plane and the cell walls
S_QUEUE = 3  # putting a prediction in the event queue, taking the next one out
S_EVENTS = 4  # the rest of the drift: moving grains to an event, collisions, contacts, deposits
S_JAM = 5  # the jam rule after the drift (jam.deposit_slow_clusters)
S_SURFACE = 6  # surface bookkeeping: membership, hold limits of the grains that changed
S_SHELTER = 7  # wakes and exposures
S_FLUID = 8  # drag sums, h_s, U_s and entrainment by drag
S_ACCUMULATE = 9  # the interval sums
N_SECTIONS = 10

SECTION_NAMES = (
    "kicks (weight and drag)",
    "enduring contacts",
    "prediction",
    "queue",
    "collision handling and the event loop",
    "jam rule",
    "surface bookkeeping",
    "sheltering",
    "fluid and entrainment",
    "interval sums",
)


@intrinsic
def _cycle_counter(typingctx):
    """The processor's cycle counter (uint64), as LLVM reads it."""
    signature = types.uint64()

    def codegen(context, builder, sig, args):
        function = builder.module.declare_intrinsic("llvm.readcyclecounter", fnty=ir.FunctionType(ir.IntType(64), []))
        return builder.call(function, [])

    return signature, codegen


def _add(profile, section, spent):
    """profile[section] += spent; nothing when profile is None (compiled only)."""


@overload(_add)
def _add_typed(profile, section, spent):
    # chosen by type, so that a step without the profile never types profile[...]
    if isinstance(profile, types.NoneType):
        return lambda profile, section, spent: None

    def add(profile, section, spent):
        profile[section] += spent

    return add


@kernel
def cycles():
    """The cycle counter now (1), as a float64."""
    return float(_cycle_counter())


@kernel
def tick(p):
    """The cycle counter now when p.features.profile is on, else 0.0."""
    if p.features.profile is not None:
        return cycles()
    return 0.0


@kernel
def tock(p, section, start):
    """Book the cycles since ``start`` (from ``tick``) to ``section``; returns the
    counter now (to start the next part), or 0.0 when profiling is off."""
    if p.features.profile is not None:
        now = cycles()
        _add(p.features.profile, section, now - start)
        return now
    return 0.0


@kernel
def book(p, section, parent, start):
    """Book the cycles since ``start`` to ``section`` and take them from ``parent``,
    the enclosing part that books its whole time (``tock``), so that the parts stay
    exclusive. Nothing when profiling is off."""
    if p.features.profile is not None:
        spent = cycles() - start
        _add(p.features.profile, section, spent)
        _add(p.features.profile, parent, -spent)
