"""Compiled (numba) kernels of the transient engine.

One call of :func:`advance` runs a block of time steps entirely in compiled code:

1. each pipe's boundary characteristics (C- at its start, C+ at its end) from the old
   state, summed per node into the linear relation  Q_in = Cn - S H;
2. the interior points of every pipe (method of characteristics, Courant number 1), fused
   with the envelope of every interior point;
3. nodes joined only by pipes close in one formula (junction with fixed and orifice
   demand, tank within its levels, reservoir); nodes joined by zero-length devices
   (valves, pumps, check valves) are solved together per cluster by Newton's method,
   with check valves switching state on flow reversal, tanks at their limits; junctions
   that store nothing and that shut devices cut off (pockets) drain to zero pressure
   through their orifices or keep their head;
4. pipe ends take the node heads; node envelopes and recordings are updated.

The kernels take the engine's state as one :class:`~hydronet.transient.state.Engine`
(named families of arrays) and keep topology and integration only: what a device does is
asked of ``hydronet.elements.dispatch`` by its kind code (``elements.registry``): its
per-step update, its two equations in the cluster Newton, its check valve's reopening,
its commit. A dynamic device (a pilot-operated valve) has its internal state advanced over
the step, then is an orifice of the resulting resistance plus the side flows of its
control circuit; the two are iterated to the step's end heads (``recouple_dynamic``).
Surge devices at nodes (``dispatch.surge_flow``) take a flow out of their junction within
the node solve. Unsteady friction and cavity models have their compiled updates in their
element modules (``elements.unsteady_friction``, ``elements.cavity``, codes from
``elements.registry``); the end of this module chooses and calls them.
Compiled copies are cached per user, keyed on the sources of ``hydronet/elements`` and
``hydronet/transient`` (``hydronet.compile_cache``): an edit there recompiles on next run.
Return codes: 0 ok, 1 non-finite or runaway head at a node, 2 Newton failed in a cluster,
3 an armed control fired after the step ``err[1]`` (``hydronet.transient.controls``): the
state is complete at that step and the run loop continues from the next one.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from hydronet.elements import cavity, dispatch, rigid_column
from hydronet.elements import pilot_valve as pilot
from hydronet.elements import unsteady_friction as uf
from hydronet.elements.cavity import (
    CV_C3,
    CV_HV,
    CV_MAX,
    CV_QU,
    CV_QUO,
    CV_RATE,
    CV_VOL,
    CV_VT,
    NV_C3,
    NV_FIX,
    NV_HV,
    NV_MAX,
    NV_RATE,
    NV_VOL,
    NV_VT,
    dgcm_junction,
)
from hydronet.elements.junction import (
    CUT_OFF_FLOW,
    cut_off_head,
    junction_head,
    orifice,
    tank_admitting,
    tank_limited,
)
from hydronet.elements.registry import (
    BRUNONE,
    DGCM,
    DVCM,
    NO_CAVITY,
    QUASI_STEADY,
    RIGID,
    WEIGHTING,
)
from hydronet.elements.rigid_column import rate
from hydronet.elements.valve import resistance
from hydronet.transient.controls import first_fired
from hydronet.transient.state import INACTIVE, JUNCTION, RESERVOIR, TANK
from hydronet.units import G

__all__ = ["BRUNONE", "CV_C3", "CV_HV", "CV_MAX", "CV_QU", "CV_QUO", "CV_RATE", "CV_VOL",
           "CV_VT", "DGCM", "DVCM", "INACTIVE", "JUNCTION", "NO_CAVITY", "NV_C3", "NV_FIX",
           "NV_HV", "NV_MAX", "NV_RATE", "NV_VOL", "NV_VT", "QUASI_STEADY", "RESERVOIR",
           "TANK", "WEIGHTING", "advance"]
OK, BAD_HEAD, NO_CONVERGENCE, TRIGGERED = 0, 1, 2, 3
HEAD_LIMIT = 1.0e5  # m; a head beyond this means the run went unstable
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}  # no nnan/ninf: NaN checks must work
GAS_HEAD_FLOOR = 1.0e-9  # m; a Newton iterate this close to the vapour head is held there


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
    """Advance every pipe's interior points one step (C+ and C- from both neighbours)."""
    _interiors_of(0, p_off.shape[0] - 1, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin)


@njit(cache=True, fastmath=FAST, parallel=True)
def pipe_interiors_parallel(chunks, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin):
    """:func:`pipe_interiors` on numba's threads, a chunk of whole pipes
    (``chunks[c]`` .. ``chunks[c + 1] - 1``, ``transient.parallel``) per iteration: each
    point is written by one chunk only, so the result is the serial one to round-off
    (numba's parallel form may fuse a point's multiply-adds otherwise: 3e-14 m)."""
    for c in prange(chunks.shape[0] - 1):
        _interiors_of(chunks[c], chunks[c + 1], p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax,
                      Hmin)


@njit(cache=True, fastmath=FAST, inline="always")
def _interiors_of(p0, p1, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin):
    """The interior points of pipes ``p0`` .. ``p1 - 1`` one step on.

    Each pipe's neighbours are taken as shifted slices: LLVM then sees four separate input
    and four output streams and vectorises the loop (about 3x faster than indexing k±1).
    """
    for p in range(p0, p1):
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


class Scratch(NamedTuple):
    """Work arrays of one :func:`advance` call (allocated once per call)."""

    a: np.ndarray  # (solved, solved) the Jacobian of a cluster's linear system
    x: np.ndarray  # (size) its unknowns: node heads [m], device flows [m³/s], speeds [-]
    f: np.ndarray  # (size) its residuals, then the Newton step
    om: np.ndarray  # int64 (size) each unknown's row and column in ``a`` (-1: eliminated
    #                 along a lumped pipe, or the speed of a device that has none)
    ch: np.ndarray  # (4, size) the lumped chains' elimination (CH_* rows), and the
    #                 right-hand side of the system in ``a`` (row CH_RHS)
    sd_lo: np.ndarray  # (size) bracket of a surge-device node's head [m]
    sd_hi: np.ndarray
    h_cut: np.ndarray  # (size) the head a pocket's first node is held at [m] (NaN: none)
    given: np.ndarray  # (size) the head a cluster node is held at in place of its
    #                    continuity [m] (NaN: its continuity decides), set once per pass
    group: np.ndarray  # int64 (size) pocket label of each cluster node (-1: none)
    rows: np.ndarray  # (size, dispatch.N_ROW) each cluster device's two Newton rows
    h_save: np.ndarray  # (size) a cluster's heads before its solve [m]
    al_save: np.ndarray  # (size) its devices' speed ratios before its solve
    n_pocket: np.ndarray  # (nodes) head of a pocket at a shut pilot valve's port [m], NaN
    z_save: np.ndarray  # (pilot_valve.N_STATE) a pilot valve's state (pocket secant)
    z_before: np.ndarray  # (pilot_valve.N_STATE) its state at the step's start
    pilot_z0: np.ndarray  # (valves, N_STATE) each pilot valve's state at the step's start
    pilot_p: np.ndarray  # (valves, 2) the port pressures [Pa] it was advanced with


# rows of Scratch.ch: a chain unknown's pivot's reciprocal, its response to
# the first and to the last end node's head, and the right-hand side of the system in ``a``
CH_B, CH_Z0, CH_Z1, CH_RHS = 0, 1, 2, 3


@njit(cache=True)
def scratch_for(size, solved, n_nodes, z):
    """Work arrays for :func:`advance`: ``size`` the largest cluster's unknowns, ``solved``
    its largest linear system (``Clusters.solved``), ``z`` the pilot valves' state rows
    (fields in :class:`Scratch` order)."""
    return Scratch(np.zeros((solved, solved)), np.zeros(size), np.zeros(size),
                   np.zeros(size, np.int64), np.zeros((4, size)), np.zeros(size),
                   np.zeros(size), np.zeros(size), np.zeros(size), np.zeros(size, np.int64),
                   np.zeros((size, dispatch.N_ROW)), np.zeros(size),
                   np.zeros(size), np.full(n_nodes, np.nan),
                   np.zeros(z.shape[1]), np.zeros(z.shape[1]), np.empty_like(z),
                   np.empty((z.shape[0], 2)))


@njit(cache=True, inline="always")
def _pipeless(kind, s_pipes, cap, surge_device, cavity):
    """True if a junction stores nothing: of kind ``kind`` JUNCTION, with no pipe
    (``s_pipes``, Nodes.S, 0), no lumped pipe's compliance (``cap`` 0), no surge device
    (``surge_device`` < 0) and no cavity (``cavity`` False).

    (Scalars, not arrays or families: numba reference-counts an array bound to a
    function's argument on every call, and this runs per node per pass.)"""
    return kind == JUNCTION and s_pipes == 0.0 and surge_device < 0 and cap <= 0.0 and \
        not cavity


@njit(cache=True, inline="always")
def _pocket(g, nodes, surge, devices):
    """True if junction ``g`` is a pocket on its own: it stores nothing and every device
    at it is shut (a pilot valve by the resistance its step has just given it)."""
    devices_nd = devices.nd
    devices_nu = devices.nu
    devices_type = devices.type
    nodes_S = nodes.S
    nodes_type = nodes.type
    surge_at_node = surge.at_node
    if not _pipeless(nodes_type[g], nodes_S[g], nodes.cap[g], surge_at_node[g], False):
        return False  # (its cavity is not looked at: advance_dynamic has no cavity table)
    for d in range(devices_type.shape[0]):
        if (devices_nu[d] == g or devices_nd[d] == g) and not dispatch.is_shut(d, devices):
            return False
    return True


@njit(cache=True, inline="always")
def _find_pockets(c, cmode, cl, nodes, surge, nv, devices, group):
    """Label the pockets of cluster ``c``: groups of junctions that store nothing, joined
    by open devices, every device to the rest of the network shut. ``group[i]`` receives
    the local index of its pocket's first node, -1 outside pockets. Returns True if the
    cluster has any."""
    cl_devs = cl.devs
    cl_doff = cl.doff
    cl_nodes = cl.nodes
    cl_noff = cl.noff
    devices_ld = devices.ld
    devices_lu = devices.lu
    nodes_S = nodes.S
    nodes_cap = nodes.cap
    nodes_type = nodes.type
    surge_at_node = surge.at_node
    n0 = cl_noff[c]
    nn = cl_noff[c + 1] - n0
    d0 = cl_doff[c]
    nd = cl_doff[c + 1] - d0
    any_pipeless = False
    for i in range(nn):
        group[i] = -1
        g = cl_nodes[n0 + i]
        cavity = (cmode == DVCM and nv[g, NV_FIX] > 0.0) or \
            (cmode == DGCM and nv[g, NV_C3] > 0.0)
        if _pipeless(nodes_type[g], nodes_S[g], nodes_cap[g], surge_at_node[g], cavity):
            group[i] = i
            any_pipeless = True
    if not any_pipeless:
        return False
    changed = True
    while changed:  # smallest label over open devices; storing nodes spoil their group
        changed = False
        for j in range(nd):
            d = cl_devs[d0 + j]
            if dispatch.is_shut(d, devices):
                continue
            u = devices_lu[d]
            v = devices_ld[d]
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


