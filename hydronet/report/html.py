"""The HTML report of a transient run: one self-contained file that opens offline.

:func:`write_report` writes what an engineer attaches to a surge study: the run's settings
(network, time step, wave-speed adjustments, models, events, surge devices, and every
estimated input flagged), the acceptance table and its verdict, the map of the network
coloured by the maximum and the minimum pressure, the time series of the worst nodes,
the pressure envelope, profiles along the mains with the worst extremes, the cavity
volumes where a cavity model ran and the surge devices' states. Figures are interactive
(plotly: zoom, pan, hover naming the element and its values); plotly's JavaScript is
inlined once, so the file needs no network and no other file. :func:`load_run` reads a
run folder that ``hydronet surge`` or :meth:`Results.save` wrote, with its network.

Why a function here and not ``Results.report()``: ``report/`` sits above ``transient/``
in the package's layers (a results object cannot import its own report without an
upward import, which tests/test_layering.py refuses), so the report takes the results
rather than the results knowing their report.
"""

from __future__ import annotations

import datetime as _dt
import math
from pathlib import Path

import networkx as nx
import numpy as np
import pandas as pd

import hydronet
from hydronet import __version__
from hydronet import units as U
from hydronet.elements.cavity import vapour_gauge_head
from hydronet.errors import InputError
from hydronet.network.at_time import clock
from hydronet.network.pipe_points import with_points
from hydronet.report import interactive as fig_
from hydronet.report.network_map import map_geometry
from hydronet.report.page import (
    escape,
    event_text,
    figure_html,
    frame_table,
    html_page,
    kv_table,
    write_whole,
)
from hydronet.report.plots import heads_nodes
from hydronet.transient.results import Results

DEFAULT_TEMPERATURE = 20.0  # °C, when a run's settings carry none
MAX_TABLE_ROWS = 50  # violations shown in the acceptance table (the worst first)
CLOSEST_PASSES = 10  # and the checks passed by the smallest margins
MAX_PROFILES = 2

def load_run(folder: str | Path, network: str | Path | None = None):
    """(results, network) of the run folder ``folder``; the network from ``network`` (an
    .inp path) or the one the run's settings name. InputError naming the folder or the
    network when either cannot be read."""
    res = Results.load(folder)
    source = network or res.settings.get("source")
    if not source:
        raise InputError(f"{folder}: the run's settings name no network file; give it "
                         f"(--network FILE)")
    if not Path(source).is_file() and network is None:
        raise InputError(f"{folder}: the run's network {source} is not found; give it "
                         f"(--network FILE)")
    net = with_points(hydronet.load(source), res.stats.get("pipe_points"))
    missing = res.envelope.index.difference(net.nodes.index)
    if len(missing):
        raise InputError(f"{folder}: the network {source} is not the run's: it lacks node "
                         f"{missing[0]!r} (and {len(missing) - 1} more)")
    if hasattr(res, "network"):
        res.network = net
    return res, net


def _units(res, units: str | None) -> dict:
    """The page's unit system (``units``, else the one of the network file's flow units)
    with the labels and factors from SI of pressure and head."""
    system = U.system(units) if units else U.system_of_flow_units(
        res.settings.get("flow_units"))
    return dict(system=system, p=U.label("pressure", system),
                p_scale=U.factor("pressure", system), h=U.label("head", system),
                h_scale=U.factor("head", system), length=U.label("length", system),
                l_scale=U.factor("length", system))


def _start_row(settings: dict) -> list[tuple[str, str]]:
    """The settings row of the run's start time in the EPANET run (none for runs saved
    before start times were recorded)."""
    start = settings.get("start_at")
    if start is None:
        return []

    return [("initial state", f"EPANET's extended-period state at {clock(start)}"
             if start else "EPANET's snapshot at 0:00")]


