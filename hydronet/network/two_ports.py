"""The zero-length two-port devices of a network at its steady state, each built from the
network's tables and its card by its element module: the one copy the transient's assembly
(``transient.assemble``) and the frequency view (``frequency.linear_point``) share.

* valves: the opening τ0 that reproduces the steady head drop (``elements.valve``), the
  card's curve where the valve has one (``elements.valve_family``);
* pumps: the speed ratio α0 at which the four-quadrant characteristic passes through the
  steady operating point (reported beside EPANET's speed setting), their Suter tables,
  inertia and discharge check valve (unless told otherwise); a pump EPANET has off stays
  a shut valve unless it is started;
* pilot-operated valves at their own equilibrium (computed by ``steady``);
* turbines (a ``francis_turbine`` card on an EPANET valve, a GPV or TCV): the wicket gate
  y0 at which the card's hill chart passes through the steady flow and head drop at
  synchronous speed (``elements.turbine.initial_gate``);
* a loss-free valve at the end of every pipe asked for or carded, on its virtual node
  ``<pipe>#valve``; a check valve at the start of every check-valve pipe, on ``<pipe>#cv``
  (``network.operating_point.open_pipes`` places the nodes).

The steady state is passed in (a ``hydronet.steady.SteadyState``); ``nidx`` maps node ids
to engine node indices.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from hydronet.elements import pilot_valve as pilot_law
from hydronet.elements import pump as pump_law
from hydronet.elements import turbine as turbine_law
from hydronet.elements import valve as valve_law
from hydronet.elements import valve_family
from hydronet.elements.registry import CHECK, PILOT, PUMP, TURBINE, VALVE
from hydronet.errors import InputError, ModelError
from hydronet.network.model import Network
from hydronet.network.operating_point import OpenPipes


def two_ports(net: Network, state, nidx: dict, pipes: OpenPipes, diameter: np.ndarray,
              pump_check_valves: bool = True, started_pumps: frozenset[str] = frozenset()
              ) -> TwoPorts:
    """The rows of ``net``'s valves, pumps, pilot valves, turbines, pipe valves and check
    valves at ``state``, in that order (``diameter`` [m]: the open pipes' bores)."""
    status = state.status
    flows = state.flow
    heads = state.head
    dev = TwoPorts()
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
        k_full = card_resistance(net, vid, row["diameter"], dev) or \
            valve_law.full_open_resistance(row["diameter"], row["minor_loss"])
        tau0, k_off = valve_law.initial_opening(
            k_full, float(heads[row["start"]] - heads[row["end"]]), q, closed)
        k = math.inf if tau0 <= 0.0 else k_full / tau0**2 + k_off
        dev.add(vid, vid, VALVE, nidx[row["start"]], nidx[row["end"]], q=0.0 if closed else q,
                kfull=k_full, koff=k_off, k=k, tau0=tau0)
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
        tab = len(dev.wh_tabs) * pump_law.SUTER_POINTS
        dev.wh_tabs.append(wh)
        dev.wb_tabs.append(wb)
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
    for pid, i in zip(pipes.inline, np.flatnonzero(pipes.is_inline), strict=True):
        k_full = card_resistance(net, pid, diameter[i], dev, f"{pid}#valve") or \
            valve_law.full_open_resistance(diameter[i], 0.0)
        dev.add(f"{pid}#valve", pid, VALVE, int(pipes.nd[i]), int(pipes.end[i]),
                q=float(pipes.flow[i]), kfull=k_full, koff=-k_full, k=0.0, tau0=1.0)
    for pid, i in zip(pipes.cv_pipes, np.flatnonzero(pipes.is_cv), strict=True):
        card = net.cards.get(pid)
        k_full = card_resistance(net, pid, diameter[i], dev, f"{pid}#cv") if card is not None \
            else 0.0
        # open, the check valve adds no loss to EPANET's steady state (its K acts only as
        # the disc travels shut): k(τ) = k_full/τ² - k_full
        dev.add(f"{pid}#cv", pid, CHECK, int(pipes.start[i]), int(pipes.nu[i]),
                q=float(pipes.flow[i]), cv=1, cvs=1 if pipes.flow[i] > 0.0 else 0,
                kfull=k_full, koff=-k_full, k=0.0,
                ctime=card.params["closing_time_s"] if card is not None else 0.0)
    return dev


class TwoPorts:
    """Column lists of the zero-length devices (by device, in order) while they are
    collected; the caller makes them arrays (``transient.assemble``: ``Devices``)."""

    def __init__(self):
        self.ids, self.links, self.kind, self.nu, self.nd, self.q = [], [], [], [], [], []
        self.kfull, self.koff, self.k, self.tau0, self.cv, self.cvs = [], [], [], [], [], []
        self.QR, self.HR, self.alpha, self.beta, self.alpha_set = [], [], [], [], []
        self.kspeed, self.tab, self.ctime, self.pilot_index = [], [], [], []
        self.pilot_devices, self.pilot_par, self.pilot_z, self.pilot_side = [], [], [], []
        self.pilot_q1, self.charts, self.inert = [], [], []
        self.wh_tabs, self.wb_tabs = [], []  # each pump's Suter tables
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


def _rows(table) -> list[tuple[str, dict]]:
    """(id, row as a dict) of each row of a small element table (valves, pumps)."""
    return list(zip(table.index, table.to_dict("records"), strict=True))


def _add_pilot(net: Network, state, vid: str, row, card, nidx: dict,
               dev: TwoPorts) -> None:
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


def _add_turbine(net: Network, state, vid: str, row, card, nidx: dict,
                 dev: TwoPorts) -> None:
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


def card_resistance(net: Network, link: str, link_diameter: float, dev: TwoPorts,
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
