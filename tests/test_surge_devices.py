"""Surge devices at nodes: surge tank, one-way tank, air vessel, relief valve.

Sources: Wylie & Streeter, *Fluid Transients in Systems* (1993), §10.2 (surge tank: the
frictionless mass oscillation of a rigid column between a reservoir and a standpipe has
period T = 2π sqrt(L A_s / (g A_p))) and §10.4 (air vessel: polytropic gas p ∀^n = const);
Thorley, *Fluid Transients in Pipeline Systems* (2004), ch. 6 (relief valves, one-way
tanks).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import hydronet
from hydronet.elements import surge_devices as sd
from hydronet.errors import InputError
from hydronet.units import G

from .conftest import valve_line, write_inp
from .test_pumps import _pump_line


def _crossings(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Upward zero crossings, linearly interpolated [s]."""
    i = np.flatnonzero((y[1:] > 0.0) & (y[:-1] <= 0.0))
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


@pytest.mark.parametrize("where", ["cluster", "pipes-only"])
def test_surge_tank_mass_oscillation_period(tmp_path, where):
    """Frictionless: reservoir - 500 m pipe - surge tank (A_s = 0.5 m²); the flow stops
    downstream of the tank at once. The tank level oscillates with period
    2π sqrt(L A_s/(g A_p)) = 71.6 s within 1 %, at constant amplitude (undamped) within
    1 %. 'cluster': the tank node also holds a valve (solved with it); 'pipes-only': a
    demand stops at a node joined only by the pipe."""
    L, D, a_s = 500.0, 0.5, 0.5
    a_p = math.pi * D**2 / 4
    if where == "cluster":
        path = valve_line(tmp_path, L, D, flow_head=0.5, roughness=1e6, headloss="H-W")
    else:
        path = write_inp(tmp_path, "dead_end", "[JUNCTIONS]\nJ1 0 100\n[RESERVOIRS]\nR1 100\n"
                         f"[PIPES]\nP1 R1 J1 {L} {D * 1000} 1e6 0 Open\n", headloss="H-W")
    net = hydronet.load(path, wave_speed=1000.0)
    sim = hydronet.Transient(net, dt=0.05, duration=300.0, friction="none")
    sim.add_surge_tank("J1", area=a_s)
    if where == "cluster":
        sim.close_valve("V1", start=1.0, duration=0.0)
    else:
        sim.demand_schedule("J1", [1.0, 1.0], [0.1, 0.0])
    res = sim.run()
    level = res.surge[("J1", "level")]
    assert np.abs(level - res.head["J1"]).max() < 1e-9  # no inlet loss: level = node head
    y = (level - level.iloc[0]).to_numpy()
    periods = np.diff(_crossings(y, level.index.to_numpy()))
    expected = 2 * math.pi * math.sqrt(L * a_s / (G * a_p))
    assert len(periods) >= 3
    assert np.mean(periods) == pytest.approx(expected, rel=0.01)
    q0 = res.flow["P1"].iloc[0]
    amplitude = q0 * math.sqrt(L / (G * a_p * a_s))  # rigid column: Z = Q0 sqrt(L/(g A_p A_s))
    late = y[level.index > 150.0]
    assert (late.max() - late.min()) / 2 == pytest.approx(amplitude, rel=0.01)


def _trip(net, gas: float | None, duration: float = 12.0):
    sim = hydronet.Transient(net, dt=0.002, duration=duration)
    sim.trip_pump("PU1", at=0.5)
    if gas:
        sim.add_air_vessel("J1", volume=4.0 * gas, gas_volume=gas, area=1.0, exponent=1.2)
    return sim.run()


