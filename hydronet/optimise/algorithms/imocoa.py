"""IMOCOA: improved multi-objective coati optimisation (seed eq. 52–60) as a pymoo
algorithm for any bounded pymoo problem (constraints: violation first, as in NSGA-II).

One generation of the coati algorithm (Dehghani, Montazeri, Trojovská & Trojovský 2023)
is split into pymoo iterations, one per batch of evaluations, each ending with
non-dominated sorting + crowding-distance survival of parents and offspring back to
``pop_size`` (seed eq. 59–60; pymoo's ``RankAndCrowding``):

1. *ground*: a random "fallen iguana" G_i ~ U(lb, ub) for each coati of one half of
   the population (a random half each generation); the G_i are evaluated (they cost
   evaluations, and join the next survival, so nothing evaluated is discarded).
2. *explore* (eq. 53–56): the other half climbs towards an iguana L drawn from the first
   front, ``x' = x + w r I (L - x)``; the ground half moves ``x' = x + w r I (G - x)`` if G
   dominates x, else away from it, ``x' = x + w r (x - G)``; ``r ~ U(0, 1)`` per variable,
   ``I`` in {1, 2} per coati.
3. *exploit* (eq. 57): ``x' = x + (1 - 2 r1) r2 (ub - lb) / g`` in generation g = 1, 2, ...
4. *opposition* (eq. 58), with probability ``jump_rate`` per generation:
   ``x' = (ub + lb)/2 + (ub + lb)/(2k) - x/k`` for every coati.

A pymoo iteration ("generation" for ``("n_gen", G)``) is therefore one stage, about 0.85 N
evaluations on average (N/2, N, N, and N with probability 0.3, over 3.3 stages), not one
coati generation (about 2.8 N evaluations); compare algorithms with ``("n_evals", E)``.

Decisions where the paper is inconsistent (all new positions are clipped to the bounds):

* Translation invariance. Eq. 53–54 read ``x + r (L - I x)``: with I = 2 this multiplies a
  position by 2 and pulls every coati towards the coordinate origin (for K1 = 11.2–13.2
  N/mm, straight out of the box). We scale the *displacement*, ``x + r I (L - x)``, which
  is COA's move for I = 1 and a step of up to twice the distance for I = 2. Likewise
  eq. 57's "local bounds" ``lb/g + r (ub - lb)/g`` (COA) are replaced by a neighbourhood of
  half-width ``(ub - lb)/g`` around x, so the step does not depend on where zero is.
* The adaptive weight, eq. 55 ``w = sin(pi/(2T)) + 1``, is a constant as printed and
  eq. 56 ``x' = w x`` again scales a position. The text wants a weight that is smaller
  when the coatis are near the prey (late); we take ``w = 1 + sin(pi/2 (1 - t/T))``
  (2 at the start, 1 at the end; t/T = fraction of the evaluation budget spent) and apply
  it to the exploration step. ``adaptive_weight=False`` gives w = 1 (plain COA move).
* Eq. 58 is lens-imaging opposition: ``x' - c = (c - x)/k`` with c the centre of the box;
  it is translation invariant as printed. ``k = 1`` (default) is classic opposition-based
  learning ``lb + ub - x``. The paper does not say when it is applied; we use
  Rahnamayan et al.'s (2008) generation jumping with ``jump_rate = 0.3``.
* Eq. 53's "iguana" is drawn per coati from the first front by binary tournament on
  crowding distance (the paper's Front_1 has many members; which one is unspecified),
  never the coati itself while the front has another member (that move is no move).
* Tent-map initialisation (eq. 52) via :class:`ChaoticSampling` ("tent", alpha = 0.7).
"""

from __future__ import annotations

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.core.sampling import Sampling
from pymoo.operators.sampling.rnd import FloatRandomSampling
from pymoo.util.display.multi import MultiObjectiveOutput

from hydronet.errors import InputError
from hydronet.optimise.algorithms._common import (
    capped,
    clip,
    dominates,
    front_leaders,
    progress,
    survive,
)
from hydronet.optimise.algorithms.chaos import ChaoticSampling, bounds_of


def coati_weight(frac: float) -> float:
    """Adaptive exploration weight 1 + sin(pi/2 (1 - t/T)): 2 at t = 0, 1 at t = T."""
    return 1.0 + np.sin(0.5 * np.pi * (1.0 - frac))


def explore_moves(X: np.ndarray, targets: np.ndarray, toward: np.ndarray, w: float,
                  rng: np.random.Generator) -> np.ndarray:
    """Eq. 53–56 (translation-invariant form): ``x + w r I (target - x)`` where ``toward``,
    else ``x + w r (x - target)``; r ~ U(0, 1) per variable, I in {1, 2} per coati."""
    n, d = X.shape
    r = rng.random((n, d))
    big_i = rng.integers(1, 3, size=(n, 1)).astype(float)
    step = np.where(toward[:, None], big_i * (targets - X), X - targets)
    return X + w * r * step


