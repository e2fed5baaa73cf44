"""Surge-protection devices at a node: open surge tank, one-way tank, closed air vessel,
pressure-relief valve. Each has its time law (compiled, used by the engine's node solve)
and its small-signal admittance for the frequency domain.

Every device takes a flow q [m³/s] out of its node (positive into the device) that depends
on the node's head H [m] within a step dt [s] and on the device's state at the last step
(Wylie & Streeter, *Fluid Transients in Systems*, 1993, §§ 10.2–10.4; Thorley, *Fluid
Transients in Pipeline Systems*, 2004, ch. 6). Integrations are trapezoidal, so an
undamped device conserves its energy:

``surge_tank`` (open standpipe of plan area A_s, surface head H_t, inlet loss k q|q|):
    H = H_t + k q|q|,   A_s dH_t/dt = q.
``one_way_tank`` the same behind a check valve: it only feeds the line (q ≤ 0), and not
    once its surface reaches its bottom.
``air_vessel`` (closed, plan area A_v, bottom at z_b, total volume ∀_tot, gas ∀):
    H = z_b + (∀_tot - ∀)/A_v + h_abs - H_atm + k q|q|,   h_abs ∀^n = C,   d∀/dt = -q,
    h_abs the gas's absolute pressure head, n the polytropic exponent (1 isothermal,
    1.4 adiabatic air; 1.2 the usual design value); a drained vessel (∀ = ∀_tot) gives no
    more water.
``air_valve`` (air admission and release, Wylie & Streeter 1993, ch. 3): below atmospheric
    pressure air enters through the inflow orifice (C A)_in, above it leaves through the
    smaller outflow orifice (C A)_out, both isentropic (subsonic, or choked beyond the
    critical ratio 0.528); the trapped air obeys p ∀ = m R T (isothermal, T the air
    temperature) and displaces water, d∀/dt = -q; it shuts (q = 0) once no air is left and
    the pressure is not below atmospheric. Backward Euler: m_new = m + dt ṁ(p_new).
``relief_valve`` to atmosphere: q = k_rv τ sqrt(H - z) with the opening τ ∈ [0, 1] following
    (p - p_set)/(p_full - p_set) (a spring-loaded disc, implicit in the step's pressure) but
    moving at most dt/T_open (dt/T_close) per step; k_rv = Q_rated / sqrt(p_full) (the
    rated capacity at full opening).

State vector ``st``: [q, H_t or ∀, τ, spare]; parameters ``par`` as built by the
``*_params`` functions below.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydronet.units import RHO_WATER, G

SURGE_TANK, ONE_WAY_TANK, AIR_VESSEL, RELIEF_VALVE, AIR_VALVE = 0, 1, 2, 3, 4
KINDS = {"surge_tank": SURGE_TANK, "one_way_tank": ONE_WAY_TANK, "air_vessel": AIR_VESSEL,
         "relief_valve": RELIEF_VALVE, "air_valve": AIR_VALVE}
N_PAR, N_STATE = 8, 4
Q, LEVEL, TAU = 0, 1, 2  # state columns; LEVEL is H_t (tanks) or the gas volume (vessel,
#                          air valve), TAU a relief valve's opening or an air valve's air mass
R_AIR = 287.1  # J/(kg K)
P_ATM = 101_325.0  # Pa
H_ATM = 10.33  # m: standard atmosphere as head of water at 20 °C (101325 Pa / (ρ g))
RELIEF_BAND = 0.02  # relief valve: its opening's corners are rounded over ±2 % of the span


def tank_params(area: float, loss_in: float = 0.0, loss_out: float = 0.0,
                bottom: float = -math.inf) -> np.ndarray:
    """Surge or one-way tank: plan area [m²], inlet losses into / out of the tank
    [s²/m⁵] (head loss k q|q|), bottom elevation [m] (a one-way tank stops feeding there)."""
    par = np.zeros(N_PAR)
    par[:4] = area, loss_in, loss_out, bottom
    return par


def air_vessel_params(gas_constant: float, exponent: float, area: float, bottom: float,
                      volume: float, loss_in: float = 0.0, loss_out: float = 0.0
                      ) -> np.ndarray:
    """Air vessel: C = h_abs ∀^n [m·m³ⁿ], n, plan area [m²], bottom elevation [m], total
    volume [m³], inlet losses into / out of the vessel [s²/m⁵]."""
    par = np.zeros(N_PAR)
    par[:7] = gas_constant, exponent, area, bottom, volume, loss_in, loss_out
    return par


def air_valve_params(ca_in: float, ca_out: float, elevation: float,
                     temperature: float = 293.15) -> np.ndarray:
    """Air valve: (C A) of the inflow and outflow orifices [m²], elevation [m], air
    temperature [K]."""
    par = np.zeros(N_PAR)
    par[:4] = ca_in, ca_out, elevation, temperature
    return par


def relief_params(k_rv: float, p_set: float, p_full: float, t_open: float, t_close: float,
                  elevation: float) -> np.ndarray:
    """Relief valve: k_rv [m³/s per √m], set and full-opening pressure heads [m gauge],
    opening and closing times [s], elevation [m]."""
    par = np.zeros(N_PAR)
    par[:6] = k_rv, p_set, p_full, t_open, t_close, elevation
    return par


@njit(cache=True)
def _tank_flow(h, par, st, dt, one_way):
    area, k_in, k_out, bottom = par[0], par[1], par[2], par[3]
    c1 = dt / (2.0 * area)
    c0 = st[LEVEL] + c1 * st[Q]
    d = h - c0
    if d >= 0.0:
        if one_way:
            return 0.0, 0.0
        k = k_in
        root = math.sqrt(c1 * c1 + 4.0 * k * d)
        q = 2.0 * d / (c1 + root)
        return q, 1.0 / (c1 + 2.0 * k * q)
    if one_way and st[LEVEL] <= bottom:
        return 0.0, 0.0
    k = k_out
    root = math.sqrt(c1 * c1 - 4.0 * k * d)
    q = 2.0 * d / (c1 + root)
    return q, 1.0 / (c1 - 2.0 * k * q)


@njit(cache=True)
def _vessel_head(q, par, st, dt):
    """(H, dH/dq) of an air vessel taking q over the step."""
    c, n, area, bottom, total, k_in, k_out = par[0], par[1], par[2], par[3], par[4], \
        par[5], par[6]
    vol = st[LEVEL] - 0.5 * dt * (q + st[Q])
    k = k_in if q > 0.0 else k_out
    h_abs = c / vol**n
    h = bottom + (total - vol) / area + h_abs - H_ATM + k * q * abs(q)
    dh = 0.5 * dt * (1.0 / area + n * h_abs / vol) + 2.0 * k * abs(q)
    return h, dh


@njit(cache=True)
def _vessel_flow(h, par, st, dt):
    q = st[Q]
    q_max = 2.0 * st[LEVEL] / dt - st[Q]  # q at which the gas volume would vanish
    for _ in range(100):
        hq, dh = _vessel_head(q, par, st, dt)
        step = (h - hq) / dh
        q_new = q + step
        if q_new >= q_max:
            q_new = 0.5 * (q + q_max)
        if abs(q_new - q) <= 1e-14 + 1e-12 * abs(q_new):
            q = q_new
            break
        q = q_new
    q_empty = 2.0 * (st[LEVEL] - par[4]) / dt - st[Q]  # q that leaves no water in it
    if q < q_empty:  # drained: the vessel gives no more water (its gas stays inside)
        return q_empty, 0.0
    _, dh = _vessel_head(q, par, st, dt)
    return q, 1.0 / dh


@njit(cache=True)
def device_flow(kind, h, par, st, dt):
    """(q, dq/dH) [m³/s, m²/s]: flow into the device at node head ``h`` [m] this step."""
    if kind == SURGE_TANK:
        return _tank_flow(h, par, st, dt, False)
    if kind == ONE_WAY_TANK:
        return _tank_flow(h, par, st, dt, True)
    if kind == AIR_VESSEL:
        return _vessel_flow(h, par, st, dt)
    if kind == AIR_VALVE:
        return _air_valve_flow(h, par, st, dt)
    tau, dtau = _relief_opening(h, par, st, dt)
    p = h - par[5]
    if tau <= 0.0 or p <= 0.0:
        return 0.0, 0.0
    p_eps = 1e-4
    if p < p_eps:
        r = par[0] / math.sqrt(p_eps)
        return r * tau * p, r * (tau + dtau * p)
    s = math.sqrt(p)
    return par[0] * tau * s, par[0] * (0.5 * tau / s + dtau * s)


@njit(cache=True)
def _relief_opening(h, par, st, dt):
    """(τ, dτ/dH) of a relief valve at node head ``h`` [m]: the opening the pressure asks
    for, (p - p_set)/(p_full - p_set) in [0, 1], reached at most at the valve's opening and
    closing speeds from the last step's opening (implicit in the step's head)."""
    span = par[2] - par[1]
    x = (h - par[5] - par[1]) / span
    e = RELIEF_BAND
    if x <= -e:
        target, slope = 0.0, 0.0
    elif x < e:  # C1 corners, so that Newton's method does not cycle about them
        target, slope = (x + e) ** 2 / (4.0 * e), (x + e) / (2.0 * e)
    elif x <= 1.0 - e:
        target, slope = x, 1.0
    elif x < 1.0 + e:
        target, slope = 1.0 - (1.0 + e - x) ** 2 / (4.0 * e), (1.0 + e - x) / (2.0 * e)
    else:
        target, slope = 1.0, 0.0
    slope /= span
    tau = st[TAU]
    if target > tau and par[3] > 0.0 and target > tau + dt / par[3]:
        return tau + dt / par[3], 0.0
    if target < tau and par[4] > 0.0 and target < tau - dt / par[4]:
        return tau - dt / par[4], 0.0
    return target, slope


@njit(cache=True)
def device_commit(kind, h, par, st, dt):
    """Advance the device's state over the step that ended at node head ``h`` [m]."""
    q, _ = device_flow(kind, h, par, st, dt)
    if kind in (SURGE_TANK, ONE_WAY_TANK):
        st[LEVEL] += dt / (2.0 * par[0]) * (q + st[Q])
    elif kind == AIR_VESSEL:
        st[LEVEL] -= 0.5 * dt * (q + st[Q])
        if st[LEVEL] >= par[4]:  # drained: it rests (no trapezoidal ringing of its flow)
            st[LEVEL] = par[4]
            q = 0.0
    elif kind == AIR_VALVE:
        mass, vol = _air_state(h, par, st, dt)
        st[TAU] = mass
        st[LEVEL] = vol
    else:  # relief valve: the opening of this step
        st[TAU] = _relief_opening(h, par, st, dt)[0]
    st[Q] = q


