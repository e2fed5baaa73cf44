"""Bad input gets a HydronetError naming the file, line or element; the CLI prints one
line and exits non-zero."""

import pytest

import hydronet
from hydronet.cli import main

from .conftest import valve_line, write_inp


def test_missing_file(tmp_path):
    with pytest.raises(hydronet.InputError, match="no such file"):
        hydronet.load(tmp_path / "nope.inp")


def test_empty_file(tmp_path):
    path = tmp_path / "empty.inp"
    path.write_text("  \n")
    with pytest.raises(hydronet.InputError, match=r"empty\.inp: the file is empty"):
        hydronet.load(path)


def test_not_an_inp_file(tmp_path):
    path = tmp_path / "notes.inp"
    path.write_text("hello world\n")
    with pytest.raises(hydronet.InputError, match="no \\[SECTION\\] headers"):
        hydronet.load(path)


def test_malformed_section_names_the_line(tmp_path):
    path = write_inp(tmp_path, "bad", "[JUNCTIONS]\nJ1 0 0\n[RESERVOIRS]\nR1 100\n[PIPES]\n"
                     "P1 R1 J1 100 300 120 0 Open\n", units="FURLONGS")
    with pytest.raises(hydronet.InputError, match=r"bad\.inp:\d+: cannot read EPANET input"):
        hydronet.load(path)


def test_pipe_to_unknown_node(tmp_path):
    path = write_inp(tmp_path, "unknown", "[JUNCTIONS]\nJ1 0 0\n[RESERVOIRS]\nR1 100\n"
                     "[PIPES]\nP1 R1 J9 100 300 120 0 Open\n")
    with pytest.raises(hydronet.InputError, match="unknown.inp"):
        hydronet.load(path)


def test_zero_length_pipe(tmp_path):
    path = write_inp(tmp_path, "zero", "[JUNCTIONS]\nJ1 0 0\n[RESERVOIRS]\nR1 100\n"
                     "[PIPES]\nP1 R1 J1 0 300 120 0 Open\n")
    with pytest.raises(hydronet.InputError, match="P1"):
        hydronet.load(path)


def test_isolated_node(tmp_path):
    path = write_inp(tmp_path, "iso", "[JUNCTIONS]\nJ1 0 0\nJ2 0 0\n[RESERVOIRS]\nR1 100\n"
                     "[PIPES]\nP1 R1 J1 100 300 120 0 Open\n")
    with pytest.raises(hydronet.InputError, match="'J2' is not connected"):
        hydronet.load(path)


def test_sidecar_unknown_pipe(tmp_path):
    path = valve_line(tmp_path)
    path.with_suffix(".toml").write_text("[wave_speed]\nP7 = 1000.0\n")
    with pytest.raises(hydronet.InputError, match="unknown pipe 'P7'"):
        hydronet.load(path)


def test_bad_wave_speed(tmp_path):
    with pytest.raises(hydronet.InputError, match="wave_speed"):
        hydronet.load(valve_line(tmp_path), wave_speed=-5.0)


@pytest.fixture
def sim(tmp_path):
    return hydronet.Transient(hydronet.load(valve_line(tmp_path)), dt=0.002, duration=5.0)


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), "fast"])
def test_bad_dt(tmp_path, dt):
    net = hydronet.load(valve_line(tmp_path))
    with pytest.raises(hydronet.InputError, match="dt must be a (positive )?number"):
        hydronet.Transient(net, dt=dt, duration=5.0)


def test_dt_longer_than_the_run(tmp_path):
    net = hydronet.load(valve_line(tmp_path))
    with pytest.raises(hydronet.InputError, match="longer than the run"):
        hydronet.Transient(net, dt=10.0, duration=5.0)


def test_dt_beyond_shortest_pipe_is_reported(tmp_path):
    """A dt longer than the pipe's travel time runs (one segment, wave speed adjusted) and
    the adjustment is reported, by a warning and in the stats. (Such a grid is refused
    unless allow_coarse=True, which this test passes to check the report; the refusal is
    tested in test_auto_dt.py.)"""
    net = hydronet.load(valve_line(tmp_path, length=100.0))
    sim = hydronet.Transient(net, dt=0.5, duration=5.0, allow_coarse=True)
    with pytest.warns(UserWarning, match="P1"):
        res = sim.run()
    assert res.stats["max_wave_speed_adjustment"] == pytest.approx(1 - 100.0 / 0.5 / 1200.0)
    assert res.stats["pipes_beyond_tolerance"] == ["P1"]


