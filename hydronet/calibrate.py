"""Calibrate unknown model parameters to published figures.

    result = calibrate(evaluate, unknowns={"orifice_diameter_m": (0.03, 0.05)},
                       targets={"stable_0.7": (29.65, 0.3)})

``evaluate(params) -> dict`` runs whatever simulation yields the figures; each target is
(value, scale), and the residual of a figure is (figure - value) / scale. The unknowns are
searched within their bounds (``(low, high)``, or ``(low, high, "log")`` to search the
logarithm: for a parameter whose effect scales with its ratio) from their mid-point or a
given start.

* :func:`solve` meets as many figures as there are unknowns exactly (root finding, each
  figure to a stated tolerance): a static balance, say;
* :func:`calibrate` fits the rest in the least-squares sense (trust-region reflective or
  Nelder-Mead), or, with ``constraints`` (figure -> largest allowed value), minimises the
  squared residuals subject to them (COBYQA, derivative-free, bounded).

Every evaluation is cached by its parameters (within a call, and across calls through an
optional ``cache`` dict the caller may keep on disk).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hydronet.errors import InputError


@dataclass
class Calibration:
    """What a calibration found."""

    fitted: dict[str, float]  # unknown -> fitted value
    figures: dict[str, float]  # figure -> value at the fitted parameters
    targets: dict[str, float]  # figure -> target value
    residuals: dict[str, float]  # figure -> figure - target
    evaluations: int
    success: bool
    message: str
    jacobian: np.ndarray | None = None  # solve: d(residual)/d(unit unknown), for a restart

    def as_dict(self) -> dict:
        """Plain data for JSON."""
        return dict(fitted=self.fitted, figures=self.figures, targets=self.targets,
                    residuals=self.residuals, evaluations=self.evaluations,
                    success=self.success, message=self.message)


class _Space:
    """The unknowns' box mapped to [0, 1] (linearly, or in the logarithm)."""

    def __init__(self, unknowns: dict[str, tuple]):
        self.names = list(unknowns)
        self.log = []
        low, high = [], []
        for name in self.names:
            spec = unknowns[name]
            if len(spec) not in (2, 3) or (len(spec) == 3 and spec[2] != "log"):
                raise InputError(f"unknown {name!r}: bounds must be (low, high) or "
                                 f"(low, high, 'log'), got {spec!r}")
            lo, hi = float(spec[0]), float(spec[1])
            is_log = len(spec) == 3
            if not hi > lo or (is_log and lo <= 0.0):
                raise InputError("each unknown needs bounds (low, high) with low < high "
                                 f"(and low > 0 on a log scale); {name!r} has {spec!r}")
            self.log.append(is_log)
            low.append(np.log(lo) if is_log else lo)
            high.append(np.log(hi) if is_log else hi)
        self.low, self.high = np.array(low), np.array(high)

    def params(self, u) -> dict[str, float]:
        v = self.low + np.asarray(u, float) * (self.high - self.low)
        return {n: float(np.exp(x) if lg else x)
                for n, x, lg in zip(self.names, v, self.log, strict=True)}

    def unit(self, params: dict, default: float = 0.5) -> np.ndarray:
        out = []
        for n, lo, hi, lg in zip(self.names, self.low, self.high, self.log, strict=True):
            if n not in params:
                out.append(default)
                continue
            x = np.log(params[n]) if lg else params[n]
            out.append((x - lo) / (hi - lo))
        return np.clip(np.array(out, float), 0.0, 1.0)


def _cached(evaluate, space: _Space, cache: dict | None, count: list):
    store = {} if cache is None else cache

    def figures_of(u):
        params = space.params(u)
        key = repr(sorted((k, float(f"{v:.9g}")) for k, v in params.items()))
        if key not in store:
            count[0] += 1
            store[key] = evaluate(params)
        return store[key]

    return figures_of


