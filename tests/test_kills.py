"""The fault matrix, kills and a full disk: `bedsim` processes killed with SIGKILL at
seeded random instants (and at the exact points of a checkpoint write and of a rename)
during settle, run and sweep, and writing past a file-size limit. Afterwards every file
bedsim would read as valid is sound, and resuming (or settling or sweeping again) ends
bit for bit where the unbroken work ends (docs/reliability.md).

The cases run three at a time in one module fixture; each test checks one of them.
"""

from __future__ import annotations

import resource
import shutil
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr
import psutil
import pytest

from bedsim.bed.store import bed_data_sha256, read_bed
from bedsim.output.timeseries import read_time_series
from bedsim.run.checkpoint import CHECKSUM, _checksum
from cli_helpers import assert_one_line_error
from fault_helpers import (
    TINY_BED,
    assert_same_bed,
    assert_same_run,
    assert_same_sweep,
    killed,
    run_bedsim,
    start,
    tiny_run_toml,
    tiny_sweep_toml,
    wait_for_pause,
)

pytestmark = pytest.mark.contract

SEED = 18
"""Seed of the kill instants."""


@dataclass(frozen=True)
class Kill:
    """One SIGKILL: the command, and when: ``after_s`` seconds after the start, or at a
    pause point (bedsim.pause)."""

    name: str
    args: list[str]
    after_s: float | None = None
    pause: str | None = None


def _instants(count: int, low: float, high: float, salt: int) -> list[float]:
    """``count`` seeded instants (s) in [low, high)."""
    return [round(float(t), 3) for t in np.random.default_rng([SEED, salt]).uniform(low, high, count)]


RUN = ["run", "run.toml", "--out", "cut", "--checkpoint-every", "0"]
SWEEP = ["sweep", "sweep.toml"]
SETTLE = ["settle", "bed.toml"]
CHECKPOINTED_SETTLE = [*SETTLE, "--checkpoint-every", "0"]
"""A settle checkpointing after every compiled call of its steps, resumed with --resume."""

KILLS = (
    [Kill(f"settle-at-{t}s", SETTLE, after_s=t) for t in _instants(4, 0.3, 3.0, 1)]
    + [Kill("settle-in-the-bed-rename", SETTLE, pause="atomic-rename")]
    + [Kill(f"settle-checkpointing-at-{t}s", CHECKPOINTED_SETTLE, after_s=t) for t in _instants(2, 0.3, 3.0, 5)]
    + [Kill("settle-after-a-checkpoint", CHECKPOINTED_SETTLE, pause="settle-call:12"),
       Kill("settle-inside-a-checkpoint-write", CHECKPOINTED_SETTLE, pause="checkpoint-write:6")]
    + [Kill(f"run-at-{t}s", RUN, after_s=t) for t in _instants(6, 0.5, 4.0, 2)]
    + [Kill("run-inside-a-checkpoint-write", RUN, pause="checkpoint-write:3"),
       Kill("run-in-a-checkpoint-rename", RUN, pause="checkpoint-rename:3"),
       Kill("run-in-the-config-rename", RUN, pause="atomic-rename:1"),
       Kill("run-in-the-summary-rename", RUN, pause="atomic-rename:2"),
       Kill("run-inside-a-record-write", RUN, pause="record-write:3")]
    + [Kill(f"sweep-at-{t}s", SWEEP, after_s=t) for t in _instants(3, 0.5, 4.5, 3)]
    + [Kill(f"sweep-two-workers-at-{t}s", [*SWEEP, "--workers", "2"], after_s=t) for t in _instants(2, 2.5, 5.0, 4)]
    + [Kill("sweep-in-the-spec-rename", [*SWEEP, "--workers", "2"], pause="sweep-spec-rename")]
)


@dataclass(frozen=True)
class Killing:
    """What a kill left and what came of finishing the work after it."""

    orphans: list[int]
    problems: list[str]
    finished: object  # CompletedProcess of the rerun
    folder: Path
    kept_records: int | None  # records of cut/run.nc as the kill left it, each all finite


_NETCDF = threading.Lock()
"""Held while a case reads its files: the netCDF/HDF5 library is not thread-safe, and two
cases reading beds from two threads at once crashed a test process (a segfault in
``read_bed``)."""


