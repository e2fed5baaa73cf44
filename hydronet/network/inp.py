"""Read EPANET .inp files (through wntr) into a :class:`Network`, all in SI.

A sidecar ``<name>.toml`` beside the .inp may set per-pipe wave speeds, pump data, valve
cards and surge devices (:mod:`hydronet.network.sidecar`)::

    [wave_speed]          # m/s
    default = 1100.0      # optional, overrides the load() argument
    P12 = 1250.0

    [pumps.PU1]
    inertia_kg_m2 = 12.0          # WR² of pump + motor
    rated_speed_rpm = 1480.0
    efficiency = 0.8              # at the rated point

Everything is checked before anything runs: the .inp line by line
(:mod:`hydronet.network.inp_check`), the sidecar strictly, then the SI tables (finite,
positive lengths, diameters, roughness and wave speeds; finite elevations and demands);
each fault is an InputError naming the file, the line and the element. A wave speed above
what water in any pipe can carry (:data:`MAX_PLAUSIBLE_WAVE_SPEED`) is warned
(:class:`~hydronet.errors.PlausibilityWarning`), not refused.
"""

from __future__ import annotations

import importlib.resources
import math
import re
import tempfile
import tomllib
import warnings
from pathlib import Path

import networkx as nx
import pandas as pd

from hydronet.elements.surge_devices import KINDS
from hydronet.errors import HydronetWarning, InputError, PlausibilityWarning
from hydronet.network import inp_check, pipe_points
from hydronet.network.catalogue import catalogue, set_to_setting
from hydronet.network.model import Network
from hydronet.network.sidecar import (
    SITE_KEYS,
    check_ids,
    finite_positive,
    read_sidecar,
    sidecar_path,
)
from hydronet.network.toml_file import did_you_mean, listing

DEFAULT_WAVE_SPEED = 1200.0  # m/s, a typical value for ductile iron / steel mains
MAX_PLAUSIBLE_WAVE_SPEED = 1500.0  # m/s: water's own sound speed (~1,480 m/s at 20 °C, in
# a rigid pipe; a pipe's elasticity only lowers it). Above it, a unit slip (ft/s) is likely.
FT_PER_M = 1.0 / 0.3048


def load(path: str | Path, wave_speed: float = DEFAULT_WAVE_SPEED) -> Network:
    """Load an EPANET network for transient analysis.

    Parameters
    ----------
    path : str or Path
        The EPANET .inp file. A bare file name that is not in the current folder names a
        network shipped with hydronet (``hydronet.load("Net3.inp")``). A sidecar
        ``<stem>.toml`` beside it is read when present.
    wave_speed : float
        Pressure-wave speed for every pipe [m/s]; the sidecar may override it per pipe.
    """
    return read_inp(path, wave_speed=wave_speed)


def read_inp(path: str | Path, wave_speed: float = DEFAULT_WAVE_SPEED) -> Network:
    """Read ``path`` with wntr and build the :class:`Network` tables (see :func:`load`)."""
    path = resolve_path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, expected an EPANET .inp file")
    text = _read_text(path)
    if not text.strip():
        raise InputError(f"{path}: the file is empty, expected an EPANET .inp file")
    if not finite_positive(wave_speed) or isinstance(wave_speed, bool):
        raise InputError(f"wave_speed must be a positive number of m/s, got {wave_speed!r}")
    wn = _read_with_wntr(path, text)
    side = sidecar_path(path)
    sidecar = read_sidecar(side) if side.is_file() else {}
    return from_wntr(wn, name=path.stem, wave_speed=float(wave_speed), sidecar=sidecar,
                     source=path, text=text)


def resolve_path(path: str | Path) -> Path:
    """``path``, or the bundled network of that name when ``path`` is a bare file name
    that does not exist here (``"Net3.inp"`` -> hydronet/networks/Net3.inp)."""
    path = Path(path)
    if path.exists() or path.name != str(path) or not path.name:
        return path
    bundled = Path(str(importlib.resources.files("hydronet.networks") / path.name))
    return bundled if bundled.is_file() else path


