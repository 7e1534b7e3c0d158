"""Local observability Gramian (2.21) from the variational equations.

For the nominal trajectory x_d(t) of ẋ = f(x, u, t), y = h(x, u, t) from x₀, the state
transition matrix Φ(t) of the linearisation (2.5) solves the variational equation
Φ̇ = F(t) Φ, Φ(0) = I with F = ∂f/∂x along x_d, and

    W_o(x_d) = ∫₀^T Φᵀ(t) Hᵀ(t) H(t) Φ(t) dt,    H = ∂h/∂x along x_d            (2.21)

Here the trajectory and Φ are integrated together, as one augmented ``System`` with the
n + n² states (x, Φ) whose right-hand side (f, F(x, u, t) Φ) and output H(x, u, t) Φ are
sympy expressions compiled to a Rust tape; the integrator is the same batched RK4 or
Dormand–Prince as every simulation. The integral uses the trapezoid rule on the output grid
0, dt, ..., t_final, the quadrature of the empirical Gramian (2.30) (DESIGN.md, "Numerical
conventions"), and is accumulated in Rust while integrating (``obscore::gramian::output_gram``):
the trajectory HΦ is never stored. With RK4 (fixed steps), the integrator applied to the
variational equations is the derivative of the integrator applied to the trajectory, so the
empirical Gramian with central differences on the same grid converges to this one as O(ε²)
with no discretisation term in the difference; the grid only sets how close both are to the
exact integral.
"""

from __future__ import annotations

from typing import Any, Unpack

import numpy as np
import sympy as sp

from obsrs import _obscore
from obsrs.batch import batch_states, param_matrix
from obsrs.gramians import (
    GramianResult,
    _split_flag,
    gramian_result,
    output_labels,
    run_batch,
    state_labels,
)
from obsrs.inputs import Signal, UInput
from obsrs.simulation import (
    Integrator,
    integrates,
    run,
    run_spec,
)
from obsrs.system import System

__all__ = ["local_observability_gramian", "variational_system"]


def variational_system(system: System) -> System:
    """Build the augmented system (x, Φ) of the variational equations (2.5), (2.21).

    States: the system's states followed by Φ row-major (Φ[i, j] is state ``n + i·n + j``);
    right-hand side ``(f(x, u, t), F(x, u, t) Φ)``; outputs ``H(x, u, t) Φ`` row-major (output
    ``k·n + j`` is ``(HΦ)[k, j]``). Inputs, parameters (with the current values) and time are the
    system's. Start it from ``(x₀, vec(I))``.

    Parameters
    ----------
    system : System
        A sympy-described system.

    Returns
    -------
    System
        The augmented system, built once per system (in :meth:`System.cached`, shared by the
        :meth:`System.with_params` copies and kept by pickling) and given the system's current
        parameter values.

    Raises
    ------
    ValueError
        When ``system`` is not an :class:`obsrs.System`.

    Examples
    --------
    >>> import obsrs
    >>> s = obsrs.System("x", ["-x**2"], ["x"])
    >>> aug = variational_system(s)
    >>> aug.n_states, [str(e) for e in aug.f]
    (2, ['-x**2', '-2*Phi_0_0*x'])
    >>> variational_system(s) is aug
    True
    """
    if not isinstance(system, System):
        raise ValueError(
            "the variational equations need an obsrs.System (sympy-described); got "
            f"{type(system).__name__}"
        )

    def build() -> System:
        n = system.n_states
        taken = {s.name for s in (*system.states, *system.inputs, *system.param_symbols)}
        if system.time is not None:
            taken.add(system.time.name)
        prefix = "Phi"
        while any(name.startswith(prefix) for name in taken):
            prefix = "_" + prefix
        phi = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"{prefix}_{i}_{j}"))
        F = system.jacobian()
        H = system.output_jacobian()
        dphi = F * phi
        hphi = H * phi
        return System(
            [*system.states, *phi],
            [*system.f, *dphi],
            list(hphi),
            inputs=system.inputs,
            params=dict(zip(system.param_symbols, system.param_values.tolist(), strict=True)),
            time=system.time,
        )

    aug = system.cached("variational_system", build)
    return aug.with_params(**system.params) if system.param_symbols else aug


