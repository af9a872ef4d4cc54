"""``make bench`` (transport part): the cost of simulated transport on this machine.

Each case runs in its own process (so that its peak memory is its own) over the
paper's 50,000-grain bed, stored once in runs/beds/: it spins up for a while from the
bed at rest, then times a stretch of simulated time. Reported per case: wall seconds
per simulated second, the projected wall time of a 200 s run, the mean number of
moving grains, moving-grain steps per wall second and the peak memory. The "deep bed"
case repeats 10 Pa on a bed of twice the grains over the same area (twice as deep):
its cost should follow the moving and surface grains, not the bed's total. "No
shelter" repeats 10 Pa with shelter length 0 (its own physics: other grains move),
and the saltation scene runs on a bed a tenth the size too (its cost per step should
not depend on the bed).

What a scene leaves out of its compiled step (``engine.features``) is
measured on one state: after the spin-up the state is copied, and the step as the
scene compiles it and a variant of it (sheltering compiled out) each run the same
stretch from that copy, in turns, the fastest of three turns counting. The table of
comparisons gives both costs per step and their ratio; the lines under it give the
saltation cost on the two beds and the share of a 10 Pa step that sheltering costs.

Run as ``python -m bedsim.bench_transport [--quick] [--small] [--only TEXT]``:
``--quick`` shortens every stretch tenfold, ``--small`` puts every case on a small
bed over 30 x 30 mm (1,200 grains for the paper's; 2,400 for the deep bed; the tests'
600 for the saltation bed a tenth the size), and ``--only`` runs the cases whose name
contains TEXT; quick and small are for a look, not for docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

PAPER = {"grain_count": 50_000}
DEEP = {"grain_count": 100_000}  # the same area, twice as deep
SMALL = {"grain_count": 5_000, "length_x": 0.0632, "length_y": 0.0632}  # a tenth of the area
_SMALL_BOX = {"length_x": 0.03, "length_y": 0.03, "settling": {"batch_size": 100}}
SMALL_BEDS = {
    "paper": {"grain_count": 1_200, **_SMALL_BOX},
    "deep": {"grain_count": 2_400, **_SMALL_BOX},
    "tenth": {"grain_count": 600, **_SMALL_BOX},  # the tests' bed
}
"""``--small``: stand-ins for PAPER, DEEP and SMALL over 30 x 30 mm, for a quick look."""
BEDS = {"paper": PAPER, "deep": DEEP, "tenth": SMALL}

TURNS = 3
"""Turns of each step variant in a comparison; the fastest counts (1)."""

COMPARISONS = ("sheltering",)
"""Variants of a scene's step: its feature set with this switch flipped."""

CASES = (
    # name, scene, tau_0 (Pa), spin-up (s), measured (s), bed, shelter length, 200 s target (min),
    # comparison (None: time the scene's own step only)
    ("transport 1 Pa", "transport", 1.0, 1.0, 20.0, "paper", 8.0, 1.0, None),
    ("transport 10 Pa", "transport", 10.0, 2.0, 6.0, "paper", 8.0, None, None),
    ("transport 40 Pa", "transport", 40.0, 3.0, 2.0, "paper", 8.0, 20.0, None),
    ("saltation, 1 grain", "saltation", 0.0, 1.0, 20.0, "paper", 8.0, None, None),
    ("transport 10 Pa, deep bed", "transport", 10.0, 2.0, 6.0, "deep", 8.0, None, None),
    ("transport 10 Pa, no shelter", "transport", 10.0, 2.0, 6.0, "paper", 0.0, None, None),
    ("saltation, 1 grain, bed a tenth the size", "saltation", 0.0, 1.0, 20.0, "tenth", 8.0, None, None),
    ("transport 10 Pa: sheltering compiled out", "transport", 10.0, 2.0, 6.0, "paper", 8.0, None, "sheltering"),
)


