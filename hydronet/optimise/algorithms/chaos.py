"""Chaotic sequences (Tent, Logistic–Tent) and a pymoo Sampling that places a population
inside the problem's bounds with them.

Decisions taken where the source paper (seed eq. 49 and 52) has typos:

* Tent map, eq. 52: ``x' = x/alpha`` for ``x < alpha`` and ``x' = (1 - x)/(1 - alpha)``
  otherwise (the paper's ``x_n`` in the second branch is the same ``x_i``). The paper
  gives no value of ``alpha``; we default to 0.7 and never use 0.5 on purpose: with
  ``alpha = 0.5`` the map is a binary shift and every float64 orbit reaches the fixed point
  0 within ~53 steps.
* Logistic–Tent map, eq. 49: the paper's second branch ``(4 - r(1 - x))/2 * x`` is a typo
  for the published Logistic–Tent system (Zhou, Bao & Chen, Signal Processing 97, 2014)
  ``x' = [r x (1 - x) + (4 - r)(1 - x)/2] mod 1`` for ``x >= 0.5`` (first branch
  ``[r x (1 - x) + (4 - r) x / 2] mod 1``). The paper says "x_n typically ranges between
  3.57 and 4": that is the control parameter ``r`` (``r in (0, 4]``); default 3.9.
* Finite precision: an orbit that lands on (or within 1e-12 of) 0, 1 or a fixed point
  would stay there; such a value is replaced by a fresh uniform draw from the seeded
  generator, so the sequence is reproducible and never sticks.
* Each variable gets its own orbit, started from a seeded uniform value in (0, 1) and
  iterated ``burn_in`` times before use; successive population members are successive
  iterates. Both maps have an invariant density that is uniform (Tent) or close to it
  (Logistic–Tent), so the marginal distribution of the sample is (near-)uniform — like
  plain random sampling, not better stratified. The benchmark measures whether it helps.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.sampling import Sampling

from hydronet.errors import InputError

_EPS = 1e-12


def tent_step(x: np.ndarray, alpha: float = 0.7) -> np.ndarray:
    """One step of the Tent map (seed eq. 52) on values in [0, 1]."""
    return np.where(x < alpha, x / alpha, (1.0 - x) / (1.0 - alpha))


def logistic_tent_step(x: np.ndarray, r: float = 3.9) -> np.ndarray:
    """One step of the Logistic–Tent map (seed eq. 49, corrected) on values in [0, 1)."""
    logistic = r * x * (1.0 - x)
    tent = np.where(x < 0.5, (4.0 - r) * x / 2.0, (4.0 - r) * (1.0 - x) / 2.0)
    return np.mod(logistic + tent, 1.0)


def _fixed_points(kind: str, param: float) -> tuple[float, ...]:
    if kind == "tent":
        return (0.0, 1.0, 1.0 / (2.0 - param))
    return (0.0, 1.0)


def chaotic_sequence(
    n: int,
    n_dim: int,
    kind: str = "logistic-tent",
    param: float | None = None,
    burn_in: int = 20,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """``n`` successive iterates of ``n_dim`` independent chaotic orbits, shape (n, n_dim).

    Parameters
    ----------
    kind : "tent" (param = alpha, default 0.7) or "logistic-tent" (param = r, default 3.9).
    burn_in : iterations discarded after the seeded start.
    rng : source of the start values and of the rare re-draws (reproducible when seeded).
    """
    if kind == "tent":
        param = 0.7 if param is None else float(param)
        if not 0.0 < param < 1.0 or abs(param - 0.5) < 1e-9:
            raise InputError(f"tent map: alpha must be in (0, 1) and not 0.5, got {param}")
        step = tent_step
    elif kind == "logistic-tent":
        param = 3.9 if param is None else float(param)
        if not 0.0 < param <= 4.0:
            raise InputError(f"logistic-tent map: r must be in (0, 4], got {param}")
        step = logistic_tent_step
    else:
        raise InputError(f"chaotic map kind must be 'tent' or 'logistic-tent', got {kind!r}")
    if n < 0 or n_dim < 0:
        raise InputError(f"chaotic sequence size must be non-negative, got ({n}, {n_dim})")
    rng = np.random.default_rng() if rng is None else rng
    bad = _fixed_points(kind, param)
    x = rng.uniform(0.01, 0.99, size=n_dim)
    out = np.empty((n, n_dim))
    for k in range(burn_in + n):
        x = step(x, param)
        stuck = np.zeros(n_dim, dtype=bool)
        for b in bad:
            stuck |= np.abs(x - b) < _EPS
        if stuck.any():
            x[stuck] = rng.uniform(0.01, 0.99, size=int(stuck.sum()))
        if k >= burn_in:
            out[k - burn_in] = x
    return out


class ChaoticSampling(Sampling):
    """pymoo Sampling: a chaotic orbit per variable, scaled to ``[xl, xu]``.

    ``ChaoticSampling("tent")`` is IMOCOA's initialisation (seed eq. 52),
    ``ChaoticSampling("logistic-tent")`` is L-TIWOA's (seed eq. 49). The orbit starts are
    drawn from pymoo's ``random_state``, so ``minimize(..., seed=s)`` is reproducible.
    """

    def __init__(self, kind: str = "logistic-tent", param: float | None = None,
                 burn_in: int = 20) -> None:
        super().__init__()
        chaotic_sequence(0, 0, kind, param)  # validate the settings now, not at run time
        self.kind, self.param, self.burn_in = kind, param, burn_in

    def _do(self, problem, n_samples, *args, random_state=None, **kwargs):
        xl, xu = bounds_of(problem)
        u = chaotic_sequence(n_samples, problem.n_var, self.kind, self.param,
                             self.burn_in, random_state)
        return xl + (xu - xl) * u


def bounds_of(problem) -> tuple[np.ndarray, np.ndarray]:
    """Finite lower and upper bounds of a pymoo problem, or an InputError naming it."""
    name = type(problem).__name__
    if not problem.has_bounds():
        raise InputError(f"problem {name}: hydronet's optimisers need lower and upper bounds")
    xl, xu = (np.asarray(b, dtype=float) for b in problem.bounds())
    if not (np.all(np.isfinite(xl)) and np.all(np.isfinite(xu)) and np.all(xu >= xl)):
        raise InputError(f"problem {name}: bounds must be finite with xu >= xl")
    return xl, xu
