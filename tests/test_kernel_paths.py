"""The unsteady friction and cavity kernels compute, point by point, what the method of
characteristics and the element laws give: their vectorised passes (a pipe's points in
chunks, DVCM sections first as liquid) and their point-by-point loop over short pipes give
the same numbers, bit for bit, as a plain per-point evaluation of the same formulas.

The reference below is that plain evaluation (Wylie & Streeter 1993, ch. 3 and 9; the
kernels' conventions: Q of a cavitating point is its downstream-side flow, pt[CV_QU] its
upstream-side flow; Brunone's term centred on the new point; weighting terms at the
characteristics' feet). Two pipes: 20 interior points (taken point by point) and 1,100
(three chunks); some sections start below vapour or holding a cavity.
"""

from __future__ import annotations

import numpy as np
import pytest

from hydronet.elements import cavity
from hydronet.elements.unsteady_friction import brunone_loss
from hydronet.transient import kernels as K

PSI, DT = 1.0, 1e-3
SEGMENTS = (21, 1101)  # two pipes: 20 and 1,100 interior points
N_TERMS = 5


def state(fmode: int, cmode: int, seed: int = 7) -> dict:
    """A random but physical state of the two pipes: heads about 50 m, flows about
    0.1 m³/s, vapour heads such that about a fifth of the sections would fall below them,
    and about a tenth already holding a cavity."""
    rng = np.random.default_rng(seed)
    p_off = np.concatenate([[0], np.cumsum(np.array(SEGMENTS) + 1)]).astype(np.int64)
    n = int(p_off[-1])
    npipe = len(SEGMENTS)
    s = dict(p_off=p_off, p_B=np.array([400.0, 650.0]), p_R=np.array([2.0, 0.5]),
             H=50.0 + rng.normal(0.0, 5.0, n), Q=0.1 + rng.normal(0.0, 0.01, n),
             Qn=0.1 + rng.normal(0.0, 0.01, n), p_uf=np.zeros((npipe, 3)))
    s["p_iB"] = 1.0 / s["p_B"] / (1.03 if fmode == K.BRUNONE else 1.0)
    s["p_uf"][:, 0] = (0.06, 0.03)  # Brunone's k
    s["p_uf"][:, 1] = (2e-3, 4e-3)  # weighting gain
    s["p_uf"][:, 2] = (0.0, 1e-3)  # laminar resistance
    s["Hn"], s["Hmax"], s["Hmin"] = np.zeros(n), s["H"] + 1.0, s["H"] - 1.0
    weighting = fmode == K.WEIGHTING
    s["w_y"] = rng.normal(0.0, 1e-3, (N_TERMS + 1, n)) if weighting else np.zeros((1, 1))
    s["w_yu"] = rng.normal(0.0, 1e-3, (N_TERMS + 1, n)) if weighting and cmode else \
        np.zeros((1, 1))
    pt = np.zeros((8, n if cmode else 1))
    if cmode:
        pt[K.CV_HV] = 45.0 + rng.normal(0.0, 1.0, n)
        pt[K.CV_C3] = 1e-9 * (1.0 + rng.random(n))
        pt[K.CV_QU] = s["Q"] + rng.normal(0.0, 1e-3, n)
        pt[K.CV_QUO] = s["Q"] + rng.normal(0.0, 1e-3, n)
        held = rng.random(n) < 0.1
        pt[K.CV_VOL] = np.where(held, 1e-4 * rng.random(n), 0.0)
        if cmode == K.DGCM:
            pt[K.CV_VOL] = pt[K.CV_C3] / np.maximum(s["H"] - pt[K.CV_HV], 1e-3)
        pt[K.CV_RATE] = np.where(pt[K.CV_VOL] > 0.0, rng.normal(0.0, 1e-3, n), 0.0)
        pt[K.CV_MAX] = pt[K.CV_VOL] * 1.5
        pt[K.CV_VT] = np.where(cmode == K.DGCM, pt[K.CV_C3] * 50.0, 0.0)
    s["pt"], s["pt_t"] = pt, np.zeros(pt.shape[1], np.int64)
    return s


