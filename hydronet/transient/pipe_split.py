"""Runs on a network with points inside its pipes (profiles, blockages, devices at
``"<pipe>@<distance>"``): the run on the split network, its results told of the user's
pipes.

:func:`plan` splits the run's network (:func:`hydronet.network.pipe_points.split`) with
its steady state; :func:`run` runs the same setup on the split network (:func:`on_split`:
its valve movements and the controls' valve actions on a pipe act at the pipe's end, on
its last sub-pipe; its records and limits of a pipe cover every sub-pipe; the virtual
junctions' points are watched against the limits as interior points of the pipe) and
merges the results back:

* ``points``: one pipe id per user pipe, its sub-pipes' points concatenated with ``x``
  along the whole pipe and ``point`` numbered from 0 at its start (a virtual junction's
  point once; a blockage's two sides both, at the same ``x``);
* ``pipe_envelope``: over those points (the cavity columns over the interior points and
  virtual junctions);
* ``flow`` / ``flow_end``: the pipe's flow at its start (first sub-pipe) and end (last);
  the blockages' links are left out;
* ``envelope``, ``head``, ``outflow``, ``cavity``: the virtual junctions appear as nodes
  ``"<pipe>@<distance>"`` (a blockage's end side ``"<pipe>@<distance>+"``);
* ``network``: the user's network, its node table extended by the virtual junctions
  (type junction, the profile's elevation), so that checks and reports find them;
* ``stats['pipe_points']``: virtual node -> [pipe, distance m];
* ``events``, ``stats['controls']``: the controls' actions name the user's pipes.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pandas as pd

from hydronet.errors import InputError
from hydronet.network import pipe_points
from hydronet.network.operating_point import closed_pipes
from hydronet.steady import SteadyState
from hydronet.transient import grid as grid_law
from hydronet.transient.acceptance import (
    DEFAULT_TEMPERATURE,
    resolve_limits,
    vapour_head,
    watched_limit_heads,
)
from hydronet.transient.results import events_table, point_geometry

# How each piece of a Transient's state names the network's elements, for the run on
# the split network (:func:`on_split`). Every attribute of a Transient is in exactly one
# of these (tests/test_pipe_profiles.py checks it), so that a new one is not forgotten:
LINK_FIELDS = frozenset({  # name links: a user pipe becomes its sub-pipes (see on_split);
    "_events", "_inp_controls", "_record_links", "_watched"})  # an event maps its own
NODE_FIELDS = frozenset({  # name nodes, "<pipe>@<x>" ones too: the split makes them nodes
    "_surge", "_record_nodes"})
OTHER_FIELDS = frozenset({  # name no pipe or node (pumps, turbines, settings, the grid)
    "_steady", "_steady_given", "_given_dt", "_grid",
    "_choice", "_grid_key", "_watch_every", "_inp_unsupported", "_inp_notes", "events",
    "net", "duration", "allow_coarse", "wave_speed_tolerance", "demand_model", "friction",
    "cavitation", "temperature", "gas_fraction", "cavity_psi", "pump_check_valves",
    "record_every", "start_at", "use_controls", "short_pipes", "threads"})


def _named_nodes(sim) -> list[str]:
    """Every node the Transient's events, devices, records and triggers name."""
    nodes = [node for node, _, _ in sim._surge]
    nodes += [node for e in sim._events for node in e.nodes()]
    nodes += list(sim._record_nodes or [])
    return nodes


def device_points(sim, more=()) -> dict[str, set[float]]:
    """Pipe -> distances [m] of the points ``"<pipe>@<distance>"`` that the Transient's
    devices, events, records and triggers name (and the nodes ``more``)."""
    out: dict[str, set[float]] = {}
    for node in [*_named_nodes(sim), *more]:
        point = pipe_points.parse_point(node, sim.net.pipes)
        if point is not None and node not in sim.net.nodes.index:
            out.setdefault(point[0], set()).add(point[1])
    return out