def _config(scene: str, tau: float, bed: dict, shelter: float):
    """The RunConfig of one case."""
    from bedsim.config.run_models import RunConfig

    data: dict = {"bed": dict(bed), "shelter": {"length": shelter}}
    if scene == "saltation":
        data["scene"] = {"kind": "saltation", "layer_velocity": 0.8, "grain_diameters": [0.004]}
    else:
        data["flow"] = {"shear_stress": tau}
    return RunConfig.model_validate(data)


def _variant(features, comparison: str):
    """``features`` with the switch ``comparison`` flipped."""
    from bedsim.engine.features import OFF, ON

    flipped = OFF if getattr(features, comparison) is not OFF else ON
    return features._replace(**{comparison: flipped})


def _snapshot(state) -> list:
    """Copies of the arrays of a Grains or SurfaceFlow."""
    import numpy as np

    return [np.copy(value) if isinstance(value, np.ndarray) else value for value in state]


def _restore(state, saved) -> None:
    """Put the arrays of ``saved`` (a ``_snapshot``) back into ``state`` in place."""
    import numpy as np

    for value, copy in zip(state, saved):
        if isinstance(value, np.ndarray):
            value[...] = copy


def _timed(scene, steps: int) -> tuple[float, float]:
    """Advance ``scene`` (a run.scene.Scene) ``steps`` steps; returns (wall seconds, moving grain-steps)."""
    from bedsim.run.simulation import Simulation

    sim = Simulation.stretch(scene, steps)
    started = time.perf_counter()
    sim.run()
    return time.perf_counter() - started, float(sim.sums.grain_steps)


def measure(scene: str, tau: float, spin_up: float, measured: float, bed: dict, shelter: float,
            comparison: str | None = None) -> dict:
    """Time one case in this process; returns its figures as a dict.

    scene, tau (Pa), spin_up and measured (simulated s), bed (a [bed] table), shelter
    (wake length in diameters). comparison: a switch of ``engine.features`` (see
    COMPARISONS); the scene's step and the step with that switch flipped then run the
    measured stretch in turns from one state, and the figures of both are returned
    (``variant_*`` keys, and ``variant_ratio``: variant cost per step over the scene's).
    """
    return measure_config(_config(scene, tau, bed, shelter), spin_up, measured, comparison)


IDLE_STRESS = 1e-3
"""Bed shear stress (Pa) of the step timed with nothing moving: far below any threshold."""


def _idle_step(config, stored, steps: int) -> tuple[float, float]:
    """Wall microseconds per step of ``config``'s scene over ``stored`` at IDLE_STRESS,
    where no grain moves (the step's fixed cost), and the moving grains per step there
    (0 on a settled bed); compiles the step on its first call."""
    from bedsim.run.scene import build_scene
    from bedsim.run.simulation import Simulation

    flow = {**config.flow.model_dump(), "shear_stress": IDLE_STRESS, "tau_star": None}
    idle = type(config).model_validate({**config.model_dump(), "flow": flow})
    sc = build_scene(idle, stored.arrays, stored.spec)
    Simulation.stretch(sc, 1).run()  # compile
    wall, moving = _timed(sc, steps)
    return 1e6 * wall / steps, moving / steps


