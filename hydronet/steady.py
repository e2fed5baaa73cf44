"""Initial state: EPANET's steady snapshot (through wntr) at t = 0, or its extended-period
solution at a later time of the run (``steady(net, at="07:00")``).

The transient starts from this state exactly; see ``transient.assemble`` for how each
element's coefficients are derived from it so that, with no event, heads stay flat.
"""

from __future__ import annotations

import contextlib
import copy
import math
import os
import re
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hydronet.elements import pilot_valve as pv
from hydronet.elements.valve_family import PILOT_MODELS
from hydronet.errors import InputError, ModelError
from hydronet.network.at_time import as_series, clock, network_at, parse_time
from hydronet.network.inp_check import locate, sections_of
from hydronet.network.model import Network
from hydronet.network.pipe_points import with_blockage_losses
from hydronet.units import G


@dataclass
class SteadyState:
    """EPANET's hydraulic snapshot at t = 0 (or at ``time``), in SI.

    Attributes
    ----------
    head : Series   node head [m], indexed by node id
    flow : Series   link flow [m³/s] (positive start -> end), indexed by link id
    demand : Series node demand actually met [m³/s] (reservoirs/tanks: their net outflow)
    status : Series link status at t = 0 (0 closed, 1 open, 2 active), indexed by link id
    time : float    the time of the EPANET run [s] the state is taken at (0: the snapshot)
    network : Network | None
                    at a time > 0, the network frozen at that time (its demands, reservoir
                    heads, tank levels, pump speeds and controlled links' statuses; see
                    :func:`hydronet.network.at_time.network_at`), which the transient runs
                    on; None at t = 0 (the network itself)

    Unpacks as ``head, flow = hydronet.steady(net)``.
    """

    head: pd.Series
    flow: pd.Series
    demand: pd.Series
    status: pd.Series
    pilots: dict = field(default_factory=dict)  # pilot valve id -> equilibrium state
    unbalanced: bool = False  # EPANET warned that its solution did not converge
    time: float = 0.0  # s of the EPANET run
    network: Network | None = None  # the network frozen at ``time`` (None at t = 0)

    def __iter__(self):
        yield self.head
        yield self.flow


def steady(net: Network, at: str | float | None = None) -> SteadyState:
    """EPANET's t = 0 snapshot of ``net``, with every pilot-operated valve at its own
    equilibrium; with ``at``, its extended-period solution at that time of the run.

    ``at``: "HH:MM", "HH:MM:SS" or whole seconds from the start of the EPANET run (see
    :func:`hydronet.network.at_time.parse_time`). The .inp's extended period runs to that
    time (its duration raised to it when shorter): demand patterns, reservoir head
    patterns, tank levels, pump speed patterns, [CONTROLS] and [RULES] act as in EPANET,
    and the state is EPANET's at that time. ``SteadyState.network`` is then the network
    frozen there (:func:`~hydronet.network.at_time.network_at`), the one
    ``Transient(..., start_at=...)`` runs on. With pilot valves, the extended period runs
    with them at their EPANET settings and their equilibrium is then found on the frozen
    network, its tank levels and demands those of the time.

    Blockages inside pipes (the sidecar's ``[blockages.<pipe>]``) count as extra minor
    loss ζ of their pipe (:func:`hydronet.network.pipe_points.with_blockage_losses`).

    Pilot valves (links carrying a ``pilot_fcv``/``pilot_prv`` card) are not held at their
    EPANET setting: EPANET sees each as a TCV whose loss coefficient makes it pass what the
    valve's own static equilibrium passes at the heads around it, and the two are solved
    together (``PILOT_TOLERANCE`` on the valve flow; see ``_with_pilots``; the first,
    slower method is kept as :func:`reference_pilots`). ``SteadyState.pilots`` holds each
    valve's equilibrium state for the transient.

    A state EPANET did not converge to, or one no water network can be in (a head that
    is not finite, a gauge pressure below ``MIN_PLAUSIBLE_PRESSURE``, a head above what
    the sources and pumps can give) is an InputError naming the worst node
    (:func:`check_plausible`).
    """
    net = with_blockage_losses(net)  # sidecar blockages: extra minor loss of their pipe
    time = 0.0 if at is None else parse_time(at, "at")
    pilots = {lid: c for lid, c in net.cards.items() if c.model in PILOT_MODELS}
    if time > 0.0:
        state, frozen = _extended_period(net, time)
        if pilots:
            state = _with_pilots(frozen, pilots)
        state.time, state.network = time, frozen
        check_plausible(frozen, state)
        return state
    state = _with_pilots(net, pilots) if pilots else _epanet(net.wn, net.name, net.source)
    check_plausible(net, state)
    return state