def reference(fmode: int, cmode: int, s: dict) -> dict:
    """The interior points' new state, point by point, as the formulas read."""
    s = {k: v.copy() for k, v in s.items()}
    H, Q, pt = s["H"], s["Q"], s["pt"]
    qu_old = pt[K.CV_QU].copy()
    qo_old = pt[K.CV_QUO].copy()
    vol_old = pt[K.CV_VOL].copy()  # Brunone's test reads the new volume upstream
    last = s["w_y"].shape[0] - 1
    for p in range(len(SEGMENTS)):
        b, bb, r = s["p_B"][p], 1.0 / s["p_iB"][p], s["p_R"][p]
        kk, gain, rl = s["p_uf"][p]
        for k in range(s["p_off"][p] + 1, s["p_off"][p + 1] - 1):
            qa = Q[k - 1]
            qb = Q[k + 1] if cmode == K.NO_CAVITY else qu_old[k + 1]
            qo_d = s["Qn"][k]
            qo_u = qo_d if cmode == K.NO_CAVITY else qo_old[k]
            cp = H[k - 1] + b * qa - (r * abs(qa) + rl) * qa
            cm = H[k + 1] - b * qb + (r * abs(qb) + rl) * qb
            if fmode == K.BRUNONE:
                dqx = 0.5 * (qb - qa)
                if cmode and (vol_old[k] > pt[K.CV_VT, k] or pt[K.CV_VOL, k - 1] >
                              pt[K.CV_VT, k - 1] or vol_old[k + 1] > pt[K.CV_VT, k + 1]):
                    dqx = 0.0
                cp -= brunone_loss(kk, b, qa + qb, dqx, qo_u)
                cm += brunone_loss(kk, b, qa + qb, dqx, qo_d)
            elif fmode == K.WEIGHTING:
                cp -= gain * s["w_y"][last, k - 1]
                cm += gain * (s["w_y"] if cmode == K.NO_CAVITY else s["w_yu"])[last, k + 1]
            if cmode == K.NO_CAVITY:
                hp, qp = 0.5 * (cp + cm), 0.5 * (cp - cm) / bb
            else:
                law = cavity.dvcm_section if cmode == K.DVCM else cavity.dgcm_section
                extra = () if cmode == K.DVCM else (pt[K.CV_C3, k],)
                hp, qu, qp, v, rate = law(cp, cm, bb, pt[K.CV_HV, k], *extra,
                                          pt[K.CV_VOL, k], pt[K.CV_RATE, k], PSI, DT)
                pt[K.CV_QUO, k] = qu_old[k]
                pt[K.CV_QU, k], pt[K.CV_VOL, k], pt[K.CV_RATE, k] = qu, v, rate
                pt[K.CV_MAX, k] = max(pt[K.CV_MAX, k], v)
                s["pt_t"][k] += v > pt[K.CV_VT, k]
            s["Hn"][k], s["Qn"][k] = hp, qp
            s["Hmax"][k], s["Hmin"][k] = max(s["Hmax"][k], hp), min(s["Hmin"][k], hp)
    if cmode:  # the end points' previous Q_u, as step 4 of advance sets it
        ends = s["p_off"][1:] - 1
        pt[K.CV_QUO, ends] = qu_old[ends]
    return s


MODELS = [(f, c) for f in (K.QUASI_STEADY, K.BRUNONE, K.WEIGHTING)
          for c in (K.NO_CAVITY, K.DVCM, K.DGCM) if (f, c) != (K.QUASI_STEADY, K.NO_CAVITY)]


@pytest.mark.parametrize(("fmode", "cmode"), MODELS)
def test_interiors_equal_the_per_point_formulas(fmode, cmode):
    s = state(fmode, cmode)
    want = reference(fmode, cmode, s)
    got = {k: v.copy() for k, v in s.items()}
    K.pipe_interiors_x(fmode, cmode, PSI, DT, got["p_off"], got["p_B"], got["p_iB"],
                       got["p_R"], got["H"], got["Q"], got["Hn"], got["Qn"], got["Hmax"],
                       got["Hmin"], got["p_uf"], got["w_y"], got["w_yu"], got["pt"],
                       got["pt_t"])
    if cmode:
        ends = s["p_off"][1:] - 1
        got["pt"][K.CV_QUO, ends] = s["pt"][K.CV_QU, ends]  # step 4's value there
        assert (want["pt"][K.CV_VOL] > 0.0).sum() > 50  # cavities held and formed
    inner = np.concatenate([np.arange(a + 1, b - 1) for a, b in zip(s["p_off"][:-1],
                                                                    s["p_off"][1:],
                                                                    strict=True)])
    for key in ("Hn", "Qn", "Hmax", "Hmin", "pt", "pt_t"):
        w, g = want[key], got[key]
        if key in ("Hn", "Qn"):
            w, g = w[inner], g[inner]
        np.testing.assert_array_equal(g, w, err_msg=key)


