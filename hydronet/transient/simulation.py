"""`Transient`: set up events on a network, run the compiled engine, get `Results`."""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
import time
import warnings

import numpy as np

from hydronet.elements import pipe as pipe_law
from hydronet.elements import pump as pump_law
from hydronet.elements import registry, valve_family
from hydronet.elements import surge_devices as surge_law
from hydronet.elements.cavity import vapour_gauge_head
from hydronet.elements.dispatch import surge_record
from hydronet.errors import (
    AssumptionWarning,
    ControlWarning,
    GridWarning,
    InputError,
    PlausibilityWarning,
    SimulationError,
    TankLimitWarning,
)
from hydronet.network import pipe_points
from hydronet.network.at_time import parse_time
from hydronet.network.catalogue import _validate, catalogue
from hydronet.network.model import Network
from hydronet.network.operating_point import pipe_closed
from hydronet.steady import SteadyState, steady
from hydronet.transient import controls as control_law
from hydronet.transient import grid as grid_law
from hydronet.transient import kernels as K
from hydronet.transient import parallel, pipe_split, plausibility
from hydronet.transient import state as engine_state
from hydronet.transient.acceptance import (
    DEFAULT_TEMPERATURE,
    resolve_limits,
    vapour_head,
    watched_limit_heads,
)
from hydronet.transient.assemble import (
    Model,
    assemble,
    check_models,
    check_supply,
    solved_sizes,
    surge_devices,
)
from hydronet.transient.event_base import CLASSES, Event, ScheduleWriter
from hydronet.transient.event_kinds import (
    Burst,
    CloseValve,
    DemandSchedule,
    DemandStep,
    HeadSchedule,
    Leak,
    OpenValve,
    PumpSpeed,
    RejectLoad,
    ReservoirStep,
    StartPump,
    TripPump,
    ValveOpening,
    When,
)
from hydronet.transient.events import Schedules
from hydronet.transient.grid import DEFAULT_TOLERANCE, DtChoice, Grid, TimeScale, make_grid
from hydronet.transient.results import Recording, Results, point_geometry, tank_limits_note
from hydronet.units import RHO_WATER, G

PROGRESS_BLOCKS = 100  # the compiled loop returns to Python this often in a run (for the
#                        progress bar, and so that Ctrl-C and SIGTERM act within the run)
WARN_LENGTH_SHARE = 0.05  # warn when pipes beyond the wave-speed tolerance exceed this share
#                           of the network's length (a few short stubs are only reported)
MEMORY_SHARE = 0.5  # refuse a run whose recording needs more of the available memory
WATCH_STEPS = 20  # the points' tally against the limits samples at least every this many
#                  steps: about 1.4 ns a point a sample, so 3-4 % of Net3's run phase
WATCH_PER_POINT = 13  # 8-byte values per point of the tally (state.Watch)


