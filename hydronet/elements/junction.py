"""Junctions, tanks and orifice outflows (demands that follow pressure, leaks, bursts).

Every pipe end at a node gives the node the linear relation Q_in = C - H/B (C from the
pipe's characteristic); summed over the node's pipes, Q_in = Cn - S·H with S = Σ 1/B.
A node joined only by pipes then closes in one formula:

* junction with a fixed demand q_d and an orifice q_o = k·sqrt(H - z):
  Cn - S·H = q_d + k·sqrt(H - z), a quadratic in sqrt(H - z);
* tank of area A (backward Euler): A (H - H_old)/dt = Cn - S·H, its level kept within
  [H_lo, H_hi] (``tank_limited``): at its top the head is held at H_hi and the excess
  inflow overflows; at its bottom its outlet is shut, the level stays at H_lo and the node
  is a junction with no net outflow (its head may fall below the level); or, if the sidecar
  says so (``[tanks.<id>] admit_air = true``), it admits air (``tank_admitting``).

Junctions without pipes cut off by shut devices (a dead end behind a closed valve: a
pocket that stores nothing) have no equation for their head: the pocket drains at once to
zero pressure through its orifices, or keeps its head (``cut_off_head``); a fixed demand
there cannot be met (the cluster solve fails).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

DEMAND_MODELS = ("fixed", "orifice")  # a junction's demand: fixed, or q = q0 sqrt(p/p0)
PRESSURE_EPS = 1.0e-4  # m; below this the orifice law is linearised to keep Newton smooth
CUT_OFF_FLOW = 1.0e-6  # m³/s; a fixed flow this small at a junction cut off from every
#                        link is noise of the steady balance (EPANET leaves ~1e-8 m³/s in
#                        links that carry nothing), not a demand


@njit(cache=True)
def orifice(p, k):
    """Flow k·sqrt(p) [m³/s] of an orifice at pressure head p [m], and its dQ/dp.

    No flow for p ≤ 0 (an orifice to atmosphere does not draw air in)."""
    if k == 0.0 or p <= 0.0:
        return 0.0, 0.0
    if p < PRESSURE_EPS:
        r = k / math.sqrt(PRESSURE_EPS)
        return r * p, r
    s = math.sqrt(p)
    return k * s, 0.5 * k / s


@njit(cache=True)
def junction_head(cn, s, qd, ko, z):
    """Head [m] of a junction whose pipes give Q_in = cn - s·H [m³/s], with a fixed demand
    qd [m³/s] and an orifice outflow ko·sqrt(H - z) (ko in m³/s per √m, z elevation [m])."""
    c = cn - qd - s * z
    if ko == 0.0 or c <= 0.0:
        return z + c / s
    x = 2.0 * c / (ko + math.sqrt(ko * ko + 4.0 * s * c))  # stable root of s x² + ko x - c
    return z + x * x


@njit(cache=True)
def cut_off_head(h_old, ko, z):
    """Head [m] of a pocket (junctions that store nothing, cut off by shut devices) held
    at ``h_old`` [m], given one of its junctions (orifice ko, elevation z [m]): with an
    orifice (ko > 0) the pocket drains at once to that junction's zero pressure (no flow
    at p ≤ 0, none drawn back from the consumer); without one it keeps ``h_old``. Applied
    over the pocket's junctions in turn."""
    if ko > 0.0 and h_old > z:
        return z
    return h_old


@njit(cache=True)
def tank_head(h_old, cn, s, area, dt):
    """Head [m] of a tank of plan area ``area`` [m²] after a step dt [s] (backward Euler)."""
    ad = area / dt
    return (ad * h_old + cn) / (ad + s)


