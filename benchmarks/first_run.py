"""Slow runs in fresh interpreters: the same run, process after process.

A fresh process that loads the kernels from the cache used to take 2.5-3 s instead of
0.6 s for its first 60 s run of one pipe about every other time: the acceptance tally's
counters came from calloc's untouched pages, on which masked vector loads and stores take
a microcode assist each time (``transient.state.watch`` now writes them). This prints, for
``--processes`` fresh interpreters, the first and the second run of
``interior_throughput.py``'s pipe (60 s at 1 ms, 8,334 points, steady: no point goes beyond
a limit, so no counter is ever written) and how many runs took over 1.5 times the fastest.

``--networks BWSN-II`` (or Net3, ky10, TNET3: ``scale.py``'s cases and their event, 20 s)
also times the first run of fresh interpreters (``--network-processes`` of each, in
turn) with the counters as ``state.watch`` allocates them and from ``np.zeros`` (the old
allocation). Only a process's first allocations are fresh pages: in one process the
two could not be told apart. ``--short-pipes adjust`` keeps the clusters' cost out.

    python benchmarks/first_run.py --processes 6
    python benchmarks/first_run.py --processes 0 --networks BWSN-II --short-pipes adjust
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from _common import load_average, report
from scale import CASES

CHILD = """
import json, sys, tempfile, warnings
from pathlib import Path
warnings.simplefilter("ignore")
sys.path.insert(0, {here!r})
import hydronet
from interior_throughput import INP
with tempfile.TemporaryDirectory() as tmp:
    path = Path(tmp) / "pipe10km.inp"
    path.write_text(INP)
    net = hydronet.load(path, wave_speed=1200.0)
    state = hydronet.steady(net)
    hydronet.Transient(net, dt=0.001, duration=0.5, steady_state=state).run()
    walls = []
    for _ in range(2):
        sim = hydronet.Transient(net, dt=0.001, duration=60.0, steady_state=state)
        walls.append(sim.run().stats["wall_s"])
print(json.dumps(walls))
"""


NETWORK_CHILD = """
import json, sys, warnings
warnings.simplefilter("ignore")
sys.path.insert(0, {here!r})
import numpy as np
import hydronet
from hydronet.transient import state as engine_state
from scale import CASES, DEFAULT_CACHE, network_path

watch = engine_state.watch


def zeros_watch(limit, heads, every, n_steps):  # state.watch as it was: np.zeros counters
    w = watch(limit, heads, every, n_steps)
    return w._replace(beyond=np.zeros(w.beyond.shape, np.int64),
                      step_max=np.zeros(w.step_max.shape, np.int64),
                      step_min=np.zeros(w.step_min.shape, np.int64))

if {zeros!r}:
    engine_state.watch = zeros_watch
case = CASES[{name!r}]
net = hydronet.load(network_path(case, DEFAULT_CACHE))
state = hydronet.steady(net)
hydronet.Transient(net, dt=case.dt, duration=2 * case.dt, steady_state=state).run()
sim = hydronet.Transient(net, dt=case.dt, duration=20.0, steady_state=state,
                         short_pipes={short_pipes!r})
sim.close_valve(case.link, 1.0, 1.0)
sim.record(nodes=[], links=[])
print(json.dumps(sim.run().stats["wall_s"]))
"""


def counters_in_turn(name: str, short_pipes: str, processes: int) -> None:
    """First run-phase wall [s] of ``name``'s event in fresh interpreters, with the
    counters written at allocation and from np.zeros (the old allocation), in turn."""
    here = str(Path(__file__).resolve().parent)
    walls: dict[str, list[float]] = {"written (np.full)": [], "from np.zeros": []}
    for _ in range(processes):
        for label in walls:
            code = NETWORK_CHILD.format(here=here, zeros=label == "from np.zeros",
                                        name=name, short_pipes=short_pipes)
            out = subprocess.run([sys.executable, "-c", code], capture_output=True,
                                 text=True, check=True).stdout
            walls[label].append(json.loads(out.strip().splitlines()[-1]))
    report(f"{name}: first run in a fresh interpreter, the acceptance counters written or "
           f"from np.zeros (20 s at {CASES[name].dt * 1000:g} ms, short pipes "
           f"{short_pipes})", {
               **{f"{label} [s]": " ".join(f"{w:.3f}" for w in values)
                  for label, values in walls.items()},
               "ratio of the medians, zeros / written": (
                   float(np.median(walls["from np.zeros"]))
                   / float(np.median(walls["written (np.full)"]))),
               "load average": load_average(),
           })


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=6)
    parser.add_argument("--networks", nargs="*", default=[], choices=sorted(CASES))
    parser.add_argument("--short-pipes", default="lump", choices=["lump", "adjust"])
    parser.add_argument("--network-processes", type=int, default=3)
    args = parser.parse_args()
    for name in args.networks:
        counters_in_turn(name, args.short_pipes, args.network_processes)
    if args.processes <= 0:
        return
    code = CHILD.format(here=str(Path(__file__).resolve().parent))
    firsts, seconds = [], []
    for _ in range(args.processes):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True).stdout
        first, second = json.loads(out.strip().splitlines()[-1])
        firsts.append(first)
        seconds.append(second)
    fastest = min(firsts + seconds)
    slow = sum(w > 1.5 * fastest for w in firsts + seconds)
    report("first long run against the second, fresh interpreters (one 10 km pipe, 60 s)", {
        "first runs [s]": " ".join(f"{w:.3f}" for w in firsts),
        "second runs [s]": " ".join(f"{w:.3f}" for w in seconds),
        "runs over 1.5x the fastest": f"{slow} of {2 * args.processes}",
        "load average": load_average(),
    })


if __name__ == "__main__":
    main()
