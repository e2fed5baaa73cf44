"""Design of experiments: an optimal Latin hypercube over named design variables.

    design = latin_hypercube({"K1_N_per_mm": (11.2, 13.2), "D1_mm": (90, 110),
                              "m_kg": (2.4, 4.0), "K2_N_per_mm": (2, 6)}, n=50, seed=1)

A Latin hypercube of ``n`` points puts exactly one point in each of the ``n`` equal bins
of every variable (McKay, Beckman & Conover 1979). Among the many such designs, the
"optimal" one here is the one scipy's ``qmc.LatinHypercube(optimization="random-cd")``
finds: random swaps of coordinates within a column (which keep the stratification) that
lower the centred L2-discrepancy (Hickernell 1998), i.e. spread the points more evenly in
the whole space and in its 2-D and 3-D projections. (The other scipy option, "lloyd",
moves points off their bins and would break the stratification, so it is not used.)

Variables keep the units of their bounds (the design is plain numbers); physics code
converts them to SI where it uses them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from hydronet.errors import InputError


def _check_bounds(bounds: Mapping) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Names, lower and upper bounds of the design variables, validated."""
    if not isinstance(bounds, Mapping) or not bounds:
        raise InputError("latin_hypercube: bounds must be a non-empty mapping "
                         "name -> (low, high)")
    names, low, high = [], [], []
    for name, pair in bounds.items():
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise InputError(f"latin_hypercube: bounds of {name!r} must be two numbers "
                             f"(low, high), got {pair!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
            raise InputError(f"latin_hypercube: bounds of {name!r} must be finite with "
                             f"low < high, got ({lo}, {hi})")
        names.append(str(name))
        low.append(lo)
        high.append(hi)
    return names, np.array(low), np.array(high)


def latin_hypercube(bounds: Mapping[str, tuple[float, float]], n: int = 50,
                    seed: int | None = 0, optimise: bool = True) -> pd.DataFrame:
    """An ``n``-point (optimal) Latin hypercube over ``bounds`` (name -> (low, high)).

    Parameters
    ----------
    bounds : mapping name -> (low, high), low < high, in the variable's own unit.
    n : number of samples (the source paper uses 50), at least 2.
    seed : integer seed; the same seed gives the same design.
    optimise : True (default) lowers the centred discrepancy by column permutations
        (scipy ``random-cd``); False gives a plain random Latin hypercube.

    Returns
    -------
    DataFrame, one row per sample (index ``0..n-1``, named ``sample``), one column per
    variable in the order of ``bounds``. ``attrs["centred_discrepancy"]`` holds the
    centred L2-discrepancy of the design in the unit cube (lower is more uniform).
    """
    # deferred: heavy optional import (scipy.stats)
    from scipy.stats import qmc

    names, low, high = _check_bounds(bounds)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise InputError(f"latin_hypercube: n must be an integer >= 2, got {n!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or seed < 0):
        raise InputError(f"latin_hypercube: seed must be a non-negative integer, got {seed!r}")
    engine = qmc.LatinHypercube(d=len(names), optimization="random-cd" if optimise else None,
                                rng=np.random.default_rng(seed))
    unit = engine.random(int(n))
    frame = pd.DataFrame(qmc.scale(unit, low, high), columns=names)
    frame.index.name = "sample"
    frame.attrs["centred_discrepancy"] = float(qmc.discrepancy(unit, method="CD"))
    frame.attrs["seed"] = seed
    frame.attrs["optimisation"] = "random-cd" if optimise else "none"
    return frame


def unit_cube(design: pd.DataFrame, bounds: Mapping[str, tuple[float, float]]) -> np.ndarray:
    """The design mapped back to [0, 1]^d with the same bounds (column order of bounds)."""
    names, low, high = _check_bounds(bounds)
    missing = [name for name in names if name not in design.columns]
    if missing:
        raise InputError(f"unit_cube: design has no column(s) {missing}")
    return (design[names].to_numpy(float) - low) / (high - low)
