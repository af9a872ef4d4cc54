"""The packages import only the layers below them (docs/development.md: layout): the
engine is pure numerics and sees no configuration, files or runs; a run sees the engine
but no sweep; nothing but the command line sees everything."""

import ast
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
