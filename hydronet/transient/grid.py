"""The fixed MOC grid: time step, segments per pipe and the wave-speed adjustment.

With Courant number 1 every pipe gets N = max(1, round(L / (a dt))) segments and its wave
speed is adjusted to a' = L / (N dt) (Wylie & Streeter 1993, §3.5). A pipe shorter than
a·dt/2 keeps one segment and takes a larger adjustment instead of forcing a tiny global
dt; every adjustment is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from hydronet.errors import InputError

DEFAULT_TOLERANCE = 0.05  # |a'/a - 1| above which a pipe is reported
AUTO_DT_SHARE = 0.95  # automatic dt keeps this share of the pipe length within tolerance
AUTO_DT_MAX_POINTS = 2_000_000


@dataclass
class Grid:
    """Time step and per-pipe discretisation.

    Attributes
    ----------
    dt : float                     time step [s]
    segments : Series[int]         N per pipe
    wave_speed : Series[float]     adjusted wave speed a' per pipe [m/s]
    adjustment : Series[float]     a'/a - 1 per pipe [-]
    tolerance : float              reporting threshold of |adjustment|
    """

    dt: float
    segments: pd.Series
    wave_speed: pd.Series
    adjustment: pd.Series
    tolerance: float = DEFAULT_TOLERANCE

    @property
    def n_points(self) -> int:
        """Solution points of all pipes together (N + 1 per pipe)."""
        return int((self.segments + 1).sum())

    @property
    def max_adjustment(self) -> float:
        """Largest |a'/a - 1| over all pipes."""
        return float(self.adjustment.abs().max()) if len(self.adjustment) else 0.0

    def share_exceeding(self, length: pd.Series) -> float:
        """Share of the total pipe length [-] whose wave speed is adjusted beyond tolerance."""
        return float(length[self.exceeding.index].sum() / length.sum()) if length.sum() else 0.0

    @property
    def exceeding(self) -> pd.Series:
        """Adjustments of the pipes beyond the tolerance, largest first."""
        big = self.adjustment[self.adjustment.abs() > self.tolerance]
        return big.reindex(big.abs().sort_values(ascending=False).index)

    def report(self) -> str:
        """One paragraph on the grid, naming the pipes beyond the tolerance."""
        text = (f"dt = {self.dt * 1000:.4g} ms, {self.n_points} points; largest wave-speed "
                f"adjustment {self.max_adjustment * 100:.2f} %")
        ex = self.exceeding
        if len(ex):
            worst = ", ".join(f"{pid} ({v * 100:+.1f} %)" for pid, v in ex.head(5).items())
            text += (f"; {len(ex)} pipes beyond ±{self.tolerance * 100:.0f} %: {worst}"
                     + (" …" if len(ex) > 5 else ""))
        return text


def make_grid(length: pd.Series, wave_speed: pd.Series, dt: float | None = None,
              tolerance: float = DEFAULT_TOLERANCE) -> Grid:
    """Discretise pipes of given length [m] and wave speed [m/s] (Series by pipe id)."""
    if dt is None:
        dt = auto_dt(length, wave_speed, tolerance)
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise InputError(f"dt must be a number of seconds, got {dt!r}") from None
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
    n = np.maximum(1, np.rint(length.to_numpy() / (wave_speed.to_numpy() * dt))).astype(int)
    adjusted = length.to_numpy() / (n * dt)
    return Grid(dt=dt, segments=pd.Series(n, index=length.index, name="segments"),
                wave_speed=pd.Series(adjusted, index=length.index, name="wave_speed"),
                adjustment=pd.Series(adjusted / wave_speed.to_numpy() - 1.0,
                                     index=length.index, name="adjustment"),
                tolerance=tolerance)


def auto_dt(length: pd.Series, wave_speed: pd.Series,
            tolerance: float = DEFAULT_TOLERANCE) -> float:
    """The largest dt that keeps AUTO_DT_SHARE of the total pipe length within ``tolerance``
    of its wave speed, and the grid below AUTO_DT_MAX_POINTS points.

    Candidates are the travel times L/(a N) of the longer pipes, so that for a single pipe
    the result is exact.
    """
    if len(length) == 0:
        raise InputError("the network has no pipes; cannot choose a time step")
    L = length.to_numpy()
    a = wave_speed.to_numpy()
    travel = L / a
    total = L.sum()
    longest = np.sort(travel)[::-1][:20]
    candidates = np.unique(np.concatenate([longest[:, None] / np.arange(1, 401)[None, :]]))
    for dt in candidates[::-1]:
        n = np.maximum(1, np.rint(travel / dt))
        adj = np.abs(L / (n * dt) / a - 1.0)
        if L[adj <= tolerance].sum() >= AUTO_DT_SHARE * total and \
                (n + 1).sum() <= AUTO_DT_MAX_POINTS:
            return float(dt)
    return float(candidates[0])
