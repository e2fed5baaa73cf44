"""Surge devices placed by the .inp's own [TAGS] NODE lines and by the sidecar."""

import pytest

import hydronet

from .conftest import write_inp

BODY = """
[JUNCTIONS]
J1  0  0
[RESERVOIRS]
R1  50
R2  40
[PIPES]
P1  R1  J1  500  300  0.05  0  Open
P2  J1  R2  500  300  0.05  0  Open
[TAGS]
NODE  J1  surge-tank-standpipe
"""


def test_tagged_node_gets_its_device(tmp_path):
    """A [TAGS] NODE line naming a device card puts that device at the node in every run:
    the same results as sim.add_device(node, card), and recorded in res.surge."""
    net = hydronet.load(write_inp(tmp_path, "tagged", BODY))
    assert net.devices == {"J1": ("surge-tank-standpipe", {})}
    sim = hydronet.Transient(net, dt=0.01, duration=2.0)
    assert [e["event"] for e in sim.events] == ["add_surge_tank"]
    sim.demand_schedule("J1", [0.5, 0.6], [0.0, 0.05])
    tagged = sim.run()
    plain_net = hydronet.load(write_inp(tmp_path, "plain", BODY.replace(
        "NODE  J1  surge-tank-standpipe", "")))
    sim2 = hydronet.Transient(plain_net, dt=0.01, duration=2.0)
    sim2.add_device("J1", "surge-tank-standpipe")
    sim2.demand_schedule("J1", [0.5, 0.6], [0.0, 0.05])
    by_hand = sim2.run()
    assert (tagged.head["J1"] - by_hand.head["J1"]).abs().max() < 1e-12
    assert not tagged.surge.empty


def test_sidecar_overrides_and_errors(tmp_path):
    path = write_inp(tmp_path, "side", BODY)
    (tmp_path / "side.toml").write_text('[devices.J1]\narea_m2 = 3.0\n')
    net = hydronet.load(path)
    assert net.devices["J1"] == ("surge-tank-standpipe", {"area_m2": 3.0})
    (tmp_path / "side.toml").write_text('[devices.J9]\ncard = "surge-tank-standpipe"\n')
    with pytest.raises(hydronet.InputError, match="J9"):
        hydronet.load(path)
    (tmp_path / "side.toml").write_text('[devices.J1]\ncard = "gate-wedge"\n')
    with pytest.raises(hydronet.InputError, match="device card"):
        hydronet.load(path)