@njit(cache=True, inline="always")
def _given_heads(c, cmode, cl, nodes, nv, h_cut, given):
    """The head [m] each node ``i`` of cluster ``c`` is held at in place of its continuity
    (a reservoir's, a tank's at its top or admitting air, a DVCM cavity's vapour head, a
    pocket's cut-off head ``h_cut``) into ``given[i]``, as :func:`solve_cluster`'s node
    rows hold it; NaN where the node's continuity decides, and only there do its devices'
    flows enter a continuity row. Set once per pass (``h_cut``, ``Nodes.lim`` and the
    cavities change only between passes), not per device and Newton iteration."""
    cl_nodes = cl.nodes
    cl_noff = cl.noff
    nodes_Hres = nodes.Hres
    nodes_h_hi = nodes.h_hi
    nodes_h_lo = nodes.h_lo
    nodes_lim = nodes.lim
    nodes_type = nodes.type
    n0 = cl_noff[c]
    for i in range(cl_noff[c + 1] - n0):
        g = cl_nodes[n0 + i]
        if nodes_type[g] == RESERVOIR:
            given[i] = nodes_Hres[g]
        elif nodes_type[g] == TANK:
            lim = nodes_lim[g]
            given[i] = nodes_h_hi[g] if lim == 1 else nodes_h_lo[g] if lim == -2 else np.nan
        elif cmode == DVCM and nv[g, NV_FIX] > 0.0:
            given[i] = nv[g, NV_HV]
        else:
            given[i] = h_cut[i]


@njit(cache=True, inline="always")
def _tank_row(i, g, h, dt, nodes, f):
    """Tank ``g``'s continuity row (cluster node ``i``) in :func:`solve_cluster` at head
    ``h`` [m], with storage, into ``f[i]``; returns its derivative in ``h``. At its bottom
    (``Nodes.lim`` -1) with the level held at ``h_lo`` (outlet shut). A tank held at its
    top (1) or admitting air (-2) has its head given instead (:func:`_given_heads`: the
    overflow or the air takes what its continuity leaves; ``tank_admitting``: the admitted
    air is storage below the bottom)."""
    nodes_lim = nodes.lim
    level = max(nodes.H[g], nodes.h_lo[g])
    if nodes_lim[g] == -1:
        f[i] = nodes.Cn[g] - nodes.S[g] * h - nodes.area[g] * (nodes.h_lo[g] - level) / dt \
            - nodes.qx[g]
        return -nodes.S[g]
    f[i] = nodes.Cn[g] - nodes.S[g] * h - nodes.area[g] * (h - level) / dt - nodes.qx[g] \
        - nodes.air[g] / dt
    return -nodes.S[g] - nodes.area[g] / dt


@njit(cache=True, inline="always")
def _tank_overflow(c, i, g, dt, cl, nodes, devices, x):
    """Overflow [m³/s] of tank ``g`` (node ``i`` of cluster ``c``) at the unknowns ``x``:
    0 unless at its top; there the inflow of its pipes and devices less what it stores
    up to its top from its level at the step's start (``Nodes.H``; admitted air below)."""
    if nodes.lim[g] != 1:
        return 0.0
    hi = nodes.h_hi[g]
    level = max(nodes.H[g], nodes.h_lo[g])
    return _tank_inflow(c, i, g, hi, cl, nodes, devices, x) \
        - nodes.area[g] * (hi - level) / dt - nodes.air[g] / dt


@njit(cache=True, inline="always")
def _tank_air(c, i, g, dt, cl, nodes, devices, x):
    """Air [m³] in the outlet of tank ``g`` (node ``i`` of cluster ``c``) at the step's
    end, at the unknowns ``x``, were it admitting air (head ``h_lo``): what it held, plus
    the net outflow of its pipes and devices beyond what its level gave down to ``h_lo``
    (``tank_admitting``)."""
    lo = nodes.h_lo[g]
    level = max(nodes.H[g], lo)
    return nodes.air[g] + nodes.area[g] * (lo - level) \
        - dt * _tank_inflow(c, i, g, lo, cl, nodes, devices, x)


@njit(cache=True, inline="always")
def _tank_inflow(c, i, g, h, cl, nodes, devices, x):
    """Net inflow [m³/s] of tank ``g``'s pipes and devices (node ``i`` of cluster ``c``)
    at head ``h`` [m] and the device flows of the unknowns ``x``."""
    q = nodes.Cn[g] - nodes.S[g] * h - nodes.qx[g]
    nn = cl.noff[c + 1] - cl.noff[c]
    d0 = cl.doff[c]
    for j in range(cl.doff[c + 1] - d0):
        d = cl.devs[d0 + j]
        if devices.lu[d] == i:
            q -= x[nn + j]
        if devices.ld[d] == i:
            q += x[nn + j]
    return q


@njit(cache=True, inline="always")
def _tank_limits_switch(c, dt, cl, nodes, devices, x):
    """After a solve of cluster ``c`` (unknowns ``x``): put its tanks at or off their
    limits (``Nodes.lim``), as check valves switch. True if any tank switched."""
    changed = False
    n0 = cl.noff[c]
    for i in range(cl.noff[c + 1] - n0):
        g = cl.nodes[n0 + i]
        if nodes.type[g] != TANK:
            continue
        lim = nodes.lim[g]
        if lim == 1:
            new = 1 if _tank_overflow(c, i, g, dt, cl, nodes, devices, x) >= 0.0 else 0
        elif lim == -1:
            new = -1 if x[i] <= nodes.h_lo[g] else 0
        elif lim == -2:  # until the air it admitted is expelled
            new = -2 if _tank_air(c, i, g, dt, cl, nodes, devices, x) > 0.0 else 0
        elif x[i] > nodes.h_hi[g]:
            new = 1
        elif x[i] < nodes.h_lo[g]:
            new = -2 if nodes.admit[g] == 1 else -1
        else:
            new = 0
        if new != lim:
            nodes.lim[g] = new
            changed = True
    return changed


@njit(cache=True, inline="always")
def _tank_tally(g, dt, nodes):
    """Count a step of tank ``g`` at a limit, add its overflow (``Nodes.out``) and take
    the air in its outlet at the step's end (``Nodes.air_new``)."""
    if nodes.lim[g] == 1:
        nodes.n_top[g] += 1
        nodes.spill[g] += nodes.out[g] * dt
    elif nodes.lim[g] < 0:
        nodes.n_bottom[g] += 1
    if nodes.admit[g] == 1:
        nodes.air[g] = nodes.air_new[g]
        nodes.air_max[g] = max(nodes.air_max[g], nodes.air_new[g])


@njit(cache=True, inline="always")
def _system_rows(c0, c1, nn, nd, devs, chain, devices_ld, devices_type, om):
    """Number the unknowns of a cluster (``nn`` nodes, devices ``devs``, its lumped pipes
    ``chain[2 r]``, ``chain[2 r + 1]`` for r in [c0, c1): first section's place in
    ``devs``, sections) in the linear system of its Newton iteration: ``om[k]`` the row
    and column of unknown k, -1 if it is not in the system. In: the nodes' heads and the
    devices' flows in their order, less each lumped pipe's section flows and inner heads
    (eliminated along the chain, :func:`_condense_chains`), then the speeds of the kinds
    that have one (``dispatch.has_speed``; the others' speed row is the identity
    α = α_old, whose Newton step is -(α - α_old)). Returns the system's size; without
    lumped pipes and speeds the numbering is the identity, so the system is the full one
    less its identity rows, which elimination with partial pivoting never touched."""
    for k in range(nn + nd):
        om[k] = 0
    for r in range(c0, c1):
        j0 = chain[2 * r]
        for k in range(chain[2 * r + 1]):
            om[nn + j0 + k] = -1
            if k < chain[2 * r + 1] - 1:
                om[devices_ld[devs[j0 + k]]] = -1
    count = 0
    for k in range(nn + nd):
        if om[k] == 0:
            om[k] = count
            count += 1
    for j in range(nd):
        if dispatch.has_speed(devices_type[devs[j]]):
            om[nn + nd + j] = count
            count += 1
        else:
            om[nn + nd + j] = -1
    return count


