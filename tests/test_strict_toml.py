"""Strict TOML: sidecars, component cards and study files reject unknown tables and keys
and wrong types with ONE line naming the file, the table and the key, and a close match
for a misspelt name. Each case was silently ignored or a raw Python error before."""

from __future__ import annotations

import pytest

import hydronet
from hydronet.cli import main
from hydronet.network.catalogue import load_card
from hydronet.optimise.study import load_study

from .conftest import bundled, write_inp
from .test_catalogue import GOOD
from .test_optimise_study import STUDY, write_study

PUMP_LINE = """
[JUNCTIONS]
S   0  0
J1  0  20
[RESERVOIRS]
R1  10
[PIPES]
P0  R1  S   10   400  0.05  0  Open
P1  J1  R1  500  400  0.05  0  Open
[PUMPS]
PU1  S  J1  HEAD  C1
[CURVES]
C1  100  50
"""


def _one_line_error(call, *words):
    """The InputError of ``call()``: one line holding every word."""
    with pytest.raises(hydronet.InputError) as info:
        call()
    message = str(info.value)
    assert "\n" not in message, message
    for word in words:
        assert word in message, (word, message)
    return message


@pytest.fixture
def pump_line(tmp_path):
    return write_inp(tmp_path, "pump_line", PUMP_LINE)


@pytest.mark.parametrize(("sidecar", "words"), [
    # a misspelt key, silently ignored before (the pump ran on an estimated inertia)
    ("[pumps.PU1]\ninertia = 12.0\n",
     ["[pumps.PU1]", "`inertia`", "did you mean `inertia_kg_m2`?"]),
    # a misspelt table, silently ignored before
    ("[pump.PU1]\ninertia_kg_m2 = 12.0\n", ["unknown table [pump]", "did you mean `[pumps]`?"]),
    # a number where a table goes: TypeError: 'float' object is not iterable before
    ("wave_speed = 1200.0\n", ["`wave_speed`", "expected a table [wave_speed]", "a number"]),
    # a string where a table goes: ValueError: dictionary update sequence before
    ('[valves]\nP1 = "ball"\n', ["[valves]", "`P1`", "expected a table [valves.P1]",
                                 'card = "ball"']),
    ('[pumps.PU1]\nefficiency = "high"\n', ["[pumps.PU1]", "`efficiency`", "a string"]),
    ("[pumps.PU1]\nefficiency = 80.0\n", ["`efficiency`", "not percent"]),
    ("[pumps.PU1]\nrated_speed_rpm = nan\n", ["`rated_speed_rpm`", "finite"]),
    ("[pumps.PU2]\ninertia_kg_m2 = 3.0\n", ["[pumps.PU2]", "no pump", "did you mean `PU1`?"]),
    ("[pumps.PU1]\nsuter_wh = [1.0, 2.0, 3.0]\n", ["`suter_theta_deg`", "is missing"]),
    ("[wave_speed]\nP2 = 1000.0\n", ["[wave_speed]", "unknown pipe 'P2'",
                                     "did you mean `P1`?"]),
    ("[wave_speed]\ndefault = true\n", ["`default`", "a boolean"]),
    ('[valves.P1]\ncard = "butterfly"\nstroke_time = 4.0\n',
     ["[valves.P1]", "'stroke_time'", "did you mean `stroke_time_s`?"]),
    ('[valves.P1]\ncard = "butterfy"\n', ["[valves.P1]", "'butterfy' is not in the catalogue",
                                          "did you mean `butterfly`?"]),
    ('[valves.P1]\ncard = "air-vessel-2m3"\n', ["[valves.P1]", "surge-device card",
                                                "[devices.<node id>]"]),
    ('[devices.J1]\ncard = "air-vessel-2m3"\ngas_volume = 0.8\n',
     ["[devices.J1]", "'gas_volume'", "did you mean `gas_volume_m3`?"]),
    ('[devices.J1]\ncard = "air-vessel-2m3"\nlevel_m = "high"\n', ["`level_m`", "a string"]),
])
def test_sidecar_faults_name_file_table_and_key(pump_line, sidecar, words):
    side = pump_line.with_suffix(".toml")
    side.write_text(sidecar)
    message = _one_line_error(lambda: hydronet.load(pump_line), *words)
    assert message.startswith(str(side)), message


def test_good_sidecar_still_loads(pump_line):
    pump_line.with_suffix(".toml").write_text(
        "[wave_speed]\ndefault = 1100.0\nP1 = 1250.0\n"
        "[pumps.PU1]\ninertia_kg_m2 = 12.0\nrated_speed_rpm = 1480\nefficiency = 0.8\n"
        '[valves.P1]\ncard = "butterfly"\nstroke_time_s = 4.0\n'
        '[devices.J1]\ncard = "air-vessel-2m3"\ngas_volume_m3 = 0.8\n')
    net = hydronet.load(pump_line)
    assert net.pipes["wave_speed"].to_dict() == {"P0": 1100.0, "P1": 1250.0}
    assert net.pumps.at["PU1", "inertia"] == 12.0
    assert net.cards["P1"].params["stroke_time_s"] == 4.0
    assert net.devices["J1"] == ("air-vessel-2m3", {"gas_volume_m3": 0.8})


def test_sidecar_that_is_not_text(pump_line):
    pump_line.with_suffix(".toml").write_bytes(b"\xff\xfe\x00garbage")
    _one_line_error(lambda: hydronet.load(pump_line), "pump_line.toml", "not a text (UTF-8)")


