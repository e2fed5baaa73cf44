"""Pilot-operated control valves with the full dynamic model of the source paper (§2.3).

hydronet's consistent reading of the paper's model (its eq. 14-31 mix up chambers and
signs; each decision below is also written in the card ``pilot-fcv-dn50``):

Flow paths (P1 inlet, P2 outlet, gauge pressures [Pa]):

* main port, P1 -> Pm: area A_m(x), coefficient Cd1 (see "Port-area laws" below);
* ``pilot_fcv`` only: the measuring orifice ("throttling element"), Pm -> P2, area A_t;
  the flow through it is fixed by Pm - P2, which the pilot holds: that is flow control.
  ``pilot_prv`` has no orifice: Pm = P2, and the pilot holds the outlet pressure;
* feed restriction, P1 -> P3 (control chamber above the main diaphragm), diameter d_r;
* pilot port, P3 -> P2: area A_p(o) at the pilot opening o = y_max - y, coefficient Cd2;
* sensing line, the pressure pipe (d = 10 mm), Pm -> P4 (pilot diaphragm chamber).

Port-area laws (the paper's eq. 17 and 27 imply full curtains, π·D·x and π·d0·y; the card
may say what the ports really are):

* main port: the curtain A_m = min(π·D_seat·x, π·D_seat²/4) (default); with
  ``main_port_width_m`` = w a cage or sleeve window, A_m = min(w·x, π·D_seat·x,
  π·D_seat²/4); with the table ``[main_port_area]`` (``opening_m``, ``area_m2``, from
  x = 0 with area 0) the area interpolated linearly in it (held beyond its last point);
* pilot port: the curtain A_p = min(π·d0·o, π·d0²/4) (default); with
  ``pilot_port_gain_m2_per_m`` = g a V-port or needle, A_p = min(g·o, π·d0²/4); with the
  table ``[pilot_port_area]`` (``opening_m``, ``area_m2``) interpolated in it.

A window at least as wide as the curtain (w >= π·D_seat) or a gain g >= π·d0 is the
curtain itself, so a card can be put back on the paper's laws by overrides alone.

Main moving assembly, opening x in [0, x_max] (paper eq. 14-23):

    m1·ẍ = (P1 - Pm)·A1 + (Pm - P3)·A2 - K1·(x0 + x) - k_m1·x - B1·ẋ
           - k_jet·Cd1·A_m(x)·(P1 - Pm) - F_fric(ẋ) - m1·g

with A2 from eq. 15, the flow force of eq. 17 written as the momentum flux of the jet
(k_jet = 2·Cv·cos 69°, Merritt 1967), the O-ring friction of eq. 20 and the smoothed
Stribeck friction of eq. 22 (with atan(ẋ/ε), not the paper's atan(ε/ẋ)) together in
F_fric, and the diaphragm rebound F_m = k_m1·x.

Pilot assembly, closing travel y in [0, y_max] from fully open (eq. 24-30): the spring
holds the pilot open, the sensed pressure on the pilot diaphragm (area A4, eq. 25) closes
it, the control-chamber pressure on the pilot seat (area A3) opens it:

    m2·ÿ = (P4 - P_ref)·A4 - (P3 - P2)·A3 - K2·(y0 + y) - k_m2·y - B2·ẏ

with P_ref = P2 for ``pilot_fcv`` (the diaphragm sees the orifice's drop Pm - P2) and
P_ref = 0 for ``pilot_prv`` (its bonnet vents to atmosphere: it senses the outlet gauge
pressure, and its spring preload sets the outlet pressure held, K2·y0/A4 roughly).

Chambers, water compressibility (eq. 31), with volumes changed by the diaphragms:

    V3/E·dP3/dt = Q_feed - Q_pilot + A2·ẋ,    V3 = V3_0 - A2·x
    V4/E·dP4/dt = Q_sense - A4·ẏ,             V4 = V4_0 + A4·y

The state (x, ẋ, y, ẏ, P3, P4) is stiff (E/V is ~1e13 Pa/m³): it is integrated by backward
Euler with Newton's method on sub-steps of at most ``SUBSTEP`` inside each network step,
the stops are hard (position clamped, velocity zeroed). The network sees the valve as an
orifice of resistance k(x) for its main flow plus the side flows Q_feed (drawn at the
inlet) and Q_pilot (delivered at the outlet), averaged over the sub-steps, so water is
conserved exactly between the network and the control chamber. The transient advances the
valve at the heads of the step's end (it iterates valve and network within the step:
``transient.kernels.recouple_dynamic``). Left out: the sensing line's flow into the pilot
chamber and the water the main diaphragm displaces below it are not drawn from the network
(both nothing at rest; A4·ẏ and A2·ẋ reach a few per cent of the main flow only while the
pilot or the main valve strokes fast).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydronet.errors import InputError
from hydronet.units import RHO_WATER, G

SUBSTEP = 1.0e-4  # s: largest internal step
PRESSURE_SMOOTHING = 100.0  # Pa: orifice laws are regularised below this pressure drop
NEWTON_TOL = 1.0e-10
CONTACT_STIFFNESS = 1.0e8  # 1/s²: a stop's stiffness per kg of moving mass (ω ≈ 1e4 rad/s)

# parameter vector layout (all SI)
(MODEL, A1, A2, D_SEAT, X_MAX, X0, K1, M1, B1, F_ORING, F_COULOMB, F_STATIC, V_STRIBECK,
 STRIBECK_EXP, F_VISCOUS, V_SMOOTH, K_M1, CD1, K_JET, A_T, CD_T, D_R, CD_R, A3, D0,
 Y_MAX, Y0, K2, M2, B2, K_M2, CD2, A4, D_SENSE, CD_SENSE, V3_0, V4_0, BULK, RHO,
 MAIN_WIDTH, PILOT_GAIN, MAIN_TABLE_N, PILOT_TABLE_N, MAIN_TABLE) = range(44)
# a port-area table: TABLE_POINTS openings [m] then TABLE_POINTS areas [m²]
TABLE_POINTS = 16
PILOT_TABLE = MAIN_TABLE + 2 * TABLE_POINTS
N_PARAMS = PILOT_TABLE + 2 * TABLE_POINTS
FCV, PRV = 0, 1
X, V, Y, W, P3, P4 = range(6)
N_STATE = 6
# what a run records of each valve (Results.pilot columns): its state slots in order, then
# its two side flows: opening [m], opening_speed [m/s], pilot_travel [m] (closing travel
# from fully open), pilot_speed [m/s], control_pressure, pilot_chamber_pressure [Pa gauge],
# feed_flow, pilot_flow [m³/s]
QUANTITIES = ("opening", "opening_speed", "pilot_travel", "pilot_speed", "control_pressure",
              "pilot_chamber_pressure", "feed_flow", "pilot_flow")


@njit(cache=True)
def _flow(c, dp, rho):
    """Orifice flow c·sqrt(2·|dp|/ρ)·sign(dp) [m³/s], smoothed for |dp| below a few Pa."""
    return c * math.sqrt(2.0 / rho) * dp / math.sqrt(abs(dp) + PRESSURE_SMOOTHING)


@njit(cache=True)
def _tabulated(opening, par, start, n):
    """Area [m²] at ``opening`` [m], linear in the table at par[start:] of n points (held
    beyond its last point)."""
    areas = start + TABLE_POINTS
    if opening >= par[start + n - 1]:
        return par[areas + n - 1]
    for i in range(1, n):
        if opening < par[start + i]:
            w = (opening - par[start + i - 1]) / (par[start + i] - par[start + i - 1])
            return par[areas + i - 1] + w * (par[areas + i] - par[areas + i - 1])
    return par[areas + n - 1]


@njit(cache=True)
def main_area(x, par):
    """Flow area of the main port [m²] at opening x [m]: curtain, window or table (see the
    module's port-area laws)."""
    if x <= 0.0:
        return 0.0
    if par[MAIN_TABLE_N] > 0.0:
        return _tabulated(x, par, MAIN_TABLE, int(par[MAIN_TABLE_N]))
    curtain = min(math.pi * par[D_SEAT] * x, math.pi * par[D_SEAT] ** 2 / 4.0)
    if par[MAIN_WIDTH] > 0.0:
        return min(par[MAIN_WIDTH] * x, curtain)
    return curtain


@njit(cache=True)
def pilot_area(y, par):
    """Flow area of the pilot port [m²] at closing travel y [m] (opening y_max - y):
    curtain, V-port/needle or table (see the module's port-area laws)."""
    opening = par[Y_MAX] - y
    if opening <= 0.0:
        return 0.0
    if par[PILOT_TABLE_N] > 0.0:
        return _tabulated(opening, par, PILOT_TABLE, int(par[PILOT_TABLE_N]))
    if par[PILOT_GAIN] > 0.0:
        return min(par[PILOT_GAIN] * opening, par[A3])
    return min(math.pi * par[D0] * opening, par[A3])


@njit(cache=True)
def main_flow(x, p1, p2, par):
    """Main flow Q1 [m³/s] and the pressure Pm [Pa] between main port and orifice."""
    c_m = par[CD1] * main_area(x, par)
    if c_m <= 0.0:
        return 0.0, p2
    if par[MODEL] == PRV:
        return _flow(c_m, p1 - p2, par[RHO]), p2
    c_t = par[CD_T] * par[A_T]
    c = 1.0 / math.sqrt(1.0 / c_m**2 + 1.0 / c_t**2)
    q = _flow(c, p1 - p2, par[RHO])
    pm = p2 + 0.5 * par[RHO] * q * abs(q) / c_t**2
    return q, pm


@njit(cache=True)
def side_flows(z, p1, p2, par):
    """(Q_feed into the control chamber, Q_pilot out of it) [m³/s]."""
    c_r = par[CD_R] * math.pi * par[D_R] ** 2 / 4.0
    q_feed = _flow(c_r, p1 - z[P3], par[RHO])
    q_pilot = _flow(par[CD2] * pilot_area(z[Y], par), z[P3] - p2, par[RHO])
    return q_feed, q_pilot


@njit(cache=True)
def friction(v, par):
    """O-ring (eq. 20) plus smoothed Stribeck (eq. 22) friction force [N] at speed v."""
    stribeck = par[F_COULOMB] + (par[F_STATIC] - par[F_COULOMB]) * math.exp(
        -(abs(v) / par[V_STRIBECK]) ** par[STRIBECK_EXP])
    return (par[F_ORING] + stribeck) * (2.0 / math.pi) * math.atan(v / par[V_SMOOTH]) \
        + par[F_VISCOUS] * v


@njit(cache=True)
def _contact(pos, vel, upper, k):
    """Force [N] of a stop at 0 and at ``upper``: a stiff, critically damped contact of
    stiffness k [N/m] (smooth for Newton; the position is clamped after each step)."""
    c = 2.0 * math.sqrt(k * k / CONTACT_STIFFNESS)
    if pos < 0.0:
        return -k * pos - c * min(vel, 0.0)
    if pos > upper:
        return -k * (pos - upper) - c * max(vel, 0.0)
    return 0.0


@njit(cache=True)
def rhs(z, p1, p2, par, out):
    """Time derivative of the state z = (x, ẋ, y, ẏ, P3, P4) at port pressures p1, p2."""
    x, v, y, w, p3, p4 = z[X], z[V], z[Y], z[W], z[P3], z[P4]
    q1, pm = main_flow(x, p1, p2, par)
    am = main_area(x, par)
    force = (p1 - pm) * par[A1] + (pm - p3) * par[A2] - par[K1] * (par[X0] + x) \
        - par[K_M1] * x - par[B1] * v - par[K_JET] * par[CD1] * am * (p1 - pm) \
        - friction(v, par) - par[M1] * G
    force += _contact(x, v, par[X_MAX], CONTACT_STIFFNESS * par[M1])
    # the pilot diaphragm's far side: the orifice outlet (FCV: it senses the orifice's
    # drop) or the atmosphere through the bonnet vent (PRV: it senses the outlet pressure)
    reference = p2 if par[MODEL] == FCV else 0.0
    pilot_force = (p4 - reference) * par[A4] - (p3 - p2) * par[A3] - par[K2] * (par[Y0] + y) \
        - par[K_M2] * y - par[B2] * w + _contact(y, w, par[Y_MAX], CONTACT_STIFFNESS * par[M2])
    q_feed, q_pilot = side_flows(z, p1, p2, par)
    c_s = par[CD_SENSE] * math.pi * par[D_SENSE] ** 2 / 4.0
    q_sense = _flow(c_s, pm - p4, par[RHO])
    v3 = max(par[V3_0] - par[A2] * x, 0.05 * par[V3_0])
    v4 = par[V4_0] + par[A4] * y
    out[X] = v
    out[V] = force / par[M1]
    out[Y] = w
    out[W] = pilot_force / par[M2]
    out[P3] = par[BULK] / v3 * (q_feed - q_pilot + par[A2] * v)
    out[P4] = par[BULK] / v4 * (q_sense - par[A4] * w)
    return q1


@njit(cache=True)
def _stops(z, par):
    """Hard stops: clamp the positions, stop the motion into a stop."""
    if z[X] <= 0.0:
        z[X] = 0.0
        z[V] = max(z[V], 0.0)
    elif z[X] >= par[X_MAX]:
        z[X] = par[X_MAX]
        z[V] = min(z[V], 0.0)
    if z[Y] <= 0.0:
        z[Y] = 0.0
        z[W] = max(z[W], 0.0)
    elif z[Y] >= par[Y_MAX]:
        z[Y] = par[Y_MAX]
        z[W] = min(z[W], 0.0)


@njit(cache=True)
def backward_euler(z, p1, p2, par, h):
    """One backward-Euler step of length h [s] in place; returns False if Newton failed."""
    n = N_STATE
    z0 = z.copy()
    f = np.empty(n)
    f2 = np.empty(n)
    jac = np.empty((n, n))
    g = np.empty(n)
    scale = np.array([1e-3, 1e-1, 1e-3, 1e-1, 1e5, 1e5])
    for _ in range(30):
        rhs(z, p1, p2, par, f)
        for i in range(n):
            g[i] = z[i] - z0[i] - h * f[i]
        for j in range(n):
            step = 1e-7 * max(abs(z[j]), scale[j])
            keep = z[j]
            z[j] = keep + step
            rhs(z, p1, p2, par, f2)
            z[j] = keep
            for i in range(n):
                jac[i, j] = (1.0 if i == j else 0.0) - h * (f2[i] - f[i]) / step
        dz = np.linalg.solve(jac, -g)
        done = True
        for i in range(n):
            z[i] += dz[i]
            if abs(dz[i]) > NEWTON_TOL * max(abs(z[i]), scale[i]):
                done = False
        if done:
            _stops(z, par)
            return True
    _stops(z, par)
    return False


@njit(cache=True)
def advance(z, p1, p2, par, dt):
    """Advance the valve's state over a network step dt [s] at port pressures p1, p2 [Pa].

    Returns (main-path resistance k [s²/m⁵] in head units, mean feed flow, mean pilot
    flow [m³/s], ok)."""
    n_sub = max(1, int(math.ceil(dt / SUBSTEP - 1e-9)))
    h = dt / n_sub
    q_feed_sum = 0.0
    q_pilot_sum = 0.0
    ok = True
    for _ in range(n_sub):
        if not backward_euler(z, p1, p2, par, h):
            ok = False
        q_feed, q_pilot = side_flows(z, p1, p2, par)
        q_feed_sum += q_feed
        q_pilot_sum += q_pilot
    return resistance(z[X], par), q_feed_sum / n_sub, q_pilot_sum / n_sub, ok


POCKET_FLOW = 1.0e-12  # m³/s; side flow into a pocket of no volume taken as none
POCKET_ITERATIONS = 30


@njit(cache=True)
def advance_at_pockets(z, p1, p2, par, dt, at_in, at_out, z_save):
    """Advance a shut pilot valve whose inlet (``at_in``) and/or outlet (``at_out``) is a
    pocket of no volume: the pocket's pressure [Pa] is the one at which the side flow
    through that port vanishes over the step (the pocket joins the control chamber),
    found by secant steps from the last pressure. Returns (k, q_feed, q_pilot, p1, p2)."""
    for c in range(z.shape[0]):
        z_save[c] = z[c]
    scale = math.sqrt(2.0 / par[RHO]) / math.sqrt(PRESSURE_SMOOTHING)
    slope = 0.0  # largest d(residual)/dp [m³/s per Pa], at a vanishing pressure drop
    if at_in:
        slope += par[CD_R] * math.pi * par[D_R] ** 2 / 4.0 * scale
    if at_out:
        slope += par[CD2] * pilot_area(z[Y], par) * scale
    p = p1 if at_in else p2
    p_old = p
    r_old = 0.0
    k = np.inf
    q_feed = 0.0
    q_pilot = 0.0
    for it in range(POCKET_ITERATIONS):
        for c in range(z.shape[0]):
            z[c] = z_save[c]
        if at_in:
            p1 = p
        if at_out:
            p2 = p
        k, q_feed, q_pilot, _ = advance(z, p1, p2, par, dt)
        r = (q_feed if at_in else 0.0) - (q_pilot if at_out else 0.0)  # into the valve
        if abs(r) <= POCKET_FLOW or slope == 0.0:
            break
        secant = it > 0 and r != r_old
        step = -r * (p - p_old) / (r - r_old) if secant else -r / slope
        p_old = p
        r_old = r
        p = p + step
    return k, q_feed, q_pilot, p1, p2


@njit(cache=True)
def resistance(x, par):
    """Head-loss resistance k [s²/m⁵] of the main path (H_u - H_d = k·Q|Q|); inf if shut."""
    c_m = par[CD1] * main_area(x, par)
    if c_m <= 0.0:
        return np.inf
    total = 1.0 / c_m**2
    if par[MODEL] == FCV:
        total += 1.0 / (par[CD_T] * par[A_T]) ** 2
    return total / (2.0 * G)


@njit(cache=True)
def march(z, p1, p2, par, h, n):
    """n backward-Euler steps of length h at fixed port pressures (in place)."""
    for _ in range(n):
        backward_euler(z, p1, p2, par, h)


REST_STEP = 1.0e-3  # s: the settling march's step
REST_CHUNK = 250  # steps of the settling march between checks for rest
REST_SPEED = 1.0e-6  # m/s: both assemblies slower than this may be at rest
REST_NEAR = 1.0e-3  # the rest point within this fraction of either stroke of the state
REST_TOL = 1.0e-12  # relative Newton step at which a rest point is converged
REST_SCALE = np.array([1e-3, 1e-3, 1e5, 1e5])  # m, m, Pa, Pa: floors of the step test


@njit(cache=True)
def _static(u, z, p1, p2, par, fix_x, fix_y, out, g):
    """Residuals of the static equations at u = (x, y, P3, P4), velocities zero: the two
    force balances (or the position held, for an assembly on a stop) [m/s²] and the two
    chambers' pressure rates [GPa/s]; z gives the held positions."""
    s = z.copy()
    s[X], s[Y], s[P3], s[P4] = u[0], u[1], u[2], u[3]
    s[V] = 0.0
    s[W] = 0.0
    rhs(s, p1, p2, par, out)
    g[0] = u[0] - z[X] if fix_x else out[V]
    g[1] = u[1] - z[Y] if fix_y else out[W]
    g[2] = out[P3] * 1e-9
    g[3] = out[P4] * 1e-9


@njit(cache=True)
def _rest_newton(z, p1, p2, par, fix_x, fix_y):
    """Newton on the static equations from z in place, the positions fix_x / fix_y held at
    z's. Returns 1 when converged, 2 (3) when a free main (pilot) position left its stroke
    (z then holds the iterate with it put on that stop), 0 when Newton failed."""
    u = np.array([z[X], z[Y], z[P3], z[P4]])
    out = np.empty(N_STATE)
    g = np.empty(4)
    g2 = np.empty(4)
    jac = np.empty((4, 4))
    limit = np.array([0.25 * par[X_MAX], 0.25 * par[Y_MAX], 1e300, 1e300])
    for _ in range(60):
        _static(u, z, p1, p2, par, fix_x, fix_y, out, g)
        for j in range(4):
            step = 1e-7 * max(abs(u[j]), REST_SCALE[j])
            keep = u[j]
            u[j] = keep + step
            _static(u, z, p1, p2, par, fix_x, fix_y, out, g2)
            u[j] = keep
            for i in range(4):
                jac[i, j] = (g2[i] - g[i]) / step
        du = np.linalg.solve(jac, -g)
        converged = True
        for i in range(4):
            if not abs(du[i]) <= REST_TOL * max(abs(u[i]), REST_SCALE[i]):
                converged = False
        if converged:
            u += du
            z[X], z[Y], z[P3], z[P4] = u[0], u[1], u[2], u[3]
            z[V] = 0.0
            z[W] = 0.0
            return 1
        # the orifice laws grow as the root of the drop: a full Newton step overshoots a
        # chamber pressure far from its rest and oscillates about it; halve the step until
        # the squared residual falls by at least a quarter of the step's share (Armijo)
        shrink = 1.0
        for i in range(4):
            if abs(du[i]) > limit[i]:
                shrink = min(shrink, limit[i] / abs(du[i]))
        norm = np.sum(g * g)
        trial = u.copy()
        for _ in range(30):
            for i in range(4):
                trial[i] = u[i] + shrink * du[i]
            _static(trial, z, p1, p2, par, fix_x, fix_y, out, g2)
            if np.sum(g2 * g2) <= (1.0 - 0.5 * shrink) * norm:
                break
            shrink *= 0.5
        u[:] = trial
        for i, free, top, code in ((0, not fix_x, par[X_MAX], 2), (1, not fix_y, par[Y_MAX], 3)):
            if free and not 0.0 <= u[i] <= top:  # onto the stop it crossed (the laws
                u[i] = min(max(u[i], 0.0), top)  # have a kink there Newton stalls on)
                z[X], z[Y], z[P3], z[P4] = u[0], u[1], u[2], u[3]
                z[V] = 0.0
                z[W] = 0.0
                return code
    return 0


@njit(cache=True)
def rest(z, p1, p2, par):
    """The valve's rest point (velocities zero) near state z at port pressures p1, p2
    [Pa], by Newton on the static equations, in place. An assembly on a stop in z is held
    there unless the rest pulls it off (then freed); a free one that comes to rest beyond
    its stroke (or whose Newton iterate crosses it) is put on that stop (at most seven
    such changes). Returns True when Newton
    converged with every free position inside its stroke and every held one pressed onto
    its stop; z is then the rest point. False leaves z as it was (use
    :func:`equilibrium`)."""
    fix_x = not (0.0 < z[X] < par[X_MAX])
    fix_y = not (0.0 < z[Y] < par[Y_MAX])
    start = z.copy()
    u = z.copy()
    out = np.empty(N_STATE)
    for _ in range(8):
        code = _rest_newton(u, p1, p2, par, fix_x, fix_y)
        if code == 0:
            break
        if code == 2:
            fix_x = True
            continue
        if code == 3:
            fix_y = True
            continue
        changed = False
        if not fix_x and not 0.0 <= u[X] <= par[X_MAX]:
            u[X] = min(max(u[X], 0.0), par[X_MAX])
            fix_x, changed = True, True
        if not fix_y and not 0.0 <= u[Y] <= par[Y_MAX]:
            u[Y] = min(max(u[Y], 0.0), par[Y_MAX])
            fix_y, changed = True, True
        if changed:
            continue
        rhs(u, p1, p2, par, out)  # on a stop the contact force is zero: out is the push
        if fix_x and (out[V] > 0.0 if u[X] <= 0.0 else out[V] < 0.0):  # pulled off
            fix_x, changed = False, True
        if fix_y and (out[W] > 0.0 if u[Y] <= 0.0 else out[W] < 0.0):
            fix_y, changed = False, True
        if not changed:
            z[:] = u
            return True
    z[:] = start
    return False


SLOPE_STEP = 10.0  # Pa: the pressure step of the rest flow's slopes


def rest_flow_slopes(z: np.ndarray, p1: float, p2: float, par: np.ndarray
                     ) -> tuple[float, float]:
    """(dq/dp1, dq/dp2) [m³/s/Pa] of the flow the valve passes at rest (:func:`passed_flow`
    at its :func:`rest` point) about the rest point z at p1, p2 [Pa]: central differences
    of SLOPE_STEP, each rest found by Newton from z (a slope is 0 where Newton fails, as on
    a stop it cannot leave)."""
    slopes = []
    for d1, d2 in ((SLOPE_STEP, 0.0), (0.0, SLOPE_STEP)):
        up, dn = np.array(z, dtype=float), np.array(z, dtype=float)
        if not (rest(up, p1 + d1, p2 + d2, par) and rest(dn, p1 - d1, p2 - d2, par)):
            slopes.append(0.0)
            continue
        slopes.append((passed_flow(up, p1 + d1, p2 + d2, par) -
                       passed_flow(dn, p1 - d1, p2 - d2, par)) / (2.0 * SLOPE_STEP))
    return slopes[0], slopes[1]


def stable(z: np.ndarray, p1: float, p2: float, par: np.ndarray) -> bool:
    """True if the rest point z at port pressures p1, p2 [Pa] is linearly stable: every
    eigenvalue of the valve's linearisation (:func:`linearise`) has a negative real
    part, so the dynamic model returns to it after a small disturbance. An assembly on a
    stop (pressed onto it: :func:`rest` checks that) is held there by the hard stop, so its
    position and speed leave the linearisation (whose differences would straddle the
    stop's kink)."""
    a, _, _, _ = linearise(par, z, p1, p2)
    keep = [P3, P4]
    if 0.0 < z[X] < par[X_MAX]:
        keep += [X, V]
    if 0.0 < z[Y] < par[Y_MAX]:
        keep += [Y, W]
    return bool(np.all(np.linalg.eigvals(a[np.ix_(keep, keep)]).real < 0.0))


def equilibrium(p1: float, p2: float, par: np.ndarray, z0: np.ndarray | None = None,
                settle: float = 10.0) -> np.ndarray:
    """The valve's static equilibrium state at fixed port pressures p1, p2 [Pa].

    Marches the dynamic model at fixed pressures (h = REST_STEP, backward Euler) until it
    rests, then polishes the rest point with Newton on the static equations. The march
    stops early, every REST_CHUNK steps, once both assemblies move slower than REST_SPEED
    and the rest point found from there (:func:`rest`, else the polish with the stops as
    they are) lies within REST_NEAR of either stroke of the marching state and is
    :func:`stable`; else it runs ``settle`` [s]. Raises ValueError if the valve does not
    come to rest (no stable equilibrium there)."""
    z = np.array([0.5 * par[X_MAX], 0.0, 0.5 * par[Y_MAX], 0.0, 0.5 * (p1 + p2),
                  0.5 * (p1 + p2)]) if z0 is None else np.array(z0, dtype=float)
    total = int(settle / REST_STEP)
    done = 0
    while done < total:
        n = min(REST_CHUNK, total - done)
        march(z, p1, p2, par, REST_STEP, n)
        done += n
        if abs(z[V]) < REST_SPEED and abs(z[W]) < REST_SPEED:
            for trial in (z.copy(), None):
                if trial is None:
                    trial = _polish(z, p1, p2, par)
                elif not rest(trial, p1, p2, par):
                    continue
                if trial is not None and \
                        abs(trial[X] - z[X]) <= REST_NEAR * par[X_MAX] and \
                        abs(trial[Y] - z[Y]) <= REST_NEAR * par[Y_MAX] and \
                        stable(trial, p1, p2, par):
                    return trial
    if abs(z[V]) > 1e-4 or abs(z[W]) > 1e-4:
        raise ValueError("the valve does not come to rest at these pressures")
    polished = _polish(z, p1, p2, par)
    return z if polished is None else polished


def _polish(z: np.ndarray, p1: float, p2: float, par: np.ndarray) -> np.ndarray | None:
    """The rest point near the resting state z by scipy's hybrid Newton on the static
    equations, an assembly on a stop in z held there (None if it does not converge)."""
    # deferred: heavy optional import (scipy.optimize)
    from scipy.optimize import root

    out = np.empty(N_STATE)
    inside_x = 0.0 < z[X] < par[X_MAX]
    inside_y = 0.0 < z[Y] < par[Y_MAX]

    def static(u):
        s = z.copy()
        s[X], s[Y], s[P3], s[P4] = u
        s[V] = s[W] = 0.0
        rhs(s, p1, p2, par, out)
        return [out[V] if inside_x else s[X] - z[X], out[W] if inside_y else s[Y] - z[Y],
                out[P3] * 1e-9, out[P4] * 1e-9]

    sol = root(static, [z[X], z[Y], z[P3], z[P4]], method="hybr", tol=1e-13)
    if not sol.success:
        return None
    polished = z.copy()
    polished[X], polished[Y], polished[P3], polished[P4] = sol.x
    polished[V] = polished[W] = 0.0
    return polished


def passed_flow(z: np.ndarray, p1: float, p2: float, par: np.ndarray) -> float:
    """The flow [m³/s] the valve takes from its inlet at state z and port pressures p1,
    p2 [Pa]: the main flow plus the feed into the control chamber."""
    q1, _ = main_flow(z[X], p1, p2, par)
    q_feed, _ = side_flows(z, p1, p2, par)
    return q1 + q_feed


def preload_for_setpoint(params: dict, setpoint_pa: float) -> float:
    """Pilot spring preload y0 [m] of a ``pilot_prv`` card that makes it hold the outlet
    gauge pressure ``setpoint_pa`` [Pa] at rest, as a fitter sets it.

    At rest the pilot drains exactly what the feed restriction admits, and with the
    control-chamber pressure about midway between inlet and outlet that takes a pilot port
    area A_p = Cd_r·A_r / Cd2, at the opening o the card's pilot port law gives (for the
    curtain o = A_p / (π·d0), a fraction of a millimetre: pilots work close to their
    seat). The static pilot balance at that travel y = y_max - o,
    P_set·A4 = K2·(y0 + y) + k_m2·y, gives y0 (the pressure on the pilot seat, (P3 - P2)·A3,
    is a few newtons against hundreds and is left out; the held pressure then sits a few
    kPa above the setting, and droops with flow by (K2 + k_m2)·Δy/A4)."""
    a4 = diaphragm_area(params["pilot_diaphragm_diameter_m"],
                        params["pilot_diaphragm_top_diameter_m"])
    feed = params["feed_discharge_coefficient"] * math.pi * \
        params["feed_restriction_diameter_m"] ** 2 / 4.0
    opening = pilot_opening_for_area(feed / params["pilot_discharge_coefficient"], params)
    y = max(params["pilot_stroke_m"] - opening, 0.0)
    k2 = params["pilot_spring_stiffness_N_per_m"]
    return (setpoint_pa * a4 - params["pilot_diaphragm_rebound_N_per_m"] * y) / k2 - y


def pilot_opening_for_area(area: float, params: dict) -> float:
    """The pilot opening [m] at which the card's pilot port law gives ``area`` [m²] (the
    stroke when the port cannot pass it)."""
    stroke = params["pilot_stroke_m"]
    if "pilot_port_area.opening_m" in params:
        openings = np.asarray(params["pilot_port_area.opening_m"])
        areas = np.asarray(params["pilot_port_area.area_m2"])
        if area >= areas[-1]:
            return stroke
        first = int(np.argmax(areas > area))  # the first point past the area
        a0, a1 = areas[first - 1], areas[first]
        return float(openings[first - 1] + (area - a0) / (a1 - a0)
                     * (openings[first] - openings[first - 1]))
    seat = params["pilot_seat_diameter_m"]
    if area >= math.pi * seat**2 / 4.0:
        return stroke
    gain = min(params.get("pilot_port_gain_m2_per_m", math.inf), math.pi * seat)
    return min(area / gain, stroke)


def diaphragm_area(outer: float, top: float, stem: float = 0.0) -> float:
    """Effective area of a diaphragm [m²] (paper eq. 15 and 25)."""
    return math.pi * (outer**2 + outer * top + top**2) / 12.0 - math.pi * stem**2 / 4.0


# Card keys of the pilot models (all SI; see the card pilot-fcv-dn50 for the values and
# where each comes from) -> (position in the parameter vector or None, minimum, maximum)
CARD_KEYS = {
    "seat_diameter_m": (D_SEAT, 1e-3, 2.0),
    "main_stroke_m": (X_MAX, 1e-4, 1.0),
    "main_spring_preload_m": (X0, 0.0, 1.0),
    "main_spring_stiffness_N_per_m": (K1, 0.0, 1e8),
    "main_mass_kg": (M1, 1e-3, 1e4),
    "main_damping_N_s_per_m": (B1, 0.0, 1e7),
    "oring_friction_N": (F_ORING, 0.0, 1e5),
    "coulomb_friction_N": (F_COULOMB, 0.0, 1e5),
    "static_friction_N": (F_STATIC, 0.0, 1e5),
    "stribeck_velocity_m_per_s": (V_STRIBECK, 1e-6, 10.0),
    "stribeck_exponent": (STRIBECK_EXP, 0.1, 10.0),
    "viscous_friction_N_s_per_m": (F_VISCOUS, 0.0, 1e7),
    "friction_smoothing_m_per_s": (V_SMOOTH, 1e-7, 1.0),
    "main_diaphragm_rebound_N_per_m": (K_M1, 0.0, 1e8),
    "main_discharge_coefficient": (CD1, 0.05, 1.0),
    "jet_force_factor": (K_JET, 0.0, 2.0),
    "main_diaphragm_diameter_m": (None, 1e-3, 2.0),
    "main_diaphragm_top_diameter_m": (None, 0.0, 2.0),
    "stem_diameter_m": (None, 0.0, 1.0),
    "feed_restriction_diameter_m": (D_R, 1e-5, 0.1),
    "feed_discharge_coefficient": (CD_R, 0.05, 1.0),
    "pilot_seat_diameter_m": (D0, 1e-4, 0.2),
    "pilot_stroke_m": (Y_MAX, 1e-4, 0.5),
    "pilot_spring_preload_m": (Y0, 0.0, 0.5),
    "pilot_spring_stiffness_N_per_m": (K2, 0.0, 1e8),
    "pilot_mass_kg": (M2, 1e-4, 100.0),
    "pilot_damping_N_s_per_m": (B2, 0.0, 1e7),
    "pilot_diaphragm_rebound_N_per_m": (K_M2, 0.0, 1e8),
    "pilot_discharge_coefficient": (CD2, 0.05, 1.0),
    "pilot_diaphragm_diameter_m": (None, 1e-3, 1.0),
    "pilot_diaphragm_top_diameter_m": (None, 0.0, 1.0),
    "sensing_line_diameter_m": (D_SENSE, 1e-4, 0.2),
    "sensing_discharge_coefficient": (CD_SENSE, 0.05, 1.0),
    "control_chamber_volume_m3": (V3_0, 1e-8, 1.0),
    "pilot_chamber_volume_m3": (V4_0, 1e-9, 1.0),
    "bulk_modulus_Pa": (BULK, 1e7, 1e11),
}
FCV_KEYS = {"orifice_diameter_m": (None, 1e-4, 2.0),
            "orifice_discharge_coefficient": (CD_T, 0.05, 1.0)}
# Optional card keys: the port-area laws (absent: the curtains of the paper) -> (type,
# minimum, maximum). A table is a TOML table [main_port_area] / [pilot_port_area] with
# lists opening_m and area_m2 (and its own source).
PORT_KEYS = {
    "main_port_width_m": (float, 1e-4, 10.0),
    "main_port_area.opening_m": (list, 0.0, 1.0),
    "main_port_area.area_m2": (list, 0.0, 10.0),
    "pilot_port_gain_m2_per_m": (float, 1e-8, 1.0),
    "pilot_port_area.opening_m": (list, 0.0, 0.5),
    "pilot_port_area.area_m2": (list, 0.0, 1.0),
}
PORT_TABLES = ("main_port_area", "pilot_port_area")


def check_port_tables(params: dict, where: str) -> None:
    """Refuse a port-area table that is incomplete, longer than TABLE_POINTS, not from
    opening 0 with area 0, not strictly increasing in opening or falling in area
    (``InputError`` naming ``where`` and the table)."""
    for table in PORT_TABLES:
        opening = params.get(f"{table}.opening_m")
        area = params.get(f"{table}.area_m2")
        if opening is None and area is None:
            continue
        if opening is None or area is None:
            raise InputError(f"{where}: table [{table}] needs both opening_m and area_m2")
        if len(opening) != len(area) or len(opening) > TABLE_POINTS:
            raise InputError(f"{where}: table [{table}]: opening_m and area_m2 must have the "
                             f"same length, at most {TABLE_POINTS} points (got "
                             f"{len(opening)} and {len(area)})")
        if opening[0] != 0.0 or area[0] != 0.0:
            raise InputError(f"{where}: table [{table}] must start at opening 0 with area 0 "
                             f"(the port shut on its seat)")
        if any(b <= a for a, b in zip(opening, opening[1:], strict=False)):
            raise InputError(f"{where}: table [{table}]: opening_m must increase strictly")
        if any(b < a for a, b in zip(area, area[1:], strict=False)) or area[-1] <= 0.0:
            raise InputError(f"{where}: table [{table}]: area_m2 must not fall as the port "
                             f"opens, and must open")


def parameters(model: str, params: dict) -> np.ndarray:
    """The parameter vector of a validated pilot card (``model`` 'pilot_fcv'/'pilot_prv')."""
    par = np.zeros(N_PARAMS)
    par[MODEL] = FCV if model == "pilot_fcv" else PRV
    keys = CARD_KEYS | (FCV_KEYS if model == "pilot_fcv" else {})
    for key, (slot, _, _) in keys.items():
        if slot is not None:
            par[slot] = params[key]
    par[A1] = math.pi * params["seat_diameter_m"] ** 2 / 4.0
    par[A2] = diaphragm_area(params["main_diaphragm_diameter_m"],
                             params["main_diaphragm_top_diameter_m"],
                             params["stem_diameter_m"])
    par[A3] = math.pi * params["pilot_seat_diameter_m"] ** 2 / 4.0
    par[A4] = diaphragm_area(params["pilot_diaphragm_diameter_m"],
                             params["pilot_diaphragm_top_diameter_m"])
    if model == "pilot_fcv":
        par[A_T] = math.pi * params["orifice_diameter_m"] ** 2 / 4.0
    par[RHO] = RHO_WATER
    par[MAIN_WIDTH] = params.get("main_port_width_m", 0.0)
    par[PILOT_GAIN] = params.get("pilot_port_gain_m2_per_m", 0.0)
    for table, count, start in (("main_port_area", MAIN_TABLE_N, MAIN_TABLE),
                                ("pilot_port_area", PILOT_TABLE_N, PILOT_TABLE)):
        if f"{table}.opening_m" in params:
            opening = params[f"{table}.opening_m"]
            par[count] = len(opening)
            par[start:start + len(opening)] = opening
            par[start + TABLE_POINTS:start + TABLE_POINTS + len(opening)] = \
                params[f"{table}.area_m2"]
    return par


@njit(cache=True)
def pressure_of(head, elevation, par):
    """Gauge pressure [Pa] at a head and elevation [m] (the card's water density)."""
    return par[RHO] * G * (head - elevation)


# ---------------------------------------------------------------- frequency-domain view
LINEAR_STEPS = np.array([1e-9, 1e-7, 1e-9, 1e-7, 1.0, 1.0])  # FD steps: m, m/s, m, m/s, Pa, Pa
LINEAR_PRESSURE_STEP = 1.0  # Pa


def _ports(z, p1, p2, par):
    """State derivative and the port flows (into the valve at its inlet, out of it at its
    outlet) [m³/s] at state z and port pressures p1, p2 [Pa]."""
    out = np.empty(N_STATE)
    q1 = rhs(z, p1, p2, par, out)
    q_feed, q_pilot = side_flows(z, p1, p2, par)
    return out, np.array([q1 + q_feed, q1 + q_pilot])


def linearise(par: np.ndarray, z: np.ndarray, p1: float, p2: float):
    """Small-signal state-space model of the valve about state z at port pressures p1, p2:

        dz'/dt = A·z' + B·[p1', p2'],    [q_in', q_out'] = C·z' + D·[p1', p2']

    z' = (x, ẋ, y, ẏ, P3, P4) deviations [SI], p' gauge pressure deviations [Pa],
    q_in the flow entering at the inlet (main + feed), q_out the flow leaving at the
    outlet (main + pilot) [m³/s]. Central differences of the nonlinear model itself, so the
    linear model is exactly the tangent of what the transient engine integrates (including
    the smoothed friction, whose slope at rest acts as a large viscous damping).
    Returns (A (6, 6), B (6, 2), C (2, 6), D (2, 2))."""
    z = np.asarray(z, dtype=float)
    A = np.empty((N_STATE, N_STATE))
    C = np.empty((2, N_STATE))
    for j in range(N_STATE):
        e = LINEAR_STEPS[j]
        up, dn = z.copy(), z.copy()
        up[j] += e
        dn[j] -= e
        f_up, q_up = _ports(up, p1, p2, par)
        f_dn, q_dn = _ports(dn, p1, p2, par)
        A[:, j] = (f_up - f_dn) / (2.0 * e)
        C[:, j] = (q_up - q_dn) / (2.0 * e)
    B = np.empty((N_STATE, 2))
    D = np.empty((2, 2))
    e = LINEAR_PRESSURE_STEP
    for j, (a, b) in enumerate(((e, 0.0), (0.0, e))):
        f_up, q_up = _ports(z, p1 + a, p2 + b, par)
        f_dn, q_dn = _ports(z, p1 - a, p2 - b, par)
        B[:, j] = (f_up - f_dn) / (2.0 * e)
        D[:, j] = (q_up - q_dn) / (2.0 * e)
    return A, B, C, D


def port_admittance(model, s, rho_g: float) -> np.ndarray:
    """The valve's nodal admittance stamp [m²/s] at complex frequency s [1/s] (or an array
    of them) from ``model = linearise(...)``: [flow leaving the inlet node into the valve,
    flow leaving the outlet node into the valve] = Y @ [h_in', h_out'] (heads [m]).
    ``rho_g`` = ρ·g [Pa/m] converts heads to pressures. Returns shape (2, 2) or (n, 2, 2)."""
    A, B, C, D = model
    s_arr = np.atleast_1d(np.asarray(s, dtype=complex))
    sign = np.array([[1.0], [-1.0]])  # the outlet flow leaves the valve, enters the node
    eye = np.eye(N_STATE)
    out = np.empty((len(s_arr), 2, 2), dtype=complex)
    for k, sk in enumerate(s_arr):
        out[k] = sign * (C @ np.linalg.solve(sk * eye - A, B) + D) * rho_g
    return out[0] if np.ndim(s) == 0 else out


def nodal_admittance(par: np.ndarray, z: np.ndarray, p1: float, p2: float,
                     omega) -> np.ndarray:
    """The valve's small-signal nodal admittance stamp [m²/s] at angular frequency omega
    [rad/s] (scalar or array): see :func:`port_admittance` (s = jω)."""
    return port_admittance(linearise(par, z, p1, p2), 1j * np.asarray(omega, dtype=float),
                           par[RHO] * G)
