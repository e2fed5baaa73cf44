"""Surrogate comparison: BP vs L-TIWOA-BP vs Gaussian process vs MLP (issue 5, item 4).

Does initialising the paper's 4-16-3 BP network with L-TIWOA (seed eq. 43-51) make it a
better surrogate than the same network trained plainly? For each seed, a 50-point
optimal Latin hypercube of the paper's Table 3 variables is evaluated with the analytic
valve-like function (hydronet.optimise.analytic.valve_like: response time, peak flow,
smoothed |stable-flow deviation|), clean and with added Gaussian "simulation noise"
(2 % of each objective's spread over the design), and every model is scored by 5-fold
cross-validation (MAE, MSE, RMSE, R² per objective, pooled out-of-fold predictions). A
paired Wilcoxon signed-rank test over the seeds compares L-TIWOA-BP with BP per objective.

"BP x5" (best training loss of 5 Xavier starts) is a control: is any benefit of L-TIWOA
more than what plain restarts would give for a similar effort? "... 50 it" stop the
L-BFGS training after 50 iterations: does the L-TIWOA start help when training is cut
short (the paper's "convergence speed" argument)? "box 0.5": the L-TIWOA search box of
every weight and bias is +-0.5 instead of the default +-1 (the paper gives none).

    python benchmarks/surrogate_comparison.py                 # 10 seeds, writes docs/surrogates.md
    python benchmarks/surrogate_comparison.py --seeds 3 --no-write
"""

from __future__ import annotations

import argparse
import functools
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import wilcoxon

from hydronet.optimise.analytic import VALVE_BOUNDS, VALVE_OBJECTIVES, valve_like
from hydronet.optimise.bpnet import BPNetwork, LTIWOABPNetwork
from hydronet.optimise.crossval import cross_validate
from hydronet.optimise.doe import latin_hypercube
from hydronet.optimise.surrogate import MLP, GaussianProcess, MeanPredictor

MODELS = {
    "mean": MeanPredictor,
    "BP": BPNetwork,
    "L-TIWOA-BP": LTIWOABPNetwork,
    "BP x5": functools.partial(BPNetwork, restarts=5),
    "BP 50 it": functools.partial(BPNetwork, max_iter=50),
    "L-TIWOA-BP 50 it": functools.partial(LTIWOABPNetwork, max_iter=50),
    "L-TIWOA-BP box 0.5": functools.partial(LTIWOABPNetwork, bound=0.5),
    "L-TIWOA-BP box 0.5 50 it": functools.partial(LTIWOABPNetwork, bound=0.5, max_iter=50),
    "GP": GaussianProcess,
    "MLP": MLP,
}
NOISE = 0.02      # simulation-noise standard deviation, as a fraction of each objective's spread
N_SAMPLES, K = 50, 5
ROOT = Path(__file__).resolve().parents[1]
# (a, b, what the pairing asks); the first is the paper's claim
COMPARISONS = [
    ("L-TIWOA-BP", "BP", "the paper's claim, both trained to convergence"),
    ("L-TIWOA-BP", "BP x5", "against plain restarts of similar effort"),
    ("L-TIWOA-BP 50 it", "BP 50 it", "training cut at 50 L-BFGS iterations"),
    ("L-TIWOA-BP box 0.5", "BP", "L-TIWOA search box +-0.5 instead of +-1"),
    ("L-TIWOA-BP box 0.5 50 it", "BP 50 it", "search box +-0.5, training cut at 50"),
]


def data(seed: int, noisy: bool) -> tuple[np.ndarray, np.ndarray]:
    """The seed's design and its objectives (optionally noisy, noise seeded too)."""
    X = latin_hypercube(VALVE_BOUNDS, n=N_SAMPLES, seed=seed).to_numpy()
    Y = valve_like(X)
    if noisy:
        rng = np.random.default_rng(10_000 + seed)
        Y = Y + NOISE * (Y.max(axis=0) - Y.min(axis=0)) * rng.standard_normal(Y.shape)
    return X, Y


