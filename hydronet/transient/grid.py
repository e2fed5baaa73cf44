"""The fixed MOC grid: time step, segments per pipe and the wave-speed adjustment.

With Courant number 1 every pipe gets N = max(1, round(L / (a dt))) segments and its wave
speed is adjusted to a' = L / (N dt) (Wylie & Streeter 1993, §3.5). Short pipes do not
force a tiny global dt. With ``lump=True`` (the transient's ``short_pipes='lump'``) a
pipe whose best N still adjusts its wave speed beyond the tolerance is not put on the grid
at all: it is *lumped*, N rigid-column sections between its end nodes with their
compliance at their nodes (``hydronet.elements.rigid_column``), solved with the device
clusters. With ``lump=False`` (the default) it keeps its N and the larger adjustment;
every adjustment is reported.

The automatic time step (:func:`choose_dt`) is the largest dt that meets all of

* **events**: ``EVENT_STEPS`` steps across the shortest time scale of the run's events (a
  valve movement, a burst's opening, a schedule interval, a tripped pump's run-down time);
* **pipes**: ``MIN_SEGMENTS`` segments in the shortest *significant* pipe: the pipes are
  ranked by travel time L/a and the shortest ones that together carry no more than
  ``SIGNIFICANT_SHARE`` of the length (stubs, risers) are not significant;
* **run**: ``RUN_STEPS`` steps in the run;
* **wave speeds**: no more than ``MAX_SHARE_BEYOND`` of the total length adjusted beyond
  the tolerance (±5 %), and a mean |a'/a - 1| over the significant pipes (length-weighted)
  of at most ``MAX_MEAN_ADJUSTMENT``. An adjustment is a timing error of the waves (a pipe
  of N segments is off by up to half a step), and a network's envelope is a superposition
  of many reflections: on EPA's Net3 a 10 ms grid (0.5 % mean adjustment) moves envelope
  heads by 3 m against a grid twice as fine, a 2.5 ms grid (0.13 %) by 0.24 m;
* **budget**: at most ``MAX_POINTS`` solution points and ``MAX_POINT_STEPS`` points × steps
  (when the budget prevents the criteria above, the choice says so and names the figure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hydronet.errors import InputError

DEFAULT_TOLERANCE = 0.05  # |a'/a - 1| above which a pipe is reported (lumped, lumping)
EXACT_ADJUSTMENT = 1e-6  # |a'/a - 1| up to which a pipe counts as on the grid exactly
MAX_SHARE_BEYOND = 0.01  # automatic dt: share of the length allowed beyond the tolerance
MAX_MEAN_ADJUSTMENT = 0.001  # automatic dt: mean |a'/a - 1| over the significant pipes
SIGNIFICANT_SHARE = 0.01  # the shortest pipes carrying this share of the length are stubs
MIN_SEGMENTS = 10  # automatic dt: segments in the shortest significant pipe
EVENT_STEPS = 20  # automatic dt: steps across the shortest event time scale
RUN_STEPS = 20  # automatic dt: steps in the run
MAX_POINTS = 2_000_000  # automatic dt: solution points of all pipes together
MAX_POINT_STEPS = 5.0e10  # automatic dt: points × steps (a few minutes of one core)
AUTO_DT_MAX_POINTS = MAX_POINTS  # the name of earlier versions
BOUND_SHARE = 0.8  # a dt this close to the tightest limit is said to be set by that limit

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


@dataclass(frozen=True)
class TimeScale:
    """A time [s] a run must resolve, and what it is (``what`` names it in messages,
    e.g. "the closure of valve 'V1' over 2 s")."""

    what: str
    seconds: float


@dataclass
class DtChoice:
    """An automatic time step and why.

    Attributes
    ----------
    dt : float          the time step [s]
    criterion : str     what set it: 'event', 'pipes', 'run', 'wave speeds' or 'budget'
    reason : str        one sentence naming the criterion and the figures
    limits : dict       the upper bound [s] of each of 'event', 'pipes', 'run'
    mean_adjustment : float    mean |a'/a - 1| over the significant pipes at ``dt`` [-]
    share_beyond : float       share of the length beyond the tolerance at ``dt`` [-]
    accurate : bool     False when the budget kept dt above what the criteria need
    """

    dt: float
    criterion: str
    reason: str
    limits: dict = field(default_factory=dict)
    mean_adjustment: float = 0.0
    share_beyond: float = 0.0
    accurate: bool = True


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


def check_pipes(length: pd.Series, wave_speed: pd.Series,
                diameter: pd.Series | None = None) -> None:
    """InputError naming the first pipe whose length [m], wave speed [m/s] or diameter [m]
    is not a positive finite number: neither a grid nor a lumped column can be made of it."""
    for what, values in (("length", length), ("wave speed", wave_speed),
                         ("diameter", diameter)):
        if values is None:
            continue
        v = values.to_numpy(dtype=float)
        bad = ~(np.isfinite(v) & (v > 0.0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            unit = "m/s" if what == "wave speed" else "m"
            raise InputError(f"pipe {values.index[i]!r} has {what} {v[i]!r} {unit}; it must "
                             f"be a positive finite number (no grid segment or lumped column "
                             f"can be made of it)" + (f"; {int(bad.sum())} pipes have such "
                                                      f"a {what}" if bad.sum() > 1 else ""))


def check_dt(dt) -> float:
    """``dt`` as a float [s]; InputError unless it is a positive finite number."""
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise InputError(f"dt must be a number of seconds, got {dt!r}") from None
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
    return dt


def auto_dt(length: pd.Series, wave_speed: pd.Series, tolerance: float = DEFAULT_TOLERANCE,
            duration: float | None = None, time_scales: tuple[TimeScale, ...] = ()) -> float:
    """The time step [s] of :func:`choose_dt`."""
    return choose_dt(length, wave_speed, duration, time_scales, tolerance).dt


def choose_dt(length: pd.Series, wave_speed: pd.Series, duration: float | None = None,
              time_scales=(), tolerance: float = DEFAULT_TOLERANCE) -> DtChoice:
    """The automatic time step of a run of ``duration`` [s] (None: no run-length and no
    point-step limit) whose events have the given :class:`TimeScale` s; see the module
    docstring for the criteria. Candidates include the travel times L/(a N) of the
    longest pipes, so that for a single pipe the result divides it exactly."""
    if len(length) == 0:
        raise InputError("the network has no pipes; cannot choose a time step")
    L = length.to_numpy(dtype=float)
    travel = L / wave_speed.to_numpy(dtype=float)
    significant = _significant(travel, L)
    i_sig = int(np.flatnonzero(significant)[np.argmin(travel[significant])])
    limits, why = {}, {}
    limits["pipes"] = travel[i_sig] / MIN_SEGMENTS
    why["pipes"] = (f"{MIN_SEGMENTS} segments in the shortest significant pipe "
                    f"{length.index[i_sig]!r} ({L[i_sig]:.4g} m, travel time "
                    f"{_fmt(travel[i_sig])})")
    scales = [ts for ts in time_scales if ts.seconds > 0.0 and math.isfinite(ts.seconds)]
    if scales:
        shortest = min(scales, key=lambda ts: ts.seconds)
        limits["event"] = shortest.seconds / EVENT_STEPS
        why["event"] = f"{EVENT_STEPS} steps across {shortest.what}, {_fmt(shortest.seconds)}"
    if duration is not None:
        limits["run"] = float(duration) / RUN_STEPS
        why["run"] = f"{RUN_STEPS} steps in the {_fmt(float(duration))} run"
    bound = min(limits, key=limits.get)
    upper = limits[bound]
    floor = _budget_floor(travel, duration, upper)
    within = floor < upper  # else even the limits' dt is beyond the budget
    top, bottom = (upper, upper / 1000.0) if within else (1.3 * floor, floor)
    weights = np.where(significant, L, 0.0)
    best = None  # (badness, dt, mean, share) of the best candidate within budget
    for dts in _candidates(travel, L, top, bottom, floor):
        n = np.maximum(1.0, np.rint(travel[None, :] / dts[:, None]))
        adj = np.abs(travel[None, :] / (n * dts[:, None]) - 1.0)
        share = (adj > tolerance) @ L / L.sum()
        mean = adj @ weights / weights.sum()
        ok = (share <= MAX_SHARE_BEYOND) & (mean <= MAX_MEAN_ADJUSTMENT)
        if within and ok.any():
            k = int(np.argmax(ok))
            dt = float(dts[k])
            criterion = bound if dt >= BOUND_SHARE * upper else "wave speeds"
            return _choice(dt, criterion, bound, limits, why, float(mean[k]),
                           float(share[k]), True)
        badness = np.maximum(share / MAX_SHARE_BEYOND, mean / MAX_MEAN_ADJUSTMENT)
        k = int(np.argmin(badness))
        if best is None or badness[k] < best[0]:
            best = (float(badness[k]), float(dts[k]), float(mean[k]), float(share[k]))
    _, dt, mean, share = best
    return _choice(dt, "budget", bound, limits, why, mean, share, False)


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
    for dts in _candidates(travel, L, grid.dt, grid.dt / 1e4, 0.0):
        n = np.maximum(1.0, np.rint(travel[None, :] / dts[:, None]))
        adj = np.abs(travel[None, :] / (n * dts[:, None]) - 1.0)
        ok = (adj > COARSE_TOLERANCE) @ L / L.sum() <= COARSE_SHARE
        if ok.any():
            fine = float(dts[int(np.argmax(ok))])
            break
    worst = raw.idxmax()
    verb = "would adjust (lumped instead)" if len(grid.lumped_pipes) else "adjusts"
    return (f"dt = {_fmt(grid.dt)} {verb} the wave speed of {share * 100:.0f} % of the "
            f"network's length by more than ±{COARSE_TOLERANCE * 100:.0f} % (largest "
            f"{raw[worst] * 100:.0f} %, in {worst!r}); "
            f"dt ≤ {_fmt(fine)} avoids it")


def coarse_event_problems(dt: float, time_scales) -> list[str]:
    """The events a given ``dt`` [s] resolves in fewer than COARSE_EVENT_STEPS steps."""
    return [f"dt = {_fmt(dt)} resolves {ts.what} ({_fmt(ts.seconds)}) in "
            f"{ts.seconds / dt:.2g} steps; dt ≤ {_fmt(ts.seconds / COARSE_EVENT_STEPS)} gives "
            f"{COARSE_EVENT_STEPS}, the automatic dt {EVENT_STEPS}"
            for ts in time_scales
            if ts.seconds > 0.0 and math.isfinite(ts.seconds)
            and ts.seconds / dt < COARSE_EVENT_STEPS]


def given_reason(grid: Grid, length: pd.Series, wave_speed: pd.Series) -> str:
    """The dt_reason of a given time step: its wave-speed figures."""
    L = length.to_numpy(dtype=float)
    adj = grid.adjustment.reindex(length.index).abs().to_numpy()
    weights = np.where(_significant(L / wave_speed.to_numpy(dtype=float), L), L, 0.0)
    mean = float(adj @ weights / weights.sum())
    return (f"dt = {_fmt(grid.dt)} (given); mean wave-speed adjustment {mean * 100:.3f} % "
            f"over the pipes carrying {(1 - SIGNIFICANT_SHARE) * 100:.0f} % of the length, "
            f"{grid.share_exceeding(length) * 100:.2f} % of the length beyond "
            f"±{grid.tolerance * 100:.0f} % (the automatic dt keeps ≤ "
            f"{MAX_MEAN_ADJUSTMENT * 100:.2g} % and ≤ {MAX_SHARE_BEYOND * 100:.0f} %)")


# ---------------------------------------------------------------- helpers
def _significant(travel: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Mask of the significant pipes: all but the shortest (by travel time) that together
    carry no more than SIGNIFICANT_SHARE of the length."""
    order = np.argsort(travel, kind="stable")
    carried = np.cumsum(length[order]) / length.sum()
    mask = np.ones(len(travel), bool)
    mask[order[carried <= SIGNIFICANT_SHARE]] = False
    return mask


