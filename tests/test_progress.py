"""Progress on stderr: a line each ~10 % in a log, with the time since the first report
and the time left at the mean rate; a rich bar on a terminal."""

from __future__ import annotations

import io

import pytest

from bedsim import progress as progress_module
from bedsim.progress import ProgressBar, format_seconds

pytestmark = pytest.mark.contract


class Clock:
    """A monotonic clock the test moves by hand (s)."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch):
    fake = Clock()
    monkeypatch.setattr(progress_module.time, "monotonic", fake)
    return fake


def test_a_log_gets_one_line_a_tenth_with_the_time_left(clock):
    out = io.StringIO()
    bar = ProgressBar("settling", "grains", stream=out, tty=False)
    clock.now += 90.0  # compiling before the first report is not counted
    for done in range(0, 1001, 25):
        bar(done, 1000)
        clock.now += 1.0  # 25 grains a second
    lines = out.getvalue().splitlines()
    assert len(lines) == 11
    assert lines[0] == "settling:   0% 0/1000 grains, 0 s"
    # at 500 grains, 20 s after the first report: 500 more at the same rate
    assert lines[5] == "settling:  50% 500/1000 grains, 20 s, about 20 s left"
    assert lines[-1] == "settling: 100% 1000/1000 grains, 40 s"


def test_an_estimated_total_may_change_and_a_new_task_restarts_the_clock(clock):
    out = io.StringIO()
    bar = ProgressBar("settling", "grains", stream=out, tty=False)
    bar(0, 100)
    clock.now += 10.0
    bar(50, 120)  # the estimate of the final count grew
    clock.now += 100.0
    bar(0, 200)  # the next bed
    clock.now += 10.0
    bar(100, 200)
    lines = out.getvalue().splitlines()
    assert lines[1] == "settling:  42% 50/120 grains, 10 s, about 14 s left"
    assert lines[-1] == "settling:  50% 100/200 grains, 10 s, about 10 s left"


def test_a_terminal_gets_a_bar_and_nothing_reaches_stdout(clock, capsys):
    out = io.StringIO()
    with ProgressBar("running", "intervals", stream=out, tty=True) as bar:
        for done in range(11):
            bar(done, 10)
    drawn = out.getvalue()
    assert "running" in drawn and "10/10" in drawn and "100%" in drawn
    assert capsys.readouterr().out == ""


def test_durations_read_as_seconds_minutes_and_hours():
    assert [format_seconds(s) for s in (0.4, 42.0, 185.0, 3725.0)] == ["0 s", "42 s", "3 min 05 s", "1 h 02 min"]