def measure_config(config, spin_up: float, measured: float, comparison: str | None = None,
                   idle_steps: int = 0) -> dict:
    """Time the transport of run config ``config`` in this process (see `measure`): spin
    up ``spin_up`` simulated seconds from the bed at rest, then time ``measured``.
    idle_steps > 0 first times that many steps with nothing moving (``idle_step_us``,
    ``idle_moving_grains``). Besides the costs, the figures hold the events per step
    (collisions of every kind, cell crossings and stale events), those past the
    per-step cap, the wall time per event and the CPU seconds of this process per
    simulated second (``cpu_per_sim_s``, what another job on the same core does not
    inflate), over the timed stretch (not for a comparison)."""
    from dataclasses import replace

    from bedsim.bench import events_of
    from bedsim.engine.state import counters_dict
    from bedsim.run.bedsource import obtain_bed
    from bedsim.run.scene import build_scene
    from bedsim.run.simulation import Simulation

    stored = obtain_bed(config, say=lambda text: print(text, file=sys.stderr))
    figures: dict = {}
    if idle_steps > 0:
        figures["idle_step_us"], figures["idle_moving_grains"] = _idle_step(config, stored, idle_steps)
    sc = build_scene(config, stored.arrays, stored.spec)
    g, p, f = sc.grains, sc.physics, sc.flow
    dt = p.time_step
    Simulation.stretch(sc, 1).run()  # compile
    Simulation.stretch(sc, max(1, round(spin_up / dt)) - 1).run()
    steps = max(1, round(measured / dt))
    figures.update(tau_star=sc.tau_star, n_grains=int(stored.arrays.n_grains),
                   surface_grains=int(f.n_surface[0]))
    if comparison is None:
        g.counters[:] = 0
        cpu = time.process_time()
        wall, moving = _timed(sc, steps)
        cpu = time.process_time() - cpu
        counts = counters_dict(g)
        figures.update(cpu_per_sim_s=cpu / (steps * dt), cpu_per_step_us=1e6 * cpu / steps,
                       cpu_per_moving_step_us=1e6 * cpu / moving if moving else float("nan"),
                       events_per_step=events_of(counts, prefix="") / steps,
                       capped_per_step=counts["event_cap_hits"] / steps,
                       wall_per_event_us=1e6 * wall / max(events_of(counts, prefix=""), 1))
    else:
        from bedsim.engine.features import flow_switches, grain_switches

        flipped = _variant(sc.features, comparison)
        variant = replace(sc, physics=p._replace(features=grain_switches(flipped)),
                          flow=f._replace(features=flow_switches(flipped)))  # the same arrays
        saved_g, saved_f = _snapshot(g), _snapshot(f)
        Simulation.stretch(variant, 1).run()  # compile the variant
        best = {}
        for _ in range(TURNS):
            for label, stepped in (("scene", sc), ("variant", variant)):
                _restore(g, saved_g)
                _restore(f, saved_f)
                result = _timed(stepped, steps)
                if label not in best or result[0] < best[label][0]:
                    best[label] = result
        wall, moving = best["scene"]
        v_wall, v_moving = best["variant"]
        figures.update(comparison=comparison, variant_moving_grains=v_moving / steps,
                       variant_wall_per_step_us=1e6 * v_wall / steps,
                       variant_ratio=v_wall / wall)
    figures.update(
        moving_grains=moving / steps,
        wall_per_sim_s=wall / (steps * dt),
        wall_per_step_us=1e6 * wall / steps,
        wall_per_moving_step_us=1e6 * wall / moving if moving else float("nan"),
        grain_steps_per_s=moving / wall,
        peak_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    )
    return figures


def measure_in_child(config, spin_up: float, measured: float, idle_steps: int = 0) -> dict | str:
    """`measure_config` of RunConfig ``config`` in a child process of its own (so that its
    peak memory is its own): its figures, or the last line of its error."""
    return _child(["--config-case", json.dumps([config.model_dump(mode="json"), spin_up, measured,
                                                idle_steps])])


def _run_case(job: list) -> dict | str:
    """One case in a child process: its figures, or the last line of its error."""
    return _child(["--case", json.dumps(job)])


