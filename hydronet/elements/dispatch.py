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
def has_speed(kind):
    """Whether kind's speed ratio is an unknown of its cluster's Newton (elements.registry.
    SPEED); the others' speed equation is the identity α = α_old, left out of the solve."""
    return kind in (PUMP, TURBINE)


@njit(cache=True, inline="always")
def pre_step(t, devices):
    """Every device's own per-step update at time ``t`` [s] before the cluster solves
    (after its opening schedule): a check valve's disc travelling shut, a pump's trip, a
    turbine's load rejection (its generator breaker opens).

    The loop over the devices is here, not in the caller: a family (``devices``) passed
    to a compiled function is reference-counted field by field on every call (numba does
    not prune those counts in a function this size), so the engine hands it over once
    per step, not once per device."""
    devices_cstart = devices.cstart
    devices_ctime = devices.ctime
    devices_cvs = devices.cvs
    devices_k = devices.k
    devices_kfull = devices.kfull
    devices_koff = devices.koff
    devices_trip_t = devices.trip_t
    devices_tripped = devices.tripped
    devices_type = devices.type
    for d in range(devices_type.shape[0]):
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


# slots of a device's row in :func:`cluster_rows`' output: its flow equation f and its
# speed equation g with their derivatives (d/dH_u, d/dH_d, d/dQ, d/dα)
ROW_F, ROW_FU, ROW_FD, ROW_FQ, ROW_FA, ROW_G, ROW_GQ, ROW_GA, ROW_GU, ROW_GD = range(10)
N_ROW = 10


@njit(cache=True)
def cluster_rows(devs, nn, dt, x, given, out, devices):
    """Each device ``devs[j]``'s two equations in its cluster's Newton into ``out[j]``
    (slots ROW_*): its flow equation f and its speed equation g (a trivial α = α_old for
    all but pumps and turbines; only a turbine's speed depends on the heads) with their
    derivatives, at the cluster's unknowns ``x`` (its ``nn`` node heads [m], then the
    devices' flows [m³/s], then their speed ratios) and ``given`` (the head [m] each
    cluster node is held at, NaN: its continuity decides). Returns False if a device has
    no solution there (a valve held shut between two given heads that differ).

    The loop over the cluster's devices is here, once per Newton iteration, not in the
    caller once per device: see :func:`pre_step`."""
    devices_HR = devices.HR
    devices_QR = devices.QR
    devices_alpha = devices.alpha
    devices_alpha_set = devices.alpha_set
    devices_beta = devices.beta
    devices_chart = devices.chart
    devices_cv = devices.cv
    devices_cvs = devices.cvs
    devices_k = devices.k
    devices_kspeed = devices.kspeed
    devices_ld = devices.ld
    devices_lu = devices.lu
    devices_suter_wb = devices.suter_wb
    devices_suter_wh = devices.suter_wh
    devices_tab = devices.tab
    devices_tau = devices.tau
    devices_tripped = devices.tripped
    devices_type = devices.type
    devices_inert = devices.inert
    devices_q_prev = devices.q_prev
    devices_q_prev2 = devices.q_prev2
    nd = devs.shape[0]
    for j in range(nd):
        d = devs[j]
        q = x[nn + j]
        alpha = x[nn + nd + j]
        hu = x[devices_lu[d]]
        hd = x[devices_ld[d]]
        closed = devices_cv[d] == 1 and devices_cvs[d] == 0
        gu = 0.0
        gd = 0.0
        if devices_type[d] == RIGID:  # a lumped pipe: k its friction, inert its inertance
            f, fu, fd, fq = rigid_column.flow_row(q, devices_q_prev[d], devices_q_prev2[d],
                                                  hu, hd, devices_k[d], devices_inert[d], dt)
            fa = 0.0
            g = alpha - devices_alpha[d]
            gq = 0.0
            ga = 1.0
        elif devices_type[d] == TURBINE:
            f, fu, fd, fq, fa, g, gq, ga, gu, gd = turbine.rows(
                q, alpha, hu, hd, devices_tau[d], devices_tripped[d] == 1,
                devices_alpha[d], devices_beta[d], devices_alpha_set[d], devices_QR[d],
                devices_HR[d], devices_kspeed[d], devices_chart, devices_tab[d], dt)
        elif devices_type[d] == PUMP:
            f, fu, fd, fq, fa, g, gq, ga = pump.rows(
                q, alpha, hu, hd, closed, devices_tripped[d] == 1, devices_alpha[d],
                devices_beta[d], devices_alpha_set[d], devices_QR[d], devices_HR[d],
                devices_kspeed[d], devices_suter_wh, devices_suter_wb, devices_tab[d], dt)
        else:  # valves, check valves and pilot valves: an orifice of their step's resistance
            ok, f, fu, fd, fq = valve.flow_row(devices_k[d], q, hu, hd,
                                               given[devices_lu[d]], given[devices_ld[d]],
                                               closed)
            if not ok:
                return False
            fa = 0.0
            g = alpha - devices_alpha[d]
            gq = 0.0
            ga = 1.0
        out[j, ROW_F] = f
        out[j, ROW_FU] = fu
        out[j, ROW_FD] = fd
        out[j, ROW_FQ] = fq
        out[j, ROW_FA] = fa
        out[j, ROW_G] = g
        out[j, ROW_GQ] = gq
        out[j, ROW_GA] = ga
        out[j, ROW_GU] = gu
        out[j, ROW_GD] = gd
    return True


