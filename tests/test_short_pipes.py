"""Short pipes lumped as rigid columns (``hydronet.elements.rigid_column``).

A pipe whose best whole number of segments at the run's dt would adjust its wave speed
beyond the tolerance (±5 %) is a rigid column between its end nodes, its compliance
g A L / a² half at each end node. The analytic checks use the rigid-water-column theory
(Wylie & Streeter 1993, §1.5: flow establishment in a pipe; ch. 10: the mass oscillation
of a surge tank, period 2π sqrt(L A_s / (g A))); the network checks compare the envelope
at the automatic dt with a run at a dt fine enough to need no treatment.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import hydronet
from hydronet.elements import rigid_column
from hydronet.elements.registry import JUNCTION, RESERVOIR, RIGID
from hydronet.transient import grid as grid_law
from hydronet.transient import kernels as K
from hydronet.units import G

from .conftest import first_advance_arguments, valve_line, write_inp


def _two_reservoirs(tmp_path, length=5.0, diameter=0.1, h1=101.0, h2=100.0):
    """R1 (head h1) - P1 - J1 - P2 - R2 (head h2): two pipes of ``length``/2 each between
    two reservoirs (Darcy–Weisbach, 0.05 mm; EPANET needs a junction)."""
    half = length / 2.0
    body = (f"[JUNCTIONS]\nJ1 0 0\n[RESERVOIRS]\nR1 {h1}\nR2 {h2}\n[PIPES]\n"
            f"P1 R1 J1 {half} {diameter * 1000} 0.05 0 Open\n"
            f"P2 J1 R2 {half} {diameter * 1000} 0.05 0 Open\n")
    return hydronet.load(write_inp(tmp_path, "two_reservoirs", body), wave_speed=1000.0)


def test_flow_establishment_follows_the_rigid_column_law(tmp_path):
    """R1 - 2 × 2.5 m of DN100 - R2 at dt 10 ms (one segment would need the wave speed
    quadrupled: both lumped). R1's head steps up by 1 m: the column accelerates as
    I dQ/dt = ΔH - R Q|Q| (I = L/(gA) of the 5 m, R the two pipes' steady R), whose
    answer is Q(t) = Q∞ tanh(t/τ + artanh(Q0/Q∞)), Q∞ = sqrt(ΔH/R), τ = I/sqrt(ΔH R)
    (Wylie & Streeter 1993, §1.5, establishment of flow; the junction's compliance,
    3.9e-7 m², takes a negligible flow). The head jumps within one step, so the start of
    the acceleration is known to dt/2: (dt/2)/τ = 0.3 % of the change (τ = 1.7 s); BDF2's
    own error is second order, (dt/τ)² ≈ 4e-5. The test allows 1 % of Q∞ - Q0 (0.54 %
    measured) and 0.1 % of Q∞ at the end, once the flow has settled."""
    net = _two_reservoirs(tmp_path)
    sim = hydronet.Transient(net, dt=0.01, duration=8.0, allow_coarse=True,
                             short_pipes="lump")
    sim.reservoir_step("R1", at=0.5, delta=1.0)
    res = sim.run()
    sp = res.stats["short_pipes"]
    assert sp["lumped"] == {"pipes": 2, "length_m": 5.0}
    assert sp["lumped_pipes"] == ["P1", "P2"]
    assert res.stats["n_points"] == 0  # no pipe left on the grid
    q = res.flow["P1"]
    q0 = float(q.iloc[0])
    state = hydronet.steady(net)
    r = (101.0 - 100.0) / (q0 * abs(q0))  # the pipes' R from their steady loss, as assembled
    assert q0 == pytest.approx(float(state.flow["P1"]), rel=1e-12)
    dh = 2.0
    q_inf = math.sqrt(dh / r)
    inert = rigid_column.inertance(5.0, 0.1)
    tau = inert / math.sqrt(dh * r)
    t = q.index.to_numpy() - 0.5
    after = t > 0.0
    exact = q_inf * np.tanh(t[after] / tau + math.atanh(q0 / q_inf))
    error = np.abs(q.to_numpy()[after] - exact)
    assert error.max() < 0.01 * (q_inf - q0), error.max() / (q_inf - q0)
    assert abs(q.iloc[-1] - q_inf) < 1e-3 * q_inf
    assert (res.flow_end["P1"] == q).all()  # one flow through a rigid column
    # its envelope is its end nodes': R1 (held at 101 m, then 102 m) and J1
    env = res.pipe_envelope
    assert env.at["P1", "head_max"] == pytest.approx(102.0)
    assert env.at["P1", "x_head_max"] == 0.0
    assert env.at["P1", "head_min"] == pytest.approx(res.envelope.at["J1", "head_min"])
    assert list(env.index) == ["P1", "P2"]


def test_surge_tank_mass_oscillation_period(tmp_path):
    """R1 - 2 × 2.5 m of DN200 (lumped at dt 10 ms) - tank T1 of 0.5 m diameter,
    frictionless, at rest (the tank's level at the reservoir's head; EPANET needs the
    junction between the pipes). R1 steps up by 1 m at 0.1 s: the
    level oscillates about the new head with the period 2π sqrt(L A_s/(g A)) = 11.2 s
    (Wylie & Streeter 1993, ch. 10, frictionless mass oscillation; the column's compliance,
    7.7e-7 m² at the tank, is 4e-6 of its plan area). BDF2 changes the period by a
    relative O((ω dt)²) = 3e-5 (ω dt = 0.0056) and hardly damps it; the crossings are
    interpolated between steps: the test allows 0.1 % (9e-6 measured); the amplitude 1 m
    within 1 % over the first period (0.44 % measured: the junction's own fast mode, damped,
    takes a little of the energy the step puts in)."""
    body = ("[JUNCTIONS]\nJ1 95 0\n[RESERVOIRS]\nR1 100\n[TANKS]\nT1 90 10 0 20 0.5 0\n"
            "[PIPES]\nP1 R1 J1 2.5 200 0.05 0 Open\nP2 J1 T1 2.5 200 0.05 0 Open\n")
    net = hydronet.load(write_inp(tmp_path, "surge_tank", body), wave_speed=1000.0)
    sim = hydronet.Transient(net, dt=0.01, duration=25.0, allow_coarse=True,
                             friction="none", short_pipes="lump")
    sim.reservoir_step("R1", at=0.1, delta=1.0)
    res = sim.run()
    assert res.stats["short_pipes"]["lumped_pipes"] == ["P1", "P2"]
    level = res.head["T1"] - 101.0
    t = level.index.to_numpy()
    y = level.to_numpy()
    up = np.flatnonzero((y[:-1] < 0.0) & (y[1:] >= 0.0))
    crossing = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    period = np.diff(crossing)
    area, tank_area = math.pi * 0.2**2 / 4.0, math.pi * 0.5**2 / 4.0
    expected = 2.0 * math.pi * math.sqrt(5.0 * tank_area / (G * area))
    assert len(period) >= 1
    assert period[0] == pytest.approx(expected, rel=1e-3)
    first = (t > 0.1) & (t < 0.1 + expected)
    assert -y[first].min() == pytest.approx(1.0, rel=0.01)
    assert y[first].max() == pytest.approx(1.0, rel=0.01)


def test_mass_oscillation_through_chains_of_sections(tmp_path):
    """The surge-tank check with pipes of 27.5 m (2.75 segments at dt 10 ms: 3 segments
    adjust the wave speed by -8.3 %, so each is lumped as a chain of 3 sections, joined at
    two virtual nodes, that the cluster Newton eliminates along the chain): the level's
    period is 2π sqrt(L A_s/(g A)) with L = 55 m, 37.2 s (Wylie & Streeter 1993, ch. 10;
    the pipes' compliance, 1.7e-5 m², is 9e-5 of the tank's plan area). Allowed 0.1 % of
    the period and 1 % of the 1 m amplitude, as for the single sections."""
    body = ("[JUNCTIONS]\nJ1 95 0\n[RESERVOIRS]\nR1 100\n[TANKS]\nT1 90 10 0 20 0.5 0\n"
            "[PIPES]\nP1 R1 J1 27.5 200 0.05 0 Open\nP2 J1 T1 27.5 200 0.05 0 Open\n")
    net = hydronet.load(write_inp(tmp_path, "surge_tank_chains", body), wave_speed=1000.0)
    sim = hydronet.Transient(net, dt=0.01, duration=50.0, allow_coarse=True,
                             friction="none")
    sim.reservoir_step("R1", at=0.1, delta=1.0)
    res = sim.run()
    sp = res.stats["short_pipes"]
    assert sp["treatment"] == "lump"  # the default
    assert sp["lumped_pipes"] == ["P1", "P2"]
    assert sp["lumped_sections"] == 6
    assert sp["largest_cluster"]["solved"] == 3  # R1, J1, T1: the chains eliminated
    level = res.head["T1"] - 101.0
    t = level.index.to_numpy()
    y = level.to_numpy()
    up = np.flatnonzero((y[:-1] < 0.0) & (y[1:] >= 0.0))
    crossing = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    area, tank_area = math.pi * 0.2**2 / 4.0, math.pi * 0.5**2 / 4.0
    expected = 2.0 * math.pi * math.sqrt(55.0 * tank_area / (G * area))
    assert len(crossing) >= 2
    assert crossing[1] - crossing[0] == pytest.approx(expected, rel=1e-3)
    first = (t > 0.1) & (t < 0.1 + expected)
    assert -y[first].min() == pytest.approx(1.0, rel=0.01)
    assert y[first].max() == pytest.approx(1.0, rel=0.01)


def test_compliance_half_at_each_end(tmp_path):
    """R1 - 5 m of DN100 (lumped at dt 10 ms) - dead-end junction J1. R1 steps up by 1 m:
    once the column's own mode has died out (BDF2 damps it) J1 stands at the new head and
    the volume that passed through the column is the compliance of the pipe's far half,
    (g A L / (2 a²)) ΔH (continuity ∂H/∂t + (a²/(gA)) ∂Q/∂x = 0 integrated over the half
    at J1; the half at the reservoir is fed by the reservoir). BDF2's storage terms sum
    to cap (H_end - H_start) exactly once the heads are steady: the test allows 1e-6."""
    body = ("[JUNCTIONS]\nJ1 0 0\n[RESERVOIRS]\nR1 100\n[PIPES]\n"
            "P1 R1 J1 5 100 0.05 0 Open\n")
    net = hydronet.load(write_inp(tmp_path, "dead_end", body), wave_speed=1000.0)
    sim = hydronet.Transient(net, dt=0.01, duration=3.0, allow_coarse=True,
                             short_pipes="lump")
    sim.reservoir_step("R1", at=0.1, delta=1.0)
    res = sim.run()
    q = res.flow["P1"].to_numpy()
    assert res.head["J1"].iloc[-1] == pytest.approx(101.0, abs=1e-6)
    volume = float(q[1:].sum() * 0.01)  # each step's flow over its step
    half = 0.5 * G * (math.pi * 0.1**2 / 4.0) * 5.0 / 1000.0**2
    assert half == pytest.approx(0.5 * rigid_column.compliance(5.0, 0.1, 1000.0))
    assert volume == pytest.approx(half * 1.0, rel=1e-6)


def test_no_short_pipe_runs_bit_identically(tmp_path):
    """A network whose pipes all fit the grid within the tolerance runs bit for bit the
    same with the treatment on and off (nothing is lumped; the grid, the assembly and the
    kernels take the same path)."""
    net = hydronet.load(valve_line(tmp_path))
    runs = []
    for mode in ("lump", "adjust"):
        sim = hydronet.Transient(net, duration=2.0, short_pipes=mode)
        sim.close_valve("V1", start=0.1, duration=0.5)
        runs.append(sim.run())
    a, b = runs
    assert a.stats["short_pipes"]["lumped"]["pipes"] == 0
    for name in ("head", "flow", "flow_end", "envelope", "pipe_envelope", "points"):
        left, right = getattr(a, name), getattr(b, name)
        assert left.columns.equals(right.columns)
        assert np.array_equal(left.select_dtypes("number").to_numpy(),
                              right.select_dtypes("number").to_numpy()), name


def _copied(family):
    return type(family)(*[f.copy() if isinstance(f, np.ndarray) else f for f in family])


def test_clusters_of_lumped_pipes_alone_solve_as_the_general_newton(net3, monkeypatch):
    """``kernels._solve_lumped_clusters`` (the lean path for clusters of lumped pipes
    alone, fields bound once a step) gives the heads and flows of ``solve_cluster`` (the
    general Newton) for every such cluster of Net3 at dt 0.02 s, and leaves the other
    clusters alone, from the same state with the pipes' characteristics moved by 0.1 L/s so the
    Newton has work: to 1e-12 m and 1e-15 m³/s, a hundredth of the Newton's tolerance
    (measured: the same to the bit, as are Net3's and ky10's 20 s pump-trip runs)."""
    engine = first_advance_arguments(hydronet.Transient(net3, dt=0.02, duration=1.0),
                                     monkeypatch)[3]
    cl, dt = engine.clusters, 0.02
    kinds, cap = engine.nodes.type, engine.nodes.cap

    def lumped_alone(c):  # the clusters the lean path takes (kernels._lumped_only)
        nodes = cl.nodes[cl.noff[c]:cl.noff[c + 1]]
        devices = cl.devs[cl.doff[c]:cl.doff[c + 1]]
        return bool((engine.devices.type[devices] == RIGID).all()
                    and (engine.devices.cv[devices] == 0).all()
                    and ((kinds[nodes] == RESERVOIR)
                         | ((kinds[nodes] == JUNCTION) & (cap[nodes] > 0))).all())

    lumped = [c for c in range(len(cl.noff) - 1) if lumped_alone(c)]
    others = [c for c in range(len(cl.noff) - 1) if not lumped_alone(c)]
    assert len(lumped) >= 3 and others
    general_nodes, general_devices = _copied(engine.nodes), _copied(engine.devices)
    lean_nodes, lean_devices = _copied(engine.nodes), _copied(engine.devices)
    for nodes in (general_nodes, lean_nodes):
        nodes.Cn[:] += 1e-4
    n_nodes = len(engine.nodes.H)
    for c in lumped:
        scratch = K.scratch_for(cl.size, cl.solved, n_nodes, engine.pilots.z)
        assert K.solve_cluster(c, dt, dt, general_nodes, general_devices, cl, engine.surge,
                               engine.models, scratch)
    scratch = K.scratch_for(cl.size, cl.solved, n_nodes, engine.pilots.z)
    assert K._solve_lumped_clusters(dt, lean_nodes, lean_devices, cl, engine.surge,
                                    scratch) == -1
    nodes = np.concatenate([cl.nodes[cl.noff[c]:cl.noff[c + 1]] for c in lumped])
    devices = np.concatenate([cl.devs[cl.doff[c]:cl.doff[c + 1]] for c in lumped])
    moved = np.abs(lean_nodes.H[nodes] - engine.nodes.H[nodes]).max()
    assert moved > 1e-3  # the solve did move the heads
    np.testing.assert_allclose(lean_nodes.H[nodes], general_nodes.H[nodes], rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(lean_devices.Q[devices], general_devices.Q[devices], rtol=0,
                               atol=1e-15)
    np.testing.assert_array_equal(lean_nodes.out[nodes], general_nodes.out[nodes])
    untouched = np.concatenate([cl.nodes[cl.noff[c]:cl.noff[c + 1]] for c in others])
    np.testing.assert_array_equal(lean_nodes.H[untouched], engine.nodes.H[untouched])


def test_stats_count_pipes_and_length_of_each_treatment(net3):
    """Net3 at 5 ms: the treatments partition the pipes and their length; at the same dt
    without lumping the lumped pipes are the ones beyond the tolerance."""
    length = net3.pipes["length"]
    lump = grid_law.make_grid(length, net3.pipes["wave_speed"], 0.005, lump=True)
    adjust = grid_law.make_grid(length, net3.pipes["wave_speed"], 0.005)
    t = lump.treatments(length, closed=["330"])
    assert t["moc_exact"]["pipes"] + t["moc_adjusted"]["pipes"] + t["lumped"]["pipes"] + \
        t["closed"]["pipes"] == len(length)
    total = t["moc_exact"]["length_m"] + t["moc_adjusted"]["length_m"] + \
        t["lumped"]["length_m"] + t["closed"]["length_m"]
    assert total == pytest.approx(float(length.sum()))
    assert t["beyond_tolerance"]["pipes"] == 0
    assert sorted(lump.lumped_pipes) == sorted(adjust.exceeding.index)
    assert lump.max_adjustment <= 0.05 < adjust.max_adjustment
    assert lump.n_points == adjust.n_points - int(
        (adjust.segments[lump.lumped_pipes] + 1).sum())


@pytest.mark.parametrize(("column", "value", "what"), [
    ("length", 0.0, "length"), ("length", math.nan, "length"),
    ("wave_speed", math.inf, "wave speed"), ("diameter", 0.0, "diameter"),
    ("diameter", math.nan, "diameter")])
def test_a_pipe_without_a_treatment_is_an_input_error(tmp_path, column, value, what):
    """A pipe of zero or non-finite length, wave speed or diameter (set after loading,
    where the .inp reader's checks do not see it) has no grid and no lumped column: an
    InputError naming the pipe and the quantity."""
    net = hydronet.load(valve_line(tmp_path))
    net.pipes.loc["P1", column] = value
    with pytest.raises(hydronet.InputError, match=f"pipe 'P1' has {what}"):
        sim = hydronet.Transient(net, dt=0.01, duration=1.0)
        sim.close_valve("V1", start=0.1, duration=0.5)
        sim.run()


def test_short_pipes_option_is_checked(tmp_path):
    net = hydronet.load(valve_line(tmp_path))
    with pytest.raises(hydronet.InputError, match="short_pipes must be one of"):
        hydronet.Transient(net, duration=1.0, short_pipes="merge")


def _envelope_errors(net, pumps, duration, dt_fine):
    """Largest |Δ head_max|, |Δ head_min| over the nodes [m] of the automatic dt's
    envelope against ``dt_fine``'s (no pipe beyond ±5 % there: nothing lumped), with the
    treatment and without, and the surge (max over nodes of |h - h0| on the fine grid)."""
    state = hydronet.steady(net)

    def envelope(**options):
        sim = hydronet.Transient(net, duration=duration, steady_state=state, **options)
        for pump in pumps:
            sim.trip_pump(pump, at=0.1)
        res = sim.record(nodes=[], links=[]).run()
        return res.envelope, res.stats["short_pipes"]

    fine, fine_stats = envelope(dt=dt_fine, short_pipes="adjust")
    assert fine_stats["beyond_tolerance"]["pipes"] == 0
    h0 = fine["head_initial"]
    surge = float(np.maximum(fine["head_max"] - h0, h0 - fine["head_min"]).max())
    errors = {}
    for mode in ("lump", "adjust"):
        env, stats = envelope(short_pipes=mode)
        errors[mode] = max(float((env["head_max"] - fine["head_max"]).abs().max()),
                           float((env["head_min"] - fine["head_min"]).abs().max()))
        errors[mode + "_stats"] = stats
    return errors, surge


def test_net3_pump_trip_envelope_matches_a_fine_grid(net3):
    """Net3, pump 335 trips at 0.1 s, 2 s: at the automatic dt (2.6 ms; pipes 275 and 333
    lumped, 330 too short as well but closed) every node's head envelope is within 0.5 m
    (or 2 % of the
    surge) of a run at dt = 0.254 ms, the two shortest pipes' travel time, at which every
    pipe's wave speed is within 0.1 % (issue 13's criterion). Measured in a 5 s run:
    < 1 mm with the treatment; the same automatic dt with the two pipes' wave speeds
    adjusted instead (-90 % and +14 %) is off by 0.11 m at node 60."""
    errors, surge = _envelope_errors(net3, ["335"], 2.0, 0.000254)
    assert errors["lump_stats"]["lumped"]["pipes"] == 2
    assert errors["lump_stats"]["lumped_pipes"] == ["275", "333"]
    assert errors["lump_stats"]["closed"]["pipes"] == 1  # pipe 330
    assert errors["adjust_stats"]["beyond_tolerance"]["pipes"] == 2
    assert errors["lump"] < max(0.5, 0.02 * surge)
    assert errors["lump"] < errors["adjust"]


def test_ky10_pump_trip_envelope_matches_a_fine_grid(ky10):
    """ky10, every running pump trips at 0.1 s, 0.6 s: at the automatic dt (1.78 ms; 68 pipes
    lumped) every node's head envelope is within 0.5 m (or 2 % of the surge) of a run at
    dt = 0.3086 ms (half the shortest pipe's travel time: every pipe within ±4.7 %, none
    lumped). Measured in a 3 s run (surge 58.8 m): 0.69 m with the treatment, 0.52 m with
    the 68 pipes' wave speeds adjusted instead (-65 % to +45 %), both at J-649, whose pipe
    is on the grid; the fine run costs 1.2 M points."""
    running = [p for p in ky10.pumps.index if hydronet.steady(ky10).flow[p] > 0.0]
    errors, surge = _envelope_errors(ky10, running, 0.6, 0.0003086)
    assert errors["lump_stats"]["lumped"]["pipes"] == 68
    assert errors["lump"] < max(0.5, 0.02 * surge), (errors["lump"], surge)
