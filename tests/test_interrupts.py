"""SIGINT and SIGTERM sent to a real `bedsim` process during settle, run and sweep: it
finishes the step under way (a run: the piece of steps under way, inside an output
interval or at its end; a settle: the compiled call of its steps), keeps its work in a
checkpoint, prints one line naming the command that resumes it, exits 130 / 143, and
the resumed work is bit for bit the unbroken one's (docs/reliability.md)."""

from __future__ import annotations

import re
import shlex
import shutil
import signal
import time
from pathlib import Path

import psutil
import pytest

from bedsim.output.timeseries import read_time_series
from fault_helpers import (
    TINY_BED,
    assert_same_bed,
    assert_same_run,
    assert_same_sweep,
    bedsim_lines,
    finish,
    run_bedsim,
    run_records,
    send,
    start,
    tiny_run_toml,
    tiny_sweep_toml,
    wait_for_pause,
)

pytestmark = pytest.mark.contract

EXIT_STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}


@pytest.fixture
def workdir(tmp_path: Path, tiny_beds: Path) -> Path:
    """A fresh folder with the tiny bed already in its runs/beds cache."""
    shutil.copytree(tiny_beds, tmp_path / "runs")
    (tmp_path / "run.toml").write_text(tiny_run_toml())
    return tmp_path


def resume_command(line: str) -> list[str]:
    """The command named by an interrupt line, as arguments after ``bedsim``."""
    command = shlex.split(line.split("; resume with: ", 1)[1])
    assert command[0] == "bedsim"
    return command[1:]


def _signal_run_at(pause: str, config: str, workdir: Path, signum: int) -> str:
    """Run ``config`` into cut/, send ``signum`` at the pause point ``pause``; returns the
    one line it printed, after checking its exit status and that it was one line."""
    process = start(["run", config, "--out", "cut"], workdir, pause=pause)
    wait_for_pause(process, workdir)
    send(process, signum)
    stopped = finish(process)
    assert stopped.returncode == EXIT_STATUS[signum], stopped.stderr
    lines = bedsim_lines(stopped.stderr)
    assert len(lines) == 1 and "Traceback" not in stopped.stderr, stopped.stderr
    return lines[0]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signalled_run_checkpoints_says_how_to_resume_and_resumes_bit_for_bit(
        workdir: Path, reference_run: Path, signum: int) -> None:
    lines = [_signal_run_at("interval:5", "run.toml", workdir, signum)]
    name = signal.Signals(signum).name
    assert lines[0].startswith(f"bedsim: interrupted by {name}: run stopped at t = 0.1 s of 0.4 s, "
                               f"checkpoint cut/checkpoint.npz written; resume with: "), lines[0]
    assert resume_command(lines[0]) == ["run", "run.toml", "--out", "cut", "--resume"]
    assert (workdir / "cut" / "checkpoint.npz").is_file()
    assert read_time_series(workdir / "cut" / "run.nc").sizes["time"] == 5

    resumed = run_bedsim(resume_command(lines[0]), workdir)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming cut at t = 0.1 s" in resumed.stderr
    assert_same_run(workdir / "cut", reference_run)
    assert not (workdir / "cut" / "checkpoint.npz").exists()


TRACKED = "[output]\ntrajectory_grains = [0, 5, 9]\ntrajectory_interval = 0.004\n"
"""Grains whose trajectories the run inside an interval records, every 2 steps."""


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_inside_an_interval_stops_at_that_step_and_the_resumed_run_is_the_unbroken_one(
        workdir: Path, signum: int) -> None:
    # output intervals of 0.2 s (100 steps): the run stops after its first piece of one step
    (workdir / "long.toml").write_text(tiny_run_toml(interval=0.2) + TRACKED)
    whole = run_bedsim(["run", "long.toml", "--out", "whole"], workdir)
    assert whole.returncode == 0, whole.stderr
    line = _signal_run_at("piece:1", "long.toml", workdir, signum)
    assert line.startswith(f"bedsim: interrupted by {signal.Signals(signum).name}: run stopped at t = 0.002 s "
                           "of 0.4 s, checkpoint cut/checkpoint.npz written; resume with: "), line
    assert read_time_series(workdir / "cut" / "run.nc").sizes["time"] == 0, "no interval ended"
    assert read_time_series(workdir / "cut" / "trajectories.nc").sizes["time"] == 1, "the record at t = 0"
    resumed = run_bedsim(resume_command(line), workdir)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming cut at t = 0.002 s" in resumed.stderr
    assert_same_run(workdir / "cut", workdir / "whole")
    assert run_records(workdir / "cut" / "trajectories.nc") == run_records(workdir / "whole" / "trajectories.nc")