def _extended_period(net: Network, time: float) -> tuple[SteadyState, Network]:
    """EPANET's extended-period solution of ``net`` at ``time`` [s] (toolkit stepping,
    :meth:`EpanetSession.advance_to`) and the network frozen there."""
    # deferred: heavy optional import (wntr; only extended periods)
    from wntr.epanet.util import HydParam, to_si

    # deferred: CLI start-up (epanet_session: only extended periods and pilot valves)
    from hydronet.network.epanet_session import EpanetError, EpanetSession

    try:
        with EpanetSession(net.wn) as session:
            try:
                session.advance_to(int(time))
            except EpanetError as exc:
                if exc.code:
                    raise InputError(_failure(net.name, exc, exc.report, None)) from None
                raise InputError(f"{net.name}: EPANET stopped its extended-period run at "
                                 f"{clock(exc.time or 0)}, before {clock(time)} (hydraulically "
                                 f"unbalanced under [OPTIONS] Unbalanced STOP?)") from None
            snap = session.snapshot()
            settings = session.link_settings()
            states = session.link_states()
            units = session.flow_units
    except EpanetError as exc:  # the input refused when the session opened
        raise InputError(_failure(net.name, exc, exc.report, net.source)) from None
    nodes = pd.Index(snap.node_ids, dtype=str)
    links = pd.Index(snap.link_ids, dtype=str)
    state = SteadyState(head=pd.Series(snap.head, nodes, name="head"),
                        flow=pd.Series(snap.flow, links, name="flow"),
                        demand=pd.Series(snap.demand, nodes, name="demand"),
                        status=pd.Series(snap.status.astype(np.float32), links,
                                         name="status"),
                        unbalanced=session.unbalanced)

    def si_setting(valve_type: str, value: float) -> float:
        if valve_type in ("PRV", "PSV", "PBV"):
            return float(to_si(units, value, HydParam.Pressure))
        if valve_type == "FCV":
            return float(to_si(units, value, HydParam.Flow))
        return value

    frozen = network_at(net, time, state.head, as_series(links, states),
                        as_series(links, settings), si_setting)
    return state, frozen


PILOT_TOLERANCE = 1e-5  # relative mismatch of a pilot valve's flow and EPANET's
PILOT_ITERATIONS = 80
PILOT_ACCURACY = 1e-7  # EPANET's accuracy (relative flow change) while the valves are
# coupled: it resolves a pilot valve's flow to about 1e-7 of the network's; at 1e-8 EPANET
# stalls near 2e-7 on some networks (ky10) and spends all its trials on every solve
PILOT_TRIALS = 200
LOG_K_RESOLUTION = 1e-8
LOG_K_LIMITS = (math.log(1e-3), math.log(1e20))  # the stand-in TCV's loss coefficient range
# (1e20 shuts even a 25 m bore to micro-litres per second)
LOG_K_FIRST_STEP = 0.5  # largest change of ln K before the root is bracketed, growing
# twofold with each step taken in the same direction
WARM_SETTLE = 0.5  # s of settling march from the previous iteration's valve state
SHUT_FLOW = 1e-12  # m³/s: a valve passing no more than this at rest is shut
NETWORK_SLOPE_STEP = 1e-4  # smallest change of ln K from which the network's slopes are
# taken (below it EPANET's accuracy would swamp them)


@dataclass
class _Pilot:
    """One pilot valve in the coupled iteration: its parameters, ends, the stand-in TCV's
    ln K and EPANET index, the bracket on ln K and its latest equilibrium state."""

    lid: str
    card: object
    par: np.ndarray
    start: int = 0  # EPANET node indices of its ends
    end: int = 0
    z_start: float = 0.0  # elevations [m]
    z_end: float = 0.0
    area: float = 0.0  # bore [m²]
    link: int = 0  # EPANET link index of the stand-in
    log_k: float = 0.0
    bracket: dict = field(default_factory=dict)
    state: np.ndarray | None = None
    fast: bool = True  # warm Newton on the rest point (else the settling march)
    done: bool = False
    shut: bool = False  # the stand-in closed (the valve passes nothing)


