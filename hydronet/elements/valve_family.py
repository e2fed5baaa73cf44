"""The valve family of the component catalogue: how each model turns stem travel into a
relative flow area.

Every catalogued valve reduces, at a stem position s (0 shut, 1 fully open), to the loss
law of :mod:`hydronet.elements.valve` with the *relative flow coefficient*

    τ(s) = Cv(s) / Cv(1) = sqrt(K(1) / K(s)),

where K is the loss coefficient referenced to the bore velocity (h = K V² / 2g). So a card
gives either a table of K against opening or an inherent characteristic, and the engine
moves the stem at the actuator's speed and looks τ up along the valve's own curve.

Models and their keys (SI; ``*_s`` seconds, ``*_m`` metres):

``gate``, ``ball``, ``butterfly``  a table ``[curve] opening = [...]`` (relative stem
    travel; for quarter-turn valves the relative rotation, 1 = fully open) and
    ``loss_coefficient = [...]``, with ``source``.
``globe``  ``trim = "linear" | "equal-percentage" | "quick-opening"``,
    ``full_open_loss_coefficient``, and for equal-percentage ``rangeability`` R:
    inherent characteristics of IEC 60534-2-4 / ISA-75.11: linear τ = s,
    equal-percentage τ = R^(s-1), quick-opening τ = sqrt(s); all with τ(0) = 0.
``check``  ``full_open_loss_coefficient`` and ``closing_time_s`` (0: shuts the step the
    flow reverses; > 0: the disc travels shut over that time once the flow reverses).
``francis_turbine``  not a valve: a turbine card put on an EPANET GPV or TCV
    (:mod:`hydronet.elements.turbine`: rating, inertia and its hill chart by gate).

Every model takes ``stroke_time_s`` (full stroke, shut to open, at the actuator's speed;
used by ``close_valve(..., law="card")``) and optionally ``diameter_m`` (default: the
link's diameter).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydronet.elements import pilot_valve as pv
from hydronet.elements import surge_devices, turbine
from hydronet.elements.valve import loss_resistance

TABLE_MODELS = ("gate", "ball", "butterfly")
TRIMS = ("linear", "equal-percentage", "quick-opening")
MODELS = (*TABLE_MODELS, "globe", "check")
CURVE_SAMPLES = 2001  # points on which a card's τ(s) is tabulated (Δs = 5e-4)


@dataclass(frozen=True)
class ValveCurve:
    """τ(s) of one valve: relative flow coefficient against relative stem position."""

    position: np.ndarray  # s, increasing from 0 to 1
    tau: np.ndarray  # τ(s), τ(1) = 1
    full_open_loss: float  # K at s = 1 [-]

    def tau_at(self, s):
        """τ at stem position(s) s (clipped to [0, 1])."""
        return np.interp(np.clip(s, 0.0, 1.0), self.position, self.tau)

    def position_at(self, tau: float) -> float:
        """The stem position that gives relative flow coefficient τ (τ(s) is increasing)."""
        return float(np.interp(tau, self.tau, self.position))

    def loss_coefficient(self, s):
        """K(s) = K(1) / τ(s)² (infinite when shut)."""
        t = self.tau_at(s)
        with np.errstate(divide="ignore"):
            return self.full_open_loss / np.square(t)


def table_curve(opening, loss_coefficient) -> ValveCurve:
    """τ(s) from a table of K against opening: interpolated in log K between the points,
    shut (τ = 0) at s = 0; beyond the last point K stays at its last value."""
    s = np.asarray(opening, dtype=float)
    k = np.asarray(loss_coefficient, dtype=float)
    order = np.argsort(s)
    s, k = s[order], k[order]
    grid = np.linspace(0.0, 1.0, CURVE_SAMPLES)
    logk = np.interp(grid, s, np.log(k))
    k_full = float(np.exp(np.interp(1.0, s, np.log(k))))
    tau = np.sqrt(k_full / np.exp(logk))
    below = grid < s[0]  # from the first tabulated opening down to shut: τ falls linearly
    tau[below] = tau[~below][0] * grid[below] / s[0]
    return ValveCurve(grid, np.minimum(tau / tau[-1], 1.0), k_full)


def trim_curve(trim: str, full_open_loss: float, rangeability: float = 50.0) -> ValveCurve:
    """τ(s) of a globe valve's inherent characteristic (IEC 60534-2-4)."""
    s = np.linspace(0.0, 1.0, CURVE_SAMPLES)
    if trim == "linear":
        tau = s.copy()
    elif trim == "equal-percentage":
        tau = rangeability ** (s - 1.0)
        tau[0] = 0.0  # a real plug shuts; the characteristic holds down to s = 1/CURVE_SAMPLES
    elif trim == "quick-opening":
        tau = np.sqrt(s)
    else:
        raise ValueError(f"unknown trim {trim!r}")
    return ValveCurve(s, tau, full_open_loss)


