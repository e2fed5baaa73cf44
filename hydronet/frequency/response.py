"""Public frequency-domain API: driving-point impedance, frequency response, resonances.

All three take a :class:`~hydronet.network.model.Network` (with an optional precomputed
``steady_state``) or a prebuilt :class:`~hydronet.frequency.admittance.NetworkAdmittance`
(which saves the steady state and the assembly when several are asked of one network).
Frequencies are in Hz; heads in m, flows in m³/s, impedance h'/q' in s/m².
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from hydronet.errors import InputError
from hydronet.frequency.admittance import NetworkAdmittance
from hydronet.network.model import Network
from hydronet.steady import SteadyState


def admittance_of(net: Network | NetworkAdmittance, steady_state: SteadyState | None = None,
                  friction: str = "steady", demand_model: str = "fixed") -> NetworkAdmittance:
    """``net`` itself if it is already a NetworkAdmittance, else one built from it."""
    if isinstance(net, NetworkAdmittance):
        return net
    return NetworkAdmittance(net, steady_state, friction=friction, demand_model=demand_model)


def impedance(net: Network | NetworkAdmittance, at: str, freqs,
              steady_state: SteadyState | None = None, friction: str = "steady",
              demand_model: str = "fixed") -> pd.Series:
    """Driving-point impedance Z = h'/q' [s/m²] at node ``at``: the head answer [m] to a
    unit flow injected there [m³/s], a complex Series indexed by frequency [Hz]. Zero at a
    fixed-head node."""
    y = admittance_of(net, steady_state, friction, demand_model)
    f = check_frequencies(freqs)
    i = y.index(at)
    z = np.zeros(len(f), dtype=complex)
    if i >= 0:
        rhs = np.zeros(y.size, dtype=complex)
        rhs[i] = 1.0
        for k, fk in enumerate(f):
            z[k] = y.solve(fk, rhs)[i]
    return pd.Series(z, index=pd.Index(f, name="frequency_hz"), name=f"Z_{at}")


def frequency_response(net: Network | NetworkAdmittance, excite: str, measure, freqs,
                       steady_state: SteadyState | None = None, friction: str = "steady",
                       demand_model: str = "fixed") -> pd.DataFrame:
    """Head answer h' [m] at the ``measure`` nodes to a unit excitation, a complex DataFrame
    indexed by frequency [Hz] with one column per measured node.

    ``excite`` is a node id (a unit flow injection, 1 m³/s: the answer is the transfer
    impedance [s/m²]; a demand increase is a negative injection) or a valve id (a unit
    oscillation of its relative opening τ: the answer is in m per unit τ)."""
    y = admittance_of(net, steady_state, friction, demand_model)
    f = check_frequencies(freqs)
    nodes = [measure] if isinstance(measure, str) else list(measure)
    if not nodes:
        raise InputError("frequency_response: measure names no node")
    rows = np.array([y.index(n) for n in nodes])
    rhs = y.injection(excite)
    out = np.zeros((len(f), len(nodes)), dtype=complex)
    if np.any(rhs != 0.0):
        live = rows >= 0
        for k, fk in enumerate(f):
            out[k, live] = y.solve(fk, rhs)[rows[live]]
    return pd.DataFrame(out, index=pd.Index(f, name="frequency_hz"), columns=nodes)


def resonances(net: Network | NetworkAdmittance, at: str, fmax: float,
               points: int | None = None, steady_state: SteadyState | None = None,
               friction: str = "steady", demand_model: str = "fixed",
               sweep: pd.Series | None = None) -> np.ndarray:
    """Natural frequencies [Hz] seen at node ``at`` up to ``fmax``: the peaks of |Z|.

    Peaks are found without resolving them on a grid, so a peak narrower than the sample
    spacing is not lost, and the search below a frequency does not depend on ``fmax``:

    1. Z is sampled every ``mode_spacing / SAMPLES_PER_MODE`` Hz (:func:`mode_spacing`,
       the mean spacing of the network's natural frequencies from its pipes' travel
       times), plus :data:`LOG_POINTS_PER_DECADE` log-spaced samples from
       :data:`LOWEST_FREQUENCY` (for the modes of tanks, vessels and pilot valves, which
       the pipes' count leaves out), on a grid fixed in frequency, not by ``fmax``;
    2. in windows of :data:`WINDOW_MODES` mean spacings (each with a quarter-window of
       samples either side), Z is fitted by a rational function with the AAA algorithm
       (Nakatsukasa, Sète & Trefethen, *SIAM J. Sci. Comput.* 40, 2018): Z is meromorphic
       and each mode is a pole, which the fit places from the samples around it, however
       narrow its peak. A window whose samples the fit does not match to
       :data:`FIT_TOLERANCE` gets twice the samples, up to :data:`MAX_DOUBLINGS` times;
    3. each peak of |fit| (searched at :data:`FINE` points per sample interval) is
       refined on the fit and checked against Z itself there (one solve): if they agree
       to :data:`VERIFY` it stands (on Net3 within 3e-9 of the peak of Z refined on Z
       alone), else the peak of Z nearby is refined on Z (:func:`_refine_peak`, to
       :data:`PEAK_TOLERANCE`), and dropped if Z has none (a peak of the fit only).

    On Net3 at node 10 this finds all 108 peaks below 2 Hz that a 50 µHz sweep shows
    (the old sweep of 1000 samples found 95 of them at fmax = 2 Hz, 2 at fmax = 200 Hz).
    ``points`` (optional) asks for at least ``points`` samples below ``fmax`` (a finer
    uniform step if fmax/points is finer than the network's); a precomputed ``sweep``
    (``impedance`` at any frequencies) adds its samples. Either makes the result depend on
    ``fmax`` (only by resolving more). Cost: about ``SAMPLES_PER_MODE · fmax /
    mode_spacing`` sparse solves plus one per resonance, and a small rational fit per
    window (Net3 at node 10, fmax = 200 Hz: 9 722 resonances from ~78 000 solves).
    """
    y = admittance_of(net, steady_state, friction, demand_model)
    try:
        fmax = float(fmax)
    except (TypeError, ValueError):
        raise InputError(f"fmax must be a number of Hz, got {fmax!r}") from None
    if not (math.isfinite(fmax) and fmax > 0.0):
        raise InputError(f"fmax must be a positive number of Hz, got {fmax!r}")
    if points is not None and int(points) < 3:
        raise InputError(f"points must be at least 3, got {points!r}")
    i = y.index(at)
    if i < 0:
        return np.array([])
    rhs = np.zeros(y.size, dtype=complex)
    rhs[i] = 1.0

    def z_at(fk: float) -> complex:
        try:
            return complex(y.solve(fk, rhs)[i])
        except (RuntimeError, ZeroDivisionError):  # exactly singular: on a pole itself
            return complex(math.inf)

    spacing = mode_spacing(y)
    step = spacing / SAMPLES_PER_MODE
    if points is not None:
        step = min(step, fmax / int(points))
    # windows [k W, (k+1) W) at fixed places; the last one is cut at fmax for the answer,
    # not for its fit, so that the peaks below a frequency are the same for any fmax
    width = WINDOW_MODES * spacing if math.isfinite(spacing) else fmax
    windows = max(1, math.ceil(fmax / width))
    reach = (windows + OVERLAP) * width
    count = int(reach / step) if math.isfinite(step) else 0
    if count > MAX_SAMPLES:
        raise InputError(
            f"resonances up to {fmax:g} Hz: this network has a natural frequency every "
            f"{1e3 * spacing:.3g} mHz on average, about {int(fmax / spacing)} below "
            f"{fmax:g} Hz, too many to look for; ask for a lower fmax")
    decades = np.arange(math.floor(LOG_POINTS_PER_DECADE * math.log10(LOWEST_FREQUENCY)),
                        math.ceil(LOG_POINTS_PER_DECADE * math.log10(reach)) + 1)
    logs = 10.0 ** (decades / LOG_POINTS_PER_DECADE)
    f = _without_crowding(np.concatenate([step * np.arange(1, count + 1),
                                          logs[logs <= reach]]), step)
    known = {}
    if sweep is not None:  # its samples join where they are not crowding others
        extra = check_frequencies(sweep.index.to_numpy(dtype=float))
        known = dict(zip(extra.tolist(), sweep.to_numpy().astype(complex).tolist(),
                         strict=True))
        f = _without_crowding(np.concatenate([f, extra[extra <= reach]]), step)
    z = np.array([known[fk] if fk in known else z_at(fk) for fk in f.tolist()])

    found = []
    for k in range(windows):
        lo, hi = k * width, (k + 1) * width
        last = k == windows - 1
        peaks = _window_peaks(lo, hi, OVERLAP * width, f, z, z_at)
        found.extend(p for p in peaks if p <= fmax and (p < hi or last))
    found = np.array(sorted(found))
    if found.size > 1:  # one peak reached from two sides
        found = found[np.concatenate([[True], np.diff(found) > DISTINCT * found[1:]])]
    return found


SAMPLES_PER_MODE = 3  # search samples per mean spacing of the natural frequencies
LOG_POINTS_PER_DECADE = 40  # log-spaced search samples, for the modes of lumped elements
LOWEST_FREQUENCY = 1.0e-4  # Hz; the log-spaced samples start here
WINDOW_MODES = 12  # width of a fitting window, in mean mode spacings
OVERLAP = 0.25  # samples a window's fit also uses either side, in window widths
FIT_TOLERANCE = 1.0e-9  # AAA: largest misfit at the samples, relative to max |Z| there
MAX_DOUBLINGS = 4  # times a window's samples are doubled when the fit misses them
FINE = 16  # points per sample interval at which the fit is searched for peaks
VERIFY = 1.0e-6  # the fit is trusted at a peak if it matches Z there this closely
PEAK_TOLERANCE = 1.0e-9  # relative; a peak's frequency is refined to this
MAX_PEAK_STEPS = 40  # refinement steps per peak at most
GOLDEN = 0.381966011250105  # (3 - √5)/2
DISTINCT = 1.0e-7  # relative; peaks closer than this are one
CROWDING = 1.0 / 32.0  # of two samples closer than this (x step or f) the second goes
MAX_SAMPLES = 2_000_000  # a search needing more samples than this is refused (InputError)


def mode_spacing(net: Network | NetworkAdmittance) -> float:
    """Mean spacing [Hz] of the natural frequencies of the network's pipes, 1 / Σ 2L/a.

    The number of natural frequencies below f of a network of lines grows as
    N(f) ≈ 2 f Σ L/a whatever its layout (Weyl's law for the wave equation on a metric
    graph: Berkolaiko & Kuchment, *Introduction to Quantum Graphs*, AMS 2013, §3.7), so on
    average they are 1/Σ 2L/a apart; ``inf`` for a network without pipes. Lumped elements
    (tanks, vessels, valves' dynamics) add a finite number of modes this count leaves out."""
    if isinstance(net, NetworkAdmittance):
        pipe_ids = [p for p in net.model.pipe_ids if p not in net.without]
        pipes = net.net.pipes.loc[pipe_ids]
    else:
        pipes = net.pipes
    travel = float((2.0 * pipes["length"] / pipes["wave_speed"]).sum()) if len(pipes) else 0.0
    return 1.0 / travel if travel > 0.0 else math.inf


def _without_crowding(f: np.ndarray, step: float) -> np.ndarray:
    """``f`` sorted, less every frequency closer to the one kept before it than CROWDING
    times the smaller of ``step`` and itself (nearly coincident samples make the rational
    fit ill-conditioned)."""
    f = np.sort(f)
    keep = np.ones(len(f), bool)
    kept = -math.inf
    for k, fk in enumerate(f):
        if fk - kept < CROWDING * min(step, fk):
            keep[k] = False
        else:
            kept = fk
    return f[keep]


def _window_peaks(lo: float, hi: float, margin: float, f: np.ndarray, z: np.ndarray,
                  z_at) -> list[float]:
    """Peaks of |Z| in [lo, hi] from an AAA fit of the samples (f, z) within ``margin`` of
    it; where no fit matches them, the samples are doubled (MAX_DOUBLINGS times at most),
    and failing that their own peaks are refined."""
    near = (f >= lo - margin) & (f <= hi + margin)
    on_pole = f[near & ~np.isfinite(z)]  # a sample on the pole of a lossless line: a peak
    fw, zw = f[near & np.isfinite(z)], z[near & np.isfinite(z)]
    fit = _aaa(fw, zw)
    for _ in range(MAX_DOUBLINGS):
        if fit is not None or len(fw) < 2:
            break
        mid = 0.5 * (fw[1:] + fw[:-1])
        zm = np.array([z_at(fk) for fk in mid.tolist()])
        on_pole = np.concatenate([on_pole, mid[~np.isfinite(zm)]])
        fw = np.concatenate([fw, mid[np.isfinite(zm)]])
        zw = np.concatenate([zw, zm[np.isfinite(zm)]])
        order = np.argsort(fw)
        fw, zw = fw[order], zw[order]
        fit = _aaa(fw, zw)
    found = [float(p) for p in on_pole if lo <= p <= hi]
    if len(fw) < 3:
        return found
    if fit is None:  # no rational fit: the peaks the samples show
        mag = np.abs(zw)
        for j in np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])) + 1:
            if lo <= fw[j] <= hi:
                found.append(_refine_peak(fw[j - 1:j + 2], zw[j - 1:j + 2], z_at))
        return found
    first = max(int(np.searchsorted(fw, lo)) - 1, 0)
    end = min(int(np.searchsorted(fw, hi, side="right")) + 1, len(fw))
    span = fw[first:end]
    grid = np.append((span[:-1, None] + np.diff(span)[:, None] * np.arange(FINE) / FINE)
                     .ravel(), span[-1])
    mag = np.abs(fit(grid))
    for j in np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])) + 1:
        if lo <= grid[j] <= hi:
            peak = _peak_from_fit(grid[j - 1:j + 2], fit, z_at)
            if peak is not None:
                found.append(peak)
    return found


