"""The events a transient run can carry: one vocabulary for the Python API, the command
line and study files, one registered class per kind.

Every event kind is a class here, registered with ``@register`` under the name of the
:class:`Transient` method that adds it (which builds the object; a kind without a
hand-written method gets one made from its class). Its ``KIND`` lists its keys (the unit
in each key's suffix: ``start_s``, ``heads_m``), their types, ranges and defaults; its
fields are the method's arguments; its ``check`` tests it against the network and the
run, and its ``apply`` writes its schedule tables (the protocol:
:mod:`hydronet.transient.event_base`). A study TOML writes an event as an inline table::

    events = [{ kind = "trip_pump", pump = "335", at_s = 1.0 },
              { kind = "close_valve", link = "V1", start_s = 2.0, duration_s = 0.5 }]

and the command line as ``--event trip_pump:pump=335,at_s=1`` (lists separated by ``;``:
``times_s=0;1;2``). The ``when`` event is a trigger, not a time: its action (``then``, one
of ``hydronet.transient.controls.ACTIONS``, on link ``target``) fires when a node's
pressure (a tank's level) crosses a threshold:
``--event when:node=J1,below_m=25,then=start_pump,target=PU1,delay_s=0.5``.
:func:`parse_event` checks a table against the registry (unknown keys
with a close match, types, ranges, times within the run) before anything runs;
:func:`apply_event` builds the event object and adds it to the Transient, which checks it
against the network. A new event is one class here.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from hydronet.elements import valve as valve_law
from hydronet.elements import valve_family
from hydronet.errors import InputError
from hydronet.network.toml_file import did_you_mean
from hydronet.transient import controls as control_law
from hydronet.transient.controls import ACTIONS
from hydronet.transient.event_base import (
    CLASSES,
    EVENTS,
    REQUIRED,
    Event,
    EventKind,
    Key,
    ScheduleWriter,
    register,
    table_scale,
)
from hydronet.transient.events import check_series, check_time, ramp, with_initial
from hydronet.transient.grid import TimeScale
from hydronet.units import mpa_to_head

__all__ = ["CLASSES", "EVENTS", "REQUIRED", "Event", "EventKind", "Key", "apply_event",
           "build_event",
           "element_ids", "event_start", "parse_cli_event", "parse_event"]

PUMP_HEAD_SHARE = 0.5  # a trip's time scale: its head falls by this share of H_R


# ---------------------------------------------------------------- valves


def _move_keys(final: float) -> tuple[Key, ...]:
    return (
        Key("link", "link", "id", "the valve, or a pipe (a gate valve at its end)",
            element="valve or pipe"),
        Key("start_s", "start", "number", "when the stem starts to move [s]", time=True),
        Key("duration_s", "duration", "number", "how long it moves [s]; law 'card' defaults "
            "to the card's stroke time", default=None, low=0.0),
        Key("final", "final", "number", "the final relative opening (law 'card': stem "
            "position)", default=final, low=0.0, high=1.0),
        Key("law", "law", "choice", "linear, power or card", default="linear",
            choices=("linear", "power", "card")),
        Key("exponent", "exponent", "number", "power-law exponent m", default=2.0,
            low=1e-3, high=100.0))


class ValveMove(Event):
    """A movement of a valve's opening τ (the events that move one: its ``link``,
    ``start`` [s], ``duration`` [s] (-1: a card's stroke time, known once the opening it
    starts from is), ``final``, ``law``, ``exponent`` and ``table`` (law 'table':
    (times [s], τ)), set by :meth:`check_move`). The movements of one valve follow each
    other (``ScheduleWriter.move_valve``) and must not overlap."""

    table: tuple | None = None

    def check_move(self, sim, label: str) -> None:
        """Check the movement against the network, the run and the valve's other
        movements; normalises ``link``, ``start``, ``duration``, ``final``, ``exponent``."""
        net = sim.net
        link = net.link_id(self.link)
        kind = net.link_kind(link)
        if kind == "pump":
            raise InputError(f"{label}: {link!r} is a pump; use trip_pump or pump_speed")
        card = net.cards.get(link)
        if card is not None and card.model in valve_family.TURBINE_MODELS:
            raise InputError(f"{label}: {link!r} is a turbine; move its gate with "
                             f"reject_load(..., gate_closure=...)")
        if kind == "pipe" and sim._pipe_is_closed(link):
            raise InputError(f"{label}: pipe {link!r} is closed at t = 0 (status "
                             f"{net.pipes.at[link, 'status']!r}, no steady flow); "
                             f"hydronet holds closed pipes shut, so there is no valve to "
                             f"move: open the pipe in the network and close a valve on it "
                             f"instead")
        start = check_time(label, self.start, sim.duration)
        law, duration = self.law, self.duration
        if law == "card":
            if card is None or card.model == "check":
                raise InputError(f"{label}: law 'card' needs a valve card on {link!r} "
                                 f"(assign one in [TAGS] or the sidecar)")
            if duration is None:
                duration = -1.0  # resolved from the stroke time once the opening is known
        elif duration is None:
            raise InputError(f"{label}: give a duration (only law='card' has a default)")
        try:
            duration, final, exponent = float(duration), float(self.final), \
                float(self.exponent)
        except (TypeError, ValueError):
            raise InputError(f"{label}: duration, final and exponent must be numbers") from None
        from_stroke = law == "card" and duration < 0.0
        if not from_stroke and (not duration >= 0.0 or start + duration > sim.duration):
            raise InputError(f"{label}: duration {duration} s must be ≥ 0 and end within the "
                             f"run ({sim.duration} s)")
        if not 0.0 <= final <= 1.0:
            raise InputError(f"{label}: final opening must be within [0, 1], got {final}")
        if law not in (*valve_law.LAWS, "card", "table"):
            raise InputError(f"{label}: unknown law {law!r}; expected one of "
                             f"{', '.join(valve_law.LAWS)}, card")
        for m in _moves_of(sim, link):
            if start < m.start + m.duration and m.start < start + duration:
                raise InputError(f"{label}: overlaps an earlier movement of the same valve "
                                 f"({m.start}–{m.start + m.duration} s)")
        self.link, self.start, self.duration = link, start, duration
        self.final, self.exponent = final, exponent

    def valves(self) -> list[str]:
        return [self.link]

    def on_split(self, last: dict[str, str]) -> Event:
        moved = copy.copy(self)
        moved.link = last.get(self.link, self.link)
        return moved

    def time_scales(self, sim) -> list[TimeScale]:
        if self.table is not None:
            steps = np.diff(self.table[0])
            moving = (steps > 0.0) & (np.diff(self.table[1]) != 0.0)
            if not moving.any():
                return []
            return [TimeScale(f"the shortest interval of the opening table of "
                              f"{self.link!r}", float(steps[moving].min()))]
        duration = self.duration if self.duration >= 0.0 else self._card_duration(sim)
        if duration > 0.0:
            return [TimeScale(f"the movement of {sim.net.link_kind(self.link)} "
                              f"{self.link!r} over {duration:.4g} s", duration)]
        return []

    def _card_duration(self, sim) -> float:
        """Duration [s] of a card movement at the card's stroke speed (``duration`` not
        given), from the opening the valve has when it starts."""
        net = sim.net
        card = net.cards[self.link]
        curve = card.curve()
        if net.link_kind(self.link) == "pipe":
            tau = 1.0
        else:
            row = net.valves.loc[self.link]
            state = sim._state()
            k_full = valve_family.full_open_resistance(
                curve, card.params.get("diameter_m", row["diameter"]))
            closed = state.status[self.link] == 0 or row["status"] == "closed"
            tau = valve_law.initial_opening(
                k_full, float(state.head[row["start"]] - state.head[row["end"]]),
                float(state.flow[self.link]), closed)[0]
        for m in sorted(_moves_of(sim, self.link), key=lambda m: m.start):
            if m.start < self.start:
                tau = float(curve.tau_at(m.final)) if m.law == "card" else m.final
        return card.params["stroke_time_s"] * abs(self.final - curve.position_at(tau))

    def apply(self, w: ScheduleWriter) -> None:
        w.move_valve(self.link, self)

    def opening(self, w: ScheduleWriter, device: str, tau_from: float):
        """(times [s], τ values, final τ) of this movement from opening ``tau_from``."""
        if self.law == "card":
            return self._card_move(w, device, tau_from)
        if self.law == "table":
            return (*self.table, self.final)
        t, v = valve_law.opening_table(self.law, self.start, self.duration, tau_from,
                                       self.final, self.exponent)
        return t, v, self.final

    def _card_move(self, w: ScheduleWriter, device: str, tau_from: float):
        """(times, τ values, final τ) of a stem moving at constant speed along the card."""
        sim, curve = w.sim, w.model.curves[device]
        s_from = curve.position_at(tau_from)
        duration = self.duration
        if duration < 0.0:
            stroke = sim.net.cards[self.link].params["stroke_time_s"]
            duration = stroke * abs(self.final - s_from)
            if self.start + duration > sim.duration:
                raise InputError(f"valve {self.link!r}: its stroke from {s_from:.3f} to "
                                 f"{self.final} takes {duration:.3g} s and ends after the run")
        s = np.linspace(0.0, 1.0, 2 if duration == 0.0 else 2001)
        position = s_from + (self.final - s_from) * s
        return self.start + s * duration, curve.tau_at(position), \
            float(curve.tau_at(self.final))


def _moves_of(sim, link: str) -> list[ValveMove]:
    """The movements of ``link`` among ``sim``'s events so far."""
    return [e for e in sim._events if isinstance(e, ValveMove) and e.link == link]