def from_wntr(wn, name: str, wave_speed: float = DEFAULT_WAVE_SPEED,
              sidecar: dict | None = None, source: Path | None = None,
              text: str | None = None) -> Network:
    """Build a :class:`Network` from a wntr ``WaterNetworkModel`` (already in SI);
    ``sidecar`` is :func:`hydronet.network.sidecar.read_sidecar`'s result and ``text``
    the .inp's text (to name lines in errors)."""
    sidecar = sidecar or {}
    where = str(source) if source else name
    side = sidecar_path(source) if source else Path(f"{name}.toml")
    lines = _Lines(where, text)
    nodes = _node_table(wn)
    pipes = _pipe_table(wn)
    pumps = _pump_table(wn, sidecar.get("pumps", {}))
    valves = _valve_table(wn)
    check_ids(sidecar, side, pipes.index, pumps.index, [*pipes.index, *pumps.index,
                                                      *valves.index], nodes.index,
              nodes.index[nodes["type"] == "tank"])
    _apply_wave_speeds(pipes, wave_speed, sidecar.get("wave_speed", {}), side)
    _validate(nodes, pipes, pumps, valves, lines)
    _warn_wave_speeds(pipes, where)
    graph = nx.MultiDiGraph()
    graph.add_nodes_from(nodes.index)
    for kind, table in (("pipe", pipes), ("pump", pumps), ("valve", valves)):
        graph.add_edges_from((start, end, lid, {"kind": kind}) for start, end, lid in zip(
            table["start"].tolist(), table["end"].tolist(), table.index.tolist(), strict=True))
    isolated = [n for n, degree in graph.degree() if degree == 0]
    if isolated:
        raise InputError(f"{lines.at('node', isolated[0])} node {isolated[0]!r} is not "
                         f"connected to any link"
                         + (f" (and {len(isolated) - 1} more)" if len(isolated) > 1 else ""))
    options = {k: sidecar[k] for k in ("pumps", "limits", "tanks") if sidecar.get(k)}
    options.update(_pipe_points(sidecar, side, pipes, nodes))
    tags = _tags(wn, lines)
    cards = _assign_cards(tags, sidecar.get("valves", {}), pipes, pumps, valves, side,
                          where)
    devices = _assign_devices(tags, sidecar.get("devices", {}), side)
    for pid, card in cards.items():
        if card.model == "check" and pid in pipes.index:
            pipes.loc[pid, "status"] = "cv"  # a check card makes the pipe a check-valve pipe
    return Network(name=name, graph=graph, nodes=nodes, pipes=pipes, pumps=pumps,
                   valves=valves, wn=wn, source=source, options=options, cards=cards,
                   devices=devices)


def _pipe_points(sidecar: dict, side: Path, pipes: pd.DataFrame, nodes: pd.DataFrame
                 ) -> dict:
    """The sidecar's profiles and blockages checked against the pipes (``options`` keys
    ``profiles``: pipe -> inner (distance, elevation) points; ``blockages``: pipe ->
    [Blockage]); see :mod:`hydronet.network.pipe_points`."""
    out: dict = {}
    for pid, (distances, elevations) in sidecar.get("profiles", {}).items():
        where = f"{side}: [profiles.{pid}]"
        points = pipe_points.check_profile(pid, distances, elevations, pipes, nodes, where)
        if points:
            out.setdefault("profiles", {})[pid] = points
    for pid, entry in sidecar.get("blockages", {}).items():
        where = f"{side}: [blockages.{pid}]"
        at = pipe_points.check_blockage(pid, entry["at_m"], pipes, where)
        zeta = pipe_points.zeta_of(entry.get("zeta"), entry.get("area_ratio"), where)
        out.setdefault("blockages", {})[pid] = [pipe_points.Blockage(at, zeta)]
    return out