@njit(cache=True)
def gas_head_of(kind, par, st):
    """Absolute pressure head [m] of an air vessel's gas; a relief valve's opening τ; 0.0
    for tanks (recorded beside the flow and the level or gas volume)."""
    if kind == AIR_VESSEL:
        return par[0] / st[LEVEL] ** par[1]
    if kind in (RELIEF_VALVE, AIR_VALVE):
        return st[TAU]
    return 0.0


@njit(cache=True)
def air_mass_flow(p, ca_in, ca_out, temperature):
    """Air mass flow [kg/s] into an air valve (negative: out) at absolute pressure p [Pa]
    in the pipe, for orifices (C A) [m²] and air at ``temperature`` [K] (Wylie & Streeter
    1993, ch. 3, the air-inlet valve: isentropic nozzle flow, choked beyond the ratio 0.528)."""
    rt = R_AIR * temperature
    if p < P_ATM:
        if p > 0.528 * P_ATM:
            r = p / P_ATM
            return ca_in * math.sqrt(7.0 * P_ATM * (P_ATM / rt) * (r**1.4286 - r**1.714))
        return ca_in * 0.686 * P_ATM / math.sqrt(rt)
    if p < P_ATM / 0.528:
        r = P_ATM / p
        return -ca_out * p * math.sqrt(7.0 / rt * max(r**1.4286 - r**1.714, 0.0))
    return -ca_out * 0.686 * p / math.sqrt(rt)


