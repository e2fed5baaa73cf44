"""Bugs found by running the peer tools' example cases (TSNet, PTSNet), each pinned here.

1. A valve (or a pipe's end valve) closed fully in front of a dead-end junction with a
   demand, or the pipe feeding a PRV closed: the dead end drains under pressure-dependent
   (orifice) demands, q = q0·sqrt(p/p0), and stops at zero pressure; a fixed demand cut off
   from every supply is a contradiction and stops the run at set-up, naming the junction.
2. ``demand_schedule`` under orifice demands changes only the demand it names (the
   consumer's demand at its steady pressure), nothing before the schedule's first time.
3. ``pump_speed`` tables are relative to the pump's running speed (1.0 = the steady
   state's speed), nothing moves before the table's first time.
Every schedule holds its steady value until its first time (``events.with_initial``).

Networks are tiny .inp files written by the tests (SI units: LPS, Darcy–Weisbach).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import hydronet
from hydronet.elements.junction import PRESSURE_EPS
from hydronet.errors import InputError
from hydronet.units import G

from .conftest import prv_branch_body, write_inp

A_WAVE = 1000.0  # m/s
DT = 0.01  # s: 500 m pipes get 50 reaches
Q0 = 0.010  # m³/s: the dead end's demand (10 L/s)


def _direct(tmp_path, demand_lps=10.0):
    """R1 (60 m) - P1 (500 m, DN200) - J1 - V1 (TCV DN200) - J2, a dead end with a demand
    and no pipe of its own."""
    body = f"""
[JUNCTIONS]
J1 0 0
J2 0 {demand_lps}
[RESERVOIRS]
R1 60
[PIPES]
P1 R1 J1 500 200 0.05 0 Open
[VALVES]
V1 J1 J2 200 TCV 1 0
"""
    return hydronet.load(write_inp(tmp_path, f"direct{demand_lps:g}", body),
                         wave_speed=A_WAVE)


def _line(tmp_path):
    """R1 (60 m) - P1 - J1 - V1 (TCV) - J2 - P2 (500 m) - J3, a dead end with 10 L/s."""
    body = """