def test_a_second_sigint_stops_at_once_and_resume_still_gives_the_unbroken_run(
        workdir: Path, reference_run: Path) -> None:
    # the pause holds through signals: it stands for a long output interval
    process = start(["run", "run.toml", "--out", "cut", "--checkpoint-every", "0"], workdir,
                    pause="interval:2", hold=True)
    wait_for_pause(process, workdir)
    send(process, signal.SIGINT)
    time.sleep(0.2)
    assert process.poll() is None, "the first SIGINT waits for the interval to end"
    send(process, signal.SIGINT)
    stopped = finish(process, timeout=5)
    assert stopped.returncode == 130, stopped.stderr
    assert bedsim_lines(stopped.stderr) == ["bedsim: SIGINT again: stopped at once; the last checkpoint "
                                            "and every finished file are kept"], stopped.stderr
    assert read_time_series(workdir / "cut" / "run.nc").sizes["time"] == 2, "readable, synced records"
    assert sorted(p.name for p in (workdir / "cut").iterdir()) == [
        ".bedsim.lock", "checkpoint.npz", "config.toml", "run.nc"], "no temporary file left"
    resumed = run_bedsim(["run", "run.toml", "--out", "cut", "--resume", "--checkpoint-every", "0"], workdir)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming cut at t = 0.02 s" in resumed.stderr
    assert_same_run(workdir / "cut", reference_run)


OTHER_BED = TINY_BED.replace("seed = 3", "seed = 4")
"""A tiny bed that no other test settles."""


@pytest.fixture(scope="module")
def unbroken_other_bed(tmp_path_factory) -> Path:
    """OTHER_BED settled by one `bedsim settle` never stopped."""
    root = tmp_path_factory.mktemp("other-bed")
    (root / "other.toml").write_text(OTHER_BED)
    settled = run_bedsim(["settle", "other.toml", "--out", "whole.nc"], root)
    assert settled.returncode == 0, settled.stderr
    return root / "whole.nc"


def _settle_stopped_line(line: str, signum: int, checkpoint_folder: str, resume: str) -> tuple[str, int]:
    """The bed hash and grains at rest named by the one line of a settle stopped by
    ``signum``, after checking its words: its checkpoint in ``checkpoint_folder`` and the
    command ``resume``."""
    found = re.fullmatch(rf"bedsim: interrupted by {signal.Signals(signum).name}: settling bed (\w+) stopped "
                         rf"with (\d+) of 200 grains at rest, checkpoint {re.escape(checkpoint_folder)}"
                         rf"\.(\w+)\.nc\.settle\.npz written; resume with: {re.escape(resume)}", line)
    assert found is not None and found.group(1) == found.group(3), line
    return found.group(1), int(found.group(2))


@pytest.mark.parametrize(("signum", "pause"), [(signal.SIGTERM, "settle"), (signal.SIGINT, "settle-call:12")],
                         ids=["SIGTERM-at-the-start", "SIGINT-in-the-middle"])
def test_a_signalled_settle_keeps_a_checkpoint_and_resumes_to_the_unbroken_bed(
        workdir: Path, unbroken_other_bed: Path, signum: int, pause: str) -> None:
    (workdir / "other.toml").write_text(OTHER_BED)
    beds = workdir / "runs" / "beds"
    before = sorted(p.name for p in beds.iterdir() if not p.name.endswith(".lock"))
    process = start(["settle", "other.toml"], workdir, pause=pause)
    wait_for_pause(process, workdir)
    send(process, signum)
    stopped = finish(process)
    assert stopped.returncode == EXIT_STATUS[signum], stopped.stderr
    lines = bedsim_lines(stopped.stderr)
    assert [line for line in lines if "interrupted" in line] == [lines[-1]] and "Traceback" not in stopped.stderr
    bed_hash, at_rest = _settle_stopped_line(lines[-1], signum, "runs/beds/", "bedsim settle other.toml --resume")
    checkpoint = f".{bed_hash}.nc.settle.npz"
    after = sorted(p.name for p in beds.iterdir() if not p.name.endswith(".lock"))
    assert after == sorted([*before, checkpoint]), "the checkpoint, and no bed or temporary file"

    resumed = run_bedsim(resume_command(lines[-1]), workdir)
    assert resumed.returncode == 0, resumed.stderr
    assert (f"bedsim: resuming the settle of bed {bed_hash} from runs/beds/{checkpoint} ({at_rest} grains at rest)"
            in bedsim_lines(resumed.stderr)), resumed.stderr
    assert_same_bed(beds / f"{bed_hash}.nc", unbroken_other_bed)
    assert not (beds / checkpoint).exists(), "removed once the bed is stored"