@njit(cache=True)
def _air_state(h, par, st, dt):
    """(mass [kg], volume [m³]) of an air valve's trapped air at the end of a step that
    ends at node head h [m]."""
    p = RHO_WATER * G * (h - par[2]) + P_ATM
    if p <= 1.0:
        p = 1.0
    mass = st[TAU] + dt * air_mass_flow(p, par[0], par[1], par[3])
    if mass <= 0.0:
        return 0.0, 0.0
    return mass, mass * R_AIR * par[3] / p


@njit(cache=True)
def _air_valve_flow(h, par, st, dt):
    mass, vol = _air_state(h, par, st, dt)
    if mass == 0.0 and st[LEVEL] == 0.0:
        return 0.0, 0.0  # shut: no air, not below atmospheric
    q = (st[LEVEL] - vol) / dt
    eps = 1e-6 * (1.0 + abs(h))
    _, vol2 = _air_state(h + eps, par, st, dt)
    return q, (vol - vol2) / (eps * dt)


# ---------------------------------------------------------------- frequency view
#
# Linearised about a steady state with no device flow, each device is a shunt admittance
# Y(ω) = q/h [m²/s] at its node (flow into the device per head oscillation):
#   tank / surge tank:  h = q/(jω A_s) + r q      ⇒ Y = 1 / (r + 1/(jω A_s))
#   air vessel:         h = q/(jω C_v) + r q,  C_v = 1/(1/A_v + n h_abs/∀)   (the vessel's
#                       head per water volume: its level and its gas, d(h_abs)/d∀ = -n h_abs/∀)
#   relief valve shut, one-way tank shut (H above its level): Y = 0.
# r is the linearised inlet loss 2 k |q0| (zero at rest).


