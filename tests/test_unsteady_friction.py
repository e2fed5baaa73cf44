"""Unsteady friction (Brunone with Vardy's k; Zielke and Vardy–Brown weighting functions).

Sources: Zielke, J. Basic Eng. 90 (1968) 109–115 (laminar weighting function, exact for
laminar flow); its frequency-domain equivalent, the exact laminar series impedance of
D'Souza & Oldenburger (1964) / Brown (1962) in ``hydronet.elements.pipe.laminar_factor``;
Vardy & Brown, J. Sound Vib. 259 (2003) 1011–1036 (turbulent weighting function); Bergant,
Simpson & Vítkovský, J. Hydraul. Res. 39 (2001) 249–257 (the Adelaide copper rig:
L = 37.23 m, D = 22.1 mm, a = 1319 m/s, Joukowsky rise and period 4L/a).
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

import hydronet
from hydronet.elements import unsteady_friction as uf
from hydronet.elements.pipe import KINEMATIC_VISCOSITY, laminar_factor
from hydronet.errors import InputError
from hydronet.units import G

from .conftest import bundled, split_rig

L, D, A_WAVE = 37.23, 0.0221, 1319.0
AREA = math.pi * D**2 / 4.0
MODELS = ("quasi-steady", "brunone", "zielke", "vardy-brown")


def rig(folder: Path, tank_head: float, downstream_head: float):
    """The bundled Adelaide rig with other tank heads (sets the initial velocity)."""
    text = bundled("adelaide_rig.inp").read_text()
    text = re.sub(r"(?m)^T1 +[0-9.]+", f"T1    {tank_head}", text)
    text = re.sub(r"(?m)^T2 +[0-9.]+", f"T2    {downstream_head}", text)
    (folder / "rig.inp").write_text(text)
    shutil.copy(bundled("adelaide_rig.toml"), folder / "rig.toml")
    return hydronet.load(folder / "rig.inp")


def close(net, friction, n_seg=16, duration=1.0, **kw):
    sim = hydronet.Transient(net, dt=L / A_WAVE / n_seg, duration=duration, friction=friction,
                             **kw)
    sim.close_valve("V1", start=0.0, duration=0.009)
    return sim.run()


@pytest.fixture(scope="module")
def turbulent(tmp_path_factory):
    """Tank head 32 m, V0 = 0.3 m/s (Re ≈ 6600): no column separation."""
    net = rig(tmp_path_factory.mktemp("rig03"), 32.0, 31.7279)
    v0 = float(hydronet.steady(net).flow["P1"]) / AREA
    assert v0 == pytest.approx(0.3, rel=0.01)
    return net, v0


def test_exponential_sums_fit_the_weighting_functions():
    """The fitted Σ m_j e^{-n_j τ} matches Zielke's W and the A*/sqrt(τ) core of
    Vardy–Brown's W within 0.5 % over the whole fitted range (relative error)."""
    dtau, tau_max = 1e-5, 1e-2
    tau = np.geomspace(dtau / 100.0, tau_max, 3000)
    m, n = uf.fit_exponentials(uf.zielke_weight, dtau / 100.0, tau_max, uf.ZIELKE_LONG[0])
    fit = (m[:, None] * np.exp(-np.outer(n, tau))).sum(0)
    assert np.max(np.abs(fit / uf.zielke_weight(tau) - 1.0)) < 0.005
    # Vardy–Brown: the core A*/sqrt(τ) is fitted; e^{-B* τ} is exact (it shifts every n_j)
    def core(t):
        return 1.0 / (2.0 * np.sqrt(math.pi * t))

    m, n = uf.fit_exponentials(core, dtau / 100.0, tau_max, 0.1 / tau_max)
    fit = (m[:, None] * np.exp(-np.outer(n, tau))).sum(0)
    assert np.max(np.abs(fit / core(tau) - 1.0)) < 0.005


@pytest.mark.parametrize("model, reynolds", [("zielke", 1000.0), ("vardy-brown", 3.0e4)])
def test_recursion_reproduces_the_convolution(model, reynolds):
    """y_j ← e_j y_j + g_j ΔV, summed, equals ∫ W(τ(t-u)) V'(u) du (direct quadrature) of a
    smooth velocity history within 1 % (Zielke 1968; Vardy & Brown 2003)."""
    dt, t_end = 2e-4, 0.2
    e, g = uf.weighting_terms(model, D, reynolds, dt, t_end)
    omega = 2 * math.pi * 10.0

    def v(t):
        return 1.0 - np.cos(omega * t)

    y = np.zeros_like(e)
    steps = int(round(t_end / dt))
    for i in range(steps):
        y = e * y + g * (v((i + 1) * dt) - v(i * dt))
    c = 4.0 * KINEMATIC_VISCOSITY / D**2
    weight = uf.zielke_weight if model == "zielke" else \
        (lambda tau: uf.vardy_brown_weight(tau, reynolds))
    exact, _ = quad(lambda u: weight(c * (t_end - u)) * omega * math.sin(omega * u),
                    0.0, t_end, limit=400)
    assert y.sum() == pytest.approx(exact, rel=0.01)


