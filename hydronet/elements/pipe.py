"""Pipe as a transmission-line element: characteristic impedance and quasi-steady friction.

Method of characteristics with Courant number 1 (Wylie & Streeter, *Fluid Transients in
Systems*, 1993, ch. 3). Along C+ and C- between neighbouring points A (upstream) and B
(downstream) of a segment of length dx:

    C+:  H_P = H_A - B (Q_P - Q_A) - R Q_A |Q_A|
    C-:  H_P = H_B + B (Q_P - Q_B) + R Q_B |Q_B|

with B = a / (g A) [s/m²] the characteristic impedance and R = f dx / (2 g D A²) [s²/m⁵]
the segment's friction resistance.
"""

from __future__ import annotations

import math

import numpy as np

from hydronet.errors import InputError
from hydronet.units import G

REFERENCE_VELOCITY = 0.3  # m/s; friction of a pipe that carries no steady flow is taken here
VELOCITY_FLOOR = 1e-5  # m/s; slower steady flow gives no usable friction estimate


def characteristic_impedance(wave_speed: float, diameter: float) -> float:
    """B = a / (g A) [s/m²] for wave speed a [m/s] and inner diameter D [m]."""
    return wave_speed / (G * math.pi * diameter**2 / 4.0)


def friction_factor_from_steady(headloss: float, flow: float, length: float,
                                diameter: float) -> float:
    """Darcy friction factor that reproduces a steady head loss [m] at a flow [m³/s].

    f = 2 g D A² h_f / (L Q |Q|). Minor losses of the EPANET pipe are folded in, so the
    transient's initial state matches EPANET's exactly (HAMMER does the same).
    """
    area = math.pi * diameter**2 / 4.0
    return 2.0 * G * diameter * area**2 * headloss / (length * flow * abs(flow))


def reference_friction_factor(diameter: float, roughness: float, headloss_model: str,
                              viscosity: float = 1.0e-6) -> float:
    """Darcy f of a pipe at REFERENCE_VELOCITY, used where the steady flow is ~zero.

    ``headloss_model`` 'H-W' takes ``roughness`` as the Hazen–Williams C and converts the
    H-W gradient at the reference velocity to Darcy f; 'D-W' takes the absolute roughness
    [m] (wntr converts EPANET's mm or millifeet to m) and applies Swamee–Jain; 'C-M' takes
    Manning's n.
    """
    v = REFERENCE_VELOCITY
    if headloss_model == "H-W":
        q = v * math.pi * diameter**2 / 4.0
        gradient = 10.667 * q**1.852 / (roughness**1.852 * diameter**4.8704)
        return 2.0 * G * diameter * gradient / v**2
    if headloss_model == "C-M":
        gradient = (roughness * v) ** 2 / (diameter / 4.0) ** (4.0 / 3.0)
        return 2.0 * G * diameter * gradient / v**2
    eps = roughness
    reynolds = max(v * diameter / viscosity, 4000.0)
    return 0.25 / math.log10(eps / (3.7 * diameter) + 5.74 / reynolds**0.9) ** 2


def segment_resistance(friction_factor: float, segment_length: float, diameter: float) -> float:
    """R = f dx / (2 g D A²) [s²/m⁵]: head loss of one segment is R Q |Q|."""
    area = math.pi * diameter**2 / 4.0
    return friction_factor * segment_length / (2.0 * G * diameter * area**2)


def steady_resistance(headloss: np.ndarray, flow: np.ndarray, diameter: np.ndarray,
                      length: np.ndarray, roughness: np.ndarray, segments: np.ndarray,
                      headloss_model: str) -> tuple[np.ndarray, dict[int, float]]:
    """Each pipe's segment resistance R [s²/m⁵] (arrays by pipe): its ``segments`` segments'
    losses R Q|Q| add up to its steady head loss ``headloss`` [m] at its steady ``flow``
    [m³/s], minor losses folded in, whatever the network's headloss formula (so the
    transient starts exactly in EPANET's state, and the frequency view linearises the very
    function the transient steps). A pipe without usable steady flow (velocity at most
    VELOCITY_FLOOR, or a loss against its flow) takes the reference friction factor of the
    network's ``headloss_model`` (``reference_friction_factor``; ``roughness`` in its
    units). Returns R and {position of such a pipe: its Darcy f}."""
    area = math.pi * diameter * diameter / 4.0
    from_steady = (np.abs(flow) / area > VELOCITY_FLOOR) & (headloss * flow > 0.0)
    r = np.empty(len(flow))
    q = flow[from_steady]
    r[from_steady] = headloss[from_steady] / (q * np.abs(q)) / segments[from_steady]
    reference = {}
    for i in np.flatnonzero(~from_steady):
        f = reference_friction_factor(float(diameter[i]), float(roughness[i]), headloss_model)
        r[i] = segment_resistance(f, length[i] / segments[i], float(diameter[i]))
        reference[int(i)] = f
    return r, reference