class _Lines:
    """Names an element's line in the .inp (``file:line``), or just the file."""

    SECTIONS = {"node": ("JUNCTIONS", "RESERVOIRS", "TANKS"), "pipe": ("PIPES",),
                "pump": ("PUMPS",), "valve": ("VALVES",), "demand": ("DEMANDS", "JUNCTIONS"),
                "emitter": ("EMITTERS", "JUNCTIONS"), "curve": ("CURVES",),
                "tag node": ("TAGS NODE",), "tag link": ("TAGS LINK",)}

    def __init__(self, where: str, text: str | None):
        self.where = where
        self._text = text
        self._index: dict | None = None

    @property
    def index(self) -> dict:
        """(SECTION, id) -> line number, found in the text when first needed (only an
        error names a line)."""
        if self._index is None:
            self._index = inp_check.locate(self._text) if self._text else {}
        return self._index

    def at(self, kind: str, eid: str) -> str:
        """'file:line: [SECTION]' of element ``eid`` (of ``kind``), or 'file'."""
        for section in self.SECTIONS[kind]:
            line = self.index.get((section, eid))
            if line:
                return f"{self.where}:{line}: [{section.split()[0]}]"
        return self.where


def _read_text(path: Path) -> str:
    """The file's text (UTF-8); InputError naming the line of an undecodable byte."""
    raw = path.read_bytes()
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise InputError(f"{path}:{line}: byte 0x{raw[exc.start]:02x} is not UTF-8 text "
                         f"(binary data, or another encoding: save the file as UTF-8)"
                         ) from None


def _tags(wn, lines: _Lines) -> dict:
    """The [TAGS] that name catalogue cards: {"node": {id: card}, "link": {id: card}}.
    A device card on a LINK line or a valve card on a NODE line is an InputError; a tag
    that nearly spells a card is warned (it is otherwise an ordinary EPANET tag)."""
    known = catalogue()
    found: dict[str, dict] = {"node": {}, "link": {}}
    for kind, elements in (("node", wn.nodes()), ("link", wn.links())):
        for eid, element in elements:
            tag = element.tag
            if not isinstance(tag, str) or not tag:
                continue
            where = f"{lines.at('tag ' + kind, eid)} {kind.upper()} {eid} {tag}"
            if tag not in known:
                hint = did_you_mean(tag, known)
                if hint:
                    warnings.warn(HydronetWarning(
                        f"{where}: {tag!r} is no catalogue card{hint}; the tag is ignored"),
                        stacklevel=4)
                continue
            card = known[tag]  # a broken card raises its own error here
            is_device = card.model in KINDS
            if kind == "link" and is_device:
                raise InputError(f"{where}: {tag!r} is a surge-device card (model "
                                 f"{card.model!r}); it belongs on a NODE line "
                                 f"(NODE <junction id> {tag})")
            if kind == "node" and not is_device:
                raise InputError(f"{where}: {tag!r} is a valve card (model {card.model!r}); "
                                 f"it belongs on a LINK line (LINK <valve or pipe id> {tag})")
            found[kind][eid] = card
    return found


def _assign_devices(tags: dict, table: dict, side: Path) -> dict:
    """Surge devices by node id: the .inp's ``[TAGS] NODE <id> <device card>`` and the
    sidecar's ``[devices.<node>] card = ...`` (with parameter overrides, e.g. a one-way
    tank's ``level_m``) -> (card id, overrides). ``Transient`` places them."""
    devices: dict[str, tuple[str, dict]] = {nid: (card.id, {})
                                            for nid, card in tags["node"].items()}
    if not table:
        return devices
    known = catalogue()
    device_cards = sorted(cid for cid, c in known.items() if c.model in KINDS)
    for nid, entry in table.items():
        entry = dict(entry)
        where = f"{side}: [devices.{nid}]"
        name = entry.pop("card", devices.get(nid, (None, {}))[0])
        if name is None:
            raise InputError(f"{where} needs card = \"<device card>\" (one of "
                             f"{', '.join(device_cards)})")
        if name not in known or known[name].model not in KINDS:
            what = "not in the catalogue" if name not in known else \
                f"a valve card (model {known[name].model!r}), not a device card"
            raise InputError(f"{where} key `card`: {name!r} is {what}"
                             f"{did_you_mean(name, device_cards)}; expected a device card "
                             f"(one of {', '.join(device_cards)})")
        params = {k: v for k, v in entry.items() if k not in SITE_KEYS}
        known[name].with_overrides(params, where)  # checks the overrides' keys and ranges
        devices[nid] = (name, entry)
    return devices