def _settings_section(res, net) -> str:
    s, st = res.settings, res.stats
    rows = [("network", f"{s.get('network', net.name)} ({s.get('source') or 'no file'})"),
            ("elements", net.summary().split("\n", 1)[-1].replace("\n", ";")),
            ("duration", f"{s.get('duration')} s"),
            *_start_row(s),
            ("time step", f"{float(s.get('dt', math.nan)) * 1000:.4g} ms"
                          + (" (automatic)" if st.get("dt_reason") else " (given)")),
            ("recorded every", f"{s.get('record_every', 1)} steps"),
            ("grid (wave-speed adjustments)", s.get("grid", "")),
            ("friction", s.get("friction")), ("cavitation model", s.get("cavitation") or
                                              "none (liquid only)"),
            ("water temperature", f"{s.get('temperature')} °C"),
            ("demand model", s.get("demand_model")),
            ("pump check valves", s.get("pump_check_valves"))]
    events = [e for e in s.get("events", []) or []
              if not (isinstance(e, dict) and str(e.get("event", "")).startswith("add_"))]
    rows.append(("events", "; ".join(event_text(e) for e in events) or "none"))
    devices = [e for e in s.get("events", []) or []
               if isinstance(e, dict) and str(e.get("event", "")).startswith("add_")]
    rows.append(("surge devices", "; ".join(event_text(e) for e in devices) or "none"))
    if st.get("wall_s") is not None:
        rows.append(("run", f"{st.get('n_steps')} steps × {st.get('n_points')} points in "
                            f"{float(st.get('wall_s')):.2f} s"))
    out = kv_table(rows)
    if st.get("dt_reason"):
        out += f'<p class="note">{escape(st["dt_reason"])}</p>'
    assumed = st.get("assumed") or []
    if assumed:
        frame = pd.DataFrame([{k: a.get(k, "") for k in
                               ("element", "quantity", "value", "unit", "basis")}
                              for a in assumed])
        out += (f'<h3><span class="flag">&#9888; {len(assumed)} estimated inputs</span> '
                f"(not given in the network; check them before relying on the results)</h3>"
                + frame_table(frame, row_class=lambda r: "assumed", table_id="assumed"))
    else:
        out += "<p>No input was estimated: every value came from the network or its cards.</p>"
    warns = st.get("warnings") or []
    if warns:
        out += '<h3 id="warnings">Warnings of the run</h3><ul>' + "".join(
            f"<li>{escape(w)}</li>" for w in warns) + "</ul>"
    return out


def extremes(res, net, u: dict | None = None) -> list[tuple[str, str]]:
    """Rows of the extremes summary over the junctions: highest and lowest pressure,
    largest rise and drop from the initial head (the envelope's ``head_initial``, else the
    recorded heads at t = 0), the highest and lowest inside the pipes; in the units of
    ``u`` (:func:`_units`; default SI)."""
    u = u or dict(p="m", p_scale=1.0, length="m", l_scale=1.0)
    p, k, lu, kl = u["p"], u["p_scale"], u["length"], u["l_scale"]
    junctions = res.envelope.index.intersection(net.nodes.index[net.nodes["type"] ==
                                                                "junction"])
    if not len(junctions):
        return [("extremes", "no junctions")]
    env = res.envelope.loc[junctions]
    hi, lo = env["pressure_max"].idxmax(), env["pressure_min"].idxmin()
    rows = [("highest pressure", f"{env.at[hi, 'pressure_max'] * k:.2f} {p} at node {hi} "
                                 f"(t = {env.at[hi, 't_pressure_max']:.3f} s)"),
            ("lowest pressure", f"{env.at[lo, 'pressure_min'] * k:.2f} {p} at node {lo} "
                                f"(t = {env.at[lo, 't_pressure_min']:.3f} s)")]
    if "head_initial" in env.columns:
        h0 = env["head_initial"]
    elif len(res.head):
        h0 = res.head.iloc[0].reindex(junctions)
    else:
        h0 = None
    if h0 is not None:
        rise, drop = (env["head_max"] - h0).dropna(), (h0 - env["head_min"]).dropna()
        if len(rise):
            up, down = rise.idxmax(), drop.idxmax()
            rows += [("largest rise", f"+{rise[up] * k:.2f} {p} at node {up} "
                                      f"(t = {env.at[up, 't_head_max']:.3f} s)"),
                     ("largest drop", f"−{drop[down] * k:.2f} {p} at node {down} "
                                      f"(t = {env.at[down, 't_head_min']:.3f} s)")]
    pipes = res.pipe_envelope
    if len(pipes):
        ph, pl = pipes["pressure_max"].idxmax(), pipes["pressure_min"].idxmin()
        rows += [("highest pressure in a pipe",
                  f"{pipes.at[ph, 'pressure_max'] * k:.2f} {p} in pipe {ph}, "
                  f"{pipes.at[ph, 'x_pressure_max'] * kl:.1f} {lu} from its start"),
                 ("lowest pressure in a pipe",
                  f"{pipes.at[pl, 'pressure_min'] * k:.2f} {p} in pipe {pl}, "
                  f"{pipes.at[pl, 'x_pressure_min'] * kl:.1f} {lu} from its start")]
    return rows


