"""``python -m bedsim.bench_ab BASE``: this checkout's engine against commit BASE's, in turns.

The speed targets are ratios against the engine before a change, measured in one
benchmark run, because this machine's speed varies by a quarter between sessions. BASE
(any commit) is checked out detached under ``.bench_ab/<commit>/``; each side has a
numba cache of its own there, and both read this checkout's stored beds (runs/beds), so
they start from the same grains. For each case the sides take turns, ``--rounds``
times: a child process of the side's own code spins the scene up, copies its state and
times ``steps`` steps from that copy ``--turns`` times (process CPU seconds, fastest
kept). Printed per case: each side's fastest time of each round, its moving grains at
the end (the same on both sides when the change kept the runs bit for bit), and the
ratio this / base of the fastest times.

Run as ``python -m bedsim.bench_ab BASE [--cases small yade paper] [--rounds 2] [--turns 5]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from bedsim.bench import print_table

ROOT = Path(__file__).resolve().parents[1]
"""This checkout."""

CHILD = """
import json, sys, time
import numpy as np
from bedsim.config.run_models import RunConfig
from bedsim.run.bedsource import obtain_bed
from bedsim.run.scene import build_scene
from bedsim.run.simulation import Simulation
job = json.loads(sys.argv[1])
config = RunConfig.model_validate(job["config"])
stored = obtain_bed(config, job["runs_dir"])
sc = build_scene(config, stored.arrays, stored.spec)
Simulation.stretch(sc, job["spin_up_steps"]).run()
saved = [[np.copy(v) if isinstance(v, np.ndarray) else v for v in state] for state in (sc.grains, sc.flow)]
times = []
for _ in range(job["turns"]):
    for state, copies in zip((sc.grains, sc.flow), saved):
        for value, copy in zip(state, copies):
            if isinstance(value, np.ndarray):
                value[...] = copy
    start = time.process_time()
    Simulation.stretch(sc, job["steps"]).run()
    times.append(time.process_time() - start)
print(json.dumps({"times": times, "moving": int(sc.grains.n_mobile[0])}))
"""
"""The timing child, in the stable API both sides have: config, bed, scene, Simulation."""


def cases() -> dict[str, tuple[dict, int, int]]:
    """{name: (run config as JSON, spin-up steps, timed steps)} of the cases."""
    from bedsim.bench_profile import _config
    from bedsim.bench_yade import config_at
    from bedsim.config.run_models import RunConfig

    small = RunConfig.model_validate({"bed": {"depth": 0.03, "length_x": 0.1, "length_y": 0.1, "seed": 7,
                                              "settling": {"batch_size": 250}}, "flow": {"tau_star": 0.6}})
    return {
        "small": (small.model_dump(mode="json"), 250, 250),  # 100 mm bed, tau* 0.6, newton
        "yade": (config_at(0.5).model_dump(mode="json"), 1000, 250),  # the YADE scene at tau* 0.5
        "paper": (_config("newton", False).model_dump(mode="json"), 1500, 50),  # the paper bed at 40 Pa
    }


def base_checkout(base: str, root: Path = ROOT) -> Path:
    """The checkout of commit ``base`` under root/.bench_ab/, made (git worktree) when missing."""
    commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--verify", f"{base}^{{commit}}"],
                            capture_output=True, text=True, check=True).stdout.strip()
    where = root / ".bench_ab" / commit[:12]
    if not (where / "bedsim").is_dir():
        subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", str(where), commit],
                       capture_output=True, text=True, check=True)
    return where


def measure(checkout: Path, cache: Path, job: dict) -> dict:
    """One turn of the timing child in ``checkout``'s code, numba cache ``cache``: its
    {"times": CPU s of each turn, "moving": moving grains at the end}."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env.pop("PYTHONPATH", None)
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(job)], cwd=checkout, env=env,
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{checkout}: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def ratio_row(name: str, base: list[dict], this: list[dict]) -> list[str]:
    """A table row: each side's fastest time per round, moving grains, and this / base."""
    def times(side):
        return " / ".join(f"{min(r['times']):.3f}" for r in side)

    def moving(side):
        return "/".join(sorted({str(r["moving"]) for r in side}))

    best_base = min(min(r["times"]) for r in base)
    best_this = min(min(r["times"]) for r in this)
    return [name, times(base), times(this), f"{moving(base)} / {moving(this)}", f"{best_this / best_base:.2f}"]


def main(argv: list[str] | None = None) -> int:
    """Time each case on both sides, in turns, and print the table to stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", help="the commit to compare with (e.g. HEAD~1)")
    parser.add_argument("--cases", nargs="+", default=["small", "yade"], choices=sorted(cases()))
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--turns", type=int, default=5)
    args = parser.parse_args(argv)
    base = base_checkout(args.base)
    sides = {"base": (base, ROOT / ".bench_ab" / "cache-base"), "this": (ROOT, ROOT / ".bench_ab" / "cache-this")}
    runs_dir = str((Path.cwd() / "runs").resolve())
    rows = []
    for name in args.cases:
        config, spin_up, steps = cases()[name]
        job = {"config": config, "runs_dir": runs_dir, "spin_up_steps": spin_up, "steps": steps, "turns": args.turns}
        results = {"base": [], "this": []}
        for _ in range(args.rounds):
            for side, (checkout, cache) in sides.items():
                results[side].append(measure(checkout, cache, job))
        rows.append(ratio_row(f"{name} ({steps} steps after {spin_up})", results["base"], results["this"]))
    print(f"base {args.base} ({base.name}) against this checkout; CPU s, fastest of {args.turns} per round")
    print_table(["case", "base", "this", "moving grains (base / this)", "this / base"], rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
