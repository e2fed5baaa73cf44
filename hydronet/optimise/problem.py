"""High-fidelity evaluation of a valve design at one location of a network.

One *evaluation* is one scenario simulated for one design at one location:
:func:`simulate` takes a plain-data spec (picklable, so it runs on any dask worker), loads
the network once per process, puts the study's card with the design's parameters on the
location's link (a copy of the network's cards; the shared network is never mutated) and
returns the figures of the valve's flow in t/h (converted here, at the edge):

* stable flow: steady scenarios take the coupled valve-network equilibrium
  (:func:`hydronet.steady`); transient ones the mean over the last ``tail_s`` of the run;
* peak flow and response time after the step (:func:`hydronet.transient.metrics.
  step_response`); a design whose flow is still outside the ±band around its stable value
  inside the tail window never settled: its response time is the run length after the step
  and ``settled`` is False;
* the largest and smallest gauge pressure head [m] of every node over the run;
* the gauge pressure head [m] (head - elevation) at the valve's outlet, its EPANET end
  node: its stable value (steady scenarios: the coupled equilibrium's; transient ones:
  step_response's, the mean over the last ``tail_s``), and for transient scenarios its
  largest value over the run and its response time and ``outlet_settled`` (the same
  settling definition as the flow's, :func:`settling`); with the link's EPANET setting
  ``setting_m`` [m] when the link is an EPANET PRV (else None).

A run that fails (``SimulationError``, or ``ModelError`` when no steady state exists)
raises; the executor retries and then reports it. :func:`aggregate` turns a design's
scenario records into the study's objectives and constraint values (each <= 0 when met).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import warnings

import numpy as np

import hydronet
from hydronet.errors import InputError
from hydronet.network.catalogue import Card, catalogue, set_to_setting
from hydronet.optimise.study import Study, load_network
from hydronet.transient.event_kinds import apply_event
from hydronet.transient.metrics import step_response
from hydronet.units import m3_per_s_to_t_per_h, mpa_to_head

SERIES_POINTS = 2000  # the valve flow of a transient run is kept at about this many points
#                      (enough not to alias a pilot valve's tens-of-hertz oscillations)
_CARDS: dict = {}  # per-process cache of base cards (see base_card)


def resolve_locations(study: Study, net=None) -> list[str]:
    """The link ids the study optimises, checked against the network."""
    net = net or load_network(str(study.network), study.wave_speed)
    where = f"{study.path}: key 'locations"
    kind, value = next(iter(study.locations.items()))
    if kind == "links":
        for link in value:
            if link not in net.valves.index:
                raise InputError(f"{where}.links': {link!r} is not a valve of {net.name}")
        return _check_prv(study, net, list(value))
    if kind == "valve_types":
        found = list(net.valves.index[net.valves["valve_type"].isin(value)])
        what = "valves of type " + "/".join(value)
    else:
        found = [lid for lid, card in net.cards.items() if card.id == value]
        what = f"links tagged {value!r}"
    if not found:
        raise InputError(f"{where}.{kind}': {net.name} has no {what}")
    return _check_prv(study, net, sorted(found))


def _check_prv(study: Study, net, links: list[str]) -> list[str]:
    """``links``, after checking that each is an EPANET PRV if the study measures the
    outlet pressure against the PRV's setting (``outlet_pressure_error_m``)."""
    if "outlet_pressure_error_m" in study.objectives:
        for link in links:
            kind = net.valves.at[link, "valve_type"] if link in net.valves.index else \
                net.link_kind(link)
            if kind != "PRV":
                raise InputError(f"{study.path}: key 'objectives.names': "
                                 f"outlet_pressure_error_m is measured against an EPANET PRV "
                                 f"setting, but location {link!r} of {net.name} is a {kind}")
    return links


def base_card(study: Study, location: str):
    """The card the study designs at ``location``: the network's own card there if it is
    the study's card (with its sidecar overrides), else the catalogue's, plus the study's
    ``card_overrides``. Read once per process and location."""
    key = (str(study.network), study.wave_speed, location, study.card,
           json.dumps(study.card_overrides, sort_keys=True))
    if key not in _CARDS:
        net = load_network(str(study.network), study.wave_speed)
        card = net.cards.get(location)
        card = card if card is not None and card.id == study.card else \
            catalogue()[study.card]
        _CARDS[key] = card.with_overrides(study.card_overrides,
                                          f"{study.path} [card_overrides]")
    return _CARDS[key]


