"""Digests of six short transport runs, to show that an engine change moved nothing.

Run ``python -m bedsim.digests`` before and after a change to the engine (each in its
own checkout and numba cache) and compare the lines: a refactor that keeps every run
bit for bit prints the same six digests. Each case is 750 steps (1.5 s) over a
50 x 50 mm bed 20 mm deep (seed 3, settled once into runs/beds/), chosen to reach the
engine's branches: both collision models at tau* 0.15 and 0.5, the exposure at the
grains' tops, and a short wake (l = 4). A line is the case, the digest (sha256, first
16 hex) of the grains' positions, velocities, states, supports, U_s, momentum
accumulators, counters and exposures with the flow's interval sums, and the moving
grains at the end. The digests of this engine are in ``EXPECTED``; the suite's check of
one bed and one run against recorded digests is ``tests/test_reproducible.py``.
"""

from __future__ import annotations

import argparse
import hashlib
import sys

import numpy as np

STEPS = 750
"""Steps of each case (1)."""
BED = {"depth": 0.02, "length_x": 0.05, "length_y": 0.05, "seed": 3, "settling": {"batch_size": 100}}
"""The cases' bed spec: a 50 x 50 mm box of the paper's grains, 20 mm deep."""

CASES = (
    ("heald2004/0.15", {"flow": {"tau_star": 0.15}, "collisions": {"model": "heald2004"}}),
    ("heald2004/0.5", {"flow": {"tau_star": 0.5}, "collisions": {"model": "heald2004"}}),
    ("newton/0.15", {"flow": {"tau_star": 0.15}, "collisions": {"model": "newton"}}),
    ("newton/0.5", {"flow": {"tau_star": 0.5}, "collisions": {"model": "newton"}}),
    ("newton/0.3/top", {"flow": {"tau_star": 0.3}, "shelter": {"exposure_height": 1.0}}),
    ("newton/0.3/l4", {"flow": {"tau_star": 0.3}, "shelter": {"length": 4.0}}),
)
"""(name, run-config tables over BED) of each case."""

EXPECTED = {
    "heald2004/0.15": "55d457b95336e93a",
    "heald2004/0.5": "3f7129f76a5a0a5d",
    "newton/0.15": "c31a881e8d427d1f",
    "newton/0.5": "40169439c16f9f70",
    "newton/0.3/top": "21bc373901327c2a",
    "newton/0.3/l4": "d02ca2211d6f5a43",
}
"""The digests this engine gives: since the tie rule of ``prediction.predict`` (of two
grains met at the same instant, the lower index is the partner), which changed two of
them (docs/dense-transport-speed.md: the tie rule)."""


def case_configs():
    """The RunConfig of each case, by name."""
    from bedsim.config.run_models import RunConfig

    return {name: RunConfig.model_validate({"bed": BED, **tables}) for name, tables in CASES}


def digest_of(arrays) -> str:
    """sha256 (first 16 hex) of the bytes of ``arrays`` in order (C order each)."""
    h = hashlib.sha256()
    for array in arrays:
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()[:16]


def state_digest(grains, flow) -> str:
    """``digest_of`` the grains' and the flow's state that a run carries on."""
    names = ("pos", "vel", "state", "supports", "layer_velocity", "momentum", "counters", "exposure")
    return digest_of([*(getattr(grains, name) for name in names), flow.acc])


def run_case(config) -> tuple[str, int]:
    """Run one case's STEPS steps from its bed; (digest, moving grains at the end)."""
    from bedsim.engine.transport import run_transport_steps
    from bedsim.run.bedsource import obtain_bed
    from bedsim.run.scene import build_scene

    stored = obtain_bed(config, say=lambda text: None)
    sc = build_scene(config, stored.arrays, stored.spec)
    run_transport_steps(sc.grains, sc.physics, sc.flow, STEPS)
    return state_digest(sc.grains, sc.flow), int(sc.grains.n_mobile[0])


def main(argv: list[str] | None = None) -> int:
    """Print one line per case; exit 1 if a digest differs from EXPECTED."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args(argv)
    differs = 0
    for name, config in case_configs().items():
        digest, moving = run_case(config)
        mark = "" if digest == EXPECTED[name] else f"  (expected {EXPECTED[name]})"
        differs += bool(mark)
        print(f"{name} {digest} {moving}{mark}", flush=True)
    return 1 if differs else 0


if __name__ == "__main__":
    sys.exit(main())