def run(seeds: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per-seed metrics of every model and case; mean fit wall time per model."""
    rows, times = [], []
    for case in ("clean", "noisy"):
        for seed in range(seeds):
            X, Y = data(seed, case == "noisy")
            for name, factory in MODELS.items():
                start = time.perf_counter()
                table = cross_validate({name: factory}, X, Y, k=K, seed=seed,
                                       objectives=VALVE_OBJECTIVES)
                times.append((name, (time.perf_counter() - start) / K))
                rows.append(table.assign(case=case, seed=seed))
            print(f"  {case} seed {seed} done", file=sys.stderr, flush=True)
    fit_s = pd.DataFrame(times, columns=["model", "fit_s"]).groupby("model", sort=False).mean()
    return pd.concat(rows, ignore_index=True), fit_s


def start_diagnostics(seeds: int) -> pd.DataFrame:
    """Where each BP variant starts, on the clean 50-point data of every seed: training MSE
    (normalised units), RMS of the parameters, and the fraction of hidden activations
    with |tanh| > 0.9 (saturated: gradients shrunk tenfold or more) - means over seeds."""
    rows = []
    for seed in range(seeds):
        X, Y = data(seed, noisy=False)
        for factory in (BPNetwork, LTIWOABPNetwork):
            model = factory(seed=seed).fit(X, Y)
            w0 = model.starts[0]
            act, _ = model.shape.hidden(model.x_scaler.forward(X), w0[None])
            rows.append(dict(model=model.name, start_mse=model.initial_mse[0],
                             start_rms=float(np.sqrt(np.mean(w0 * w0))),
                             saturated=float(np.mean(np.abs(act) > 0.9)),
                             trained_mse=model.training_mse))
    return pd.DataFrame(rows).groupby("model", sort=False).mean()


def summary(per_seed: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard deviation over the seeds, per case, model and objective."""
    grouped = per_seed.groupby(["case", "model", "objective"], sort=False)
    mean = grouped[["MAE", "MSE", "RMSE", "R2"]].mean()
    std = grouped[["RMSE", "R2"]].std(ddof=1).add_suffix(" sd")
    return mean.join(std)


def paired(per_seed: pd.DataFrame, a: str, b: str) -> pd.DataFrame:
    """Per case and objective: how often a's RMSE < b's, median ratio, Wilcoxon p."""
    out = []
    for (case, objective), group in per_seed.groupby(["case", "objective"], sort=False):
        ra = group[group.model == a].set_index("seed")["RMSE"]
        rb = group[group.model == b].set_index("seed")["RMSE"].loc[ra.index]
        p = wilcoxon(ra, rb).pvalue if len(ra) >= 5 and np.any(ra != rb) else np.nan
        out.append(dict(case=case, objective=objective, wins=int((ra < rb).sum()),
                        seeds=len(ra), median_ratio=float(np.median(ra / rb)), p=float(p)))
    return pd.DataFrame(out)


def verdict(test: pd.DataFrame, a: str, b: str) -> tuple[str, str]:
    """(overall answer, one line per case and objective) of the paired test a vs b.

    Significance: two-sided Wilcoxon p < 0.05 per case/objective, uncorrected for the six
    pairs tested (with 10 seeds the smallest possible p is 0.002 = 0.05/25).
    """
    lines = []
    for row in test.itertuples():
        if row.p < 0.05:
            tag = f"{a if row.median_ratio < 1 else b} better (p = {row.p:.3g})"
        else:
            tag = f"no significant difference (p = {row.p:.3g})"
        lines.append(f"- {row.case}, {row.objective}: {a} has the lower RMSE on "
                     f"{row.wins}/{row.seeds} seeds, median RMSE ratio "
                     f"{row.median_ratio:.3f}; {tag}.")
    n = len(test)
    better = int(((test.p < 0.05) & (test.median_ratio < 1)).sum())
    worse = int(((test.p < 0.05) & (test.median_ratio > 1)).sum())
    if better == n:
        answer = f"Yes: {a} beats {b} on every objective in both cases."
    elif better and not worse:
        answer = (f"Partly: {a} is significantly better than {b} on {better} of {n} "
                  "case/objective pairs and not significantly different on the rest.")
    elif worse and not better:
        answer = (f"No: {b} is significantly better than {a} on {worse} of {n} "
                  f"case/objective pairs, and {a} better on none.")
    elif better or worse:
        answer = (f"Mixed: {a} is significantly better than {b} on {better} and worse on "
                  f"{worse} of {n} case/objective pairs.")
    else:
        answer = (f"No: {a} and {b} do not differ significantly on any of the {n} "
                  "case/objective pairs.")
    return answer, "\n".join(lines)


def markdown(table: pd.DataFrame, digits: int = 4) -> str:
    """A DataFrame as a GitHub markdown table (index included), numbers to ``digits``."""
    frame = table.reset_index()
    head = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "---|" * len(frame.columns)

    def cell(v):
        return f"{v:.{digits}g}" if isinstance(v, float) else str(v)

    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(False)]
    return "\n".join([head, rule, *body])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--no-write", action="store_true", help="do not write docs/")
    args = parser.parse_args()
    start = time.perf_counter()
    per_seed, fit_s = run(args.seeds)
    starts = start_diagnostics(args.seeds)
    wall = time.perf_counter() - start
    table = summary(per_seed)
    tests = [(a, b, what, paired(per_seed, a, b)) for a, b, what in COMPARISONS]
    pd.set_option("display.width", 160)
    pd.set_option("display.max_rows", 200)
    print(table.to_string(float_format=lambda v: f"{v:.4g}"))
    for a, b, what, test in tests:
        answer, lines = verdict(test, a, b)
        print(f"\n{a} vs {b} ({what}), paired over seeds:")
        print(test.to_string(index=False))
        print(answer + "\n" + lines)
    print("\nstarting points (clean data, all 50 samples, mean over seeds):")
    print(starts.to_string(float_format=lambda v: f"{v:.3g}"))
    print("\nmean wall time per fit [s]:")
    print(fit_s.to_string(float_format=lambda v: f"{v:.3f}"))
    print(f"\ntotal wall time {wall:.0f} s")
    if not args.no_write:
        write_docs(args.seeds, table, tests, starts, fit_s, wall)