def test_vardy_shear_decay_laminar():
    """Laminar C* = 0.00476 (Vardy & Brown 1996): k = sqrt(C*)/2 = 0.0345; turbulent k
    falls with Reynolds number."""
    assert uf.vardy_shear_decay(1000.0) == pytest.approx(math.sqrt(0.00476) / 2.0, rel=1e-12)
    ks = [uf.vardy_shear_decay(re) for re in (5e3, 3e4, 1e5, 1e6)]
    assert all(np.diff(ks) < 0.0) and ks[-1] > 0.0


def _mode(m: int = 0) -> complex:
    """Exact laminar mode s of reservoir-pipe-closed valve: s·sqrt(F(s))·L/a = jπ(2m+1)/2."""
    target = 1j * math.pi * (2 * m + 1) / 2.0

    def f(s):
        return s * np.sqrt(laminar_factor(s, D)) * L / A_WAVE - target

    s0, s1 = target * A_WAVE / L, target * A_WAVE / L * 1.001
    for _ in range(60):
        f0, f1 = f(s0), f(s1)
        s0, s1 = s1, s1 - f1 * (s1 - s0) / (f1 - f0)
        if abs(s1 - s0) < 1e-12 * abs(s1):
            break
    return complex(s1)


def _decay_rate(res, s1: complex, static: float) -> tuple[float, float]:
    """(σ, ω) of the fundamental in the valve head after closure: the modulus of its
    Fourier coefficient per period, log-linearly fitted; ω from upward crossings."""
    h = res.head["JV"] - static
    t, y = h.index.to_numpy(), h.to_numpy()
    dt = t[1] - t[0]
    period = 2 * math.pi / s1.imag
    ks = range(2, 12)
    amp = [abs(np.sum(y[m] * np.exp(-1j * s1.imag * t[m])) * dt)
           for m in ((t >= k * period) & (t < (k + 1) * period) for k in ks)]
    sigma = -np.polyfit([(k + 0.5) * period for k in ks], np.log(amp), 1)[0]
    up = t[1:][(y[1:] > 0) & (y[:-1] <= 0)]
    return sigma, 2 * math.pi / np.mean(np.diff(up[1:]))


def test_zielke_matches_the_exact_laminar_damping(tmp_path):
    """V0 = 0.05 m/s (Re ≈ 1100): the fundamental's decay rate with Zielke's model within
    2 % of the exact laminar theory (its mode of s·sqrt(F(s))L/a = jπ/2, σ ≈ 0.48 1/s), its
    frequency within 0.5 %. Quasi-steady friction misses the damping by more than 50 %;
    Brunone's model, an approximation, lies between."""
    net = rig(tmp_path, 22.0, 21.9873)
    v0 = float(hydronet.steady(net).flow["P1"]) / AREA
    assert v0 == pytest.approx(0.05, rel=0.02)
    s1 = _mode(0)
    sigma_exact = -s1.real
    duration = 13 * 2 * math.pi / s1.imag
    sigma, omega = _decay_rate(close(net, "zielke", duration=duration), s1, 22.0)
    assert sigma == pytest.approx(sigma_exact, rel=0.02)
    assert omega == pytest.approx(s1.imag, rel=0.005)
    sigma_qs, _ = _decay_rate(close(net, "quasi-steady", duration=duration), s1, 22.0)
    sigma_b, _ = _decay_rate(close(net, "brunone", duration=duration), s1, 22.0)
    assert abs(sigma_qs / sigma_exact - 1.0) > 0.5
    assert abs(sigma_b / sigma_exact - 1.0) < abs(sigma_qs / sigma_exact - 1.0)


@pytest.mark.parametrize("friction", MODELS)
def test_rig_first_rise_and_period(turbulent, friction):
    """Adelaide rig, tank 32 m, V0 = 0.3 m/s, 9 ms closure: first rise a·V0/g within 3 %,
    period 4L/a = 0.1129 s within 1 % (Bergant, Simpson & Vítkovský 2001)."""
    net, v0 = turbulent
    res = close(net, friction, duration=1.2)
    h = res.head["JV"]
    assert h.max() - h.iloc[0] == pytest.approx(A_WAVE * v0 / G, rel=0.03)
    y = (h - 32.0).to_numpy()
    t = h.index.to_numpy()
    up = t[1:][(y[1:] > 0) & (y[:-1] <= 0)]
    assert np.mean(np.diff(up[:6])) == pytest.approx(4 * L / A_WAVE, rel=0.01)


