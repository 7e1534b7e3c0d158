"""Chapter 3: controls that make a control-affine system observable (active sensing).

For ẋ = f0(x) + Σ_j f_j(x) u_j, y = h(x) (3.1), the rows of dO′ (3.3) depend on the control;
this module builds controls that keep them independent:

- :func:`affine_rows`: dO′'s second row is affine in a constant u, dL_f h = g0 + Σ g_j u_j with
  g_j = h_x ∂f_j/∂x + f_jᵀ ∂²h/∂x² (3.4)–(3.6); :func:`proposition2`, :func:`proposition3`.
- :func:`det_affine` (Theorem 3, n = 2): under u = u_nom(x) + Kx, det dO′ = ξ0 + trace(KΞ)
  (3.14)–(3.15); :func:`min_norm_gain` (Theorem 4) the smallest gain with |det dO′| ≥ ε_o, and
  :func:`det_guard_feedback` the feedback that applies it at every state.
- :func:`min_condition_control` (3.21)–(3.24), Theorems 5–6: the bounded control minimising the
  condition number of dO′ at a point (closed form under Theorem 5's hypothesis), and
  :func:`min_condition_control_along` along a trajectory.
- :func:`mu_functions`, :func:`constant_orthogonalizing_control` (3.25)–(3.31), Lemma 2,
  Proposition 4: the constant control that makes dO′ orthogonal, when one exists.
- :func:`tikhonov_tuning` (3.32)–(3.38): the schedule w(t) added to a nominal control that
  brings the rows of dO′ closest to orthogonal, with the Tikhonov penalty δ‖w‖².
- :func:`orthogonalizing_control_ode` (3.39)–(3.46), Theorem 7: the control as the state of an
  ODE solved with the system.

Conventions. The constructions are symbolic (sympy on :attr:`obsrs.System.drift` and
:attr:`obsrs.System.input_fields`) and compiled to tapes where they are evaluated along
trajectories. Two condition numbers are reported under distinct names: ``kappa`` = σmax/σmin
of dO′, and ``kappa_M`` = λmax(M)/λmin(M) = κ² with M = dO′ dO′ᵀ, the quantity (3.21) and
(3.57) write. The cross product of two plane vectors is a × b = a1 b2 − a2 b1; ‖K‖ in Theorem 4
is the Frobenius norm.

Examples
--------
>>> import obsrs
>>> from obsrs.control.active import det_affine
>>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")  # (3.51)
>>> d = det_affine(s, {"u1": "-2*x2"})
>>> d.xi0, list(d.Xi)
(-4*x1**2 + 4*x2**2, [-8*x1*x2, 4*x1**2 - 4*x2**2])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Unpack

import numpy as np
import sympy as sp

from obsrs._fields_eq import ArrayFieldsEq
from obsrs.inputs import Signal
from obsrs.measures import matrix_condition
from obsrs.simulation import Integrator, integrates, state_vector, trajectory_arrays
from obsrs.system import System

__all__ = [
    "AffineRows",
    "ConditionControl",
    "DetAffine",
    "DetGuard",
    "OrthogonalizingControl",
    "OrthogonalizingODE",
    "TikhonovResult",
    "affine_rows",
    "constant_orthogonalizing_control",
    "det_affine",
    "det_guard_feedback",
    "min_condition_control",
    "min_condition_control_along",
    "min_norm_gain",
    "mu_functions",
    "orthogonalizing_control_ode",
    "proposition2",
    "proposition3",
    "tikhonov_tuning",
]


# -- the affine structure of dO′ (3.3)–(3.6) ---------------------------------------------------


def _setup(system: Any, output: int, what: str) -> tuple[sp.Matrix, sp.Expr, sp.Matrix, sp.Matrix]:
    """Return (x, h, f0, F) of a control-affine System with a state-only output."""
    if not isinstance(system, System):
        raise ValueError(f"{what} needs an obsrs.System (sympy-described); got {type(system)}")
    if not system.is_control_affine:
        raise ValueError(f"{what} needs a control-affine system f = f0 + Σ f_j u_j (3.1)")
    if not 0 <= int(output) < system.n_outputs:
        raise ValueError(f"output {output} is out of range for {system.n_outputs} outputs")
    h = system.h[int(output)]
    if h.free_symbols & set(system.inputs):
        raise ValueError(f"{what} needs an output h(x) that does not depend on the inputs (3.1)")
    if system.time is not None and (
        system.time in system.f.free_symbols or system.time in h.free_symbols
    ):
        raise ValueError(f"{what} is for time-invariant systems (3.1); f or h depends on time")
    return sp.Matrix(system.states), h, sp.Matrix(system.drift), sp.Matrix(system.input_fields)


def _need_n2(system: System, what: str) -> None:
    if system.n_states != 2:
        raise ValueError(
            f"{what} is the n = 2 construction of Chapter 3; this system has {system.n_states} "
            "states (det dO′ is not affine in the gains for n ≥ 3)"
        )


def _grad(e: sp.Expr, X: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([[sp.diff(e, xi) for xi in X]])


def _cross(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    return a[0] * b[1] - a[1] * b[0]


def _dot(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    return sum((ai * bi for ai, bi in zip(a, b, strict=True)), sp.S.Zero)


@dataclass(frozen=True)
class AffineRows:
    """The rows of dO′ in the form (3.6): dh = h_x and dL_f h = g0 + Σ g_j u_j (constant u).

    Attributes
    ----------
    h_x : sympy.Matrix, shape (1, n)
        ∂h/∂x.
    g : tuple of sympy.Matrix, shape (1, n)
        g_0, g_1, ..., g_p, with g_j = h_x ∂f_j/∂x + f_jᵀ ∂²h/∂x² (3.6).
    lie : tuple of sympy.Expr
        L_{f_j} h = h_x f_j, j = 0..p.
    drift : sympy.Matrix
        f0 (or the closed-loop drift f̄0 of (3.17) when built with a nominal law).
    fields : sympy.Matrix, shape (n, p)
        The input fields f_j as columns.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import affine_rows
    >>> r = affine_rows(obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1"))
    >>> r.h_x, r.g  # (3.54)
    (Matrix([[2*x1, 2*x2]]), (Matrix([[2*x2, 2*x1]]), Matrix([[2, 0]])))
    """

    h_x: sp.Matrix
    g: tuple[sp.Matrix, ...]
    lie: tuple[sp.Expr, ...]
    drift: sp.Matrix
    fields: sp.Matrix


def _nominal_drift(system: System, nominal: Any, f0: sp.Matrix, F: sp.Matrix) -> sp.Matrix:
    """f̄0 = f0 + Σ f_j u_j^nom(x) (3.17)."""
    if nominal is None:
        return f0
    law = _law(system, nominal)
    un = sp.Matrix([law.get(u, sp.S.Zero) for u in system.inputs])
    return f0 + F * un


def _law(system: System, nominal: Any) -> dict[sp.Symbol, sp.Expr]:
    """Read a law u = k(x) (:meth:`obsrs.System.feedback_law`), checked to be state-only."""
    out = system.feedback_law(nominal)
    for u, e in out.items():
        extra = e.free_symbols - set(system.states) - set(system.param_symbols)
        if extra:
            raise ValueError(
                f"the law for {u} must be a function of the states, got symbols "
                f"{sorted(map(str, extra))}"
            )
    return out


def affine_rows(system: System, nominal: Any = None, *, output: int = 0) -> AffineRows:
    """Return h_x and g_0 … g_p of (3.6): dL_f h = g0 + Σ g_j u_j for a constant u.

    Parameters
    ----------
    system : obsrs.System
        A control-affine system with an output h(x).
    nominal : mapping or sequence, optional
        A nominal law u^nom(x) folded into the drift, f̄0 = f0 + Σ f_j u_j^nom (3.17); g0 is
        then dL_{f̄0} h.
    output : int, optional
        Which output is h.

    Returns
    -------
    AffineRows

    Raises
    ------
    ValueError
        For a system that is not control affine, an output that depends on u, or a bad law.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import affine_rows
    >>> s = obsrs.System("x1 x2", ["x1**2/2 + x2 + exp(x2)*u1", "x1**2"], ["x1"], inputs="u1")
    >>> affine_rows(s).g  # (3.56)
    (Matrix([[x1, 1]]), Matrix([[0, exp(x2)]]))
    """
    X, h, f0, F = _setup(system, output, "affine_rows")
    fbar = _nominal_drift(system, nominal, f0, F)
    hx = _grad(h, X)
    hess = sp.hessian(h, X)
    fields = [fbar] + [F[:, j] for j in range(F.shape[1])]
    g = tuple(sp.expand(hx * f.jacobian(X) + f.T * hess) for f in fields)
    lie = tuple(sp.expand((hx * f)[0]) for f in fields)
    return AffineRows(h_x=hx, g=g, lie=lie, drift=fbar, fields=F)


def _num(system: System, exprs: Sequence[sp.Expr], x: Any) -> np.ndarray:
    """Evaluate expressions of the states (and parameters) at x (n,) or a batch (L, n)."""
    key = ("control.active.num", tuple(sp.srepr(e) for e in exprs))
    tape = system.cached(key, lambda: system.compile([sp.sympify(e) for e in exprs]))
    return system.eval_tape(tape, x)


def proposition2(system: System, x: Any, u: Any, *, output: int = 0) -> bool:
    """Return whether Proposition 2's sufficient condition (3.11) holds at (x, u) (n = 2).

    ⟨h_x × g0, h_x × Σ g_j u_j⟩ > 0 at x: then dO′ has full rank.

    Parameters
    ----------
    system : obsrs.System
        A control-affine system with two states.
    x : array_like, shape (2,)
        The point.
    u : float or array_like, shape (p,)
        The constant control.
    output : int, optional
        Which output is h.

    Returns
    -------
    bool

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import proposition2
    >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
    >>> proposition2(s, [1.0, 0.5], -1.0), proposition2(s, [1.0, 0.5], 1.0)
    (True, False)
    """
    _need_n2(system, "Proposition 2")
    r = affine_rows(system, output=output)
    uu = np.broadcast_to(np.asarray(u, dtype=float), (system.n_inputs,))
    c0 = _cross(r.h_x, r.g[0])
    cj = [_cross(r.h_x, gj) for gj in r.g[1:]]
    v = _num(system, [c0, *cj], state_vector("x", x, 2))
    return bool(v[0] * float(np.dot(v[1:], uu)) > 0)


def proposition3(system: System, *, output: int = 0) -> bool | None:
    """Return Proposition 3's necessary condition for a linear output (∂²h/∂x² = 0).

    Observability needs some j = 0..p with h_xᵀ ∉ Null((∂f_j/∂x)ᵀ), i.e. g_j = h_x ∂f_j/∂x ≢ 0.

    Parameters
    ----------
    system : obsrs.System
        A control-affine system.
    output : int, optional
        Which output is h.

    Returns
    -------
    bool or None
        Whether the necessary condition holds; None when h is not linear (the proposition does
        not apply).

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import proposition3
    >>> proposition3(obsrs.System("x1 x2", ["x2", "u"], ["x1"], inputs="u"))
    True
    >>> proposition3(obsrs.System("x1 x2", ["x2**2", "u"], ["x2"], inputs="u"))
    False
    """
    X, h, _, _ = _setup(system, output, "proposition3")
    if any(sp.simplify(e) != 0 for e in sp.hessian(h, X)):
        return None
    r = affine_rows(system, output=output)
    return any(sp.simplify(e) != 0 for gj in r.g for e in gj)


# -- Theorems 3 and 4: the determinant (3.13)–(3.20) -------------------------------------------


@dataclass(frozen=True)
class DetAffine:
    """det dO′ = ξ0(x) + trace(K Ξ(x)) under u = u_nom(x) + Kx (Theorem 3, (3.14)–(3.15)).

    Attributes
    ----------
    xi0 : sympy.Expr
        ξ0 = h_x × dL_{f̄0} h, with f̄0 the drift with the nominal law folded in (3.17).
    Xi : sympy.Matrix, shape (2, p)
        Ξ = [ξ1 … ξp], ξ_j = [x1 (h_x × dL_{fj}h) − (L_{fj}h) ∂h/∂x2,
        x2 (h_x × dL_{fj}h) + (L_{fj}h) ∂h/∂x1].
    system : obsrs.System
        The open-loop system.
    nominal : dict
        The nominal law {input: expression} (empty for none).

    Examples
    --------
    >>> import numpy as np, obsrs
    >>> from obsrs.control.active import det_affine
    >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
    >>> xi0, Xi = det_affine(s, {"u1": "-2*x2"}).evaluate([[1.0, 0.0]])
    >>> xi0, Xi
    (array([-4.]), array([[[-0.],
            [ 4.]]]))
    """

    xi0: sp.Expr
    Xi: sp.Matrix
    system: System = field(repr=False)
    nominal: dict[sp.Symbol, sp.Expr] = field(default_factory=dict)

    def __iter__(self) -> Any:
        return iter((self.xi0, self.Xi))

    def evaluate(self, x: Any) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate ξ0 and Ξ at the states x (N, 2) by a compiled tape.

        Parameters
        ----------
        x : array_like, shape (N, 2) or (2,)
            The states.

        Returns
        -------
        xi0 : ndarray, shape (N,) (or a scalar for one state)
        Xi : ndarray, shape (N, 2, p) (or (2, p))

        Examples
        --------
        >>> import obsrs
        >>> from obsrs.control.active import det_affine
        >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
        >>> float(det_affine(s).evaluate([2.0, 1.0])[0])
        12.0
        """
        p = self.Xi.shape[1]
        xa = np.asarray(x, dtype=float)
        v = _num(self.system, [self.xi0, *self.Xi], np.atleast_2d(xa))
        xi0, Xi = v[:, 0], v[:, 1:].reshape(-1, 2, p)
        return (xi0[0], Xi[0]) if xa.ndim == 1 else (xi0, Xi)


def det_affine(system: System, nominal: Any = None, *, output: int = 0) -> DetAffine:
    """Theorem 3: det dO′ = ξ0 + trace(KΞ) under u = u_nom(x) + K x (n = 2), (3.13)–(3.15).

    Parameters
    ----------
    system : obsrs.System
        A control-affine system with two states and an output h(x).
    nominal : mapping or sequence, optional
        The nominal law u_nom(x), folded into the drift (3.17).
    output : int, optional
        Which output is h.

    Returns
    -------
    DetAffine
        ``(xi0, Xi)`` (it unpacks), with :meth:`DetAffine.evaluate` for arrays of states.

    Raises
    ------
    ValueError
        For n ≠ 2 (det dO′ is then not affine in K), or as :func:`affine_rows`.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import det_affine
    >>> xi0, Xi = det_affine(obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"],
    ...                                   inputs="u1"))
    >>> xi0
    4*x1**2 - 4*x2**2
    """
    _setup(system, output, "det_affine")
    _need_n2(system, "Theorem 3 (det_affine)")
    r = affine_rows(system, nominal, output=output)
    X = sp.Matrix(system.states)
    hx = r.h_x
    xi0 = sp.expand(_cross(hx, r.g[0]))
    cols = []
    for gj, lj in zip(r.g[1:], r.lie[1:], strict=True):
        c = _cross(hx, gj)
        cols.append([sp.expand(X[0] * c - lj * hx[1]), sp.expand(X[1] * c + lj * hx[0])])
    Xi = sp.Matrix(cols).T if cols else sp.zeros(2, 0)
    law = {} if nominal is None else _law(system, nominal)
    return DetAffine(xi0=xi0, Xi=Xi, system=system, nominal=law)


def min_norm_gain(xi0: Any, Xi: Any, eps_o: float) -> np.ndarray:
    """Theorem 4: the smallest gain K (Frobenius norm) with |ξ0 + trace(KΞ)| ≥ ε_o.

    The closed form of (3.19)–(3.20) in the form (3.55), which keeps ξ0 in the constraint:
    K = 0 where |ξ0| ≥ ε_o, else K = (s ε_o − ξ0) Ξᵀ / ‖Ξ‖²_F with s = sign ξ0 (+1 at ξ0 = 0),
    the projection of 0 onto the nearer half-space; then ξ0 + trace(KΞ) = s ε_o exactly.
    (trace(KΞ) = Σ K[j, i] Ξ[i, j]: the text's Σ K[i,j] Ξ[i,j] has the indices of Ξ swapped.)

    Parameters
    ----------
    xi0 : float or array_like, shape (...)
        ξ0 at one or many points.
    Xi : array_like, shape (..., 2, p)
        Ξ at the same points.
    eps_o : float
        The smallest acceptable |det dO′| (positive).

    Returns
    -------
    ndarray, shape (..., p, 2)
        K at every point.

    Raises
    ------
    ValueError
        For a non-positive ε_o, or a point where |ξ0| < ε_o and Ξ = 0 (hypothesis (3.16)
        fails: no gain moves the determinant).

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.control.active import min_norm_gain
    >>> K = min_norm_gain(0.0, [[3.0], [4.0]], 0.5)
    >>> K, float(np.trace(K @ np.array([[3.0], [4.0]])))
    (array([[0.06, 0.08]]), 0.5)
    """
    eps = float(eps_o)
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps_o must be positive and finite, got {eps_o!r}")
    x0 = np.asarray(xi0, dtype=float)
    X = np.asarray(Xi, dtype=float)
    if X.shape[-2] != 2 or X.shape[:-2] != x0.shape:
        raise ValueError(f"Xi has shape {X.shape}; expected {x0.shape + (2, 'p')}")
    norm2 = np.sum(X**2, axis=(-2, -1))
    need = np.abs(x0) < eps
    bad = need & (norm2 == 0)
    if np.any(bad):
        where = np.argwhere(bad)
        raise ValueError(
            f"|ξ0| < eps_o where Ξ = 0 (at index {tuple(where[0])}): no gain changes det dO′ "
            "there (hypothesis (3.16) of Theorem 4 fails)"
        )
    s = np.where(x0 >= 0, 1.0, -1.0)
    c = np.where(need, s * eps - x0, 0.0) / np.where(norm2 > 0, norm2, 1.0)
    return c[..., None, None] * np.swapaxes(X, -1, -2)


@dataclass(frozen=True)
class DetGuard:
    """The feedback of Theorem 4 applied at every state: u = u_nom(x) + K(x) x.

    K(x) is :func:`min_norm_gain` of ξ0(x), Ξ(x) at the current state, written symbolically
    (with Max, sign and Abs) so that the closed loop compiles into a tape.

    Attributes
    ----------
    closed_loop : obsrs.System
        The closed-loop system (no inputs left).
    gain : sympy.Matrix, shape (p, 2)
        K(x).
    frozen_det : sympy.Expr
        ξ0 + trace(K(x) Ξ(x)), the determinant Theorem 4 bounds: dO′ with K treated as a
        constant (a time-varying gain K(t) frozen at the current time). It equals
        s·ε_o wherever |ξ0| < ε_o, so |frozen_det| ≥ ε_o everywhere (where Ξ ≠ 0).
        The closed loop's own dO′ (K depending on x) has extra ∂K/∂x terms: see
        :meth:`true_det`.
    affine : DetAffine
        ξ0 and Ξ.
    eps_o : float
        ε_o.
    output : int
        Which output is h.

    Examples
    --------
    >>> import numpy as np, obsrs
    >>> from obsrs.control.active import det_guard_feedback
    >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
    >>> g = det_guard_feedback(s, 0.2, {"u1": "-2*x2"})
    >>> sim = g.closed_loop.simulate([0.8, -0.3], 3.0, 0.01)
    >>> bool(np.min(np.abs(g.evaluate_frozen_det(sim.x))) >= 0.2 - 1e-12)
    True
    """

    closed_loop: System
    gain: sp.Matrix
    frozen_det: sp.Expr
    affine: DetAffine
    eps_o: float
    output: int = 0

    def evaluate_frozen_det(self, x: Any) -> np.ndarray:
        """ξ0 + trace(K(x)Ξ(x)) at the states x (N, 2).

        Parameters
        ----------
        x : array_like, shape (N, 2)
            The states.

        Returns
        -------
        ndarray, shape (N,)

        Examples
        --------
        >>> import obsrs
        >>> from obsrs.control.active import det_guard_feedback
        >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
        >>> float(det_guard_feedback(s, 0.5).evaluate_frozen_det([[1.0, 1.0]])[0])  # ξ0 = 0
        0.5
        """
        return _num(self.affine.system, [self.frozen_det], np.atleast_2d(x))[:, 0]

    def evaluate_gain(self, x: Any) -> np.ndarray:
        """K(x) at the states x (N, 2), shape (N, p, 2).

        Parameters
        ----------
        x : array_like, shape (N, 2)
            The states.

        Returns
        -------
        ndarray, shape (N, p, 2)

        Examples
        --------
        >>> import obsrs
        >>> from obsrs.control.active import det_guard_feedback
        >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
        >>> det_guard_feedback(s, 0.5).evaluate_gain([[2.0, 0.0]]).shape
        (1, 1, 2)
        """
        p = self.gain.shape[0]
        return _num(self.affine.system, list(self.gain), np.atleast_2d(x)).reshape(-1, p, 2)

    def true_det(self, trajectory: Any, t: Any = None) -> np.ndarray:
        """|det dO′| of the closed loop itself (with the ∂K/∂x terms) along a trajectory.

        K(x) is piecewise smooth (it switches where |ξ0| = ε_o): the second row d(L_f h) is
        taken by central differences (relative step 1e-6) of the compiled L_f h.

        Parameters
        ----------
        trajectory : SimulationResult or array_like, shape (N, 2)
            A trajectory of :attr:`closed_loop`.
        t : array_like, optional
            Its times, for an array.

        Returns
        -------
        ndarray, shape (N,)

        Examples
        --------
        >>> import obsrs
        >>> from obsrs.control.active import det_guard_feedback
        >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
        >>> g = det_guard_feedback(s, 0.1, {"u1": "-2*x2"})
        >>> g.true_det([[1.0, 0.0]], t=[0.0])  # |ξ0| = 4 ≥ ε_o: K = 0 near this point
        array([4.])
        """
        cl = self.closed_loop
        _, xs = trajectory_arrays(cl, trajectory, t)

        def build() -> Any:
            X = sp.Matrix(cl.states)
            hx = _grad(self.affine.system.h[self.output], X)
            return cl.compile([(hx * cl.f)[0], *hx])

        tape = cl.cached(("control.active.true_det", self.output), build)
        # K(x) is only piecewise smooth: d(L_f h) by central differences of the compiled L_f h
        step = 1e-6 * np.maximum(1.0, np.abs(xs))
        pts = [xs]
        for i in range(2):
            e = np.zeros_like(xs)
            e[:, i] = step[:, i]
            pts += [xs + e, xs - e]
        v = cl.eval_tape(tape, np.concatenate(pts)).reshape(5, xs.shape[0], 3)
        row = np.stack(
            [(v[1 + 2 * i, :, 0] - v[2 + 2 * i, :, 0]) / (2 * step[:, i]) for i in range(2)], axis=1
        )
        hx = v[0, :, 1:]
        return np.abs(hx[:, 0] * row[:, 1] - hx[:, 1] * row[:, 0])


def det_guard_feedback(
    system: System, eps_o: float, nominal: Any = None, *, output: int = 0
) -> DetGuard:
    """Theorem 4 as a feedback: u = u_nom(x) + K(x) x keeps |ξ0 + trace(KΞ)| ≥ ε_o.

    At every state the gain is the minimum-norm one of :func:`min_norm_gain`: zero where
    |ξ0(x)| ≥ ε_o, else (s ε_o − ξ0) Ξᵀ/‖Ξ‖². The text applies a time-varying K(t) along the
    nominal trajectory; recomputing it from the current state makes the modified trajectory
    keep the bound too (the frozen-gain determinant is s·ε_o wherever the gain is active).

    Parameters
    ----------
    system : obsrs.System
        A control-affine system with two states.
    eps_o : float
        The smallest acceptable determinant ε_o.
    nominal : mapping or sequence, optional
        The nominal law u_nom(x).
    output : int, optional
        Which output is h.

    Returns
    -------
    DetGuard
        The closed loop, K(x) and the frozen-gain determinant.

    Raises
    ------
    ValueError
        As :func:`det_affine`, or for a non-positive ε_o.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import det_guard_feedback
    >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
    >>> det_guard_feedback(s, 0.2, {"u1": "-2*x2"}).closed_loop.n_inputs
    0
    """
    eps = float(eps_o)
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps_o must be positive and finite, got {eps_o!r}")
    d = det_affine(system, nominal, output=output)
    X = sp.Matrix(system.states)
    xi0, Xi = d.xi0, d.Xi
    norm2 = sum((e**2 for e in Xi), sp.S.Zero)
    sgn = sp.sign(xi0) + 1 - sp.Abs(sp.sign(xi0))  # sign with +1 at 0
    c = sp.Max(0, sp.Float(eps) - sp.Abs(xi0)) * sgn / norm2
    K = c * Xi.T  # p × 2
    frozen = xi0 + (K * Xi).trace()
    law = dict(d.nominal)
    for j, u in enumerate(system.inputs):
        law[u] = law.get(u, sp.S.Zero) + (K[j, :] * X)[0]
    return DetGuard(
        closed_loop=system.closed_loop(law),
        gain=K,
        frozen_det=frozen,
        affine=d,
        eps_o=eps,
        output=int(output),
    )


# -- the condition number (3.21)–(3.24), Theorems 5 and 6 --------------------------------------


@dataclass(frozen=True, eq=False)
class ConditionControl(ArrayFieldsEq):
    """The control minimising κ(dO′) at a point (:func:`min_condition_control`) or along a path.

    Attributes
    ----------
    u : ndarray, shape (p,) or (N, p)
        The control.
    kappa : ndarray or float
        κ(dO′) = σmax/σmin at the control.
    kappa_M : ndarray or float
        λmax(M)/λmin(M) = κ², the quantity of (3.21) and (3.57).
    kappa_zero : ndarray or float
        κ(dO′) with u = 0, for comparison.
    method : str or tuple of str
        ``"theorem5"`` (the closed form under Theorem 5's hypothesis) or ``"numeric"``
        (bounded minimisation from several starts).
    u_max : ndarray or None
        The bounds |u_j| ≤ u_max_j.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import min_condition_control
    >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
    >>> r = min_condition_control(s, [0.0, 1.0])  # on x1 = 0, Theorem 5 applies
    >>> r.method, round(float(r.kappa), 9), r.u
    ('theorem5', 1.0, array([0.]))
    """

    u: np.ndarray
    kappa: Any
    kappa_M: Any
    kappa_zero: Any
    method: Any
    u_max: np.ndarray | None


def _rows_tape(system: System) -> tuple[Any, int]:
    """Return the tape of dO′ (3.3) with constant inputs, in (x, u)."""

    def build() -> Any:
        from obsrs.lie import observability_codistribution

        cod = observability_codistribution(system, system.n_states - 1, params="generic")
        if cod.shape[0] < system.n_states:
            raise ValueError("dO′ has fewer rows than states")
        # dO′ of (3.3): one output, orders 0..n−1
        rows = [k for k, lab in enumerate(cod.labels) if lab.output == 0]
        M = cod.matrix.extract(rows, list(range(system.n_states)))
        return system.compile(list(M))

    return system.cached("control.active.rows", build), system.n_states


def _kappa_of(system: System, x: np.ndarray, U: np.ndarray) -> np.ndarray:
    """κ(dO′(x, u)) for the rows u of U (L, p)."""
    if system.n_outputs != 1:
        system = _single_output(system, 0)
    tape, n = _rows_tape(system)
    X = np.broadcast_to(x, (U.shape[0], n))
    M = system.eval_tape(tape, np.ascontiguousarray(X), np.ascontiguousarray(U)).reshape(-1, n, n)
    k = np.asarray(matrix_condition(M), dtype=float).reshape(-1)
    return np.where(np.isfinite(k), k, np.inf)


def _single_output(system: System, output: int) -> System:
    def build() -> System:
        return System(
            system.states,
            list(system.f),
            [system.h[output]],
            inputs=system.inputs,
            params=dict(zip(system.param_symbols, system.param_values.tolist(), strict=True)),
            time=system.time,
        )

    sub = system.cached(("control.active.output", output), build)
    return sub.with_params(**system.params) if system.param_symbols else sub


def _box(u_max: Any, p: int) -> np.ndarray | None:
    if u_max is None:
        return None
    b = np.broadcast_to(np.asarray(u_max, dtype=float), (p,)).copy()
    if not np.all(b > 0) or not np.all(np.isfinite(b)):
        raise ValueError(f"u_max must be positive and finite, got {u_max!r}")
    return b


def _theorem5(
    system: System, x: np.ndarray, box: np.ndarray | None, output: int
) -> np.ndarray | None:
    """Return Theorem 5's closed form (n = 2, one input) at x, or None if it does not apply."""
    if system.n_states != 2 or system.n_inputs != 1:
        return None
    r = affine_rows(system, output=output)
    v = _num(system, [*r.h_x, *r.g[0], *r.g[1]], x)
    hx, g0, g1 = v[0:2], v[2:4], v[4:6]
    scale = max(float(np.dot(hx, hx)), 1e-300) * max(1.0, float(np.dot(g0, g0) + np.dot(g1, g1)))
    if abs(np.dot(g0, hx)) > 1e-12 * np.sqrt(scale) or abs(np.dot(g1, hx)) > 1e-12 * np.sqrt(scale):
        return None
    # rows orthogonal for every u: make ‖g0 + g1 u‖² = ‖h_x‖² (a quadratic in u)
    a, b, c = np.dot(g1, g1), 2 * np.dot(g0, g1), np.dot(g0, g0) - np.dot(hx, hx)
    cands = []
    if a > 0:
        disc = b * b - 4 * a * c
        if disc >= 0:
            cands += [(-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a)]
        cands.append(-b / (2 * a))
    cands.append(0.0)
    if box is not None:
        cands += [-box[0], box[0]]
        cands = [min(max(u, -box[0]), box[0]) for u in cands]

    def ratio(u: float) -> float:
        q = a * u * u + b * u + c + np.dot(hx, hx)
        lo, hi = sorted((q, float(np.dot(hx, hx))))
        return np.inf if lo <= 0 else hi / lo

    best = min(cands, key=lambda u: (ratio(u), abs(u)))
    return np.array([best])


def min_condition_control(
    system: System,
    x: Any,
    u_max: Any = None,
    *,
    output: int = 0,
    starts: int = 8,
    seed: int = 0,
) -> ConditionControl:
    """Return the constant control minimising κ(dO′) at x, subject to |u_j| ≤ u_max_j (3.21).

    Under Theorem 5's hypothesis (n = 2, ⟨g0, h_x⟩ = ⟨g_j, h_x⟩ = 0 at x) the rows are orthogonal
    for every u and the minimum is the closed form ‖g0 + g1 u‖ = ‖h_x‖ (κ = 1), clipped to the
    bounds (one input). Otherwise a bounded minimisation of log κ (scipy's Powell from ``starts``
    points, u = 0 among them). Theorem 5's "observable with no need of control" is false as
    stated: orthogonal rows can still have dL_f h = 0 (on x1 = 0 in (3.51), at u1 = −x2).

    Parameters
    ----------
    system : obsrs.System
        A control-affine system.
    x : array_like, shape (n,)
        The point.
    u_max : float or array_like (p,), optional
        The bounds; unbounded by default.
    output : int, optional
        Which output is h.
    starts : int, optional
        The number of starting points of the numeric minimisation.
    seed : int, optional
        The seed of the random starts.

    Returns
    -------
    ConditionControl
        ``u``, ``kappa`` (σmax/σmin), ``kappa_M`` (= κ²), ``kappa_zero`` and ``method``;
        ``kappa = inf`` when dO′ is singular at every control tried (for (3.59), every constant
        control: its third row vanishes).

    Raises
    ------
    ValueError
        For a system that is not control affine, bad bounds or a bad point.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import min_condition_control
    >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
    >>> r = min_condition_control(s, [1.0, 0.5], u_max=2.0)
    >>> r.method, bool(r.kappa < r.kappa_zero), bool(abs(r.kappa_M - r.kappa**2) < 1e-9)
    ('numeric', True, True)
    """
    from scipy.optimize import minimize

    _setup(system, output, "min_condition_control")
    xv = state_vector("x", x, system.n_states)
    p = system.n_inputs
    box = _box(u_max, p)
    sub = _single_output(system, output) if system.n_outputs > 1 else system

    def kappa(U: np.ndarray) -> np.ndarray:
        return _kappa_of(sub, xv, np.atleast_2d(U))

    k0 = float(kappa(np.zeros(p))[0])
    closed = _theorem5(system, xv, box, output)
    if closed is not None:
        k = float(kappa(closed)[0])
        return ConditionControl(closed, k, k * k, k0, "theorem5", box)
    rng = np.random.default_rng(seed)
    scale = box if box is not None else np.ones(p)
    x0s = [np.zeros(p)] + [rng.uniform(-1, 1, p) * scale for _ in range(max(starts, 1) - 1)]

    def obj(u: np.ndarray) -> float:
        k = float(kappa(u)[0])
        return float(np.log(k)) if np.isfinite(k) else 1e3

    # The box |u_j| ≤ b_j is the image of u = b·sin z, so Powell runs unconstrained in z (SciPy's
    # bounded Powell line search fails on degenerate directions in SciPy 1.17).
    def to_u(z: np.ndarray) -> np.ndarray:
        return z if box is None else box * np.sin(z)

    def to_z(u: np.ndarray) -> np.ndarray:
        return u if box is None else np.arcsin(np.clip(u / box, -1.0, 1.0))

    best_u, best = np.zeros(p), obj(np.zeros(p))
    for u0 in x0s:
        res = minimize(lambda z: obj(to_u(z)), to_z(u0), method="Powell", options={"xtol": 1e-10})
        if res.fun < best - 1e-14:
            best_u, best = np.asarray(to_u(res.x), dtype=float), float(res.fun)
    k = float(kappa(best_u)[0])
    return ConditionControl(best_u, k, k * k, k0, "numeric", box)


def min_condition_control_along(
    system: System,
    trajectory: Any,
    u_max: Any = None,
    *,
    t: Any = None,
    output: int = 0,
    starts: int = 4,
    seed: int = 0,
) -> ConditionControl:
    """Return :func:`min_condition_control` at every point of a trajectory.

    Pointwise (the control is constant in (3.21)); each numeric minimisation also starts from
    the previous point's solution.

    Parameters
    ----------
    system : obsrs.System
        A control-affine system.
    trajectory : SimulationResult or array_like, shape (N, n)
        The states (with ``t`` for an array).
    u_max : float or array_like (p,), optional
        The bounds.
    t : array_like, optional
        The times of an array trajectory (not used otherwise).
    output, starts, seed
        As for :func:`min_condition_control`.

    Returns
    -------
    ConditionControl
        ``u`` (N, p), ``kappa``, ``kappa_M``, ``kappa_zero`` (N,), ``method`` per point.

    Examples
    --------
    >>> import numpy as np, obsrs
    >>> from obsrs.control.active import min_condition_control_along
    >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
    >>> r = min_condition_control_along(s, [[0.0, 1.0], [0.0, 2.0]], t=[0.0, 1.0])
    >>> np.round(r.kappa, 9), r.method
    (array([1., 1.]), ('theorem5', 'theorem5'))
    """
    if t is None and not hasattr(trajectory, "t"):
        t = np.arange(np.shape(trajectory)[0], dtype=float)
    _, xs = trajectory_arrays(system, trajectory, t)
    out = [
        min_condition_control(system, xk, u_max, output=output, starts=starts, seed=seed)
        for xk in xs
    ]
    return ConditionControl(
        u=np.array([o.u for o in out]),
        kappa=np.array([o.kappa for o in out]),
        kappa_M=np.array([o.kappa_M for o in out]),
        kappa_zero=np.array([o.kappa_zero for o in out]),
        method=tuple(o.method for o in out),
        u_max=out[0].u_max if out else None,
    )


# -- orthogonality (3.25)–(3.31), Lemma 2, Proposition 4 ---------------------------------------


def mu_functions(system: System, *, output: int = 0) -> tuple[sp.Expr, ...]:
    """Return μ_j(x) = ⟨g_j, h_x⟩, j = 0..p (3.30): ⟨dh, dL_f h⟩ = μ0 + Σ μ_j u_j for constant u.

    Parameters
    ----------
    system : obsrs.System
        A control-affine system.
    output : int, optional
        Which output is h.

    Returns
    -------
    tuple of sympy.Expr

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import mu_functions
    >>> mu_functions(obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1"))
    (8*x1*x2, 4*x1)
    """
    r = affine_rows(system, output=output)
    return tuple(sp.factor(sp.expand(_dot(g, r.h_x))) for g in r.g)


@dataclass(frozen=True)
class OrthogonalizingControl:
    """A constant control that makes dO′ orthogonal for every x (Proposition 4), or why none.

    Attributes
    ----------
    u : tuple of sympy.Expr or None
        u_j = −α_j with μ0 = Σ α_j μ_j (3.31); None when no constant control exists.
    reason : str
        Why (or how) it was found.
    mu : tuple of sympy.Expr
        μ_0, …, μ_p.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import constant_orthogonalizing_control
    >>> s = obsrs.System("x1 x2", ["-2*x1 + x2 + x1*u", "-x2"], ["x1"], inputs="u")
    >>> constant_orthogonalizing_control(s).u
    (2,)
    """

    u: tuple[sp.Expr, ...] | None
    reason: str
    mu: tuple[sp.Expr, ...]


def constant_orthogonalizing_control(
    system: System, *, output: int = 0, seed: int = 0
) -> OrthogonalizingControl:
    """Proposition 4: the constant u with μ0(x) + Σ μ_j(x) u_j ≡ 0, when one exists (n = 2).

    The identity in x is solved exactly where the μ_j are polynomials in the states (and in
    functions of them sympy takes as generators); otherwise, or to confirm, by least squares at
    random points, rationalised and checked symbolically. Lemma 2: with constant controls an
    orthogonal dO′ needs p ≥ n(n − 1)/2 inputs.

    Parameters
    ----------
    system : obsrs.System
        A control-affine system with two states.
    output : int, optional
        Which output is h.
    seed : int, optional
        The seed of the random points of the numeric check.

    Returns
    -------
    OrthogonalizingControl
        ``u`` (or None) with the reason.

    Raises
    ------
    ValueError
        For n ≠ 2 (Proposition 4 is the n = 2 case; use :func:`tikhonov_tuning` for n ≥ 3).

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import constant_orthogonalizing_control
    >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")  # (3.51)
    >>> r = constant_orthogonalizing_control(s)
    >>> r.u, r.reason.split(";")[0]
    (None, 'no constant u: μ0 = 8*x1*x2 is not a constant combination of μ1 = 4*x1')
    """
    _setup(system, output, "constant_orthogonalizing_control")
    _need_n2(system, "Proposition 4 (constant_orthogonalizing_control)")
    mu = mu_functions(system, output=output)
    p = system.n_inputs
    cs = sp.symbols(f"_c0:{p}")
    expr = sp.expand(mu[0] + sum((c * m for c, m in zip(cs, mu[1:], strict=True)), sp.S.Zero))
    desc = ", ".join(f"μ{j} = {m}" for j, m in enumerate(mu[1:], 1))
    lemma = f"Lemma 2: orthogonality with constant inputs needs p ≥ n(n − 1)/2 = 1; p = {p}"
    if expr == 0:
        return OrthogonalizingControl(
            tuple([sp.S.Zero] * p), "the rows are orthogonal for every u", mu
        )
    if p == 0:
        return OrthogonalizingControl(None, f"no inputs, and μ0 = {mu[0]} ≢ 0; {lemma}", mu)
    sol = None
    try:
        poly = sp.Poly(expr, *[g for g in sp.Poly(expr).gens if g not in cs])
        eqs = [c for c in poly.coeffs() if c != 0]
        sols = sp.linsolve(eqs, *cs)
        if sols and sols != sp.EmptySet:
            cand = next(iter(sols))
            free = set().union(*(sp.sympify(v).free_symbols for v in cand)) & set(cs)
            sol = tuple(sp.sympify(v).subs({c: 0 for c in free}) for v in cand)
    except (sp.PolynomialError, sp.GeneratorsNeeded):
        sol = None
    if sol is None:
        sol = _numeric_orthogonalizer(system, mu, seed)
    if sol is not None and sp.simplify(expr.subs(dict(zip(cs, sol, strict=True)))) == 0:
        return OrthogonalizingControl(
            sol, f"μ0 + Σ μ_j u_j ≡ 0 with u = {list(sol)} (3.31); {lemma}", mu
        )
    return OrthogonalizingControl(
        None,
        f"no constant u: μ0 = {mu[0]} is not a constant combination of {desc}; {lemma}",
        mu,
    )


def _numeric_orthogonalizer(system: System, mu: tuple[sp.Expr, ...], seed: int) -> tuple | None:
    """Least squares of μ0 + Σ μ_j u_j = 0 at random points, rationalised; None if it fails."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.2, 1.3, size=(8 * len(mu) + 16, system.n_states))
    try:
        V = _num(system, list(mu), pts)
    except Exception:  # noqa: BLE001 - an expression the tape cannot evaluate: no numeric check
        return None
    ok = np.all(np.isfinite(V), axis=1)
    V = V[ok]
    if V.shape[0] < len(mu):
        return None
    A, b = V[:, 1:], -V[:, 0]
    c, *_ = np.linalg.lstsq(A, b, rcond=None)
    if np.linalg.norm(A @ c - b) > 1e-9 * max(1.0, np.linalg.norm(b)):
        return None
    return tuple(sp.nsimplify(float(v), rational=True, tolerance=1e-10) for v in c)


# -- Tikhonov tuning of a nominal trajectory (3.32)–(3.38) --------------------------------------


@dataclass(frozen=True, eq=False)
class TikhonovResult(ArrayFieldsEq):
    """The tuning w(t) of :func:`tikhonov_tuning` with the trajectories before and after.

    Attributes
    ----------
    t : ndarray, shape (N,)
        The grid.
    w : ndarray, shape (N, p)
        w*(t) on the grid.
    signal : obsrs.Signal
        w* as an input signal (the schedule applied, for the literal reading).
    x_nominal : ndarray, shape (N, n)
        The nominal trajectory (w = 0).
    x_tuned : ndarray, shape (N, n)
        The trajectory with u = u_nom(x) + w.
    inner_before, inner_after : ndarray, shape (N, n, n)
        ⟨dL^i h, dL^j h⟩ (3.33) along the nominal (w = 0) and along the tuned trajectory (with
        w(t) held constant pointwise, as (3.35) treats it).
    reading : str
        ``"open_loop"``: w computed along the nominal trajectory and applied as a schedule (the
        literal reading of (3.37), x = x^nom); ``"feedback"``: w evaluated at the current state.
    delta : float
        δ of (3.35).
    solver : str
        ``"closed form"`` ((3.38) on residuals affine in w) or ``"least squares"``.
    system : obsrs.System
        The system with the inputs w: u = u_nom(x) + w.

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import tikhonov_tuning
    >>> s = obsrs.System("x1 x2 x3", ["u1", "u2", "x1*u2 - x2*u1"], ["x3"], inputs="u1 u2")
    >>> r = tikhonov_tuning(s, {"u1": "-x1", "u2": "0"}, [1.0, 1.0, -1.0], 1.0, 0.5, delta=10,
    ...                     tuned=["u2"])
    >>> r.w.shape, r.solver, r.reading
    ((3, 1), 'closed form', 'open_loop')
    """

    t: np.ndarray
    w: np.ndarray
    signal: Signal
    x_nominal: np.ndarray
    x_tuned: np.ndarray
    inner_before: np.ndarray
    inner_after: np.ndarray
    reading: str
    delta: float
    solver: str
    system: System = field(compare=False)


def _tuned_system(
    system: System, nominal: Any, tuned: Any = None
) -> tuple[System, tuple[sp.Symbol, ...]]:
    """Return the system with inputs w: u = u_nom(x) + w (3.32), w on the ``tuned`` inputs."""
    law = _law(system, nominal)
    by_name = {u.name: u for u in system.inputs}
    if tuned is None:
        chosen = list(system.inputs)
    else:
        names = [getattr(v, "name", str(v)) for v in tuned]
        bad = [v for v in names if v not in by_name]
        if bad or not names:
            raise ValueError(f"tuned must name inputs of the system ({list(by_name)}), got {names}")
        chosen = [by_name[v] for v in names]
    taken = {s.name for s in (*system.states, *system.inputs, *system.param_symbols)}
    ws = []
    subs = {}
    for u in system.inputs:
        w = sp.S.Zero
        if u in chosen:
            name = f"w_{u.name}"
            while name in taken:
                name = "_" + name
            w = sp.Symbol(name)
            ws.append(w)
        subs[u] = law.get(u, sp.S.Zero) + w
    sw = System(
        system.states,
        list(system.f.subs(subs)),
        list(system.h.subs(subs)),
        inputs=ws,
        params=dict(zip(system.param_symbols, system.param_values.tolist(), strict=True)),
        time=system.time,
    )
    return sw, tuple(ws)


def _pair_residuals(sw: System, output: int) -> tuple[list[sp.Expr], sp.Matrix]:
    """Return the residuals P^{ij}(x, w), i < j, of (3.34) for constant w, and ∂P/∂w."""
    from obsrs.lie import observability_codistribution

    n = sw.n_states
    sub = _single_output(sw, output) if sw.n_outputs > 1 else sw
    cod = observability_codistribution(sub, n - 1)
    rows = [cod.matrix[k, :] for k in range(n)]
    P = [sp.expand(_dot(rows[i], rows[j])) for i in range(n) for j in range(i + 1, n)]
    W = sp.Matrix(sw.inputs)
    return P, sp.Matrix(P).jacobian(W)


@integrates
def tikhonov_tuning(
    system: System,
    nominal: Any,
    x0: Any,
    t_final: float,
    dt: float,
    *,
    delta: float,
    tuned: Any = None,
    reading: str = "open_loop",
    solver: str = "auto",
    hold: str = "linear",
    output: int = 0,
    **integrator: Unpack[Integrator],
) -> TikhonovResult:
    """Return the tuning w(t) of (3.35) and the trajectories before and after.

    u = u_nom(x) + w (3.32), and at each time w* = argmin Σ_{i<j} P^{ij}(w)² + δ‖w‖² with
    P^{ij} = ⟨dL^i h, dL^j h⟩ (3.33) for w held constant. For n = 2 the single residual is affine,
    P^{01} = μ̄0 + Σ μ_j w_j, and w* is the Tikhonov solution (3.38) w = (AᵀA + δI)⁻¹Aᵀb with
    A_j = ⟨h_x, dL_{fj}h⟩ = μ_j and b = −⟨dL_{f̄0}h, h_x⟩ (3.37), f̄0 the drift with u_nom folded
    in (3.17) (without it u_nom's contribution would be lost). Residuals affine in w for any n
    get the same closed form; otherwise scipy's ``least_squares`` on [P^{ij}(w)] ∪ √δ w, warm
    started along t.

    Parameters
    ----------
    system : obsrs.System
        A control-affine system.
    nominal : mapping or sequence
        The nominal law u_nom(x) (every input; a missing input is 0).
    x0 : array_like, shape (n,)
        The initial state.
    t_final, dt : float
        Horizon and grid.
    delta : float
        δ > 0 of (3.35).
    tuned : sequence of str or Symbol, optional
        The inputs that get a tuning term (default all); (3.61) tunes u2 only.
    reading : {"open_loop", "feedback"}, optional
        ``"open_loop"`` (default, the literal reading of "x = x^nom" in (3.37)): w is computed
        along the nominal trajectory and applied as a schedule; ``"feedback"``: w is evaluated
        at the current state (compiled symbolically in the closed form, a Python callback
        otherwise).
    solver : {"auto", "closed_form", "least_squares"}, optional
        Force one solver (``"closed_form"`` needs residuals affine in w).
    hold : {"linear", "zoh"}, optional
        How the schedule is read between grid points (the open-loop reading).
    output : int, optional
        Which output is h.
    method, rtol, atol, substeps, max_steps, times
        The integrator keywords of :func:`obsrs.simulate`.

    Returns
    -------
    TikhonovResult

    Raises
    ------
    ValueError
        For δ ≤ 0, an unknown reading or solver, or as :func:`affine_rows`.
    obsrs.IntegrationError
        When a trajectory diverges.

    Examples
    --------
    (3.59)–(3.64): along the nominal x = (e^{−t}, 1, −e^{−t}), w* = −(1 + e^{−2t})/(δ + 1):

    >>> import numpy as np, obsrs
    >>> from obsrs.control.active import tikhonov_tuning
    >>> s = obsrs.System("x1 x2 x3", ["u1", "u2", "x1*u2 - x2*u1"], ["x3"], inputs="u1 u2")
    >>> r = tikhonov_tuning(s, {"u1": "-x1", "u2": "0"}, [1.0, 1.0, -1.0], 1.0, 0.5, delta=10,
    ...                     tuned=["u2"], substeps=20)
    >>> bool(np.allclose(r.w[:, 0], -(1 + np.exp(-2 * r.t)) / 11, atol=1e-8))
    True
    """
    from scipy.optimize import least_squares

    from obsrs.lie import codistribution_on

    _setup(system, output, "tikhonov_tuning")
    d = float(delta)
    if not (np.isfinite(d) and d > 0):
        raise ValueError(f"delta must be positive and finite, got {delta!r}")
    if reading not in ("open_loop", "feedback"):
        raise ValueError(f"reading must be 'open_loop' or 'feedback', got {reading!r}")
    if solver not in ("auto", "closed_form", "least_squares"):
        raise ValueError(f"solver must be 'auto', 'closed_form' or 'least_squares', got {solver!r}")
    x = state_vector("x0", x0, system.n_states)
    law = _law(system, nominal)
    names = None if tuned is None else tuple(getattr(v, "name", str(v)) for v in tuned)
    lkey = tuple(sorted((u.name, sp.srepr(e)) for u, e in law.items()))
    sw, ws = system.cached(
        ("control.active.tuned", lkey, names), lambda: _tuned_system(system, law, names)
    )
    if system.param_symbols:
        sw = sw.with_params(**system.params)
    p = len(ws)
    key = ("control.active.tikhonov", output)
    P, JP = sw.cached(key, lambda: _pair_residuals(sw, output))
    affine = all(sp.simplify(sp.diff(e, w)) == 0 for e in JP for w in ws)
    use_closed = solver == "closed_form" or (solver == "auto" and affine)
    if use_closed and not affine:
        raise ValueError("solver='closed_form' needs residuals P^{ij} affine in w")
    zero = {w: 0 for w in ws}
    nominal_sim = sw.simulate(x, t_final, dt, u=np.zeros(p) if p else None, **integrator)
    ts, xn = nominal_sim.t, nominal_sim.x
    if use_closed:
        # P(w) = A w − b with A = ∂P/∂w, b = −P(0): w = (AᵀA + δI)⁻¹ Aᵀ b, symbolically
        A = JP.subs(zero)
        b = -sp.Matrix(P).subs(zero)
        wsym = (A.T * A + d * sp.eye(p)).LUsolve(A.T * b)
        wsym = sp.Matrix([sp.simplify(e) for e in wsym])
        tape = sw.cached(("control.active.tikhonov.w", output, d), lambda: sw.compile(list(wsym)))

        def w_at(xs: np.ndarray) -> np.ndarray:
            return np.atleast_2d(sw.eval_tape(tape, xs, np.zeros((xs.shape[0], p))))

        kind = "closed form"
    else:
        tP = sw.cached(("control.active.tikhonov.P", output), lambda: sw.compile(P))
        tJ = sw.cached(("control.active.tikhonov.J", output), lambda: sw.compile(list(JP)))
        sq = np.sqrt(d)
        n_res = len(P)

        def w_at(xs: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
            out = np.empty((xs.shape[0], p))
            prev = np.zeros(p) if start is None else start
            for k, xk in enumerate(xs):

                def res(w: np.ndarray, xk: np.ndarray = xk) -> np.ndarray:
                    return np.concatenate([sw.eval_tape(tP, xk, w), sq * w])

                def jac(w: np.ndarray, xk: np.ndarray = xk) -> np.ndarray:
                    Jw = sw.eval_tape(tJ, xk, w).reshape(n_res, p)
                    return np.vstack([Jw, sq * np.eye(p)])

                sol = least_squares(res, prev, jac=jac, xtol=1e-14, ftol=1e-14, gtol=1e-14)
                out[k] = prev = sol.x
            return out

        kind = "least squares"
    if reading == "open_loop":
        wn = w_at(xn)
        sig = Signal(ts, wn, hold=hold)
        tuned = sw.simulate(x, t_final, dt, u=sig, **integrator)
        w_applied = wn
    else:
        if use_closed:
            fb = sw.closed_loop(dict(zip(ws, list(wsym), strict=True)))
            tuned = fb.simulate(x, t_final, dt, **integrator)
        else:

            def law(t: float, xs: np.ndarray) -> np.ndarray:
                return w_at(np.atleast_2d(xs))

            tuned = sw.simulate(x, t_final, dt, u=law, **integrator)
        w_applied = w_at(tuned.x)
        sig = Signal(ts, w_applied, hold=hold)
    before = codistribution_on(sw, nominal_sim, u=np.zeros((ts.size, p))).inner
    after = codistribution_on(sw, tuned, u=w_applied).inner
    return TikhonovResult(
        t=ts,
        w=w_applied,
        signal=sig,
        x_nominal=xn,
        x_tuned=tuned.x,
        inner_before=before,
        inner_after=after,
        reading=reading,
        delta=d,
        solver=kind,
        system=sw,
    )


# -- the nearly orthogonal feedback ODE (3.39)–(3.46), Theorem 7 --------------------------------


@dataclass(frozen=True)
class OrthogonalizingODE:
    """The augmented system (x, u) of (3.45): ẋ = f0 + f1 u, u̇ = ζ2 u² + ζ1 u + ζ0.

    From (3.43), u̇ = −(1/m)(l u + c0) (h_x f)/(δ + ‖h_x‖²), where trace(f h_x (h_xᵀh_x + δI)⁻¹)
    = h_x f/(δ + ‖h_x‖²) (an identity for the rank-one h_xᵀh_x). The text's justification,
    (h_xᵀh_x)(h_xᵀh_x + δI)⁻¹ ≈ I, is false for n ≥ 2 (the left side has rank one); what (3.43)
    does is take ∇u parallel to h_x, the minimum-norm ∇u satisfying the PDE (3.40). This δ is
    unrelated to the δ of :func:`tikhonov_tuning`.

    Attributes
    ----------
    system : obsrs.System
        The augmented system, states (x1, x2, u); its outputs are the original ones.
    m, l, c0 : sympy.Expr
        m = h_x f1, l = h_x ∂f1/∂x h_xᵀ + f1ᵀ ∂²h h_xᵀ (3.41), c0 = ⟨dL_{f0}h, h_x⟩.
    zeta : tuple of sympy.Expr
        (ζ0, ζ1, ζ2) of (3.44).
    delta : float
        δ of (3.43).

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import orthogonalizing_control_ode
    >>> s = obsrs.System("x1 x2", ["-2*x1 + x2 + x1*u", "-x2"], ["x1"], inputs="u")
    >>> ode = orthogonalizing_control_ode(s, delta=0.1)
    >>> ode.m, ode.l, ode.c0, ode.initial_state([1.0, 0.5])
    (x1, 1, -2, array([1. , 0.5, 2. ]))
    """

    system: System
    m: sp.Expr
    l: sp.Expr
    c0: sp.Expr
    zeta: tuple[sp.Expr, sp.Expr, sp.Expr]
    delta: float
    base: System = field(repr=False)

    def initial_state(self, x0: Any) -> np.ndarray:
        """Return (x0, u(0)) with u(0) = −c0/l at x0 (3.46).

        Parameters
        ----------
        x0 : array_like, shape (2,)
            The initial state.

        Returns
        -------
        ndarray, shape (3,)

        Raises
        ------
        ValueError
            Where l(x0) = 0 or m(x0) = 0 ((3.43)–(3.46) divide by both).

        Examples
        --------
        >>> import obsrs
        >>> from obsrs.control.active import orthogonalizing_control_ode
        >>> s = obsrs.System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")
        >>> orthogonalizing_control_ode(s, delta=1.0).initial_state([1.0, 0.3])
        array([ 1. ,  0.3, -0.6])
        """
        x = state_vector("x0", x0, 2)
        m, l, c0 = _num(self.base, [self.m, self.l, self.c0], x)
        if l == 0:
            raise ValueError(f"l(x0) = 0 at x0 = {x.tolist()}: u(0) = −c0/l (3.46) is undefined")
        if m == 0:
            raise ValueError(f"m(x0) = 0 at x0 = {x.tolist()}: u̇ of (3.43) divides by m")
        return np.array([*x, -c0 / l])

    @integrates
    def simulate(self, x0: Any, t_final: float, dt: float, **integrator: Unpack[Integrator]) -> Any:
        """Simulate (3.45) from (x0, u(0)) of (3.46).

        Parameters
        ----------
        x0 : array_like, shape (2,)
            The initial state x0 (u(0) is computed).
        t_final, dt : float
            Horizon and grid.
        method, rtol, atol, substeps, max_steps, times
            The integrator keywords of :func:`obsrs.simulate`.

        Returns
        -------
        SimulationResult
            States (x1, x2, u).

        Examples
        --------
        >>> import obsrs
        >>> from obsrs.control.active import orthogonalizing_control_ode
        >>> s = obsrs.System("x1 x2", ["-2*x1 + x2 + x1*u", "-x2"], ["x1"], inputs="u")
        >>> r = orthogonalizing_control_ode(s, delta=0.1).simulate([1.0, 0.5], 1.0, 0.1)
        >>> float(abs(r.x[:, 2] - 2).max()) < 1e-12
        True
        """
        return self.system.simulate(self.initial_state(x0), t_final, dt, **integrator)


def orthogonalizing_control_ode(
    system: System, *, delta: float, output: int = 0, name: str | None = None
) -> OrthogonalizingODE:
    """Build the ODE (3.45) whose solution u makes dO′ nearly orthogonal (Section 3.4).

    Parameters
    ----------
    system : obsrs.System
        A control-affine system with two states and one input (3.39).
    delta : float
        δ > 0 of (3.43).
    output : int, optional
        Which output is h.
    name : str, optional
        The name of the control state (default the input's name).

    Returns
    -------
    OrthogonalizingODE

    Raises
    ------
    ValueError
        For n ≠ 2 or p ≠ 1, δ ≤ 0, or where m ≡ 0 or l ≡ 0: the heuristic divides by m, and
        l ≡ 0 means the control has no first-order effect on ⟨dh, dL_f h⟩ ((3.56) is such a
        system: the text solves its PDE by hand instead).

    Examples
    --------
    >>> import obsrs
    >>> from obsrs.control.active import orthogonalizing_control_ode
    >>> s = obsrs.System("x1 x2", ["x1**2/2 + x2 + exp(x2)*u1", "x1**2"], ["x1"], inputs="u1")
    >>> orthogonalizing_control_ode(s, delta=1.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: l(x) ≡ 0 for this system: the control does not change ⟨dh, dL_f h⟩ ...
    """
    X, h, f0, F = _setup(system, output, "orthogonalizing_control_ode")
    _need_n2(system, "Section 3.4 (orthogonalizing_control_ode)")
    if system.n_inputs != 1:
        raise ValueError(f"(3.39) has one input; this system has {system.n_inputs}")
    dl = float(delta)
    if not (np.isfinite(dl) and dl > 0):
        raise ValueError(f"delta must be positive and finite, got {delta!r}")
    r = affine_rows(system, output=output)
    hx = r.h_x
    f1 = F[:, 0]
    m = sp.simplify((hx * f1)[0])
    l_ = sp.simplify(_dot(r.g[1], hx))
    c0 = sp.simplify(_dot(r.g[0], hx))
    if m == 0:
        raise ValueError("m(x) = h_x f1 ≡ 0 for this system: u̇ of (3.43) divides by m")
    if l_ == 0:
        raise ValueError(
            "l(x) ≡ 0 for this system: the control does not change ⟨dh, dL_f h⟩ to first order, "
            "so (3.46) u(0) = −c0/l is undefined (Section 3.4)"
        )
    L0 = r.lie[0]
    D = dl + _dot(hx, hx)
    zeta2 = sp.simplify(-l_ / D)
    zeta1 = sp.simplify(-(l_ * L0 / m + c0) / D)
    zeta0 = sp.simplify(-c0 * L0 / (m * D))
    u = system.inputs[0]
    us = sp.Symbol(name or u.name)
    f = [e.subs(u, us) for e in system.f]
    aug = System(
        [*system.states, us],
        [*f, zeta2 * us**2 + zeta1 * us + zeta0],
        list(system.h),
        params=dict(zip(system.param_symbols, system.param_values.tolist(), strict=True)),
    )
    return OrthogonalizingODE(
        system=aug, m=m, l=l_, c0=c0, zeta=(zeta0, zeta1, zeta2), delta=dl, base=system
    )
