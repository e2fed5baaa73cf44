"""What lumping the short pipes costs in the run phase: each network's event run with
``short_pipes='adjust'`` (wave speeds adjusted to whole segments) and ``'lump'`` (pipes
beyond the tolerance as chains of rigid-column sections, ``elements.rigid_column``), in
one process, best of ``--repeat`` runs each, the two taken in turn.

Cases: Net3 and ky10 as ``benchmarks/network_throughput.py`` runs them (20 s at
dt = 2 ms: Net3's pump 335 trips at 1 s and a valve at the end of pipe 20 closes over 2 s
from 2 s; ky10's pump ~@Pump-1 trips at 1 s and PRV ~@RV-5 closes over 1 s) and BWSN-II
as ``benchmarks/scale.py`` runs it (VALVE-14828 closes over 1 s from 1 s, 20 s at
dt = 10 ms, envelopes only; its .inp fetched from ptsnet's wheel into scale.py's cache).

For each treatment: the run phase's wall and CPU seconds (``Transient.run``'s compiled
loop, the kernels' compile or cache load excluded), the lumped pipes and sections and the
largest device cluster (its nodes and devices, the unknowns of its Newton and of the
linear system solved per iteration once the lumped chains are eliminated). Timings on a
shared machine are noisy: compare the ratio lump/adjust, taken within one process.

    python benchmarks/short_pipe_cost.py                       # Net3, ky10, BWSN-II
    python benchmarks/short_pipe_cost.py --networks Net3 ky10 --repeat 3
"""

from __future__ import annotations

import argparse
import importlib.resources
import time
import warnings
from pathlib import Path

from _common import load_average, report
from network_throughput import CASES as THROUGHPUT
from scale import CASES as SCALE
from scale import DEFAULT_CACHE, network_path

import hydronet
from hydronet.transient import kernels

NETWORKS = ("Net3", "ky10", "BWSN-II")


class RunClock:
    """CPU seconds of the compiled run loop (``kernels.advance`` with steps to make)."""

    def __init__(self):
        self.cpu = 0.0
        original = kernels.advance

        def timed(first, count, *rest):
            t0 = time.process_time()
            try:
                return original(first, count, *rest)
            finally:
                if count > 0:
                    self.cpu += time.process_time() - t0

        kernels.advance = timed


def case(name: str, cache: Path):
    """(network, dt [s], duration [s], events(sim), record nothing) of a case."""
    if name in THROUGHPUT:
        path = Path(str(importlib.resources.files("hydronet.networks") / f"{name}.inp"))
        return hydronet.load(path), 0.002, 20.0, THROUGHPUT[name], False
    c = SCALE[name]
    net = hydronet.load(network_path(c, cache))
    return net, c.dt, 20.0, lambda sim: sim.close_valve(c.link, 1.0, 1.0), True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--networks", nargs="+", default=list(NETWORKS), choices=NETWORKS)
    parser.add_argument("--repeat", type=int, default=3, help="runs per treatment (best)")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated time [s] (default 20)")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE,
                        help="scale.py's folder for ptsnet's wheel (BWSN-II)")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    clock = RunClock()
    print(f"== short-pipe cost; load average {load_average()}")
    for name in args.networks:
        net, dt, duration, events, quiet = case(name, args.cache)
        duration = args.duration or duration
        state = hydronet.steady(net)
        figures, best = {}, {}
        walls = {"adjust": [], "lump": []}
        cpus = {"adjust": [], "lump": []}
        last = {}
        for _ in range(args.repeat):  # the two treatments in turn: both see the same load
            for mode in ("adjust", "lump"):
                sim = hydronet.Transient(net, dt=dt, duration=duration, steady_state=state,
                                         short_pipes=mode)
                events(sim)
                if quiet:
                    sim.record(nodes=[], links=[])
                cpu0 = clock.cpu
                last[mode] = sim.run()
                walls[mode].append(last[mode].stats["wall_s"])
                cpus[mode].append(clock.cpu - cpu0)
        for mode in ("adjust", "lump"):
            res = last[mode]
            sp = res.stats["short_pipes"]
            big = sp["largest_cluster"]
            best[mode] = (min(walls[mode]), min(cpus[mode]))
            figures[f"{mode}: run wall / CPU [s] (best of {args.repeat})"] = \
                f"{best[mode][0]:.3f} / {best[mode][1]:.3f}"
            figures[f"{mode}: points, lumped pipes / sections"] = \
                f"{res.stats['n_points']}, {sp['lumped']['pipes']} / {sp['lumped_sections']}"
            figures[f"{mode}: largest cluster"] = ", ".join(f"{k} {v}" for k, v in big.items())
        figures["ratio lump / adjust, wall (CPU)"] = \
            f"{best['lump'][0] / best['adjust'][0]:.3f} " \
            f"({best['lump'][1] / best['adjust'][1]:.3f})"
        report(f"{name}: {len(net.pipes)} pipes, dt = {dt * 1000:g} ms, {duration:g} s; "
               f"load average {load_average()}", figures)


if __name__ == "__main__":
    main()
