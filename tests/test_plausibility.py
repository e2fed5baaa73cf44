"""Checks after every run: pressures below the vapour pressure without a cavity model
(VapourWarning) and pressures beyond a plausible bound (PlausibilityWarning).

The line: reservoir R1 (100 m) - 1 km of DN500 - J1 - valve V1 - R2, 0.40 m³/s (2.04 m/s).
An instantaneous closure raises J1 by the Joukowsky head a·V/g = 1200 × 2.04 / 9.81 =
250 m (J1's steady pressure is 94 m), and the reflection then drives it ~250 m below the
steady head, far below the vapour pressure (-10.1 m gauge at 20 °C).
"""

import math
import warnings

import pytest

import hydronet
from hydronet.elements import cavity as cavity_law
from hydronet.transient import plausibility
from hydronet.units import G

from .conftest import valve_line


def _run(net, event, **options):
    sim = hydronet.Transient(net, duration=3.0, **options)
    event(sim)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = sim.run()
    return res, caught


def _of(caught, category):
    return [str(w.message) for w in caught if issubclass(w.category, category)]


def _closure(sim):
    sim.close_valve("V1", 0.5, 0.0)


def test_pressure_below_vapour_warns_once_naming_the_worst_place(tmp_path):
    """One VapourWarning naming the worst place, its depth below the vapour pressure and
    the cavity option; it is also in stats["warnings"]."""
    net = hydronet.load(valve_line(tmp_path))
    res, caught = _run(net, _closure)
    found = _of(caught, hydronet.VapourWarning)
    assert len(found) == 1
    hv = cavity_law.vapour_gauge_head(20.0)
    lowest = min(res.envelope["pressure_min"].min(), res.pipe_envelope["pressure_min"].min())
    assert lowest < hv - 100.0
    assert f"worst {hv - lowest:.1f} m below it" in found[0]
    assert "'J1'" in found[0] or "pipe 'P1'" in found[0]
    assert 'cavitation="dvcm"' in found[0]
    assert found[0] in res.stats["warnings"]


def test_no_vapour_warning_with_a_cavity_model(tmp_path):
    net = hydronet.load(valve_line(tmp_path))
    _, caught = _run(net, _closure, cavitation="dvcm")
    assert _of(caught, hydronet.VapourWarning) == []


def test_interior_pipe_point_below_vapour_is_named_with_its_distance(tmp_path):
    """The check reads every pipe point (the pipe envelope), not only the nodes: with the
    node envelope of the same run lifted above vapour, the worst place is the pipe point,
    named with its distance from the pipe's start."""
    net = hydronet.load(valve_line(tmp_path))
    res, _ = _run(net, _closure)
    res.envelope["pressure_min"] = 0.0  # as if every node stayed above vapour
    text = plausibility.vapour_issue(net, res, 20.0)
    x = res.pipe_envelope.at["P1", "x_pressure_min"]
    assert 0.0 < x < 1000.0
    assert f"pipe 'P1', {x:.4g} m from its start node 'R1'" in text
    assert "at 0 nodes and in 1 pipes" in text


def test_sidecar_limit_gives_a_plausibility_warning(tmp_path):
    """With [limits] max_pressure_m = 200 in the sidecar, the 344 m peak at J1 is named."""
    path = valve_line(tmp_path)
    path.with_suffix(".toml").write_text("[limits]\nmax_pressure_m = 200.0\n")
    res, caught = _run(hydronet.load(path), _closure, cavitation="dvcm")
    found = _of(caught, hydronet.PlausibilityWarning)
    assert len(found) == 1
    assert "max_pressure_m = 200 m" in found[0]
    assert "node 'J1'" in found[0] or "pipe 'P1'" in found[0]
    assert res.envelope.at["J1", "pressure_max"] > 200.0


def test_default_bound_flags_an_implausible_pressure(tmp_path):
    """Raising R1 by 900 m within a second drives the line to ~1,000 m, beyond twice the
    steady pressure plus the Joukowsky rise of the fastest pipe (2 × 94 + 250 = 438 m)."""
    net = hydronet.load(valve_line(tmp_path))
    res, caught = _run(net, lambda s: s.head_schedule("R1", [0.5, 1.5], [100.0, 1000.0]))
    found = _of(caught, hydronet.PlausibilityWarning)
    assert len(found) == 1
    assert "plausible bound of 438" in found[0] and "Joukowsky" in found[0]


def test_ordinary_closure_is_plausible(tmp_path):
    """A 2 s closure of the line (a surge within the Joukowsky head) raises no
    plausibility warning."""
    net = hydronet.load(valve_line(tmp_path))
    _, caught = _run(net, lambda s: s.close_valve("V1", 0.5, 2.0))
    assert _of(caught, hydronet.PlausibilityWarning) == []


def test_bad_limit_is_an_input_error(tmp_path):
    path = valve_line(tmp_path)
    path.with_suffix(".toml").write_text("[limits]\nmax_pressure_m = -5\n")
    sim = hydronet.Transient(hydronet.load(path), duration=1.0)
    with pytest.raises(hydronet.InputError, match=r"\[limits\] max_pressure_m"):
        sim.run()


def test_cavity_model_doubles_the_joukowsky_term(tmp_path):
    """With a cavity model the bound allows the rejoining columns' pulse: 2 p + 2 a·V/g."""
    net = hydronet.load(valve_line(tmp_path))
    state = hydronet.steady(net)
    plain, _ = plausibility.pressure_bound(net, state)
    cavitating, basis = plausibility.pressure_bound(net, state, cavitation=True)
    joukowsky = 1200.0 * float(state.flow["P1"]) / (math.pi * 0.25**2) / G
    assert cavitating - plain == pytest.approx(joukowsky, rel=1e-6)
    assert "twice the Joukowsky rise" in basis
