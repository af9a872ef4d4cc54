"""How the cost of transport grows with the bed's area, its depth and the moving grains.

Three series of transport runs under the defaults (newton collisions, Rn 0.5, wake
8 d), the paper's grains (2-8 mm, d50 4 mm, quartz):

- **area** at the paper's depth (its 1.25 grains per mm2): 100 x 100, 200 x 200 (the
  paper's bed, 50,000 grains) and 400 x 400 mm (200,000), at tau* 0.3;
- **depth** over 100 x 100 mm: 6,250, 12,500 and 50,000 grains (about 47, 94 and 375
  mm deep), at tau* 0.3;
- **moving grains**: tau* 0.15, 0.3 and 0.6 over the paper's bed.

Every bed is settled once into runs/beds/ (the normal bed cache) in a child process of
its own, its settle time being the one the stored bed records. Every case then runs
in a child of its own (so that its peak memory is its own, compile memory included:
run once with a warm numba cache): IDLE_STEPS steps at a stress that moves nothing
(the step's fixed cost), then a spin-up from the bed at rest and a timed stretch,
compile excluded. The tables give per case the moving grains, wall and CPU s per
simulated s, CPU us per step and per moving grain-step (the process's own CPU time,
which a job on the other core inflates less than the wall clock), the step with
nothing moving (wall), events per step, peak memory (RSS) and the settle time; then
least-squares exponents of the CPU cost against area, depth and moving grains.

Every case runs ``--repeat`` times (default 2), in turns over all the cases, and the
fastest turn of each (least CPU per step) counts: another job on the machine slows
cases unevenly, and the turns spread that over the series.

Run as ``python -m bedsim.bench_scaling [--spin-up S] [--duration S] [--repeat N]
[--only SERIES] [--json FILE]`` (default 2 s of spin-up and 3 s timed; about 30
minutes on this machine kind with the beds stored, a few more to settle them). It is not part of ``make bench``: it is long,
and docs/scaling.md holds its tables.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys

import numpy as np

from bedsim.bench import print_table

PAPER_SIDE = 0.2
"""The paper's bed: 200 x 200 mm (m)."""
PAPER_GRAINS = 50_000
PAPER_BATCH_PER_AREA = 1000 / PAPER_SIDE**2
"""The paper's settling batch per unit area (grains m-2): two layers at most either way."""
TAU_STAR = 0.3
"""Shields number of the area and depth series (1)."""
IDLE_STEPS = 500
"""Steps timed with nothing moving in each case (1 s at the 2 ms step)."""


def bed_table(side: float, grains: int) -> dict:
    """The [bed] table of ``grains`` paper grains over a ``side`` x ``side`` m box (the
    paper's seed; its batch per area, at least 10)."""
    if side == PAPER_SIDE and grains == PAPER_GRAINS:
        return {}  # the built-in default: the paper's bed itself
    batch = max(10, round(PAPER_BATCH_PER_AREA * side * side))
    return {"grain_count": grains, "length_x": side, "length_y": side, "settling": {"batch_size": batch}}


BEDS = {
    "100 x 100 mm": (0.1, 12_500),
    "200 x 200 mm": (PAPER_SIDE, PAPER_GRAINS),
    "400 x 400 mm": (0.4, 200_000),
    "100 x 100 mm, half depth": (0.1, 6_250),
    "100 x 100 mm, four times deep": (0.1, 50_000),
}
SERIES = {
    # series: [(bed, tau*), ...]; the shared cases are measured once
    "area": [("100 x 100 mm", TAU_STAR), ("200 x 200 mm", TAU_STAR), ("400 x 400 mm", TAU_STAR)],
    "depth": [("100 x 100 mm, half depth", TAU_STAR), ("100 x 100 mm", TAU_STAR),
              ("100 x 100 mm, four times deep", TAU_STAR)],
    "moving grains": [("200 x 200 mm", 0.15), ("200 x 200 mm", TAU_STAR), ("200 x 200 mm", 0.6)],
}


def run_config(bed: str, tau_star: float):
    """The RunConfig of one case."""
    from bedsim.config.run_models import RunConfig

    return RunConfig.model_validate({"bed": bed_table(*BEDS[bed]), "flow": {"tau_star": tau_star}})


