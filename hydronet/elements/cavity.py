"""Column separation: vapour pressure, and the discrete vapour (DVCM) and gas (DGCM) cavity
models at one computational section.

A section (an interior point of a pipe, or a node) receives from its characteristics

    C+:  H = CP - B·Q_u        (the flow arriving from upstream, Q_u [m³/s])
    C-:  H = CM + B·Q_d        (the flow leaving downstream, Q_d [m³/s])

and stores a cavity of volume ∀ [m³] whose growth is d∀/dt = Q_d - Q_u, integrated over a
step dt [s] with the weight ψ on the new rate (Wylie 1984; Simpson & Bergant, J. Hydraul.
Eng. 120(3), 361–377, 1994; Bergant, Simpson & Tijsseling, J. Fluids Struct. 22, 135–171,
2006):

    ∀_new = ∀_old + dt·[ψ·(Q_d - Q_u)_new + (1 - ψ)·(Q_d - Q_u)_old].

DVCM: while ∀ > 0 the head is the vapour head H_v; the cavity collapses when ∀ returns to
zero and the section is liquid again. DGCM: a small free-gas volume obeys the isothermal
law ∀_g·(H - H_v) = C3 at every step, C3 = α0·∀_section·y_ref, with α0 the gas void
fraction at the absolute reference pressure p_ref and y_ref = (p_ref - p_v)/(ρ g); the
head then follows from one quadratic and never reaches H_v.

Heads are piezometric [m]; the vapour head of a section at elevation z is
H_v = z + (p_v - p_atm)/(ρ g) (gauge: the engine's pressures are gauge heads).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydronet.elements.unsteady_friction import brunone_loss
from hydronet.errors import InputError
from hydronet.units import P_ATM, RHO_WATER, G

MODELS = ("dvcm", "dgcm")
DEFAULT_TEMPERATURE = 20.0  # °C
DEFAULT_GAS_FRACTION = 1.0e-7  # α0 at p_ref; Bergant & Simpson (1999) use 1e-7
DEFAULT_PSI = 1.0  # ψ; Simpson & Bergant (1994) found ψ = 1 free of spurious spikes
VAPOUR_TIME_RATIO = 10.0  # DGCM: a section counts as "at vapour" once ∀_g > 10 × ∀_g(p_ref)

# IAPWS-IF97 saturation-pressure equation (region 4), coefficients n1..n10
_IF97 = (0.11670521452767e4, -0.72421316703206e6, -0.17073846940092e2,
         0.12020824702470e5, -0.32325550322333e7, 0.14915108613530e2,
         -0.48232657361591e4, 0.40511340542057e6, -0.23855557567849,
         0.65017534844798e3)


def vapour_pressure(temperature_c: float) -> float:
    """Saturation (vapour) pressure of water [Pa] at ``temperature_c`` [°C], 0–150 °C.

    IAPWS-IF97 region-4 saturation equation (IAPWS R7-97(2012), eq. 30), e.g. 2339 Pa at
    20 °C and 101.42 kPa at 100 °C."""
    try:
        t = float(temperature_c)
    except (TypeError, ValueError):
        raise InputError(f"water temperature must be a number of °C, got "
                         f"{temperature_c!r}") from None
    if not 0.0 <= t <= 150.0:
        raise InputError(f"water temperature must be within 0–150 °C, got {t}")
    n = _IF97
    tk = t + 273.15
    v = tk + n[8] / (tk - n[9])
    a = v * v + n[0] * v + n[1]
    b = n[2] * v * v + n[3] * v + n[4]
    c = n[5] * v * v + n[6] * v + n[7]
    return 1.0e6 * (2.0 * c / (-b + math.sqrt(b * b - 4.0 * a * c))) ** 4


def vapour_gauge_head(temperature_c: float, p_atm: float = P_ATM,
                      rho: float = RHO_WATER) -> float:
    """Vapour pressure as gauge head [m] (negative): (p_v - p_atm)/(ρ g)."""
    return (vapour_pressure(temperature_c) - p_atm) / (rho * G)


def gas_constant(gas_fraction: float, volume: float, temperature_c: float,
                 p_ref: float = P_ATM, rho: float = RHO_WATER) -> float:
    """C3 = α0·∀·y_ref [m⁴] of a section of liquid volume ``volume`` [m³]: its free gas
    ∀_g [m³] times its partial gas head y = H - H_v [m] (isothermal)."""
    y_ref = (p_ref - vapour_pressure(temperature_c)) / (rho * G)
    return gas_fraction * volume * y_ref


@njit(cache=True)
def dvcm_section(cp, cm, b, hv, vol, rate, psi, dt):
    """One DVCM step of an interior section: (H, Q_u, Q_d, ∀, rate).

    ``cp``, ``cm`` [m] the characteristics' constants, ``b`` [s/m²] the characteristic
    impedance, ``hv`` [m] the vapour head, ``vol`` [m³] and ``rate`` [m³/s] the cavity's
    volume and growth rate of the last step. A liquid section whose head would fall below
    ``hv``, or one that holds a cavity, is held at ``hv``; the cavity collapses (∀ = 0, the
    section liquid again) when its volume would become negative."""
    ib = 1.0 / b  # (a multiplication by 1/B, as the kernels' liquid pass takes it)
    h = 0.5 * (cp + cm)
    if vol > 0.0 or h < hv:
        qu = (cp - hv) * ib
        qd = (hv - cm) * ib
        new = vol + dt * (psi * (qd - qu) + (1.0 - psi) * rate)
        if new > 0.0:
            return hv, qu, qd, new, qd - qu
    q = 0.5 * (cp - cm) * ib
    return max(h, hv), q, q, 0.0, 0.0


@njit(cache=True, error_model="numpy")
def dgcm_section(cp, cm, b, hv, c3, vol, rate, psi, dt):
    """One DGCM step of an interior section: (H, Q_u, Q_d, ∀_g, rate).

    Solves ∀_g = C3/y = ∀_old + dt(1-ψ)·rate + ψ·dt·(2H - CP - CM)/B with y = H - H_v > 0,
    a quadratic F y² + (E + G') y - C3 = 0 whose positive root is taken in its stable form
    (selected, not branched, and with one division for the root: a loop of these
    vectorises; numpy's division semantics, so a zero divisor gives inf or NaN)."""
    ib = 1.0 / b
    e = vol + dt * (1.0 - psi) * rate
    f = 2.0 * psi * dt * ib
    g = psi * dt * (2.0 * hv - cp - cm) * ib
    s = e + g
    disc = math.sqrt(s * s + 4.0 * f * c3)
    positive = s > 0.0
    y = (2.0 * c3 if positive else disc - s) / (s + disc if positive else 2.0 * f)
    h = hv + y
    qu = (cp - h) * ib
    qd = (h - cm) * ib
    return h, qu, qd, c3 / y, qd - qu



@njit(cache=True)
def dgcm_junction(cn, s, qd, ko, z, hv, c3, vol, rate, psi, dt, h_guess):
    """Head [m] of a pipe-only junction holding free gas (DGCM) after one step.

    The pipes give Q_in = cn - s·H; the node loses a fixed demand ``qd`` and an orifice
    flow ko·sqrt(H - z); the gas ∀_g = c3/(H - hv) grows by the excess outflow. The
    residual in - out + (∀_g - E)/(ψ dt) decreases monotonically in H > hv: safeguarded
    Newton on y = H - hv. Returns (H, ∀_g, rate)."""
    e = vol + dt * (1.0 - psi) * rate
    pdt = psi * dt
    lo = 0.0
    hi = -1.0
    y = max(h_guess - hv, 1e-6)
    for _ in range(200):
        p = y + hv - z
        qo = 0.0
        dqo = 0.0
        if ko > 0.0 and p > 0.0:
            qo = ko * math.sqrt(p)
            dqo = 0.5 * ko / math.sqrt(p)
        r = cn - s * (y + hv) - qd - qo + (c3 / y - e) / pdt
        dr = -s - dqo - c3 / (y * y * pdt)
        if r > 0.0:
            lo = y
        else:
            hi = y
        step = -r / dr
        y_new = y + step
        if y_new <= lo or (hi > 0.0 and y_new >= hi):
            y_new = 0.5 * (lo + hi) if hi > 0.0 else 2.0 * y
        if abs(y_new - y) <= 1e-12 * (1.0 + y):
            y = y_new
            break
        y = y_new
    vg = c3 / y
    return hv + y, vg, (vg - e) / pdt


# ---------------------------------------------------------------- compiled node updates
#
# The engine's cavity state (``transient.state.Models``): ``pt`` a row per quantity and a
# column per point, ``nv`` a row per node and a column per quantity, in these slots:
CV_HV, CV_C3, CV_QU, CV_VOL, CV_RATE, CV_MAX, CV_VT, CV_QUO = 0, 1, 2, 3, 4, 5, 6, 7
#   vapour head [m], C3 [m⁴], upstream-side flow Q_u [m³/s], volume [m³], its growth rate
#   [m³/s], largest volume [m³], volume counted as "at vapour" [m³], Q_u of the last step
NV_HV, NV_C3, NV_VOL, NV_RATE, NV_MAX, NV_FIX, NV_VT = 0, 1, 2, 3, 4, 5, 6
#   the same by node, and NV_FIX: 1 while a DVCM junction in a device cluster is pinned at
#   its vapour head


@njit(cache=True)
def dvcm_volume(r_in, vol, rate, psi, dt):
    """(∀ [m³], rate [m³/s]) of a DVCM cavity at a junction held at its vapour head after a
    step: ``r_in`` [m³/s] the junction's net inflow there, ``vol``, ``rate`` the cavity's
    of the last step. A volume that would not stay positive collapses: (0, 0)."""
    new = vol + dt * (psi * (-r_in) + (1.0 - psi) * rate)
    if new > 0.0:
        return new, -r_in
    return 0.0, 0.0


@njit(cache=True)
def dgcm_gas(y, c3, vol, rate, psi, dt):
    """(∀_g [m³], rate [m³/s]) of a junction's free gas at partial gas head ``y`` = H - H_v
    [m] (> 0) after a step: ∀_g = C3/y, its rate from ∀_g = ∀_old + dt(1-ψ)·rate_old +
    ψ·dt·rate."""
    e = vol + dt * (1.0 - psi) * rate
    vg = c3 / y
    return vg, (vg - e) / (psi * dt)


@njit(cache=True)
def node_tally(n_type, nv, nv_t):
    """Largest cavity volume and steps at vapour of every node, after a step (``n_type``:
    the nodes' kinds, for their count)."""
    for i in range(n_type.shape[0]):
        v = nv[i, NV_VOL]
        if v > nv[i, NV_MAX]:
            nv[i, NV_MAX] = v
        if v > nv[i, NV_VT]:
            nv_t[i] += 1


# ---------------------------------------------------------------- compiled pipe updates
#
# The interior kernels below take a pipe's points in one or a few passes whose loops
# compile to SIMD code: each pass streams a few arrays (a loop that writes many arrays at
# once is left scalar by LLVM, which cannot prove them apart) and selects instead of
# branching; a pipe's points beyond CHUNK are taken a chunk at a time so that the
# scratch rows stay in the L1 cache. Q of a cavitating point is its downstream-side
# flow, pt[CV_QU] its upstream-side flow; a weighting model's U is added at the
# characteristics' feet (``w_a``: the downstream-side terms' sum, ``w_b``: the
# upstream-side one; placeholders unless ``weighting``).
CHUNK = 512  # points per chunk


@njit(cache=True, inline="always")
def _feet(b, r, rl, ha, qa, hb, qb):
    """The characteristics' constants (CP, CM) [m] at a point from its upstream neighbour's
    head and flow (ha, qa) and its downstream neighbour's head and upstream-side flow."""
    cp = ha + b * qa - (r * abs(qa) + rl) * qa
    cm = hb - b * qb + (r * abs(qb) + rl) * qb
    return cp, cm


@njit(cache=True)
def _keep_old_flow(qu, quo, lo, hi):
    """Q_u of the last step, kept in quo for points lo .. hi (inclusive)."""
    a = qu[lo:hi + 1]
    out = quo[lo:hi + 1]
    for k in range(hi + 1 - lo):
        out[k] = a[k]


@njit(cache=True)
def _liquid_pass(b, ib, r, rl, gain, weighting, lo, hi, H, Q, quo, w_a, w_b, hv, vol, Hn,
                 Qn, qu):
    """Every point of lo .. hi - 1 as liquid (H = (CP + CM)/2, Q = Q_u = (CP - CM)/(2B),
    ``ib`` = 1/B as :func:`dvcm_section` takes it); returns how many are cavitating (a
    DVCM cavity held, or the liquid head below vapour), to be taken again by
    :func:`_dvcm_points`."""
    n = hi - lo
    ha = H[lo - 1:hi - 1]
    hb = H[lo + 1:hi + 1]
    qa = Q[lo - 1:hi - 1]
    qb = quo[lo + 1:hi + 1]
    h_v = hv[lo:hi]
    v_old = vol[lo:hi]
    h_out = Hn[lo:hi]
    q_out = Qn[lo:hi]
    qu_out = qu[lo:hi]
    count = 0
    if weighting:
        ya = w_a[lo - 1:hi - 1]
        yb = w_b[lo + 1:hi + 1]
        for k in range(n):
            cp, cm = _feet(b, r, rl, ha[k], qa[k], hb[k], qb[k])
            cp -= gain * ya[k]
            cm += gain * yb[k]
            h = 0.5 * (cp + cm)
            q = 0.5 * (cp - cm) * ib
            h_out[k] = h
            q_out[k] = q
            qu_out[k] = q
            count += (v_old[k] > 0.0) | (h < h_v[k])
    else:
        for k in range(n):
            cp, cm = _feet(b, r, rl, ha[k], qa[k], hb[k], qb[k])
            h = 0.5 * (cp + cm)
            q = 0.5 * (cp - cm) * ib
            h_out[k] = h
            q_out[k] = q
            qu_out[k] = q
            count += (v_old[k] > 0.0) | (h < h_v[k])
    return count


@njit(cache=True)
def _dvcm_points(b, bb, r, rl, gain, weighting, psi, dt, lo, hi, H, Q, quo, w_a, w_b, pt,
                 pt_t, Hn, Qn):
    """The cavitating points of lo .. hi - 1 after :func:`_liquid_pass` (its liquid head
    in Hn): :func:`dvcm_section` from the same CP, CM; their largest volume and steps at
    vapour (a liquid point keeps ∀ = rate = 0 and both)."""
    for k in range(lo, hi):
        if pt[CV_VOL, k] > 0.0 or Hn[k] < pt[CV_HV, k]:
            cp, cm = _feet(b, r, rl, H[k - 1], Q[k - 1], H[k + 1], quo[k + 1])
            if weighting:
                cp -= gain * w_a[k - 1]
                cm += gain * w_b[k + 1]
            hp, qu, qp, v, rt = dvcm_section(cp, cm, bb, pt[CV_HV, k], pt[CV_VOL, k],
                                             pt[CV_RATE, k], psi, dt)
            Hn[k] = hp
            Qn[k] = qp
            pt[CV_QU, k] = qu
            pt[CV_VOL, k] = v
            pt[CV_RATE, k] = rt
            if v > pt[CV_MAX, k]:
                pt[CV_MAX, k] = v
            if v > pt[CV_VT, k]:
                pt_t[k] += 1


@njit(cache=True)
def envelope(lo, hi, h, h_max, h_min):
    """Head envelope [m] of points lo .. hi - 1."""
    a = h[lo:hi]
    up = h_max[lo:hi]
    down = h_min[lo:hi]
    for k in range(hi - lo):
        up[k] = max(up[k], a[k])
        down[k] = min(down[k], a[k])


@njit(cache=True)
def dvcm_interiors(weighting, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin,
                   p_uf, w_a, w_b, pt, pt_t):
    """One step of every pipe's interior points with DVCM cavities (quasi-steady or, with
    ``weighting``, weighting-function friction): all points as liquid in one pass, then
    the few at or below vapour by :func:`dvcm_section`, then the envelope."""
    qu = pt[CV_QU]
    quo = pt[CV_QUO]
    hv = pt[CV_HV]
    vol = pt[CV_VOL]
    for p in range(p_off.shape[0] - 1):
        b = p_B[p]
        bb = 1.0 / p_iB[p]
        r = p_R[p]
        rl = p_uf[p, 2]
        gain = p_uf[p, 1]
        lo = p_off[p] + 1
        hi = p_off[p + 1] - 1
        _keep_old_flow(qu, quo, lo, hi)
        for c0 in range(lo, hi, CHUNK):
            c1 = min(c0 + CHUNK, hi)
            if _liquid_pass(b, 1.0 / bb, r, rl, gain, weighting, c0, c1, H, Q, quo, w_a, w_b,
                            hv, vol, Hn, Qn, qu) > 0:
                _dvcm_points(b, bb, r, rl, gain, weighting, psi, dt, c0, c1, H, Q, quo, w_a,
                             w_b, pt, pt_t, Hn, Qn)
            envelope(c0, c1, Hn, Hmax, Hmin)


@njit(cache=True, error_model="numpy")
def _dgcm_pass(b, bb, r, rl, gain, weighting, psi, dt, lo, hi, H, Q, quo, w_a, w_b, hv, c3,
               vol, rate, Hn, Qn, qu):
    """:func:`dgcm_section` at every point of lo .. hi - 1 (numpy's division semantics: a
    zero divisor gives inf or NaN, which the engine's head check reports)."""
    n = hi - lo
    ha = H[lo - 1:hi - 1]
    hb = H[lo + 1:hi + 1]
    qa = Q[lo - 1:hi - 1]
    qb = quo[lo + 1:hi + 1]
    h_v = hv[lo:hi]
    c_3 = c3[lo:hi]
    v_io = vol[lo:hi]
    r_io = rate[lo:hi]
    h_out = Hn[lo:hi]
    q_out = Qn[lo:hi]
    qu_out = qu[lo:hi]
    ya = w_a[lo - 1:hi - 1] if weighting else w_a[:0]
    yb = w_b[lo + 1:hi + 1] if weighting else w_b[:0]
    for k in range(n):
        cp, cm = _feet(b, r, rl, ha[k], qa[k], hb[k], qb[k])
        if weighting:
            cp -= gain * ya[k]
            cm += gain * yb[k]
        hp, q_u, qp, v, rt = dgcm_section(cp, cm, bb, h_v[k], c_3[k], v_io[k], r_io[k], psi, dt)
        h_out[k] = hp
        q_out[k] = qp
        qu_out[k] = q_u
        v_io[k] = v
        r_io[k] = rt


@njit(cache=True)
def _gas_tally(lo, hi, vol, vol_max, vol_vapour, steps):
    """Largest gas volume and steps at vapour of points lo .. hi - 1."""
    v = vol[lo:hi]
    top = vol_max[lo:hi]
    vt = vol_vapour[lo:hi]
    t = steps[lo:hi]
    for k in range(hi - lo):
        top[k] = max(top[k], v[k])
        t[k] += 1 if v[k] > vt[k] else 0


@njit(cache=True)
def _gas_tally_envelope(lo, hi, vol, vol_max, vol_vapour, steps, h, h_max, h_min):
    """:func:`_gas_tally` and :func:`envelope` of points lo .. hi - 1 in one pass."""
    v = vol[lo:hi]
    top = vol_max[lo:hi]
    vt = vol_vapour[lo:hi]
    t = steps[lo:hi]
    a = h[lo:hi]
    up = h_max[lo:hi]
    down = h_min[lo:hi]
    for k in range(hi - lo):
        top[k] = max(top[k], v[k])
        t[k] += 1 if v[k] > vt[k] else 0
        up[k] = max(up[k], a[k])
        down[k] = min(down[k], a[k])


@njit(cache=True)
def dgcm_interiors(weighting, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin,
                   p_uf, w_a, w_b, pt, pt_t):
    """One step of every pipe's interior points with DGCM free gas (quasi-steady or, with
    ``weighting``, weighting-function friction): the gas law at every point in one pass,
    then the largest volumes and steps at vapour, then the envelope."""
    qu = pt[CV_QU]
    quo = pt[CV_QUO]
    for p in range(p_off.shape[0] - 1):
        b = p_B[p]
        bb = 1.0 / p_iB[p]
        r = p_R[p]
        rl = p_uf[p, 2]
        gain = p_uf[p, 1]
        lo = p_off[p] + 1
        hi = p_off[p + 1] - 1
        _keep_old_flow(qu, quo, lo, hi)
        for c0 in range(lo, hi, CHUNK):
            c1 = min(c0 + CHUNK, hi)
            _dgcm_pass(b, bb, r, rl, gain, weighting, psi, dt, c0, c1, H, Q, quo, w_a, w_b,
                       pt[CV_HV], pt[CV_C3], pt[CV_VOL], pt[CV_RATE], Hn, Qn, qu)
            _gas_tally_envelope(c0, c1, pt[CV_VOL], pt[CV_MAX], pt[CV_VT], pt_t, Hn, Hmax,
                                Hmin)


@njit(cache=True)
def _held_count(vol, vol_vapour, lo, hi):
    """How many of points lo .. hi - 1 hold a cavity (∀ beyond its "at vapour" volume)."""
    v = vol[lo:hi]
    vt = vol_vapour[lo:hi]
    count = 0
    for k in range(hi - lo):
        count += v[k] > vt[k]
    return count


@njit(cache=True)
def _copy(a, out):
    for k in range(a.shape[0]):
        out[k] = a[k]


@njit(cache=True)
def _brunone_liquid_pass(dvcm, kk, b, bb, r, rl, psi, dt, lo, hi, H, Q, quo, qo_u, pt, Hn,
                         Qn):
    """Pipe points lo .. hi - 1 with Brunone's term where no point holds a cavity nor does
    after the step (both gradient terms kept): DVCM as liquid sections, DGCM by its law.
    Returns how many would hold one after the step (then the pass is void: the caller
    restores the step's inputs and takes the pipe point after point). ``bb`` [s/m²] the
    characteristics' slope, taken as the laws take it."""
    n = hi - lo
    ib = 1.0 / bb
    ha = H[lo - 1:hi - 1]
    hb = H[lo + 1:hi + 1]
    qa_s = Q[lo - 1:hi - 1]
    qb_s = quo[lo + 1:hi + 1]
    q_io = Qn[lo:hi]
    h_out = Hn[lo:hi]
    qu_out = pt[CV_QU, lo:hi]
    h_v = pt[CV_HV, lo:hi]
    count = 0
    if dvcm:
        for k in range(n):
            qa = qa_s[k]
            qb = qb_s[k]
            cp, cm = _feet(b, r, rl, ha[k], qa, hb[k], qb)
            dqx = 0.5 * (qb - qa)
            cp -= brunone_loss(kk, b, qa + qb, dqx, qo_u[k])
            cm += brunone_loss(kk, b, qa + qb, dqx, q_io[k])
            h = 0.5 * (cp + cm)
            q = 0.5 * (cp - cm) * ib
            h_out[k] = h
            q_io[k] = q
            qu_out[k] = q
            count += h < h_v[k]
        return count
    c_3 = pt[CV_C3, lo:hi]
    v_io = pt[CV_VOL, lo:hi]
    r_io = pt[CV_RATE, lo:hi]
    vt = pt[CV_VT, lo:hi]
    for k in range(n):
        qa = qa_s[k]
        qb = qb_s[k]
        cp, cm = _feet(b, r, rl, ha[k], qa, hb[k], qb)
        dqx = 0.5 * (qb - qa)
        cp -= brunone_loss(kk, b, qa + qb, dqx, qo_u[k])
        cm += brunone_loss(kk, b, qa + qb, dqx, q_io[k])
        hp, q_u, qp, v, rt = dgcm_section(cp, cm, bb, h_v[k], c_3[k], v_io[k], r_io[k], psi,
                                          dt)
        h_out[k] = hp
        q_io[k] = qp
        qu_out[k] = q_u
        v_io[k] = v
        r_io[k] = rt
        count += v > vt[k]
    return count


@njit(cache=True)
def brunone_cavity_interiors(dvcm, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin,
                             p_uf, pt, pt_t):
    """One step of every pipe's interior points with Brunone's term and DVCM (``dvcm``) or
    DGCM cavities. ``Qn`` holds the previous step's flows on entry.

    Beside a cavity the gradient term is dropped, and a point's test looks at the volume
    its upstream neighbour has just taken: point after point
    (:func:`_brunone_cavity_points`). A pipe (of at most CHUNK points) that holds no
    cavity, ends included, is first taken in one pass that vectorises
    (:func:`_brunone_liquid_pass`); if a cavity forms in it, its inputs are restored from
    copies and it is taken point by point, so the results are those of the point-by-point
    loop either way."""
    s_qn = np.empty(CHUNK)  # the step's inputs that the pass overwrites
    s_quo = np.empty(CHUNK + 1)
    s_vol = np.empty(CHUNK)
    s_rate = np.empty(CHUNK)
    qu = pt[CV_QU]
    quo = pt[CV_QUO]
    for p in range(p_off.shape[0] - 1):
        lo = p_off[p] + 1
        hi = p_off[p + 1] - 1
        n = hi - lo
        if n <= CHUNK and _held_count(pt[CV_VOL], pt[CV_VT], lo - 1, hi + 1) == 0:
            _copy(Qn[lo:hi], s_qn)
            _copy(quo[lo:hi + 1], s_quo)
            if not dvcm:
                _copy(pt[CV_VOL, lo:hi], s_vol)
                _copy(pt[CV_RATE, lo:hi], s_rate)
            _keep_old_flow(qu, quo, lo, hi)
            if _brunone_liquid_pass(dvcm, p_uf[p, 0], p_B[p], 1.0 / p_iB[p], p_R[p],
                                    p_uf[p, 2], psi, dt, lo, hi, H, Q, quo, s_quo, pt, Hn,
                                    Qn) == 0:
                if not dvcm:
                    _gas_tally(lo, hi, pt[CV_VOL], pt[CV_MAX], pt[CV_VT], pt_t)
                envelope(lo, hi, Hn, Hmax, Hmin)
                continue
            _copy(quo[lo:hi], qu[lo:hi])  # a cavity formed: the step's inputs again
            _copy(s_quo[:n + 1], quo[lo:hi + 1])
            _copy(s_qn[:n], Qn[lo:hi])
            if not dvcm:
                _copy(s_vol[:n], pt[CV_VOL, lo:hi])
                _copy(s_rate[:n], pt[CV_RATE, lo:hi])
        _brunone_cavity_points(dvcm, psi, dt, p, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax,
                               Hmin, p_uf, pt, pt_t)


@njit(cache=True)
def _brunone_cavity_points(dvcm, psi, dt, p, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax,
                           Hmin, p_uf, pt, pt_t):
    """Pipe ``p``'s interior points with Brunone's term and DVCM (``dvcm``) or DGCM
    cavities, point after point: the gradient term at a point looks at the volume its
    upstream neighbour has just taken."""
    b = p_B[p]
    bb = 1.0 / p_iB[p]
    r = p_R[p]
    rl = p_uf[p, 2]
    kk = p_uf[p, 0]
    for k in range(p_off[p] + 1, p_off[p + 1] - 1):
        qa = Q[k - 1]
        qo_d = Qn[k]
        qb = pt[CV_QU, k + 1]
        qo_u = pt[CV_QUO, k]
        pt[CV_QUO, k] = pt[CV_QU, k]
        cp = H[k - 1] + b * qa - (r * abs(qa) + rl) * qa
        cm = H[k + 1] - b * qb + (r * abs(qb) + rl) * qb
        # no gradient term at or beside a cavity: there Q_B - Q_A is largely the
        # cavity's growth, not a velocity gradient of the liquid
        dqx = 0.5 * (qb - qa)
        if (pt[CV_VOL, k] > pt[CV_VT, k] or pt[CV_VOL, k - 1] > pt[CV_VT, k - 1]
                or pt[CV_VOL, k + 1] > pt[CV_VT, k + 1]):
            dqx = 0.0
        cp -= brunone_loss(kk, b, qa + qb, dqx, qo_u)
        cm += brunone_loss(kk, b, qa + qb, dqx, qo_d)
        if dvcm:
            hp, qu, qp, vol, rate = dvcm_section(cp, cm, bb, pt[CV_HV, k], pt[CV_VOL, k],
                                                 pt[CV_RATE, k], psi, dt)
        else:
            hp, qu, qp, vol, rate = dgcm_section(cp, cm, bb, pt[CV_HV, k], pt[CV_C3, k],
                                                 pt[CV_VOL, k], pt[CV_RATE, k], psi, dt)
        pt[CV_QU, k] = qu
        pt[CV_VOL, k] = vol
        pt[CV_RATE, k] = rate
        if vol > pt[CV_MAX, k]:
            pt[CV_MAX, k] = vol
        if vol > pt[CV_VT, k]:
            pt_t[k] += 1
        Hn[k] = hp
        Qn[k] = qp
        if hp > Hmax[k]:
            Hmax[k] = hp
        if hp < Hmin[k]:
            Hmin[k] = hp