class Transient:
    """A pressure-transient run of a whole network.

    Parameters
    ----------
    net : Network
        From :func:`hydronet.load`.
    dt : float, optional
        Time step [s]. When omitted it is chosen when the run starts, from the network and
        the events (:func:`hydronet.network.time_step.choose_dt`); ``sim.dt``, ``sim.grid``
        and ``sim.dt_reason`` give the choice (recomputed if events are added), and
        ``Results.stats["dt_reason"]`` says which criterion set it. A given dt that
        resolves an event in fewer than 5 steps, or adjusts the wave speed of more than
        10 % of the network's length beyond ±15 %, is refused (InputError) unless
        ``allow_coarse``.
    duration : float
        Simulated time [s].
    demand_model : {'fixed', 'orifice'}
        'fixed': junction demands stay at their steady value; 'orifice': they follow
        q = q0 sqrt(p / p0) (pressure-dependent, as most surge tools model consumers).
    wave_speed_tolerance : float
        Relative wave-speed adjustment |a'/a - 1| allowed on the grid (default 0.05,
        ±5 %). A pipe whose best whole number of segments at dt needs more is lumped
        (``short_pipes``), or with ``short_pipes='adjust'`` adjusted and reported in
        ``stats`` (a warning when such pipes make up more than 5 % of the network's
        length).
    short_pipes : {'lump', 'adjust'}
        What becomes of a pipe too short for the grid (its wave speed beyond
        ``wave_speed_tolerance``): 'lump' (default) cuts it into its best number of
        segments N, each a rigid column (its inertance and friction solved with the device
        clusters, its compliance g A L / a² half at each of its end nodes,
        ``elements.rigid_column``), joined at virtual nodes, so that every wave speed
        stays within the tolerance; 'adjust' keeps it on the grid with its wave speed
        adjusted to whole segments. The cluster Newton eliminates each lumped pipe's
        sections along its chain (``transient.kernels``): its cost grows with the
        sections, not their cube (``benchmarks/short_pipe_cost.py`` measures the run
        phase against 'adjust'). ``stats['short_pipes']`` gives the pipes and length of
        each treatment, the sections and the largest device cluster (its unknowns, and
        those of the linear system its Newton solves).
    pump_check_valves : bool
        Give every pump a discharge check valve (EPANET's pumps cannot run backwards).
    record_every : int
        Record heads and flows every this many steps (envelopes always use every step).
    steady_state : SteadyState, optional
        A precomputed :func:`hydronet.steady` result of ``net``.
    friction : {'quasi-steady', 'none', 'brunone', 'zielke', 'vardy-brown'}
        Pipe friction: Darcy–Weisbach with the friction factor of the steady state (as
        HAMMER does), or none (frictionless validation cases); the last three add unsteady
        friction to the quasi-steady one (``hydronet.elements.unsteady_friction``):
        Brunone's instantaneous-acceleration model with Vardy's coefficient, or the
        weighting-function models of Zielke (laminar) and Vardy–Brown (turbulent).
    cavitation : {None, 'dvcm', 'dgcm'}
        Column separation at every pipe point and junction (``hydronet.elements.cavity``):
        discrete vapour cavities, or discrete gas cavities with the void fraction
        ``gas_fraction`` at atmospheric pressure. Heads never fall below the vapour head;
        cavity volumes are in ``Results.cavity`` and the envelopes.
    temperature : float
        Water temperature [°C], for the vapour pressure (IAPWS-IF97).
    cavity_psi : float
        Weight ψ ∈ [0.5, 1] of the new growth rate in the cavity-volume integration.
    allow_coarse : bool
        Run a given ``dt`` even when it is too coarse for the network or the events.
    start_at : str or float, optional
        Start from the .inp's extended-period (EPANET) solution at this time of its run:
        "HH:MM", "HH:MM:SS" or whole seconds (``hydronet.steady(net, at=start_at)``: the
        demand patterns, reservoir head patterns, tank levels, pump speeds and controls
        of that time). The transient runs on the network frozen there
        (``sim.net``, ``SteadyState.network``) and starts at rest. A given
        ``steady_state`` must be of the same time. Default: EPANET's snapshot at t = 0.
    controls : bool
        Apply the .inp's controls and rules that can act within the run (on node
        pressure, head, tank level or time; :mod:`hydronet.transient.controls`); False
        ignores them (CLI ``--no-controls``). Triggers of :meth:`when` apply either way.
    threads : int, optional
        Threads of the interior points' update (:mod:`hydronet.transient.parallel`):
        None (default) one; n that many (at most ``NUMBA_NUM_THREADS``). Two threads
        pay where the pipes' interiors are most of the step (ky10: 17 % faster) and
        cost where device clusters are (BWSN-II with its short pipes lumped: 20 %
        slower). The results are the same to round-off; only the quasi-steady update has
        a parallel form (CLI ``--threads``).

    Notes
    -----
    Every run lists the inputs it estimated in ``Results.stats["assumed"]`` (dicts with
    element, quantity, value, unit, basis) and warns once (AssumptionWarning); after the
    run, pressures below the vapour pressure (without a cavity model) give a VapourWarning
    and pressures beyond a plausible bound a PlausibilityWarning
    (:mod:`hydronet.transient.plausibility`). ``stats["warnings"]`` holds every message.
    A run whose recording would need more than half the available memory is refused.
    """

    def __init__(self, net: Network, dt: float | None = None, duration: float = 20.0,
                 demand_model: str = "fixed", wave_speed_tolerance: float = DEFAULT_TOLERANCE,
                 pump_check_valves: bool = True, record_every: int = 1,
                 steady_state: SteadyState | None = None, friction: str = "quasi-steady",
                 cavitation: str | None = None, temperature: float = 20.0,
                 gas_fraction: float = 1.0e-7, cavity_psi: float = 1.0,
                 allow_coarse: bool = False, start_at: str | float | None = None,
                 controls: bool = True, short_pipes: str = "lump",
                 threads: int | None = None):
        try:
            duration = float(duration)
        except (TypeError, ValueError):
            raise InputError(f"duration must be a number of seconds, got {duration!r}") from None
        if not (math.isfinite(duration) and duration > 0.0):
            raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
        if int(record_every) < 1:
            raise InputError(f"record_every must be a positive integer, got {record_every!r}")
        with_controls = net  # the .inp's own network: its controls act after the start too
        net, steady_state, self.start_at = _at_start(net, steady_state, start_at)
        self.net = net
        self.duration = duration
        self.allow_coarse = bool(allow_coarse)
        self.wave_speed_tolerance = wave_speed_tolerance
        if short_pipes not in SHORT_PIPES:
            raise InputError(f"short_pipes must be one of {SHORT_PIPES}, got {short_pipes!r}")
        self.short_pipes = short_pipes
        self.threads = parallel.check_threads(threads)
        self._grid: Grid | None = None
        self._choice: DtChoice | None = None
        self._grid_key: int | None = None  # len(self.events) the automatic grid was made for
        self._given_dt = dt is not None
        if self._given_dt:
            self._grid = make_grid(net.pipes["length"], net.pipes["wave_speed"],
                                   grid_law.check_dt(dt), wave_speed_tolerance,
                                   lump=short_pipes == "lump")
            if self._grid.dt > duration:
                raise InputError(f"dt = {self._grid.dt} s is longer than the run "
                                 f"({duration} s)")
            problem = grid_law.coarse_grid_problem(self._grid, net.pipes["length"],
                                                   net.pipes["wave_speed"])
            if problem and not self.allow_coarse:
                raise InputError(f"{net.name}: {problem}; {_COARSE_FIX}")
        self.demand_model = demand_model
        check_models(friction, cavitation, temperature, gas_fraction, cavity_psi)
        self.friction = friction
        self.cavitation = cavitation
        self.temperature = temperature
        self.gas_fraction = gas_fraction
        self.cavity_psi = cavity_psi
        self.pump_check_valves = pump_check_valves
        self.record_every = int(record_every)
        self._steady = steady_state
        self._steady_given = steady_state is not None and not start_at
        self._events: list[Event] = []  # the event objects, in the order added
        self._record_nodes: list[str] | None = None
        self._watched: tuple[dict, dict] | None = None  # watch_limits: (overall, per pipe)
        self._watch_every: int | None = None  # watch_limits: steps between samples
        self._surge: list[tuple[str, str, dict]] = []  # (node, device kind, parameters)
        self._record_links: list[str] | None = None
        self.events: list[dict] = []
        self.use_controls = bool(controls)
        self._inp_controls, self._inp_unsupported, self._inp_notes = \
            control_law.from_network(with_controls, duration, self.start_at) \
            if self.use_controls else ([], [], [])
        for node, (card, overrides) in net.devices.items():  # placed by [TAGS] / sidecar
            self.add_device(node, card, **overrides)

    # ---------------------------------------------------------------- events
    def add_event(self, event: Event) -> Transient:
        """Add an event object (a registered class of
        :mod:`hydronet.transient.event_kinds`), checked against this network and run: the
        methods below, the CLI's ``--event`` and study files all come here. A step of
        several elements is added as one table each; it records in :attr:`events`."""
        for part in event.parts(self):
            part.check(self)
            self._events.append(part)
            self.events.append(part.record())
        return self

    @property
    def _when(self) -> list[control_law.Control]:
        """The triggers the events arm (:meth:`when`)."""
        return [c for e in self._events for c in e.controls()]

    def close_valve(self, link: str, start: float, duration: float | None = None,
                    final: float = 0.0, law: str = "linear", exponent: float = 2.0
                    ) -> Transient:
        """Move valve ``link`` to ``final`` from ``start`` [s] over ``duration`` [s].

        ``link`` may be an EPANET valve or a pipe (a gate valve at the pipe's end).
        Laws: 'linear' (relative flow area τ linear in time, ``final`` a τ), 'power'
        (τ = 1 - (t/T)^exponent for a full closure) and 'card' (the link's catalogue card:
        the stem moves at constant speed to position ``final`` and τ follows the valve's
        own curve; ``duration`` defaults to the card's stroke time for that travel)."""
        return self.add_event(CloseValve(link, start, duration, final, law, exponent))

    def open_valve(self, link: str, start: float, duration: float | None = None,
                   final: float = 1.0, law: str = "linear", exponent: float = 2.0
                   ) -> Transient:
        """Open valve ``link`` to ``final``; see :meth:`close_valve`."""
        return self.add_event(OpenValve(link, start, duration, final, law, exponent))

    def valve_opening(self, link: str, times, openings) -> Transient:
        """Drive valve ``link``'s relative opening τ [-] (the effective flow area, 1 fully
        open) through ``openings`` at ``times`` [s], linearly between them: an opening
        table τ(t) as TSNet, PTSNet and HAMMER take it. The valve keeps its steady opening
        until the first time (a jump there if the first opening differs; two equal times
        make a step). ``link`` may be an EPANET valve or a pipe (a gate valve at its end);
        the table must not overlap another movement of the same valve."""
        return self.add_event(ValveOpening(link, times, openings))

    def trip_pump(self, pump: str, at: float) -> Transient:
        """Cut pump ``pump``'s power at time ``at`` [s]: it runs down on its inertia.
        The pump must run in the steady state; one trip per pump."""
        return self.add_event(TripPump(pump, at))

    def reject_load(self, turbine: str, at: float, gate_closure: float | None = None,
                    law: str = "linear", exponent: float = 2.0) -> Transient:
        """Reject turbine ``turbine``'s load at ``at`` [s]: the generator breaker opens, the
        generator torque drops to zero and the runner speeds up on the inertia of its card
        (I dω/dt = T_hydraulic), while the governor shuts the wicket gate from its steady
        opening y0 over ``gate_closure`` [s] (> 0), starting at ``at``: ``law`` 'linear'
        (y = y0 (1 - s)) or 'power' (y = y0 (1 - s^exponent)), s = (t - at)/gate_closure;
        ``gate_closure=None`` holds the gate (the speed rises towards runaway). The
        turbine is an EPANET valve carrying a ``francis_turbine`` card
        (``hydronet.elements.turbine``); one rejection per turbine."""
        return self.add_event(RejectLoad(turbine, at, gate_closure, law, exponent))

    def pump_speed(self, pump: str, times, speeds) -> Transient:
        """Drive pump ``pump``'s speed through ``speeds`` at ``times`` [s], relative to its
        running speed: 1.0 is the speed it runs at in the steady state (the speed ratio
        N/N_R at which its characteristic passes through EPANET's operating point, see
        ``Results.stats['pump_speed_epanet_vs_model']``). The pump keeps its running speed
        until the first time, then follows the table linearly (a jump there if the first
        speed is not 1.0; two equal times make a step). The pump must run in the steady
        state; one schedule per pump."""
        return self.add_event(PumpSpeed(pump, times, speeds))

    def start_pump(self, pump: str, at: float, duration: float | None = None,
                   final: float = 1.0) -> Transient:
        """Start pump ``pump``, off in the steady state (EPANET status CLOSED), at ``at``
        [s]: its speed rises linearly from rest to ``final`` × its rated speed (the speed
        at which its curve is EPANET's) over ``duration`` [s], by default the rotor's
        mechanical time constant I·ω_R/T_R (a direct-on-line start). The pump stands
        behind its shut discharge check valve, which opens once the pump's head exceeds
        the head across it; against a shut discharge valve it builds up its shut-off head
        (open the valve with :meth:`valve_opening` or :meth:`open_valve`). A pump running
        in the steady state is re-speeded with :meth:`pump_speed` instead."""
        return self.add_event(StartPump(pump, at, duration, final))

    def head_schedule(self, node: str, times, heads) -> Transient:
        """Drive reservoir ``node``'s head [m] through ``heads`` at ``times`` [s]."""
        return self.add_event(HeadSchedule(node, times, heads))

    def demand_schedule(self, node: str, times, demands) -> Transient:
        """Drive junction ``node``'s demand [m³/s] through ``demands`` at ``times`` [s].

        The demand keeps its steady value until the first time, then follows the table
        linearly (a jump there if the first value differs; two equal times make a step).
        With ``demand_model='fixed'`` the table is the node's fixed demand. With
        'orifice' it is the consumer's demand at its steady pressure p0: the consumer
        draws q(t) = demand(t)·sqrt(p/p0), still following pressure (an EPANET emitter at
        the node is kept beside it); a junction whose demand stays fixed under 'orifice'
        (an inflow, or no steady pressure) is driven as under 'fixed'."""
        return self.add_event(DemandSchedule(node, times, demands))

    def burst(self, node: str, start: float, duration: float, coeff: float) -> Transient:
        """Open a burst (an orifice to atmosphere, q = coeff·sqrt(p)) at junction ``node``,
        its coefficient [m³/s per √m] growing linearly from 0 over ``duration`` [s]."""
        return self.add_event(Burst(node, start, duration, coeff))

    def leak(self, node: str, times, coeffs) -> Transient:
        """A leak at junction ``node`` whose orifice coefficient [m³/s per √m] follows
        ``coeffs`` at ``times`` [s], linearly between them (q = coeff·sqrt(p), none below
        atmospheric pressure): it may rise and fall back, unlike :meth:`burst`. No leak
        until the first time; at a node with a burst the two add up."""
        return self.add_event(Leak(node, times, coeffs))

    def reservoir_step(self, node: str, at: float, to_head: float | None = None,
                       to_pressure_mpa: float | None = None, delta: float | None = None
                       ) -> Transient:
        """Step reservoir ``node``'s head at time ``at`` [s] (an inlet-pressure step) to
        ``to_head`` [m], to the head of ``to_pressure_mpa`` [MPa] (p/(ρg) above the datum),
        or by ``delta`` [m]: give exactly one. A :meth:`head_schedule` with one jump."""
        return self.add_event(ReservoirStep(node, at, to_head, to_pressure_mpa, delta))

    def demand_step(self, nodes="all", at: float = 0.0, factor: float = 1.0) -> Transient:
        """Multiply the demand of junctions ``nodes`` ('all': every junction with a base
        demand) by ``factor`` at time ``at`` [s]. A :meth:`demand_schedule` with one jump
        per junction."""
        return self.add_event(DemandStep(nodes, at, factor))

    def when(self, node: str, below: float | None = None, above: float | None = None,
             then: str = "start_pump", target: str | None = None,
             final: float | None = None, duration: float | None = None, delay: float = 0.0,
             name: str | None = None) -> Transient:
        """A transient-only trigger: when ``node``'s pressure [m] (at a tank: its level
        [m] above the bottom) falls ``below`` or rises ``above`` a threshold, do ``then``
        to link ``target``, ``delay`` [s] later. Actions (``controls.ACTIONS``):
        'start_pump' (speed from rest, or where it is, to ``final`` × its running speed,
        default 1, over ``duration`` [s], default the rotor's mechanical time constant
        I·ω_R/T_R), 'trip_pump', 'pump_speed' (to ``final``), 'open_valve'/'close_valve'
        (opening τ to ``final``, default 1 or 0, over ``duration``, default the card's
        stroke time, else at once; a pipe gets a gate valve at its end). It fires once,
        the first step after which the condition holds; the firing is logged in
        ``Results.events``. ``node`` may be a point inside a pipe (``"<pipe>@<x>"``, a
        junction of the split network). Give exactly one of ``below``, ``above``; a
        condition that
        already holds at t = 0, or a ``below`` at or beneath the vapour pressure (never
        reached), is an InputError."""
        return self.add_event(When(node, below, above, then, target, final, duration, delay, name))

    def _threshold_problem(self, control: control_law.Control) -> tuple[str | None, bool]:
        """(why a pressure or level condition can never fire as a transient trigger,
        else None; whether that is because it holds at t = 0 already: it acted in the
        steady state). It can never fire when it holds at t = 0 or lies at or beneath the
        vapour pressure; warns (PlausibilityWarning) of an ``above`` beyond the
        plausibility bound."""
        if control.sense == "time":
            return None, False
        node, value = control.node, control.value
        if node in self.net.nodes.index:
            h0, z = float(self._state().head[node]), float(self.net.nodes.at[node,
                                                                            "elevation"])
            what = "level" if self.net.nodes.at[node, "type"] == "tank" else "pressure"
        else:  # a point inside a pipe: the split network's steady state there
            (h0, z), what = pipe_split.point_steady(self, node), "pressure"
        p0 = h0 - z
        if (control.sense == "below" and p0 < value) or (control.sense == "above"
                                                         and p0 > value):
            return (f"the {what} at {node!r} is already {control.sense} {value:g} m at "
                    f"t = 0 ({p0:.4g} m in the steady state)"), True
        hv = vapour_gauge_head(self.temperature)
        if control.sense == "below" and value <= hv:
            return (f"a pressure below {value:g} m is never reached: the vapour pressure "
                    f"({hv:.3g} m at {self.temperature:g} °C) is the lowest a liquid can "
                    f"have"), False
        bound, basis = plausibility.pressure_bound(self.net, self._state(),
                                                   bool(self.cavitation))
        if control.sense == "above" and value > bound:
            warnings.warn(f"{control.source or control.name}: {control.name}: a {what} "
                          f"above {value:g} m is beyond what this network can plausibly "
                          f"reach ({bound:.4g} m: {basis}); it will hardly fire",
                          PlausibilityWarning, stacklevel=3)
        return None, False

    def _run_controls(self, notes: list[str]
                      ) -> tuple[list[control_law.Control], list[str]]:
        """(the controls armed in this run, the notes on the .inp's controls left out):
        the :meth:`when` triggers and the .inp's controls that can act within it
        (warning, ControlWarning, in ``notes`` too, of those that could but are not
        modelled; an .inp control whose condition holds at t = 0 acted in the steady
        state and is left out; one that can never be reached is an InputError naming its
        file and line). Changes nothing of the Transient: every run says the same."""
        for text in self._inp_unsupported:
            notes.append(text)
            warnings.warn(text, ControlWarning, stacklevel=3)
        out = list(self._when)
        left_out = list(self._inp_notes)
        for c in self._inp_controls:
            problem, holds = self._threshold_problem(c)
            if holds:
                left_out.append(f"{c.source}: {c.name}: {problem}: it acted in the "
                                f"steady state, not armed")
                continue
            if problem:
                raise InputError(f"{c.source}: {c.name}: {problem}")
            try:
                for a in c.actions:
                    self._check_target(a, f"{c.source}: {c.name}")
            except InputError as exc:
                notes.append(f"{exc} (not modelled)")
                warnings.warn(notes[-1], ControlWarning, stacklevel=3)
                continue
            out.append(c)
        return out, left_out

    @property
    def timed_controls(self) -> list[control_law.Control]:
        """The .inp's time controls that act within the run (none with
        ``controls=False``)."""
        return [c for c in self._inp_controls if c.sense == "time"]

    def _sure_controls(self) -> list[control_law.Control]:
        """The controls known to act within the run whatever happens in it: the
        :meth:`when` triggers (the run is set up for them) and the .inp's time controls.
        Their actions set the time scales of the automatic dt, their pumps are assembled
        ready to start, their estimates are listed; an .inp control on a pressure or
        level that the run may never reach changes none of these (a pump it starts is
        switched from isolated to stopped when it fires)."""
        return self._when + [c for c in self._inp_controls if c.sense == "time"]

    def _start_time(self, pump: str) -> float:
        """A pump's default start-up time [s]: its rotor's mechanical time constant
        I·ω_R/T_R = 1/k_speed (the time a constant rated-torque surplus takes from rest
        to rated speed: a direct-on-line start)."""
        k = float(self._pump_data(pump)["k"])
        return 1.0 / k if k > 0.0 else 0.0

    def _valve_time(self, link: str, tau_from: float, tau_to: float) -> float:
        """A valve action's default travel time [s]: its card's stroke time for the
        stem's travel from opening ``tau_from`` to ``tau_to``; without a card 0 (EPANET's
        status change is instantaneous)."""
        card = self.net.cards.get(link)
        if card is None or card.model == "check" or "stroke_time_s" not in card.params:
            return 0.0
        curve = card.curve()
        return float(card.params["stroke_time_s"]) * abs(
            float(curve.position_at(tau_to)) - float(curve.position_at(tau_from)))

    def _check_target(self, action: control_law.Action, what: str) -> None:
        """InputError if ``action`` cannot act on its target in this network."""
        if action.kind not in control_law.PUMP_ACTIONS and \
                self.net.link_kind(action.target) == "pipe" and \
                self._pipe_is_closed(action.target):
            raise InputError(f"{what}: pipe {action.target!r} is closed at t = 0; hydronet "
                             f"holds closed pipes shut, so there is no valve to move")

    # ---------------------------------------------------------------- surge devices
    def add_surge_tank(self, node: str, area: float | None = None, card: str | None = None,
                       **params) -> Transient:
        """An open surge tank (standpipe) of plan ``area`` [m²] at junction ``node``, its
        surface at the steady head; optional ``connection_diameter_m`` with
        ``inflow_loss_coefficient`` / ``outflow_loss_coefficient`` (K), or a ``card`` of
        model surge_tank (keys of ``elements.surge_devices.CARD_KEYS``)."""
        return self._add_device("surge_tank", node, card, dict(params, area_m2=area))

    def add_one_way_tank(self, node: str, level: float, area: float | None = None,
                         depth: float | None = None, card: str | None = None,
                         **params) -> Transient:
        """A one-way (feed) tank at junction ``node``: surface elevation ``level`` [m] below
        the steady head, plan ``area`` [m²], water ``depth`` [m]; it feeds the line through
        a check valve while the line's head is below its surface."""
        return self._add_device("one_way_tank", node, card,
                                dict(params, level_m=level, area_m2=area, depth_m=depth))

    def add_air_vessel(self, node: str, volume: float | None = None,
                       gas_volume: float | None = None, area: float | None = None,
                       exponent: float | None = None, card: str | None = None,
                       **params) -> Transient:
        """A closed air vessel at junction ``node``: total ``volume`` [m³], ``gas_volume``
        [m³] at the steady head, plan ``area`` [m²], polytropic ``exponent`` n
        (p ∀^n = const; 1.2 is usual), bottom at the node's elevation (``bottom_m`` to
        change it); inlet losses as for :meth:`add_surge_tank`."""
        return self._add_device("air_vessel", node, card, dict(
            params, volume_m3=volume, gas_volume_m3=gas_volume, area_m2=area,
            polytropic_exponent=exponent))

    def add_air_valve(self, node: str, inflow_diameter: float | None = None,
                      outflow_diameter: float | None = None,
                      discharge_coefficient: float | None = None,
                      card: str | None = None) -> Transient:
        """An air valve at junction ``node`` (at the node's elevation): admits air through
        its inflow orifice of ``inflow_diameter`` [m] when the pressure falls below
        atmospheric, lets it out through the ``outflow_diameter`` [m] orifice, with the
        ``discharge_coefficient``; the trapped air is compressed isothermally."""
        return self._add_device("air_valve", node, card, dict(
            inflow_diameter_m=inflow_diameter, outflow_diameter_m=outflow_diameter,
            discharge_coefficient=discharge_coefficient))

    def add_relief_valve(self, node: str, set_pressure: float | None = None,
                         capacity: float | None = None, overpressure: float | None = None,
                         opening_time: float | None = None, closing_time: float | None = None,
                         card: str | None = None) -> Transient:
        """A pressure-relief valve to atmosphere at junction ``node``: opens above
        ``set_pressure`` [m gauge], fully at set × (1 + ``overpressure``), where it passes
        ``capacity`` [m³/s]; its opening moves at most 1/``opening_time`` (1/
        ``closing_time``) per second [s]."""
        return self._add_device("relief_valve", node, card, dict(
            set_pressure_m=set_pressure, capacity_m3s=capacity,
            full_open_overpressure=overpressure, opening_time_s=opening_time,
            closing_time_s=closing_time))

    def add_device(self, node: str, card: str, **params) -> Transient:
        """The surge device of catalogue ``card`` (its model says which) at junction
        ``node``, with parameter overrides (a one-way tank also needs ``level_m``)."""
        cards = catalogue()
        if card not in cards or cards[card].model not in surge_law.KINDS:
            raise InputError(f"add_device({node!r}): {card!r} is not a surge-device card "
                             f"of the catalogue")
        return self._add_device(cards[card].model, node, card, params)

    def _add_device(self, kind: str, node: str, card: str | None, params: dict) -> Transient:
        what = f"add_{kind}({node!r})"
        node = self._require_node(node, what, ("junction",))
        if any(n == node for n, _, _ in self._surge):
            raise InputError(f"{what}: node {node!r} already has a surge device")
        given = {k: v for k, v in params.items() if v is not None}
        site = {k: given.pop(k) for k in ("level_m", "bottom_m") if k in given}
        if card is not None:
            cards = catalogue()
            if card not in cards or cards[card].model != kind:
                raise InputError(f"{what}: {card!r} is not a {kind} card of the catalogue")
            merged = cards[card].with_overrides(given, what).params
        else:
            merged = _validate(kind, kind, given, what)
        self._surge.append((node, kind, {**merged, **site}))
        self.events.append(dict(event=f"add_{kind}", node=node, card=card, **merged, **site))
        return self

    def blockage(self, pipe: str, at: float, zeta: float | None = None,
                 area_ratio: float | None = None) -> Transient:
        """A partial blockage inside pipe ``pipe`` at ``at`` [m from its start]: a fixed
        loss h = ζ v²/(2g) on the pipe's velocity v, given as ``zeta`` or as the open
        ``area_ratio`` m (ζ = (1/m - 1)², the Borda–Carnot expansion loss; see
        :func:`hydronet.network.pipe_points.zeta_of`). It is in the steady state too
        (solved again with it; a given ``steady_state`` cannot know it). Its two sides
        are the nodes ``"<pipe>@<at>"`` and ``"<pipe>@<at>+"`` of the results
        (:mod:`hydronet.network.pipe_points`). Not an event: it is there all the run."""
        what = f"blockage({pipe!r}, at={at!r})"
        pipe = self.net.link_id(pipe)
        if self.net.link_kind(pipe) != "pipe":
            raise InputError(f"{what}: {pipe!r} is a {self.net.link_kind(pipe)}, expected "
                             f"a pipe")
        x = pipe_points.check_blockage(pipe, at, self.net.pipes, what)
        zeta = pipe_points.zeta_of(zeta, area_ratio, what)
        if self._steady is not None and self._steady_given:
            raise InputError(f"{what}: a blockage changes the steady state; leave "
                             f"steady_state out of Transient(...) (it is solved with the "
                             f"blockage)")
        self.net = pipe_points.with_blockage(self.net, pipe, pipe_points.Blockage(x, zeta))
        self._steady = None
        self.events.append(dict(event="blockage", pipe=pipe, at=x, zeta=zeta))
        return self

    def watch_limits(self, units: str = "SI", max_pressure=None, min_pressure=None,
                     vapour=None, per_node: dict | None = None,
                     per_pipe: dict | None = None, limits=None,
                     every: int | None = None) -> Transient:
        """Tally every interior pipe point against these acceptance limits during the run
        (the arguments of :meth:`Results.check`, in ``units``), so that a check against
        the same limits says for how long each point was beyond its limit
        (``Results.points``: t_beyond_<check>, t_first_<check>; t_head_max, t_head_min
        the times of its extremes). Without this call the run
        watches the network sidecar's ``[limits]`` and the vapour pressure. The points are
        sampled every ``every`` steps (a multiple of ``record_every``; by default the
        first multiple of at least :data:`WATCH_STEPS`, which keeps the tally's cost to a
        few per cent of the run phase): each sample beyond a limit counts ``every`` × dt,
        and the times of the extremes are to the sample; ``every=record_every`` samples at
        every record, as the node durations are counted."""
        if every is not None and (int(every) < 1 or int(every) % self.record_every):
            raise InputError(f"watch_limits: every must be a positive multiple of "
                             f"record_every ({self.record_every}), got {every!r}")
        self._watch_every = None if every is None else int(every)
        given = dict(max_pressure=max_pressure, min_pressure=min_pressure, vapour=vapour)
        overall, _, pipes = resolve_limits(
            self.net, units, {k: v for k, v in given.items() if v is not None}, per_node,
            per_pipe, limits)
        self._watched = (overall, pipes)
        return self

    def record(self, nodes=None, links=None) -> Transient:
        """Record only these nodes and links (None: all; [] none). Envelopes cover all."""
        if nodes is not None:
            nodes = [self._require_node(n, "record", ("junction", "reservoir", "tank"))
                     for n in nodes]
        if links is not None:
            links = [self.net.link_id(lid) for lid in links]
        self._record_nodes, self._record_links = nodes, links
        return self

    # ---------------------------------------------------------------- grid
    @property
    def grid(self) -> Grid:
        """The MOC grid of the run: the given dt's, or the automatic choice for the events
        added so far (made when first asked for, remade when events are added)."""
        if not self._given_dt and self._grid_key != len(self.events):
            length, speed = self.net.pipes["length"], self.net.pipes["wave_speed"]
            self._choice = grid_law.choose_dt(length, speed, self.duration,
                                              self._time_scales(), self.wave_speed_tolerance)
            self._grid = make_grid(length, speed, self._choice.dt, self.wave_speed_tolerance,
                                   lump=self.short_pipes == "lump")
            self._grid_key = len(self.events)
        return self._grid

    @property
    def dt(self) -> float:
        """Time step [s] (see :attr:`grid`)."""
        return self.grid.dt

    @property
    def dt_reason(self) -> str:
        """One sentence: the time step and what set it, with the grid's wave-speed figures."""
        grid = self.grid
        if self._given_dt:
            return grid_law.given_reason(grid, self.net.pipes["length"],
                                         self.net.pipes["wave_speed"])
        return self._choice.reason

    def memory_estimate(self) -> dict:
        """Memory [bytes] a run of this setup needs: ``recording`` (rows × columns × 8
        bytes of the recorded heads, flows, device states, cavities and surge devices, and
        as much again for the Results tables made from them), ``state`` (the solution
        points' arrays, with their tally against the watched limits), ``total``; and
        ``rows``, ``columns`` of the recording."""
        net = self.net
        nodes = len(net.nodes) if self._record_nodes is None else len(self._record_nodes)
        links = net.links if self._record_links is None else self._record_links
        pipes = sum(1 for lid in links if lid in net.pipes.index)
        devices = sum(1 for lid in links if lid in net.pumps.index or lid in net.valves.index)
        pilots = sum(1 for vid, c in net.cards.items()
                     if vid in net.valves.index and c.model in valve_family.PILOT_MODELS)
        columns = (2 * nodes + 2 * pipes + 2 * devices + 8 * pilots + 3 * len(self._surge)
                   + (nodes if self.cavitation else 0))
        rows = int(round(self.duration / self.dt)) // self.record_every + 1
        per_point = 6 + WATCH_PER_POINT + (9 if self.cavitation else 0) + \
            (26 if self.friction in ("zielke", "vardy-brown") else 0)
        recording = 2 * rows * columns * 8
        state = self.grid.n_points * per_point * 8
        return dict(recording=recording, state=state, total=recording + state, rows=rows,
                    columns=columns)

    # ---------------------------------------------------------------- run
    def run(self, progress: bool = False) -> Results:
        """Run the simulation and return its :class:`Results`."""
        split = pipe_split.plan(self)  # points inside pipes: run on the split network
        if split is not None:
            return pipe_split.run(self, split, progress)
        t_setup = time.perf_counter()
        name = self.net.name
        self._state()
        grid = self.grid
        notes: list[str] = []  # every warning of the run, also in stats["warnings"]
        if self._given_dt:
            problems = grid_law.coarse_event_problems(self.dt, self._time_scales())
            if problems and not self.allow_coarse:
                raise InputError(f"{name}: {'; '.join(problems)}; {_COARSE_FIX}")
        elif not self._choice.accurate:
            notes.append(f"{name}: {self._choice.reason}")
            warnings.warn(notes[-1], GridWarning, stacklevel=2)
        if grid.share_exceeding(self.net.pipes["length"]) > WARN_LENGTH_SHARE or \
                grid.share_lumped(self.net.pipes["length"]) > WARN_LENGTH_SHARE:
            notes.append(f"{name}: {grid.report()}")
            warnings.warn(notes[-1], GridWarning, stacklevel=2)
        self._check_memory()
        controls, left_out = self._run_controls(notes)
        actions = [a for c in controls for a in c.actions]
        inline = frozenset(link for e in self._events for link in e.valves()
                           if self.net.link_kind(link) == "pipe") | frozenset(
            a.target for a in actions if self.net.link_kind(a.target) == "pipe")
        started = frozenset(p for e in self._events for p, role in e.pumps().items()
                            if role == "speed") | frozenset(
            a.target for c in self._sure_controls() for a in c.actions
            if a.kind in ("start_pump", "pump_speed"))
        try:
            model = assemble(self.net, self._steady, grid, self.demand_model,
                             self.pump_check_valves, inline, started,
                             self.friction, self.cavitation, self.temperature,
                             self.gas_fraction, self.cavity_psi, self.duration)
        except MemoryError:
            raise InputError(f"{name}: not enough memory for the grid's {grid.n_points:,} "
                             f"points (dt = {self.dt:.4g} s); use a larger dt") from None
        assumed = self._assumptions(model)
        if assumed:
            notes.append(_assumption_summary(name, assumed))
            warnings.warn(notes[-1], AssumptionWarning, stacklevel=2)
        model.surge = surge_devices(self.net, model, self._surge, self.dt)
        builder = self._schedules(model)
        n_steps = int(round(self.duration / self.dt))
        rec = self._recording(model, n_steps)
        firing = control_law.Firing(model, builder, controls, self._start_time,
                                    self._valve_time, frozenset(
                                        p for p in self.net.pumps.index
                                        if len(self.net.pumps.at[p, "curve"]) > 0))
        n_threads = parallel.thread_count(self.threads)
        pipes = model.pipes._replace(chunks=parallel.interior_chunks(model.pipes.off,
                                                                     n_threads))
        engine = engine_state.engine(  # every family of its one type (state.fixed)
            pipes=pipes, points=model.points, nodes=model.nodes,
            envelopes=model.envelopes, devices=model.devices, pilots=model.pilots,
            clusters=model.clusters, schedules=builder.packed(), models=model.models,
            surge=model.surge, recorder=rec.recorder, watch=self._watch_state(model),
            triggers=firing.triggers)
        # the tables the run reads back and the controls arm are the engine's own
        model.surge, rec.recorder, rec.watch = engine.surge, engine.recorder, engine.watch
        firing.triggers = engine.triggers
        err = np.zeros(3, np.int64)
        K.advance(0, 0, self.dt, engine, err)  # compiles (or loads the cache) outside
        #                                       the timed run phase
        setup_s = time.perf_counter() - t_setup
        bar = _progress_bar(n_steps, progress, self.net.name)
        t0 = time.perf_counter()
        done = 0
        with parallel.threads_in_use(n_threads):
            for end in sorted({n_steps * (b + 1) // PROGRESS_BLOCKS
                               for b in range(PROGRESS_BLOCKS)} - {0}):
                while done < end:
                    code = K.advance(done, end - done, self.dt, engine, err)
                    if code == K.TRIGGERED:  # a control fired after step err[1]
                        step = int(err[1]) + 1
                        bar.update(step - done)
                        done = step
                        engine = firing.fire(int(err[2]), done * self.dt, engine)
                    elif code != K.OK:
                        bar.close()
                        raise self._failure(model, err)
                    else:
                        bar.update(end - done)
                        done = end
        bar.close()
        wall = time.perf_counter() - t0
        notes += firing.notes  # actions that replaced the rest of a schedule
        if engine.watch.every[0] > 0:  # the final state's extremes (counted: none)
            K.watch_sample(n_steps, engine.points.H, engine.watch, False)
        n_points = int(model.pipes.off[-1])
        stats = dict(dt=self.dt, n_points=n_points, n_steps=n_steps,
                     wall_s=wall, setup_s=setup_s, threads=n_threads,
                     point_steps_per_s=n_points * n_steps / wall if wall > 0 else math.inf,
                     max_wave_speed_adjustment=self.grid.max_adjustment,
                     pipes_beyond_tolerance=list(self.grid.exceeding.index),
                     short_pipes=dict(treatment=self.short_pipes,
                                      tolerance=self.grid.tolerance,
                                      **self.grid.treatments(self.net.pipes["length"],
                                                             model.dropped_pipes),
                                      lumped_pipes=list(model.lumped_pipes),
                                      lumped_sections=sum(
                                          map(len, model.lumped_sections.values())),
                                      largest_cluster=_largest_cluster(model)),
                     demand_correction_m3s=model.demand_correction,
                     pump_speed_epanet_vs_model=model.pump_speed,
                     pump_inertia_kg_m2=model.pump_inertia,
                     turbine_steady=model.turbines,
                     dt_reason=self.dt_reason,
                     dt_criterion="given" if self._given_dt else self._choice.criterion,
                     assumed=assumed, warnings=notes,
                     controls=[_control_text(c) for c in controls] + left_out,
                     control_events=firing.log)
        res = Results.from_run(self, model, rec, stats)
        text = tank_limits_note(name, res.envelope)
        if text:
            notes.append(text)
            warnings.warn(text, TankLimitWarning, stacklevel=2)
        notes += plausibility.check_run(self.net, self._steady, res, self.cavitation,
                                        self.temperature)
        return res

    # ---------------------------------------------------------------- helpers

    @property
    def steady_state(self) -> SteadyState:
        """The initial steady state of the run (given, or solved once on first use)."""
        return self._state()

    def _state(self) -> SteadyState:
        """The steady state (given, or solved once on first use; ``steady`` counts the
        network's blockages as their pipes' minor loss)."""
        if self._steady is None:
            self._steady = steady(self.net)
        return self._steady

    def _pipe_is_closed(self, pid: str) -> bool:
        status = self.net.pipes.at[pid, "status"]
        if status in ("closed", "cv"):
            return status == "closed"
        return pipe_closed(self.net, self._state(), pid)

    def _is_running(self, pump: str) -> bool:
        """Whether ``pump`` runs in the steady state (open and passing flow)."""
        state = self._state()
        return state.status[pump] != 0 and float(state.flow[pump]) > 0.0

    def _require_running(self, pump: str, what: str, why: str) -> None:
        if not self._is_running(pump):
            flow = float(self._state().flow[pump])
            raise InputError(f"{what}({pump!r}): pump {pump!r} is off in the steady state "
                             f"(status {self.net.pumps.at[pump, 'status']!r}, flow "
                             f"{flow:.3g} m³/s): {why}")

    def _time_scales(self) -> list[TimeScale]:
        """The times [s] the events need resolved (each event's ``time_scales``: valve
        movements, burst openings, schedule intervals, the head drop of tripped pumps,
        gate closures) and the actions of the controls sure to act."""
        scales = [ts for e in self._events for ts in e.time_scales(self)]
        for c in self._sure_controls():
            for a in c.actions:
                duration = a.duration
                if duration is None and a.kind in ("start_pump", "pump_speed"):
                    duration = self._start_time(a.target)
                if duration:
                    scales.append(TimeScale(f"{a.text()} ({c.name}) over {duration:.4g} s",
                                            duration))
        return scales

    def _pump_data(self, pump: str) -> dict:
        """The rated point, efficiency, speed, inertia and run-down rate k [1/s] of pump
        ``pump`` as the assembly derives them, and which of them are estimates
        (``assumed``, ``assumed_curve``: the entries for ``Results.stats["assumed"]``)."""
        net, state = self.net, self._state()
        row = net.pumps.loc[pump]
        given = net.options.get("pumps", {}).get(pump, {})
        q = float(state.flow[pump])
        head_gain = float(state.head[row["end"]] - state.head[row["start"]])
        q_r, h_r = pump_law.rated_point(row["curve"], q, head_gain)
        global_eff = (net.wn.options.energy.global_efficiency or 75.0) / 100.0
        eff = row["efficiency"] if row["efficiency"] > 0 else global_eff
        rpm = float(row["rated_speed_rpm"])
        inertia = row["inertia"] if row["inertia"] > 0 else \
            pump_law.estimated_inertia(q_r, h_r, eff, rpm)
        k = pump_law.speed_decay_rate(q_r, h_r, eff, rpm, inertia)
        where = f"[pumps.{pump}] in the network's sidecar"
        run_down, curve = [], []
        if not row["inertia"] > 0:
            power = RHO_WATER * G * q_r * h_r / eff / 1000.0
            run_down.append(dict(
                element=pump, quantity="inertia", value=float(inertia), unit="kg·m²",
                basis=f"Thorley's fit of pump + motor WR² to the shaft power (≈{power:.3g} "
                      f"kW) and speed; give inertia_kg_m2 in {where}"))
        if "rated_speed_rpm" not in given:
            run_down.append(dict(
                element=pump, quantity="rated speed", value=rpm, unit="rpm",
                basis=f"hydronet's default (a 4-pole motor on 50 Hz); give rated_speed_rpm "
                      f"in {where}"))
        if not row["efficiency"] > 0:
            run_down.append(dict(
                element=pump, quantity="efficiency", value=float(eff), unit="",
                basis=f"EPANET's global pump efficiency ([ENERGY], 75 % when not given); "
                      f"give efficiency in {where}"))
        if not row["curve"]:
            curve.append(dict(
                element=pump, quantity="rated point", value=f"Q = {q_r:.4g} m³/s, "
                f"H = {h_r:.4g} m", unit="", basis="the steady operating point (the pump "
                "has no head curve); give it a head curve"))
        if len(row["curve"]) <= 1:
            curve.append(dict(
                element=pump, quantity="head curve", value="shut-off 4/3 H_R, no head at "
                "2 Q_R", unit="", basis="EPANET's one-point curve shape"))
        if "suter_theta_deg" not in given:
            curve.append(dict(
                element=pump, quantity="four-quadrant characteristic",
                value=f"homologous quadratic model, shut-off torque "
                      f"{pump_law.DEFAULT_SHUTOFF_TORQUE:g} of rated", unit="",
                basis=f"fitted to the EPANET head curve (hydronet.elements.pump); give "
                      f"suter_theta_deg, suter_wh, suter_wb in {where}"))
        return dict(q_r=q_r, h_r=h_r, efficiency=eff, rpm=rpm, inertia=inertia, k=k,
                    assumed=run_down, assumed_curve=curve)

    def _assumptions(self, model: Model) -> list[dict]:
        """The estimated inputs that enter this run (``Results.stats["assumed"]``): the
        run-down data and characteristic of tripped pumps, the characteristic of re-speeded
        ones, the friction factor of pipes without usable steady flow. Estimates that
        cannot change the run (the inertia of a pump that keeps its speed) are left out."""
        assumed = []
        acting = {a.target: a for c in self._sure_controls() for a in c.actions
                  if a.kind in control_law.PUMP_ACTIONS}
        roles: dict[str, set[str]] = {}
        for e in self._events:
            for pump, role in e.pumps().items():
                roles.setdefault(pump, set()).add(role)
        for pump in sorted(set(roles) | set(acting)):
            data = self._pump_data(pump)
            if "trip" in roles.get(pump, ()) or pump in acting:
                assumed += data["assumed"]
            assumed += data["assumed_curve"]
        if self.friction != "none":
            for pid, f in model.reference_friction.items():
                assumed.append(dict(
                    element=pid, quantity="friction factor", value=float(f), unit="",
                    basis=f"no usable steady flow: the Darcy factor at "
                          f"{pipe_law.REFERENCE_VELOCITY:g} m/s from the pipe's roughness "
                          f"(hydronet.elements.pipe.reference_friction_factor)"))
        return assumed

    def _check_memory(self) -> None:
        """InputError when the run needs more than MEMORY_SHARE of the available memory."""
        available = _available_memory()
        if available is None:
            return
        need = self.memory_estimate()
        limit = MEMORY_SHARE * available
        if need["total"] <= limit:
            return
        if need["state"] > limit:
            raise InputError(
                f"{self.net.name}: the grid alone ({self.grid.n_points:,} points at dt = "
                f"{self.dt:.4g} s) needs about {need['state'] / 1e9:.3g} GB, more than "
                f"{MEMORY_SHARE:.0%} of the {available / 1e9:.3g} GB available: use a "
                f"larger dt")
        every = math.ceil(need["recording"] / (limit - need["state"]))
        raise InputError(
            f"{self.net.name}: this run needs about {need['total'] / 1e9:.3g} GB (recording "
            f"{need['rows']:,} rows × {need['columns']:,} columns × 8 bytes, with the result "
            f"tables {need['recording'] / 1e9:.3g} GB; grid {need['state'] / 1e9:.3g} GB), "
            f"more than {MEMORY_SHARE:.0%} of the {available / 1e9:.3g} GB available: record "
            f"fewer elements (sim.record(nodes=[...], links=[...]); envelopes still cover "
            f"all), record every n-th step (Transient(..., record_every={max(every, 2)}) or "
            f"more), shorten the run or use a larger dt")

    def _require_link(self, link: str, kind: str, what: str) -> str:
        actual = self.net.link_kind(link)
        if actual != kind:
            raise InputError(f"{what}({link!r}): {link!r} is a {actual}, expected a {kind}")
        return self.net.link_id(link)

    def _require_node(self, node: str, what: str, kinds: tuple[str, ...]) -> str:
        point = pipe_points.parse_point(node, self.net.pipes) \
            if node not in self.net.nodes.index else None
        if point is not None:  # a virtual junction inside a pipe (network.pipe_points)
            if "junction" not in kinds:
                raise InputError(f"{what}({node!r}): a point inside a pipe is a junction, "
                                 f"expected a {' or '.join(kinds)}")
            return pipe_points.point_name(*point)
        node = self.net.require_node(node)
        actual = self.net.nodes.at[node, "type"]
        if actual not in kinds:
            raise InputError(f"{what}({node!r}): {node!r} is a {actual}, expected a "
                             f"{' or '.join(kinds)}")
        return node

    def _schedules(self, model: Model) -> Schedules:
        """The schedule tables of the run's events, their indices set in the model's tables
        (each event's ``apply`` through one :class:`ScheduleWriter`).

        Every table holds the input's steady value until its first time. Raises
        InputError if the valve movements cut a fixed demand off from every supply
        (``assemble.check_supply``)."""
        writer = ScheduleWriter(self, model)
        for event in self._events:
            event.apply(writer)
        tables = writer.finish()
        storing = np.isin(model.surge.kind, list(registry.STORING))
        check_supply(model, writer.openings, writer.fixed_demands,
                     model.surge.node[storing], self.net.name)
        return tables

    def watched_limits(self) -> tuple[dict, dict]:
        """The limits [SI] the run tallies its interior points against: (network-wide
        {check: value}, pipe id -> {check: value}); :meth:`watch_limits`, by default the
        sidecar's ``[limits]`` and vapour."""
        if self._watched is None:
            overall, _, pipes = resolve_limits(self.net, "SI", {}, None, None, None)
            return overall, pipes
        return self._watched

    def _watch_state(self, model: Model) -> engine_state.Watch:
        """The engine's tally of the points against the watched limits
        (:meth:`watch_limits`, by default the sidecar's ``[limits]`` and vapour)."""
        overall, pipes = self.watched_limits()
        ids = list(model.pipe_ids)
        if not ids:
            return engine_state.no_watch()
        off = model.pipes.off
        pipe_of, along, _, elevation = point_geometry(self.net, ids, off)
        last = np.diff(off)[pipe_of] - 1
        interior = (along > 0) & (along < last)
        temperature = DEFAULT_TEMPERATURE if self.temperature is None else self.temperature
        heads = watched_limit_heads(np.asarray(ids, dtype=object)[pipe_of], interior,
                                    elevation, overall, pipes, vapour_head(temperature))
        n = int(off[-1])
        every = self._watch_every or self.record_every * math.ceil(WATCH_STEPS /
                                                                   self.record_every)
        return engine_state.watch(heads, model.points.H[:n], every,
                                  int(round(self.duration / self.dt)))

    def _recording(self, model: Model, n_steps: int) -> Recording:
        net = self.net
        nodes = list(net.nodes.index) if self._record_nodes is None else self._record_nodes
        links = net.links if self._record_links is None else self._record_links
        pipes = [lid for lid in links if lid in model.pipe_index]
        devs = [lid for lid in links if lid in model.device_index]
        devs += [model.device_ids[model.lumped_sections[lid][-1]] for lid in devs
                 if len(model.lumped_sections.get(lid, ())) > 1]  # flow at their end
        dropped = set(model.dropped_pipes)
        closed = [lid for lid in links if lid in dropped]
        rows = n_steps // self.record_every + 1
        node_idx = np.array([model.node_index[n] for n in nodes], np.int64)
        pipe_idx = np.array([model.pipe_index[p] for p in pipes], np.int64)
        dev_idx = np.array([model.device_index[d] for d in devs], np.int64)
        n_pilot_quantities = model.pilots.z.shape[1] + model.pilots.side.shape[1]
        try:
            rec = engine_state.Recorder(
                every=int(self.record_every), nodes=node_idx, pipes=pipe_idx, devs=dev_idx,
                H=np.zeros((rows, len(nodes))), out=np.zeros((rows, len(nodes))),
                Qs=np.zeros((rows, len(pipes))), Qe=np.zeros((rows, len(pipes))),
                Qd=np.zeros((rows, len(devs))), A=np.zeros((rows, len(devs))),
                pilot=np.zeros((rows, len(model.pilot_ids), n_pilot_quantities)),
                cav=np.zeros((rows if self.cavitation else 1, len(nodes))),
                sd=np.zeros((rows, len(self._surge), 3)))
        except MemoryError:
            columns = 2 * (len(nodes) + len(pipes) + len(devs))
            raise InputError(f"{net.name}: cannot allocate the recording ({rows:,} rows × "
                             f"{columns:,} columns × 8 bytes = {rows * columns * 8 / 1e9:.3g} "
                             f"GB): record fewer elements (sim.record(nodes=..., "
                             f"links=...)), record every n-th step (record_every=n) or "
                             f"shorten the run") from None
        rec.H[0] = model.nodes.H[node_idx]
        rec.out[0] = model.nodes.out[node_idx]
        off = model.pipes.off
        rec.Qs[0] = model.points.Q[off[pipe_idx]]
        rec.Qe[0] = model.points.Q[off[pipe_idx + 1] - 1]
        rec.Qd[0] = model.devices.Q[dev_idx]
        rec.A[0] = model.devices.alpha[dev_idx]
        if self.cavitation:
            rec.cav[0] = model.models.nv[node_idx, K.NV_VOL]
        surge = model.surge
        for m in range(len(self._surge)):
            rec.sd[0, m, :] = surge_record(surge.kind[m], surge.par[m], surge.st[m])
        n_state = model.pilots.z.shape[1]
        for j, did in enumerate(model.pilot_ids):
            if did in devs:
                rec.Qd[0, devs.index(did)] += model.pilots.side[j, 0]
            rec.pilot[0, j, :n_state] = model.pilots.z[j]
            rec.pilot[0, j, n_state:] = model.pilots.side[j]
        return Recording(recorder=rec, rows=rows, node_ids=nodes, pipe_ids=pipes,
                         dev_ids=devs, closed_ids=closed,
                         surge_nodes=[n for n, _, _ in self._surge],
                         surge_kinds=[k for _, k, _ in self._surge])

    def _failure(self, model: Model, err: np.ndarray) -> SimulationError:
        code, step, idx = (int(v) for v in err)
        t = (step + 1) * self.dt
        if code == K.BAD_HEAD:
            node = model.node_ids[idx]
            return SimulationError(f"{self.net.name}: the run went unstable at t = {t:.6g} s: "
                                   f"head at node {node!r} is not finite or beyond "
                                   f"{K.HEAD_LIMIT:.0e} m", time=t, element=node)
        cl = model.clusters
        devs = [model.device_links[d] for d in cl.devs[cl.doff[idx]:cl.doff[idx + 1]]]
        nodes = [model.node_ids[n] for n in cl.nodes[cl.noff[idx]:cl.noff[idx + 1]]]
        hint = {"dvcm": "; with cavitation='dvcm' try cavitation='dgcm' (its free gas keeps "
                        "the cluster's heads continuous), or no cavity model to see whether "
                        "the cavities cause it",
                "dgcm": f"; with cavitation='dgcm' try a larger gas_fraction (now "
                        f"{self.gas_fraction:g}) or cavitation='dvcm'"}.get(self.cavitation, "")
        return SimulationError(f"{self.net.name}: no convergence at t = {t:.6g} s in the "
                               f"devices {', '.join(map(repr, devs))} (nodes "
                               f"{', '.join(map(repr, nodes))}){hint}", time=t,
                               element=devs[0] if devs else None)


