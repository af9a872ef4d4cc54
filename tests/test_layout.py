"""The packages import only the layers below them (docs/development.md: layout): the
engine is pure numerics and sees no configuration, files or runs; a run sees the engine
but no sweep; nothing but the command line sees everything."""

import ast
import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.contract

PACKAGE = Path(__file__).resolve().parent.parent / "bedsim"

MAY_IMPORT = {
    "engine": set(),
    "config": set(),
    "report": set(),
    "bed": {"config", "engine"},
    "output": {"bed"},
    "run": {"bed", "config", "engine", "output"},
    "sweep": {"bed", "config", "engine", "run"},
    "numerical_checks": {"bed", "config", "engine", "run"},
    "physics_checks": {"bed", "config", "engine", "run", "numerical_checks"},
    "plot": {"bed", "config", "output", "report", "run"},
}
"""The bedsim packages each package may import (its own modules and the top-level
helper modules, bedsim/*.py, always)."""


def _imported_packages(package: str) -> dict[str, set[str]]:
    """{module file: the other bedsim packages it imports}, for every module of ``package``."""
    found = {}
    for path in sorted((PACKAGE / package).glob("*.py")):
        seen = set()
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            for name in names:
                parts = name.split(".")
                if parts[0] == "bedsim" and len(parts) > 1 and (PACKAGE / parts[1]).is_dir() and parts[1] != package:
                    seen.add(parts[1])
        found[path.name] = seen
    return found


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_a_package_s_docstring_names_every_module_in_it(package):
    doc = ast.get_docstring(ast.parse((PACKAGE / package / "__init__.py").read_text())) or ""
    named = set(re.findall(r"`+([a-z_]+)(?:\.[A-Za-z_]+)*`+", doc))
    modules = {path.stem for path in (PACKAGE / package).glob("*.py")} - {"__init__"}
    assert not modules - named, f"bedsim/{package}/__init__.py does not name {sorted(modules - named)}"


def test_every_package_is_in_the_table():
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    assert packages == set(MAY_IMPORT)


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_a_package_imports_only_the_layers_below_it(package):
    wrong = {module: sorted(seen - MAY_IMPORT[package])
             for module, seen in _imported_packages(package).items() if seen - MAY_IMPORT[package]}
    assert not wrong, f"bedsim/{package} imports outside its layer: {wrong}"


def test_the_engine_imports_nothing_of_bedsim_but_the_shared_codes():
    outside = {}
    for path in sorted((PACKAGE / "engine").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("bedsim"):
                if not (node.module == "bedsim.codes" or node.module.startswith("bedsim.engine")):
                    outside.setdefault(path.name, []).append(node.module)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("bedsim") and not alias.name.startswith("bedsim.engine"):
                        outside.setdefault(path.name, []).append(alias.name)
    assert not outside, f"engine modules import outside the engine: {outside}"


ENGINE_KERNELS_UNNAMED = {
    "_solve_small": ("test_kernels.py", "cone_fit",
                     "contacts' 1-3 normal solves, inside every cone_fit compared with scipy's nnls"),
    "_less": ("test_kernels.py", "queue_top", "the heap's order, checked against heapq over random operations"),
    "_sift_up": ("test_kernels.py", "queue_set", "inside queue_set and queue_remove, checked against heapq"),
    "_sift_down": ("test_kernels.py", "queue_remove", "inside queue_set and queue_remove, checked against heapq"),
    "cycles": ("test_profile.py", "tick", "the cycle counter read by tick, tock and book with the profile on"),
}
"""Kernels no test calls by name: {name: (the test file, the caller it calls, why)}. Keep it
to private helpers that their caller's tests exercise whole."""


def _engine_kernels() -> dict[str, str]:
    """{name: module file} of every function of bedsim/engine decorated with ``@kernel``."""
    found = {}
    for path in sorted((PACKAGE / "engine").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef):
                for decorator in node.decorator_list:
                    target = decorator.func if isinstance(decorator, ast.Call) else decorator
                    if isinstance(target, ast.Name) and target.id == "kernel":
                        found[node.name] = path.name
    return found


def _words_of_tests() -> set[str]:
    """Every word of the test files, this one left out (its allow-list names kernels)."""
    here = Path(__file__).resolve()
    return {word for path in sorted(here.parent.glob("test_*.py")) if path != here
            for word in re.findall(r"\w+", path.read_text())}


def test_every_engine_kernel_is_called_by_name_in_some_test():
    kernels = _engine_kernels()
    words = _words_of_tests()
    assert len(kernels) > 100
    missing = sorted(f"{module}:{name}" for name, module in kernels.items()
                     if name not in words and name not in ENGINE_KERNELS_UNNAMED)
    assert not missing, f"kernels that no test names (test them, tests/test_kernels.py): {missing}"


def test_the_kernels_left_unnamed_are_kernels_whose_caller_is_tested_and_that_no_test_names():
    kernels = _engine_kernels()
    words = _words_of_tests()
    here = Path(__file__).resolve().parent
    for name, (test_file, caller, _) in ENGINE_KERNELS_UNNAMED.items():
        assert name in kernels, f"{name} is no kernel"
        assert name not in words, f"{name} is named by a test now: take it off the list"
        called = re.findall(r"\w+", (here / test_file).read_text())
        assert caller in kernels and caller in called, f"{test_file} does not call {caller}"
