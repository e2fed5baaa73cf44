"""Cost of the installed-stability analysis of a pilot valve (hydronet.stability).

    python benchmarks/stability_cost.py

For the paper's regulating line (4 pipes) and for ky10's PRV ~@RV-5 made a pilot PRV
(1,043 pipes): the steady state with the valve's equilibrium, the linearisation and the
closed-loop pole search up to 40 Hz, in wall seconds, with the number of poles found.
"""

from __future__ import annotations

import importlib.resources
import time
import warnings
from pathlib import Path

from _common import peak_rss_mb, report

import hydronet
from hydronet.network.catalogue import assign


def bundled(name: str) -> Path:
    return Path(str(importlib.resources.files("hydronet.networks") / name))


def measure(name: str, net: hydronet.Network, valve: str) -> None:
    t0 = time.perf_counter()
    state = hydronet.steady(net)
    t1 = time.perf_counter()
    verdict = hydronet.stability(net, valve, steady_state=state, fmax=40.0)
    t2 = time.perf_counter()
    report(f"{name}: {len(net.pipes)} pipes, valve {valve}", {
        "steady state with the pilot equilibrium [s]": t1 - t0,
        "stability analysis up to 40 Hz [s]": t2 - t1,
        "closed-loop poles found": len(verdict.poles),
        "verdict": verdict.verdict,
        "peak memory so far [MB]": peak_rss_mb(),
    })


def main() -> None:
    warnings.simplefilter("ignore")
    measure("regulating line", hydronet.load(bundled("regulating_line.inp")), "V_PILOT")
    ky10 = hydronet.load(bundled("ky10.inp"))
    assign(ky10, "~@RV-5", "pilot-prv-dn50")
    measure("ky10", ky10, "~@RV-5")


if __name__ == "__main__":
    main()