def _with_pilots(net: Network, pilots: dict) -> SteadyState:
    """The network and its pilot valves at a common steady state.

    Each pilot valve stands in EPANET as a TCV of loss coefficient K. Unknown per valve:
    u = ln K. Residual: r(u) = (q_valve - q_epanet) / q_scale, the flow the valve's own
    rest point passes at EPANET's pressures around it minus the flow EPANET sends through
    the TCV. r rises with u (a more lossy stand-in lowers the outlet pressure and raises the
    drop, so the valve opens or passes more). Each valve's root is found by Newton steps
    (see :func:`_update`), kept inside the bracket on u once there is one, else by secant
    or growing steps and regula falsi (Illinois, :func:`_next_log_k`); a plain fixed point
    diverges for steep valves (a PRV passes whatever the demand needs). The first ln K is
    the one that passes EPANET's own flow at its own drop (the valves at their EPANET
    settings); a valve that passes nothing at rest while its stand-in sits at the largest
    loss has the stand-in closed.

    The network is solved in one open EPANET session (:class:`EpanetSession`), each solve
    starting from the previous one's flows; each valve's rest point is found by Newton
    from its previous one (:func:`pilot_valve.rest`), by the settling march
    (:func:`pilot_valve.equilibrium`) at the start, when Newton fails, and for a valve
    whose Newton rest point turns out unstable at the end (it then iterates on with the
    march, which finds the rest the valve really comes to)."""
    # deferred: CLI start-up (epanet_session: only extended periods and pilot valves)
    from hydronet.network.epanet_session import EpanetError, EpanetSession

    valves = []
    for lid, card in pilots.items():
        if lid not in net.valves.index:
            raise ModelError(f"{net.name}: pilot card {card.id!r} on {lid!r}: pilot valves "
                             f"go on EPANET valves (PRV, FCV, TCV ...), not on pipes")
        row = net.valves.loc[lid]
        valves.append(_Pilot(lid, card, pv.parameters(card.model, card.params),
                             z_start=float(net.nodes.at[row["start"], "elevation"]),
                             z_end=float(net.nodes.at[row["end"], "elevation"]),
                             area=math.pi * float(row["diameter"]) ** 2 / 4.0))
    wn = net.wn
    try:
        with EpanetSession(wn, accuracy=min(wn.options.hydraulic.accuracy, PILOT_ACCURACY),
                           trials=max(wn.options.hydraulic.trials, PILOT_TRIALS)) as session:
            try:
                for v in valves:
                    row = net.valves.loc[v.lid]
                    v.start = session.node_index(row["start"])
                    v.end = session.node_index(row["end"])
                session.solve()  # first pass: the valves at their EPANET settings
                for v in valves:  # start from the loss that passes EPANET's own flow
                    q_valve, dh = _valve_flow(net, pv, v, session)  # at its drop (or,
                    q_net = abs(session.flow(session.link_index(v.lid)))  # shut there,
                    q = q_net if q_net > 1e-9 else q_valve  # the valve's flow)
                    k0 = 2.0 * G * v.area**2 * max(dh, 1e-6) / max(q * q, 1e-30)
                    v.log_k = min(max(math.log(max(k0, 1e-300)), LOG_K_LIMITS[0]),
                                  LOG_K_LIMITS[1])
                    session.make_tcv(v.lid, math.exp(v.log_k))
                for v in valves:  # (each change of type renumbers the links after it)
                    v.link = session.link_index(v.lid)
                for _ in range(PILOT_ITERATIONS):
                    session.solve()
                    for v in valves:
                        _update(net, pv, v, session)
                    if all(v.done for v in valves):
                        unstable = [v for v in valves if v.fast and not pv.stable(
                            v.state, *_pressures(pv, v, session), v.par)]
                        if not unstable:
                            return _state(session, valves)
                        for v in unstable:  # iterate on with the march for these
                            v.fast, v.done = False, False
                            v.bracket = {}
            except EpanetError as exc:
                raise InputError(_failure(net.name, exc, exc.report, None)) from None
    except EpanetError as exc:  # the input refused when the session opened
        raise InputError(_failure(net.name, exc, exc.report, net.source)) from None
    raise ModelError(f"{net.name}: the pilot valves and the network found no common steady "
                     f"state in {PILOT_ITERATIONS} iterations")


def _pressures(pv, v: _Pilot, session) -> tuple[float, float]:
    """Gauge pressures [Pa] at the valve's inlet and outlet in the last solve."""
    return (pv.pressure_of(session.head(v.start), v.z_start, v.par),
            pv.pressure_of(session.head(v.end), v.z_end, v.par))


