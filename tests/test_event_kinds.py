"""One event vocabulary for the API, the CLI and study files
(``hydronet.transient.event_kinds``)."""

from __future__ import annotations

import inspect
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

import hydronet
from hydronet.cli import main
from hydronet.optimise.study import load_study
from hydronet.transient.event_kinds import (
    EVENTS,
    apply_event,
    element_ids,
    event_start,
    parse_cli_event,
    parse_event,
)

ROOT = Path(__file__).resolve().parents[1]
NET3 = ROOT / "networks" / "Net3.inp"


@pytest.fixture(scope="module")
def net3():
    net = hydronet.load(NET3)
    return net, hydronet.steady(net)


def _heads(net, state, apply, duration=2.0):
    sim = hydronet.Transient(net, dt=0.005, duration=duration, steady_state=state)
    apply(sim)
    sim.record(nodes=["10", "15", "601", "Lake"], links=[])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hydronet.HydronetWarning)
        return sim.run().head.to_numpy()


def test_every_event_is_a_transient_method_taking_its_keys():
    """The registry and the API agree: each kind is a Transient method and each key's
    argument is one of that method's parameters, so an event cannot exist in one
    vocabulary and not in the other."""
    for kind in EVENTS.values():
        method = getattr(hydronet.Transient, kind.name)
        params = inspect.signature(method).parameters
        for key in kind.keys:
            assert key.arg in params, (kind.name, key.name, key.arg)


def test_a_parsed_event_runs_exactly_as_the_method_call(net3):
    """A trip and a burst given as event tables (as in a study file) give the very heads
    of the same calls made through the API (bit for bit)."""
    net, state = net3
    tables = [dict(kind="trip_pump", pump="335", at_s=0.5),
              dict(kind="burst", node="15", start_s=0.2, coeff_m3s_per_sqrt_m=0.01)]
    by_table = _heads(net, state, lambda sim: [apply_event(sim, parse_event(t, 2.0))
                                               for t in tables])
    by_api = _heads(net, state, lambda sim: (sim.trip_pump("335", at=0.5),
                                             sim.burst("15", 0.2, 0.1, 0.01)))
    np.testing.assert_array_equal(by_table, by_api)
    assert not np.allclose(by_api[-1], by_api[0])  # the events did act


def test_reservoir_and_demand_steps_are_schedules_with_one_jump(net3):
    """reservoir_step(to_head) is head_schedule([t, t], [h0, h1]); demand_step(factor) is
    demand_schedule([t, t], [q0, f·q0]) at every junction named."""
    net, state = net3
    h0 = float(state.head["Lake"])
    q0 = float(state.demand["15"])
    step = _heads(net, state, lambda sim: (sim.reservoir_step("Lake", 0.5, delta=-2.0),
                                           sim.demand_step(["15"], 0.5, 1.5)))
    tables = _heads(net, state, lambda sim: (
        sim.head_schedule("Lake", [0.5, 0.5], [h0, h0 - 2.0]),
        sim.demand_schedule("15", [0.5, 0.5], [q0, 1.5 * q0])))
    np.testing.assert_array_equal(step, tables)
    with pytest.raises(hydronet.InputError, match="exactly one"):
        hydronet.Transient(net, duration=1.0, steady_state=state).reservoir_step(
            "Lake", 0.5, to_head=10.0, delta=1.0)


@pytest.mark.parametrize("table, message", [
    (dict(kind="trip_pmp", pump="335", at_s=1.0), "did you mean `trip_pump`"),
    (dict(kind="trip_pump", pump="335", at=1.0), "key 'at': .*did you mean `at_s`"),
    (dict(kind="trip_pump", at_s=1.0), "key 'pump': is missing"),
    (dict(kind="trip_pump", pump="335", at_s=30.0), "within the run in \\[0, 20\\]"),
    (dict(kind="close_valve", link="V", start_s=1.0, law="cubic"), "'cubic'; expected"),
    (dict(kind="reservoir_step", node="R", at_s=1.0), "exactly one of to_MPa"),
    (dict(kind="pump_speed", pump="P", times_s=[1.0], speeds=[-1.0]), "key 'speeds'"),
    (dict(kind="demand_step", nodes=[], at_s=1.0, factor=2.0), "'all' or a non-empty"),
    ("trip_pump", "expected a table"),
])
def test_bad_events_name_the_key(table, message):
    with pytest.raises(hydronet.InputError, match=message):
        parse_event(table, 20.0, "")


def test_cli_event_text_and_helpers():
    """``KIND:key=value`` with lists as a;b;c; element ids and first times of events."""
    e = parse_cli_event("head_schedule:node=River,times_s=1;2,heads_m=220;230", 10.0)
    assert e == dict(kind="head_schedule", node="River", times_s=[1.0, 2.0],
                     heads_m=[220.0, 230.0])
    assert element_ids(e) == [("node", "River", "reservoir")]
    assert event_start(e) == 1.0
    assert parse_cli_event("trip_pump:pump=10,at_s=1", 5.0)["pump"] == "10"  # an id stays text
    with pytest.raises(hydronet.InputError, match="--event"):
        parse_cli_event("trip_pump:pump", 5.0)


def test_cli_event_runs(tmp_path, capsys):
    """``hydronet surge --event`` reaches every API event (here a reservoir head table)."""
    out = tmp_path / "run"
    code = main(["surge", str(NET3), "--event", "reservoir_step:node=Lake,at_s=0.5,delta_m=-1",
                 "--tend", "1", "--dt", "0.005", "--out", str(out), "--no-progress"])
    assert code == 0, capsys.readouterr().err
    assert (out / "settings.json").is_file()


def test_a_study_takes_any_api_event(tmp_path):
    """A study scenario may burst a junction (not possible before the one vocabulary);
    a misspelt event key names the file, the scenario's event and the close match."""
    shutil.copy(ROOT / "examples" / "optimise_regulating_line.toml", tmp_path / "s.toml")
    shutil.copy(ROOT / "networks" / "regulating_line.inp", tmp_path / "regulating_line.inp")
    toml = (tmp_path / "s.toml").read_text().replace('"../networks/regulating_line.inp"',
                                                      '"regulating_line.inp"')
    marker = 'events = [{ kind = "reservoir_step"'
    assert marker in toml
    good = toml.replace(marker, 'events = [{ kind = "burst", node = "J2", start_s = 1.0, '
                                'coeff_m3s_per_sqrt_m = 1e-4 }, { kind = "reservoir_step"')
    (tmp_path / "s.toml").write_text(good)
    study = load_study(tmp_path / "s.toml")
    kinds = [e["kind"] for sc in study.scenarios for e in sc.events]
    assert "burst" in kinds
    (tmp_path / "s.toml").write_text(good.replace("coeff_m3s_per_sqrt_m", "coef"))
    with pytest.raises(hydronet.InputError, match="s.toml: key 'scenarios.*coef'.*did you "
                                                  "mean `coeff_m3s_per_sqrt_m`"):
        load_study(tmp_path / "s.toml")
    (tmp_path / "s.toml").write_text(good.replace('node = "J2"', 'node = "J99"'))
    with pytest.raises(hydronet.InputError, match="J99"):
        load_study(tmp_path / "s.toml")