def _rigid_column_downsurge(net, gas: float) -> float:
    """Largest down-surge [m] at the vessel by the rigid-column model (Wylie & Streeter
    §10.4): the pump stops, the vessel (level + polytropic gas) decelerates the 2 km column
    against the downstream reservoir with the steady friction law."""
    from scipy.integrate import solve_ivp

    state = hydronet.steady(net)
    q0, h0 = float(state.flow["P1"]), float(state.head["J1"])
    h_end, length, area = 45.0, 2000.0, math.pi * 0.4**2 / 4
    r = (h0 - h_end) / q0**2
    total = 4.0 * gas
    c = (h0 - (total - gas) + sd.H_ATM) * gas**1.2

    def head(v):
        return (total - v) + c / v**1.2 - sd.H_ATM

    sol = solve_ivp(lambda t, y: [G * area / length * (head(y[1]) - h_end - r * y[0] *
                                                         abs(y[0])), y[0]],
                    (0.0, 20.0), [q0, gas], max_step=0.01, rtol=1e-10)
    return h0 - min(head(v) for v in sol.y[1])


def test_air_vessel_gas_law_and_pump_trip_protection(tmp_path):
    """Pump trip on a 2 km rising main: with a vessel at the pump discharge (gas 0.5 or
    1 m³ of 2 or 4 m³, n = 1.2) p ∀^1.2 stays constant at every step (1e-9 relative), the
    vessel feeds the main, the down-surge is at least 20 % (0.5 m³) and 35 % (1 m³) below
    the unprotected one, and it equals the rigid-column model's within 3 % (the vessel's
    mass oscillation, 2π sqrt(L C_v/(g A)) ≈ 30 s, is much slower than 4L/a = 8 s)."""
    net = _pump_line(tmp_path)
    bare = _trip(net, None)
    h0 = bare.head["J1"].iloc[0]
    down_bare = h0 - bare.head["J1"].min()
    for gas, reduction in ((0.5, 0.2), (1.0, 0.35)):
        res = _trip(net, gas)
        vol, head = res.surge[("J1", "gas_volume")], res.surge[("J1", "gas_head")]
        invariant = head * vol**1.2
        np.testing.assert_allclose(invariant.to_numpy(), invariant.iloc[0], rtol=1e-9)
        assert res.surge[("J1", "flow")].min() < -0.01  # it fed the line
        assert vol.max() < 4.0 * gas  # and did not drain
        down = h0 - res.head["J1"].min()
        assert down < (1.0 - reduction) * down_bare
        assert down == pytest.approx(_rigid_column_downsurge(net, gas), rel=0.03)
        assert res.head["M"].min() > bare.head["M"].min()


