"""Progress of long commands on stderr, never stdout: the fraction of the real total,
the elapsed time and an estimate of the time left.

On a terminal ``rich`` draws and redraws a bar; elsewhere (a log file, a pipe, CI) one
plain line is written each time another ~10 % is done, so logs stay short and readable
by a program. The estimate of the time left assumes the rest goes at the mean rate so
far.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

__all__ = ["ProgressBar", "format_seconds"]


def format_seconds(seconds: float) -> str:
    """A duration (s) as "42 s", "3 min 05 s" or "1 h 02 min"."""
    seconds = max(0.0, seconds)
    if seconds < 60.0:
        return f"{seconds:.0f} s"
    if seconds < 3600.0:
        minutes, rest = divmod(int(round(seconds)), 60)
        return f"{minutes} min {rest:02d} s"
    hours, rest = divmod(int(round(seconds)) // 60, 60)
    return f"{hours} h {rest:02d} min"


class ProgressBar:
    """Callable ``progress(done, total)`` reporting on ``stream`` (default stderr).

    label: what is done ("settling"); unit: the counted thing ("grains"); tty: force
    terminal (True) or line (False) mode, default ``stream.isatty()``. ``total`` may
    change between calls when it is an estimate (the final grain count of a
    depth-targeted settle); a count that falls back starts a new task, e.g. the next of
    several beds.
    """

    def __init__(self, label: str, unit: str = "", *, stream: TextIO | None = None,
                 tty: bool | None = None) -> None:
        self.label = label
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        if tty is None:
            isatty = getattr(self.stream, "isatty", None)
            tty = bool(isatty()) if callable(isatty) else False
        self.tty = tty
        self.started: float | None = None  # the first report: work before it (compiling) is not timed
        self._first_done = 0
        self._last_decile = -1
        self._last: tuple[int, int] | None = None
        self._bar: Progress | None = None
        self._task = None

    def line(self, done: int, total: int) -> str:
        """One status line, e.g. "settling: 50% 25000/50000 grains, 12 s, about 12 s left".

        The elapsed time counts from the first report of the task; the time left assumes
        the rest goes at the mean rate since then."""
        fraction = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        elapsed = time.monotonic() - self.started if self.started is not None else 0.0
        counted = f"{done}/{total}" + (f" {self.unit}" if self.unit else "")
        text = f"{self.label}: {fraction:4.0%} {counted}, {format_seconds(elapsed)}"
        if done > self._first_done and done < total:
            text += f", about {format_seconds(elapsed / (done - self._first_done) * (total - done))} left"
        return text

    def _start_bar(self) -> None:
        console = Console(file=self.stream, force_terminal=True)
        self._bar = Progress(
            TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
            MofNCompleteColumn(), TextColumn(self.unit), TimeElapsedColumn(), TextColumn("left"),
            TimeRemainingColumn(), console=console, transient=False,
        )
        self._bar.start()
        self._task = self._bar.add_task(self.label, total=None)

    def __call__(self, done: int, total: int) -> None:
        """Report that ``done`` of ``total`` items are finished."""
        restart = self._last is not None and done < self._last[0]
        if restart or self.started is None:
            self._last_decile = -1
            self.started = time.monotonic()
            self._first_done = done
        self._last = (done, total)
        if self.tty:
            if self._bar is None:
                self._start_bar()
            elif restart:
                self._bar.reset(self._task)
            self._bar.update(self._task, completed=done, total=max(total, 1))
            return
        decile = min(10, int(10 * done / total)) if total > 0 else 10
        if decile > self._last_decile:
            self._last_decile = decile
            self.stream.write(self.line(done, total) + "\n")
            self.stream.flush()

    def close(self) -> None:
        """Stop the terminal bar (its last state stays on screen) so later messages start clean."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
