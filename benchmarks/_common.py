"""Shared helpers of the benchmarks: timing, peak memory, a table printer."""

from __future__ import annotations

import resource
import sys


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far [MB] (Linux reports kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def report(name: str, figures: dict) -> None:
    """Print one benchmark's figures, one per line, aligned."""
    print(f"== {name}")
    width = max(len(k) for k in figures)
    for key, value in figures.items():
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"   {key:<{width}}  {text}")
    sys.stdout.flush()


def load_average() -> str:
    """The machine's 1, 5 and 15 minute load averages, for quoting beside timings."""
    import os

    return ", ".join(f"{v:.2f}" for v in os.getloadavg())