def write_docs(seeds, table, tests, starts, fit_s, wall) -> None:
    main_answer, main_lines = verdict(tests[0][3], tests[0][0], tests[0][1])
    others = "\n".join(f"- {what} ({a} vs {b}): {verdict(test, a, b)[0]}"
                        for a, b, what, test in tests[1:])
    sections = []
    for a, b, what, test in tests:
        sections.append(f"### {a} vs {b}: {what}\n\n{verdict(test, a, b)[1]}\n\n"
                        f"{markdown(test.set_index(['case', 'objective']), 3)}\n")
    paired_text = "\n".join(sections)
    text = f"""# Surrogates: BP, L-TIWOA-BP, Gaussian process, MLP

Written by `python benchmarks/surrogate_comparison.py` (seeds 0-{seeds - 1}; total wall
time {wall:.0f} s on {platform.machine()}, Python {platform.python_version()}). Every
figure below comes from that run; rerun it to reproduce them.

## Does L-TIWOA initialisation beat plain BP training?

{main_answer}

{main_lines}

The other pairings (details below):

{others}

## Settings

- Problem: `hydronet.optimise.analytic.valve_like`, an analytic stand-in for the valve
  study (not the valve model): the paper's Table 3 variables K1 11.2-13.2 N/mm,
  D1 90-110 mm, m 2.4-4.0 kg, K2 2-6 N/mm; objectives response time [s] (2 % settling
  time of a second-order stem response), peak flow [t/h] (overshoot of 30 t/h) and
  stable-flow deviation [t/h] (a smoothed |linear combination|, the mildly non-linear
  one). Case "noisy" adds Gaussian noise of {NOISE:.0%} of each objective's spread over
  the design (the scatter a real transient simulation's extracted figures carry).
- Design: {N_SAMPLES}-point optimal Latin hypercube (`latin_hypercube`, scipy `random-cd`),
  one per seed.
- Scoring: {K}-fold cross-validation (folds seeded), metrics pooled over the
  out-of-fold predictions in the objective's unit; mean (and sd) over the seeds. The
  noisy case is scored against the noisy values, so its RMSE cannot fall below the
  noise (2 % of the spread).
- BP: 4-16-3 (131 parameters), tanh hidden layer, linear output, inputs and outputs
  min-max normalised to [-1, 1], Xavier-uniform start, full-batch L-BFGS on
  MSE + 1e-4 x sum of squared weights, at most 1000 iterations.
- L-TIWOA-BP: the same network and training, started from the best of 3000 L-TIWOA
  evaluations (population 30, 100 iterations, weights and biases in [-1, 1], training
  MSE as fitness; `hydronet.optimise.algorithms.ltiwoa.LTIWOA`).
- BP x5: plain BP keeping the lowest training loss of 5 Xavier starts (a control of
  similar effort).
- BP 50 it, L-TIWOA-BP 50 it: the same two models with the training stopped after 50
  L-BFGS iterations.
- L-TIWOA-BP box 0.5 (and its 50 it variant): the L-TIWOA search box is [-0.5, 0.5].
- GP: one scikit-learn GaussianProcessRegressor per objective, C x Matern 5/2 with one
  length scale per input + white noise, 3 optimiser restarts.
- MLP: scikit-learn MLPRegressor, one tanh hidden layer of 16, L-BFGS, alpha 1e-3.
- mean: predicts the training mean (the baseline).

## Metrics (mean over seeds; sd = standard deviation over seeds)

{markdown(table)}

## Paired comparisons over seeds

`wins` = seeds on which the first model has the lower RMSE; `median_ratio` = median of
RMSE(first) / RMSE(second); `p` = two-sided Wilcoxon signed-rank test over the seeds
(significant: p < 0.05, uncorrected for the six case/objective pairs; with 10 seeds the
smallest possible p is 0.002).

{paired_text}
## Where the two networks start

Training MSE (normalised units) at the start and after training, RMS of the 131
parameters at the start, and the fraction of hidden activations with |tanh| > 0.9 at
the start; clean data, all 50 samples, mean over seeds:

{markdown(starts, 3)}

(The default box, +-1. Saturated units learn slowly, which is one reading of the
50-iteration results; where the trained networks end up is what the cross-validated
tables measure.)

## Caveats

- The problem is an analytic stand-in, not the valve simulation: these figures say how
  the methods compare on a smooth 4 -> 3 map of the valve study's size and sampling,
  not how accurate a surrogate of the real valve is (that is measured in the study
  itself, `surrogate_metrics.csv`).
- "Plain BP" here is full-batch L-BFGS to convergence; the paper's BP training
  algorithm, its stopping rule and its L-TIWOA settings (population, iterations, search
  box) are not given, so its comparison may have used a weaker baseline.

## Fit time

Mean wall time of one fit (40 samples) [s]:

{markdown(fit_s, 3)}
"""
    path = ROOT / "docs" / "surrogates.md"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