[JUNCTIONS]
J1 0 0
J2 0 0
J3 0 10
[RESERVOIRS]
R1 60
[PIPES]
P1 R1 J1 500 200 0.05 0 Open
P2 J2 J3 500 200 0.05 0 Open
[VALVES]
V1 J1 J2 200 TCV 1 0
"""
    return hydronet.load(write_inp(tmp_path, "line", body), wave_speed=A_WAVE)


def _close(net, link, demand_model, duration=3.0, start=0.5, stroke=0.5):
    sim = hydronet.Transient(net, dt=DT, duration=duration, demand_model=demand_model)
    sim.close_valve(link, start, stroke)
    return sim.run()


def _assert_orifice_consumer(res, node):
    """The consumer at ``node`` follows q = q0·sqrt(p/p0) at every step (the orifice law
    is exact above PRESSURE_EPS), never draws at p ≤ 0 and never feeds the network."""
    p = res.head[node].to_numpy()  # elevation 0: head = pressure head
    q = res.outflow[node].to_numpy()
    q0, p0 = q[0], p[0]
    assert q0 == pytest.approx(Q0, rel=1e-6)
    assert (q >= 0.0).all()
    wet = p > PRESSURE_EPS
    np.testing.assert_allclose(q[wet], q0 * np.sqrt(p[wet] / p0), rtol=1e-9)
    assert (q[p <= 0.0] == 0.0).all()
    assert (q[~wet] <= q0 * math.sqrt(PRESSURE_EPS / p0) + 1e-15).all()


@pytest.mark.parametrize("net_of, link, node", [
    (_direct, "V1", "J2"), (_direct, "P1", "J2"), (_line, "P2", "J3")])
def test_dead_end_behind_closed_valve_drains_under_orifice_demand(tmp_path, net_of, link,
                                                                  node):
    """Closing the valve right in front of a dead end (V1 before J2; the gate valve at the
    end of pipe P2 before J3; that of P1, which leaves J1 and J2 as a pocket joined by the
    open V1): the consumer's flow, equal to the closing valve's flow at every step (the
    pocket stores nothing), falls with its pressure and is zero once the valve is shut, at
    zero pressure (the pocket drains), and stays so. Failed with 'no convergence'."""
    res = _close(net_of(tmp_path), link, "orifice")
    _assert_orifice_consumer(res, node)
    through = res.flow[link] if link == "V1" else res.flow_end[link]
    np.testing.assert_allclose(through.to_numpy(), res.outflow[node].to_numpy(),
                               rtol=0.0, atol=1e-12)
    shut = res.head.index > 1.0 + 0.5 * DT
    assert (res.outflow[node][shut] == 0.0).all()
    assert (res.head[node][shut] == 0.0).all()
    closing = (res.head.index > 0.5) & (res.head.index < 1.0)
    assert res.head[node][closing].max() < res.head[node].iloc[0]
    assert res.envelope.at[node, "pressure_min"] >= 0.0


@pytest.mark.parametrize("demand_model", ["fixed", "orifice"])
def test_dead_end_without_demand_behind_closed_valve_stays_at_rest(tmp_path, demand_model):
    """With no demand at the dead end nothing flows, so shutting V1 changes nothing: the
    heads move only by the Joukowsky head B·|q| of the flow noise EPANET leaves in V1
    (~1e-8 m³/s), to 1e-9 m; the shut-off pocket J2 keeps its head. Failed with
    'no convergence' before."""
    net = _direct(tmp_path, demand_lps=0.0)
    res = _close(net, "V1", demand_model)
    noise = abs(res.flow["V1"].iloc[0])
    assert noise < 1e-7  # m³/s
    b = A_WAVE / (G * math.pi * 0.2**2 / 4.0)
    for node in ("J1", "J2"):
        assert (res.head[node] - res.head[node].iloc[0]).abs().max() <= b * noise + 1e-9


def test_dead_end_behind_valve_and_pipe_stays_physical(tmp_path):
    """V1 shut 500 m upstream of the dead end J3: the pipe between drains through the
    consumer (which obeys its orifice law, never feeding the network), J3's pressure falls
    to zero and below (the closed pipe rings about a negative mean once drained) and the
    flow dies away."""
    res = _close(_line(tmp_path), "V1", "orifice", duration=20.0)
    _assert_orifice_consumer(res, "J3")
    late = res.outflow["J3"].loc[15.0:]
    assert late.max() < 0.05 * Q0
    assert res.head["J3"].loc[15.0:].max() < 0.05  # m: drained, no refill
    assert res.head["J3"].min() > -10.0  # m: above the vapour head


@pytest.mark.parametrize("net_of, link, node", [
    (_direct, "V1", "J2"), (_direct, "P1", "J2"), (_line, "P2", "J3"), (_line, "V1", "J3")])
def test_fixed_demand_cut_off_is_reported_at_set_up(tmp_path, net_of, link, node):
    """A fixed demand that a closure cuts off from every reservoir and tank cannot be met:
    the run stops before its first step, naming the junction, its demand and the time, and
    pointing to the pressure-dependent demand model."""
    sim = hydronet.Transient(net_of(tmp_path), dt=DT, duration=3.0, demand_model="fixed")
    sim.close_valve(link, 0.5, 0.5)
    with pytest.raises(InputError, match=f"'{node}'") as info:
        sim.run()
    message = str(info.value)
    assert "10 L/s" in message and "t = 1 s" in message
    assert "demand_model='orifice'" in message


def test_reopened_valve_is_no_cut_off(tmp_path):
    """Partly closing the valve (τ = 0.05 at the end) leaves the demand supplied: no error,
    and the fixed demand is met at every step."""
    sim = hydronet.Transient(_direct(tmp_path), dt=DT, duration=2.0, demand_model="fixed")
    sim.close_valve("V1", 0.5, 0.5, final=0.05)
    res = sim.run()
    np.testing.assert_allclose(res.outflow["J2"].to_numpy(), res.outflow["J2"].iloc[0],
                               rtol=1e-12)


def _prv(tmp_path, pilot: bool):
    """R_UP (150 m) - P_UP (100 m, DN100) - J_IN - V, a PRV set to 105.5 m (pilot-operated:
    card pilot-prv-dn50) - J_OUT - P_DN (100 m, DN100) - J_D with 3 L/s."""
    body = prv_branch_body()
    for pipe in ("P_UP   R_UP   J_IN", "P_DN   J_OUT  J_D "):
        body = body.replace(f"{pipe}  1  100", f"{pipe}  100  100")
    body = body.replace("J_D    0  11", "J_D    0  3")
    if not pilot:
        body = body.replace("[TAGS]\nLINK  V  pilot-prv-dn50\n", "")
    assert body.count("  100  100  ") == 2 and "J_D    0  3" in body
    return hydronet.load(write_inp(tmp_path, f"prv_{pilot}", body), wave_speed=A_WAVE)


@pytest.mark.parametrize("pilot", [False, True])
def test_prv_with_closed_feed_fixed_demand_is_reported(tmp_path, pilot):
    """Closing the pipe that feeds the PRV cuts J_D's fixed 3 L/s off: set-up error."""
    sim = hydronet.Transient(_prv(tmp_path, pilot), dt=0.001, duration=4.0)
    sim.close_valve("P_UP", 0.5, 2.0)
    with pytest.raises(InputError, match="'J_D'.*3 L/s"):
        sim.run()


