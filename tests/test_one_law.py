"""One law, two views: the frequency view linearises the very friction law the transient
steps, and both views speak the same friction-model names.

The transient steps h_f = R·Q|Q| per segment, R fitted to each pipe's steady head loss
(transient.assemble); its small-signal slope is dh_f/dQ = 2 R |Q0| (the derivative of that
function). On a Hazen–Williams network (Net3) the frequency view used to linearise
h_f ∝ Q^1.852 instead, 7.4 % less damping than the transient has.
"""

from __future__ import annotations

import importlib.resources

import numpy as np
import pytest

import hydronet
from hydronet.frequency import NetworkAdmittance
from hydronet.transient.assemble import assemble


@pytest.fixture(scope="module")
def net3():
    return hydronet.load(str(importlib.resources.files("hydronet.networks") / "Net3.inp"))


def test_pipe_damping_is_the_derivative_of_the_transient_law(net3):
    """Per pipe with flow, the admittance's resistance per length times the length equals
    d(N R Q|Q|)/dQ = 2 N R |Q0| of the transient's own assembly (N segments of resistance
    R each), to 1e-12 relative; Net3 is a Hazen–Williams network. (Every pipe on the
    grid, short ones adjusted: the frequency view never lumps.)"""
    assert net3.wn.options.hydraulic.headloss == "H-W"
    y = NetworkAdmittance(net3)
    sim = hydronet.Transient(net3, duration=1.0, short_pipes="adjust")
    model = assemble(net3, y.state, sim.grid)
    segments = np.diff(model.pipes.off) - 1
    flows = y.state.flow.reindex(model.pipe_ids).to_numpy()
    length = net3.pipes.loc[model.pipe_ids, "length"].to_numpy()
    slope = 2.0 * model.pipes.R * segments * np.abs(flows)
    laminar = 32e-6 / (9.81 * net3.pipes.loc[model.pipe_ids, "diameter"].to_numpy() ** 4
                       * np.pi / 4.0)  # the floor of a pipe nearly at rest [s/m³ per m]
    moving = slope / length > 2.0 * laminar
    assert moving.sum() > 80
    np.testing.assert_allclose(y._p_R[moving] * length[moving], slope[moving], rtol=1e-12)


@pytest.mark.parametrize(("transient_name", "frequency_name"),
                         [("quasi-steady", "steady"), ("zielke", "laminar"),
                          ("vardy-brown", "unsteady")])
def test_friction_names_are_shared(net3, transient_name, frequency_name):
    """The transient's friction names select the same frequency-domain model."""
    a = NetworkAdmittance(net3, friction=transient_name).matrix(0.7)
    b = NetworkAdmittance(net3, friction=frequency_name).matrix(0.7)
    assert abs(a - b).max() == 0.0
