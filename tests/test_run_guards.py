"""Guards of Transient: repeated events, closed pipes, and runs too big for the memory."""

import pytest

import hydronet
from hydronet.transient import simulation

from .conftest import valve_line, write_inp


@pytest.fixture
def line(tmp_path):
    return hydronet.load(valve_line(tmp_path))


def _pump_line(tmp_path):
    body = """
[JUNCTIONS]
S 0 0
J1 0 0
[RESERVOIRS]
R1 10
R2 45
[PIPES]
P0 R1 S 10 400 0.05 0 Open
P1 J1 R2 1000 400 0.05 0 Open
[PUMPS]
PU1 S J1 HEAD C1
[CURVES]
C1 100 50
"""
    return hydronet.load(write_inp(tmp_path, "guard_pump", body), wave_speed=1000.0)


def test_second_event_of_a_kind_on_an_element_is_refused(tmp_path, line):
    """A second trip, burst, or head/demand/speed schedule on the same element used to
    replace the first silently; now it is an InputError naming the element."""
    sim = hydronet.Transient(line, dt=0.002, duration=5.0)
    sim.burst("J1", 1.0, 0.1, 0.01)
    with pytest.raises(hydronet.InputError, match=r"a second burst on 'J1'"):
        sim.burst("J1", 2.0, 0.1, 0.02)
    sim.head_schedule("R1", [1.0, 2.0], [100.0, 101.0])
    with pytest.raises(hydronet.InputError, match=r"a second head_schedule on 'R1'"):
        sim.head_schedule("R1", [3.0], [99.0])
    sim.demand_schedule("J1", [1.0, 2.0], [0.0, 0.001])
    with pytest.raises(hydronet.InputError, match=r"a second demand_schedule on 'J1'"):
        sim.demand_schedule("J1", [3.0], [0.0])
    pumps = hydronet.Transient(_pump_line(tmp_path), dt=0.002, duration=5.0)
    pumps.trip_pump("PU1", at=1.0)
    with pytest.raises(hydronet.InputError, match=r"a second trip_pump on 'PU1'.* at 1.0 s"):
        pumps.trip_pump("PU1", at=2.0)
    other = hydronet.Transient(_pump_line(tmp_path), dt=0.002, duration=5.0)
    other.pump_speed("PU1", [1.0, 2.0], [1.0, 0.9])
    with pytest.raises(hydronet.InputError, match=r"a second pump_speed on 'PU1'"):
        other.pump_speed("PU1", [3.0], [0.8])
    assert [e["event"] for e in sim.events] == ["burst", "head_schedule", "demand_schedule"]


def test_closing_an_initially_closed_pipe_is_an_input_error(net3):
    """Net3's pipe 330 is closed at t = 0: closing (or opening) it was a KeyError
    '330#valve' when the run started; now it is an InputError when the event is added.
    (Chosen over a silent no-op: hydronet holds closed pipes shut, and a user who asks
    to move one has a different network in mind.)"""
    sim = hydronet.Transient(net3, dt=0.005, duration=5.0)
    with pytest.raises(hydronet.InputError, match=r"pipe '330' is closed at t = 0"):
        sim.close_valve("330", 1.0, 1.0)
    with pytest.raises(hydronet.InputError, match=r"pipe '330' is closed"):
        sim.open_valve("330", 1.0, 1.0)
    assert sim.events == []


def test_memory_estimate_matches_the_recording(line):
    """The estimate's rows and columns are those of the recorded tables."""
    sim = hydronet.Transient(line, dt=0.002, duration=1.0, record_every=5)
    need = sim.memory_estimate()
    res = sim.run()
    assert need["rows"] == len(res.head)
    # heads and outflows by node, flows at both pipe ends, device flows and openings
    columns = 2 * res.head.shape[1] + 2 * res.flow_end.shape[1] + \
        2 * (res.flow.shape[1] - res.flow_end.shape[1])
    assert need["columns"] == columns
    assert need["recording"] == 2 * need["rows"] * need["columns"] * 8


def test_run_beyond_the_memory_is_refused_with_the_options(line, monkeypatch):
    """With 1 MB available, a 10 s recording of every step (0.8 MB, twice that with the
    result tables) is refused, naming the figure and the ways to reduce it; recording
    nothing but the envelopes runs."""
    monkeypatch.setattr(simulation, "_available_memory", lambda: 1_000_000)
    sim = hydronet.Transient(line, dt=0.001, duration=10.0).close_valve("V1", 1.0, 1.0)
    with pytest.raises(hydronet.InputError) as info:
        sim.run()
    text = str(info.value)
    assert "GB" in text and "sim.record(nodes=" in text and "record_every=" in text
    sim.record(nodes=[], links=[])
    assert sim.memory_estimate()["columns"] == 0
    sim.run()


def test_allocation_failure_is_a_one_line_input_error(line, monkeypatch):
    """If the allocation itself fails (here: a recording of petabytes that the estimate
    was told would fit), the MemoryError becomes a one-line InputError."""
    monkeypatch.setattr(simulation, "_available_memory", lambda: 10**30)
    sim = hydronet.Transient(line, dt=0.001, duration=1.0e12)
    with pytest.raises(hydronet.InputError, match="cannot allocate the recording") as info:
        sim.run()
    assert "\n" not in str(info.value)


def test_grid_too_big_for_the_memory_asks_for_a_larger_dt(line, monkeypatch):
    """When even the grid's arrays exceed the share, the advice is a larger dt."""
    monkeypatch.setattr(simulation, "_available_memory", lambda: 1_000)
    sim = hydronet.Transient(line, dt=0.001, duration=1.0).record(nodes=[], links=[])
    with pytest.raises(hydronet.InputError, match="the grid alone .* use a larger dt"):
        sim.run()