@pytest.mark.parametrize("capacity", [0.3, 0.1])
def test_relief_valve_caps_the_surge(tmp_path, capacity):
    """Frictionless 1 km line, instant closure (Joukowsky ≈ 230 m): a relief valve set at
    120 m, rated ``capacity`` at 20 % overpressure, opening at once, holds the closed end
    at the head h* of h* = H0 + B (Q0 - q_rv(h*)), q_rv = k_rv τ sqrt(h*),
    τ = min(1, (h* - p_set)/(p_full - p_set)) — the Joukowsky relation with the valve's
    discharge (0.3 m³/s: part open; 0.1 m³/s: fully open) — within 1e-6 for 2L/a; a valve
    opening in 50 ms lets a higher first peak through; below its set pressure the valve
    closes at its closing speed."""
    path = valve_line(tmp_path, 1000.0, 0.3, flow_head=5.0, roughness=1e6, headloss="H-W")
    net = hydronet.load(path, wave_speed=1000.0)
    p_set, over = 120.0, 0.2

    def run(opening_time):
        sim = hydronet.Transient(net, dt=0.001, duration=6.0, friction="none")
        sim.close_valve("V1", start=0.5, duration=0.0)
        if opening_time is not None:
            sim.add_relief_valve("J1", set_pressure=p_set, capacity=capacity,
                                 overpressure=over, opening_time=opening_time,
                                 closing_time=0.5)
        return sim.run()

    bare, fast, slow = run(None), run(0.0), run(0.05)
    h0, q0 = fast.head["J1"].iloc[0], fast.flow["P1"].iloc[0]
    b = 1000.0 / (G * math.pi * 0.3**2 / 4)
    p_full = p_set * (1 + over)
    k_rv = capacity / math.sqrt(p_full)
    lo, hi = p_set, h0 + b * q0
    for _ in range(200):  # bisection of h - H0 - B(Q0 - q_rv(h)) (increasing in h)
        mid = 0.5 * (lo + hi)
        tau = min(1.0, (mid - p_set) / (p_full - p_set))
        g = mid - h0 - b * (q0 - k_rv * tau * math.sqrt(mid))
        lo, hi = (mid, hi) if g < 0 else (lo, mid)
    plateau = fast.head["J1"].loc[0.502:0.5 + 2.0 - 0.005]
    assert bare.head["J1"].max() > 1.5 * p_full
    assert plateau.max() == pytest.approx(mid, rel=1e-6)
    assert plateau.min() == pytest.approx(mid, rel=1e-6)
    assert slow.head["J1"].loc[0.5:0.6].max() > plateau.max() + 5.0
    for res in (fast, slow):
        opening = res.surge[("J1", "opening")]
        assert opening.max() > 0.3
        assert res.surge[("J1", "flow")].min() >= 0.0
    # below its set pressure the valve closes at its closing speed (0.5 s full stroke)
    opening = fast.surge[("J1", "opening")].to_numpy()
    below = (fast.head["J1"] < p_set - sd.RELIEF_BAND * (p_full - p_set)).to_numpy()[1:]
    expected = np.maximum(opening[:-1] - 0.001 / 0.5, 0.0)
    assert below.sum() > 100
    np.testing.assert_allclose(opening[1:][below], expected[below], atol=1e-12)


def test_one_way_tank_feeds_only(tmp_path):
    """Pump trip with a one-way tank (surface 5 m below the steady discharge head): it
    feeds the main during the down-surge (flow ≤ 0 into it at every step), never fills,
    and its level falls by the volume fed / area."""
    net = _pump_line(tmp_path)
    h0 = float(hydronet.steady(net).head["J1"])
    sim = hydronet.Transient(net, dt=0.002, duration=8.0)
    sim.trip_pump("PU1", at=0.5)
    sim.add_one_way_tank("J1", level=h0 - 5.0, area=2.0, depth=3.0)
    res = sim.run()
    q = res.surge[("J1", "flow")]
    level = res.surge[("J1", "level")]
    assert q.max() <= 0.0 and q.min() < -0.01
    fed = -np.trapezoid(q.to_numpy(), q.index.to_numpy())
    assert level.iloc[0] - level.iloc[-1] == pytest.approx(fed / 2.0, rel=1e-3)


def test_devices_start_at_rest(tmp_path):
    net = _pump_line(tmp_path)
    sim = hydronet.Transient(net, dt=0.002, duration=1.0)
    sim.add_air_vessel("J1", volume=2.0, gas_volume=1.0, area=1.0, exponent=1.2)
    sim.add_surge_tank("M", area=1.0)
    res = sim.run()
    assert np.abs(res.head - res.head.iloc[0]).to_numpy().max() < 1e-9


def test_devices_from_cards(tmp_path):
    """Every bundled device card loads; a card places its device with overrides."""
    from hydronet.network.catalogue import catalogue

    cards = {c.id: c for c in catalogue().values() if c.model in sd.KINDS}
    assert {c.model for c in cards.values()} == set(sd.KINDS)
    net = _pump_line(tmp_path)
    vessel = next(c for c in cards.values() if c.model == "air_vessel")
    sim = hydronet.Transient(net, dt=0.002, duration=0.5)
    sim.add_air_vessel("J1", card=vessel.id, gas_volume_m3=0.5 * vessel.params["volume_m3"])
    res = sim.run()
    assert res.surge[("J1", "gas_volume")].iloc[0] == pytest.approx(
        0.5 * vessel.params["volume_m3"])


