"""The event protocol: what an event of a transient run is, its registry, and the writer
its schedules go through.

An event kind is one class (``hydronet.transient.event_kinds``) registered with
:func:`register`. The class carries its :class:`EventKind` (its keys with units, types,
ranges and defaults: the one vocabulary of the Python API, the command line and study
files) and is a dataclass of the arguments of the ``Transient`` method of the same name.
Its methods:

``parts(sim)``          the events it stands for (itself; a step: one table per element)
``check(sim)``          InputError unless it fits the run: its elements exist and are of
                        the right kind, its times lie within the run, no clash with the
                        events before it; normalises its element ids in place
``record()``            its entry in ``Transient.events`` and the results' settings
``claim()``             (table, element) it owns alone: a second event with the same
                        claim is refused (``first()`` names the first one in the message)
``time_scales(sim)``    the times [s] the automatic dt must resolve
``nodes()``, ``valves()``, ``pumps()``, ``controls()``
                        the nodes it names, the links whose opening it moves, the pumps it
                        acts on ({id: 'trip' or 'speed'}), the triggers it arms
``on_split(last)``      itself on a network whose pipes are split at inner points
                        (``last``: user pipe -> its last sub-pipe)
``apply(w)``            writes its schedule rows and trip times through ``w``, a
                        :class:`ScheduleWriter`

``sim`` is the :class:`hydronet.transient.simulation.Transient` the event is added to: its
network (``sim.net``), duration [s], steady state (``sim._state()``), the events before
this one (``sim._events``) and its element checks (``_require_node``, ``_require_link``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from hydronet.errors import InputError
from hydronet.transient.events import Schedules, sum_tables
from hydronet.transient.grid import TimeScale

REQUIRED = object()  # a key without a default


@dataclass(frozen=True)
class Key:
    """One key of an event.

    ``name`` is the key in study files and on the command line (its unit in the suffix),
    ``arg`` the Transient method's argument; ``kind`` is 'id' (an element id), 'ids' (a
    list of ids or "all"), 'number', 'numbers' (a non-empty list) or 'choice'; ``time``
    marks a time [s] that must lie within the run; ``element`` says what the id names."""

    name: str
    arg: str
    kind: str
    doc: str
    default: Any = REQUIRED
    low: float = -math.inf
    high: float = math.inf
    time: bool = False
    element: str | None = None
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class EventKind:
    """A registered event: its Transient method ``name``, its keys, and ``one_of``: keys
    of which exactly one must be given."""

    name: str
    doc: str
    keys: tuple[Key, ...]
    one_of: tuple[str, ...] = ()

    def key(self, name: str) -> Key:
        """The key called ``name``."""
        return next(k for k in self.keys if k.name == name)


EVENTS: dict[str, EventKind] = {}  # Transient method name -> its keys
CLASSES: dict[str, type[Event]] = {}  # Transient method name -> its event class


def register(cls: type[Event]) -> type[Event]:
    """Class decorator: register an event class under its ``KIND.name``."""
    name = cls.KIND.name
    if name in EVENTS:
        raise ValueError(f"event {name!r} is registered twice")
    EVENTS[name] = cls.KIND
    CLASSES[name] = cls
    return cls


class Event:
    """An event of a transient run (see the module's docstring for the protocol); the
    defaults here suit an event that names no node, moves no valve, acts on no pump and
    arms no trigger."""

    KIND: ClassVar[EventKind]

    def parts(self, sim) -> list[Event]:
        """The events this one stands for (a step of several elements: one each)."""
        return [self]

    def check(self, sim) -> None:
        """InputError unless the event fits ``sim``'s network and run."""

    def record(self) -> dict:
        """Its entry in ``Transient.events``."""
        raise NotImplementedError

    def claim(self) -> tuple[str, str] | None:
        """(table, element) this event owns alone, or None."""
        return None

    def first(self) -> str:
        """How the message of a second event with this claim names this one."""
        return "a schedule"

    def require_new(self, sim, element: str) -> None:
        """InputError if an earlier event of ``sim`` has this event's claim."""
        what = self.KIND.name
        for e in sim._events:
            if e.claim() == self.claim():
                raise InputError(f"{what}({element!r}): a second {what} on {element!r} (the "
                                 f"first is {e.first()}); give each element one {what}")

    def time_scales(self, sim) -> list[TimeScale]:
        """The times [s] the run must resolve for this event."""
        return []

    def nodes(self) -> list[str]:
        """The nodes it names (points ``"<pipe>@<x>"`` become nodes of the split)."""
        return []

    def valves(self) -> list[str]:
        """The links whose opening it moves (a pipe: a gate valve at its end)."""
        return []

    def pumps(self) -> dict[str, str]:
        """The pumps it acts on: id -> 'trip' (runs down on its inertia) or 'speed'."""
        return {}

    def controls(self) -> list:
        """The triggers it arms (``hydronet.transient.controls.Control``)."""
        return []

    def on_split(self, last: dict[str, str]) -> Event:
        """This event on the split network (``last``: pipe -> its last sub-pipe)."""
        return self

    def apply(self, w: ScheduleWriter) -> None:
        """Write its schedule rows through ``w``."""


def table_scale(what: str, element: str, times: np.ndarray, values: np.ndarray
                ) -> list[TimeScale]:
    """The shortest interval [s] of a table in which its value changes, as a time scale
    ("the shortest interval of the <what> of <element>"), or none."""
    steps = np.diff(times)
    moving = (steps > 0.0) & (np.diff(values) != 0.0)
    if not moving.any():
        return []
    return [TimeScale(f"the shortest interval of the {what} of {element!r}",
                      float(steps[moving].min()))]


class ScheduleWriter:
    """The run's schedule tables as its events write them into the assembled model.

    ``tables`` is the ``events.Schedules`` the engine's ``Schedules`` is packed from; a
    column of the model (``devices.tau_sched``, ``nodes.Hres_sched``, ...) holds each
    element's table index. Two families combine several events of one element:

    * a valve's movements (:meth:`move_valve`) follow each other in time, each starting
      from the opening the one before left;
    * the orifice coefficients of a junction (:meth:`add_orifice`: bursts, leaks, a
      consumer's scheduled orifice) add up.

    :meth:`finish` writes those; ``openings`` and ``fixed_demands`` then hold the tables
    the supply check needs (device index -> (times, τ); node index -> (times, m³/s)).
    """

    def __init__(self, sim, model):
        self.sim, self.model = sim, model
        self.tables = Schedules()
        self.openings: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.fixed_demands: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._moves: dict[str, list] = {}
        self._orifices: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def add(self, times, values) -> int:
        """A new table; returns its index."""
        return self.tables.add(times, values)

    def move_valve(self, link: str, move) -> None:
        """A movement of ``link``'s opening: ``move.start`` [s] and
        ``move.opening(w, link, τ_from) -> (times, τ, τ_to)``."""
        self._moves.setdefault(link, []).append(move)

    def add_orifice(self, node: int, table: tuple[np.ndarray, np.ndarray]) -> None:
        """Add an orifice coefficient table [m³/s per √m] at node index ``node``."""
        held = self._orifices.get(node)
        self._orifices[node] = table if held is None else sum_tables(held, table)

    def fixed_demand(self, node: int, table: tuple[np.ndarray, np.ndarray]) -> None:
        """Node index ``node``'s fixed demand [m³/s] follows ``table``."""
        self.fixed_demands[node] = table
        self.model.nodes.qd_sched[node] = self.add(*table)

    def finish(self) -> Schedules:
        """Write the valve movements and orifice tables; returns ``tables``."""
        model = self.model
        for link, moves in self._moves.items():
            did = link if self.sim.net.link_kind(link) == "valve" else f"{link}#valve"
            d = model.device_index[did]
            tau = float(model.devices.tau0[d])
            times, values = [np.array([0.0])], [np.array([tau])]
            for m in sorted(moves, key=lambda m: m.start):
                t, v, tau = m.opening(self, did, tau)
                times.append(t)
                values.append(v)
            self.openings[d] = (np.concatenate(times), np.concatenate(values))
            model.devices.tau_sched[d] = self.add(*self.openings[d])
        for i, table in self._orifices.items():
            model.nodes.ko_sched[i] = self.add(*table)
        return self.tables
