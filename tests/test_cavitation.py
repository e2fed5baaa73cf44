"""Column separation: discrete vapour (DVCM) and gas (DGCM) cavity models.

Sources: IAPWS-IF97 (IAPWS R7-97(2012)), verification values of its saturation equation;
the severe column separation run of the University of Adelaide copper rig (Bergant &
Simpson 1999; tank head 22 m, V0 = 1.4 m/s, 9 ms closure), measured valve pressure as
digitised from He, Li & Guo (2025), Processes 13(11):3510, Fig. 4
(tests/data/adelaide_severe_valve_pressure.csv, see its README); Wylie (1984) and
Simpson & Bergant (1994) for the cavity models.

What the digitised trace shows (checked by ``test_measured_trace_facts``): first peak
2.10 MPa at 0.034 s on a plateau 0.01–0.055 s; at vapour from about 0.065 s to 0.375 s
(not only "0.2–0.33 s" as issue 6 quotes); first collapse peak 2.06 MPa at 0.446 s (in the
issue's 0.45–0.47 s window, on a plateau 0.43–0.475 s); second 1.87 MPa at 0.78 s. The
trace's vapour plateau reads about -15 kPa instead of the -99 kPa gauge of vapour at
20 °C: the figure's datum is uncertain by about 0.08 MPa (4 % of the peaks).
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import hydronet
from hydronet.elements import cavity
from hydronet.errors import InputError
from hydronet.units import RHO_WATER, G

from .conftest import bundled, split_rig

L, D, A_WAVE = 37.23, 0.0221, 1319.0
AREA = math.pi * D**2 / 4.0
DATA = Path(__file__).parent / "data" / "adelaide_severe_valve_pressure.csv"  # see data/README.md
KPA = RHO_WATER * G / 1000.0  # kPa per m of head


def run(friction="quasi-steady", cavitation="dvcm", n_seg=32, duration=0.8, net=None, **kw):
    net = net or hydronet.load(bundled("adelaide_rig.inp"))
    sim = hydronet.Transient(net, dt=L / A_WAVE / n_seg, duration=duration,
                             friction=friction, cavitation=cavitation, **kw)
    sim.close_valve("V1", start=0.0, duration=0.009)
    return sim.run()


def valve_kpa(res) -> pd.Series:
    return res.head["JV"] * KPA  # elevation 0: head is the gauge pressure head


def peak(p: pd.Series, t0: float, t1: float) -> tuple[float, float]:
    window = p[(p.index >= t0) & (p.index < t1)]
    return float(window.max()), float(window.idxmax())


def rise(p: pd.Series, after: float, level: float = 1000.0) -> float:
    """First time after ``after`` [s] the pressure climbs through ``level`` [kPa]."""
    late = p[p.index > after]
    return float(late.index[np.argmax(late.to_numpy() > level)])


@pytest.fixture(scope="module")
def measured() -> pd.Series:
    assert DATA.exists(), f"measured trace {DATA} is part of the repository"
    d = pd.read_csv(DATA, comment="#").sort_values("t_s")
    return pd.Series(d["p_gauge_kPa"].to_numpy(), index=d["t_s"].to_numpy())


def test_vapour_pressure_iapws():
    """IAPWS-IF97 saturation pressure: 3.53658941 kPa at 300 K (IF97 verification table),
    2.3392 kPa at 20 °C, 101.418 kPa at 100 °C; outside 0–150 °C is an input error."""
    assert cavity.vapour_pressure(300.0 - 273.15) == pytest.approx(3536.58941, rel=1e-8)
    assert cavity.vapour_pressure(20.0) == pytest.approx(2339.2, rel=1e-4)
    assert cavity.vapour_pressure(100.0) == pytest.approx(101418.0, rel=1e-4)
    with pytest.raises(InputError, match="temperature"):
        cavity.vapour_pressure(200.0)


def test_measured_trace_facts(measured):
    """The digitised measurement (see the module docstring) against the issue's numbers."""
    assert peak(measured, 0.0, 0.1)[0] == pytest.approx(2100.0, rel=0.01)
    assert peak(measured, 0.0, 0.1)[1] == pytest.approx(0.034, abs=0.002)
    vapour = measured[(measured.index > 0.07) & (measured.index < 0.37)]
    assert vapour.max() < 0.0  # at vapour throughout, not only 0.2–0.33 s
    p2, t2 = peak(measured, 0.3, 0.6)
    assert p2 == pytest.approx(2060.0, rel=0.01)
    assert 0.43 < t2 < 0.475
    assert peak(measured, 0.6, 0.8)[0] == pytest.approx(1870.0, rel=0.01)


