"""What a run assumed: every estimated input that enters it is listed in
``Results.stats["assumed"]`` and announced by one AssumptionWarning; tripping or
re-speeding a pump that is off is refused."""

import warnings

import numpy as np
import pytest

import hydronet
from hydronet.elements import pump as pump_law

from .conftest import write_inp

KEYS = {"element", "quantity", "value", "unit", "basis"}


def _pump_line(tmp_path, sidecar: str = ""):
    """R1 - P0 - pump PU1 (three-point curve) - P1 - R2; pipe P9 from J1 to a dead end D
    carries no steady flow."""
    body = """
[JUNCTIONS]
S 0 0
J1 0 0
D 0 0
[RESERVOIRS]
R1 10
R2 45
[PIPES]
P0 R1 S 10 400 0.05 0 Open
P1 J1 R2 1000 400 0.05 0 Open
P9 J1 D 200 150 0.05 0 Open
[PUMPS]
PU1 S J1 HEAD C1
[CURVES]
C1 0 65
C1 100 50
C1 160 30
"""
    path = write_inp(tmp_path, "assumed_line", body)
    if sidecar:
        path.with_suffix(".toml").write_text(sidecar)
    return hydronet.load(path, wave_speed=1000.0)


def _run(sim):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = sim.run()
    return res, [w for w in caught if issubclass(w.category, hydronet.AssumptionWarning)]


def test_trip_lists_pump_estimates_and_warns_once(tmp_path):
    """A trip of a pump without sidecar data: its inertia (Thorley's estimate, the value
    the run used), rated speed, efficiency and four-quadrant characteristic are listed,
    plus the friction factor of the dead-end pipe; one AssumptionWarning names them."""
    net = _pump_line(tmp_path)
    sim = hydronet.Transient(net, dt=0.002, duration=2.0).trip_pump("PU1", at=0.5)
    res, caught = _run(sim)
    assumed = res.stats["assumed"]
    assert all(set(a) == KEYS for a in assumed)
    by = {(a["element"], a["quantity"]): a for a in assumed}
    assert by[("PU1", "inertia")]["value"] == pytest.approx(
        res.stats["pump_inertia_kg_m2"]["PU1"])
    assert by[("PU1", "inertia")]["unit"] == "kg·m²"
    assert "inertia_kg_m2" in by[("PU1", "inertia")]["basis"]
    assert by[("PU1", "rated speed")]["value"] == 1480.0
    assert by[("PU1", "efficiency")]["value"] == pytest.approx(0.75)
    assert ("PU1", "four-quadrant characteristic") in by
    assert ("P9", "friction factor") in by and ("P1", "friction factor") not in by
    assert len(caught) == 1
    text = str(caught[0].message)
    assert "'PU1' inertia" in text and "friction factor of 1 pipe without" in text


def test_measured_inputs_are_not_listed(tmp_path):
    """With the pump's inertia, speed, efficiency and Suter data in the sidecar, and
    friction='none', nothing is estimated: no list entry, no warning."""
    curve = [(0.0, 65.0), (0.1, 50.0), (0.16, 30.0)]  # C1 in m³/s, m
    c = pump_law.head_coefficients(curve, 0.1, 50.0)
    wh, wb = pump_law.suter_tables(c, pump_law.torque_coefficients(c))
    every = slice(None, None, 20)  # 10° steps stand for the manufacturer's table
    theta = np.degrees(pump_law.suter_grid())[every]
    suter = (f"suter_theta_deg = {list(map(float, theta))}\n"
             f"suter_wh = {list(map(float, wh[every]))}\n"
             f"suter_wb = {list(map(float, wb[every]))}\n")
    net = _pump_line(tmp_path, "[pumps.PU1]\ninertia_kg_m2 = 2.0\nrated_speed_rpm = 1450.0\n"
                               "efficiency = 0.8\n" + suter)
    sim = hydronet.Transient(net, dt=0.002, duration=1.0, friction="none")
    res, caught = _run(sim.trip_pump("PU1", at=0.5))
    assert res.stats["assumed"] == []
    assert caught == []


def test_pump_that_keeps_its_speed_adds_no_run_down_estimates(tmp_path):
    """Inertia, speed and efficiency only matter to a pump that runs down: a run without
    an event on the pump lists only the pipe friction estimate."""
    net = _pump_line(tmp_path)
    res, caught = _run(hydronet.Transient(net, dt=0.002, duration=1.0))
    assert [(a["element"], a["quantity"]) for a in res.stats["assumed"]] == \
        [("P9", "friction factor")]
    assert len(caught) == 1


def test_tripping_or_respeeding_an_off_pump_is_refused(net3):
    """Net3's pump 10 is off at t = 0: a trip would do nothing, so it is an InputError
    naming the pump (and so is a speed schedule)."""
    sim = hydronet.Transient(net3, dt=0.005, duration=5.0)
    with pytest.raises(hydronet.InputError, match=r"trip_pump\('10'\): pump '10' is off"):
        sim.trip_pump("10", at=1.0)
    with pytest.raises(hydronet.InputError, match=r"pump_speed\('10'\): pump '10' is off"):
        sim.pump_speed("10", [1.0, 2.0], [1.0, 0.5])
    sim.trip_pump("335", at=1.0)  # the running one is fine


def test_assumption_warning_is_filterable(tmp_path):
    """The warning is an AssumptionWarning (a HydronetWarning): filtering it silences it."""
    net = _pump_line(tmp_path)
    sim = hydronet.Transient(net, dt=0.002, duration=1.0).trip_pump("PU1", at=0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.simplefilter("ignore", hydronet.AssumptionWarning)
        sim.run()
    assert not [w for w in caught if issubclass(w.category, hydronet.AssumptionWarning)]


def test_power_pump_trip_lists_its_rated_point(ky10):
    """ky10's pumps are POWER pumps (no head curve): their rated point is the steady
    operating point and the curve EPANET's one-point shape, both listed as estimates."""
    sim = hydronet.Transient(ky10, dt=0.005, duration=1.0)
    sim.trip_pump("~@Pump-1", at=0.5).record(nodes=[], links=[])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hydronet.HydronetWarning)
        res = sim.run()
    quantities = {a["quantity"] for a in res.stats["assumed"] if a["element"] == "~@Pump-1"}
    assert {"inertia", "rated point", "head curve"} <= quantities
