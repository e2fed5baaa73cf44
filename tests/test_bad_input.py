"""Bad input gets a HydronetError naming the file, line or element; the CLI prints one
line and exits non-zero."""

import pytest

import hydronet
from hydronet.cli import main

from .conftest import bundled, valve_line, write_inp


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
    """A dt longer than the pipe's travel time runs (one segment, wave speed adjusted, with
    short_pipes='adjust') and the adjustment is reported, by a warning and in the stats.
    (Such a grid is refused unless allow_coarse=True, which this test passes to check the
    report; the refusal is tested in test_auto_dt.py.)"""
    net = hydronet.load(valve_line(tmp_path, length=100.0))
    sim = hydronet.Transient(net, dt=0.5, duration=5.0, allow_coarse=True,
                             short_pipes="adjust")
    with pytest.warns(UserWarning, match="P1"):
        res = sim.run()
    assert res.stats["max_wave_speed_adjustment"] == pytest.approx(1 - 100.0 / 0.5 / 1200.0)
    assert res.stats["pipes_beyond_tolerance"] == ["P1"]
    # with the short-pipe treatment (the default) it is lumped instead, and reported so
    sim = hydronet.Transient(net, dt=0.5, duration=5.0, allow_coarse=True,
                             short_pipes="lump")
    with pytest.warns(UserWarning, match=r"1 pipes lumped .*P1 \(-83\.3 %\)"):
        res = sim.run()
    assert res.stats["max_wave_speed_adjustment"] == 0.0
    assert res.stats["pipes_beyond_tolerance"] == []
    assert res.stats["short_pipes"]["lumped_pipes"] == ["P1"]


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


# ---------------------------------------------------------------- input validation
LINE = "[JUNCTIONS]\nJ1 {elev} {demand}\n[RESERVOIRS]\nR1 100\n[PIPES]\n" \
       "P1 R1 J1 {length} {diameter} {rough} 0 Open\n"
GOOD_LINE = dict(elev=0, demand=10, length=100, diameter=300, rough=0.05)


@pytest.mark.parametrize(("field", "value", "words"), [
    ("length", "inf", [r"lin\.inp:8: \[PIPES\] field 4 \(length\) of 'P1'", "finite", "'inf'"]),
    ("length", "-5", ["lin.inp:8", "'P1' has length -5", "positive"]),
    ("diameter", "nan", ["lin.inp:8", "diameter", "'nan'"]),
    ("rough", "0", ["lin.inp:8", "roughness 0", "positive"]),
    ("elev", "nan", ["lin.inp:4: [JUNCTIONS]", "elevation", "'J1'", "'nan'"]),
    ("demand", "-inf", ["lin.inp:4", "demand", "'-inf'"]),
])
def test_non_finite_and_non_positive_values_name_line_and_element(tmp_path, field, value,
                                                                  words):
    """A pipe length of inf made `info` print nan and -9.2e18 points, a NaN elevation nan
    pressures (exit 0): now InputErrors naming file, line, section and element."""
    path = write_inp(tmp_path, "lin", LINE.format(**{**GOOD_LINE, field: value}))
    with pytest.raises(hydronet.InputError) as info:
        hydronet.load(path)
    message = str(info.value)
    for word in words:
        assert (word in message) or (word.startswith("lin\\") and
                                     __import__("re").search(word, message)), message


def test_negative_demand_is_an_inflow_and_legal(tmp_path):
    net = hydronet.load(write_inp(tmp_path, "inflow", LINE.format(**{**GOOD_LINE,
                                                                    "demand": -5})))
    assert net.nodes.at["J1", "base_demand"] == pytest.approx(-0.005)


def test_cli_info_on_a_nan_elevation_is_one_line(tmp_path, capsys):
    path = write_inp(tmp_path, "nanel", LINE.format(**{**GOOD_LINE, "elev": "nan"}))
    assert main(["info", str(path)]) == 1
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "nanel.inp:4" in captured.err
    assert "nan" not in captured.out  # nothing half-printed with NaN in it


@pytest.mark.parametrize("options", ["[OPTIONS]\n", "[OPTIONS]\nHeadloss H-W\n",
                                     "; a file without [OPTIONS]\n"])
def test_options_without_units_take_epanet_defaults(tmp_path, options):
    """An [OPTIONS] without Units (or a comment naming [OPTIONS]) gave "'NoneType' object
    has no attribute 'factor'"; EPANET's default is GPM (and Hazen-Williams)."""
    path = tmp_path / "opts.inp"
    path.write_text("[JUNCTIONS]\nJ1 0 100\n[RESERVOIRS]\nR1 100\n[PIPES]\n"
                    "P1 R1 J1 1000 12 120 0 Open\n" + options)
    net = hydronet.load(path)
    assert net.nodes.at["J1", "base_demand"] == pytest.approx(100 * 6.30902e-5, rel=1e-4)


