"""The numba policy of ``bedsim.engine.jit``: every kernel is built the same way, without
numba's runtime unless it allocates, and no kernel hands back memory it does not own."""

from __future__ import annotations

import ast
from pathlib import Path

import numba
import numpy as np
import pytest

import bedsim.engine
from bedsim.engine.jit import kernel
from bedsim.engine.state import GRAIN_FIELDS
from bedsim.engine.surface_flow import FLOW_FIELDS

ENGINE = Path(bedsim.engine.__file__).parent

pytestmark = pytest.mark.contract


def _products(a, b, out):
    for i in range(a.shape[0]):
        out[i] = a[i] * b[i]


def test_kernels_refuse_fastmath():
    with pytest.raises(ValueError, match="fastmath"):
        kernel(fastmath=True)(_products)


def _allocating(n):
    out = np.empty(n)
    out[:] = 1.0
    return out.sum()


def test_a_kernel_without_the_runtime_refuses_to_allocate_and_one_that_says_so_may():
    with pytest.raises(numba.core.errors.TypingError):
        kernel(cache=False)(_allocating)(3)
    assert kernel(allocates=True, cache=False)(_allocating)(3) == 3.0


def _stack_names(function: ast.FunctionDef) -> set[str]:
    names = set()
    for node in ast.walk(function):
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call) and getattr(
                node.value.func, "id", None) in ("stack_vector", "stack_matrix"):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return names


def _arrays_returned(value) -> set[str]:
    """Names whose array (or a slice of it) ``value``, a return's expression, hands back."""
    if isinstance(value, ast.Name):
        return {value.id}
    if isinstance(value, ast.Tuple):
        return set().union(*(_arrays_returned(e) for e in value.elts))
    if isinstance(value, ast.Subscript) and any(isinstance(n, ast.Slice) for n in ast.walk(value.slice)):
        return _arrays_returned(value.value)
    return set()


def test_no_kernel_returns_an_array_on_its_own_stack():
    # a stack array is gone when its kernel returns (engine.stack)
    offenders = []
    for path in sorted(ENGINE.glob("*.py")):
        for function in ast.walk(ast.parse(path.read_text())):
            if not isinstance(function, ast.FunctionDef):
                continue
            stacked = _stack_names(function)
            for node in ast.walk(function):
                if isinstance(node, ast.Return) and node.value is not None:
                    returned = _arrays_returned(node.value)
                    if returned & stacked:
                        offenders.append(f"{path.stem}.{function.name}: {sorted(returned & stacked)}")
    assert not offenders, offenders
    assert any(_stack_names(f) for f in ast.walk(ast.parse((ENGINE / "prediction.py").read_text()))
               if isinstance(f, ast.FunctionDef))  # the check sees the stack arrays it looks for


def _runtime_free(function: ast.FunctionDef) -> bool:
    """Whether ``function`` is a ``@kernel`` compiled without numba's runtime."""
    for decorator in function.decorator_list:
        if isinstance(decorator, ast.Name) and decorator.id == "kernel":
            return True
        if isinstance(decorator, ast.Call) and getattr(decorator.func, "id", None) == "kernel":
            return not any(k.arg == "allocates" for k in decorator.keywords)
    return False


def _borrowed_arrays(function: ast.FunctionDef) -> set[str]:
    """Names in ``function`` that hold an array it was given: a parameter it indexes, and
    a local set from a parameter's field or an index into one (it may be a row, a view)."""
    params = {a.arg for a in function.args.args}
    indexed = {n.value.id for n in ast.walk(function)
               if isinstance(n, ast.Subscript) and isinstance(n.value, ast.Name)}
    borrowed = params & indexed
    for node in ast.walk(function):
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            value = node.value
            base = value.value if isinstance(value, (ast.Attribute, ast.Subscript)) else None
            while isinstance(base, (ast.Attribute, ast.Subscript)):
                base = base.value
            if isinstance(base, ast.Name) and base.id in params:
                borrowed.add(node.targets[0].id)
    return borrowed


ROWS = {field.name for field in GRAIN_FIELDS + FLOW_FIELDS if field.is_array and len(field.shape) == 2}
"""The state's two-dimensional fields: one index into them gives a view, a row."""


def _handed_back(value, borrowed: set[str], params: set[str]) -> set[str]:
    """What of ``borrowed`` (or a parameter's field, a row of one, or a slice) a return's
    ``value`` hands back."""
    if isinstance(value, ast.Subscript) and isinstance(value.value, ast.Attribute) and (
            value.value.attr in ROWS and not isinstance(value.slice, ast.Tuple)):
        return {ast.unparse(value)}
    if isinstance(value, ast.Name):
        return {value.id} & borrowed
    if isinstance(value, ast.Attribute) and isinstance(value.value, ast.Name) and value.value.id in params:
        return {ast.unparse(value)}
    if isinstance(value, ast.Subscript) and any(isinstance(n, ast.Slice) for n in ast.walk(value.slice)):
        return {ast.unparse(value)}
    if isinstance(value, ast.Tuple):
        return set().union(*(_handed_back(e, borrowed, params) for e in value.elts))
    return set()


def test_no_kernel_without_the_runtime_hands_back_an_array_it_was_given():
    # numba refuses a kernel without its runtime that returns a new array, but lets one
    # return an array it was given (or a view of one), without taking a reference to it
    # for the caller: a caller with the runtime would then drop a reference it never got
    offenders, looked_at = [], 0
    for path in sorted(ENGINE.glob("*.py")):
        for function in ast.parse(path.read_text()).body:
            if not isinstance(function, ast.FunctionDef) or not _runtime_free(function):
                continue
            looked_at += 1
            params = {a.arg for a in function.args.args}
            borrowed = _borrowed_arrays(function)
            for node in ast.walk(function):
                if isinstance(node, ast.Return) and node.value is not None:
                    handed = _handed_back(node.value, borrowed, params)
                    if handed:
                        offenders.append(f"{path.stem}.{function.name}: {sorted(handed)}")
    assert looked_at > 80
    assert not offenders, f"mark these allocates=True, or return no array: {offenders}"


def test_the_check_of_handed_back_arrays_finds_them():
    source = (
        "@kernel\ndef row(g, i):\n    return g.pos[i]\n"
        "@kernel\ndef same(out, k):\n    out[0] = k\n    return out\n"
        "@kernel\ndef field(g):\n    return g.pos\n"
        "@kernel\ndef head(a, k):\n    return a[:k], k\n"
        "@kernel\ndef alias(g, i):\n    r = g.vel[i]\n    return r\n"
        "@kernel\ndef scalar(d, n):\n    return d\n"
        "@kernel(allocates=True)\ndef fine(out):\n    out[0] = 1.0\n    return out\n")
    found = {}
    for function in ast.parse(source).body:
        params = {a.arg for a in function.args.args}
        borrowed = _borrowed_arrays(function)
        found[function.name] = _runtime_free(function) and any(
            _handed_back(r.value, borrowed, params) for r in ast.walk(function) if isinstance(r, ast.Return))
    assert found == {"row": True, "same": True, "field": True, "head": True, "alias": True,
                     "scalar": False, "fine": False}
