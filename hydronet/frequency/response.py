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

DEFAULT_POINTS = 1000  # frequencies of the coarse sweep in which resonances are looked for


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
               points: int = DEFAULT_POINTS, steady_state: SteadyState | None = None,
               friction: str = "steady", demand_model: str = "fixed",
               sweep: pd.Series | None = None) -> np.ndarray:
    """Natural frequencies [Hz] seen at node ``at`` up to ``fmax``: the peaks of |Z|.

    A sweep of ``points`` frequencies (fmax/points ... fmax) finds the local maxima of |Z|;
    each is refined by Brent's method on |1/Z|², which is smooth (locally quadratic) at a
    peak of a damped line and at the pole of a frictionless one alike. Peaks closer together
    than the sweep's spacing are not separated: raise ``points`` for dense spectra. A
    precomputed ``sweep`` (``impedance`` on an evenly spaced grid) is reused."""
    from scipy.optimize import minimize_scalar

    y = admittance_of(net, steady_state, friction, demand_model)
    try:
        fmax = float(fmax)
    except (TypeError, ValueError):
        raise InputError(f"fmax must be a number of Hz, got {fmax!r}") from None
    if not (math.isfinite(fmax) and fmax > 0.0):
        raise InputError(f"fmax must be a positive number of Hz, got {fmax!r}")
    if int(points) < 3:
        raise InputError(f"points must be at least 3, got {points!r}")
    i = y.index(at)
    if i < 0:
        return np.array([])
    if sweep is None:
        sweep = impedance(y, at, np.linspace(fmax / points, fmax, int(points)))
    f = sweep.index.to_numpy(dtype=float)
    mag = np.abs(sweep.to_numpy())
    rhs = np.zeros(y.size, dtype=complex)
    rhs[i] = 1.0

    def inverse_square(fk: float) -> float:
        try:
            return float(abs(1.0 / y.solve(fk, rhs)[i]) ** 2)
        except (RuntimeError, ZeroDivisionError):  # exactly singular: on the pole itself
            return 0.0

    peaks = np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])) + 1
    found = []
    for k in peaks:
        try:
            best = minimize_scalar(inverse_square, bracket=(f[k - 1], f[k], f[k + 1]),
                                   method="brent", tol=1e-10)
        except ValueError:  # a flat top (two equal samples) is no strict bracket
            best = minimize_scalar(inverse_square, bounds=(f[k - 1], f[k + 1]),
                                   method="bounded", options={"xatol": 1e-10 * f[k]})
        fk = float(best.x) if f[k - 1] <= best.x <= f[k + 1] else float(f[k])
        found.append(fk)
    return np.array(sorted(found))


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
