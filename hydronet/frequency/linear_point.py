"""The point the frequency view linearises about: a network at its steady state as nodes,
open pipes and zero-length two-port devices.

Built by the same functions as the transient's assembly, which it does not run: the open
pipes and their virtual nodes, the node table and the demands balanced against the steady
flows (``network.operating_point``), the devices' rows from the network and their cards
(``network.two_ports``), each pipe's resistance fitted to its steady head loss
(``elements.pipe.steady_resistance``). So both views start from one state with one set of
coefficients, and a change to how a device is built reaches both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from hydronet.elements import pilot_valve as pilot_law
from hydronet.elements import pipe as pipe_law
from hydronet.elements import pump as pump_law
from hydronet.network import operating_point
from hydronet.network.model import Network
from hydronet.network.time_step import check_pipes
from hydronet.network.two_ports import two_ports


class Nodes(NamedTuple):
    """Per node (the network's, then the virtual nodes ``<pipe>#cv``, ``<pipe>#valve``)."""

    type: np.ndarray  # int64: JUNCTION, RESERVOIR, TANK, INACTIVE (elements.registry)
    z: np.ndarray  # elevation [m]
    H: np.ndarray  # steady head [m]
    area: np.ndarray  # tank plan area [m²] (0 elsewhere)
    qd: np.ndarray  # fixed demand [m³/s]
    ko0: np.ndarray  # orifice coefficient [m³/s per √m]: emitter and orifice-type demand


class Pipes(NamedTuple):
    """Per open pipe (in ``LinearPoint.pipe_ids`` order)."""

    nu: np.ndarray  # int64: node of its start
    nd: np.ndarray  # int64: node of its end
    R: np.ndarray  # resistance of the whole pipe [s²/m⁵]: h_f = R Q|Q| (its steady loss)


class Devices(NamedTuple):
    """Per two-port device (valve, pump, check valve, pilot valve, turbine), the fields the
    transient's ``Devices`` has under the same names, at the steady state."""

    type: np.ndarray  # int64: device code (elements.registry)
    nu: np.ndarray  # int64: upstream node
    nd: np.ndarray  # int64: downstream node
    Q: np.ndarray  # steady flow [m³/s] (EPANET's, a pilot valve's included)
    k: np.ndarray  # loss coefficient at the steady opening [s²/m⁵] (inf: shut)
    kfull: np.ndarray  # fully open loss coefficient [s²/m⁵]
    tau0: np.ndarray  # steady opening [-] (a turbine's: its wicket gate)
    tau: np.ndarray  # the opening a turbine's chart is read at [-] (= tau0)
    cv: np.ndarray  # int64: 1 if it has a check valve
    cvs: np.ndarray  # int64: 1 if that check valve is open
    alpha: np.ndarray  # speed ratio [-] (pumps, turbines)
    QR: np.ndarray  # rated flow [m³/s]
    HR: np.ndarray  # rated head [m]
    tab: np.ndarray  # int64: offset of its pump's Suter table or its turbine's chart
    pilot: np.ndarray  # int64: row of a pilot valve in Pilots (-1 otherwise)
    suter_wh: np.ndarray  # pumps' Suter head tables, concatenated
    chart: np.ndarray  # turbines' hill charts, concatenated


class Pilots(NamedTuple):
    """Per pilot-operated valve: its parameters and its equilibrium state (the slots of
    ``elements.pilot_valve``)."""

    par: np.ndarray  # (n, pilot_valve.N_PARAMS)
    z: np.ndarray  # (n, pilot_valve.N_STATE)


@dataclass
class LinearPoint:
    """A network at its steady state as the frequency view sees it."""

    node_ids: list[str]
    node_index: dict[str, int]
    nodes: Nodes
    pipe_ids: list[str]
    pipes: Pipes
    device_ids: list[str]
    device_links: list[str]  # the EPANET link each device stands for
    device_index: dict[str, int]
    devices: Devices
    pilots: Pilots


def linear_point(net: Network, state, demand_model: str = "fixed") -> LinearPoint:
    """``net`` at the steady state ``state`` (a ``hydronet.steady.SteadyState``) with
    demands fixed or orifice-type (``demand_model``, ``elements.junction.DEMAND_MODELS``).
    InputError naming a pipe whose length, wave speed or diameter is unusable."""
    check_pipes(net.pipes["length"], net.pipes["wave_speed"])
    links = operating_point.open_pipes(net, state)
    table = net.pipes[~links.closed]
    check_pipes(table["length"], table["wave_speed"], table["diameter"])
    node_ids = links.node_ids
    nidx = {n: i for i, n in enumerate(node_ids)}
    n_type, n_z, n_H, n_area = operating_point.node_table(net, state, links, len(node_ids))
    diameter = table["diameter"].to_numpy(dtype=float)
    resistance, _ = pipe_law.steady_resistance(
        links.head_start - links.head_end, links.flow, diameter,
        table["length"].to_numpy(dtype=float), table["roughness"].to_numpy(dtype=float),
        np.ones(len(links.ids), np.int64), net.wn.options.hydraulic.headloss)
    dev = two_ports(net, state, nidx, links, diameter)
    d_nu, d_nd = np.array(dev.nu, np.int64), np.array(dev.nd, np.int64)
    d_q = np.array(dev.q, dtype=float)
    inflow = np.zeros(len(node_ids))  # summed as the transient's assembly sums it
    operating_point.add_at_ends(inflow, links.nu, links.nd, -links.flow, links.flow)
    operating_point.add_at_ends(inflow, d_nu, d_nd, -d_q, d_q)
    n_qd, n_ko0, _ = operating_point.balance_demands(net, state, inflow, n_type, n_H, n_z,
                                                     demand_model)
    piped = np.zeros(len(node_ids), bool)
    piped[links.nu] = True
    piped[links.nd] = True
    operating_point.mark_inactive(n_type, piped, dev.nu, dev.nd)
    devices = Devices(
        type=np.array(dev.kind, np.int64), nu=d_nu, nd=d_nd, Q=d_q, k=np.array(dev.k, float),
        kfull=np.array(dev.kfull, float), tau0=np.array(dev.tau0, float),
        tau=np.array(dev.tau0, float), cv=np.array(dev.cv, np.int64),
        cvs=np.array(dev.cvs, np.int64), alpha=np.array(dev.alpha, float),
        QR=np.array(dev.QR, float), HR=np.array(dev.HR, float),
        tab=np.array(dev.tab, np.int64), pilot=np.array(dev.pilot_index, np.int64),
        suter_wh=np.concatenate(dev.wh_tabs) if dev.wh_tabs else
        np.zeros(pump_law.SUTER_POINTS),
        chart=np.concatenate(dev.charts) if dev.charts else np.zeros(2))
    pilots = Pilots(par=np.array(dev.pilot_par).reshape(-1, pilot_law.N_PARAMS),
                    z=np.array(dev.pilot_z).reshape(-1, pilot_law.N_STATE))
    return LinearPoint(
        node_ids=node_ids, node_index=nidx,
        nodes=Nodes(type=n_type, z=n_z, H=n_H, area=n_area, qd=n_qd, ko0=n_ko0),
        pipe_ids=links.ids, pipes=Pipes(nu=links.nu, nd=links.nd, R=resistance),
        device_ids=dev.ids, device_links=dev.links,
        device_index={did: j for j, did in enumerate(dev.ids)}, devices=devices,
        pilots=pilots)
