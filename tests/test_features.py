"""A scene's compiled step leaves out what the scene does not use, and moves
the grains exactly as the general step does.

What is compiled in is read from the optimised LLVM of a fresh (uncached) compile of
the step: a kernel that survives, called or inlined, leaves its mangled name in the
module (a call, or the alias scopes of its inlined arguments); one whose only call sat
in a branch the feature types rule out leaves none.
"""

from __future__ import annotations

import functools
import re

import numba
import numpy as np
import pytest

from bedsim.config.run_models import RunConfig
from bedsim.engine import cells, collisions, contacts, drift, geometry, layer, shelter, surface, transport
from bedsim.engine.features import EVERYTHING, describe
from bedsim.engine.state import Counter, counters_dict
from bedsim.run.scene import build_scene, scene_features

from engine_helpers import physics, scene

pytestmark = pytest.mark.physics

TRANSPORT = {"flow": {"shear_stress": 15.0}}
NO_SHELTER = {"flow": {"shear_stress": 15.0}, "shelter": {"length": 0.0}}
SALTATION_ONE = {"scene": {"kind": "saltation", "layer_velocity": 0.8, "grain_diameters": [0.004]}}
SALTATION_SEVERAL = {"scene": {"kind": "saltation", "layer_velocity": 0.8,
                               "grain_diameters": [0.004, 0.003, 0.005, 0.004, 0.0035, 0.0045]}}

WAKE_CODE = (shelter.exposure_at, cells.wake_strip, shelter.mark_wake, shelter.mark_previous_wakes,
             shelter.update_mobile_exposures)
LAYER_CODE = (layer.merged_thickness, surface.sort_by_height)  # h_s, beside the U_s update
IMPACT_CODE = (collisions.strike_surface_grain, contacts.impact_on_static, geometry.support_normals)
ALWAYS_CODE = (contacts.collide_mobile_pair, collisions.pair_energy)  # pair collisions, the energy audit


def _config(small_bed, tables) -> RunConfig:
    return RunConfig.model_validate({"bed": {"path": str(small_bed.path)}, **tables})


def _scene(small_bed, tables, features=None):
    config = _config(small_bed, tables)
    return build_scene(config, small_bed.arrays, small_bed.spec, features=features)


def _mangled(kernel) -> str:
    """The start of the mangled name numba gives ``kernel``'s compiled functions."""
    parts = kernel.py_func.__module__.split(".") + [kernel.py_func.__qualname__]
    return "_ZN" + "".join(f"{len(part)}{part}" for part in parts) + "B"


@functools.cache
def _fresh_llvm(kernel, signature) -> str:
    """The optimised LLVM of ``kernel`` compiled afresh (uncached) for ``signature``; each
    is compiled once per session (a whole step takes minutes)."""
    fresh = numba.njit(cache=False, nogil=True, error_model="numpy")(kernel.py_func)
    fresh.compile(signature)
    return fresh.inspect_llvm(signature)


def _compiled_in(kernel, args, candidates) -> set[str]:
    """Names of the ``candidates`` kernels whose code is in ``kernel`` compiled for ``args``."""
    llvm = _fresh_llvm(kernel, tuple(numba.typeof(a) for a in args))
    return {c.py_func.__name__ for c in candidates if _mangled(c) in llvm}


def _names(kernels) -> set[str]:
    return {k.py_func.__name__ for k in kernels}


def test_scene_features_follow_the_config(small_bed):
    on = describe(scene_features(_config(small_bed, TRANSPORT)))
    assert on == {"coupled_flow": True, "impact_entrainment": True, "sheltering": True}
    assert not describe(scene_features(_config(small_bed, NO_SHELTER)))["sheltering"]
    for saltation in (SALTATION_ONE, SALTATION_SEVERAL):
        assert describe(scene_features(_config(small_bed, saltation))) == {
            "coupled_flow": False, "impact_entrainment": False, "sheltering": True}


def test_a_step_without_sheltering_contains_no_wake_or_exposure_code(small_bed):
    for tables, expected in ((TRANSPORT, _names(WAKE_CODE)), (NO_SHELTER, set())):
        sc = _scene(small_bed, tables)
        found = _compiled_in(transport.transport_step, (sc.grains, sc.physics, sc.flow), WAKE_CODE)
        assert found == expected, tables


