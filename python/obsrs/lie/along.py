"""dO along a trajectory: its rows, dO′, |det dO′|, κ(dO′) and the matrix M of Proposition 1.

The rows of dO are compiled once per system to a Rust tape (kept in
:meth:`obsrs.System.cached`) and evaluated in one batch over all the points of a trajectory.
:func:`codistribution_along` simulates the trajectory from x0 (the spine convention of
:func:`obsrs.simulate`); :func:`codistribution_on` evaluates on a trajectory one already has.

Examples
--------
>>> import numpy as np, obsrs
>>> from obsrs.lie import codistribution_along
>>> s = obsrs.System("x1 x2", ["x2", "x1**2"], ["x1"])  # (3.56) under the feedback of (3.40)
>>> a = codistribution_along(s, [0.5, -0.5], 1.0, 0.5)
>>> a.t, a.kappa, a.rank
(array([0. , 0.5, 1. ]), array([1., 1., 1.]), array([2, 2, 2]))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Unpack

import numpy as np
import sympy as sp

from obsrs import _along
from obsrs._fields_eq import ArrayFieldsEq
from obsrs.inputs import jet
from obsrs.lie._setup import prepare
from obsrs.lie.codistribution import RowLabel, observability_codistribution
from obsrs.lie.generic import generic_rank
from obsrs.measures import _tolerance, matrix_condition, matrix_rank
from obsrs.simulation import Integrator, SimulationResult, integrates

__all__ = ["AlongTrajectory", "codistribution_along", "codistribution_on"]


@dataclass(frozen=True, eq=False)
class AlongTrajectory(ArrayFieldsEq):
    """dO along a trajectory, evaluated in Rust at every grid point (Proposition 1).

    Attributes
    ----------
    t : ndarray, shape (N,)
        The grid.
    rows : ndarray, shape (N, R, n)
        All rows of dO, labelled by ``labels``.
    labels : tuple of RowLabel
        The labels of ``rows``.
    truncated : ndarray, shape (N, r, n)
        The rows of dO′ (3.3), the generically independent rows (``truncated_labels``).
    truncated_labels : tuple of RowLabel
        Their labels.
    M : ndarray, shape (N, r, r)
        The Gram matrix M[i, j] = ⟨dL^{i−1}h, dL^{j−1}h⟩ of Proposition 1.
    inner : ndarray, shape (N, R, R)
        The inner products of all rows.
    abs_det : ndarray, shape (N,)
        |det dO′|; NaN unless dO′ is square.
    volume : ndarray, shape (N,)
        sqrt(det M), the parallelepiped volume of the proof of Proposition 1 (= |det dO′| when
        square).
    kappa : ndarray, shape (N,)
        The 2-norm condition number σ_max/σ_min of dO′ (:func:`obsrs.measures.matrix_condition`;
        ``inf`` where dO′ is rank deficient). (3.57) writes λ_max(M)/λ_min(M), which is
        κ(dO′)²: that is ``kappa_M``.
    kappa_M : ndarray, shape (N,)
        κ(dO′)².
    rank : ndarray of int, shape (N,)
        The numerical rank of dO′ (:func:`obsrs.measures.matrix_rank`).
    tol : float or None
        The rank tolerance given; None for the package's rule σ_max · max(r, n) · eps.
    columns : tuple of Symbol
        The columns of the rows.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.lie import codistribution_along
    >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")  # (3.51)
    >>> a = codistribution_along(s, [0.4, -0.3], 1.0, 0.5, u=0.7)
    >>> a.truncated.shape, [str(lab) for lab in a.truncated_labels]
    ((3, 2, 2), ['d(h1)', 'd(L_f h1)'])
    """

    t: np.ndarray
    rows: np.ndarray
    labels: tuple[RowLabel, ...]
    truncated: np.ndarray
    truncated_labels: tuple[RowLabel, ...]
    M: np.ndarray
    inner: np.ndarray
    abs_det: np.ndarray
    volume: np.ndarray
    kappa: np.ndarray
    kappa_M: np.ndarray
    rank: np.ndarray
    tol: float | None
    columns: tuple[sp.Symbol, ...] = ()


def _compiled_rows(system: Any, order: int | None, r: int, seed: int | None) -> tuple:
    """Return the labels of dO, the indices of dO′ among them and the tape of the rows.

    They are built once per system, order and input jet (in the system's cache).
    """

    def build() -> tuple:
        from obsrs.tape import compile_tape

        s = prepare(system, "generic", r, "codistribution_along")
        cod = observability_codistribution(system, order, r)
        gr = generic_rank(system, order, r, seed=seed)
        trunc = [cod.labels.index(lab) for lab in gr.independent_rows if lab in cod.labels]
        inputs = [sym for lev in s.ujet for sym in lev]
        exprs = list(cod.matrix)
        tape = compile_tape(exprs, system.states, inputs, system.param_symbols, system.time)
        return cod.labels, tuple(trunc), cod.matrix.shape, tuple(s.columns), tape

    return system.cached(("lie.codistribution_along", order, r), build)


def codistribution_on(
    system: Any,
    trajectory: Any,
    *,
    u: Any = None,
    t: Any = None,
    order: int | None = None,
    input_derivatives: int = 0,
    tol: float | None = None,
    seed: int | None = None,
) -> AlongTrajectory:
    """Return dO, dO′, |det dO′|, κ(dO′) and M of Proposition 1 at every point of a trajectory.

    The symbolic rows of :func:`obsrs.lie.observability_codistribution` are flattened,
    compiled once per system to a Rust tape and evaluated in one batch over all grid points
    with their times. dO′ are the rows that are independent at a generic point
    (:func:`obsrs.lie.generic_rank`), the same for every seed up to its error bound.

    Parameters
    ----------
    system : obsrs.System
        A sympy-described system.
    trajectory : SimulationResult or array_like, shape (N, n)
        A simulation of one initial state, or the states on a grid with their times ``t``.
    u : optional
        The input on the grid: None (0), a constant, a :class:`obsrs.Signal`, an (N, m) array,
        a callable ``u(t, x)``, or expressions of t and the states (substituted with
        :meth:`obsrs.System.closed_loop`: the rows are then those of the closed loop). With
        ``input_derivatives = r > 0`` the derivatives are :func:`obsrs.inputs.jet`'s (exact
        for constants and Signals, central differences for samples and callables).
    t : array_like, shape (N,), optional
        The times of the rows when ``trajectory`` is an array.
    order : int, optional
        The highest derivative order of dO; default n − 1.
    input_derivatives : int, optional
        r: the input jet u, u̇, ..., u^(r) enters the rows (u^(r+1) = 0).
    tol : float, optional
        Absolute tolerance of the rank of dO′; default the package's rule
        (:func:`obsrs.measures.matrix_rank`).
    seed : int, optional
        Seed of the generic rank that picks dO′.

    Returns
    -------
    AlongTrajectory
        The arrays on the grid.

    Raises
    ------
    ValueError
        For a trajectory or an input of the wrong shape, or a system that is not an
        :class:`obsrs.System`.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.lie import codistribution_on
    >>> s = obsrs.System("x1 x2", ["x2", "x1**2"], ["x1"])
    >>> sim = s.simulate([0.5, -0.5], 1.0, 0.5)
    >>> codistribution_on(s, sim).abs_det
    array([1., 1., 1.])
    """
    tol = _tolerance(tol)
    law = _along.input_law(system, u) if system.n_inputs and u is not None else None
    if law is not None:  # an expression: the rows are the closed loop's
        system, u = _along.closed_loop(system, law), None
    prepare(system, "generic", input_derivatives, "codistribution_along")
    from obsrs.simulation import trajectory_arrays

    ts, xs = trajectory_arrays(system, trajectory, t)
    labels, trunc_idx, (R, n), columns, tape = _compiled_rows(
        system, order, int(input_derivatives), seed
    )
    if system.n_inputs:
        J = jet(u, ts, xs, int(input_derivatives), n_inputs=system.n_inputs)
        U = np.ascontiguousarray(J.reshape(ts.size, -1))
    elif u is not None:
        raise ValueError("u was given but the system has no inputs")
    else:
        U = None
    out = tape.eval(np.ascontiguousarray(ts), np.ascontiguousarray(xs), U, system.param_values)
    rows = np.asarray(out, dtype=float).reshape(ts.size, R, n)
    tr = rows[:, list(trunc_idx), :]
    M = np.einsum("kia,kja->kij", tr, tr)
    inner = np.einsum("kia,kja->kij", rows, rows)
    kappa = np.asarray(matrix_condition(tr, tol), dtype=float).reshape(ts.size)
    rank = np.asarray(matrix_rank(tr, tol)).reshape(ts.size)
    abs_det = np.abs(np.linalg.det(tr)) if tr.shape[1] == n else np.full(ts.size, np.nan)
    volume = np.sqrt(np.clip(np.linalg.det(M), 0, None)) if tr.shape[1] else np.zeros(ts.size)
    return AlongTrajectory(
        t=ts,
        rows=rows,
        labels=labels,
        truncated=tr,
        truncated_labels=tuple(labels[k] for k in trunc_idx),
        M=M,
        inner=inner,
        abs_det=abs_det,
        volume=volume,
        kappa=kappa,
        kappa_M=kappa**2,
        rank=rank.astype(int),
        tol=tol,
        columns=columns,
    )


@integrates
def codistribution_along(
    system: Any,
    x0: Any,
    t_final: float | None = None,
    dt: float | None = None,
    *,
    u: Any = None,
    order: int | None = None,
    input_derivatives: int = 0,
    tol: float | None = None,
    seed: int | None = None,
    t: Any = None,
    params: Any = None,
    **integrator: Unpack[Integrator],
) -> AlongTrajectory | list[AlongTrajectory]:
    """Return dO along the trajectory from x0: dO′, |det dO′|, κ(dO′) and M of Proposition 1.

    Simulates ``system`` from ``x0`` on the grid 0, dt, ..., t_final (or ``times``) under ``u``
    and evaluates :func:`codistribution_on` on the result.

    Parameters
    ----------
    system : obsrs.System
        A sympy-described system.
    x0 : array_like, shape (n,) or (B, n)
        The initial state, or a batch of B: their trajectories are simulated in one call and
        the result is a list of B :class:`AlongTrajectory`, member b the single call's.
    t_final, dt : float
        Horizon and output grid; not needed with ``times``.
    u : optional
        The input of the simulation and of the rows: None, a constant, a
        :class:`obsrs.Signal`, a callable ``u(t, x)`` or expressions of t and the states (the
        closed loop is simulated and analysed).
    order, input_derivatives, tol, seed
        As in :func:`codistribution_on`.
    method, rtol, atol, substeps, max_steps, times
        The integrator keywords of :func:`obsrs.simulate`.
    t : array_like, optional
        Deprecated form only: the times of an array trajectory.
    params : array_like (B, q) or mapping, optional
        Parameters per batch member (:mod:`obsrs.batch`): per-lane values in the simulation,
        and each member's rows evaluated with its own values.

    Returns
    -------
    AlongTrajectory or list of AlongTrajectory
        On the simulation's grid 0, dt, ..., t_final (or ``times``); a list for a batch.

    Raises
    ------
    ValueError
        As :func:`codistribution_on` and :func:`obsrs.simulate`.
    obsrs.IntegrationError
        When the trajectory diverges.

    Notes
    -----
    The earlier form ``codistribution_along(system, trajectory, u)`` (a simulation result or
    an (N, n) array, then the input) still works and warns ``DeprecationWarning``; use
    :func:`codistribution_on` for a trajectory you already have.

    Examples
    --------
    >>> import numpy as np, obsrs
    >>> from obsrs.lie import codistribution_along
    >>> s = obsrs.System("x1 x2 x3", ["-x1", "u2", "x1*u2 + x2*x1"], ["x3"], inputs="u2")
    >>> a = codistribution_along(s, [1.0, 1.0, -1.0], 1.0, 0.05, u=0.5)  # (3.62): |det| = w x1
    >>> bool(abs(a.abs_det[-1] - 0.5 * np.exp(-1.0)) < 1e-6)
    True
    """
    batch = np.ndim(x0) == 2 and t is None and not hasattr(x0, "t")
    if batch and (dt is not None or integrator.get("times") is not None) or params is not None:
        prepare(system, "generic", input_derivatives, "codistribution_along")
        sim, members = _along.nominal_batch(system, x0, t_final, dt, u, params, integrator)
        return [
            codistribution_on(
                sb,
                SimulationResult(t=sim.t, x=sim.x[:, b], y=sim.y[:, b]),
                u=u,
                order=order,
                input_derivatives=input_derivatives,
                tol=tol,
                seed=seed,
            )
            for b, sb in enumerate(members)
        ]
    if _along.is_trajectory(x0, t):
        u = _along.legacy_call("codistribution_along", "codistribution_on", t_final, dt, u)
        return codistribution_on(
            system,
            x0,
            u=u,
            t=t,
            order=order,
            input_derivatives=input_derivatives,
            tol=tol,
            seed=seed,
        )
    prepare(system, "generic", input_derivatives, "codistribution_along")
    sim = _along.nominal_trajectory(system, x0, t_final, dt, u, integrator)
    return codistribution_on(
        system, sim, u=u, order=order, input_derivatives=input_derivatives, tol=tol, seed=seed
    )
