"""Evaluations per second of the regulating-line study (examples/
optimise_regulating_line.toml) in-process and on local dask clusters of 1 and 2 workers.

An evaluation is one scenario of one design (four steady equilibria and one 2-s transient
at dt = 1 ms per design, as the study runs them). Each cluster is warmed first (one
evaluation per worker: imports, the network load and the compiled kernels' cache), then
``--designs`` Latin-hypercube designs x 5 scenarios are run into a fresh store and timed.
The machine's load average is printed too: on shared cores the 2-worker figure means
little when other work holds them.

    python benchmarks/study_throughput.py [--designs 6]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

from _common import report

from hydronet.optimise import problem
from hydronet.optimise.doe import latin_hypercube
from hydronet.optimise.executor import Executor
from hydronet.optimise.study import load_study

STUDY = Path(__file__).resolve().parents[1] / "examples" / "optimise_regulating_line.toml"


def specs_of(study, designs: int, seed: int) -> list[dict]:
    """Every (design, scenario) evaluation of ``designs`` LHS designs at V_PILOT."""
    doe = latin_hypercube(study.bounds, designs, seed)
    return [problem.spec(study, "V_PILOT", row.to_dict(), sc) for _, row in doe.iterrows()
            for sc in study.scenarios]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", type=int, default=6)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    study = load_study(STUDY)
    specs = specs_of(study, args.designs, seed=11)
    by_kind = {}
    for s in specs[: len(study.scenarios)]:
        problem.simulate(s)  # warm this process
    for s in specs:
        start = time.perf_counter()
        problem.simulate(s)
        by_kind.setdefault(s["scenario"]["kind"], []).append(time.perf_counter() - start)
    total = sum(map(sum, by_kind.values()))
    figures = {"evaluations": len(specs),
               "in-process evaluations/s": len(specs) / total,
               "steady evaluation [s]": sum(by_kind["steady"]) / len(by_kind["steady"]),
               "transient evaluation [s]": sum(by_kind["transient"]) /
               len(by_kind["transient"])}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp, \
                Executor(Path(tmp) / "store", workers=workers) as ex:
            ex.run(specs_of(study, 2, seed=99)[: 2 * workers])  # warm the workers
            start = time.perf_counter()
            summary = ex.run(specs)
            wall = time.perf_counter() - start
            assert len(summary.computed) == len(specs) and not summary.failed
        figures[f"{workers} worker(s): evaluations/s"] = len(specs) / wall
        figures[f"{workers} worker(s): wall [s]"] = wall
    figures["load average (1 min) at the end"] = os.getloadavg()[0]
    figures["cores"] = os.cpu_count()
    report(f"regulating-line study throughput ({args.designs} designs x "
           f"{len(study.scenarios)} scenarios)", figures)


if __name__ == "__main__":
    main()
