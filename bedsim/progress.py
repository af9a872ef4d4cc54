"""A small progress reporter for long commands; it writes to stderr, never stdout.

On a terminal it redraws one line with carriage returns; elsewhere (a log file, a pipe,
CI) it writes one line each time another ~10 % is done, so logs stay short.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """Callable ``progress(done, total)`` that draws a bar on `stream` (default stderr).

    label: what is counted ("settling"); unit: the counted thing ("grains");
    width: characters of the bar on a terminal; min_interval_s: least time between
    terminal redraws (s); tty: force terminal (True) or line (False) mode, default
    ``stream.isatty()``.
    """

    def __init__(
        self,
        label: str,
        unit: str = "",
        *,
        stream: TextIO | None = None,
        width: int = 30,
        min_interval_s: float = 0.1,
        tty: bool | None = None,
    ) -> None:
        self.label = label
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.min_interval_s = min_interval_s
        if tty is None:
            isatty = getattr(self.stream, "isatty", None)
            tty = bool(isatty()) if callable(isatty) else False
        self.tty = tty
        self.started = time.monotonic()
        self._last_draw = float("-inf")
        self._last_decile = -1
        self._drawn = False
        self._last: tuple[int, int] | None = None

    def _text(self, done: int, total: int) -> str:
        """One status line, e.g. "settling [#####.....] 50% 25000/50000 grains 12 s"."""
        fraction = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        elapsed = time.monotonic() - self.started
        counted = f"{done}/{total}" + (f" {self.unit}" if self.unit else "")
        if self.tty:
            filled = int(round(fraction * self.width))
            bar = "#" * filled + "." * (self.width - filled)
            return f"{self.label} [{bar}] {fraction:4.0%} {counted} {elapsed:.0f} s"
        return f"{self.label}: {fraction:4.0%} {counted} {elapsed:.0f} s"

    def __call__(self, done: int, total: int) -> None:
        """Report that `done` of `total` items are finished; a count that falls back
        (or a new total) starts a new task on the same bar, e.g. the next of several beds."""
        if self._last is not None and (done < self._last[0] or total != self._last[1]):
            self._last_decile = -1
            self.started = time.monotonic()
        self._last = (done, total)
        if self.tty:
            now = time.monotonic()
            if now - self._last_draw < self.min_interval_s and done < total:
                return
            self._last_draw = now
            self.stream.write("\r" + self._text(done, total) + "\x1b[K")
            self.stream.flush()
            self._drawn = True
            return
        decile = int(10 * done / total) if total > 0 else 10
        if decile > self._last_decile:
            self._last_decile = decile
            self.stream.write(self._text(done, total) + "\n")
            self.stream.flush()

    def close(self) -> None:
        """Finish the terminal line (draw the last state) so later messages start clean."""
        if self.tty and self._drawn:
            if self._last is not None:
                self.stream.write("\r" + self._text(*self._last) + "\x1b[K")
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
