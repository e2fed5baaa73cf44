"""Frequency domain: pipe transfer matrices (seed eq. 13) -> nodal admittance -> impedance,
frequency response, resonances and the stability of pilot valves where they are installed."""