@register
@dataclass
class CloseValve(ValveMove):
    """Move valve ``link`` to ``final`` from ``start`` [s] over ``duration`` [s]."""

    KIND = EventKind("close_valve", "move a valve towards shut", _move_keys(0.0))
    link: str
    start: float
    duration: float | None = None
    final: float = 0.0
    law: str = "linear"
    exponent: float = 2.0

    def check(self, sim) -> None:
        self.check_move(sim, f"{self.KIND.name}({self.link!r})")

    def record(self) -> dict:
        return dict(event=self.KIND.name, link=self.link, start=self.start,
                    duration=self.duration, final=self.final, law=self.law,
                    exponent=self.exponent)


@register
@dataclass
class OpenValve(CloseValve):
    """Open valve ``link`` to ``final``; see :class:`CloseValve`."""

    KIND = EventKind("open_valve", "move a valve towards open", _move_keys(1.0))
    final: float = 1.0


@register
@dataclass
class ValveOpening(ValveMove):
    """Valve ``link``'s relative opening τ [-] through ``openings`` at ``times`` [s],
    linearly between them."""

    KIND = EventKind("valve_opening", "a valve's relative opening τ(t) as a table, linear "
                     "between its points", (
                         Key("link", "link", "id", "the valve, or a pipe (a gate valve at "
                             "its end)", element="valve or pipe"),
                         Key("times_s", "times", "numbers", "the table's times [s], "
                             "non-decreasing", time=True),
                         Key("openings", "openings", "numbers", "the relative openings τ "
                             "[-]", low=0.0, high=1.0)))
    link: str
    times: Any
    openings: Any

    def check(self, sim) -> None:
        label = f"valve_opening({self.link!r})"
        t, v = check_series(label, self.times, self.openings, sim.duration, lower=0.0)
        if np.any(v > 1.0):
            raise InputError(f"{label}: openings must lie within [0, 1], got {v.max():g}")
        self.start, self.duration, self.final = float(t[0]), float(t[-1] - t[0]), float(v[-1])
        self.law, self.exponent, self.table = "table", 1.0, (t, v)
        self.check_move(sim, label)

    def record(self) -> dict:
        return dict(event=self.KIND.name, link=self.link, times=self.table[0].tolist(),
                    openings=self.table[1].tolist())


