"""Acceptance checks of a transient run: pressures and velocities against limits.

A surge study ends in the question "which elements exceed the pipe rating, fall below the
minimum pressure or reach vapour, where, by how much, when and for how long". This module
answers it over every node and every interior point of every pipe (a pipe's end points
are its nodes). :func:`check` is what ``Results.check`` calls.

Limits come from, in increasing precedence: the network sidecar's ``[limits]`` (see
:mod:`hydronet.network.sidecar`), a limits file or dict (``limits=``), the keyword
arguments; then, more specific, the groups (``[limits.groups.<name>]``), the per-element
tables (``[limits.nodes.<id>]``, ``[limits.pipes.<id>]``) and ``per_node``/``per_pipe``.
The network-wide limits apply to every junction and every pipe; reservoirs and tanks
(whose pressure is their level) are checked only where a group or a per-node limit names
them.

Checks (``check`` column):

``max_pressure``  the largest pressure [m of water, gauge] reached, against the rating
``min_pressure``  the lowest pressure reached, against the minimum service pressure
``vapour``        the lowest pressure, against the vapour pressure at the run's water
                  temperature (gauge). Without a cavity model a pressure below it is a
                  violation (the liquid model no longer holds); with one (DVCM/DGCM, which
                  hold a section at vapour) any time at vapour is one
``max_velocity``  the largest |flow|/area [m/s] of the pipe's recorded flows (at its two
                  ends, ``Results.flow`` and ``flow_end``); pipes whose flows were not
                  recorded are not checked and are listed in ``Acceptance.unchecked``

Every row's ``margin`` is how far the extreme stays inside its limit (limit - extreme for
an upper limit, extreme - limit for a lower one): negative when violated, 0 exactly at
the limit (which passes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hydronet import units as U
from hydronet.elements.cavity import vapour_gauge_head
from hydronet.errors import InputError
from hydronet.network import sidecar
from hydronet.network.toml_file import did_you_mean
from hydronet.transient.state import WATCH_CHECKS

CHECKS = ("max_pressure", "min_pressure", "vapour", "max_velocity")
UPPER = {"max_pressure": True, "min_pressure": False, "vapour": False, "max_velocity": True}
QUANTITY = {"max_pressure": "pressure", "min_pressure": "pressure", "vapour": "pressure",
            "max_velocity": "velocity"}
SI_KEY = {"max_pressure": "max_pressure_m", "min_pressure": "min_pressure_m",
          "max_velocity": "max_velocity_m_s", "vapour": "vapour"}
DEFAULT_TEMPERATURE = 20.0  # °C, when the run's settings carry none
LIMIT_MATCH = 1e-9  # m: a watched limit is the checked one within this (round-off)
COLUMNS = ["element", "kind", "check", "x", "x_from", "x_to", "points", "extreme", "limit",
           "margin", "when", "duration", "violated", "unit"]
LENGTH_COLUMNS = ("x", "x_from", "x_to")


@dataclass
class Acceptance:
    """The verdict of :func:`check`.

    Attributes
    ----------
    table : DataFrame
        One row per checked element and check at its worst place, the smallest margin
        first: ``element`` (node or pipe id), ``kind`` ('node' or 'pipe'), ``check`` (see
        the module docstring), ``x`` where along the pipe the extreme is [m or ft from the
        pipe's start; NaN for a node], ``x_from``, ``x_to`` the stretch of the pipe's
        interior points beyond the limit and ``points`` how many (0 when within),
        ``extreme``, ``limit``, ``margin`` (in ``unit``), ``when`` [s] the time of the
        extreme (nodes: to the step; the recorded flows for velocities; interior pipe
        points: of the worst point's largest or smallest head sampled every record_every
        steps), ``duration`` [s] how long it lasted: for recorded nodes and flows the
        recording intervals that start at a sample beyond the limit (each counts dt ×
        record_every; a limit exceeded all run long gives the run's duration); for a
        pipe the longest time any of its interior points was beyond, counted the same
        way by the engine against the limits it watched (``Transient.watch_limits``, by
        default the sidecar's ``[limits]`` and vapour); for vapour with a cavity model
        the time at vapour of the node or of the pipe's longest point; NaN where no time
        series exists (nodes not recorded; pipes whose limits here differ from the ones
        the run watched), ``violated`` (bool), ``unit`` of extreme, limit and margin
        ('m', 'psi', 'm/s', 'ft/s').
    units : str
        'SI' or 'US', the units of the table.
    unchecked : list of str
        What could not be checked (pipes without recorded flows for a velocity limit).
    """

    table: pd.DataFrame
    units: str
    unchecked: list[str] = field(default_factory=list)

    @property
    def violations(self) -> pd.DataFrame:
        """The rows whose limit is violated, worst (most negative margin) first."""
        return self.table[self.table["violated"]]

    @property
    def passed(self) -> bool:
        """True when no limit is violated."""
        return not bool(self.table["violated"].any())

    def worst(self, n: int = 5) -> pd.DataFrame:
        """The ``n`` rows with the smallest margins (violations first)."""
        return self.table.head(n)

    @property
    def verdict(self) -> str:
        """One line: PASS or FAIL, how many limits are violated where, the worst one."""
        t = self.table
        if not len(t):
            return "PASS: no limits to check"
        counted = f"{t['element'].nunique()} elements"
        bad = self.violations
        if not len(bad):
            row = t.iloc[0]
            return (f"PASS: {len(t)} checks at {counted} within their limits; smallest "
                    f"margin {_describe(row, self.units)}")
        per_check = ", ".join(f"{c} {k}" for c, k in bad["check"].value_counts().items())
        worst = bad.iloc[0]
        lasted = f" for {worst['duration']:.3g} s" if np.isfinite(worst["duration"]) else ""
        return (f"FAIL: {len(bad)} violation{'s' if len(bad) > 1 else ''} at "
                f"{bad['element'].nunique()} of {counted} ({per_check}); worst "
                f"{_describe(worst, self.units)}{lasted}")

    def lines(self, n: int = 5) -> list[str]:
        """The ``n`` worst rows, one line each: verdict, margin, check, where, extreme
        against limit, when and for how long."""
        out = []
        for _, row in self.worst(n).iterrows():
            text = f"{'FAIL' if row['violated'] else 'ok  '} {_describe(row, self.units)}"
            if row["points"] > 0:
                length = U.label("length", self.units)
                text += (f"; {row['points']} points beyond, x = {row['x_from']:.4g} … "
                         f"{row['x_to']:.4g} {length}")
            if np.isfinite(row["when"]):
                text += f"; at t = {row['when']:.3f} s"
            if np.isfinite(row["duration"]) and row["violated"]:
                text += f"; for {row['duration']:.3f} s"
            out.append(text)
        return out

    def __str__(self) -> str:
        return self.verdict


def _describe(row: pd.Series, units: str = "SI") -> str:
    """'-12.3 psi: max_pressure at pipe P1 (x = 250 ft), 162.3 psi against 150 psi'."""
    where = f"{row['kind']} {row['element']}"
    if np.isfinite(row["x"]):
        where += f" (x = {row['x']:.4g} {U.label('length', units)})"
    return (f"{row['margin']:+.4g} {row['unit']}: {row['check']} at {where}, "
            f"{row['extreme']:.4g} {row['unit']} against {row['limit']:.4g} {row['unit']}")


def resolve_limits(net, units: str, given: dict, per_node: dict | None,
                   per_pipe: dict | None, limits: str | Path | dict | None
                   ) -> tuple[dict, dict, dict]:
    """The limits [SI] of every checked node and pipe: (network-wide, node id -> {check:
    value}, pipe id -> {check: value}); ``given``, ``per_node`` and ``per_pipe`` are in
    ``units``; ``limits`` is a limits file, or a dict as
    :func:`hydronet.network.sidecar.read_limits_file` returns."""
    tables = [net.options.get("limits", {})]
    if isinstance(limits, str | Path):
        path = Path(limits)
        read = sidecar.read_limits_file(path)
        sidecar.check_limit_ids(read, path, net.pipes.index, net.nodes.index)
        tables.append(read)
    elif isinstance(limits, dict):
        sidecar.check_limit_ids(limits, "limits", net.pipes.index, net.nodes.index)
        tables.append(limits)
    elif limits is not None:
        raise InputError(f"check: limits must be a limits TOML file or a dict, got "
                         f"{type(limits).__name__}")
    overall: dict = {}
    for table in tables:
        overall.update(_from_si_keys(table))
    overall.update(_in_si(given, units, "check"))
    overall.setdefault("vapour", True)
    nodes: dict = {}
    pipes: dict = {}
    for table in tables:  # groups, then elements, each file over the sidecar
        for entry in table.get("groups", {}).values():
            values = _from_si_keys(entry)
            for nid in entry.get("nodes", []):
                nodes.setdefault(nid, {}).update(values)
            for pid in entry.get("pipes", []):
                pipes.setdefault(pid, {}).update(values)
    for table in tables:
        for sub, out in (("nodes", nodes), ("pipes", pipes)):
            for eid, entry in table.get(sub, {}).items():
                out.setdefault(eid, {}).update(_from_si_keys(entry))
    for what, extra, out in (("per_node", per_node, nodes), ("per_pipe", per_pipe, pipes)):
        for eid, entry in (extra or {}).items():
            key = net.node_id(eid) if what == "per_node" else _pipe_id(net, eid)
            if not isinstance(entry, dict):
                raise InputError(f"check: {what}[{eid!r}] must be a dict of limits "
                                 f"({', '.join(CHECKS)}), got {type(entry).__name__}")
            if what == "per_node" and entry.get("max_velocity") is not None:
                raise InputError(f"check: per_node[{eid!r}]: a velocity limit is a pipe's; "
                                 f"give it in per_pipe or max_velocity")
            out.setdefault(key, {}).update(_in_si(entry, units, f"{what}[{eid!r}]"))
    return overall, nodes, pipes


def _pipe_id(net, pid) -> str:
    pid = net.link_id(pid)
    if pid not in net.pipes.index:
        raise InputError(f"{net.name}: link {pid!r} is a {net.link_kind(pid)}, not a pipe; "
                         f"per_pipe limits are for pipes")
    return pid


def _from_si_keys(table: dict) -> dict:
    """{check: value} of a read limits table (keys max_pressure_m ...)."""
    return {c: table[k] for c, k in SI_KEY.items() if k in table}


def _in_si(values: dict, units: str, what: str) -> dict:
    """{check: value [SI]} of limits given as {check: value in ``units``}; None is skipped."""
    out = {}
    for key, value in values.items():
        if key not in CHECKS:
            raise InputError(f"{what}: unknown limit {key!r}{did_you_mean(key, CHECKS)}; "
                             f"expected {', '.join(CHECKS)}")
        if value is None:
            continue
        if key == "vapour":
            if not isinstance(value, bool | np.bool_):
                raise InputError(f"{what}: vapour must be True or False, got {value!r}")
            out[key] = bool(value)
            continue
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{what}: {key} must be a number of "
                             f"{U.label(QUANTITY[key], units)}, got {value!r}") from None
        if not np.isfinite(number) or (key == "max_velocity" and number <= 0.0):
            raise InputError(f"{what}: {key} must be a finite"
                             f"{' positive' if key == 'max_velocity' else ''} number of "
                             f"{U.label(QUANTITY[key], units)}, got {value!r}")
        out[key] = float(U.from_system(number, QUANTITY[key], units))
    return out


def check(res, units: str, max_pressure=None, min_pressure=None, vapour=None,
          max_velocity=None, per_node: dict | None = None, per_pipe: dict | None = None,
          limits: str | Path | dict | None = None) -> Acceptance:
    """The acceptance of the run ``res`` (a :class:`~hydronet.transient.results.Results`
    with its network) against the limits (module docstring); limits given here and the
    table are in ``units`` ('SI': m of water gauge and m/s; 'US': psi and ft/s)."""
    net = res.network
    if net is None:
        raise InputError("check: these Results carry no network (run them with Transient)")
    units = U.system(units)
    given = dict(max_pressure=max_pressure, min_pressure=min_pressure, vapour=vapour,
                 max_velocity=max_velocity)
    overall, node_limits, pipe_limits = resolve_limits(
        net, units, {k: v for k, v in given.items() if v is not None}, per_node, per_pipe,
        limits)
    temperature = res.settings.get("temperature")
    hv = vapour_head(DEFAULT_TEMPERATURE if temperature is None else temperature)
    dt_rec = float(res.settings.get("dt", np.nan)) * int(res.settings.get("record_every", 1))
    cavity = "t_vapour" in res.envelope.columns
    rows = [*_node_rows(res, net, overall, node_limits, hv, dt_rec, cavity),
            *_point_rows(res, overall, pipe_limits, hv, cavity)]
    velocity_rows, unchecked = _velocity_rows(res, net, overall, pipe_limits, dt_rec)
    rows += velocity_rows
    table = pd.DataFrame(rows, columns=COLUMNS) if rows else pd.DataFrame(columns=COLUMNS)
    table = _in_units(table, units)
    table = table.sort_values(["violated", "margin"], ascending=[False, True],
                              kind="stable").reset_index(drop=True)
    return Acceptance(table=table, units=units, unchecked=unchecked)


def vapour_head(temperature: float) -> float:
    """Vapour pressure [m of water, gauge] at ``temperature`` [°C]."""
    return vapour_gauge_head(float(temperature))


def _limit(check_name: str, overall: dict, specific: dict, eid: str) -> float | None:
    """The limit of ``check_name`` for element ``eid``: its own, else the network-wide."""
    return specific.get(eid, {}).get(check_name, overall.get(check_name))


def _node_rows(res, net, overall, node_limits, hv, dt_rec, cavity) -> list[dict]:
    env = res.envelope
    kinds = net.nodes["type"].reindex(env.index)
    z = net.nodes["elevation"].reindex(env.index)
    rows = []
    for check_name in CHECKS[:3]:
        for nid in env.index:
            if kinds[nid] != "junction" and check_name not in node_limits.get(nid, {}):
                continue  # reservoirs and tanks only where named
            limit = _limit(check_name, overall, node_limits, nid)
            if check_name == "vapour":
                if not limit:
                    continue
                limit = hv
            if limit is None:
                continue
            upper = UPPER[check_name]
            extreme = float(env.at[nid, "pressure_max" if upper else "pressure_min"])
            when = float(env.at[nid, "t_pressure_max" if upper else "t_pressure_min"])
            margin = limit - extreme if upper else extreme - limit
            violated = margin < 0.0
            duration = np.nan
            if nid in res.head.columns:
                pressure = res.head[nid].to_numpy() - float(z[nid])
                beyond = pressure > limit if upper else pressure < limit
                duration = float(beyond[:-1].sum()) * dt_rec
            if check_name == "vapour" and cavity:
                duration = float(env.at[nid, "t_vapour"])
                violated = violated or duration > 0.0
            rows.append(dict(element=nid, kind="node", check=check_name, x=np.nan,
                             x_from=np.nan, x_to=np.nan, points=0, extreme=extreme,
                             limit=limit, margin=margin, when=when, duration=duration,
                             violated=bool(violated), unit=QUANTITY[check_name]))
    return rows


def _point_rows(res, overall, pipe_limits, hv, cavity) -> list[dict]:
    """Per pipe and pressure check, the worst of its interior points."""
    pts = res.points
    if not len(pts):
        return []
    last = pts.groupby("pipe", sort=False, observed=True)["point"].transform("max")
    inner = pts[(pts["point"] > 0) & (pts["point"] < last)]
    if not len(inner):
        return []
    pipe = inner["pipe"].to_numpy(dtype=object)
    elevation = inner["elevation"].to_numpy()
    rows = []
    for check_name in CHECKS[:3]:
        limit = point_limits(pipe, check_name, overall, pipe_limits, hv)
        keep = np.isfinite(limit)
        if not keep.any():
            continue
        upper = UPPER[check_name]
        value = inner["head_max" if upper else "head_min"].to_numpy() - elevation
        margin = limit - value if upper else value - limit
        frame = pd.DataFrame(dict(pipe=pipe, x=inner["x"].to_numpy(), value=value,
                                  limit=limit, margin=margin))
        beyond = margin < 0.0
        if check_name == "vapour" and cavity:
            t_vap = inner["t_vapour"].to_numpy()
            beyond = beyond | (t_vap > 0.0)
            frame["t_vapour"] = t_vap
        frame["beyond"] = beyond
        frame["when"] = inner["t_head_max" if upper else "t_head_min"].to_numpy() \
            if "t_head_max" in inner.columns else np.nan
        watched = res.settings.get("watched_limits")
        if watched and "t_vapour" not in frame.columns:
            # the engine's tally holds for this check where it watched the same limit
            seen = point_limits(pipe, check_name, watched["overall"], watched["pipes"], hv)
            tallied = np.abs(seen - limit) <= LIMIT_MATCH  # NaN (not watched): False
            beyond = inner.get(f"t_beyond_{check_name}")
            frame["t_beyond"] = np.where(tallied, beyond, np.nan) if beyond is not None \
                else np.nan
        frame = frame[keep]
        worst = frame.loc[frame.groupby("pipe", sort=False)["margin"].idxmin()]
        bad = frame[frame["beyond"]]
        span = bad.groupby("pipe", sort=False)["x"].agg(["min", "max", "size"])
        longest = None  # per pipe, the longest time any of its points was beyond
        for column in ("t_vapour", "t_beyond"):
            if column in frame.columns:
                longest = frame.groupby("pipe", sort=False)[column].max(skipna=False)
        for r in worst.itertuples(index=False):
            n_bad = int(span.at[r.pipe, "size"]) if r.pipe in span.index else 0
            duration = float(longest[r.pipe]) if longest is not None else np.nan
            rows.append(dict(
                element=r.pipe, kind="pipe", check=check_name, x=float(r.x),
                x_from=float(span.at[r.pipe, "min"]) if n_bad else np.nan,
                x_to=float(span.at[r.pipe, "max"]) if n_bad else np.nan, points=n_bad,
                extreme=float(r.value), limit=float(r.limit), margin=float(r.margin),
                when=float(r.when), duration=duration, violated=n_bad > 0,
                unit=QUANTITY[check_name]))
    return rows


def point_limits(pipe: np.ndarray, check_name: str, overall: dict, pipe_limits: dict,
                 hv: float) -> np.ndarray:
    """The limit [m of water, gauge; NaN none] of the pressure check ``check_name`` at each
    point whose pipe id is in ``pipe``: the pipe's own limit, else the network-wide one;
    for 'vapour' the vapour pressure ``hv`` where the check is on."""
    own = {p: v[check_name] for p, v in pipe_limits.items() if check_name in v}
    default = overall.get(check_name)
    if check_name == "vapour":
        on = pd.Series(pipe).map(own).fillna(bool(default)).to_numpy(dtype=bool) \
            if own else np.full(len(pipe), bool(default))
        return np.where(on, hv, np.nan)
    base = np.nan if default is None else float(default)
    return pd.Series(pipe).map(own).fillna(base).to_numpy(dtype=float) if own \
        else np.full(len(pipe), base)


def watched_limit_heads(pipe: np.ndarray, interior: np.ndarray, elevation: np.ndarray,
                        overall: dict, pipe_limits: dict, hv: float) -> np.ndarray:
    """The limits the engine tallies every point against (``state.Watch.limit``), one row
    per check of ``state.WATCH_CHECKS``, as heads [m] (elevation +
    limit); ±inf where a point has none. Only ``interior`` points carry limits (a pipe's
    end points are its nodes, checked from the node recordings). ``pipe`` holds each
    point's pipe id, ``elevation`` its elevation [m]."""
    heads = np.empty((len(WATCH_CHECKS), len(pipe)))
    for row, check_name in enumerate(WATCH_CHECKS):
        limit = point_limits(pipe, check_name, overall, pipe_limits, hv)
        none = np.inf if UPPER[check_name] else -np.inf
        heads[row] = np.where(interior & np.isfinite(limit), elevation + limit, none)
    return heads


def _velocity_rows(res, net, overall, pipe_limits, dt_rec) -> tuple[list[dict], list[str]]:
    """Per pipe with a velocity limit, its largest recorded |flow|/area at either end."""
    rows: list[dict] = []
    wanted = [p for p in net.pipes.index
              if _limit("max_velocity", overall, pipe_limits, p) is not None]
    if not wanted:
        return rows, []
    recorded = [p for p in wanted if p in res.flow.columns and p in res.flow_end.columns]
    missing = [p for p in wanted if p not in recorded]
    unchecked = [f"max_velocity of {len(missing)} pipes whose flows were not recorded: "
                 f"{', '.join(missing[:8])}{' ...' if len(missing) > 8 else ''}"] \
        if missing else []
    if not recorded:
        return rows, unchecked
    area = np.pi * net.pipes.loc[recorded, "diameter"].to_numpy(dtype=float) ** 2 / 4.0
    vs = np.abs(res.flow[recorded].to_numpy()) / area
    ve = np.abs(res.flow_end[recorded].to_numpy()) / area
    times = res.flow.index.to_numpy(dtype=float)
    length = net.pipes.loc[recorded, "length"].to_numpy(dtype=float)
    for j, pid in enumerate(recorded):
        limit = float(_limit("max_velocity", overall, pipe_limits, pid))
        at_end = ve[:, j].max() > vs[:, j].max()
        series = ve[:, j] if at_end else vs[:, j]
        k = int(np.argmax(series))
        extreme = float(series[k])
        beyond = (vs[:, j] > limit) | (ve[:, j] > limit)
        margin = limit - extreme
        rows.append(dict(element=pid, kind="pipe", check="max_velocity",
                         x=float(length[j]) if at_end else 0.0, x_from=np.nan, x_to=np.nan,
                         points=0, extreme=extreme, limit=limit, margin=margin,
                         when=float(times[k]), duration=float(beyond[:-1].sum()) * dt_rec,
                         violated=bool(margin < 0.0), unit="velocity"))
    return rows, unchecked


def _in_units(table: pd.DataFrame, units: str) -> pd.DataFrame:
    """The table (values in SI, ``unit`` holding the quantity) in ``units``."""
    out = table.copy()
    for quantity in ("pressure", "velocity"):
        rows = out["unit"] == quantity
        f = U.factor(quantity, units)
        for column in ("extreme", "limit", "margin"):
            out.loc[rows, column] = out.loc[rows, column].astype(float) * f
        out.loc[rows, "unit"] = U.label(quantity, units)
    for column in LENGTH_COLUMNS:
        out[column] = out[column].astype(float) * U.factor("length", units)
    out["points"] = out["points"].astype(int)
    out["violated"] = out["violated"].astype(bool)
    return out