def _child(arguments: list[str]) -> dict | str:
    """``python -m bedsim.bench_transport ARGUMENTS`` in a child process: the figures it
    prints last, or the last line of its error."""
    done = subprocess.run([sys.executable, "-m", "bedsim.bench_transport", *arguments],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return f"failed (exit {done.returncode}): {done.stderr.strip().splitlines()[-1:]}"
    return json.loads(done.stdout.strip().splitlines()[-1])


def _summary(results: dict[str, dict]) -> list[str]:
    """What the scenes leave out, in figures, from the cases that ran."""
    lines = []
    big, small = results.get("saltation, 1 grain"), results.get("saltation, 1 grain, bed a tenth the size")
    if big and small:
        lines.append(f"- saltation, per step with the grain moving: {big['wall_per_moving_step_us']:.1f} us on "
                     f"{big['n_grains']} grains, {small['wall_per_moving_step_us']:.1f} us on "
                     f"{small['n_grains']} (ratio {big['wall_per_moving_step_us'] / small['wall_per_moving_step_us']:.2f}"
                     f"; per step {big['wall_per_step_us']:.1f} against {small['wall_per_step_us']:.1f} us)")
    shelter = results.get("transport 10 Pa: sheltering compiled out")
    if shelter:
        lines.append(f"- sheltering's share of a 10 Pa step: {100 * (1 - shelter['variant_ratio']):.0f} % "
                     f"({shelter['wall_per_step_us']:.0f} us with it, {shelter['variant_wall_per_step_us']:.0f} us "
                     f"without, from the same state)")
    return lines


def main(argv: list[str] | None = None) -> int:
    """Run every case in a child process and print the tables to stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="Stretches ten times shorter.")
    parser.add_argument("--small", action="store_true", help="Small stand-in beds (a look, not a measurement).")
    parser.add_argument("--only", help="Run only the cases whose name contains this text.")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    parser.add_argument("--config-case", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case is not None:
        print(json.dumps(measure(*json.loads(args.case))))
        return 0
    if args.config_case is not None:
        from bedsim.config.run_models import RunConfig

        data, spin_up, measured, idle_steps = json.loads(args.config_case)
        print(json.dumps(measure_config(RunConfig.model_validate(data), spin_up, measured, None, idle_steps)))
        return 0
    shrink = 0.1 if args.quick else 1.0
    beds = SMALL_BEDS if args.small else BEDS
    chosen = [case for case in CASES if args.only is None or args.only in case[0]]
    results: dict[str, dict] = {}
    print("| case | tau* | grains (surface) | moving grains | wall s / simulated s | us / step "
          "| 200 s run (min) | target (min) | moving grain-steps / s | peak MiB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, scene, tau, spin_up, measured, bed, shelter, target, comparison in chosen:
        if comparison is not None:
            continue
        r = _run_case([scene, tau, spin_up * shrink, measured * shrink, beds[bed], shelter])
        if isinstance(r, str):
            print(f"| {name} | {r} |", flush=True)
            continue
        results[name] = r
        print(f"| {name} | {r['tau_star']:.3f} | {r['n_grains']} ({r['surface_grains']}) "
              f"| {r['moving_grains']:.1f} | {r['wall_per_sim_s']:.3f} | {r['wall_per_step_us']:.0f} "
              f"| {200 * r['wall_per_sim_s'] / 60:.1f} | {target if target else '-'} "
              f"| {r['grain_steps_per_s']:.3g} | {r['peak_mib']:.0f} |", flush=True)
    compared = [case for case in chosen if case[-1] is not None]
    if compared:
        print()
        print("| comparison, from one state | grains | moving grains (scene / variant) "
              "| us / step, scene | us / step, variant | variant / scene |")
        print("|---|---|---|---|---|---|")
    for name, scene, tau, spin_up, measured, bed, shelter, _target, comparison in compared:
        r = _run_case([scene, tau, spin_up * shrink, measured * shrink, beds[bed], shelter, comparison])
        if isinstance(r, str):
            print(f"| {name} | {r} |", flush=True)
            continue
        results[name] = r
        print(f"| {name} | {r['n_grains']} | {r['moving_grains']:.1f} / {r['variant_moving_grains']:.1f} "
              f"| {r['wall_per_step_us']:.0f} | {r['variant_wall_per_step_us']:.0f} | {r['variant_ratio']:.3f} |",
              flush=True)
    lines = _summary(results)
    if lines:
        print()
        print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