def _peak_from_fit(g3: np.ndarray, fit, z_at) -> float | None:
    """The peak of |Z| near a peak of |fit| bracketed by the three grid points ``g3``: the
    fit's own peak if Z matches the fit there to VERIFY (one solve), else a peak of Z
    refined from Z alone; None if Z has no peak there (a spurious peak of the fit)."""
    def fit_at(fk: float) -> complex:
        return complex(fit(np.array([fk]))[0])

    x = _refine_peak(g3, fit(g3), fit_at)
    zx = z_at(x)
    if not np.isfinite(zx) or abs(zx - fit_at(x)) <= VERIFY * abs(zx):
        return x
    h = 0.5 * (g3[2] - g3[0])
    f3 = np.array([x - h, x, x + h])
    z3 = np.array([z_at(f3[0]), zx, z_at(f3[2])])
    for _ in range(FINE):  # walk uphill until the middle sample is the highest
        mag = np.abs(z3)
        if mag[1] > mag[0] and mag[1] >= mag[2]:
            return _refine_peak(f3, z3, z_at)
        side = 1 if mag[2] > mag[0] else -1
        new = f3[1] + 2 * side * h
        f3 = f3 + side * h
        z3 = np.roll(z3, -side)
        z3[1 + side] = z_at(new)
    return None


