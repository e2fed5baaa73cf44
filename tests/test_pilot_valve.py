"""The pilot-operated flow-control valve (card pilot-fcv-dn50; the source paper's valve):
static equilibrium against a hand-written force balance, chamber mass conservation, hard
stops, design trends, and its coupling with the network."""

import math

import numpy as np
import pytest

import hydronet
from hydronet.elements import pilot_valve as pv
from hydronet.network.catalogue import catalogue
from hydronet.units import G, m3_per_s_to_t_per_h, mpa_to_head

from .conftest import bundled

CARD = catalogue()["pilot-fcv-dn50"]


def _par(**overrides):
    card = CARD.with_overrides(overrides, "test") if overrides else CARD
    return pv.parameters(card.model, card.params)


def test_equilibrium_satisfies_the_hand_written_force_balance():
    """At the static equilibrium (inlet 0.65 MPa, outlet 0.05 MPa) every force and flow
    balances, written out here from the card's numbers (not with the model's code)."""
    p = CARD.params
    p1, p2 = 0.65e6, 0.05e6
    z = pv.equilibrium(p1, p2, _par())
    x, y, p3, p4 = z[pv.X], z[pv.Y], z[pv.P3], z[pv.P4]
    assert 0.0 < x < p["main_stroke_m"] and 0.0 < y < p["pilot_stroke_m"]
    rho = 998.2
    a1 = math.pi * p["seat_diameter_m"] ** 2 / 4
    dm, dt_, ds = (p["main_diaphragm_diameter_m"], p["main_diaphragm_top_diameter_m"],
                   p["stem_diameter_m"])
    a2 = math.pi * (dm**2 + dm * dt_ + dt_**2) / 12 - math.pi * ds**2 / 4  # paper eq. 15
    d4, t4 = p["pilot_diaphragm_diameter_m"], p["pilot_diaphragm_top_diameter_m"]
    a4 = math.pi * (d4**2 + d4 * t4 + t4**2) / 12  # paper eq. 25
    a3 = math.pi * p["pilot_seat_diameter_m"] ** 2 / 4
    area = min(math.pi * p["seat_diameter_m"] * x, a1)
    c_main = p["main_discharge_coefficient"] * area
    c_orif = p["orifice_discharge_coefficient"] * math.pi * p["orifice_diameter_m"] ** 2 / 4
    q1 = math.sqrt(2 * (p1 - p2) / rho / (1 / c_main**2 + 1 / c_orif**2))
    pm = p2 + 0.5 * rho * (q1 / c_orif) ** 2
    main = ((p1 - pm) * a1 + (pm - p3) * a2
            - p["main_spring_stiffness_N_per_m"] * (p["main_spring_preload_m"] + x)
            - p["main_diaphragm_rebound_N_per_m"] * x
            - p["jet_force_factor"] * c_main * (p1 - pm) - p["main_mass_kg"] * G)
    pilot = ((p4 - p2) * a4 - (p3 - p2) * a3
             - p["pilot_spring_stiffness_N_per_m"] * (p["pilot_spring_preload_m"] + y)
             - p["pilot_diaphragm_rebound_N_per_m"] * y)
    # tolerance 1e-3 of a full-stroke spring force: the model smooths its orifice laws
    # (q ∝ Δp/sqrt(|Δp| + 100 Pa)), which moves flows by ~1e-4 at these pressure drops
    assert abs(main) < 1e-3 * p["main_spring_stiffness_N_per_m"] * p["main_stroke_m"]
    assert abs(pilot) < 1e-3 * p["pilot_spring_stiffness_N_per_m"] * p["pilot_stroke_m"]
    assert p4 == pytest.approx(pm, rel=1e-3)  # no flow in the sensing line at rest
    c_feed = p["feed_discharge_coefficient"] * math.pi * p["feed_restriction_diameter_m"] ** 2 / 4
    q_feed = c_feed * math.sqrt(2 * (p1 - p3) / rho)
    q_pilot = p["pilot_discharge_coefficient"] * min(
        math.pi * p["pilot_seat_diameter_m"] * (p["pilot_stroke_m"] - y), a3) \
        * math.sqrt(2 * (p3 - p2) / rho)
    assert q_feed == pytest.approx(q_pilot, rel=1e-3)  # (orifice laws smoothed below 100 Pa)


def test_hard_stops_hold():
    """Pressures far outside the range (an 8 MPa inlet; a 1 kPa drop, which leaves the
    spring and the weight to shut the valve): the positions never pass a stop, and the
    valve ends shut on its seat in the second case."""
    par = _par()
    for p1, p2 in ((8.0e6, 0.0), (0.3e6, 0.299e6)):
        z = pv.equilibrium(0.65e6, 0.05e6, par)
        for _ in range(20000):
            pv.backward_euler(z, p1, p2, par, pv.SUBSTEP)
            assert 0.0 <= z[pv.X] <= par[pv.X_MAX]
            assert 0.0 <= z[pv.Y] <= par[pv.Y_MAX]
    assert z[pv.X] == 0.0


def _line(**overrides):
    net = hydronet.load(bundled("regulating_line.inp"))
    if overrides:
        net.cards["V_PILOT"] = net.cards["V_PILOT"].with_overrides(overrides, "test")
    return net


def _stable(mpa, **overrides):
    net = _line(**overrides)
    net.wn.get_node("R_IN").head_timeseries.base_value = mpa_to_head(mpa)
    return m3_per_s_to_t_per_h(hydronet.steady(net).flow["V_PILOT"])


