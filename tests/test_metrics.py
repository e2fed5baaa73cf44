"""Response metrics (hydronet.transient.metrics) on analytic signals."""

import numpy as np
import pandas as pd

from hydronet.transient.metrics import oscillation


def test_oscillation_of_a_growing_sine():
    """y = 1 + 1e-3·e^{σt}·sin(2πft), σ = 2.5 1/s, f = 7 Hz, sampled at 1 ms: frequency
    within 1.5 % (crossings land on the 1 ms grid: the 71.4 ms half period is known to one
    sample) and growth within 2 % (peaks sit up to half a sample off the true crests)."""
    t = np.arange(0.0, 1.0, 0.001)
    y = pd.Series(1.0 + 1e-3 * np.exp(2.5 * t) * np.sin(2 * np.pi * 7.0 * t), index=t)
    found = oscillation(y, 0.1, 0.9)
    assert abs(found.frequency_hz - 7.0) < 0.015 * 7.0
    assert abs(found.growth_rate - 2.5) < 0.02 * 2.5


def test_a_flat_signal_has_no_oscillation():
    t = np.arange(0.0, 1.0, 0.01)
    found = oscillation(pd.Series(np.full_like(t, 3.0), index=t), 0.0, 1.0)
    assert np.isnan(found.frequency_hz) and found.growth_rate == 0.0
