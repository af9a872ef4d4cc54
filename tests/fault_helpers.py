"""Shared pieces of the fault tests (interrupts, locks, the fault matrix): bedsim in a
real process, its pause points, the state of a folder, and run outputs compared bit for bit."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import netCDF4
import numpy as np

from bedsim.locks import is_lock_file
from cli_helpers import COLD_START_S, numba_cache_base

TINY_BED = """[bed]
grain_count = 200
length_x = 0.025
length_y = 0.025
seed = 3
[bed.settling]
batch_size = 100
"""
"""200 paper grains in a 25 x 25 mm box: settles in about a second, 22 mm deep."""

FLOW = "[flow]\nshear_stress = 15.0\n"


def tiny_run_toml(duration: float = 0.4, interval: float = 0.02) -> str:
    """A run over TINY_BED (settled into runs/beds when missing): 15 Pa, ``duration`` s."""
    return TINY_BED + FLOW + f"[run]\nduration = {duration!r}\noutput_interval = {interval!r}\n"


def tiny_sweep_toml(out: str, duration: float = 0.4) -> str:
    """A 2-run sweep (two tau_star) over TINY_BED into ``out``."""
    base = TINY_BED.replace("[bed", "[base.bed")
    return (base + "[base.flow]\ntau_star = 0.25\n"
            + f"[base.run]\nduration = {duration!r}\noutput_interval = 0.02\n"
            + f'[sweep]\ntau_star = [0.25, 0.3]\nout = "{out}"\n')


def bedsim_env(**extra: str) -> dict[str, str]:
    """The environment of a bedsim subprocess: this process's numba cache, plus ``extra``."""
    return {**os.environ, "NUMBA_CACHE_DIR": numba_cache_base(), **extra}


def start(args: list[str], cwd: Path, *, pause: str | None = None, hold: bool = False, preexec_fn=None,
          stderr_file: Path | None = None) -> subprocess.Popen:
    """``python -m bedsim ARGS`` in `cwd`, stdout and stderr piped (text), or stderr into
    ``stderr_file``; with ``pause`` ("<point>[:<n>]", see bedsim.pause) it stops there
    and creates cwd/pause.mark (``hold``: signals do not end the pause)."""
    extra = {"BEDSIM_PAUSE_AT": pause, "BEDSIM_PAUSE_MARK": str(cwd / "pause.mark")} if pause else {}
    if hold:
        extra["BEDSIM_PAUSE_HOLD"] = "1"
    stderr = subprocess.PIPE if stderr_file is None else open(stderr_file, "w")  # noqa: SIM115
    try:
        return subprocess.Popen([sys.executable, "-m", "bedsim", *args], cwd=cwd, env=bedsim_env(**extra),
                                stdout=subprocess.PIPE, stderr=stderr, text=True, preexec_fn=preexec_fn)
    finally:
        if stderr_file is not None:
            stderr.close()


def wait_until(ready, what: str, timeout: float = COLD_START_S) -> None:
    """Poll ``ready()`` every 20 ms until it holds; AssertionError naming ``what`` after ``timeout``."""
    deadline = time.monotonic() + timeout
    while not ready():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def run_bedsim(args: list[str], cwd: Path, timeout: float = COLD_START_S, **options) -> subprocess.CompletedProcess:
    """``python -m bedsim ARGS`` in `cwd` to its end."""
    process = start(args, cwd, **options)
    out, err = process.communicate(timeout=timeout)
    return subprocess.CompletedProcess(process.args, process.returncode, out, err)


def wait_for_pause(process: subprocess.Popen, cwd: Path, timeout: float = COLD_START_S) -> None:
    """Wait until ``process`` stands at its pause point (cwd/pause.mark exists)."""
    mark = cwd / "pause.mark"
    deadline = time.monotonic() + timeout
    while not mark.exists():
        if process.poll() is not None:
            raise AssertionError(f"bedsim ended before its pause point: {process.communicate()}")
        if time.monotonic() > deadline:
            raise AssertionError("bedsim never reached its pause point")
        time.sleep(0.02)


def release_pause(cwd: Path) -> None:
    """Let a paused process go on (it waits while its mark file exists)."""
    (cwd / "pause.mark").unlink()