def _flags(res) -> str:
    """A line pointing at the estimated inputs and the run's warnings, when there are."""
    assumed = len(res.stats.get("assumed") or [])
    warns = len(res.stats.get("warnings") or [])
    if not assumed and not warns:
        return "<p>Every input came from the network or its cards; the run gave no warning.</p>"
    parts = []
    if assumed:
        parts.append(f'<a href="#assumed">{assumed} estimated inputs</a>')
    if warns:
        parts.append(f'<a href="#warnings">{warns} warnings</a>')
    return (f'<p class="flag">&#9888; {" and ".join(parts)}: check them before relying on '
            f"the results (Settings and inputs).</p>")


def _acceptance_view(table: pd.DataFrame) -> pd.DataFrame:
    """The acceptance rows as shown: units in the headers, 'VIOLATED' or blank."""
    unit = str(table["unit"].iloc[0]) if len(table) and "unit" in table else ""
    length = "ft" if unit in ("psi", "ft/s") else "m"
    view = table.drop(columns=[c for c in ("unit",) if c in table.columns]).copy()
    if "violated" in view:
        view["violated"] = np.where(view["violated"].astype(bool), "VIOLATED", "")
    if len(table) and table["unit"].nunique() == 1:
        names = {c: f"{c} [{unit}]" for c in ("extreme", "limit", "margin")}
    else:  # pressures and velocities: each row's unit
        view.insert(len(view.columns) - 1, "unit", table["unit"])
        names = {}
    names.update({c: f"{c} [{length}]" for c in ("x", "x_from", "x_to")})
    names.update({"when": "when [s]", "duration": "duration [s]"})
    return view.rename(columns=names)


def _acceptance(res, acceptance, limits, units: str) -> tuple[str, str, list[str]]:
    """The verdict's HTML, the acceptance table's and the violated elements' ids: ``acceptance`` (an
    :class:`~hydronet.transient.acceptance.Acceptance`), else ``res.check`` against
    ``limits`` and the network's own ``[limits]`` (vapour always)."""
    if acceptance is None and hasattr(res, "check") and getattr(res, "network", None):
        acceptance = res.check(limits=limits, units=units)
    if acceptance is None:
        return ('<p class="verdict none" id="verdict">No acceptance check: no limits were '
                'given.</p>', '<table id="acceptance-table"><tr><td>no limits</td></tr>'
                '</table>', [])
    table = acceptance.table
    cls = "pass" if acceptance.passed else "fail"
    violated = table[table["violated"].astype(bool)]
    within = table[~table["violated"].astype(bool)]
    shown = pd.concat([violated.head(MAX_TABLE_ROWS), within.head(CLOSEST_PASSES)])
    left = len(table) - len(shown)
    more = (f'<p class="note">{left} more checks not shown ('
            f"{max(0, len(violated) - MAX_TABLE_ROWS)} violations, the rest within their "
            f"limits by larger margins); the smallest margins first.</p>" if left else "")
    unchecked = getattr(acceptance, "unchecked", []) or []
    note = (f'<p class="note">Not checked: {escape(", ".join(map(str, unchecked[:20])))}'
            f'{" …" if len(unchecked) > 20 else ""}</p>' if unchecked else "")
    verdict = f'<p class="verdict {cls}" id="verdict">{escape(acceptance.verdict)}</p>'
    body = (frame_table(_acceptance_view(shown), row_class=lambda r: "violated"
                          if r.get("violated") == "VIOLATED" else "",
                          table_id="acceptance-table") + more + note)
    bad = list(dict.fromkeys(str(e) for e in acceptance.violations["element"]))
    return verdict, body, bad