def on_split(sim, split: pipe_points.Split) -> dict:
    """The LINK_FIELDS of ``sim`` told of the split network: a valve movement or a
    control's valve action on a pipe acts at its end (on its last sub-pipe, where the
    pipe's inline valve and its valve card sit: each event maps the links it names,
    ``Event.on_split``); a recorded pipe and a pipe's watched limits cover every
    sub-pipe. (The NODE_FIELDS need no change: the split network has
    the points they name as nodes.)"""
    last = split.last

    def controls(cs):
        return [dataclasses.replace(c, actions=tuple(
            dataclasses.replace(a, target=last.get(a.target, a.target))
            for a in c.actions)) for c in cs]

    out = dict(_events=[e.on_split(last) for e in sim._events],
               _inp_controls=controls(sim._inp_controls),
               _record_links=None if sim._record_links is None
               else _sub_ids(sim._record_links, split),
               _watched=sim._watched)
    if sim._watched is not None:
        overall, per_pipe = sim._watched
        out["_watched"] = (overall, {s: v for p, v in per_pipe.items()
                                     for s in _sub_ids([p], split)})
    return out


def point_steady(sim, node: str) -> tuple[float, float]:
    """(steady head [m], elevation [m]) at the point ``node`` (``"<pipe>@<x>"``) of
    ``sim``'s network, from the split of its steady state."""
    split = plan(sim, more=[node])
    if split is None or node not in split.points:
        raise InputError(f"{node!r}: no point of the split network (its pipe is closed at "
                         f"t = 0, or another point lies within {pipe_points.MIN_GAP:g} m)")
    return float(split.head[node]), float(split.net.nodes.at[node, "elevation"])


def plan(sim, more=()) -> pipe_points.Split | None:
    """The split network and steady state of ``sim``'s run (split also at the points
    ``more``); None when no pipe has a point inside it."""
    net = sim.net
    extra = device_points(sim, more)
    if not (pipe_points.profiles_of(net) or pipe_points.blockages_of(net) or extra):
        return None
    state = sim._state()
    closed = set(net.pipes.index[closed_pipes(net, state)])
    return pipe_points.split(net, state.head, state.flow, state.demand, state.status,
                             extra, closed)


def run(sim, split: pipe_points.Split, progress: bool = False):
    """Run ``sim`` on ``split`` and return its Results told of the user's pipes."""
    split_run = type("SplitRun", (type(sim),), {"_watch_state": _watch_state})
    inner = object.__new__(split_run)  # the same Transient on the split network
    inner.__dict__.update(sim.__dict__)
    inner.split = split
    inner.net = split.net
    state = sim._state()
    inner._steady = SteadyState(head=split.head, flow=split.flow, demand=split.demand,
                                status=split.status, pilots=state.pilots,
                                unbalanced=state.unbalanced, time=state.time)
    inner.__dict__.update(on_split(sim, split))
    pipes = split.net.pipes
    if sim._given_dt:
        inner._grid = grid_law.make_grid(pipes["length"], pipes["wave_speed"], sim._grid.dt,
                                         sim.wave_speed_tolerance,
                                         lump=sim.short_pipes == "lump")
        problem = grid_law.coarse_grid_problem(inner._grid, pipes["length"],
                                               pipes["wave_speed"])
        if problem and not sim.allow_coarse:
            raise InputError(f"{sim.net.name} with its pipes split at their inner points: "
                             f"{problem}; use a smaller dt, omit dt for the automatic "
                             f"choice, or pass allow_coarse=True")
    else:
        inner._grid = inner._choice = inner._grid_key = None
    res = inner.run(progress)
    sim._grid, sim._choice, sim._grid_key = inner._grid, inner._choice, inner._grid_key
    return merge(res, split, sim)


def _sub_ids(ids, split: pipe_points.Split) -> list[str]:
    return [s for p in ids for s in ([q.pipe for q in split.parts[p]] if p in split.parts
                                     else [p])]


