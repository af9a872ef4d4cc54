"""The scene the studies here look at: one spun-up state of the profiled case.

SMALL=1 (default): the 100 mm bed at tau* 0.6; SMALL=0: the paper bed at 40 Pa; newton
collisions (``bench_profile``'s cases), spun up from the bed at rest for SPIN seconds
(0.5 on the small bed, 2 on the paper's).
"""

import os
import sys

from bedsim.bench_profile import _config
from bedsim.run.bedsource import obtain_bed
from bedsim.run.scene import build_scene
from bedsim.run.simulation import Simulation


def spun_up_scene():
    """(scene, small): the case's Scene after its spin-up, and whether it is the small bed."""
    small = os.environ.get("SMALL", "1") == "1"
    spin = float(os.environ.get("SPIN", "0.5" if small else "2"))
    config = _config("newton", small)
    stored = obtain_bed(config, say=lambda t: print(t, file=sys.stderr))
    sc = build_scene(config, stored.arrays, stored.spec)
    Simulation.stretch(sc, round(spin / sc.physics.time_step)).run()
    return sc, small
