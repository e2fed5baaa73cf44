"""Calibrate unknown model parameters to published figures (least squares, bounded).

    result = calibrate(evaluate, unknowns={"orifice_diameter_m": (0.03, 0.05)},
                       targets={"stable_0.7": (29.65, 0.3)})

``evaluate(params) -> dict`` runs whatever simulation yields the figures; each target is
(value, scale), and the residual of a figure is (figure - value) / scale. The unknowns are
searched within their bounds from their mid-point or a given start.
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

    def as_dict(self) -> dict:
        """Plain data for JSON."""
        return dict(fitted=self.fitted, figures=self.figures, targets=self.targets,
                    residuals=self.residuals, evaluations=self.evaluations,
                    success=self.success, message=self.message)


def calibrate(evaluate: Callable[[dict], dict], unknowns: dict[str, tuple],
              targets: dict[str, tuple[float, float]], start: dict | None = None,
              max_evaluations: int = 80, method: str = "least-squares") -> Calibration:
    """Fit ``unknowns`` (name -> (low, high)) so that ``evaluate`` meets ``targets``.

    ``method`` 'least-squares' (scipy's trust-region reflective, finite-difference
    Jacobian: for smooth figures) or 'nelder-mead' (derivative-free on the sum of squared
    residuals, within the bounds: for figures that are not smooth in the unknowns, such as
    a limit cycle's amplitude)."""
    from scipy.optimize import least_squares, minimize

    if method not in ("least-squares", "nelder-mead"):
        raise InputError(f"method must be 'least-squares' or 'nelder-mead', got {method!r}")
    if not unknowns or not targets:
        raise InputError("calibrate needs at least one unknown and one target")
    names = list(unknowns)
    low = np.array([unknowns[n][0] for n in names], float)
    high = np.array([unknowns[n][1] for n in names], float)
    if np.any(high <= low):
        raise InputError("each unknown needs bounds (low, high) with low < high")
    start = start or {}
    u0 = np.array([(start.get(n, 0.5 * (lo + hi)) - lo) / (hi - lo)
                   for n, lo, hi in zip(names, low, high, strict=True)])
    count = [0]
    cache: dict[tuple, dict] = {}

    def params_of(u):
        return {n: float(lo + ui * (hi - lo)) for n, ui, lo, hi in zip(names, u, low, high,
                                                                       strict=True)}

    def figures_of(u):
        key = tuple(np.round(u, 12))
        if key not in cache:
            count[0] += 1
            cache[key] = evaluate(params_of(u))
        return cache[key]

    def residual(u):
        fig = figures_of(u)
        return np.array([(fig[name] - value) / scale
                         for name, (value, scale) in targets.items()])

    if method == "least-squares":
        fit = least_squares(residual, np.clip(u0, 0.0, 1.0), bounds=(0.0, 1.0),
                            diff_step=1e-3, max_nfev=max_evaluations, x_scale=1.0)
    else:
        fit = minimize(lambda u: float(np.sum(residual(u) ** 2)), np.clip(u0, 0.0, 1.0),
                       method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(names),
                       options={"maxfev": max_evaluations, "xatol": 1e-3, "fatol": 1e-4})
    figures = figures_of(fit.x)
    return Calibration(
        fitted=params_of(fit.x), figures={k: float(v) for k, v in figures.items()},
        targets={k: v for k, (v, _) in targets.items()},
        residuals={k: float(figures[k] - v) for k, (v, _) in targets.items()},
        evaluations=count[0], success=bool(fit.success), message=str(fit.message))