def test_wntr_errors_name_the_right_line_when_options_are_filled_in(tmp_path):
    path = tmp_path / "units.inp"
    path.write_text("[JUNCTIONS]\nJ1 0 100\n[RESERVOIRS]\nR1 100\n[PIPES]\n"
                    "P1 R1 J1 1000 12 120 0 Open\n[OPTIONS]\nHeadloss H-W\nQuality\n")
    with pytest.raises(hydronet.InputError, match=r"units\.inp:9: cannot read"):
        hydronet.load(path)


def test_device_card_on_a_link_and_valve_card_on_a_node(tmp_path):
    """A device card tagged on a LINK gave "ValueError: unknown valve model 'air_vessel'";
    a valve card on a NODE was silently ignored."""
    body = LINE.format(**GOOD_LINE)
    path = write_inp(tmp_path, "dev", body + "[TAGS]\nLINK P1 air-vessel-2m3\n")
    with pytest.raises(hydronet.InputError, match=r"dev\.inp:10: \[TAGS\] LINK P1 "
                       r"air-vessel-2m3: .*surge-device card.*belongs on a NODE line"):
        hydronet.load(path)
    path = write_inp(tmp_path, "valve", body + "[TAGS]\nNODE J1 gate-wedge\n")
    with pytest.raises(hydronet.InputError, match=r"valve\.inp:10: .*'gate-wedge' is a "
                       r"valve card.*belongs on a LINK line"):
        hydronet.load(path)


def test_a_tag_that_nearly_names_a_card_is_warned(tmp_path):
    path = write_inp(tmp_path, "typo", LINE.format(**GOOD_LINE) + "[TAGS]\nLINK P1 gate-wedg\n")
    with pytest.warns(hydronet.HydronetWarning, match="did you mean `gate-wedge`"):
        net = hydronet.load(path)
    assert net.cards == {}


# ---------------------------------------------------------------- steady state
def test_steady_state_that_did_not_converge_names_the_worst_node(net3):
    """EPANET stopped unbalanced after 2 trials: hydronet used its heads as if converged."""
    import copy

    net = copy.copy(net3)
    net.wn = copy.deepcopy(net3.wn)
    net.wn.options.hydraulic.trials = 2
    net.wn.options.hydraulic.unbalanced = "STOP"
    with pytest.raises(hydronet.InputError, match=r"Net3\.inp:\d+: \[JUNCTIONS\] node '\w+'"
                       r" .*did not converge"):
        hydronet.steady(net)


def test_implausible_steady_heads_name_the_node(tmp_path):
    """A demand behind a closed pipe: EPANET returns a head of -1.1e7 m (and a transient
    then reported "went unstable at t = dt")."""
    path = write_inp(tmp_path, "cut", "[JUNCTIONS]\nJ1 0 10\nJ2 0 0\n[RESERVOIRS]\nR1 100\n"
                     "[PIPES]\nP1 R1 J2 100 300 0.05 0 Open\nP2 J2 J1 100 300 0.05 0 Closed\n")
    net = hydronet.load(path)
    with pytest.raises(hydronet.InputError, match=r"cut\.inp:4: \[JUNCTIONS\] node 'J1' "
                       r"\(gauge pressure -1\.\d+e\+07 m\).*not physical"):
        hydronet.steady(net)
    with pytest.raises(hydronet.InputError, match="node 'J1'"):
        hydronet.Transient(net, dt=0.01, duration=0.1).run()


def test_epanet_failure_is_clean_and_leaves_no_scratch_files(tmp_path, monkeypatch):
    """EPANET error 110 raised a wntr exception and left its `enXXXXXX` scratch files in
    the current folder."""
    monkeypatch.chdir(tmp_path)
    net = hydronet.load(write_inp(tmp_path, "e110", "[JUNCTIONS]\nJ1 0 10\nJ2 0 0\n"
                                  "[RESERVOIRS]\nR1 100\n[PIPES]\nP1 R1 J1 1 300 0.05 0 Open\n"
                                  "P2 J1 J2 100 300 0.05 0 Open\n"))
    net.wn.get_node("J1").demand_timeseries_list[0].base_value = 1e30
    with pytest.raises(hydronet.InputError, match=r"EPANET could not solve.*Error 110.*'J1'"):
        hydronet.steady(net)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e110.inp"]


# ---------------------------------------------------------------- small traps
def test_bundled_network_by_name_from_any_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    net = hydronet.load("Net1.inp")
    assert net.source.name == "Net1.inp" and len(net.pipes) == 12
    assert main(["info", "Net1.inp"]) == 0
    assert "network Net1" in capsys.readouterr().out
    (tmp_path / "Net1.inp").write_text((net.source).read_text().replace("[PIPES]",
                                                                        "[PIPES]\n;here"))
    local = hydronet.load("Net1.inp").source
    assert local.resolve() == (tmp_path / "Net1.inp").resolve()  # a local file wins
    with pytest.raises(hydronet.InputError, match="no such file"):
        hydronet.load("Net99.inp")


