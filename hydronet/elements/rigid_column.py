"""A short pipe lumped as a rigid column: a two-port device between its end nodes.

A pipe too short for the run's grid (its best whole number of segments N at the time step
dt would change its wave speed a by more than the tolerance, ``transient.grid``) is not
put on the MOC grid. Its water column is taken as incompressible between its ends, and
the little it stores by compressibility is put at its end nodes.

Inertance and friction (the momentum equation integrated over the pipe's length L,
Wylie & Streeter 1993, §1.5, "rigid-water-column theory"; the mass-oscillation equation
of a surge-tank riser, ch. 10):

    H_u - H_d - R Q|Q| - I dQ/dt = 0,      I = L / (g A)  [s²/m²]

with H_u, H_d [m] the heads of its start and end nodes, Q [m³/s] its flow (the same at both
ends), A [m²] its bore and R [s²/m⁵] the quadratic friction of the pipe (its whole steady
head loss h_f = R Q|Q|, fitted to the steady state as a grid pipe's R is per segment, so
the row holds exactly at t = 0).

Compliance (the continuity equation ∂H/∂t + (a²/(g A)) ∂Q/∂x = 0 integrated over L):

    C dH/dt = Q_in - Q_out,      C = g A L / a²  [m²]

with a the pipe's own wave speed [m/s] (not adjusted). Half of C is put at each end node
as a storage term of that node's continuity, A_c dH/dt with A_c = C/2 (``compliance``):
a node's storage in the cluster Newton, like a tank's plan area.

Time integration: backward (implicit) Euler for both, dQ/dt ≈ (Q - Q_prev)/dt and
dH/dt ≈ (H - H_prev)/dt, Q_prev and H_prev the values at the step's start. Why not the
trapezoidal rule: the column's own oscillation with its lumped compliance has the period
2π sqrt(I C / 2) = 2π L / (√2 a) ≈ 4.4 L/a, and a pipe is lumped only when it is shorter
than about a dt, so that mode lies far above the grid's Nyquist frequency 1/(2 dt). The
trapezoidal rule maps such an unresolved stiff mode to an undamped oscillation at the
Nyquist frequency (its amplification tends to -1), which would ring at every event;
backward Euler is L-stable and damps it, while the slow motions the grid resolves (the
mass oscillation against the network's storage, ω dt ≪ 1) are integrated with a
relative error O(ω dt), the same order as the grid's own timing error of a step. It is
also the integration the cluster's tanks use (``transient.kernels._tank_row``).

The pipe keeps its id: its flow is the device's flow, its envelope the envelope of its end
nodes (``transient.results``); unsteady friction and cavities are not modelled inside it
(its friction is quasi-steady; a cavity forms at its end nodes, as the cavity models
have it at junctions).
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
def flow_row(q, q_prev, hu, hd, r, inert, dt):
    """The column's equation in the cluster Newton at flow ``q`` [m³/s] (``q_prev`` at the
    step's start), node heads ``hu``, ``hd`` [m], friction ``r`` [s²/m⁵], inertance
    ``inert`` [s²/m²] and step ``dt`` [s]: (f, df/dH_u, df/dH_d, df/dQ) of

        f = H_u - H_d - R Q|Q| - I (Q - Q_prev) / dt   [m].

    df/dQ = -(2 R |Q| + I/dt) < 0: the row is regular even between two held heads."""
    aq = abs(q)
    return (hu - hd - r * q * aq - inert * (q - q_prev) / dt, 1.0, -1.0,
            -(2.0 * r * aq + inert / dt))