@integrates
def local_observability_gramian(
    system: System,
    x0: Any,
    t_final: float,
    dt: float,
    *,
    u: UInput = None,
    split: bool = False,
    running: bool = False,
    params: Any = None,
    executor: Any = None,
    per_output: bool | None = None,
    **integrator: Unpack[Integrator],
) -> GramianResult:
    """Local observability Gramian (2.21) along the trajectory from ``x0`` under ``u``.

    W = ∫₀^T Φᵀ Hᵀ H Φ dt, with Φ̇ = F Φ, Φ(0) = I integrated in Rust together with the
    trajectory (:func:`variational_system`), trapezoid quadrature on the grid 0, dt, ...,
    t_final, accumulated while integrating (no trajectory is stored). It is the limit ε → 0 of
    the empirical Gramian (2.30) :func:`obsrs.empirical_observability_gramian` with the same
    grid and integrator, and for a linear system it is the exact Gramian (2.20) up to the
    quadrature error O(dt²).

    Parameters
    ----------
    system : System
        An ``obsrs.System``.
    x0 : array_like, shape (n,) or (B, n)
        Initial state, or a batch of B (one Gramian each, all integrated in one call; the
        result has a leading batch axis, see :mod:`obsrs.batch`).
    t_final, dt : float
        Horizon and output grid spacing.
    u : optional
        The nominal input as for :func:`obsrs.simulate`: None, a constant, a
        :class:`obsrs.Signal`, or a callable ``u(t, x)`` (called with the nominal states only).
        A callable is an open-loop signal here: the perturbation δx does not feed back through
        it. To linearise a feedback law, substitute it first with
        :meth:`obsrs.System.closed_loop`; the variational equations then include it.
    split : bool, optional
        Also compute the per-output Gramians (p, n, n) with W = Σ_k W_k (6.9).
    running : bool, optional
        Also keep W(t_k) on the grid, (N, n, n) (or (N, p, n, n) with ``split``).
    params : array_like (B, q) or mapping, optional
        Parameters per batch member, as for :func:`obsrs.empirical_observability_gramian`.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Run the batch there in chunks; bitwise the result without it.
    method, rtol, atol, substeps, max_steps, times
        The integrator keywords of :func:`obsrs.simulate` (with ``"dopri5"`` the step adapts
        to the augmented state, trajectory and Φ together).
    per_output : bool, optional
        Deprecated name of ``split``.

    Returns
    -------
    GramianResult
        With ``kind="local"``.

    Raises
    ------
    ValueError
        On a non-System, bad shapes or options.
    obsrs.IntegrationError
        When the trajectory or Φ leaves the finite numbers.

    Examples
    --------
    For ẋ = −x, y = x the local Gramian is ∫₀^T e^{−2t} dt:

    >>> import numpy as np, obsrs
    >>> s = obsrs.System("x", ["-x"], ["x"])
    >>> W = obsrs.local_observability_gramian(s, [1.0], 2.0, 1e-3)
    >>> bool(np.isclose(W[0, 0], (1 - np.exp(-4.0)) / 2, rtol=1e-6))
    True
    """
    split = _split_flag(split, per_output, "per_output")
    aug = variational_system(system)
    n = system.n_states
    xb, single = batch_states("x0", x0, n)
    pm = param_matrix(system, params, None if single else xb.shape[0])
    if callable(u) and not isinstance(u, Signal):
        user = u

        def u_aug(t: float, z: np.ndarray) -> Any:
            return user(t, np.ascontiguousarray(z[:, :n]))

        u_run: UInput = u_aug
    else:
        u_run = u
    spec = run_spec(aug, t_final, dt, u_run, **integrator)
    # W = Σ_k w_k (HΦ)_kᵀ (HΦ)_k over the grid, the outputs HΦ read as a p × n matrix
    batch = None
    if single and pm is None and executor is None:
        z0 = np.concatenate([xb[0], np.eye(n).ravel()])
        out = run(_obscore.output_gram, aug.dynamics, z0, n, split, bool(running), spec)
    else:
        if single:
            xb = np.repeat(xb, 1 if pm is None else pm.shape[0], axis=0)
        batch = xb.shape[0]
        z0 = np.hstack([xb, np.tile(np.eye(n).ravel(), (batch, 1))])
        args = (n, split, bool(running))
        out = run_batch(
            "output_gram_batch", aug, z0, pm, args, spec, per_member=1, executor=executor
        )
    return gramian_result(
        out,
        kind="local",
        directions=range(n),
        labels=state_labels(system),
        channels=output_labels(system),
        eps=(),
        method=integrator["method"],
        split=split,
        running=bool(running),
        batch=batch,
    )
