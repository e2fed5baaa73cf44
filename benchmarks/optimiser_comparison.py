"""Compare hydronet's optimisers with pymoo's at equal numbers of evaluations.

Multi-objective: IMOCOA, MOLTIWOA, their plain versions (improvements switched off) and
pymoo's NSGA-II on ZDT1, ZDT2, ZDT3 (30 variables), DTLZ2 (3 objectives, 12 variables)
and a control, ZDT1 with its optimal set moved inside the box; hypervolume and IGD+.
Single-objective: L-TIWOA, plain WOA, each improvement alone, pymoo's DE and GA on the
sphere and Rastrigin functions (10 variables), at the origin and shifted.

Prints the tables and writes them, with the settings and this command, to
docs/optimisers.md (whatever they show).

    python benchmarks/optimiser_comparison.py [--seeds 10] [--workers 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before numpy: one core per worker
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pymoo  # noqa: E402
from pymoo.algorithms.moo.nsga2 import NSGA2  # noqa: E402
from pymoo.algorithms.soo.nonconvex.de import DE  # noqa: E402
from pymoo.algorithms.soo.nonconvex.ga import GA  # noqa: E402
from pymoo.core.problem import Problem  # noqa: E402
from pymoo.indicators.hv import HV  # noqa: E402
from pymoo.indicators.igd_plus import IGDPlus  # noqa: E402
from pymoo.optimize import minimize  # noqa: E402
from pymoo.problems import get_problem  # noqa: E402
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting  # noqa: E402
from pymoo.util.ref_dirs import get_reference_directions  # noqa: E402
from scipy.stats import mannwhitneyu  # noqa: E402

from hydronet.optimise.algorithms.benchmark_problems import (  # noqa: E402
    ShiftedRastrigin,
    ShiftedSphere,
    ZDT1Inside,
)
from hydronet.optimise.algorithms.imocoa import IMOCOA  # noqa: E402
from hydronet.optimise.algorithms.ltiwoa import LTIWOA, MOLTIWOA, WOA  # noqa: E402
from hydronet.optimise.analytic import VALVE_BOUNDS, valve_like  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MO_POP, SO_POP = 100, 30

MO_ALGOS = {
    "IMOCOA": lambda: IMOCOA(pop_size=MO_POP),
    "MOCOA (plain: random init, w=1, no OBL)": lambda: IMOCOA(
        pop_size=MO_POP, chaos=False, adaptive_weight=False, jump_rate=0.0),
    "MOLTIWOA": lambda: MOLTIWOA(pop_size=MO_POP),
    "MOWOA (plain: random init, w=1)": lambda: MOLTIWOA(
        pop_size=MO_POP, chaos=False, adaptive_weight=False),
    "NSGA-II (pymoo)": lambda: NSGA2(pop_size=MO_POP),
}
SO_ALGOS = {
    "L-TIWOA": lambda: LTIWOA(pop_size=SO_POP),
    "WOA (plain)": lambda: WOA(pop_size=SO_POP),
    "WOA + Logistic-Tent init only": lambda: LTIWOA(pop_size=SO_POP, adaptive_weight=False),
    "WOA + sine weight only": lambda: LTIWOA(pop_size=SO_POP, chaos=False),
    "L-TIWOA, eq. 51 as printed (origin-dependent)": lambda: LTIWOA(
        pop_size=SO_POP, literal=True),
    "WOA as published (abs(C X* - X), origin-dependent)": lambda: WOA(
        pop_size=SO_POP, literal=True),
    "DE (pymoo)": lambda: DE(pop_size=SO_POP),
    "GA (pymoo)": lambda: GA(pop_size=SO_POP),
}
MO_REF = "NSGA-II (pymoo)"
SO_REF = "WOA (plain)"


VALVE = "valve-like (analytic stand-in: 4 var, 3 obj)"


class ValveLike(Problem):
    """hydronet.optimise.analytic.valve_like on the paper's Table 3 box (front unknown)."""

    def __init__(self):
        lo, hi = np.array(list(VALVE_BOUNDS.values()), float).T
        super().__init__(n_var=4, n_obj=3, xl=lo, xu=hi)

    def _evaluate(self, x, out, *args, **kwargs):
        out["F"] = valve_like(x)


