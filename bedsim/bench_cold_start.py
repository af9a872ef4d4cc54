"""``make bench`` (cold start): the first run on a fresh machine, compile included.

``bedsim run configs/demo.toml`` (5 s of transport at 10 Pa over the paper's bed) with
its bed stored and the numba cache empty, as a user's first command after
``make setup`` and a settle. Each turn runs it in a process of its own with a new,
empty numba cache, once compiling on one core (``BEDSIM_COMPILE_HELPER=0``) and once
with the drift compiled by a helper on the second core (``bedsim.compile_ahead``),
the two in alternation so that the machine's drifts in speed fall on both. Reported:
wall and CPU seconds of each (the helper's CPU included), their ratio, and the target
of TARGET_WALL_S.

A second table gives the cold compile of each scene's step alone: the settling step
(a 100-grain settle), and a transport step with everything in it, without sheltering
(shelter length 0) and of the saltation scene (each its scene built over a 600-grain
bed and advanced one step), each in a fresh process with an empty cache, one core
against the helper.

Run as ``python -m bedsim.bench_cold_start [--turns N] [--no-scenes]`` (default 2
turns of each). The demo's bed is settled first into runs/beds/ if it is not there.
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


def _timed_child(args: list[str], cwd: Path, folder: Path, helper: bool, what: str) -> dict[str, float]:
    """``python ARGS`` in ``cwd`` with an empty numba cache under ``folder`` and the
    compile helper on or off: its wall and CPU seconds (its children's included)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(folder / "numba"), "BEDSIM_COMPILE_HELPER": "1" if helper else "0"}
    cpu = _children_cpu_s()
    started = time.perf_counter()
    done = subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"bench_cold_start: {what} failed: {done.stderr.strip().splitlines()[-1:]}")
    return {"wall_s": wall, "cpu_s": _children_cpu_s() - cpu}


def cold_run(helper: bool, folder: Path) -> dict[str, float]:
    """One ``bedsim run`` of the demo with an empty numba cache under ``folder``: its
    wall and CPU seconds."""
    args = ["-m", "bedsim", "run", str(CONFIG), "--out", str(folder / "demo"), "--overwrite"]
    return _timed_child(args, ROOT, folder, helper, "bedsim run")


SCENES = {
    "settling step": None,
    "transport step": {},
    "transport, no sheltering": {"shelter": {"length": 0.0}},
    "saltation scene": {"scene": {"kind": "saltation", "layer_velocity": 0.8, "grain_diameters": [0.004]}},
}
"""The steps whose cold compile the second table times: a settle, or the run-config
tables of a scene over the small bed."""

SMALL_BED = {"bed": {"grain_count": 600, "length_x": 0.03, "length_y": 0.03, "settling": {"batch_size": 100}}}
"""The bed the transport scenes are built over (the suite's small bed)."""


def compile_case(case: str, bed_path: str) -> dict[str, bool]:
    """Compile (cold cache: build and advance one step) the scene ``case`` of SCENES over
    the bed file ``bed_path``, or the settling step by settling 100 grains. Returns the
    processes compiled into the step (``engine.features.describe``; the settling step:
    {"settling": True})."""
    from bedsim.bed.settle import Settling
    from bedsim.bed.store import read_bed
    from bedsim.config.models import SettleConfig
    from bedsim.config.run_models import RunConfig
    from bedsim.engine.features import describe
    from bedsim.run.scene import scene_features
    from bedsim.sweep.execute import compile_scene

    tables = SCENES[case]
    if tables is None:
        Settling(SettleConfig.model_validate({"bed": {"grain_count": 100, "length_x": 0.03,
                                                      "length_y": 0.03}})).run()
        return {"settling": True}
    arrays, _ = read_bed(bed_path)
    config = RunConfig.model_validate({"bed": {"path": bed_path}, **tables})
    compile_scene(config, arrays, SettleConfig.model_validate(SMALL_BED).bed)
    return describe(scene_features(config))


def cold_compile(case: str, bed_path: Path, helper: bool, folder: Path) -> dict[str, float]:
    """``compile_case`` in a fresh process with an empty numba cache under ``folder``."""
    code = "import sys; from bedsim.bench_cold_start import compile_case; compile_case(sys.argv[1], sys.argv[2])"
    return _timed_child(["-c", code, case, str(bed_path)], folder, folder, helper, f"compiling {case}")


def scene_table() -> None:
    """The second table: each scene's cold compile, one core against the helper."""
    from bedsim.bed.settle import settle_bed
    from bedsim.bed.store import write_bed
    from bedsim.config.models import SettleConfig

    rows = []
    with tempfile.TemporaryDirectory(prefix="bedsim-cold-") as root:
        bed_path = Path(root) / "small.nc"
        settle = SettleConfig.model_validate(SMALL_BED)
        arrays, diagnostics = settle_bed(settle)
        write_bed(bed_path, arrays, settle, diagnostics)
        for case in SCENES:
            measured = {}
            for helper in (False, True):
                with tempfile.TemporaryDirectory(prefix="case-", dir=root) as folder:
                    measured[helper] = cold_compile(case, bed_path, helper, Path(folder))
            one, two = measured[False], measured[True]
            rows.append([case, f"{one['wall_s']:.1f} ({one['cpu_s']:.1f})", f"{two['wall_s']:.1f} ({two['cpu_s']:.1f})",
                         f"{two['wall_s'] / one['wall_s']:.2f}"])
    print_table(["cold compile of a step, wall s (CPU s)", "on one core", "with the helper", "ratio"], rows)


def main(argv: list[str] | None = None) -> int:
    """Time the cold starts and print the table to stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--turns", type=int, default=2, help="Cold starts of each kind (default 2).")
    parser.add_argument("--no-scenes", action="store_true", help="Leave out the table of each scene's compile.")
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
    print(f"\nwith the helper / on one core, turn by turn: {', '.join(f'{r:.2f}' for r in ratios)}\n")
    if not args.no_scenes:
        scene_table()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