def _sound(folder: Path) -> list[str]:
    """What is wrong with the files bedsim would read in ``folder`` (empty when all are sound):
    stored beds, run files and checkpoints. Called from the cases' threads, one at a time."""
    with _NETCDF:
        return _problems(folder)


def _problems(folder: Path) -> list[str]:
    """``_sound``'s checks, file by file."""
    problems = []
    for bed in (folder / "runs" / "beds").glob("*.nc"):
        try:
            read_bed(bed)
        except Exception as error:  # noqa: BLE001 - any failure is a problem to report
            problems.append(f"{bed}: {error}")
    for run_nc in folder.rglob("run.nc"):
        try:
            read_time_series(run_nc)
        except Exception as error:  # noqa: BLE001
            problems.append(f"{run_nc}: {error}")
    for checkpoint in [*folder.rglob("checkpoint.npz"), *folder.rglob(".*.settle.npz")]:
        try:
            with np.load(checkpoint) as data:
                entries = {name: data[name] for name in data.files}
            if str(entries[CHECKSUM]) != _checksum(entries):
                problems.append(f"{checkpoint}: checksum differs")
        except Exception as error:  # noqa: BLE001
            problems.append(f"{checkpoint}: {error}")
    return problems


def _kill_and_finish(kill: Kill, folder: Path) -> Killing:
    process = start(kill.args, folder, pause=kill.pause)
    children: list[psutil.Process] = []
    if kill.pause is not None:
        wait_for_pause(process, folder)
    else:
        deadline = time.monotonic() + kill.after_s
        while time.monotonic() < deadline and process.poll() is None:
            try:
                children = psutil.Process(process.pid).children(recursive=True) or children
            except psutil.NoSuchProcess:
                break
            time.sleep(0.05)
    killed(process)
    (folder / "pause.mark").unlink(missing_ok=True)
    _, alive = psutil.wait_procs(children, timeout=10)
    problems = _sound(folder)
    kept = _whole_records(folder / "cut" / "run.nc")
    resumes = kill.args[0] == "run" or kill.args == CHECKPOINTED_SETTLE
    finish = [*kill.args, "--resume"] if resumes else kill.args
    return Killing([child.pid for child in alive], problems, run_bedsim(finish, folder), folder, kept)


def _whole_records(run_nc: Path) -> int | None:
    """The records of ``run_nc`` when each holds a finite time, interval and phi; None
    when there is no such file or a record does not."""
    if not run_nc.exists():
        return None
    with _NETCDF, xr.open_dataset(run_nc, decode_times=False, decode_timedelta=False) as ds:
        values = [ds[name].values for name in ("time", "time_bounds", "phi")]
    return values[0].shape[0] if all(np.all(np.isfinite(v)) for v in values) else None


@pytest.fixture(scope="module")
def killings(tmp_path_factory, tiny_beds: Path, reference_run, reference_sweep) -> dict[str, Killing]:
    """Every kill, three at a time, each in its own folder (the settles in an empty one)."""
    base = tmp_path_factory.mktemp("kills")
    for kill in KILLS:
        folder = base / kill.name
        folder.mkdir()
        if kill.args[0] != "settle":
            shutil.copytree(tiny_beds, folder / "runs")
        (folder / "bed.toml").write_text(TINY_BED)
        (folder / "run.toml").write_text(tiny_run_toml())
        (folder / "sweep.toml").write_text(tiny_sweep_toml("cut"))
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {kill.name: pool.submit(_kill_and_finish, kill, base / kill.name) for kill in KILLS}
    return {name: future.result() for name, future in futures.items()}


def test_at_least_twenty_kills_over_settle_run_and_sweep() -> None:
    assert len(KILLS) >= 20
    assert {kill.args[0] for kill in KILLS} == {"settle", "run", "sweep"}