def test_wave_speed_above_water_is_warned_not_refused(tmp_path):
    path = valve_line(tmp_path)
    with pytest.warns(hydronet.PlausibilityWarning, match=r"3937 m/s in all 1 pipes|P1.*unit"):
        net = hydronet.load(path, wave_speed=3937.0)
    assert net.pipes.at["P1", "wave_speed"] == 3937.0
    path.with_suffix(".toml").write_text("[wave_speed]\nP1 = 4000.0\n")
    with pytest.warns(hydronet.PlausibilityWarning, match="P1"):
        hydronet.load(path)
    import warnings

    path.with_suffix(".toml").write_text("[wave_speed]\nP1 = 1400.0\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", hydronet.PlausibilityWarning)
        hydronet.load(path)


def test_integer_ids_name_the_string_id(net3):
    assert net3.require_node(10) == "10"
    assert net3.link_kind(335) == "pump"
    assert net3.link_id(101) == "101"
    with pytest.raises(hydronet.InputError, match="no node with id 99999"):
        net3.require_node(99999)
    with pytest.raises(hydronet.InputError, match="no link with id True"):
        net3.link_kind(True)


def test_broken_card_stops_only_its_users(tmp_path, monkeypatch):
    """One bad file in components/ stopped every load; now it names itself and stops only
    the networks and calls that use it."""
    import importlib.resources
    import shutil

    from hydronet.network import catalogue as cat

    folder = tmp_path / "components"
    shutil.copytree(importlib.resources.files("hydronet.components"), folder,
                    ignore=shutil.ignore_patterns("__pycache__"))
    broken = folder / "ball.toml"
    broken.write_text(broken.read_text().replace("stroke_time_s", "stroke_tme_s"))
    real = importlib.resources.files
    monkeypatch.setattr(cat.importlib.resources, "files",
                        lambda pkg: folder if pkg == "hydronet.components" else real(pkg))
    cards = cat.catalogue()
    assert "gate-wedge" in cards and "ball" in cards and "ball" not in list(cards)
    with pytest.raises(hydronet.InputError, match=r"ball\.toml.*'stroke_tme_s'"):
        cards["ball"]
    body = LINE.format(**GOOD_LINE)
    assert hydronet.load(write_inp(tmp_path, "plain", body)).cards == {}
    gate = hydronet.load(write_inp(tmp_path, "gate", body + "[TAGS]\nLINK P1 gate-wedge\n"))
    assert gate.cards["P1"].id == "gate-wedge"
    with pytest.raises(hydronet.InputError, match=r"ball\.toml"):
        hydronet.load(write_inp(tmp_path, "uses", body + "[TAGS]\nLINK P1 ball\n"))


def test_input_epanet_refuses_names_its_line(tmp_path):
    """wntr accepts Accuracy -0.001 and EPANET refuses it (its error 213 went unreported
    as "one or more errors in input file %s")."""
    text = bundled("Net1.inp").read_text()
    assert " Accuracy           \t0.001" in text
    path = tmp_path / "acc.inp"
    path.write_text(text.replace(" Accuracy           \t0.001", " Accuracy           \t-0.001"))
    with pytest.raises(hydronet.InputError, match=r"acc\.inp:\d+: EPANET refused the input: "
                       r"invalid option value -0\.001 in \[OPTIONS\] section: 'ACCURACY"):
        hydronet.steady(hydronet.load(path))


def test_implausible_sizes_are_unit_slips(tmp_path):
    path = write_inp(tmp_path, "huge", LINE.format(**{**GOOD_LINE, "diameter": "1e40"}))
    with pytest.raises(hydronet.InputError, match=r"huge\.inp:8: \[PIPES\] pipe 'P1' has "
                       r"diameter 1e\+37 m; expected at most 100 m"):
        hydronet.load(path)


def test_integer_ids_work_through_the_transient(tmp_path):
    """`sim.close_valve(20, ...)` on a network with numeric ids: the id Network resolves
    is the one the events use (before: "no link with id 20"; with ints accepted by the
    Network alone, a KeyError inside the run)."""
    path = write_inp(tmp_path, "numeric", "[JUNCTIONS]\n2 0 0\n[RESERVOIRS]\n1 100\n3 90\n"
                     "[PIPES]\n10 1 2 1000 500 0.05 0 Open\n[VALVES]\n20 2 3 500 TCV 20 0\n")
    net = hydronet.load(path)
    sim = hydronet.Transient(net, dt=0.01, duration=2.0)
    sim.close_valve(20, 0.5, 0.2).record(nodes=[2], links=[10])
    res = sim.run()
    assert list(res.head.columns) == ["2"] and list(res.flow.columns) == ["10"]
    assert res.head["2"].max() > res.head["2"].iloc[0] + 10.0  # the closure happened
    with pytest.raises(hydronet.InputError, match="no node with id 4"):
        sim.burst(4, 0.5, 0.1, 0.01)
