"""The fault matrix on a dask.distributed LocalCluster: a worker killed in the middle of a
sweep (the sweep completes, its runs bit for bit the in-process sweep's), a worker
with several threads, which runs its runs one at a time, and a sweep interrupted while
its runs go on the cluster, which stops them (docs/reliability.md)."""

from __future__ import annotations

import os
import shutil
import signal
import time
from pathlib import Path

import netCDF4
import pytest

from bedsim.pause import MARK_ENV, PAUSE_ENV
from fault_helpers import assert_same_sweep, bedsim_lines, finish, send, start, tiny_sweep_toml, wait_until

pytestmark = pytest.mark.contract

distributed = pytest.importorskip("dask.distributed")


def _sweep_on(cluster, workdir: Path):
    """Start the tiny sweep into workdir/cut on ``cluster``."""
    (workdir / "sweep.toml").write_text(tiny_sweep_toml("cut"))
    return start(["sweep", "sweep.toml", "--scheduler", cluster.scheduler_address], workdir)


def _a_record_in(folder: Path) -> bool:
    """Whether some run.nc in ``folder`` holds a record yet (read while it is written)."""
    for path in folder.glob("*/run.nc"):
        try:
            with netCDF4.Dataset(path) as data:
                if len(data.dimensions["time"]) > 0:
                    return True
        except (OSError, KeyError):
            continue
    return False


@pytest.fixture
def workdir(tmp_path: Path, tiny_beds: Path) -> Path:
    shutil.copytree(tiny_beds, tmp_path / "runs")
    return tmp_path


def test_a_worker_killed_mid_sweep_is_replaced_and_the_sweep_completes_bit_for_bit(
        workdir: Path, reference_sweep: Path) -> None:
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        process = _sweep_on(cluster, workdir)
        wait_until(lambda: len(list((workdir / "cut").glob("*/run.nc"))) >= 2, "both workers to start a run")
        os.kill(pids[0], signal.SIGKILL)
        done = finish(process, timeout=600)
        replaced = list(client.run(os.getpid).values())
    assert done.returncode == 0, done.stderr
    assert pids[0] not in replaced
    assert_same_sweep(workdir / "cut", reference_sweep)


def test_a_worker_with_two_threads_runs_one_run_at_a_time_and_gives_the_same_runs(
        workdir: Path, reference_sweep: Path) -> None:
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  dashboard_address=None) as cluster:
        started = time.monotonic()
        done = finish(_sweep_on(cluster, workdir), timeout=600)
    assert done.returncode == 0, (done.stderr, time.monotonic() - started)
    assert_same_sweep(workdir / "cut", reference_sweep)


def _pause_workers_at(client, point: str | None, mark: Path) -> None:
    """Set (or, with None, clear) ``BEDSIM_PAUSE_AT`` in every worker of ``client``, so
    that a run there pauses at ``point`` (see bedsim.pause) until the sweep's stop."""

    def configure() -> None:
        if point is None:
            os.environ.pop(PAUSE_ENV, None)
        else:
            os.environ.update({PAUSE_ENV: point, MARK_ENV: str(mark)})

    client.run(configure)


def test_an_interrupted_sweep_stops_its_runs_on_the_cluster_and_a_rerun_finishes_it_bit_for_bit(
        workdir: Path, reference_sweep: Path, capfd) -> None:
    # no signal reaches a run on a cluster: the sweep sets its stop event, and each run
    # stops at the step under way with a checkpoint; the workers stay up for the next sweep.
    # A run pauses after its second output interval until the stop arrives, so the
    # interrupt finds it in the middle whatever the machine's speed.
    mark = workdir / "pause.mark"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        pids = sorted(client.run(os.getpid).values())
        _pause_workers_at(client, "interval:2", mark)
        process = _sweep_on(cluster, workdir)
        wait_until(mark.exists, "a run to pause after its second output interval")
        assert _a_record_in(workdir / "cut")
        send(process, signal.SIGINT)
        stopped = finish(process, timeout=120)
        _pause_workers_at(client, None, mark)
        lines = [line for line in bedsim_lines(stopped.stderr) if "interrupted" in line]
        assert stopped.returncode == 130, stopped.stderr
        assert len(lines) == 1 and "Traceback" not in stopped.stderr, stopped.stderr
        assert "interrupted by SIGINT: sweep cut stopped with" in lines[0]
        assert "of 2 runs finished" in lines[0] and "checkpoint.npz written" in lines[0], lines[0]
        assert "2 of 2 runs finished" not in lines[0]
        assert sorted(client.run(os.getpid).values()) == pids  # the same workers, still up
        rerun = finish(_sweep_on(cluster, workdir), timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert "bedsim: resuming " in capfd.readouterr().err  # said by the workers, children of this process
    assert_same_sweep(workdir / "cut", reference_sweep)