@pytest.mark.parametrize("model", ["dvcm", "dgcm"])
def test_heads_never_below_vapour(model):
    """With a cavity model no node and no pipe point falls below the vapour head
    (-10.112 m gauge at 20 °C); without one the rig's valve falls to about -160 m."""
    hv = cavity.vapour_gauge_head(20.0)
    res = run(cavitation=model, n_seg=16)
    assert res.head.min().min() >= hv - 1e-9
    assert res.envelope["pressure_min"].min() >= hv - 1e-9
    assert res.pipe_envelope["pressure_min"].min() >= hv - 1e-9
    assert res.head["JV"].min() == pytest.approx(hv, abs=1e-3)
    bare = run(cavitation=None, n_seg=16, duration=0.2)
    assert bare.head["JV"].min() < hv - 100.0


def test_vapour_head_follows_temperature():
    """At 60 °C the valve's cavity sits at (p_v(60 °C) - p_atm)/(ρ g) = -9.75 m."""
    res = run(n_seg=16, duration=0.3, temperature=60.0)
    assert res.head["JV"].min() == pytest.approx(cavity.vapour_gauge_head(60.0), abs=1e-9)


@pytest.mark.parametrize("friction, cavitation", [("quasi-steady", "dvcm"),
                                                  ("brunone", "dgcm"),
                                                  ("zielke", "dgcm")])
def test_severe_column_separation_against_measurement(measured, friction, cavitation):
    """Valve pressure, tank 22 m, V0 = 1.4 m/s: first peak within 3 % of the measured
    2.10 MPa; first collapse peak within 15 % of the measured 2.06 MPa and its time within
    10 % of 0.446 s; the first cavity's collapse (the pressure rising through 1 MPa) within
    10 % of the measured 0.38 s."""
    net = hydronet.load(bundled("adelaide_rig.inp"))
    assert float(hydronet.steady(net).flow["P1"]) / AREA == pytest.approx(1.4, rel=0.005)
    p = valve_kpa(run(friction, cavitation, net=net))
    assert peak(p, 0.0, 0.1)[0] == pytest.approx(peak(measured, 0.0, 0.1)[0], rel=0.03)
    p2, t2 = peak(p, 0.3, 0.6)
    m2, mt2 = peak(measured, 0.3, 0.6)
    assert p2 == pytest.approx(m2, rel=0.15)
    assert t2 == pytest.approx(mt2, rel=0.10)
    assert rise(p, 0.2) == pytest.approx(rise(measured, 0.2), rel=0.10)


def test_unsteady_friction_follows_the_measured_decay_of_collapse_peaks(measured):
    """The second collapse peak relative to the first peak: measured 1.87/2.10 = 0.89.
    Brunone and Zielke unsteady friction (with DGCM) reproduce it within 5 %; quasi-steady
    friction overshoots it by more than 10 % (its second collapse is as high as the
    first peak)."""
    ratio_measured = peak(measured, 0.6, 0.8)[0] / peak(measured, 0.0, 0.1)[0]

    def ratio(friction, cavitation):
        p = valve_kpa(run(friction, cavitation, duration=0.85))
        return peak(p, 0.6, 0.85)[0] / peak(p, 0.0, 0.1)[0]

    for friction in ("brunone", "zielke"):
        assert ratio(friction, "dgcm") == pytest.approx(ratio_measured, rel=0.05)
    for model in ("dvcm", "dgcm"):
        assert ratio("quasi-steady", model) > 1.10 * ratio_measured


@pytest.mark.parametrize("friction", ["quasi-steady", "zielke"])
def test_dvcm_converges_with_the_grid(friction):
    """16 → 32 → 64 segments: the collapse peak at the valve changes by less than 2 %
    from 32 to 64 segments (less than from 16 to 32 for quasi-steady friction), its time by
    less than 1 %; with quasi-steady friction also the valve's largest cavity volume by
    less than 1 %."""
    runs = {n: run(friction, "dvcm", n_seg=n, duration=0.6) for n in (16, 32, 64)}
    peaks = {n: peak(valve_kpa(r), 0.3, 0.6) for n, r in runs.items()}
    assert peaks[64][0] == pytest.approx(peaks[32][0], rel=0.02)
    assert peaks[64][1] == pytest.approx(peaks[32][1], rel=0.01)
    if friction == "quasi-steady":
        assert abs(peaks[64][0] - peaks[32][0]) < abs(peaks[32][0] - peaks[16][0])
        vmax = {n: r.cavity_max()["JV"] for n, r in runs.items()}
        assert vmax[64] == pytest.approx(vmax[32], rel=0.01)