def _settle(bed: str) -> dict:
    """Settle ``bed`` into the cache (or load it); its figures, in this process."""
    from bedsim.run.bedsource import cached_bed

    config = run_config(bed, TAU_STAR).settle_config()
    stored = cached_bed(config, say=lambda text: print(text, file=sys.stderr))
    a = stored.attributes
    return {"built": stored.built, "settle_s": float(a["diagnostic_wall_time_s"]),
            "depth_mm": 1e3 * float(a["diagnostic_depth_m"]), "n_grains": int(stored.arrays.n_grains),
            "settle_peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def _child(arguments: list[str]) -> dict:
    done = subprocess.run([sys.executable, "-m", "bedsim.bench_scaling", *arguments],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{arguments}: exit {done.returncode}: {done.stderr.strip().splitlines()[-3:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def exponent(x: list[float], y: list[float]) -> float:
    """Least-squares slope of log y on log x."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def main(argv: list[str] | None = None) -> int:
    """Settle the beds, time every case and print the tables to stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spin-up", type=float, default=2.0)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--only", choices=list(SERIES), help="Run one series only.")
    parser.add_argument("--repeat", type=int, default=2,
                        help="Turns over every case, one after the other; the fastest of each case counts.")
    parser.add_argument("--json", help="Also write every case's figures to this file.")
    parser.add_argument("--settle", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.settle is not None:
        print(json.dumps(_settle(args.settle)))
        return 0
    from bedsim.bench_transport import measure_in_child

    chosen = {name: cases for name, cases in SERIES.items() if args.only in (None, name)}
    beds: dict[str, dict] = {}
    results: dict[tuple[str, float], dict] = {}
    for cases in chosen.values():
        for bed, _ in cases:
            if bed not in beds:
                beds[bed] = _child(["--settle", bed])
                print(f"settled {bed}: {beds[bed]}", file=sys.stderr, flush=True)
    unique = list(dict.fromkeys(case for cases in chosen.values() for case in cases))
    for turn in range(args.repeat):
        for bed, tau_star in unique:
            r = measure_in_child(run_config(bed, tau_star), args.spin_up, args.duration, IDLE_STEPS)
            if isinstance(r, str):
                raise RuntimeError(f"{bed} at tau* {tau_star}: {r}")
            print(f"turn {turn + 1}, {bed}, tau* {tau_star}: {r}", file=sys.stderr, flush=True)
            best = results.get((bed, tau_star))
            if best is None or r["cpu_per_step_us"] < best["cpu_per_step_us"]:
                results[bed, tau_star] = r
    header = ["bed", "grains", "depth (mm)", "tau*", "moving grains", "wall s / simulated s",
              "CPU s / simulated s", "CPU us / step",
              "CPU us / moving grain-step", "us / step, nothing moving", "events / step", "peak MiB",
              "settle s (peak MiB)"]
    for name, cases in chosen.items():
        rows = []
        for bed, tau_star in cases:
            b, r = beds[bed], results[bed, tau_star]
            rows.append([bed, f"{b['n_grains']:,}", f"{b['depth_mm']:.0f}", f"{tau_star:g}",
                         f"{r['moving_grains']:.0f}", f"{r['wall_per_sim_s']:.2f}", f"{r['cpu_per_sim_s']:.2f}",
                         f"{r['cpu_per_step_us']:.0f}",
                         f"{r['cpu_per_moving_step_us']:.1f}", f"{r['idle_step_us']:.0f}",
                         f"{r['events_per_step']:.0f}", f"{r['peak_mib']:.0f}",
                         f"{b['settle_s']:.0f} ({b['settle_peak_mib']:.0f})"])
        print(f"\n{name}, {args.duration:g} s timed after {args.spin_up:g} s of spin-up:\n")
        print_table(header, rows)
        area = [BEDS[bed][0] ** 2 for bed, _ in cases]
        grains = [beds[bed]["n_grains"] for bed, _ in cases]
        r = [results[case] for case in cases]
        step = [x["cpu_per_step_us"] for x in r]
        per_moving = [x["cpu_per_moving_step_us"] for x in r]
        moving = [x["moving_grains"] for x in r]
        idle = [x["idle_step_us"] for x in r]
        peak = [x["peak_mib"] for x in r]
        against = {"area": area, "depth": grains, "moving grains": moving}[name]
        print(f"\nexponents against {name}: us/step {exponent(against, step):.2f}, moving grains "
              f"{exponent(against, moving):.2f}, us/moving grain-step {exponent(against, per_moving):.2f}, "
              f"nothing moving {exponent(against, idle):.2f}, peak MiB {exponent(against, peak):.2f}")
    every = list(results.values())
    if len(every) > 1:
        slope, intercept = np.polyfit([x["moving_grains"] for x in every], [x["cpu_per_step_us"] for x in every], 1)
        print(f"\nover every case: CPU us / step = {intercept:.0f} + {slope:.2f} x moving grains")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as out:
            json.dump({"beds": beds, "cases": [{"bed": bed, "tau_star": t, **r} for (bed, t), r in results.items()]},
                      out, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
