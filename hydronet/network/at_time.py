"""A network as it stands at a time of its EPANET extended-period run.

``hydronet.steady(net, at="07:00")`` runs the .inp's extended period to that time
(:meth:`~hydronet.network.epanet_session.EpanetSession.advance_to`) and the transient starts
from there. :func:`network_at` freezes the network at that time, so that a snapshot of it
at t = 0 is the extended-period state at the time: every demand is its base demand × its
pattern's factor × the demand multiplier at the time, reservoirs stand at their patterned
heads, tanks at their levels, pumps at their speeds, and the links the [CONTROLS] and
[RULES] act on keep the status (and valves the setting) they have then; the frozen model
has no patterns or controls left.

Times are EPANET's: seconds from the start of the run, as [TIMES] Duration, Report Start
and ``AT TIME`` controls count them (the time of day when Start ClockTime is 12 am, the
default). Given as "HH:MM" or "HH:MM:SS" (hours may pass 24: "30:00" is 6 am of the second
day) or as a number of whole seconds.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
import re

import numpy as np
import pandas as pd

from hydronet.errors import InputError
from hydronet.network.model import Network

MAX_TIME_S = 366 * 86400  # s: a year of extended period, beyond any surge study's start
EXPECTED = ("expected a time of the EPANET run as 'HH:MM' or 'HH:MM:SS' (e.g. '07:00'), or "
            "a whole number of seconds >= 0")
_CLOCK = re.compile(r"^(\d+):([0-5]\d)(?::([0-5]\d))?$")
_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")
CONSTANT_PATTERN = "hydronet-at-time"  # the frozen model's one pattern (factor 1)
SHUT_STATES = (0, 1, 2)  # EPANET's XHEAD, TEMPCLOSED, CLOSED
ACTIVE_STATE = 4


def parse_time(value, what: str = "start_at") -> float:
    """Seconds [s] from the start of the EPANET run of ``value``: "HH:MM", "HH:MM:SS" or a
    number of whole seconds (a number, or a string spelling one). InputError naming
    ``what`` and the value for anything else, a negative or non-finite time, a fraction of
    a second (EPANET counts whole seconds) or more than a year."""
    seconds = None
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        seconds = float(value)
    elif isinstance(value, str):
        text = value.strip()
        m = _CLOCK.match(text)
        if m:
            seconds = int(m.group(1)) * 3600.0 + int(m.group(2)) * 60.0 + \
                int(m.group(3) or 0)
        elif _NUMBER.match(text):
            seconds = float(text)
    if seconds is None or not math.isfinite(seconds) or seconds < 0.0:
        raise InputError(f"{what} = {value!r}: {EXPECTED}")
    if seconds != math.floor(seconds):
        raise InputError(f"{what} = {value!r}: EPANET counts whole seconds; {EXPECTED}")
    if seconds > MAX_TIME_S:
        raise InputError(f"{what} = {value!r}: more than a year ({MAX_TIME_S} s) into the "
                         f"run; {EXPECTED}")
    return seconds


def clock(seconds: float) -> str:
    """'HH:MM:SS' of a time [s] of the run (hours may pass 24)."""
    s = int(round(seconds))
    return f"{s // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def controlled_links(wn) -> set[str]:
    """Ids of the links a [CONTROLS] line or a [RULES] rule acts on."""
    out = set()
    for _, control in wn.controls():
        for action in control.actions():
            target = action.target()[0]
            name = getattr(target, "name", None)
            if name is not None and name in wn.link_name_list:
                out.add(name)
    return out


def pattern_factor(wn, name: str | None, time: float) -> float:
    """The factor of pattern ``name`` at ``time`` [s] as EPANET takes it: period
    (time + Pattern Start) // Pattern Timestep, wrapped around the pattern; a demand
    without a pattern takes the default one ([OPTIONS] Pattern, else pattern "1", as
    EPANET does) when it exists."""
    name = name or wn.options.hydraulic.pattern or "1"
    if name not in wn.pattern_name_list:
        return 1.0
    factors = list(wn.get_pattern(name).multipliers)
    if not factors:
        return 1.0
    t = wn.options.time
    period = int((time + t.pattern_start) // t.pattern_timestep)
    return float(factors[period % len(factors)])


def required_demand(wn, junction, time: float) -> float:
    """A junction's demand [m³/s] at ``time``: the sum of its base demands × their
    pattern factors × the demand multiplier (what EPANET asks of it, before any
    pressure-dependent shortfall)."""
    multiplier = wn.options.hydraulic.demand_multiplier or 1.0
    return multiplier * sum(d.base_value * pattern_factor(wn, d.pattern_name, time)
                            for d in junction.demand_timeseries_list)


def network_at(net: Network, time: float, head, states, settings, si_setting) -> Network:
    """``net`` frozen at ``time`` [s] of its extended period (see the module docstring).

    ``head`` (node id -> head [m]), ``states`` (link id -> EPANET status code) and
    ``settings`` (link id -> setting in EPANET's units) are the extended-period solution
    at ``time``; ``si_setting(valve_type, value)`` converts a valve setting to SI. The
    returned network shares the graph, cards and devices of ``net``; its wntr model and
    tables are copies."""
    wn = copy.deepcopy(net.wn)
    nodes, pipes = net.nodes.copy(), net.pipes.copy()
    pumps, valves = net.pumps.copy(), net.valves.copy()
    wn.add_pattern(CONSTANT_PATTERN, [1.0])
    for jid, j in wn.junctions():
        q = required_demand(net.wn, j, time)
        j.demand_timeseries_list.clear()
        j.demand_timeseries_list.append((q, CONSTANT_PATTERN, None))
        nodes.at[jid, "base_demand"] = q
    for rid, r in wn.reservoirs():
        h = float(head[rid])
        r.base_head, r.head_pattern_name = h, None
        nodes.loc[rid, ["elevation", "head"]] = h
    for tid, tank in wn.tanks():
        level = min(max(float(head[tid]) - tank.elevation, tank.min_level), tank.max_level)
        tank.init_level = level
        nodes.loc[tid, ["init_level", "head"]] = level, tank.elevation + level
    controlled = controlled_links(net.wn)
    for pid, pump in wn.pumps():
        running = int(states[pid]) not in SHUT_STATES
        if running and math.isfinite(settings[pid]) and settings[pid] > 0.0:
            pump.base_speed = float(settings[pid])
            pumps.at[pid, "speed"] = float(settings[pid])
        pump.speed_pattern_name = None
        if pid in controlled:
            pump.initial_status = "Open" if running else "Closed"
            pumps.at[pid, "status"] = "open" if running else "closed"
    for lid in sorted(controlled):
        state = int(states[lid])
        link = wn.get_link(lid)
        if lid in pipes.index and pipes.at[lid, "status"] != "cv":
            shut = state in SHUT_STATES
            link.initial_status = "Closed" if shut else "Open"
            pipes.at[lid, "status"] = "closed" if shut else "open"
        elif lid in valves.index:
            if state in SHUT_STATES:
                link.initial_status, status = "Closed", "closed"
            elif state == ACTIVE_STATE:
                value = si_setting(valves.at[lid, "valve_type"], float(settings[lid]))
                link.initial_setting, link.initial_status, status = value, "Active", "active"
                valves.at[lid, "setting"] = value
            else:
                link.initial_status, status = "Open", "open"
            valves.at[lid, "status"] = status
    for name in list(wn.control_name_list):
        wn.remove_control(name)
    wn.options.hydraulic.pattern = CONSTANT_PATTERN
    wn.options.hydraulic.demand_multiplier = 1.0
    wn.options.time.duration = 0.0
    wn.options.time.pattern_start = 0.0
    return dataclasses.replace(net, wn=wn, nodes=nodes, pipes=pipes, pumps=pumps,
                               valves=valves)


def as_series(ids, values):
    """A float Series of ``values`` indexed by ``ids`` (EPANET's order)."""
    return pd.Series(np.asarray(values, dtype=float), index=pd.Index(ids, dtype=str))