def test_holds_flow_across_the_pressure_range():
    """Stable flow at 0.7-1.6 MPa stays within 12 % of the 30 t/h design and rises with the
    inlet pressure, as in the paper's Fig. 15, by less than a third of what a fixed opening
    would pass (sqrt of the drop ratio). The paper's initial design reaches 6.17 %; the
    card, calibrated to be stable at rest on this line too, reaches 10.4 % (the model's
    trade between accuracy and stability: see examples/reproduce_paper.py)."""
    flows = [_stable(p) for p in (0.7, 1.0, 1.3, 1.6)]
    assert all(abs(q - 30.0) < 0.12 * 30.0 for q in flows), flows
    assert np.all(np.diff(flows) > 0.0)
    fixed_opening_rise = math.sqrt(1.6 / 0.7) - 1.0  # outlet ~0.04 MPa: a lower bound
    assert flows[-1] / flows[0] - 1.0 < fixed_opening_rise / 3.0


def test_stiffer_pilot_spring_raises_the_setpoint():
    assert _stable(1.0, pilot_spring_stiffness_N_per_m=5000.0) > _stable(1.0) + 0.3


def test_smaller_needle_closes_the_valve_more_slowly():
    """After the inlet step the pilot shuts and the main valve closes as fast as the feed
    restriction (the needle) fills the control chamber, ẋ ≈ -Q_feed/A2: a needle of 0.7
    times the diameter (half the area) slows the closing by more than 15 % (not by the
    full half: the pilot does not shut completely)."""
    def closing_speed(**overrides):
        net = _line(**overrides)
        sim = hydronet.Transient(net, dt=0.0005, duration=0.15)
        sim.head_schedule("R_IN", [0.05, 0.05], [mpa_to_head(0.7), mpa_to_head(1.6)])
        v = sim.run().pilot["V_PILOT"]["opening_speed"]
        return -v.loc[0.05:0.10].min()
    base = CARD.params["feed_restriction_diameter_m"]
    assert closing_speed(feed_restriction_diameter_m=0.7 * base) < 0.85 * closing_speed()


def test_spool_mass_barely_matters_in_a_chamber_limited_valve():
    """The paper expects a heavier spool to slow the response. In this valve the main spool
    is hydraulically locked by its control chamber (the chamber's stiffness A2²·E/V3 is
    ~4e5 N/m and every millimetre of travel must pass the needle or the pilot), so its
    motion follows the chamber flows, not its inertia: from 3.5 to 30 kg the time to half
    its travel after the 0.7 -> 1.6 MPa step changes by less than 5 % (measured 2 %),
    while the needle changes it (test above). Recorded as the model's answer to the
    paper's trend."""
    def half_travel_time(**overrides):
        net = _line(**overrides)
        sim = hydronet.Transient(net, dt=0.0002, duration=0.4)
        sim.head_schedule("R_IN", [0.05, 0.05], [mpa_to_head(0.7), mpa_to_head(1.6)])
        x = sim.run().pilot["V_PILOT"]["opening"]
        moved = (x - x.iloc[0]).abs() >= 0.5 * abs(x.iloc[-1] - x.iloc[0])
        return float(x.index[moved & (x.index > 0.05)][0] - 0.05)
    light, heavy = half_travel_time(), half_travel_time(main_mass_kg=30.0)
    assert light > 0.01
    assert abs(heavy - light) < 0.05 * light


def test_at_rest_without_event_and_stable_over_dt():
    """With no event the coupled valve stays at its equilibrium (flow drift < 0.1 % over
    10 s); runs at dt from 1e-4 to 1e-2 s stay finite and the step response converges
    as dt halves (stable flow after the 0.7 -> 1.6 MPa step)."""
    net = _line()
    state = hydronet.steady(net)
    # allow_coarse: the sweep deliberately runs grids far coarser than the rig's 1-2 m
    # connector pipes (one segment, wave speed adjusted by up to -90 %)
    res = hydronet.Transient(net, dt=0.002, duration=10.0, steady_state=state,
                             allow_coarse=True).run()
    q = res.flow["V_PILOT"]
    assert (q - q.iloc[0]).abs().max() < 1e-3 * q.iloc[0]
    finals = {}
    for dt in (1e-2, 4e-3, 2e-3, 1e-3, 5e-4, 1e-4):
        sim = hydronet.Transient(net, dt=dt, duration=1.0, steady_state=state,
                                 allow_coarse=True)
        sim.head_schedule("R_IN", [0.1, 0.1], [mpa_to_head(0.7), mpa_to_head(1.6)])
        flow = sim.run().flow["V_PILOT"]
        assert np.isfinite(flow.to_numpy()).all()
        finals[dt] = flow[flow.index > 0.8].mean()
    assert abs(finals[1e-3] - finals[5e-4]) < abs(finals[4e-3] - finals[5e-4]) + 1e-9
    assert abs(finals[5e-4] - finals[1e-4]) < 0.01 * finals[1e-4]


def test_pilot_state_recorded_when_its_link_is_not():
    """Narrowing the recording to no links still records the pilot's internal state (a
    bug: the t = 0 row looked the valve up among the recorded links)."""
    # allow_coarse: the 1-2 m connector pipes are one segment at 2 ms; only the recording
    # is tested here
    sim = hydronet.Transient(_line(), dt=0.002, duration=0.1, allow_coarse=True)
    sim.record(nodes=["J5"], links=[])
    res = sim.run()
    assert res.flow.empty
    assert res.pilot["V_PILOT"]["opening"].iloc[0] > 0.0
