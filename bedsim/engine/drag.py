"""Sphere drag laws and the stiff-stable integration of the drag + weight equation.

Equation of motion between collisions (Heald et al. 2004, eq. 2.1, docs/model.md: forces between collisions):

    (s + Cm) du/dt = (s - 1) g + (3 Cd(Re) / (4 d)) |u_r| u_r,    u_r = u_f - u

Writing Cd |u_r| = (nu / d) Cd Re, the drag term is (3 nu / (4 d^2)) CdRe(Re) u_r, so
every law here is coded as CdRe(Re) = Cd * Re, which stays finite at Re = 0.

Where the exposure E of a grain (eq. 2.5) enters (``shelter.exposure_scales``,
``exposed_flow``): by default it scales the fluid velocity the grain sees,
u_f = (E U_s, 0, 0), as the paper's text (its sec. 2e) describes the wake; with
``exposure_scales = "drag"`` the grain sees the layer's full velocity, u_f = (U_s, 0, 0),
and E multiplies the whole drag term, as eq. 2.1 prints it:

    (s + Cm) du/dt = (s - 1) g + E (3 Cd(Re) / (4 d)) |u_r| u_r,    u_r = U_s e_x - u

Drag law codes (``fluid.drag_law``):
- DRAG_STOKES (0): Cd = 24 / Re. Linear drag; the integrator is exact for it.
- DRAG_SCHILLER_NAUMANN (1): Cd = 24/Re (1 + 0.15 Re^0.687) for Re <= 1000, 0.44 above
  (Schiller & Naumann 1933; Newton-regime cap, Clift, Grace & Weber 1978, table 5.2).
- DRAG_CLIFT_GAUVIN (2): Cd = 24/Re (1 + 0.15 Re^0.687) + 0.42 / (1 + 42500 Re^-1.16)
  (Clift & Gauvin 1971), within a few per cent of the standard drag curve for Re < 3e5.
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.codes import STANDARD_GRAVITY
from bedsim.engine.jit import kernel

DRAG_STOKES = 0
DRAG_SCHILLER_NAUMANN = 1
DRAG_CLIFT_GAUVIN = 2

DRAG_LAW_CODES = {
    "stokes": DRAG_STOKES,
    "schiller_naumann": DRAG_SCHILLER_NAUMANN,
    "clift_gauvin": DRAG_CLIFT_GAUVIN,
}


@kernel
def drag_cd_re(reynolds, law):
    """Cd * Re and its derivative d(Cd Re)/dRe for grain Reynolds number ``reynolds`` (1).

    ``law`` is one of the DRAG_* codes. Returns (cd_re, d_cd_re) (both dimensionless).
    """
    re = reynolds
    if law == DRAG_STOKES:
        return 24.0, 0.0
    if law == DRAG_SCHILLER_NAUMANN:
        if re > 1000.0:
            return 0.44 * re, 0.44
        if re <= 0.0:
            return 24.0, 0.0
        p = re**0.687
        return 24.0 * (1.0 + 0.15 * p), 24.0 * 0.15 * 0.687 * p / re
    if re <= 0.0:
        return 24.0, 0.0
    return clift_gauvin_cd_re(re, re**0.687, re**1.16)


@kernel
def clift_gauvin_cd_re(re, p, q):
    """Clift & Gauvin's Cd * Re and d(Cd Re)/dRe at Reynolds number ``re`` > 0, given its
    powers p = re^0.687 and q = re^1.16 (all dimensionless).

    The second term 0.42 Re / (1 + 42500 Re^-1.16) is written 0.42 Re^2.16 / (Re^1.16 + 42500).
    """
    num = 0.42 * re * q
    den = q + 42500.0
    cd_re = 24.0 * (1.0 + 0.15 * p) + num / den
    d_num = 0.42 * 2.16 * q
    d_den = 1.16 * q / re
    d_cd_re = 24.0 * 0.15 * 0.687 * p / re + (d_num * den - num * d_den) / (den * den)
    return cd_re, d_cd_re


@kernel
def drag_coefficient(reynolds, law):
    """Drag coefficient Cd (1) at grain Reynolds number ``reynolds`` > 0 for law code ``law``."""
    return drag_cd_re(reynolds, law)[0] / reynolds


@kernel
def drag_rates(speed, diameter, viscosity, inertia, law):
    """Linearised drag relaxation rates of a grain (1/s).

    speed: |u_r| (m/s); diameter (m); viscosity: kinematic nu (m^2/s); inertia: s + Cm (1).
    Returns (k, alpha, beta): k = (3 nu / (4 d^2)) CdRe / (s + Cm), the rate at which
    drag relaxes u_r (the drag acceleration is k u_r); alpha = k is the Jacobian
    eigenvalue across u_r and alpha + beta the one along u_r.
    """
    re = speed * diameter / viscosity
    cd_re, d_cd_re = drag_cd_re(re, law)
    c = 0.75 * viscosity / (diameter * diameter * inertia)
    k = c * cd_re
    return k, k, c * d_cd_re * re


@kernel
def phi1(z):
    """phi_1(z) = (exp(z) - 1) / z, with phi_1(0) = 1 (1)."""
    if abs(z) < 1e-8:
        return 1.0 + 0.5 * z
    return math.expm1(z) / z


@kernel
def kick_velocity(u, uf, h, diameter, viscosity, buoyancy, inertia, law):
    """Advance one grain's velocity by ``h`` seconds under weight and drag, position fixed.

    u: float64 (3,) grain velocity (m/s), updated in place; uf: float64 (3,) fluid
    velocity at the grain (m/s); h: time (s); buoyancy: (s - 1) g / (s + Cm) as
    float64 (3,), the grain's acceleration under its submerged weight (m/s^2, pointing
    down); inertia: s + Cm (1), what the drag term is divided by (``drag_inertia``
    gives (s + Cm) / E when the exposure E scales the drag; infinite: no drag).

    Exponential Rosenbrock-Euler step (Hochbruck, Ostermann & Schweitzer 2009) on
    w = u_f - u: w <- w + h phi_1(h J) f(w), with f(w) = -(buoyancy + k(w) w) the
    relative acceleration and J its Jacobian, whose eigenvalues are known in closed
    form (-alpha across w, -(alpha + beta) along w). Second order, exact for Stokes
    drag, stable and monotone for any h * k (stiff fine grains), and the terminal
    velocity is a fixed point exactly.
    Returns the drag relaxation rate k (1/s) at the start of the step.
    """
    w0 = uf[0] - u[0]
    w1 = uf[1] - u[1]
    w2 = uf[2] - u[2]
    speed = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    k, alpha, beta = drag_rates(speed, diameter, viscosity, inertia, law)
    # f(w) = dw/dt = -du/dt = -(buoyancy + k w)
    f0 = -(buoyancy[0] + k * w0)
    f1 = -(buoyancy[1] + k * w1)
    f2 = -(buoyancy[2] + k * w2)
    pa = phi1(-h * alpha)
    if speed > 0.0:
        e0 = w0 / speed
        e1 = w1 / speed
        e2 = w2 / speed
        fpar = f0 * e0 + f1 * e1 + f2 * e2
        pb = phi1(-h * (alpha + beta))
        c_par = h * (pb - pa) * fpar
        w0 += h * pa * f0 + c_par * e0
        w1 += h * pa * f1 + c_par * e1
        w2 += h * pa * f2 + c_par * e2
    else:
        w0 += h * pa * f0
        w1 += h * pa * f1
        w2 += h * pa * f2
    u[0] = uf[0] - w0
    u[1] = uf[1] - w1
    u[2] = uf[2] - w2
    return k


@kernel
def drag_acceleration_factor(speed, diameter, viscosity, law):
    """(3 / (4 d)) Cd |u_r| (1/s): drag force per unit fluid mass of grain volume is this times u_r."""
    re = speed * diameter / viscosity
    return 0.75 * viscosity / (diameter * diameter) * drag_cd_re(re, law)[0]


@kernel
def exposed_flow(exposure, layer_velocity, scales_drag):
    """The flow a grain of exposure E (1) feels in a layer moving at U_s (m/s):
    (u_f,x (m/s), drag_scale (1)), the streamwise fluid velocity at the grain and the
    factor on its drag term.

    scales_drag False (the default reading): (E U_s, 1), the wake slows the fluid the
    grain sees. True (eq. 2.1 as printed): (U_s, E), the grain sees the layer's velocity
    and E scales its drag.
    """
    if scales_drag:
        return layer_velocity, exposure
    return exposure * layer_velocity, 1.0


@kernel
def resting_drag_push(exposure, layer_velocity, diameter, viscosity, law, scales_drag):
    """Streamwise drag per unit fluid mass of its volume on a grain at rest (m/s^2).

    (3 Cd / (4 d)) |u_f| u_f times the drag scale, with (u_f, scale) from
    ``exposed_flow``: (3 Cd / (4 d)) |E U_s| E U_s by default, E (3 Cd / (4 d)) |U_s| U_s
    when E scales the drag. exposure E (1), layer_velocity U_s (m/s), diameter (m),
    viscosity nu (m^2/s), law a DRAG_* code.
    """
    uf, scale = exposed_flow(exposure, layer_velocity, scales_drag)
    return scale * (drag_acceleration_factor(abs(uf), diameter, viscosity, law) * uf)


@kernel
def drag_inertia(inertia, drag_scale):
    """The inertia (1) that ``kick_velocity`` divides the drag term by, so that a drag
    scaled by ``drag_scale`` (1) is integrated exactly as the unscaled one is:
    (s + Cm) / scale, infinite (no drag) at scale 0. ``inertia``: s + Cm (1)."""
    if drag_scale <= 0.0:
        return np.inf
    return inertia / drag_scale


def terminal_velocity(diameter, relative_density, viscosity, gravity=STANDARD_GRAVITY, law=DRAG_CLIFT_GAUVIN):
    """Settling (terminal) speed in still fluid (m/s) where drag balances submerged weight.

    Solves (s - 1) g = (3 nu^2 / (4 d^3)) CdRe(Re) Re for Re by bisection on the
    monotone drag force, then w_s = Re nu / d. diameter (m), viscosity (m^2/s),
    gravity (m/s^2).
    """
    target = (relative_density - 1.0) * gravity * 4.0 * diameter**3 / (3.0 * viscosity**2)
    lo, hi = 0.0, 1.0
    while drag_cd_re(hi, law)[0] * hi < target:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if drag_cd_re(mid, law)[0] * mid < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi) * viscosity / diameter
