"""The automatic time step: accurate envelopes, the reason it gives, and the refusal of a
given dt that is too coarse.

Accuracy is measured the way a user checks convergence: the envelope (largest and
smallest head of every node) at the automatic dt against a run at half that dt. The
required agreement is 0.5 m, on pump trips in EPA's Net1 and Net3 and on a valve closure
in KYPIPE's ky10 (the pressure-reducing valve ~@RV-5, 11 L/s steady, whose 2 s closure
raises heads by up to 80 m). The old automatic dt (33.8 ms on Net3) moved Net3's envelope
by 15 m against a finer grid.
"""

import warnings

import pytest

import hydronet
from hydronet.network import time_step
from hydronet.transient import grid as grid_law
from hydronet.transient.assemble import assemble

from .conftest import bundled, valve_line

ENVELOPE_TOLERANCE = 0.5  # m: auto-dt envelope vs half dt


def _envelope_change(net, duration, event):
    """(automatic Transient, max |Δ| [m] of head_max and head_min of all nodes between the
    automatic dt and half of it)."""
    state = hydronet.steady(net)
    runs = []
    for dt in (None, "half"):
        sim = hydronet.Transient(net, dt=None if dt is None else runs[0][0].dt / 2,
                                 duration=duration, steady_state=state)
        event(sim)
        sim.record(nodes=[], links=[])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hydronet.HydronetWarning)
            runs.append((sim, sim.run().envelope[["head_max", "head_min"]]))
    change = (runs[0][1] - runs[1][1]).abs().to_numpy().max()
    return runs[0][0], float(change)


@pytest.mark.parametrize(("name", "duration", "what", "event"), [
    ("Net3.inp", 15.0, "trip of pump 335", lambda s: s.trip_pump("335", at=1.0)),
    ("Net1.inp", 30.0, "trip of pump 9", lambda s: s.trip_pump("9", at=1.0)),
    ("ky10.inp", 6.0, "closure of ~@RV-5", lambda s: s.close_valve("~@RV-5", 1.0, 2.0)),
])
def test_auto_dt_envelope_agrees_with_half_dt(name, duration, what, event):
    """The automatic dt's envelope is within 0.5 m of a run at half that dt (the Net1 run
    is 30 s: its highest pressure, 123 m, forms after 20 s)."""
    sim, change = _envelope_change(hydronet.load(bundled(name)), duration, event)
    assert change < ENVELOPE_TOLERANCE, (what, sim.dt, change, sim.dt_reason)


def test_one_pipe_closure_is_resolved(tmp_path):
    """A single 1 km pipe closed over 1 s: the old automatic dt was the pipe's travel time
    (833 ms, one step for the closure) and gave 748 m for a peak of 848 m. The automatic
    dt now resolves the closure in 20 steps, and its peak head is within 0.5 m of a
    0.25 ms run."""
    net = hydronet.load(valve_line(tmp_path))
    peaks = {}
    for dt in (None, 0.00025):
        sim = hydronet.Transient(net, dt=dt, duration=4.0)
        sim.close_valve("V1", 0.5, 1.0)
        res = sim.run()
        peaks[dt] = res.envelope.at["J1", "head_max"]
        if dt is None:
            assert res.stats["dt_criterion"] == "event"
            assert sim.dt <= 1.0 / grid_law.EVENT_STEPS
    assert abs(peaks[None] - peaks[0.00025]) < ENVELOPE_TOLERANCE


def test_dt_follows_the_events_added_after_construction(tmp_path):
    """sim.dt is decided from the events present: a fast closure added after the
    constructor shortens it, and the reason names it."""
    net = hydronet.load(valve_line(tmp_path))
    sim = hydronet.Transient(net, duration=4.0)
    before = sim.dt
    assert "10 segments in the shortest significant pipe 'P1'" in sim.dt_reason
    sim.close_valve("V1", 0.5, 0.04)
    assert sim.dt <= 0.04 / grid_law.EVENT_STEPS < before
    assert "valve 'V1'" in sim.dt_reason
    res = sim.run()
    assert res.stats["dt"] == sim.dt
    assert res.stats["dt_reason"] == sim.dt_reason
    assert res.stats["dt_criterion"] == "event"