def _points(travel: np.ndarray, dt: float) -> float:
    return float((np.maximum(1.0, np.rint(travel / dt)) + 1.0).sum())


def _over_budget(travel: np.ndarray, duration: float | None, dt: float) -> bool:
    points = _points(travel, dt)
    return points > MAX_POINTS or (duration is not None
                                   and points * math.ceil(duration / dt) > MAX_POINT_STEPS)


def _budget_floor(travel: np.ndarray, duration: float | None, upper: float) -> float:
    """The smallest dt [s] within the point and point-step budget (0 if ``upper``/1000
    already is)."""
    lo = upper / 1000.0
    if not _over_budget(travel, duration, lo):
        return 0.0
    hi = max(upper, lo)
    while _over_budget(travel, duration, hi):
        hi *= 2.0
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if _over_budget(travel, duration, mid) else (lo, mid)
    return hi


def _candidates(travel: np.ndarray, length: np.ndarray, upper: float, lower: float,
                floor: float, chunk: int = 256):
    """Candidate time steps in [max(lower, floor), upper], largest first, in chunks: a
    geometric grid (200 per decade) and the exact divisors L/(a N) of the 20 longest
    pipes."""
    lower = max(lower, floor)
    decades = max(math.log10(upper / lower), 0.0)
    pool = [upper * 10.0 ** (-np.arange(int(200 * decades) + 2) / 200.0)]  # from upper down
    for t in travel[np.argsort(length)[::-1][:20]]:
        first = max(1, math.ceil(t / upper * (1.0 - 1e-12)))
        last = min(math.floor(t / lower), first + 400)
        if last >= first:
            pool.append(t / np.arange(first, last + 1))
    dts = np.unique(np.concatenate(pool))
    dts = dts[(dts <= upper * (1.0 + 1e-12)) & (dts >= lower * (1.0 - 1e-12))][::-1]
    for k in range(0, len(dts), chunk):
        yield dts[k:k + chunk]


