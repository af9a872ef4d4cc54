"""``make bench``: settling speed of bedsim on this machine, printed as tables.

Settles the paper's bed (the built-in default: 50,000 grains, 200 x 200 mm) and beds of
12,500 and 100,000 grains at the same depth (the domain scaled to keep the paper's
grains per area, the batch to keep its grains per area), after a small warm-up that
compiles the engine. For each: the wall time and its cost per grain, the events by kind
(pair, static and plane collisions, plastic contacts, cell crossings, stale events,
those past the per-step cap), the enduring contacts solved before the drifts
(``engine.enduring``), peak memory and the bed's diagnostics; then the histogram of
events per moving grain per step. Run as ``python -m bedsim.bench [--grains N ...]``.
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time

import numpy as np

from bedsim.bed.settle import settle_bed
from bedsim.config.models import SettleConfig
from bedsim.digests import digest_of
from bedsim.engine.state import event_bin_labels

PAPER_GRAINS = 50_000
SIZES = (12_500, PAPER_GRAINS, 100_000)
TARGET_WALL_S = 60.0
LIMIT_WALL_S = 120.0
EVENT_KINDS = ("grain_collisions", "static_collisions", "plane_collisions", "plastic_contacts",
               "cell_crossings", "stale_events")
"""The events of a drift, by kind (plastic contacts are also counted as collisions)."""


def scaled_config(n_grains: int) -> SettleConfig:
    """The default bed with ``n_grains`` grains on a domain scaled to the paper's grains per area."""
    base = SettleConfig()
    if n_grains == PAPER_GRAINS:
        return base
    scale = math.sqrt(n_grains / PAPER_GRAINS)
    side = max(base.bed.length_x * scale, 3.0 * base.bed.grains.d_max)
    batch = max(10, int(base.bed.settling.batch_size * (side / base.bed.length_x) ** 2))
    data = base.model_dump()
    data["bed"].update(grain_count=n_grains, length_x=side, length_y=side)
    data["bed"]["settling"]["batch_size"] = batch
    return SettleConfig.model_validate(data)


def arrays_digest(bed) -> str:
    """``digests.digest_of`` a bed's positions, diameters and supports, to compare settles."""
    return digest_of([getattr(bed, name) for name in ("x", "y", "z", "diameter", "supports")])


def events_of(counts: dict, prefix: str = "events_") -> int:
    """Events handled: collisions of every kind, cell crossings and stale events (1), from
    ``counts`` keyed ``prefix`` + an EVENT_KINDS name (a settle's diagnostics; a run's
    ``counters_dict`` with prefix "")."""
    return sum(int(counts[prefix + k]) for k in EVENT_KINDS if k != "plastic_contacts")


def settle_figures(n_grains: int) -> tuple[dict, dict]:
    """Settle the scaled bed of ``n_grains``; returns (figures, events-per-step histogram)."""
    config = scaled_config(n_grains)
    histogram: list[int] = []
    t0 = time.perf_counter()
    bed, diag = settle_bed(config, histogram=histogram)
    wall = time.perf_counter() - t0
    events = events_of(diag)
    capped = int(diag["events_event_cap_hits"])
    figures = {
        "grains": f"{bed.n_grains}",
        "domain (mm)": f"{config.bed.length_x * 1e3:.0f} x {config.bed.length_y * 1e3:.0f}",
        "batch": f"{diag['batch_size']}",
        "settle wall time (s)": f"{wall:.1f}",
        "wall per grain (ms)": f"{1e3 * wall / bed.n_grains:.2f}",
        "simulated settling time (s)": f"{diag['simulated_time_s']:.2f}",
        "steps": f"{diag['steps']}",
        **{kind.replace("_", " "): f"{int(diag[f'events_{kind}'])}" for kind in EVENT_KINDS},
        "events in all": f"{events}",
        "events past the cap": f"{capped}",
        "share past the cap": f"{capped / max(events, 1):.2e}",
        "wall per event (us)": f"{1e6 * wall / max(events, 1):.2f}",
        "enduring contacts solved": f"{int(diag['events_enduring_contacts'])}",
        "contact sweeps": f"{int(diag['events_contact_sweeps'])}",
        "depth (mm)": f"{diag['depth_m'] * 1e3:.1f}",
        "bulk solid fraction": f"{diag['solid_fraction']:.3f}",
        "max overlap / smaller d": f"{diag['max_overlap_fraction']:.2e}",
        "grains not held": f"{diag['n_unheld']}",
        "jammed deposits": f"{int(diag['events_jammed_deposits'])}",
        "arrays digest": arrays_digest(bed),
        "peak memory so far (MiB)": f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0:.0f}",
    }
    return figures, histogram


def event_figures(counters: dict, steps: int, wall: float, grain_steps: float) -> dict[str, str]:
    """The events of ``steps`` transport steps that took ``wall`` seconds, per step and
    per wall second: by kind, in all, past the cap, the enduring contacts solved, and
    the wall time per event and per moving grain-step (us). counters: ``counters_dict``;
    grain_steps: moving grains summed over the steps."""
    c = counters
    events = events_of(c, prefix="")
    return {
        **{f"{k.replace('_', ' ')} / step": f"{c[k] / steps:.1f}" for k in EVENT_KINDS},
        "events / step": f"{events / steps:.1f}",
        "past the cap / step": f"{c['event_cap_hits'] / steps:.3f}",
        "share past the cap": f"{c['event_cap_hits'] / max(events, 1):.2e}",
        "enduring contacts / step": f"{c['enduring_contacts'] / steps:.1f}",
        "contact sweeps / step": f"{c['contact_sweeps'] / steps:.1f}",
        "wall per event (us)": f"{1e6 * wall / max(events, 1):.2f}",
        "wall per moving grain-step (us)": f"{1e6 * wall / max(grain_steps, 1):.1f}",
    }


def print_table(header: list[str], rows: list[list[str]]) -> None:
    """A markdown table to stdout."""
    widths = [max(len(r[k]) for r in [header, *rows]) for k in range(len(header))]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |")


def main(argv: list[str] | None = None) -> int:
    """Run the settling benchmark and print the tables to stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grains", type=int, nargs="+", default=list(SIZES))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    settle_bed(scaled_config(300))
    compile_s = time.perf_counter() - t0
    results = [settle_figures(n) for n in args.grains]
    header = ["settle benchmark", *(f"{n:,} grains" for n in args.grains)]
    rows = [[key, *(figures[key] for figures, _ in results)] for key in results[0][0]]
    print_table(header, rows)
    print(f"\nwarm-up incl. compile: {compile_s:.1f} s; paper bed target {TARGET_WALL_S:.0f} s, "
          f"limit {LIMIT_WALL_S:.0f} s")
    costs = [float(figures["wall per grain (ms)"]) for figures, _ in results]
    print(f"cost per grain, largest over smallest: {max(costs) / min(costs):.2f} (target at most 1.5)\n")
    labels = event_bin_labels()
    shares = []
    for _, histogram in results:
        total = max(int(np.sum(histogram)), 1)
        shares.append([f"{100 * int(c) / total:.3g}" for c in histogram])
    print_table(["events in a grain-step (% of moving grain-steps)", *(f"{n:,} grains" for n in args.grains)],
                [[label, *(s[k] for s in shares)] for k, label in enumerate(labels)])
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