def _peaks(res, ht: float) -> np.ndarray:
    h = res.head["JV"]
    t = h.index.to_numpy()
    period = 4 * L / A_WAVE
    return np.array([h[(t >= k * period) & (t < (k + 1) * period)].max() - ht
                     for k in range(10)])


def test_unsteady_friction_damps_the_first_ten_peaks_and_converges(turbulent):
    """The first ten pressure peaks above the tank head: every unsteady model damps them
    more than quasi-steady friction (after ten periods at least 15 % lower; the measured
    decay of this rig is much faster than quasi-steady, Bergant et al. 2001), and each
    model's peaks agree within 1 % between 16 and 32 segments."""
    net, _ = turbulent
    qs = _peaks(close(net, "quasi-steady", duration=1.2), 32.0)
    for model in MODELS[1:]:
        coarse = _peaks(close(net, model, duration=1.2), 32.0)
        fine = _peaks(close(net, model, n_seg=32, duration=1.2), 32.0)
        np.testing.assert_allclose(coarse, fine, rtol=0.01)
        assert coarse[-1] < 0.85 * qs[-1]
        assert np.all(np.diff(coarse) < 0.0)


@pytest.mark.parametrize("friction", MODELS[1:])
def test_starts_at_rest(friction, net3):
    """No event: the heads stay flat with every unsteady model (the rig to round-off; Net3
    as flat as with quasi-steady friction, whose 0.06 mm drift comes from its tanks)."""
    net = hydronet.load(bundled("adelaide_rig.inp"))
    res = hydronet.Transient(net, dt=L / A_WAVE / 16, duration=0.3, friction=friction).run()
    assert np.abs(res.head - res.head.iloc[0]).to_numpy().max() < 1e-9
    ref = hydronet.Transient(net3, dt=0.002, duration=0.2).run().head
    res = hydronet.Transient(net3, dt=0.002, duration=0.2, friction=friction).run().head
    drift = np.abs(res - res.iloc[0]).to_numpy().max()
    assert drift < np.abs(ref - ref.iloc[0]).to_numpy().max() + 1e-5


def test_split_pipe_equals_one_pipe(tmp_path):
    """A junction in the middle of the rig's pipe is an interior point: with the weighting
    models the valve head is the same to round-off; with Brunone's model (a one-sided
    gradient at pipe ends) the difference shrinks with the grid."""
    split_rig(tmp_path)
    one, two = hydronet.load(bundled("adelaide_rig.inp")), hydronet.load(tmp_path / "split.inp")
    for model in ("zielke", "vardy-brown"):
        diff = close(one, model, duration=0.5).head["JV"] - close(two, model,
                                                                 duration=0.5).head["JV"]
        assert np.abs(diff).max() < 1e-8
    gaps = [np.abs(close(one, "brunone", n, 0.5).head["JV"] -
                   close(two, "brunone", n, 0.5).head["JV"]).mean() for n in (16, 32)]
    assert gaps[1] < 0.6 * gaps[0]


def test_bad_friction_options():
    net = hydronet.load(bundled("adelaide_rig.inp"))
    with pytest.raises(InputError, match="friction"):
        hydronet.Transient(net, dt=0.001, duration=0.1, friction="darcy")


@pytest.mark.parametrize("friction, cavitation", [("brunone", "dvcm"), ("zielke", "dgcm")])
def test_progress_blocks_do_not_change_the_run(friction, cavitation, monkeypatch):
    """The compiled loop returns to Python between blocks of steps (every run, so that
    signals act within it); the models' history (previous flows, weighting terms,
    cavities) carries over exactly: one block and a hundred give the same heads."""
    from hydronet.transient import simulation

    net = hydronet.load(bundled("adelaide_rig.inp"))
    heads = []
    for blocks in (1, 100):
        monkeypatch.setattr(simulation, "PROGRESS_BLOCKS", blocks)
        sim = hydronet.Transient(net, dt=L / A_WAVE / 16, duration=0.5, friction=friction,
                                 cavitation=cavitation)
        sim.close_valve("V1", start=0.0, duration=0.009)
        heads.append(sim.run().head["JV"])
    assert np.abs(heads[0] - heads[1]).max() == 0.0