def exploit_moves(X: np.ndarray, xl: np.ndarray, xu: np.ndarray, generation: int,
                  rng: np.random.Generator) -> np.ndarray:
    """Eq. 57 (translation-invariant form): ``x + (1 - 2 r1) r2 (ub - lb) / g``."""
    r1, r2 = rng.random(X.shape), rng.random(X.shape)
    return X + (1.0 - 2.0 * r1) * r2 * (xu - xl) / generation


def opposite(X: np.ndarray, xl: np.ndarray, xu: np.ndarray, k: float = 1.0) -> np.ndarray:
    """Eq. 58, lens-imaging opposition: ``(ub + lb)/2 + (ub + lb)/(2k) - x/k``."""
    return 0.5 * (xu + xl) + 0.5 * (xu + xl) / k - X / k


class IMOCOA(Algorithm):
    """Improved multi-objective coati optimisation (module docstring: moves, decisions).

    Parameters
    ----------
    pop_size : coatis N (the population kept after every survival).
    chaos : Tent-map initial population (False: uniform random).
    adaptive_weight : weight on the exploration step (False: w = 1).
    jump_rate : probability per generation of the opposition stage (0 switches it off).
    k : lens-imaging scaling factor of eq. 58 (1 = classic opposition).
    """

    def __init__(self, pop_size: int = 100, chaos: bool = True, adaptive_weight: bool = True,
                 jump_rate: float = 0.3, k: float = 1.0, sampling: Sampling | None = None,
                 **kwargs) -> None:
        kwargs.setdefault("output", MultiObjectiveOutput())
        super().__init__(**kwargs)
        if int(pop_size) < 4:
            raise InputError(f"IMOCOA: pop_size must be >= 4, got {pop_size}")
        if not 0.0 <= jump_rate <= 1.0 or k <= 0.0:
            raise InputError(f"IMOCOA: need 0 <= jump_rate <= 1 and k > 0, got {jump_rate}, {k}")
        self.pop_size, self.jump_rate, self.k = int(pop_size), float(jump_rate), float(k)
        self.adaptive_weight = bool(adaptive_weight)
        if sampling is None:
            sampling = ChaoticSampling("tent") if chaos else FloatRandomSampling()
        self.sampling = sampling

    def _setup(self, problem, **kwargs):
        self.xl, self.xu = bounds_of(problem)
        self.stage, self.generation = "ground", 1
        self.ground: Population | None = None
        self.ground_idx = np.empty(0, dtype=int)

    def _initialize_infill(self):
        X = self.sampling.do(self.problem, self.pop_size,
                             random_state=self.random_state).get("X")
        return Population.new(X=capped(self, X))

    def _initialize_advance(self, infills=None, **kwargs):
        self.pop = survive(self.problem, self.pop, len(self.pop), self.random_state)

    # ---- offspring of each stage -------------------------------------------------------

    def _infill(self):
        X = self.pop.get("X")
        rng = self.random_state
        if self.stage == "ground":
            n = len(X)
            self.ground_idx = rng.permutation(n)[: n - n // 2]
            Xn = self.xl + (self.xu - self.xl) * rng.random((self.ground_idx.size, X.shape[1]))
        elif self.stage == "explore":
            Xn = self._explore(X, rng)
        elif self.stage == "exploit":
            Xn = exploit_moves(X, self.xl, self.xu, self.generation, rng)
        else:
            Xn = opposite(X, self.xl, self.xu, self.k)
        return Population.new(X=capped(self, clip(Xn, self.xl, self.xu)))

    def _explore(self, X: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        w = coati_weight(progress(self)) if self.adaptive_weight else 1.0
        n = len(X)
        target = front_leaders(self.pop, n, rng)
        toward = np.ones(n, dtype=bool)
        gi = self.ground_idx[: len(self.ground)] if self.ground is not None else []
        if len(gi):
            target[gi] = self.ground.get("X")
            F, CV = self.pop.get("F", "CV")
            toward[gi] = dominates(self.ground.get("F"), self.ground.get("CV")[:, 0],
                                   F[gi], CV[gi, 0])
        return explore_moves(X, target, toward, w, rng)

    # ---- survival and the stage machine ------------------------------------------------

    def _advance(self, infills=None, **kwargs):
        if self.stage == "ground":
            self.ground = infills  # evaluated; survives together with the explorers
            self.stage = "explore"
            return
        merged = Population.merge(self.pop, infills)
        if self.stage == "explore":
            merged = Population.merge(merged, self.ground)
            self.ground = None
            self.stage = "exploit"
        elif self.stage == "exploit":
            if self.random_state.random() < self.jump_rate:
                self.stage = "opposition"
            else:
                self.stage, self.generation = "ground", self.generation + 1
        else:
            self.stage = "ground"
            self.generation += 1
        self.pop = survive(self.problem, merged, self.pop_size, self.random_state)
