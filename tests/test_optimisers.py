"""hydronet's optimisers (chaotic sampling, L-TIWOA/WOA/MOLTIWOA, IMOCOA) as pymoo algorithms.

Accuracy thresholds were set after measuring (numbers in each test) with a margin, and
each is checked against what a method that does not work would score, so the tests can
fail. Known answers: the shifted sphere and Rastrigin have f = 0 at the shift; ZDT1's
front is f2 = 1 - sqrt(f1) (Zitzler, Deb & Thiele 2000), DTLZ2's the unit sphere octant
(Deb, Thiele, Laumanns & Zitzler 2002); IGD+ from pymoo.indicators.
"""

from __future__ import annotations

import numpy as np
import pytest
from pymoo.core.problem import ElementwiseProblem, Problem
from pymoo.indicators.igd_plus import IGDPlus
from pymoo.optimize import minimize
from pymoo.problems import get_problem
from pymoo.util.ref_dirs import get_reference_directions
from scipy.stats import kstest

from hydronet.errors import InputError
from hydronet.optimise.algorithms.benchmark_problems import (
    ShiftedRastrigin,
    ShiftedSphere,
    ZDT1Inside,
)
from hydronet.optimise.algorithms.chaos import (
    ChaoticSampling,
    chaotic_sequence,
    logistic_tent_step,
    tent_step,
)
from hydronet.optimise.algorithms.imocoa import (
    IMOCOA,
    exploit_moves,
    explore_moves,
    opposite,
)
from hydronet.optimise.algorithms.ltiwoa import LTIWOA, MOLTIWOA, WOA, whale_moves

# paper Table 3: K1 [N/mm], D1 [mm], m [kg], K2 [N/mm] — bounds far from the origin
VALVE_XL = np.array([11.2, 90.0, 2.4, 2.0])
VALVE_XU = np.array([13.2, 110.0, 4.0, 6.0])


class Recording(Problem):
    """Linear objectives pushing every variable against a bound; records all X evaluated."""

    def __init__(self, n_obj: int):
        super().__init__(n_var=4, n_obj=n_obj, xl=VALVE_XL, xu=VALVE_XU)
        self.seen: list[np.ndarray] = []

    def _evaluate(self, x, out, *args, **kwargs):
        self.seen.append(x.copy())
        u = (x - VALVE_XL) / (VALVE_XU - VALVE_XL)
        f = [u.sum(axis=1)] if self.n_obj == 1 else [u.sum(axis=1), (1 - u).sum(axis=1)]
        out["F"] = np.column_stack(f)


ALL = [("so", lambda: LTIWOA(pop_size=10)), ("so", lambda: WOA(pop_size=10)),
       ("mo", lambda: MOLTIWOA(pop_size=12)), ("mo", lambda: IMOCOA(pop_size=12))]


# ---- chaotic maps ---------------------------------------------------------------------

def test_maps_match_their_definitions():
    # Tent (seed eq. 52), alpha = 0.7: 0.35/0.7 = 0.5 and (1 - 0.85)/0.3 = 0.5, by hand
    assert tent_step(np.array([0.35, 0.85]), 0.7) == pytest.approx([0.5, 0.5], abs=1e-15)
    # Logistic–Tent (eq. 49 corrected; Zhou et al. 2014), r = 3.9, by hand:
    # x = 0.25: 3.9*0.25*0.75 + 0.1*0.25/2 = 0.74375; x = 0.75: 0.73125 + 0.1*0.25/2
    assert logistic_tent_step(np.array([0.25, 0.75]), 3.9) == pytest.approx(
        [0.74375, 0.74375], abs=1e-15)
    # r = 4 leaves the logistic map 4x(1-x); mod 1 wraps 1.0 + 0.2 style overflows
    x = np.array([0.1, 0.3, 0.6])
    assert logistic_tent_step(x, 4.0) == pytest.approx(4 * x * (1 - x), abs=1e-15)
    assert logistic_tent_step(np.array([0.45]), 3.6)[0] == pytest.approx(
        (3.6 * 0.45 * 0.55 + 0.4 * 0.45 / 2) % 1.0, abs=1e-15)


def test_tent_orbit_is_uniform_and_never_sticks():
    # The Tent map's invariant density is uniform (Lasota & Mackey): 50 orbits of 400
    # steps have KS distance < 0.02 to U(0, 1) (measured 0.004–0.009 for 3 seeds; the
    # Logistic–Tent map, not uniform, gives 0.11). A float64 orbit of the alpha = 0.5
    # map would collapse to 0 within ~53 steps (repeated values).
    for seed in range(3):
        x = chaotic_sequence(400, 50, "tent", rng=np.random.default_rng(seed)).ravel()
        assert kstest(x, "uniform").statistic < 0.02
        assert np.unique(x).size == x.size
    lt = chaotic_sequence(2000, 10, "logistic-tent", rng=np.random.default_rng(0))
    assert np.all((lt >= 0) & (lt < 1)) and np.unique(lt).size == lt.size