@njit(cache=True, inline="always")
def rigid_rows(devs, nn, dt, x, out, lu, ld, k, inert, q_prev, q_prev2):
    """:func:`cluster_rows` of a cluster whose devices ``devs`` are all rigid columns (a
    lumped pipe's sections, ``rigid_column.flow_row``), from the arrays of the Devices
    fields they need (``lu``, ``ld`` the local end nodes, ``k`` the friction, ``inert`` the
    inertance, ``q_prev``, ``q_prev2`` the flows at the step's start and a step earlier)
    instead of the whole family (its every field is reference-counted on each call:
    :func:`pre_step`). The speed row is the identity α = α_old, zero at the start."""
    nd = devs.shape[0]
    for j in range(nd):
        d = devs[j]
        f, fu, fd, fq = rigid_column.flow_row(x[nn + j], q_prev[d], q_prev2[d],
                                              x[lu[d]], x[ld[d]], k[d], inert[d], dt)
        out[j, ROW_F] = f
        out[j, ROW_FU] = fu
        out[j, ROW_FD] = fd
        out[j, ROW_FQ] = fq
        out[j, ROW_FA] = 0.0
        out[j, ROW_G] = 0.0
        out[j, ROW_GQ] = 0.0
        out[j, ROW_GA] = 1.0
        out[j, ROW_GU] = 0.0
        out[j, ROW_GD] = 0.0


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
def commit(devices, heads):
    """Every device's state after the step (``heads``: the engine nodes' heads [m]): a
    tripped pump's torque at its new speed, a turbine's at its new speed and head (the
    loop here for the reason :func:`pre_step` gives), a rigid column's flow as the
    next step's start."""
    devices_Q = devices.Q
    devices_QR = devices.QR
    devices_alpha = devices.alpha
    devices_beta = devices.beta
    devices_suter_wb = devices.suter_wb
    devices_tab = devices.tab
    devices_tripped = devices.tripped
    devices_type = devices.type
    devices_nu = devices.nu
    devices_nd = devices.nd
    devices_tau = devices.tau
    devices_HR = devices.HR
    devices_chart = devices.chart
    devices_q_prev = devices.q_prev
    devices_q_prev2 = devices.q_prev2
    for d in range(devices_type.shape[0]):
        if devices_type[d] == PUMP and devices_tripped[d] == 1:
            devices_beta[d] = pump.pump_torque(devices_alpha[d],
                                               devices_Q[d] / devices_QR[d],
                                               devices_suter_wb, devices_tab[d])[0]
        elif devices_type[d] == RIGID:
            devices_q_prev2[d] = devices_q_prev[d]
            devices_q_prev[d] = devices_Q[d]
        elif devices_type[d] == TURBINE:
            devices_beta[d] = turbine.torque(devices_alpha[d], heads[devices_nu[d]],
                                             heads[devices_nd[d]], devices_tau[d],
                                             devices_HR[d], devices_chart, devices_tab[d])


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