SHORT_PIPES = ("lump", "adjust")  # Transient(short_pipes=...): the treatments of short pipes


def _largest_cluster(model: Model) -> dict:
    """The largest device cluster: its nodes, devices and unknowns (``Clusters.size``),
    and the unknowns of the linear system its Newton solves per iteration (``solved``: the
    lumped pipes' inner flows and heads eliminated along each chain, speeds only for
    pumps and turbines); ``largest_solved`` that system's largest size over the clusters
    (``Clusters.solved``)."""
    cl = model.clusters
    nodes, devs = np.diff(cl.noff), np.diff(cl.doff)
    if not len(nodes):
        return dict(nodes=0, devices=0, unknowns=0, solved=0, largest_solved=0)
    k = int(np.argmax(nodes + 2 * devs))
    solved = int(solved_sizes(cl.noff, cl.doff, cl.devs, cl.coff, cl.chain,
                              model.devices.type)[k])
    return dict(nodes=int(nodes[k]), devices=int(devs[k]), unknowns=int(nodes[k] + 2 * devs[k]),
                solved=solved, largest_solved=int(cl.solved))


_COARSE_FIX = ("use a smaller dt, omit dt for the automatic choice, or pass "
               "allow_coarse=True (CLI --allow-coarse) to run this grid anyway")