@njit(cache=True)
def tank_limited(h_old, cn, s, area, dt, h_lo, h_hi):
    """A tank's step within its levels: (head [m], limit, overflow [m³/s]).

    ``h_old`` the node's head at the step's start [m] (below ``h_lo`` while the tank sits
    at its bottom: its level is then ``h_lo``), ``cn``, ``s`` its pipes' Q_in = cn - s·H
    [m³/s, m²/s], ``area`` [m²], ``dt`` [s], ``h_lo``/``h_hi`` its lowest and highest
    level as heads [m]. Limit 0: the level moves (``tank_head``); 1: at its top, the head
    is ``h_hi`` and the inflow it cannot store leaves as overflow (>= 0); -1: at its
    bottom, the level reaches ``h_lo`` and its outlet shuts: the node's head is where the
    pipes' net inflow equals the storage change A (h_lo - level)/dt (0 once there). The
    volume balance holds to round-off: A Δlevel + overflow·dt = (cn - s·H)·dt."""
    level = max(h_old, h_lo)
    h = tank_head(level, cn, s, area, dt)
    if h > h_hi:
        return h_hi, 1, cn - s * h_hi - area * (h_hi - level) / dt
    if h < h_lo:
        return (cn + area * (level - h_lo) / dt) / s, -1, 0.0
    return h, 0, 0.0


@njit(cache=True)
def tank_admitting(h_old, air, cn, s, area, dt, h_lo, h_hi):
    """The step of a tank that admits air at its bottom: (head [m], limit, overflow
    [m³/s], air admitted at the step's end [m³]).

    The simplest consistent model: once the water surface reaches the outlet (level
    ``h_lo``, p = 0 gauge at the pipe's entrance) the outlet is an air valve with a free
    water surface: the node's head is held at ``h_lo`` and its pipes keep drawing water,
    replaced by air entering the pipe (a pocket at the entrance whose volume ``air`` [m³]
    is the time integral of the net outflow). When the net flow turns back into the tank
    the air is expelled first, the head still held at ``h_lo``; once it is all out the
    tank fills again. So the air is storage below the bottom: the tank steps from the
    level ``max(h_old, h_lo) - air/area`` (backward Euler, ``tank_head``); a head below
    ``h_lo`` means it admits air (limit -2, head ``h_lo``), at its top it overflows
    (limit 1) as in ``tank_limited``. Arguments as there; the volume balance
    A Δlevel - Δair + overflow·dt = (cn - s·H)·dt holds to round-off."""
    level = max(h_old, h_lo)
    h = tank_head(level - air / area, cn, s, area, dt)
    if h > h_hi:
        return h_hi, 1, cn - s * h_hi - area * (h_hi - level) / dt - air / dt, 0.0
    if h < h_lo:
        return h_lo, -2, 0.0, air + area * (h_lo - level) - dt * (cn - s * h_lo)
    return h, 0, 0.0, 0.0


def split_demands(outflow: np.ndarray, pressure: np.ndarray, emitter: np.ndarray,
                  demand_model: str) -> tuple[np.ndarray, np.ndarray]:
    """The steady outflows ``outflow`` [m³/s] of junctions at pressure heads ``pressure``
    [m], with emitter coefficients ``emitter`` [m³/s per √m], as a fixed demand q_d [m³/s]
    and an orifice coefficient k (outflow = q_d + k sqrt(p)): the emitter's share is its
    law's; the rest is fixed, or with ``demand_model`` 'orifice' joins the orifice where
    it exceeds CUT_OFF_FLOW at a positive pressure (q = q0 sqrt(p/p0)). Returns (q_d, k)."""
    emitting = (emitter > 0) & (pressure > 0)
    q_emit = np.zeros(len(outflow))
    q_emit[emitting] = emitter[emitting] * np.sqrt(pressure[emitting])
    k = np.array(emitter, dtype=float)
    q_dem = outflow - q_emit
    as_orifice = (q_dem > CUT_OFF_FLOW) & (pressure > 0.0) if demand_model == "orifice" \
        else np.zeros(len(outflow), bool)
    k[as_orifice] += q_dem[as_orifice] / np.sqrt(pressure[as_orifice])
    return np.where(as_orifice, 0.0, q_dem), k


# ---------------------------------------------------------------- frequency view
# Shunt admittances [m²/s] of a node: the small-signal flow leaving the network there per
# unit head h' [m].


def tank_admittance(area, s):
    """A_tank·s [m²/s]: a tank's level follows its net inflow, A dh/dt = q."""
    return area * s


def orifice_conductance(k: float, pressure: float) -> float:
    """dq/dH = k/(2 sqrt(p)) [m²/s] of an orifice outflow k·sqrt(p) (emitter,
    pressure-dependent demand) at its steady pressure head p [m]; 0 at p ≤ 0. A fixed
    demand has none (q' = 0)."""
    return float(orifice(pressure, k)[1])