def test_the_saltation_step_contains_no_layer_update_or_impact_entrainment(small_bed):
    candidates = LAYER_CODE + IMPACT_CODE + ALWAYS_CODE
    for tables, expected in ((TRANSPORT, _names(candidates)), (SALTATION_ONE, _names(ALWAYS_CODE))):
        sc = _scene(small_bed, tables)
        found = _compiled_in(transport.transport_step, (sc.grains, sc.physics, sc.flow), candidates)
        assert found == expected, tables


def _head_on_collision(restitution):
    """Two 4 mm grains meeting head on at 2 m/s; returns the grains after one drift."""
    g = scene([(0.015, 0.02, 0.02), (0.025, 0.02, 0.02)], [0.004, 0.004], [True, True])
    g.vel[0, 0], g.vel[1, 0] = 1.0, -1.0
    p = physics(dt=1e-2, restitution=restitution)
    drift.drift(g, p, p.time_step)
    return g, p


@pytest.mark.parametrize("restitution, gains", [(1.5, 1), (1.0, 0), (0.5, 0)])
def test_the_energy_audit_counts_a_collision_that_gains_kinetic_energy_and_only_that(restitution, gains):
    g, _ = _head_on_collision(restitution)
    assert counters_dict(g)["grain_collisions"] == 1
    assert np.allclose(g.vel[:, 0], [-restitution, restitution], rtol=1e-12)  # both rebound by Rn
    assert g.counters[Counter.ENERGY_GAINS] == gains


def _general(features):
    """The step with every process in that does not change the physics of ``features``:
    all but the flow coupling, which the saltation scene fixes by design."""
    return EVERYTHING._replace(coupled_flow=features.coupled_flow)


FAST_MATH = re.compile(r"= (?:fadd|fsub|fmul|fdiv|frem|fneg|fcmp|call|select|phi) "
                       r"(?:fast|reassoc|contract|nnan|ninf|nsz|arcp|afn)\b|@llvm\.fmuladd|@llvm\.fma\.")
"""What would let LLVM change a floating-point result: fast-math flags, fused multiply-add."""


@pytest.mark.parametrize("tables", [TRANSPORT, NO_SHELTER, SALTATION_ONE, SALTATION_SEVERAL],
                         ids=["transport", "no shelter", "saltation, one grain", "saltation, six grains"])
def test_a_compiled_step_does_each_operation_as_ieee_754_rounds_it(small_bed, tables):
    # no fast-math flag and no fused multiply-add anywhere in the step: every operation
    # rounds as IEEE 754 says, so two compilations of the same source (a specialised step
    # and the general one, or two CPUs) give the same bits for the operations they share
    sc = _scene(small_bed, tables)
    llvm = _fresh_llvm(transport.transport_step, tuple(numba.typeof(a) for a in (sc.grains, sc.physics, sc.flow)))
    assert " fmul double" in llvm  # the step's arithmetic is in the module looked at
    assert not FAST_MATH.findall(llvm)
    assert "readcyclecounter" not in llvm  # the profile (engine.profile) is compiled out


@pytest.mark.parametrize("tables, steps", [(NO_SHELTER, 150), (SALTATION_ONE, 500), (SALTATION_SEVERAL, 500)],
                         ids=["no shelter", "saltation, one grain", "saltation, six grains"])
def test_each_specialised_step_moves_the_grains_exactly_like_the_general_step(small_bed, tables, steps):
    special = _scene(small_bed, tables)
    general = _scene(small_bed, tables, features=_general(special.features))
    assert special.features != general.features
    for sc in (special, general):
        transport.run_transport_steps(sc.grains, sc.physics, sc.flow, steps)
    a, b = special.grains, general.grains
    for name in ("pos", "vel", "state", "exposure", "layer_velocity", "momentum", "supports"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(special.flow.acc, general.flow.acc)
    keep = np.arange(a.counters.size) != Counter.ENERGY_GAINS
    assert np.array_equal(a.counters[keep], b.counters[keep])
    assert counters_dict(a)["plane_collisions"] + counters_dict(a)["static_collisions"] > 0
    if tables is SALTATION_SEVERAL:
        assert counters_dict(a)["grain_collisions"] > 0  # the released grains meet


def test_the_benchmark_compares_two_steps_from_one_state(small_bed):
    from bedsim.bench_transport import measure

    r = measure("transport", 15.0, 0.02, 0.02, {"path": str(small_bed.path)}, 0.0, "sheltering")
    assert r["comparison"] == "sheltering"
    assert r["variant_ratio"] == pytest.approx(r["variant_wall_per_step_us"] / r["wall_per_step_us"], rel=1e-9)
    assert r["variant_moving_grains"] == r["moving_grains"]  # with no wakes to mark, sheltering changes no path