def _valve_flow(net: Network, pv, v: _Pilot, session) -> tuple[float, float]:
    """The flow [m³/s] valve v passes at its rest point at the last solve's pressures
    (v.state updated), and the head drop [m] across it."""
    p1, p2 = _pressures(pv, v, session)
    z = None
    if v.fast and v.state is not None:
        z = np.array(v.state, dtype=float)
        if not pv.rest(z, p1, p2, v.par):
            z = None
    if z is None:
        try:
            z = _equilibrium(pv, p1, p2, v.par, v.state)
        except (ValueError, ZeroDivisionError) as exc:  # no equilibrium found there
            raise ModelError(f"{net.name}: pilot valve {v.lid!r} ({v.card.id}) at inlet "
                             f"{p1 / 1e6:.3f} MPa, outlet {p2 / 1e6:.3f} MPa: {exc}"
                             ) from None
    v.state = z
    return pv.passed_flow(z, p1, p2, v.par), session.head(v.start) - session.head(v.end)


def _update(net: Network, pv, v: _Pilot, session) -> None:
    """One iteration of valve v: its residual at the last solve and the next ln K of its
    stand-in (v.done when the residual is within PILOT_TOLERANCE, its bracket is pinned,
    or ln K sits at a limit and the residual pushes past it).

    The step is Newton's on r(u): dr/du = (dq/dp1·dp1/du + dq/dp2·dp2/du - dq_net/du) /
    q_scale, with the valve's slopes dq/dp at its rest point (:func:`pilot_valve.
    rest_flow_slopes`: the steep part, a PRV's flow against its outlet pressure) and the
    network's from the last two solves (a secant: smooth), at first those of a network
    that holds the flow (dp2/du = -ρg·Δh, the rest 0). Newton steps leaving the bracket
    on u, or going the wrong way before it, give way to :func:`_next_log_k`'s."""
    q_valve, dh = _valve_flow(net, pv, v, session)
    if v.shut:  # the stand-in closed: done while the valve stays shut at these heads
        v.done = q_valve <= SHUT_FLOW
        if not v.done:  # it opens: back to the stand-in at its largest loss
            v.shut = False
            session.set_setting(v.link, math.exp(v.log_k))
        return
    q_net = session.flow(v.link)
    p1, p2 = _pressures(pv, v, session)
    scale = max(abs(q_net), abs(q_valve), 1e-9)
    r = (q_valve - q_net) / scale
    if abs(r) <= PILOT_TOLERANCE or _pinned(v.bracket):
        v.done = True
        return
    if v.log_k >= LOG_K_LIMITS[1] and r < 0.0 and q_valve <= SHUT_FLOW:
        # shut: the valve passes nothing, the stand-in at its largest loss still leaks
        # what EPANET's accuracy leaves (ill-conditioned); close it instead
        v.shut = True
        session.close_link(v.link)
        return
    slopes = v.bracket.get("network", (0.0, -v.par[pv.RHO] * G * dh, 0.0))
    last = v.bracket.get("point")
    if last is not None and abs(v.log_k - last[0]) > NETWORK_SLOPE_STEP:
        du = v.log_k - last[0]
        slopes = ((p1 - last[1]) / du, (p2 - last[2]) / du, (q_net - last[3]) / du)
    v.bracket["network"] = slopes
    v.bracket["point"] = (v.log_k, p1, p2, q_net)
    a1, a2 = pv.rest_flow_slopes(v.state, p1, p2, v.par)
    slope = (a1 * slopes[0] + a2 * slopes[1] - slopes[2]) / scale
    guess = math.log(2.0 * G * v.area**2 * max(dh, 1e-12) / q_valve**2) \
        if q_valve > 1e-30 and dh > 0.0 else v.log_k + (1.0 if r < 0 else -1.0)
    step = _next_log_k(v.bracket, v.log_k, r, guess)
    if slope > 0.0:
        newton = v.log_k - r / slope
        low, high = v.bracket.get("low"), v.bracket.get("high")
        if low is not None and high is not None:
            if min(low[0], high[0]) < newton < max(low[0], high[0]):
                step = newton
        elif abs(newton - v.log_k) <= v.bracket["limit"]:
            step = newton
    step = min(max(step, LOG_K_LIMITS[0]), LOG_K_LIMITS[1])
    v.done = step == v.log_k  # at a limit and pushing past it: the valve is shut (or
    v.log_k = step            # wide open) there
    session.set_setting(v.link, math.exp(v.log_k))


