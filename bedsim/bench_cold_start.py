"""``make bench`` (cold start): the first run on a fresh machine, compile included.

``bedsim run configs/demo.toml`` (5 s of transport at 10 Pa over the paper's bed) with
its bed stored and the numba cache empty, as a user's first command after
``make setup`` and a settle. Each turn runs it in a process of its own with a new,
empty numba cache, once compiling on one core (``BEDSIM_COMPILE_HELPER=0``) and once
with the drift compiled by a helper on the second core (``bedsim.compile_ahead``),
the two in alternation so that the machine's drifts in speed fall on both. Reported:
wall and CPU seconds of each (the helper's CPU included), their ratio, and the target
of TARGET_WALL_S.

Run as ``python -m bedsim.bench_cold_start [--turns N]`` (default 2 turns of each).
The demo's bed is settled first into runs/beds/ if it is not there.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bedsim.bench import print_table

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "demo.toml"
TARGET_WALL_S = 60.0
"""Seconds asked of the cold start (compile included, bed stored)."""


def _children_cpu_s() -> float:
    """User + system CPU seconds of every finished child process so far (their children included)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def cold_run(helper: bool, folder: Path) -> dict[str, float]:
    """One ``bedsim run`` of the demo with an empty numba cache under ``folder``: its
    wall and CPU seconds."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(folder / "numba"), "BEDSIM_COMPILE_HELPER": "1" if helper else "0"}
    cpu = _children_cpu_s()
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "bedsim", "run", str(CONFIG), "--out", str(folder / "demo"),
                           "--overwrite"], cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"bench_cold_start: bedsim run failed: {done.stderr.strip().splitlines()[-1:]}")
    return {"wall_s": wall, "cpu_s": _children_cpu_s() - cpu}


def main(argv: list[str] | None = None) -> int:
    """Time the cold starts and print the table to stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--turns", type=int, default=2, help="Cold starts of each kind (default 2).")
    args = parser.parse_args(argv)
    from bedsim.config.io import load_config
    from bedsim.config.run_models import RunConfig
    from bedsim.run.bedsource import obtain_bed

    obtain_bed(load_config(CONFIG, RunConfig), ROOT / "runs")  # settled once, then loaded
    runs: dict[bool, list[dict[str, float]]] = {False: [], True: []}
    for _ in range(args.turns):
        for helper in (False, True):
            with tempfile.TemporaryDirectory(prefix="bedsim-cold-") as folder:
                runs[helper].append(cold_run(helper, Path(folder)))
    one, two = ([r["wall_s"] for r in runs[h]] for h in (False, True))
    ratios = [b / a for a, b in zip(one, two)]
    rows = [[label, *(f"{statistics.median(r[key] for r in runs[h]):.1f} ({min(r[key] for r in runs[h]):.1f}-"
                      f"{max(r[key] for r in runs[h]):.1f})" for h in (False, True))]
            for label, key in (("wall s, median (range)", "wall_s"), ("CPU s, median (range)", "cpu_s"))]
    rows.append(["against the target of %g s" % TARGET_WALL_S,
                 *(f"{statistics.median(w) / TARGET_WALL_S:.2f}" for w in (one, two))])
    print_table([f"cold start of bedsim run {CONFIG.name}, {args.turns} turns", "compiled on one core",
                 "with the helper"], rows)
    print(f"\nwith the helper / on one core, turn by turn: {', '.join(f'{r:.2f}' for r in ratios)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
