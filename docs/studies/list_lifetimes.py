"""Study, not for main: what would neighbour lists that outlive the step cost?

A bounding-sphere neighbour list (as in dense event-driven codes): each moving grain's
list is built around where it was, holding every grain whose centre is within
r_i + r_j + skin; it stays valid while the grain stays within skin / 2 of where it was
built (and every other grain within skin / 2 of its own point; static grains never
move). On one spun-up state and the STEPS steps after it (SMALL=1: the 100 mm bed at
tau* 0.6; SMALL=0: the paper bed at 40 Pa; newton), for each skin: how many grains a
list holds, and how many steps a moving grain keeps one, i.e. how often it must scan
its 27 cells to build it again (every step today).
"""

import os

import numpy as np
from scipy.spatial import cKDTree

from bedsim.engine.cells import Geometry
from bedsim.engine.state import MOBILE
from bedsim.run.simulation import Simulation
from study_scene import spun_up_scene

SKINS = (0.5e-3, 1e-3, 2e-3, 4e-3)


def main():
    steps = int(os.environ.get("STEPS", "100"))
    sc, small = spun_up_scene()
    g = sc.grains
    lx, ly = g.geometry[Geometry.LX], g.geometry[Geometry.LY]
    played = np.flatnonzero(g.in_play)
    positions, moving = [], []
    for _ in range(steps + 1):
        positions.append(g.pos.copy())
        moving.append(g.state == MOBILE)
        Simulation.stretch(sc, 1).run()
    # list length on the first state: grains within r_i + r_j + skin of each moving grain
    pos0, mov0 = positions[0], moving[0]
    box = np.array([lx, ly, 1e3])
    pts = pos0[played].copy()
    pts[:, 0] %= lx
    pts[:, 1] %= ly
    tree = cKDTree(pts, boxsize=box)
    radius = 0.5 * g.diameter[played]
    r_max = radius.max()
    mob = np.flatnonzero(mov0[played])
    print(f"{'100 mm bed, tau* 0.6' if small else 'paper bed, 40 Pa'}: {mob.size} moving grains, {steps} steps")
    print("| skin (mm) | grains a list holds | steps a moving grain keeps its list |")
    print("|---|---|---|")
    for skin in SKINS:
        counts = []
        for k in mob:
            near = tree.query_ball_point(pts[k], radius[k] + r_max + skin)
            d = pts[near] - pts[k]
            d[:, 0] -= lx * np.round(d[:, 0] / lx)
            d[:, 1] -= ly * np.round(d[:, 1] / ly)
            dist = np.sqrt((d * d).sum(axis=1))
            counts.append(int(np.count_nonzero(dist < radius[k] + radius[near] + skin)) - 1)
        # rebuilds: a moving grain builds when it starts moving and whenever it has moved skin / 2
        builds, grain_steps = 0, 0
        anchor = {}
        for s in range(steps):
            here = positions[s]
            for i in np.flatnonzero(moving[s]):
                grain_steps += 1
                a = anchor.get(i)
                if a is not None:
                    d = here[i] - a
                    d[0] -= lx * np.round(d[0] / lx)
                    d[1] -= ly * np.round(d[1] / ly)
                if a is None or np.sqrt(d @ d) > 0.5 * skin:
                    anchor[i] = here[i].copy()
                    builds += 1
            for i in list(anchor):
                if not moving[s][i]:
                    del anchor[i]
        print(f"| {1e3 * skin:g} | {np.mean(counts):.1f} | {grain_steps / builds:.2f} |")


if __name__ == "__main__":
    main()
