"""``make bench`` (series part): what a sweep such as figure 10's will cost on this machine.

Each distinct run of the sweep file, apart from its bed seed (replicate beds cost
alike), is measured once over the first bed in a child process of its own
(``bench_transport.measure_in_child``): a spin-up from the bed at rest, then a timed
stretch. Its CPU seconds per simulated second, times the run's duration, give each run's
cost; the sweep's wall time on ``--workers`` processes follows as ``bedsim sweep``
schedules them, longest first, each to the first free worker (``projected_wall_s``).
Settling the beds is not counted. The transport of a real run grows for a while after
a short spin-up, so the projection is a lower bound, to be set beside a measured sweep.

Run as ``python -m bedsim.bench_series SWEEP.toml [--workers N] [--spin-up S] [--measured S]``.
"""

from __future__ import annotations

import argparse
import heapq
from collections.abc import Sequence
from pathlib import Path

__all__ = ["projected_wall_s", "distinct_runs", "main"]


def projected_wall_s(costs_s: Sequence[float], workers: int) -> float:
    """Wall time (s) of runs costing ``costs_s`` (s each) on ``workers`` processes, the
    longest first, each to the worker that is free first."""
    if workers < 1:
        raise ValueError("workers must be at least 1")
    free = [0.0] * workers
    for cost in sorted(costs_s, reverse=True):
        heapq.heappush(free, heapq.heappop(free) + cost)
    return max(free)


def distinct_runs(path: Path):
    """The runs of sweep file ``path`` grouped by everything but the bed seed: a list of
    (one run's config over the first bed seed, how many runs share it, their swept
    values without the bed seed)."""
    from bedsim.config.io import load_config
    from bedsim.config.sweep_models import SweepConfig
    from bedsim.sweep.expand import expand

    groups: dict[tuple, list] = {}
    for run in expand(load_config(path, SweepConfig), str(path)):
        swept = {name: value for name, value in run.swept.items() if name != "bed_seed"}
        key = tuple(sorted(swept.items()))
        if key not in groups:
            groups[key] = [run.config, 0, swept]
        groups[key][1] += 1
    return [tuple(group) for group in groups.values()]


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
    costs = []
    for config, count, swept in distinct_runs(args.sweep):
        label = ", ".join(f"{name} = {toml_value(value)}" for name, value in swept.items()) or "the run"
        figures = measure_in_child(config, args.spin_up, args.measured)
        if isinstance(figures, str):
            print(f"| {label} | {count} | {figures} |", flush=True)
            return 1
        run_s = figures["cpu_per_sim_s"] * config.run.duration
        costs += [run_s] * count
        print(f"| {label} | {count} | {figures['moving_grains']:.0f} | {figures['events_per_step']:.0f} "
              f"| {figures['cpu_per_sim_s']:.3g} | {run_s / 60:.1f} |", flush=True)
    print()
    print(f"- {len(costs)} runs, {sum(costs) / 3600:.2f} CPU hours; on {args.workers} worker"
          f"{'s' if args.workers > 1 else ''}, longest first: {projected_wall_s(costs, args.workers) / 3600:.2f} h "
          f"of wall time (settling not counted; a lower bound where transport grows after the spin-up)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