@njit(cache=True, inline="always")
def _condense_chains(c0, c1, chain, nn, devs, rows, given, devices_lu, devices_ld, om, f,
                     ch, a):
    """Eliminate each lumped pipe r in [c0, c1) of a cluster (``chain[2 r]`` the place of
    its first section in ``devs``, ``chain[2 r + 1]`` its m sections) from the Newton
    step: its 2 m - 1 unknowns q_1, h_1, q_2, ..., h_(m-1), q_m (the sections' flows, the
    heads of its inner nodes).

    Along the pipe the Jacobian is tridiagonal (elements.rigid_column: a section's row
    couples its flow to its two end heads, an inner node's continuity its head to the
    flows on either side), coupled to the rest only through its end nodes e0, e1. Its
    rows T y = r - u0 Δh_e0 - u1 Δh_e1 are solved by a forward sweep and back
    substitution without pivoting (the pivots keep the sign of the diagonal, all negative,
    and do not shrink: the -dQ/dt and storage terms; their reciprocals are kept in
    ``ch[CH_B]``), for the right-hand side r (``f``,
    in place: w) and the unit vectors at either end (z0, z1), in O(m). Into the end
    nodes' continuity rows of ``a`` and ``ch[CH_RHS]`` goes what the pipe's end flows,
    y = w - fu z0 Δh_e0 - fd z1 Δh_e1, put there: the pipe as one two-port with its exact
    derivatives. :func:`_expand_chains` gives y once the end heads' steps are known.
    (Index arithmetic inline, no helper per unknown: each call of a compiled function
    with an array argument is an atomic reference count.)"""
    ch_b = ch[CH_B]
    z0 = ch[CH_Z0]
    z1 = ch[CH_Z1]
    rhs = ch[CH_RHS]
    for r in range(c0, c1):
        j0 = chain[2 * r]
        m = chain[2 * r + 1]
        prev = nn + j0
        ch_b[prev] = 1.0 / rows[j0, dispatch.ROW_FQ]  # the pivots' reciprocals
        z0[prev] = 1.0
        up = rows[j0, dispatch.ROW_FD]  # row prev's derivative in the next unknown
        for t in range(1, 2 * m - 1):
            j = j0 + t // 2
            if t % 2 == 0:  # section j's flow
                k = nn + j
                diag = rows[j, dispatch.ROW_FQ]
                low = rows[j, dispatch.ROW_FU]
                nxt = rows[j, dispatch.ROW_FD]
            else:  # the inner node after section j (its diagonal set with its row)
                k = devices_ld[devs[j]]
                diag = ch_b[k]
                free = np.isnan(given[k])
                low = 1.0 if free else 0.0
                nxt = -1.0 if free else 0.0
            w = low * ch_b[prev]
            ch_b[k] = 1.0 / (diag - w * up)
            f[k] -= w * f[prev]
            z0[k] = -w * z0[prev]
            up = nxt
            prev = k
        last = nn + j0 + m - 1
        f[last] *= ch_b[last]
        z0[last] *= ch_b[last]
        z1[last] = ch_b[last]
        after = last
        for t in range(2 * m - 3, -1, -1):
            j = j0 + t // 2
            if t % 2 == 0:
                k = nn + j
                up = rows[j, dispatch.ROW_FD]
            else:
                k = devices_ld[devs[j]]
                up = -1.0 if np.isnan(given[k]) else 0.0
            f[k] = (f[k] - up * f[after]) * ch_b[k]
            z0[k] = (z0[k] - up * z0[after]) * ch_b[k]
            z1[k] = -up * z1[after] * ch_b[k]
            after = k
        first = nn + j0
        o0 = om[devices_lu[devs[j0]]]
        o1 = om[devices_ld[devs[j0 + m - 1]]]
        fu = rows[j0, dispatch.ROW_FU]
        fd = rows[j0 + m - 1, dispatch.ROW_FD]
        if np.isnan(given[devices_lu[devs[j0]]]):  # e0's continuity loses q_1
            a[o0, o0] += fu * z0[first]
            a[o0, o1] += fd * z1[first]
            rhs[o0] += f[first]
        if np.isnan(given[devices_ld[devs[j0 + m - 1]]]):  # e1's gains q_m
            a[o1, o0] -= fu * z0[last]
            a[o1, o1] -= fd * z1[last]
            rhs[o1] -= f[last]


@njit(cache=True, inline="always")
def _expand_chains(c0, c1, chain, nn, devs, rows, devices_lu, devices_ld, f, ch):
    """The Newton step of each lumped pipe's eliminated unknowns (:func:`_condense_chains`)
    into ``f``, from its end heads' steps (in ``f`` already)."""
    z0 = ch[CH_Z0]
    z1 = ch[CH_Z1]
    for r in range(c0, c1):
        j0 = chain[2 * r]
        m = chain[2 * r + 1]
        s0 = rows[j0, dispatch.ROW_FU] * f[devices_lu[devs[j0]]]
        s1 = rows[j0 + m - 1, dispatch.ROW_FD] * f[devices_ld[devs[j0 + m - 1]]]
        for t in range(2 * m - 1):
            j = j0 + t // 2
            k = nn + j if t % 2 == 0 else devices_ld[devs[j]]
            f[k] -= s0 * z0[k] + s1 * z1[k]


@njit(cache=True)
def solve_cluster(c, t, dt, nodes, devices, cl, surge, models, s):
    """Newton solve of cluster ``c`` of nodes joined by devices; writes heads, flows,
    speeds (the engine's tables, ``transient.state``; ``s`` the :class:`Scratch`).

    Unknowns: the head of every cluster node, then every device's flow, then every
    device's speed ratio (a trivial identity for all but pumps and turbines); each
    device's two equations come from its kind (``elements.dispatch.cluster_rows``).
    Returns True on convergence. Each Newton step solves a smaller linear system
    (:func:`_system_rows`): the identity rows of the speeds are left out, and each lumped
    pipe's section flows and inner heads are eliminated along its chain in O(sections)
    (:func:`_condense_chains`), so the dense solve (``gauss_solve``) sees the pipe as one
    two-port between its end nodes; its cost does not grow with the pipe's sections.
    With a cavity model: a junction pinned at vapour (DVCM, nv[g, NV_FIX]) is held at its
    vapour head; a DGCM junction's free gas adds (C3/(H - H_v) - E)/(ψ dt) to its
    continuity. A junction with lumped pipes' compliance (``Nodes.cap``, rigid-column
    devices, ``elements.rigid_column``) stores cap dH/dt (BDF2, ``rigid_column.rate``).
    A junction with a surge device loses the device's flow; its head is kept within the
    bracket [sd_lo, sd_hi] its residual's signs give (a relief valve's flow is
    convex, then concave in the head: plain Newton steps can cycle).
    A pocket (``_find_pockets``: junctions that store nothing, cut off from the rest by
    shut devices) has no head of its own: its first node takes the head ``cut_off_head``
    gives (``h_cut``, NaN elsewhere) in place of its continuity, which the others' then
    imply, so the pocket drains to zero pressure through its orifices or keeps its head;
    the solve fails if a fixed demand is drawn in a pocket, which nothing can supply. A
    shut pilot valve's port at a one-node pocket joins its control chamber: the pocket
    starts from the chamber's head ``n_pocket`` (NaN elsewhere).
    """
    cl_devs = cl.devs
    cl_doff = cl.doff
    cl_nodes = cl.nodes
    cl_noff = cl.noff
    devices_Q = devices.Q
    devices_alpha = devices.alpha
    devices_cstart = devices.cstart
    devices_ctime = devices.ctime
    devices_cv = devices.cv
    devices_cvs = devices.cvs
    devices_ld = devices.ld
    devices_lu = devices.lu
    models_mode = models.mode
    models_nv = models.nv
    models_par = models.par
    nodes_Cn = nodes.Cn
    nodes_H = nodes.H
    nodes_S = nodes.S
    nodes_ko = nodes.ko
    nodes_out = nodes.out
    nodes_qd = nodes.qd
    nodes_qx = nodes.qx
    nodes_type = nodes.type
    nodes_z = nodes.z
    nodes_cap = nodes.cap
    nodes_h_back = nodes.h_back
    s_a = s.a
    s_f = s.f
    s_group = s.group
    s_h_cut = s.h_cut
    s_n_pocket = s.n_pocket
    s_sd_hi = s.sd_hi
    s_sd_lo = s.sd_lo
    s_x = s.x
    surge_at_node = surge.at_node
    surge_kind = surge.kind
    surge_par = surge.par
    surge_st = surge.st
    nv = models_nv
    cmode = models_mode[1]
    psi = models_par[0]
    a = s_a
    x = s_x
    f = s_f
    sd_lo = s_sd_lo
    sd_hi = s_sd_hi
    h_cut = s_h_cut
    given = s.given
    rows = s.rows
    group = s_group
    n0 = cl_noff[c]
    nn = cl_noff[c + 1] - n0
    d0 = cl_doff[c]
    nd = cl_doff[c + 1] - d0
    n = nn + 2 * nd
    devs = cl_devs[d0:d0 + nd]
    cl_chain = cl.chain
    c0 = cl.coff[c]
    c1 = cl.coff[c + 1]
    om = s.om
    ch = s.ch
    ch_b = ch[CH_B]
    rhs = ch[CH_RHS]
    m_sys = _system_rows(c0, c1, nn, nd, devs, cl_chain, devices_ld, devices.type, om)
    only_rigid = nd > 0
    for j in range(nd):
        only_rigid = only_rigid and om[nn + j] < 0
    devices_k = devices.k
    devices_inert = devices.inert
    devices_q_prev = devices.q_prev
    devices_q_prev2 = devices.q_prev2
    has_tank = False
    for i in range(nn):
        g = cl_nodes[n0 + i]
        x[i] = nodes_H[g]
        if only_rigid and nodes_cap[g] > 0.0:  # lumped pipes alone: the Newton starts
            x[i] = 2.0 * nodes_H[g] - nodes_h_back[g]  # from the heads and flows
        has_tank = has_tank or nodes_type[g] == TANK  # extrapolated over the step
    for j in range(nd):
        d = cl_devs[d0 + j]
        x[nn + j] = 2.0 * devices_Q[d] - devices_q_prev2[d] if only_rigid else devices_Q[d]
        x[nn + nd + j] = devices_alpha[d]
    for _ in range(4):  # check-valve state passes
        converged = False
        for i in range(nn):
            sd_lo[i] = -np.inf
            sd_hi[i] = np.inf
            h_cut[i] = np.nan
        may_pocket = False  # (the test of _find_pockets, without handing it the families)
        for i in range(nn):
            g = cl_nodes[n0 + i]
            may_pocket = may_pocket or _pipeless(
                nodes_type[g], nodes_S[g], nodes_cap[g], surge_at_node[g],
                (cmode == DVCM and nv[g, NV_FIX] > 0.0) or (cmode == DGCM and nv[g, NV_C3] > 0.0))
        if may_pocket and _find_pockets(c, cmode, cl, nodes, surge, nv, devices, group):
            for i in range(nn):
                if group[i] < 0:
                    continue
                g = cl_nodes[n0 + i]
                if abs(nodes_qd[g]) > CUT_OFF_FLOW:
                    return False  # a fixed demand with no supply left
                if group[i] == i:
                    h_cut[i] = nodes_H[g] if np.isnan(s_n_pocket[g]) else s_n_pocket[g]
            for i in range(nn):
                if group[i] >= 0:
                    g = cl_nodes[n0 + i]
                    h_cut[group[i]] = cut_off_head(h_cut[group[i]], nodes_ko[g], nodes_z[g])
        _given_heads(c, cmode, cl, nodes, nv, h_cut, given)
        for _it in range(60):
            for i in range(n):
                f[i] = 0.0
            for i in range(m_sys):
                for j in range(m_sys):
                    a[i, j] = 0.0
            for i in range(nn):
                g = cl_nodes[n0 + i]
                h = x[i]
                kind = nodes_type[g]
                if not np.isnan(given[i]):  # held (_given_heads): a reservoir, a tank at
                    f[i] = h - given[i]  # its top or admitting air, a pinned cavity, a
                    dii = 1.0  #           pocket cut off (its devices carry no flow)
                elif kind == TANK:
                    dii = _tank_row(i, g, h, dt, nodes, f)
                else:
                    qo, dqo = orifice(h - nodes_z[g], nodes_ko[g])
                    f[i] = nodes_Cn[g] - nodes_S[g] * h - nodes_qd[g] - qo - nodes_qx[g]
                    dii = -nodes_S[g] - dqo
                    if nodes_cap[g] > 0.0:  # lumped pipes' compliance (rigid_column)
                        f[i] -= nodes_cap[g] * rate(h, nodes_H[g], nodes_h_back[g], dt)
                        dii -= 1.5 * nodes_cap[g] / dt
                    if surge_at_node[g] >= 0:
                        m = surge_at_node[g]
                        qs, dqs = dispatch.surge_flow(surge_kind[m], h, surge_par[m],
                                                      surge_st[m], dt)
                        f[i] -= qs
                        dii -= dqs
                    if cmode == DGCM:
                        y = max(h - nv[g, NV_HV], GAS_HEAD_FLOOR)
                        pdt = psi * dt
                        ee = nv[g, NV_VOL] + dt * (1.0 - psi) * nv[g, NV_RATE]
                        f[i] += (nv[g, NV_C3] / y - ee) / pdt
                        dii -= nv[g, NV_C3] / (y * y * pdt)
                if om[i] >= 0:
                    a[om[i], om[i]] = dii
                else:  # a lumped pipe's inner node: its row is eliminated along the chain
                    ch_b[i] = dii
            if only_rigid:  # a lumped pipe's chains alone: their rows from arrays
                dispatch.rigid_rows(devs, nn, dt, x, rows, devices_lu, devices_ld,
                                    devices_k, devices_inert, devices_q_prev,
                                    devices_q_prev2)
            elif not dispatch.cluster_rows(devs, nn, dt, x, given, rows, devices):
                return False
            for j in range(nd):
                d = cl_devs[d0 + j]
                iu = devices_lu[d]
                idn = devices_ld[d]
                rq = nn + j
                ra = nn + nd + j
                q = x[rq]
                oq = om[rq]  # -1: a lumped pipe's section, stamped by _condense_chains
                if np.isnan(given[iu]):  # the node's continuity decides: the flow enters
                    f[iu] -= q
                    if oq >= 0:
                        a[om[iu], oq] -= 1.0
                if np.isnan(given[idn]):
                    f[idn] += q
                    if oq >= 0:
                        a[om[idn], oq] += 1.0
                f[rq] = rows[j, dispatch.ROW_F]
                f[ra] = rows[j, dispatch.ROW_G]
                if oq < 0:
                    continue
                a[oq, om[iu]] += rows[j, dispatch.ROW_FU]
                a[oq, om[idn]] += rows[j, dispatch.ROW_FD]
                a[oq, oq] = rows[j, dispatch.ROW_FQ]
                oa = om[ra]  # -1: no speed (its row the identity α = α_old, step 0)
                if oa >= 0:
                    a[oq, oa] = rows[j, dispatch.ROW_FA]
                    a[oa, oq] = rows[j, dispatch.ROW_GQ]
                    a[oa, oa] = rows[j, dispatch.ROW_GA]
                    a[oa, om[iu]] += rows[j, dispatch.ROW_GU]
                    a[oa, om[idn]] += rows[j, dispatch.ROW_GD]
            for i in range(nn):  # a device node's continuity falls with its head: bracket it
                if surge_at_node[cl_nodes[n0 + i]] >= 0:
                    if f[i] > 0.0:
                        sd_lo[i] = max(sd_lo[i], x[i])
                    else:
                        sd_hi[i] = min(sd_hi[i], x[i])
            for i in range(n):
                f[i] = -f[i]
                if om[i] >= 0:
                    rhs[om[i]] = f[i]
            if c1 > c0:
                _condense_chains(c0, c1, cl_chain, nn, devs, rows, given, devices_lu,
                                 devices_ld, om, f, ch, a)
            if not gauss_solve(a, rhs, m_sys):
                return False
            for i in range(n):
                if om[i] >= 0:
                    f[i] = rhs[om[i]]
            if c1 > c0:
                _expand_chains(c0, c1, cl_chain, nn, devs, rows, devices_lu, devices_ld, f,
                               ch)
            done = True
            for i in range(n):
                x[i] += f[i]
                if (i < nn and surge_at_node[cl_nodes[n0 + i]] >= 0
                        and not sd_lo[i] < x[i] < sd_hi[i]
                        and sd_lo[i] > -np.inf and sd_hi[i] < np.inf):  # bisect its bracket
                    mid = 0.5 * (sd_lo[i] + sd_hi[i])
                    f[i] = mid - (x[i] - f[i])  # the step actually taken
                    x[i] = mid
                if cmode == DGCM and i < nn:  # free gas: stay above the vapour head
                    hv = nv[cl_nodes[n0 + i], NV_HV]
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
            d = cl_devs[d0 + j]
            if devices_cv[d] == 0:
                continue
            q = x[nn + j]
            if devices_cvs[d] == 1:
                if q < 0.0 and devices_ctime[d] > 0.0:
                    if devices_cstart[d] == np.inf:
                        devices_cstart[d] = t  # the disc starts to travel shut: flow may
                        #                        reverse
                elif q < 0.0:
                    devices_cvs[d] = 0
                    x[nn + j] = 0.0
                    changed = True
            else:
                drive = x[devices_lu[d]] - x[devices_ld[d]] + \
                    dispatch.reopen_drive(d, x[nn + nd + j], devices)
                if drive > 1e-9:
                    dispatch.reopen(d, devices)
                    changed = True
        if has_tank:
            changed = _tank_limits_switch(c, dt, cl, nodes, devices, x) or changed
        if not changed:
            break
    for i in range(nn):
        g = cl_nodes[n0 + i]
        if nodes_type[g] == TANK:  # its overflow and air from the level at the step's start
            nodes_out[g] = _tank_overflow(c, i, g, dt, cl, nodes, devices, x)
            nodes.air_new[g] = _tank_air(c, i, g, dt, cl, nodes, devices, x) \
                if nodes.lim[g] == -2 else 0.0
        nodes_H[g] = x[i]
        if nodes_type[g] == JUNCTION:
            qo, _ = orifice(x[i] - nodes_z[g], nodes_ko[g])
            nodes_out[g] = nodes_qd[g] + qo
        elif nodes_type[g] == TANK and nodes.lim[g] == 1:
            nodes_H[g] = nodes.h_hi[g]  # held there (the Newton's x to its tolerance)
        elif nodes_type[g] == TANK and nodes.lim[g] == -2:
            nodes_H[g] = nodes.h_lo[g]
    for j in range(nd):
        d = cl_devs[d0 + j]
        devices_Q[d] = x[nn + j]
        devices_alpha[d] = x[nn + nd + j]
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


