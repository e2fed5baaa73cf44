"""An analytic stand-in for the pilot-valve study, to test and benchmark surrogates.

Four design variables in the paper's units and bounds (its Table 3) and three objectives
shaped like the paper's (response time, peak flow, stable-flow deviation). It is NOT the
valve model: it is a cheap, smooth function of the right size and character, so that the
surrogates' accuracy can be measured on hundreds of fits.

A second-order valve-stem response with natural frequency w = sqrt(k/m) and damping
ratio zeta, where the stiffness k = K1 (main spring) and zeta grows with the diaphragm
area (D1^2) and falls with sqrt(K1 m):

    k    = K1 [N/mm] * 1000                                      [N/m]
    wn   = sqrt(k / m)                                           [rad/s]
    zeta = 0.5 * (D1 / 100 mm)^2 / sqrt((K1 / 12.2 N/mm) (m / 3.2 kg))
    response_s  = (4 / (zeta wn)) * (1 + 0.05 (K2 - 4 N/mm))   2 % settling time  [s]
    peak_t_per_h = 30 t/h * (1 + 0.4 exp(-pi zeta / sqrt(1 - zeta^2)))  overshoot [t/h]
    deviation_t_per_h = sqrt(s^2 + 0.25) with
        s = 0.06 (D1 - 100) - 0.35 (K2 - 4) + 0.2 (K1 - 12.2)   [t/h], a smoothed |s|

Over the box zeta stays within about [0.33, 0.74] (under-damped), so all three are
smooth; the deviation is the mildly non-linear one (a rounded V across the box).
"""

from __future__ import annotations

import numpy as np

from hydronet.optimise.surrogate import as_matrix

VALVE_BOUNDS = {"K1_N_per_mm": (11.2, 13.2), "D1_mm": (90.0, 110.0),
                "m_kg": (2.4, 4.0), "K2_N_per_mm": (2.0, 6.0)}
VALVE_OBJECTIVES = ["response_s", "peak_t_per_h", "deviation_t_per_h"]


def valve_like(X) -> np.ndarray:
    """Objectives (n, 3) of designs X (n, 4) = [K1 N/mm, D1 mm, m kg, K2 N/mm]."""
    X = as_matrix(X, "X", columns=4)
    K1, D1, m, K2 = X.T
    wn = np.sqrt(K1 * 1000.0 / m)
    zeta = 0.5 * (D1 / 100.0) ** 2 / np.sqrt((K1 / 12.2) * (m / 3.2))
    response = 4.0 / (zeta * wn) * (1.0 + 0.05 * (K2 - 4.0))
    peak = 30.0 * (1.0 + 0.4 * np.exp(-np.pi * zeta / np.sqrt(1.0 - zeta ** 2)))
    s = 0.06 * (D1 - 100.0) - 0.35 * (K2 - 4.0) + 0.2 * (K1 - 12.2)
    return np.column_stack([response, peak, np.sqrt(s * s + 0.25)])
