"""Networks: graphs, networked models, per-sensor Gramians, placement and sensitivity.

Chapters 6 and 8 of the dissertation:

- :mod:`obsrs.network.graph`: graphs and their matrices (Section 6.1.1, (6.13)–(6.15));
- :mod:`obsrs.network.models`: :class:`SisNetwork` (8.3), :class:`GoodwinNetwork` (8.28),
  :class:`ConsensusAgents` (6.2)–(6.5) and their factories;
- :mod:`obsrs.network.gramians`: :func:`sensor_gramians`, the split (6.9), (8.5);
- :mod:`obsrs.network.placement`: :func:`place_sensors`, :func:`minimum_sensors` (6.10)–(6.12);
- :mod:`obsrs.network.sensitivity`: the SIS Gramian sensitivity (8.18)–(8.25);
- :mod:`obsrs.network.privacy`: privacy of consensus weights by the Online Newton Step
  (Section 6.3, (6.13)–(6.28)).

Examples
--------
>>> import networkx as nx
>>> from obsrs import network
>>> net = network.sis(nx.path_graph(["a", "b", "c", "d"]), 0.2, 0.5)
>>> Ws = network.sensor_gramians(net, 0.1, 10.0, 0.1)
>>> Ws.candidates, network.place_sensors(Ws, 2).nodes
(('a', 'b', 'c', 'd'), ('a', 'd'))
"""

from __future__ import annotations

from typing import Any

from obsrs.network import graph, models, placement, privacy, sensitivity
from obsrs.network.gramians import SensorGramians, sensor_gramians
from obsrs.network.graph import Graph, as_graph
from obsrs.network.models import (
    ConsensusAgents,
    GoodwinNetwork,
    NetworkModel,
    SisNetwork,
    consensus_agents,
    goodwin,
    goodwin_equilibrium,
    sis,
)
from obsrs.network.placement import (
    PLACEMENT_METHODS,
    MinimumSensors,
    Placement,
    minimum_sensors,
    place_sensors,
    place_sensors_many,
)

__all__ = [
    "PLACEMENT_METHODS",
    "ConsensusAgents",
    "GoodwinNetwork",
    "Graph",
    "MinimumSensors",
    "NetworkModel",
    "Placement",
    "SensorGramians",
    "SisNetwork",
    "as_graph",
    "consensus_agents",
    "goodwin",
    "goodwin_equilibrium",
    "graph",
    "minimum_sensors",
    "models",
    "place_sensors",
    "place_sensors_many",
    "placement",
    "privacy",
    "sensitivity",
    "sensor_gramians",
    "sis",
]


def __getattr__(name: str) -> Any:
    if name == "METHODS":
        return placement._deprecated_methods()
    raise AttributeError(f"module 'obsrs.network' has no attribute {name!r}")
