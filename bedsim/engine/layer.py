"""The saltation-layer fluid (Heald et al. 2004 eq. 2.4, docs/model.md: the saltation-layer fluid).

One uniform mean velocity U_s in a layer of thickness h_s drives every grain; grain i
feels u_f = (E_i U_s, 0, 0), or, when its exposure scales the drag instead
(``drag.exposed_flow``), u_f = (U_s, 0, 0) and E_i times the drag. Per unit bed area A,

    rho_f h_s dU_s/dt = tau_0 - (1/A) sum_i F_dx,i(U_s)

and h_s = z_95 - z_05, the grain-centre heights at 5 % and 95 % of the cumulative
streamwise drag, kept above a floor.
"""

from __future__ import annotations

import math

import numpy as np

from bedsim.engine.drag import drag_cd_re, exposed_flow
from bedsim.engine.jit import kernel


@kernel
def streamwise_drag(diameter, exposure, ux, uy, uz, layer_velocity, fluid_density, viscosity, law,
                    scales_drag=False):
    """Streamwise drag on one grain and its derivative with respect to U_s.

    F_x = rho_f V (3 Cd / (4 d)) |u_r| u_r,x with u_r = (E U_s - u_x, -u_y, -u_z); when
    ``scales_drag`` (E scales the drag, eq. 2.1 as printed), F_x = E rho_f V (3 Cd / (4 d))
    |u_r| u_r,x with u_r = (U_s - u_x, -u_y, -u_z). diameter (m), exposure E (1), grain
    velocity (m/s), U_s (m/s), rho_f (kg/m^3), nu (m^2/s). Returns (F_x (N),
    dF_x/dU_s (N s/m)).
    """
    uf, scale = exposed_flow(exposure, layer_velocity, scales_drag)
    wx = uf - ux
    wy = -uy
    wz = -uz
    speed = math.sqrt(wx * wx + wy * wy + wz * wz)
    re = speed * diameter / viscosity
    cd_re, d_cd_re = drag_cd_re(re, law)
    c = fluid_density * math.pi / 6.0 * diameter**3 * 0.75 * viscosity / (diameter * diameter)
    force = c * cd_re * wx
    # d(CdRe w_x)/dw_x = CdRe + CdRe' (d/nu) w_x^2 / |w|; (drag scale) x dw_x/dU_s = E
    # under either reading
    slope = cd_re
    if speed > 0.0:
        slope += d_cd_re * (diameter / viscosity) * wx * wx / speed
    return scale * force, c * slope * exposure


@kernel
def merged_thickness(z_static, f_static, n_static, z_mobile, f_mobile, floor):
    """h_s (m): z_95 - z_05 of the cumulative positive streamwise drag (N) over two lists
    of heights (m), each already in increasing order; at least ``floor`` (m)."""
    total = 0.0
    for k in range(n_static):
        if f_static[k] > 0.0:
            total += f_static[k]
    for k in range(z_mobile.shape[0]):
        if f_mobile[k] > 0.0:
            total += f_mobile[k]
    if total <= 0.0:
        return floor
    a = 0
    b = 0
    running = 0.0
    z05 = 0.0
    found05 = False
    z95 = 0.0
    while a < n_static or b < z_mobile.shape[0]:
        if b >= z_mobile.shape[0] or (a < n_static and z_static[a] <= z_mobile[b]):
            z = z_static[a]
            force = f_static[a]
            a += 1
        else:
            z = z_mobile[b]
            force = f_mobile[b]
            b += 1
        if force > 0.0:
            running += force
        if not found05 and running >= 0.05 * total:
            z05 = z
            found05 = True
        if running >= 0.95 * total:
            z95 = z
            break
    return max(z95 - z05, floor)


@kernel
def layer_velocity_step(velocity, dt, applied_stress, fluid_density, thickness, drag_sum, drag_slope, area):
    """One linearly implicit step of rho_f h_s dU_s/dt = tau_0 - S(U_s)/A (m/s).

    drag_sum S = sum F_dx (N) and drag_slope dS/dU_s (N s/m) at the current U_s. The
    update U += dt (tau_0 - S/A) / (rho_f h_s + dt S'/A) is stable for any dt since
    S' >= 0, and its fixed point is exactly S(U) = tau_0 A.
    """
    return velocity + dt * (applied_stress - drag_sum / area) / (fluid_density * thickness + dt * drag_slope / area)


@kernel
def static_bed_drag(diameter, exposure, layer_velocity, fluid_density, viscosity, law, scales_drag=False):
    """Sum of streamwise drag (N) and its U_s-derivative (N s/m) on grains at rest
    (``streamwise_drag``; scales_drag: E scales the drag, not the velocity)."""
    total = 0.0
    slope = 0.0
    for i in range(diameter.shape[0]):
        f, s = streamwise_drag(diameter[i], exposure[i], 0.0, 0.0, 0.0, layer_velocity, fluid_density,
                               viscosity, law, scales_drag)
        total += f
        slope += s
    return total, slope


@kernel
def static_bed_layer_velocity(diameter, exposure, applied_stress, area, fluid_density, viscosity, law,
                              scales_drag=False):
    """U_s (m/s) at which the drag on grains at rest balances tau_0: S(U_s) = tau_0 A.

    diameter, exposure float64 (n,) of the grains that feel the flow; scales_drag: E
    scales the drag, not the velocity (``streamwise_drag``). S is increasing in U_s, so
    a bracketing Newton-bisection search converges. Returns inf when no grain is exposed.
    """
    target = applied_stress * area
    lo, hi = 0.0, 1.0
    for _ in range(200):
        s, _ = static_bed_drag(diameter, exposure, hi, fluid_density, viscosity, law, scales_drag)
        if s >= target:
            break
        lo = hi
        hi *= 2.0
        if hi > 1e6:
            return np.inf
    u = 0.5 * (lo + hi)
    for _ in range(200):
        s, ds = static_bed_drag(diameter, exposure, u, fluid_density, viscosity, law, scales_drag)
        if s < target:
            lo = u
        else:
            hi = u
        step = u - (s - target) / ds if ds > 0.0 else 0.5 * (lo + hi)
        u = step if lo < step < hi else 0.5 * (lo + hi)
        if hi - lo < 1e-14 * hi:
            break
    return u