def nodal_admittance(omega, kind: str, area: float = 0.0, gas_volume: float = 0.0,
                     gas_head_abs: float = 0.0, exponent: float = 1.2,
                     vessel_area: float = math.inf, resistance: float = 0.0,
                     is_open: bool = False, k_rv: float = 0.0, pressure: float = 0.0):
    """Small-signal admittance Y(ω) [m²/s] of a device at angular frequency ``omega``
    [rad/s] (array or scalar): flow into the device per unit head at its node.

    ``kind`` as in KINDS; ``area`` [m²] of a tank; ``gas_volume`` [m³], ``gas_head_abs``
    [m], ``exponent`` and ``vessel_area`` [m²] of an air vessel; ``resistance`` the
    linearised inlet loss [s/m²]; a relief valve only admits flow when ``is_open``
    (dq/dh = k_rv/(2 sqrt(p)) at pressure head ``pressure`` [m], opening 1)."""
    jw = 1j * np.asarray(omega, dtype=complex)  # a complex omega = s/j continues it off axis
    if kind in ("surge_tank", "one_way_tank"):
        if kind == "one_way_tank" and not is_open:
            return np.zeros_like(jw)
        return 1.0 / (resistance + 1.0 / (jw * area))
    if kind == "air_vessel":
        compliance = 1.0 / (1.0 / vessel_area + exponent * gas_head_abs / gas_volume)
        return 1.0 / (resistance + 1.0 / (jw * compliance))
    if kind == "air_valve":  # shut at a steady pressure above atmospheric
        return np.zeros_like(jw)
    if kind == "relief_valve":
        if not is_open or pressure <= 0.0:
            return np.zeros_like(jw)
        return np.full_like(jw, 0.5 * k_rv / math.sqrt(pressure))
    raise ValueError(f"unknown device kind {kind!r}; expected one of {', '.join(KINDS)}")


def admittance_of(kind: str, **params):
    """The device's admittance as a function of the complex frequency s [1/s], for
    ``frequency.NetworkAdmittance(..., shunts={node: admittance_of(...)})``; ``params`` as
    in :func:`nodal_admittance`."""
    nodal_admittance(1.0, kind, **params)  # fail now on a bad kind or parameter

    def admittance(s: complex) -> complex:
        return complex(nodal_admittance(s / 1j, kind, **params))

    return admittance


# ---------------------------------------------------------------- cards and parameters
#
# Card keys of each device model: key -> (type, minimum, maximum, required), the schema of
# hydronet.elements.valve_family.SCHEMA. Loss coefficients K refer to the velocity in the
# connection of diameter ``connection_diameter_m`` (h = K V²/2g).

_LOSSES = {"connection_diameter_m": (float, 1.0e-3, 10.0, False),
           "inflow_loss_coefficient": (float, 0.0, 1.0e4, False),
           "outflow_loss_coefficient": (float, 0.0, 1.0e4, False)}
