"""``make bench`` (contacts part): what dense transport spends its events on.

Runs transport at tau* = 0.6 over a 100 x 100 mm bed (5,578 paper grains, seed 7,
stored once in runs/beds/) under both collision models, and reports per step: the
moving grains, the events by kind (pair, static and plane collisions, plastic contacts,
cell crossings, stale events), those past the per-step cap and their share, the
enduring contacts solved before the drifts (``engine.enduring``), the wall time per
event; then the histogram of events per moving grain per step. Run as
``python -m bedsim.bench_contacts [--duration S]`` (default 20 s of simulated time).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bedsim.bench import event_figures, print_table
from bedsim.engine.state import counters_dict, event_bin_labels

BED = {"depth": 0.03, "length_x": 0.1, "length_y": 0.1, "seed": 7, "settling": {"batch_size": 250}}
TAU_STAR = 0.6
MODELS = ("heald2004", "newton")


def profile(model: str, duration: float) -> tuple[dict[str, str], list[int]]:
    """Transport at TAU_STAR over BED under collision ``model`` for ``duration`` (s);
    returns (figures, events-per-grain-step histogram)."""
    from bedsim.config.run_models import RunConfig
    from bedsim.run.bedsource import obtain_bed
    from bedsim.run.scene import build_scene
    from bedsim.run.simulation import Simulation

    config = RunConfig.model_validate({"bed": BED, "flow": {"tau_star": TAU_STAR}, "collisions": {"model": model}})
    stored = obtain_bed(config)
    sc = build_scene(config, stored.arrays, stored.spec)
    g = sc.grains
    Simulation.stretch(sc, 1).run()  # compile
    g.counters[:] = 0
    g.event_histogram[:] = 0
    steps = round(duration / sc.physics.time_step)
    sim = Simulation.stretch(sc, steps)
    started = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - started
    moving = sim.sums.grain_steps
    figures = {
        "grains": f"{stored.arrays.n_grains}",
        "moving grains": f"{moving / steps:.0f}",
        "wall s / simulated s": f"{wall / duration:.2f}",
        **event_figures(counters_dict(g), steps, wall, moving),
    }
    return figures, [int(x) for x in g.event_histogram]


def main(argv: list[str] | None = None) -> int:
    """Profile both collision models and print the tables to stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    args = parser.parse_args(argv)
    results = [profile(model, args.duration) for model in MODELS]
    header = [f"tau* {TAU_STAR}, 100 x 100 mm, {args.duration:g} s", *MODELS]
    print_table(header, [[key, *(r[0][key] for r in results)] for key in results[0][0]])
    print()
    shares = []
    for _, histogram in results:
        total = max(int(np.sum(histogram)), 1)
        shares.append([f"{100 * c / total:.3g}" for c in histogram])
    print_table(["events in a grain-step (% of moving grain-steps)", *MODELS],
                [[label, *(s[k] for s in shares)] for k, label in enumerate(event_bin_labels())])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
