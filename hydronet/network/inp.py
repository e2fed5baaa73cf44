"""Read EPANET .inp files (through wntr) into a :class:`Network`, all in SI.

A sidecar ``<name>.toml`` beside the .inp may set per-pipe wave speeds and pump data::

    [wave_speed]          # m/s
    default = 1100.0      # optional, overrides the load() argument
    P12 = 1250.0

    [pumps.PU1]
    inertia_kg_m2 = 12.0          # WR² of pump + motor
    rated_speed_rpm = 1480.0
    efficiency = 0.8              # at the rated point
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import networkx as nx
import pandas as pd

from hydronet.errors import InputError
from hydronet.network.model import Network
from hydronet.network.toml_file import read_toml

DEFAULT_WAVE_SPEED = 1200.0  # m/s, a typical value for ductile iron / steel mains


def load(path: str | Path, wave_speed: float = DEFAULT_WAVE_SPEED) -> Network:
    """Load an EPANET network for transient analysis.

    Parameters
    ----------
    path : str or Path
        The EPANET .inp file. A sidecar ``<stem>.toml`` beside it is read when present.
    wave_speed : float
        Pressure-wave speed for every pipe [m/s]; the sidecar may override it per pipe.
    """
    return read_inp(path, wave_speed=wave_speed)


def read_inp(path: str | Path, wave_speed: float = DEFAULT_WAVE_SPEED) -> Network:
    """Read ``path`` with wntr and build the :class:`Network` tables (see :func:`load`)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, expected an EPANET .inp file")
    text = path.read_text(errors="replace")
    if not text.strip():
        raise InputError(f"{path}: the file is empty, expected an EPANET .inp file")
    if not _finite_positive(wave_speed):
        raise InputError(f"wave_speed must be a positive number of m/s, got {wave_speed!r}")
    wn = _read_with_wntr(path, text)
    sidecar = _read_sidecar(path)
    net = from_wntr(wn, name=path.stem, wave_speed=wave_speed, sidecar=sidecar, source=path)
    return net


def from_wntr(wn, name: str, wave_speed: float = DEFAULT_WAVE_SPEED,
              sidecar: dict | None = None, source: Path | None = None) -> Network:
    """Build a :class:`Network` from a wntr ``WaterNetworkModel`` (already in SI)."""
    sidecar = sidecar or {}
    where = str(source) if source else name
    nodes = _node_table(wn)
    pipes = _pipe_table(wn)
    pumps = _pump_table(wn, sidecar.get("pumps", {}), where)
    valves = _valve_table(wn)
    _apply_wave_speeds(pipes, wave_speed, sidecar.get("wave_speed", {}), where)
    _validate(nodes, pipes, pumps, valves, where)
    graph = nx.MultiDiGraph()
    graph.add_nodes_from(nodes.index)
    for kind, table in (("pipe", pipes), ("pump", pumps), ("valve", valves)):
        for lid, row in table.iterrows():
            graph.add_edge(row["start"], row["end"], key=lid, kind=kind)
    isolated = [n for n in graph.nodes if graph.degree(n) == 0]
    if isolated:
        raise InputError(f"{where}: node {isolated[0]!r} is not connected to any link"
                         + (f" (and {len(isolated) - 1} more)" if len(isolated) > 1 else ""))
    options = {k: v for k, v in sidecar.items()
               if k not in ("wave_speed", "valves", "devices")}
    cards = _assign_cards(wn, sidecar.get("valves", {}), pipes, pumps, valves, where)
    devices = _assign_devices(wn, sidecar.get("devices", {}), nodes, where)
    for pid, card in cards.items():
        if card.model == "check" and pid in pipes.index:
            pipes.loc[pid, "status"] = "cv"  # a check card makes the pipe a check-valve pipe
    return Network(name=name, graph=graph, nodes=nodes, pipes=pipes, pumps=pumps,
                   valves=valves, wn=wn, source=source, options=options, cards=cards,
                   devices=devices)