def _state(session, valves: list[_Pilot]) -> SteadyState:
    """The session's last solve as a SteadyState, with the valves' rest points."""
    snap = session.snapshot()
    nodes = pd.Index(snap.node_ids, dtype=str)
    links = pd.Index(snap.link_ids, dtype=str)
    return SteadyState(head=pd.Series(snap.head, nodes, name="head"),
                       flow=pd.Series(snap.flow, links, name="flow"),
                       demand=pd.Series(snap.demand, nodes, name="demand"),
                       status=pd.Series(snap.status.astype(np.float32), links,
                                        name="status"),
                       pilots={v.lid: v.state for v in valves},
                       unbalanced=session.unbalanced)


def _equilibrium(pv, p1: float, p2: float, par, warm):
    """The valve's equilibrium at (p1, p2) [Pa]: from the previous iteration's state with a
    short settling march (WARM_SETTLE), from scratch when there is none or when the short
    march does not come to rest."""
    if warm is not None:
        try:
            return pv.equilibrium(p1, p2, par, warm, settle=WARM_SETTLE)
        except ValueError:
            pass
    return pv.equilibrium(p1, p2, par, warm)


def _pinned(bracket: dict) -> bool:
    """True once a valve's bracket on ln K is narrower than LOG_K_RESOLUTION: EPANET's
    heads cannot resolve the residual further; the flow mismatch left is of the order of
    the heads' accuracy times the valve's slope."""
    low, high = bracket.get("low"), bracket.get("high")
    return low is not None and high is not None and abs(high[0] - low[0]) < LOG_K_RESOLUTION


def _next_log_k(bracket: dict, u: float, r: float, guess: float) -> float:
    """The next ln K of one pilot valve's stand-in from the residual r at u (see
    ``_with_pilots``). Until the root is bracketed: the secant through the last two points
    when it slopes the right way (r rises with u), else a step towards ``guess`` (the ln K
    that would pass the valve's flow at the present drop), each at most LOG_K_FIRST_STEP,
    doubling while the steps keep one direction; then regula falsi with the Illinois
    modification (halve the weight of an end point kept twice)."""
    side, other = ("low", "high") if r < 0 else ("high", "low")
    if bracket.get("last") == side and bracket.get(other) is not None:
        u_o, r_o = bracket[other]
        bracket[other] = (u_o, 0.5 * r_o)
    previous = bracket.get(side)
    bracket[side] = (u, r)
    bracket["last"] = side
    if bracket.get("low") is not None and bracket.get("high") is not None:
        (u0, r0), (u1, r1) = bracket["low"], bracket["high"]
        return u0 - r0 * (u1 - u0) / (r1 - r0)
    direction = 1.0 if r < 0 else -1.0
    limit = bracket.get("limit", LOG_K_FIRST_STEP / 2.0) * 2.0
    bracket["limit"] = limit
    step = guess - u
    if previous is not None and (r - previous[1]) * (u - previous[0]) > 0.0:
        step = -r * (u - previous[0]) / (r - previous[1])  # the secant
    elif previous is not None or abs(r) > 0.5:  # flat (a valve shut or wide open on
        step = direction * limit                # both): the growing step
    if step * direction <= 0.0:
        step = direction * limit
    return u + direction * min(abs(step), limit)


