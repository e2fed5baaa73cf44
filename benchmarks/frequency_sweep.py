"""Frequency sweep on ky10 (1,043 pipes, 13 pumps, 13 tanks, 5 PRVs; KYPIPE via wntr):
1,000 frequencies of the driving-point impedance at one junction, then its resonances.
Target (issue 4): the 1,000-frequency sweep in ≤ 10 s on one core.

    python benchmarks/frequency_sweep.py
"""

from __future__ import annotations

import importlib.resources
import os
import time
import warnings
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: no threaded BLAS in SuperLU
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _common import peak_rss_mb, report  # noqa: E402

import hydronet  # noqa: E402
from hydronet.frequency.admittance import NetworkAdmittance  # noqa: E402

N_FREQ = 1000
FMAX = 5.0  # Hz


def main() -> None:
    warnings.simplefilter("ignore")
    path = Path(str(importlib.resources.files("hydronet.networks") / "ky10.inp"))
    t0 = time.perf_counter()
    net = hydronet.load(path)
    state = hydronet.steady(net)
    t_steady = time.perf_counter() - t0
    t1 = time.perf_counter()
    y = NetworkAdmittance(net, state)
    t_build = time.perf_counter() - t1
    node = net.nodes.index[net.nodes["type"] == "junction"][100]
    freqs = np.linspace(FMAX / N_FREQ, FMAX, N_FREQ)
    t2 = time.perf_counter()
    z = hydronet.impedance(y, node, freqs)
    t_sweep = time.perf_counter() - t2
    t3 = time.perf_counter()
    found = hydronet.resonances(y, node, FMAX, points=N_FREQ, sweep=z)
    t_res = time.perf_counter() - t3
    m = y.matrix(1.0)
    report(f"ky10 impedance sweep at node {node}", {
        "pipes": len(net.pipes),
        "unknown heads": y.size,
        "nonzeros of Y": m.nnz,
        "load + steady [s]": t_steady,
        "assemble Y pattern [s]": t_build,
        f"sweep of {N_FREQ} frequencies [s]": t_sweep,
        "frequencies per second": N_FREQ / t_sweep,
        "ms per frequency": 1000.0 * t_sweep / N_FREQ,
        f"resonances up to {FMAX} Hz": len(found),
        "refinement of all resonances [s]": t_res,
        "peak memory [MB]": peak_rss_mb(),
    })


if __name__ == "__main__":
    main()
