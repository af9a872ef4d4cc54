"""Pause points for the fault tests: inert unless ``BEDSIM_PAUSE_AT`` is set.

``BEDSIM_PAUSE_AT=<point>[:<n>]`` makes the process stop the n-th time (default the
first) it reaches ``pause_point(<point>)``: it creates the file named by
``BEDSIM_PAUSE_MARK`` (holding its pid) and sleeps until a signal comes (SIGINT or
SIGTERM under `bedsim.interrupt`), the mark file is removed, or PAUSE_LIMIT_S have
passed; with ``BEDSIM_PAUSE_HOLD=1`` signals do not end the pause (it stands for work
that takes long, so that a second signal arrives in the middle of it). A test then sends the
signal, or SIGKILL, at that exact point. The points:

- ``interval``: a run's output interval is written and synced, before its checkpoint;
- ``record-write``: the first variable of a record of a netCDF time series
  (``output.timeseries``: run.nc) is written, the rest of the record not yet;
- ``piece``: a run between two pieces of the steps of an interval (``run.simulation``;
  a run's first piece is one step);
- ``checkpoint-write``: half of a checkpoint's bytes (a run's or a settle's) are in its
  temporary file;
- ``checkpoint-rename``: the checkpoint's temporary file is whole, before the rename;
- ``settle``: a bed about to be settled into the shared cache, its lock held;
- ``settle-call``: a settle between two compiled calls of its steps, before it looks
  whether a settle checkpoint is due (``run.settle_checkpoint``);
- ``atomic-rename``: a file written by `bedsim.atomic` (bed, config.toml, summary.json)
  is whole under its temporary name, before the rename;
- ``sweep-spec-rename``: likewise for a sweep folder's sweep.toml.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from pathlib import Path

from bedsim.interrupt import requested

__all__ = ["pause_point", "PAUSE_ENV", "MARK_ENV"]

PAUSE_ENV = "BEDSIM_PAUSE_AT"
MARK_ENV = "BEDSIM_PAUSE_MARK"
HOLD_ENV = "BEDSIM_PAUSE_HOLD"
PAUSE_LIMIT_S = 60.0
"""Longest pause (s), so that a test that forgets its process cannot hang it."""

_reached: Counter[str] = Counter()


def pause_point(name: str) -> None:
    """Pause here when ``BEDSIM_PAUSE_AT`` names ``name`` (see the module docstring)."""
    wanted = os.environ.get(PAUSE_ENV)
    if not wanted:
        return
    point, _, nth = wanted.partition(":")
    if point != name:
        return
    _reached[name] += 1
    if _reached[name] != int(nth or 1):
        return
    mark = Path(os.environ[MARK_ENV])
    mark.write_text(str(os.getpid()))
    deadline = time.monotonic() + PAUSE_LIMIT_S
    holding = os.environ.get(HOLD_ENV) == "1"
    while (holding or requested() is None) and mark.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
