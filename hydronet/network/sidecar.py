"""The sidecar ``<network>.toml`` beside an .inp: its tables, keys and types, checked strictly.

::

    [wave_speed]          # m/s
    default = 1100.0      # optional, overrides the load() argument
    P12 = 1250.0          # per pipe

    [pumps.PU1]
    inertia_kg_m2 = 12.0          # WR² of pump + motor
    rated_speed_rpm = 1480.0
    efficiency = 0.8              # at the rated point, a fraction
    suter_theta_deg = [...]       # measured four-quadrant data: all three, equal lengths
    suter_wh = [...]
    suter_wb = [...]

    [valves.V1]                   # a catalogue card on a link, with parameter overrides
    card = "gate-wedge"
    stroke_time_s = 20.0

    [devices.J1]                  # a surge-device card at a node, with overrides
    card = "air-vessel-2m3"
    gas_volume_m3 = 0.8

    [limits]
    max_pressure_m = 200.0        # a run's plausible pressure bound [m of water, gauge]

Every fault is one :class:`~hydronet.errors.InputError` naming the sidecar, the table and
the key, with a close match for misspelt names and ids. Card parameters are checked by
the card (:meth:`hydronet.network.catalogue.Card.with_overrides`) when it is assigned.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from hydronet.network.toml_file import Strict, did_you_mean, listing, read_toml, type_name

TABLES = ("wave_speed", "pumps", "valves", "devices", "limits")
LIMIT_KEYS = ("max_pressure_m",)  # [limits]: the highest plausible pressure [m gauge] of a
# run (hydronet.transient.plausibility checks its value)
PUMP_KEYS = ("inertia_kg_m2", "rated_speed_rpm", "efficiency", "suter_theta_deg", "suter_wh",
             "suter_wb")
SUTER_KEYS = ("suter_theta_deg", "suter_wh", "suter_wb")
SITE_KEYS = ("level_m", "bottom_m")  # device placement keys (not card parameters) [m]
WAVE_SPEED_LIMITS = (1.0, 1.0e5)  # m/s accepted at all (plausibility is warned separately)


def sidecar_path(inp: Path) -> Path:
    """The sidecar file of an .inp (``<stem>.toml`` beside it)."""
    return inp.with_suffix(".toml")


def read_sidecar(path: Path) -> dict:
    """The checked shape of a sidecar file (see the module docstring); ids are checked
    against the network by :func:`check_ids`."""
    data = read_toml(path, "sidecar")
    s = Strict(path, "sidecar")
    s.keys(data, TABLES, tables=TABLES)
    out: dict = {}
    speeds = s.table(data, "wave_speed", shape="of pipe id = m/s (and default = m/s)")
    out["wave_speed"] = {pid: s.number(speeds, pid, "wave_speed", *WAVE_SPEED_LIMITS,
                                       unit="m/s") for pid in speeds}
    limits = s.table(data, "limits", shape="of plausibility bounds")
    s.keys(limits, LIMIT_KEYS, "limits")
    for key in limits:
        s.number(limits, key, "limits", unit="m")
    if limits:
        out["limits"] = dict(limits)
    out["pumps"] = {}
    for pid, entry in _entries(s, data, "pumps", "pump id").items():
        table = f"pumps.{pid}"
        s.keys(entry, PUMP_KEYS, table)
        clean = {}
        for key, low, high, unit in (("inertia_kg_m2", 0.0, 1.0e7, "kg·m²"),
                                     ("rated_speed_rpm", 0.0, 1.0e5, "rpm"),
                                     ("efficiency", 0.0, 1.0, "(a fraction, not percent)")):
            value = s.number(entry, key, table, low, high, unit=unit, low_open=True)
            if value is not None:
                clean[key] = value
        given = [k for k in SUTER_KEYS if k in entry]
        if given and len(given) != len(SUTER_KEYS):
            missing = next(k for k in SUTER_KEYS if k not in entry)
            s.fail(table, missing, f"is missing; measured Suter data need all of "
                                   f"{', '.join(SUTER_KEYS)}")
        if given:
            lists = [s.numbers(entry, k, table, minimum=3) for k in SUTER_KEYS]
            if len({len(v) for v in lists}) != 1:
                s.fail(table, "suter_wh", f"suter_theta_deg, suter_wh and suter_wb differ in "
                                          f"length ({', '.join(str(len(v)) for v in lists)})")
            if len(set(lists[0])) != len(lists[0]):
                s.fail(table, "suter_theta_deg", "repeats an angle")
            clean.update(zip(SUTER_KEYS, lists, strict=True))
        out["pumps"][pid] = clean
    for name, what in (("valves", "link id"), ("devices", "node id")):
        out[name] = {}
        for eid, entry in _entries(s, data, name, what).items():
            table = f"{name}.{eid}"
            s.string(entry, "card", table)
            if name == "devices":
                for key in SITE_KEYS:
                    s.number(entry, key, table, -1.0e4, 1.0e5, unit="m")
            out[name][eid] = dict(entry)
    return out


def _entries(s: Strict, data: dict, name: str, what: str) -> dict:
    """The sub-tables [name.<id>] of a sidecar; anything else in [name] is an error."""
    table = s.table(data, name, shape=f"of [{name}.<{what}>] tables")
    for key, value in table.items():
        if not isinstance(value, dict):
            example = f"card = {json.dumps(value)}" if name in ("valves", "devices") and \
                isinstance(value, str) else "..."
            s.fail(name, key, f"expected a table [{name}.{key}] (e.g. [{name}.{key}] "
                              f"{example}), got {type_name(value)}")
    return table


def check_ids(side: dict, path: Path, pipes, pumps, links, nodes) -> None:
    """Every id a sidecar names must be an element of the network (close matches named)."""
    s = Strict(path, "sidecar")
    for pid in side.get("wave_speed", {}):
        if pid != "default" and pid not in pipes:
            s.fail("wave_speed", pid, f"unknown pipe {pid!r}{did_you_mean(pid, pipes)}; "
                                      f"expected default or a pipe id")
    for table, known, what in (("pumps", pumps, "pump"), ("valves", links, "link"),
                               ("devices", nodes, "node")):
        for eid in side.get(table, {}):
            if eid not in known:
                hint = did_you_mean(eid, known)
                raise_in = f"[{table}.{eid}] names no {what} of the network{hint}"
                if not len(known):
                    raise_in += f" (it has no {what}s)"
                elif len(known) <= 12:
                    raise_in += f"; its {what}s: {listing(known)}"
                s.fail("", None, raise_in)


def finite_positive(x) -> bool:
    """True for a finite number > 0 (False for anything else, strings included)."""
    try:
        return math.isfinite(float(x)) and float(x) > 0.0
    except (TypeError, ValueError):
        return False
