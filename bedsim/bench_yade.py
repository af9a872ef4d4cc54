"""``make bench`` (YADE part): the scene bedsim is compared with a soft-sphere DEM on.

``configs/bench_yade.toml``: 1,265 glass spheres of 6 mm (rho_s 2500) in a 60 x 60 mm
periodic cell under newton collisions, the scene of YADE's HydroForceEngine example,
which ran at 26-32 s of wall time per simulated second on one core of this machine
kind. The target is TARGET_WALL_PER_SIM_S, fifty times faster than YADE's 26 s. For
each tau* in TAU_STARS (the config's own tau* is replaced), in a child process of its
own: a spin-up from the bed at rest (settled once into runs/beds/), then a timed
stretch, compile excluded. Reported: wall s per simulated second against the target
and against YADE, the process's CPU s per simulated second, moving grains, events per step and those past the per-step cap,
the wall time per event and per moving grain-step, and peak memory.

Run as ``python -m bedsim.bench_yade [--quick] [--spin-up S] [--duration S]``
(default 2 s of spin-up and 8 s timed; ``--quick`` a tenth of each, a look only).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bedsim.bench import print_table

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "bench_yade.toml"
TAU_STARS = (0.3, 0.5)
TARGET_WALL_PER_SIM_S = 0.5
"""Wall seconds per simulated second asked of this scene (1)."""
YADE_WALL_PER_SIM_S = 26.0
"""YADE's wall seconds per simulated second on this scene, the faster of its two machines (1)."""


def config_at(tau_star: float):
    """The RunConfig of configs/bench_yade.toml at Shields number ``tau_star``."""
    from bedsim.config.io import load_run_or_settle_config
    from bedsim.config.run_models import RunConfig

    base = load_run_or_settle_config(CONFIG)
    data = base.model_dump(mode="json")
    data["flow"].update(tau_star=tau_star, shear_stress=None)
    return RunConfig.model_validate(data)


def main(argv: list[str] | None = None) -> int:
    """Time the scene at each tau* and print the table to stdout."""
    from bedsim.bench_transport import measure_in_child

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="Stretches ten times shorter.")
    parser.add_argument("--spin-up", type=float, default=2.0)
    parser.add_argument("--duration", type=float, default=8.0)
    args = parser.parse_args(argv)
    shrink = 0.1 if args.quick else 1.0
    spin_up, duration = args.spin_up * shrink, args.duration * shrink
    columns = []
    for tau_star in TAU_STARS:
        r = measure_in_child(config_at(tau_star), spin_up, duration)
        if isinstance(r, str):
            columns.append([r] + [""] * 10)
            continue
        s_per_s = r["wall_per_sim_s"]
        columns.append([
            f"{r['n_grains']} ({r['surface_grains']})",
            f"{r['moving_grains']:.0f}",
            f"{s_per_s:.2f}",
            f"{r['cpu_per_sim_s']:.2f}",
            f"{s_per_s / TARGET_WALL_PER_SIM_S:.1f}",
            f"{YADE_WALL_PER_SIM_S / s_per_s:.0f}",
            f"{r['events_per_step']:.0f}",
            f"{r['capped_per_step']:.2f}",
            f"{r['wall_per_event_us']:.1f}",
            f"{r['wall_per_moving_step_us']:.1f}",
            f"{r['peak_mib']:.0f}",
        ])
    labels = ["grains (surface)", "moving grains", "wall s / simulated s", "CPU s / simulated s",
              f"over the target of {TARGET_WALL_PER_SIM_S:g} s/s", f"times faster than YADE's {YADE_WALL_PER_SIM_S:g} s/s",
              "events / step", "past the cap / step", "wall per event (us)", "wall per moving grain-step (us)",
              "peak MiB"]
    header = [f"{CONFIG.name}, newton, {duration:g} s after {spin_up:g} s", *(f"tau* {t:g}" for t in TAU_STARS)]
    print_table(header, [[label, *(c[k] for c in columns)] for k, label in enumerate(labels)])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