def _control_text(c: control_law.Control) -> str:
    """``stats['controls']``'s line of an armed control: where, its name, its condition
    (once: a :meth:`Transient.when` trigger's default name is its condition) and its
    actions."""
    condition = f"when {c.condition()}"
    head = c.name if c.name == condition else f"{c.name}: {condition}"
    return f"{c.source}: {head}: {', '.join(a.text() for a in c.actions)}"


def _at_start(net: Network, state: SteadyState | None, start_at
              ) -> tuple[Network, SteadyState | None, float]:
    """The network, steady state and start time [s] of the EPANET run a transient starts
    from: with ``start_at``, the extended-period state at that time (solved here, or the
    given ``state`` when it is of that time) and the network frozen there; without it,
    ``net`` and ``state`` as given (a given state of a later time brings its own)."""
    if start_at is None:
        if state is not None and state.time > 0.0:
            return state.network or net, state, state.time
        return net, state, 0.0
    time = parse_time(start_at, "start_at")
    if state is None:
        state = steady(net, at=time) if time > 0.0 else None
    elif state.time != time:
        raise InputError(f"start_at = {start_at!r} ({time:g} s), but the given steady_state "
                         f"is of t = {state.time:g} s; give hydronet.steady(net, "
                         f"at={start_at!r}) or leave steady_state out")
    if state is not None and state.network is not None:
        net = state.network
    return net, state, time