@pytest.mark.parametrize("pilot", [False, True])
def test_prv_with_closed_feed_drains_under_orifice_demand(tmp_path, pilot):
    """The same under orifice demands (the gate valve at P_UP's end, right at the PRV's
    inlet, shut over 0.5-2.5 s): the consumer downstream obeys its law, its flow dies away
    and the outlet drains (pressure at most about zero); no water passes the PRV
    backwards. A pilot PRV opens its pilot fully as the outlet pressure falls below the
    setting, and its main valve shuts under its spring once the inlet, a pocket of no
    volume, has lost its pressure; no side flow is then drawn from that pocket. The pilot
    PRV failed with 'no convergence' before."""
    sim = hydronet.Transient(_prv(tmp_path, pilot), dt=0.001, duration=4.0,
                             demand_model="orifice")
    sim.close_valve("P_UP", 0.5, 2.0)
    res = sim.run()
    q = res.outflow["J_D"]
    p = res.head["J_D"]
    assert q.iloc[0] == pytest.approx(0.003, rel=1e-6)
    assert (q >= 0.0).all()
    wet = p > PRESSURE_EPS
    np.testing.assert_allclose(q[wet], q.iloc[0] * np.sqrt(p[wet] / p.iloc[0]), rtol=1e-9)
    assert q.loc[3.0:].max() < 0.01 * q.iloc[0]
    assert p.loc[3.0:].max() < 0.05  # m
    assert res.flow["V"].min() > -1e-9  # m³/s (a pilot valve's: main flow plus feed)
    if pilot:
        late = res.pilot["V"].loc[3.0:]
        assert (late["pilot_travel"] == 0.0).all()
        assert (late["opening"] == 0.0).all()
        assert late["feed_flow"].abs().max() < 1e-9


# ---------------------------------------------------------------- 2. demand schedules


def _dead_end_line(tmp_path):
    """R1 (60 m) - P1 (1000 m, DN300) - J1 with 20 L/s and an EPANET emitter."""
    body = """
[JUNCTIONS]
J1 0 20
[RESERVOIRS]
R1 60
[PIPES]
P1 R1 J1 1000 300 0.05 0 Open
[EMITTERS]
J1 0.5
"""
    return hydronet.load(write_inp(tmp_path, "pdd", body), wave_speed=A_WAVE)


def test_orifice_demand_schedule_changes_only_its_demand(tmp_path):
    """Under orifice demands a demand schedule is the consumer's demand at its steady
    pressure p0: nothing moves before its first time (heads flat to 1e-9 m, outflow at its
    steady value), the steady demand is not counted twice, and afterwards the consumer
    draws demand(t)·sqrt(p/p0) beside the emitter's C·sqrt(p) at every step (round-off).
    Before, the table was added as a fixed demand on top of the orifice, ramping from
    zero from t = 0 (TSNet's Tnet1 end node at 0.19 instead of 0.10 m³/s)."""
    net = _dead_end_line(tmp_path)
    state = hydronet.steady(net)
    q0 = 0.020  # m³/s: the consumer's demand in the .inp (EPANET adds the emitter's)
    sim = hydronet.Transient(net, dt=DT, duration=4.0, demand_model="orifice",
                             steady_state=state)
    times, demands = [1.0, 1.5, 2.0, 2.0], [q0, 1.5 * q0, 1.5 * q0, 0.5 * q0]
    sim.demand_schedule("J1", times, demands)
    res = sim.run()
    h, out = res.head["J1"], res.outflow["J1"]
    before = res.head.index < 1.0
    assert (h[before] - h.iloc[0]).abs().max() < 1e-9
    assert (out[before] - out.iloc[0]).abs().max() < 1e-12
    emitter = 0.5e-3 * np.sqrt(h.to_numpy())  # m³/s, elevation 0
    p0 = h.iloc[0]
    assert out.iloc[0] - emitter[0] == pytest.approx(q0, rel=1e-5)  # EPANET's accuracy
    t = res.head.index.to_numpy()
    scheduled = np.interp(t, [0.0, 1.0, 1.5, 2.0 - 1e-12, 2.0], [q0, q0, 1.5 * q0,
                                                                  1.5 * q0, 0.5 * q0])
    consumer = (out.to_numpy() - emitter) * np.sqrt(p0 / h.to_numpy())
    on = t >= 1.0
    np.testing.assert_allclose(consumer[on], scheduled[on], rtol=1e-9)
    assert h.loc[1.6] < h.iloc[0] - 1.0  # the demand rise did move the head


