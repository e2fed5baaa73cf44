"""The compiled kernels see one type of Engine, whatever the network and the run.

numba compiles ``kernels.advance`` (everything inlined into it: a minute or more of CPU)
once per distinct type of its arguments; an array's dtype, layout, dimensions and
writeability are all part of the type. These tests build the Engine of runs that use
different parts of the engine (valves, pumps, tanks, pilot valves, surge devices, cavity
and unsteady friction models, controls) and compare numba's types of them without
compiling anything: ``kernels.advance`` is replaced by a probe that stops the run at its
first call.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

import hydronet
from hydronet.transient import state

from .conftest import first_advance_arguments, valve_line, write_inp


def _types(sim: hydronet.Transient, monkeypatch) -> tuple:
    """numba's types of the arguments ``sim.run()`` hands ``kernels.advance``."""
    return tuple(numba.typeof(a) for a in first_advance_arguments(sim, monkeypatch))


def test_every_kind_of_run_gives_the_kernels_one_type(tmp_path, net3, ky10, monkeypatch):
    """Seven runs (a valve line; with cavities and unsteady friction; with an air vessel;
    with a control; Net3 with a pump trip; ky10 with pilot valves; a pipe without any
    device) give ``advance`` arguments of one numba type: the suite compiles it once."""
    line = hydronet.load(valve_line(tmp_path))
    plain = hydronet.Transient(line, dt=0.01, duration=1.0)
    plain.close_valve("V1", start=0.1, duration=0.5)
    models = hydronet.Transient(line, dt=0.01, duration=1.0, cavitation="dgcm",
                                friction="zielke")
    models.close_valve("V1", start=0.1, duration=0.0)
    vessel = hydronet.Transient(line, dt=0.01, duration=1.0)
    vessel.add_air_vessel("J1", volume=2.0, gas_volume=1.0, area=1.0, exponent=1.2)
    vessel.close_valve("V1", start=0.1, duration=0.0)
    control = hydronet.Transient(line, dt=0.01, duration=1.0)
    control.when("J1", below=10.0, then="close_valve", target="V1", duration=0.1)
    trip = hydronet.Transient(net3, duration=1.0)
    trip.trip_pump("335", at=0.1)
    pilots = hydronet.Transient(ky10, duration=1.0)
    bare = hydronet.Transient(hydronet.load(write_inp(tmp_path, "bare", """
[JUNCTIONS]
J1  0  5
[RESERVOIRS]
R1  100
[PIPES]
P1  R1  J1  1000  300  0.05  0  Open
""")), dt=0.01, duration=1.0)
    runs = dict(plain=plain, models=models, vessel=vessel, control=control, trip=trip,
                pilots=pilots, bare=bare)
    types = {name: _types(sim, monkeypatch) for name, sim in runs.items()}
    for name, found in types.items():
        assert found == types["plain"], f"{name}: {found} != {types['plain']}"


def test_fixed_gives_each_field_its_type_and_keeps_what_is_right():
    """``state.fixed``: a float field given integers becomes float64, a read-only or
    strided array a writeable C-contiguous copy with the same values; an array already
    right is the same object; floats in an integer field and a wrong number of dimensions
    are errors naming the field."""
    kind = np.array([0, 2], np.int64)
    base = np.arange(6.0)
    readonly = base[::2].copy()
    readonly.flags.writeable = False
    value = base[::3]  # strided: not C-contiguous
    got = state.fixed(state.Triggers(kind=kind, node=np.array([1, 1], np.int32),
                                     value=value, armed=[1, 0]))
    assert got.kind is kind
    assert got.node.dtype == np.int64 and got.armed.dtype == np.int64
    assert got.value.flags.c_contiguous and np.array_equal(got.value, [0.0, 3.0])
    schedules = state.fixed(state.Schedules(off=np.array([0, 2]), t=readonly, v=[1, 2]))
    assert schedules.t.flags.writeable and np.array_equal(schedules.t, [0.0, 2.0, 4.0])
    assert schedules.v.dtype == np.float64
    with pytest.raises(TypeError, match="Triggers.kind"):
        state.fixed(state.Triggers(kind=np.zeros(2), node=kind, value=value, armed=kind))
    with pytest.raises(TypeError, match="Schedules.t"):
        state.fixed(state.Schedules(off=kind, t=np.zeros((2, 2)), v=np.zeros(2)))