@njit(cache=True, inline="always")
def dynamic_in_cluster(c, cl, devices):
    """Whether cluster ``c`` holds a device with internal dynamics (a pilot valve)."""
    cl_devs = cl.devs
    cl_doff = cl.doff
    devices_type = devices.type
    found = False
    for j in range(cl_doff[c], cl_doff[c + 1]):
        found = found or dispatch.is_dynamic(devices_type[cl_devs[j]])
    return found


@njit(cache=True)
def advance_dynamic(dt, nodes, devices, pilots, surge, s):
    """Advance every dynamic device's internal state over the step at the last heads (once
    every other device has its state for the step) and add its side flows to its nodes'
    ``qx``. A shut valve whose port is a pocket of no volume is advanced with the pocket
    joining its control chamber (``pilot_valve.advance_at_pockets``)."""
    devices_k = devices.k
    devices_nd = devices.nd
    devices_nu = devices.nu
    devices_pilot = devices.pilot
    devices_type = devices.type
    nodes_H = nodes.H
    nodes_qx = nodes.qx
    nodes_z = nodes.z
    pilots_par = pilots.par
    pilots_side = pilots.side
    pilots_z = pilots.z
    s_n_pocket = s.n_pocket
    s_pilot_p = s.pilot_p
    s_pilot_z0 = s.pilot_z0
    s_z_before = s.z_before
    s_z_save = s.z_save
    for d in range(devices_type.shape[0]):
        if not dispatch.is_dynamic(devices_type[d]):
            continue
        j = devices_pilot[d]
        iu = devices_nu[d]
        idn = devices_nd[d]
        par = pilots_par[j]
        p1 = pilot.pressure_of(nodes_H[iu], nodes_z[iu], par)
        p2 = pilot.pressure_of(nodes_H[idn], nodes_z[idn], par)
        s_n_pocket[iu] = np.nan
        s_n_pocket[idn] = np.nan
        s_z_before[:] = pilots_z[j]
        s_pilot_z0[j, :] = pilots_z[j, :]
        s_pilot_p[j, 0] = p1
        s_pilot_p[j, 1] = p2
        k, q_feed, q_pilot, _ = pilot.advance(pilots_z[j], p1, p2, par, dt)
        devices_k[d] = k
        if k == np.inf:  # shut: a port at a pocket of no volume passes no side flow
            at_in = _pocket(iu, nodes, surge, devices)
            at_out = _pocket(idn, nodes, surge, devices)
            if at_in or at_out:
                pilots_z[j, :] = s_z_before
                k, q_feed, q_pilot, p1, p2 = pilot.advance_at_pockets(
                    pilots_z[j], p1, p2, par, dt, at_in, at_out, s_z_save)
                devices_k[d] = k
                rho_g = par[pilot.RHO] * G
                if at_in:
                    s_n_pocket[iu] = nodes_z[iu] + p1 / rho_g
                if at_out:
                    s_n_pocket[idn] = nodes_z[idn] + p2 / rho_g
                s_pilot_p[j, :] = np.nan  # a valve at a pocket is not recoupled
        pilots_side[j, 0] = q_feed
        pilots_side[j, 1] = q_pilot
        nodes_qx[iu] += q_feed
        nodes_qx[idn] -= q_pilot