def test_a_run_signalled_while_settling_its_bed_resumes_the_settle_and_gives_the_unbroken_run(
        tmp_path: Path, tiny_beds: Path, reference_run: Path) -> None:
    (tmp_path / "run.toml").write_text(tiny_run_toml())
    process = start(["run", "run.toml", "--out", "cut"], tmp_path, pause="settle-call:8")
    wait_for_pause(process, tmp_path)
    send(process, signal.SIGTERM)
    stopped = finish(process)
    assert stopped.returncode == 143, stopped.stderr
    lines = bedsim_lines(stopped.stderr)
    bed_hash, at_rest = _settle_stopped_line(lines[-1], signal.SIGTERM, "runs/beds/",
                                             "bedsim run run.toml --out cut --resume")
    resumed = run_bedsim(resume_command(lines[-1]), tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert f"bedsim: resuming the settle of bed {bed_hash}" in resumed.stderr
    assert_same_bed(tmp_path / "runs" / "beds" / f"{bed_hash}.nc", tiny_beds / "beds" / f"{bed_hash}.nc")
    assert_same_run(tmp_path / "cut", reference_run)


def test_a_settle_without_resume_sets_a_damaged_checkpoint_aside_in_one_line_and_settles_from_the_start(
        tmp_path: Path, unbroken_other_bed: Path) -> None:
    (tmp_path / "other.toml").write_text(OTHER_BED)
    process = start(["settle", "other.toml", "--out", "cut.nc"], tmp_path, pause="settle-call:5")
    wait_for_pause(process, tmp_path)
    send(process, signal.SIGTERM)
    assert finish(process).returncode == 143
    checkpoint = tmp_path / ".cut.nc.settle.npz"
    checkpoint.write_bytes(checkpoint.read_bytes()[:1000])
    again = run_bedsim(["settle", "other.toml", "--out", "cut.nc"], tmp_path)
    assert again.returncode == 0, again.stderr
    said = [line for line in bedsim_lines(again.stderr) if "checkpoint" in line]
    assert len(said) == 1 and said[0].startswith("bedsim: settle checkpoint .cut.nc.settle.npz is not readable "
                                                 "(truncated or damaged?): "), again.stderr
    assert said[0].endswith(": removed; settling from the start"), said
    assert_same_bed(tmp_path / "cut.nc", unbroken_other_bed)
    assert not checkpoint.exists()


@pytest.mark.parametrize(("signum", "workers"), [(signal.SIGINT, 1), (signal.SIGTERM, 2)],
                         ids=["SIGINT-in-process", "SIGTERM-two-workers"])
def test_a_signalled_sweep_stops_its_runs_at_checkpoints_and_a_rerun_finishes_it_bit_for_bit(
        workdir: Path, reference_sweep: Path, signum: int, workers: int) -> None:
    (workdir / "sweep.toml").write_text(tiny_sweep_toml("cut"))
    args = ["sweep", "sweep.toml"] + (["--workers", str(workers)] if workers > 1 else [])
    process = start(args, workdir, pause="interval:5")
    wait_for_pause(process, workdir)
    children = psutil.Process(process.pid).children(recursive=True)
    send(process, signum)
    stopped = finish(process)
    assert stopped.returncode == EXIT_STATUS[signum], stopped.stderr
    lines = [line for line in bedsim_lines(stopped.stderr) if "interrupted" in line]
    assert len(lines) == 1 and "Traceback" not in stopped.stderr, stopped.stderr
    assert f"interrupted by {signal.Signals(signum).name}: sweep cut stopped with 0 of 2 runs finished" in lines[0]
    assert "checkpoint.npz written" in lines[0]
    assert resume_command(lines[0]) == args
    psutil.wait_procs(children, timeout=10)
    assert not [child for child in children if child.is_running() and child.status() != psutil.STATUS_ZOMBIE]
    rerun = run_bedsim(args, workdir)
    assert rerun.returncode == 0, rerun.stderr
    assert rerun.stderr.count("resuming ") >= 1
    assert_same_sweep(workdir / "cut", reference_sweep)