# ---------------------------------------------------------------- pumps and turbines


@register
@dataclass
class TripPump(Event):
    """A power failure of a running pump at ``at`` [s]."""

    KIND = EventKind("trip_pump", "a power failure: the pump runs down on its inertia", (
        Key("pump", "pump", "id", "the pump", element="pump"),
        Key("at_s", "at", "number", "when the power fails [s]", time=True)))
    pump: str
    at: float

    def check(self, sim) -> None:
        self.pump = sim._require_link(self.pump, "pump", "trip_pump")
        self.at = check_time(f"trip_pump({self.pump!r})", self.at, sim.duration)
        self.require_new(sim, self.pump)
        sim._require_running(self.pump, "trip_pump", "there is nothing to trip")

    def record(self) -> dict:
        return dict(event="trip_pump", pump=self.pump, at=self.at)

    def claim(self):
        return ("trip", self.pump)

    def first(self) -> str:
        return f"at {self.at} s"

    def pumps(self) -> dict[str, str]:
        return {self.pump: "trip"}

    def time_scales(self, sim) -> list[TimeScale]:
        k = sim._pump_data(self.pump)["k"]
        return [TimeScale(
            f"the head drop of tripped pump {self.pump!r} (by {PUMP_HEAD_SHARE:.0%} of its "
            f"rated head at the initial rate 2k·H_R, run-down rate k = {k:.3g} 1/s)",
            PUMP_HEAD_SHARE / (2.0 * k))]

    def apply(self, w: ScheduleWriter) -> None:
        w.model.devices.trip_t[w.model.device_index[self.pump]] = self.at


@register
@dataclass
class RejectLoad(Event):
    """A turbine's load rejection at ``at`` [s], its gate shut over ``gate_closure`` [s]."""

    KIND = EventKind(
        "reject_load", "a turbine's load rejection: its generator breaker opens, the "
        "runner speeds up on its inertia while the governor shuts the wicket gate", (
            Key("turbine", "turbine", "id", "the turbine (a valve with a turbine card)",
                element="turbine"),
            Key("at_s", "at", "number", "when the breaker opens [s]", time=True),
            Key("gate_closure_s", "gate_closure", "number", "how long the gate takes "
                "from its steady opening to shut [s]; not given: the gate is held",
                default=None, low=1e-9),
            Key("law", "law", "choice", "the gate's closure in time: linear or power "
                "(y = y0 (1 - (t/T)^exponent))", default="linear",
                choices=("linear", "power")),
            Key("exponent", "exponent", "number", "power-law exponent", default=2.0,
                low=1e-3, high=100.0)))
    turbine: str
    at: float
    gate_closure: float | None = None
    law: str = "linear"
    exponent: float = 2.0

    def check(self, sim) -> None:
        net = sim.net
        label = f"reject_load({self.turbine!r})"
        turbine = net.link_id(self.turbine)
        card = net.cards.get(turbine)
        if card is None or card.model not in valve_family.TURBINE_MODELS:
            raise InputError(f"{label}: {net.link_kind(turbine)} {turbine!r} of "
                             f"{net.name} is not a turbine (an EPANET valve with a "
                             f"francis_turbine card in [TAGS] or the sidecar)")
        state = sim._state()
        if state.status[turbine] == 0 or net.valves.at[turbine, "status"] == "closed" \
                or not float(state.flow[turbine]) > 0.0:
            raise InputError(f"{label}: turbine {turbine!r} is shut in the steady state "
                             f"(flow {float(state.flow[turbine]):.3g} m³/s): there is no "
                             f"load to reject")
        self.turbine = turbine
        self.at = check_time(label, self.at, sim.duration)
        self.require_new(sim, turbine)
        gate_closure = self.gate_closure
        if gate_closure is not None:
            try:
                gate_closure = float(gate_closure)
            except (TypeError, ValueError):
                raise InputError(f"{label}: gate_closure must be a number of seconds, got "
                                 f"{gate_closure!r}") from None
            if not (math.isfinite(gate_closure) and gate_closure > 0.0):
                raise InputError(f"{label}: gate_closure must be a positive number of "
                                 f"seconds (the time to shut the gate), got {gate_closure!r};"
                                 f" leave it out to hold the gate")
        if self.law not in valve_law.LAWS:
            raise InputError(f"{label}: unknown gate law {self.law!r}; expected one of "
                             f"{', '.join(valve_law.LAWS)}")
        self.gate_closure, self.exponent = gate_closure, float(self.exponent)

    def record(self) -> dict:
        return dict(event="reject_load", turbine=self.turbine, at=self.at,
                    gate_closure=self.gate_closure, law=self.law, exponent=self.exponent)

    def claim(self):
        return ("rejection", self.turbine)

    def first(self) -> str:
        return f"at {self.at} s"

    def time_scales(self, sim) -> list[TimeScale]:
        if self.gate_closure is None:
            return []
        return [TimeScale(f"the gate closure of turbine {self.turbine!r} over "
                          f"{self.gate_closure:.4g} s", self.gate_closure)]

    def apply(self, w: ScheduleWriter) -> None:
        devices = w.model.devices
        d = w.model.device_index[self.turbine]
        devices.trip_t[d] = self.at
        if self.gate_closure is not None:  # the governor shuts the gate from its steady
            y0 = float(devices.tau0[d])  # opening
            devices.tau_sched[d] = w.add(*with_initial(*valve_law.opening_table(
                self.law, self.at, self.gate_closure, y0, 0.0, self.exponent), y0))


