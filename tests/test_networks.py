"""Whole networks: a run with no event starts and stays at EPANET's state; continuity
holds at every junction at every step; halving dt barely moves a network event's peak.

Networks: EPANET's Net3 and KYPIPE's ky10 (as shipped with wntr), bundled in networks/.
"""

import numpy as np
import pytest

import hydronet

from .conftest import bundled

BIG_TANK_DIAMETER = 1.0e4  # m: a level change below 1e-6 m in 20 s in both networks


@pytest.mark.parametrize(("name", "dt"), [("Net3.inp", 0.002), ("ky10.inp", 0.002),
                                          ("Net6.inp", 0.005)])
def test_no_event_stays_at_epanet_state(name, dt):
    """No event, 20 s: heads at t = 0 equal EPANET's within 1 mm and never drift more than
    1 mm from them. (Net6 caught shut check-valve pipes starting off rest.)

    Real tanks fill and drain at their steady rates (ky10's T-9 falls 47 mm in 20 s, which
    is physics, not drift; ``test_junctions`` checks it), so here every tank is given a
    10 km diameter: the true answer is then at rest to 1e-6 m, and any motion is the
    engine's."""
    net = hydronet.load(bundled(name))
    for tank in net.nodes.index[net.nodes["type"] == "tank"]:
        net.nodes.loc[tank, "tank_diameter"] = BIG_TANK_DIAMETER
    state = hydronet.steady(net)
    res = hydronet.Transient(net, dt=dt, duration=20.0, steady_state=state).run()
    head0 = res.head.iloc[0]
    assert (head0 - state.head[head0.index]).abs().max() < 1e-3
    drift = (res.head - head0).abs().max()
    assert drift.max() < 1e-3, drift.idxmax()
    assert len(res.head) == round(20.0 / dt) + 1


def _junction_balance(net, res):
    """Residual of continuity at every junction and recorded step [m³/s]."""
    residual = -res.outflow.copy()
    for pid, row in net.pipes.iterrows():
        if row["start"] in residual:
            residual[row["start"]] -= res.flow[pid]
        if row["end"] in residual:
            residual[row["end"]] += res.flow_end.get(pid, 0.0)
    for table in (net.pumps, net.valves):
        for lid, row in table.iterrows():
            residual[row["start"]] -= res.flow[lid]
            residual[row["end"]] += res.flow[lid]
    junctions = net.nodes.index[net.nodes["type"] == "junction"]
    return residual[junctions]


def test_mass_balance_every_junction_every_step(net3):
    """Net3: pump 335 trips, pipe 101 closes at its end and a burst opens at junction 123:
    inflow - outflow - demand - leak = 0 at every junction and step, to 1e-9 m³/s. (Short
    pipes adjusted: a lumped pipe's end junction also stores its compliance's share,
    cap dH/dt, which this balance of flows does not count.)"""
    sim = hydronet.Transient(net3, dt=0.005, duration=10.0, demand_model="orifice",
                             short_pipes="adjust")
    sim.trip_pump("335", at=1.0)
    sim.close_valve("101", start=2.0, duration=1.0)
    sim.burst("123", start=1.5, duration=0.5, coeff=0.01)
    res = sim.run()
    assert np.abs(_junction_balance(net3, res).to_numpy()).max() < 1e-9
    assert res.flow["101"].iloc[-1] == pytest.approx(0.0, abs=1e-12) or \
        res.flow_end["101"].iloc[-1] == pytest.approx(0.0, abs=1e-12)
    assert (res.envelope["head_max"] - res.envelope["head_min"]).max() > 1.0


def test_halving_dt_changes_peak_by_less_than_one_percent(net3):
    """Net3, pump 335 trips at 1 s: the largest surge amplitude (max over nodes of
    head_max - H0 and H0 - head_min) changes by < 1 % from dt = 4 ms to 2 ms."""
    amplitudes = []
    for dt in (0.004, 0.002):
        sim = hydronet.Transient(net3, dt=dt, duration=15.0)
        sim.trip_pump("335", at=1.0).record(nodes=[], links=[])
        res = sim.run()
        env = res.envelope
        h0 = hydronet.steady(net3).head[env.index]
        amplitudes.append(max((env["head_max"] - h0).max(), (h0 - env["head_min"]).max()))
    assert amplitudes[0] > 5.0
    assert abs(amplitudes[1] - amplitudes[0]) / amplitudes[1] < 0.01
