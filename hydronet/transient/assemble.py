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

What needs no grid is built by functions the frequency view shares (one copy, two views):
the open pipes, virtual nodes, node table and demand balance by ``network.operating_point``,
the devices' rows by ``network.two_ports``, each pipe's R by
``elements.pipe.steady_resistance``; this module adds the grid (segments, points, lumped
pipes), the clusters and the optional models, and packs the engine's tables.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from hydronet.elements import cavity as cavity_law
from hydronet.elements import pilot_valve as pilot_law
from hydronet.elements import pipe as pipe_law
from hydronet.elements import pump as pump_law
from hydronet.elements import registry, valve_family
from hydronet.elements import rigid_column as rigid_law
from hydronet.elements import surge_devices as sd_law
from hydronet.elements import unsteady_friction as uf_law
from hydronet.elements.junction import CUT_OFF_FLOW, DEMAND_MODELS
from hydronet.elements.registry import RIGID, SPEED, VALVE
from hydronet.errors import InputError
from hydronet.network import operating_point
from hydronet.network.model import Network
from hydronet.network.two_ports import TwoPorts, two_ports
from hydronet.steady import SteadyState
from hydronet.transient import grid as grid_law
from hydronet.transient import kernels as K
from hydronet.transient import state as engine_state
from hydronet.transient.events import table_value
from hydronet.transient.grid import Grid
from hydronet.units import G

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
    flows = state.flow

    pipes = net.pipes
    links = operating_point.open_pipes(net, state, inline_valves)  # and their virtual nodes
    open_table = pipes[~links.closed]
    open_pipes, dropped = links.ids, links.dropped
    cv_pipes, inline = links.cv_pipes, links.inline
    n_base = len(net.nodes)
    # lumped pipes (``Grid.lumped``): a chain of M rigid-column sections each, M the pipe's
    # best segment count, joined at virtual nodes <pipe>#n1 ... <pipe>#n(M-1)
    lumped = np.zeros(len(open_pipes), bool) if grid.lumped is None else \
        grid.lumped.reindex(open_pipes).to_numpy(dtype=bool)
    sections = np.where(lumped, grid.segments.reindex(open_pipes).to_numpy(), 0)
    inner_ids = [f"{open_pipes[i]}#n{k}" for i in np.flatnonzero(lumped)
                 for k in range(1, int(sections[i]))]
    node_ids = [*links.node_ids, *inner_ids]
    nidx = {n: i for i, n in enumerate(node_ids)}
    n_nodes = len(node_ids)

    # ---- pipes (column operations; every index map built once)
    start_i, end_i, p_nu, p_nd = links.start, links.end, links.nu, links.nd
    pipe_nodes = {pid: (node_ids[u], node_ids[v])
                  for pid, u, v in zip(open_pipes, p_nu, p_nd, strict=True)}
    grid_law.check_pipes(open_table["length"], open_table["wave_speed"],
                         open_table["diameter"])
    seg = grid.segments.reindex(open_pipes).to_numpy()
    seg = np.where(lumped, 1, seg)  # a lumped pipe's R is its whole length's
    d = open_table["diameter"].to_numpy(dtype=float)
    p_B = pipe_law.characteristic_impedance(grid.wave_speed.reindex(open_pipes).to_numpy(), d)
    q_pipe, hs, he = links.flow, links.head_start, links.head_end
    roughness = open_table["roughness"].to_numpy(dtype=float)
    length = open_table["length"].to_numpy(dtype=float)
    p_R, reference = pipe_law.steady_resistance(hs - he, q_pipe, d, length, roughness, seg,
                                                headloss_model)
    reference_friction = {open_pipes[i]: f for i, f in reference.items()}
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
    n_type, n_z, n_H, n_area = operating_point.node_table(net, state, links, n_nodes)
    n_hlo, n_hhi = _tank_levels(net, n_type[:n_base], n_nodes)
    n_admit = _tank_admits(net, nidx, n_nodes)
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

    # ---- devices: valves, pumps, pilot valves, turbines, pipe valves, check valves
    dev = two_ports(net, state, nidx, links, d, pump_check_valves, started_pumps)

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
    operating_point.add_at_ends(inflow, e_nu, e_nd, -e_q, e_q)
    d_flow = np.array(dev.q, dtype=float)
    operating_point.add_at_ends(inflow, np.array(dev.nu, np.int64),
                                np.array(dev.nd, np.int64), -d_flow, d_flow)
    n_qd, n_ko0, correction = operating_point.balance_demands(net, state, inflow, n_type,
                                                              n_H, n_z, demand_model)
    operating_point.mark_inactive(n_type, n_S != 0.0, dev.nu, dev.nd)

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
        p_chunks=np.zeros(0, np.int64),  # one thread (the run may share them out)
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
        wh=np.concatenate(dev.wh_tabs) if dev.wh_tabs else np.zeros(pump_law.SUTER_POINTS),
        wb=np.concatenate(dev.wb_tabs) if dev.wb_tabs else np.zeros(pump_law.SUTER_POINTS),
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
                  CP="p_CP", chunks="p_chunks"),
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
            p_uf[i, 2] = arrays["p_R"][i] * q0 if q0 / area[i] > pipe_law.VELOCITY_FLOOR \
                else poiseuille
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
        operating_point.add_at_ends(nv[:, K.NV_C3], arrays["p_nu"], arrays["p_nd"], half,
                                    half)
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


def _points_of(p_off: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every grid point: its pipe and its index along the pipe (0 at the start)."""
    counts = np.diff(p_off)
    pipe_of = np.repeat(np.arange(len(counts)), counts)
    return pipe_of, np.arange(int(p_off[-1])) - p_off[pipe_of]


def _clusters(n_nodes: int, dev: TwoPorts, chains: list[list[int]]):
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
    c_noff, c_doff = np.array(c_noff, np.int64), np.array(c_doff, np.int64)
    c_devs, c_coff = np.array(c_devs, np.int64), c_coff.astype(np.int64)
    size = max((np.diff(c_noff) + 2 * np.diff(c_doff)).tolist(), default=1)
    solved = max(solved_sizes(c_noff, c_doff, c_devs, c_coff, c_chain,
                              np.array(dev.kind, np.int64)).tolist(), default=1)
    return (c_noff, np.array(c_nodes, np.int64), c_doff, c_devs, n_cluster,
            d_lu, d_ld, c_coff, c_chain, size, max(solved, 1))


def solved_sizes(noff: np.ndarray, doff: np.ndarray, devs: np.ndarray, coff: np.ndarray,
                 chain: np.ndarray, kinds: np.ndarray) -> np.ndarray:
    """Unknowns of the linear system each cluster's Newton solves per iteration (the
    ``Clusters`` arrays; ``kinds`` every device's code): its node heads and device flows,
    a speed for each pump or turbine (registry.SPEED), less the flows and inner heads of
    its lumped pipes, eliminated along each chain (2 m - 1 for m sections)."""
    speed = np.concatenate([[0], np.cumsum(np.isin(kinds[devs], list(SPEED)))])
    eliminated = np.concatenate([[0], np.cumsum(2 * chain[1::2] - 1)]).astype(np.int64)
    return (np.diff(noff) + np.diff(doff) + speed[doff[1:]] - speed[doff[:-1]]
            - (eliminated[coff[1:]] - eliminated[coff[:-1]]))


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
    # deferred: heavy optional import (scipy.sparse)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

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