def _schedule_keys(element_key: str, element: str, values: str, arg: str,
                   low: float) -> tuple[Key, ...]:
    return (Key(element_key, element_key, "id", f"the {element}", element=element),
            Key("times_s", "times", "numbers", "the table's times [s], non-decreasing",
                time=True),
            Key(values, arg, "numbers", "the table's values", low=low))


class SpeedTable(Event):
    """A pump's speed table (its ``pump`` and ``series``: (times [s], speeds relative to
    its running speed)); one per pump."""

    series: tuple[np.ndarray, np.ndarray]

    def claim(self):
        return ("speed", self.pump)

    def pumps(self) -> dict[str, str]:
        return {self.pump: "speed"}

    def time_scales(self, sim) -> list[TimeScale]:
        return table_scale("speed schedule", self.pump, *self.series)

    def apply(self, w: ScheduleWriter) -> None:
        model = w.model
        d = model.device_index[self.pump]
        t, v = self.series
        epanet_speed, running = model.pump_speed[self.pump]
        reference = running if running > 0.0 else epanet_speed  # speed 1.0 [N/N_R]
        model.devices.speed_sched[d] = w.add(*with_initial(t, v * reference,
                                                           float(model.devices.alpha[d])))


@register
@dataclass
class PumpSpeed(SpeedTable):
    """A running pump's speed through ``speeds`` at ``times`` [s]."""

    KIND = EventKind("pump_speed", "a speed table relative to the running speed (1.0 = "
                     "steady speed)", _schedule_keys("pump", "pump", "speeds", "speeds", 0.0))
    pump: str
    times: Any
    speeds: Any

    def check(self, sim) -> None:
        self.pump = sim._require_link(self.pump, "pump", "pump_speed")
        self.series = check_series(f"pump_speed({self.pump!r})", self.times, self.speeds,
                                   sim.duration, lower=0.0)
        self.require_new(sim, self.pump)
        sim._require_running(self.pump, "pump_speed", "hydronet re-speeds running pumps "
                                                      "only")

    def record(self) -> dict:
        return dict(event="pump_speed", pump=self.pump, times=list(map(float, self.times)),
                    speeds=list(map(float, self.speeds)))


@register
@dataclass
class StartPump(SpeedTable):
    """A start of a pump that is off in the steady state, at ``at`` [s]."""

    KIND = EventKind(
        "start_pump", "start a pump that is off in the steady state: its speed rises from "
        "rest to final over duration, a direct-on-line start by default", (
            Key("pump", "pump", "id", "the pump", element="pump"),
            Key("at_s", "at", "number", "when its motor starts [s]", time=True),
            Key("duration_s", "duration", "number", "its run-up time [s]; default the "
                "rotor's mechanical time constant I·ω_R/T_R", default=None, low=0.0),
            Key("final", "final", "number", "its final speed relative to rated",
                default=1.0, low=1e-3, high=2.0)))
    pump: str
    at: float
    duration: float | None = None
    final: float = 1.0

    def check(self, sim) -> None:
        what = f"start_pump({self.pump!r})"
        pump = sim._require_link(self.pump, "pump", "start_pump")
        at = check_time(what, self.at, sim.duration)
        if sim._is_running(pump):
            raise InputError(f"{what}: pump {pump!r} runs in the steady state (flow "
                             f"{float(sim._state().flow[pump]):.3g} m³/s); use pump_speed "
                             f"to change its speed")
        if not len(sim.net.pumps.at[pump, "curve"]):
            raise InputError(f"{what}: pump {pump!r} has no head curve (a POWER pump); "
                             f"hydronet starts pumps with a head curve only")
        try:
            final = float(self.final)
            run_up = sim._start_time(pump) if self.duration is None else float(self.duration)
        except (TypeError, ValueError):
            raise InputError(f"{what}: duration and final must be numbers") from None
        if not (math.isfinite(final) and final > 0.0):
            raise InputError(f"{what}: final must be a positive speed ratio, got {final!r}")
        if not (math.isfinite(run_up) and run_up >= 0.0) or at + run_up > sim.duration:
            raise InputError(f"{what}: duration {run_up!r} s must be ≥ 0 and end in the run")
        self.pump, self.at, self.duration, self.final = pump, at, run_up, final
        self.require_new(sim, pump)
        self.series = (np.array([at, at + run_up]), np.array([0.0, final]))

    def record(self) -> dict:
        return dict(event="start_pump", pump=self.pump, at=self.at, duration=self.duration,
                    final=self.final)


# ---------------------------------------------------------------- nodes


class NodeTable(Event):
    """An event that sets one node's quantity as a table in time: the node ``node``, the
    ``times`` [s] and the values in the field named ``VALUES``. A subclass names its kind
    (``KIND``), the node kinds it accepts (``NODE_KINDS``), the table it claims alone
    (``CLAIM``), the words of its time scale (``SCALE``), its values' lower bound
    (``LOWER``), and writes its schedule (``apply``)."""

    VALUES: ClassVar[str]
    NODE_KINDS: ClassVar[tuple[str, ...]]
    CLAIM: ClassVar[str]
    SCALE: ClassVar[str]
    LOWER: ClassVar[float] = -math.inf

    def check(self, sim) -> None:
        name = self.KIND.name
        self.node = sim._require_node(self.node, name, self.NODE_KINDS)
        self.series = check_series(f"{name}({self.node!r})", self.times,
                                   getattr(self, self.VALUES), sim.duration, lower=self.LOWER)
        self.require_new(sim, self.node)

    def record(self) -> dict:
        return {"event": self.KIND.name, "node": self.node,
                "times": list(map(float, self.times)),
                self.VALUES: list(map(float, getattr(self, self.VALUES)))}

    def claim(self):
        return (self.CLAIM, self.node)

    def nodes(self) -> list[str]:
        return [self.node]

    def time_scales(self, sim) -> list[TimeScale]:
        return table_scale(self.SCALE, self.node, *self.series)