@njit(cache=True)
def recouple_dynamic(c, dt, nodes, devices, pilots, cl, s):
    """One pass of the implicit coupling of the dynamic devices of cluster ``c`` with the
    network.

    If the port pressures the cluster solve just found differ from those the valves were
    advanced with (``s.pilot_p``) by more than PILOT_COUPLING_TOL, each valve is advanced
    again over the step from its state at the step's start (``s.pilot_z0``) at the new
    pressures, its resistance and side flows are replaced, and the cluster's heads and
    speeds are put back to the step's start for the next solve. Returns True when nothing
    had to be redone."""
    cl_devs = cl.devs
    cl_doff = cl.doff
    devices_k = devices.k
    devices_nd = devices.nd
    devices_nu = devices.nu
    devices_pilot = devices.pilot
    devices_type = devices.type
    nodes_H = nodes.H
    nodes_qx = nodes.qx
    nodes_z = nodes.z
    pilots_par = pilots.par
    pilots_side = pilots.side
    pilots_z = pilots.z
    s_pilot_p = s.pilot_p
    s_pilot_z0 = s.pilot_z0
    converged = True
    for jj in range(cl_doff[c], cl_doff[c + 1]):
        d = cl_devs[jj]
        if not dispatch.is_dynamic(devices_type[d]):
            continue
        j = devices_pilot[d]
        tol = pilot.pressure_of(PILOT_COUPLING_TOL, 0.0, pilots_par[j])
        p1 = pilot.pressure_of(nodes_H[devices_nu[d]], nodes_z[devices_nu[d]], pilots_par[j])
        p2 = pilot.pressure_of(nodes_H[devices_nd[d]], nodes_z[devices_nd[d]], pilots_par[j])
        if abs(p1 - s_pilot_p[j, 0]) > tol or abs(p2 - s_pilot_p[j, 1]) > tol:
            converged = False
    if converged:
        return True
    for jj in range(cl_doff[c], cl_doff[c + 1]):
        d = cl_devs[jj]
        if not dispatch.is_dynamic(devices_type[d]):
            continue
        j = devices_pilot[d]
        if np.isnan(s_pilot_p[j, 0]):  # shut at a pocket: its step stands as solved
            continue
        iu = devices_nu[d]
        idn = devices_nd[d]
        p1 = pilot.pressure_of(nodes_H[iu], nodes_z[iu], pilots_par[j])
        p2 = pilot.pressure_of(nodes_H[idn], nodes_z[idn], pilots_par[j])
        pilots_z[j, :] = s_pilot_z0[j, :]
        k, q_feed, q_pilot, _ = pilot.advance(pilots_z[j], p1, p2, pilots_par[j], dt)
        nodes_qx[iu] += q_feed - pilots_side[j, 0]
        nodes_qx[idn] -= q_pilot - pilots_side[j, 1]
        pilots_side[j, 0] = q_feed
        pilots_side[j, 1] = q_pilot
        s_pilot_p[j, 0] = p1
        s_pilot_p[j, 1] = p2
        devices_k[d] = k
    _restore_cluster(c, cl, nodes, devices, s)
    return False


@njit(cache=True, inline="always")
def _save_cluster(c, cl, nodes, devices, s):
    """Keep cluster ``c``'s heads and speed ratios before a solve that may be redone."""
    cl_devs = cl.devs
    cl_doff = cl.doff
    cl_nodes = cl.nodes
    cl_noff = cl.noff
    devices_alpha = devices.alpha
    nodes_H = nodes.H
    s_al_save = s.al_save
    s_h_save = s.h_save
    for i in range(cl_noff[c + 1] - cl_noff[c]):
        s_h_save[i] = nodes_H[cl_nodes[cl_noff[c] + i]]
    for j in range(cl_doff[c + 1] - cl_doff[c]):
        s_al_save[j] = devices_alpha[cl_devs[cl_doff[c] + j]]


@njit(cache=True, inline="always")
def _restore_cluster(c, cl, nodes, devices, s):
    """Put back what :func:`_save_cluster` kept."""
    cl_devs = cl.devs
    cl_doff = cl.doff
    cl_nodes = cl.nodes
    cl_noff = cl.noff
    devices_alpha = devices.alpha
    nodes_H = nodes.H
    s_al_save = s.al_save
    s_h_save = s.h_save
    for i in range(cl_noff[c + 1] - cl_noff[c]):
        nodes_H[cl_nodes[cl_noff[c] + i]] = s_h_save[i]
    for j in range(cl_doff[c + 1] - cl_doff[c]):
        devices_alpha[cl_devs[cl_doff[c] + j]] = s_al_save[j]


@njit(cache=True, inline="always")
def _lumped_only(c, cl_noff, cl_nodes, cl_doff, cl_devs, nodes_type, nodes_cap,
                 surge_at_node, devices_type, devices_cv):
    """Whether cluster ``c`` is lumped pipes alone between junctions that store their
    compliance (``Nodes.cap`` > 0, so none is a pocket) and reservoirs: no tank, no surge
    device, no check valve. :func:`_solve_lumped_clusters` solves such a cluster as
    :func:`solve_cluster` does, from arrays bound once a step."""
    for k in range(cl_noff[c], cl_noff[c + 1]):
        g = cl_nodes[k]
        if surge_at_node[g] >= 0:
            return False
        if not (nodes_type[g] == RESERVOIR or (nodes_type[g] == JUNCTION
                                               and nodes_cap[g] > 0.0)):
            return False
    for k in range(cl_doff[c], cl_doff[c + 1]):
        d = cl_devs[k]
        if devices_type[d] != RIGID or devices_cv[d] != 0:
            return False
    return True


@njit(cache=True)
def _solve_lumped_clusters(dt, nodes, devices, cl, surge, s):
    """:func:`solve_cluster` for every cluster of lumped pipes alone (:func:`_lumped_only`;
    the caller has no cavity model): the same operations in the same order on the same
    unknowns, so the same heads and flows to the bit (Net3's and ky10's 20 s pump-trip
    runs: every recorded head, flow and envelope), without the branches such a cluster
    never takes (tanks, pockets, surge devices, cavities, check-valve passes) and the work
    whose result it never reads (the sections' speed rows, identities α = α_old whose step
    is 0; the row slots the chain elimination does not read), and with the families'
    fields bound once a step, not once per cluster (a compiled call counts a reference to
    every field it binds; BWSN-II has 2,074 such clusters). Returns the first cluster that
    did not converge, -1 if all did."""
    cl_noff = cl.noff
    cl_nodes = cl.nodes
    cl_doff = cl.doff
    cl_devs = cl.devs
    cl_coff = cl.coff
    cl_chain = cl.chain
    nodes_type = nodes.type
    nodes_H = nodes.H
    nodes_h_back = nodes.h_back
    nodes_Hres = nodes.Hres
    nodes_Cn = nodes.Cn
    nodes_S = nodes.S
    nodes_z = nodes.z
    nodes_ko = nodes.ko
    nodes_qd = nodes.qd
    nodes_qx = nodes.qx
    nodes_cap = nodes.cap
    nodes_out = nodes.out
    devices_type = devices.type
    devices_cv = devices.cv
    devices_lu = devices.lu
    devices_ld = devices.ld
    devices_k = devices.k
    devices_inert = devices.inert
    devices_Q = devices.Q
    devices_q_prev = devices.q_prev
    devices_q_prev2 = devices.q_prev2
    surge_at_node = surge.at_node
    a = s.a
    x = s.x
    f = s.f
    om = s.om
    ch = s.ch
    given = s.given
    rows = s.rows
    ch_b = ch[CH_B]
    rhs = ch[CH_RHS]
    for c in range(cl_noff.shape[0] - 1):
        if not _lumped_only(c, cl_noff, cl_nodes, cl_doff, cl_devs, nodes_type, nodes_cap,
                            surge_at_node, devices_type, devices_cv):
            continue
        n0 = cl_noff[c]
        nn = cl_noff[c + 1] - n0
        d0 = cl_doff[c]
        nd = cl_doff[c + 1] - d0
        n = nn + nd  # (a section's speed row is the identity α = α_old: left out)
        devs = cl_devs[d0:d0 + nd]
        c0 = cl_coff[c]
        c1 = cl_coff[c + 1]
        m_sys = _system_rows(c0, c1, nn, nd, devs, cl_chain, devices_ld, devices_type, om)
        for i in range(nn):  # the Newton starts from the heads and flows extrapolated
            g = cl_nodes[n0 + i]
            x[i] = nodes_H[g]
            if nodes_cap[g] > 0.0:
                x[i] = 2.0 * nodes_H[g] - nodes_h_back[g]
            given[i] = nodes_Hres[g] if nodes_type[g] == RESERVOIR else np.nan
        for j in range(nd):
            d = cl_devs[d0 + j]
            x[nn + j] = 2.0 * devices_Q[d] - devices_q_prev2[d]
        converged = False
        for _it in range(60):  # (every residual is set below: f needs no clearing)
            for i in range(m_sys):
                for j in range(m_sys):
                    a[i, j] = 0.0
            for i in range(nn):
                g = cl_nodes[n0 + i]
                h = x[i]
                if not np.isnan(given[i]):
                    f[i] = h - given[i]
                    dii = 1.0
                else:
                    qo, dqo = orifice(h - nodes_z[g], nodes_ko[g])
                    f[i] = nodes_Cn[g] - nodes_S[g] * h - nodes_qd[g] - qo - nodes_qx[g]
                    dii = -nodes_S[g] - dqo
                    if nodes_cap[g] > 0.0:
                        f[i] -= nodes_cap[g] * rate(h, nodes_H[g], nodes_h_back[g], dt)
                        dii -= 1.5 * nodes_cap[g] / dt
                if om[i] >= 0:
                    a[om[i], om[i]] = dii
                else:
                    ch_b[i] = dii
            for j in range(nd):  # every section's flow is eliminated along its chain
                d = cl_devs[d0 + j]
                iu = devices_lu[d]
                idn = devices_ld[d]
                q = x[nn + j]
                res, fu, fd, fq = rigid_column.flow_row(q, devices_q_prev[d],
                                                        devices_q_prev2[d], x[iu], x[idn],
                                                        devices_k[d], devices_inert[d], dt)
                rows[j, dispatch.ROW_FU] = fu  # the slots _condense_chains and
                rows[j, dispatch.ROW_FD] = fd  # _expand_chains read
                rows[j, dispatch.ROW_FQ] = fq
                if np.isnan(given[iu]):
                    f[iu] -= q
                if np.isnan(given[idn]):
                    f[idn] += q
                f[nn + j] = res
            for i in range(n):
                f[i] = -f[i]
                if om[i] >= 0:
                    rhs[om[i]] = f[i]
            _condense_chains(c0, c1, cl_chain, nn, devs, rows, given, devices_lu,
                             devices_ld, om, f, ch, a)
            if not gauss_solve(a, rhs, m_sys):
                return c
            for i in range(n):
                if om[i] >= 0:
                    f[i] = rhs[om[i]]
            _expand_chains(c0, c1, cl_chain, nn, devs, rows, devices_lu, devices_ld, f, ch)
            done = True
            for i in range(n):
                x[i] += f[i]
                tol = 1e-10 if i < nn else 1e-13 + 1e-10 * abs(x[i])
                if not abs(f[i]) <= tol:
                    done = False
            if done:
                converged = True
                break
        if not converged:
            return c
        for i in range(nn):
            g = cl_nodes[n0 + i]
            nodes_H[g] = x[i]
            if nodes_type[g] == JUNCTION:
                qo, _ = orifice(x[i] - nodes_z[g], nodes_ko[g])
                nodes_out[g] = nodes_qd[g] + qo
        for j in range(nd):
            devices_Q[cl_devs[d0 + j]] = x[nn + j]
    return -1