@pytest.mark.parametrize("kill", KILLS, ids=[kill.name for kill in KILLS])
def test_a_killed_process_leaves_sound_files_and_finishing_gives_the_unbroken_result(
        kill: Kill, killings: dict[str, Killing], tiny_beds: Path, reference_run: Path,
        reference_sweep: Path) -> None:
    outcome = killings[kill.name]
    assert outcome.problems == [], "a file bedsim reads is damaged"
    assert outcome.orphans == [], "a worker outlived its killed sweep"
    assert outcome.finished.returncode == 0, outcome.finished.stderr
    if kill.args[0] == "settle":
        (stored,) = (tiny_beds / "beds").glob("*.nc")
        (settled,) = (outcome.folder / "runs" / "beds").glob("*.nc")
        assert settled.name == stored.name
        assert bed_data_sha256(read_bed(settled)[0]) == bed_data_sha256(read_bed(stored)[0])
        assert_same_bed(settled, stored)
        if kill.pause is not None and kill.pause.startswith("settle-call"):
            assert "bedsim: resuming the settle of bed" in outcome.finished.stderr, "from the checkpoint"
            assert not (settled.parent / f".{settled.name}.settle.npz").exists()
    elif kill.args[0] == "run":
        if kill.pause is not None and kill.pause.startswith("record-write"):
            assert outcome.kept_records == 2, "the record being written when killed is not in the file"
        assert_same_run(outcome.folder / "cut", reference_run)
    else:
        assert_same_sweep(outcome.folder / "cut", reference_sweep)


def _file_size_limit(limit_bytes: int):
    """A preexec_fn: the child may write no file larger than ``limit_bytes`` (ulimit -f).
    SIGXFSZ keeps its default action here: bedsim itself must turn it into an error."""

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_DFL)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return limit


def _error_lines(stderr: str) -> str:
    """The error lines of ``stderr`` (progress and notes left out); a traceback is kept whole."""
    if "Traceback" in stderr:
        return stderr
    return "\n".join(line for line in stderr.splitlines() if line.startswith("bedsim: error"))


def test_a_full_disk_while_settling_is_one_line_leaves_no_bed_and_a_later_settle_succeeds(tmp_path: Path) -> None:
    (tmp_path / "bed.toml").write_text(TINY_BED)
    full = run_bedsim(SETTLE, tmp_path, preexec_fn=_file_size_limit(20_000))
    assert full.returncode == 2, full.stderr
    assert_one_line_error(_error_lines(full.stderr), "cannot write runs/beds/", "file-size limit")
    assert [p.name for p in (tmp_path / "runs" / "beds").iterdir()] == [], "no bed, no temporary file"
    again = run_bedsim(SETTLE, tmp_path)
    assert again.returncode == 0, again.stderr
    (settled,) = (tmp_path / "runs" / "beds").glob("*.nc")
    read_bed(settled)


def test_a_full_disk_while_running_is_one_line_and_a_later_resume_gives_the_unbroken_run(
        tmp_path: Path, tiny_beds: Path, reference_run: Path) -> None:
    shutil.copytree(tiny_beds, tmp_path / "runs")
    (tmp_path / "run.toml").write_text(tiny_run_toml())
    full = run_bedsim(RUN, tmp_path, preexec_fn=_file_size_limit(40_000))
    assert full.returncode == 2, full.stderr
    assert_one_line_error(_error_lines(full.stderr), "cannot write run folder cut: File too large",
                          "file-size limit")
    assert not (tmp_path / "cut" / "summary.json").exists(), "an unfinished run does not look finished"
    assert not [p for p in (tmp_path / "cut").iterdir() if p.name.endswith(".tmp")]
    read_time_series(tmp_path / "cut" / "run.nc")
    resumed = run_bedsim([*RUN, "--resume"], tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert_same_run(tmp_path / "cut", reference_run)


@pytest.mark.parametrize("parent_alive", [True, False], ids=["parent-alive", "parent-gone-before-start"])
def test_a_local_worker_exits_once_its_sweep_is_gone_even_if_it_started_after(parent_alive: bool) -> None:
    # a worker started after its sweep was killed has init as its parent from the start:
    # it must compare with the sweep's pid, not with the parent it finds
    # the child says when its watch starts (the system's monotonic clock), so that its
    # imports, slow on a loaded machine, do not count
    code = ("import os, sys, time\n"
            "from bedsim.sweep.execute import _watch_parent\n"
            "print(time.monotonic(), flush=True)\n"
            f"_watch_parent(os.getppid() if {parent_alive} else 2 ** 22 + 1)\n"
            "time.sleep(3)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    elapsed = time.monotonic() - float(done.stdout.split()[0])
    if parent_alive:
        assert done.returncode == 0 and elapsed >= 3
    else:
        assert done.returncode == 1 and elapsed < 3, (done.returncode, elapsed)
