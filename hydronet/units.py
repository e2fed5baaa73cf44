"""Unit conversions at the edges. Physics inside hydronet is SI only.

Heads are metres of water, flows m³/s, pressures Pa where physical.

Unit systems for what a user reads (tables, summaries, the CLI): ``"SI"`` shows the
internal units unchanged (lengths and heads in m, pressures in m of water gauge, flows in
m³/s, velocities in m/s, volumes in m³); ``"US"`` shows US customary units (ft, psi, gpm,
ft/s, ft³). :func:`to_system` and :func:`from_system` convert a value of a quantity
between SI and a system; :func:`system_of_flow_units` gives the system an EPANET file's
own ``Units`` (its flow units) implies. The exact definitions used (NIST SP 811):
1 ft = 0.3048 m, 1 US gallon = 231 in³ = 3.785411784e-3 m³, 1 psi = 1 lbf/in² =
0.45359237 kg × 9.80665 m/s² / (0.0254 m)²; a pressure head h [m of water] is the pressure
ρ·g·h with ρ = :data:`RHO_WATER` and g = :data:`G`.
"""

from __future__ import annotations

import numpy as np

from hydronet.errors import InputError

G = 9.80665  # standard gravity [m/s²]
RHO_WATER = 998.2  # density of water at 20 °C [kg/m³]
P_ATM = 101_325.0  # Pa, the standard atmosphere (the datum of gauge pressures)

FOOT = 0.3048  # m, exact
US_GALLON = 231.0 * 0.0254 ** 3  # m³, exact (3.785411784e-3)
PSI = 0.45359237 * G / 0.0254 ** 2  # Pa, exact (6894.757293168...)
MINUTE = 60.0  # s

SYSTEMS = ("SI", "US")
# EPANET's flow units (the .inp's [OPTIONS] Units) and the system each implies
US_FLOW_UNITS = ("CFS", "GPM", "MGD", "IMGD", "AFD")
SI_FLOW_UNITS = ("LPS", "LPM", "MLD", "CMH", "CMD", "CMS")

# quantity -> (SI label, US label, factor: value in US = value in SI * factor)
QUANTITIES: dict[str, tuple[str, str, float]] = {
    "length": ("m", "ft", 1.0 / FOOT),
    "head": ("m", "ft", 1.0 / FOOT),
    "pressure": ("m", "psi", RHO_WATER * G / PSI),  # m of water (gauge) -> psi (gauge)
    "flow": ("m³/s", "gpm", MINUTE / US_GALLON),
    "velocity": ("m/s", "ft/s", 1.0 / FOOT),
    "volume": ("m³", "ft³", 1.0 / FOOT ** 3),
    "time": ("s", "s", 1.0),
}


def t_per_h_to_m3_per_s(q: float, rho: float = RHO_WATER) -> float:
    """Mass flow in tonnes per hour to volume flow [m³/s]."""
    return q * 1000.0 / rho / 3600.0


def m3_per_s_to_t_per_h(q: float, rho: float = RHO_WATER) -> float:
    """Volume flow [m³/s] to mass flow in tonnes per hour."""
    return q * rho * 3600.0 / 1000.0


def mpa_to_head(p: float, rho: float = RHO_WATER) -> float:
    """Gauge pressure in MPa to pressure head [m of water]."""
    return p * 1.0e6 / (rho * G)


def head_to_mpa(h: float, rho: float = RHO_WATER) -> float:
    """Pressure head [m of water] to gauge pressure in MPa."""
    return h * rho * G / 1.0e6


def system(units: str) -> str:
    """The unit system ``units`` names: ``"SI"`` or ``"US"`` (any case); InputError
    otherwise."""
    text = str(units).strip().upper() if isinstance(units, str) else None
    if text not in SYSTEMS:
        raise InputError(f"units must be 'SI' or 'US', got {units!r}")
    return text


def system_of_flow_units(flow_units: str | None) -> str:
    """The system an EPANET file's flow units imply: ``"US"`` for CFS, GPM, MGD, IMGD and
    AFD, ``"SI"`` for the metric ones and when unknown (None)."""
    name = str(flow_units or "").upper().split(".")[-1]  # wntr's FlowUnits.GPM -> GPM
    return "US" if name in US_FLOW_UNITS else "SI"


def factor(quantity: str, units: str) -> float:
    """Multiplier from SI to ``units`` for ``quantity`` (one of :data:`QUANTITIES`)."""
    if quantity not in QUANTITIES:
        raise InputError(f"unknown quantity {quantity!r}; expected one of "
                         f"{', '.join(QUANTITIES)}")
    return 1.0 if system(units) == "SI" else QUANTITIES[quantity][2]


def label(quantity: str, units: str) -> str:
    """The unit a value of ``quantity`` is shown in under ``units`` (``"psi"``, ``"m"``)."""
    factor(quantity, units)  # checks both
    return QUANTITIES[quantity][0 if system(units) == "SI" else 1]


def to_system(value, quantity: str, units: str):
    """``value`` (SI; a number, array, Series or DataFrame) of ``quantity`` in ``units``."""
    f = factor(quantity, units)
    return value if f == 1.0 else value * f


def from_system(value, quantity: str, units: str):
    """``value`` of ``quantity`` given in ``units``, back in SI."""
    f = factor(quantity, units)
    return value if f == 1.0 else value / f


def convert_columns(frame, quantities: dict[str, str], units: str):
    """A copy of the DataFrame ``frame`` with each column named in ``quantities`` (column
    -> quantity) converted from SI to ``units``; ``frame.attrs["units"]`` maps every
    converted column to its unit label."""
    out = frame.copy()
    labels = {}
    for column, quantity in quantities.items():
        if column in out.columns:
            if system(units) != "SI":
                out[column] = np.asarray(out[column], dtype=float) * factor(quantity, units)
            labels[column] = label(quantity, units)
    out.attrs["units"] = labels
    return out