def solve(evaluate: Callable[[dict], dict], unknowns: dict[str, tuple],
          targets: dict[str, tuple[float, float]], start: dict | None = None,
          max_evaluations: int = 40, cache: dict | None = None,
          jacobian: np.ndarray | None = None) -> Calibration:
    """Find the unknowns at which every target figure equals its value within its
    tolerance: ``targets`` maps figure -> (value, tolerance), one figure per unknown.

    Newton's method on the unknowns scaled to their box (evaluated only inside it) from
    ``start``, with Broyden's update of the Jacobian: a finite-difference one to begin with,
    or ``jacobian`` (the one a previous solve returned, for a neighbouring problem: then a
    solve often takes two or three evaluations). Steps are halved while they do not lower
    the largest residual. ``success`` is True only when every figure is within its
    tolerance (the message says which is not)."""
    if not unknowns or len(unknowns) != len(targets):
        raise InputError(f"solve needs as many targets as unknowns, got {len(unknowns)} "
                         f"unknowns and {len(targets)} targets")
    space = _Space(unknowns)
    n = len(space.names)
    count = [0]
    figures_of = _cached(evaluate, space, cache, count)

    def residual(u):
        fig = figures_of(np.clip(u, 0.0, 1.0))
        return np.array([(fig[name] - value) / tol for name, (value, tol) in targets.items()])

    u = space.unit(start or {})
    r = residual(u)
    step = 1e-3
    if jacobian is None or np.shape(jacobian) != (n, n) or not np.all(np.isfinite(jacobian)):
        jac = np.empty((n, n))
        for j in range(n):
            du = np.zeros(n)
            du[j] = step if u[j] + step <= 1.0 else -step
            jac[:, j] = (residual(u + du) - r) / du[j]
    else:
        jac = np.array(jacobian, float)
    while np.max(np.abs(r)) > 1.0 and count[0] < max_evaluations:
        try:
            du = -np.linalg.solve(jac, r)
        except np.linalg.LinAlgError:
            break
        du *= min(1.0, 0.25 / max(np.max(np.abs(du)), 1e-300))  # at most a quarter box
        for _ in range(6):
            u_new = np.clip(u + du, 0.0, 1.0)
            r_new = residual(u_new)
            if np.max(np.abs(r_new)) < np.max(np.abs(r)) or count[0] >= max_evaluations:
                break
            du *= 0.5
        taken = u_new - u
        if np.dot(taken, taken) > 0.0:  # Broyden's rank-one update
            jac += np.outer(r_new - r - jac @ taken, taken) / np.dot(taken, taken)
        if not np.max(np.abs(r_new)) < np.max(np.abs(r)):
            break
        u, r = u_new, r_new
    if np.max(np.abs(r)) > 1.0 and jacobian is not None and count[0] < max_evaluations:
        again = solve(evaluate, unknowns, targets, start=space.params(u),  # fresh Jacobian
                      max_evaluations=max_evaluations - count[0], cache=cache)
        again.evaluations += count[0]
        return again
    figures = figures_of(np.clip(u, 0.0, 1.0))
    residuals = {k: float(figures[k] - v) for k, (v, _) in targets.items()}
    missed = [k for k, (v, tol) in targets.items() if not abs(figures[k] - v) <= tol]
    return Calibration(
        fitted=space.params(u), figures={k: float(v) for k, v in figures.items()},
        targets={k: v for k, (v, _) in targets.items()}, residuals=residuals,
        evaluations=count[0], success=not missed,
        message="every figure within its tolerance" if not missed else
        f"not within tolerance after {count[0]} evaluations: {', '.join(missed)}",
        jacobian=jac)


def calibrate(evaluate: Callable[[dict], dict], unknowns: dict[str, tuple],
              targets: dict[str, tuple[float, float]], start: dict | None = None,
              max_evaluations: int = 80, method: str = "least-squares",
              constraints: dict[str, float] | None = None,
              cache: dict | None = None) -> Calibration:
    """Fit ``unknowns`` (name -> (low, high) or (low, high, 'log')) so that ``evaluate``
    meets ``targets``.

    ``method`` 'least-squares' (scipy's trust-region reflective, finite-difference
    Jacobian: for smooth figures) or 'nelder-mead' (derivative-free on the sum of squared
    residuals, within the bounds: for figures that are not smooth in the unknowns, such as
    a limit cycle's amplitude). With ``constraints`` (figure -> largest allowed value) the
    sum of squared residuals is minimised subject to every constrained figure staying at or
    below its limit, by COBYQA (scipy; derivative-free, bounded): ``success`` then also
    needs the constraints met at the result."""
    # deferred: heavy optional import (scipy.optimize)
    from scipy.optimize import NonlinearConstraint, least_squares, minimize

    if method not in ("least-squares", "nelder-mead"):
        raise InputError(f"method must be 'least-squares' or 'nelder-mead', got {method!r}")
    if not unknowns or not targets:
        raise InputError("calibrate needs at least one unknown and one target")
    space = _Space(unknowns)
    u0 = space.unit(start or {})
    count = [0]
    figures_of = _cached(evaluate, space, cache, count)

    def residual(u):
        fig = figures_of(u)
        return np.array([(fig[name] - value) / scale
                         for name, (value, scale) in targets.items()])

    def cost(u):
        return float(np.sum(residual(u) ** 2))

    if constraints:
        names = list(constraints)
        limits = np.array([constraints[n] for n in names], float)
        cons = NonlinearConstraint(
            lambda u: np.array([figures_of(u)[n] for n in names], float) - limits,
            -np.inf, 0.0)
        fit = minimize(cost, u0, method="COBYQA", bounds=[(0.0, 1.0)] * len(space.names),
                       constraints=[cons],
                       options={"maxfev": max_evaluations, "initial_tr_radius": 0.15,
                                "final_tr_radius": 2e-3})
    elif method == "least-squares":
        fit = least_squares(residual, u0, bounds=(0.0, 1.0),
                            diff_step=1e-3, max_nfev=max_evaluations, x_scale=1.0)
    else:
        fit = minimize(cost, u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(space.names),
                       options={"maxfev": max_evaluations, "xatol": 1e-3, "fatol": 1e-4})
    figures = figures_of(fit.x)
    success, message = bool(fit.success), str(fit.message)
    if constraints:
        broken = [n for n in constraints if not figures[n] <= constraints[n]]
        if broken:
            success = False
            message += f"; constraints not met: {', '.join(broken)}"
    return Calibration(
        fitted=space.params(fit.x), figures={k: float(v) for k, v in figures.items()},
        targets={k: v for k, (v, _) in targets.items()},
        residuals={k: float(figures[k] - v) for k, (v, _) in targets.items()},
        evaluations=count[0], success=success, message=message)
