"""Concurrent `bedsim` processes: a shared bed is settled once (the others wait for it,
saying so, then load it), a lock left by a killed process does not block, and two
processes never write into one run or sweep folder (docs/reliability.md)."""

from __future__ import annotations

import errno
import json
import shutil
import socket
from pathlib import Path

import pytest

from bedsim.config.io import load_config, normalised_toml
from bedsim.config.sweep_models import SweepConfig
from bedsim import locks
from bedsim.errors import BedsimError
from bedsim.locks import FOLDER_LOCK
from cli_helpers import assert_one_line_error
from fault_helpers import (
    TINY_BED,
    bedsim_lines,
    finish,
    killed,
    release_pause,
    run_bedsim,
    start,
    tiny_run_toml,
    tiny_sweep_toml,
    wait_for_pause,
    wait_until,
)

pytestmark = pytest.mark.contract

HOST = socket.gethostname()
"""The machine named beside a lock holder's pid (a shared folder may be seen from several)."""

OTHER_BED = TINY_BED.replace("seed = 3", "seed = 5")
"""A bed no other test settles, so that each test here settles it itself."""


@pytest.fixture
def workdir(tmp_path: Path, tiny_beds: Path) -> Path:
    shutil.copytree(tiny_beds, tmp_path / "runs")
    return tmp_path


def test_two_settles_of_one_bed_settle_it_once(tmp_path: Path) -> None:
    (tmp_path / "bed.toml").write_text(OTHER_BED)
    first = start(["settle", "bed.toml", "--json"], tmp_path, pause="settle")
    wait_for_pause(first, tmp_path)
    second_err = tmp_path / "second.err"
    second = start(["settle", "bed.toml", "--json"], tmp_path, stderr_file=second_err)
    wait_until(lambda: "waiting" in second_err.read_text(), "the second settle to wait")
    release_pause(tmp_path)
    one, two = finish(first), finish(second)
    assert one.returncode == 0 and two.returncode == 0, (one.stderr, second_err.read_text())
    said = bedsim_lines(second_err.read_text())
    assert said[0].startswith(f"bedsim: bed {json.loads(one.stdout)['bed_hash']} is being settled by "
                              f"process {first.pid} on {HOST}: waiting for it to be stored in runs/beds/"), said
    assert len(said) == 2 and "already settled: reusing" in said[1], said
    assert sum("settled 200 grains" in line for line in bedsim_lines(one.stderr)) == 1
    assert json.loads(one.stdout)["reused"] is False and json.loads(two.stdout)["reused"] is True
    assert json.loads(one.stdout)["path"] == json.loads(two.stdout)["path"]
    assert [p.name for p in (tmp_path / "runs" / "beds").iterdir()] == [f"{json.loads(one.stdout)['bed_hash']}.nc"]


def test_a_lock_left_by_a_killed_settle_does_not_block(tmp_path: Path) -> None:
    (tmp_path / "bed.toml").write_text(OTHER_BED)
    first = start(["settle", "bed.toml"], tmp_path, pause="settle")
    wait_for_pause(first, tmp_path)
    killed(first)
    left = list((tmp_path / "runs" / "beds").glob(".*.lock"))
    assert len(left) == 1, "the killed process leaves its lock file"
    again = run_bedsim(["settle", "bed.toml"], tmp_path)
    assert again.returncode == 0, again.stderr
    assert "waiting" not in again.stderr and "settled 200 grains" in again.stderr
    assert not list((tmp_path / "runs" / "beds").glob(".*.lock")), "released and removed"


def test_a_second_sweep_into_a_folder_in_use_is_refused_in_one_line(workdir: Path) -> None:
    (workdir / "sweep.toml").write_text(tiny_sweep_toml("shared"))
    first = start(["sweep", "sweep.toml"], workdir, pause="interval:3")
    wait_for_pause(first, workdir)
    second = run_bedsim(["sweep", "sweep.toml"], workdir)
    assert second.returncode == 2
    assert_one_line_error(second.stderr, f"sweep folder shared is in use by process {first.pid} on {HOST} ")
    release_pause(workdir)
    assert finish(first).returncode == 0
    assert not (workdir / "shared" / FOLDER_LOCK).exists()