def reference_pilots(net: Network) -> SteadyState:
    """The coupled pilot-valve steady state by the first method hydronet had, kept as the
    reference the fast one (:func:`steady`) is tested and timed against: every iteration
    writes and runs the whole network in EPANET (through wntr's simulator, at accuracy
    1e-8), the valves' rest points come from the settling march, and each valve's ln K
    steps by doubling until bracketed, then regula falsi. Seconds on a district network."""
    pilots = {lid: c for lid, c in net.cards.items() if c.model in PILOT_MODELS}
    wn = copy.deepcopy(net.wn)
    wn.options.hydraulic.accuracy = min(wn.options.hydraulic.accuracy, 1e-8)
    wn.options.hydraulic.trials = max(wn.options.hydraulic.trials, 200)
    states: dict = {}
    params = {lid: pv.parameters(card.model, card.params) for lid, card in pilots.items()}
    state = _epanet(wn, net.name)  # first pass: the valves at their EPANET settings
    for lid, card in pilots.items():
        if lid not in net.valves.index:
            raise ModelError(f"{net.name}: pilot card {card.id!r} on {lid!r}: pilot valves "
                             f"go on EPANET valves (PRV, FCV, TCV ...), not on pipes")
        v = wn.get_link(lid)
        start, end, diameter = v.start_node_name, v.end_node_name, v.diameter
        wn.remove_link(lid)
        wn.add_valve(lid, start, end, diameter, "TCV", 0.0, 1.0)
    # Unknown per valve: u = ln K of the TCV that stands in for it in EPANET. Residual:
    # r(u) = (q_valve - q_epanet) / q_scale, the flow the valve's own equilibrium passes at
    # EPANET's pressures minus the flow EPANET sends through the TCV. r rises with u (a
    # more lossy stand-in lowers the outlet pressure and raises the drop, so the valve
    # opens or passes more), so each valve's root is bracketed by stepping u and then found
    # by regula falsi (Illinois); a plain fixed point diverges for steep valves (a PRV
    # passes whatever the demand needs).
    brackets: dict[str, dict] = {lid: {} for lid in pilots}  # (u, r) with r < 0 / r > 0
    log_k = {}
    for iteration in range(PILOT_ITERATIONS):
        if iteration:
            state = _epanet(wn, net.name)
        converged = True
        for lid, card in pilots.items():
            par = params[lid]
            row = net.valves.loc[lid]
            p1 = pv.pressure_of(state.head[row["start"]],
                                net.nodes.at[row["start"], "elevation"], par)
            p2 = pv.pressure_of(state.head[row["end"]], net.nodes.at[row["end"], "elevation"],
                                par)
            try:
                z = _equilibrium(pv, p1, p2, par, states.get(lid))
            except (ValueError, ZeroDivisionError) as exc:  # no equilibrium found there
                raise ModelError(f"{net.name}: pilot valve {lid!r} ({card.id}) at inlet "
                                 f"{p1 / 1e6:.3f} MPa, outlet {p2 / 1e6:.3f} MPa: {exc}"
                                 ) from None
            q1, _ = pv.main_flow(z[pv.X], p1, p2, par)
            q_feed, _ = pv.side_flows(z, p1, p2, par)
            q_valve = q1 + q_feed
            states[lid] = z
            if not iteration:  # start from the loss the valve implies at EPANET's heads
                area = math.pi * row["diameter"] ** 2 / 4.0
                dh = max(state.head[row["start"]] - state.head[row["end"]], 1e-6)
                k0 = 2.0 * G * area**2 * dh / max(q_valve * q_valve, 1e-30)
                log_k[lid] = math.log(min(max(k0, 1e-2), 1e9))
                converged = False
            else:
                q_net = float(state.flow[lid])
                r = (q_valve - q_net) / max(abs(q_net), abs(q_valve), 1e-9)
                if abs(r) > PILOT_TOLERANCE and not _pinned(brackets[lid]):
                    step = _reference_next_log_k(brackets[lid], log_k[lid], r)
                    step = min(max(step, LOG_K_LIMITS[0]), LOG_K_LIMITS[1])
                    if step != log_k[lid]:  # else: at a limit and pushing past it, the
                        converged = False   # valve is shut (or wide open) there
                        log_k[lid] = step
            wn.get_link(lid).initial_setting = math.exp(log_k[lid])
        if converged:
            state.pilots = states
            check_plausible(net, state)
            return state
    raise ModelError(f"{net.name}: the pilot valves and the network found no common steady "
                     f"state in {PILOT_ITERATIONS} iterations")



def _reference_next_log_k(bracket: dict, u: float, r: float) -> float:
    """The next ln K of :func:`reference_pilots` from the residual r at u: steps towards
    the root that double (1, 2, 4 ...) until it is bracketed, then regula falsi with the
    Illinois modification (halve the weight of an end point kept twice)."""
    side, other = ("low", "high") if r < 0 else ("high", "low")
    if bracket.get("last") == side and bracket.get(other) is not None:
        u_o, r_o = bracket[other]
        bracket[other] = (u_o, 0.5 * r_o)
    bracket[side] = (u, r)
    bracket["last"] = side
    if bracket.get("low") is None or bracket.get("high") is None:
        bracket["step"] = 2.0 * bracket.get("step", 0.5)
        return u - bracket["step"] if bracket.get("low") is None else u + bracket["step"]
    (u0, r0), (u1, r1) = bracket["low"], bracket["high"]
    return u0 - r0 * (u1 - u0) / (r1 - r0)


