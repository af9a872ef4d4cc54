"""Stopping on SIGINT and SIGTERM without losing work (docs/reliability.md).

While `stops_cleanly` is active the first SIGINT (Ctrl-C) or SIGTERM (what a batch
scheduler sends before it kills a job) only sets a flag. The loops look at it where the
state is whole: a run between two pieces of its steps, inside an output interval or at
its end (it then writes a checkpoint; ``run.simulation``), a settle between two
compiled calls of its steps (it writes a settle checkpoint; ``run.settle_checkpoint``),
a sweep between runs. They raise `Interrupted`, and `stops_cleanly` prints one line on
stderr, saying where the work stopped and the command that resumes it, and exits with
128 + the signal number (130 for SIGINT, 143 for SIGTERM). A second signal exits at once, with
the same status: every file bedsim writes is renamed into place whole or appended and
synced, so even then no file is left corrupt (at most the intervals since the last
checkpoint are lost, as after a kill).

The handler never touches the engine's arrays, so results do not depend on when or
whether a signal came.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import typer

__all__ = ["Interrupted", "stops_cleanly", "requested", "check", "on_interrupt", "install_handlers",
           "request", "forget"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that ask bedsim to stop cleanly."""

_received: list[int] = []
_callbacks: list[Callable[[int], None]] = []


class Interrupted(Exception):
    """Work stopped at a clean point after SIGINT or SIGTERM.

    signum: the signal; where: what was stopped and what is kept, one clause
    ("run stopped at t = 0.12 s of 0.4 s, checkpoint r1/checkpoint.npz written").
    """

    def __init__(self, signum: int, where: str) -> None:
        self.signum = signum
        self.where = where
        super().__init__(where)

    @property
    def exit_status(self) -> int:
        """128 + the signal number, the shell's convention (130 SIGINT, 143 SIGTERM)."""
        return 128 + self.signum


def _handler(signum: int, frame) -> None:
    """First signal: remember it and tell the callbacks; a second one: exit at once."""
    if _received:
        os.write(2, f"bedsim: {signal.Signals(signum).name} again: stopped at once; "
                    f"the last checkpoint and every finished file are kept\n".encode())
        os._exit(128 + signum)
    _received.append(signum)
    for callback in list(_callbacks):
        callback(signum)


def _worker_handler(signum: int, frame) -> None:
    """In a sweep's worker: remember the first SIGTERM; later ones change nothing (the
    worker exits at once only when its parent is gone, see ``sweep.execute``)."""
    request(signum)


def install_handlers(worker: bool = False) -> None:
    """Make SIGINT and SIGTERM set the flag (the main thread only; a no-op elsewhere).
    Used by `stops_cleanly`; ``worker=True`` in the local worker processes of a sweep,
    which ignore SIGINT (a Ctrl-C reaches the whole process group: the sweep passes it
    on as one SIGTERM) and stop cleanly on SIGTERM."""
    if threading.current_thread() is not threading.main_thread():
        return
    _received.clear()
    if worker:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, _worker_handler)
        return
    for signum in SIGNALS:
        signal.signal(signum, _handler)


def request(signum: int) -> None:
    """Ask for a clean stop as signal ``signum`` would, from code: a sweep's stop event
    on a dask worker (``sweep.execute``), where no signal reaches the run."""
    if not _received:
        _received.append(signum)


def forget() -> None:
    """Drop a stop asked for: a dask worker's next sweep starts afresh."""
    _received.clear()


def requested() -> int | None:
    """The signal number received since the handlers were installed, or None."""
    return _received[0] if _received else None


def check(where: Callable[[], str]) -> None:
    """Raise `Interrupted` (with the text ``where()``) if a signal came."""
    signum = requested()
    if signum is not None:
        raise Interrupted(signum, where())


@contextmanager
def on_interrupt(callback: Callable[[int], None]) -> Iterator[None]:
    """Call ``callback(signum)`` from the handler when a signal comes while inside."""
    _callbacks.append(callback)
    try:
        yield
    finally:
        _callbacks.remove(callback)


@contextmanager
def stops_cleanly(resume_command: str) -> Iterator[None]:
    """Inside, SIGINT and SIGTERM stop the work at a clean point; an `Interrupted`
    raised inside is reported as one line naming ``resume_command`` and exits with
    128 + the signal number. SIGXFSZ is ignored, so that a write past a file-size limit
    fails (OSError EFBIG) and is reported in one line. The previous handlers are
    restored on leaving."""
    main = threading.current_thread() is threading.main_thread()
    previous = {signum: signal.getsignal(signum) for signum in (*SIGNALS, signal.SIGXFSZ)} if main else {}
    install_handlers()
    if main:
        # past a file-size limit (ulimit -f) a write then fails with EFBIG, reported in one
        # line, instead of the process being killed by SIGXFSZ
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        yield
    except Interrupted as stop:
        name = signal.Signals(stop.signum).name
        print(f"bedsim: interrupted by {name}: {stop.where}; resume with: {resume_command}",
              file=sys.stderr, flush=True)
        raise typer.Exit(stop.exit_status) from None
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _received.clear()