def mo_problem(name: str):
    """(problem, reference front for IGD+, hypervolume reference point); for the valve-like
    problem both are None: the front is pooled from all runs afterwards."""
    if name == VALVE:
        return ValveLike(), None, None
    if name == "DTLZ2 (3 obj)":
        prob = get_problem("dtlz2", n_var=12, n_obj=3)
        pf = prob.pareto_front(get_reference_directions("das-dennis", 3, n_partitions=40))
        return prob, pf, np.full(3, 1.1)
    if name == "ZDT1, optimum inside (control)":
        prob = ZDT1Inside()
        return prob, prob.pareto_front(n_pareto_points=1000), np.full(2, 1.1)
    prob = get_problem(name.lower())
    if name == "ZDT3":
        return prob, prob.pareto_front(n_points=1000), np.full(2, 1.1)
    return prob, prob.pareto_front(n_pareto_points=1000), np.full(2, 1.1)


MO_PROBLEMS = ["ZDT1", "ZDT2", "ZDT3", "DTLZ2 (3 obj)", "ZDT1, optimum inside (control)",
               VALVE]
SO_PROBLEMS = {
    "sphere 10-D, optimum at 0": lambda: ShiftedSphere(10, shift=0.0),
    "sphere 10-D, shifted": lambda: ShiftedSphere(10),
    "Rastrigin 10-D, optimum at 0": lambda: ShiftedRastrigin(10, shift=0.0),
    "Rastrigin 10-D, shifted": lambda: ShiftedRastrigin(10),
    "sphere 150-D, shifted (size of a BP weight vector)": lambda: ShiftedSphere(150),
}


def run_mo(job):
    pname, aname, seed, evals = job
    prob, pf, ref = mo_problem(pname)
    t0 = time.perf_counter()
    res = minimize(prob, MO_ALGOS[aname](), ("n_evals", evals), seed=seed)
    wall = time.perf_counter() - t0
    return pname, aname, seed, np.asarray(res.F), int(res.algorithm.evaluator.n_eval), wall


def mo_metrics(runs) -> tuple[list[tuple], dict]:
    """(pname, aname, seed, HV, IGD+, evals, wall) per run, and the HV of each reference
    front. Problems without a known front (the valve-like one) are scored in objectives
    normalised to the ideal/nadir of the front pooled from every run of every algorithm
    (HV reference point 1.1, IGD+ against that pooled front)."""
    rows, hv_front = [], {}
    for pname in MO_PROBLEMS:
        mine = [r for r in runs if r[0] == pname]
        prob, pf, ref = mo_problem(pname)
        scale = lambda F: F  # noqa: E731
        if pf is None:
            allF = np.vstack([r[3] for r in mine])
            pf = allF[NonDominatedSorting().do(allF, only_non_dominated_front=True)]
            lo, hi = pf.min(axis=0), pf.max(axis=0)
            scale = lambda F, lo=lo, hi=hi: (F - lo) / (hi - lo)  # noqa: E731
            pf, ref = scale(pf), np.full(pf.shape[1], 1.1)
        hv, igd = HV(ref_point=ref), IGDPlus(pf)
        hv_front[pname] = float(hv(pf))
        rows += [(r[0], r[1], r[2], float(hv(scale(r[3]))), float(igd(scale(r[3]))),
                  r[4], r[5]) for r in mine]
    return rows, hv_front


def run_so(job):
    pname, aname, seed, evals = job
    prob = SO_PROBLEMS[pname]()
    t0 = time.perf_counter()
    res = minimize(prob, SO_ALGOS[aname](), ("n_evals", evals), seed=seed)
    wall = time.perf_counter() - t0
    f = float(np.atleast_1d(res.F)[0])
    return pname, aname, seed, f, int(res.algorithm.evaluator.n_eval), wall


def _ms(v: np.ndarray, fmt: str) -> str:
    return f"{format(np.mean(v), fmt)} ± {format(np.std(v, ddof=1), fmt)}"


def _p(a: np.ndarray, b: np.ndarray) -> str:
    if np.allclose(a, b):
        return "–"
    return f"{mannwhitneyu(a, b, alternative='two-sided').pvalue:.2g}"