def _assign_cards(tags: dict, table: dict, pipes, pumps, valves, side: Path,
                  where: str) -> dict:
    """Cards by link id: the .inp's [TAGS] naming a catalogued card, then the sidecar's
    ``[valves.<id>] card = ...`` (which may override the card's parameters)."""
    assigned = dict(tags["link"])
    explicit_preload: set[str] = set()
    known = catalogue() if table else {}
    for lid, entry in table.items():
        entry = dict(entry)
        at = f"{side}: [valves.{lid}]"
        name = entry.pop("card", None)
        if name is None and lid not in assigned:
            raise InputError(f"{at} needs card = \"<card id>\"")
        if name is not None and name not in known:
            raise InputError(f"{at} key `card`: {known.unknown(name)}")
        card = known[name] if name is not None else assigned[lid]
        if card.model in KINDS:
            raise InputError(f"{at} key `card`: {card.id!r} is a surge-device card; put it "
                             f"on a node ([devices.<node id>] card = \"{card.id}\")")
        assigned[lid] = card.with_overrides(entry, at)
        if "pilot_spring_preload_m" in entry:
            explicit_preload.add(lid)
    for lid, card in list(assigned.items()):
        if (card.model == "pilot_prv" and lid in valves.index and lid not in explicit_preload
                and valves.loc[lid, "valve_type"] == "PRV"):
            assigned[lid] = set_to_setting(card, float(valves.loc[lid, "setting"]), lid,
                                           where)
    for lid, card in assigned.items():
        if lid in pumps.index:
            raise InputError(f"{where}: card {card.id!r} on pump {lid!r}: pumps take no "
                             f"valve card (their discharge check valve is built in)")
        if card.model == "francis_turbine" and lid not in valves.index:
            raise InputError(f"{where}: turbine card {card.id!r} on pipe {lid!r}; put it on "
                             f"an EPANET valve (a GPV with the turbine's head-loss curve, or "
                             f"a TCV): hydronet.elements.turbine")
        if card.model == "check" and lid in valves.index:
            raise InputError(f"{where}: check-valve card {card.id!r} on valve {lid!r}; put "
                             f"it on a pipe (EPANET models check valves as CV pipes)")
    return assigned


def _read_with_wntr(path: Path, text: str):
    # deferred: heavy import (wntr, about 1.6 s): import hydronet and hydronet --help skip it
    import wntr

    if "[" not in text:
        raise InputError(f"{path}: no [SECTION] headers found, expected an EPANET .inp file")
    fault = inp_check.find_fault(path, text)
    if fault:
        if fault.endswith("entries") and _looks_like_toml(text):
            raise InputError(f"{path}: expected an EPANET .inp file, got what looks like a "
                             f"TOML file (a sidecar, card or study?)")
        raise InputError(fault)
    missing = _missing_options(text)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "Changing the headloss formula")
            if not missing:
                return wntr.network.WaterNetworkModel(str(path))
            # EPANET's defaults (GPM, H-W) apply to what [OPTIONS] leaves out; wntr needs
            # them spelled out
            with tempfile.TemporaryDirectory(prefix="hydronet-inp-") as tmp:
                copy = Path(tmp) / path.name
                copy.write_text("[OPTIONS]\n" + "".join(f"{m}\n" for m in missing) + text,
                                encoding="utf-8")
                return wntr.network.WaterNetworkModel(str(copy))
    except Exception as exc:  # wntr raises many kinds; report them as one input error
        raise InputError(_wntr_message(path, text, exc, len(missing) + 1 if missing else 0)
                         ) from exc


def _wntr_message(path: Path, text: str, exc: Exception, offset: int) -> str:
    """'file:line: cannot read EPANET input: ...' for an exception wntr raised reading
    ``text`` (with ``offset`` lines put in front of it)."""
    cause = exc
    while cause.__cause__ is not None:  # wntr's "errors in input file" hides the cause
        cause = cause.__cause__
    message = str(cause).strip().splitlines()[0] if str(cause).strip() else \
        type(cause).__name__
    line = _wntr_line(cause, offset) or _guess_line(text, message, offset)
    message = re.sub(r",? at line \d+:?", "", message).replace(" (%s)", "")
    if isinstance(cause, KeyError):
        message = f"{message} is not defined (a node, link, curve, pattern or keyword wntr " \
                  f"looked up)"
    elif isinstance(cause, IndexError):
        message = "a line has too few fields"
    lines = inp_check.lines_of(text)
    if line and line <= len(lines) and "syntax error" in message:
        message += f": {lines[line - 1].strip()[:60]!r}"
    return f"{path}:{line}: cannot read EPANET input: {message}" if line else \
        f"{path}: cannot read EPANET input: {message}"