@njit(cache=True)
def _solve_clusters(t, dt, nodes, devices, cl, surge, models, pilots, s):
    """Solve every device cluster for the step ending at ``t`` [s], each iterated with
    its dynamic devices and its cavities; returns the first cluster that did not
    converge, -1 if all did. (One call per step, the loop over clusters inside: a family
    passed to a compiled function is reference-counted field by field on each call.)"""
    cl_nodes = cl.nodes
    cl_noff = cl.noff
    cl_doff = cl.doff
    cl_devs = cl.devs
    models_mode = models.mode
    nodes_type = nodes.type
    nodes_cap = nodes.cap
    devices_type = devices.type
    devices_cv = devices.cv
    surge_at_node = surge.at_node
    pilots_z = pilots.z
    cmode = models_mode[1]
    dynamic = pilots_z.shape[0] > 0
    lean = cmode == NO_CAVITY  # clusters of lumped pipes alone: _solve_lumped_clusters
    if lean:
        failed = _solve_lumped_clusters(dt, nodes, devices, cl, surge, s)
        if failed >= 0:
            return failed
    for c in range(cl_noff.shape[0] - 1):
        if lean and _lumped_only(c, cl_noff, cl_nodes, cl_doff, cl_devs, nodes_type,
                                 nodes_cap, surge_at_node, devices_type, devices_cv):
            continue
        if cmode == DVCM or dynamic:  # the cluster may be solved again: keep its state
            _save_cluster(c, cl, nodes, devices, s)
        ok = solve_cluster(c, t, dt, nodes, devices, cl, surge, models, s)
        if ok and dynamic and dynamic_in_cluster(c, cl, devices):
            for _it in range(PILOT_COUPLING_ITERATIONS):
                if recouple_dynamic(c, dt, nodes, devices, pilots, cl, s):
                    break
                ok = solve_cluster(c, t, dt, nodes, devices, cl, surge, models, s)
                if not ok:
                    break
        if ok and cmode != NO_CAVITY:
            for _pass in range(2 * (cl_noff[c + 1] - cl_noff[c]) + 2):
                if cmode == DGCM or not cavity_cluster(c, dt, cl, nodes, devices, models,
                                                       False):
                    break
                _restore_cluster(c, cl, nodes, devices, s)
                ok = solve_cluster(c, t, dt, nodes, devices, cl, surge, models, s)
                if not ok:
                    break
            if ok:
                cavity_cluster(c, dt, cl, nodes, devices, models, True)
        if not ok:
            return c
        for k in range(cl_noff[c], cl_noff[c + 1]):
            if nodes_type[cl_nodes[k]] == TANK:
                _tank_tally(cl_nodes[k], dt, nodes)
    return -1


@njit(cache=True, inline="always")
def _inputs(t, nodes, devices, sc):
    """The time-dependent inputs at time ``t`` [s]: schedules of demands, orifices,
    reservoir heads, openings and pump speeds; each device's own per-step update."""
    devices_alpha_set = devices.alpha_set
    devices_k = devices.k
    devices_kfull = devices.kfull
    devices_koff = devices.koff
    devices_speed_sched = devices.speed_sched
    devices_tau = devices.tau
    devices_tau_sched = devices.tau_sched
    devices_type = devices.type
    nodes_Cn = nodes.Cn
    nodes_H = nodes.H
    nodes_cap = nodes.cap
    nodes_h_back = nodes.h_back
    nodes_h_start = nodes.h_start
    nodes_Hres = nodes.Hres
    nodes_Hres_sched = nodes.Hres_sched
    nodes_ko = nodes.ko
    nodes_ko0 = nodes.ko0
    nodes_ko_sched = nodes.ko_sched
    nodes_qd = nodes.qd
    nodes_qd_sched = nodes.qd_sched
    nodes_qx = nodes.qx
    nodes_type = nodes.type
    sc_off = sc.off
    sc_t = sc.t
    sc_v = sc.v
    for i in range(nodes_type.shape[0]):
        if nodes_qd_sched[i] >= 0:
            nodes_qd[i] = schedule_value(nodes_qd_sched[i], t, sc_off, sc_t, sc_v)
        if nodes_ko_sched[i] >= 0:
            nodes_ko[i] = nodes_ko0[i] + schedule_value(nodes_ko_sched[i], t, sc_off, sc_t,
                                                        sc_v)
        if nodes_Hres_sched[i] >= 0:
            nodes_Hres[i] = schedule_value(nodes_Hres_sched[i], t, sc_off, sc_t, sc_v)
        nodes_Cn[i] = 0.0
        nodes_qx[i] = 0.0
        if nodes_cap[i] > 0.0:  # a lumped pipe's node: its heads of the last two steps
            nodes_h_back[i] = nodes_h_start[i]
            nodes_h_start[i] = nodes_H[i]
    for d in range(devices_type.shape[0]):
        if devices_tau_sched[d] >= 0:
            devices_tau[d] = schedule_value(devices_tau_sched[d], t, sc_off, sc_t, sc_v)
            devices_k[d] = resistance(devices_tau[d], devices_kfull[d], devices_koff[d])
    if devices_type.shape[0] > 0:  # after the openings: a check valve's disc overrides
        dispatch.pre_step(t, devices)
    for d in range(devices_type.shape[0]):
        if devices_speed_sched[d] >= 0:
            devices_alpha_set[d] = schedule_value(devices_speed_sched[d], t, sc_off, sc_t,
                                                  sc_v)


@njit(cache=True, inline="always")
def _pipe_nodes(dt, nodes, models, surge):
    """Heads of the nodes joined only by pipes (junction, reservoir, tank within its levels,
    its overflow in ``Nodes.out``), then their cavities and surge devices."""
    models_mode = models.mode
    nodes_Cn = nodes.Cn
    nodes_H = nodes.H
    nodes_Hres = nodes.Hres
    nodes_S = nodes.S
    nodes_area = nodes.area
    nodes_cluster = nodes.cluster
    nodes_ko = nodes.ko
    nodes_out = nodes.out
    nodes_qd = nodes.qd
    nodes_type = nodes.type
    nodes_z = nodes.z
    surge_kind = surge.kind
    for i in range(nodes_type.shape[0]):
        if nodes_cluster[i] >= 0:
            continue
        kind = nodes_type[i]
        if kind == JUNCTION:
            h = junction_head(nodes_Cn[i], nodes_S[i], nodes_qd[i], nodes_ko[i], nodes_z[i])
            qo, _ = orifice(h - nodes_z[i], nodes_ko[i])
            nodes_out[i] = nodes_qd[i] + qo
            nodes_H[i] = h
        elif kind == RESERVOIR:
            nodes_H[i] = nodes_Hres[i]
        elif kind == TANK and nodes.admit[i] == 1:
            h, lim, spill, air = tank_admitting(nodes_H[i], nodes.air[i], nodes_Cn[i],
                                                nodes_S[i], nodes_area[i], dt, nodes.h_lo[i],
                                                nodes.h_hi[i])
            nodes_H[i] = h
            nodes.lim[i] = lim
            nodes_out[i] = spill
            nodes.air_new[i] = air
            _tank_tally(i, dt, nodes)
        elif kind == TANK:
            h, lim, spill = tank_limited(nodes_H[i], nodes_Cn[i], nodes_S[i], nodes_area[i],
                                         dt, nodes.h_lo[i], nodes.h_hi[i])
            nodes_H[i] = h
            nodes.lim[i] = lim
            nodes_out[i] = spill
            if lim != 0:
                _tank_tally(i, dt, nodes)
    if models_mode[1] != NO_CAVITY:
        cavity_junctions(dt, nodes, models)
    if surge_kind.shape[0] > 0:
        device_junctions(dt, nodes, surge)


@njit(cache=True, inline="always")
def _record(row, rec, off, nodes, devices, pilots, models, sg, qb):
    """Row ``row`` of the recorder (``qb``: the flows of the step just taken)."""
    devices_Q = devices.Q
    devices_alpha = devices.alpha
    devices_pilot = devices.pilot
    models_mode = models.mode
    models_nv = models.nv
    nodes_H = nodes.H
    nodes_out = nodes.out
    pilots_side = pilots.side
    pilots_z = pilots.z
    rec_A = rec.A
    rec_H = rec.H
    rec_Qd = rec.Qd
    rec_Qe = rec.Qe
    rec_Qs = rec.Qs
    rec_cav = rec.cav
    rec_devs = rec.devs
    rec_nodes = rec.nodes
    rec_out = rec.out
    rec_pilot = rec.pilot
    rec_pipes = rec.pipes
    rec_sd = rec.sd
    sg_kind = sg.kind
    sg_par = sg.par
    sg_st = sg.st
    for j in range(rec_nodes.shape[0]):
        rec_H[row, j] = nodes_H[rec_nodes[j]]
        rec_out[row, j] = nodes_out[rec_nodes[j]]
    for j in range(rec_pipes.shape[0]):
        p = rec_pipes[j]
        rec_Qs[row, j] = qb[off[p]]
        rec_Qe[row, j] = qb[off[p + 1] - 1]
    for j in range(rec_devs.shape[0]):
        dd = rec_devs[j]
        rec_Qd[row, j] = devices_Q[dd]
        if devices_pilot[dd] >= 0:  # the valve's inlet flow: main flow plus feed
            rec_Qd[row, j] += pilots_side[devices_pilot[dd], 0]
        rec_A[row, j] = devices_alpha[dd]
    z = pilots_z
    for j in range(z.shape[0]):
        for c in range(z.shape[1]):
            rec_pilot[row, j, c] = z[j, c]
        rec_pilot[row, j, z.shape[1]] = pilots_side[j, 0]
        rec_pilot[row, j, z.shape[1] + 1] = pilots_side[j, 1]
    if models_mode[1] != NO_CAVITY:
        for j in range(rec_nodes.shape[0]):
            rec_cav[row, j] = models_nv[rec_nodes[j], NV_VOL]
    for m in range(sg_kind.shape[0]):
        r0, r1, r2 = dispatch.surge_record(sg_kind[m], sg_par[m], sg_st[m])
        rec_sd[row, m, 0] = r0
        rec_sd[row, m, 1] = r1
        rec_sd[row, m, 2] = r2


