"""The one numba wrapper through which every compiled kernel of bedsim is built.

Policy: ``cache=True``, ``nogil=True``, never ``fastmath`` (it deletes the NaN/Inf
checks the stability tests rely on), never ``parallel`` together with ``cache``.

Numba keys a cached kernel on its own file only, so a kernel that calls into a changed
module would load stale machine code. bedsim therefore caches under a folder named
after a hash of every engine source file: any change to the engine starts a fresh
cache. The folder lives under ``$NUMBA_CACHE_DIR`` when set, else
``~/.cache/bedsim/numba``. A kernel specialised for several scenes (``engine.features``:
the switches are argument types) keeps one cached entry per signature, found again by
every later process.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba import njit


def _engine_source_hash() -> str:
    """sha256 (first 12 hex) over the engine's source files, in name order."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def _cache_dir() -> str:
    base = os.environ.get("NUMBA_CACHE_DIR") or str(Path.home() / ".cache" / "bedsim" / "numba")
    return str(Path(base) / f"engine-{_engine_source_hash()}")


numba.config.CACHE_DIR = _cache_dir()


def kernel(function=None, **options):
    """Compile ``function`` with bedsim's numba policy; usable as ``@kernel`` or ``@kernel()``."""
    options.setdefault("cache", True)
    options.setdefault("nogil", True)
    options.setdefault("error_model", "numpy")
    if "fastmath" in options:
        raise ValueError("bedsim kernels never use fastmath")

    def wrap(f):
        return njit(**options)(f)

    return wrap(function) if function is not None else wrap