def _wntr_line(exc: BaseException, offset: int) -> int | None:
    """The line wntr's reader was on when it raised (its ``lnum``), less ``offset``."""
    tb = exc.__traceback__
    found = None
    while tb is not None:
        lnum = tb.tb_frame.f_locals.get("lnum")
        if isinstance(lnum, int) and "wntr" in tb.tb_frame.f_code.co_filename:
            found = lnum
        tb = tb.tb_next
    return found - offset if found is not None and found > offset else None


def _missing_options(text: str) -> list[str]:
    """The [OPTIONS] lines wntr needs that ``text`` leaves out (EPANET's defaults)."""
    given = {tokens[0].upper() for _, section, tokens in inp_check.sections_of(text)
             if section in ("OPTIONS", "OPTION")}
    missing = []
    if "UNITS" not in given:
        missing.append("Units GPM")
    if "HEADLOSS" not in given:
        missing.append("Headloss H-W")
    return missing


def _looks_like_toml(text: str) -> bool:
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return False
    return True


def _guess_line(text: str, message: str, offset: int = 0) -> int | None:
    """The line number wntr names in its message (less the ``offset`` lines put in front
    of the file), or the first line holding a quoted token."""
    m = re.search(r"line (\d+)", message)
    if m and int(m.group(1)) > offset:
        return int(m.group(1)) - offset
    for token in re.findall(r"'([^']+)'", message):
        for number, line in enumerate(inp_check.lines_of(text), start=1):
            if token in line.split(";")[0].split():
                return number
    return None


def _node_table(wn) -> pd.DataFrame:
    rows = []  # (id, type, elevation, base_demand, emitter, head, init_level, min_level,
    nan = math.nan  # max_level, tank_diameter, x, y) in NODE_COLUMNS' order
    for nid, j in wn.junctions():
        demand = sum(d.base_value for d in j.demand_timeseries_list) if j.demand_timeseries_list \
            else 0.0
        x, y = j.coordinates[0], j.coordinates[1]
        rows.append((nid, "junction", j.elevation, demand, j.emitter_coefficient or 0.0, nan,
                     nan, nan, nan, nan, x, y))
    for nid, r in wn.reservoirs():
        rows.append((nid, "reservoir", r.base_head, 0.0, 0.0, r.base_head, nan, nan, nan, nan,
                     r.coordinates[0], r.coordinates[1]))
    for nid, t in wn.tanks():
        rows.append((nid, "tank", t.elevation, 0.0, 0.0, t.elevation + t.init_level,
                     t.init_level, t.min_level, t.max_level, t.diameter, t.coordinates[0],
                     t.coordinates[1]))
    return _table(rows, NODE_COLUMNS)


NODE_COLUMNS = ["type", "elevation", "base_demand", "emitter", "head", "init_level",
                "min_level", "max_level", "tank_diameter", "x", "y"]


def _table(rows: list[tuple], columns: list[str]) -> pd.DataFrame:
    """An element table indexed by id ("id") from (id, *values) rows, built column by
    column (as ``DataFrame.from_dict(..., orient="index")`` would, without its per-row
    dictionaries)."""
    if not rows:  # the empty table as from_dict makes it (object columns)
        table = pd.DataFrame.from_dict({}, orient="index", columns=columns)
        table.index.name = "id"
        return table
    ids = [row[0] for row in rows]
    data = {c: [row[k] for row in rows] for k, c in enumerate(columns, start=1)}
    return pd.DataFrame(data, index=pd.Index(ids, name="id"), columns=columns)


def _pipe_table(wn) -> pd.DataFrame:
    rows = []
    for lid, p in wn.pipes():
        status = "cv" if p.check_valve else str(p.initial_status).lower()
        rows.append((lid, p.start_node_name, p.end_node_name, p.length, p.diameter,
                     p.roughness, p.minor_loss, status, math.nan))
    return _table(rows, ["start", "end", "length", "diameter", "roughness", "minor_loss",
                         "status", "wave_speed"])


