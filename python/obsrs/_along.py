"""The two call forms of the functions evaluated along a trajectory.

:func:`obsrs.lie.codistribution_along` and :func:`obsrs.linear.linearized_observability_matrix`
follow the spine convention ``f(system, x0, t_final, dt, *, u=None, ..., method, rtol, atol,
substeps, max_steps, times)``: they simulate the nominal trajectory from ``x0`` and evaluate
along it. Their evaluation on a trajectory the user already has keeps a name of its own
(``codistribution_on``, ``linearized_observability_matrix_on``). The earlier form
``f(system, trajectory, u)`` is recognised here and still works, with a DeprecationWarning.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from obsrs.inputs import _is_symbolic


def is_trajectory(x0: Any, t: Any) -> bool:
    """Return whether the call has the deprecated form (a trajectory in place of x0).

    That is a simulation result, an (N, n) array of states, or any second argument given with
    the times ``t`` of its rows.
    """
    return t is not None or (hasattr(x0, "t") and hasattr(x0, "x")) or np.ndim(x0) == 2


def legacy_call(name: str, on_name: str, t_final: Any, dt: Any, u: Any) -> Any:
    """Warn about the deprecated form ``name(system, trajectory, u)``; return its ``u``.

    The third positional argument was the input there.
    """
    warnings.warn(
        f"{name}(system, trajectory, u) is deprecated: call {name}(system, x0, t_final, dt, "
        f"u=...) to simulate from x0, or {on_name}(system, trajectory, u=...) on a trajectory "
        "you already have",
        DeprecationWarning,
        stacklevel=3,
    )
    if dt is not None:
        raise TypeError(f"{name}: a trajectory takes no dt; use {on_name}(system, trajectory, ...)")
    if t_final is not None:
        if u is not None:
            raise TypeError(f"{name}: u given both as the third argument and as u=")
        return t_final
    return u


def input_law(system: Any, u: Any) -> list[Any] | None:
    """Return the input as a list of expressions (one per input), or None if it is numeric.

    An input given symbolically (strings or sympy) is a law of t and possibly of the states.
    """
    if not _is_symbolic(u):
        return None
    import sympy as sp

    law = [u] if isinstance(u, (str, sp.Basic)) else list(u)
    if len(law) != system.n_inputs:
        raise ValueError(
            f"u has {len(law)} entries but the system has {system.n_inputs} inputs "
            "(samples on the trajectory's grid must have shape (N, m))"
        )
    return law


def closed_loop(system: Any, law: list[Any]) -> Any:
    """Return ``system.closed_loop(law)``, built once per system and law (in the system's cache).

    The cache is shared by the :meth:`obsrs.System.with_params` copies of a system, so the
    closed loop it holds is given the current parameter values (a copy that shares its tapes).
    """
    key = ("closed_loop", tuple(str(v) for v in law))
    loop = system.cached(key, lambda: system.closed_loop(law))
    return loop.with_params(**system.params) if system.param_symbols else loop


def nominal_trajectory(
    system: Any, x0: Any, t_final: Any, dt: Any, u: Any, integrator: dict[str, Any]
) -> Any:
    """Simulate from ``x0`` under ``u`` (a symbolic law is simulated in closed loop).

    ``integrator`` holds the keywords of :func:`obsrs.simulate` (see
    :func:`obsrs.simulation.integrates`).
    """
    if integrator.get("times") is None and (t_final is None or dt is None):
        raise TypeError("t_final and dt are required (or an explicit grid times=)")
    x = np.asarray(x0, dtype=float)
    if x.shape != (system.n_states,):
        raise ValueError(
            f"x0 has shape {x.shape}, expected ({system.n_states},) (one initial state)"
        )
    law = input_law(system, u) if system.n_inputs else None
    sim_system, sim_u = (closed_loop(system, law), None) if law is not None else (system, u)
    horizon = (1.0 if t_final is None else t_final, 1.0 if dt is None else dt)
    return sim_system.simulate(x, *horizon, u=sim_u, **integrator)


def nominal_batch(
    system: Any, x0: Any, t_final: Any, dt: Any, u: Any, params: Any, integrator: dict[str, Any]
) -> tuple[Any, list[Any]]:
    """Simulate a batch x0 (B, n) in one call (a symbolic law in closed loop).

    Returns the simulation (states (N, B, n)) and the system of each member (its parameters
    from ``params``, see :func:`obsrs.batch.param_matrix`).
    """
    from obsrs.batch import batch_states, param_matrix
    from obsrs.simulation import simulate

    if integrator.get("times") is None and (t_final is None or dt is None):
        raise TypeError("t_final and dt are required (or an explicit grid times=)")
    x, single = batch_states("x0", x0, system.n_states)
    pm = param_matrix(system, params, None if single else x.shape[0])
    if single and pm is not None:
        x = np.repeat(x, pm.shape[0], axis=0)
    law = input_law(system, u) if system.n_inputs else None
    sim_system, sim_u = (closed_loop(system, law), None) if law is not None else (system, u)
    horizon = (1.0 if t_final is None else t_final, 1.0 if dt is None else dt)
    sim = simulate(sim_system, x, *horizon, u=sim_u, params=pm, **integrator)
    if pm is None:
        return sim, [system] * x.shape[0]
    names = list(system.params)
    return sim, [system.with_params(**dict(zip(names, row, strict=True))) for row in pm]