@pytest.mark.parametrize(("change", "words"), [
    (("stroke_time_s = 10.0", "stroke_time_s = 10.0\nstroke_tme_s = 3"),
     ["'stroke_tme_s'", "did you mean `stroke_time_s`?"]),
    (("[curve]", "[curv]"), ["unknown table [curv]", "did you mean `[curve]`?"]),
    (('model = "gate"', 'model = "gaet"'), ["unknown model 'gaet'", "did you mean `gate`?"]),
    (('source = "test"', "source = 3"), ["'source'", "non-empty string"]),
])
def test_card_faults_name_the_key(tmp_path, change, words):
    path = tmp_path / "card.toml"
    path.write_text(GOOD.replace(*change))
    _one_line_error(lambda: load_card(path), str(path), *words)


@pytest.mark.parametrize(("old", "new", "words"), [
    # silently ignored before: the study ran the 50 default samples
    ("samples = 5", "sample = 12", ["'doe.sample'", "did you mean `samples`?"]),
    ("pipe_rating_MPa = 2.5", "pipe_rating = 2.5",
     ["'constraints.pipe_rating'", "did you mean `pipe_rating_MPa`?"]),
    ("max_rounds = 2", "max_round = 2", ["'verification.max_round'", "`max_rounds`"]),
    ("[doe]", "[dOe]\nsamples = 3\n[doe]", ["'dOe'", "did you mean `doe`?"]),
    ('kind = "steady"', 'kind = "steady"\nduration_s = 1.0', ["scenarios[0].duration_s",
                                                            "transient scenarios only"]),
    ("at_s = 0.1, delta_m", "at = 0.1, at_s = 0.1, delta_m", ["events[0].at",
                                                              "did you mean `at_s`?"]),
    ("samples = 5", "samples = 10000000", ["'doe.samples'", "<= 100000"]),
    ("duration_s = 0.4\ndt_s = 0.002", "duration_s = 5000.0\ndt_s = 0.0001",
     ["scenarios[1].dt_s", "more than 10,000,000 steps"]),
])
def test_study_faults_name_table_and_key(tmp_path, old, new, words):
    assert old in STUDY
    path = write_study(tmp_path, STUDY.replace(old, new, 1))
    _one_line_error(lambda: load_study(path), str(path), *words)


@pytest.mark.parametrize(("old", "new", "words"), [
    ("cv_folds = 3", 'name = "kriging"', ["'surrogate.name'", "'kriging' is unknown"]),
    ("cv_folds = 3", 'cv_folds = 3\nhiden = 8', ["'surrogate.hiden'", "did you mean `hidden`?"]),
    ("cv_folds = 3", 'cv_folds = 3\nhidden = "many"', ["'surrogate.hidden'", "must be int"]),
    ("cv_folds = 3", "cv_folds = 1", ["'surrogate.cv_folds'", ">= 2"]),
    ("population = 12", 'name = "nsga3"\npopulation = 12', ["'optimiser.name'",
                                                          "did you mean `nsga2`?"]),
    ("population = 12", "population = 12\njump = 0.2", ["'optimiser.jump'",
                                                       "did you mean `jump_rate`?"]),
    ("generations = 8", 'generations = "many"', ["'optimiser.generations'", "integer"]),
])
def test_plugins_are_checked_at_load(tmp_path, old, new, words):
    """Before, an unknown surrogate was reported only after every DOE design had been
    simulated, and pymoo swallowed an optimiser's misspelt option."""
    assert old in STUDY
    path = write_study(tmp_path, STUDY.replace(old, new, 1))
    _one_line_error(lambda: load_study(path), str(path), *words)


@pytest.mark.parametrize(("old", "new", "words"), [
    ('tagged = "pilot-fcv-dn50"', 'links = ["VX"]',
     ["'locations.links'", "'VX' is not a valve", "did you mean `V"]),
    ('tagged = "pilot-fcv-dn50"', 'tagged = "ball"', ["'locations.tagged'", "no links tagged"]),
    ("R_IN = 1.0", "R_IM = 1.0", ["reservoir_pressure_MPa.R_IM", "did you mean `R_IN`?"]),
    ('node = "R_IN"', 'node = "J0"', ["events[0].node", "'J0' is a junction",
                                      "expected a reservoir"]),
])
def test_study_ids_are_checked_against_the_network_at_load(tmp_path, old, new, words):
    assert old in STUDY
    path = write_study(tmp_path, STUDY.replace(old, new, 1))
    _one_line_error(lambda: load_study(path), str(path), *words)


def test_optimise_given_an_inp_says_so(tmp_path, capsys):
    """`hydronet optimise` given an .inp said "invalid TOML: Expected '=' ..." before."""
    code = main(["optimise", str(bundled("Net1.inp")), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1
    assert "expected a study TOML file, got what looks like an EPANET .inp file" in err


def test_load_given_a_toml_says_so(tmp_path):
    path = tmp_path / "study.inp"
    path.write_text(STUDY)
    _one_line_error(lambda: hydronet.load(path), "expected an EPANET .inp file",
                    "looks like a TOML file")


def test_sidecar_limits_table(pump_line):
    """[limits] max_pressure_m reaches the run's plausibility check (net.options); its keys
    and type are checked at load (its sign by the check itself)."""
    side = pump_line.with_suffix(".toml")
    side.write_text("[limits]\nmax_pressure_m = 200.0\n")
    assert hydronet.load(pump_line).options["limits"] == {"max_pressure_m": 200.0}
    side.write_text("[limits]\nmax_pressure = 200.0\n")
    _one_line_error(lambda: hydronet.load(pump_line), "[limits]", "`max_pressure`",
                    "did you mean `max_pressure_m`?")
    side.write_text('[limits]\nmax_pressure_m = "high"\n')
    _one_line_error(lambda: hydronet.load(pump_line), "[limits]", "`max_pressure_m`",
                    "a string")