# ---------------------------------------------------------------- frequency view
#
# Linearised about the steady state, a pipe of area A, wave speed a and length L obeys, in
# Laplace variable s with head h [m] and flow q [m³/s] (positive along the pipe):
#
#     dh/dx = -Z(s) q,   dq/dx = -Y(s) h,   Y = C s,  C = gA/a²,  Z = L_i s + R (+ unsteady)
#
# with L_i = 1/(gA) the fluid inertance and R the linearised friction per unit length
# (Wylie & Streeter 1993, ch. 12; Chaudhry, *Applied Hydraulic Transients*, 3rd ed., ch. 8).
# Its solution between the ends 1 and 2 is the transfer matrix of the source paper's eq. 13
# (there in pressure; here in head), with γ = sqrt(Z Y), Zc = Z/γ and Γ = γ L:
#
#     [h1]   [cosh Γ      Zc sinh Γ] [h2]
#     [q1] = [sinh Γ / Zc   cosh Γ ] [q2]
#
# Frictionless, γ = s/a and Zc = a/(gA) = B, the MOC's characteristic impedance.

FREQUENCY_FRICTION = ("steady", "none", "laminar", "unsteady")
# the transient's friction-model names for the same physics in the frequency view (Zielke's
# weighting function is the time-domain form of the exact laminar model; Vardy-Brown's of
# the turbulent one): either name may be given to either view
FRICTION_ALIASES = {"quasi-steady": "steady", "zielke": "laminar", "vardy-brown": "unsteady"}
HEADLOSS_EXPONENT = {"D-W": 2.0, "H-W": 1.852, "C-M": 2.0}  # EPANET's formulas: h_f ∝ Q^n
# The transient steps h_f = R Q|Q| per segment, R fitted to each pipe's steady head loss
# whatever the network's formula (exact at the steady flow); the frequency view linearises
# that same function: dh_f/dQ = 2 R |Q0| (``linearised_resistance`` with exponent 2).
TRANSIENT_LOSS_EXPONENT = 2.0
LAMINAR_REYNOLDS = 2300.0  # below this a pipe's small-signal friction is laminar
KINEMATIC_VISCOSITY = 1.0e-6  # m²/s, water at 20 °C