def _choice(dt: float, criterion: str, bound: str, limits: dict, why: dict, mean: float,
            share: float, accurate: bool) -> DtChoice:
    fidelity = (f"mean wave-speed adjustment {mean * 100:.3f} % over the pipes carrying "
                f"{(1 - SIGNIFICANT_SHARE) * 100:.0f} % of the length (criterion ≤ "
                f"{MAX_MEAN_ADJUSTMENT * 100:.2g} %), {share * 100:.2f} % of the length beyond "
                f"±{DEFAULT_TOLERANCE * 100:.0f} % (≤ {MAX_SHARE_BEYOND * 100:.0f} %)")
    if criterion == bound:
        head = f"set by {why[bound]}"
    elif criterion == "wave speeds":
        head = (f"set by wave-speed fidelity: the largest step within {_fmt(limits[bound])} "
                f"({why[bound]}) that meets both wave-speed criteria")
    else:
        unmet = [why[k] for k, v in limits.items() if dt > v * (1.0 + 1e-9)]
        if mean > MAX_MEAN_ADJUSTMENT or share > MAX_SHARE_BEYOND:
            unmet.append("the wave-speed criteria")
        head = (f"set by the budget ({MAX_POINTS:,} points, {MAX_POINT_STEPS:.0e} point-steps "
                f"for the run), which leaves NOT met: {'; '.join(unmet)}. The envelope may "
                f"be off by metres; give a smaller dt to force a finer grid")
    others = "; ".join(f"{why[k]} allows {_fmt(v)}" for k, v in limits.items() if k != bound)
    reason = f"dt = {_fmt(dt)} (automatic), {head}; {fidelity}"
    if others:
        reason += f"; other limits: {others}"
    return DtChoice(dt=dt, criterion=criterion, reason=reason, limits=dict(limits),
                    mean_adjustment=mean, share_beyond=share, accurate=accurate)


def _fmt(seconds: float) -> str:
    """A time in s or ms with 4 significant figures."""
    if seconds < 1.0:
        return f"{seconds * 1000:.4g} ms"
    return f"{seconds:.4g} s"
