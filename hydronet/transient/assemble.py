"""Assemble a Network, its steady state, a grid and the scheduled events into the flat
arrays the compiled kernels advance.

Every coefficient is derived from EPANET's steady snapshot so that, with no event, the
discrete transient equations are satisfied exactly at t = 0:

* pipe friction: R from each pipe's own steady head loss and flow (minor losses folded in);
  pipes without steady flow take the reference friction of ``elements.pipe``;
* junction demand: the steady link flows' imbalance at the node (equal to EPANET's demand
  within its tolerance), so continuity closes to round-off; the largest correction is
  reported in ``Model.demand_correction``; under orifice demands an imbalance below
  ``CUT_OFF_FLOW`` (EPANET's flow noise at a junction without demand) stays fixed;
* valves: the opening τ0 that reproduces the steady head drop (``elements.valve``);
* pumps: the speed ratio α0 at which the four-quadrant characteristic passes through the
  steady operating point (reported beside EPANET's speed setting);
* turbines (a ``francis_turbine`` card on an EPANET valve, a GPV or TCV): the wicket gate
  y0 at which the card's hill chart passes through the steady flow and head drop at
  synchronous speed (``elements.turbine.initial_gate``).

Check-valve pipes get a zero-length check valve at their start, on a virtual node
``<pipe>#cv``; pumps get a discharge check valve unless told otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from scipy.optimize import brentq

from hydronet.elements import cavity as cavity_law
from hydronet.elements import pilot_valve as pilot_law
from hydronet.elements import pipe as pipe_law
from hydronet.elements import pump as pump_law
from hydronet.elements import registry, valve_family
from hydronet.elements import rigid_column as rigid_law
from hydronet.elements import surge_devices as sd_law
from hydronet.elements import turbine as turbine_law
from hydronet.elements import unsteady_friction as uf_law
from hydronet.elements import valve as valve_law
from hydronet.elements.junction import CUT_OFF_FLOW
from hydronet.elements.registry import CHECK, PILOT, PUMP, RIGID, SPEED, TURBINE, VALVE
from hydronet.errors import InputError, ModelError
from hydronet.network.model import Network
from hydronet.steady import SteadyState
from hydronet.transient import grid as grid_law
from hydronet.transient import kernels as K
from hydronet.transient import state as engine_state
from hydronet.transient.grid import Grid
from hydronet.units import G

VELOCITY_FLOOR = 1e-5  # m/s; slower steady flow gives no usable friction estimate
DEMAND_MODELS = ("fixed", "orifice")
FRICTION_MODELS = tuple(registry.FRICTION_KINDS)  # ("quasi-steady", "none", *uf_law.MODELS)
CAVITATION_MODELS = tuple(registry.CAVITY_KINDS)  # (None, *cavity_law.MODELS)


@dataclass
class Model:
    """Everything the kernels need, plus the id maps to turn arrays back into tables."""

    node_ids: list[str]
    pipe_ids: list[str]
    device_ids: list[str]
    device_links: list[str]  # the EPANET link each device stands for
    pipes: engine_state.Pipes  # the engine's tables (transient.state), built from the network
    points: engine_state.Points
    nodes: engine_state.Nodes
    envelopes: engine_state.Envelopes
    devices: engine_state.Devices
    pilots: engine_state.Pilots
    clusters: engine_state.Clusters
    models: engine_state.Models
    pipe_nodes: dict[str, tuple[str, str]]  # pipe -> (start node, end node) after splits
    dropped_pipes: list[str]  # closed at t = 0, held at zero flow
    demand_correction: float = 0.0  # largest |balanced - EPANET| demand [m³/s]
    pump_speed: dict[str, tuple[float, float]] = field(default_factory=dict)  # (EPANET, α0)
    pump_inertia: dict[str, float] = field(default_factory=dict)  # kg·m²
    reference_friction: dict[str, float] = field(default_factory=dict)  # f of pipes without
    #                                         usable steady flow (an estimate, not measured)
    curves: dict[str, valve_family.ValveCurve] = field(default_factory=dict)  # by device
    pilot_ids: list[str] = field(default_factory=list)  # pilot valves, in state-array order
    turbines: dict[str, dict] = field(default_factory=dict)  # turbine -> steady gate, flow
    #                                   [m³/s], head drop [m], torque ratio, power [W]
    surge: engine_state.SurgeDevices | None = None  # set by the run (``surge_devices``)
    node_index: dict[str, int] = field(default_factory=dict)
    device_index: dict[str, int] = field(default_factory=dict)
    pipe_index: dict[str, int] = field(default_factory=dict)  # pipes on the grid
    lumped_pipes: list[str] = field(default_factory=list)  # pipes lumped as rigid columns
    lumped_sections: dict[str, list[int]] = field(default_factory=dict)  # their sections'
    #                        device indices, start to end (the first has the pipe's id)
    lumped_nodes: dict[str, np.ndarray] = field(default_factory=dict)  # the engine nodes
    #                        along each, its start node to its end node


def assemble(net: Network, state: SteadyState, grid: Grid, demand_model: str = "fixed",
             pump_check_valves: bool = True, inline_valves: frozenset[str] = frozenset(),
             started_pumps: frozenset[str] = frozenset(), friction: str = "quasi-steady",
             cavitation: str | None = None, temperature: float = cavity_law.DEFAULT_TEMPERATURE,
             gas_fraction: float = cavity_law.DEFAULT_GAS_FRACTION,
             psi: float = cavity_law.DEFAULT_PSI, duration: float = 20.0) -> Model:
    """Build the kernel arrays for ``net``; the caller then fills in the schedules.

    ``inline_valves`` names pipes that get a fully open, loss-free valve at their end (on a
    virtual node ``<pipe>#valve``), so that a valve event can act on any pipe; the valve
    closes along the orifice law of a gate valve of the pipe's bore. A pump that EPANET has
    off at t = 0 stays isolated (a shut valve, as in EPANET) unless it is in
    ``started_pumps``; then it is a stopped pump behind its check valve. ``friction='none'``
    drops pipe friction (for validation against frictionless analytic answers); the
    initial state is then at rest only where EPANET's head losses are negligible.
    ``friction`` 'brunone', 'zielke' or 'vardy-brown' add unsteady friction to the
    quasi-steady one; ``cavitation`` 'dvcm' or 'dgcm' a cavity model at every point and
    junction, with the vapour pressure at ``temperature`` [°C] and (DGCM) the free-gas void
    fraction ``gas_fraction`` at atmospheric pressure; ``psi`` weights the cavities' new
    growth rate; ``duration`` [s] bounds the weighting functions' fitted range.
    """
    check_models(friction, cavitation, temperature, gas_fraction, psi)
    if demand_model not in DEMAND_MODELS:
        raise InputError(f"demand model must be one of {DEMAND_MODELS}, got {demand_model!r}")
    headloss_model = net.wn.options.hydraulic.headloss
    status = state.status
    flows = state.flow
    heads = state.head

    pipes = net.pipes
    closed = _closed_pipes(net, state)
    open_table = pipes[~closed]
    open_pipes = list(open_table.index)
    dropped = list(pipes.index[closed])
    is_cv = (open_table["status"] == "cv").to_numpy()
    carded = {p for p, c in net.cards.items() if c.model != "check" and p in pipes.index}
    is_inline = open_table.index.isin(list(inline_valves | carded))
    cv_pipes = list(open_table.index[is_cv])
    inline = list(open_table.index[is_inline])
    n_base = len(net.nodes)
    # lumped pipes (``Grid.lumped``): a chain of M rigid-column sections each, M the pipe's
    # best segment count, joined at virtual nodes <pipe>#n1 ... <pipe>#n(M-1)
    lumped = np.zeros(len(open_pipes), bool) if grid.lumped is None else \
        grid.lumped.reindex(open_pipes).to_numpy(dtype=bool)
    sections = np.where(lumped, grid.segments.reindex(open_pipes).to_numpy(), 0)
    inner_ids = [f"{open_pipes[i]}#n{k}" for i in np.flatnonzero(lumped)
                 for k in range(1, int(sections[i]))]
    node_ids = [*net.nodes.index, *(f"{p}#cv" for p in cv_pipes),
                *(f"{p}#valve" for p in inline), *inner_ids]
    nidx = {n: i for i, n in enumerate(node_ids)}
    n_nodes = len(node_ids)

    # ---- pipes (column operations; every index map built once)
    npipe = len(open_pipes)
    starts, ends = open_table["start"].to_numpy(), open_table["end"].to_numpy()
    start_i = _positions(net.nodes.index, starts, "start node")
    end_i = _positions(net.nodes.index, ends, "end node")
    cv_node = n_base + np.arange(len(cv_pipes))  # the virtual nodes <pipe>#cv, <pipe>#valve
    inline_node = n_base + len(cv_pipes) + np.arange(len(inline))
    p_nu, p_nd = start_i.copy(), end_i.copy()
    p_nu[is_cv] = cv_node
    p_nd[is_inline] = inline_node
    pipe_nodes = {pid: (node_ids[u], node_ids[v])
                  for pid, u, v in zip(open_pipes, p_nu, p_nd, strict=True)}
    grid_law.check_pipes(open_table["length"], open_table["wave_speed"],
                         open_table["diameter"])
    seg = grid.segments.reindex(open_pipes).to_numpy()
    seg = np.where(lumped, 1, seg)  # a lumped pipe's R is its whole length's
    d = open_table["diameter"].to_numpy(dtype=float)
    area = math.pi * d * d / 4.0
    p_B = pipe_law.characteristic_impedance(grid.wave_speed.reindex(open_pipes).to_numpy(), d)
    q_pipe = flows.loc[open_pipes].to_numpy(dtype=float)
    he = heads.loc[ends].to_numpy(dtype=float)
    hs = heads.loc[starts].to_numpy(dtype=float)
    hs = np.where(is_cv & ~(q_pipe > 0.0), he, hs)  # check valve shut at t = 0: the pipe stands
    hf = hs - he                                # at its end's head
    from_steady = (np.abs(q_pipe) / area > VELOCITY_FLOOR) & (hf * q_pipe > 0.0)
    p_R = np.empty(npipe)
    p_R[from_steady] = hf[from_steady] / (q_pipe[from_steady] * np.abs(q_pipe[from_steady])) / \
        seg[from_steady]
    reference_friction = {}
    roughness = open_table["roughness"].to_numpy(dtype=float)
    length = open_table["length"].to_numpy(dtype=float)
    for i in np.flatnonzero(~from_steady):  # no usable steady flow: a reference friction
        f = pipe_law.reference_friction_factor(float(d[i]), float(roughness[i]),
                                               headloss_model)
        p_R[i] = pipe_law.segment_resistance(f, length[i] / seg[i], float(d[i]))
        reference_friction[open_pipes[i]] = f
    if friction == "none":
        p_R[:] = 0.0
    # the pipes on the grid (``on``) and the lumped ones, rigid columns among the devices
    on = ~lumped
    moc_pipes = [p for p, k in zip(open_pipes, on, strict=True) if k] if lumped.any() \
        else open_pipes
    e_nu, e_nd, e_B, e_R, e_q = (v[on] for v in (p_nu, p_nd, p_B, p_R, q_pipe))
    e_seg = seg[on]
    p_off = np.concatenate([[0], np.cumsum(e_seg + 1)]).astype(np.int64)
    pipe_of, along = _points_of(p_off)
    H0 = hs[on][pipe_of] + (he - hs)[on][pipe_of] * along / e_seg[pipe_of]
    Q0 = e_q[pipe_of]

    # ---- nodes
    n_type = np.full(n_nodes, K.JUNCTION, np.int64)
    n_z = np.zeros(n_nodes)
    n_H = np.zeros(n_nodes)
    n_area = np.zeros(n_nodes)
    kinds = net.nodes["type"].map({"junction": K.JUNCTION, "reservoir": K.RESERVOIR,
                                   "tank": K.TANK})
    if kinds.isna().any():
        raise ModelError(f"{net.name}: node {kinds.index[kinds.isna()][0]!r} has type "
                         f"{net.nodes['type'][kinds.isna()].iloc[0]!r}; expected junction, "
                         f"reservoir or tank")
    n_type[:n_base] = kinds.to_numpy(dtype=np.int64)
    n_z[:n_base] = net.nodes["elevation"].to_numpy(dtype=float)
    n_H[:n_base] = heads.loc[net.nodes.index].to_numpy(dtype=float)
    tank_diameter = net.nodes["tank_diameter"].to_numpy(dtype=float)
    for i in np.flatnonzero(n_type[:n_base] == K.TANK):
        n_area[i] = math.pi * float(tank_diameter[i]) ** 2 / 4.0
    n_hlo, n_hhi = _tank_levels(net, n_type[:n_base], n_nodes)
    n_admit = _tank_admits(net, nidx, n_nodes)
    n_z[cv_node] = n_z[start_i[is_cv]]
    n_H[cv_node] = np.where(q_pipe[is_cv] > 0.0, n_H[start_i[is_cv]], n_H[end_i[is_cv]])
    n_z[inline_node] = n_z[end_i[is_inline]]
    n_H[inline_node] = n_H[end_i[is_inline]]
    n_S = np.zeros(n_nodes)
    np.add.at(n_S, e_nu, 1.0 / e_B)
    np.add.at(n_S, e_nd, 1.0 / e_B)
    # the lumped pipes' sections: nodes along each (its ends and virtual nodes between,
    # elevation and steady head linear along it), each section's compliance half at each
    # of its ends
    n_cap = np.zeros(n_nodes)
    wave_speed = open_table["wave_speed"].to_numpy(dtype=float)
    zs_l, ze_l = _pipe_end_elevations(n_z, n_type == K.RESERVOIR, start_i, end_i)
    ladders = {}  # pipe -> engine nodes along it, start to end
    next_inner = n_base + len(cv_pipes) + len(inline)
    for i in np.flatnonzero(lumped):
        m = int(sections[i])
        inner = np.arange(next_inner, next_inner + m - 1)
        next_inner += m - 1
        along_pipe = np.arange(1, m) / m
        n_z[inner] = zs_l[i] + (ze_l[i] - zs_l[i]) * along_pipe
        n_H[inner] = hs[i] + (he[i] - hs[i]) * along_pipe
        chain = np.concatenate([[p_nu[i]], inner, [p_nd[i]]]).astype(np.int64)
        ladders[open_pipes[i]] = chain
        half = 0.5 * rigid_law.compliance(float(length[i]) / m, float(d[i]),
                                          float(wave_speed[i]))
        np.add.at(n_cap, chain[:-1], half)
        np.add.at(n_cap, chain[1:], half)

    # ---- devices: valves, pumps, check valves of CV pipes
    dev = _Devices()
    for vid, row in _rows(net.valves):
        q = float(flows[vid])
        card = net.cards.get(vid)
        if card is not None and card.model in valve_family.PILOT_MODELS:
            _add_pilot(net, state, vid, row, card, nidx, dev)
            continue
        if card is not None and card.model in valve_family.TURBINE_MODELS:
            _add_turbine(net, state, vid, row, card, nidx, dev)
            continue
        closed = status[vid] == 0 or row["status"] == "closed"
        k_full = _card_resistance(net, vid, row["diameter"], dev) or \
            valve_law.full_open_resistance(row["diameter"], row["minor_loss"])
        tau0, k_off = valve_law.initial_opening(
            k_full, float(heads[row["start"]] - heads[row["end"]]), q, closed)
        k = math.inf if tau0 <= 0.0 else k_full / tau0**2 + k_off
        dev.add(vid, vid, VALVE, nidx[row["start"]], nidx[row["end"]], q=0.0 if closed else q,
                kfull=k_full, koff=k_off, k=k, tau0=tau0)
    wh_tabs, wb_tabs = [], []
    global_eff = (net.wn.options.energy.global_efficiency or 75.0) / 100.0
    for pid, row in _rows(net.pumps):
        q = float(flows[pid])
        head_gain = float(heads[row["end"]] - heads[row["start"]])
        running = status[pid] != 0 and q > 0.0
        isolated = not running and pid not in started_pumps
        q_r, h_r = pump_law.rated_point(row["curve"], q, head_gain)
        if isolated and not (q_r > 0.0 and h_r > 0.0):
            q_r, h_r = 1.0, 1.0  # never used: the pump stays shut (a POWER pump off at t=0)
        if not (q_r > 0.0 and h_r > 0.0):
            raise ModelError(f"{net.name}: pump {pid!r} has no usable rated point "
                             f"(Q = {q_r}, H = {h_r}); give it a head curve")
        try:
            c = pump_law.head_coefficients(row["curve"], q_r, h_r)
        except InputError as exc:
            raise InputError(f"{net.name}: pump {pid!r}: {exc}") from None
        b = pump_law.torque_coefficients(c)
        opts = net.options.get("pumps", {}).get(pid, {})
        if "suter_theta_deg" in opts:
            wh, wb = pump_law.tables_from_data(opts["suter_theta_deg"], opts["suter_wh"],
                                               opts["suter_wb"])
        else:
            wh, wb = pump_law.suter_tables(c, b)
        tab = len(wh_tabs) * pump_law.SUTER_POINTS
        wh_tabs.append(wh)
        wb_tabs.append(wb)
        eff = row["efficiency"] if row["efficiency"] > 0 else global_eff
        rpm = row["rated_speed_rpm"]
        inertia = row["inertia"] if row["inertia"] > 0 else \
            pump_law.estimated_inertia(q_r, h_r, eff, rpm)
        if running:
            alpha0 = _speed_through(q / q_r, head_gain / h_r, wh, float(row["speed"]))
            if alpha0 is None:
                raise ModelError(f"{net.name}: pump {pid!r}: no speed of its characteristic "
                                 f"passes through the steady point Q = {q:.4g} m³/s, "
                                 f"H = {head_gain:.4g} m")
        else:
            alpha0 = 0.0
        v0 = q / q_r if running else 0.0
        beta0 = pump_law.pump_torque(alpha0, v0, wb, 0)[0]
        dev.add(pid, pid, VALVE if isolated else PUMP, nidx[row["start"]], nidx[row["end"]],
                q=q if running else 0.0, k=math.inf if isolated else 0.0,
                cv=1 if pump_check_valves or not running else 0,
                cvs=1 if running else 0, QR=q_r, HR=h_r, alpha=alpha0,
                beta=beta0, alpha_set=alpha0,
                kspeed=pump_law.speed_decay_rate(q_r, h_r, eff, rpm, inertia), tab=tab)
        dev.pump_speed[pid] = (float(row["speed"]), alpha0)
        dev.pump_inertia[pid] = inertia
    for pid, i in zip(inline, np.flatnonzero(is_inline), strict=True):
        k_full = _card_resistance(net, pid, d[i], dev, f"{pid}#valve") or \
            valve_law.full_open_resistance(d[i], 0.0)
        dev.add(f"{pid}#valve", pid, VALVE, int(p_nd[i]), int(end_i[i]), q=float(q_pipe[i]),
                kfull=k_full, koff=-k_full, k=0.0, tau0=1.0)
    for pid, i in zip(cv_pipes, np.flatnonzero(is_cv), strict=True):
        card = net.cards.get(pid)
        k_full = _card_resistance(net, pid, d[i], dev, f"{pid}#cv") if card is not None \
            else 0.0
        # open, the check valve adds no loss to EPANET's steady state (its K acts only as
        # the disc travels shut): k(τ) = k_full/τ² - k_full
        dev.add(f"{pid}#cv", pid, CHECK, int(start_i[i]), int(p_nu[i]), q=float(q_pipe[i]),
                cv=1, cvs=1 if q_pipe[i] > 0.0 else 0, kfull=k_full, koff=-k_full, k=0.0,
                ctime=card.params["closing_time_s"] if card is not None else 0.0)

    lumped_sections = {}  # pipe -> its sections' device indices, start to end
    for i in np.flatnonzero(lumped):  # rigid columns: the first has the pipe's own id
        pid, m = open_pipes[i], int(sections[i])
        chain = ladders[pid]
        inert = rigid_law.inertance(float(length[i]) / m, float(d[i]))
        lumped_sections[pid] = list(range(len(dev.ids), len(dev.ids) + m))
        for k in range(m):
            dev.add(pid if k == 0 else f"{pid}#c{k + 1}", pid, RIGID, int(chain[k]),
                    int(chain[k + 1]), q=float(q_pipe[i]), k=float(p_R[i]) / m,
                    inert=inert)

    # ---- demands: close the steady continuity exactly
    inflow = np.zeros(n_nodes)  # summed in link order, each link's start then its end
    _add_at_ends(inflow, e_nu, e_nd, -e_q, e_q)
    d_flow = np.array(dev.q, dtype=float)
    _add_at_ends(inflow, np.array(dev.nu, np.int64), np.array(dev.nd, np.int64), -d_flow,
                 d_flow)
    n_qd = np.zeros(n_nodes)
    n_ko0 = np.zeros(n_nodes)
    junctions = np.flatnonzero(n_type[:n_base] == K.JUNCTION)
    q_total = inflow[junctions]
    mismatch = np.abs(q_total - state.demand.loc[net.nodes.index[junctions]].to_numpy(
        dtype=float))
    correction = float(np.max(mismatch, initial=0.0, where=mismatch > 0.0))
    pressure = n_H[junctions] - n_z[junctions]
    emitter = net.nodes["emitter"].to_numpy(dtype=float)[junctions]
    emitting = (emitter > 0) & (pressure > 0)
    q_emit = np.zeros(len(junctions))
    q_emit[emitting] = emitter[emitting] * np.sqrt(pressure[emitting])
    n_ko0[junctions] = emitter
    q_dem = q_total - q_emit
    as_orifice = (q_dem > CUT_OFF_FLOW) & (pressure > 0.0) if demand_model == "orifice" \
        else np.zeros(len(junctions), bool)
    n_ko0[junctions[as_orifice]] += q_dem[as_orifice] / np.sqrt(pressure[as_orifice])
    n_qd[junctions[~as_orifice]] = q_dem[~as_orifice]
    inactive = (n_S == 0.0) & (n_type != K.RESERVOIR)
    has_device = np.zeros(n_nodes, bool)
    has_device[dev.nu] = True
    has_device[dev.nd] = True
    n_type[inactive & ~has_device] = K.INACTIVE

    d_q = np.array(dev.q)
    device_index = {did: j for j, did in enumerate(dev.ids)}
    for j, did in enumerate(dev.pilot_devices):  # the transient carries the main flow
        d_q[device_index[did]] = dev.pilot_q1[j]
    clusters = _clusters(n_nodes, dev, list(lumped_sections.values()))
    c_noff, c_nodes, c_doff, c_devs, n_cluster, d_lu, d_ld, c_coff, c_chain, c_size, \
        c_solved = clusters
    nd = len(dev.ids)
    tank_nodes = n_type == K.TANK  # a tank's share of compliance joins its plan area
    n_area[tank_nodes] += n_cap[tank_nodes]
    n_cap[tank_nodes | (n_type == K.RESERVOIR)] = 0.0
    arrays = dict(
        p_off=p_off, p_B=e_B, p_iB=1.0 / e_B, p_R=e_R, p_nu=e_nu, p_nd=e_nd,
        p_CM=np.zeros(len(moc_pipes)), p_CP=np.zeros(len(moc_pipes)),
        H=H0, Q=Q0, Hn=H0.copy(), Qn=Q0.copy(), Hmax=H0.copy(), Hmin=H0.copy(),
        n_type=n_type, n_S=n_S, n_z=n_z, n_qd=n_qd, n_qd_s=np.full(n_nodes, -1, np.int64),
        n_ko=n_ko0.copy(), n_ko0=n_ko0, n_ko_s=np.full(n_nodes, -1, np.int64),
        n_Hres=n_H.copy(), n_Hres_s=np.full(n_nodes, -1, np.int64), n_area=n_area,
        n_hlo=n_hlo, n_hhi=n_hhi, n_lim=np.zeros(n_nodes, np.int64), n_spill=np.zeros(n_nodes),
        n_ntop=np.zeros(n_nodes, np.int64), n_nbot=np.zeros(n_nodes, np.int64),
        n_admit=n_admit, n_air=np.zeros(n_nodes), n_air_new=np.zeros(n_nodes),
        n_air_max=np.zeros(n_nodes),
        n_cluster=n_cluster, n_H=n_H, n_Cn=np.zeros(n_nodes),
        n_out=np.where(n_type == K.JUNCTION, inflow, 0.0),
        e_max=n_H.copy(), e_min=n_H.copy(), e_tmax=np.zeros(n_nodes, np.int64),
        e_tmin=np.zeros(n_nodes, np.int64),
        d_type=np.array(dev.kind, np.int64), d_lu=d_lu, d_ld=d_ld,
        d_kfull=np.array(dev.kfull), d_koff=np.array(dev.koff),
        d_tau_s=np.full(nd, -1, np.int64), d_k=np.array(dev.k),
        d_cv=np.array(dev.cv, np.int64), d_cvs=np.array(dev.cvs, np.int64),
        d_Q=d_q, d_QR=np.array(dev.QR), d_HR=np.array(dev.HR),
        d_alpha=np.array(dev.alpha), d_beta=np.array(dev.beta),
        d_trip_t=np.full(nd, np.inf), d_tripped=np.zeros(nd, np.int64),
        d_alpha_set=np.array(dev.alpha_set), d_speed_s=np.full(nd, -1, np.int64),
        d_kspeed=np.array(dev.kspeed), d_tab=np.array(dev.tab, np.int64),
        wh=np.concatenate(wh_tabs) if wh_tabs else np.zeros(pump_law.SUTER_POINTS),
        wb=np.concatenate(wb_tabs) if wb_tabs else np.zeros(pump_law.SUTER_POINTS),
        c_noff=c_noff, c_nodes=c_nodes, c_doff=c_doff, c_devs=c_devs, c_coff=c_coff,
        c_chain=c_chain,
        d_tau0=np.array(dev.tau0), d_ctime=np.array(dev.ctime),
        d_cstart=np.full(nd, np.inf), d_nu=np.array(dev.nu, np.int64),
        d_nd=np.array(dev.nd, np.int64), d_pilot=np.array(dev.pilot_index, np.int64),
        pilot_par=np.array(dev.pilot_par).reshape(-1, pilot_law.N_PARAMS),
        pilot_z=np.array(dev.pilot_z).reshape(-1, pilot_law.N_STATE),
        pilot_side=np.array(dev.pilot_side).reshape(-1, 2), n_qx=np.zeros(n_nodes),
        d_tau=np.array(dev.tau0, dtype=float),
        chart=np.concatenate(dev.charts) if dev.charts else np.zeros(2),
        d_inert=np.array(dev.inert, dtype=float), d_qprev=np.array(dev.q, dtype=float),
        d_qprev2=np.array(dev.q, dtype=float), n_cap=n_cap, n_hstart=n_H.copy(),
        n_hback=n_H.copy(),
    )
    arrays["c_size"] = int(c_size)
    arrays["c_solved"] = int(c_solved)
    arrays.update(_extended_arrays(net, grid, moc_pipes, flows, arrays, friction, cavitation,
                                   temperature, gas_fraction, psi, duration))
    families = _families(arrays)
    model = Model(node_ids=node_ids, pipe_ids=moc_pipes, device_ids=dev.ids,
                  device_links=dev.links, **families, pipe_nodes=pipe_nodes,
                  dropped_pipes=dropped, demand_correction=correction,
                  pump_speed=dev.pump_speed, pump_inertia=dev.pump_inertia,
                  curves=dev.curves, pilot_ids=dev.pilot_devices,
                  reference_friction=reference_friction, turbines=dev.turbines)
    model.node_index = nidx
    model.device_index = device_index
    model.pipe_index = {p: i for i, p in enumerate(moc_pipes)}
    model.lumped_pipes = [open_pipes[i] for i in np.flatnonzero(lumped)]
    model.lumped_sections = lumped_sections
    model.lumped_nodes = ladders
    return model

_FAMILY_KEYS = {  # assemble's working names of the arrays -> (family, field)
    "pipes": dict(off="p_off", B="p_B", iB="p_iB", R="p_R", nu="p_nu", nd="p_nd", CM="p_CM",
                  CP="p_CP"),
    "points": dict(H="H", Q="Q", Hn="Hn", Qn="Qn", h_max="Hmax", h_min="Hmin"),
    "nodes": dict(type="n_type", S="n_S", z="n_z", qd="n_qd", qd_sched="n_qd_s", ko="n_ko",
                  ko0="n_ko0", ko_sched="n_ko_s", Hres="n_Hres", Hres_sched="n_Hres_s",
                  area="n_area", h_lo="n_hlo", h_hi="n_hhi", lim="n_lim", spill="n_spill",
                  n_top="n_ntop", n_bottom="n_nbot", admit="n_admit", air="n_air",
                  air_new="n_air_new", air_max="n_air_max", cluster="n_cluster", H="n_H",
                  Cn="n_Cn", out="n_out", qx="n_qx", cap="n_cap", h_start="n_hstart",
                  h_back="n_hback"),
    "envelopes": dict(h_max="e_max", h_min="e_min", step_max="e_tmax", step_min="e_tmin"),
    "devices": dict(type="d_type", nu="d_nu", nd="d_nd", lu="d_lu", ld="d_ld",
                    kfull="d_kfull", koff="d_koff", tau0="d_tau0", tau_sched="d_tau_s",
                    k="d_k", cv="d_cv", cvs="d_cvs", ctime="d_ctime", cstart="d_cstart",
                    Q="d_Q", QR="d_QR", HR="d_HR", alpha="d_alpha", beta="d_beta",
                    alpha_set="d_alpha_set", speed_sched="d_speed_s", trip_t="d_trip_t",
                    tripped="d_tripped", kspeed="d_kspeed", tab="d_tab", suter_wh="wh",
                    suter_wb="wb", pilot="d_pilot", tau="d_tau", chart="chart",
                    inert="d_inert", q_prev="d_qprev", q_prev2="d_qprev2"),
    "pilots": dict(par="pilot_par", z="pilot_z", side="pilot_side"),
    "clusters": dict(noff="c_noff", nodes="c_nodes", doff="c_doff", devs="c_devs",
                     coff="c_coff", chain="c_chain", size="c_size", solved="c_solved"),
    "models": dict(mode="x_mode", par="x_par", uf="p_uf", w_e="w_e", w_g="w_g", w_y="w_y",
                   w_yu="w_yu", pt="pt", pt_t="pt_t", nv="nv", nv_t="nv_t",
                   vapour_gauge_head="vapour_gauge_head"),
}
_FAMILY_TYPES = {name: getattr(engine_state, name.capitalize()) for name in _FAMILY_KEYS}


def _tank_levels(net: Network, base_type: np.ndarray, n_nodes: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Each engine node's lowest and highest head [m]: a tank's elevation plus its minimum
    and maximum level (-inf, inf for every other node)."""
    h_lo = np.full(n_nodes, -np.inf)
    h_hi = np.full(n_nodes, np.inf)
    tank = np.flatnonzero(base_type == K.TANK)
    if len(tank):
        z = net.nodes["elevation"].to_numpy(dtype=float)[tank]
        h_lo[tank] = z + net.nodes["min_level"].to_numpy(dtype=float)[tank]
        h_hi[tank] = z + net.nodes["max_level"].to_numpy(dtype=float)[tank]
    return h_lo, h_hi


def _tank_admits(net: Network, nidx: dict, n_nodes: int) -> np.ndarray:
    """1 at the tanks the sidecar lets admit air at their minimum level (``[tanks.<id>]
    admit_air = true``), 0 elsewhere (int64, per engine node)."""
    admit = np.zeros(n_nodes, np.int64)
    for tid, entry in net.options.get("tanks", {}).items():
        if entry.get("admit_air", False):
            admit[nidx[tid]] = 1
    return admit


def _families(arrays: dict) -> dict:
    """The engine's tables (``transient.state``) from assemble's working arrays, each of
    its one type (``state.fixed``: the compiled kernels are specialised on the types)."""
    return {family: engine_state.fixed(_FAMILY_TYPES[family](
        **{f: arrays[k] for f, k in keys.items()})) for family, keys in _FAMILY_KEYS.items()}



def check_models(friction: str, cavitation: str | None, temperature: float,
                 gas_fraction: float, psi: float) -> None:
    """Raise InputError naming the option if a friction or cavity setting is not usable."""
    if friction not in FRICTION_MODELS:
        raise InputError(f"friction must be one of {FRICTION_MODELS}, got {friction!r}")
    if cavitation not in CAVITATION_MODELS:
        raise InputError(f"cavitation must be one of {CAVITATION_MODELS}, got {cavitation!r}")
    cavity_law.vapour_pressure(temperature)  # checks the temperature
    try:
        psi, gas_fraction = float(psi), float(gas_fraction)
    except (TypeError, ValueError):
        raise InputError(f"cavity_psi and gas_fraction must be numbers, got {psi!r}, "
                         f"{gas_fraction!r}") from None
    if not 0.5 <= psi <= 1.0:
        raise InputError(f"cavity_psi must be within [0.5, 1], got {psi!r}")
    if not 0.0 < gas_fraction < 0.01:
        raise InputError(f"gas_fraction must be a small positive void fraction (< 0.01), "
                         f"got {gas_fraction!r}")


def _extended_arrays(net: Network, grid: Grid, pipes: list[str], flows, arrays: dict,
                     friction: str, cavitation: str | None, temperature: float,
                     gas_fraction: float, psi: float, duration: float) -> dict:
    """The packed arrays of the unsteady friction and cavity models (see kernels.py);
    (1, ·) placeholders for the models not used."""
    fmode = registry.FRICTION_KINDS[friction]
    cmode = registry.CAVITY_KINDS[cavitation]
    hv_gauge = cavity_law.vapour_gauge_head(temperature)
    off = arrays["p_off"]
    n_pts = int(off[-1])
    n_nodes = arrays["n_type"].shape[0]
    dt = grid.dt
    npipe = len(pipes)
    diameter = net.pipes["diameter"].reindex(pipes).to_numpy(dtype=float)
    area = np.pi * diameter**2 / 4.0
    dx = grid.wave_speed.reindex(pipes).to_numpy() * dt
    q_abs = np.abs(flows.loc[pipes].to_numpy(dtype=float))
    reynolds = q_abs / area * diameter / pipe_law.KINEMATIC_VISCOSITY
    p_uf = np.zeros((max(npipe, 1), 3))
    n_terms = 1
    terms = []
    if fmode != K.QUASI_STEADY and friction != "none":
        # laminar pipes: the steady part of an unsteady model is Poiseuille's linear law
        # (the steady state's loss where it flows; Zielke's model assumes it)
        for i in np.flatnonzero(reynolds < pipe_law.LAMINAR_REYNOLDS):
            q0 = q_abs[i]
            poiseuille = 32.0 * pipe_law.KINEMATIC_VISCOSITY * dx[i] / (
                G * diameter[i] ** 2 * area[i])
            p_uf[i, 2] = arrays["p_R"][i] * q0 if q0 / area[i] > VELOCITY_FLOOR else poiseuille
            arrays["p_R"][i] = 0.0
    if fmode == K.BRUNONE:  # the centred term makes the characteristics' slope B'
        p_uf[:npipe, 0] = [uf_law.vardy_shear_decay(re) for re in reynolds]
        arrays["p_iB"][:] = 1.0 / uf_law.brunone_slope(arrays["p_B"], p_uf[:npipe, 0])
        n_S = np.zeros(n_nodes)
        np.add.at(n_S, arrays["p_nu"], arrays["p_iB"])
        np.add.at(n_S, arrays["p_nd"], arrays["p_iB"])
        arrays["n_S"][:] = n_S
    elif fmode == K.WEIGHTING:
        terms = [uf_law.weighting_terms(friction, diameter[i], reynolds[i], dt, duration)
                 for i in range(npipe)]
        n_terms = max(len(e) for e, _ in terms) if terms else 1
        p_uf[:npipe, 1] = [uf_law.weighting_gain(diameter[i], dx[i]) for i in range(npipe)]
    w_e = np.zeros((max(npipe, 1), n_terms))
    w_g = np.zeros((max(npipe, 1), n_terms))
    for i, (e, g) in enumerate(terms):
        w_e[i, :len(e)] = e
        w_g[i, :len(g)] = g
    # point arrays by quantity (a row per term or quantity, a column per point): the
    # kernels then stream each row
    w_y = np.zeros((n_terms + 1, n_pts if fmode == K.WEIGHTING else 1))  # terms, their sum
    w_yu = np.zeros((n_terms + 1, n_pts if fmode == K.WEIGHTING and cmode else 1))
    pt = np.zeros((8, n_pts if cmode else 1))
    nv = np.zeros((n_nodes if cmode else 1, 7))
    if cmode:
        z = arrays["n_z"]
        reservoir = arrays["n_type"] == K.RESERVOIR
        zs, ze = _pipe_end_elevations(z, reservoir, arrays["p_nu"], arrays["p_nd"])
        pipe_of, along = _points_of(off)
        n = np.diff(off) - 1
        pt[K.CV_HV] = zs[pipe_of] + (ze - zs)[pipe_of] * along / n[pipe_of] + hv_gauge
        c3 = cavity_law.gas_constant(gas_fraction, area * dx, temperature)
        pt[K.CV_C3] = c3[pipe_of]
        pt[K.CV_QU] = arrays["Q"]
        pt[K.CV_QUO] = arrays["Q"]
        half = 0.5 * c3  # each pipe's half to its start node, then to its end node
        _add_at_ends(nv[:, K.NV_C3], arrays["p_nu"], arrays["p_nd"], half, half)
        junction = arrays["n_type"] == K.JUNCTION
        nv[:, K.NV_HV] = np.where(junction, z + hv_gauge, -np.inf)
        if cmode == K.DGCM:  # free gas at its initial pressure; "at vapour": 10 × ∀(p_ref)
            y_ref = cavity_law.gas_constant(1.0, 1.0, temperature)
            pt[K.CV_VOL] = pt[K.CV_C3] / np.maximum(arrays["H"] - pt[K.CV_HV], 1e-3)
            pt[K.CV_VT] = cavity_law.VAPOUR_TIME_RATIO * pt[K.CV_C3] / y_ref
            h0 = arrays["n_H"]
            nv[:, K.NV_VOL] = np.where(junction, nv[:, K.NV_C3] / np.maximum(
                h0 - np.where(junction, nv[:, K.NV_HV], 0.0), 1e-3), 0.0)
            nv[:, K.NV_VT] = cavity_law.VAPOUR_TIME_RATIO * nv[:, K.NV_C3] / y_ref
        pt[K.CV_MAX] = pt[K.CV_VOL]
        nv[:, K.NV_MAX] = nv[:, K.NV_VOL]
    return dict(x_mode=np.array([fmode, cmode], np.int64), x_par=np.array([float(psi)]),
                p_uf=p_uf, w_e=w_e, w_g=w_g, w_y=w_y, w_yu=w_yu, pt=pt,
                pt_t=np.zeros(pt.shape[1], np.int64), nv=nv,
                nv_t=np.zeros(nv.shape[0], np.int64),
                vapour_gauge_head=float(hv_gauge))


def surge_devices(net: Network, model: Model, devices: list, dt: float
                  ) -> engine_state.SurgeDevices:
    """The engine's table of the surge devices at nodes (``devices``: (node, kind, params)
    as collected by ``Transient.add_*``), each built by its kind's module at rest on the
    steady heads; empty rows without devices. A device node gets no cavity model."""
    nodes = model.nodes
    at_node = np.full(nodes.type.shape[0], -1, np.int64)
    kinds, where_at, pars, states = [], [], [], []
    for m, (node, kind, params) in enumerate(devices):
        i = model.node_index[node]
        where = f"{net.name}: {kind} at node {node!r}"
        try:
            par, st = sd_law.build(kind, params, float(nodes.H[i]), float(nodes.z[i]), dt,
                                   where)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        at_node[i] = m
        kinds.append(registry.surge_code(kind))
        where_at.append(i)
        pars.append(par)
        states.append(st)
        if model.models.mode[1] != K.NO_CAVITY:
            model.models.nv[i, :] = 0.0
            model.models.nv[i, K.NV_HV] = -np.inf
    return engine_state.fixed(engine_state.SurgeDevices(
        at_node=at_node, kind=np.array(kinds, np.int64), node=np.array(where_at, np.int64),
        par=np.array(pars, dtype=float).reshape(-1, sd_law.N_PAR),
        st=np.array(states, dtype=float).reshape(-1, sd_law.N_STATE)))


def _pipe_end_elevations(z: np.ndarray, reservoir: np.ndarray, start: np.ndarray,
                         end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elevations [m] of the pipes' ends (node indices ``start``, ``end``) for their vapour
    heads. EPANET gives a reservoir only a head, so a reservoir end takes the other end's
    elevation (a pipe between two reservoirs the lower head)."""
    zs, ze = z[start], z[end]
    rs, re_ = reservoir[start], reservoir[end]
    low = np.minimum(zs, ze)
    return (np.where(rs & re_, low, np.where(rs, ze, zs)),
            np.where(rs & re_, low, np.where(re_, zs, ze)))


def _closed_pipes(net: Network, state: SteadyState) -> np.ndarray:
    """Which pipes of ``net.pipes`` (in its order) are closed at t = 0 (see
    :func:`_pipe_closed`), as one column operation."""
    status = net.pipes["status"]
    epanet_shut = (state.status.loc[net.pipes.index] == 0).to_numpy()
    return ((status == "closed").to_numpy()) | (epanet_shut & (status != "cv").to_numpy())


def _positions(index, labels: np.ndarray, what: str) -> np.ndarray:
    """Positions [int64] of ``labels`` in ``index``; ModelError naming a missing one."""
    found = index.get_indexer(labels)
    if (found < 0).any():
        raise ModelError(f"pipe {what} {labels[found < 0][0]!r} is not a node of the network")
    return found.astype(np.int64)


def _points_of(p_off: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every grid point: its pipe and its index along the pipe (0 at the start)."""
    counts = np.diff(p_off)
    pipe_of = np.repeat(np.arange(len(counts)), counts)
    return pipe_of, np.arange(int(p_off[-1])) - p_off[pipe_of]


def _add_at_ends(out: np.ndarray, nu: np.ndarray, nd: np.ndarray, at_start: np.ndarray,
                 at_end: np.ndarray) -> None:
    """out[nu] += at_start, out[nd] += at_end, link by link in the order a loop would (the
    sums round exactly as the loop's)."""
    at = np.empty(2 * len(nu), np.int64)
    at[0::2], at[1::2] = nu, nd
    value = np.empty(2 * len(nu))
    value[0::2], value[1::2] = at_start, at_end
    np.add.at(out, at, value)


def _rows(table) -> list[tuple[str, dict]]:
    """(id, row as a dict) of each row of a small element table (valves, pumps)."""
    return list(zip(table.index, table.to_dict("records"), strict=True))


def _pipe_closed(net: Network, state: SteadyState, pid: str) -> bool:
    if net.pipes.at[pid, "status"] == "closed":
        return True
    return state.status[pid] == 0 and net.pipes.at[pid, "status"] != "cv"


def _add_pilot(net: Network, state: SteadyState, vid: str, row, card, nidx: dict,
               dev: _Devices) -> None:
    """A pilot-operated valve at its own equilibrium (computed by ``steady``)."""
    if vid not in state.pilots:
        raise ModelError(f"{net.name}: pilot valve {vid!r} has no equilibrium state; "
                         f"compute the steady state with hydronet.steady(net)")
    par = pilot_law.parameters(card.model, card.params)
    z = np.array(state.pilots[vid], dtype=float)
    p1 = pilot_law.pressure_of(state.head[row["start"]], net.nodes.at[row["start"], "elevation"],
                               par)
    p2 = pilot_law.pressure_of(state.head[row["end"]], net.nodes.at[row["end"], "elevation"],
                               par)
    q1, _ = pilot_law.main_flow(z[pilot_law.X], p1, p2, par)
    q_feed, q_pilot = pilot_law.side_flows(z, p1, p2, par)
    dev.pilot_devices.append(vid)
    dev.pilot_par.append(par)
    dev.pilot_z.append(z)
    dev.pilot_side.append((q_feed, q_pilot))
    dev.pilot_q1.append(q1)
    dev.add(vid, vid, PILOT, nidx[row["start"]], nidx[row["end"]], q=float(state.flow[vid]),
            k=pilot_law.resistance(z[pilot_law.X], par), pilot_index=len(dev.pilot_par) - 1)


def _add_turbine(net: Network, state: SteadyState, vid: str, row, card, nidx: dict,
                 dev: _Devices) -> None:
    """A turbine on valve ``vid`` at synchronous speed, its gate where its chart passes
    through EPANET's steady flow and head drop (ModelError if no gate does); a valve shut
    in the steady state is a turbine at rest behind its shut gate."""
    par = card.params
    q0 = float(state.flow[vid])
    h0 = float(state.head[row["start"]] - state.head[row["end"]])
    chart = turbine_law.pack(par)
    shut = row["status"] == "closed" or state.status[vid] == 0
    gate = 0.0 if shut else turbine_law.initial_gate(q0, h0, 1.0, par, chart)
    if gate is None:
        full = par["rated_flow_m3s"] * turbine_law.flow_torque(
            1.0, h0 / par["rated_head_m"], 1.0, chart, 0)[0]
        raise ModelError(
            f"{net.name}: turbine {vid!r} (card {card.id!r}): no gate opening of its chart "
            f"passes the steady flow Q = {q0:.4g} m³/s at the head drop H = {h0:.4g} m at "
            f"synchronous speed (full gate passes {full:.4g} m³/s "
            f"there); the turbine must run forwards, open, at a head and flow its chart "
            f"reaches: check the valve's head-loss curve or setting in the .inp "
            f"(hydronet.elements.turbine)")
    offset = sum(len(c) for c in dev.charts)
    dev.charts.append(chart)
    speed = 0.0 if shut else 1.0  # a shut turbine stands still; a running one is in step
    beta0 = turbine_law.torque(speed, h0, 0.0, gate, par["rated_head_m"], chart, 0)
    dev.add(vid, vid, TURBINE, nidx[row["start"]], nidx[row["end"]], q=0.0 if shut else q0,
            k=math.inf if shut else 0.0, tau0=gate, QR=par["rated_flow_m3s"],
            HR=par["rated_head_m"], alpha=speed, beta=beta0, alpha_set=speed,
            kspeed=turbine_law.speed_rate(par), tab=offset)
    dev.turbines[vid] = dict(gate=gate, flow_m3s=q0, head_m=h0, torque_ratio=beta0,
                             power_W=beta0 * turbine_law.rated_torque(par)
                             * par["rated_speed_rpm"] * math.pi / 30.0)


def _card_resistance(net: Network, link: str, link_diameter: float, dev: _Devices,
                     device: str | None = None) -> float:
    """k_full [s²/m⁵] of the card on ``link`` (0.0 if it has none); remembers the curve."""
    card = net.cards.get(link)
    if card is None:
        return 0.0
    curve = card.curve()
    dev.curves[device or link] = curve
    return valve_family.full_open_resistance(curve, card.params.get("diameter_m",
                                                                    link_diameter))


def _speed_through(v0: float, h0: float, wh: np.ndarray, guess: float) -> float | None:
    """Speed ratio α at which the tabulated characteristic gives head h0 at flow v0."""
    def residual(alpha):
        return pump_law.pump_head(alpha, v0, 1.0, wh, 0)[0] - h0

    lo, hi = 1e-3, 5.0 * max(guess, 1.0)
    if residual(lo) * residual(hi) > 0.0:
        return None
    return float(brentq(residual, lo, hi, xtol=1e-14))


class _Devices:
    """Column lists of zero-length devices while they are collected."""

    def __init__(self):
        self.ids, self.links, self.kind, self.nu, self.nd, self.q = [], [], [], [], [], []
        self.kfull, self.koff, self.k, self.tau0, self.cv, self.cvs = [], [], [], [], [], []
        self.QR, self.HR, self.alpha, self.beta, self.alpha_set = [], [], [], [], []
        self.kspeed, self.tab, self.ctime, self.pilot_index = [], [], [], []
        self.pilot_devices, self.pilot_par, self.pilot_z, self.pilot_side = [], [], [], []
        self.pilot_q1, self.charts, self.inert = [], [], []
        self.pump_speed, self.pump_inertia, self.curves = {}, {}, {}
        self.turbines: dict[str, dict] = {}  # id -> its steady operating data

    def add(self, did, link, kind, nu, nd, q, kfull=0.0, koff=0.0, k=0.0, tau0=1.0, cv=0,
            cvs=1, QR=1.0, HR=1.0, alpha=0.0, beta=0.0, alpha_set=0.0, kspeed=0.0, tab=0,
            ctime=0.0, pilot_index=-1, inert=0.0):
        self.ids.append(did)
        self.links.append(link)
        for name, value in (("kind", kind), ("nu", nu), ("nd", nd), ("q", q),
                            ("kfull", kfull), ("koff", koff), ("k", k), ("tau0", tau0),
                            ("cv", cv), ("cvs", cvs), ("QR", QR), ("HR", HR),
                            ("alpha", alpha), ("beta", beta), ("alpha_set", alpha_set),
                            ("kspeed", kspeed), ("tab", tab), ("ctime", ctime),
                            ("pilot_index", pilot_index), ("inert", inert)):
            getattr(self, name).append(value)


def _clusters(n_nodes: int, dev: _Devices, chains: list[list[int]]):
    """Group nodes joined by devices. Returns CSR arrays, node->cluster map, local indices,
    the lumped pipes of each cluster (``chains``: each lumped pipe's sections' device
    indices, start to end) as CSR pairs (first section's position in the cluster's
    devices, sections), the largest cluster's unknowns and its largest linear system
    (``state.Clusters.solved``)."""
    g = nx.Graph()
    for j in range(len(dev.ids)):
        g.add_edge(dev.nu[j], dev.nd[j])
    comps = [sorted(c) for c in nx.connected_components(g)]
    n_cluster = np.full(n_nodes, -1, np.int64)
    local = {}
    position = np.zeros(len(dev.ids), np.int64)  # each device's place in its cluster's list
    c_nodes, c_noff, c_devs, c_doff = [], [0], [], [0]
    dev_of = {}
    for j in range(len(dev.ids)):
        dev_of.setdefault(dev.nu[j], []).append(j)
    for c, comp in enumerate(comps):
        for li, node in enumerate(comp):
            n_cluster[node] = c
            local[node] = li
        c_nodes += comp
        c_noff.append(len(c_nodes))
        devs = sorted(j for node in comp for j in dev_of.get(node, []))
        position[devs] = np.arange(len(devs))
        c_devs += devs
        c_doff.append(len(c_devs))
    d_lu = np.array([local[n] for n in dev.nu], np.int64)
    d_ld = np.array([local[n] for n in dev.nd], np.int64)
    # each lumped pipe's sections are consecutive devices (added so) joined at its own
    # virtual nodes: consecutive in its cluster's list too; the Newton eliminates the
    # sections' flows and the virtual nodes' heads along the chain
    by_cluster: list[list[int]] = [[] for _ in comps]
    for sections in chains:
        first = position[sections[0]]
        if list(position[sections]) != list(range(first, first + len(sections))):
            raise AssertionError("a lumped pipe's sections are not consecutive devices")
        by_cluster[n_cluster[dev.nu[sections[0]]]] += [int(first), len(sections)]
    c_coff = np.concatenate([[0], np.cumsum([len(b) // 2 for b in by_cluster])])
    c_chain = np.array([v for b in by_cluster for v in b], np.int64)
    n_nodes_c, n_devs_c = np.diff(c_noff), np.diff(c_doff)
    size = max((n_nodes_c + 2 * n_devs_c).tolist(), default=1)
    speed = np.zeros(len(comps), np.int64)
    for c, kind in zip(n_cluster[np.array(dev.nu, np.int64)], dev.kind, strict=True):
        speed[c] += kind in SPEED
    eliminated = np.array([sum(2 * m - 1 for m in b[1::2]) for b in by_cluster], np.int64)
    solved = max((n_nodes_c + n_devs_c + speed - eliminated).tolist(), default=1)
    return (np.array(c_noff, np.int64), np.array(c_nodes, np.int64),
            np.array(c_doff, np.int64), np.array(c_devs, np.int64), n_cluster,
            d_lu, d_ld, c_coff.astype(np.int64), c_chain, size, max(solved, 1))


def check_supply(model: Model, openings: dict[int, tuple[np.ndarray, np.ndarray]],
                 demands: dict[int, tuple[np.ndarray, np.ndarray]], storage: np.ndarray,
                 name: str) -> None:
    """Raise InputError if a valve schedule cuts a fixed demand off from every supply.

    ``openings``: the opening table (times [s], τ) of each scheduled device; the other
    valves keep their steady state (shut if EPANET has them shut), pumps, check and pilot
    valves count as open. ``demands``: the fixed-demand table [m³/s] of each scheduled
    node (the others keep ``n_qd``). Supplies: reservoirs, tanks and the ``storage`` nodes
    (surge devices holding water). At each time of the tables every junction is checked
    whose fixed demand exceeds ``CUT_OFF_FLOW`` with no open path to a supply: nothing can
    deliver it (an elastic pipe would give it up at ever lower heads), so the run cannot
    be made; pressure-dependent demands ('orifice') stop as their pressure falls to zero.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from hydronet.transient.events import table_value

    shut_always = (model.devices.type == VALVE) & np.isinf(model.devices.k)
    for d in openings:
        shut_always[d] = False
    if not shut_always.any() and not any((v <= 0.0).any() for _, v in openings.values()):
        return
    times = np.unique(np.concatenate([[0.0], *(t for t, _ in openings.values()),
                                      *(t for t, _ in demands.values())]))
    n = len(model.node_ids)
    source = (model.nodes.type == K.RESERVOIR) | (model.nodes.type == K.TANK)
    source[np.asarray(storage, dtype=np.int64)] = True
    junction = model.nodes.type == K.JUNCTION
    unsupplied_of = {}
    for t in times:
        shut = shut_always.copy()
        for d, table in openings.items():
            shut[d] = table_value(*table, t) <= 0.0
        key = shut.tobytes()
        if key not in unsupplied_of:
            rows = np.concatenate([model.pipes.nu, model.devices.nu[~shut]])
            cols = np.concatenate([model.pipes.nd, model.devices.nd[~shut]])
            graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
            _, label = connected_components(graph, directed=False)
            supplied = np.zeros(label.max() + 1, bool)
            supplied[label[source]] = True
            unsupplied_of[key] = np.flatnonzero(junction & ~supplied[label])
        for i in unsupplied_of[key]:
            q = table_value(*demands[i], t) if i in demands else float(model.nodes.qd[i])
            if abs(q) > CUT_OFF_FLOW:
                raise InputError(
                    f"{name}: at t = {t:g} s the valve closures cut junction "
                    f"{model.node_ids[i]!r} off from every reservoir and tank, but its fixed "
                    f"demand of {q * 1e3:.4g} L/s cannot stop: nothing can deliver it. Use "
                    f"demand_model='orifice' (demands that follow pressure, q = q0·sqrt(p/p0), "
                    f"and stop as it falls to zero) or keep a path open.")