def _pump_table(wn, pump_options: dict) -> pd.DataFrame:
    rows = {}
    for lid, p in wn.pumps():
        opts = pump_options.get(lid, {})
        curve = []
        power = math.nan
        if p.pump_type == "HEAD":
            curve = [(float(q), float(h)) for q, h in wn.get_curve(p.pump_curve_name).points]
        else:
            power = float(p.power)
        rows[lid] = dict(start=p.start_node_name, end=p.end_node_name, pump_type=p.pump_type,
                         curve=curve, power=power, speed=float(p.speed_timeseries.base_value),
                         status=str(p.initial_status).lower(),
                         inertia=float(opts.get("inertia_kg_m2", math.nan)),
                         rated_speed_rpm=float(opts.get("rated_speed_rpm", 1480.0)),
                         efficiency=float(opts.get("efficiency", math.nan)))
    table = pd.DataFrame.from_dict(rows, orient="index",
                                   columns=["start", "end", "pump_type", "curve", "power",
                                            "speed", "status", "inertia", "rated_speed_rpm",
                                            "efficiency"])
    table.index.name = "id"
    return table


def _valve_table(wn) -> pd.DataFrame:
    rows = {}
    for lid, v in wn.valves():
        setting = v.initial_setting
        rows[lid] = dict(start=v.start_node_name, end=v.end_node_name, valve_type=v.valve_type,
                         diameter=v.diameter, setting=setting if not isinstance(setting, str)
                         else math.nan, minor_loss=v.minor_loss,
                         status=str(v.initial_status).lower())
    table = pd.DataFrame.from_dict(rows, orient="index",
                                   columns=["start", "end", "valve_type", "diameter", "setting",
                                            "minor_loss", "status"])
    table.index.name = "id"
    return table


def _apply_wave_speeds(pipes: pd.DataFrame, default: float, table: dict, side: Path) -> None:
    """Every pipe's wave speed [m/s]: the sidecar's per-pipe value, its ``default``, or
    the load() argument (the sidecar's values are checked by read_sidecar)."""
    table = dict(table)
    default = table.pop("default", default)
    pipes["wave_speed"] = float(default)
    for pid, a in table.items():
        pipes.loc[pid, "wave_speed"] = float(a)


def _warn_wave_speeds(pipes: pd.DataFrame, where: str) -> None:
    """PlausibilityWarning naming the pipes whose wave speed no water pipe can have."""
    fast = pipes[pipes["wave_speed"] > MAX_PLAUSIBLE_WAVE_SPEED]
    if not len(fast):
        return
    top = float(fast["wave_speed"].max())
    named = listing(fast.index, limit=5) if len(fast) < len(pipes) or len(pipes) <= 5 \
        else f"all {len(pipes)} pipes"
    warnings.warn(PlausibilityWarning(
        f"{where}: wave speed up to {top:g} m/s in {named}: above the ~1,480 m/s of water in "
        f"a rigid pipe (a pipe's elasticity only lowers it), a likely unit slip "
        f"({top / FT_PER_M:.0f} m/s if {top:g} was ft/s)"), stacklevel=4)


LIMITS = [  # (element, column, largest magnitude, what, unit) of any real network, in SI
    ("pipe", "length", 1.0e7, "length", "m"),  # 10,000 km
    ("pipe", "diameter", 100.0, "diameter", "m"),
    ("valve", "diameter", 100.0, "diameter", "m"),
    ("node", "elevation", 1.0e5, "elevation (or head)", "m"),
    ("node", "base_demand", 1.0e5, "base demand", "m³/s"),
    ("node", "max_level", 1.0e5, "maximum level", "m"),  # tanks only (NaN elsewhere)
    ("node", "tank_diameter", 1.0e5, "diameter", "m"),
]


def positive(values: pd.Series) -> pd.Series:
    """Finite and > 0 (NaN fails)."""
    return (values > 0.0) & (values < math.inf)


def finite(values: pd.Series) -> pd.Series:
    """Neither ±inf nor NaN."""
    return (values > -math.inf) & (values < math.inf)


def non_negative(values: pd.Series) -> pd.Series:
    """Finite and >= 0 (NaN fails)."""
    return (values >= 0.0) & (values < math.inf)