def test_orifice_demand_schedule_beside_a_burst(tmp_path):
    """A burst and a demand schedule at one node under orifice demands add their orifice
    coefficients (one table in the kernels): at every step the outflow is
    emitter + demand(t)/sqrt(p0) + burst(t), times sqrt(p), to round-off."""
    net = _dead_end_line(tmp_path)
    sim = hydronet.Transient(net, dt=DT, duration=3.0, demand_model="orifice")
    sim.demand_schedule("J1", [0.5, 1.5], [0.020, 0.030])
    sim.burst("J1", start=1.0, duration=1.0, coeff=0.002)
    res = sim.run()
    t = res.head.index.to_numpy()
    p = res.head["J1"].to_numpy()
    out = res.outflow["J1"].to_numpy()
    consumer = np.where(t < 0.5, out[0] - 0.5e-3 * math.sqrt(p[0]),
                        np.interp(t, [0.5, 1.5], [0.020, 0.030])) / math.sqrt(p[0])
    coeff = 0.5e-3 + consumer + np.interp(t, [1.0, 2.0], [0.0, 0.002])
    np.testing.assert_allclose(out, coeff * np.sqrt(p), rtol=1e-9)
    with pytest.raises(InputError, match="'J1'.*≥ 0"):
        sim2 = hydronet.Transient(net, dt=DT, duration=3.0, demand_model="orifice")
        sim2.demand_schedule("J1", [1.0], [-0.01]).run()


def test_fixed_demand_schedule_holds_until_its_first_time(tmp_path):
    """Under fixed demands a table starting later than t = 0 holds the steady demand
    until its first time (it used to ramp from the steady value from t = 0)."""
    net = _dead_end_line(tmp_path)
    sim = hydronet.Transient(net, dt=DT, duration=2.0)
    sim.demand_schedule("J1", [1.0, 1.5], [0.03, 0.03])
    res = sim.run()
    fixed = res.outflow["J1"] - 0.5e-3 * np.sqrt(res.head["J1"])
    before = res.head.index < 1.0
    assert (res.head["J1"][before] - res.head["J1"].iloc[0]).abs().max() < 1e-9
    assert fixed.loc[1.0:].to_numpy() == pytest.approx(0.03, rel=1e-12)


# ---------------------------------------------------------------- 3. pump speed tables


def _pump_line(tmp_path):
    """R1 (10 m) - P0 - PU1 (one-point curve 100 L/s at 50 m, speed setting 0.9) - P1 - M -
    P2 - R2 (45 m): the pump runs at a speed ratio α0 ≈ 0.9 ≠ 1."""
    body = """
[JUNCTIONS]
S 0 0
J1 0 0
M 0 0
[RESERVOIRS]
R1 10
R2 45
[PIPES]
P0 R1 S 10 400 0.05 0 Open
P1 J1 M 1000 400 0.05 0 Open
P2 M R2 1000 400 0.05 0 Open
[PUMPS]
PU1 S J1 HEAD C1 SPEED 0.9
[CURVES]
C1 100 50
"""
    path = write_inp(tmp_path, "pump_line", body)
    path.with_suffix(".toml").write_text(
        "[pumps.PU1]\ninertia_kg_m2 = 1.5\nrated_speed_rpm = 1480.0\nefficiency = 0.8\n")
    return hydronet.load(path, wave_speed=A_WAVE)


def test_pump_speed_table_is_relative_to_the_running_speed(tmp_path):
    """A table starting at 1.0 at t = 1 s: the speed and every head stay at the steady
    state to 1e-9 before 1 s; the step to 0.5 (two equal times at 2 s) ends at half the
    running speed α0, whatever α0 is."""
    sim = hydronet.Transient(_pump_line(tmp_path), dt=0.002, duration=3.0)
    sim.pump_speed("PU1", [1.0, 2.0, 2.0], [1.0, 1.0, 0.5])
    res = sim.run()
    alpha = res.pump_speed["PU1"]
    alpha0 = alpha.iloc[0]
    epanet, fitted = res.stats["pump_speed_epanet_vs_model"]["PU1"]
    assert epanet == 0.9 and fitted == alpha0
    assert alpha0 == pytest.approx(0.9, rel=1e-4)  # the operating point lies on the curve
    before = res.head.index < 1.0
    assert (res.head[before] - res.head.iloc[0]).abs().to_numpy().max() < 1e-9
    assert (alpha.loc[:2.0 - 0.002] == alpha0).all()
    assert alpha.loc[2.0:].to_numpy() == pytest.approx(0.5 * alpha0, rel=1e-12)
