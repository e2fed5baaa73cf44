"""The automatic time step of a network's transient grid, and the check of its pipes.

The time step is the network's (its pipes' lengths and wave speeds, the run's events and
length): the transient's grid (``transient.grid``) is built on it, and the frequency view
searches the frequencies that grid carries (``frequency.stability.grid_nyquist``). With
Courant number 1 every pipe gets N = max(1, round(L / (a dt))) segments and its wave speed
is adjusted to a' = L / (N dt) (Wylie & Streeter 1993, §3.5).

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
    significant = significant_pipes(travel, L)
    i_sig = int(np.flatnonzero(significant)[np.argmin(travel[significant])])
    limits, why = {}, {}
    limits["pipes"] = travel[i_sig] / MIN_SEGMENTS
    why["pipes"] = (f"{MIN_SEGMENTS} segments in the shortest significant pipe "
                    f"{length.index[i_sig]!r} ({L[i_sig]:.4g} m, travel time "
                    f"{format_seconds(travel[i_sig])})")
    scales = [ts for ts in time_scales if ts.seconds > 0.0 and math.isfinite(ts.seconds)]
    if scales:
        shortest = min(scales, key=lambda ts: ts.seconds)
        limits["event"] = shortest.seconds / EVENT_STEPS
        why["event"] = (f"{EVENT_STEPS} steps across {shortest.what}, "
                        f"{format_seconds(shortest.seconds)}")
    if duration is not None:
        limits["run"] = float(duration) / RUN_STEPS
        why["run"] = f"{RUN_STEPS} steps in the {format_seconds(float(duration))} run"
    bound = min(limits, key=limits.get)
    upper = limits[bound]
    floor = _budget_floor(travel, duration, upper)
    within = floor < upper  # else even the limits' dt is beyond the budget
    top, bottom = (upper, upper / 1000.0) if within else (1.3 * floor, floor)
    weights = np.where(significant, L, 0.0)
    best = None  # (badness, dt, mean, share) of the best candidate within budget
    for dts in candidate_steps(travel, L, top, bottom, floor):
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



# ---------------------------------------------------------------- helpers
def significant_pipes(travel: np.ndarray, length: np.ndarray) -> np.ndarray:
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


def candidate_steps(travel: np.ndarray, length: np.ndarray, upper: float, lower: float,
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
        head = (f"set by wave-speed fidelity: the largest step within "
                f"{format_seconds(limits[bound])} ({why[bound]}) that meets both wave-speed "
                f"criteria")
    else:
        unmet = [why[k] for k, v in limits.items() if dt > v * (1.0 + 1e-9)]
        if mean > MAX_MEAN_ADJUSTMENT or share > MAX_SHARE_BEYOND:
            unmet.append("the wave-speed criteria")
        head = (f"set by the budget ({MAX_POINTS:,} points, {MAX_POINT_STEPS:.0e} point-steps "
                f"for the run), which leaves NOT met: {'; '.join(unmet)}. The envelope may "
                f"be off by metres; give a smaller dt to force a finer grid")
    others = "; ".join(f"{why[k]} allows {format_seconds(v)}" for k, v in limits.items()
                       if k != bound)
    reason = f"dt = {format_seconds(dt)} (automatic), {head}; {fidelity}"
    if others:
        reason += f"; other limits: {others}"
    return DtChoice(dt=dt, criterion=criterion, reason=reason, limits=dict(limits),
                    mean_adjustment=mean, share_beyond=share, accurate=accurate)


def format_seconds(seconds: float) -> str:
    """A time in s or ms with 4 significant figures."""
    if seconds < 1.0:
        return f"{seconds * 1000:.4g} ms"
    return f"{seconds:.4g} s"
