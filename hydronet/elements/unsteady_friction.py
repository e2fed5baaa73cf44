"""Unsteady pipe friction: the extra wall shear of accelerating flow, in head per segment.

The momentum equation of a pipe gains an unsteady slope J_u beside the quasi-steady one;
along a characteristic of length dx = a·dt it adds U = dx·J_u [m] to the head loss:

    C+:  H_P = H_A - B (Q_P - Q_A) - R Q_A|Q_A| - U_A
    C-:  H_P = H_B + B (Q_P - Q_B) + R Q_B|Q_B| + U_B

(for the weighting models evaluated explicitly at the foot of each characteristic; for
Brunone's centred on the new point, see :func:`brunone_loss`).

Instantaneous-acceleration model (Brunone et al. 1991, with Vítkovský et al.'s sign,
Vítkovský, Lambert, Simpson & Bergant 2000; Bergant, Simpson & Vítkovský, J. Hydraul. Res.
39(3), 249–257, 2001):

    J_u = (k / (g A)) (∂Q/∂t + a·sign(Q)·|∂Q/∂x|)   ⇒   U = k·B·(ΔQ_t + sign(Q)·|ΔQ_x|)

with ΔQ_t the change of Q over a step and ΔQ_x its change over a segment, both centred on
the new point (see :func:`brunone_loss`); k from Vardy's shear-decay coefficient,
k = sqrt(C*)/2 (Vardy & Brown 1996): C* = 0.00476 laminar, C* = 7.41/Re^κ with
κ = log10(14.3/Re^0.05) turbulent.

Weighting-function (convolution) models (Zielke, J. Basic Eng. 90, 109–115, 1968):

    J_u = (16 ν / (g D²)) ∫₀ᵗ W(τ(t - u)) ∂V/∂u du,    τ = 4 ν t / D²,

with Zielke's laminar W, or Vardy & Brown's smooth-pipe turbulent W = A* e^{-B* τ}/√τ
(A* = 1/(2√π), B* = Re^κ/12.86, κ = log10(15.29/Re^0.0567); J. Sound Vib. 259(5),
1011–1036, 2003). W is approximated by a sum of exponentials Σ m_j e^{-n_j τ} fitted here
(non-negative least squares in relative error over the run's range of τ), which makes the
convolution recursive (Trikha 1975): with V' constant over a step Δτ,

    y_j ← e^{-n_j Δτ}·y_j + m_j (1 - e^{-n_j Δτ})/(n_j Δτ)·ΔV,     J_u = (16ν/(gD²)) Σ y_j.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydronet.elements.pipe import KINEMATIC_VISCOSITY, LAMINAR_REYNOLDS, vardy_brown_decay
from hydronet.elements.registry import BRUNONE, WEIGHTING
from hydronet.units import G

MODELS = ("brunone", "zielke", "vardy-brown")
ZIELKE_SWITCH = 0.02  # τ where Zielke's two series meet
ZIELKE_LONG = (26.3744, 70.8493, 135.0198, 218.9216, 322.5544)  # Zielke's long-time n_j
ZIELKE_SHORT = (0.282095, -1.25, 1.057855, 0.9375, 0.396696, -0.351563)  # τ^{(k-1)/2}
FIT_RATIO = 3.0  # ratio of successive decay rates n_j of the fitted exponentials


def vardy_shear_decay(reynolds: float) -> float:
    """Brunone's k = sqrt(C*)/2 [-] from Vardy's shear-decay coefficient C* at ``reynolds``."""
    re = abs(float(reynolds))
    if re < LAMINAR_REYNOLDS:
        c_star = 0.00476
    else:
        kappa = math.log10(14.3 / re**0.05)
        c_star = 7.41 / re**kappa
    return 0.5 * math.sqrt(c_star)


def zielke_weight(tau):
    """Zielke's laminar weighting function W(τ) [-] of dimensionless time τ = 4νt/D²."""
    tau = np.asarray(tau, dtype=float)
    short = sum(c * tau ** ((k - 1) / 2.0) for k, c in enumerate(ZIELKE_SHORT))
    long_ = sum(np.exp(-n * tau) for n in ZIELKE_LONG)
    return np.where(tau <= ZIELKE_SWITCH, short, long_)


