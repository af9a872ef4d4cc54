"""Compiling a step on two cores: the first run of a scene on a fresh machine
(docs/compiling.md).

A cold numba cache makes the first run of a scene compile its step, the drift
(``engine.drift.drift``) about 40 % of it. ``start`` shares the work out: a helper
process compiles the drift into the numba cache while this process compiles the
step's other kernels (``StepCompile.finish``); when the step is then compiled, numba
finds the drift in the cache, as it looks there for every kernel that a kernel being
compiled calls, and links it instead of compiling it again. The arithmetic is the
same either way (no fastmath: linking compiled code or inlining it gives the same
results), so runs are the same bit for bit; only the wall time of a cold start falls.

Nothing is started when the step is in the cache already (a warm start pays one look
at the cache, about 30 ms), when its drift is (another step compiled the same one), on
a machine with one core, or with ``BEDSIM_COMPILE_HELPER=0``.
A helper that fails or is killed costs nothing but the time: the step then compiles
the drift itself, as it would have without one. A helper whose run is killed exits
within PARENT_POLL_S; numba writes each cache entry under a temporary name first, so
neither leaves a torn entry.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from collections.abc import Sequence
from typing import Any

import numba

__all__ = ["StepCompile", "start", "is_cached", "HELPER_ENV"]

HELPER_ENV = "BEDSIM_COMPILE_HELPER"
"""Set to 0 to compile every step in this process alone."""

PARENT_POLL_S = 0.2
"""How often a helper looks whether the process that started it is still there (s)."""

HELPER_WAIT_S = 900.0
"""Longest wait for the helper (s); a compile takes well under a minute on this machine kind."""


def _signature(args: Sequence[Any]) -> tuple:
    """The numba argument types of ``args`` (values, or numba types already)."""
    return tuple(a if isinstance(a, numba.types.Type) else numba.typeof(a) for a in args)


def is_cached(dispatcher, args: Sequence[Any]) -> bool:
    """Whether ``dispatcher`` (a bedsim kernel) is compiled for ``args`` in this process
    or in the numba cache on disk (the look numba itself makes before it compiles)."""
    signature = _signature(args)
    if signature in dispatcher.overloads:
        return True
    return dispatcher._cache.load_overload(signature, dispatcher.targetctx) is not None


def _cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class StepCompile:
    """A step being compiled on two cores: the helper compiling its drift, and the
    step's other kernels, which ``finish`` compiles here."""

    def __init__(self, helper: subprocess.Popen, ahead: Sequence[tuple[Any, tuple]]):
        self.helper = helper
        self.ahead = list(ahead)

    def finish(self) -> None:
        """Compile the other kernels here, then wait for the helper's drift to be in the
        cache; the step's own compile (its first call) then links it from there."""
        try:
            for dispatcher, signature in self.ahead:
                try:
                    dispatcher.compile(signature)
                except numba.core.errors.TypingError:
                    # a plan that no longer matches its step (tests/test_compile_ahead.py
                    # keeps them matched) costs time, not the run: the step compiles it
                    continue
            self.helper.wait(timeout=HELPER_WAIT_S)
        except subprocess.TimeoutExpired:
            pass
        finally:
            self.abandon()

    def abandon(self) -> None:
        """Stop the helper if it still runs (this process goes on without it)."""
        if self.helper.poll() is None:
            self.helper.kill()
            self.helper.wait()


def start(top, top_args: Sequence[Any], helper: tuple[Any, Sequence[Any]],
          ahead: Sequence[tuple[Any, Sequence[Any]]]) -> StepCompile | None:
    """Start compiling the step whose compiled entry is ``top`` (called with
    ``top_args``): ``helper`` (a kernel and its args; a step's drift) in a helper
    process, and, at ``StepCompile.finish``, each (kernel, args) of ``ahead`` here. None
    (nothing to do ahead) when ``top`` or the helper's kernel is cached already (steps
    that share a drift: the second loads it), with one core, or with
    BEDSIM_COMPILE_HELPER=0."""
    kernel, args = helper
    if os.environ.get(HELPER_ENV, "1") == "0" or _cores() < 2 or is_cached(top, top_args) or is_cached(kernel, args):
        return None
    payload = pickle.dumps((os.getpid(), numba.config.CACHE_DIR, kernel.__module__, kernel.__name__,
                            _signature(args)))
    process = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        process.stdin.write(payload)
        process.stdin.close()
    except OSError:  # it ended already: this process compiles everything itself
        pass
    return StepCompile(process, [(k, _signature(a)) for k, a in ahead])


def _exit_with_parent(parent: int) -> None:
    """Exit this process (status 1) as soon as its parent is no longer ``parent``: a
    helper whose run was killed stops compiling for nobody."""
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="bedsim-helper-parent-watch", daemon=True).start()


def _compile_from_stdin() -> int:
    """The helper: compile the kernel named on stdin into the numba cache."""
    import importlib

    import bedsim.engine.jit  # noqa: F401  (it points numba's cache at bedsim's folder)

    parent, cache_dir, module, name, signature = pickle.loads(sys.stdin.buffer.read())
    _exit_with_parent(parent)
    dispatcher = getattr(importlib.import_module(module), name)
    if numba.config.CACHE_DIR != cache_dir:  # another cache than its caller's: of no use
        return 1
    dispatcher.compile(signature)
    return 0


if __name__ == "__main__":
    sys.exit(_compile_from_stdin())