def test_nodal_admittance():
    """Y(ω) of a surge tank is jωA_s (no loss); of an air vessel jωC_v with
    C_v = 1/(1/A_v + n h_abs/∀); a shut relief valve admits nothing."""
    w = np.array([0.1, 1.0, 10.0])
    np.testing.assert_allclose(sd.nodal_admittance(w, "surge_tank", area=2.0), 2j * w)
    c_v = 1.0 / (1.0 / 1.5 + 1.2 * 40.0 / 0.8)
    np.testing.assert_allclose(
        sd.nodal_admittance(w, "air_vessel", gas_volume=0.8, gas_head_abs=40.0,
                            exponent=1.2, vessel_area=1.5), 1j * w * c_v)
    assert np.all(sd.nodal_admittance(w, "relief_valve") == 0.0)


def test_bad_device_input(tmp_path):
    net = _pump_line(tmp_path)
    sim = hydronet.Transient(net, dt=0.002, duration=0.5)
    with pytest.raises(InputError, match="R1"):
        sim.add_surge_tank("R1", area=1.0)
    with pytest.raises(InputError, match="area_m2"):
        sim.add_surge_tank("J1", area=-1.0)
    sim.add_surge_tank("J1", area=1.0)
    with pytest.raises(InputError, match="already"):
        sim.add_air_vessel("J1", volume=1.0, gas_volume=0.5, area=1.0, exponent=1.2)
    sim2 = hydronet.Transient(net, dt=0.002, duration=0.5)
    sim2.add_relief_valve("J1", set_pressure=1.0, capacity=0.1, overpressure=0.1,
                          opening_time=0.0, closing_time=0.0)
    with pytest.raises(InputError, match="set pressure"):
        sim2.run()


def _hump_line(tmp_path):
    """The pump line of test_pumps with its mid-point M raised to 42 m (5 m of pressure)."""
    body = """
[JUNCTIONS]
S 0 0
J1 0 0
M 42 0
[RESERVOIRS]
R1 10
R2 45
[PIPES]
P0 R1 S 10 400 0.05 0 Open
P1 J1 M 1000 400 0.05 0 Open
P2 M R2 1000 400 0.05 0 Open
[PUMPS]
PU1 S J1 HEAD C1
[CURVES]
C1 100 50
"""
    path = write_inp(tmp_path, "hump", body)
    path.with_suffix(".toml").write_text(
        "[pumps.PU1]\ninertia_kg_m2 = 1.5\nrated_speed_rpm = 1480.0\nefficiency = 0.8\n")
    return hydronet.load(path, wave_speed=1000.0)


def test_air_valve_admits_air_and_obeys_its_laws(tmp_path):
    """Pump trip: without protection the summit M falls 39 m below atmospheric (the column
    would part); an air valve there (50 mm inflow, 5 mm outflow orifice, Cd 0.6) holds it
    above -1.5 m. At every step the trapped air obeys p ∀ = m R T (1e-9) and its mass
    grows by dt·ṁ(p) of the isentropic orifice law at the step's pressure (1e-9)."""
    from hydronet.units import RHO_WATER

    net = _hump_line(tmp_path)
    results = []
    for valve in (False, True):
        sim = hydronet.Transient(net, dt=0.002, duration=6.0)
        sim.trip_pump("PU1", at=0.5)
        if valve:
            sim.add_air_valve("M", inflow_diameter=0.05, outflow_diameter=0.005,
                              discharge_coefficient=0.6)
        results.append(sim.run())
    bare, res = results
    assert (bare.head["M"] - 42.0).min() < -30.0
    assert (res.head["M"] - 42.0).min() > -1.5
    p = (RHO_WATER * G * (res.head["M"] - 42.0) + sd.P_ATM).to_numpy()
    vol = res.surge[("M", "air_volume")].to_numpy()
    mass = res.surge[("M", "air_mass")].to_numpy()
    assert mass.max() > 0.1  # a real pocket (kg of air)
    np.testing.assert_allclose(p * vol, mass * sd.R_AIR * 293.15, rtol=1e-9, atol=1e-12)
    ca_in, ca_out = 0.6 * math.pi * 0.05**2 / 4, 0.6 * math.pi * 0.005**2 / 4
    inflow = np.array([sd.air_mass_flow(pk, ca_in, ca_out, 293.15) for pk in p[1:]])
    expected = np.maximum(mass[:-1] + 0.002 * inflow, 0.0)
    np.testing.assert_allclose(mass[1:], expected, rtol=1e-9, atol=1e-12)


