"""Step-response figures of a simulated signal (the source paper's evaluation indexes).

For a signal y(t) after a step at t_step:

* stable value: the mean of y over the last ``tail`` seconds of the run;
* peak: the largest value of y after the step;
* response time: the time from the step until y enters the band stable·(1 ± band) and
  stays in it to the end of the run (the paper's y1, with a ±5 % band).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class StepResponse:
    """Response time [s], peak and stable value (units of the signal)."""

    response_time: float
    peak: float
    stable: float


def step_response(signal: pd.Series, t_step: float, band: float = 0.05,
                  tail: float = 0.5) -> StepResponse:
    """Step-response figures of ``signal`` (indexed by time [s]) after ``t_step`` [s]."""
    after = signal[signal.index >= t_step]
    t = after.index.to_numpy()
    y = after.to_numpy()
    stable = float(y[t >= t[-1] - tail].mean())
    outside = np.abs(y - stable) > band * abs(stable)
    if not outside.any():
        response = 0.0
    else:
        last_out = np.flatnonzero(outside)[-1]
        response = float(t[min(last_out + 1, len(t) - 1)] - t_step)
    return StepResponse(response_time=response, peak=float(y.max()), stable=stable)


@dataclass(frozen=True)
class Oscillation:
    """Frequency [Hz] and exponential growth rate [1/s] (< 0: decay) of an oscillation."""

    frequency_hz: float
    growth_rate: float


def oscillation(signal: pd.Series, t0: float, t1: float) -> Oscillation:
    """The oscillation of ``signal`` (indexed by time [s]) about its first value, fitted in
    t0..t1: frequency from the median spacing of its zero crossings, growth rate from a
    log-linear fit of its peak magnitudes (for comparing a small-signal run with a
    predicted pole). NaN frequency with fewer than four crossings, zero growth without
    peaks."""
    y = (signal - signal.iloc[0]).loc[t0:t1]
    t, v = y.index.to_numpy(), y.to_numpy()
    crossings = t[1:][np.sign(v[1:]) != np.sign(v[:-1])]
    frequency = 1.0 / (2.0 * float(np.median(np.diff(crossings)))) if len(crossings) > 3 \
        else float("nan")
    peaks = [i for i in range(1, len(v) - 1) if abs(v[i]) >= abs(v[i - 1])
             and abs(v[i]) >= abs(v[i + 1]) and v[i] != 0.0]
    growth = float(np.polyfit(t[peaks], np.log(np.abs(v[peaks])), 1)[0]) if peaks else 0.0
    return Oscillation(frequency_hz=frequency, growth_rate=growth)