@register
@dataclass
class HeadSchedule(NodeTable):
    """A reservoir's head [m] through ``heads`` at ``times`` [s]."""

    KIND = EventKind("head_schedule", "a reservoir's head [m] as a table in time",
                     _schedule_keys("node", "reservoir", "heads_m", "heads", -math.inf))
    VALUES = "heads"
    NODE_KINDS = ("reservoir",)
    CLAIM = "head"
    SCALE = "head schedule"
    node: str
    times: Any
    heads: Any

    def apply(self, w: ScheduleWriter) -> None:
        nodes = w.model.nodes
        i = w.model.node_index[self.node]
        nodes.Hres_sched[i] = w.add(*with_initial(*self.series, float(nodes.Hres[i])))


@register
@dataclass
class DemandSchedule(NodeTable):
    """A junction's demand [m³/s] through ``demands`` at ``times`` [s]."""

    KIND = EventKind("demand_schedule", "a junction's demand [m³/s] as a table in time",
                     _schedule_keys("node", "junction", "demands_m3s", "demands", -math.inf))
    VALUES = "demands"
    NODE_KINDS = ("junction",)
    CLAIM = "demand"
    SCALE = "demand schedule"
    node: str
    times: Any
    demands: Any

    def apply(self, w: ScheduleWriter) -> None:
        write_demand(w, self.node, *self.series)


def write_demand(w: ScheduleWriter, node: str, t: np.ndarray, v: np.ndarray,
                 what: str = "demand_schedule") -> None:
    """Junction ``node``'s demand [m³/s] follows the table (t, v) from its steady value:
    its fixed demand, or under ``demand_model='orifice'`` the orifice of a consumer that
    draws v·sqrt(p/p0) (an inflow, or a node without steady pressure, stays fixed).
    ``what`` names the event in messages."""
    sim, model = w.sim, w.model
    i = model.node_index[node]
    p0 = float(model.nodes.H[i] - model.nodes.z[i])
    if sim.demand_model == "orifice" and p0 > 0.0 and \
            float(sim._state().demand[node]) >= 0.0:  # a consumer following pressure
        if np.any(v < 0.0):
            raise InputError(f"{what}({node!r}): under demand_model="
                             f"'orifice' the demands of a consumer must be ≥ 0 m³/s")
        consumer = float(model.nodes.ko0[i]) - float(sim.net.nodes.at[node, "emitter"])
        w.add_orifice(i, with_initial(t, v / math.sqrt(p0) - consumer, 0.0))
    else:
        w.fixed_demand(i, with_initial(t, v, float(model.nodes.qd[i])))


@register
@dataclass
class Leak(NodeTable):
    """A leak at junction ``node``, its orifice coefficient through ``coeffs`` at
    ``times`` [s]."""

    KIND = EventKind("leak", "a leak's orifice coefficient [m³/s per √m] as a table in "
                     "time (q = coeff·√p; it may rise and fall back)",
                     _schedule_keys("node", "junction", "coeffs_m3s_per_sqrt_m", "coeffs",
                                    0.0))
    VALUES = "coeffs"
    NODE_KINDS = ("junction",)
    CLAIM = "leak"
    SCALE = "leak schedule"
    LOWER = 0.0
    node: str
    times: Any
    coeffs: Any

    def first(self) -> str:
        return "a table"

    def apply(self, w: ScheduleWriter) -> None:
        w.add_orifice(w.model.node_index[self.node], with_initial(*self.series, 0.0))


@register
@dataclass
class Burst(Event):
    """An orifice to atmosphere at junction ``node`` opening from ``start`` [s] over
    ``duration`` [s] to ``coeff`` [m³/s per √m]."""

    KIND = EventKind("burst", "an orifice to atmosphere opening at a junction "
                     "(q = coeff·√p)", (
                         Key("node", "node", "id", "the junction", element="junction"),
                         Key("start_s", "start", "number", "when it starts to open [s]",
                             time=True),
                         Key("duration_s", "duration", "number", "its opening time [s]",
                             default=0.1, low=0.0),
                         Key("coeff_m3s_per_sqrt_m", "coeff", "number", "its orifice "
                             "coefficient [m³/s per √m]", low=1e-12)))
    node: str
    start: float
    duration: float
    coeff: float

    def check(self, sim) -> None:
        what = f"burst({self.node!r})"
        node = sim._require_node(self.node, "burst", ("junction",))
        start = check_time(what, self.start, sim.duration)
        if not (float(self.duration) >= 0.0) or start + float(self.duration) > sim.duration:
            raise InputError(f"{what}: duration {self.duration!r} s must be ≥ 0 and end in "
                             f"the run")
        if not (float(self.coeff) > 0.0 and math.isfinite(float(self.coeff))):
            raise InputError(f"{what}: coeff must be a positive m³/s per √m, got "
                             f"{self.coeff!r}")
        self.node, self.start = node, start
        self.require_new(sim, node)
        self.duration, self.coeff = float(self.duration), float(self.coeff)

    def record(self) -> dict:
        return dict(event="burst", node=self.node, start=self.start, duration=self.duration,
                    coeff=self.coeff)

    def claim(self):
        return ("burst", self.node)

    def first(self) -> str:
        return f"from {self.start} s"

    def nodes(self) -> list[str]:
        return [self.node]

    def time_scales(self, sim) -> list[TimeScale]:
        if self.duration > 0.0:
            return [TimeScale(f"the opening of the burst at {self.node!r}", self.duration)]
        return []

    def apply(self, w: ScheduleWriter) -> None:
        w.add_orifice(w.model.node_index[self.node],
                      with_initial(*ramp(self.start, self.duration, 0.0, self.coeff), 0.0))


