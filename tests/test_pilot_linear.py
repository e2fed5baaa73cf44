"""The pilot valve's small-signal model (elements.pilot_valve.linearise) against its own
nonlinear model: the response to a small inlet-pressure step at fixed port pressures."""

import numpy as np
from scipy.linalg import expm

from hydronet.elements import pilot_valve as pv
from hydronet.network.catalogue import catalogue
from hydronet.units import G

CARD = catalogue()["pilot-fcv-dn50"]
P1, P2 = 0.65e6, 0.05e6


def _par():
    return pv.parameters(CARD.model, CARD.params)


def test_linear_step_response_matches_the_nonlinear_model():
    """A 20 Pa inlet step: the main opening's deviation over 0.2 s from the linear model
    (exact matrix exponential) agrees with the nonlinear model marched by backward Euler at
    h = 2 µs within 3 % of its largest value (the remaining difference is the O(h) error
    of backward Euler and the curvature of the laws over a 20 Pa step)."""
    par = _par()
    z0 = pv.equilibrium(P1, P2, par)
    A, B, C, D = pv.linearise(par, z0, P1, P2)
    dp = np.array([20.0, 0.0])
    h, n_steps, every = 2e-6, 100_000, 2_500
    times = np.arange(1, n_steps // every + 1) * every * h
    z = z0.copy()
    nonlinear = []
    for _ in range(len(times)):
        pv.march(z, P1 + dp[0], P2, par, h, every)
        nonlinear.append(z[pv.X] - z0[pv.X])
    nonlinear = np.array(nonlinear)
    # z'(t) = A⁻¹(e^{At} − I)·B·dp for a step at t = 0 from rest
    forced = np.linalg.solve(A, B @ dp)
    linear = np.array([(expm(A * t) @ forced - forced)[pv.X] for t in times])
    scale = np.abs(linear).max()
    assert scale > 0.0
    assert np.abs(nonlinear - linear).max() < 0.03 * scale


def test_static_admittance_conserves_mass_and_matches_finite_differences_of_equilibria():
    """At zero frequency the stamp's two rows are opposite (what enters leaves: the chambers
    hold no water at rest), and its inlet-head slope equals the slope of the equilibrium
    flow of two static solutions 200 Pa apart (within 2 %)."""
    par = _par()
    rho_g = par[pv.RHO] * G
    z0 = pv.equilibrium(P1, P2, par)
    Y0 = pv.nodal_admittance(par, z0, P1, P2, 0.0).real
    assert np.allclose(Y0[0], -Y0[1], rtol=1e-6, atol=1e-12)

    def inflow(p1):
        z = pv.equilibrium(p1, P2, par, z0)
        q1, _ = pv.main_flow(z[pv.X], p1, P2, par)
        return q1 + pv.side_flows(z, p1, P2, par)[0]

    slope = (inflow(P1 + 100.0) - inflow(P1 - 100.0)) / 200.0 * rho_g
    assert abs(Y0[0, 0] - slope) < 0.02 * abs(slope)