CARD_KEYS = {
    "surge_tank": {"area_m2": (float, 1.0e-4, 1.0e5, True), **_LOSSES},
    "one_way_tank": {"area_m2": (float, 1.0e-4, 1.0e5, True),
                     "depth_m": (float, 0.01, 100.0, True), **_LOSSES},
    "air_vessel": {"volume_m3": (float, 1.0e-4, 1.0e4, True),
                   "gas_volume_m3": (float, 1.0e-5, 1.0e4, True),
                   "area_m2": (float, 1.0e-4, 1.0e3, True),
                   "polytropic_exponent": (float, 1.0, 1.4, True), **_LOSSES},
    "air_valve": {"inflow_diameter_m": (float, 1.0e-3, 1.0, True),
                  "outflow_diameter_m": (float, 1.0e-4, 1.0, True),
                  "discharge_coefficient": (float, 0.1, 1.0, True)},
    "relief_valve": {"set_pressure_m": (float, 0.0, 1.0e4, True),
                     "capacity_m3s": (float, 1.0e-6, 100.0, True),
                     "full_open_overpressure": (float, 0.01, 1.0, True),
                     "opening_time_s": (float, 0.0, 100.0, True),
                     "closing_time_s": (float, 0.0, 1000.0, True)},
}


def loss_resistance(coefficient: float, diameter: float | None) -> float:
    """k = K/(2 g A²) [s²/m⁵] of a loss coefficient at a connection of ``diameter`` [m]."""
    if not coefficient:
        return 0.0
    if diameter is None:
        raise ValueError("a loss coefficient needs the connection diameter")
    area = math.pi * diameter**2 / 4.0
    return coefficient / (2.0 * G * area * area)


def build(kind: str, params: dict, head: float, elevation: float, dt: float, where: str
          ) -> tuple[np.ndarray, np.ndarray]:
    """(par, st) of a device with card-style ``params`` at a node of steady head ``head``
    and elevation [m], at rest (no device flow). Raises ValueError naming ``where``."""
    st = np.zeros(N_STATE)
    diameter = params.get("connection_diameter_m")
    k_in = loss_resistance(params.get("inflow_loss_coefficient", 0.0), diameter)
    k_out = loss_resistance(params.get("outflow_loss_coefficient", 0.0), diameter)
    if kind == "surge_tank":
        st[LEVEL] = head
        return tank_params(params["area_m2"], k_in, k_out), st
    if kind == "one_way_tank":
        level = params["level_m"]
        if level >= head:
            raise ValueError(f"{where}: one-way tank level {level:.3f} m must lie below the "
                             f"steady head {head:.3f} m (it would feed the line at rest)")
        st[LEVEL] = level
        return tank_params(params["area_m2"], 0.0, k_out, level - params["depth_m"]), st
    if kind == "air_vessel":
        total, gas, area = params["volume_m3"], params["gas_volume_m3"], params["area_m2"]
        n = params["polytropic_exponent"]
        if gas >= total:
            raise ValueError(f"{where}: gas volume {gas} m³ must be below the vessel's "
                             f"{total} m³")
        bottom = params.get("bottom_m", elevation)
        h_abs = head - (bottom + (total - gas) / area) + H_ATM
        if h_abs <= 0.0:
            raise ValueError(f"{where}: the steady head {head:.3f} m cannot hold the vessel's "
                             f"water level; give more gas volume")
        st[LEVEL] = gas
        return air_vessel_params(h_abs * gas**n, n, area, bottom, total, k_in, k_out), st
    if kind == "air_valve":
        cd = params["discharge_coefficient"]
        ca_in = cd * math.pi * params["inflow_diameter_m"] ** 2 / 4.0
        ca_out = cd * math.pi * params["outflow_diameter_m"] ** 2 / 4.0
        if head - elevation < 0.0:
            raise ValueError(f"{where}: the steady pressure {head - elevation:.3f} m is "
                             f"below atmospheric; the air valve would be open at rest")
        return air_valve_params(ca_in, ca_out, elevation), st
    if kind == "relief_valve":
        p_set = params["set_pressure_m"]
        if head - elevation >= p_set:
            raise ValueError(f"{where}: the steady pressure {head - elevation:.3f} m is not "
                             f"below the relief valve's set pressure {p_set} m")
        p_full = p_set * (1.0 + params["full_open_overpressure"])
        k_rv = params["capacity_m3s"] / math.sqrt(p_full)
        return relief_params(k_rv, p_set, p_full, params["opening_time_s"],
                             params["closing_time_s"], elevation), st
    raise ValueError(f"{where}: unknown device kind {kind!r}; expected one of "
                     f"{', '.join(KINDS)}")