@register
@dataclass
class ReservoirStep(Event):
    """A step of reservoir ``node``'s head at ``at`` [s]: a :class:`HeadSchedule` with
    one jump."""

    KIND = EventKind("reservoir_step", "a step of a reservoir's head (an inlet-pressure "
                     "step)", (
                         Key("node", "node", "id", "the reservoir", element="reservoir"),
                         Key("at_s", "at", "number", "when [s]", time=True),
                         Key("to_MPa", "to_pressure_mpa", "number", "the new head as a "
                             "pressure [MPa] (head = p/(ρg) above the datum)", default=None,
                             low=-1e2, high=1e2),
                         Key("to_head_m", "to_head", "number", "the new head [m]",
                             default=None, low=-1e5, high=1e5),
                         Key("delta_m", "delta", "number", "the head change [m]",
                             default=None, low=-1e5, high=1e5)),
                     one_of=("to_MPa", "to_head_m", "delta_m"))
    node: str
    at: float
    to_head: float | None = None
    to_pressure_mpa: float | None = None
    delta: float | None = None

    def parts(self, sim) -> list[Event]:
        targets = [v for v in (self.to_head, self.to_pressure_mpa, self.delta)
                   if v is not None]
        if len(targets) != 1:
            raise InputError(f"reservoir_step({self.node!r}): give exactly one of to_head, "
                             f"to_pressure_mpa, delta")
        node = sim._require_node(self.node, "reservoir_step", ("reservoir",))
        h0 = float(sim._state().head[node])
        if self.to_head is not None:
            h1 = float(self.to_head)
        elif self.to_pressure_mpa is not None:
            h1 = mpa_to_head(float(self.to_pressure_mpa))
        else:
            h1 = h0 + float(self.delta)
        return [HeadSchedule(node, [self.at, self.at], [h0, h1])]


@register
@dataclass
class DemandStep(Event):
    """Junction demands times ``factor`` at ``at`` [s]: a :class:`DemandSchedule` with one
    jump per junction."""

    KIND = EventKind("demand_step", "a step of junction demands by a factor", (
        Key("nodes", "nodes", "ids", "'all' (every junction with a demand) or a list of "
            "junctions", default="all", element="junction"),
        Key("at_s", "at", "number", "when [s]", time=True),
        Key("factor", "factor", "number", "new demand / steady demand", low=0.0,
            high=1e3)))
    nodes: Any = "all"
    at: float = 0.0
    factor: float = 1.0

    def parts(self, sim) -> list[Event]:
        nodes = self.nodes
        if isinstance(nodes, str) and nodes == "all":
            table = sim.net.nodes
            nodes = list(table.index[(table["type"] == "junction") &
                                     (table["base_demand"] > 0)])
        elif isinstance(nodes, str):
            nodes = [nodes]
        demand = sim._state().demand
        out = []
        for node in nodes:
            node = sim._require_node(node, "demand_step", ("junction",))
            q0 = float(demand[node])
            out.append(DemandSchedule(node, [self.at, self.at], [q0, q0 * float(self.factor)]))
        return out