def linearised_resistance(headloss, flow, length, exponent: float = 2.0, diameter=None,
                          viscosity: float = KINEMATIC_VISCOSITY):
    """R = n·h_f/(|Q|·L) [s/m³ per m]: d(h_f/L)/dQ of a loss law h_f ∝ |Q|^n at the steady
    head loss h_f [m] and flow Q [m³/s]. The slope of |Q|^n (n > 1) vanishes at Q = 0; with
    ``diameter`` [m] given, R is at least the laminar (Poiseuille) slope 32ν/(g·D²·A), the
    small-signal friction of water at rest, so that a pipe without steady flow is not left
    undamped. Works on scalars and arrays."""
    q = np.abs(np.asarray(flow, dtype=float))
    hf = np.abs(np.asarray(headloss, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(q > 0.0, exponent * hf / (q * np.asarray(length, dtype=float)), 0.0)
    if diameter is not None:
        d = np.asarray(diameter, dtype=float)
        r = np.maximum(r, 32.0 * viscosity / (G * d**2 * (np.pi * d**2 / 4.0)))
    return r


def vardy_brown_decay(reynolds):
    """B* of the Vardy–Brown weighting function for smooth-pipe turbulent flow,
    W(τ) = A* exp(-B* τ)/sqrt(τ), A* = 1/(2 sqrt(π)), B* = Re^κ/12.86,
    κ = log10(15.29/Re^0.0567), τ = ν t / r² (Vardy & Brown, J. Sound Vib. 259(5),
    1011–1036, 2003)."""
    re = np.maximum(np.asarray(reynolds, dtype=float), 1.0)
    kappa = np.log10(15.29 / re**0.0567)
    return re**kappa / 12.86


def laminar_factor(s, diameter, viscosity: float = KINEMATIC_VISCOSITY):
    """Z/(L_i s) of laminar flow with its full velocity profile, 1/(1 - 2 I1(β)/(β I0(β))),
    β = r sqrt(s/ν) (the exact laminar model, Brown 1962; D'Souza & Oldenburger 1964; its
    time-domain form is Zielke's weighting function, Zielke, J. Basic Eng. 90, 109–115,
    1968). Its s → 0 limit is the Poiseuille resistance 8ν/(g A r²)."""
    # deferred: heavy optional import (scipy.special)
    from scipy.special import ive

    beta = (np.asarray(diameter, dtype=float) / 2.0) * np.sqrt(s / viscosity + 0j)
    ratio = ive(1, beta) / ive(0, beta)  # I1/I0, exponentially scaled: no overflow
    return 1.0 / (1.0 - 2.0 * ratio / beta)


def series_impedance(s, diameter, resistance, friction: str = "steady", reynolds=0.0,
                     viscosity: float = KINEMATIC_VISCOSITY):
    """Series impedance per unit length Z(s) [s/m³ per m] of pipes (arrays broadcast).

    ``friction``: 'none' Z = L_i s; 'steady' Z = L_i s + R (``resistance`` from
    :func:`linearised_resistance`); 'laminar' the exact laminar model of
    :func:`laminar_factor` for every pipe (R is not used: it is part of the model);
    'unsteady' the laminar model where Re < LAMINAR_REYNOLDS, elsewhere
    Z = L_i s (1 + 4 W̃(ŝ)) + R with W̃ the Laplace transform of the Vardy–Brown weighting
    function, W̃(ŝ) = 1/(2 sqrt(ŝ + B*)), ŝ = s r²/ν — the wall shear's convolution with
    the flow's acceleration, which vanishes at s → 0 so the steady R is not counted twice.
    """
    d = np.asarray(diameter, dtype=float)
    inertance = 1.0 / (G * math.pi * d**2 / 4.0)
    if friction == "none":
        return inertance * s + 0.0 * d
    if friction == "steady":
        return inertance * s + np.asarray(resistance, dtype=float)
    if friction == "laminar":
        return inertance * s * laminar_factor(s, d, viscosity)
    if friction == "unsteady":
        re = np.asarray(reynolds, dtype=float) + 0.0 * d
        s_hat = s * (d / 2.0) ** 2 / viscosity
        turbulent = inertance * s * (1.0 + 2.0 / np.sqrt(s_hat + vardy_brown_decay(re))) \
            + np.asarray(resistance, dtype=float)
        return np.where(re < LAMINAR_REYNOLDS, inertance * s * laminar_factor(s, d, viscosity),
                        turbulent)
    raise InputError(f"friction must be one of {FREQUENCY_FRICTION}, got {friction!r}")


def propagation(s, diameter, wave_speed, z_series):
    """(γ [1/m], Zc [s/m²]) of pipes: γ = sqrt(Z C s) with Re γ ≥ 0, Zc = Z/γ."""
    d = np.asarray(diameter, dtype=float)
    capacitance = G * math.pi * d**2 / 4.0 / np.asarray(wave_speed, dtype=float) ** 2
    gamma = np.sqrt(z_series * capacitance * s + 0j)
    gamma = np.where(gamma.real < 0.0, -gamma, gamma)
    return gamma, z_series / gamma


def transfer_matrix(s, length, diameter, wave_speed, z_series):
    """The pipe's transfer matrix (seed eq. 13 in head and flow): [h1, q1] = T @ [h2, q2];
    shape (..., 2, 2) over the pipes."""
    gamma, zc = propagation(s, diameter, wave_speed, z_series)
    g = gamma * np.asarray(length, dtype=float)
    ch, sh = np.cosh(g), np.sinh(g)
    return np.stack([np.stack([ch, zc * sh], -1), np.stack([sh / zc, ch], -1)], -2)


def nodal_admittance(s, length, diameter, wave_speed, z_series):
    """(y_self, y_mutual) [m²/s] of pipes: the flows leaving the end nodes into the pipe,
    [q1, -q2] = [[y_s, y_m], [y_m, y_s]] @ [h1, h2], from the transfer matrix:
    y_s = coth Γ / Zc, y_m = -1/(Zc sinh Γ). Evaluated with e^{-Γ} (Re Γ ≥ 0), so long or
    lossy pipes do not overflow."""
    gamma, zc = propagation(s, diameter, wave_speed, z_series)
    e = np.exp(-gamma * np.asarray(length, dtype=float))
    e2 = e * e
    den = zc * (1.0 - e2)
    return (1.0 + e2) / den, -2.0 * e / den