def _epanet(wn, name: str, source: Path | None = None) -> SteadyState:
    """One EPANET snapshot of a wntr model. EPANET's files go to a temporary folder; its
    own scratch files (``enXXXXXX``, which it makes in the current folder) are removed
    even when it fails. A failure is an InputError naming what EPANET's report names
    (the ill-conditioned node, the input line it refused, found in ``source``)."""
    # deferred: heavy import (wntr, about 1.6 s): import hydronet and hydronet --help skip it
    import wntr

    saved = (wn.options.time.duration, wn.options.time.report_timestep)
    wn.options.time.duration = 0
    try:
        with tempfile.TemporaryDirectory(prefix="hydronet-steady-") as tmp:
            prefix = os.path.join(tmp, "steady")
            sim = wntr.sim.EpanetSimulator(wn)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # wntr's; reported below instead
                    results = sim.run_sim(file_prefix=prefix)
            except Exception as exc:
                _close(sim)  # deletes EPANET's scratch files in the current folder
                raise InputError(_failure(name, exc, prefix + ".rpt", source)) from exc
            notes = list(getattr(getattr(sim, "enData", None), "errcodelist", []) or [])
    finally:
        wn.options.time.duration, wn.options.time.report_timestep = saved
    if results.node["head"].shape[0] == 0:
        raise InputError(f"{name}: EPANET returned no steady state (it stopped at t = 0)"
                         + (f": {notes[0]}" if notes else ""))
    head = results.node["head"].iloc[0].astype(float)
    demand = results.node["demand"].iloc[0].astype(float)
    flow = results.link["flowrate"].iloc[0].astype(float)
    status = results.link["status"].iloc[0]
    for s in (head, demand, flow, status):
        s.index = s.index.astype(str)
    head.name, flow.name, demand.name, status.name = "head", "flow", "demand", "status"
    return SteadyState(head=head, flow=flow, demand=demand, status=status,
                       unbalanced=any("unbalanced" in str(n) for n in notes))


def _close(sim) -> None:
    """Close wntr's EPANET project after a failed run (EPANET then deletes its scratch
    files); a project that never opened needs nothing."""
    project = getattr(sim, "enData", None)
    if project is None:
        return
    with contextlib.suppress(Exception):  # closing after a failure is best effort
        project.ENclose()


def _failure(name: str, exc: Exception, report: str, source: Path | None) -> str:
    """The one-line message of a failed EPANET run, from its report where it says more."""
    message = str(exc).strip().splitlines()[0] if str(exc).strip() else repr(exc)
    message = message.replace(" %s", "").replace("(%s)", "").strip()
    try:
        text = Path(report).read_text(encoding="utf-8", errors="replace")
    except OSError:
        text = ""
    refused = re.search(r"Error (\d+): (.*? section):?\s*\n\s*(\S.*?)\s*\n", text)
    if refused and refused.group(1) != "200":
        what, line = refused.group(2), " ".join(refused.group(3).split())
        where = _input_line(source, what, line)
        return f"{where or name}: EPANET refused the input: {what}: {line!r}"
    m = re.search(r"(?i)ill-conditioned at node (\S+)", text) or \
        re.search(r"(?i)node (\S+) disconnected", text)
    return f"{name}: EPANET could not solve the steady state: {message}" + \
        (f" (at node {m.group(1)!r})" if m else "")


def _input_line(source: Path | None, what: str, line: str) -> str | None:
    """'file:line' of the .inp line EPANET names ('... in [SECTION] section:' + line)."""
    section = re.search(r"\[(\w+)\]", what)
    if source is None or section is None or not line.split():
        return None
    try:
        text = source.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    wanted = section.group(1).upper()
    first = line.split()[0].upper()
    for number, name, tokens in sections_of(text):
        if name in (wanted, wanted.rstrip("S")) and tokens[0].upper() == first:
            return f"{source}:{number}"
    return str(source)


MIN_PLAUSIBLE_PRESSURE = -100.0  # m of water (gauge): ten times a full vacuum. Water cannot
# hold a tension below about -10 m; EPANET's demand-driven solution goes there when the
# demands cannot be delivered, and far below it only for a disconnected or absurd input.
HEAD_MARGIN = 10.0  # m above the highest head the sources and pumps can give
PUMP_SHUTOFF_FACTOR = 1.5  # shut-off head / largest head-curve point, bound (EPANET: 4/3
# for a one-point curve)
MAX_GAUGE_PRESSURE = 1.0e4  # m: ~98 MPa, beyond any pipe, where no energy bound applies


