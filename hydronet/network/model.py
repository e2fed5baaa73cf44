"""`Network`: the networkx graph of an EPANET model and its element tables in SI.

Tables are pandas DataFrames indexed by EPANET id:

``nodes``   type (junction/reservoir/tank), elevation [m], base_demand [m³/s],
            tank geometry [m], x, y
``pipes``   start, end, length [m], diameter [m], roughness, minor_loss [-],
            status (open/closed/cv), wave_speed [m/s]
``pumps``   start, end, curve (list of (Q [m³/s], H [m])), speed [-], status, ...
``valves``  start, end, valve_type, diameter [m], setting, minor_loss [-], status
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import networkx as nx
import pandas as pd

from hydronet.errors import InputError
from hydronet.network.toml_file import did_you_mean


@dataclass
class Network:
    """A water network ready for steady and transient analysis.

    Attributes
    ----------
    name : str
        Name of the network (the .inp file's stem).
    graph : networkx.MultiDiGraph
        Nodes are node ids; edges (start, end, key=link id) carry ``kind``.
    nodes, pipes, pumps, valves : pandas.DataFrame
        Element tables in SI, indexed by EPANET id (see module docstring).
    wn : wntr.network.WaterNetworkModel
        The wntr model the tables were read from; used for the steady state.
    source : Path | None
        The .inp file, when read from one.
    options : dict
        Settings that came from the sidecar TOML: ``pumps`` (pump id -> its data), ``limits``
        (acceptance limits in SI, per node, pipe and group; ``max_pressure_m`` is also the
        plausibility bound; see :mod:`hydronet.network.sidecar`).
    cards : dict
        Catalogue cards assigned to links (link id -> ``catalogue.Card``), from the .inp's
        ``[TAGS]`` or the sidecar's ``[valves.<id>]`` tables.
    devices : dict
        Surge devices at nodes (node id -> (device card id, parameter overrides)), from the
        .inp's ``[TAGS] NODE`` lines or the sidecar's ``[devices.<id>]`` tables;
        ``Transient`` places them.
    """

    name: str
    graph: nx.MultiDiGraph
    nodes: pd.DataFrame
    pipes: pd.DataFrame
    pumps: pd.DataFrame
    valves: pd.DataFrame
    wn: Any
    source: Path | None = None
    options: dict = field(default_factory=dict)
    cards: dict = field(default_factory=dict)
    devices: dict = field(default_factory=dict)

    @property
    def links(self) -> list[str]:
        """All link ids: pipes, pumps, valves (in that order)."""
        return [*self.pipes.index, *self.pumps.index, *self.valves.index]

    def link_kind(self, link_id: str | int) -> str:
        """'pipe', 'pump' or 'valve' for a link id (an integer names the string id it
        spells); raises InputError for an unknown id."""
        link_id = self.link_id(link_id)
        for kind, table in (("pipe", self.pipes), ("pump", self.pumps), ("valve", self.valves)):
            if link_id in table.index:
                return kind
        raise AssertionError(link_id)  # link_id() found it in one of the tables

    def require_node(self, node_id: str | int) -> str:
        """The node id ``node_id`` names (see :meth:`node_id`); InputError naming the
        network if it is not one of its nodes."""
        return self.node_id(node_id)

    def node_id(self, node: str | int) -> str:
        """The string id of a node given as its id or as an integer spelling it
        (``10`` -> ``"10"``); InputError (with a close match) for an unknown id."""
        return _resolve(node, self.nodes.index, "node", self.name)

    def link_id(self, link: str | int) -> str:
        """The string id of a link (pipe, pump or valve) given as its id or as an integer
        spelling it (``335`` -> ``"335"``); InputError for an unknown id."""
        return _resolve(link, self.links, "link", self.name)

    def summary(self) -> str:
        """A short human-readable description: element counts and pipe statistics."""
        kinds = self.nodes["type"].value_counts()
        lines = [
            f"network {self.name}" + (f" ({self.source})" if self.source else ""),
            f"  junctions {kinds.get('junction', 0)}, reservoirs {kinds.get('reservoir', 0)}, "
            f"tanks {kinds.get('tank', 0)}",
            f"  pipes {len(self.pipes)} (check valves {int((self.pipes['status'] == 'cv').sum())},"
            f" closed {int((self.pipes['status'] == 'closed').sum())}), "
            f"pumps {len(self.pumps)}, valves {len(self.valves)}",
        ]
        if len(self.valves):
            counts = self.valves["valve_type"].value_counts()
            lines.append("  valve types " + ", ".join(f"{k} {v}" for k, v in counts.items()))
        if len(self.pipes):
            p = self.pipes
            lines.append(
                f"  pipe length total {p['length'].sum() / 1000:.2f} km, "
                f"min {p['length'].min():.2f} m, max {p['length'].max():.1f} m"
            )
            lines.append(
                f"  diameter {p['diameter'].min() * 1000:.0f}–{p['diameter'].max() * 1000:.0f} mm, "
                f"wave speed {p['wave_speed'].min():.0f}–{p['wave_speed'].max():.0f} m/s"
            )
        return "\n".join(lines)


def _resolve(given, ids, what: str, network: str) -> str:
    """The id of ``ids`` that ``given`` names: itself, or str(given) for an integer
    (EPANET ids are strings; ``net.require_node(10)`` means node "10")."""
    ids = pd.Index(ids)
    if isinstance(given, str) and given in ids:
        return given
    if isinstance(given, numbers.Integral) and not isinstance(given, bool) \
            and str(int(given)) in ids:
        return str(int(given))
    raise InputError(f"{network}: no {what} with id {given!r}"
                     f"{did_you_mean(str(given), ids) if len(ids) < 5000 else ''}")