def _assumption_summary(name: str, assumed: list[dict]) -> str:
    """One sentence on the estimated inputs of a run."""
    def value(a):
        v = a["value"]
        return f"{v:.4g} {a['unit']}".strip() if isinstance(v, float) else str(v)

    friction = [a for a in assumed if a["quantity"] == "friction factor"]
    parts = [f"{a['element']!r} {a['quantity']} {value(a)}" for a in assumed
             if a["quantity"] != "friction factor"]
    if friction:
        pipes = "1 pipe" if len(friction) == 1 else f"{len(friction)} pipes"
        parts.append(f"the friction factor of {pipes} without steady flow "
                     f"(e.g. {friction[0]['element']!r} f = {friction[0]['value']:.3g})")
    return (f"{name}: {len(assumed)} inputs of this run are estimates, not data (each with "
            f"its basis in Results.stats['assumed']): {'; '.join(parts)}")


def _available_memory() -> int | None:
    """Memory [bytes] available to a new allocation (psutil, /proc/meminfo or sysconf;
    None when none tells)."""
    try:
        # deferred: optional import (psutil, may be absent: then /proc/meminfo)
        import psutil

        return int(psutil.virtual_memory().available)
    except ImportError:
        pass
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _progress_bar(total: int, enabled: bool, name: str):
    # deferred: heavy optional import (tqdm; only with a progress bar)
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, desc=f"{name}", unit="step",
                leave=False, mininterval=0.5)



def _event_method(cls: type[Event]):
    """A Transient method for a registered event without a hand-written one: its
    arguments are the event class's fields, its docstring the class's."""
    def method(self, *args, **kwargs) -> Transient:
        return self.add_event(cls(*args, **kwargs))

    fields = [inspect.Parameter(f.name, inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                default=inspect.Parameter.empty
                                if f.default is dataclasses.MISSING else f.default)
              for f in dataclasses.fields(cls) if f.init]
    method.__signature__ = inspect.Signature(
        [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD), *fields])
    method.__name__ = method.__qualname__ = cls.KIND.name
    method.__doc__ = cls.__doc__
    return method


for _name, _cls in CLASSES.items():  # every registered event is a Transient method
    if not hasattr(Transient, _name):
        setattr(Transient, _name, _event_method(_cls))
