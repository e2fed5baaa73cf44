"""Cost of unsteady friction and cavity models: one 10 km pipe, dt = 1 ms (8,334 points),
10 s simulated after a sudden demand stop, for every friction and cavity model.

Prints solution points advanced per second in the run phase (compiled loop only) and each
model's cost relative to quasi-steady friction without cavities (whose interior kernel is
the vectorised one of benchmarks/interior_throughput.py).

    python benchmarks/unsteady_friction_cost.py
"""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

from _common import report
from interior_throughput import INP

import hydronet

CASES = [("quasi-steady", None), ("brunone", None), ("zielke", None), ("vardy-brown", None),
         ("quasi-steady", "dvcm"), ("quasi-steady", "dgcm"), ("brunone", "dvcm"),
         ("vardy-brown", "dgcm")]


def main() -> None:
    warnings.simplefilter("ignore")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "pipe10km.inp"
        path.write_text(INP)
        net = hydronet.load(path, wave_speed=1200.0)
        state = hydronet.steady(net)
        figures = {}
        base = None
        for friction, cavitation in CASES:
            def sim(duration, friction=friction, cavitation=cavitation):
                s = hydronet.Transient(net, dt=0.001, duration=duration, steady_state=state,
                                       friction=friction, cavitation=cavitation)
                s.demand_schedule("J1", [1.0, 1.0], [0.05, 0.0])
                s.record(nodes=["J1"], links=[])
                return s

            sim(1.5).run()  # compile / load the cache, warm up
            rate = sim(10.0).run().stats["point_steps_per_s"]
            base = base or rate
            label = f"{friction}{' + ' + cavitation if cavitation else ''}"
            figures[f"{label} [point-steps/s]"] = rate
            figures[f"{label} [x quasi-steady]"] = base / rate
    report("unsteady friction and cavity cost: one 10 km pipe, dt = 1 ms, 10 s", figures)


if __name__ == "__main__":
    main()
