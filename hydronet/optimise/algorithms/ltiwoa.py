"""L-TIWOA: the whale optimisation algorithm with a Logistic–Tent chaotic initial
population and an adaptive sine weight (seed eq. 43–51), as pymoo algorithms.

``LTIWOA``   single objective (any pymoo problem with bounds; constraints by violation
             first). ``WOA`` is the same class with both improvements switched off.
``MOLTIWOA`` multi-objective: the same moves guided by leaders from the first
             non-dominated front, survival by non-dominated sorting + crowding distance.

Usage: ``pymoo.optimize.minimize(problem, LTIWOA(pop_size=30), ("n_evals", 3000), seed=1)``.

The moves (Mirjalili & Lewis 2016, seed eq. 44–48), per whale and iteration, with
``a = 2 (1 - t/T)`` decreasing linearly, ``A = 2 a r1 - a`` and ``C = 2 r2`` (one value
per variable), ``p ~ U(0, 1)`` and ``l ~ U(-1, 1)`` (one per whale), ``b = 1``:

* ``p < 0.5``, variables with ``|A| < 1``: encircle the leader,
  ``X' = X* - w A C |X* - X|``                                           (eq. 45, 51)
* ``p < 0.5``, variables with ``|A| >= 1``: search near a random whale,
  ``X' = Xr - A C |Xr - X|``                                             (eq. 46)
* ``p >= 0.5`` bubble-net spiral:  ``X' = X* + w |X* - X| e^{b l} cos(2 pi l)``  (eq. 44)

Decisions where the paper is inconsistent (all whales then clipped to the bounds):

1. Translation invariance. Written literally, eq. 45/46 use ``|C X* - X|`` and eq. 51
   ``w X* - A |C w X* - X|``: they multiply a *position* by C or w, so the result depends
   on where the coordinate origin is. That biases the search towards x = 0 (which is the
   optimum of the usual sphere/Rastrigin tests and flatters the method) and, for valve
   variables such as K1 = 11.2–13.2 N/mm, makes the step dominated by |X*| ≈ 12 instead of
   the distance to the leader, and with w < 1 the leader is not even a fixed point of the
   move. We let C and w scale the *distance to the leader* instead, so a shifted problem is
   searched identically and the leader is a fixed point. With ``w = 1`` this is WOA with
   C applied to the distance. ``literal=True`` keeps the printed eq. 46/51 (with C and w
   multiplying positions) so the benchmark can show the difference.
2. The weight (eq. 50) is said to be "nonlinear decreasing", but
   ``w_min + (w_max - w_min) sin(t pi / T)`` rises then falls. We use the decreasing
   quarter wave ``w = w_min + (w_max - w_min) sin(pi/2 (1 - t/T))`` (w_max at t = 0, w_min
   at t = T) with the classic inertia values w_max = 0.9, w_min = 0.4 (Shi & Eberhart
   1998; the paper gives none), and apply it to both leader-guided moves (encircle and
   spiral); the random search (exploration) is left unweighted.
3. t/T is the fraction of the evaluation (or generation) budget spent, read from the
   termination, so the schedules of ``a`` and ``w`` fit any budget.
4. WOA keeps no greedy selection: every whale moves every iteration; the best position
   ever seen is the leader X* and the result. ``l`` is drawn in [-1, 1] as in the paper's
   text (Mirjalili's code draws it in [a2, 1]).
5. A and C are vectors (one value per variable), as both papers write them, and the
   |A| < 1 test is per variable. Mirjalili's reference code draws one scalar A per whale;
   then, because |X* - X| >= 0, every variable of a whale is displaced in the same
   direction from the leader (measured on shifted 10-D Rastrigin, 5000 evaluations,
   6 seeds: median best f 41–44 with a scalar A, 17–24 with a vector A). The spiral keeps
   one l per whale, as published. As in that code, the random whale of eq. 46 is drawn
   per variable.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.core.sampling import Sampling
from pymoo.operators.sampling.rnd import FloatRandomSampling
from pymoo.util.display.multi import MultiObjectiveOutput
from pymoo.util.display.single import SingleObjectiveOutput

from hydronet.errors import InputError
from hydronet.optimise.algorithms._common import capped, clip, front_leaders, progress, survive
from hydronet.optimise.algorithms.chaos import ChaoticSampling, bounds_of


def sine_weight(frac: float, w_max: float = 0.9, w_min: float = 0.4) -> float:
    """Decreasing adaptive sine weight: w_max at frac = t/T = 0, w_min at frac = 1."""
    return w_min + (w_max - w_min) * np.sin(0.5 * np.pi * (1.0 - frac))


def whale_moves(X: np.ndarray, leaders: np.ndarray, frac: float, w: float, b: float,
                rng: np.random.Generator, literal: bool = False) -> np.ndarray:
    """New positions of the whales ``X`` (n, d) given one leader row per whale.

    ``frac`` = t/T in [0, 1] sets a = 2 (1 - frac); ``w`` weights the leader-guided moves.
    ``literal=True`` uses the paper's printed, origin-dependent eq. 46 and 51 (for the
    comparison only; see the module docstring). Not clipped.
    """
    n, d = X.shape
    a = 2.0 * (1.0 - frac)
    A = 2.0 * a * rng.random((n, d)) - a
    C = 2.0 * rng.random((n, d))
    p = rng.random(n)
    ell = rng.uniform(-1.0, 1.0, n)[:, None]
    partners = X[rng.integers(0, n, (n, d)), np.arange(d)]  # a random whale per variable

    if literal:  # eq. 51, 46, 44 as printed
        encircle = w * leaders - A * np.abs(C * w * leaders - X)
        search = partners - A * np.abs(C * partners - X)
        spiral = leaders + np.abs(leaders - X) * np.exp(b * ell) * np.cos(2 * np.pi * ell)
        return np.where((p < 0.5)[:, None],
                        np.where(np.abs(A) < 1.0, encircle, search), spiral)
    encircle = leaders - w * A * C * np.abs(leaders - X)
    search = partners - A * C * np.abs(partners - X)
    spiral = leaders + w * np.abs(leaders - X) * np.exp(b * ell) * np.cos(2 * np.pi * ell)

    return np.where((p < 0.5)[:, None],
                    np.where(np.abs(A) < 1.0, encircle, search),
                    spiral)


def _best_index(F: np.ndarray, CV: np.ndarray) -> int:
    """Index of the best individual: least constraint violation, then smallest F."""
    cv = CV[:, 0]
    feasible = np.flatnonzero(cv <= 0.0)
    if feasible.size:
        return int(feasible[np.argmin(F[feasible, 0])])
    return int(np.argmin(cv))


class _WhaleBase(Algorithm):
    """Setup shared by the single- and multi-objective whale algorithms."""

    def __init__(self, pop_size: int = 30, chaos: bool = True, adaptive_weight: bool = True,
                 w_max: float = 0.9, w_min: float = 0.4, b: float = 1.0,
                 sampling: Sampling | None = None, literal: bool = False, **kwargs) -> None:
        super().__init__(**kwargs)
        if int(pop_size) < 2:
            raise InputError(f"{type(self).__name__}: pop_size must be >= 2, got {pop_size}")
        self.pop_size = int(pop_size)
        self.chaos, self.adaptive_weight = bool(chaos), bool(adaptive_weight)
        self.w_max, self.w_min, self.b = float(w_max), float(w_min), float(b)
        self.literal = bool(literal)
        if sampling is None:
            sampling = ChaoticSampling("logistic-tent") if chaos else FloatRandomSampling()
        self.sampling = sampling

    def _setup(self, problem, **kwargs):
        self.xl, self.xu = bounds_of(problem)

    def _initialize_infill(self):
        X = self.sampling.do(self.problem, self.pop_size,
                             random_state=self.random_state).get("X")
        return Population.new(X=capped(self, X))

    def _weight(self) -> float:
        if not self.adaptive_weight:
            return 1.0
        return sine_weight(progress(self), self.w_max, self.w_min)

    def _moved(self, X: np.ndarray, leaders: np.ndarray) -> Population:
        Xn = whale_moves(X, leaders, progress(self), self._weight(), self.b,
                         self.random_state, self.literal)
        return Population.new(X=capped(self, clip(Xn, self.xl, self.xu)))


class LTIWOA(_WhaleBase):
    """Single-objective L-TIWOA (module docstring for the moves and every decision).

    Parameters
    ----------
    pop_size : whales (evaluations per iteration).
    chaos : Logistic–Tent initial population (False: uniform random).
    adaptive_weight : decreasing sine weight on the leader-guided moves (False: w = 1).
    w_max, w_min : the weight's range; b : spiral shape constant.
    literal : the paper's origin-dependent moves as printed (comparison only).
    """

    def __init__(self, pop_size: int = 30, **kwargs) -> None:
        kwargs.setdefault("output", SingleObjectiveOutput())
        super().__init__(pop_size=pop_size, **kwargs)
        self.best: Population | None = None

    def _setup(self, problem, **kwargs):
        super()._setup(problem, **kwargs)
        if problem.n_obj != 1:
            raise InputError(f"LTIWOA: problem {type(problem).__name__} has {problem.n_obj} "
                             "objectives; use MOLTIWOA for multi-objective problems")

    def _keep_best(self, pop: Population) -> None:
        cand = pop if self.best is None else Population.merge(self.best, pop)
        self.best = cand[[_best_index(cand.get("F"), cand.get("CV"))]]

    def _initialize_advance(self, infills=None, **kwargs):
        self._keep_best(self.pop)

    def _infill(self):
        X = self.pop.get("X")
        leaders = np.repeat(self.best.get("X"), len(X), axis=0)
        return self._moved(X, leaders)

    def _advance(self, infills=None, **kwargs):
        self._keep_best(infills)
        if len(infills) == self.pop_size:
            self.pop = infills
        else:  # the last, budget-capped iteration moved only the first whales
            self.pop = Population.merge(infills, self.pop[len(infills):])

    def _set_optimum(self):
        self.opt = self.best


class WOA(LTIWOA):
    """Plain whale optimisation: LTIWOA with uniform random initialisation and w = 1."""

    def __init__(self, pop_size: int = 30, **kwargs) -> None:
        kwargs.update(chaos=False, adaptive_weight=False)
        super().__init__(pop_size=pop_size, **kwargs)


class MOLTIWOA(_WhaleBase):
    """Multi-objective L-TIWOA: whale moves guided by leaders drawn (binary tournament on
    crowding distance) from the first non-dominated front of the population, which is the
    elitist archive; parents + moved whales are reduced to ``pop_size`` by non-dominated
    sorting and crowding distance. Random partners (eq. 46) are drawn from the population.
    """

    def __init__(self, pop_size: int = 100, **kwargs) -> None:
        kwargs.setdefault("output", MultiObjectiveOutput())
        super().__init__(pop_size=pop_size, **kwargs)

    def _initialize_advance(self, infills=None, **kwargs):
        self.pop = survive(self.problem, self.pop, len(self.pop), self.random_state)

    def _infill(self):
        X = self.pop.get("X")
        leaders = front_leaders(self.pop, len(X), self.random_state)
        return self._moved(X, leaders)

    def _advance(self, infills=None, **kwargs):
        merged = Population.merge(self.pop, infills)
        self.pop = survive(self.problem, merged, self.pop_size, self.random_state)
