"""Checks of a finished run's pressures: below the vapour pressure, and beyond what the
network can plausibly reach.

* **Vapour.** Without a cavity model the MOC lets the head fall below the vapour head;
  such pressures are not physical (the liquid column separates). The lowest pressure of
  the node envelopes and of every pipe point (``Results.pipe_envelope``) is compared with
  the vapour pressure of water at the run's temperature
  (:func:`hydronet.elements.cavity.vapour_gauge_head`, about -10.1 m at 20 °C).
* **Plausibility.** A pressure above a bound is reported with the element: the sidecar's
  ``[limits] max_pressure_m`` [m of water, gauge] when the network carries one, else twice
  the network's largest steady pressure plus the Joukowsky rise a·V/g of its fastest pipe
  (no single flow stoppage can raise a head by more than a·V/g; doubling the steady
  pressure leaves room for reflections). With a cavity model the Joukowsky term counts
  twice: two liquid columns rejoining after a column separation can close at up to twice
  the flow velocity (the short pulses above the Joukowsky head of column-separation
  experiments, Bergant, Simpson & Tijsseling, J. Fluids Struct. 22, 2006). Results
  beyond it point to a bad input (a closure of a main, a unit error) or an unrealistic
  scenario.

Each check gives one warning naming the worst place; :func:`check_run` returns the
messages too.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from hydronet.elements import cavity as cavity_law
from hydronet.errors import InputError, PlausibilityWarning, VapourWarning
from hydronet.units import G

LIMITS_TABLE = "limits"  # the sidecar table
MAX_PRESSURE_KEY = "max_pressure_m"  # its key: the highest plausible pressure [m gauge]


def check_run(net, state, res, cavitation: str | None, temperature: float,
              stacklevel: int = 3) -> list[str]:
    """Warn (VapourWarning, PlausibilityWarning) about ``res``'s pressures; return the
    messages. ``state`` is the run's steady state; no vapour check when a cavity model
    ran (it holds heads at the vapour head itself)."""
    issued = []
    if not cavitation:
        text = vapour_issue(net, res, temperature)
        if text:
            warnings.warn(text, VapourWarning, stacklevel=stacklevel)
            issued.append(text)
    bound, basis = pressure_bound(net, state, bool(cavitation))
    text = overpressure_issue(net, res, bound, basis)
    if text:
        warnings.warn(text, PlausibilityWarning, stacklevel=stacklevel)
        issued.append(text)
    return issued


def vapour_issue(net, res, temperature: float) -> str | None:
    """A message naming the lowest pressure below the vapour pressure, or None."""
    hv = cavity_law.vapour_gauge_head(temperature)
    env = res.envelope[net.nodes.loc[res.envelope.index, "type"] != "reservoir"]
    pipes = res.pipe_envelope
    low_nodes = env.index[env["pressure_min"] < hv]
    low_pipes = pipes.index[pipes["pressure_min"] < hv] if len(pipes) else []
    if not len(low_nodes) and not len(low_pipes):
        return None
    node_min = env["pressure_min"].min() if len(env) else math.inf
    pipe_min = pipes["pressure_min"].min() if len(pipes) else math.inf
    if node_min <= pipe_min:
        node = env["pressure_min"].idxmin()
        place = f"node {node!r} (t = {env.at[node, 't_pressure_min']:.4g} s)"
        worst = node_min
    else:
        pipe = pipes["pressure_min"].idxmin()
        x = float(pipes.at[pipe, "x_pressure_min"])
        start = net.pipes.at[pipe, "start"]
        place = f"pipe {pipe!r}, {x:.4g} m from its start node {start!r}"
        worst = pipe_min
    return (f"{net.name}: the pressure fell below the vapour pressure ({hv:.2f} m gauge at "
            f"{temperature:g} °C) at {len(low_nodes)} nodes and in {len(low_pipes)} pipes; "
            f"worst {hv - worst:.1f} m below it ({worst:.1f} m) at {place}. The run modelled "
            f"no column separation, so these heads are not physical: rerun with "
            f"cavitation=\"dvcm\" (CLI --cavitation dvcm)")


def pressure_bound(net, state, cavitation: bool = False) -> tuple[float, str]:
    """(highest plausible pressure [m gauge], what it is based on) for ``net``; with
    ``cavitation`` the Joukowsky term counts twice (see the module docstring)."""
    limits = net.options.get(LIMITS_TABLE, {})
    if MAX_PRESSURE_KEY in limits:
        value = limits[MAX_PRESSURE_KEY]
        try:
            value = float(value)
        except (TypeError, ValueError):
            value = math.nan
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(f"{net.name} sidecar: [{LIMITS_TABLE}] {MAX_PRESSURE_KEY} must "
                             f"be a positive number of m (gauge), got {limits[MAX_PRESSURE_KEY]!r}")
        return value, f"the sidecar's [{LIMITS_TABLE}] {MAX_PRESSURE_KEY} = {value:g} m"
    nodes = net.nodes.index[net.nodes["type"] != "reservoir"]
    pressure = state.head[nodes] - net.nodes.loc[nodes, "elevation"]
    p_max = float(pressure.max()) if len(pressure) else 0.0
    p_node = pressure.idxmax() if len(pressure) else None
    pipes = net.pipes
    area = math.pi * pipes["diameter"].to_numpy() ** 2 / 4.0
    speed = np.abs(state.flow[pipes.index].to_numpy()) / area
    joukowsky, fastest, v = 0.0, None, 0.0
    if len(pipes):
        i = int(np.argmax(speed))
        fastest, v = pipes.index[i], float(speed[i])
        joukowsky = float(pipes["wave_speed"].iloc[i]) * v / G
    rises = 2 if cavitation else 1
    bound = 2.0 * max(p_max, 0.0) + rises * joukowsky
    basis = (f"twice the largest steady pressure ({p_max:.1f} m at node {p_node!r}) plus "
             f"{'twice ' if cavitation else ''}the Joukowsky rise a·V/g = {joukowsky:.1f} m "
             f"of the fastest pipe {fastest!r} (V = {v:.2f} m/s"
             f"{'; columns rejoining after a separation' if cavitation else ''}); set "
             f"[{LIMITS_TABLE}] {MAX_PRESSURE_KEY} in the sidecar to give the network's "
             f"rating instead")
    return bound, basis


def overpressure_issue(net, res, bound: float, basis: str) -> str | None:
    """A message naming the highest pressure above ``bound`` [m gauge], or None."""
    env = res.envelope[net.nodes.loc[res.envelope.index, "type"] != "reservoir"]
    pipes = res.pipe_envelope
    node_max = env["pressure_max"].max() if len(env) else -math.inf
    pipe_max = pipes["pressure_max"].max() if len(pipes) else -math.inf
    worst = max(node_max, pipe_max)
    if not worst > bound:
        return None
    if node_max >= pipe_max:
        node = env["pressure_max"].idxmax()
        place = f"node {node!r} (t = {env.at[node, 't_pressure_max']:.4g} s)"
    else:
        pipe = pipes["pressure_max"].idxmax()
        x = float(pipes.at[pipe, "x_pressure_max"])
        place = f"pipe {pipe!r}, {x:.4g} m from its start node {net.pipes.at[pipe, 'start']!r}"
    nodes = int((env["pressure_max"] > bound).sum())
    pipes_over = int((pipes["pressure_max"] > bound).sum()) if len(pipes) else 0
    return (f"{net.name}: a pressure of {worst:.1f} m at {place} exceeds the plausible "
            f"bound of {bound:.1f} m ({basis}); {nodes} nodes and {pipes_over} pipes exceed "
            f"it. Check the event (closing a main, a wrong unit) and the network's data")