def test_pump_trip_time_scale_is_the_assembled_run_down_rate(net3):
    """The trip's time scale uses the same run-down rate k [1/s] the kernels integrate:
    half the rated head lost at the initial rate 2k·H_R, i.e. 1/(4k)."""
    sim = hydronet.Transient(net3, duration=5.0).trip_pump("335", at=1.0)
    model = assemble(net3, hydronet.steady(net3), sim.grid)
    k = model.devices.kspeed[model.device_index["335"]]
    (scale,) = sim._time_scales()
    assert scale.seconds == pytest.approx(1.0 / (4.0 * k), rel=1e-12)
    assert "pump '335'" in scale.what


def test_budget_sets_dt_and_warns(tmp_path, monkeypatch):
    """When the point-step budget stops the criteria, dt is the finest within budget, the
    reason says the criteria are not met, and the run gives a GridWarning."""
    net = hydronet.load(valve_line(tmp_path))
    monkeypatch.setattr(time_step, "MAX_POINT_STEPS", 1.0e5)  # the rule's own module
    sim = hydronet.Transient(net, duration=4.0).close_valve("V1", 0.5, 0.01)
    assert sim.grid.n_points * round(4.0 / sim.dt) <= 1.0e5
    assert sim.dt > 0.01 / grid_law.EVENT_STEPS
    with pytest.warns(hydronet.GridWarning, match="NOT met: 20 steps across the movement"):
        res = sim.run()
    assert res.stats["dt_criterion"] == "budget"


def test_coarse_user_dt_is_refused_with_figures(net3):
    """dt = 5 s on Net3 (4 steps, every pipe's wave speed adjusted by ~100 %) is refused
    with the share, the largest adjustment, a dt that avoids it and the way to force it."""
    with pytest.raises(hydronet.InputError) as info:
        hydronet.Transient(net3, dt=5.0, duration=20.0)
    text = str(info.value)
    assert "% of the network's length by more than ±15 %" in text
    assert "dt ≤" in text and "allow_coarse=True" in text
    hydronet.Transient(net3, dt=5.0, duration=20.0, allow_coarse=True)  # forced: accepted


def test_user_dt_that_does_not_resolve_the_event_is_refused(tmp_path):
    """A 50 ms step for a 0.1 s closure (2 steps) is refused when the run starts, naming
    the event and the dt that resolves it in 5 steps; allow_coarse runs it."""
    net = hydronet.load(valve_line(tmp_path, length=1200.0))
    sim = hydronet.Transient(net, dt=0.05, duration=3.0).close_valve("V1", 0.5, 0.1)
    with pytest.raises(hydronet.InputError, match=r"valve 'V1'.* in 2 steps; dt ≤ 20 ms"):
        sim.run()
    forced = hydronet.Transient(net, dt=0.05, duration=3.0, allow_coarse=True)
    forced.close_valve("V1", 0.5, 0.1).run()


def test_given_dt_reason_reports_its_wave_speed_figures(tmp_path):
    net = hydronet.load(valve_line(tmp_path, length=1200.0))
    res = hydronet.Transient(net, dt=0.01, duration=1.0).run()
    assert res.stats["dt_reason"].startswith("dt = 10 ms (given); mean wave-speed adjustment")
    assert res.stats["dt_criterion"] == "given"


def test_grid_warning_is_a_grid_warning(tmp_path):
    """The report of a grid adjusting much of the network is a hydronet GridWarning."""
    net = hydronet.load(valve_line(tmp_path, length=100.0))
    sim = hydronet.Transient(net, dt=0.0758, duration=1.0)  # 100 m in 1 segment: +10 %
    with pytest.warns(hydronet.GridWarning, match="P1"):
        sim.run()
