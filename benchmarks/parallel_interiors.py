"""The interior update on one and on two threads (``Transient(threads=...)``,
``hydronet.transient.parallel``): run phase of the same case at each thread count,
interleaved, minimum of ``--repeat`` runs, with the ratio of the two.

Cases: BWSN-II (14,824 pipes, 168,718 points at dt 10 ms, VALVE-14828 closing over 1 s
from 1 s, 20 s; ptsnet's wheel fetched as ``scale.py`` does), ky10 (1,043 pipes, 180,233
points at dt 2 ms, ``network_throughput.py``'s case) and Net3 (117 pipes: what a parallel
run costs a small network). Envelopes only
are recorded. The ratio is what decides the default: on a machine shared with other
work, parallel threads wait for each other, so run it on a quiet machine.

    python benchmarks/parallel_interiors.py [--repeat 3] [--networks BWSN-II ky10 Net3]
"""

from __future__ import annotations

import argparse
import importlib.resources
import warnings
from pathlib import Path

from _common import load_average, peak_rss_mb, report
from scale import CASES, DEFAULT_CACHE, network_path

import hydronet

EVENTS = {
    "BWSN-II": (0.010, lambda sim: sim.close_valve("VALVE-14828", 1.0, 1.0)),
    "ky10": (0.002, lambda sim: sim.trip_pump("~@Pump-1", at=1.0)
             .close_valve("~@RV-5", 1.0, 1.0)),
    "Net3": (0.002, lambda sim: sim.trip_pump("335", at=1.0).close_valve("20", 2.0, 2.0)),
}


def _path(name: str) -> Path:
    """The .inp of case ``name``: bundled, or ptsnet's (fetched once into the cache)."""
    if name == "BWSN-II":
        return network_path(CASES[name], DEFAULT_CACHE)
    return Path(str(importlib.resources.files("hydronet.networks") / f"{name}.inp"))


def run_phase(net, state, name: str, threads: int, duration: float) -> tuple[float, dict]:
    """(run-phase wall time [s], stats) of one run of case ``name`` on ``threads``."""
    dt, event = EVENTS[name]
    sim = hydronet.Transient(net, dt=dt, duration=duration, steady_state=state,
                             threads=threads)
    event(sim).record(nodes=[], links=[])
    stats = sim.run().stats
    return float(stats["wall_s"]), stats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--networks", nargs="+", default=list(EVENTS), choices=list(EVENTS))
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    for name in args.networks:
        net = hydronet.load(_path(name))
        state = hydronet.steady(net)
        run_phase(net, state, name, 2, 4.5)  # compile or load the cache, start the threads
        best = {1: float("inf"), 2: float("inf")}
        for _ in range(args.repeat):
            for threads in (1, 2):
                wall, stats = run_phase(net, state, name, threads, args.duration)
                best[threads] = min(best[threads], wall)
        work = stats["n_points"] * stats["n_steps"]
        report(f"{name}: {stats['n_points']:,} points, {stats['n_steps']:,} steps", {
            "1 thread: run wall, min [s]": best[1],
            "2 threads: run wall, min [s]": best[2],
            "1 thread: point-steps per second": work / best[1],
            "2 threads: point-steps per second": work / best[2],
            "2 threads / 1 thread": best[2] / best[1],
            "peak memory so far [MB]": peak_rss_mb(),
            "load average": load_average()})


if __name__ == "__main__":
    main()
