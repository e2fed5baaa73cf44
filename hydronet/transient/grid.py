"""The fixed MOC grid: time step, segments per pipe and the wave-speed adjustment.

With Courant number 1 every pipe gets N = max(1, round(L / (a dt))) segments and its wave
speed is adjusted to a' = L / (N dt) (Wylie & Streeter 1993, §3.5). Short pipes do not
force a tiny global dt. With ``lump=True`` (the transient's ``short_pipes='lump'``) a
pipe whose best N still adjusts its wave speed beyond the tolerance is not put on the grid
at all: it is *lumped*, N rigid-column sections between its end nodes with their
compliance at their nodes (``hydronet.elements.rigid_column``), solved with the device
clusters. With ``lump=False`` (the default) it keeps its N and the larger adjustment;
every adjustment is reported.

The automatic time step and the check of the pipes' data are the network's
(``hydronet.network.time_step``: the frequency view uses the same rule); they are
re-exported here under their old names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from hydronet.errors import InputError
from hydronet.network.time_step import (  # noqa: F401 - the automatic dt's names, re-exported
    AUTO_DT_MAX_POINTS,
    BOUND_SHARE,
    DEFAULT_TOLERANCE,
    EVENT_STEPS,
    MAX_MEAN_ADJUSTMENT,
    MAX_POINT_STEPS,
    MAX_POINTS,
    MAX_SHARE_BEYOND,
    MIN_SEGMENTS,
    RUN_STEPS,
    SIGNIFICANT_SHARE,
    DtChoice,
    TimeScale,
    auto_dt,
    candidate_steps,
    check_pipes,
    choose_dt,
    format_seconds,
    significant_pipes,
)

EXACT_ADJUSTMENT = 1e-6  # |a'/a - 1| up to which a pipe counts as on the grid exactly

COARSE_EVENT_STEPS = 5  # a given dt resolving an event in fewer steps is refused
COARSE_TOLERANCE = 0.15  # a given dt adjusting more than COARSE_SHARE of the length
COARSE_SHARE = 0.10  # beyond ±COARSE_TOLERANCE is refused


@dataclass
class Grid:
    """Time step and per-pipe discretisation.

    Attributes
    ----------
    dt : float                     time step [s]
    segments : Series[int]         N per pipe
    wave_speed : Series[float]     adjusted wave speed a' per pipe [m/s]
    adjustment : Series[float]     a'/a - 1 per pipe [-] (a lumped pipe's: what its best N
                                   would have needed; it keeps its own a)
    tolerance : float              |adjustment| beyond which a pipe is reported (lumped
                                   when ``lumped`` is given)
    lumped : Series[bool]          per pipe: True if it is a lumped rigid column, not on the
                                   grid (None: no pipe is)
    """

    dt: float
    segments: pd.Series
    wave_speed: pd.Series
    adjustment: pd.Series
    tolerance: float = DEFAULT_TOLERANCE
    lumped: pd.Series | None = None

    @property
    def lumped_pipes(self) -> pd.Index:
        """The lumped pipes' ids (empty without lumping)."""
        if self.lumped is None:
            return self.adjustment.index[:0]
        return self.lumped.index[self.lumped.to_numpy()]

    @property
    def _on_grid(self) -> pd.Series:
        """Adjustments of the pipes on the grid (all but the lumped ones)."""
        if self.lumped is None:
            return self.adjustment
        return self.adjustment[~self.lumped.to_numpy()]

    @property
    def n_points(self) -> int:
        """Solution points of the pipes on the grid together (N + 1 per pipe)."""
        if self.lumped is None:
            return int((self.segments + 1).sum())
        return int((self.segments + 1)[~self.lumped.to_numpy()].sum())

    @property
    def max_adjustment(self) -> float:
        """Largest |a'/a - 1| over the pipes on the grid."""
        adj = self._on_grid
        return float(adj.abs().max()) if len(adj) else 0.0

    def share_exceeding(self, length: pd.Series, tolerance: float | None = None) -> float:
        """Share of the total pipe length [-] on the grid whose wave speed is adjusted
        beyond ``tolerance`` (the grid's own when omitted)."""
        tol = self.tolerance if tolerance is None else tolerance
        adj = self._on_grid
        beyond = adj.index[adj.abs() > tol]
        return float(length[beyond].sum() / length.sum()) if length.sum() else 0.0

    def share_lumped(self, length: pd.Series) -> float:
        """Share of the total pipe length [-] that is lumped."""
        return float(length[self.lumped_pipes].sum() / length.sum()) if length.sum() else 0.0

    @property
    def exceeding(self) -> pd.Series:
        """Adjustments of the pipes on the grid beyond the tolerance, largest first."""
        adj = self._on_grid
        big = adj[adj.abs() > self.tolerance]
        return big.reindex(big.abs().sort_values(ascending=False).index)

    def treatments(self, length: pd.Series, closed=()) -> dict:
        """How many pipes and what length [m] each treatment covers: ``moc_exact`` (on the
        grid, |a'/a - 1| ≤ EXACT_ADJUSTMENT), ``moc_adjusted`` (on the grid, adjusted
        beyond that; within the tolerance when lumping, else possibly beyond it, see
        ``beyond_tolerance``), ``lumped`` (rigid columns) and ``closed`` (the pipes
        ``closed`` at t = 0, held shut, in none of the others)."""
        adj = self.adjustment.abs()
        lumped = np.zeros(len(adj), bool) if self.lumped is None else \
            self.lumped.reindex(adj.index).to_numpy()
        shut = adj.index.isin(list(closed))
        lumped = lumped & ~shut
        exact = (adj.to_numpy() <= EXACT_ADJUSTMENT) & ~lumped & ~shut
        adjusted = ~exact & ~lumped & ~shut
        beyond = adjusted & (adj.to_numpy() > self.tolerance)
        L = length.reindex(adj.index).to_numpy(dtype=float)
        return {name: dict(pipes=int(mask.sum()), length_m=float(L[mask].sum()))
                for name, mask in (("moc_exact", exact), ("moc_adjusted", adjusted),
                                   ("beyond_tolerance", beyond), ("lumped", lumped),
                                   ("closed", shut))}

    def report(self) -> str:
        """One paragraph on the grid, naming the pipes beyond the tolerance."""
        text = (f"dt = {self.dt * 1000:.4g} ms, {self.n_points} points; largest wave-speed "
                f"adjustment {self.max_adjustment * 100:.2f} %")
        lumped = self.lumped_pipes
        if len(lumped):
            adj = self.adjustment[lumped]
            adj = adj.reindex(adj.abs().sort_values(ascending=False).index)
            worst = ", ".join(f"{pid} ({v * 100:+.1f} %)" for pid, v in adj.head(5).items())
            text += (f"; {len(lumped)} pipes lumped as rigid columns, their best segment "
                     f"count adjusting the wave speed beyond ±{self.tolerance * 100:.0f} %: "
                     f"{worst}" + (" …" if len(lumped) > 5 else ""))
        ex = self.exceeding
        if len(ex):
            worst = ", ".join(f"{pid} ({v * 100:+.1f} %)" for pid, v in ex.head(5).items())
            text += (f"; {len(ex)} pipes beyond ±{self.tolerance * 100:.0f} %: {worst}"
                     + (" …" if len(ex) > 5 else ""))
        return text