def _vs(a: np.ndarray, b: np.ndarray, stat=np.mean) -> str:
    """'lower'/'higher' (statistic of a against b) with the Mann–Whitney p-value."""
    word = "lower" if stat(a) < stat(b) else "higher" if stat(a) > stat(b) else "equal"
    return f"{word} (p = {_p(a, b)})"


MO_PAIRS = [("IMOCOA", "MOCOA (plain: random init, w=1, no OBL)"),
            ("MOLTIWOA", "MOWOA (plain: random init, w=1)"),
            ("IMOCOA", MO_REF), ("MOLTIWOA", MO_REF)]


def mo_tables(rows, hv_front) -> tuple[list[str], list[str]]:
    out, verdict = [], []
    for pname in MO_PROBLEMS:
        out += [f"\n#### {pname}  (HV of the reference front: {hv_front[pname]:.4f})\n",
                "| algorithm | HV (higher better) | IGD+ (lower better) | p IGD+ vs "
                f"{MO_REF} | evals | s/run |", "|---|---|---|---|---|---|"]
        data = {a: np.array([r[3:] for r in rows if r[0] == pname and r[1] == a])
                for a in MO_ALGOS}
        for a, d in data.items():
            out.append(f"| {a} | {_ms(d[:, 0], '.4f')} | {_ms(d[:, 1], '.4f')} | "
                       f"{_p(d[:, 1], data[MO_REF][:, 1])} | {int(d[0, 2])} | "
                       f"{np.mean(d[:, 3]):.2f} |")
        best = min(data, key=lambda a: np.mean(data[a][:, 1]))
        pairs = "; ".join(f"{a} vs {b}: IGD+ {_vs(data[a][:, 1], data[b][:, 1])}"
                          for a, b in MO_PAIRS)
        verdict.append(f"* {pname}: best mean IGD+ {best}. {pairs}.")
    return out, verdict