def _watch_state(self, model):
    """The split run's tally: its points at virtual junctions are watched as the
    pipe's interior points."""
    watch = type(self).__mro__[1]._watch_state(self, model)
    if watch.every[0] <= 0:
        return watch
    idx, pipe = [], []
    off = model.pipes.off
    position = {p: i for i, p in enumerate(model.pipe_ids)}
    for parts in self.split.parts.values():
        for k, part in enumerate(parts):
            i = position.get(part.pipe)
            if i is None:
                continue
            if k > 0:
                idx.append(int(off[i]))
                pipe.append(part.pipe)
            if k < len(parts) - 1:
                idx.append(int(off[i + 1]) - 1)
                pipe.append(part.pipe)
    if not idx:
        return watch

    if self._watched is None:
        overall, _, limits = resolve_limits(self.net, "SI", {}, None, None, None)
    else:
        overall, limits = self._watched
    _, _, _, elevation = point_geometry(self.net, list(model.pipe_ids), off)
    temperature = DEFAULT_TEMPERATURE if self.temperature is None else self.temperature
    idx_a = np.array(idx, np.int64)
    heads = watched_limit_heads(np.array(pipe, dtype=object), np.ones(len(idx), bool),
                                elevation[idx_a], overall, limits,
                                vapour_head(temperature))
    watch.limit[:, idx_a] = heads
    watch.active[:] = np.isfinite(watch.limit).any(axis=1).astype(np.int64)
    return watch


# ---------------------------------------------------------------- merging the results
def merge(res, split: pipe_points.Split, sim):
    """``res`` of the split run told of the user's pipes (see the module docstring)."""
    parts = split.parts
    user = split.original
    drop = [c for c in res.flow.columns if c in split.sub_of or c in split.blockage_links]
    flow = res.flow.drop(columns=drop)
    flow_end = res.flow_end.drop(columns=[c for c in res.flow_end.columns
                                          if c in split.sub_of])
    for pid, ps in parts.items():
        if ps[0].pipe in res.flow.columns:
            flow[pid] = res.flow[ps[0].pipe]
        if ps[-1].pipe in res.flow_end.columns:
            flow_end[pid] = res.flow_end[ps[-1].pipe]
    order = [lid for lid in (sim._record_links or user.links) if lid in flow.columns]
    flow = flow[order]
    flow_end = flow_end[[lid for lid in order if lid in flow_end.columns]]
    for frame in (flow, flow_end):
        frame.columns.name = "id"
    points = _merged_points(res.points, split)
    pipe_env = _merged_pipe_envelope(res, points, split)
    nodes = _user_nodes(user, split)
    stats = dict(res.stats, pipe_points={n: [p, x] for n, (p, x) in split.points.items()})
    named = {sub: pid for pid, sub in split.last.items()}  # the controls' texts: user pipes
    stats["controls"] = [_user_names(text, named) for text in stats.get("controls", [])]
    stats["control_events"] = [{k: _user_names(v, named) if k == "action" else v
                                for k, v in row.items()}
                               for row in stats.get("control_events", [])]
    settings = dict(res.settings)
    if "watched_limits" in settings:  # of the user's pipes, not the sub-pipes
        overall, pipes = sim.watched_limits()
        settings["watched_limits"] = dict(settings["watched_limits"], overall=overall,
                                          pipes=pipes)
    return dataclasses.replace(res, flow=flow, flow_end=flow_end, points=points,
                               pipe_envelope=pipe_env, stats=stats, settings=settings,
                               network=dataclasses.replace(user, nodes=nodes),
                               events=events_table(stats["control_events"]))


def _user_names(text: str, named: dict[str, str]) -> str:
    """``text`` with the split run's sub-pipe ids (``named``: sub-pipe -> user pipe)
    given as the user's pipe ids."""
    for sub, pid in named.items():
        text = re.sub(rf"(?<![\w@.-]){re.escape(sub)}(?![\w@.-])", pid, text)
    return text


def _user_nodes(user, split: pipe_points.Split) -> pd.DataFrame:
    """The user's node table with the virtual junctions of ``split``."""
    virtual = split.net.nodes.loc[list(split.points)]
    return pd.concat([user.nodes, virtual])