@njit(cache=True)
def advance(step0, n_steps, dt, e, err):
    """Advance the whole network ``n_steps`` steps from step index ``step0``.

    ``e`` is the :class:`~hydronet.transient.state.Engine`; its arrays are updated in
    place; on return the current state is in ``e.points.H``, ``e.points.Q`` (the scratch
    buffers Hn, Qn are swapped internally). ``err`` receives (code, step, element index);
    the return value is the code (TRIGGERED: a control fired after step ``err[1]``, whose
    index is ``err[2]``; the steps after it are not taken).
    """
    pipes = e.pipes
    pts = e.points
    nodes = e.nodes
    devices = e.devices
    models = e.models
    env = e.envelopes
    e_pilots = e.pilots
    e_surge = e.surge
    e_recorder = e.recorder
    e_clusters = e.clusters
    e_schedules = e.schedules
    rec_every = e.recorder.every
    has_dynamic = e.pilots.z.shape[0] > 0
    pipes_B = pipes.B
    pipes_CM = pipes.CM
    pipes_CP = pipes.CP
    pipes_R = pipes.R
    pipes_chunks = pipes.chunks
    pipes_iB = pipes.iB
    pipes_nd = pipes.nd
    pipes_nu = pipes.nu
    pipes_off = pipes.off
    pts_H = pts.H
    pts_Hn = pts.Hn
    pts_Q = pts.Q
    pts_Qn = pts.Qn
    pts_h_max = pts.h_max
    pts_h_min = pts.h_min
    nodes_Cn = nodes.Cn
    nodes_H = nodes.H
    nodes_type = nodes.type
    models_mode = models.mode
    models_nv = models.nv
    models_nv_t = models.nv_t
    models_par = models.par
    models_pt = models.pt
    models_pt_t = models.pt_t
    models_uf = models.uf
    models_w_e = models.w_e
    models_w_g = models.w_g
    models_w_y = models.w_y
    models_w_yu = models.w_yu
    env_h_max = env.h_max
    env_h_min = env.h_min
    env_step_max = env.step_max
    env_step_min = env.step_min
    p_off = pipes_off
    n_nodes = nodes_type.shape[0]
    n_pipes = p_off.shape[0] - 1
    n_clusters = e_clusters.noff.shape[0] - 1
    n_devices = devices.type.shape[0]
    s = scratch_for(e_clusters.size, e_clusters.solved, n_nodes, e_pilots.z)
    H = pts_H
    Q = pts_Q
    Ha, Qa, Hb, Qb = pts_H, pts_Q, pts_Hn, pts_Qn
    flipped = False
    fmode = models_mode[0]
    cmode = models_mode[1]
    psi = models_par[0]
    pt = models_pt
    nv = models_nv
    watch_every = e.watch.every[0]
    triggers = e.triggers
    has_triggers = triggers.kind.shape[0] > 0
    code = OK
    for step in range(step0, step0 + n_steps):
        if watch_every > 0 and step % watch_every == 0:
            watch_sample(step, Ha, e.watch, True)
        t = (step + 1) * dt
        _inputs(t, nodes, devices, e_schedules)
        if has_dynamic:
            advance_dynamic(dt, nodes, devices, e_pilots, e_surge, s)
        # 1. boundary characteristics of every pipe
        if fmode == QUASI_STEADY and cmode == NO_CAVITY:
            for p in range(n_pipes):
                ib = pipes_iB[p]
                r = pipes_R[p]
                k0 = p_off[p]
                kn = p_off[p + 1] - 1
                q = Qa[k0 + 1]
                cm = q - Ha[k0 + 1] * ib - r * ib * q * abs(q)
                q = Qa[kn - 1]
                cp = q + Ha[kn - 1] * ib - r * ib * q * abs(q)
                pipes_CM[p] = cm
                pipes_CP[p] = cp
                nodes_Cn[pipes_nu[p]] -= cm
                nodes_Cn[pipes_nd[p]] += cp
            # 2. interior points (on several threads if the run shares them out)
            if pipes_chunks.shape[0] > 1:
                pipe_interiors_parallel(pipes_chunks, p_off, pipes_B, pipes_iB, pipes_R, Ha,
                                        Qa, Hb, Qb, pts_h_max, pts_h_min)
            else:
                pipe_interiors(p_off, pipes_B, pipes_iB, pipes_R, Ha, Qa, Hb, Qb, pts_h_max,
                               pts_h_min)
        else:
            boundary_characteristics_x(fmode, cmode, p_off, pipes_B, pipes_iB, pipes_R,
                                       pipes_nu, pipes_nd, pipes_CM, pipes_CP, nodes_Cn, Ha,
                                       Qa, Qb, models_uf, models_w_y, models_w_yu, pt)
            pipe_interiors_x(fmode, cmode, psi, dt, p_off, pipes_B, pipes_iB, pipes_R, Ha, Qa,
                             Hb, Qb, pts_h_max, pts_h_min, models_uf, models_w_y,
                             models_w_yu, pt, models_pt_t)
        # 3. nodes
        _pipe_nodes(dt, nodes, models, e_surge)
        c = -1
        if n_clusters > 0:  # (a family handed over costs its reference counts: not for none)
            c = _solve_clusters(t, dt, nodes, devices, e_clusters, e_surge, models, e_pilots,
                                s)
        if c >= 0:
            err[0] = NO_CONVERGENCE
            err[1] = step
            err[2] = c
            if flipped:
                H[:] = Ha
                Q[:] = Qa
            return NO_CONVERGENCE
        if n_devices > 0:
            dispatch.commit(devices, nodes_H)
        sg = e_surge
        for m in range(sg.kind.shape[0]):
            dispatch.surge_commit(sg.kind[m], nodes_H[sg.node[m]], sg.par[m], sg.st[m], dt)
        for i in range(n_nodes):
            h = nodes_H[i]
            if not abs(h) < HEAD_LIMIT:
                err[0] = BAD_HEAD
                err[1] = step
                err[2] = i
                if flipped:
                    H[:] = Ha
                    Q[:] = Qa
                return BAD_HEAD
            if h > env_h_max[i]:
                env_h_max[i] = h
                env_step_max[i] = step + 1
            if h < env_h_min[i]:
                env_h_min[i] = h
                env_step_min[i] = step + 1
        if cmode != NO_CAVITY:
            cavity_node_tally(nodes_type, nv, models_nv_t)
        # 4. pipe ends
        for p in range(n_pipes):
            k0 = p_off[p]
            kn = p_off[p + 1] - 1
            ib = pipes_iB[p]
            h = nodes_H[pipes_nu[p]]
            Hb[k0] = h
            Qb[k0] = pipes_CM[p] + h * ib
            pts_h_max[k0] = max(pts_h_max[k0], h)
            pts_h_min[k0] = min(pts_h_min[k0], h)
            h = nodes_H[pipes_nd[p]]
            Hb[kn] = h
            Qb[kn] = pipes_CP[p] - h * ib
            pts_h_max[kn] = max(pts_h_max[kn], h)
            pts_h_min[kn] = min(pts_h_min[kn], h)
            if cmode != NO_CAVITY:
                pt[CV_QUO, k0] = pt[CV_QU, k0]
                pt[CV_QUO, kn] = pt[CV_QU, kn]
                pt[CV_QU, k0] = Qb[k0]
                pt[CV_QU, kn] = Qb[kn]
                # the end points mirror their node's cavity (read by Brunone's model)
                pt[CV_VOL, k0] = nv[pipes_nu[p], NV_VOL]
                pt[CV_VT, k0] = nv[pipes_nu[p], NV_VT]
                pt[CV_VOL, kn] = nv[pipes_nd[p], NV_VOL]
                pt[CV_VT, kn] = nv[pipes_nd[p], NV_VT]
        if fmode == WEIGHTING:
            weighting_update(cmode, p_off, Qb, Qa, models_w_e, models_w_g, models_w_y,
                             models_w_yu, pt)
        # 5. recording
        if (step + 1) % rec_every == 0:
            _record((step + 1) // rec_every, e_recorder, p_off, nodes, devices,
                    e_pilots, models, e_surge, Qb)
        Ha, Hb = Hb, Ha
        Qa, Qb = Qb, Qa
        flipped = not flipped
        if has_triggers:  # 6. controls
            k = first_fired(t, nodes_H, triggers)
            if k >= 0:
                err[0] = TRIGGERED
                err[1] = step
                err[2] = k
                code = TRIGGERED
                break
    if flipped:
        previous = Qb.copy() if fmode == BRUNONE else Qb[:0]
        H[:] = Ha
        Q[:] = Qa
        if fmode == BRUNONE:  # ∂Q/∂t of the next block needs the previous step's flows
            pts_Qn[:] = previous
    return code


# ---------------------------------------------------------------- unsteady friction, cavities
#
# Used only when a run selects an unsteady friction model or a cavity model (Models.mode:
# elements.registry's codes); the quasi-steady path above is untouched. Each model's
# compiled update is in its module (elements.unsteady_friction, elements.cavity, which
# also name the slots of the packed rows, see transient.state.Models); here the pipe ends
# and the choice of update. Unused arrays are (·, 1) placeholders (nv: (1, 7)).


@njit(cache=True)
def boundary_characteristics_x(fmode, cmode, p_off, p_B, p_iB, p_R, p_nu, p_nd, p_CM, p_CP,
                               n_Cn, Ha, Qa, Qo, p_uf, w_y, w_yu, pt):
    """Step 1 of :func:`advance` with unsteady friction and/or cavities: each pipe's C- at
    its start and C+ at its end (the upstream-side flow of a cavitating neighbour), with
    the friction model's U there (``unsteady_friction.end_losses``). With Brunone's model
    ``p_iB`` is 1/B' (see :func:`pipe_interiors_x`)."""
    last = w_y.shape[0] - 1
    cavities = cmode != NO_CAVITY
    weighting = fmode == WEIGHTING
    for p in range(p_off.shape[0] - 1):
        b = p_B[p]
        ib = p_iB[p]
        r = p_R[p]
        rl = p_uf[p, 2]
        k0 = p_off[p]
        kn = p_off[p + 1] - 1
        u_start, u_end = uf.end_losses(
            fmode, p, p_uf, b, k0, kn, Qa, Qo,
            (w_yu if cavities else w_y)[last, k0 + 1] if weighting else 0.0,
            w_y[last, kn - 1] if weighting else 0.0,
            cavities and pt[CV_VOL, k0] > pt[CV_VT, k0],
            cavities and pt[CV_VOL, kn] > pt[CV_VT, kn])
        q = pt[CV_QU, k0 + 1] if cavities else Qa[k0 + 1]
        big_cm = Ha[k0 + 1] - b * q + (r * abs(q) + rl) * q
        big_cm += u_start
        q = Qa[kn - 1]
        big_cp = Ha[kn - 1] + b * q - (r * abs(q) + rl) * q
        big_cp -= u_end
        cm = -big_cm * ib
        cp = big_cp * ib
        p_CM[p] = cm
        p_CP[p] = cp
        n_Cn[p_nu[p]] -= cm
        n_Cn[p_nd[p]] += cp


