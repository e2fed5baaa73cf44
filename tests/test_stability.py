"""Stability of a pilot-operated valve where it is installed (hydronet.frequency.stability):
the linear prediction against the transient engine, and the same valve stable on a short
test bench but unstable on the paper's regulating line (the paper's full-curtain ports);
the card as shipped stable on the line for every friction smoothing speed."""

import math

import pytest

import hydronet
from hydronet.frequency.stability import remedies, stability
from hydronet.transient.metrics import oscillation
from hydronet.units import mpa_to_head

from .conftest import bundled, write_inp

# A design that is unstable on the regulating line: the card as first calibrated to the
# paper's stable flows (the calibration that ignored stability, session 1), on the paper's
# full-curtain ports (a window as wide as the curtain π·50 mm, a pilot gain of π·d0: the
# card now ships a cage window and a V-port pilot, which the overrides put back).
UNSTABLE_DESIGN = {"orifice_diameter_m": 0.03969, "pilot_seat_diameter_m": 0.00601,
                   "main_damping_N_s_per_m": 147.6, "feed_restriction_diameter_m": 0.00229,
                   "pilot_damping_N_s_per_m": 200.0, "pilot_mass_kg": 0.2,
                   "control_chamber_volume_m3": 3.0e-4,
                   "main_port_width_m": math.pi * 0.050,
                   "pilot_port_gain_m2_per_m": math.pi * 0.00601}
VALVE_LOOP_FMAX = 40.0  # Hz: the valve's own loop mode (the search's default now covers
# what the grid carries, 490 Hz here; these tests are about the valve-loop mode)


def _line(**overrides):
    net = hydronet.load(bundled("regulating_line.inp"))
    net.cards["V_PILOT"] = net.cards["V_PILOT"].with_overrides(UNSTABLE_DESIGN | overrides,
                                                               "test")
    return net


def _bench(tmp_path, state):
    """The first design on a bench that holds the line's steady port pressures: 5 cm
    connections to two reservoirs at the heads of ``state``'s valve nodes."""
    path = write_inp(tmp_path, "bench", f"""
[JUNCTIONS]
J5  0  0
J6  0  0
[RESERVOIRS]
R_IN   {state.head['J5'] + 0.001:.4f}
R_OUT  {state.head['J6'] - 0.001:.4f}
[PIPES]
P_IN   R_IN  J5     0.05  50  0.05  0  Open
P_OUT  J6    R_OUT  0.05  50  0.05  0  Open
[VALVES]
V_PILOT  J5  J6  50  FCV  8.33  0
[TAGS]
LINK  V_PILOT  pilot-fcv-dn50
""")
    net = hydronet.load(path)
    net.cards["V_PILOT"] = net.cards["V_PILOT"].with_overrides(UNSTABLE_DESIGN, "test")
    return net


def _growth_in_moc(net, t0=0.15, t1=0.5):
    """Frequency [Hz] and growth rate [1/s] of the valve-flow oscillation that a 1 cm
    inlet-head blip starts (zero crossings and a log-linear fit of the peaks in the
    linear range t0..t1, where the amplitude is below 3 % of the flow)."""
    # allow_coarse: the rig's 1-2 m connector pipes take one or two segments at this dt
    # (wave speed -17 %); the pilot valve's oscillation (~30 Hz) does not see it
    sim = hydronet.Transient(net, dt=0.001, duration=t1 + 0.05, allow_coarse=True)
    sim.head_schedule("R_IN", [0.05, 0.06, 0.07], [71.5, 71.51, 71.5])
    q = sim.run().flow["V_PILOT"]
    assert (q - q.iloc[0]).loc[t0:t1].abs().max() < 0.03 * q.iloc[0]
    found = oscillation(q, t0, t1)
    return found.frequency_hz, found.growth_rate


def test_predicted_oscillation_matches_the_transient_engine():
    """The least-damped closed-loop pole of the valve on the regulating line predicts the
    oscillation the MOC engine grows from a small disturbance: frequency within 5 %, growth
    rate within 15 % (the linear model is the tangent of the same nonlinear laws; the
    remaining difference is the MOC's 1 ms time step and the peak-fit)."""
    net = _line()
    predicted = stability(net, "V_PILOT", fmax=VALVE_LOOP_FMAX)
    assert not predicted.stable
    # the argument principle, independent of the pole search, counts one conjugate pair
    assert predicted.unstable_count == 2
    assert type(predicted.stable) is bool  # plain data (a numpy bool broke the JSON report)
    frequency, growth = _growth_in_moc(net)
    assert growth > 0.0
    assert abs(predicted.frequency_hz - frequency) < 0.05 * frequency
    assert abs(predicted.growth_rate - growth) < 0.15 * growth


