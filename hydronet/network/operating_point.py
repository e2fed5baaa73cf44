"""A network at its steady state as nodes joined by pipes and zero-length devices.

The part of the transient's assembly that needs no grid, which the frequency view shares
to linearise about the same point (one copy, two views): which pipes are open at t = 0,
the virtual nodes that carry devices on pipes (``<pipe>#cv`` at a check-valve pipe's start,
``<pipe>#valve`` at the end of a pipe with a valve on it), the nodes' kinds, elevations,
steady heads and tank areas, and the junctions' demands balanced against the steady link
flows (fixed or orifice-type, ``elements.junction.split_demands``). The devices' rows are
built by ``network.two_ports``.

The steady state is passed in (a ``hydronet.steady.SteadyState``: ``head``, ``flow``,
``status``, ``demand`` Series by id); this layer does not compute it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hydronet.elements import junction as junction_law
from hydronet.elements.registry import INACTIVE, JUNCTION, NODE_KINDS, RESERVOIR, TANK
from hydronet.errors import ModelError
from hydronet.network.model import Network


class OpenPipes(NamedTuple):
    """The pipes open at t = 0 and the engine nodes their ends join (by open pipe, in the
    order of ``Network.pipes``)."""

    closed: np.ndarray  # bool per row of Network.pipes: closed at t = 0, held at zero flow
    ids: list[str]  # the open pipes
    dropped: list[str]  # the closed ones
    is_cv: np.ndarray  # bool: a check-valve pipe (a check valve at its start)
    is_inline: np.ndarray  # bool: a valve at its end (asked for, or a card on the pipe)
    cv_pipes: list[str]  # the open pipes with is_cv, in order
    inline: list[str]  # the open pipes with is_inline, in order
    start: np.ndarray  # int64: the network node index of its start
    end: np.ndarray  # int64: of its end
    nu: np.ndarray  # int64: the engine node of its start (its check valve's virtual node)
    nd: np.ndarray  # int64: the engine node of its end (its valve's virtual node)
    cv_node: np.ndarray  # int64: engine node <pipe>#cv of each of cv_pipes
    inline_node: np.ndarray  # int64: engine node <pipe>#valve of each of inline
    node_ids: list[str]  # engine nodes: the network's, then <pipe>#cv, then <pipe>#valve
    flow: np.ndarray  # steady flow [m³/s]
    head_start: np.ndarray  # steady head [m] at its start (a shut check valve's pipe stands
    #                         at its end's head)
    head_end: np.ndarray  # steady head [m] at its end


def closed_pipes(net: Network, state) -> np.ndarray:
    """Which pipes of ``net.pipes`` (in its order) are closed at t = 0 (see
    :func:`pipe_closed`), as one column operation."""
    status = net.pipes["status"]
    epanet_shut = (state.status.loc[net.pipes.index] == 0).to_numpy()
    return ((status == "closed").to_numpy()) | (epanet_shut & (status != "cv").to_numpy())


def pipe_closed(net: Network, state, pid: str) -> bool:
    """True if pipe ``pid`` is closed at t = 0: closed in the .inp, or shut by EPANET
    (a check-valve pipe shut by EPANET stays in, its check valve shut)."""
    if net.pipes.at[pid, "status"] == "closed":
        return True
    return state.status[pid] == 0 and net.pipes.at[pid, "status"] != "cv"


def open_pipes(net: Network, state, inline_valves=frozenset()) -> OpenPipes:
    """The open pipes of ``net`` at ``state`` and their engine nodes. ``inline_valves``
    names pipes that get a valve at their end; so does every pipe with a card other than a
    check valve's. ModelError if a pipe's end is not a node of the network."""
    pipes = net.pipes
    closed = closed_pipes(net, state)
    open_table = pipes[~closed]
    ids = list(open_table.index)
    is_cv = (open_table["status"] == "cv").to_numpy()
    carded = {p for p, c in net.cards.items() if c.model != "check" and p in pipes.index}
    is_inline = open_table.index.isin(list(set(inline_valves) | carded))
    cv_pipes = list(open_table.index[is_cv])
    inline = list(open_table.index[is_inline])
    n_base = len(net.nodes)
    node_ids = [*net.nodes.index, *(f"{p}#cv" for p in cv_pipes),
                *(f"{p}#valve" for p in inline)]
    starts, ends = open_table["start"].to_numpy(), open_table["end"].to_numpy()
    start_i = _positions(net.nodes.index, starts, "start node")
    end_i = _positions(net.nodes.index, ends, "end node")
    cv_node = n_base + np.arange(len(cv_pipes))
    inline_node = n_base + len(cv_pipes) + np.arange(len(inline))
    nu, nd = start_i.copy(), end_i.copy()
    nu[is_cv] = cv_node
    nd[is_inline] = inline_node
    flow = state.flow.loc[ids].to_numpy(dtype=float)
    he = state.head.loc[ends].to_numpy(dtype=float)
    hs = state.head.loc[starts].to_numpy(dtype=float)
    hs = np.where(is_cv & ~(flow > 0.0), he, hs)  # check valve shut at t = 0
    return OpenPipes(closed=closed, ids=ids, dropped=list(pipes.index[closed]), is_cv=is_cv,
                     is_inline=is_inline, cv_pipes=cv_pipes, inline=inline, start=start_i,
                     end=end_i, nu=nu, nd=nd, cv_node=cv_node, inline_node=inline_node,
                     node_ids=node_ids, flow=flow, head_start=hs, head_end=he)


def node_table(net: Network, state, pipes: OpenPipes, n_nodes: int
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kind (``elements.registry`` codes), elevation [m], steady head [m] and tank plan area
    [m²] of the first ``len(pipes.node_ids)`` of ``n_nodes`` engine nodes (the rest, zero
    and JUNCTION, the caller's). A virtual node takes the elevation and head of the node it
    stands beside: a check valve's, its pipe's start (its end's if it is shut); a pipe
    valve's, its pipe's end. ModelError naming a node of an unknown type."""
    n_base = len(net.nodes)
    n_type = np.full(n_nodes, JUNCTION, np.int64)
    n_z = np.zeros(n_nodes)
    n_H = np.zeros(n_nodes)
    n_area = np.zeros(n_nodes)
    kinds = net.nodes["type"].map(NODE_KINDS)
    if kinds.isna().any():
        raise ModelError(f"{net.name}: node {kinds.index[kinds.isna()][0]!r} has type "
                         f"{net.nodes['type'][kinds.isna()].iloc[0]!r}; expected junction, "
                         f"reservoir or tank")
    n_type[:n_base] = kinds.to_numpy(dtype=np.int64)
    n_z[:n_base] = net.nodes["elevation"].to_numpy(dtype=float)
    n_H[:n_base] = state.head.loc[net.nodes.index].to_numpy(dtype=float)
    tank_diameter = net.nodes["tank_diameter"].to_numpy(dtype=float)
    for i in np.flatnonzero(n_type[:n_base] == TANK):
        n_area[i] = math.pi * float(tank_diameter[i]) ** 2 / 4.0
    is_cv, is_inline = pipes.is_cv, pipes.is_inline
    start_i, end_i = pipes.start, pipes.end
    n_z[pipes.cv_node] = n_z[start_i[is_cv]]
    n_H[pipes.cv_node] = np.where(pipes.flow[is_cv] > 0.0, n_H[start_i[is_cv]],
                                  n_H[end_i[is_cv]])
    n_z[pipes.inline_node] = n_z[end_i[is_inline]]
    n_H[pipes.inline_node] = n_H[end_i[is_inline]]
    return n_type, n_z, n_H, n_area


