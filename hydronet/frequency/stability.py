"""Stability of a pilot-operated valve where it is installed.

The valve is linearised about its equilibrium (``elements.pilot_valve.linearise``): a
rational 2x2 nodal admittance Y_v(s). The rest of the network, seen from the valve's two
nodes, is a 2x2 impedance Z_n(s) (transcendental: pipes are transmission lines). Small
deviations obey (I + Z_n·Y_v)·h' = 0, so the closed-loop poles are the zeros of

    F(s) = det(I + Z_n(s)·Y_v(s))

in the complex plane. They are found by Newton's method from a comb of starting points
along the imaginary axis (every ``comb_hz`` up to COMB_DENSE_HZ, where the valve's own
modes are, then spaced by COMB_RATIO of the frequency)
on both sides of it, plus the valve's own poles; a root with a positive real part is an
oscillation that grows as exp(σt) at the frequency ω/2π — a limit cycle once the
nonlinearities bound it. The argument principle counts the right-half-plane poles
independently of the search, so a growing mode the comb misses still makes the verdict.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from hydronet.elements import pilot_valve
from hydronet.elements.valve_family import PILOT_MODELS
from hydronet.errors import InputError
from hydronet.frequency.admittance import NetworkAdmittance
from hydronet.network.time_step import auto_dt
from hydronet.steady import steady
from hydronet.units import G

NEWTON_ITERATIONS = 80
GROWTH_RESOLUTION = 0.05  # 1/s: slower growth (doubling in more than 14 s) is not resolved.
# With steady (frequency-independent) friction the network's higher modes are barely damped
# (as in the quasi-steady transient), and a valve whose admittance has a negative real part
# can nudge them just across the axis; friction="laminar" or "unsteady" damps them as real
# pipes do (ky10's ~@RV-2 with the pilot PRV: 22 poles with growth between 0.001 and
# 0.05 1/s under steady friction, none under laminar or unsteady friction).
STEP_LIMIT = 60.0  # 1/s: largest Newton step in s, so a start does not jump to a far root
COMB_DENSE_HZ = 50.0  # Hz: starts every comb_hz up to here,
COMB_RATIO = 0.01  # then each 1 % above the last


@dataclass(frozen=True)
class Stability:
    """Closed-loop poles of a valve in its network and the verdict.

    poles : complex array [1/s], upper half-plane (and real axis), the least damped first
    growth_rate : largest real part [1/s] (> 0: it grows)
    frequency_hz : frequency of that pole [Hz]
    damping_ratio : -Re/|s| of that pole (< 0: it grows)
    stable : bool, False when a pole grows faster than GROWTH_RESOLUTION [1/s]
    """

    poles: np.ndarray
    growth_rate: float
    frequency_hz: float
    damping_ratio: float
    stable: bool
    unstable_count: int | None = None  # closed-loop poles with Re s > 0 and |Im s| < 2π·fmax,
    # counted by the argument principle (independent of the Newton search)

    @property
    def verdict(self) -> str:
        """One line for people."""
        if not self.stable and (len(self.poles) == 0 or self.poles[0].real <= 0.0):
            return (f"UNSTABLE: {self.unstable_count} closed-loop pole(s) in the right "
                    f"half-plane (argument principle), not located by the pole search")
        if len(self.poles) == 0:
            return "stable: no closed-loop pole found in the searched band"
        if self.stable and self.growth_rate >= 0.0:
            return (f"marginal: least-damped mode {self.frequency_hz:.2f} Hz grows at "
                    f"{self.growth_rate:.3f} 1/s, below the resolution of "
                    f"{GROWTH_RESOLUTION} 1/s (see GROWTH_RESOLUTION)")
        if self.stable:
            return (f"stable: least-damped mode {self.frequency_hz:.2f} Hz, damping ratio "
                    f"{self.damping_ratio:.3f}, decays at {-self.growth_rate:.2f} 1/s")
        return (f"UNSTABLE: mode at {self.frequency_hz:.2f} Hz grows at "
                f"{self.growth_rate:.2f} 1/s (doubles every "
                f"{np.log(2) / self.growth_rate:.3g} s)")


def closed_loop_poles(valve_admittance: Callable[[complex], np.ndarray],
                      port_impedance: Callable[[complex], np.ndarray],
                      fmax: float, extra_starts=(), comb_hz: float = 2.0) -> np.ndarray:
    """Zeros of det(I + Z_n(s)·Y_v(s)) with 0 <= Im s <= 2π·fmax [1/s], least damped first.

    ``valve_admittance(s)`` and ``port_impedance(s)`` return complex (2, 2) arrays at a
    complex frequency s [1/s]; ``extra_starts`` are more starting points (the valve's own
    poles, say)."""
    charf = _characteristic(valve_admittance, port_impedance)

    wmax = 2.0 * np.pi * fmax
    freqs = list(np.arange(0.5 * comb_hz, min(fmax, COMB_DENSE_HZ), comb_hz))
    while freqs and freqs[-1] * (1.0 + COMB_RATIO) < fmax:
        freqs.append(max(freqs[-1] * (1.0 + COMB_RATIO), freqs[-1] + comb_hz))
    starts = [complex(sigma, 2 * np.pi * f) for f in freqs for sigma in (20.0, -5.0)]
    starts += [complex(s) for s in extra_starts if 0.0 <= complex(s).imag <= wmax
               and complex(s).real > -10.0 * wmax]
    roots: list[complex] = []
    for s in starts:
        root = _newton(charf, s)
        if root is None or root.imag < -1e-6 * abs(root) or root.imag > 1.05 * wmax:
            continue
        root = complex(root.real, abs(root.imag)) if abs(root.imag) < 1e-6 else root
        if not any(abs(root - r) <= 1e-5 * max(abs(r), 1.0) for r in roots):
            roots.append(root)
    return np.array(sorted(roots, key=lambda r: -r.real), dtype=complex)


def unstable_count(valve_admittance: Callable[[complex], np.ndarray],
                   port_impedance: Callable[[complex], np.ndarray], fmax: float,
                   open_loop_poles=(), sigma_max: float = 200.0,
                   sigma_min: float = GROWTH_RESOLUTION) -> int:
    """How many zeros of F(s) = det(I + Z_n·Y_v) lie in the box sigma_min < Re s <
    sigma_max, |Im s| < 2π·fmax: the winding number of F round the box (argument principle,
    traced adaptively so that no step turns F by more than 0.5 rad) plus the poles of F
    inside, which are the valve's own unstable open-loop poles (``open_loop_poles``; the
    network without the valve is passive). F is real on the real axis, so the upper half
    of the box is traced and the turn doubled."""
    charf = _characteristic(valve_admittance, port_impedance)

    wmax = 2.0 * np.pi * fmax
    corners = [complex(sigma_max, 0.0), complex(sigma_max, wmax), complex(sigma_min, wmax),
               complex(sigma_min, 0.0)]
    turn = 0.0
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        turn += _turn_along(charf, a, b)
    zeros_minus_poles = round(2.0 * turn / (2.0 * np.pi))
    inside = sum(1 for p in open_loop_poles
                 if sigma_min < p.real < sigma_max and abs(p.imag) < wmax)
    return int(zeros_minus_poles + inside)


def _turn_along(f: Callable[[complex], complex], a: complex, b: complex,
                max_turn: float = 0.5, min_fraction: float = 1e-9) -> float:
    """Total change of arg f [rad] along the segment a -> b, with adaptive steps: each step
    changes log f by at most ``max_turn`` in modulus as well as in argument (near a pole or
    zero of f, |f| changes fast: a step that kept only the argument small could pass one
    whole turn round it unseen)."""
    t, h, turn = 0.0, 1.0 / 64.0, 0.0
    fa = f(a)
    while t < 1.0:
        h = min(h, 1.0 - t)
        fb = f(a + (t + h) * (b - a))
        ratio = fb / fa
        step = float(np.angle(ratio))
        if (abs(step) > max_turn or abs(np.log(abs(ratio))) > max_turn) and h > min_fraction:
            h *= 0.5
            continue
        turn += step
        t += h
        fa = fb
        if abs(step) < 0.1 * max_turn:
            h *= 2.0
    return turn


def _characteristic(valve_admittance, port_impedance) -> Callable[[complex], complex]:
    """F(s) = det(I + Z_n(s)·Y_v(s)), whose zeros are the closed-loop poles."""
    eye = np.eye(2)

    def charf(s: complex) -> complex:
        return complex(np.linalg.det(eye + port_impedance(s) @ valve_admittance(s)))

    return charf


def _newton(f: Callable[[complex], complex], s: complex) -> complex | None:
    """Newton's method on f from s with a secant-free complex derivative (f is analytic:
    one finite difference gives f'); None if it does not converge."""
    for _ in range(NEWTON_ITERATIONS):
        try:
            fs = f(s)
            h = 1e-7 * max(abs(s), 1.0)
            dfs = (f(s + h) - fs) / h
        except np.linalg.LinAlgError:  # landed on a pole of the valve or the network
            return None
        if not np.isfinite(fs):
            return None
        if dfs == 0 or not np.isfinite(dfs):
            return None
        ds = -fs / dfs
        if abs(ds) > STEP_LIMIT:
            ds *= STEP_LIMIT / abs(ds)
        s += ds
        if abs(ds) < 1e-10 * max(abs(s), 1.0):
            return s
    return None


