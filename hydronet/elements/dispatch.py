"""The one compiled place that branches over every element kind.

``transient.kernels`` (topology and integration) calls these with a kind code from
``elements.registry`` and the engine's tables (``transient.state``: ``devices`` a
``Devices`` tuple, ``par``/``st`` a surge device's rows); each branch calls the kind's own
module. Adding a kind: its module, its line in ``registry``, its branch here.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hydronet.elements import (
    air_valve,
    air_vessel,
    pump,
    relief_valve,
    rigid_column,
    surge_anticipator,
    surge_tank,
    turbine,
    valve,
)
from hydronet.elements.registry import (
    AIR_VALVE,
    AIR_VESSEL,
    CHECK,
    ONE_WAY_TANK,
    PILOT,
    PUMP,
    RELIEF_VALVE,
    RIGID,
    SURGE_ANTICIPATOR,
    SURGE_TANK,
    TURBINE,
)

# ---------------------------------------------------------------- two-port devices


@njit(cache=True, inline="always")
def is_shut(d, devices):
    """True if device ``d`` passes no flow now: a shut check valve (a pump's included) or
    an infinite resistance (a shut valve, a shut pilot valve's main port, a turbine's shut
    wicket gate)."""
    devices_cv = devices.cv
    devices_cvs = devices.cvs
    devices_k = devices.k
    devices_type = devices.type
    return (devices_cv[d] == 1 and devices_cvs[d] == 0) or (
        devices_type[d] != PUMP and devices_k[d] == np.inf)


@njit(cache=True, inline="always")
def is_dynamic(kind):
    """Whether kind has internal state advanced inside the step (elements.registry.DYNAMIC)."""
    return kind == PILOT


@njit(cache=True, inline="always")
def pre_step(d, t, devices):
    """Device ``d``'s own per-step update at time ``t`` [s] before the cluster solve
    (after its opening schedule): a check valve's disc travelling shut, a pump's trip, a
    turbine's load rejection (its generator breaker opens)."""
    devices_cstart = devices.cstart
    devices_ctime = devices.ctime
    devices_cvs = devices.cvs
    devices_k = devices.k
    devices_kfull = devices.kfull
    devices_koff = devices.koff
    devices_trip_t = devices.trip_t
    devices_tripped = devices.tripped
    devices_type = devices.type
    kind = devices_type[d]
    if kind == CHECK and devices_cstart[d] < np.inf:  # a disc travelling shut
        tau = 1.0 - (t - devices_cstart[d]) / devices_ctime[d]
        if tau <= 0.0:
            devices_cvs[d] = 0
            devices_cstart[d] = np.inf
            devices_k[d] = valve.resistance(1.0, devices_kfull[d], devices_koff[d])
        else:
            devices_k[d] = valve.resistance(tau, devices_kfull[d], devices_koff[d])
    elif kind in (PUMP, TURBINE) and devices_tripped[d] == 0 and \
            t >= devices_trip_t[d]:
        devices_tripped[d] = 1


@njit(cache=True, inline="always")
def rows(d, dt, q, alpha, hu_now, hd_now, hu_given, hd_given, devices):
    """Device ``d``'s two equations in the cluster Newton at flow ``q`` [m³/s] and speed
    ratio ``alpha``: (ok, f, df/dH_u, df/dH_d, df/dQ, df/dα, g, dg/dQ, dg/dα, dg/dH_u,
    dg/dH_d) of its flow equation f and its speed equation g (a trivial α = α_old for all
    but pumps and turbines; only a turbine's speed depends on the heads).
    ``hu_given``/``hd_given``: the heads its nodes are held at (NaN: continuity decides)."""
    devices_HR = devices.HR
    devices_QR = devices.QR
    devices_alpha = devices.alpha
    devices_alpha_set = devices.alpha_set
    devices_beta = devices.beta
    devices_cv = devices.cv
    devices_cvs = devices.cvs
    devices_k = devices.k
    devices_kspeed = devices.kspeed
    devices_suter_wb = devices.suter_wb
    devices_suter_wh = devices.suter_wh
    devices_tab = devices.tab
    devices_tau = devices.tau
    devices_chart = devices.chart
    devices_tripped = devices.tripped
    devices_type = devices.type
    closed = devices_cv[d] == 1 and devices_cvs[d] == 0
    if devices_type[d] == RIGID:  # a lumped pipe: k its friction, inert its inertance
        f, fu, fd, fq = rigid_column.flow_row(q, devices.q_prev[d], devices.q_prev2[d],
                                              hu_now, hd_now, devices_k[d],
                                              devices.inert[d], dt)
        return True, f, fu, fd, fq, 0.0, alpha - devices_alpha[d], 0.0, 1.0, 0.0, 0.0
    if devices_type[d] == TURBINE:
        f, fu, fd, fq, fa, g, gq, ga, gu, gd = turbine.rows(
            q, alpha, hu_now, hd_now, devices_tau[d], devices_tripped[d] == 1,
            devices_alpha[d], devices_beta[d], devices_alpha_set[d], devices_QR[d],
            devices_HR[d], devices_kspeed[d], devices_chart, devices_tab[d], dt)
        return True, f, fu, fd, fq, fa, g, gq, ga, gu, gd
    if devices_type[d] == PUMP:
        f, fu, fd, fq, fa, g, gq, ga = pump.rows(
            q, alpha, hu_now, hd_now, closed, devices_tripped[d] == 1, devices_alpha[d],
            devices_beta[d], devices_alpha_set[d], devices_QR[d], devices_HR[d],
            devices_kspeed[d], devices_suter_wh, devices_suter_wb, devices_tab[d], dt)
        return True, f, fu, fd, fq, fa, g, gq, ga, 0.0, 0.0
    # valves, check valves and pilot valves (an orifice of the resistance of their step)
    ok, f, fu, fd, fq = valve.flow_row(devices_k[d], q, hu_now, hd_now, hu_given, hd_given,
                                       closed)
    return ok, f, fu, fd, fq, 0.0, alpha - devices_alpha[d], 0.0, 1.0, 0.0, 0.0


@njit(cache=True, inline="always")
def reopen_drive(d, alpha, devices):
    """Head [m] a shut check valve of device ``d`` sees beyond the node heads' difference:
    a pump's shut-off head at speed ratio ``alpha``; 0 for a check valve."""
    devices_HR = devices.HR
    devices_suter_wh = devices.suter_wh
    devices_tab = devices.tab
    devices_type = devices.type
    if devices_type[d] == PUMP:
        return pump.pump_head(alpha, 0.0, devices_HR[d], devices_suter_wh, devices_tab[d])[0]
    return 0.0


@njit(cache=True, inline="always")
def reopen(d, devices):
    """Device ``d``'s check valve reopens: a check valve's disc is fully open again."""
    devices_cvs = devices.cvs
    devices_k = devices.k
    devices_kfull = devices.kfull
    devices_koff = devices.koff
    devices_type = devices.type
    devices_cvs[d] = 1
    if devices_type[d] == CHECK:
        devices_k[d] = valve.resistance(1.0, devices_kfull[d], devices_koff[d])


@njit(cache=True, inline="always")
def commit(d, devices, heads):
    """Device ``d``'s state after the step (``heads``: the engine nodes' heads [m]): a
    tripped pump's torque at its new speed, a turbine's at its new speed and head, a
    rigid column's flow as the next step's start."""
    devices_Q = devices.Q
    devices_QR = devices.QR
    devices_alpha = devices.alpha
    devices_beta = devices.beta
    devices_suter_wb = devices.suter_wb
    devices_tab = devices.tab
    devices_tripped = devices.tripped
    devices_type = devices.type
    if devices_type[d] == PUMP and devices_tripped[d] == 1:
        devices_beta[d] = pump.pump_torque(devices_alpha[d], devices_Q[d] / devices_QR[d],
                                           devices_suter_wb, devices_tab[d])[0]
    elif devices_type[d] == RIGID:
        devices.q_prev2[d] = devices.q_prev[d]
        devices.q_prev[d] = devices_Q[d]
    elif devices_type[d] == TURBINE:
        devices_beta[d] = turbine.torque(devices_alpha[d], heads[devices.nu[d]],
                                         heads[devices.nd[d]], devices.tau[d],
                                         devices.HR[d], devices.chart, devices.tab[d])


# ---------------------------------------------------------------- surge devices at nodes


@njit(cache=True)
def surge_flow(kind, h, par, st, dt):
    """(q, dq/dH) [m³/s, m²/s]: flow into the device at node head ``h`` [m] this step."""
    if kind == SURGE_TANK:
        return surge_tank.flow(h, par, st, dt, False)
    if kind == ONE_WAY_TANK:
        return surge_tank.flow(h, par, st, dt, True)
    if kind == AIR_VESSEL:
        return air_vessel.flow(h, par, st, dt)
    if kind == AIR_VALVE:
        return air_valve.flow(h, par, st, dt)
    if kind == RELIEF_VALVE:
        return relief_valve.flow(h, par, st, dt)
    if kind == SURGE_ANTICIPATOR:
        return surge_anticipator.flow(h, par, st, dt)
    return np.nan, np.nan


@njit(cache=True)
def surge_commit(kind, h, par, st, dt):
    """Advance the device's state over the step that ended at node head ``h`` [m]."""
    if kind == SURGE_TANK:
        surge_tank.commit(h, par, st, dt, False)
    elif kind == ONE_WAY_TANK:
        surge_tank.commit(h, par, st, dt, True)
    elif kind == AIR_VESSEL:
        air_vessel.commit(h, par, st, dt)
    elif kind == AIR_VALVE:
        air_valve.commit(h, par, st, dt)
    elif kind == RELIEF_VALVE:
        relief_valve.commit(h, par, st, dt)
    elif kind == SURGE_ANTICIPATOR:
        surge_anticipator.commit(h, par, st, dt)


@njit(cache=True)
def surge_record(kind, par, st):
    """The device's three recorded quantities (its module's QUANTITIES)."""
    if kind in (SURGE_TANK, ONE_WAY_TANK):
        return surge_tank.record(par, st)
    if kind == AIR_VESSEL:
        return air_vessel.record(par, st)
    if kind == AIR_VALVE:
        return air_valve.record(par, st)
    if kind == RELIEF_VALVE:
        return relief_valve.record(par, st)
    if kind == SURGE_ANTICIPATOR:
        return surge_anticipator.record(par, st)
    return np.nan, np.nan, np.nan