def _length_graph(net):
    """The network as an undirected graph weighted by pipe length [m] (devices 0),
    without the pipes closed in the network (a main does not run through them)."""
    g = nx.Graph()
    g.add_nodes_from(net.nodes.index)
    lengths = net.pipes["length"]
    closed = set(net.pipes.index[net.pipes["status"] == "closed"])
    for u, v, lid in net.graph.edges(keys=True):
        if lid in closed:
            continue
        w = float(lengths[lid]) if lid in lengths.index else 0.0
        if not g.has_edge(u, v) or g[u][v]["weight"] > w:
            g.add_edge(u, v, weight=w)
    return g


def _nearest_storage(net, g, target: str, avoid: set) -> list[str] | None:
    """The shortest path from ``target`` to the nearest tank or reservoir over ``g``
    without the nodes ``avoid``; None when none is reachable."""
    sub = g.subgraph(set(g.nodes) - avoid)
    dist, paths = nx.single_source_dijkstra(sub, target, weight="weight")
    storage = [n for n in net.nodes.index[net.nodes["type"] != "junction"]
               if n in dist and n != target]
    if not storage:
        return None
    end = min(storage, key=lambda n: (dist[n], str(n)))
    return [str(n) for n in paths[end]]


def main_through(net, target: str, graph=None) -> list[str]:
    """The path of a main through ``target``: from the nearest tank or reservoir (by
    pipe length, closed pipes left out) to ``target``, and on to the nearest tank or
    reservoir beyond it that the path does not go back over (a dead end stops there).
    Without any tank or reservoir reachable, from the farthest node."""
    g = graph if graph is not None else _length_graph(net)
    back = _nearest_storage(net, g, target, set())
    if back is None:
        dist, paths = nx.single_source_dijkstra(g, target, weight="weight")
        far = max(dist, key=lambda n: (dist[n], str(n)))
        return [str(n) for n in reversed(paths[far])]
    first = list(reversed(back))
    on = _nearest_storage(net, g, target, set(first[:-1]))
    return first + (on[1:] if on else [])


def profile_paths(res, net, bad: list[str]) -> list[tuple[str, list[str]]]:
    """Up to :data:`MAX_PROFILES` (caption, path) for profiles along the mains with the
    worst extremes: through the junction of the worst violation, of the highest maximum
    and of the lowest minimum pressure, each from the nearest tank or reservoir and on to
    the next (:func:`main_through`); a path inside one already shown is not repeated."""
    junctions = net.nodes.index[net.nodes["type"] == "junction"]
    env = res.envelope.loc[res.envelope.index.intersection(junctions)]
    if not len(env):
        return []
    targets = [("highest maximum pressure", env["pressure_max"].idxmax()),
               ("lowest minimum pressure", env["pressure_min"].idxmin())]
    bad_nodes = [b for b in bad if b in env.index]
    if bad_nodes and bad_nodes[0] not in [t for _, t in targets]:
        targets.insert(0, ("worst violation", bad_nodes[0]))
    graph = _length_graph(net)
    out, seen = [], []
    for caption, node in targets:
        path = main_through(net, str(node), graph)
        if len(path) < 2 or any(set(path) <= set(p) for p in seen):
            continue
        seen.append(path)
        out.append((f"from node {path[0]} through node {node} ({caption}) to node "
                    f"{path[-1]}", path))
    return out[:MAX_PROFILES]