@register
@dataclass
class PeriodicDemand(Event):
    """A periodic (sinusoidal) demand at junction ``node``, HAMMER's periodic head-flow
    element on flow: from ``start`` [s] the demand is q0 + ``amplitude`` sin(2π (t -
    start)/``period``) [m³/s] about its steady demand q0, for ``cycles`` whole periods
    (None: to the end of the run), then q0 again. It excites the network at one
    frequency (a resonance check: the head answers most at the natural frequencies of
    the pipes it feeds). The sine is tabulated with :data:`SAMPLES_PER_PERIOD` points a
    period (linear between them: within 0.12 % of the amplitude). Under
    ``demand_model='orifice'`` it is a consumer's demand at its steady pressure (it must
    stay ≥ 0), as for :meth:`Transient.demand_schedule`; one demand table per junction."""

    KIND = EventKind("periodic_demand", "a sinusoidal demand about a junction's steady "
                     "demand (a periodic flow excitation)", (
                         Key("node", "node", "id", "the junction", element="junction"),
                         Key("start_s", "start", "number", "when the oscillation starts "
                             "[s]", time=True),
                         Key("amplitude_m3s", "amplitude", "number", "its amplitude "
                             "[m³/s]", low=0.0),
                         Key("period_s", "period", "number", "its period [s]", low=1e-6),
                         Key("cycles", "cycles", "number", "how many periods (None: to "
                             "the end of the run)", default=None, low=1e-9)))
    SAMPLES_PER_PERIOD = 64  # points of the tabulated sine a period
    node: str
    start: float
    amplitude: float
    period: float
    cycles: float | None = None

    def check(self, sim) -> None:
        what = f"periodic_demand({self.node!r})"
        node = sim._require_node(self.node, "periodic_demand", ("junction",))
        start = check_time(what, self.start, sim.duration)
        try:
            amplitude, period = float(self.amplitude), float(self.period)
            cycles = None if self.cycles is None else float(self.cycles)
        except (TypeError, ValueError):
            raise InputError(f"{what}: amplitude, period and cycles must be numbers") from None
        if not (math.isfinite(amplitude) and amplitude >= 0.0):
            raise InputError(f"{what}: amplitude must be ≥ 0 m³/s, got {amplitude!r}")
        if not (math.isfinite(period) and period > 0.0):
            raise InputError(f"{what}: period must be a positive number of seconds, got "
                             f"{period!r}")
        if cycles is not None and not (cycles > 0.0 and start + cycles * period
                                       <= sim.duration):
            raise InputError(f"{what}: {cycles!r} cycles of {period:g} s from {start:g} s "
                             f"must be > 0 and end within the run ({sim.duration} s)")
        self.node, self.start, self.amplitude, self.period, self.cycles = \
            node, start, amplitude, period, cycles
        self.require_new(sim, node)

    def table(self, sim) -> tuple[np.ndarray, np.ndarray]:
        """(times [s], demands [m³/s]) of the tabulated sine about ``sim``'s steady
        demand (on the run's own network: a point inside a pipe is a junction of the split
        one)."""
        q0 = float(sim._state().demand[self.node])
        start, period, cycles = self.start, self.period, self.cycles
        end = sim.duration if cycles is None else start + cycles * period
        n = max(2, math.ceil((end - start) / period * self.SAMPLES_PER_PERIOD) + 1)
        t = start + np.arange(n) * period / self.SAMPLES_PER_PERIOD
        v = q0 + self.amplitude * np.sin(2.0 * math.pi * (t - start) / period)
        if cycles is not None:
            t[-1], v[-1] = end, q0
        return t, v

    def record(self) -> dict:
        return dict(event="periodic_demand", node=self.node, start=self.start,
                    amplitude=self.amplitude, period=self.period, cycles=self.cycles)

    def claim(self):
        return ("demand", self.node)

    def nodes(self) -> list[str]:
        return [self.node]

    def time_scales(self, sim) -> list[TimeScale]:
        return [TimeScale(f"the period of the periodic demand at {self.node!r}",
                          self.period)]

    def apply(self, w: ScheduleWriter) -> None:
        write_demand(w, self.node, *self.table(w.sim), what="periodic_demand")


# ---------------------------------------------------------------- triggers


@register
@dataclass
class When(Event):
    """A transient-only trigger on ``node``'s pressure (a tank's level)."""

    KIND = EventKind(
        "when", "a trigger: when a node's pressure (a tank's level) falls below or rises "
        "above a threshold, an action on a pump, valve or pipe (once)", (
            Key("node", "node", "id", "the node watched", element="node"),
            Key("below_m", "below", "number", "fire when the pressure [m] (tank: level "
                "above its bottom) falls below this", default=None, low=-1e5, high=1e5),
            Key("above_m", "above", "number", "fire when it rises above this",
                default=None, low=-1e5, high=1e5),
            Key("then", "then", "choice", "the action: " + ", ".join(ACTIONS),
                choices=ACTIONS),
            Key("target", "target", "id", "the pump, valve or pipe it acts on",
                element="pump, valve or pipe"),
            Key("final", "final", "number", "speed (× running speed) or opening τ it goes "
                "to; defaults: start 1, open 1, close 0", default=None, low=0.0, high=10.0),
            Key("duration_s", "duration", "number", "how long the action takes [s]; "
                "defaults: a pump start the rotor's I·ω_R/T_R, a valve its card's stroke "
                "time, else at once", default=None, low=0.0, high=1e6),
            Key("delay_s", "delay", "number", "time from the crossing to the action [s]",
                default=0.0, low=0.0, high=1e6)),
        one_of=("below_m", "above_m"))
    node: str
    below: float | None = None
    above: float | None = None
    then: str = "start_pump"
    target: str | None = None
    final: float | None = None
    duration: float | None = None
    delay: float = 0.0
    name: str | None = None
    control: control_law.Control | None = dataclasses.field(default=None, init=False)

    def check(self, sim) -> None:
        what = f"when({self.node!r})"
        node = sim._require_node(self.node, "when", ("junction", "reservoir", "tank"))
        if (self.below is None) == (self.above is None):
            raise InputError(f"{what}: give exactly one of below, above")
        sense, value = ("below", self.below) if self.below is not None else \
            ("above", self.above)
        try:
            value, delay = float(value), float(self.delay)
        except (TypeError, ValueError):
            raise InputError(f"{what}: {sense} and delay must be numbers") from None
        if not math.isfinite(value):
            raise InputError(f"{what}: {sense} must be a finite pressure [m], got {value!r}")
        if not (math.isfinite(delay) and 0.0 <= delay <= sim.duration):
            raise InputError(f"{what}: delay must be within [0, {sim.duration}] s, got "
                             f"{delay!r}")
        if self.target is None:
            raise InputError(f"{what}: give the target link of the action {self.then!r}")
        action = control_law.check_action(
            sim.net, control_law.Action(str(self.then), str(self.target),
                                        None if self.final is None else float(self.final),
                                        None if self.duration is None
                                        else float(self.duration)), what)
        control = control_law.Control(self.name or f"when {node} {sense} {value:g} m",
                                      sense, value, (action,), node=node, delay=delay,
                                      source="Transient.when")
        problem, _ = sim._threshold_problem(control)
        if problem:
            raise InputError(f"{what}: {problem}")
        sim._check_target(action, what)
        self.node, self.delay, self.control = node, delay, control

    def record(self) -> dict:
        c, a = self.control, self.control.actions[0]
        return dict(event="when", node=c.node, sense=c.sense, value=c.value, then=a.kind,
                    target=a.target, final=a.final, duration=a.duration, delay=c.delay)

    def nodes(self) -> list[str]:
        return [self.node]

    def controls(self) -> list:
        return [self.control]

    def on_split(self, last: dict[str, str]) -> Event:
        moved = copy.copy(self)
        moved.control = dataclasses.replace(self.control, actions=tuple(
            dataclasses.replace(a, target=last.get(a.target, a.target))
            for a in self.control.actions))
        return moved


