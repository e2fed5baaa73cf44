"""The pilot-operated pressure-reducing valve (card pilot-prv-dn50: the paper's valve
parts without the measuring orifice, its pilot sensing the outlet gauge pressure), on a
short branch: it holds its EPANET setting at rest and against an inlet-pressure drop."""

import numpy as np
import pytest

import hydronet
from hydronet.network.catalogue import assign, catalogue

from .conftest import prv_branch_body, write_inp

SETTING = 105.5  # m, ky10's PRV ~@RV-5
INLET = 150.0  # m: 45 m above the setting, so a 15 m drop leaves the valve room to open


def _branch(tmp_path, setting=SETTING):
    path = write_inp(tmp_path, "prv_branch", prv_branch_body(INLET, setting))
    return hydronet.load(path)


def test_spring_is_set_to_the_epanet_setting_and_held_at_rest(tmp_path):
    """Loading sets the pilot spring from the PRV's setting; the coupled steady state holds
    the outlet within 1.5 m of it (the spring's droop and the pilot-seat force, which the
    setting recipe leaves out: pilot_valve.preload_for_setpoint); with no event the flow
    drifts less than 0.1 % over 5 s and the valve is stable where it is."""
    net = _branch(tmp_path)
    default = catalogue()["pilot-prv-dn50"].params["pilot_spring_preload_m"]
    assert net.cards["V"].params["pilot_spring_preload_m"] != pytest.approx(default)
    state = hydronet.steady(net)
    assert abs(state.head["J_OUT"] - SETTING) < 1.5
    assert hydronet.stability(net, "V", steady_state=state).stable
    # allow_coarse: the branch's 1 m connector pipes are one segment at 2 ms (wave speed
    # -58 %); the valve's response does not see it (its outlet after the inlet drop below
    # differs by 3 mm between 2 ms and 0.2 ms)
    res = hydronet.Transient(net, dt=0.002, duration=5.0, steady_state=state,
                             allow_coarse=True).run()
    q = res.flow["V"]
    assert (q - q.iloc[0]).abs().max() < 1e-3 * q.iloc[0]


def test_holds_the_outlet_against_an_inlet_drop(tmp_path):
    """The inlet falls 15 m in 0.5 s; a fixed opening would pass the drop on to the outlet
    (the demand is fixed, so its drop stays and the outlet falls 15 m); the pilot valve
    opens and brings the outlet back within 1.5 m of where it was. (From 130 m instead of
    150 m the same drop leaves only 10 m across the valve and it runs out of opening: the
    outlet then falls 7 m; the card holds about 11 L/s with 25 m to spare, not with 10.)"""
    net = _branch(tmp_path)
    state = hydronet.steady(net)
    # allow_coarse: as above (1 m connectors in one segment; 3 mm against a 0.2 ms run)
    sim = hydronet.Transient(net, dt=0.002, duration=4.0, steady_state=state,
                             allow_coarse=True)
    sim.head_schedule("R_UP", [0.5, 1.0], [INLET, INLET - 15.0])
    res = sim.run()
    outlet = res.head["J_OUT"]
    opening = res.pilot["V"]["opening"]
    assert opening.iloc[-1] > opening.iloc[0]
    assert abs(outlet.loc[3.0:].mean() - state.head["J_OUT"]) < 1.5
    assert np.isfinite(outlet.to_numpy()).all()


def test_shuts_when_the_outlet_is_held_above_its_setting(tmp_path):
    """Downstream a reservoir holds 120 m, above the 105.5 m setting: the pilot shuts the
    valve and the steady state has it closed (a bug: the stand-in's loss grew without
    bound and overflowed, as at ky10's ~@RV-1)."""
    path = write_inp(tmp_path, "prv_shut", f"""
[JUNCTIONS]
J_IN   0  0
J_OUT  0  0
[RESERVOIRS]
R_UP   {INLET}
R_DN   120
[PIPES]
P_UP   R_UP   J_IN  1  100  0.05  0  Open
P_DN   J_OUT  R_DN  1  100  0.05  0  Open
[VALVES]
V  J_IN  J_OUT  50  PRV  {SETTING}  0
[TAGS]
LINK  V  pilot-prv-dn50
""")
    state = hydronet.steady(hydronet.load(path))
    assert abs(state.flow["V"]) < 1e-6
    assert state.pilots["V"][0] < 1e-9  # the main valve on its seat [m]


def test_a_setting_the_spring_cannot_hold_is_refused(tmp_path):
    """Setting 2 m: the 40 N/mm pilot spring would need a negative preload."""
    net = _branch(tmp_path, setting=SETTING)
    with pytest.raises(hydronet.InputError, match="setting"):
        net.valves.loc["V", "setting"] = 2.0
        assign(net, "V", "pilot-prv-dn50")
