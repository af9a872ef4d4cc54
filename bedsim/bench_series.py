"""``make bench`` (series part): what a sweep such as figure 10's will cost on this machine.

Each distinct run of the sweep file, apart from its bed seed (replicate beds cost
alike), is measured once over the first bed in a child process of its own
(``bench_transport.measure_in_child``): a spin-up from the bed at rest, then a timed
stretch. Its CPU seconds per simulated second, times the run's duration, give each run's
cost; the sweep's wall time on ``--workers`` processes follows as ``bedsim sweep``
schedules them (``sweep.execute.longest_first``), each to the first free worker
(``projected_wall_s``).
Settling the beds is not counted. A few seconds after the spin-up can move more or
fewer grains than a run's equilibrium (figure 10's sweep: 2.1 h projected, 1 h 57 min
measured, docs/validation.md), so the projection is an estimate to set beside a measured sweep.

Run as ``python -m bedsim.bench_series SWEEP.toml [--workers N] [--spin-up S] [--measured S]``.
"""

from __future__ import annotations

import argparse
import heapq
from collections.abc import Sequence
from pathlib import Path

__all__ = ["projected_wall_s", "distinct_runs", "main"]


def projected_wall_s(costs_s: Sequence[float], workers: int) -> float:
    """Wall time (s) of runs costing ``costs_s`` (s each), handed out in that order to
    ``workers`` processes, each to the worker that is free first."""
    if workers < 1:
        raise ValueError("workers must be at least 1")
    free = [0.0] * workers
    for cost in costs_s:
        heapq.heappush(free, heapq.heappop(free) + cost)
    return max(free)


def _group_key(swept: dict) -> tuple:
    """A run's swept values without the bed seed (replicate beds cost alike)."""
    return tuple(sorted((name, value) for name, value in swept.items() if name != "bed_seed"))


def distinct_runs(path: Path):
    """The runs of sweep file ``path`` grouped by everything but the bed seed: a list of
    (one run's config over the first bed seed, how many runs share it, their swept
    values without the bed seed), and every run's group key in the order ``bedsim
    sweep`` hands the runs to its workers (``sweep.execute.longest_first``)."""
    from bedsim.config.io import load_config
    from bedsim.config.sweep_models import SweepConfig
    from bedsim.sweep.execute import longest_first
    from bedsim.sweep.expand import expand

    runs = expand(load_config(path, SweepConfig), str(path))
    groups: dict[tuple, list] = {}
    for run in runs:
        key = _group_key(run.swept)
        if key not in groups:
            groups[key] = [run.config, 0, dict(key)]
        groups[key][1] += 1
    return [tuple(group) for group in groups.values()], [_group_key(run.swept) for run in longest_first(runs)]


def main(argv: list[str] | None = None) -> int:
    """Measure each distinct run of a sweep file and print the table and the projection."""
    from bedsim.bench_transport import measure_in_child
    from bedsim.textformat import toml_value

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="A sweep file (bedsim sweep).")
    parser.add_argument("--workers", type=int, default=2, help="Processes the sweep would run on.")
    parser.add_argument("--spin-up", type=float, default=3.0, help="Simulated seconds before the timing (s).")
    parser.add_argument("--measured", type=float, default=1.0, help="Simulated seconds timed (s).")
    args = parser.parse_args(argv)
    print(f"{args.sweep}: each distinct run over its first bed, {args.spin_up:g} s of spin-up, "
          f"{args.measured:g} s timed")
    print()
    print("| run | runs (beds) | moving grains | events / step | CPU s / simulated s | one run (min) |")
    print("|---|---|---|---|---|---|")
    groups, order = distinct_runs(args.sweep)
    cost_of = {}
    for config, count, swept in groups:
        label = ", ".join(f"{name} = {toml_value(value)}" for name, value in swept.items()) or "the run"
        figures = measure_in_child(config, args.spin_up, args.measured)
        if isinstance(figures, str):
            print(f"| {label} | {count} | {figures} |", flush=True)
            return 1
        run_s = figures["cpu_per_sim_s"] * config.run.duration
        cost_of[_group_key(swept)] = run_s
        print(f"| {label} | {count} | {figures['moving_grains']:.0f} | {figures['events_per_step']:.0f} "
              f"| {figures['cpu_per_sim_s']:.3g} | {run_s / 60:.1f} |", flush=True)
    costs = [cost_of[key] for key in order]
    print()
    print(f"- {len(costs)} runs, {sum(costs) / 3600:.2f} CPU hours; on {args.workers} worker"
          f"{'s' if args.workers > 1 else ''}, in the sweep's order: {projected_wall_s(costs, args.workers) / 3600:.2f} h "
          f"of wall time (settling not counted; an estimate from the first seconds of each run)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