def _profiles(res, net, bad: list[str], profiles, u: dict) -> str:
    if profiles is None:
        profiles = []
        if hasattr(res, "profile") and getattr(res, "network", None) is not None:
            for caption, path in profile_paths(res, net, bad):
                try:
                    table = res.profile(path=path, units=u["system"])
                except InputError:  # no path joins them (a closed link): skip this one
                    continue
                profiles.append((caption, table))
    if not profiles:
        return "<p>No profile: these results carry no grid points along the pipes.</p>"
    parts = []
    for k, (caption, table) in enumerate(profiles):
        path = table.attrs.get("path", [])
        title = f"Profile {caption}" + (f": {len(path)} nodes" if path else "")
        unit = table.attrs.get("units", {}).get("head_max", u["h"])
        parts.append(f'<div class="profile" id="profile-{k}">'
                     + figure_html(fig_.profile_figure(table, title, unit=unit),
                               f"profile-figure-{k}") + "</div>")
    return "".join(parts)


def _cavities(res) -> str:
    if "cavity_max" not in res.envelope.columns:
        return ""
    env = res.envelope
    top = env["cavity_max"].sort_values(ascending=False)
    top = top[top > 0].head(10)
    pipes = res.pipe_envelope
    ptop = pipes["cavity_max"].sort_values(ascending=False) if "cavity_max" in pipes else \
        pd.Series(dtype=float)
    ptop = ptop[ptop > 0].head(10)
    if not len(top) and not len(ptop):
        return ("<p>The cavity model ran; no cavity formed (the pressure stayed above the "
                "vapour pressure everywhere).</p>")
    rows = [dict(element=f"node {n}", cavity_max_m3=env.at[n, "cavity_max"],
                 time_at_vapour_s=env.at[n, "t_vapour"], x_m=math.nan) for n in top.index]
    rows += [dict(element=f"pipe {p}", cavity_max_m3=pipes.at[p, "cavity_max"],
                  time_at_vapour_s=pipes.at[p, "t_vapour"], x_m=pipes.at[p, "x_cavity_max"])
             for p in ptop.index]
    out = frame_table(pd.DataFrame(rows).sort_values("cavity_max_m3", ascending=False))
    recorded = [n for n in top.index if n in res.cavity.columns]
    if recorded:
        out += figure_html(fig_.table_series_figure(res.cavity[recorded], "cavity volume [m³]",
                                                name_of=lambda n: f"node {n}"),
                       "cavity-figure")
    return out


def _devices(res) -> str:
    surge = res.surge
    if not surge.shape[1]:
        return ""
    parts = []
    for k, node in enumerate(dict.fromkeys(surge.columns.get_level_values(0))):
        frame = surge[node]
        parts.append(f"<h3>Device at node {escape(node)}</h3>" + figure_html(
            fig_.table_series_figure(frame, "value (see legend)",
                                     name_of=lambda q: {"flow": "flow into it [m³/s]",
                                                        "level": "level [m]",
                                                        "gas_volume": "gas volume [m³]",
                                                        "gas_head": "gas head, abs. [m]",
                                                        "opening": "opening [-]",
                                                        "air_volume": "air volume [m³]",
                                                        "air_mass": "air mass [kg]"}.get(q, q)),
            f"device-figure-{k}"))
    return "".join(parts)


