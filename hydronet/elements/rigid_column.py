"""A short pipe lumped as rigid columns: two-port devices between nodes along it.

A pipe too short for the run's grid (its best whole number of segments N at the time step
dt would change its wave speed a by more than the tolerance, ``transient.grid``) is not
put on the MOC grid. It is cut into its N sections (N = 1 for a pipe shorter than about
1.5 a dt); each section's water column is taken as incompressible between its ends, and
the little a section stores by compressibility is put at its two end nodes: the pipe's
end nodes and N - 1 virtual nodes between its sections (``transient.assemble``). One
section is the rigid column of the pipe; N sections are the lumped-parameter (L-C ladder)
model of the pipe, whose inertance and compliance per metre are the pipe's own, so that
its waves travel at the pipe's own wave speed a where the grid resolves them (frequencies
well below a N / (π L)) instead of at an adjusted one.

Inertance and friction (the momentum equation integrated over the pipe's length L,
Wylie & Streeter 1993, §1.5, "rigid-water-column theory"; the mass-oscillation equation
of a surge-tank riser, ch. 10):

    H_u - H_d - R Q|Q| - I dQ/dt = 0,      I = L / (g A)  [s²/m²]

with H_u, H_d [m] the heads of a section's start and end nodes, Q [m³/s] its flow (the
same at both ends), L its length, A [m²] its bore and R [s²/m⁵] its quadratic friction (the
pipe's steady head loss h_f = R Q|Q| shared equally by its sections, fitted to the steady
state as a grid pipe's R is per segment, so the row holds exactly at t = 0).

Compliance (the continuity equation ∂H/∂t + (a²/(g A)) ∂Q/∂x = 0 integrated over L):

    C dH/dt = Q_in - Q_out,      C = g A L / a²  [m²]

with a the pipe's own wave speed [m/s] (not adjusted) and L a section's length. Half of C
is put at each end node of the section as a storage term of that node's continuity,
A_c dH/dt with A_c = C/2 (``compliance``): a node's storage in the cluster Newton, like a
tank's plan area (``transient.state.Nodes.cap``; at a tank it joins the plan area, at a
reservoir it is held).

Time integration: the second-order backward difference (BDF2) for both,
dQ/dt ≈ (3 Q - 4 Q_prev + Q_prev2)/(2 dt) and the same for H, Q_prev and H_prev the values
at the step's start, Q_prev2 and H_prev2 a step earlier (the steady state before the first
step). BDF2 is L-stable like backward Euler and second order: backward Euler, tried
first, damped the resolved frequencies inside the lumped pipes by (1 + (ω dt)²)^(-1/2) a
step, and on ky10's all-pump trip it put the suction heads' dip at I-Pump-2 0.8 m short of
the fine grid's. Why not the trapezoidal rule: a section's own oscillation with its
lumped compliance has the period
2π sqrt(I C / 2) = 2π L / (√2 a) ≈ 4.4 L/a, and a section is about a dt long (a N dt ≈ L
of the pipe, or shorter), so that mode lies at or above the grid's Nyquist frequency
1/(2 dt). The trapezoidal rule maps such an unresolved stiff mode to an undamped
oscillation at the Nyquist frequency (its amplification tends to -1), which would ring at
every event; BDF2 damps it (its amplification tends to 0), while the motions the grid
resolves are integrated with a relative error O((ω dt)²). The price: the highest
frequencies the grid carries (ω dt ~ 1) are still damped somewhat inside a lumped pipe,
where the MOC would have carried them undamped at a wrong speed.

The pipe keeps its id: its flow is its first section's flow (``res.flow_end`` its last
section's), its envelope the envelope of the nodes along it (``transient.results``);
unsteady friction is not modelled inside it (its friction is quasi-steady) and a cavity
forms at its nodes, as the cavity models have it at junctions.
"""

from __future__ import annotations

import math

from numba import njit

from hydronet.units import G


def inertance(length: float, diameter: float) -> float:
    """I = L / (g A) [s²/m²] of a pipe of ``length`` [m] and ``diameter`` [m]."""
    return length / (G * math.pi * diameter * diameter / 4.0)


def compliance(length: float, diameter: float, wave_speed: float) -> float:
    """C = g A L / a² [m²]: the volume the pipe stores per metre of head rise
    (``length`` [m], ``diameter`` [m], ``wave_speed`` [m/s]); half goes to each end node."""
    return G * math.pi * diameter * diameter / 4.0 * length / (wave_speed * wave_speed)


@njit(cache=True, inline="always")
def rate(x, x_prev, x_prev2, dt):
    """dx/dt at the step's end by BDF2, (3 x - 4 x_prev + x_prev2) / (2 dt), from the
    values at the step's end, start and the previous step's start."""
    return (3.0 * x - 4.0 * x_prev + x_prev2) / (2.0 * dt)


@njit(cache=True, inline="always")
def flow_row(q, q_prev, q_prev2, hu, hd, r, inert, dt):
    """The column's equation in the cluster Newton at flow ``q`` [m³/s] (``q_prev`` at the
    step's start, ``q_prev2`` a step earlier), node heads ``hu``, ``hd`` [m], friction ``r``
    [s²/m⁵], inertance ``inert`` [s²/m²] and step ``dt`` [s]: (f, df/dH_u, df/dH_d, df/dQ)
    of

        f = H_u - H_d - R Q|Q| - I (3 Q - 4 Q_prev + Q_prev2) / (2 dt)   [m].

    df/dQ = -(2 R |Q| + 1.5 I/dt) < 0: the row is regular even between two held heads."""
    aq = abs(q)
    return (hu - hd - r * q * aq - inert * rate(q, q_prev, q_prev2, dt), 1.0, -1.0,
            -(2.0 * r * aq + 1.5 * inert / dt))