def test_a_second_run_into_a_folder_in_use_is_refused_even_with_overwrite(workdir: Path) -> None:
    (workdir / "run.toml").write_text(tiny_run_toml())
    first = start(["run", "run.toml", "--out", "r"], workdir, pause="interval:3")
    wait_for_pause(first, workdir)
    before = (workdir / "r" / "run.nc").read_bytes()
    for extra in (["--overwrite"], ["--resume"]):
        second = run_bedsim(["run", "run.toml", "--out", "r", *extra], workdir)
        assert second.returncode == 2, second.stderr
        assert_one_line_error(second.stderr, f"run folder r is in use by process {first.pid} on {HOST} ")
    assert (workdir / "r" / "run.nc").read_bytes() == before, "the refused runs changed nothing"
    release_pause(workdir)
    assert finish(first).returncode == 0
    assert sorted(p.name for p in (workdir / "r").iterdir()) == ["config.toml", "run.nc", "summary.json"]


def test_a_sweep_whose_run_folder_a_run_holds_fails_that_run_only(workdir: Path) -> None:
    (workdir / "sweep.toml").write_text(tiny_sweep_toml("mixed"))
    dry = run_bedsim(["sweep", "sweep.toml", "--dry-run"], workdir)
    taken = json.loads(dry.stdout.splitlines()[0])
    (workdir / "taken.toml").write_text(taken["config"])
    (workdir / "mixed").mkdir()  # the sweep's folder, as a sweep run before would leave it
    (workdir / "mixed" / "sweep.toml").write_text(normalised_toml(load_config(workdir / "sweep.toml", SweepConfig)))
    run = start(["run", "taken.toml", "--out", taken["out_dir"]], workdir, pause="interval:3")
    wait_for_pause(run, workdir)
    sweep = run_bedsim(["sweep", "sweep.toml"], workdir)
    assert sweep.returncode == 2, sweep.stderr
    errors = [line for line in bedsim_lines(sweep.stderr) if line.startswith("bedsim: error:")]
    assert len(errors) == 1 and f"run {taken['run_id']}" in errors[0], sweep.stderr
    assert f"is in use by process {run.pid} on {HOST} " in errors[0]
    assert "1 run now, 0 finished before, 1 failed" in sweep.stderr
    release_pause(workdir)
    assert finish(run).returncode == 0
    rerun = run_bedsim(["sweep", "sweep.toml"], workdir)
    assert rerun.returncode == 0 and "0 run now, 2 finished before" in rerun.stderr, rerun.stderr


def test_a_file_system_without_locks_is_refused_in_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An NFS mount with nolock answers flock with ENOLCK: bedsim cannot keep two
    writers apart there, so it stops, naming the lock file, instead of going on unlocked."""

    def no_locks(fd: int, operation: int) -> None:
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(locks.fcntl, "flock", no_locks)
    with pytest.raises(BedsimError) as refused, locks.folder_lock(tmp_path, "run folder"):
        pytest.fail("entered a lock the file system cannot keep")
    message = str(refused.value)
    assert "\n" not in message and str(tmp_path / FOLDER_LOCK) in message and "No locks available" in message


@pytest.mark.parametrize("busy", [errno.EAGAIN, errno.EACCES])
def test_a_lock_held_elsewhere_is_busy_whatever_the_file_system_answers(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, busy: int) -> None:
    """Local flock answers EWOULDBLOCK while another holds the lock; locks emulated over
    NFS may answer EACCES. Both mean busy: the folder is refused naming the holder."""
    (tmp_path / FOLDER_LOCK).write_text(f"4242 on {HOST}\n")

    def held_elsewhere(fd: int, operation: int) -> None:
        raise OSError(busy, "held")

    monkeypatch.setattr(locks.fcntl, "flock", held_elsewhere)
    with pytest.raises(locks.FolderBusyError, match=f"in use by process 4242 on {HOST} "), \
            locks.folder_lock(tmp_path, "run folder"):
        pytest.fail("entered a lock held elsewhere")
    assert (tmp_path / FOLDER_LOCK).read_text() == f"4242 on {HOST}\n"
