"""The one numba wrapper through which every compiled kernel of bedsim is built.

Policy: ``cache=True``, ``nogil=True``, never ``fastmath`` (it deletes the NaN/Inf
checks the stability tests rely on), never ``parallel`` together with ``cache``, and
no numba runtime unless the kernel says ``allocates=True``.

The runtime counts references to arrays. A kernel compiled with it takes a reference
to every array it is given on entry and drops it on exit, and the engine's kernels are
given the whole state: 38 arrays of ``Grains``, and the flow's, each time. On the event
path that was a fifth of a prediction's time (docs/dense-transport-speed.md: where a
call's time goes). A kernel without the runtime passes the same arrays by pointer and counts
nothing; it cannot make an array on the heap (``np.empty``: numba refuses to compile
it), so the small scratch arrays of the event loop live on the kernel's stack
(``engine.stack``), and only the kernels that need arrays of a size known at run time
(the contact solves, the fluid's sorts) keep the runtime. Such a kernel may not hand
back an array it was given (``tests/test_jit.py`` checks the sources). The arithmetic
is the same either way, so every run is the same bit for bit.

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
    """Compile ``function`` with bedsim's numba policy; usable as ``@kernel`` or ``@kernel()``.

    ``allocates=True``: compile with numba's runtime, for a kernel that makes arrays on
    the heap (or calls numpy functions that do, or returns an array)."""
    options.setdefault("cache", True)
    options.setdefault("nogil", True)
    options.setdefault("error_model", "numpy")
    options["_nrt"] = options.pop("allocates", False)
    if "fastmath" in options:
        raise ValueError("bedsim kernels never use fastmath")

    def wrap(f):
        return njit(**options)(f)

    return wrap(function) if function is not None else wrap
