"""Francis turbine: hill chart by wicket-gate opening, runner + generator inertia, load
rejection.

Normalised variables on the card's rated point (full gate, rated head, synchronous speed):
α = N/N_R (speed), v = Q/Q_R (flow), h = H/H_R (net head, upstream minus downstream),
β = T/T_R (hydraulic torque on the runner), y the wicket-gate opening (0 shut, 1 full),
with T_R = η_R ρ g Q_R H_R / ω_R. The turbine's characteristic is homologous (the
similarity laws of turbomachines): in *unit quantities* relative to the rated point,

    n = α / √h,     q_u = v / √h = Q_u(n, y),     t_u = β / h = T_u(n, y),

so a card gives two tables over (gate opening, unit speed): Q_u (the relative unit
discharge Q11/Q11_R) and T_u (the relative unit torque T11/T11_R), the form in which
turbine model tests are published (hill charts). Both are interpolated bilinearly, and
linearly extrapolated beyond the unit-speed grid. The tables hold Q_u(1, 1) = T_u(1, 1) = 1
and Q_u = 0 at a shut gate. This is the turbine quadrant and the energy-dissipation zone
beyond runaway (h > 0, α ≥ 0) a load rejection passes through; reverse flow and pumping
need a pump-turbine's complete characteristic and are not modelled (below
``HEAD_FLOOR`` H_R the flow falls linearly to zero with the head and reverses with it).

The Suter transformation the pump uses (``elements.pump``) is equivalent in this quadrant
(x = atan2(v, α) = atan(q_u/n), WH = h/(α² + v²) = 1/(n² + q_u²)); the unit-quantity form
is kept because it stays regular as the gate shuts: every gate's curve covers the same
unit speeds, while in x each gate's curve collapses towards x = 0 as y -> 0.

The rotor (runner, shaft and generator, WR² = I) obeys I dω/dt = T_hydraulic - T_generator.
Synchronised, the grid holds the speed (α = α_set = 1); at a load rejection the breaker
opens, the generator torque drops to zero and

    dα/dt = k β(α, h, y),     k = T_R / (I ω_R) = 1 / T_m,

T_m = I ω_R² / P_R the mechanical starting time, stepped by the trapezoidal rule in the
cluster Newton (``rows``), while the governor closes the gate along its law.

Steady state: EPANET has no turbine. Model it as a GPV whose head-loss curve is the
turbine's at full gate and synchronous speed, H = H_R (Q/Q_R)² / Q_u(1/√h, 1)² (for the
card here H = H_R (Q/Q_R)²), or as a TCV with the turbine's loss; hydronet takes EPANET's
flow Q0 and head drop H0 and finds the gate y0 at which the chart passes through them at
synchronous speed (``initial_gate``), as it finds a valve's opening.

Frequency view: the turbine is a conductance g = dQ/dH at its held speed and gate
(``conductance``), the derivative of the same chart (the governor and the speed loop are
not modelled there).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.optimize import brentq

from hydronet.errors import InputError
from hydronet.units import RHO_WATER, G

MODEL = "francis_turbine"
HEAD_FLOOR = 1.0e-4  # h below which the chart is continued linearly to zero flow [-]
RATED_TOLERANCE = 0.01  # Q_u(1, 1) and T_u(1, 1) must be 1 within this

SCHEMA = {MODEL: {
    "rated_head_m": (float, 0.1, 3000.0, True),
    "rated_flow_m3s": (float, 1.0e-4, 1.0e4, True),
    "rated_speed_rpm": (float, 1.0, 6000.0, True),
    "rated_efficiency": (float, 0.3, 1.0, True),
    "inertia_kg_m2": (float, 1.0e-3, 1.0e12, True),
    "characteristic.gate": (list, 0.0, 1.0, True),
    "characteristic.unit_speed": (list, 0.0, 20.0, True),
    "characteristic.unit_flow": (list, 0.0, 10.0, True),
    "characteristic.unit_torque": (list, -100.0, 100.0, True),
}}


def check_card(params: dict, where: str) -> None:
    """Raise InputError naming ``where`` and the key if a turbine card's tables do not
    fit together (see the module docstring for what they must hold)."""
    gate = params["characteristic.gate"]
    speed = params["characteristic.unit_speed"]
    ng, ns = len(gate), len(speed)
    for key in ("characteristic.unit_flow", "characteristic.unit_torque"):
        if len(params[key]) != ng * ns:
            raise InputError(f"{where}: key {key!r} has {len(params[key])} values; expected "
                             f"len(gate) × len(unit_speed) = {ng} × {ns} = {ng * ns} (one "
                             f"row of unit speeds per gate opening)")
    if any(b <= a for a, b in zip(gate, gate[1:], strict=False)) or gate[0] != 0.0 \
            or gate[-1] != 1.0:
        raise InputError(f"{where}: key 'characteristic.gate' must increase strictly from "
                         f"0.0 (shut) to 1.0 (full gate)")
    if any(b <= a for a, b in zip(speed, speed[1:], strict=False)):
        raise InputError(f"{where}: key 'characteristic.unit_speed' must increase strictly")
    qu = np.reshape(params["characteristic.unit_flow"], (ng, ns))
    if np.any(qu[0] != 0.0):
        raise InputError(f"{where}: key 'characteristic.unit_flow': a shut gate (the first "
                         f"row) passes no flow; its values must be 0")
    if not speed[0] <= 1.0 <= speed[-1]:
        raise InputError(f"{where}: key 'characteristic.unit_speed' must span 1.0 (the rated "
                         f"point)")
    chart = pack(params)
    for key, value in (("unit_flow", hill(chart, 0, 1.0, 1.0)[0]),
                       ("unit_torque", hill(chart, 0, 1.0, 1.0)[2])):
        if abs(value - 1.0) > RATED_TOLERANCE:
            raise InputError(f"{where}: key 'characteristic.{key}' is {value:.4g} at full "
                             f"gate and unit speed 1; the tables are relative to the rated "
                             f"point and must give 1 there (within {RATED_TOLERANCE:g})")


def pack(params: dict) -> np.ndarray:
    """The chart as one array: [n_gate, n_speed, gates, unit speeds, Q_u rows, T_u rows]."""
    gate = np.asarray(params["characteristic.gate"], float)
    speed = np.asarray(params["characteristic.unit_speed"], float)
    return np.concatenate([[len(gate), len(speed)], gate, speed,
                           np.asarray(params["characteristic.unit_flow"], float),
                           np.asarray(params["characteristic.unit_torque"], float)])


def rated_torque(params: dict) -> float:
    """T_R = η_R ρ g Q_R H_R / ω_R [N·m]."""
    omega = params["rated_speed_rpm"] * math.pi / 30.0
    return params["rated_efficiency"] * RHO_WATER * G * params["rated_flow_m3s"] * \
        params["rated_head_m"] / omega


def speed_rate(params: dict) -> float:
    """k = T_R / (I ω_R) = 1/T_m [1/s] in dα/dt = k (β - β_generator)."""
    omega = params["rated_speed_rpm"] * math.pi / 30.0
    return rated_torque(params) / (params["inertia_kg_m2"] * omega)


@njit(cache=True)
def _bracket(grid, start, count, x):
    """Index i of the interval [grid[start+i], grid[start+i+1]] holding x (the end
    intervals for x outside) and the fraction of x in it (< 0 or > 1 outside)."""
    i = 0
    while i < count - 2 and x > grid[start + i + 1]:
        i += 1
    a = grid[start + i]
    return i, (x - a) / (grid[start + i + 1] - a), grid[start + i + 1] - a


@njit(cache=True)
def hill(chart, o, n, y):
    """(Q_u, dQ_u/dn, T_u, dT_u/dn) at unit speed ``n`` and gate ``y`` of the chart packed
    from index ``o`` of ``chart``: bilinear, linear beyond the unit-speed grid, the gate
    held within [0, 1]."""
    ng = int(chart[o])
    ns = int(chart[o + 1])
    g0 = o + 2
    s0 = g0 + ng
    q0 = s0 + ns
    t0 = q0 + ng * ns
    y = min(max(y, 0.0), 1.0)
    i, fy, _ = _bracket(chart, g0, ng, y)
    fy = min(max(fy, 0.0), 1.0)
    j, fn, dn = _bracket(chart, s0, ns, n)
    a = i * ns + j
    b = a + ns
    qa = chart[q0 + a] + fn * (chart[q0 + a + 1] - chart[q0 + a])
    qb = chart[q0 + b] + fn * (chart[q0 + b + 1] - chart[q0 + b])
    ta = chart[t0 + a] + fn * (chart[t0 + a + 1] - chart[t0 + a])
    tb = chart[t0 + b] + fn * (chart[t0 + b + 1] - chart[t0 + b])
    dqa = (chart[q0 + a + 1] - chart[q0 + a]) / dn
    dqb = (chart[q0 + b + 1] - chart[q0 + b]) / dn
    dta = (chart[t0 + a + 1] - chart[t0 + a]) / dn
    dtb = (chart[t0 + b + 1] - chart[t0 + b]) / dn
    return (qa + fy * (qb - qa), dqa + fy * (dqb - dqa), ta + fy * (tb - ta),
            dta + fy * (dtb - dta))


@njit(cache=True)
def flow_torque(alpha, h, y, chart, o):
    """(v, dv/dα, dv/dh, β, dβ/dα, dβ/dh) of the turbine at speed ratio α, head ratio h,
    gate y: v = Q_u(n, y) √h and β = T_u(n, y) h with n = α/√h; below HEAD_FLOOR both
    follow the chart at the floor linearly in h (through zero)."""
    hf = max(h, HEAD_FLOOR)
    r = math.sqrt(hf)
    n = alpha / r
    qu, qn, tu, tn = hill(chart, o, n, y)
    if h >= HEAD_FLOOR:
        return (qu * r, qn, 0.5 * (qu - qn * n) / r,
                tu * h, tn * r, tu - 0.5 * tn * n)
    s = h / hf
    return qu * r * s, qn * s, qu * r / hf, tu * h, tn * r * s, tu


@njit(cache=True)
def rows(q, alpha, hu_now, hd_now, gate, tripped, alpha_old, beta_old, alpha_set, q_rated,
         h_rated, kspeed, chart, o, dt):
    """The turbine's two equations in the cluster Newton at flow ``q`` [m³/s] and speed
    ratio ``alpha``: (f, df/dH_u, df/dH_d, df/dQ, df/dα, g, dg/dQ, dg/dα, dg/dH_u, dg/dH_d).
    Flow: f = Q - Q_R Q_u(n, y) √h [m³/s]. Speed: synchronised, α = α_set; after the load
    rejection the trapezoidal α - α_old - (dt/2) k (β_old + β(α, h, y)) = 0."""
    h = (hu_now - hd_now) / h_rated
    v, dva, dvh, beta, dba, dbh = flow_torque(alpha, h, gate, chart, o)
    fh = -q_rated * dvh / h_rated
    f, fu, fd, fq, fa = q - q_rated * v, fh, -fh, 1.0, -q_rated * dva
    if tripped:
        half = 0.5 * dt * kspeed
        gh = -half * dbh / h_rated
        return f, fu, fd, fq, fa, alpha - alpha_old - half * (beta_old + beta), 0.0, \
            1.0 - half * dba, gh, -gh
    return f, fu, fd, fq, fa, alpha - alpha_set, 0.0, 1.0, 0.0, 0.0


@njit(cache=True)
def torque(alpha, hu, hd, gate, h_rated, chart, o):
    """β = T/T_R [-] on the runner at speed ratio α between heads hu, hd [m]."""
    return flow_torque(alpha, (hu - hd) / h_rated, gate, chart, o)[3]


def initial_gate(q0: float, h0: float, alpha0: float, params: dict, chart: np.ndarray
                 ) -> float | None:
    """The gate y0 at which the chart passes through the steady flow q0 [m³/s] and head
    drop h0 [m] at speed ratio α0 (None if no gate in [0, 1] does)."""
    v0 = q0 / params["rated_flow_m3s"]
    h = h0 / params["rated_head_m"]
    if not (v0 > 0.0 and h > HEAD_FLOOR):
        return None

    def residual(y):
        return flow_torque(alpha0, h, y, chart, 0)[0] - v0

    if residual(1.0) < 0.0:
        return None
    if residual(0.0) >= 0.0:
        return 0.0
    return float(brentq(residual, 0.0, 1.0, xtol=1e-15))


def conductance(alpha: float, drop: float, gate: float, q_rated: float, h_rated: float,
                chart: np.ndarray, o: int = 0) -> float:
    """Small-signal conductance g = dQ/dH [m²/s] at speed ratio α, head drop ``drop`` [m]
    and gate y, speed and gate held: q' = g (h_u' - h_d'), a linear resistance 1/g at the
    operating point. For a flow independent of speed (Q_u = y) g = Q0/(2 H0)."""
    dvh = flow_torque(alpha, drop / h_rated, gate, chart, o)[2]
    return q_rated * dvh / h_rated


# ---------------------------------------------------------------- the card's data model


def euler_chart(gates, speeds, runaway: float, no_load_flow: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """(Q_u, T_u) tables (gate rows × unit-speed columns) of a normalised Francis model:
    the orifice law of the IEEE Working Group (1992) turbine model, Q_u = y (the unit flow
    independent of speed), and Euler's turbine equation T = ρQ(r1 c_u1 - r2 c_u2), whose
    torque at a given flow falls linearly with speed: T_u = b (n_r y^(2-m) - y n), with
    b = 1/(n_r - 1) so that T_u(1, 1) = 1, n_r the runaway unit speed at full gate, and m
    such that the no-load gate (T_u(1, y) = 0) is y = ``no_load_flow`` (the inlet swirl
    per unit flow grows as the guide vanes close, c_u1 ∝ Q y^(-m))."""
    y = np.asarray(gates, float)[:, None]
    n = np.asarray(speeds, float)[None, :]
    b = 1.0 / (runaway - 1.0)
    m = 1.0 - math.log(1.0 / runaway) / math.log(no_load_flow)
    qu = np.broadcast_to(y, (y.shape[0], n.shape[1])).copy()
    tu = b * (runaway * y ** (2.0 - m) - y * n)
    return qu, tu