def send(process: subprocess.Popen, signum: int) -> None:
    """Send ``signum`` to ``process`` (not to its group)."""
    os.kill(process.pid, signum)


def finish(process: subprocess.Popen, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """Wait for ``process`` to end; its status, stdout and stderr."""
    out, err = process.communicate(timeout=timeout)
    return subprocess.CompletedProcess(process.args, process.returncode, out, err)


def killed(process: subprocess.Popen) -> None:
    """SIGKILL ``process`` and reap it. Its pipes are read to their end with a time limit:
    a child it left running that holds them fails the test instead of hanging it."""
    if process.poll() is None:
        os.kill(process.pid, signal.SIGKILL)
    process.wait()
    process.communicate(timeout=60)


def bedsim_lines(stderr: str) -> list[str]:
    """The stderr lines bedsim writes for people (progress lines left out)."""
    return [line for line in stderr.splitlines() if line.startswith("bedsim:")]


def folder_state(folder: Path) -> dict[str, tuple[int, str]]:
    """Every file under ``folder`` but bedsim's lock files (a process removes the one a
    killed process left): relative path -> (mtime in ns, sha256 of its bytes)."""
    state = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file() and not is_lock_file(path):
            state[str(path.relative_to(folder))] = (path.stat().st_mtime_ns,
                                                    hashlib.sha256(path.read_bytes()).hexdigest())
    return state


def run_records(path: Path) -> dict[str, bytes]:
    """Every variable of a run's netCDF file, as bytes (fill values included)."""
    with netCDF4.Dataset(path) as dataset:
        dataset.set_auto_maskandscale(False)
        return {name: np.ascontiguousarray(variable[...]).tobytes()
                for name, variable in dataset.variables.items()}


def summary_results(folder: Path) -> dict:
    """A finished run's summary.json without what differs between two runs of one config
    (its folder and wall time)."""
    summary = json.loads((folder / "summary.json").read_text())
    for name in ("run_dir", "wall_time_s"):
        summary.pop(name, None)
    return summary


def assert_same_run(got: Path, expected: Path) -> None:
    """Two finished run folders hold the same records, variable by variable, bit for bit,
    and the same summary results."""
    assert run_records(got / "run.nc") == run_records(expected / "run.nc")
    assert summary_results(got) == summary_results(expected)


def assert_same_sweep(got: Path, expected: Path) -> None:
    """Every run of two sweep folders of the tiny sweep, bit for bit."""
    runs = sorted(p.name for p in expected.iterdir() if p.is_dir())
    assert sorted(p.name for p in got.iterdir() if p.is_dir()) == runs and len(runs) == 2
    for run_id in runs:
        assert_same_run(got / run_id, expected / run_id)


BED_ATTRIBUTES_THAT_DIFFER = ("history", "diagnostic_wall_time_s")
"""The attributes of a bed file that two settles of one spec may differ in: the command
line and the wall time."""


def bed_contents(path: Path) -> tuple[dict[str, bytes], dict[str, str]]:
    """Every variable of a bed file as bytes, and every global attribute as text but
    ``BED_ATTRIBUTES_THAT_DIFFER``."""
    with netCDF4.Dataset(path) as dataset:
        dataset.set_auto_maskandscale(False)
        arrays = {name: np.ascontiguousarray(variable[...]).tobytes() for name, variable in dataset.variables.items()}
        attributes = {name: str(dataset.getncattr(name)) for name in dataset.ncattrs()
                      if name not in BED_ATTRIBUTES_THAT_DIFFER}
    return arrays, attributes


def assert_same_bed(got: Path, expected: Path) -> None:
    """Two bed files hold the same arrays bit for bit and the same attributes (the spec,
    its hash, every settling diagnostic) but the command line and the wall time."""
    got_arrays, got_attributes = bed_contents(got)
    expected_arrays, expected_attributes = bed_contents(expected)
    assert got_arrays.keys() == expected_arrays.keys()
    assert [name for name in got_arrays if got_arrays[name] != expected_arrays[name]] == []
    assert got_attributes == expected_attributes