def test_unknown_ids(sim):
    with pytest.raises(hydronet.InputError, match="no link with id 'V9'"):
        sim.close_valve("V9", 1.0, 0.5)
    with pytest.raises(hydronet.InputError, match="no node with id 'X'"):
        sim.burst("X", 1.0, 0.1, 0.01)
    with pytest.raises(hydronet.InputError, match="'V1' is a valve, expected a pump"):
        sim.trip_pump("V1", 1.0)
    with pytest.raises(hydronet.InputError, match="'R1' is a reservoir, expected a junction"):
        sim.demand_schedule("R1", [1.0], [0.0])


def test_event_times_outside_the_run(sim):
    with pytest.raises(hydronet.InputError, match="outside the run"):
        sim.close_valve("V1", 6.0, 0.5)
    with pytest.raises(hydronet.InputError, match="end within the run"):
        sim.close_valve("V1", 4.0, 2.0)
    with pytest.raises(hydronet.InputError, match="outside the run"):
        sim.head_schedule("R1", [0.0, 7.0], [100.0, 110.0])


def test_bad_event_values(sim):
    with pytest.raises(hydronet.InputError, match="final opening"):
        sim.close_valve("V1", 1.0, 0.5, final=1.5)
    with pytest.raises(hydronet.InputError, match="unknown law"):
        sim.close_valve("V1", 1.0, 0.5, law="sudden")
    sim.close_valve("V1", 1.0, 0.5)
    with pytest.raises(hydronet.InputError, match="overlaps"):
        sim.open_valve("V1", 1.2, 0.5)


def test_cli_error_is_one_line(tmp_path, capsys):
    code = main(["info", str(tmp_path / "missing.inp")])
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1 and err.startswith("hydronet: error:") and "missing.inp" in err


def test_cli_surge_unknown_valve(tmp_path, capsys):
    code = main(["surge", str(valve_line(tmp_path)), "--close", "V9", "--tend", "2",
                 "--out", str(tmp_path / "out")])
    assert code == 1
    assert "V9" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing half-written


def test_unknown_node_names_the_line(tmp_path):
    path = write_inp(tmp_path, "unk", "[JUNCTIONS]\nJ1 0 0\n[RESERVOIRS]\nR1 100\n[PIPES]\n"
                     "P1 R1 J9 100 300 120 0 Open\n")
    with pytest.raises(hydronet.InputError, match=r"unk\.inp:8: \[PIPES\] .*'J9'"):
        hydronet.load(path)


def test_non_numeric_field_names_the_line(tmp_path):
    path = write_inp(tmp_path, "num", "[JUNCTIONS]\nJ1 0 0\n[RESERVOIRS]\nR1 100\n[PIPES]\n"
                     "P1 R1 J1 100 abc 120 0 Open\n")
    with pytest.raises(hydronet.InputError, match=r"num\.inp:8: .*'abc'"):
        hydronet.load(path)


def test_inp_without_options_uses_epanet_defaults(tmp_path):
    """EPANET reads a file without [OPTIONS] in GPM with Hazen–Williams; so does hydronet."""
    path = tmp_path / "plain.inp"
    path.write_text("[JUNCTIONS]\nJ1 0 100\n[RESERVOIRS]\nR1 100\n[PIPES]\n"
                    "P1 R1 J1 1000 12 120 0 Open\n[END]\n")
    net = hydronet.load(path)
    assert net.nodes.at["J1", "base_demand"] == pytest.approx(100 * 6.30902e-5, rel=1e-4)
    assert net.pipes.at["P1", "diameter"] == pytest.approx(12 * 0.0254)


def test_runaway_stops_with_time_and_element(tmp_path):
    """A demand no pipe can deliver drives the head beyond any physical value: the run stops
    with a SimulationError naming the node and the time."""
    path = write_inp(tmp_path, "dead_end", "[JUNCTIONS]\nJ1 0 10\n[RESERVOIRS]\nR1 100\n"
                     "[PIPES]\nP1 R1 J1 1000 300 120 0 Open\n")
    sim = hydronet.Transient(hydronet.load(path), dt=0.002, duration=2.0)
    sim.demand_schedule("J1", [1.0, 1.0], [0.01, 1.0e4])
    with pytest.raises(hydronet.SimulationError, match="node 'J1'") as info:
        sim.run()
    assert info.value.element == "J1"
    assert info.value.time == pytest.approx(1.0, abs=0.003)


def test_device_failure_names_devices_and_nodes(tmp_path):
    """The same beside a valve: Newton cannot close the valve's cluster; the error names
    the valve, its nodes and the time."""
    sim = hydronet.Transient(hydronet.load(valve_line(tmp_path)), dt=0.002, duration=2.0)
    sim.demand_schedule("J1", [1.0, 1.0], [0.0, 1.0e4])
    with pytest.raises(hydronet.SimulationError, match="'V1' \\(nodes 'J1', 'R2'\\)") as info:
        sim.run()
    assert info.value.element == "V1"
    assert info.value.time == pytest.approx(1.0, abs=0.003)