def verdict_of(poles: np.ndarray, unstable: int | None = None) -> Stability:
    """The Stability record of a set of closed-loop poles (and, when known, the count of
    right-half-plane poles from the argument principle, which decides the verdict)."""
    stable_found = bool(len(poles) == 0 or poles[0].real < GROWTH_RESOLUTION)
    stable = stable_found if unstable is None else bool(unstable == 0 and stable_found)
    if len(poles) == 0:
        return Stability(poles, -np.inf, float("nan"), float("nan"), stable, unstable)
    worst = poles[0]
    return Stability(poles=poles, growth_rate=float(worst.real),
                     frequency_hz=float(abs(worst.imag) / (2 * np.pi)),
                     damping_ratio=float(-worst.real / abs(worst)) if abs(worst) else 0.0,
                     stable=stable, unstable_count=unstable)


REMEDY_KEYS = ("pilot_damping_N_s_per_m", "main_damping_N_s_per_m",
               "pilot_spring_stiffness_N_per_m", "main_spring_stiffness_N_per_m",
               "feed_restriction_diameter_m", "pilot_seat_diameter_m", "pilot_mass_kg")


NYQUIST_SHARE = 0.98  # the search's default top: this share of the grid's Nyquist frequency
# (for a pipe of whole segments 1/(2·dt) is one of its own half-wave resonances; on it the
# argument principle's contour would run through a pole of the network's impedance)


