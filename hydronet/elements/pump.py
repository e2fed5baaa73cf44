"""Centrifugal pump: four-quadrant (Suter) characteristic, torque and rotor inertia.

Normalised variables (Wylie & Streeter 1993, §6.4; Chaudhry, *Applied Hydraulic Transients*,
ch. 5): α = N/N_R (speed), v = Q/Q_R (flow), h = H/H_R (head), β = T/T_R (torque). The
Suter transformation with the angle θ = atan2(v, α) (hydronet's convention: normal pumping
α > 0, v > 0 is 0 < θ < π/2) writes the whole four-quadrant characteristic as two smooth
periodic curves

    WH(θ) = h / (α² + v²),     WB(θ) = β / (α² + v²).

After a power failure the rotor decelerates under the hydraulic torque alone:

    I ω_R dα/dt = -T_R β(α, v),     T_R = ρ g Q_R H_R / (η_R ω_R).

Where no measured Suter table is given, hydronet builds one from a homologous quadratic
model fitted to the EPANET head curve,

    h = c0 α² + c1 α v + c2 v|v|,   β = b0 α² + b1 α v + b2 v|v|,

with b0 the shut-off torque ratio and b1, b2 fixed by β(1, 1) = 1 and by the efficiency
η ∝ h v / β peaking at the rated point (dη/dv = 0 at v = 1), b2 (the locked rotor's
torque) kept negative (:func:`torque_coefficients`). It is exact on the EPANET
curve for quadratic curves and is an assumption elsewhere: supply ``suter_wh``/``suter_wb``
in the sidecar when the manufacturer's four-quadrant data are known.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydronet.errors import InputError
from hydronet.units import RHO_WATER, G

SUTER_POINTS = 721  # θ grid over [-π, π], 0.5° spacing, includes θ = 0 and ±π/2
DEFAULT_SHUTOFF_TORQUE = 0.5  # β at α = 1, v = 0 [-]; typical radial pumps 0.4–0.6
DEFAULT_EFFICIENCY = 0.75  # EPANET's global pump efficiency default


def suter_grid() -> np.ndarray:
    """The θ grid [rad] on which WH and WB are tabulated."""
    return np.linspace(-math.pi, math.pi, SUTER_POINTS)


def rated_point(curve: list[tuple[float, float]], q0: float, h0: float) -> tuple[float, float]:
    """Rated (Q_R [m³/s], H_R [m]) of an EPANET head curve, or the operating point if none.

    One-point curves: that point. Three or more: the middle point (EPANET's design point).
    """
    if not curve:
        return q0, h0
    if len(curve) == 1:
        return curve[0]
    pts = sorted(curve)
    return pts[len(pts) // 2]


MAX_CURVATURE = -0.05  # c2 ≤ this: the fitted curve keeps falling ever faster with flow


def head_coefficients(curve: list[tuple[float, float]], q_rated: float,
                      h_rated: float) -> tuple[float, float, float]:
    """(c0, c1, c2) of h = c0 + c1 v + c2 v² fitted to the curve in normalised units.

    The fit passes exactly through the rated point (c0 + c1 + c2 = 1) and is least squares
    on the other points with c2 ≤ MAX_CURVATURE: exact for EPANET's three-point curves
    that bend down; for curves that bend up (EPANET fits h = A - B·Q^C with C < 1 there)
    it is the closest falling parabola, and the steady operating point is still met
    exactly through the initial speed ratio (see ``transient.assemble``). A one-point
    curve follows EPANET: shut-off head 4/3 H_R, zero head at 2 Q_R.
    """
    if len(curve) <= 1:
        return 4.0 / 3.0, 0.0, -1.0 / 3.0
    # deferred: heavy optional import (scipy.optimize)
    from scipy.optimize import lsq_linear

    v = np.array([q for q, _ in curve]) / q_rated
    h = np.array([hh for _, hh in curve]) / h_rated
    design = np.vstack([v - 1.0, v**2 - 1.0]).T
    fit = lsq_linear(design, h - 1.0, bounds=([-np.inf, -np.inf], [np.inf, MAX_CURVATURE]))
    c1, c2 = (float(x) for x in fit.x)
    c0 = 1.0 - c1 - c2
    if c0 <= 0.0:
        raise InputError("pump curve has no positive shut-off head")
    return c0, c1, c2


LOCKED_ROTOR_TORQUE = -0.1  # β at α = 0, v = 1 (WB at θ = 90°), at most: see below


def torque_coefficients(c: tuple[float, float, float],
                        shutoff_torque: float = DEFAULT_SHUTOFF_TORQUE
                        ) -> tuple[float, float, float]:
    """(b0, b1, b2) of β = b0 α² + b1 α v + b2 v|v| (see module docstring).

    b2 is the torque of forward flow through the stopped rotor (β at α = 0, v = 1). It
    must be negative: water leaving backward-curved blades of a locked impeller swirls
    against the direction of rotation, so by Euler's equation (T = ρQ r2 c_u2) it turns
    the rotor forwards, and an unpowered pump with forward flow freewheels forwards
    (Wylie & Streeter 1993 §6.4: WB < 0 at θ = 90° in the Suter data of radial pumps).
    With c_u2 = -c_m2 cot β2 at the locked rotor, b2 = -φ cot β2 / (1 - φ cot β2): from
    -0.1 (flow coefficient φ = c_m2/u2 = 0.05, blade angle β2 = 27°) to about -0.6
    (φ = 0.15, β2 = 20°), -0.3 for a typical radial pump. The efficiency-peak condition
    alone (b1 + 2 b2 = slope + 1) gives b2 > 0 for flat head curves: a rotor braked by
    the flow through it, which then spins backwards and makes head without limit. b2 is
    therefore capped at :data:`LOCKED_ROTOR_TORQUE`, the weak end of that range (the
    efficiency then peaks near, not exactly at, the rated point; curves whose b2 is
    already below it are unchanged)."""
    slope = c[1] + 2.0 * c[2]  # dh/dv at v = 1
    b0 = shutoff_torque
    b2 = min(slope + 1.0 - (1.0 - b0), LOCKED_ROTOR_TORQUE)  # b1 + 2 b2 = slope + 1
    b1 = 1.0 - b0 - b2  # β(1, 1) = 1
    return b0, b1, b2


def suter_tables(c: tuple[float, float, float], b: tuple[float, float, float]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """WH(θ), WB(θ) on :func:`suter_grid` from the homologous quadratic model."""
    theta = suter_grid()
    alpha, v = np.cos(theta), np.sin(theta)
    wh = c[0] * alpha**2 + c[1] * alpha * v + c[2] * v * np.abs(v)
    wb = b[0] * alpha**2 + b[1] * alpha * v + b[2] * v * np.abs(v)
    return wh, wb


def tables_from_data(theta_deg, wh, wb) -> tuple[np.ndarray, np.ndarray]:
    """Resample user Suter data (θ in degrees, this module's convention) onto the grid."""
    theta = np.radians(np.asarray(theta_deg, dtype=float))
    order = np.argsort(theta)
    theta = theta[order]
    grid = suter_grid()
    period = 2.0 * math.pi
    ext_t = np.concatenate([theta - period, theta, theta + period])
    return (np.interp(grid, ext_t, np.tile(np.asarray(wh, float)[order], 3)),
            np.interp(grid, ext_t, np.tile(np.asarray(wb, float)[order], 3)))


def rated_torque(q_rated: float, h_rated: float, efficiency: float,
                 speed_rpm: float) -> float:
    """T_R = ρ g Q_R H_R / (η_R ω_R) [N·m]."""
    omega = speed_rpm * 2.0 * math.pi / 60.0
    return RHO_WATER * G * q_rated * h_rated / (efficiency * omega)


def estimated_inertia(q_rated: float, h_rated: float, efficiency: float,
                      speed_rpm: float) -> float:
    """WR² of pump + motor [kg·m²] from Thorley's empirical fits (Thorley, *Fluid
    Transients in Pipeline Systems*, 2nd ed., 2004, §6.2): I_pump = 0.03768 (P/N³)^0.9556,
    I_motor = 0.0043 (P/N)^1.48 with P the shaft power [kW] and N the speed [1000 rpm].
    An estimate: give ``inertia_kg_m2`` for the real machine."""
    power_kw = RHO_WATER * G * q_rated * h_rated / efficiency / 1000.0
    n = speed_rpm / 1000.0
    return 0.03768 * (power_kw / n**3) ** 0.9556 + 0.0043 * (power_kw / n) ** 1.48


def speed_decay_rate(q_rated: float, h_rated: float, efficiency: float, speed_rpm: float,
                     inertia: float) -> float:
    """k = T_R / (I ω_R) [1/s] in dα/dt = -k β."""
    omega = speed_rpm * 2.0 * math.pi / 60.0
    return rated_torque(q_rated, h_rated, efficiency, speed_rpm) / (inertia * omega)


@njit(cache=True)
def suter(table, t0, theta):
    """Value and slope d/dθ of a Suter curve stored from index ``t0`` of ``table`` on
    :func:`suter_grid` (piecewise linear)."""
    dth = 2.0 * math.pi / (SUTER_POINTS - 1)
    u = (theta + math.pi) / dth
    i = int(u)
    if i < 0:
        i = 0
    if i > SUTER_POINTS - 2:
        i = SUTER_POINTS - 2
    f = u - i
    a = table[t0 + i]
    b = table[t0 + i + 1]
    return a + f * (b - a), (b - a) / dth


@njit(cache=True)
def pump_head(alpha, v, h_rated, wh, t0):
    """Head gain H [m] at speed ratio α and flow ratio v, with dH/dv and dH/dα.

    H = H_R (α² + v²) WH(θ), θ = atan2(v, α); since dθ/dv = α/(α²+v²) and
    dθ/dα = -v/(α²+v²): dH/dv = H_R (2v WH + α WH'), dH/dα = H_R (2α WH - v WH')."""
    r2 = alpha * alpha + v * v
    w, dw = suter(wh, t0, math.atan2(v, alpha))
    return h_rated * r2 * w, h_rated * (2.0 * v * w + alpha * dw), \
        h_rated * (2.0 * alpha * w - v * dw)


@njit(cache=True)
def pump_torque(alpha, v, wb, t0):
    """Torque ratio β = (α² + v²) WB(θ) with dβ/dv and dβ/dα (as :func:`pump_head`)."""
    r2 = alpha * alpha + v * v
    w, dw = suter(wb, t0, math.atan2(v, alpha))
    return r2 * w, 2.0 * v * w + alpha * dw, 2.0 * alpha * w - v * dw


@njit(cache=True)
def rows(q, alpha, hu_now, hd_now, closed, tripped, alpha_old, beta_old, alpha_set,
         q_rated, h_rated, kspeed, wh, wb, t0, dt):
    """The pump's two equations in the cluster Newton, at flow ``q`` [m³/s] and speed
    ratio ``alpha``: (f, df/dH_u, df/dH_d, df/dQ, df/dα) of its head,
    H_d - H_u - H_pump(α, Q) = 0 (Q = 0 behind its shut check valve), and
    (g, dg/dQ, dg/dα) of its speed: driven, α = α_set; tripped, the trapezoidal spin-down
    α - α_old + (dt/2) k_speed (β_old + β(α, Q)) = 0 (T_R/(I ω_R) = k_speed [1/s])."""
    v = q / q_rated
    if closed:
        f, fu, fd, fq, fa = q, 0.0, 0.0, 1.0, 0.0
    else:
        hp, dhv, dha = pump_head(alpha, v, h_rated, wh, t0)
        f, fu, fd, fq, fa = hd_now - hu_now - hp, -1.0, 1.0, -dhv / q_rated, -dha
    if tripped:
        beta, dbv, dba = pump_torque(alpha, v, wb, t0)
        half = 0.5 * dt * kspeed
        g, gq, ga = alpha - alpha_old + half * (beta_old + beta), half * dbv / q_rated, \
            1.0 + half * dba
    else:
        g, gq, ga = alpha - alpha_set, 0.0, 1.0
    return f, fu, fd, fq, fa, g, gq, ga


# ---------------------------------------------------------------- frequency view


def conductance(alpha: float, v: float, q_rated: float, h_rated: float, wh: np.ndarray,
                t0: int = 0) -> float:
    """Small-signal conductance g = -1/(dH/dQ) [m²/s] of a running pump at speed ratio α
    and flow ratio v, on the same Suter characteristic the transient uses; the speed is
    held (the motor keeps it), so q' = g (h_u' - h_d'). A falling curve gives g > 0
    (passive); a flat one a short (inf); a rising one g < 0 (it feeds oscillations)."""
    slope = pump_head(alpha, v, h_rated, wh, t0)[1] / q_rated  # dH_gain/dQ [s/m²]
    return math.inf if slope == 0.0 else -1.0 / slope