def test_sampling_in_bounds_and_reproducible():
    prob = Recording(1)
    for kind in ("tent", "logistic-tent"):
        s = ChaoticSampling(kind)
        a = s.do(prob, 200, random_state=np.random.default_rng(5)).get("X")
        b = s.do(prob, 200, random_state=np.random.default_rng(5)).get("X")
        c = s.do(prob, 200, random_state=np.random.default_rng(6)).get("X")
        assert np.all(a >= VALVE_XL) and np.all(a <= VALVE_XU)
        assert np.array_equal(a, b) and not np.array_equal(a, c)
        # it fills the box: each variable's sample spans > 90 % of its range
        assert np.all(np.ptp(a, axis=0) > 0.9 * (VALVE_XU - VALVE_XL))


def test_bad_input_is_named():
    with pytest.raises(InputError, match="kind"):
        ChaoticSampling("henon")
    with pytest.raises(InputError, match="alpha"):
        ChaoticSampling("tent", param=0.5)
    with pytest.raises(InputError, match="bounds"):
        minimize(Problem(n_var=2, n_obj=1), LTIWOA(pop_size=5), ("n_evals", 10))
    with pytest.raises(InputError, match="MOLTIWOA"):
        minimize(get_problem("zdt1"), LTIWOA(pop_size=5), ("n_evals", 10))
    with pytest.raises(InputError, match="pop_size"):
        IMOCOA(pop_size=2)


# ---- pymoo contract ---------------------------------------------------------------------

@pytest.mark.parametrize("kind,make", ALL)
def test_bounds_budget_and_seed(kind, make):
    """Every evaluated point is inside the bounds even though the objectives push out of
    the box; the evaluation count is exactly the budget (1013, not a multiple of the
    population); the same seed gives identical results, another seed different ones."""
    runs = []
    for seed in (3, 3, 4):
        prob = Recording(1 if kind == "so" else 2)
        res = minimize(prob, make(), ("n_evals", 1013), seed=seed)
        X = np.vstack(prob.seen)
        assert len(X) == 1013 == res.algorithm.evaluator.n_eval
        assert np.all(X >= VALVE_XL) and np.all(X <= VALVE_XU)
        runs.append((X, np.atleast_2d(res.F)))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    assert not np.array_equal(runs[0][0], runs[2][0])
    if kind == "so":  # the minimum of sum(u) is the corner u = 0 (clipping reaches it)
        assert runs[0][1].min() < 4e-6


class Constrained(ElementwiseProblem):
    """min x1^2 + x2^2 s.t. x1 >= 1 (g = 1 - x1 <= 0): optimum (1, 0), f = 1."""

    def __init__(self):
        super().__init__(n_var=2, n_obj=1, n_ieq_constr=1, xl=-3.0, xu=3.0)

    def _evaluate(self, x, out, *args, **kwargs):
        out["F"] = x[0] ** 2 + x[1] ** 2
        out["G"] = 1.0 - x[0]


def test_constraints_elementwise_problem():
    # measured f - 1 < 1e-10 for seeds 0–4 at 2000 evaluations, asserted < 1e-6; a
    # feasible random point has E[f] = 7.3
    for seed in range(3):
        res = minimize(Constrained(), LTIWOA(pop_size=20), ("n_evals", 2000), seed=seed)
        assert res.CV[0] <= 0.0 and res.F[0] == pytest.approx(1.0, abs=1e-6)
    # BNH (Binh & Korn 1997, two constraints): IMOCOA/MOLTIWOA end feasible
    bnh = get_problem("bnh")
    for alg in (IMOCOA(pop_size=20), MOLTIWOA(pop_size=20)):
        res = minimize(bnh, alg, ("n_evals", 1000), seed=1)
        assert res.CV.max() <= 0.0 and len(res.F) >= 5


# ---- accuracy ---------------------------------------------------------------------------

def test_ltiwoa_reaches_sphere_optimum():
    # shifted 5-D sphere, 30 whales, 3000 evaluations: measured max f 2e-5 over 20 seeds;
    # asserted f < 1e-3 for seeds 0–4. Random search with 3000 points: f = 1.1–3.4.
    for seed in range(5):
        res = minimize(ShiftedSphere(5), LTIWOA(pop_size=30), ("n_evals", 3000), seed=seed)
        assert res.F[0] < 1e-3


def test_ltiwoa_finds_rastrigin_global_minimum():
    # shifted 2-D Rastrigin, 50 whales, 3000 evaluations: f < 1e-3 (global minimum; every
    # other local minimum has f >= 0.99) in 15 of 20 seeds measured; asserted in >= 5 of
    # seeds 0–9, and no seed worse than the 4th-level local minima (f < 4.5, max 3.98).
    f = np.array([minimize(ShiftedRastrigin(2), LTIWOA(pop_size=50), ("n_evals", 3000),
                           seed=s).F[0] for s in range(10)])
    assert np.sum(f < 1e-3) >= 5
    assert f.max() < 4.5


