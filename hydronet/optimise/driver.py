"""The per-node study: DOE -> simulations -> surrogate -> optimiser -> verified front.

For every location, independently (their simulations share one dask batch per round):

1. the study's optimal Latin hypercube (:func:`hydronet.optimise.doe.latin_hypercube`,
   seeded) plus the card's own design (the "before" of the figures) are simulated in every
   scenario;
2. the surrogate is fitted to the designs whose scenarios all succeeded (objectives and
   constraint values as outputs) and scored by k-fold cross-validation;
3. the optimiser runs on the surrogate; from the non-dominated set of its final population
   up to ``front_points`` members (schemes A, B, C, the knee, then spread) are re-simulated;
4. the surrogate's error on them is the mean relative error |pred - sim| / |sim| per
   objective (|sim| floored by :func:`error_floor`); if the worst objective's is below
   ``tolerance`` the location has converged, otherwise the verified points join the
   training set and step 2 repeats, up to ``max_rounds`` rounds (the budget).

The design written to ``per_node.csv`` applies the study's ``choose`` scheme to the
*simulated* objectives of the last round's verified members that meet the constraints
(all verified members if none does; ``feasible`` says so).
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hydronet.optimise import pareto, problem
from hydronet.optimise.crossval import cross_validate
from hydronet.optimise.doe import latin_hypercube
from hydronet.optimise.executor import Executor
from hydronet.optimise.plugins import make_optimiser, make_surrogate
from hydronet.optimise.study import SCHEME_OBJECTIVE, Study, load_study
from hydronet.output_folders import check_output_folder, staged_files, writing

CV_FOLDS = 5


@dataclass
class _Location:
    """What the driver keeps per location."""

    link: str
    designs: list[dict] = field(default_factory=list)  # every design simulated so far
    labels: list[str] = field(default_factory=list)  # "doe", "baseline", "round<r>"
    front: pd.DataFrame | None = None  # the last verified front
    status: str = "running"
    rounds: int = 0
    front_error: float = float("nan")  # worst objective's mean relative error, last round


@dataclass
class StudyResult:
    """Tables written by :func:`run_study` (also in ``out``)."""

    pareto: pd.DataFrame
    per_node: pd.DataFrame
    surrogate_metrics: pd.DataFrame
    evaluations: pd.DataFrame
    failures: pd.DataFrame
    computed: int  # evaluations simulated by this run (the rest came from the store)
    reused: int


@dataclass
class LocationFigures:
    """What the figures of one study location show (``report.optimise_plots``)."""

    link: str  # the valve
    slug: str  # its id made safe for file names
    title: str  # "<study>: <link>"
    evaluations: pd.DataFrame  # its simulated designs
    front: pd.DataFrame  # its verified front
    objectives: list[str]
    variables: list[str]
    responses: dict = field(default_factory=dict)  # label -> (times [s], flow [t/h])
    setpoint_t_per_h: float | None = None
    t_step_s: float | None = None
    response_title: str = ""


def run_study(study: Study | str | Path, out: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = False,
              stop_after: int | None = None, figures: Callable | None = None) -> StudyResult:
    """Run (or resume) a study; write its outputs to ``out`` (see the module docstring).

    Every evaluation is stored as it finishes (``out/evaluations``); the tables and
    figures are written at the end, each whole. ``figures``: a callable given the list of
    :class:`LocationFigures` and the folder to draw them in (the CLI passes
    ``hydronet.report.optimise_plots.study_figures``; optimise/ does not import report/);
    None draws none. File-system faults raise :class:`~hydronet.errors.OutputError` naming
    the path and the cause."""
    study = study if isinstance(study, Study) else load_study(study)
    out = check_output_folder(out, resume=True)
    with writing(out):
        out.mkdir(parents=True, exist_ok=True)
    log = _logger(progress)
    net = problem.load_network(str(study.network), study.wave_speed)
    links = problem.resolve_locations(study, net)
    doe = latin_hypercube(study.bounds, study.samples, study.seed)
    names = [v.name for v in study.variables]
    locations = []
    for link in links:
        loc = _Location(link)
        loc.designs = [dict(zip(names, map(float, row), strict=True))
                       for row in doe[names].to_numpy()] + [_baseline(study, link)]
        loc.labels = ["doe"] * len(doe) + ["baseline"]
        locations.append(loc)
    log(f"study {study.name}: {len(links)} location(s), {len(doe)} DOE designs x "
        f"{len(study.scenarios)} scenario(s)")
    metrics: list[dict] = []
    counts = {"computed": set(), "seen": set()}
    with Executor(out / "evaluations", workers=workers, scheduler=scheduler,
                  retries=study.retries, progress=progress, stop_after=stop_after) as ex:
        records = _simulate(ex, study, locations, counts, "DOE")
        for rnd in range(1, study.max_rounds + 1):
            active = [loc for loc in locations if loc.status == "running"]
            if not active:
                break
            pending = {}
            for loc in active:
                front = _optimise(study, loc, records, rnd, metrics)
                if front is None:
                    loc.status = "failed: fewer than 3 designs simulated without failure"
                    continue
                loc.front, loc.rounds = front, rnd
                pending[loc.link] = len(loc.designs)
                loc.designs += front[names].to_dict("records")
                loc.labels += [f"round{rnd}"] * len(front)
            records = _simulate(ex, study, locations, counts, f"round {rnd}")
            for loc in active:
                if loc.link in pending:
                    _verify(study, loc, records, pending[loc.link], rnd, metrics)
                    log(f"  {loc.link} round {rnd}: {loc.status}")
        for loc in locations:
            if loc.status == "running":
                loc.status = "budget spent"
    counts = {"computed": len(counts["computed"]),
              "reused": len(counts["seen"] - counts["computed"])}
    with staged_files(out) as staging:  # the tables and figures replace theirs whole
        result = _outputs(study, locations, records, metrics, counts, staging)
        if figures is not None:
            figures(_figures(study, locations, records, result), staging)
    log(f"wrote {out}/ (pareto.csv, per_node.csv, surrogate_metrics.csv, figures); "
        f"{counts['computed']} evaluations simulated, {counts['reused']} reused")
    return result


def _logger(progress: bool):
    def log(message: str) -> None:
        if progress:
            print(message, file=sys.stderr)
    return log


def _baseline(study: Study, link: str) -> dict:
    """The card's own design at ``link`` in the variables' units."""
    params = problem.base_card(study, link).params
    return {v.name: float(params[v.key]) / v.factor for v in study.variables}


def _simulate(ex: Executor, study: Study, locations: list[_Location], counts: dict,
              desc: str) -> dict:
    specs = [problem.spec(study, loc.link, d, sc) for loc in locations for d in loc.designs
             for sc in study.scenarios]
    summary = ex.run(specs, desc=desc)
    counts["computed"].update(summary.computed)
    counts["seen"].update(summary.records)
    return summary.records


def _design_records(study: Study, loc: _Location, records: dict, design: dict) -> list[dict]:
    return [records[problem.spec(study, loc.link, design, sc)["key"]]
            for sc in study.scenarios]


def _values(study: Study, loc: _Location, records: dict, design: dict) -> dict | None:
    """Aggregated objectives/constraints of a design, None if a scenario failed."""
    recs = _design_records(study, loc, records, design)
    if any(r["status"] != "ok" for r in recs):
        return None
    return problem.aggregate(study, recs)


def _training(study: Study, loc: _Location, records: dict):
    outputs = study.objectives + study.constraints
    X, Y = [], []
    for d in loc.designs:
        v = _values(study, loc, records, d)
        if v is not None:
            X.append([d[n] for n in study.bounds])
            Y.append([v[o] for o in outputs])
    return np.array(X, float), np.array(Y, float)


def _optimise(study: Study, loc: _Location, records: dict, rnd: int,
              metrics: list) -> pd.DataFrame | None:
    """Fit, cross-validate, optimise on the surrogate; the front members to verify."""
    # deferred: heavy optional import (pymoo)
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    X, Y = _training(study, loc, records)
    if len(X) < 3:
        return None
    n_obj = len(study.objectives)
    metrics += _cross_validate(study, loc.link, rnd, X, Y)
    model = make_surrogate(study.surrogate, study.seed, str(study.path)).fit(X, Y)
    bounds = np.array(list(study.bounds.values()), float)

    class OnSurrogate(Problem):
        def __init__(self):
            super().__init__(n_var=len(bounds), n_obj=n_obj,
                             n_ieq_constr=Y.shape[1] - n_obj, xl=bounds[:, 0],
                             xu=bounds[:, 1])

        def _evaluate(self, x, out, *args, **kwargs):
            p = model.predict(x)
            out["F"] = p[:, :n_obj]
            if Y.shape[1] > n_obj:
                out["G"] = p[:, n_obj:]

    algorithm, generations = make_optimiser(study.optimiser, study.seed, str(study.path))
    res = minimize(OnSurrogate(), algorithm, ("n_gen", generations),
                   seed=study.seed + rnd, verbose=False)
    pop_x = np.asarray(res.pop.get("X"), float)
    span = bounds[:, 1] - bounds[:, 0]  # designs closer than 1e-6 of the box are one
    _, unique = np.unique(np.round((pop_x - bounds[:, 0]) / span, 6), axis=0,
                          return_index=True)
    pop_x = pop_x[np.sort(unique)]
    pred = model.predict(pop_x)
    rows = pareto.non_dominated(pred[:, :n_obj], pred[:, n_obj:] if Y.shape[1] > n_obj
                                else None)
    chosen = pareto.select(pred[rows, :n_obj], study.objectives, study.front_points)
    frame = pd.DataFrame(pop_x[rows[list(chosen)]], columns=list(study.bounds))
    frame.insert(0, "scheme", list(chosen.values()))
    for j, name in enumerate(study.objectives + study.constraints):
        frame[f"{name}_predicted"] = pred[rows[list(chosen)], j]
    return frame


def _cross_validate(study: Study, link: str, rnd: int, X, Y) -> list[dict]:
    """k-fold cross-validated MAE, MSE, RMSE, R² of every surrogate output
    (:func:`hydronet.optimise.crossval.cross_validate`)."""
    k = min(int(study.surrogate.get("cv_folds", CV_FOLDS)), len(X))
    outputs = study.objectives + study.constraints
    table = cross_validate(lambda seed: make_surrogate(study.surrogate, seed, str(study.path)),
                           X, Y, k=k, seed=study.seed, objectives=outputs)
    return [dict(location=link, round=rnd, output=row["objective"], n_train=len(X),
                 surrogate=study.surrogate["name"], cv_folds=k, cv_mae=row["MAE"],
                 cv_mse=row["MSE"], cv_rmse=row["RMSE"], cv_r2=row["R2"])
            for _, row in table.iterrows()]


def _verify(study: Study, loc: _Location, records: dict, first: int, rnd: int,
            metrics: list) -> None:
    front = loc.front
    sims = [_values(study, loc, records, d) for d in loc.designs[first:]]
    front["simulation_ok"] = [s is not None for s in sims]
    for name in study.objectives + study.constraints + ["settled"]:
        front[f"{name}_simulated" if name != "settled" else name] = [
            np.nan if s is None else s[name] for s in sims]
    front["feasible"] = [s is not None and all(s[c] <= 0.0 for c in study.constraints)
                         for s in sims]
    worst = 0.0
    ok = front["simulation_ok"].to_numpy(bool)
    for name in study.objectives + study.constraints:
        err = pareto.relative_error(front[f"{name}_predicted"], front[f"{name}_simulated"],
                                    error_floor(study, name))
        mean = float(np.mean(err[ok])) if ok.any() else np.inf
        if name in study.objectives:
            worst = max(worst, mean)
        row = next(m for m in metrics if m["location"] == loc.link and m["round"] == rnd
                   and m["output"] == name)
        row.update(front_points=int(ok.sum()), front_mean_rel_error=mean,
                   front_max_rel_error=float(np.max(err[ok])) if ok.any() else np.inf)
    if ok.all() and worst < study.tolerance:
        loc.status = f"converged (front error {100 * worst:.1f} % < " \
                     f"{100 * study.tolerance:.0f} %)"
    else:
        loc.status = "running"
    loc.front_error = worst


def error_floor(study: Study, name: str) -> float:
    """The smallest magnitude the surrogate's relative error on ``name`` is taken against:
    ten time steps of the coarsest transient for the response times (flow and outlet
    pressure), 1 % of the setpoint for flows, 1 % for the overshoot, 0.1 m for the outlet
    pressures, 1 m for the head margins."""
    if name in ("response_time_s", "outlet_response_time_s"):
        return 10.0 * max((s.dt_s or 0.0) for s in study.scenarios)
    if name.endswith("_t_per_h"):
        return 0.01 * study.setpoint_t_per_h
    return {"overshoot_percent": 1.0, "outlet_pressure_error_m": 0.1,
            "outlet_pressure_peak_m": 0.1}.get(name, 1.0)


def _chosen(study: Study, front: pd.DataFrame) -> tuple[pd.Series | None, bool]:
    ok = front[front["simulation_ok"]]
    feasible = ok[ok["feasible"]]
    pool = feasible if len(feasible) else ok
    if not len(pool):
        return None, False
    cols = [f"{o}_simulated" for o in study.objectives]
    if study.choose == "knee":
        row = pareto.knee(pool[cols].to_numpy(float))
    else:
        row = int(np.argmin(pool[f"{SCHEME_OBJECTIVE[study.choose]}_simulated"].to_numpy()))
    return pool.iloc[row], bool(len(feasible))


def _outputs(study: Study, locations: list[_Location], records: dict, metrics: list,
             counts: dict, out: Path) -> StudyResult:
    names = list(study.bounds)
    fronts, nodes, evaluations, failures = [], [], [], []
    for loc in locations:
        for design, label in zip(loc.designs, loc.labels, strict=True):
            values = _values(study, loc, records, design)
            evaluations.append(dict(location=loc.link, source=label, **design,
                                    simulation_ok=values is not None, **(values or {})))
            for rec in _design_records(study, loc, records, design):
                if rec["status"] != "ok":
                    failures.append(dict(location=loc.link, **design,
                                         scenario=rec["spec"]["scenario"]["name"],
                                         attempts=rec["attempts"], error=rec["error"],
                                         key=rec["key"]))
        base = _values(study, loc, records, loc.designs[loc.labels.index("baseline")])
        node = dict(location=loc.link, status=loc.status, rounds=loc.rounds,
                    evaluations=len(loc.designs) * len(study.scenarios),
                    failed_designs=sum(_values(study, loc, records, d) is None
                                       for d in loc.designs))
        if loc.front is not None:
            front = loc.front.copy()
            front.insert(0, "location", loc.link)
            front.insert(2, "round", loc.rounds)
            fronts.append(front)
            chosen, feasible = _chosen(study, loc.front)
            node["scheme"] = study.choose
            if chosen is not None:
                node.update({n: chosen[n] for n in names})
                node.update({f"{o}_simulated": chosen[f"{o}_simulated"]
                             for o in study.objectives + study.constraints})
                node.update(settled=chosen["settled"], feasible=feasible)
        for o in study.objectives:
            node[f"{o}_baseline"] = np.nan if base is None else base[o]
        nodes.append(node)
    result = StudyResult(
        pareto=pd.concat(fronts, ignore_index=True) if fronts else pd.DataFrame(),
        per_node=pd.DataFrame(nodes), surrogate_metrics=pd.DataFrame(metrics),
        evaluations=pd.DataFrame(evaluations),
        failures=pd.DataFrame(failures, columns=["location", *names, "scenario", "attempts",
                                                 "error", "key"]),
        computed=counts["computed"], reused=counts["reused"])
    for name in ("pareto", "per_node", "surrogate_metrics", "evaluations", "failures"):
        getattr(result, name).to_csv(out / f"{name}.csv", index=False)
    settings = dict(study=str(study.path), name=study.name, seed=study.seed,
                    network=str(study.network), network_sha=study.network_sha,
                    card=study.card, surrogate=study.surrogate, optimiser=study.optimiser,
                    samples=study.samples, tolerance=study.tolerance,
                    max_rounds=study.max_rounds, computed=counts["computed"],
                    reused=counts["reused"])
    (out / "study.json").write_text(json.dumps(settings, indent=2, default=str))
    return result


def _figures(study: Study, locations: list[_Location], records: dict,
             result: StudyResult) -> list[LocationFigures]:
    """The data of each location's figures (drawn by the caller: the CLI hands them to
    ``report.optimise_plots.study_figures``)."""
    transient = next((sc for sc in study.scenarios if sc.kind == "transient"), None)
    shown = []
    for loc in locations:
        if loc.front is None:
            continue
        slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", loc.link).strip("_") or "link"
        data = LocationFigures(
            link=loc.link, slug=slug, title=f"{study.name}: {loc.link}",
            evaluations=result.evaluations[result.evaluations["location"] == loc.link],
            front=result.pareto[result.pareto["location"] == loc.link],
            objectives=list(study.objectives), variables=list(study.bounds))
        shown.append(data)
        node = result.per_node[result.per_node["location"] == loc.link].iloc[0]
        # the response figure is the valve's flow against the setpoint: not drawn for
        # a study without one (pressure objectives; the outlet pressure series is stored
        # in each record as series_outlet_pressure_m)
        if transient is None or study.setpoint_t_per_h is None or not all(
                n in node and pd.notna(node[n]) for n in study.bounds):
            continue
        for label, design in (("before (card design)",
                               loc.designs[loc.labels.index("baseline")]),
                              (f"after (scheme {study.choose})",
                               {n: float(node[n]) for n in study.bounds})):
            rec = records.get(problem.spec(study, loc.link, design, transient)["key"])
            if rec is not None and rec["status"] == "ok":
                data.responses[label] = (rec["result"]["series_t_s"],
                                         rec["result"]["series_flow_t_per_h"])
        data.setpoint_t_per_h = study.setpoint_t_per_h
        data.t_step_s = transient.t_step_s
        data.response_title = f"{study.name}: {loc.link}, scenario {transient.name}"
    return shown