def _validate(nodes, pipes, pumps, valves, lines: _Lines) -> None:
    """Finite, physical SI values in every table; InputError naming line and element."""
    def bad(table, column, ok):
        values = table[column].astype(float)
        wrong = table.index[~ok(values)]
        return (wrong[0], values[wrong[0]]) if len(wrong) else None

    checks = [
        ("pipe", pipes, "length", positive, "length [m]", "a positive value"),
        ("pipe", pipes, "diameter", positive, "diameter [m]", "a positive value"),
        ("pipe", pipes, "roughness", positive, "roughness", "a positive value"),
        ("pipe", pipes, "minor_loss", non_negative, "minor loss coefficient", "a value >= 0"),
        ("pipe", pipes, "wave_speed", positive, "wave speed [m/s]", "a positive value"),
        ("valve", valves, "diameter", positive, "diameter [m]", "a positive value"),
        ("valve", valves, "minor_loss", non_negative, "minor loss coefficient",
         "a value >= 0"),
        ("node", nodes, "elevation", finite, "elevation (or head) [m]", "a finite value"),
        ("demand", nodes, "base_demand", finite, "base demand [m³/s]",
         "a finite value (negative is an inflow)"),
        ("emitter", nodes, "emitter", non_negative, "emitter coefficient", "a value >= 0"),
        ("pump", pumps, "speed", non_negative, "relative speed", "a value >= 0"),
    ]
    for kind, table, column, ok, what, expected in checks:
        if not len(table):
            continue
        found = bad(table, column, ok)
        if found:
            eid, value = found
            label = "node" if kind in ("demand", "emitter") else kind
            raise InputError(f"{lines.at(kind, eid)} {label} {eid!r} has {what} {value!r}; "
                             f"expected {expected}")
    for kind, column, limit, what, unit in LIMITS:
        table = {"pipe": pipes, "valve": valves, "node": nodes}[kind]
        found = bad(table, column, lambda v, limit=limit: ~(v.abs() > limit)) if len(table) \
            else None
        if found:
            eid, value = found
            label = "node" if kind == "demand" else kind
            raise InputError(f"{lines.at(kind, eid)} {label} {eid!r} has {what} {value:g} "
                             f"{unit}; expected at most {limit:g} {unit} in size (a unit "
                             f"slip?)")
    tanks = nodes[nodes["type"] == "tank"]
    for column, what in (("init_level", "initial level"), ("min_level", "minimum level"),
                         ("max_level", "maximum level"), ("tank_diameter", "diameter")):
        found = bad(tanks, column, non_negative) if len(tanks) else None
        if found:
            raise InputError(f"{lines.at('node', found[0])} tank {found[0]!r} has {what} "
                             f"{found[1]!r} m; expected a finite value >= 0")
    for tid, row in tanks.iterrows():  # a model built in code has no line check before
        if not row["min_level"] <= row["init_level"] <= row["max_level"]:
            raise InputError(f"{lines.at('node', tid)} tank {tid!r} needs minimum level <= "
                             f"initial level <= maximum level, found {row['min_level']:g}, "
                             f"{row['init_level']:g}, {row['max_level']:g} m")
    for pid, row in pumps.iterrows():
        if row["pump_type"] == "POWER" and not finite_positive(row["power"]):
            raise InputError(f"{lines.at('pump', pid)} pump {pid!r} has power "
                             f"{row['power']!r}; expected a positive value")
        if not all(math.isfinite(q) and math.isfinite(h) for q, h in row["curve"]):
            raise InputError(f"{lines.at('pump', pid)} pump {pid!r}: its head curve has a "
                             f"non-finite point")
    settings = valves[valves["valve_type"] != "GPV"]["setting"].astype(float)
    wrong = settings.index[~settings.map(math.isfinite)] if len(settings) else []
    if len(wrong):
        raise InputError(f"{lines.at('valve', wrong[0])} valve {wrong[0]!r} has setting "
                         f"{settings[wrong[0]]!r}; expected a finite value")
    if not ((nodes["type"] == "reservoir") | (nodes["type"] == "tank")).any():
        raise InputError(f"{lines.where}: the network has no reservoir or tank (no fixed "
                         f"head)")
