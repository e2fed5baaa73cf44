"""Controls that act within a transient run: EPANET's simple controls and rules, and the
transient's own triggers (``Transient.when``).

Design. A control is a condition and an action. Conditions are of three kinds, each one
row of the engine's :class:`~hydronet.transient.state.Triggers` table:

* ``HEAD_BELOW`` / ``HEAD_ABOVE``: a node's head crosses a threshold head [m]. A
  junction's pressure threshold p [m] and a tank's level threshold l [m] (above its
  bottom) both become the head ``elevation + threshold``, so the compiled loop compares
  one head per trigger;
* ``AT_TIME``: the run's time reaches a given time [s] (EPANET's ``AT TIME``, ``AT
  CLOCKTIME`` and rules on ``SYSTEM TIME``/``CLOCKTIME`` with ``=``, ``>=`` or ``>``;
  rules with ``<``, ``<=`` or ``<>`` hold, if at all, from before the run: they acted in
  the steady state and are listed only, ``Results.stats['controls']``).

The compiled loop (``kernels.advance``) calls :func:`first_fired` after every step while
any trigger is armed; when one holds it returns at once with the code ``TRIGGERED`` and
the step, its state complete. The run loop (``Transient.run``) then logs the firing
(``Results.events``), disarms the trigger and applies the action from that time on (after
the control's delay) by rewriting the schedules the loop reads — a pump's speed table, a
valve's opening table, a pump's trip time — and continues from the next step. A delayed
action is one more ``AT_TIME`` row, armed when its condition fires. Without armed
triggers the loop's only extra work is one comparison a step.

Semantics (documented on the surge-study page):

* each control fires at most once in a run, when its condition first holds;
* a control whose condition already holds at t = 0 acted before the run: the steady state
  includes it (EPANET's) and it is not armed; a ``when`` trigger that holds at t = 0 is
  refused (InputError), it could only fire at once;
* actions: ``start_pump`` (speed ramp from the speed it has to ``final`` × running speed
  over ``duration_s``, by default the rotor's mechanical time constant I·ω_R/T_R: a
  direct-on-line start; the pump's check valve opens once its shut-off head exceeds the
  head across it), ``trip_pump`` (power cut: it runs down on its inertia), ``pump_speed``
  (speed ramp to ``final``), ``open_valve``/``close_valve`` (opening ramp to ``final``
  over ``duration_s``, by default the valve card's stroke time for that travel, else
  instantaneous — EPANET's own status change). An action replaces the rest of the
  schedule its element had (a closure or a trip given for later does not happen): its
  ``Results.events`` row says so ("…; replaces the rest of V1's schedule from t = 3 s")
  and a ControlWarning names it;
* thresholds: a ``below`` pressure at or beneath the vapour pressure is provably never
  reached (the liquid separates there) and is an InputError; an ``above`` threshold
  beyond the plausibility bound of :mod:`hydronet.transient.plausibility` gives a
  warning (a surge could still reach it, so it is not refused);
* EPANET controls on a link's flow or status, on a valve's setting, and rules with AND/OR
  conditions or ELSE actions are not modelled: those that could act within the run are
  named in a warning and left out; those beyond the run are listed only
  (``Results.stats['controls']``).
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from hydronet.elements.registry import PUMP
from hydronet.errors import ControlWarning, InputError
from hydronet.transient import state
from hydronet.transient.events import table_value

HEAD_BELOW, HEAD_ABOVE, AT_TIME = 0, 1, 2
ACTIONS = ("start_pump", "trip_pump", "pump_speed", "open_valve", "close_valve")
PUMP_ACTIONS = ("start_pump", "trip_pump", "pump_speed")
TIME_RELATIONS = ("eq", "ge", "gt")  # wntr's Comparison names of the time conditions
#                                      that start to hold at a time (AT_TIME)


@njit(cache=True)
def first_fired(t, heads, trig):
    """Index of the first armed trigger that holds after the step ending at time ``t``
    [s] (node ``heads`` [m]), or -1."""
    kind = trig.kind
    for k in range(kind.shape[0]):
        if trig.armed[k] == 0:
            continue
        if kind[k] == AT_TIME:
            if t >= trig.value[k]:
                return k
        elif kind[k] == HEAD_BELOW:
            if heads[trig.node[k]] < trig.value[k]:
                return k
        elif heads[trig.node[k]] > trig.value[k]:
            return k
    return -1


@dataclass(frozen=True)
class Action:
    """What a control does: ``kind`` (one of ACTIONS) on link ``target``, to ``final``
    (a speed relative to the running speed, or a relative opening τ) over ``duration``
    [s] (None: the default of the kind, see the module docstring)."""

    kind: str
    target: str
    final: float | None = None
    duration: float | None = None

    def text(self) -> str:
        """The action in words, for ``Results.events``."""
        if self.kind == "trip_pump":
            return f"trip pump {self.target}"
        to = "" if self.final is None else f" to {self.final:g}"
        return f"{self.kind.replace('_', ' ')} {self.target}{to}"


@dataclass
class Control:
    """One control: ``sense`` 'below'/'above' a ``value`` [m] (pressure at a junction or
    reservoir, level at a tank) of ``node``, or 'time' (``value`` [s]); its ``actions``
    start ``delay`` [s] after it fires. ``name`` names it in ``Results.events``;
    ``source`` says where it was given (file and line, API, CLI key)."""

    name: str
    sense: str
    value: float
    actions: tuple[Action, ...]
    node: str | None = None
    delay: float = 0.0
    source: str = ""
    fired_at: float | None = field(default=None, compare=False)

    def condition(self) -> str:
        """The condition in words."""
        if self.sense == "time":
            return f"t ≥ {self.value:g} s"
        return f"{self.node} {self.sense} {self.value:g} m"


def trigger_table(rows: list[tuple[int, int, float]]) -> state.Triggers:
    """The engine's Triggers of (kind, engine node, threshold head [m] or time [s]) rows,
    all armed."""
    if not rows:
        return state.no_triggers()
    kind, node, value = zip(*rows, strict=True)
    return state.Triggers(kind=np.array(kind, np.int64), node=np.array(node, np.int64),
                          value=np.array(value, float),
                          armed=np.ones(len(rows), np.int64))


def check_action(net, action: Action, where: str) -> Action:
    """``action`` with its target resolved against ``net``; InputError naming ``where``."""
    if action.kind not in ACTIONS:
        raise InputError(f"{where}: unknown action {action.kind!r}; expected one of "
                         f"{', '.join(ACTIONS)}")
    try:
        target = net.link_id(action.target)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    kind = net.link_kind(target)
    if action.kind in PUMP_ACTIONS and kind != "pump":
        raise InputError(f"{where}: {action.kind} needs a pump, {target!r} is a {kind}")
    if action.kind not in PUMP_ACTIONS and kind == "pump":
        raise InputError(f"{where}: {action.kind} needs a valve or a pipe, {target!r} is a "
                         f"pump (use start_pump, trip_pump or pump_speed)")
    final = action.final
    if final is not None and not (math.isfinite(final) and final >= 0.0):
        raise InputError(f"{where}: final must be a number ≥ 0, got {final!r}")
    if final is not None and action.kind in ("open_valve", "close_valve") and final > 1.0:
        raise InputError(f"{where}: final opening must be within [0, 1], got {final!r}")
    if action.duration is not None and not (math.isfinite(action.duration)
                                            and action.duration >= 0.0):
        raise InputError(f"{where}: duration must be ≥ 0 s, got {action.duration!r}")
    return Action(action.kind, target, final, action.duration)


def head_threshold(net, node: str, value: float) -> float:
    """The head [m] of a pressure (junction, reservoir) or level (tank) threshold [m]."""
    return float(net.nodes.at[node, "elevation"]) + float(value)


# ---------------------------------------------------------------- EPANET controls


def from_network(net, duration: float, start: float = 0.0
                 ) -> tuple[list[Control], list[str], list[str]]:
    """The .inp's controls and rules (``net.wn.controls()``) that can act within a run of
    ``duration`` [s] starting at ``start`` [s] of the EPANET run (``Transient(start_at=)``;
    a time control at T acts at t = T - start): (controls, warnings for those that could
    act but are not modelled, notes on those left out because they act before or after
    the run)."""
    # deferred: heavy optional import (wntr; only networks with EPANET controls)
    from wntr.network import controls as wc

    lines = _control_lines(net.source)
    clock0 = float(net.wn.options.time.start_clocktime or 0.0)
    out: list[Control] = []
    unsupported: list[str] = []
    notes: list[str] = []
    for name, ctl in net.wn.controls():
        where = lines.get(name, f"{net.name}: {name}")
        is_rule = not isinstance(ctl, wc.Control)  # wntr's Control subclasses its Rule
        label = f"rule {name}" if is_rule else name
        cond = ctl.condition
        then = list(getattr(ctl, "_then_actions", []) or [])
        if getattr(ctl, "_else_actions", None) and is_rule:
            notes.append(f"{where}: {label}: its ELSE actions are not modelled")
        if isinstance(cond, wc.SimTimeCondition | wc.TimeOfDayCondition):
            relation = cond._relation.name
            if relation not in TIME_RELATIONS:
                notes.append(f"{where}: {label} ({cond}): a time condition that is not "
                             f"'=', '>=' or '>' does not start to hold at a time: it acted, "
                             f"if at all, in the steady state; not armed")
                continue
            at = float(cond._threshold) - start
            if isinstance(cond, wc.TimeOfDayCondition):
                at = (at - clock0) % 86400.0
            if not 0.0 < at <= duration:
                notes.append(f"{where}: {label} acts at t = {at:g} s, outside the run")
                continue
            sense, node, value = "time", None, at
        elif isinstance(cond, wc.ValueCondition) and cond._source_attr in (
                "pressure", "level", "head") and _relation(cond) is not None:
            node = cond._source_obj.name
            sense = _relation(cond)
            value = float(cond._threshold)
            if cond._source_attr == "head":
                value -= float(net.nodes.at[node, "elevation"])
        else:
            unsupported.append(f"{where}: {label} ({cond}) is not modelled in the "
                               f"transient (conditions on node pressure, head, tank level "
                               f"and time only)")
            continue
        actions, problems = [], []
        for act in then:
            a = _action(net, act)
            if isinstance(a, str):
                problems.append(a)
            else:
                actions.append(a)
        if problems:
            unsupported.append(f"{where}: {label}: {'; '.join(problems)}")
        if actions:
            out.append(Control(label, sense, value, tuple(actions), node=node, source=where))
    return out, unsupported, notes


def _relation(cond) -> str | None:
    rel = cond._relation.name
    return {"lt": "below", "le": "below", "gt": "above", "ge": "above"}.get(rel)


def _action(net, act) -> Action | str:
    """An Action of a wntr ControlAction, or why it is not modelled."""
    target = act._target_obj.name
    kind = net.link_kind(target)
    attr, value = act._attribute, act._value
    if attr == "status":
        is_open = int(value) == 1  # wntr LinkStatus: 0 closed, 1 open, 2 active
        if kind == "pump":
            return Action("start_pump" if is_open else "trip_pump", target)
        return Action("open_valve" if is_open else "close_valve", target,
                      final=1.0 if is_open else 0.0)
    if kind == "pump" and attr in ("base_speed", "speed", "setting"):
        epanet = float(net.pumps.at[target, "speed"]) or 1.0
        return Action("pump_speed", target, final=float(value) / epanet)
    return f"{attr} of {kind} {target!r} = {value!r} is not modelled (status changes and " \
           f"pump speeds only)"


def _control_lines(path) -> dict[str, str]:
    """``file:line`` of each control ('control n', the n-th line of [CONTROLS]) and rule
    (its name) of an .inp file."""
    if path is None or not Path(path).is_file():
        return {}
    out, section, n = {}, "", 0
    name = Path(path).name
    for i, raw in enumerate(Path(path).read_text(errors="replace").splitlines(), 1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        if line.startswith("["):
            section = line.upper()
            continue
        if section == "[CONTROLS]":
            n += 1
            out[f"control {n}"] = f"{name}:{i}"
        elif section == "[RULES]":
            m = re.match(r"RULE\s+(\S+)", line, re.IGNORECASE)
            if m:
                out[m.group(1)] = f"{name}:{i}"
    return out


# ---------------------------------------------------------------- firing in the run


class Firing:
    """The armed controls of one run: their Triggers table (``triggers``, in the engine)
    and what happens when one fires (:meth:`fire`); ``log`` collects the firing records
    of ``Results.events``.

    ``model`` is the run's assembled model (``transient.assemble.Model``), ``builder``
    its ``events.Schedules`` (tables are rewritten there and repacked);
    ``start_time(pump)`` [s] is a pump's default start-up time and
    ``valve_time(link, τ_from, τ_to)`` [s] a valve's default travel time; a pump of
    ``startable`` (those with a head curve) that the assembly isolated (off at t = 0 and
    not known to start) becomes a stopped pump behind its check valve when started."""

    def __init__(self, model, builder, controls: list[Control], start_time, valve_time,
                 startable: frozenset[str] = frozenset()):
        self.model, self.builder, self.controls = model, builder, controls
        self.startable = startable
        self.start_time, self.valve_time = start_time, valve_time
        rows: list[tuple[int, int, float]] = []
        self.slots: list[tuple[int, bool]] = []  # (control, is its delayed action)
        delayed = []
        for i, c in enumerate(controls):
            if c.sense == "time":
                rows.append((AT_TIME, 0, c.value))
            else:
                node = model.node_index[c.node]
                rows.append((HEAD_BELOW if c.sense == "below" else HEAD_ABOVE, node,
                             float(model.nodes.z[node]) + c.value))
            self.slots.append((i, False))
            if c.delay > 0.0:
                delayed.append(len(rows))
                rows.append((AT_TIME, 0, math.inf))
                self.slots.append((i, True))
        self.triggers = trigger_table(rows)
        self.triggers.armed[delayed] = 0
        self.log: list[dict] = []
        self.notes: list[str] = []  # the ControlWarnings of the firings

    def fire(self, k: int, t: float, engine):
        """Trigger ``k`` held after the step ending at ``t`` [s]: log it, disarm it, apply
        its actions (or arm their delay), and the same for every other trigger that holds
        now; returns ``engine`` with its schedules repacked if any changed."""
        changed = False
        trig = self.triggers
        while k >= 0:
            trig.armed[k] = 0
            i, is_delayed = self.slots[k]
            c = self.controls[i]
            record = dict(time=round(t, 9), control=c.name, source=c.source)
            if c.delay > 0.0 and not is_delayed:
                trig.value[k + 1] = t + c.delay
                trig.armed[k + 1] = 1
                self.log.append(dict(record, condition=c.condition(), acts_at=t + c.delay,
                                     action=f"in {c.delay:g} s: "
                                            f"{', '.join(a.text() for a in c.actions)}"))
            else:
                at = float(trig.value[k]) if is_delayed else t
                condition = f"{c.delay:g} s after {c.condition()}" if is_delayed else \
                    c.condition()
                for a in c.actions:
                    text, did = self._apply(a, at)
                    changed |= did
                    if "; replaces " in text:
                        self.notes.append(f"{c.source or c.name}: {c.name} fired at "
                                          f"t = {t:.6g} s: {text}")
                        warnings.warn(self.notes[-1], ControlWarning, stacklevel=4)
                    self.log.append(dict(record, condition=condition, acts_at=at,
                                         action=text))
            k = first_fired(t, engine.nodes.H, trig)
        return engine._replace(schedules=self.builder.packed()) if changed else engine

    def _replaced(self, column: np.ndarray, d: int, at: float, element: str) -> str:
        """``"; replaces the rest of <element>'s schedule from t = …"`` when device
        ``d``'s schedule in ``column`` still changes after ``at`` [s] (the time its next
        change starts), else ``""``: an action replaces the rest of the schedule."""
        i = int(column[d])
        if i < 0:
            return ""
        times, values = self.builder.times[i], self.builder.values[i]
        for k in range(1, len(times)):
            if times[k] > at and values[k] != values[k - 1]:
                return (f"; replaces the rest of {element}'s schedule from "
                        f"t = {max(float(times[k - 1]), at):.6g} s")
        return ""

    def _table(self, column: np.ndarray, d: int, times, values) -> None:
        """Device ``d``'s schedule in ``column`` (tau_sched, speed_sched) becomes the
        table (times, values)."""
        if column[d] >= 0:
            self.builder.times[column[d]] = np.asarray(times, float)
            self.builder.values[column[d]] = np.asarray(values, float)
        else:
            column[d] = self.builder.add(times, values)

    def _apply(self, a: Action, at: float) -> tuple[str, bool]:
        """Apply action ``a`` from time ``at`` [s]: (what it did, whether a schedule
        changed)."""
        model, dev = self.model, self.model.devices
        if a.kind in PUMP_ACTIONS:
            d = model.device_index[a.target]
            if dev.type[d] != PUMP and a.kind != "trip_pump" and a.target in self.startable:
                dev.type[d] = PUMP  # isolated at t = 0: now a stopped pump (α = 0) behind
                dev.k[d] = 0.0  # its shut check valve, its tables built by the assembly
            if dev.type[d] != PUMP:
                return f"{a.text()}: no effect (the pump is off and isolated)", False
            if a.kind == "trip_pump":
                if dev.tripped[d] == 1 or dev.trip_t[d] <= at:
                    return f"{a.text()}: no effect (already tripped)", False
                replaced = "" if dev.trip_t[d] == math.inf else \
                    f"; replaces the trip of {a.target} at t = {float(dev.trip_t[d]):.6g} s"
                dev.trip_t[d] = at
                return (f"trip pump {a.target} at {at:.6g} s (runs down on its "
                        f"inertia){replaced}"), False
            epanet, running = model.pump_speed[a.target]
            reference = running if running > 0.0 else epanet
            goal = (1.0 if a.final is None else a.final) * reference
            now = float(dev.alpha[d])
            replaced = self._replaced(dev.speed_sched, d, at, a.target)
            if dev.tripped[d] == 0 and at < dev.trip_t[d] < math.inf:
                replaced += (f"{'; replaces' if not replaced else ' and'} the trip of "
                             f"{a.target} at t = {float(dev.trip_t[d]):.6g} s")
            if dev.tripped[d] == 1 or dev.trip_t[d] < math.inf:
                dev.tripped[d] = 0
                dev.trip_t[d] = math.inf
            duration = a.duration if a.duration is not None else \
                self.start_time(a.target) * abs(goal - now) / reference
            self._table(dev.speed_sched, d, [at, at + duration], [now, goal])
            verb = "start" if a.kind == "start_pump" else "re-speed"
            return (f"{verb} pump {a.target}: speed ratio {now:.4g} → {goal:.4g} over "
                    f"{duration:.4g} s{replaced}"), True
        did = f"{a.target}#valve" if f"{a.target}#valve" in model.device_index else a.target
        d = model.device_index[did]
        i = int(dev.tau_sched[d])
        now = table_value(self.builder.times[i], self.builder.values[i], at) if i >= 0 \
            else float(dev.tau0[d])
        final = a.final if a.final is not None else (1.0 if a.kind == "open_valve" else 0.0)
        duration = a.duration if a.duration is not None else \
            self.valve_time(a.target, now, final)
        replaced = self._replaced(dev.tau_sched, d, at, a.target)
        self._table(dev.tau_sched, d, [at, at + duration], [now, final])
        return (f"{a.kind.split('_')[0]} {a.target}: opening {now:.4g} → {final:.4g} over "
                f"{duration:.4g} s{replaced}"), True
