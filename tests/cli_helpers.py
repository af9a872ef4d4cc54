"""Shared checks for command-line tests."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numba


def assert_one_line_error(stderr: str, *fragments: str) -> None:
    """stderr holds exactly one ``bedsim: error: ...`` line, no traceback, with every fragment."""
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("bedsim: error: "), stderr
    assert "Traceback" not in stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def numba_cache_base() -> str:
    """The NUMBA_CACHE_DIR of this test process (bedsim.engine.jit's default when unset), for
    subprocesses to load the kernels this process compiled."""
    return os.environ.get("NUMBA_CACHE_DIR") or str(Path(numba.config.CACHE_DIR).parent)


def start_bedsim(args: list[str], cwd: Path, stderr=subprocess.DEVNULL) -> subprocess.Popen:
    """``python -m bedsim ARGS`` in its own process in `cwd`, sharing this process's numba cache."""
    env = {**os.environ, "NUMBA_CACHE_DIR": numba_cache_base()}
    return subprocess.Popen([sys.executable, "-m", "bedsim", *args], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=stderr)


COLD_START_S = 900.0
"""Longest wait for a subprocess to reach a point of its work: a cold numba cache
compiles for minutes on a loaded two-core machine before the first step."""


def kill_when(process: subprocess.Popen, ready: Callable[[], bool], timeout_s: float = COLD_START_S,
              poll_s: float = 0.01) -> None:
    """SIGKILL `process` as soon as ready() holds (or after `timeout_s`), and reap it; a
    process that ended by itself first is only reaped. The process is stopped (SIGSTOP)
    the moment ready() is seen, so it cannot run on to its end before the kill lands."""
    deadline = time.monotonic() + timeout_s
    try:
        while not ready() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(poll_s)
    finally:
        if process.poll() is None:
            os.kill(process.pid, signal.SIGSTOP)
            os.kill(process.pid, signal.SIGKILL)
        process.wait()