def _assign_devices(wn, table: dict, nodes, where: str) -> dict:
    """Surge devices by node id: the .inp's ``[TAGS] NODE <id> <device card>`` and the
    sidecar's ``[devices.<node>] card = ...`` (with parameter overrides, e.g. a one-way
    tank's ``level_m``) -> (card id, overrides). ``Transient`` places them."""
    from hydronet.elements.surge_devices import KINDS
    from hydronet.network.catalogue import catalogue

    known = {cid: c for cid, c in catalogue().items() if c.model in KINDS}
    devices: dict[str, tuple[str, dict]] = {}
    for nid, node in wn.nodes():
        if node.tag and node.tag in known:
            devices[nid] = (node.tag, {})
    for nid, entry in table.items():
        entry = dict(entry)
        if nid not in nodes.index:
            raise InputError(f"{where} sidecar: [devices.{nid}] names no node of the network")
        name = entry.pop("card", devices.get(nid, (None, {}))[0])
        if name is None or name not in known:
            raise InputError(f"{where} sidecar: [devices.{nid}] needs card = \"<device card>\""
                             f" (one of {', '.join(sorted(known))})")
        devices[nid] = (name, entry)
    return devices


def _assign_cards(wn, table: dict, pipes, pumps, valves, where: str) -> dict:
    """Cards by link id: the .inp's [TAGS] naming a catalogued card, then the sidecar's
    ``[valves.<id>] card = ...`` (which may override the card's parameters)."""
    from hydronet.network.catalogue import catalogue, set_to_setting

    known = catalogue()
    assigned = {}
    explicit_preload: set[str] = set()
    for lid, link in wn.links():
        if link.tag and link.tag in known:
            assigned[lid] = known[link.tag]
    for lid, entry in table.items():
        entry = dict(entry)
        if lid not in pipes.index and lid not in valves.index and lid not in pumps.index:
            raise InputError(f"{where} sidecar: [valves.{lid}] names no link of the network")
        name = entry.pop("card", None)
        if name is None and lid not in assigned:
            raise InputError(f"{where} sidecar: [valves.{lid}] needs card = \"<card id>\"")
        if name is not None and name not in known:
            raise InputError(f"{where} sidecar: [valves.{lid}] card {name!r} is not in the "
                             f"catalogue ({', '.join(sorted(known))})")
        card = known[name] if name is not None else assigned[lid]
        assigned[lid] = card.with_overrides(entry, f"{where} sidecar [valves.{lid}]")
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
        if card.model == "check" and lid in valves.index:
            raise InputError(f"{where}: check-valve card {card.id!r} on valve {lid!r}; put "
                             f"it on a pipe (EPANET models check valves as CV pipes)")
    return assigned


def _finite_positive(x) -> bool:
    try:
        return math.isfinite(float(x)) and float(x) > 0.0
    except (TypeError, ValueError):
        return False


def _read_with_wntr(path: Path, text: str):
    import wntr

    from hydronet.network.inp_check import find_fault

    if "[" not in text:
        raise InputError(f"{path}: no [SECTION] headers found, expected an EPANET .inp file")
    fault = find_fault(path, text)
    if fault:
        raise InputError(fault)
    try:
        if "[OPTIONS]" in text.upper():
            return wntr.network.WaterNetworkModel(str(path))
        # EPANET's defaults (GPM, H-W) apply without [OPTIONS]; wntr needs them spelled out
        with tempfile.TemporaryDirectory(prefix="hydronet-inp-") as tmp:
            copy = Path(tmp) / path.name
            copy.write_text("[OPTIONS]\nUnits GPM\nHeadloss H-W\n\n" + text)
            return wntr.network.WaterNetworkModel(str(copy))
    except Exception as exc:  # wntr raises many kinds; report them as one input error
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        line = _guess_line(text, message)
        where = f"{path}:{line}" if line else f"{path}"
        raise InputError(f"{where}: cannot read EPANET input: {message}") from exc


def _guess_line(text: str, message: str) -> int | None:
    """The line number wntr names in its message, or the first line holding a quoted token."""
    import re

    m = re.search(r"line (\d+)", message)
    if m:
        return int(m.group(1))
    for token in re.findall(r"'([^']+)'", message):
        for number, line in enumerate(text.splitlines(), start=1):
            if token in line.split(";")[0].split():
                return number
    return None