def add_at_ends(out: np.ndarray, nu: np.ndarray, nd: np.ndarray, at_start: np.ndarray,
                at_end: np.ndarray) -> None:
    """out[nu] += at_start, out[nd] += at_end, link by link in the order a loop would (the
    sums round exactly as the loop's)."""
    at = np.empty(2 * len(nu), np.int64)
    at[0::2], at[1::2] = nu, nd
    value = np.empty(2 * len(nu))
    value[0::2], value[1::2] = at_start, at_end
    np.add.at(out, at, value)


def balance_demands(net: Network, state, inflow: np.ndarray, n_type: np.ndarray,
                    n_H: np.ndarray, n_z: np.ndarray, demand_model: str
                    ) -> tuple[np.ndarray, np.ndarray, float]:
    """Each engine node's fixed demand [m³/s] and orifice coefficient [m³/s per √m] from
    the steady link flows' imbalance ``inflow`` [m³/s] at the network's junctions (equal to
    EPANET's demand within its tolerance, so continuity closes to round-off), split by
    ``elements.junction.split_demands``; and the largest |balanced - EPANET| demand
    [m³/s]."""
    n_nodes = len(n_type)
    n_qd = np.zeros(n_nodes)
    n_ko0 = np.zeros(n_nodes)
    junctions = np.flatnonzero(n_type[:len(net.nodes)] == JUNCTION)
    q_total = inflow[junctions]
    mismatch = np.abs(q_total - state.demand.loc[net.nodes.index[junctions]].to_numpy(
        dtype=float))
    correction = float(np.max(mismatch, initial=0.0, where=mismatch > 0.0))
    pressure = n_H[junctions] - n_z[junctions]
    emitter = net.nodes["emitter"].to_numpy(dtype=float)[junctions]
    n_qd[junctions], n_ko0[junctions] = junction_law.split_demands(q_total, pressure, emitter,
                                                                   demand_model)
    return n_qd, n_ko0, correction


def mark_inactive(n_type: np.ndarray, piped: np.ndarray, dev_nu, dev_nd) -> None:
    """Set INACTIVE (in place) the nodes no pipe end (``piped`` False) and no device
    (ends ``dev_nu``, ``dev_nd``) reaches, reservoirs apart."""
    has_device = np.zeros(len(n_type), bool)
    has_device[dev_nu] = True
    has_device[dev_nd] = True
    n_type[~piped & (n_type != RESERVOIR) & ~has_device] = INACTIVE


def _positions(index, labels: np.ndarray, what: str) -> np.ndarray:
    """Positions [int64] of ``labels`` in ``index``; ModelError naming a missing one."""
    found = index.get_indexer(labels)
    if (found < 0).any():
        raise ModelError(f"pipe {what} {labels[found < 0][0]!r} is not a node of the network")
    return found.astype(np.int64)
