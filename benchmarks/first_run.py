"""Slow runs in fresh interpreters: the same run, process after process.

A fresh process that loads the kernels from the cache used to take 2.5-3 s instead of
0.6 s for its first 60 s run of one pipe about every other time: the acceptance tally's
counters came from calloc's untouched pages, on which masked vector loads and stores take
a microcode assist each time (``transient.state.watch`` now writes them). This prints, for
``--processes`` fresh interpreters, the first and the second run of
``interior_throughput.py``'s pipe (60 s at 1 ms, 8,334 points, steady: no point goes beyond
a limit, so no counter is ever written) and how many runs took over 1.5 times the fastest.

    python benchmarks/first_run.py --processes 6
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from _common import load_average, report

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=6)
    args = parser.parse_args()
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
