"""Surge devices in the frequency domain: a device at a node is a shunt admittance of the
network (elements.surge_devices.admittance_of), checked against the analytic
mass-oscillation frequency."""

import math

import pytest

import hydronet
from hydronet.elements.surge_devices import admittance_of
from hydronet.frequency.admittance import NetworkAdmittance

from .conftest import write_inp

L, D, A_TANK = 2000.0, 0.3, 10.0


def _line(tmp_path):
    return hydronet.load(write_inp(tmp_path, "tank_line", f"""
[JUNCTIONS]
J1  0  0
[RESERVOIRS]
R1  50
[PIPES]
P1  R1  J1  {L}  {D * 1000}  0.05  0  Open
"""))


def test_surge_tank_resonates_at_the_mass_oscillation_frequency(tmp_path):
    """Reservoir - 2 km pipe - open surge tank of 10 m², no flow (no friction): the first
    resonance at the tank is the mass oscillation, f = sqrt(g·A_p/(L·A_s))/2π
    (Wylie & Streeter 1993, §13.2), within 1 % (the water column's compressibility moves
    it by (ωL/a)²/3 ≈ 5e-5 here). Without the tank the node is a dead end resonating at
    a/4L instead."""
    net = _line(tmp_path)
    a_pipe = math.pi * D**2 / 4.0
    expected = math.sqrt(9.80665 * a_pipe / (L * A_TANK)) / (2.0 * math.pi)
    with_tank = NetworkAdmittance(net, shunts={"J1": admittance_of("surge_tank",
                                                                   area=A_TANK)})
    found = hydronet.resonances(with_tank, "J1", fmax=3.0 * expected)
    assert abs(found[0] - expected) < 0.01 * expected
    plain = hydronet.resonances(NetworkAdmittance(net), "J1", fmax=3.0 * expected)
    assert len(plain) == 0 or plain[0] > 10.0 * expected


def test_device_at_a_reservoir_or_unknown_node_is_refused(tmp_path):
    net = _line(tmp_path)
    with pytest.raises(hydronet.InputError, match="R1"):
        NetworkAdmittance(net, shunts={"R1": admittance_of("surge_tank", area=1.0)})
    with pytest.raises(hydronet.InputError, match="nope"):
        NetworkAdmittance(net, shunts={"nope": admittance_of("surge_tank", area=1.0)})


def test_a_pipe_without_flow_is_damped_by_its_laminar_slope(tmp_path):
    """The steady-friction view of a pipe that carries no flow: the slope of h_f ∝ Q² is
    zero there, so the pipe would ring undamped; it gets the Poiseuille slope 32ν/(gD²A)
    instead (the small-signal friction of water at rest). At a dead end's first resonance
    a/4L the impedance is then finite and real, Z = B·tanh(γL) ≈ B/(αL) = 2B²/(R'·L) with
    γ ≈ jω/a + α, α = R'/(2B) for light damping (R' the laminar slope), within 5 %."""
    import numpy as np

    from hydronet.frequency.admittance import NetworkAdmittance

    net = _line(tmp_path)
    a_wave = float(net.pipes.loc["P1", "wave_speed"])
    area = math.pi * D**2 / 4.0
    slope = 32.0 * 1.0e-6 / (9.80665 * D**2 * area)
    b = a_wave / (9.80665 * area)
    f1 = a_wave / (4.0 * L)
    z = NetworkAdmittance(net).impedance_matrix(["J1"], 2j * math.pi * f1)[0, 0]
    assert np.isfinite(z)
    expected = 2.0 * b**2 / (slope * L)
    assert abs(z.real - expected) < 0.05 * expected
    assert abs(z.imag) < 0.01 * expected
