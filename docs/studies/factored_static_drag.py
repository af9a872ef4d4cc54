"""Study, not for main: the static bed's drag sum with U_s's powers taken once a step.

A static grain sees u_f = E U_s, so its Reynolds number is Re = k U_s with k = E d / nu
fixed while its exposure is. The Clift-Gauvin law's two powers then factor,
Re^0.687 = k^0.687 U_s^0.687 and Re^1.16 = k^1.16 U_s^1.16: two powers per grain when
its exposure changes, two per step for U_s, and a few products per grain each step.
This times the engine's ``layer.static_bed_drag`` (two powers per grain every step)
against that form over 856 grains (the paper bed's surface at 1 Pa; sizes of its
log-normal, exposures 0.3-1, U_s 0.212 m/s) and prints how far the two sums differ.
The factored powers round differently, so the form would change every run at round-off.
"""
import time
import numpy as np
from numba import njit
from bedsim.engine.drag import DRAG_CLIFT_GAUVIN, clift_gauvin_cd_re
from bedsim.engine.layer import static_bed_drag

RHO, NU = 1000.0, 1e-6


@njit(cache=False)
def factors(diameter, exposure, nu, kp, kq, kc):
    """Per grain, k = E d / nu (1/(m/s)) and its powers k^0.687 and k^1.16."""
    for i in range(diameter.shape[0]):
        k = exposure[i] * diameter[i] / nu
        kp[i] = k**0.687
        kq[i] = k**1.16
        kc[i] = k


@njit(cache=False)
def factored_sum(diameter, exposure, u, rho, nu, kp, kq, kc):
    up = u**0.687
    uq = u**1.16
    total = 0.0
    slope = 0.0
    for i in range(diameter.shape[0]):
        re = kc[i] * u
        cd_re, d_cd_re = clift_gauvin_cd_re(re, kp[i] * up, kq[i] * uq)
        d = diameter[i]
        c = rho * np.pi / 6.0 * d**3 * 0.75 * nu / (d * d)
        wx = exposure[i] * u
        total += c * cd_re * wx
        slope += c * (cd_re + d_cd_re * (d / nu) * wx) * exposure[i]
    return total, slope


def best(f, *a, n=2000, rounds=7):
    out = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(n):
            f(*a)
        out.append((time.perf_counter() - t) / n)
    return min(out)


rng = np.random.default_rng(1)
n = 856
d = np.exp(rng.normal(np.log(0.004), np.log(1.33), n)).clip(0.002, 0.008)
e = rng.uniform(0.3, 1.0, n)
u = 0.212
kp, kq, kc = np.empty(n), np.empty(n), np.empty(n)
factors(d, e, NU, kp, kq, kc)
a = static_bed_drag(d, e, u, RHO, NU, DRAG_CLIFT_GAUVIN, False)
b = factored_sum(d, e, u, RHO, NU, kp, kq, kc)
print("sums (engine, factored):", a, b, "relative differences", abs(a[0] - b[0]) / a[0], abs(a[1] - b[1]) / a[1])
for _ in range(2):
    t1 = best(static_bed_drag, d, e, u, RHO, NU, DRAG_CLIFT_GAUVIN, False)
    t2 = best(factored_sum, d, e, u, RHO, NU, kp, kq, kc)
    print(f"engine's static_bed_drag {t1 * 1e6:.1f} us, factored {t2 * 1e6:.1f} us ({t2 / t1:.2f}); per grain {t1 / n * 1e9:.1f} / {t2 / n * 1e9:.1f} ns")
