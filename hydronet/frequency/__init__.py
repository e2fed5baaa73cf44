"""Frequency domain: pipe transfer matrices (seed eq. 13) -> nodal admittance -> impedance,
frequency response, resonances and the stability of pilot valves where they are installed."""

from hydronet.frequency.admittance import NetworkAdmittance
from hydronet.frequency.response import frequency_response, impedance, resonances

__all__ = ["NetworkAdmittance", "frequency_response", "impedance", "resonances"]