def check_plausible(net: Network, state: SteadyState) -> None:
    """InputError naming the worst node when EPANET's steady state did not converge or
    is not physical: a head that is not finite, a gauge pressure below
    ``MIN_PLAUSIBLE_PRESSURE``, or a head above what the sources and pumps can give."""
    nodes = net.nodes
    head = state.head.reindex(nodes.index).astype(float)
    pressure = head - nodes["elevation"]
    free = nodes.index[nodes["type"] != "reservoir"]
    bad = list(free[~np.isfinite(head[free].to_numpy(dtype=float))])
    if bad:
        _implausible(net, bad[0], f"head {head[bad[0]]}", "EPANET gave no finite head "
                     "(disconnected from every source?)")
    if state.unbalanced:
        node, change = _still_moving(net, state)
        _implausible(net, node, f"its head still moved {change:.3g} m in EPANET's last trial; "
                     f"pressure {pressure[node]:.1f} m", "EPANET's steady state did not "
                     f"converge (hydraulically unbalanced after "
                     f"{net.wn.options.hydraulic.trials} trials); check the demands, links "
                     f"and statuses around it, or raise [OPTIONS] Trials")
    if not len(free):
        return
    low = pressure[free].idxmin()
    if pressure[low] < MIN_PLAUSIBLE_PRESSURE:
        _implausible(net, low, f"gauge pressure {pressure[low]:.4g} m", "EPANET's steady "
                     "state is not physical (water cannot hold a tension below about "
                     "-10 m): the demands cannot be delivered; check the demand units, "
                     "closed links and the supply heads")
    limit = _head_limit(net, head)
    high = head[free].idxmax()
    if head[high] > limit or pressure[high] > MAX_GAUGE_PRESSURE:
        _implausible(net, high, f"head {head[high]:.4g} m (gauge pressure "
                     f"{pressure[high]:.4g} m)", f"EPANET's steady state is not physical: "
                     f"above the {min(limit, MAX_GAUGE_PRESSURE):.4g} m the sources and pumps "
                     f"can give; check the inflows (negative demands) and pump curves")


def _head_limit(net: Network, head: pd.Series) -> float:
    """The highest head [m] the fixed heads and pumps can give a junction (inf when an
    inflow or a constant-power pump makes the energy unbounded)."""
    nodes = net.nodes
    if (nodes["base_demand"] < 0.0).any() or (net.pumps["pump_type"] == "POWER").any():
        return math.inf
    fixed = head[nodes.index[nodes["type"] != "junction"]]
    top = float(fixed.max()) if len(fixed) else float(nodes["elevation"].max())
    for _, pump in net.pumps.iterrows():
        highest = max((h for _, h in pump["curve"]), default=0.0)
        top += PUMP_SHUTOFF_FACTOR * highest * max(float(pump["speed"]), 1.0) ** 2
    return top + HEAD_MARGIN


def _still_moving(net: Network, state: SteadyState) -> tuple[str, float]:
    """The node whose head [m] changed most in EPANET's last trial of an unconverged
    solution (the state after one trial fewer, compared), with that change."""
    free = net.nodes.index[net.nodes["type"] != "reservoir"]
    wn = net.wn
    trials = wn.options.hydraulic.trials
    earlier = None
    if trials >= 2 and len(free):
        wn.options.hydraulic.trials = trials - 1
        try:
            earlier = _epanet(wn, net.name)
        except InputError:
            earlier = None
        finally:
            wn.options.hydraulic.trials = trials
    if earlier is None:  # no earlier trial: the most extreme pressure
        pressure = (state.head.reindex(free) - net.nodes.loc[free, "elevation"]).abs()
        worst = pressure.idxmax() if len(free) else net.nodes.index[0]
        return str(worst), math.nan
    change = (state.head.reindex(free) - earlier.head.reindex(free)).abs().fillna(math.inf)
    worst = change.idxmax()
    return str(worst), float(change[worst])


def _implausible(net: Network, node: str, what: str, why: str):
    raise InputError(f"{_node_line(net, node)} node {node!r} ({what}): {why}")


def _node_line(net: Network, node: str) -> str:
    """'file:line: [SECTION]' of a node of ``net`` (or the network's name)."""
    if net.source is None:
        return net.name
    try:
        index = locate(net.source.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        return str(net.source)
    for section in ("JUNCTIONS", "TANKS", "RESERVOIRS"):
        if (section, node) in index:
            return f"{net.source}:{index[(section, node)]}: [{section}]"
    return str(net.source)