def spec(study: Study, location: str, design: dict, scenario) -> dict:
    """The plain-data description of one evaluation; ``spec["key"]`` is its hash (of the
    network file's content, the card's parameters, the location, the design and the
    scenario: change any and the evaluation is run again)."""
    card = base_card(study, location)
    out = dict(network=str(study.network), network_sha=study.network_sha,
               wave_speed=study.wave_speed, card=card.id, model=card.model,
               card_params=card.params, location=location,
               design={k: float(v) for k, v in design.items()},
               overrides=study.to_si(design), scenario=scenario.as_dict())
    text = json.dumps({k: v for k, v in out.items() if k not in ("network", "design")},
                      sort_keys=True, default=repr)
    out["key"] = hashlib.sha256(text.encode()).hexdigest()[:24]
    return out


def network_for(spec: dict):
    """A copy of the cached network with the design's card on the location and the
    scenario's reservoir heads (its wntr model is copied only when heads change)."""
    base = load_network(spec["network"], spec["wave_speed"])
    link = spec["location"]
    where = f"study card {spec['card']!r} on {link!r}"
    card = Card(spec["card"], spec["model"], dict(spec["card_params"]))
    overrides = spec["overrides"]
    card = card.with_overrides(overrides, where)
    if card.model == "pilot_prv" and base.valves.at[link, "valve_type"] == "PRV" and \
            "pilot_spring_preload_m" not in overrides:  # the fitter sets it to the setting
        card = set_to_setting(card, float(base.valves.at[link, "setting"]), link, where)
    cards = dict(base.cards)
    cards[link] = card
    net = dataclasses.replace(base, cards=cards)
    sc = spec["scenario"]
    if sc["reservoir_heads"] or sc["head_offset_m"]:
        net.wn = copy.deepcopy(base.wn)
        net.nodes = base.nodes.copy()
        for rid in net.nodes.index[net.nodes["type"] == "reservoir"]:
            head = sc["reservoir_heads"].get(rid, net.wn.get_node(rid).base_head)
            head += sc["head_offset_m"]
            net.wn.get_node(rid).head_timeseries.base_value = head
            net.nodes.loc[rid, ["elevation", "head"]] = head
        missing = set(sc["reservoir_heads"]) - set(net.nodes.index[net.nodes["type"] ==
                                                                   "reservoir"])
        if missing:
            raise InputError(f"scenario {sc['name']!r}: {sorted(missing)[0]!r} is not a "
                             f"reservoir of {net.name}")
    return net


