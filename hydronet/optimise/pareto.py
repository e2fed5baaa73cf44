"""Pareto fronts: non-dominated filtering, the named schemes, the knee, surrogate error.

All objectives are minimised. Schemes (:data:`hydronet.optimise.study.SCHEME_OBJECTIVE`):
A the shortest response, B the smallest peak, C the stable flow closest to the setpoint;
the *knee* is the member closest (Euclidean) to the ideal point once every objective is
scaled to [0, 1] over the front — the balanced compromise.
"""

from __future__ import annotations

import numpy as np

from hydronet.optimise.study import SCHEME_OBJECTIVE


def non_dominated(F: np.ndarray, G: np.ndarray | None = None) -> np.ndarray:
    """Indices of the rows of ``F`` that no other row dominates. With constraint values
    ``G`` (<= 0 when met) only feasible rows compete; when no row is feasible the total
    violation joins the objectives, so the trade-off between meeting the constraints and
    the objectives is kept rather than a single least-violating row."""
    F = np.asarray(F, float)
    n = len(F)
    if n == 0:
        return np.zeros(0, int)
    violation = np.zeros(n) if G is None or np.size(G) == 0 else \
        np.clip(np.asarray(G, float).reshape(n, -1), 0.0, None).sum(axis=1)
    feasible = violation <= 0.0
    if not feasible.any():
        F, feasible = np.column_stack([F, violation]), np.ones(n, bool)
    keep = []
    others = F[feasible]
    for i in np.flatnonzero(feasible):
        dominated = np.any(np.all(others <= F[i], axis=1) & np.any(others < F[i], axis=1))
        if not dominated:
            keep.append(i)
    return np.array(keep, int)


def knee(F: np.ndarray) -> int:
    """Row of ``F`` closest to the ideal point in objectives scaled to [0, 1]."""
    F = np.asarray(F, float)
    low, span = F.min(axis=0), np.ptp(F, axis=0)
    scaled = (F - low) / np.where(span > 0, span, 1.0)
    return int(np.argmin(np.linalg.norm(scaled, axis=1)))


def select(F: np.ndarray, objectives: list[str], count: int) -> dict[int, str]:
    """Up to ``count`` rows of a front to verify: schemes A, B, C and the knee first
    (row -> label), then members spread over the front (farthest-point order in scaled
    objectives, label "")."""
    F = np.asarray(F, float)
    chosen: dict[int, str] = {}
    for label, name in SCHEME_OBJECTIVE.items():
        if name in objectives:
            row = int(np.argmin(F[:, objectives.index(name)]))
            chosen[row] = chosen.get(row, "") + ("," if row in chosen else "") + label
    k = knee(F)
    chosen[k] = chosen.get(k, "") + ("," if k in chosen else "") + "knee"
    low, span = F.min(axis=0), np.ptp(F, axis=0)
    scaled = (F - low) / np.where(span > 0, span, 1.0)
    while len(chosen) < min(count, len(F)):
        picked = np.array(list(chosen))
        gap = np.min(np.linalg.norm(scaled[:, None, :] - scaled[None, picked, :], axis=2),
                     axis=1)
        gap[picked] = -1.0
        if gap.max() <= 0.0:
            break
        chosen[int(np.argmax(gap))] = ""
    return dict(list(chosen.items())[:max(count, 1)]) if len(chosen) > count else chosen


def relative_error(predicted, simulated, floor: float = 0.0) -> np.ndarray:
    """|predicted - simulated| / max(|simulated|, floor) elementwise. ``floor`` (> 0) is
    the smallest magnitude an objective is judged against, so that an objective that is
    zero (a response time of a valve that never leaves its band) does not turn a tiny
    absolute error into an infinite relative one (0/0 counts as 0)."""
    p, s = np.asarray(predicted, float), np.asarray(simulated, float)
    scale = np.maximum(np.abs(s), floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.abs(p - s) / scale
    return np.where(p == s, 0.0, err)


def scheme_row(labels: list[str], scheme: str) -> int | None:
    """Index of the member labelled ``scheme`` (labels are comma-joined), or None."""
    for i, label in enumerate(labels):
        if scheme in label.split(","):
            return i
    return None
