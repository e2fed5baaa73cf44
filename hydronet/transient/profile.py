"""The profile of a run along a path through the network: distance, elevation, the initial
hydraulic grade line, the head envelopes, the vapour line and the pipe rating line.

:func:`profile` is what ``Results.profile`` calls. A path is a list of nodes, each joined
to the next by a link (pipe, pump or valve); :func:`shortest_path` finds the one of least
pipe length between two nodes (pumps and valves count zero length). Along a pipe the
profile has a row at each of its grid points (interior points from ``Results.points``,
its ends at the path's nodes); a pump or valve adds no distance, so its two nodes stand at
the same distance (the head jumps there).
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pandas as pd

from hydronet import units as U
from hydronet.errors import InputError
from hydronet.transient.acceptance import DEFAULT_TEMPERATURE, resolve_limits, vapour_head

COLUMNS = ["distance", "node", "link", "x", "elevation", "head_initial", "head_max",
           "head_min", "vapour", "rating"]
QUANTITIES = {"distance": "length", "x": "length", "elevation": "length",
              "head_initial": "head", "head_max": "head", "head_min": "head",
              "vapour": "head", "rating": "head"}


def shortest_path(net, source, target) -> list[str]:
    """The node ids along the path of least pipe length [m] from ``source`` to ``target``
    (links in either direction; pumps and valves of zero length); InputError naming both
    nodes when none joins them."""
    source, target = net.node_id(source), net.node_id(target)
    try:
        return [str(n) for n in nx.dijkstra_path(_length_graph(net), source, target,
                                                 weight="weight")]
    except nx.NetworkXNoPath:
        raise InputError(f"{net.name}: no path joins node {source!r} and node "
                         f"{target!r}") from None


def path_from_supply(net, node) -> list[str]:
    """The node ids along the shortest path (by pipe length) to ``node`` from the nearest
    reservoir or tank: the main that feeds it, for a profile of where the worst extremes
    are (``res.profile(path=path_from_supply(res.network, node))``); InputError when no
    reservoir or tank reaches it."""
    node = net.node_id(node)
    supplies = set(net.nodes.index[net.nodes["type"].isin(["reservoir", "tank"])])
    if node in supplies:
        return [node]
    try:
        _, path = nx.multi_source_dijkstra(_length_graph(net), supplies, node,
                                           weight="weight")
    except (nx.NetworkXNoPath, ValueError):
        raise InputError(f"{net.name}: no reservoir or tank reaches node {node!r}") from None
    return [str(n) for n in path]


def _length_graph(net) -> nx.Graph:
    """The network as an undirected graph weighted by pipe length [m] (pumps and valves
    0; of parallel links the shortest)."""
    graph = nx.Graph()
    graph.add_nodes_from(net.graph.nodes)
    lengths = net.pipes["length"]
    for u, v, lid in net.graph.edges(keys=True):
        w = float(lengths[lid]) if lid in lengths.index else 0.0
        if not graph.has_edge(u, v) or graph[u][v]["weight"] > w:
            graph.add_edge(u, v, weight=w)
    return graph


def _link_between(net, u: str, v: str) -> tuple[str, bool]:
    """The link joining ``u`` and ``v`` (the shortest pipe, else a device) and whether it
    runs from ``u`` to ``v``; InputError when the nodes are not neighbours."""
    found = []
    for a, b, forward in ((u, v, True), (v, u, False)):
        for lid in net.graph.get_edge_data(a, b, default={}):
            length = float(net.pipes.at[lid, "length"]) if lid in net.pipes.index else 0.0
            found.append((length, lid, forward))
    if not found:
        raise InputError(f"{net.name}: path: no link joins node {u!r} and node {v!r} (give "
                         f"neighbouring nodes, or two nodes for the shortest path)")
    _, lid, forward = min(found)
    return lid, forward


def profile(res, nodes: list, units: str, max_pressure=None) -> pd.DataFrame:
    """The profile of ``res`` along the path ``nodes`` (node ids; two nodes that are not
    neighbours mean the shortest path between them).

    Returns a DataFrame, one row per grid point along the path, in ``units`` (SI: m; US:
    ft): ``distance`` along the path from its first node, ``node`` (the node id at a node,
    '' inside a pipe), ``link`` (the pipe or device the row belongs to; '' at the first
    node), ``x`` the distance from that pipe's own start, ``elevation`` (linear along each
    pipe between its nodes' elevations), ``head_initial`` (the initial hydraulic grade
    line), ``head_max``, ``head_min`` (the envelopes over the run, at the nodes and at
    every interior point), ``vapour`` (the elevation plus the vapour pressure head, gauge,
    at the run's temperature: the head below which the water boils), ``rating`` (the
    elevation plus the maximum pressure limit of the pipe or node from
    :func:`hydronet.transient.acceptance.resolve_limits` and ``max_pressure``, in
    ``units`` of pressure; NaN where none). ``attrs["units"]`` names each column's unit and
    ``attrs["path"]`` the node ids.
    """
    net = res.network
    if net is None:
        raise InputError("profile: these Results carry no network (run them with Transient)")
    units = U.system(units)
    path = [net.node_id(n) for n in nodes]
    if len(path) < 2:
        raise InputError(f"profile: a path needs at least two nodes, got {len(path)}")
    if len(path) == 2 and path[0] != path[1] and not _neighbours(net, *path):
        path = shortest_path(net, *path)
    given = {} if max_pressure is None else {"max_pressure": max_pressure}
    overall, node_limits, pipe_limits = resolve_limits(net, units, given, None, None, None)
    temperature = res.settings.get("temperature")
    hv = vapour_head(DEFAULT_TEMPERATURE if temperature is None else temperature)
    env = res.envelope
    z = net.nodes["elevation"]
    kinds = net.nodes["type"]
    points = res.points.set_index(["pipe", "point"]) if len(res.points) else None
    piped = set(res.points["pipe"]) if len(res.points) else set()

    def node_row(nid: str, distance: float, link: str, x: float) -> pd.DataFrame:
        limit = node_limits.get(nid, {}).get("max_pressure", overall.get("max_pressure")
                                             if kinds[nid] == "junction" else None)
        return pd.DataFrame(dict(
            distance=[distance], node=nid, link=link, x=x, elevation=float(z[nid]),
            head_initial=float(env.at[nid, "head_initial"]),
            head_max=float(env.at[nid, "head_max"]), head_min=float(env.at[nid, "head_min"]),
            vapour=float(z[nid]) + hv,
            rating=float(z[nid]) + limit if limit is not None else np.nan))

    rows: list[pd.DataFrame] = [node_row(path[0], 0.0, "", np.nan)]
    distance = 0.0
    for u, v in zip(path[:-1], path[1:], strict=True):
        if u == v:
            raise InputError(f"profile: the path repeats node {u!r} in a row")
        lid, forward = _link_between(net, u, v)
        length = float(net.pipes.at[lid, "length"]) if lid in net.pipes.index else 0.0
        if lid in piped:
            limit = pipe_limits.get(lid, {}).get("max_pressure",
                                                 overall.get("max_pressure"))
            inner = points.loc[lid]
            inner = inner[(inner.index > 0) & (inner.index < inner.index.max())]
            if not forward:
                inner = inner.iloc[::-1]
            x = inner["x"].to_numpy(dtype=float)
            elevation = inner["elevation"].to_numpy(dtype=float)
            rows.append(pd.DataFrame(dict(
                distance=distance + (x if forward else length - x), node="", link=lid, x=x,
                elevation=elevation, head_initial=inner["head_initial"].to_numpy(),
                head_max=inner["head_max"].to_numpy(), head_min=inner["head_min"].to_numpy(),
                vapour=elevation + hv,
                rating=elevation + limit if limit is not None else np.nan)))
        distance += length
        rows.append(node_row(v, distance, lid, length if forward else 0.0))
    table = pd.concat(rows, ignore_index=True)[COLUMNS]
    # EPANET gives a reservoir a head, no ground (wntr stores the head as its elevation):
    # its row takes its neighbour's ground along the path, as the pipes' points do
    reservoir = table["node"].map(net.nodes["type"]).eq("reservoir").to_numpy()
    if reservoir.any() and not reservoir.all():
        masked = table["elevation"].mask(reservoir)
        ground = masked.copy()
        ground[reservoir] = [_ground(masked, i) for i in np.flatnonzero(reservoir)]
        shift = (ground - table["elevation"]).to_numpy()
        for column in ("elevation", "vapour", "rating"):
            table[column] = table[column] + np.where(reservoir, shift, 0.0)
    table = U.convert_columns(table, QUANTITIES, units)
    table.attrs["path"] = path
    return table


def _neighbours(net, u: str, v: str) -> bool:
    return net.graph.has_edge(u, v) or net.graph.has_edge(v, u)


def _ground(ground: pd.Series, i: int) -> float:
    """The ground [m] of row ``i`` (a reservoir): the next known row's for the first row,
    else the previous known row's."""
    before = ground.iloc[:i].dropna()
    after = ground.iloc[i + 1:].dropna()
    if len(after) and (not len(before) or i == 0):
        return float(after.iloc[0])
    return float(before.iloc[-1]) if len(before) else float(after.iloc[0])