def make_grid(length: pd.Series, wave_speed: pd.Series, dt: float | None = None,
              tolerance: float = DEFAULT_TOLERANCE, lump: bool = False) -> Grid:
    """Discretise pipes of given length [m] and wave speed [m/s] (Series by pipe id);
    ``dt`` None: :func:`auto_dt` of the network alone (no events, no run length).
    ``lump``: the pipes whose best N adjusts the wave speed beyond ``tolerance`` are
    lumped (``Grid.lumped``) instead of adjusted. InputError naming the pipe if a length or
    wave speed is not a positive finite number (no treatment can be chosen for it)."""
    check_pipes(length, wave_speed)
    try:
        tolerance = float(tolerance)
    except (TypeError, ValueError):
        raise InputError(f"wave_speed_tolerance must be a number, got {tolerance!r}") from None
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise InputError(f"wave_speed_tolerance must be a positive fraction (0.05 is ±5 %), "
                         f"got {tolerance!r}")
    if dt is None:
        dt = auto_dt(length, wave_speed, tolerance)
    dt = check_dt(dt)
    n = np.maximum(1, np.rint(length.to_numpy() / (wave_speed.to_numpy() * dt))).astype(int)
    adjusted = length.to_numpy() / (n * dt)
    adjustment = pd.Series(adjusted / wave_speed.to_numpy() - 1.0, index=length.index,
                           name="adjustment")
    lumped = pd.Series(adjustment.abs().to_numpy() > tolerance, index=length.index,
                       name="lumped") if lump else None
    return Grid(dt=dt, segments=pd.Series(n, index=length.index, name="segments"),
                wave_speed=pd.Series(adjusted, index=length.index, name="wave_speed"),
                adjustment=adjustment, tolerance=tolerance, lumped=lumped)