def _aaa(f: np.ndarray, z: np.ndarray):
    """AAA rational fit of samples z(f) (Nakatsukasa, Sète & Trefethen 2018): greedy
    support points, barycentric weights from the smallest singular vector of the Loewner
    matrix. Returns a callable r(f) that matches every sample to FIT_TOLERANCE · max|z|,
    or None if no fit with up to half as many terms as samples does."""
    m = len(f)
    if m < 3:
        return None
    scale = float(np.abs(z).max())
    if scale == 0.0:
        return lambda x: np.zeros(np.shape(x), dtype=complex)
    rest = np.ones(m, bool)
    support = []
    approx = np.full(m, z.mean())
    weights = None
    for _ in range(m // 2):
        j = int(np.argmax(np.where(rest, np.abs(z - approx), -1.0)))
        support.append(j)
        rest[j] = False
        cauchy = 1.0 / (f[rest, None] - f[None, support])
        loewner = (z[rest, None] - z[None, support]) * cauchy
        weights = np.linalg.svd(loewner, full_matrices=False)[2][-1].conj()
        approx = z.copy()
        approx[rest] = _real_matvec(cauchy, weights * z[support]) / _real_matvec(cauchy,
                                                                                weights)
        if np.abs(z - approx).max() <= FIT_TOLERANCE * scale:
            break
    else:
        return None
    nodes, values, w = f[support], z[support], weights

    def rational(x):
        x = np.atleast_1d(np.asarray(x, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            c = 1.0 / (x[:, None] - nodes[None, :])
            r = _real_matvec(c, w * values) / _real_matvec(c, w)
        hit = np.isinf(c).any(axis=1) | ~np.isfinite(r)
        if hit.any():  # on a support point: its sample
            r[hit] = values[np.argmin(np.abs(x[hit, None] - nodes[None, :]), axis=1)]
        return r

    return rational


def _real_matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """m @ v for a real matrix and a complex vector, as two real products (several times
    faster than numpy's complex product, which first makes m complex)."""
    return m @ v.real + 1j * (m @ v.imag)


def _refine_peak(f3: np.ndarray, z3: np.ndarray, z_at) -> float:
    """Frequency [Hz] of the peak of |Z| bracketed by three samples (the middle one the
    highest), to PEAK_TOLERANCE relative.

    Near a peak W = 1/Z is smooth (linear in f close to a lightly damped mode, zero at the
    pole of a lossless one): each step fits a complex quadratic to W through the three
    best samples and goes to the minimum of its |W|² (exact for a single mode, so two or
    three steps usually do); where that minimum is not inside the bracket a golden-section
    step into the wider side is taken instead. Done when a step moves less than the
    tolerance."""
    fa, fb, fc = (float(v) for v in f3)
    wa, wb, wc = (0.0j if not np.isfinite(v) else 1.0 / v for v in z3)
    tol = PEAK_TOLERANCE * fb
    previous = math.inf
    for _ in range(MAX_PEAK_STEPS):
        if wb == 0.0:  # on the pole of a lossless line
            return fb
        x = _quadratic_minimum(fa, fb, fc, wa, wb, wc)
        if x is not None and (abs(x - fb) <= tol or abs(x - previous) <= tol):
            return float(x)
        if x is None:  # the model has no minimum inside: golden section into the wider side
            x = fb + GOLDEN * (fc - fb) if fc - fb > fb - fa else fb - GOLDEN * (fb - fa)
        previous = x
        zx = z_at(x)
        wx = 0.0j if not np.isfinite(zx) else 1.0 / zx
        if abs(wx) < abs(wb):
            if x < fb:
                fc, wc = fb, wb
            else:
                fa, wa = fb, wb
            fb, wb = x, wx
        elif x < fb:
            fa, wa = x, wx
        else:
            fc, wc = x, wx
        if fc - fa <= 2.0 * tol:
            break
    return fb


def _quadratic_minimum(fa: float, fb: float, fc: float, wa: complex, wb: complex,
                       wc: complex) -> float | None:
    """Where |q(f)|² has its minimum nearest fb inside (fa, fc), q the complex quadratic
    through (fa, wa), (fb, wb), (fc, wc); None if Newton's method does not find one there.
    (Plain Python numbers: this runs a few times per resonance.)"""
    if not fa < fb < fc:
        return None
    wa, wb, wc = complex(wa), complex(wb), complex(wc)
    d1 = (wb - wa) / (fb - fa)
    d2 = (wc - wb) / (fc - fb)
    g = (d2 - d1) / (fc - fa)
    b = d1 + g * (fb - fa)  # q = wb + b u + g u², u = f - fb
    # d|q|²/du / 2 = Re(conj(q) q') = c3 u³ + c2 u² + c1 u + c0
    c3 = 2.0 * abs(g) ** 2
    c2 = 3.0 * (b.conjugate() * g).real
    c1 = 2.0 * (wb.conjugate() * g).real + abs(b) ** 2
    c0 = (wb.conjugate() * b).real
    if not (math.isfinite(c3 + c2 + c1 + c0) and c1 > 0.0):
        return None
    u = -c0 / c1  # the minimum for a linear q; Newton from there
    for _ in range(12):
        slope = (3.0 * c3 * u + 2.0 * c2) * u + c1
        if slope <= 0.0:
            return None
        du = (((c3 * u + c2) * u + c1) * u + c0) / slope
        u -= du
        if abs(du) <= 1e-15 * (fc - fa):
            break
    else:
        return None
    return fb + u if fa - fb < u < fc - fb else None


def check_frequencies(freqs) -> np.ndarray:
    """``freqs`` as a 1-D float array of finite positive frequencies [Hz], or InputError."""
    try:
        f = np.atleast_1d(np.asarray(freqs, dtype=float))
    except (TypeError, ValueError):
        raise InputError(f"freqs must be numbers of Hz, got {freqs!r}") from None
    if f.ndim != 1 or f.size == 0:
        raise InputError("freqs is empty: give at least one frequency [Hz]")
    if not np.all(np.isfinite(f) & (f > 0.0)):
        bad = f[~(np.isfinite(f) & (f > 0.0))][0]
        raise InputError(f"freqs must be finite and positive [Hz], got {bad!r}")
    return f
