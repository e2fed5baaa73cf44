"""Compiled (numba) kernels of the transient engine.

One call of :func:`advance` runs a block of time steps entirely in compiled code:

1. each pipe's boundary characteristics (C- at its start, C+ at its end) from the old
   state, summed per node into the linear relation  Q_in = Cn - S H;
2. the interior points of every pipe (method of characteristics, Courant number 1), fused
   with the envelope of every interior point;
3. nodes joined only by pipes close in one formula (junction with fixed and orifice
   demand, tank, reservoir); nodes joined by zero-length devices (valves, pumps, check
   valves) are solved together per cluster by Newton's method, with check valves
   switching state on flow reversal; junctions that store nothing and that shut devices
   cut off (pockets) drain to zero pressure through their orifices or keep their head;
4. pipe ends take the node heads; node envelopes and recordings are updated.

Node kinds: 0 junction, 1 reservoir, 2 tank, 3 inactive (no open link).
Device kinds: 0 valve, 1 pump, 2 check valve, 3 pilot-operated valve (its internal state
is advanced over the step, then it is an orifice of the resulting resistance plus the side
flows of its control circuit; the two are iterated to the step's end heads, see
``pilot_recouple``).
Surge devices (surge and one-way tanks, air vessels, air and relief valves;
``hydronet.elements.surge_devices``) take a flow out of their junction within the node
solve. Unsteady friction and cavity models run in separate kernels (end of this module).
Compiled copies are cached per user, keyed on the sources of ``hydronet/elements`` and
``hydronet/transient`` (``hydronet.compile_cache``): an edit there recompiles on next run.
Return codes: 0 ok, 1 non-finite or runaway head at a node, 2 Newton failed in a cluster.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydronet.elements import pilot_valve as pilot
from hydronet.elements.cavity import dgcm_junction, dgcm_section, dvcm_section
from hydronet.elements.junction import CUT_OFF_FLOW, cut_off_head, junction_head, orifice, tank_head
from hydronet.elements.pump import pump_head, pump_torque
from hydronet.elements.surge_devices import device_commit, device_flow, gas_head_of
from hydronet.elements.unsteady_friction import brunone_loss
from hydronet.elements.valve import head_loss, resistance
from hydronet.units import G

JUNCTION, RESERVOIR, TANK, INACTIVE = 0, 1, 2, 3
VALVE, PUMP, CHECK, PILOT = 0, 1, 2, 3
OK, BAD_HEAD, NO_CONVERGENCE = 0, 1, 2
HEAD_LIMIT = 1.0e5  # m; a head beyond this means the run went unstable
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}  # no nnan/ninf: NaN checks must work
# unsteady friction and cavity models (see the end of this module)
QUASI_STEADY, BRUNONE, WEIGHTING = 0, 1, 2
NO_CAVITY, DVCM, DGCM = 0, 1, 2
CV_HV, CV_C3, CV_QU, CV_VOL, CV_RATE, CV_MAX, CV_VT, CV_QUO = 0, 1, 2, 3, 4, 5, 6, 7
NV_HV, NV_C3, NV_VOL, NV_RATE, NV_MAX, NV_FIX, NV_VT = 0, 1, 2, 3, 4, 5, 6
GAS_HEAD_FLOOR = 1.0e-9  # m; a Newton iterate this close to the vapour head is held there
POCKET_FLOW = 1.0e-12  # m³/s; side flow of a pilot valve into a pocket taken as none
POCKET_ITERATIONS = 30


@njit(cache=True)
def schedule_value(s, t, s_off, s_t, s_v):
    """Piecewise-linear value of schedule ``s`` at time ``t`` (held outside its range).

    Two points with the same time make a jump; at that time the later value applies."""
    lo = s_off[s]
    hi = s_off[s + 1]
    if t < s_t[lo]:
        return s_v[lo]
    if t >= s_t[hi - 1]:
        return s_v[hi - 1]
    i = lo + np.searchsorted(s_t[lo:hi], t, side="right")
    t0 = s_t[i - 1]
    t1 = s_t[i]
    if t1 <= t0:
        return s_v[i]
    w = (t - t0) / (t1 - t0)
    return s_v[i - 1] + w * (s_v[i] - s_v[i - 1])


@njit(cache=True)
def gauss_solve(a, b, n):
    """Solve a[:n,:n] x = b[:n] in place (partial pivoting); returns False if singular."""
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
        for i in range(k + 1, n):
            f = a[i, k] / a[k, k]
            if f != 0.0:
                for j in range(k, n):
                    a[i, j] -= f * a[k, j]
                b[i] -= f * b[k]
    for k in range(n - 1, -1, -1):
        s = b[k]
        for j in range(k + 1, n):
            s -= a[k, j] * b[j]
        b[k] = s / a[k, k]
    return True


@njit(cache=True, fastmath=FAST)
def pipe_interiors(p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin):
    """Advance every pipe's interior points one step (C+ and C- from both neighbours).

    Each pipe's neighbours are taken as shifted slices: LLVM then sees four separate input
    and four output streams and vectorises the loop (about 3x faster than indexing k±1).
    """
    for p in range(p_off.shape[0] - 1):
        b = p_B[p]
        ib = p_iB[p]
        r = p_R[p]
        lo = p_off[p] + 1
        hi = p_off[p + 1] - 1
        ha_s = H[lo - 1:hi - 1]
        hb_s = H[lo + 1:hi + 1]
        qa_s = Q[lo - 1:hi - 1]
        qb_s = Q[lo + 1:hi + 1]
        h_out = Hn[lo:hi]
        q_out = Qn[lo:hi]
        h_max = Hmax[lo:hi]
        h_min = Hmin[lo:hi]
        for k in range(hi - lo):
            qa = qa_s[k]
            qb = qb_s[k]
            ha = ha_s[k]
            hb = hb_s[k]
            fa = r * qa * abs(qa)
            fb = r * qb * abs(qb)
            hp = 0.5 * (ha + hb + b * (qa - qb) - fa + fb)
            h_out[k] = hp
            q_out[k] = 0.5 * (qa + qb + (ha - hb - fa - fb) * ib)
            h_max[k] = max(h_max[k], hp)
            h_min[k] = min(h_min[k], hp)


@njit(cache=True)
def _shut(d, d_type, d_k, d_cv, d_cvs):
    """True if device ``d`` passes no flow now: a shut check valve (a pump's included) or
    an infinite resistance (a shut valve, a shut pilot valve's main port)."""
    return (d_cv[d] == 1 and d_cvs[d] == 0) or (d_type[d] != PUMP and d_k[d] == np.inf)


@njit(cache=True)
def _pipeless(g, cmode, n_type, n_S, n_sd, nv):
    """True if junction ``g`` stores nothing: no pipe, no surge device, no cavity."""
    if n_type[g] != JUNCTION or n_S[g] != 0.0 or n_sd[g] >= 0:
        return False
    if cmode == DVCM and nv[g, NV_FIX] > 0.0:
        return False
    return not (cmode == DGCM and nv[g, NV_C3] > 0.0)


@njit(cache=True)
def _pocket(g, n_type, n_S, n_sd, d_type, d_nu, d_nd, d_k, d_cv, d_cvs):
    """True if junction ``g`` is a pocket on its own: it stores nothing and every device
    at it is shut (a pilot valve by the resistance its step has just given it)."""
    if n_type[g] != JUNCTION or n_S[g] != 0.0 or n_sd[g] >= 0:
        return False
    for d in range(d_type.shape[0]):
        if (d_nu[d] == g or d_nd[d] == g) and not _shut(d, d_type, d_k, d_cv, d_cvs):
            return False
    return True


@njit(cache=True)
def _find_pockets(n0, nn, d0, nd, cmode, n_type, n_S, n_sd, nv, c_nodes, c_devs, d_type,
                  d_lu, d_ld, d_k, d_cv, d_cvs, group):
    """Label the pockets of a cluster: groups of junctions that store nothing, joined by
    open devices, every device to the rest of the network shut. ``group[i]`` receives
    the local index of its pocket's first node, -1 outside pockets. Returns True if the
    cluster has any."""
    any_pipeless = False
    for i in range(nn):
        group[i] = -1
        if _pipeless(c_nodes[n0 + i], cmode, n_type, n_S, n_sd, nv):
            group[i] = i
            any_pipeless = True
    if not any_pipeless:
        return False
    changed = True
    while changed:  # smallest label over open devices; storing nodes spoil their group
        changed = False
        for j in range(nd):
            d = c_devs[d0 + j]
            if _shut(d, d_type, d_k, d_cv, d_cvs):
                continue
            u = d_lu[d]
            v = d_ld[d]
            if group[u] == group[v]:
                continue
            if group[u] < 0 or group[v] < 0:
                spoilt = group[u] if group[u] >= 0 else group[v]
                for i in range(nn):
                    if group[i] == spoilt:
                        group[i] = -1
            else:
                low = min(group[u], group[v])
                high = max(group[u], group[v])
                for i in range(nn):
                    if group[i] == high:
                        group[i] = low
            changed = True
    return np.any(group[:nn] >= 0)


@njit(cache=True)
def _pilot_at_pockets(z, p1, p2, par, dt, at_in, at_out, z_save):
    """Advance a shut pilot valve whose inlet (``at_in``) and/or outlet (``at_out``) is a
    pocket of no volume: the pocket's pressure [Pa] is the one at which the side flow
    through that port vanishes over the step (the pocket joins the control chamber),
    found by secant steps from the last pressure. Returns (k, q_feed, q_pilot, p1, p2)."""
    for c in range(z.shape[0]):
        z_save[c] = z[c]
    scale = math.sqrt(2.0 / par[pilot.RHO]) / math.sqrt(pilot.PRESSURE_SMOOTHING)
    slope = 0.0  # largest d(residual)/dp [m³/s per Pa], at a vanishing pressure drop
    if at_in:
        slope += par[pilot.CD_R] * math.pi * par[pilot.D_R] ** 2 / 4.0 * scale
    if at_out:
        slope += par[pilot.CD2] * pilot.pilot_area(z[pilot.Y], par) * scale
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
        k, q_feed, q_pilot, _ = pilot.advance(z, p1, p2, par, dt)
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
def _given_head(i, g, cmode, n_type, n_Hres, nv, h_cut):
    """The head [m] cluster node ``i`` (network node ``g``) is held at in place of its
    continuity (a reservoir's, a DVCM cavity's vapour head, a pocket's cut-off head), as
    :func:`solve_cluster`'s node rows hold it; NaN for a node whose continuity decides."""
    if n_type[g] == RESERVOIR:
        return n_Hres[g]
    if n_type[g] == TANK:
        return np.nan
    if cmode == DVCM and nv[g, NV_FIX] > 0.0:
        return nv[g, NV_HV]
    return h_cut[i]


@njit(cache=True)
def _orifice_flow(k, drop):
    """The flow [m³/s] of the loss law drop = k·Q|Q| (k [s²/m⁵] > 0, drop [m]); 0 for
    no drop, and for k = 0 (a loss-free link between equal heads: the limit k -> 0 at
    drop = 0)."""
    if drop == 0.0 or k == 0.0:
        return 0.0
    return math.copysign(math.sqrt(abs(drop) / k), drop)


@njit(cache=True)
def solve_cluster(c, t, dt, n_type, n_S, n_z, n_qd, n_ko, n_H, n_Cn, n_Hres, n_area, n_out,
                  d_type, d_lu, d_ld, d_k, d_cv, d_cvs, d_Q, d_QR, d_HR, d_alpha, d_beta,
                  d_tripped, d_alpha_set, d_kspeed, d_tab, wh, wb, d_ctime, d_cstart,
                  d_kfull, d_koff, n_qx, c_noff, c_nodes, c_doff, c_devs, a, x, f,
                  cmode, psi, nv, n_sd, sd_kind, sd_par, sd_st, sd_lo, sd_hi, h_cut,
                  group, n_pocket):
    """Newton solve of one cluster of nodes joined by devices; writes heads, flows, speeds.

    Unknowns: the head of every cluster node, then every device's flow, then every
    device's speed ratio (a trivial identity for non-pumps). Returns True on convergence.
    With a cavity model (``cmode``): a junction pinned at vapour (DVCM, nv[g, NV_FIX]) is
    held at its vapour head; a DGCM junction's free gas adds (C3/(H - H_v) - E)/(ψ dt) to
    its continuity. A junction with a surge device (n_sd[g] ≥ 0) loses the device's flow;
    its head is kept within the bracket [sd_lo, sd_hi] its residual's signs give (a relief
    valve's flow is convex, then concave in the head: plain Newton steps can cycle).
    A pocket (``_find_pockets``: junctions that store nothing, cut off from the rest by
    shut devices; labels in the scratch ``group``) has no head of its own: its first node
    takes the head ``cut_off_head`` gives (scratch ``h_cut``, NaN elsewhere) in place of
    its continuity, which the others' then imply, so the pocket drains to zero pressure
    through its orifices or keeps its head; the solve fails if a fixed demand is drawn in
    a pocket, which nothing can supply. A shut pilot valve's port at a one-node pocket
    joins its control chamber: the pocket starts from the chamber's head ``n_pocket``
    (NaN elsewhere, see :func:`_pilot_at_pockets`).
    """
    n0 = c_noff[c]
    nn = c_noff[c + 1] - n0
    d0 = c_doff[c]
    nd = c_doff[c + 1] - d0
    n = nn + 2 * nd
    for i in range(nn):
        x[i] = n_H[c_nodes[n0 + i]]
    for j in range(nd):
        d = c_devs[d0 + j]
        x[nn + j] = d_Q[d]
        x[nn + nd + j] = d_alpha[d]
    for _ in range(4):  # check-valve state passes
        converged = False
        for i in range(nn):
            sd_lo[i] = -np.inf
            sd_hi[i] = np.inf
            h_cut[i] = np.nan
        if _find_pockets(n0, nn, d0, nd, cmode, n_type, n_S, n_sd, nv, c_nodes, c_devs,
                         d_type, d_lu, d_ld, d_k, d_cv, d_cvs, group):
            for i in range(nn):
                if group[i] < 0:
                    continue
                g = c_nodes[n0 + i]
                if abs(n_qd[g]) > CUT_OFF_FLOW:
                    return False  # a fixed demand with no supply left
                if group[i] == i:
                    h_cut[i] = n_H[g] if np.isnan(n_pocket[g]) else n_pocket[g]
            for i in range(nn):
                if group[i] >= 0:
                    g = c_nodes[n0 + i]
                    h_cut[group[i]] = cut_off_head(h_cut[group[i]], n_ko[g], n_z[g])
        for _it in range(60):
            for i in range(n):
                f[i] = 0.0
                for j in range(n):
                    a[i, j] = 0.0
            for i in range(nn):
                g = c_nodes[n0 + i]
                h = x[i]
                kind = n_type[g]
                if kind == RESERVOIR:
                    f[i] = h - n_Hres[g]
                    a[i, i] = 1.0
                elif kind == TANK:
                    f[i] = n_Cn[g] - n_S[g] * h - n_area[g] * (h - n_H[g]) / dt - n_qx[g]
                    a[i, i] = -n_S[g] - n_area[g] / dt
                elif cmode == DVCM and nv[g, NV_FIX] > 0.0:
                    f[i] = h - nv[g, NV_HV]
                    a[i, i] = 1.0
                elif not np.isnan(h_cut[i]):  # cut off: its devices carry no flow
                    f[i] = h - h_cut[i]
                    a[i, i] = 1.0
                else:
                    qo, dqo = orifice(h - n_z[g], n_ko[g])
                    f[i] = n_Cn[g] - n_S[g] * h - n_qd[g] - qo - n_qx[g]
                    a[i, i] = -n_S[g] - dqo
                    if n_sd[g] >= 0:
                        m = n_sd[g]
                        qs, dqs = device_flow(sd_kind[m], h, sd_par[m], sd_st[m], dt)
                        f[i] -= qs
                        a[i, i] -= dqs
                    if cmode == DGCM:
                        y = max(h - nv[g, NV_HV], GAS_HEAD_FLOOR)
                        pdt = psi * dt
                        e = nv[g, NV_VOL] + dt * (1.0 - psi) * nv[g, NV_RATE]
                        f[i] += (nv[g, NV_C3] / y - e) / pdt
                        a[i, i] -= nv[g, NV_C3] / (y * y * pdt)
            for j in range(nd):
                d = c_devs[d0 + j]
                iu = d_lu[d]
                idn = d_ld[d]
                rq = nn + j
                ra = nn + nd + j
                q = x[rq]
                al = x[ra]
                if n_type[c_nodes[n0 + iu]] != RESERVOIR and np.isnan(h_cut[iu]) and not (
                        cmode == DVCM and nv[c_nodes[n0 + iu], NV_FIX] > 0.0):
                    f[iu] -= q
                    a[iu, rq] -= 1.0
                if n_type[c_nodes[n0 + idn]] != RESERVOIR and np.isnan(h_cut[idn]) and not (
                        cmode == DVCM and nv[c_nodes[n0 + idn], NV_FIX] > 0.0):
                    f[idn] += q
                    a[idn, rq] += 1.0
                closed = d_cv[d] == 1 and d_cvs[d] == 0
                kind = d_type[d]
                if kind == PUMP:
                    v = q / d_QR[d]
                    if closed:
                        f[rq] = q
                        a[rq, rq] = 1.0
                    else:
                        hp, dhv, dha = pump_head(al, v, d_HR[d], wh, d_tab[d])
                        f[rq] = x[idn] - x[iu] - hp
                        a[rq, idn] += 1.0
                        a[rq, iu] -= 1.0
                        a[rq, rq] = -dhv / d_QR[d]
                        a[rq, ra] = -dha
                    if d_tripped[d] == 1:
                        beta, dbv, dba = pump_torque(al, v, wb, d_tab[d])
                        half = 0.5 * dt * d_kspeed[d]
                        f[ra] = al - d_alpha[d] + half * (d_beta[d] + beta)
                        a[ra, ra] = 1.0 + half * dba
                        a[ra, rq] = half * dbv / d_QR[d]
                    else:
                        f[ra] = al - d_alpha_set[d]
                        a[ra, ra] = 1.0
                else:
                    f[ra] = al - d_alpha[d]
                    a[ra, ra] = 1.0
                    hu = _given_head(iu, c_nodes[n0 + iu], cmode, n_type, n_Hres, nv, h_cut)
                    hd = _given_head(idn, c_nodes[n0 + idn], cmode, n_type, n_Hres, nv, h_cut)
                    if closed or d_k[d] == np.inf:
                        f[rq] = q
                        a[rq, rq] = 1.0
                    elif not (np.isnan(hu) or np.isnan(hd)):
                        # both heads are given (reservoirs, cavities at vapour): no
                        # continuity holds the flow, it follows from the valve law alone
                        if d_k[d] == 0.0 and hu != hd:
                            return False  # a loss-free link between two unequal heads
                        f[rq] = q - _orifice_flow(d_k[d], hu - hd)
                        a[rq, rq] = 1.0
                    else:  # an open valve or check valve (k = 0: loss-free)
                        loss, dloss = head_loss(d_k[d], q)
                        f[rq] = x[iu] - x[idn] - loss
                        a[rq, iu] += 1.0
                        a[rq, idn] -= 1.0
                        a[rq, rq] = -dloss
            for i in range(nn):  # a device node's continuity falls with its head: bracket it
                if n_sd[c_nodes[n0 + i]] >= 0:
                    if f[i] > 0.0:
                        sd_lo[i] = max(sd_lo[i], x[i])
                    else:
                        sd_hi[i] = min(sd_hi[i], x[i])
            for i in range(n):
                f[i] = -f[i]
            if not gauss_solve(a, f, n):
                return False
            done = True
            for i in range(n):
                x[i] += f[i]
                if (i < nn and n_sd[c_nodes[n0 + i]] >= 0 and not sd_lo[i] < x[i] < sd_hi[i]
                        and sd_lo[i] > -np.inf and sd_hi[i] < np.inf):  # bisect its bracket
                    mid = 0.5 * (sd_lo[i] + sd_hi[i])
                    f[i] = mid - (x[i] - f[i])  # the step actually taken
                    x[i] = mid
                if cmode == DGCM and i < nn:  # free gas: stay above the vapour head
                    hv = nv[c_nodes[n0 + i], NV_HV]
                    if x[i] - hv < GAS_HEAD_FLOOR:
                        x[i] = hv + 0.5 * max(x[i] - f[i] - hv, 2.0 * GAS_HEAD_FLOOR)
                        f[i] = 1.0  # not converged yet
                if i < nn:
                    tol = 1e-10
                elif i < nn + nd:
                    tol = 1e-13 + 1e-10 * abs(x[i])
                else:
                    tol = 1e-12
                if not abs(f[i]) <= tol:
                    done = False
            if done:
                converged = True
                break
        if not converged:
            return False
        changed = False
        for j in range(nd):
            d = c_devs[d0 + j]
            if d_cv[d] == 0:
                continue
            q = x[nn + j]
            if d_cvs[d] == 1:
                if q < 0.0 and d_ctime[d] > 0.0:
                    if d_cstart[d] == np.inf:
                        d_cstart[d] = t  # the disc starts to travel shut: flow may reverse
                elif q < 0.0:
                    d_cvs[d] = 0
                    x[nn + j] = 0.0
                    changed = True
            else:
                drive = x[d_lu[d]] - x[d_ld[d]]
                if d_type[d] == PUMP:
                    al = x[nn + nd + j]
                    hp, _, _ = pump_head(al, 0.0, d_HR[d], wh, d_tab[d])
                    drive += hp
                if drive > 1e-9:
                    d_cvs[d] = 1
                    if d_type[d] == CHECK:
                        d_k[d] = resistance(1.0, d_kfull[d], d_koff[d])
                    changed = True
        if not changed:
            break
    for i in range(nn):
        g = c_nodes[n0 + i]
        n_H[g] = x[i]
        if n_type[g] == JUNCTION:
            qo, _ = orifice(x[i] - n_z[g], n_ko[g])
            n_out[g] = n_qd[g] + qo
        elif n_type[g] == TANK:
            n_out[g] = 0.0
    for j in range(nd):
        d = c_devs[d0 + j]
        d_Q[d] = x[nn + j]
        d_alpha[d] = x[nn + nd + j]
    return True


# The pilot valves are coupled with the network implicitly: advanced over a step at the
# heads of its start and then used at its end, their side flows (feed, pilot drain) would
# answer the port heads one step late; for the grid's highest frequencies a one-step lag
# turns the side flows' positive conductance into a negative one (z = -1 at the Nyquist
# frequency), and at dt <= 0.25 ms the regulating line's modes next to the Nyquist frequency
# grew (tests/test_pilot_valve.py). So after the cluster solve the valve is advanced again
# from the step's start at the new heads and the cluster solved again, until the heads the
# valve saw and the heads it gave agree.
PILOT_COUPLING_ITERATIONS = 8
PILOT_COUPLING_TOL = 1.0e-9  # m of head between two passes


@njit(cache=True)
def pilot_in_cluster(c, d_type, c_doff, c_devs):
    """Whether cluster c holds a pilot-operated valve."""
    found = False
    for j in range(c_doff[c], c_doff[c + 1]):
        found = found or d_type[c_devs[j]] == PILOT
    return found


@njit(cache=True)
def pilot_recouple(c, dt, d_type, d_pilot, d_nu, d_nd, d_k, pilot_par, pilot_z, pilot_z0,
                   pilot_p, pilot_side, n_H, n_z, n_qx, c_noff, c_nodes, c_doff, c_devs,
                   h_save, al_save, d_alpha):
    """One pass of the implicit coupling of the pilot valves of cluster c with the network.

    If the port pressures the cluster solve just found differ from those the valves were
    advanced with (``pilot_p``) by more than PILOT_COUPLING_TOL, each valve is advanced
    again over the step from its state at the step's start (``pilot_z0``) at the new
    pressures, its resistance and side flows are replaced, and the cluster's heads and
    speeds are put back to the step's start for the next solve. Returns True when nothing
    had to be redone."""
    converged = True
    for jj in range(c_doff[c], c_doff[c + 1]):
        d = c_devs[jj]
        if d_type[d] != PILOT:
            continue
        j = d_pilot[d]
        tol = pilot.pressure_of(PILOT_COUPLING_TOL, 0.0, pilot_par[j])
        p1 = pilot.pressure_of(n_H[d_nu[d]], n_z[d_nu[d]], pilot_par[j])
        p2 = pilot.pressure_of(n_H[d_nd[d]], n_z[d_nd[d]], pilot_par[j])
        if abs(p1 - pilot_p[j, 0]) > tol or abs(p2 - pilot_p[j, 1]) > tol:
            converged = False
    if converged:
        return True
    for jj in range(c_doff[c], c_doff[c + 1]):
        d = c_devs[jj]
        if d_type[d] != PILOT:
            continue
        j = d_pilot[d]
        if np.isnan(pilot_p[j, 0]):  # shut at a pocket: its step stands as solved
            continue
        iu = d_nu[d]
        idn = d_nd[d]
        p1 = pilot.pressure_of(n_H[iu], n_z[iu], pilot_par[j])
        p2 = pilot.pressure_of(n_H[idn], n_z[idn], pilot_par[j])
        pilot_z[j, :] = pilot_z0[j, :]
        k, q_feed, q_pilot, _ = pilot.advance(pilot_z[j], p1, p2, pilot_par[j], dt)
        n_qx[iu] += q_feed - pilot_side[j, 0]
        n_qx[idn] -= q_pilot - pilot_side[j, 1]
        pilot_side[j, 0] = q_feed
        pilot_side[j, 1] = q_pilot
        pilot_p[j, 0] = p1
        pilot_p[j, 1] = p2
        d_k[d] = k
    for i in range(c_noff[c + 1] - c_noff[c]):
        n_H[c_nodes[c_noff[c] + i]] = h_save[i]
    for j in range(c_doff[c + 1] - c_doff[c]):
        d_alpha[c_devs[c_doff[c] + j]] = al_save[j]
    return False


@njit(cache=True)
def advance(step0, n_steps, dt,
            p_off, p_B, p_iB, p_R, p_nu, p_nd, p_CM, p_CP,
            H, Q, Hn, Qn, Hmax, Hmin,
            n_type, n_S, n_z, n_qd, n_qd_s, n_ko, n_ko0, n_ko_s, n_Hres, n_Hres_s, n_area,
            n_cluster, n_H, n_Cn, n_out, e_max, e_min, e_tmax, e_tmin,
            d_type, d_lu, d_ld, d_kfull, d_koff, d_tau_s, d_k, d_cv, d_cvs, d_Q,
            d_QR, d_HR, d_alpha, d_beta, d_trip_t, d_tripped, d_alpha_set, d_speed_s,
            d_kspeed, d_tab, wh, wb, d_ctime, d_cstart,
            d_nu, d_nd, d_pilot, pilot_par, pilot_z, pilot_side, n_qx,
            c_noff, c_nodes, c_doff, c_devs, c_size,
            s_off, s_t, s_v,
            rec_every, rec_nodes, rec_pipes, rec_devs, rec_H, rec_Qs, rec_Qe, rec_Qd, rec_A,
            rec_out, rec_pilot, err,
            x_mode, x_par, p_uf, w_e, w_g, w_y, w_yu, pt, pt_t, nv, nv_t, rec_cav,
            n_sd, sd_kind, sd_node, sd_par, sd_st, rec_sd):
    """Advance the whole network ``n_steps`` steps from step index ``step0``.

    State arrays are updated in place; on return the current state is in H, Q (the
    scratch buffers Hn, Qn are swapped internally). ``err`` receives (code, step,
    element index); the return value is the code. ``x_mode`` ... ``rec_cav`` carry the
    unsteady friction and cavity models (packed arrays described at the end of this
    module); with x_mode = (0, 0) they are not touched. ``n_sd`` ... ``rec_sd`` carry the
    surge devices at nodes (``hydronet.elements.surge_devices``; none: empty arrays).
    """
    n_nodes = n_type.shape[0]
    n_dev = d_type.shape[0]
    n_pipes = p_off.shape[0] - 1
    n_clusters = c_noff.shape[0] - 1
    a = np.zeros((c_size, c_size))
    x = np.zeros(c_size)
    f = np.zeros(c_size)
    Ha, Qa, Hb, Qb = H, Q, Hn, Qn
    flipped = False
    fmode = x_mode[0]
    cmode = x_mode[1]
    psi = x_par[0]
    h_save = np.zeros(c_size)
    al_save = np.zeros(c_size)
    sd_lo = np.zeros(c_size)
    sd_hi = np.zeros(c_size)
    h_cut = np.zeros(c_size)
    group = np.zeros(c_size, np.int64)
    n_pocket = np.full(n_nodes, np.nan)
    z_save = np.zeros(pilot_z.shape[1])
    z_before = np.zeros(pilot_z.shape[1])
    pilot_z0 = np.empty_like(pilot_z)  # each pilot valve's state at the start of the step
    pilot_p = np.empty((pilot_z.shape[0], 2))  # the port pressures it was advanced with
    for step in range(step0, step0 + n_steps):
        t = (step + 1) * dt
        # time-dependent inputs
        for i in range(n_nodes):
            if n_qd_s[i] >= 0:
                n_qd[i] = schedule_value(n_qd_s[i], t, s_off, s_t, s_v)
            if n_ko_s[i] >= 0:
                n_ko[i] = n_ko0[i] + schedule_value(n_ko_s[i], t, s_off, s_t, s_v)
            if n_Hres_s[i] >= 0:
                n_Hres[i] = schedule_value(n_Hres_s[i], t, s_off, s_t, s_v)
            n_Cn[i] = 0.0
            n_qx[i] = 0.0
        for d in range(n_dev):
            if d_tau_s[d] >= 0:
                d_k[d] = resistance(schedule_value(d_tau_s[d], t, s_off, s_t, s_v),
                                    d_kfull[d], d_koff[d])
            if d_type[d] == CHECK and d_cstart[d] < np.inf:  # a disc travelling shut
                tau = 1.0 - (t - d_cstart[d]) / d_ctime[d]
                if tau <= 0.0:
                    d_cvs[d] = 0
                    d_cstart[d] = np.inf
                    d_k[d] = resistance(1.0, d_kfull[d], d_koff[d])
                else:
                    d_k[d] = resistance(tau, d_kfull[d], d_koff[d])
            if d_type[d] == PUMP:
                if d_tripped[d] == 0 and t >= d_trip_t[d]:
                    d_tripped[d] = 1
                if d_speed_s[d] >= 0:
                    d_alpha_set[d] = schedule_value(d_speed_s[d], t, s_off, s_t, s_v)
        for d in range(n_dev):  # pilot valves: internal dynamics over the step, at the
            if d_type[d] != PILOT:  # last heads, once every other device has its state
                continue
            j = d_pilot[d]
            iu = d_nu[d]
            idn = d_nd[d]
            p1 = pilot.pressure_of(n_H[iu], n_z[iu], pilot_par[j])
            p2 = pilot.pressure_of(n_H[idn], n_z[idn], pilot_par[j])
            n_pocket[iu] = np.nan
            n_pocket[idn] = np.nan
            z_before[:] = pilot_z[j]
            pilot_z0[j, :] = pilot_z[j, :]
            pilot_p[j, 0] = p1
            pilot_p[j, 1] = p2
            k, q_feed, q_pilot, _ = pilot.advance(pilot_z[j], p1, p2, pilot_par[j], dt)
            d_k[d] = k
            if k == np.inf:  # shut: a port at a pocket of no volume passes no side flow
                at_in = _pocket(iu, n_type, n_S, n_sd, d_type, d_nu, d_nd, d_k, d_cv, d_cvs)
                at_out = _pocket(idn, n_type, n_S, n_sd, d_type, d_nu, d_nd, d_k, d_cv, d_cvs)
                if at_in or at_out:
                    pilot_z[j, :] = z_before
                    k, q_feed, q_pilot, p1, p2 = _pilot_at_pockets(
                        pilot_z[j], p1, p2, pilot_par[j], dt, at_in, at_out, z_save)
                    d_k[d] = k
                    rho_g = pilot_par[j, pilot.RHO] * G
                    if at_in:
                        n_pocket[iu] = n_z[iu] + p1 / rho_g
                    if at_out:
                        n_pocket[idn] = n_z[idn] + p2 / rho_g
                    pilot_p[j, :] = np.nan  # a valve at a pocket is not recoupled
            pilot_side[j, 0] = q_feed
            pilot_side[j, 1] = q_pilot
            n_qx[iu] += q_feed
            n_qx[idn] -= q_pilot
        # 1. boundary characteristics of every pipe
        if fmode == QUASI_STEADY and cmode == NO_CAVITY:
            for p in range(n_pipes):
                ib = p_iB[p]
                r = p_R[p]
                k0 = p_off[p]
                kn = p_off[p + 1] - 1
                q = Qa[k0 + 1]
                cm = q - Ha[k0 + 1] * ib - r * ib * q * abs(q)
                q = Qa[kn - 1]
                cp = q + Ha[kn - 1] * ib - r * ib * q * abs(q)
                p_CM[p] = cm
                p_CP[p] = cp
                n_Cn[p_nu[p]] -= cm
                n_Cn[p_nd[p]] += cp
            # 2. interior points
            pipe_interiors(p_off, p_B, p_iB, p_R, Ha, Qa, Hb, Qb, Hmax, Hmin)
        else:
            boundary_characteristics_x(fmode, cmode, p_off, p_B, p_iB, p_R, p_nu, p_nd, p_CM,
                                       p_CP, n_Cn, Ha, Qa, Qb, p_uf, w_y, w_yu, pt)
            pipe_interiors_x(fmode, cmode, psi, dt, p_off, p_B, p_iB, p_R, Ha, Qa, Hb, Qb,
                             Hmax, Hmin, p_uf, w_y, w_yu, pt, pt_t)
        # 3. nodes
        for i in range(n_nodes):
            if n_cluster[i] >= 0:
                continue
            kind = n_type[i]
            if kind == JUNCTION:
                h = junction_head(n_Cn[i], n_S[i], n_qd[i], n_ko[i], n_z[i])
                qo, _ = orifice(h - n_z[i], n_ko[i])
                n_out[i] = n_qd[i] + qo
                n_H[i] = h
            elif kind == RESERVOIR:
                n_H[i] = n_Hres[i]
            elif kind == TANK:
                n_H[i] = tank_head(n_H[i], n_Cn[i], n_S[i], n_area[i], dt)
        if cmode != NO_CAVITY:
            cavity_junctions(cmode, psi, dt, n_type, n_cluster, n_S, n_z, n_qd, n_ko, n_H,
                             n_Cn, n_out, nv)
        if sd_kind.shape[0] > 0:
            device_junctions(dt, n_cluster, n_S, n_z, n_qd, n_ko, n_H, n_Cn, n_out, sd_kind,
                             sd_node, sd_par, sd_st)
        for c in range(n_clusters):
            if cmode == DVCM or pilot_z.shape[0] > 0:  # a cluster may be solved again:
                # keep its previous state
                for i in range(c_noff[c + 1] - c_noff[c]):
                    h_save[i] = n_H[c_nodes[c_noff[c] + i]]
                for j in range(c_doff[c + 1] - c_doff[c]):
                    al_save[j] = d_alpha[c_devs[c_doff[c] + j]]
            ok = solve_cluster(c, t, dt, n_type, n_S, n_z, n_qd, n_ko, n_H, n_Cn, n_Hres,
                               n_area, n_out, d_type, d_lu, d_ld, d_k, d_cv, d_cvs, d_Q,
                               d_QR, d_HR, d_alpha, d_beta, d_tripped, d_alpha_set,
                               d_kspeed, d_tab, wh, wb, d_ctime, d_cstart, d_kfull,
                               d_koff, n_qx, c_noff, c_nodes, c_doff, c_devs, a, x, f,
                               cmode, psi, nv, n_sd, sd_kind, sd_par, sd_st, sd_lo, sd_hi,
                               h_cut, group, n_pocket)
            if ok and pilot_z.shape[0] > 0 and pilot_in_cluster(c, d_type, c_doff, c_devs):
                for _it in range(PILOT_COUPLING_ITERATIONS):
                    if pilot_recouple(c, dt, d_type, d_pilot, d_nu, d_nd, d_k, pilot_par,
                                      pilot_z, pilot_z0, pilot_p, pilot_side, n_H, n_z,
                                      n_qx, c_noff, c_nodes, c_doff, c_devs, h_save,
                                      al_save, d_alpha):
                        break
                    ok = solve_cluster(c, t, dt, n_type, n_S, n_z, n_qd, n_ko, n_H, n_Cn,
                                       n_Hres, n_area, n_out, d_type, d_lu, d_ld, d_k, d_cv,
                                       d_cvs, d_Q, d_QR, d_HR, d_alpha, d_beta, d_tripped,
                                       d_alpha_set, d_kspeed, d_tab, wh, wb, d_ctime,
                                       d_cstart, d_kfull, d_koff, n_qx, c_noff, c_nodes,
                                       c_doff, c_devs, a, x, f, cmode, psi, nv, n_sd,
                                       sd_kind, sd_par, sd_st, sd_lo, sd_hi, h_cut, group,
                                       n_pocket)
                    if not ok:
                        break
            if ok and cmode != NO_CAVITY:
                for _pass in range(2 * (c_noff[c + 1] - c_noff[c]) + 2):
                    if cmode == DGCM or not cavity_cluster(
                            c, cmode, psi, dt, n_type, n_S, n_z, n_qd, n_ko, n_H, n_Cn, n_qx,
                            d_Q, d_nu, d_nd, c_noff, c_nodes, c_doff, c_devs, nv, False):
                        break
                    for i in range(c_noff[c + 1] - c_noff[c]):
                        n_H[c_nodes[c_noff[c] + i]] = h_save[i]
                    for j in range(c_doff[c + 1] - c_doff[c]):
                        d_alpha[c_devs[c_doff[c] + j]] = al_save[j]
                    ok = solve_cluster(c, t, dt, n_type, n_S, n_z, n_qd, n_ko, n_H, n_Cn,
                                       n_Hres, n_area, n_out, d_type, d_lu, d_ld, d_k, d_cv,
                                       d_cvs, d_Q, d_QR, d_HR, d_alpha, d_beta, d_tripped,
                                       d_alpha_set, d_kspeed, d_tab, wh, wb, d_ctime,
                                       d_cstart, d_kfull, d_koff, n_qx, c_noff, c_nodes,
                                       c_doff, c_devs, a, x, f, cmode, psi, nv, n_sd,
                                       sd_kind, sd_par, sd_st, sd_lo, sd_hi,
                                       h_cut, group, n_pocket)
                    if not ok:
                        break
                if ok:
                    cavity_cluster(c, cmode, psi, dt, n_type, n_S, n_z, n_qd, n_ko, n_H,
                                   n_Cn, n_qx, d_Q, d_nu, d_nd, c_noff, c_nodes, c_doff,
                                   c_devs, nv, True)
            if not ok:
                err[0] = NO_CONVERGENCE
                err[1] = step
                err[2] = c
                if flipped:
                    H[:] = Ha
                    Q[:] = Qa
                return NO_CONVERGENCE
        for d in range(n_dev):
            if d_type[d] == PUMP and d_tripped[d] == 1:
                d_beta[d] = pump_torque(d_alpha[d], d_Q[d] / d_QR[d], wb, d_tab[d])[0]
        for m in range(sd_kind.shape[0]):
            device_commit(sd_kind[m], n_H[sd_node[m]], sd_par[m], sd_st[m], dt)
        for i in range(n_nodes):
            h = n_H[i]
            if not abs(h) < HEAD_LIMIT:
                err[0] = BAD_HEAD
                err[1] = step
                err[2] = i
                if flipped:
                    H[:] = Ha
                    Q[:] = Qa
                return BAD_HEAD
            if h > e_max[i]:
                e_max[i] = h
                e_tmax[i] = step + 1
            if h < e_min[i]:
                e_min[i] = h
                e_tmin[i] = step + 1
        if cmode != NO_CAVITY:
            cavity_node_tally(n_type, nv, nv_t)
        # 4. pipe ends
        for p in range(n_pipes):
            k0 = p_off[p]
            kn = p_off[p + 1] - 1
            ib = p_iB[p]
            h = n_H[p_nu[p]]
            Hb[k0] = h
            Qb[k0] = p_CM[p] + h * ib
            Hmax[k0] = max(Hmax[k0], h)
            Hmin[k0] = min(Hmin[k0], h)
            h = n_H[p_nd[p]]
            Hb[kn] = h
            Qb[kn] = p_CP[p] - h * ib
            Hmax[kn] = max(Hmax[kn], h)
            Hmin[kn] = min(Hmin[kn], h)
            if cmode != NO_CAVITY:
                pt[CV_QUO, k0] = pt[CV_QU, k0]
                pt[CV_QUO, kn] = pt[CV_QU, kn]
                pt[CV_QU, k0] = Qb[k0]
                pt[CV_QU, kn] = Qb[kn]
                # the end points mirror their node's cavity (read by Brunone's model)
                pt[CV_VOL, k0] = nv[p_nu[p], NV_VOL]
                pt[CV_VT, k0] = nv[p_nu[p], NV_VT]
                pt[CV_VOL, kn] = nv[p_nd[p], NV_VOL]
                pt[CV_VT, kn] = nv[p_nd[p], NV_VT]
        if fmode == WEIGHTING:
            weighting_update(cmode, p_off, Qb, Qa, w_e, w_g, w_y, w_yu, pt)
        # 5. recording
        if (step + 1) % rec_every == 0:
            row = (step + 1) // rec_every
            for j in range(rec_nodes.shape[0]):
                rec_H[row, j] = n_H[rec_nodes[j]]
                rec_out[row, j] = n_out[rec_nodes[j]]
            for j in range(rec_pipes.shape[0]):
                p = rec_pipes[j]
                rec_Qs[row, j] = Qb[p_off[p]]
                rec_Qe[row, j] = Qb[p_off[p + 1] - 1]
            for j in range(rec_devs.shape[0]):
                dd = rec_devs[j]
                rec_Qd[row, j] = d_Q[dd]
                if d_type[dd] == PILOT:  # the valve's inlet flow: main flow plus feed
                    rec_Qd[row, j] += pilot_side[d_pilot[dd], 0]
                rec_A[row, j] = d_alpha[rec_devs[j]]
            for j in range(pilot_z.shape[0]):
                for c in range(6):
                    rec_pilot[row, j, c] = pilot_z[j, c]
                rec_pilot[row, j, 6] = pilot_side[j, 0]
                rec_pilot[row, j, 7] = pilot_side[j, 1]
            if cmode != NO_CAVITY:
                for j in range(rec_nodes.shape[0]):
                    rec_cav[row, j] = nv[rec_nodes[j], NV_VOL]
            for m in range(sd_kind.shape[0]):
                rec_sd[row, m, 0] = sd_st[m, 0]
                rec_sd[row, m, 1] = sd_st[m, 1]
                rec_sd[row, m, 2] = gas_head_of(sd_kind[m], sd_par[m], sd_st[m])
        Ha, Hb = Hb, Ha
        Qa, Qb = Qb, Qa
        flipped = not flipped
    if flipped:
        previous = Qb.copy() if fmode == BRUNONE else Qb[:0]
        H[:] = Ha
        Q[:] = Qa
        if fmode == BRUNONE:  # ∂Q/∂t of the next block needs the previous step's flows
            Qn[:] = previous
    return OK


# ---------------------------------------------------------------- unsteady friction, cavities
#
# Used only when a run selects an unsteady friction model or a cavity model (x_mode); the
# quasi-steady path above is untouched. Packed arrays:
#   x_mode  int64[2]     friction model (QUASI_STEADY, BRUNONE, WEIGHTING), cavity model
#   x_par   float64[1]   ψ, the weight of the new cavity growth rate
#   p_uf    (pipes, 3)   Brunone's k; the weighting gain c [s/m²] (U = c Σ y_j); the linear
#                        (laminar) steady resistance per segment [s/m²], beside R Q|Q|
#   w_e, w_g (pipes, J)  recursive decay and gain of each weighting-function term
#   w_y     (J+1, points) the terms' state y_j [m³/s] (of the downstream-side flow), and
#                        their sum in the last row
#   w_yu    (J+1, points) the same of a cavitating point's upstream-side flow
#   pt      (8, points)  by point: vapour head, C3, upstream-side flow Q_u, cavity volume,
#                        its growth rate, largest volume, volume counted as "at vapour",
#                        Q_u of the previous step
#   nv      (nodes, 7)   per node: vapour head, C3, volume, rate, largest volume, pinned at
#                        vapour (DVCM), volume counted as "at vapour"
#   pt_t, nv_t           steps each point / node spent at vapour
# Unused arrays are (·, 1) placeholders (nv: (1, 7)). The point arrays hold a row per
# quantity so that the kernels below stream each row: their loops over points touch a few
# contiguous rows each and compile to SIMD code (a loop that reads and writes many arrays
# at once is left scalar by LLVM, which cannot prove them apart); a pipe's points are
# taken in chunks of CHUNK, whose scratch rows stay in the L1 cache.

CHUNK = 512  # points per chunk of the cavity and weighting kernels
SHORT = 32  # interior points below which a pipe's cavity sections are taken point by point
# the DGCM law with numpy's division semantics (a zero divisor gives inf or NaN, as the
# engine's BAD_HEAD check then reports, instead of raising): a loop calling it vectorises
_dgcm_section_np = njit(error_model="numpy")(dgcm_section.py_func)


@njit(cache=True)
def _weighting_loss(p_uf, p, w_y, k):
    """U [m] of the weighting-function model along a characteristic from point ``k``."""
    return p_uf[p, 1] * w_y[w_y.shape[0] - 1, k]


@njit(cache=True)
def boundary_characteristics_x(fmode, cmode, p_off, p_B, p_iB, p_R, p_nu, p_nd, p_CM, p_CP,
                               n_Cn, Ha, Qa, Qo, p_uf, w_y, w_yu, pt):
    """Step 1 of :func:`advance` with unsteady friction and/or cavities: each pipe's C- at
    its start and C+ at its end (the upstream-side flow of a cavitating neighbour). With
    Brunone's model ``p_iB`` is 1/B' (see :func:`pipe_interiors_x`) and the gradient at
    the end point is taken at the previous step, one segment in."""
    for p in range(p_off.shape[0] - 1):
        b = p_B[p]
        ib = p_iB[p]
        r = p_R[p]
        rl = p_uf[p, 2]
        k0 = p_off[p]
        kn = p_off[p + 1] - 1
        q = Qa[k0 + 1] if cmode == NO_CAVITY else pt[CV_QU, k0 + 1]
        big_cm = Ha[k0 + 1] - b * q + (r * abs(q) + rl) * q
        if fmode == WEIGHTING:
            big_cm += _weighting_loss(p_uf, p, w_y if cmode == NO_CAVITY else w_yu, k0 + 1)
        elif fmode == BRUNONE:
            j = min(k0 + 2, kn)
            dqx = (Qo[j] - Qo[k0]) / (j - k0)
            if cmode != NO_CAVITY and pt[CV_VOL, k0] > pt[CV_VT, k0]:
                dqx = 0.0  # the node holds a cavity (see pipe_interiors_x)
            big_cm += brunone_loss(p_uf[p, 0], b, Qa[k0 + 1], dqx, Qo[k0])
        q = Qa[kn - 1]
        big_cp = Ha[kn - 1] + b * q - (r * abs(q) + rl) * q
        if fmode == WEIGHTING:
            big_cp -= _weighting_loss(p_uf, p, w_y, kn - 1)
        elif fmode == BRUNONE:
            j = max(kn - 2, k0)
            dqx = (Qo[kn] - Qo[j]) / (kn - j)
            if cmode != NO_CAVITY and pt[CV_VOL, kn] > pt[CV_VT, kn]:
                dqx = 0.0
            big_cp -= brunone_loss(p_uf[p, 0], b, Qa[kn - 1], dqx, Qo[kn])
        cm = -big_cm * ib
        cp = big_cp * ib
        p_CM[p] = cm
        p_CP[p] = cp
        n_Cn[p_nu[p]] -= cm
        n_Cn[p_nd[p]] += cp


@njit(cache=True)
def pipe_interiors_x(fmode, cmode, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin,
                     p_uf, w_y, w_yu, pt, pt_t):
    """Interior points with unsteady friction and/or a cavity model at every point.

    ``Qn`` holds the flows of the previous step on entry (the engine's double buffer) and
    the new flows on return; Q is the downstream-side flow of a cavitating point,
    ``pt[CV_QU]`` its upstream-side flow. Weighting models act at the characteristics'
    feet. Brunone's model is centred on the new point P so that it couples no values of
    the two interleaved meshes of the Courant-1 grid (an odd-even sawtooth otherwise):
    ΔQ_t = (Q_P - Q_P,old)/2 over 2 dt, ΔQ_x = (Q_B - Q_A)/2 across P, which makes both
    characteristics' slope B' = B (1 + k/2) = 1/p_iB."""
    if cmode == NO_CAVITY:
        _liquid_interiors(fmode, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin, p_uf, w_y)
    elif fmode == BRUNONE:
        _brunone_cavity_interiors(cmode, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax,
                                  Hmin, p_uf, pt, pt_t)
    else:
        _cavity_interiors(fmode, cmode, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax,
                          Hmin, p_uf, w_y, w_yu, pt, pt_t)


@njit(cache=True)
def _liquid_interiors(fmode, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin, p_uf, w_y):
    """Interior points without a cavity model, Brunone's or a weighting model (the
    neighbours as shifted slices, as in :func:`pipe_interiors`: the loops vectorise).
    Without cavities Brunone's term is the same on both characteristics."""
    last = w_y.shape[0] - 1
    for p in range(p_off.shape[0] - 1):
        b = p_B[p]
        bb = 1.0 / p_iB[p]
        r = p_R[p]
        rl = p_uf[p, 2]
        kk = p_uf[p, 0]
        gain = p_uf[p, 1]
        lo = p_off[p] + 1
        hi = p_off[p + 1] - 1
        ha_s = H[lo - 1:hi - 1]
        hb_s = H[lo + 1:hi + 1]
        qa_s = Q[lo - 1:hi - 1]
        qb_s = Q[lo + 1:hi + 1]
        q_io = Qn[lo:hi]  # the previous step's flows in, the new ones out
        h_out = Hn[lo:hi]
        h_max = Hmax[lo:hi]
        h_min = Hmin[lo:hi]
        if fmode == BRUNONE:
            for k in range(hi - lo):
                qa = qa_s[k]
                qb = qb_s[k]
                cp = ha_s[k] + b * qa - (r * abs(qa) + rl) * qa
                cm = hb_s[k] - b * qb + (r * abs(qb) + rl) * qb
                w = brunone_loss(kk, b, qa + qb, 0.5 * (qb - qa), q_io[k])
                cp -= w
                cm += w
                hp = 0.5 * (cp + cm)
                q_io[k] = 0.5 * (cp - cm) / bb
                h_out[k] = hp
                h_max[k] = max(h_max[k], hp)
                h_min[k] = min(h_min[k], hp)
        else:
            ya_s = w_y[last, lo - 1:hi - 1]
            yb_s = w_y[last, lo + 1:hi + 1]
            for k in range(hi - lo):
                qa = qa_s[k]
                qb = qb_s[k]
                cp = ha_s[k] + b * qa - (r * abs(qa) + rl) * qa
                cm = hb_s[k] - b * qb + (r * abs(qb) + rl) * qb
                cp -= gain * ya_s[k]
                cm += gain * yb_s[k]
                hp = 0.5 * (cp + cm)
                q_io[k] = 0.5 * (cp - cm) / bb
                h_out[k] = hp
                h_max[k] = max(h_max[k], hp)
                h_min[k] = min(h_min[k], hp)


@njit(cache=True)
def _brunone_cavity_interiors(cmode, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax,
                              Hmin, p_uf, pt, pt_t):
    """Interior points with Brunone's model and a cavity model, point after point: the
    gradient term at a point looks at the volume its upstream neighbour has just taken."""
    for p in range(p_off.shape[0] - 1):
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
            if cmode == DVCM:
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


@njit(cache=True)
def _cavity_interiors(fmode, cmode, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin,
                      p_uf, w_y, w_yu, pt, pt_t):
    """Interior points with a cavity model and quasi-steady or weighting friction, a chunk
    of points at a time in passes that vectorise: the characteristics, the sections (DVCM:
    as liquid, then the few at or below vapour by :func:`dvcm_section`), the envelopes. A
    pipe of fewer than SHORT interior points is taken point by point (the same
    arithmetic, so the results do not depend on the path)."""
    last = w_y.shape[0] - 1
    weighting = fmode == WEIGHTING
    cp = np.empty(CHUNK)
    cm = np.empty(CHUNK)
    qu_all = pt[CV_QU]
    quo_all = pt[CV_QUO]
    for p in range(p_off.shape[0] - 1):
        b = p_B[p]
        bb = 1.0 / p_iB[p]
        r = p_R[p]
        rl = p_uf[p, 2]
        gain = p_uf[p, 1]
        lo = p_off[p] + 1
        hi = p_off[p + 1] - 1
        if hi - lo < SHORT:  # too few points to repay the passes: point after point,
            for k in range(lo, hi):  # the same arithmetic
                qa = Q[k - 1]
                qb = pt[CV_QU, k + 1]
                pt[CV_QUO, k] = pt[CV_QU, k]
                c_p = H[k - 1] + b * qa - (r * abs(qa) + rl) * qa
                c_m = H[k + 1] - b * qb + (r * abs(qb) + rl) * qb
                if weighting:
                    c_p -= gain * w_y[last, k - 1]
                    c_m += gain * w_yu[last, k + 1]
                if cmode == DVCM:
                    hp, qu, qp, v, rt = dvcm_section(c_p, c_m, bb, pt[CV_HV, k], pt[CV_VOL, k],
                                                     pt[CV_RATE, k], psi, dt)
                else:
                    hp, qu, qp, v, rt = _dgcm_section_np(c_p, c_m, bb, pt[CV_HV, k],
                                                         pt[CV_C3, k], pt[CV_VOL, k],
                                                         pt[CV_RATE, k], psi, dt)
                pt[CV_QU, k] = qu
                pt[CV_VOL, k] = v
                pt[CV_RATE, k] = rt
                pt[CV_MAX, k] = max(pt[CV_MAX, k], v)
                if v > pt[CV_VT, k]:
                    pt_t[k] += 1
                Hn[k] = hp
                Qn[k] = qp
                Hmax[k] = max(Hmax[k], hp)
                Hmin[k] = min(Hmin[k], hp)
            continue
        # Q_u of the last step; the end point's as step 4 of advance sets it again
        _copy(qu_all[lo:hi + 1], quo_all[lo:hi + 1], hi + 1 - lo)
        for c0 in range(lo, hi, CHUNK):
            c1 = min(c0 + CHUNK, hi)
            n = c1 - c0
            _characteristics(b, r, rl, H[c0 - 1:c1 - 1], H[c0 + 1:c1 + 1], Q[c0 - 1:c1 - 1],
                             quo_all[c0 + 1:c1 + 1], cp, cm, n)
            if weighting:
                _weighting_feet(gain, w_y[last, c0 - 1:c1 - 1], w_yu[last, c0 + 1:c1 + 1], cp,
                                cm, n)
            h_out = Hn[c0:c1]
            q_out = Qn[c0:c1]
            qu_out = qu_all[c0:c1]
            hv = pt[CV_HV, c0:c1]
            vol = pt[CV_VOL, c0:c1]
            rate = pt[CV_RATE, c0:c1]
            if cmode == DVCM:
                _as_liquid(cp, cm, bb, h_out, q_out, qu_out, n)
                for k in range(n):  # a liquid section keeps ∀ = rate = 0 and its largest ∀
                    if vol[k] > 0.0 or h_out[k] < hv[k]:
                        hp, qu, qp, v, rt = dvcm_section(cp[k], cm[k], bb, hv[k], vol[k],
                                                         rate[k], psi, dt)
                        h_out[k] = hp
                        q_out[k] = qp
                        qu_out[k] = qu
                        vol[k] = v
                        rate[k] = rt
                        if v > pt[CV_MAX, c0 + k]:
                            pt[CV_MAX, c0 + k] = v
                        if v > pt[CV_VT, c0 + k]:
                            pt_t[c0 + k] += 1
            else:
                _dgcm_sections(cp, cm, bb, hv, pt[CV_C3, c0:c1], vol, rate, psi, dt, h_out,
                               q_out, qu_out, n)
                _cavity_tally(vol, pt[CV_MAX, c0:c1], pt[CV_VT, c0:c1], pt_t[c0:c1], n)
            _envelope(h_out, Hmax[c0:c1], Hmin[c0:c1], n)


@njit(cache=True)
def _characteristics(b, r, rl, ha, hb, qa, qb, cp, cm, n):
    """The quasi-steady characteristics' constants CP, CM at ``n`` points from their
    neighbours' heads and flows (qb: the downstream neighbour's upstream-side flow)."""
    for k in range(n):
        a = qa[k]
        c = qb[k]
        cp[k] = ha[k] + b * a - (r * abs(a) + rl) * a
        cm[k] = hb[k] - b * c + (r * abs(c) + rl) * c


@njit(cache=True)
def _weighting_feet(gain, ya, yb, cp, cm, n):
    """The weighting model's U at the characteristics' feet, added to CP and CM."""
    for k in range(n):
        cp[k] -= gain * ya[k]
        cm[k] += gain * yb[k]


@njit(cache=True)
def _as_liquid(cp, cm, bb, h_out, q_out, qu_out, n):
    """Liquid sections: H = (CP + CM)/2, Q = Q_u = (CP - CM)/(2B)."""
    for k in range(n):
        h_out[k] = 0.5 * (cp[k] + cm[k])
        q = 0.5 * (cp[k] - cm[k]) / bb
        q_out[k] = q
        qu_out[k] = q


@njit(cache=True, error_model="numpy")
def _dgcm_sections(cp, cm, bb, hv, c3, vol, rate, psi, dt, h_out, q_out, qu_out, n):
    """DGCM sections (:func:`hydronet.elements.cavity.dgcm_section`)."""
    for k in range(n):
        hp, qu, qp, v, rt = _dgcm_section_np(cp[k], cm[k], bb, hv[k], c3[k], vol[k], rate[k],
                                             psi, dt)
        h_out[k] = hp
        q_out[k] = qp
        qu_out[k] = qu
        vol[k] = v
        rate[k] = rt


@njit(cache=True)
def _cavity_tally(vol, vol_max, vol_vapour, steps, n):
    """Largest volume and steps at vapour of ``n`` sections."""
    for k in range(n):
        vol_max[k] = max(vol_max[k], vol[k])
        steps[k] += 1 if vol[k] > vol_vapour[k] else 0


@njit(cache=True)
def _envelope(h, h_max, h_min, n):
    """Head envelope of ``n`` points."""
    for k in range(n):
        h_max[k] = max(h_max[k], h[k])
        h_min[k] = min(h_min[k], h[k])


@njit(cache=True)
def _copy(a, out, n):
    for k in range(n):
        out[k] = a[k]


@njit(cache=True)
def weighting_update(cmode, p_off, Qnew, Qold, w_e, w_g, w_y, w_yu, pt):
    """Advance every point's weighting-function terms by the step's flow change (with a
    cavity model also those of the upstream-side flow)."""
    dq = np.empty(CHUNK)
    total = np.empty(CHUNK)
    for p in range(p_off.shape[0] - 1):
        _recurse_terms(w_e[p], w_g[p], w_y, Qnew, Qold, p_off[p], p_off[p + 1], dq, total)
        if cmode != NO_CAVITY:
            _recurse_terms(w_e[p], w_g[p], w_yu, pt[CV_QU], pt[CV_QUO], p_off[p],
                           p_off[p + 1], dq, total)


@njit(cache=True)
def _recurse_terms(decay, gain, terms, q_new, q_old, k0, k1, dq, total):
    """One recursive step y_j <- e_j·y_j + g_j·ΔQ of the exponential terms (rows of
    ``terms``) of points k0 .. k1 - 1, their sum (from the first term on) in the last row;
    a chunk of points at a time, term by term (``dq``, ``total``: scratch rows)."""
    n_terms = decay.shape[0]
    for c0 in range(k0, k1, CHUNK):
        c1 = min(c0 + CHUNK, k1)
        n = c1 - c0
        _change(q_new[c0:c1], q_old[c0:c1], dq, total, n)
        for j in range(n_terms):
            _term_step(decay[j], gain[j], terms[j, c0:c1], dq, total, n)
        _copy(total, terms[n_terms, c0:c1], n)


@njit(cache=True)
def _change(q_new, q_old, dq, total, n):
    for k in range(n):
        dq[k] = q_new[k] - q_old[k]
        total[k] = 0.0


@njit(cache=True)
def _term_step(decay, gain, y, dq, total, n):
    for k in range(n):
        v = decay * y[k] + gain * dq[k]
        y[k] = v
        total[k] += v


@njit(cache=True)
def cavity_junctions(cmode, psi, dt, n_type, n_cluster, n_S, n_z, n_qd, n_ko, n_H, n_Cn,
                     n_out, nv):
    """Cavities at junctions joined only by pipes (their liquid head already in n_H)."""
    for i in range(n_type.shape[0]):
        if n_cluster[i] >= 0 or n_type[i] != JUNCTION or nv[i, NV_HV] == -np.inf:
            continue  # (a node with a surge device has no cavity model)
        hv = nv[i, NV_HV]
        if cmode == DVCM:
            if nv[i, NV_VOL] > 0.0 or n_H[i] < hv:
                qo, _ = orifice(hv - n_z[i], n_ko[i])
                r_in = n_Cn[i] - n_S[i] * hv - n_qd[i] - qo
                new = nv[i, NV_VOL] + dt * (psi * (-r_in) + (1.0 - psi) * nv[i, NV_RATE])
                if new > 0.0:
                    n_H[i] = hv
                    n_out[i] = n_qd[i] + qo
                    nv[i, NV_VOL] = new
                    nv[i, NV_RATE] = -r_in
                else:
                    n_H[i] = max(n_H[i], hv)
                    nv[i, NV_VOL] = 0.0
                    nv[i, NV_RATE] = 0.0
        else:
            h, vg, rate = dgcm_junction(n_Cn[i], n_S[i], n_qd[i], n_ko[i], n_z[i], hv,
                                        nv[i, NV_C3], nv[i, NV_VOL], nv[i, NV_RATE], psi, dt,
                                        n_H[i])
            n_H[i] = h
            qo, _ = orifice(h - n_z[i], n_ko[i])
            n_out[i] = n_qd[i] + qo
            nv[i, NV_VOL] = vg
            nv[i, NV_RATE] = rate


@njit(cache=True)
def cavity_cluster(c, cmode, psi, dt, n_type, n_S, n_z, n_qd, n_ko, n_H, n_Cn, n_qx, d_Q,
                   d_nu, d_nd, c_noff, c_nodes, c_doff, c_devs, nv, commit):
    """After a cluster solve: DVCM pins junctions that fell below vapour and releases
    collapsed cavities (returns True if any changed: solve again); with ``commit`` and no
    change the cavities' volumes are stored. DGCM stores each junction's gas volume."""
    changed = False
    for i in range(c_noff[c], c_noff[c + 1]):
        g = c_nodes[i]
        if n_type[g] != JUNCTION:
            continue
        hv = nv[g, NV_HV]
        if cmode == DGCM:
            y = max(n_H[g] - hv, GAS_HEAD_FLOOR)
            e = nv[g, NV_VOL] + dt * (1.0 - psi) * nv[g, NV_RATE]
            nv[g, NV_VOL] = nv[g, NV_C3] / y
            nv[g, NV_RATE] = (nv[g, NV_VOL] - e) / (psi * dt)
            continue
        if nv[g, NV_FIX] > 0.0:
            qo, _ = orifice(hv - n_z[g], n_ko[g])
            r_in = n_Cn[g] - n_S[g] * hv - n_qd[g] - qo - n_qx[g]
            for jj in range(c_doff[c], c_doff[c + 1]):
                d = c_devs[jj]
                if d_nu[d] == g:
                    r_in -= d_Q[d]
                if d_nd[d] == g:
                    r_in += d_Q[d]
            new = nv[g, NV_VOL] + dt * (psi * (-r_in) + (1.0 - psi) * nv[g, NV_RATE])
            if new <= 0.0:
                nv[g, NV_FIX] = 0.0
                changed = True
            elif commit:
                nv[g, NV_VOL] = new
                nv[g, NV_RATE] = -r_in
        elif n_H[g] < hv:
            nv[g, NV_FIX] = 1.0
            changed = True
        elif commit:
            nv[g, NV_VOL] = 0.0
            nv[g, NV_RATE] = 0.0
    return changed


@njit(cache=True)
def cavity_node_tally(n_type, nv, nv_t):
    """Largest cavity volume and steps at vapour of every node, after a step."""
    for i in range(n_type.shape[0]):
        v = nv[i, NV_VOL]
        if v > nv[i, NV_MAX]:
            nv[i, NV_MAX] = v
        if v > nv[i, NV_VT]:
            nv_t[i] += 1


# ---------------------------------------------------------------- surge devices


@njit(cache=True)
def device_junctions(dt, n_cluster, n_S, n_z, n_qd, n_ko, n_H, n_Cn, n_out, sd_kind, sd_node,
                     sd_par, sd_st):
    """Heads of pipe-only junctions with a surge device: Cn - S H - q_d - q_o(H) - q_s(H) = 0,
    decreasing in H; Newton from the device-free head, bisection if it leaves the bracket."""
    for m in range(sd_kind.shape[0]):
        i = sd_node[m]
        if n_cluster[i] >= 0:
            continue
        h = n_H[i]
        lo = -HEAD_LIMIT
        hi = HEAD_LIMIT
        for _ in range(100):
            qo, dqo = orifice(h - n_z[i], n_ko[i])
            qs, dqs = device_flow(sd_kind[m], h, sd_par[m], sd_st[m], dt)
            g = n_Cn[i] - n_S[i] * h - n_qd[i] - qo - qs
            if g > 0.0:
                lo = h
            else:
                hi = h
            h_new = h + g / (n_S[i] + dqo + dqs)
            if not lo < h_new < hi:
                h_new = 0.5 * (lo + hi)
            if abs(h_new - h) <= 1e-11 * (1.0 + abs(h)):
                h = h_new
                break
            h = h_new
        qo, _ = orifice(h - n_z[i], n_ko[i])
        n_H[i] = h
        n_out[i] = n_qd[i] + qo