def test_dgcm_obeys_the_gas_law_at_every_step():
    """DGCM: at the valve node the free gas keeps ∀_g·(H - H_v) = α0·∀·y_ref at every
    recorded step (isothermal, Wylie 1984), ∀ the node's share of the adjacent reach."""
    hv = cavity.vapour_gauge_head(20.0)
    res = run("quasi-steady", "dgcm", n_seg=16)
    dx = L / 16
    c3 = cavity.gas_constant(1e-7, AREA * dx / 2.0, 20.0)
    product = res.cavity["JV"] * (res.head["JV"] - hv)
    np.testing.assert_allclose(product.to_numpy(), c3, rtol=1e-9)
    assert res.cavity["JV"].max() > 1e-6  # a real cavity of more than 1 mL formed


def test_cavity_results_api():
    """Cavity volumes by node over time, their maxima, the time at vapour, the list of
    cavitating elements; the time at vapour at the valve is the measured trace's 0.31 +
    0.235 + ≥ 0.01 s within 15 % (0.56 s over the first 0.8 s)."""
    res = run(n_seg=16)
    assert res.cavity["JV"].max() == pytest.approx(res.cavity_max()["JV"], rel=1e-12)
    assert res.cavity["T1"].abs().max() == 0.0
    assert res.vapour_time()["JV"] == pytest.approx(0.56, rel=0.15)
    assert res.cavitating()[0] == "JV"
    assert res.pipe_envelope.loc["P1", "cavity_max"] > 0.0
    assert 0.0 < res.pipe_envelope.loc["P1", "x_cavity_max"] <= L
    plain = run(cavitation=None, n_seg=16, duration=0.05)
    with pytest.raises(InputError, match="cavitation"):
        plain.vapour_time()
    assert plain.cavity.empty


def test_pipe_only_junction_equals_interior_point(tmp_path):
    """A junction joined only by pipes in the middle of the rig's pipe is an interior point:
    with DVCM (and quasi-steady or weighting-function friction) the valve head is the same
    to round-off."""
    split_rig(tmp_path)
    two = hydronet.load(tmp_path / "split.inp")
    for friction in ("quasi-steady", "vardy-brown"):
        a = run(friction, "dvcm", n_seg=16).head["JV"]
        b = run(friction, "dvcm", n_seg=16, net=two).head["JV"]
        assert np.abs(a - b).max() < 1e-8


@pytest.mark.parametrize("model", ["dvcm", "dgcm"])
def test_starts_at_rest(model, net3):
    """No event: the cavity models leave a resting network at rest."""
    res = hydronet.Transient(hydronet.load(bundled("adelaide_rig.inp")), dt=L / A_WAVE / 16,
                             duration=0.3, cavitation=model).run()
    assert np.abs(res.head - res.head.iloc[0]).to_numpy().max() < 1e-9
    ref = hydronet.Transient(net3, dt=0.002, duration=0.2).run().head
    res = hydronet.Transient(net3, dt=0.002, duration=0.2, cavitation=model).run().head
    assert np.abs(res - ref).to_numpy().max() < 1e-6


def test_bad_cavity_options():
    net = hydronet.load(bundled("adelaide_rig.inp"))
    for kw, word in ((dict(cavitation="vapour"), "cavitation"),
                     (dict(cavitation="dvcm", temperature=180.0), "temperature"),
                     (dict(cavitation="dgcm", gas_fraction=0.5), "gas_fraction"),
                     (dict(cavitation="dvcm", cavity_psi=0.2), "cavity_psi")):
        with pytest.raises(InputError, match=word):
            hydronet.Transient(net, dt=0.001, duration=0.1, **kw)


def test_moderate_case_forms_a_cavity_at_the_valve(tmp_path):
    """Tank 22 m, V0 = 0.3 m/s (issue 6's moderate case): the reflected down-surge
    (a V0/g ≈ 40 m below about 22 m) reaches vapour and a cavity forms at the valve, of
    about 1.2 mL, which collapses again; its largest volume agrees within 2 % between 16
    and 32 segments. (Its total time at vapour, 0.12–0.14 s over several short episodes,
    varies by about 10 % with the grid.)"""
    text = re.sub(r"(?m)^T2 +[0-9.]+", "T2    21.7279", bundled("adelaide_rig.inp").read_text())
    (tmp_path / "rig.inp").write_text(text)
    shutil.copy(bundled("adelaide_rig.toml"), tmp_path / "rig.toml")
    net = hydronet.load(tmp_path / "rig.inp")
    assert float(hydronet.steady(net).flow["P1"]) / AREA == pytest.approx(0.3, rel=0.01)
    volumes = []
    for n in (16, 32):
        res = run(net=net, n_seg=n, duration=0.5)
        assert 1e-7 < res.cavity_max()["JV"] < 1e-5
        assert res.cavity["JV"].iloc[-100:].min() == 0.0  # collapsed again
        assert res.vapour_time()["JV"] > 0.05
        volumes.append(res.cavity_max()["JV"])
    assert volumes[1] == pytest.approx(volumes[0], rel=0.02)