def grid_nyquist(net, dt: float | None = None) -> float:
    """The highest frequency [Hz] the transient's grid carries: 1/(2·dt), with dt the time
    step given or the one ``hydronet.Transient`` would choose for ``net``
    (``network.time_step.auto_dt``, the rule the transient's grid uses)."""
    step = auto_dt(net.pipes["length"], net.pipes["wave_speed"]) if dt is None else dt
    return 0.5 / float(step)


def stability(net, valve: str, steady_state=None, fmax: float | None = None,
              friction: str = "steady", dt: float | None = None) -> Stability:
    """Closed-loop stability of the pilot-operated valve ``valve`` where it is installed.

    The valve (a link with a ``pilot_fcv``/``pilot_prv`` card) is linearised about its
    equilibrium in ``steady_state`` (computed when not given); the network is seen from
    its two nodes without it (``NetworkAdmittance(..., without=[valve])``); the poles are
    the zeros of det(I + Z_n·Y_v) with frequency up to ``fmax`` [Hz]. Without ``fmax``
    the search covers the frequencies the transient's grid carries (NYQUIST_SHARE of
    ``grid_nyquist``: 1/(2·dt) for the time step ``dt`` given, or the one the transient
    would choose), so a mode that a transient run could grow is not left out."""
    net.link_kind(valve)
    card = net.cards.get(valve)
    if card is None or card.model not in PILOT_MODELS:
        raise InputError(f"{net.name}: link {valve!r} carries no pilot-operated valve card "
                         f"(models {PILOT_MODELS})")
    if dt is not None and not dt > 0.0:
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
    if fmax is None:
        fmax = NYQUIST_SHARE * grid_nyquist(net, dt)
    if not fmax > 0.0:
        raise InputError(f"fmax must be positive, got {fmax!r}")
    state = steady(net) if steady_state is None else steady_state
    row = net.valves.loc[valve]
    par = pilot_valve.parameters(card.model, card.params)
    z = state.pilots[valve]
    elevation = net.nodes["elevation"]
    p1 = pilot_valve.pressure_of(state.head[row.start], elevation[row.start], par)
    p2 = pilot_valve.pressure_of(state.head[row.end], elevation[row.end], par)
    model = pilot_valve.linearise(par, z, p1, p2)
    rho_g = float(par[pilot_valve.RHO]) * G
    rest = NetworkAdmittance(net, state, friction=friction, without=[valve])
    ports = [row.start, row.end]
    own = np.linalg.eigvals(model[0])

    def y_valve(s):
        return pilot_valve.port_admittance(model, s, rho_g)

    def z_rest(s):
        return rest.impedance_matrix(ports, s)

    poles = closed_loop_poles(y_valve, z_rest, fmax, extra_starts=own)
    count = unstable_count(y_valve, z_rest, fmax, open_loop_poles=own)
    return verdict_of(poles, count)


def remedies(net, valve: str, keys=REMEDY_KEYS, factor: float = 1.25,
             fmax: float | None = None):
    """What each card parameter does to the least-damped mode: the growth rate [1/s] with
    the parameter scaled by ``factor`` (and by 1/factor), the valve re-balanced each time
    (``fmax`` as in :func:`stability`: by default every frequency the grid carries).
    A pandas DataFrame indexed by card key, columns ``growth_up``, ``growth_down`` and
    ``base``; the most stabilising change has the most negative growth."""
    base = stability(net, valve, fmax=fmax).growth_rate
    card = net.cards[valve]
    rows = {}
    for key in keys:
        out = []
        for f in (factor, 1.0 / factor):
            net.cards[valve] = card.with_overrides({key: card.params[key] * f}, "remedies")
            try:
                out.append(stability(net, valve, fmax=fmax).growth_rate)
            except Exception:  # noqa: BLE001 - a variant without equilibrium is reported
                out.append(float("nan"))
            finally:
                net.cards[valve] = card
        rows[key] = {"growth_up": out[0], "growth_down": out[1], "base": base}
    return pd.DataFrame.from_dict(rows, orient="index")