def _read_sidecar(path: Path) -> dict:
    side = path.with_suffix(".toml")
    if not side.exists():
        return {}
    return read_toml(side, "sidecar")


def _node_table(wn) -> pd.DataFrame:
    rows = {}
    for nid, j in wn.junctions():
        demand = sum(d.base_value for d in j.demand_timeseries_list) if j.demand_timeseries_list \
            else 0.0
        rows[nid] = dict(type="junction", elevation=j.elevation, base_demand=demand,
                         emitter=j.emitter_coefficient or 0.0, head=math.nan,
                         init_level=math.nan, min_level=math.nan, max_level=math.nan,
                         tank_diameter=math.nan, x=j.coordinates[0], y=j.coordinates[1])
    for nid, r in wn.reservoirs():
        rows[nid] = dict(type="reservoir", elevation=r.base_head, base_demand=0.0, emitter=0.0,
                         head=r.base_head, init_level=math.nan, min_level=math.nan,
                         max_level=math.nan, tank_diameter=math.nan,
                         x=r.coordinates[0], y=r.coordinates[1])
    for nid, t in wn.tanks():
        rows[nid] = dict(type="tank", elevation=t.elevation, base_demand=0.0, emitter=0.0,
                         head=t.elevation + t.init_level, init_level=t.init_level,
                         min_level=t.min_level, max_level=t.max_level,
                         tank_diameter=t.diameter, x=t.coordinates[0], y=t.coordinates[1])
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "id"
    return table


def _pipe_table(wn) -> pd.DataFrame:
    rows = {}
    for lid, p in wn.pipes():
        status = "cv" if p.check_valve else str(p.initial_status).lower()
        rows[lid] = dict(start=p.start_node_name, end=p.end_node_name, length=p.length,
                         diameter=p.diameter, roughness=p.roughness, minor_loss=p.minor_loss,
                         status=status, wave_speed=math.nan)
    table = pd.DataFrame.from_dict(rows, orient="index",
                                   columns=["start", "end", "length", "diameter", "roughness",
                                            "minor_loss", "status", "wave_speed"])
    table.index.name = "id"
    return table


def _pump_table(wn, pump_options: dict, where: str) -> pd.DataFrame:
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
    unknown = set(pump_options) - set(rows)
    if unknown:
        raise InputError(f"{where} sidecar: [pumps] names unknown pump {sorted(unknown)[0]!r}")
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


def _apply_wave_speeds(pipes: pd.DataFrame, default: float, table: dict, where: str) -> None:
    table = dict(table)
    default = table.pop("default", default)
    if not _finite_positive(default):
        raise InputError(f"{where} sidecar: [wave_speed] default must be a positive m/s value")
    pipes["wave_speed"] = float(default)
    for pid, a in table.items():
        if pid not in pipes.index:
            raise InputError(f"{where} sidecar: [wave_speed] names unknown pipe {pid!r}")
        if not _finite_positive(a):
            raise InputError(f"{where} sidecar: wave speed of pipe {pid!r} must be positive, "
                             f"got {a!r}")
        pipes.loc[pid, "wave_speed"] = float(a)


def _validate(nodes, pipes, pumps, valves, where: str) -> None:
    for col in ("length", "diameter"):
        bad = pipes[~(pipes[col] > 0.0)]
        if len(bad):
            pid = bad.index[0]
            raise InputError(f"{where}: pipe {pid!r} has {col} {bad[col].iloc[0]!r}; "
                             f"expected a positive value")
    bad = valves[~(valves["diameter"] > 0.0)]
    if len(bad):
        raise InputError(f"{where}: valve {bad.index[0]!r} has diameter "
                         f"{bad['diameter'].iloc[0]!r}; expected a positive value")
    if not ((nodes["type"] == "reservoir") | (nodes["type"] == "tank")).any():
        raise InputError(f"{where}: the network has no reservoir or tank (no fixed head)")