def simulate(spec: dict) -> dict:
    """Run one evaluation (see the module docstring); raises HydronetError on failure."""
    net = network_for(spec)
    sc, link = spec["scenario"], spec["location"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        state = hydronet.steady(net, at=sc.get("start_at"))
        net = state.network or net  # at a start time: the network frozen there
        row = net.valves.loc[link]
        outlet_z = float(net.nodes.loc[row["end"], "elevation"])
        setting = float(row["setting"]) if row["valve_type"] == "PRV" else None
        if sc["kind"] == "steady":
            pressure = _gauge(state.head, net)
            return dict(stable_flow_t_per_h=m3_per_s_to_t_per_h(float(state.flow[link])),
                        max_pressure_head_m=float(pressure.max()),
                        min_pressure_head_m=float(pressure.min()),
                        stable_outlet_pressure_m=float(state.head[row["end"]]) - outlet_z,
                        setting_m=setting)
        # a study's dt is chosen for the valve's dynamics, on rigs whose connector pipes
        # are shorter than a·dt: run it (the grid is still reported in the stats)
        sim = hydronet.Transient(net, dt=sc["dt_s"], duration=sc["duration_s"],
                                 steady_state=state, allow_coarse=True,
                                 start_at=sc.get("start_at"),
                                 friction=sc.get("friction", "quasi-steady"),
                                 cavitation=sc.get("cavitation"))
        for event in sc["events"]:
            apply_event(sim, event)
        sim.record(nodes=[row["start"], row["end"]], links=[link])
        res = sim.run()
    flow = res.flow[link] * m3_per_s_to_t_per_h(1.0)
    step = step_response(flow, sc["t_step_s"], band=sc["band"], tail=sc["tail_s"])
    t = flow.index.to_numpy()
    y = flow.to_numpy()
    response, settled = settling(flow, sc["t_step_s"], sc["band"], sc["tail_s"])
    outlet = res.head[row["end"]] - outlet_z
    outlet_step = step_response(outlet, sc["t_step_s"], band=sc["band"], tail=sc["tail_s"])
    outlet_response, outlet_settled = settling(outlet, sc["t_step_s"], sc["band"],
                                               sc["tail_s"])
    p = outlet.to_numpy()
    every = max(1, len(t) // SERIES_POINTS)
    env = res.envelope
    junctions = env.index.intersection(net.nodes.index[net.nodes["type"] == "junction"])
    return dict(stable_flow_t_per_h=step.stable, peak_flow_t_per_h=step.peak,
                response_time_s=response, settled=settled,
                max_pressure_head_m=float(env.loc[junctions, "pressure_max"].max()),
                min_pressure_head_m=float(env.loc[junctions, "pressure_min"].min()),
                stable_outlet_pressure_m=outlet_step.stable, setting_m=setting,
                peak_outlet_pressure_m=float(p.max()),
                outlet_response_time_s=outlet_response, outlet_settled=outlet_settled,
                series_t_s=[float(v) for v in t[::every]],
                series_flow_t_per_h=[float(v) for v in y[::every]],
                series_outlet_pressure_m=[float(v) for v in p[::every]])


def settling(signal, t_step: float, band: float = 0.05, tail: float = 0.5
             ) -> tuple[float, bool]:
    """(response time [s], settled) of ``signal`` (indexed by time [s]) after ``t_step``:
    :func:`~hydronet.transient.metrics.step_response`'s response time when the signal
    stays within ±``band`` of its stable value over the whole tail window, else the run
    length after the step and False (a design that never settles)."""
    step = step_response(signal, t_step, band=band, tail=tail)
    t = signal.index.to_numpy()
    y = signal.to_numpy()
    window = y[t >= t[-1] - tail]
    settled = bool(np.all(np.abs(window - step.stable) <= band * abs(step.stable)))
    return (step.response_time if settled else float(t[-1] - t_step)), settled


def _gauge(head, net):
    junctions = net.nodes.index[net.nodes["type"] == "junction"]
    return head[junctions] - net.nodes.loc[junctions, "elevation"]


def aggregate(study: Study, records: list[dict]) -> dict:
    """Objectives, constraint values (<= 0 when met) and flags of one design from its
    scenario records (one per scenario, in the study's order, each with ``result``).

    Every figure the records support is given, each the worst case over the scenarios
    (:data:`hydronet.optimise.study.OBJECTIVES`): the flow error only with a setpoint, the
    outlet-pressure error only when every record carries its PRV setting. ``settled``
    is True when the flow settled in every transient scenario, and, if the study has the
    objective ``outlet_response_time_s``, the outlet pressure too. An objective of the
    study the records cannot give raises InputError."""
    results = [r["result"] for r in records]
    steps = [r for r in results if "peak_flow_t_per_h" in r]
    objectives = getattr(study, "objectives", ())
    out: dict = {}
    if steps:
        out["response_time_s"] = max(r["response_time_s"] for r in steps)
        out["peak_flow_t_per_h"] = max(r["peak_flow_t_per_h"] for r in steps)
        out["overshoot_percent"] = max(
            100.0 * (r["peak_flow_t_per_h"] - r["stable_flow_t_per_h"]) /
            max(abs(r["stable_flow_t_per_h"]), 1e-12) for r in steps)
        if all("outlet_response_time_s" in r for r in steps):
            out["outlet_pressure_peak_m"] = max(r["peak_outlet_pressure_m"] for r in steps)
            out["outlet_response_time_s"] = max(r["outlet_response_time_s"] for r in steps)
    if study.setpoint_t_per_h is not None:
        out["flow_error_t_per_h"] = max(abs(r["stable_flow_t_per_h"] -
                                            study.setpoint_t_per_h) for r in results)
    if all(r.get("setting_m") is not None and "stable_outlet_pressure_m" in r
           for r in results):
        out["outlet_pressure_error_m"] = max(abs(r["stable_outlet_pressure_m"] -
                                                 r["setting_m"]) for r in results)
    if study.pipe_rating_mpa is not None:
        out["surge_margin_m"] = max(r["max_pressure_head_m"] for r in results) - \
            mpa_to_head(study.pipe_rating_mpa)
    if study.vapour_pressure_head_m is not None:
        out["vapour_margin_m"] = study.vapour_pressure_head_m - \
            min(r["min_pressure_head_m"] for r in results)
    out["settled"] = all(r.get("settled", True) for r in results)
    if "outlet_response_time_s" in objectives:
        out["settled"] = out["settled"] and all(r.get("outlet_settled", True)
                                                for r in results)
    missing = [n for n in objectives if n not in out]
    if missing:
        raise InputError(f"objective {missing[0]!r} cannot be formed from the scenario "
                         f"records (outlet_pressure_error_m needs an EPANET PRV location; "
                         f"records stored before hydronet had outlet pressures lack them)")
    return out
