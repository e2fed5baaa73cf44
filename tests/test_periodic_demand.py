"""``periodic_demand``: a sinusoidal demand at a junction (HAMMER's periodic head-flow
element on flow), the event written as one registered class
(``hydronet.transient.event_kinds.PeriodicDemand``) and reached from the API, the CLI's
``--event`` and study files through the registry.

Analytic case: reservoir R (head H0) - frictionless pipe (L, a, area A) - dead-end
junction J. A change Δq of the demand at J sends a wave of ΔH = -(a/(gA))·Δq = -(a/g)·ΔV
(Joukowsky, Wylie & Streeter, *Fluid Transients in Systems*, 1993, eq. 3-1) towards the
reservoir, which reflects it inverted; it is back at J after 2L/a. With B = a/(gA) and
h = H_J - H_J(0), the characteristics give exactly
h(t) = -h(t - 2L/a) - B·[q'(t) - q'(t - 2L/a)], q' = q - q0 (h = -B·q'(t) before the
first reflection returns).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import hydronet
from hydronet.errors import InputError
from hydronet.transient.event_kinds import apply_event, parse_cli_event
from hydronet.units import G

from .conftest import write_inp

L, D, A_WAVE, DT = 1000.0, 0.3, 1000.0, 0.001  # m, m, m/s, s (1000 segments: no adjustment)
START, AMPLITUDE, PERIOD = 0.5, 0.01, 0.8  # s, m³/s, s
DURATION = 6.0  # s: three round trips 2L/a
# Hazen–Williams C = 1e6: EPANET's steady head loss is ~1e-9 m, so the frictionless line
# starts at rest with its steady demand of 20 L/s
LINE = """
[JUNCTIONS]
J  0  20
[RESERVOIRS]
R  100
[PIPES]
P  R  J  1000  300  1e6  0  Open
"""


@pytest.fixture()
def line(tmp_path):
    return hydronet.load(write_inp(tmp_path, "periodic", LINE, headloss="H-W"),
                         wave_speed=A_WAVE)


def _heads(net, add, duration=DURATION):
    sim = hydronet.Transient(net, dt=DT, duration=duration, friction="none")
    add(sim)
    return sim.run().head["J"]


def test_the_head_follows_joukowsky_and_the_reflections(line):
    """Before the reflection returns the head at J mirrors the demand, h = -B·q' (its
    peak B·amplitude = (a/g)·ΔV_max, W&S eq. 3-1); after it, the exact reflection sum.
    Both within 2 % of B·amplitude (the tabulated sine is within 0.12 %)."""
    h = _heads(line, lambda s: s.periodic_demand("J", start=START, amplitude=AMPLITUDE,
                                                 period=PERIOD))
    t = h.index.to_numpy()
    rise = h.to_numpy() - h.iloc[0]
    b = A_WAVE / (G * math.pi * D ** 2 / 4.0)
    scale = b * AMPLITUDE  # 14.4 m
    q = np.where(t >= START, AMPLITUDE * np.sin(2.0 * math.pi * (t - START) / PERIOD), 0.0)
    n = int(round(2.0 * L / A_WAVE / DT))
    expected = np.zeros_like(q)
    for k in range(len(t)):
        expected[k] = -b * q[k] + ((-expected[k - n] + b * q[k - n]) if k >= n else 0.0)
    first = (t >= START) & (t < START + 2.0 * L / A_WAVE)
    assert rise[first].max() == pytest.approx(scale, rel=0.02)
    assert rise[first].min() == pytest.approx(-scale, rel=0.02)
    assert np.abs(rise - expected).max() <= 0.02 * scale
    assert np.abs(rise[t < START]).max() < 1e-6  # at rest until it starts


def test_api_cli_and_study_tables_give_one_run(line):
    """The API call and the CLI text (as a study table parses) build the same event
    object: the very heads, bit for bit; ``cycles`` ends the oscillation."""
    cli = parse_cli_event("periodic_demand:node=J,start_s=0.5,amplitude_m3s=0.01,"
                          "period_s=0.8,cycles=2", 3.0)
    by_cli = _heads(line, lambda s: apply_event(s, cli), 3.0)
    by_api = _heads(line, lambda s: s.periodic_demand("J", 0.5, 0.01, 0.8, cycles=2), 3.0)
    np.testing.assert_array_equal(by_cli.to_numpy(), by_api.to_numpy())
    sim = hydronet.Transient(line, dt=DT, duration=3.0).periodic_demand("J", 0.5, 0.01, 0.8,
                                                                        cycles=2)
    (event,) = sim._events
    t, v = event.table(sim)
    assert t[-1] == pytest.approx(0.5 + 2 * 0.8) and v[-1] == v[0] == pytest.approx(0.02)
    assert sim.events[-1] == dict(event="periodic_demand", node="J", start=0.5,
                                  amplitude=0.01, period=0.8, cycles=2.0)


def test_at_a_point_inside_the_pipe_the_wave_goes_both_ways(line):
    """At the pipe's mid-point ("P@500", a junction of the split network) the demand
    sends a wave into each half: h = -(B/2)·q' until the first reflections return
    (from both ends after 2·(L/2)/a = 1 s), so the peak is B·amplitude/2 (2 %)."""
    sim = hydronet.Transient(line, dt=DT, duration=1.5, friction="none")
    sim.periodic_demand("P@500", start=0.2, amplitude=AMPLITUDE, period=0.4)
    h = sim.run().head["P@500"]
    t = h.index.to_numpy()
    rise = h.to_numpy() - h.iloc[0]
    half = 0.5 * A_WAVE / (G * math.pi * D ** 2 / 4.0) * AMPLITUDE
    first = (t >= 0.2) & (t < 1.2)
    assert rise[first].max() == pytest.approx(half, rel=0.02)
    assert rise[first].min() == pytest.approx(-half, rel=0.02)


def test_the_automatic_dt_resolves_the_period(line):
    sim = hydronet.Transient(line, duration=DURATION).periodic_demand("J", 0.5, 0.01, 0.8)
    assert sim.dt <= 0.8 / 20 + 1e-12
    assert "the period of the periodic demand at 'J'" in sim.dt_reason


@pytest.mark.parametrize("call, message", [
    (lambda s: s.periodic_demand("R", 0.5, 0.01, 0.8), "'R' is a reservoir, expected a "
                                                        "junction"),
    (lambda s: s.periodic_demand("J", 0.5, 0.01, 0.8, cycles=10), "must be > 0 and end "
                                                                   "within the run"),
    (lambda s: s.periodic_demand("J", 0.5, 0.01, -1.0), "period must be a positive"),
    (lambda s: s.demand_schedule("J", [1.0], [0.0]).periodic_demand("J", 0.5, 0.01, 0.8),
     "a second periodic_demand on 'J'"),
])
def test_bad_periodic_demands_are_refused(line, call, message):
    with pytest.raises(InputError, match=message):
        call(hydronet.Transient(line, dt=DT, duration=DURATION))