# ---------------------------------------------------------------- tables to events


def parse_event(data: dict, duration: float, where: str = "") -> dict:
    """Check one event table against the registry; returns it with defaults filled in.

    ``where`` prefixes the key names in messages (e.g. ``scenarios[0].events[1].``).
    Raises InputError naming the key."""
    def fail(key: str, message: str):
        raise InputError(f"key {where + key!r}: {message}")

    if not isinstance(data, dict):
        raise InputError(f"{where.rstrip('.') or 'event'}: expected a table with a 'kind', "
                         f"got {data!r}"[:200])
    kind = data.get("kind")
    if kind not in EVENTS:
        fail("kind", f"{kind!r} is not an event{did_you_mean(str(kind), EVENTS)}; expected "
                     f"one of {', '.join(EVENTS)}")
    event = EVENTS[kind]
    allowed = {"kind", *(k.name for k in event.keys)}
    for key in data:
        if key not in allowed:
            fail(key, f"unknown key of a {kind} event{did_you_mean(key, allowed)}; expected "
                      f"one of {', '.join(sorted(allowed))}")
    out: dict[str, Any] = {"kind": kind}
    for key in event.keys:
        if key.name not in data:
            if key.default is REQUIRED:
                fail(key.name, f"is missing ({key.doc})")
            out[key.name] = key.default
            continue
        out[key.name] = _value(key, data[key.name], duration, lambda m, k=key: fail(k.name, m))
    if event.one_of:
        given = [k for k in event.one_of if out.get(k) is not None]
        if len(given) != 1:
            fail(event.one_of[0], f"give exactly one of {', '.join(event.one_of)}")
    return out


def build_event(event: dict) -> Event:
    """The event object of a parsed event table (its registered class, the keys given)."""
    kind = EVENTS[event["kind"]]
    args = {k.arg: event[k.name] for k in kind.keys if event.get(k.name) is not None}
    return CLASSES[kind.name](**args)


def apply_event(sim, event: dict) -> None:
    """Add a parsed event table to ``sim`` as its event object (checked against the
    network there)."""
    sim.add_event(build_event(event))


def element_ids(event: dict) -> list[tuple[str, str, str]]:
    """(key, id, element kind) of every element a parsed event names (for checks against
    a network before anything runs); 'all' names none."""
    out = []
    for key in EVENTS[event["kind"]].keys:
        value = event.get(key.name)
        if key.kind == "id":
            out.append((key.name, value, key.element))
        elif key.kind == "ids" and value != "all":
            out += [(key.name, v, key.element) for v in value]
    return out


def event_start(event: dict) -> float:
    """The earliest time [s] a parsed event acts (0 for a trigger, ``when``: it may act
    at any time of the run)."""
    times = [event[k.name] for k in EVENTS[event["kind"]].keys if k.time]
    if not times:
        return 0.0
    return float(min(min(t) if isinstance(t, list) else t for t in times))


def parse_cli_event(text: str, duration: float) -> dict:
    """``KIND:key=value,key=value`` (lists as ``a;b;c``) as a parsed event table."""
    kind, _, rest = text.partition(":")
    data: dict[str, Any] = {"kind": kind.strip()}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise InputError(f"--event {text!r}: expected KIND:KEY=VALUE[,KEY=VALUE...], got "
                             f"{item!r}")
        kind_of = next((k.kind for k in EVENTS[data["kind"]].keys if k.name == key.strip()),
                       None) if data["kind"] in EVENTS else None
        data[key.strip()] = _cli_value(value.strip(), kind_of)
    try:
        return parse_event(data, duration)
    except InputError as exc:
        raise InputError(f"--event {text!r}: {exc}") from None


def _cli_value(text: str, kind: str | None):
    if kind in ("numbers", "ids") or ";" in text:
        parts = [p for p in text.split(";") if p]
        return [_number_or_text(p) if kind != "ids" else p for p in parts]
    return text if kind in ("id", "choice") else _number_or_text(text)


def _number_or_text(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def _value(key: Key, value, duration: float, fail):
    """``value`` checked against ``key``; ``fail(message)`` raises."""
    if key.kind == "id":
        if isinstance(value, int) and not isinstance(value, bool):
            value = str(value)
        if not isinstance(value, str) or not value:
            fail(f"must be an element id (a string), got {value!r}")
        return value
    if key.kind == "ids":
        if value == "all":
            return value
        if not (isinstance(value, list) and value and all(isinstance(v, str) and v
                                                          for v in value)):
            fail(f"must be 'all' or a non-empty list of ids, got {value!r}"[:200])
        return list(value)
    if key.kind == "choice":
        if value not in key.choices:
            fail(f"{value!r}; expected one of {', '.join(key.choices)}")
        return value
    if key.kind == "numbers":
        if not (isinstance(value, list) and value):
            fail(f"must be a non-empty list of numbers, got {value!r}"[:200])
        return [_number(key, v, duration, fail) for v in value]
    return _number(key, value, duration, fail)


def _number(key: Key, value, duration: float, fail) -> float:
    low, high = (0.0, duration) if key.time else (key.low, key.high)
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and low <= value <= high):
        what = "a time within the run" if key.time else "a number"
        fail(f"must be {what} in [{low:g}, {high:g}], got {value!r}"[:200])
    return float(value)
