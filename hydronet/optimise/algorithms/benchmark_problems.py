"""Test problems that expose search biases, for the optimiser tests and comparison.

Many metaheuristics look good on textbook functions because the optimum sits where the
algorithm is drawn anyway: at the coordinate origin (sphere, Rastrigin) or on a bound
(ZDT1–3 have their optimal set at x_2..x_n = 0 = the lower bound, where clipping puts
every overshooting move). These variants move the optimum and keep the known answer:

* :class:`ShiftedSphere` f(x) = sum (x - s)^2, minimum 0 at x = s.
* :class:`ShiftedRastrigin` f(x) = 10 n + sum [(x - s)^2 - 10 cos(2 pi (x - s))],
  minimum 0 at x = s (Rastrigin 1974; bounds [-5.12, 5.12]).
* :class:`ZDT1Inside` ZDT1 (Zitzler, Deb & Thiele 2000) with ``x_i`` (i >= 2) replaced by
  ``|x_i - c| / (1 - c)``: the same Pareto front f2 = 1 - sqrt(f1), f1 in [0, 1], but the
  optimal set is x_i = c inside the box.

The shift ``s`` is drawn once from a seeded generator (not hidden, not tuned).
"""

from __future__ import annotations

import numpy as np
from pymoo.core.problem import Problem


def default_shift(n_var: int, half_width: float, seed: int = 2024) -> np.ndarray:
    """A reproducible shift with |s_i| in [0.3, 0.6] x half_width and random signs."""
    rng = np.random.default_rng(seed)
    return rng.uniform(0.3, 0.6, n_var) * half_width * rng.choice([-1.0, 1.0], n_var)


class ShiftedSphere(Problem):
    """Sphere on [-5.12, 5.12]^n with its minimum f = 0 at x = shift (zero = classic)."""

    def __init__(self, n_var: int = 10, shift: np.ndarray | float | None = None) -> None:
        self.shift = default_shift(n_var, 5.12) if shift is None else np.broadcast_to(
            np.asarray(shift, dtype=float), (n_var,)).copy()
        super().__init__(n_var=n_var, n_obj=1, xl=-5.12, xu=5.12)

    def _evaluate(self, x, out, *args, **kwargs):
        out["F"] = np.sum((x - self.shift) ** 2, axis=1)


class ShiftedRastrigin(ShiftedSphere):
    """Rastrigin on [-5.12, 5.12]^n with its minimum f = 0 at x = shift; every other local
    minimum has f >= 0.99 (one coordinate one period away), so f < 0.5 means the global
    basin was found."""

    def _evaluate(self, x, out, *args, **kwargs):
        z = x - self.shift
        out["F"] = 10.0 * self.n_var + np.sum(z**2 - 10.0 * np.cos(2.0 * np.pi * z), axis=1)


class ZDT1Inside(Problem):
    """ZDT1 with its optimal set at x_2..x_n = ``centre`` (inside the box), same front."""

    def __init__(self, n_var: int = 30, centre: float = 0.35) -> None:
        self.centre = float(centre)
        super().__init__(n_var=n_var, n_obj=2, xl=0.0, xu=1.0)

    def _evaluate(self, x, out, *args, **kwargs):
        f1 = x[:, 0]
        y = np.abs(x[:, 1:] - self.centre) / (1.0 - self.centre)
        g = 1.0 + 9.0 / (self.n_var - 1) * np.sum(y, axis=1)
        out["F"] = np.column_stack([f1, g * (1.0 - np.sqrt(f1 / g))])

    def _calc_pareto_front(self, n_pareto_points: int = 100) -> np.ndarray:
        f1 = np.linspace(0.0, 1.0, n_pareto_points)
        return np.column_stack([f1, 1.0 - np.sqrt(f1)])