def check_dt(dt) -> float:
    """``dt`` as a float [s]; InputError unless it is a positive finite number."""
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise InputError(f"dt must be a number of seconds, got {dt!r}") from None
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
    return dt


def coarse_grid_problem(grid: Grid, length: pd.Series, wave_speed: pd.Series) -> str | None:
    """Why a given grid is too coarse to run (more than COARSE_SHARE of the length adjusted
    beyond ±COARSE_TOLERANCE, or lumped where its best N would be: a grid that coarse
    changes the physics of too much of the network either way), with the largest dt that
    avoids it; None if it is not."""
    raw = grid.adjustment.abs()
    share = float(length[raw.index[raw > COARSE_TOLERANCE]].sum() / length.sum()) \
        if length.sum() else 0.0
    if share <= COARSE_SHARE:
        return None
    L = length.to_numpy(dtype=float)
    travel = L / wave_speed.to_numpy(dtype=float)
    fine = grid.dt
    for dts in candidate_steps(travel, L, grid.dt, grid.dt / 1e4, 0.0):
        n = np.maximum(1.0, np.rint(travel[None, :] / dts[:, None]))
        adj = np.abs(travel[None, :] / (n * dts[:, None]) - 1.0)
        ok = (adj > COARSE_TOLERANCE) @ L / L.sum() <= COARSE_SHARE
        if ok.any():
            fine = float(dts[int(np.argmax(ok))])
            break
    worst = raw.idxmax()
    verb = "would adjust (lumped instead)" if len(grid.lumped_pipes) else "adjusts"
    return (f"dt = {format_seconds(grid.dt)} {verb} the wave speed of {share * 100:.0f} % of the "
            f"network's length by more than ±{COARSE_TOLERANCE * 100:.0f} % (largest "
            f"{raw[worst] * 100:.0f} %, in {worst!r}); "
            f"dt ≤ {format_seconds(fine)} avoids it")


def coarse_event_problems(dt: float, time_scales) -> list[str]:
    """The events a given ``dt`` [s] resolves in fewer than COARSE_EVENT_STEPS steps."""
    return [f"dt = {format_seconds(dt)} resolves {ts.what} ({format_seconds(ts.seconds)}) in "
            f"{ts.seconds / dt:.2g} steps; dt ≤ "
            f"{format_seconds(ts.seconds / COARSE_EVENT_STEPS)} gives "
            f"{COARSE_EVENT_STEPS}, the automatic dt {EVENT_STEPS}"
            for ts in time_scales
            if ts.seconds > 0.0 and math.isfinite(ts.seconds)
            and ts.seconds / dt < COARSE_EVENT_STEPS]


def given_reason(grid: Grid, length: pd.Series, wave_speed: pd.Series) -> str:
    """The dt_reason of a given time step: its wave-speed figures."""
    L = length.to_numpy(dtype=float)
    adj = grid.adjustment.reindex(length.index).abs().to_numpy()
    weights = np.where(significant_pipes(L / wave_speed.to_numpy(dtype=float), L), L, 0.0)
    mean = float(adj @ weights / weights.sum())
    return (f"dt = {format_seconds(grid.dt)} (given); mean wave-speed adjustment "
            f"{mean * 100:.3f} % over the pipes carrying "
            f"{(1 - SIGNIFICANT_SHARE) * 100:.0f} % of the length, "
            f"{grid.share_exceeding(length) * 100:.2f} % of the length beyond "
            f"±{grid.tolerance * 100:.0f} % (the automatic dt keeps ≤ "
            f"{MAX_MEAN_ADJUSTMENT * 100:.2g} % and ≤ {MAX_SHARE_BEYOND * 100:.0f} %)")