def test_air_vessel_that_drains_gives_no_more_water(tmp_path):
    """A vessel too small for the trip (0.3 m³, 0.2 m³ of gas) drains: its gas never
    exceeds the vessel's volume and the run stays stable."""
    net = _pump_line(tmp_path)
    sim = hydronet.Transient(net, dt=0.002, duration=8.0)
    sim.trip_pump("PU1", at=0.5)
    sim.add_air_vessel("J1", volume=0.3, gas_volume=0.2, area=0.3, exponent=1.2)
    gas = sim.run().surge[("J1", "gas_volume")]
    assert gas.max() == pytest.approx(0.3, rel=1e-9)
    assert gas.max() <= 0.3 * (1 + 1e-12)


def test_cli_places_devices_and_models(tmp_path, capsys):
    """`hydronet surge ... --device NODE=CARD,key=value --friction --cavitation` runs the
    models and the device from the catalogue and writes its table."""
    import pandas as pd

    from hydronet.cli import main

    net_path = tmp_path / "line.inp"
    valve_line(tmp_path, 1000.0, 0.3, flow_head=5.0, name="line")
    code = main(["surge", str(net_path), "--close", "V1", "--start", "0.2", "--duration",
                 "0.05", "--tend", "1.0", "--dt", "0.002", "--friction", "brunone",
                 "--cavitation", "dvcm", "--device", "J1=relief-valve-dn100,set_pressure_m=110",
                 "--out", str(tmp_path / "out"), "--no-progress"])
    assert code == 0
    surge = pd.read_parquet(tmp_path / "out" / "surge.parquet")
    assert surge["J1/opening"].max() > 0.0
    assert "wrote" in capsys.readouterr().out


def test_air_vessel_oscillation_matches_its_admittance(tmp_path):
    """Frictionless reservoir - 100 m pipe - air vessel; a 5 L/s demand beside it stops.
    The small mass oscillation has the period 2π sqrt(L C_v/(g A_p)) within 1 %, with the
    compliance C_v = Y(ω)/(jω) of the vessel's frequency view (nodal_admittance): the time
    and frequency laws agree."""
    L, D = 100.0, 0.5
    a_p = math.pi * D**2 / 4
    path = write_inp(tmp_path, "vessel_line", "[JUNCTIONS]\nJ1 0 5\n[RESERVOIRS]\nR1 100\n"
                     f"[PIPES]\nP1 R1 J1 {L} {D * 1000} 1e6 0 Open\n", headloss="H-W")
    net = hydronet.load(path, wave_speed=1000.0)
    sim = hydronet.Transient(net, dt=0.01, duration=30.0, friction="none")
    sim.add_air_vessel("J1", volume=2.0, gas_volume=1.0, area=1.0, exponent=1.2)
    sim.demand_schedule("J1", [1.0, 1.0], [0.005, 0.0])
    res = sim.run()
    gas_head = res.surge[("J1", "gas_head")].iloc[0]
    c_v = (sd.nodal_admittance(1.0, "air_vessel", gas_volume=1.0, gas_head_abs=gas_head,
                               exponent=1.2, vessel_area=1.0) / 1j).real
    h = res.head["J1"]
    y = (h - h.iloc[-400:].mean()).to_numpy()
    periods = np.diff(_crossings(y, h.index.to_numpy()))
    assert len(periods) >= 4
    assert np.mean(periods) == pytest.approx(2 * math.pi * math.sqrt(L * c_v / (G * a_p)),
                                             rel=0.01)