def vardy_brown_weight(tau, reynolds: float):
    """Vardy & Brown's smooth-pipe turbulent weighting function W(τ) [-]."""
    tau = np.asarray(tau, dtype=float)
    return np.exp(-vardy_brown_decay(reynolds) * tau) / (2.0 * np.sqrt(math.pi * tau))


def fit_exponentials(weight, tau_min: float, tau_max: float, n_min: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(m, n): W(τ) ≈ Σ m_j e^{-n_j τ} on [tau_min, tau_max], m_j ≥ 0.

    The decay rates are n_min·FIT_RATIO^j up to 3/tau_min (a faster term would act below
    the range, where the fit cannot see it); the weights minimise the relative error on
    log-spaced τ (scipy's NNLS)."""
    # deferred: heavy optional import (scipy.optimize)
    from scipy.optimize import nnls

    n_max = 3.0 / tau_min
    count = max(2, int(math.ceil(math.log(n_max / n_min) / math.log(FIT_RATIO))) + 1)
    n = n_min * FIT_RATIO ** np.arange(count)
    tau = np.geomspace(tau_min, tau_max, 400)
    w = weight(tau)
    a = np.exp(-np.outer(tau, n)) / w[:, None]
    m, _ = nnls(a, np.ones_like(tau), maxiter=50 * count)
    keep = m > 0.0
    return m[keep], n[keep]


def weighting_terms(model: str, diameter: float, reynolds: float, dt: float,
                    duration: float, viscosity: float = KINEMATIC_VISCOSITY
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Recursive coefficients (decay e_j, gain g_j) of one pipe's weighting function.

    ``model`` 'zielke', or 'vardy-brown' (Zielke's W below LAMINAR_REYNOLDS). The pipe's
    y_j [m³/s] advance as y_j ← e_j y_j + g_j ΔQ."""
    dtau = 4.0 * viscosity * dt / diameter**2
    tau_max = max(4.0 * viscosity * duration / diameter**2, 100.0 * dtau)
    laminar = model == "zielke" or abs(reynolds) < LAMINAR_REYNOLDS
    if laminar:
        m, n = fit_exponentials(zielke_weight, dtau / 100.0, tau_max, ZIELKE_LONG[0])
    else:
        b_star = float(vardy_brown_decay(abs(reynolds)))
        m, n = fit_exponentials(lambda t: 1.0 / (2.0 * np.sqrt(math.pi * t)),
                                dtau / 100.0, tau_max, 0.1 / tau_max)
        n = n + b_star
    x = n * dtau
    return np.exp(-x), m * -np.expm1(-x) / x


def weighting_gain(diameter: float, segment_length: float,
                   viscosity: float = KINEMATIC_VISCOSITY) -> float:
    """c [s/m²]: U = c·Σ y_j, i.e. dx·16ν/(g D² A) for y_j in flow units [m³/s]."""
    area = math.pi * diameter**2 / 4.0
    return segment_length * 16.0 * viscosity / (G * diameter**2 * area)


def brunone_slope(b: float, k: float) -> float:
    """B' = B (1 + k/2) [s/m²]: the characteristics' slope with Brunone's centred term."""
    return b * (1.0 + 0.5 * k)


@njit(cache=True)
def brunone_loss(k, b, q_sign, dq_segment, q_old):
    """The explicit part W [m] of Brunone's term at a point P, k·B·(sign(Q)|ΔQ_x| - Q_old/2).

    Centred on P (see ``transient.kernels.pipe_interiors_x``): the full term
    U = k·B·(ΔQ_t + sign(Q)|ΔQ_x|) with ΔQ_t = (Q_P - Q_old)/2 is W + k·B·Q_P/2, whose
    implicit part turns the characteristics' slope B into B' = B(1 + k/2). ``q_sign``
    [m³/s] gives the flow direction, ``dq_segment`` [m³/s] the change of Q over one
    segment, ``q_old`` [m³/s] the flow at P two half-steps earlier (the previous step)."""
    dqx = abs(dq_segment)
    if q_sign < 0.0:
        dqx = -dqx
    return k * b * (dqx - 0.5 * q_old)


# ---------------------------------------------------------------- compiled pipe updates
#
# The engine's rows (``transient.state.Models``): ``p_uf`` (pipes, 3) Brunone's k, the
# weighting gain c [s/m²], the laminar steady resistance per segment [s/m²]; ``w_e``,
# ``w_g`` (pipes, J) each term's decay and gain (zero-padded past a pipe's own terms);
# ``w_y`` (J+1, points) the terms y_j [m³/s] and their sum in the last row.
CHUNK = 512  # points per chunk of the weighting terms' recursion (scratch in L1)
MEMORYLESS = 1.0e-20  # a term's decay over a step at or below which it keeps no memory


@njit(cache=True)
def liquid_interiors(fmode, p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin, p_uf, w_y):
    """One step of every pipe's interior points with friction model ``fmode``
    (``elements.registry``: BRUNONE or WEIGHTING), no cavities."""
    if fmode == BRUNONE:
        brunone_interiors(p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin, p_uf)
    else:
        weighting_interiors(p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin, p_uf, w_y)


@njit(cache=True, inline="always")
def end_losses(fmode, p, p_uf, b, k0, kn, Qa, Qo, w_start, w_end, held_start, held_end):
    """(U at a pipe's first point, U at its last) [m] of friction model ``fmode``, added to
    its C- at the start and taken from its C+ at the end (0 if quasi-steady).

    Weighting: c·Σy_j one segment in (``w_start``, ``w_end``: those sums). Brunone: the
    gradient taken at the previous step's flows ``Qo`` one segment in, none where the end
    node holds a cavity (``held_start``, ``held_end``)."""
    if fmode == WEIGHTING:
        return p_uf[p, 1] * w_start, p_uf[p, 1] * w_end
    if fmode != BRUNONE:
        return 0.0, 0.0
    j = min(k0 + 2, kn)
    dqx = (Qo[j] - Qo[k0]) / (j - k0)
    if held_start:
        dqx = 0.0  # the node holds a cavity (see cavity.brunone_cavity_interiors)
    u_start = brunone_loss(p_uf[p, 0], b, Qa[k0 + 1], dqx, Qo[k0])
    j = max(kn - 2, k0)
    dqx = (Qo[kn] - Qo[j]) / (kn - j)
    if held_end:
        dqx = 0.0
    return u_start, brunone_loss(p_uf[p, 0], b, Qa[kn - 1], dqx, Qo[kn])


@njit(cache=True, error_model="numpy")
def brunone_interiors(p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin, p_uf):
    """One step of every pipe's interior points with Brunone's term, no cavities (the same
    on both characteristics, centred on the new point; see :func:`brunone_loss`). ``Qn``
    holds the previous step's flows on entry, the new ones on return. The neighbours as
    shifted slices, and numpy's division semantics (no zero-divisor check in the loop,
    B' > 0): the loop vectorises."""
    for p in range(p_off.shape[0] - 1):
        b = p_B[p]
        bb = 1.0 / p_iB[p]
        r = p_R[p]
        rl = p_uf[p, 2]
        kk = p_uf[p, 0]
        lo = p_off[p] + 1
        hi = p_off[p + 1] - 1
        ha_s = H[lo - 1:hi - 1]
        hb_s = H[lo + 1:hi + 1]
        qa_s = Q[lo - 1:hi - 1]
        qb_s = Q[lo + 1:hi + 1]
        q_io = Qn[lo:hi]
        h_out = Hn[lo:hi]
        h_max = Hmax[lo:hi]
        h_min = Hmin[lo:hi]
        for k in range(hi - lo):
            qa = qa_s[k]
            qb = qb_s[k]
            cp = ha_s[k] + b * qa - (r * abs(qa) + rl) * qa
            cm = hb_s[k] - b * qb + (r * abs(qb) + rl) * qb
            w = brunone_loss(kk, b, qa + qb, 0.5 * (qb - qa), q_io[k])
            cp -= w
            cm += w
            hp = 0.5 * (cp + cm)
            q_io[k] = 0.5 * (cp - cm) / bb
            h_out[k] = hp
            h_max[k] = max(h_max[k], hp)
            h_min[k] = min(h_min[k], hp)


@njit(cache=True, error_model="numpy")
def weighting_interiors(p_off, p_B, p_iB, p_R, H, Q, Hn, Qn, Hmax, Hmin, p_uf, w_y):
    """One step of every pipe's interior points with a weighting model's U at the
    characteristics' feet (c·Σy_j of the foot's point), no cavities."""
    last = w_y.shape[0] - 1
    for p in range(p_off.shape[0] - 1):
        b = p_B[p]
        bb = 1.0 / p_iB[p]
        r = p_R[p]
        rl = p_uf[p, 2]
        gain = p_uf[p, 1]
        lo = p_off[p] + 1
        hi = p_off[p + 1] - 1
        ha_s = H[lo - 1:hi - 1]
        hb_s = H[lo + 1:hi + 1]
        qa_s = Q[lo - 1:hi - 1]
        qb_s = Q[lo + 1:hi + 1]
        ya_s = w_y[last, lo - 1:hi - 1]
        yb_s = w_y[last, lo + 1:hi + 1]
        q_out = Qn[lo:hi]
        h_out = Hn[lo:hi]
        h_max = Hmax[lo:hi]
        h_min = Hmin[lo:hi]
        for k in range(hi - lo):
            qa = qa_s[k]
            qb = qb_s[k]
            cp = ha_s[k] + b * qa - (r * abs(qa) + rl) * qa
            cm = hb_s[k] - b * qb + (r * abs(qb) + rl) * qb
            cp -= gain * ya_s[k]
            cm += gain * yb_s[k]
            hp = 0.5 * (cp + cm)
            q_out[k] = 0.5 * (cp - cm) / bb
            h_out[k] = hp
            h_max[k] = max(h_max[k], hp)
            h_min[k] = min(h_min[k], hp)


@njit(cache=True)
def weighting_terms_step(p_off, q_new, q_old, w_e, w_g, w_y):
    """y_j <- e_j·y_j + g_j·ΔQ at every point (ΔQ = q_new - q_old [m³/s]) and their sum,
    first term first, in the last row of ``w_y``: a chunk of points at a time, term by
    term. The points are indexed unsigned, straight into ``w_y`` (no slices): the term
    loops then vectorise with no per-call set-up, which dominates on pipes of a few
    hundred points. A pipe's zero-padded terms are skipped (they stay zero); a term whose
    decay over a step is at most MEMORYLESS keeps no memory (e_j·y_j is below the
    round-off of g_j·ΔQ): it adds g_j·ΔQ to the sum and its row is neither read nor
    written, which spares the fastest few terms' memory traffic."""
    dq = np.empty(CHUNK)
    total = np.empty(CHUNK)
    last = w_y.shape[0] - 1
    for p in range(p_off.shape[0] - 1):
        decay = w_e[p]
        gain = w_g[p]
        n_terms = decay.shape[0]
        while n_terms > 0 and decay[n_terms - 1] == 0.0 and gain[n_terms - 1] == 0.0:
            n_terms -= 1
        n_memory = 0  # the terms with memory come first (decays fall with j)
        while n_memory < n_terms and decay[n_memory] > MEMORYLESS:
            n_memory += 1
        for c0 in range(p_off[p], p_off[p + 1], CHUNK):
            m = min(CHUNK, p_off[p + 1] - c0)
            for k in range(m):
                i = np.uint64(c0 + k)
                dq[k] = q_new[i] - q_old[i]
                total[k] = 0.0
            for j in range(n_memory):
                e = decay[j]
                g = gain[j]
                for k in range(m):
                    i = np.uint64(c0 + k)
                    v = e * w_y[j, i] + g * dq[k]
                    w_y[j, i] = v
                    total[k] += v
            for j in range(n_memory, n_terms):
                g = gain[j]
                for k in range(m):
                    total[k] += g * dq[k]
            for k in range(m):
                w_y[last, np.uint64(c0 + k)] = total[k]