def _merged_points(points: pd.DataFrame, split: pipe_points.Split) -> pd.DataFrame:
    """The point table with each split pipe's sub-pipes concatenated (module docstring)."""
    if not len(points):
        return points
    sub_pipe = points["pipe"].astype(object).to_numpy()
    owner = np.array([split.sub_of.get(p, p) for p in sub_pipe], dtype=object)
    offset = np.zeros(len(points))
    keep = np.ones(len(points), bool)
    for ps in split.parts.values():
        for k, part in enumerate(ps):
            rows = sub_pipe == part.pipe
            offset[rows] = part.x0
            if k > 0:
                prev_end = split.net.pipes.at[ps[k - 1].pipe, "end"]
                if split.net.pipes.at[part.pipe, "start"] == prev_end:  # one junction
                    keep[np.flatnonzero(rows & (points["point"].to_numpy() == 0))] = False
    table = points.copy()
    table["x"] = table["x"].to_numpy() + offset
    table["pipe"] = owner
    table = table[keep].reset_index(drop=True)
    ids = list(dict.fromkeys(table["pipe"]))
    table["pipe"] = pd.Categorical(table["pipe"], categories=pd.Index(ids, dtype=object))
    table["point"] = table.groupby("pipe", sort=False, observed=True).cumcount().astype(
        np.int32)
    return table


def _merged_pipe_envelope(res, points: pd.DataFrame, split: pipe_points.Split
                          ) -> pd.DataFrame:
    """The pipe envelope with each split pipe's row made over its merged points."""
    env = res.pipe_envelope
    subs = [s for s in env.index if s in split.sub_of]
    rows = {}
    for pid, ps in split.parts.items():
        mine = points[points["pipe"] == pid]
        if not len(mine):
            continue
        row = {}
        x = mine["x"].to_numpy()
        for column, values, top in (
                ("head_max", mine["head_max"], True), ("head_min", mine["head_min"], False),
                ("pressure_max", mine["head_max"] - mine["elevation"], True),
                ("pressure_min", mine["head_min"] - mine["elevation"], False)):
            v = values.to_numpy()
            j = int(np.argmax(v) if top else np.argmin(v))
            row[column], row[f"x_{column}"] = float(v[j]), float(x[j])
        if "cavity_max" in env.columns:
            row.update(_cavity_row(res, env, ps, split))
        rows[pid] = row
    out = env.drop(index=subs)
    if rows:
        add = pd.DataFrame.from_dict(rows, orient="index")[env.columns]
        out = pd.concat([out, add])
    ids = [p for p in dict.fromkeys(points["pipe"].astype(object))]
    out = out.reindex([i for i in ids if i in out.index])
    out.index.name = "id"
    return out


def _cavity_row(res, env: pd.DataFrame, parts, split: pipe_points.Split) -> dict:
    """cavity_max, t_vapour and their x over a split pipe's sub-pipes and its virtual
    junctions."""
    candidates = [(float(env.at[p.pipe, "cavity_max"]), float(env.at[p.pipe, "t_vapour"]),
                   p.x0 + float(env.at[p.pipe, "x_cavity_max"]),
                   p.x0 + float(env.at[p.pipe, "x_t_vapour"]))
                  for p in parts if p.pipe in env.index]
    owner = split.sub_of[parts[0].pipe]
    for node, (pid, x) in split.points.items():
        if pid == owner and node in res.envelope.index:
            candidates.append((float(res.envelope.at[node, "cavity_max"]),
                               float(res.envelope.at[node, "t_vapour"]), x, x))
    if not candidates:
        return dict(cavity_max=0.0, x_cavity_max=0.0, t_vapour=0.0, x_t_vapour=0.0)
    vol = max(candidates, key=lambda c: c[0])
    tv = max(candidates, key=lambda c: c[1])
    return dict(cavity_max=vol[0], x_cavity_max=vol[2], t_vapour=tv[1], x_t_vapour=tv[3])


def check_point_node(net, node) -> str | None:
    """The canonical name of a point inside a pipe that ``node`` names
    (``"P12@350.0"`` -> ``"P12@350"``), None when it names none."""
    if isinstance(node, str) and node in net.nodes.index:
        return None
    point = pipe_points.parse_point(node, net.pipes)
    if point is None:
        return None
    if not math.isfinite(point[1]):
        raise InputError(f"{node!r}: the distance is not finite")
    return pipe_points.point_name(*point)