def so_tables(rows) -> tuple[list[str], list[str]]:
    out = ["| problem | algorithm | best f (mean ± std) | median | p vs "
           f"{SO_REF} | evals |", "|---|---|---|---|---|---|"]
    verdict = []
    for pname in SO_PROBLEMS:
        data = {a: np.array([r[3] for r in rows if r[0] == pname and r[1] == a])
                for a in SO_ALGOS}
        evals = {a: int([r[4] for r in rows if r[0] == pname and r[1] == a][0])
                 for a in SO_ALGOS}
        for a, d in data.items():
            out.append(f"| {pname} | {a} | {_ms(d, '.3g')} | {np.median(d):.3g} | "
                       f"{_p(d, data[SO_REF])} | {evals[a]} |")
        best = min(data, key=lambda a: np.median(data[a]))
        lt, wo = np.median(data["L-TIWOA"]), np.median(data[SO_REF])
        verdict.append(f"* {pname}: best median {best}; L-TIWOA median {lt:.3g} vs plain "
                       f"WOA {wo:.3g}: {_vs(data['L-TIWOA'], data[SO_REF], np.median)}.")
    return out, verdict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2, choices=(1, 2))
    ap.add_argument("--mo-evals", type=int, default=10000)
    ap.add_argument("--so-evals", type=int, default=5000)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "optimisers.md")
    args = ap.parse_args()
    seeds = list(range(1, args.seeds + 1))
    mo_jobs = [(p, a, s, args.mo_evals) for p in MO_PROBLEMS for a in MO_ALGOS for s in seeds]
    so_jobs = [(p, a, s, args.so_evals) for p in SO_PROBLEMS for a in SO_ALGOS for s in seeds]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        mo_runs = list(pool.map(run_mo, mo_jobs, chunksize=4))
        so_rows = list(pool.map(run_so, so_jobs, chunksize=4))
    wall = time.perf_counter() - t0

    mo_out, mo_verdict = mo_tables(*mo_metrics(mo_runs))
    so_out, so_verdict = so_tables(so_rows)
    cmd = "python benchmarks/optimiser_comparison.py " + " ".join(sys.argv[1:])
    text = "\n".join([
        "# Optimisers: IMOCOA and L-TIWOA against pymoo's NSGA-II, DE and GA",
        "",
        "Generated by `benchmarks/optimiser_comparison.py` — do not edit by hand; rerun:",
        "",
        f"    {cmd.strip()}",
        "",
        "## Settings",
        "",
        f"* seeds {seeds[0]}–{seeds[-1]} (`minimize(..., seed=s)`), every algorithm gets "
        "exactly the same number of evaluations (`('n_evals', N)`; hydronet's algorithms "
        "cap their last batch to the budget).",
        f"* multi-objective: population {MO_POP} for all, {args.mo_evals} evaluations; "
        "ZDT1–3 with 30 variables, DTLZ2 with 12 variables and 3 objectives; NSGA-II with "
        "pymoo's defaults (SBX, polynomial mutation). HV reference point 1.1 in every "
        "objective (no normalisation); IGD+ against 1000 front points (ZDT) or 861 "
        "Das–Dennis points on the unit sphere (DTLZ2). The valve-like problem "
        "(`hydronet.optimise.analytic.valve_like`: the paper's 4 variables in its Table 3 "
        "box, 3 objectives shaped like response time, peak flow and stable-flow deviation; "
        "a smooth stand-in, not the valve model) has no known front: it is scored in "
        "objectives normalised to the front pooled from all its runs (HV reference 1.1, "
        "IGD+ against the pooled front).",
        f"* single-objective: population {SO_POP}, {args.so_evals} evaluations, 10 "
        "(or 150) variables in [-5.12, 5.12]; shift drawn once with seed 2024 "
        "(`benchmark_problems.default_shift`); DE and GA with pymoo's defaults.",
        "* p: two-sided Mann–Whitney U test over the seeds against the named reference "
        "(small p = the difference is unlikely to be seed noise).",
        f"* machine: {platform.machine()}, Python {platform.python_version()}, pymoo "
        f"{pymoo.__version__}, {args.workers} worker process(es); total wall time "
        f"{wall:.0f} s. s/run is the wall time of one run (mostly algorithm overhead: "
        "the test functions are cheap).",
        "",
        "The control problem `ZDT1, optimum inside` has the same front as ZDT1 but its "
        "optimal set at x_i = 0.35 instead of on the lower bound x_i = 0. On ZDT1–3 any "
        "algorithm that clips overshooting moves to the bounds (WOA and COA do, as "
        "published) lands exactly on the optimal set; the control shows how much of a "
        "ZDT result is that effect. Likewise the shifted single-objective functions show "
        "what is left of a result at x = 0 when the optimum is elsewhere; the two 'origin-"
        "dependent' rows use the moves exactly as printed (C and w multiply positions), "
        "hydronet's default rows the translation-invariant form (see `ltiwoa.py`).",
        "",
        "## The algorithms as implemented (derivations in the module docstrings)",
        "",
        "* `hydronet.optimise.algorithms.ltiwoa`: WOA moves with C and the adaptive weight "
        "scaling the distance to the leader (the printed eq. 45/46/51 multiply positions, "
        "which makes the search depend on where zero is); A and C per variable; weight "
        "w = 0.4 + 0.5 sin(pi/2 (1 - t/T)) on the encircling and spiral moves; "
        "Logistic–Tent initial population (eq. 49 with its second branch corrected). "
        "MOLTIWOA: leaders from the first front by crowding tournament, NSGA-II survival.",
        "* `hydronet.optimise.algorithms.imocoa`: per generation a random half of the "
        "coatis gets an evaluated random 'ground iguana' (N/2 evaluations), exploration "
        "(N), exploitation with a neighbourhood shrinking as 1/g (N), and with "
        "probability 0.3 opposition-based learning (N): about 2.8 N evaluations per "
        "generation, each batch followed by non-dominated sorting + crowding survival; "
        "Tent-map initial population (alpha = 0.7); exploration weight "
        "1 + sin(pi/2 (1 - t/T)).",
        "* Both clip positions to the bounds, as WOA and COA do.",
        "",
        "## Multi-objective (mean ± std over the seeds)",
        *mo_out,
        "",
        "Per problem (computed from the table):",
        "",
        *mo_verdict,
        "",
        "## Single-objective: does L-TIWOA improve on WOA? (best f found; optimum f = 0)",
        "",
        *so_out,
        "",
        "Per problem (computed from the table):",
        "",
        *so_verdict,
        "",
    ])
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
