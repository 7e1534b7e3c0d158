"""obsrs: observability-based analysis and design of nonlinear systems and networks.

The method follows Alaeddini, *Observability-Based Approach to Design, Analysis and
Optimization of Dynamical Systems*; equation numbers in docstrings refer to it.
"""

from __future__ import annotations

from obsrs import errors, linear, measures, models
from obsrs.errors import IntegrationError, ModelFileError, SolverError
from obsrs.gramians import (
    GramianResult,
    empirical_controllability_gramian,
    empirical_observability_gramian,
    time_grid,
)
from obsrs.inputs import Signal
from obsrs.local import local_observability_gramian
from obsrs.simulation import SimulationResult, simulate
from obsrs.system import System

__version__ = "0.1.0"

# submodules imported on first use (they pull in cvxpy, networkx, matplotlib or large sympy
# machinery); `obsrs.apps` is a deprecated alias of `obsrs.experiments` and `obsrs.network`
_LAZY = (
    "analyze",
    "apps",
    "cli_analyze",
    "control",
    "estimation",
    "experiments",
    "graph",
    "lie",
    "model_library",
    "modelfile",
    "network",
    "plotting",
    "reduction",
    "robot",
)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return importlib.import_module(f"obsrs.{name}")
    raise AttributeError(f"module 'obsrs' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "analyze",
    "GramianResult",
    "IntegrationError",
    "ModelFileError",
    "SolverError",
    "Signal",
    "SimulationResult",
    "System",
    "control",
    "empirical_controllability_gramian",
    "empirical_observability_gramian",
    "errors",
    "estimation",
    "experiments",
    "graph",
    "lie",
    "linear",
    "local_observability_gramian",
    "measures",
    "model_library",
    "modelfile",
    "models",
    "network",
    "plotting",
    "reduction",
    "robot",
    "simulate",
    "time_grid",
]