@njit(cache=True)
def pipe_interiors_x(fmode, cmode, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin,
                     p_uf, w_y, w_yu, pt, pt_t):
    """Interior points with unsteady friction and/or a cavity model at every point: the
    update of the run's models (elements.unsteady_friction, elements.cavity).

    ``Qn`` holds the flows of the previous step on entry (the engine's double buffer) and
    the new flows on return; Q is the downstream-side flow of a cavitating point,
    ``pt[CV_QU]`` its upstream-side flow. Weighting models act at the characteristics'
    feet. Brunone's model is centred on the new point P so that it couples no values of
    the two interleaved meshes of the Courant-1 grid (an odd-even sawtooth otherwise):
    ΔQ_t = (Q_P - Q_P,old)/2 over 2 dt, ΔQ_x = (Q_B - Q_A)/2 across P, which makes both
    characteristics' slope B' = B (1 + k/2) = 1/p_iB."""
    last = w_y.shape[0] - 1
    if cmode == NO_CAVITY:
        uf.liquid_interiors(fmode, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin, p_uf,
                            w_y)
    elif fmode == BRUNONE:
        cavity.brunone_cavity_interiors(cmode == DVCM, psi, dt, p_off, p_B, p_iB, p_R, H, Q,
                                        Hn, Qn, Hmax, Hmin, p_uf, pt, pt_t)
    elif cmode == DVCM:
        cavity.dvcm_interiors(fmode == WEIGHTING, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn,
                              Qn, Hmax, Hmin, p_uf, w_y[last], w_yu[last], pt, pt_t)
    else:
        cavity.dgcm_interiors(fmode == WEIGHTING, psi, dt, p_off, p_B, p_iB, p_R, H, Q, Hn,
                              Qn, Hmax, Hmin, p_uf, w_y[last], w_yu[last], pt, pt_t)


@njit(cache=True, fastmath=FAST)
def watch_sample(step, H, w, count):
    """Sample every point's head ``H`` [m] at ``step`` against the watched limits ``w``
    (:class:`~hydronet.transient.state.Watch`): its sampled extremes and their steps, and
    with ``count`` the steps beyond each limit and the first sample beyond (branch-free
    selects, so the loop vectorises)."""
    n = w.h_max.shape[0]
    h_max = w.h_max
    h_min = w.h_min
    step_max = w.step_max
    step_min = w.step_min
    for k in range(n):
        h = H[k]
        up = h > h_max[k]
        down = h < h_min[k]
        step_max[k] = step if up else step_max[k]
        step_min[k] = step if down else step_min[k]
        h_max[k] = h if up else h_max[k]
        h_min[k] = h if down else h_min[k]
    if count:
        active = w.active
        weight = min(w.every[0], w.every[1] - step)  # the sample's steps, cut at the end
        if active[0]:
            _tally(step, weight, H, w.limit[0], w.beyond[0], w.first[0], n, True)
        if active[1]:
            _tally(step, weight, H, w.limit[1], w.beyond[1], w.first[1], n, False)
        if active[2]:
            _tally(step, weight, H, w.limit[2], w.beyond[2], w.first[2], n, False)


@njit(cache=True, fastmath=FAST, inline="always")
def _tally(step, weight, H, limit, beyond, first, n, upper):
    """Add ``weight`` steps to the points beyond ``limit`` [m] (above it if ``upper``,
    else below) and note the step of the first sample beyond."""
    for k in range(n):
        out = H[k] > limit[k] if upper else H[k] < limit[k]
        beyond[k] += weight if out else 0
        first[k] = step if (out and first[k] < 0) else first[k]


@njit(cache=True)
def weighting_update(cmode, p_off, Qnew, Qold, w_e, w_g, w_y, w_yu, pt):
    """Advance every point's weighting-function terms by the step's flow change (with a
    cavity model also those of the upstream-side flow)."""
    uf.weighting_terms_step(p_off, Qnew, Qold, w_e, w_g, w_y)
    if cmode != NO_CAVITY:
        uf.weighting_terms_step(p_off, pt[CV_QU], pt[CV_QUO], w_e, w_g, w_yu)


@njit(cache=True)
def cavity_junctions(dt, nodes, models):
    """Cavities at junctions joined only by pipes (their liquid head already in H)."""
    models_mode = models.mode
    models_nv = models.nv
    models_par = models.par
    nodes_Cn = nodes.Cn
    nodes_H = nodes.H
    nodes_S = nodes.S
    nodes_cluster = nodes.cluster
    nodes_ko = nodes.ko
    nodes_out = nodes.out
    nodes_qd = nodes.qd
    nodes_type = nodes.type
    nodes_z = nodes.z
    nv = models_nv
    cmode = models_mode[1]
    psi = models_par[0]
    for i in range(nodes_type.shape[0]):
        if nodes_cluster[i] >= 0 or nodes_type[i] != JUNCTION or nv[i, NV_HV] == -np.inf:
            continue  # (a node with a surge device has no cavity model)
        hv = nv[i, NV_HV]
        if cmode == DVCM:
            if nv[i, NV_VOL] > 0.0 or nodes_H[i] < hv:
                qo, _ = orifice(hv - nodes_z[i], nodes_ko[i])
                r_in = nodes_Cn[i] - nodes_S[i] * hv - nodes_qd[i] - qo
                new, rate = cavity.dvcm_volume(r_in, nv[i, NV_VOL], nv[i, NV_RATE], psi, dt)
                if new > 0.0:
                    nodes_H[i] = hv
                    nodes_out[i] = nodes_qd[i] + qo
                else:
                    nodes_H[i] = max(nodes_H[i], hv)
                nv[i, NV_VOL] = new
                nv[i, NV_RATE] = rate
        else:
            h, vg, rate = dgcm_junction(nodes_Cn[i], nodes_S[i], nodes_qd[i], nodes_ko[i],
                                        nodes_z[i], hv, nv[i, NV_C3], nv[i, NV_VOL],
                                        nv[i, NV_RATE], psi, dt, nodes_H[i])
            nodes_H[i] = h
            qo, _ = orifice(h - nodes_z[i], nodes_ko[i])
            nodes_out[i] = nodes_qd[i] + qo
            nv[i, NV_VOL] = vg
            nv[i, NV_RATE] = rate


@njit(cache=True)
def cavity_cluster(c, dt, cl, nodes, devices, models, commit):
    """After a cluster solve: DVCM pins junctions that fell below vapour and releases
    collapsed cavities (returns True if any changed: solve again); with ``commit`` and no
    change the cavities' volumes are stored. DGCM stores each junction's gas volume."""
    cl_devs = cl.devs
    cl_doff = cl.doff
    cl_nodes = cl.nodes
    cl_noff = cl.noff
    devices_Q = devices.Q
    devices_nd = devices.nd
    devices_nu = devices.nu
    models_mode = models.mode
    models_nv = models.nv
    models_par = models.par
    nodes_Cn = nodes.Cn
    nodes_H = nodes.H
    nodes_S = nodes.S
    nodes_ko = nodes.ko
    nodes_qd = nodes.qd
    nodes_qx = nodes.qx
    nodes_type = nodes.type
    nodes_z = nodes.z
    nv = models_nv
    cmode = models_mode[1]
    psi = models_par[0]
    changed = False
    for i in range(cl_noff[c], cl_noff[c + 1]):
        g = cl_nodes[i]
        if nodes_type[g] != JUNCTION:
            continue
        hv = nv[g, NV_HV]
        if cmode == DGCM:
            vg, rate = cavity.dgcm_gas(max(nodes_H[g] - hv, GAS_HEAD_FLOOR), nv[g, NV_C3],
                                       nv[g, NV_VOL], nv[g, NV_RATE], psi, dt)
            nv[g, NV_VOL] = vg
            nv[g, NV_RATE] = rate
            continue
        if nv[g, NV_FIX] > 0.0:
            qo, _ = orifice(hv - nodes_z[g], nodes_ko[g])
            r_in = nodes_Cn[g] - nodes_S[g] * hv - nodes_qd[g] - qo - nodes_qx[g]
            for jj in range(cl_doff[c], cl_doff[c + 1]):
                d = cl_devs[jj]
                if devices_nu[d] == g:
                    r_in -= devices_Q[d]
                if devices_nd[d] == g:
                    r_in += devices_Q[d]
            new, rate = cavity.dvcm_volume(r_in, nv[g, NV_VOL], nv[g, NV_RATE], psi, dt)
            if new <= 0.0:
                nv[g, NV_FIX] = 0.0
                changed = True
            elif commit:
                nv[g, NV_VOL] = new
                nv[g, NV_RATE] = rate
        elif nodes_H[g] < hv:
            nv[g, NV_FIX] = 1.0
            changed = True
        elif commit:
            nv[g, NV_VOL] = 0.0
            nv[g, NV_RATE] = 0.0
    return changed


cavity_node_tally = cavity.node_tally  # (the model's own bookkeeping, by node)


# ---------------------------------------------------------------- surge devices


@njit(cache=True)
def device_junctions(dt, nodes, sg):
    """Heads of pipe-only junctions with a surge device: Cn - S H - q_d - q_o(H) - q_s(H) = 0,
    decreasing in H; Newton from the device-free head, bisection if it leaves the bracket."""
    nodes_Cn = nodes.Cn
    nodes_H = nodes.H
    nodes_S = nodes.S
    nodes_cluster = nodes.cluster
    nodes_ko = nodes.ko
    nodes_out = nodes.out
    nodes_qd = nodes.qd
    nodes_z = nodes.z
    sg_kind = sg.kind
    sg_node = sg.node
    sg_par = sg.par
    sg_st = sg.st
    for m in range(sg_kind.shape[0]):
        i = sg_node[m]
        if nodes_cluster[i] >= 0:
            continue
        h = nodes_H[i]
        lo = -HEAD_LIMIT
        hi = HEAD_LIMIT
        for _ in range(100):
            qo, dqo = orifice(h - nodes_z[i], nodes_ko[i])
            qs, dqs = dispatch.surge_flow(sg_kind[m], h, sg_par[m], sg_st[m], dt)
            g = nodes_Cn[i] - nodes_S[i] * h - nodes_qd[i] - qo - qs
            if g > 0.0:
                lo = h
            else:
                hi = h
            h_new = h + g / (nodes_S[i] + dqo + dqs)
            if not lo < h_new < hi:
                h_new = 0.5 * (lo + hi)
            if abs(h_new - h) <= 1e-11 * (1.0 + abs(h)):
                h = h_new
                break
            h = h_new
        qo, _ = orifice(h - nodes_z[i], nodes_ko[i])
        nodes_H[i] = h
        nodes_out[i] = nodes_qd[i] + qo