def full_open_resistance(curve: ValveCurve, diameter: float) -> float:
    """k_full = K(1) / (2 g A²) [s²/m⁵] of a valve of bore ``diameter`` [m]."""
    return loss_resistance(curve.full_open_loss, diameter)


# Card keys of each model: key -> (type, minimum, maximum, required). Shared keys first.
_COMMON = {
    "stroke_time_s": (float, 0.0, 1.0e5, True),
    "diameter_m": (float, 1.0e-3, 10.0, False),
}
SCHEMA: dict[str, dict[str, tuple]] = {
    **{m: {**_COMMON, "curve.opening": (list, 0.0, 1.0, True),
           "curve.loss_coefficient": (list, 0.0, 1.0e9, True)} for m in TABLE_MODELS},
    "globe": {**_COMMON, "trim": (str, None, None, True),
              "full_open_loss_coefficient": (float, 0.01, 1.0e4, True),
              "rangeability": (float, 2.0, 1000.0, False)},
    "check": {**_COMMON, "full_open_loss_coefficient": (float, 0.0, 1.0e4, True),
              "closing_time_s": (float, 0.0, 100.0, True)},
}


def _pilot_schema() -> dict:
    keys = {k: (float, lo, hi, True) for k, (_, lo, hi) in pv.CARD_KEYS.items()}
    keys |= {k: (kind, lo, hi, False) for k, (kind, lo, hi) in pv.PORT_KEYS.items()}
    fcv = {k: (float, lo, hi, True) for k, (_, lo, hi) in pv.FCV_KEYS.items()}
    return {"pilot_fcv": {**keys, **fcv}, "pilot_prv": dict(keys)}


SCHEMA.update(_pilot_schema())
PILOT_MODELS = ("pilot_fcv", "pilot_prv")


def _device_schema() -> dict:
    return dict(surge_devices.CARD_KEYS)


SCHEMA.update(_device_schema())  # surge devices at nodes (hydronet.elements.surge_devices)
DEVICE_MODELS = tuple(_device_schema())


def _turbine_schema() -> dict:
    return dict(turbine.SCHEMA)


SCHEMA.update(_turbine_schema())  # turbines on EPANET valve links (hydronet.elements.turbine)
TURBINE_MODELS = tuple(_turbine_schema())


def curve_of(model: str, params: dict) -> ValveCurve:
    """The τ(s) curve of a validated card's parameters."""
    if model in TABLE_MODELS:
        return table_curve(params["curve.opening"], params["curve.loss_coefficient"])
    if model == "globe":
        return trim_curve(params["trim"], params["full_open_loss_coefficient"],
                          params.get("rangeability", 50.0))
    if model == "check":  # a disc that swings shut: flow area linear in its travel
        return ValveCurve(np.linspace(0.0, 1.0, CURVE_SAMPLES),
                          np.linspace(0.0, 1.0, CURVE_SAMPLES),
                          params["full_open_loss_coefficient"])
    raise ValueError(f"unknown valve model {model!r}")
