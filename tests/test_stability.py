"""Stability of a pilot-operated valve where it is installed (hydronet.frequency.stability):
the linear prediction against the transient engine, and the same valve stable on a short
test bench but unstable on the paper's regulating line."""

import pytest

import hydronet
from hydronet.frequency.stability import remedies, stability
from hydronet.transient.metrics import oscillation

from .conftest import bundled, write_inp

# A design that is unstable on the regulating line: the card as first calibrated to the
# paper's stable flows (the calibration that ignored stability, session 1).
UNSTABLE_DESIGN = {"orifice_diameter_m": 0.03969, "pilot_seat_diameter_m": 0.00601,
                   "main_damping_N_s_per_m": 147.6, "feed_restriction_diameter_m": 0.00229,
                   "pilot_damping_N_s_per_m": 200.0, "pilot_mass_kg": 0.2,
                   "control_chamber_volume_m3": 3.0e-4}


def _line(**overrides):
    net = hydronet.load(bundled("regulating_line.inp"))
    net.cards["V_PILOT"] = net.cards["V_PILOT"].with_overrides(UNSTABLE_DESIGN | overrides,
                                                               "test")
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
    predicted = stability(net, "V_PILOT")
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
    (5 cm connections to two reservoirs, as the paper's valve model assumes: its
    simplification (1)) it is stable, damping ratio ≈ 0.1; on the regulating line, whose
    23 m of DN50 pipe give the water column an inertance L/(gA) ≈ 1200 s²/m², it is not.
    (Already 0.5 m connections make it unstable at 15 Hz: between about 4.5 and 17 Hz the
    valve's admittance has a negative real part, so any inertance whose resonance with the
    valve's apparent compliance falls in that band is driven.)"""
    line = _line()
    state = hydronet.steady(line)
    bench = write_inp(tmp_path, "bench", f"""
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
    bench_net = hydronet.load(bench)
    bench_net.cards["V_PILOT"] = bench_net.cards["V_PILOT"].with_overrides(UNSTABLE_DESIGN,
                                                                           "test")
    on_bench = stability(bench_net, "V_PILOT")
    on_line = stability(line, "V_PILOT", steady_state=state)
    assert on_bench.stable and not on_line.stable
    assert on_bench.unstable_count == 0 and on_line.unstable_count == 2
    assert on_bench.damping_ratio > 0.05
    assert 5.0 < on_line.frequency_hz < 10.0


def test_remedies_name_a_stabilising_change():
    """The remedy table: a larger pilot seat (more pressure feedback on the pilot poppet)
    lowers the growth rate, as the linear analysis predicts and the designer can check."""
    table = remedies(_line(), "V_PILOT", keys=("pilot_seat_diameter_m",), factor=1.6)
    row = table.loc["pilot_seat_diameter_m"]
    assert row["growth_up"] < row["base"]


def test_stability_refuses_a_link_without_a_pilot_card():
    net = hydronet.load(bundled("regulating_line.inp"))
    with pytest.raises(hydronet.InputError, match="V_BALL"):
        stability(net, "V_BALL")
    with pytest.raises(hydronet.InputError, match="nope"):
        stability(net, "nope")