def write_report(res, path: str | Path, net=None, acceptance=None, limits=None,
                 profiles=None, units: str | None = None, title: str | None = None) -> Path:
    """Write the HTML report of ``res`` (a :class:`~hydronet.transient.Results`) to
    ``path`` and return the path.

    Parameters
    ----------
    net : Network, optional
        The run's network (default: ``res.network``, else the file its settings name).
    acceptance : Acceptance, optional
        A :meth:`Results.check` verdict; by default the check against ``limits`` (a
        limits file or dict) and the network's own ``[limits]``, when the results can
        check themselves.
    profiles : list of (caption, DataFrame), optional
        Profiles (:meth:`Results.profile` tables) to show; by default along the shortest
        paths from the event's element to the nodes of the worst extremes.
    units : 'SI' or 'US', optional
        Units of the page (default: those of the network file's flow units).
    """
    if net is None:
        net = getattr(res, "network", None)
    if net is None:
        source = res.settings.get("source")
        if not source or not Path(source).is_file():
            raise InputError("write_report: give the run's network (net=...); its file "
                             f"{source!r} is not found")
        net = hydronet.load(source)
    net = with_points(net, getattr(res, "stats", {}).get("pipe_points"))  # the run's
    if hasattr(res, "network") and getattr(res, "network", None) is None:  # inner points
        res.network = net
    u = _units(res, units)
    temperature = res.settings.get("temperature")
    hv = vapour_gauge_head(DEFAULT_TEMPERATURE if temperature is None else temperature)
    geo = map_geometry(net)
    elevation, types = net.nodes["elevation"], net.nodes["type"]
    verdict, accept_html, bad = _acceptance(res, acceptance, limits, u["system"])
    sections = [("summary", "Summary", verdict + kv_table(extremes(res, net, u))
                 + _flags(res)),
                ("map", "Network map", figure_html(fig_.map_figure(
                    res, net, geo, bad, unit=u["p"], scale=u["p_scale"],
                    length_unit=u["length"], length_scale=u["l_scale"]), "map-figure")),
                ("acceptance", "Acceptance", accept_html)]
    if res.head.shape[1]:
        nodes, left_out = heads_nodes(res, hv, n=6, node_types=types)
        env = res.envelope
        roles = {}
        if nodes:
            roles[env.loc[nodes, "pressure_max"].idxmax()] = "highest pressure"
            low = env.loc[nodes, "pressure_min"].idxmin()
            roles[low] = (roles.get(low, "") + " lowest pressure").strip()
            for n in nodes:
                if env.at[n, "pressure_min"] < hv and n not in roles:
                    roles[n] = "below vapour"
        more = (f'<p class="note">{left_out} more nodes fell below vapour; the acceptance '
                f"table lists them.</p>" if left_out else "")
        sections.append(("series", "Worst nodes over time", figure_html(fig_.series_figure(
            res, nodes, elevation, hv, roles, unit=u["p"], scale=u["p_scale"]),
            "series-figure") + more))
    if "head_initial" in res.envelope.columns:
        initial = res.envelope["head_initial"] - elevation.reindex(res.envelope.index)
    elif len(res.head):
        initial = res.head.iloc[0] - elevation.reindex(res.head.columns)
    else:
        initial = None
    sections.append(("envelope", "Pressure envelope", figure_html(fig_.envelope_figure(
        res, types, initial, unit=u["p"], scale=u["p_scale"]), "envelope-figure")))
    sections.append(("profiles", "Profiles along the mains", _profiles(res, net, bad,
                                                                        profiles, u)))
    cav = _cavities(res)
    if cav:
        sections.append(("cavities", "Cavities (column separation)", cav))
    dev = _devices(res)
    if dev:
        sections.append(("devices", "Surge devices", dev))
    sections.append(("settings", "Settings and inputs", _settings_section(res, net)))
    all_events = res.settings.get("events", []) or []
    is_device = [isinstance(e, dict) and str(e.get("event", "")).startswith("add_")
                 for e in all_events]
    events = "; ".join(event_text(e) for e, d in zip(all_events, is_device, strict=True)
                       if not d)
    devices = [f"{e['event'][4:].replace('_', ' ')} at node {e.get('node')}"
               for e, d in zip(all_events, is_device, strict=True) if d]
    if devices:
        events += f" — surge devices: {', '.join(devices)}"
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    subtitle = (f"<p>{escape(events or 'no event')}</p><p>hydronet {__version__}, {stamp}; "
                f"units {u['system']} (pressure in {escape(u['p'])})</p>")
    name = res.settings.get("network", net.name)
    return write_whole(path, html_page(title or f"Surge study: {name}", subtitle, sections))


__all__ = ["extremes", "load_run", "main_through", "profile_paths", "write_report"]
