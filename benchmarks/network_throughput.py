"""Run-phase throughput on real networks with pumps and valves, 20 s at dt = 2 ms.

* Net3 (117 pipes, 2 pumps; EPA): pump 335 trips at 1 s and a valve at the end of pipe 20
  (0.14 m³/s) closes over 2 s from 2 s (Net3 has no EPANET valves; the valve is inserted at the
  pipe's end, a zero-length device like any valve).
* ky10 (1,043 pipes, 13 pumps, 5 PRVs; KYPIPE via wntr): pump ~@Pump-1 trips at 1 s and
  PRV ~@RV-5 closes over 1 s.

    python benchmarks/network_throughput.py
"""

from __future__ import annotations

import importlib.resources
import time
import warnings
from pathlib import Path

from _common import peak_rss_mb, report

import hydronet

CASES = {
    "Net3": lambda sim: sim.trip_pump("335", at=1.0).close_valve("20", 2.0, 2.0),
    "ky10": lambda sim: sim.trip_pump("~@Pump-1", at=1.0).close_valve("~@RV-5", 1.0, 1.0),
}


def main() -> None:
    warnings.simplefilter("ignore")
    for name, events in CASES.items():
        path = Path(str(importlib.resources.files("hydronet.networks") / f"{name}.inp"))
        t0 = time.perf_counter()
        net = hydronet.load(path)
        state = hydronet.steady(net)
        hydronet.Transient(net, dt=0.002, duration=0.01, steady_state=state).run()  # warm-up
        sim = hydronet.Transient(net, dt=0.002, duration=20.0, steady_state=state)
        events(sim)
        res = sim.run()
        whole = time.perf_counter() - t0
        s = res.stats
        report(f"{name}: {len(net.pipes)} pipes, {len(net.pumps)} pumps, "
               f"{len(net.valves)} valves; 20 s at dt = 2 ms, everything recorded", {
                   "points": s["n_points"], "steps": s["n_steps"],
                   "run wall [s]": s["wall_s"],
                   "point-steps per second": s["point_steps_per_s"],
                   "whole process incl. load, steady, warm-up [s]": whole,
                   "largest wave-speed adjustment": s["max_wave_speed_adjustment"],
                   "peak memory so far [MB]": peak_rss_mb(),
               })


if __name__ == "__main__":
    main()