@pytest.mark.parametrize("cmode", [K.NO_CAVITY, K.DVCM])
def test_weighting_terms_equal_their_recursion(cmode):
    """y_j <- e_j·y_j + g_j·ΔQ at every point, their sum (first term first) in the last
    row; with a cavity model also for the upstream-side flow."""
    s = state(K.WEIGHTING, cmode)
    rng = np.random.default_rng(3)
    w_e, w_g = rng.random((2, N_TERMS)), rng.random((2, N_TERMS))
    q_new = s["Q"] + rng.normal(0.0, 1e-3, len(s["Q"]))
    want_y, want_yu = s["w_y"].copy(), s["w_yu"].copy()
    for p in range(2):
        for k in range(s["p_off"][p], s["p_off"][p + 1]):
            pairs = [(want_y, q_new[k] - s["Q"][k])]
            if cmode:
                pairs.append((want_yu, s["pt"][K.CV_QU, k] - s["pt"][K.CV_QUO, k]))
            for terms, dq in pairs:
                total = 0.0
                for j in range(N_TERMS):
                    terms[j, k] = w_e[p, j] * terms[j, k] + w_g[p, j] * dq
                    total += terms[j, k]
                terms[N_TERMS, k] = total
    got_y, got_yu = s["w_y"].copy(), s["w_yu"].copy()
    K.weighting_update(cmode, s["p_off"], q_new, s["Q"], w_e, w_g, got_y, got_yu, s["pt"])
    np.testing.assert_array_equal(got_y, want_y)
    np.testing.assert_array_equal(got_yu, want_yu)


@pytest.mark.parametrize("cmode", [K.DVCM, K.DGCM])
@pytest.mark.parametrize("forms", [False, True])
def test_brunone_cavity_pass_equals_the_per_point_formulas(cmode, forms):
    """Brunone's term with cavities: a pipe holding no cavity is taken in one vectorised
    pass, and again point by point if a cavity forms in it during the step; both give the
    per-point formulas' numbers. Here no section holds a cavity at the start; with
    ``forms`` the vapour heads are those of :func:`state` (cavities form), else 20 m
    lower (none forms)."""
    s = state(K.BRUNONE, cmode, seed=11)
    pt = s["pt"]
    if cmode == K.DVCM:
        pt[K.CV_VOL] = 0.0
        pt[K.CV_RATE] = 0.0
    else:
        pt[K.CV_VT] = pt[K.CV_VOL] * 1e3  # every gas volume well below "at vapour"
    if not forms:
        pt[K.CV_HV] -= 20.0
    want = reference(K.BRUNONE, cmode, s)
    got = {k: v.copy() for k, v in s.items()}
    K.pipe_interiors_x(K.BRUNONE, cmode, PSI, DT, got["p_off"], got["p_B"], got["p_iB"],
                       got["p_R"], got["H"], got["Q"], got["Hn"], got["Qn"], got["Hmax"],
                       got["Hmin"], got["p_uf"], got["w_y"], got["w_yu"], got["pt"],
                       got["pt_t"])
    ends = s["p_off"][1:] - 1
    got["pt"][K.CV_QUO, ends] = s["pt"][K.CV_QU, ends]
    held = want["pt"][K.CV_VOL] > want["pt"][K.CV_VT]
    assert held[1:SEGMENTS[0]].any() == forms  # the short pipe (one pass) forms some or none
    inner = np.concatenate([np.arange(a + 1, b - 1) for a, b in zip(s["p_off"][:-1],
                                                                    s["p_off"][1:],
                                                                    strict=True)])
    for key in ("Hn", "Qn", "Hmax", "Hmin", "pt", "pt_t"):
        w, g = want[key], got[key]
        if key in ("Hn", "Qn"):
            w, g = w[inner], g[inner]
        np.testing.assert_array_equal(g, w, err_msg=key)