def _median_igd(problem, pf, make, evals, seeds=range(5)) -> float:
    return float(np.median([IGDPlus(pf)(minimize(problem, make(), ("n_evals", evals),
                                                 seed=s).F) for s in seeds]))


@pytest.mark.parametrize("make", [lambda: IMOCOA(pop_size=50), lambda: MOLTIWOA(pop_size=50)])
def test_multiobjective_reaches_known_fronts(make):
    """5000 evaluations, 50 individuals, median IGD+ over seeds 0–4.

    ZDT1 (30 variables): measured medians 0.0075 (IMOCOA), 0.0073 (MOLTIWOA) (worst of
    10 seeds 0.0085), threshold 0.03; the non-dominated set of 5000 random points scores
    1.98, NSGA-II (pop 50) 0.05. ZDT1's optimal set lies on the lower bound, where
    clipping lands every overshoot, so also DTLZ2 (3 objectives, 12 variables, optimal
    x_M = 0.5 inside the box): measured medians 0.078 (IMOCOA), 0.076 (MOLTIWOA) (worst of
    10 seeds 0.117), threshold 0.13; random points 0.27, NSGA-II (pop 50) 0.054.
    """
    zdt1 = get_problem("zdt1")
    assert _median_igd(zdt1, zdt1.pareto_front(n_pareto_points=1000), make, 5000) < 0.03
    dtlz2 = get_problem("dtlz2", n_var=12, n_obj=3)
    pf = dtlz2.pareto_front(get_reference_directions("das-dennis", 3, n_partitions=40))
    assert _median_igd(dtlz2, pf, make, 5000) < 0.13


def test_zdt1_inside_has_the_zdt1_front():
    # the control problem: at x_i = 0.35 (i >= 2) its objectives are ZDT1's front
    prob = ZDT1Inside()
    X = np.full((5, 30), 0.35)
    X[:, 0] = np.linspace(0, 1, 5)
    F = prob.evaluate(X)
    assert F[:, 1] == pytest.approx(1 - np.sqrt(X[:, 0]), abs=1e-12)



class BoxSphere(Problem):
    """sum (x - s)^2 on the box [-5.12, 5.12]^3 + s: the same problem in shifted coordinates."""

    def __init__(self, s: float):
        self.s = s
        super().__init__(n_var=3, n_obj=1, xl=-5.12 + s, xu=5.12 + s)

    def _evaluate(self, x, out, *args, **kwargs):
        out["F"] = np.sum((x - self.s) ** 2, axis=1)


def test_moves_are_translation_invariant():
    """The design decision of ltiwoa.py and imocoa.py: moving the coordinate origin by s
    moves every new position by exactly s (to rounding, 1e-12 here). The paper's printed
    whale moves (``literal=True``: C and w multiply positions) fail the same check."""
    rng = np.random.default_rng(0)
    X, L = rng.uniform(-1, 1, (40, 6)), rng.uniform(-1, 1, (40, 6))
    xl, xu, s = np.full(6, -1.0), np.full(6, 1.0), 11.5
    toward = rng.random(40) < 0.5

    def same(f):
        a = f(np.random.default_rng(7), 0.0)
        b = f(np.random.default_rng(7), s) - s
        return np.allclose(a, b, rtol=0, atol=1e-12)

    assert same(lambda g, t: whale_moves(X + t, L + t, 0.3, 0.7, 1.0, g))
    assert not same(lambda g, t: whale_moves(X + t, L + t, 0.3, 0.7, 1.0, g, literal=True))
    assert same(lambda g, t: explore_moves(X + t, L + t, toward, 1.6, g))
    assert same(lambda g, t: exploit_moves(X + t, xl + t, xu + t, 3, g))
    assert same(lambda g, t: opposite(X + t, xl + t, xu + t, k=1.7))
    # opposition with k = 1 is the classic lb + ub - x
    assert np.allclose(opposite(X, xl, xu, 1.0), xl + xu - X, atol=1e-15)


def test_ltiwoa_run_is_translation_invariant():
    # whole run, 300 evaluations: the shifted run evaluates the same points + s (1e-9)
    res0 = minimize(BoxSphere(0.0), LTIWOA(pop_size=10), ("n_evals", 300), seed=2)
    res7 = minimize(BoxSphere(7.0), LTIWOA(pop_size=10), ("n_evals", 300), seed=2)
    assert np.allclose(res0.X, res7.X - 7.0, atol=1e-9)
    assert res0.F[0] == pytest.approx(res7.F[0], rel=1e-9, abs=1e-12)
