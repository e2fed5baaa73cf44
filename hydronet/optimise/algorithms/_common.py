"""Small pieces shared by hydronet's pymoo algorithms: run progress, the evaluation
budget, bound clipping, leader choice from the first non-dominated front, survival."""

from __future__ import annotations

import numpy as np
from pymoo.core.population import Population
from pymoo.operators.survival.rank_and_crowding import RankAndCrowding
from pymoo.termination.max_eval import MaximumFunctionCallTermination


def progress(algorithm) -> float:
    """Fraction t/T of the run already spent, in [0, 1].

    Taken from the termination's own progress (``termination.perc``: evaluations used /
    budget for ``("n_evals", N)``, generations / maximum for ``("n_gen", G)``). With a
    tolerance-based termination this is that criterion's estimate, so schedules that
    depend on t/T are meaningful only with an evaluation or generation budget.
    """
    perc = getattr(algorithm.termination, "perc", 0.0)
    return float(np.clip(perc, 0.0, 1.0))


def remaining_evals(algorithm) -> int | None:
    """Evaluations left under an ``("n_evals", N)`` termination, else None (no cap)."""
    term = algorithm.termination
    if isinstance(term, MaximumFunctionCallTermination) and np.isfinite(term.n_max_evals):
        return max(0, int(term.n_max_evals) - int(algorithm.evaluator.n_eval))
    return None


def capped(algorithm, X: np.ndarray) -> np.ndarray:
    """The first rows of X that fit in the remaining budget (at least one row), so every
    algorithm spends exactly the same number of evaluations under ``("n_evals", N)``."""
    left = remaining_evals(algorithm)
    if left is None:
        return X
    return X[: max(1, left)]


def clip(X: np.ndarray, xl: np.ndarray, xu: np.ndarray) -> np.ndarray:
    """Positions outside the box are put on the nearest bound (as in WOA and COA)."""
    return np.minimum(np.maximum(X, xl), xu)


def survive(problem, pop: Population, n: int, rng: np.random.Generator) -> Population:
    """pymoo's non-dominated sorting + crowding distance survival (NSGA-II, seed eq. 59–60);
    sets ``rank`` and ``crowding`` on every survivor (constraint violation first)."""
    return RankAndCrowding().do(problem, pop, n_survive=n, random_state=rng)


def front_leaders(pop: Population, n: int, rng: np.random.Generator) -> np.ndarray:
    """Positions of ``n`` leaders drawn from the first front of ``pop`` by binary tournament
    on crowding distance (the less crowded wins), which spreads the search along the front.

    Member i (i < n) never leads itself while the front has another member: a move towards
    oneself is no move, and would spend an evaluation on a duplicate.
    ``pop`` must carry ``rank`` and ``crowding`` (as set by :func:`survive`).
    """
    X = pop.get("X")
    rank = np.array([-1 if r is None else r for r in pop.get("rank")])
    crowd = np.array([0.0 if c is None else c for c in pop.get("crowding")], dtype=float)
    crowd = np.nan_to_num(crowd, posinf=1e300)
    first = np.flatnonzero(rank == 0)
    if first.size == 0:  # no feasible member: pymoo ranks none; lead with the least violating
        first = np.array([int(np.argmin(pop.get("CV")[:, 0]))])
    a = rng.choice(first, size=n)
    b = rng.choice(first, size=n)
    lead = np.where(crowd[a] >= crowd[b], a, b)
    if first.size > 1:
        for i in np.flatnonzero(lead == np.arange(n)):
            others = first[first != i]
            lead[i] = others[rng.integers(others.size)]
    return X[lead]


def dominates(Fa: np.ndarray, CVa: np.ndarray, Fb: np.ndarray, CVb: np.ndarray) -> np.ndarray:
    """Row-wise constrained dominance: a better if less violating, or (both feasible or
    equally violating) no worse in every objective and better in one."""
    less_cv = CVa < CVb
    same_cv = CVa == CVb
    pareto = np.all(Fa <= Fb, axis=1) & np.any(Fa < Fb, axis=1)
    return less_cv | (same_cv & pareto)
