"""Compiling a step on two cores (bedsim.compile_ahead): a helper process compiles one
kernel into the numba cache and the caller's compile links it from there; nothing is
started where there is nothing to gain; and the kernels compiled ahead are compiled
for the very signatures the steps call them with, so none is compiled twice."""

from __future__ import annotations

import importlib
import subprocess
import sys
import textwrap
import time

import numba
import pytest
from numba.core import compiler, ir, typed_passes
from numba.core.registry import cpu_target

from bedsim import compile_ahead
from bedsim.bed.settle import compile_plan as grain_plan
from bedsim.compile_ahead import is_cached, start
from bedsim.config.run_models import RunConfig
from bedsim.engine import profile, step, transport
from bedsim.run.scene import build_scene
from bedsim.run.scene import compile_plan as transport_plan

pytestmark = pytest.mark.contract

TOY = textwrap.dedent("""
    from bedsim.engine.jit import kernel

    @kernel
    def inner(x):
        s = 0.0
        for k in range(20):
            s += x ** k
        return s

    @kernel
    def outer(x):
        return inner(x) + 1.0
""")


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """A fresh module of two cached kernels (outer calls inner), importable by a helper."""
    name = f"toy_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(TOY)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    module = importlib.import_module(name)
    yield module
    sys.modules.pop(name, None)


def test_a_helper_compiles_a_kernel_into_the_cache_and_the_caller_links_it_from_there(toy, monkeypatch):
    monkeypatch.setattr(compile_ahead, "_cores", lambda: 2)
    assert not is_cached(toy.outer, (1.5,)) and not is_cached(toy.inner, (1.5,))
    compiling = start(toy.outer, (1.5,), (toy.inner, (1.5,)), [])
    assert compiling is not None
    compiling.finish()
    assert compiling.helper.returncode == 0
    assert is_cached(toy.inner, (1.5,)), "the helper left inner in the cache"
    assert toy.outer(1.5) == pytest.approx(1.0 + sum(1.5**k for k in range(20)))
    signature = (numba.types.float64,)
    assert toy.inner.stats.cache_hits[signature] == 1 and not toy.inner.stats.cache_misses, \
        "outer's compile loaded inner from the cache instead of compiling it"
    assert is_cached(toy.outer, (1.5,))


def test_nothing_is_started_for_a_cached_step_or_drift_on_one_core_or_when_switched_off(toy, monkeypatch):
    monkeypatch.setattr(compile_ahead, "_cores", lambda: 1)
    assert start(toy.outer, (1.5,), (toy.inner, (1.5,)), []) is None
    monkeypatch.setattr(compile_ahead, "_cores", lambda: 2)
    monkeypatch.setenv(compile_ahead.HELPER_ENV, "0")
    assert start(toy.outer, (1.5,), (toy.inner, (1.5,)), []) is None
    monkeypatch.delenv(compile_ahead.HELPER_ENV)
    toy.inner(4.0)
    assert start(toy.outer, (4.0,), (toy.inner, (4.0,)), []) is None, "the helper's kernel is cached already"
    toy.outer(2.0)
    assert start(toy.outer, (2.0,), (toy.inner, (2.0,)), []) is None


def test_a_helper_that_fails_or_a_stale_plan_costs_only_time(toy, monkeypatch):
    monkeypatch.setattr(compile_ahead, "_cores", lambda: 2)
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR + "-elsewhere")
    # and a plan that no longer types (inner of a string) is passed over, not raised
    compiling = start(toy.outer, (3.0,), (toy.inner, (3.0,)), [(toy.inner, ("x",)), (toy.inner, (3.0,))])
    compiling.finish()
    assert compiling.helper.returncode == 1, "a helper with another cache folder compiles nothing"
    assert toy.outer(3.0) == pytest.approx(1.0 + sum(3.0**k for k in range(20)))


PROFILE_HOOKS = (profile.tick, profile.tock, profile.book)
"""The profile's hooks (empty in a run's step), left to the step's compile."""


def test_a_helper_exits_when_the_process_that_started_it_is_gone():
    # a parent pid that is not this child's parent: the watch sees it gone at once
    code = ("import time; from bedsim.compile_ahead import _exit_with_parent; "
            "_exit_with_parent(1); time.sleep(30)")
    started = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], timeout=60)
    assert done.returncode == 1 and time.monotonic() - started < 20


def _calls(step, args) -> dict:
    """{kernel: set of argument types} of the kernels that ``step``'s body calls, when
    numba types it for ``args`` (numba's own type inference, as a compile would run it)."""
    interp = compiler.run_frontend(step.py_func)
    typemap, _, calltypes, _ = typed_passes.type_inference_stage(
        cpu_target.typing_context, cpu_target.target_context, interp, compile_ahead._signature(args), None)
    found: dict = {}
    for expr, signature in calltypes.items():
        if isinstance(expr, ir.Expr) and expr.op == "call":
            dispatcher = getattr(typemap[expr.func.name], "dispatcher", None)
            if dispatcher is not None:
                found.setdefault(dispatcher, set()).add(tuple(signature.args))
    return found


def _assert_ahead_is_what_the_step_calls(step, step_args, helper, ahead) -> None:
    """Every kernel compiled ahead (and the helper's) with the signature the step calls it
    with, and every kernel the step calls is among them."""
    calls = {d: s for d, s in _calls(step, step_args).items() if d not in PROFILE_HOOKS}
    planned: dict = {}
    for dispatcher, args in [helper, *ahead]:
        planned.setdefault(dispatcher, set()).add(compile_ahead._signature(args))
    assert {d.py_func.__name__: s for d, s in planned.items()} == {d.py_func.__name__: s for d, s in calls.items()}


@pytest.mark.parametrize("tables", [{}, {"shelter": {"length": 0.0}}], ids=["default", "no-shelter"])
def test_the_kernels_compiled_ahead_of_a_transport_step_are_those_it_calls(small_bed, tables):
    config = RunConfig.model_validate({"bed": {"path": str(small_bed.path)}, **tables})
    scene = build_scene(config, small_bed.arrays, small_bed.spec)
    g, p, f = scene.grains, scene.physics, scene.flow
    _, _, helper, ahead = transport_plan(g, p, f, scene.tracked)
    _assert_ahead_is_what_the_step_calls(transport.transport_step, (g, p, f), helper, ahead)


def test_the_kernels_compiled_ahead_of_the_settling_step_are_those_it_calls():
    from bedsim.bed.settle import Settling
    from bedsim.config.models import SettleConfig

    settling = Settling(SettleConfig.model_validate({"bed": {"grain_count": 100, "length_x": 0.03, "length_y": 0.03}}))
    _, _, helper, ahead = grain_plan(settling.grains, settling.physics)
    (release, release_args), *in_the_step = ahead
    _assert_ahead_is_what_the_step_calls(step.grain_step, (settling.grains, settling.physics), helper, in_the_step)
    settling.run()  # calls the release from Python
    assert release is step.release and set(release.overloads) == {compile_ahead._signature(release_args)}