def test_stable_on_its_test_bench_unstable_on_the_line(tmp_path):
    """The same valve at the same port pressures: on a bench that holds its port pressures
    (5 cm connections to two reservoirs) it is stable, damping ratio ≈ 0.1; on the
    regulating line, whose 22.6 m of DN50 pipe give the water column an inertance
    L/(gA) ≈ 1170 s²/m², it is not.
    (Already 0.5 m connections make it unstable at 15 Hz: between about 4.5 and 17 Hz the
    valve's admittance has a negative real part, so any inertance whose resonance with the
    valve's apparent compliance falls in that band is driven.)"""
    line = _line()
    state = hydronet.steady(line)
    bench_net = _bench(tmp_path, state)
    on_bench = stability(bench_net, "V_PILOT", fmax=VALVE_LOOP_FMAX)
    on_line = stability(line, "V_PILOT", steady_state=state, fmax=VALVE_LOOP_FMAX)
    assert on_bench.stable and not on_line.stable
    assert on_bench.unstable_count == 0 and on_line.unstable_count == 2
    assert on_bench.damping_ratio > 0.05
    assert 5.0 < on_line.frequency_hz < 10.0


def test_remedies_name_a_stabilising_change():
    """The remedy table: a larger pilot seat (more pressure feedback on the pilot poppet)
    lowers the growth rate, as the linear analysis predicts and the designer can check."""
    table = remedies(_line(), "V_PILOT", keys=("pilot_seat_diameter_m",), factor=1.6,
                     fmax=VALVE_LOOP_FMAX)
    row = table.loc["pilot_seat_diameter_m"]
    assert row["growth_up"] < row["base"]


def test_stability_refuses_a_link_without_a_pilot_card():
    net = hydronet.load(bundled("regulating_line.inp"))
    with pytest.raises(hydronet.InputError, match="V_BALL"):
        stability(net, "V_BALL")
    with pytest.raises(hydronet.InputError, match="nope"):
        stability(net, "nope")


@pytest.mark.parametrize("mpa", [0.7, 1.6])
def test_card_is_stable_on_its_line_for_every_friction_smoothing(mpa):
    """The card as shipped (its window and V-port calibrated to the paper's figures under
    this constraint, examples/reproduce_paper.py) is small-signal stable on the regulating
    line at the inlet pressures 0.7 and 1.6 MPa whatever the friction smoothing speed ε
    between 0.1 and 10 mm/s (the smoothed friction's slope at rest, a viscous damping of
    (F_oring + F_stribeck)·2/(π·ε), is an artefact of the smoothing: the verdict must not
    hang on it), over the frequencies the grid carries (490 Hz at dt = 1 ms): no pole to
    the right of -0.3 1/s, none counted in the right half-plane."""
    net = hydronet.load(bundled("regulating_line.inp"))
    net.wn.get_node("R_IN").head_timeseries.base_value = mpa_to_head(mpa)
    state = hydronet.steady(net)
    card = net.cards["V_PILOT"]
    for eps in (1e-4, 1e-3, 1e-2):
        net.cards["V_PILOT"] = card.with_overrides({"friction_smoothing_m_per_s": eps}, "t")
        # dt = 1 ms, the grid of examples/reproduce_paper.py (the automatic dt is now
        # 0.1 ms, whose band reaches weakly growing kHz line modes: see docs/pilot-valve.md)
        verdict = stability(net, "V_PILOT", steady_state=state, dt=1e-3)
        assert verdict.stable and verdict.unstable_count == 0, (eps, verdict.verdict)
        assert verdict.growth_rate < -0.3, (eps, verdict.verdict)


def test_argument_principle_count_survives_a_network_resonance(tmp_path):
    """The valve of the first calibration on a bench of two 5 cm pipes, counted to 8 kHz:
    the pipes' quarter-wave resonance (6.65 kHz) puts a barely damped pole of the network's
    impedance next to the contour. A bug: the contour was traced keeping only the change of
    arg F per step small, stepped over the steep region and counted -2 poles (impossible);
    now each step keeps the change of log |F| small too, and the count is 0 (the bench is
    stable there: its least-damped mode is the valve's own at 16 Hz)."""
    import numpy as np

    from hydronet.elements import pilot_valve as pv
    from hydronet.frequency.admittance import NetworkAdmittance
    from hydronet.frequency.stability import unstable_count
    from hydronet.units import G

    line = _line()
    state = hydronet.steady(line)
    bench = _bench(tmp_path, state)
    rest_state = hydronet.steady(bench)
    card = bench.cards["V_PILOT"]
    par = pv.parameters(card.model, card.params)
    p1 = pv.pressure_of(rest_state.head["J5"], 0.0, par)
    p2 = pv.pressure_of(rest_state.head["J6"], 0.0, par)
    model = pv.linearise(par, rest_state.pilots["V_PILOT"], p1, p2)
    rest = NetworkAdmittance(bench, rest_state, without=["V_PILOT"])
    count = unstable_count(lambda s: pv.port_admittance(model, s, par[pv.RHO] * G),
                           lambda s: rest.impedance_matrix(["J5", "J6"], s), 8000.0,
                           open_loop_poles=np.linalg.eigvals(model[0]))
    assert count == 0
