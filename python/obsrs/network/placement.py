"""Sensor placement by D-optimal design (Section 6.2, equations (6.8)-(6.12)).

Given per-sensor observability Gramians ``W_i`` (the split (6.9) of the network's Gramian,
``W_O = sum_i beta_i W_i``), choose at most ``r`` sensors minimising the cost (6.10)

    F(beta) = log det (sum_i beta_i W_i)^{-1},   beta in {0, 1}^K,  sum_i beta_i <= r

(with ``weights``, the budget is ``sum_i w_i beta_i <= r``). Chapter 8 accepts a placement when
``F <= 0``, i.e. ``det W_O >= 1``; :func:`minimum_sensors` finds the smallest ``r`` for which the
optimal cost is below such a threshold.

Singular sums. A set whose Gramian sum is singular (the sensors leave part of the state
unobservable; with rank-deficient per-sensor Gramians, as in sparse networks, most small sets
are like this) has cost ``+inf``. Internally the Gramians are Jacobi scaled (``D = diag(sum_i
W_i)``, ``W_i <- D^-1/2 W_i D^-1/2``; this only shifts every cost by ``log det D``), and a sum is
singular when a Cholesky pivot is not above ``singular_tol`` in these units. The heuristics
(greedy, swaps) maximise ``log det(delta I + W_S)`` with a small ridge ``delta`` so that they
raise the rank first and find a nonsingular set whenever they can; the exact methods
(branch and bound, exhaustive) prune by rank counts and report status ``"infeasible"`` when no
set within the budget is nonsingular.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from obsrs import _obscore
from obsrs.errors import SolverError
from obsrs.gramians import GramianResult

__all__ = [
    "PLACEMENT_METHODS",
    "MinimumSensors",
    "Placement",
    "minimum_sensors",
    "place_sensors",
    "place_sensors_many",
]

#: The placement algorithms, the valid values of ``method`` (``METHODS`` is its deprecated
#: name; :data:`obsrs.simulation.METHODS` are the integrators).
PLACEMENT_METHODS = (
    "branch-and-bound",
    "outer-approximation",
    "greedy",
    "relaxation",
    "exhaustive",
)

ProgressCallback = Callable[[int, float, float, float], None]


def _deprecated_methods() -> tuple[str, ...]:
    """Return PLACEMENT_METHODS with the warning of its deprecated name ``METHODS``."""
    warnings.warn(
        "METHODS of obsrs.network is deprecated; use PLACEMENT_METHODS "
        "(obsrs.simulation.METHODS are the integrators)",
        DeprecationWarning,
        stacklevel=3,  # the code that read the attribute (through a module __getattr__)
    )
    return PLACEMENT_METHODS


def __getattr__(name: str) -> Any:
    if name == "METHODS":
        return _deprecated_methods()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class Placement:
    """The result of :func:`place_sensors`: the chosen sensors, their cost (6.10), its bound.

    Attributes
    ----------
    sensors : tuple of int
        The chosen candidate indices (rows of the Gramian stack), sorted.
    cost : float
        ``-log det(sum_{i in sensors} W_i)`` (6.10); ``inf`` when the sum is singular.
    lower_bound : float
        A certified lower bound on the optimal cost (``-inf`` when the method gives none,
        ``inf`` when every set within the budget is singular).
    gap : float
        ``cost - lower_bound`` (``0`` when both are ``inf``).
    history : list of (int, float, float, float)
        ``(iteration, lower, upper, seconds)`` rows (nodes for branch and bound, MILP masters
        for the outer approximation).
    status : str
        ``"optimal"`` (certified within ``gap_tol``), ``"infeasible"`` (certified: no
        nonsingular set within the budget), ``"time_limit"``, ``"iteration_limit"`` (stopped;
        ``lower_bound`` is still valid) or ``"heuristic"`` (no certificate).
    method : str
        The method that produced it.
    nodes_explored : int
        The work done: search-tree nodes (branch and bound), subsets (exhaustive), gain
        evaluations (greedy) or MILP masters (outer approximation).
    message : str
        A human-readable note (e.g. why a result is singular).
    nodes : tuple
        The labels of the chosen sensors: the candidates of a
        :class:`~obsrs.network.SensorGramians` (node labels of the graph), the channels of a
        split :class:`~obsrs.GramianResult`, or the indices ``sensors`` for a plain stack.

    Examples
    --------
    >>> import networkx as nx
    >>> from obsrs.network import place_sensors, sensor_gramians, sis
    >>> net = sis(nx.path_graph(["a", "b", "c", "d"]), 0.2, 0.5)
    >>> p = place_sensors(sensor_gramians(net, 0.1, 10.0, 0.1), 2)
    >>> p.sensors, p.nodes, p.status
    ((0, 3), ('a', 'd'), 'optimal')
    """

    sensors: tuple[int, ...]
    cost: float
    lower_bound: float
    gap: float
    history: list[tuple[int, float, float, float]] = field(repr=False)
    status: str
    method: str
    nodes_explored: int = 0
    message: str = ""
    nodes: tuple[Any, ...] | None = None

    def __post_init__(self) -> None:
        if self.nodes is None:
            object.__setattr__(self, "nodes", tuple(self.sensors))

    @property
    def det(self) -> float:
        """``det W_O`` of the chosen sensors, ``exp(-cost)``."""
        if self.cost > 745.0:
            return 0.0
        return math.exp(-self.cost) if self.cost > -709.0 else math.inf

    @property
    def certified(self) -> bool:
        """Whether the result is proven optimal (or proven infeasible)."""
        return self.status in ("optimal", "infeasible")


@dataclass(frozen=True)
class MinimumSensors:
    """The result of :func:`minimum_sensors`; unpacks as ``r, placement = ...``.

    Attributes
    ----------
    r : int or None
        The smallest number of sensors whose optimal cost is ``<= max_cost`` (``None`` when
        even all sensors together do not reach it).
    placement : Placement
        The optimal placement with ``r`` sensors (all sensors when ``r`` is None); its
        ``nodes`` are the chosen sensors' labels.
    tried : list of (int, float, float)
        ``(r, lower, upper)`` for every ``r`` examined: bounds on the optimal cost.
    certified : bool
        Whether minimality is proven (exact method, no limit reached).

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.network import minimum_sensors
    >>> W = np.stack([np.diag([4.0, 0.0]), np.diag([0.0, 4.0]), np.diag([0.5, 0.5])])
    >>> r, placement = minimum_sensors(W)
    >>> r, placement.sensors, round(placement.det, 9)
    (2, (0, 1), 16.0)
    """

    r: int | None
    placement: Placement
    tried: list[tuple[int, float, float]]
    certified: bool

    def __iter__(self) -> Iterator[Any]:
        return iter((self.r, self.placement))


# -------------------------------------------------------------------------------------------
# validation
# -------------------------------------------------------------------------------------------


def _as_gramians(gramians: Any) -> tuple[np.ndarray, tuple[Any, ...] | None]:
    """Return the stack (K, s, s) and the candidate labels (None for a plain array)."""
    labels = None
    if isinstance(gramians, GramianResult):
        if gramians.split is None:
            raise ValueError(
                "gramians is a total Gramian; placement needs the per-sensor split "
                "(obsrs.network.sensor_gramians, or split=True)"
            )
        labels = tuple(gramians.channels)
        gramians = gramians.split  # the final per-sensor stack, also of a running result
    try:
        g = np.asarray(gramians, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"gramians must be a real array of shape (K, s, s): {exc}") from None
    if g.ndim != 3 or g.shape[1] != g.shape[2] or g.shape[0] < 1 or g.shape[1] < 1:
        raise ValueError(f"gramians must have shape (K, s, s) with K, s >= 1, got {g.shape}")
    if labels is not None and len(labels) != g.shape[0]:
        labels = None
    return np.ascontiguousarray(g), labels


def _labelled(p: Placement, labels: tuple[Any, ...] | None) -> Placement:
    """Return ``p`` with ``nodes`` the candidate labels of its sensors."""
    if labels is None:
        return p
    return dataclasses.replace(p, nodes=tuple(labels[i] for i in p.sensors))


def _as_weights(weights: Any, k: int) -> np.ndarray | None:
    if weights is None:
        return None
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (k,):
        raise ValueError(f"weights must have shape ({k},), got {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError("weights must be finite and > 0")
    return np.ascontiguousarray(w)


def _check_r(r: Any, k: int, weights: np.ndarray | None) -> float:
    if weights is None:
        if isinstance(r, bool) or not isinstance(r, int | np.integer):
            if not (isinstance(r, float | np.floating) and float(r).is_integer()):
                raise ValueError(f"r must be an integer number of sensors, got {r!r}")
        if not 1 <= int(r) <= k:
            raise ValueError(f"r must satisfy 1 <= r <= K = {k}, got {r}")
        return float(int(r))
    rr = float(r)
    if not math.isfinite(rr) or rr <= 0:
        raise ValueError(f"r (the budget) must be finite and > 0, got {r}")
    if rr < float(weights.min()):
        raise ValueError(f"r = {rr} is below the cheapest sensor's weight {weights.min()}")
    return rr


def _check_method(method: str) -> None:
    if method not in PLACEMENT_METHODS:
        valid = ", ".join(repr(m) for m in PLACEMENT_METHODS)
        raise ValueError(f"unknown method {method!r}; valid methods are {valid}")


def _problem(g: np.ndarray, r: float, weights: np.ndarray | None, singular_tol: float) -> Any:
    return _obscore.PlacementProblem(g, r, weights, singular_tol)


def _gap(cost: float, lower: float) -> float:
    if cost == math.inf and lower == math.inf:
        return 0.0
    if math.isinf(cost) or math.isinf(lower):
        return math.inf
    return max(cost - lower, 0.0)


def _from_dict(d: dict[str, Any], method: str, message: str = "") -> Placement:
    cost, lower = float(d["cost"]), float(d["lower_bound"])
    if not message and math.isinf(cost) and cost > 0:
        message = (
            "no nonsingular set within the budget exists"
            if d["status"] == "infeasible"
            else "no nonsingular set was found: the chosen sensors leave part of the state "
            "unobservable"
        )
    return Placement(
        sensors=tuple(int(i) for i in d["sensors"]),
        cost=cost,
        lower_bound=lower,
        gap=_gap(cost, lower),
        history=[(int(a), float(b), float(c), float(t)) for a, b, c, t in d["history"]],
        status=str(d["status"]),
        method=method,
        nodes_explored=int(d["nodes"]),
        message=message,
    )


def _reporter(progress: bool | ProgressCallback, method: str) -> ProgressCallback | None:
    if callable(progress):
        return progress
    if progress:
        what = "nodes" if method == "branch-and-bound" else "iteration"
        last = [0, 0.0]  # the previous line's (iteration, seconds), for the rate

        def report(it: int, lower: float, upper: float, t: float) -> None:
            dt = t - last[1]
            rate = f", {(it - last[0]) / dt:.0f} {what}/s" if dt > 0 and it >= last[0] else ""
            last[0], last[1] = it, t
            print(
                f"[place_sensors {method}] {what} {it}: incumbent {upper:.6g} "
                f"bound {lower:.6g} gap {_gap(upper, lower):.3g} ({t:.1f} s{rate})",
                file=sys.stderr,
                flush=True,
            )

        return report
    return None


# -------------------------------------------------------------------------------------------
# methods
# -------------------------------------------------------------------------------------------


def _branch_and_bound(
    prob: Any,
    gap_tol: float,
    time_limit: float | None,
    max_iter: int | None,
    report: ProgressCallback | None,
    target: float | None = None,
    initial: list[int] | None = None,
) -> Placement:
    bnb = _obscore.PlacementBnb(
        prob,
        gap_tol=gap_tol,
        time_limit=math.inf if time_limit is None else float(time_limit),
        max_nodes=max_iter,
        target=target,
        initial=initial,
    )
    while not bnb.step(1.0):  # chunks: progress lines and Ctrl-C between them
        if report is not None:
            cost, lower, nodes, _open, t = bnb.progress()
            report(nodes, lower, cost, t)
    res = _from_dict(bnb.result(), "branch-and-bound")
    if report is not None:
        report(
            res.nodes_explored, res.lower_bound, res.cost, res.history[-1][3] if res.history else 0
        )
    return res


def _solve_relaxation(prob: Any, weights: np.ndarray | None, r: float) -> np.ndarray | None:
    """Solve the continuous relaxation of (6.10), ``0 <= beta <= 1``, by cvxpy's ``log_det``.

    Solved on the Jacobi-scaled Gramians (better conditioned; same argmax). Returns ``None``
    when the sum of all Gramians is singular (the relaxation is unbounded).
    """
    import cvxpy as cp

    k = prob.k
    if math.isinf(prob.cost(list(range(k)))):
        return None
    ws = np.asarray(prob.scaled_gramians())
    s = ws.shape[1]
    beta = cp.Variable(k)
    m = cp.reshape(ws.reshape(k, s * s).T @ beta, (s, s), order="C")
    m = 0.5 * (m + m.T)
    w = np.ones(k) if weights is None else weights
    cons = [beta >= 0, beta <= 1, w @ beta <= r]
    problem = cp.Problem(cp.Maximize(cp.log_det(m)), cons)
    solver = cp.CLARABEL if "CLARABEL" in cp.installed_solvers() else cp.SCS
    try:
        problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise SolverError(f"the relaxation solver {solver} failed: {exc}") from None
    if beta.value is None:
        raise SolverError(f"the relaxation solver {solver} returned {problem.status}")
    return np.clip(np.asarray(beta.value, dtype=np.float64), 0.0, 1.0)


def _round(beta: np.ndarray, weights: np.ndarray | None, r: float) -> list[int]:
    order = np.lexsort((np.arange(beta.size), -beta))
    w = np.ones(beta.size) if weights is None else weights
    chosen, used = [], 0.0
    for i in order:
        if used + w[i] <= r + 1e-12:
            chosen.append(int(i))
            used += w[i]
    return sorted(chosen)


def _relaxation(prob: Any, weights: np.ndarray | None, r: float, gap_tol: float) -> Placement:
    t0 = time.perf_counter()
    beta = _solve_relaxation(prob, weights, r)
    if beta is None:
        d = prob.greedy(swap=False)
        d = dict(d, status="infeasible", lower_bound=math.inf, cost=math.inf)
        return _from_dict(d, "relaxation", "the sum of all Gramians is singular")
    sensors = _round(beta, weights, r)
    cost = prob.cost(sensors)
    # The certified bound from the relaxed point (concavity of log det; equal to the
    # relaxation's value at its optimum, and valid even where the solver is inexact).
    lower = min(prob.concavity_bound(np.ascontiguousarray(beta)), cost)
    status = "optimal" if cost - lower <= gap_tol else "heuristic"
    t = time.perf_counter() - t0
    return Placement(
        sensors=tuple(sensors),
        cost=cost,
        lower_bound=lower,
        gap=_gap(cost, lower),
        history=[(1, lower, cost, t)],
        status=status,
        method="relaxation",
        nodes_explored=1,
        message="top-r rounding of the continuous relaxation; lower_bound is its value",
    )


def _outer_approximation(
    prob: Any,
    weights: np.ndarray | None,
    r: float,
    gap_tol: float,
    time_limit: float | None,
    max_iter: int | None,
    report: ProgressCallback | None,
) -> Placement:
    """Algorithm 2: MILP masters (6.12) with cuts from (6.11), started at the relaxation."""
    import cvxpy as cp

    t0 = time.perf_counter()
    k = prob.k
    beta0 = _solve_relaxation(prob, weights, r)
    if beta0 is None:
        d = prob.greedy(swap=False)
        d = dict(d, status="infeasible", lower_bound=math.inf, cost=math.inf)
        return _from_dict(d, "outer-approximation", "the sum of all Gramians is singular")
    w = np.ones(k) if weights is None else weights
    cuts_g: list[np.ndarray] = []
    cuts_c: list[float] = []

    def add_cut(b: np.ndarray) -> None:
        # alpha >= F(b) + grad F(b) . (beta - b); a singular point gives the cut of the
        # regularised F_delta <= F, still valid.
        f, grad, _reg = prob.cost_gradient(np.ascontiguousarray(b, dtype=np.float64))
        grad = np.asarray(grad)
        cuts_g.append(grad)
        cuts_c.append(float(f - grad @ b))

    add_cut(beta0)
    z_up, z_low = math.inf, -math.inf
    best: list[int] | None = None
    history: list[tuple[int, float, float, float]] = []
    status, it, note = "iteration_limit", 0, ""
    visited: set[tuple[int, ...]] = set()
    while True:
        if max_iter is not None and it >= max_iter:
            status = "iteration_limit"
            break
        elapsed = time.perf_counter() - t0
        if time_limit is not None and elapsed >= time_limit:
            status = "time_limit"
            break
        it += 1
        beta = cp.Variable(k, boolean=True)
        alpha = cp.Variable()
        g = np.vstack(cuts_g)
        c = np.asarray(cuts_c)
        master = cp.Problem(cp.Minimize(alpha), [alpha >= c + g @ beta, w @ beta <= r])
        opts: dict[str, Any] = {"mip_rel_gap": 0.0, "mip_abs_gap": 1e-9, "output_flag": False}
        if time_limit is not None:
            opts["time_limit"] = max(time_limit - elapsed, 1e-3)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate" at limits
                master.solve(solver=cp.HIGHS, **opts)
        except cp.error.SolverError as exc:
            raise SolverError(f"the HiGHS master problem failed: {exc}") from None
        if master.status in ("infeasible", "infeasible_inaccurate"):
            status = "optimal" if best is not None else "infeasible"
            break
        if beta.value is None or alpha.value is None:
            status = "time_limit"
            break
        bhat = np.round(np.asarray(beta.value)).clip(0, 1)
        solved = master.status == "optimal"
        if solved:
            # Z^L := alpha_hat; masters only gain cuts, so keep the running maximum. A master
            # stopped by its time limit gives no bound (only a point for Z^U).
            z_low = max(z_low, float(alpha.value))
        sensors = tuple(int(i) for i in np.flatnonzero(bhat > 0.5))
        f = prob.cost(list(sensors))
        if f < z_up:
            z_up, best = f, list(sensors)
        history.append((it, z_low, z_up, time.perf_counter() - t0))
        if report is not None:
            report(it, z_low, z_up, time.perf_counter() - t0)
        if not solved:
            status = "time_limit"
            break
        if z_up - z_low <= gap_tol:
            status = "optimal"
            break
        if sensors in visited:
            # A visited point gives no new cut: converged up to the solvers' tolerances.
            converged = z_up - z_low <= 1e-6 * max(1.0, abs(z_up))
            status = "optimal" if converged else "iteration_limit"
            note = "" if converged else "the master repeated a visited point (tolerances)"
            break
        visited.add(sensors)
        add_cut(bhat)
    if best is None:
        best = _round(beta0, weights, r)
        z_up = prob.cost(best)
    lower = min(z_low, z_up)
    return Placement(
        sensors=tuple(sorted(best)),
        cost=z_up,
        lower_bound=lower,
        gap=_gap(z_up, lower),
        history=history,
        status=status,
        method="outer-approximation",
        nodes_explored=it,
        message=note if math.isfinite(z_up) else "no nonsingular set was found",
    )


# -------------------------------------------------------------------------------------------
# public API
# -------------------------------------------------------------------------------------------


def place_sensors(
    gramians: Any,
    r: float,
    method: str = "branch-and-bound",
    weights: Any = None,
    *,
    time_limit: float | None = 60.0,
    max_iter: int | None = None,
    gap_tol: float = 1e-6,
    progress: bool | ProgressCallback = False,
    singular_tol: float = _obscore.SINGULAR_TOL,
    max_subsets: int = 10_000_000,
) -> Placement:
    """Optimal sensor placement (6.10): minimise ``log det(sum_i beta_i W_i)^{-1}``.

    Parameters
    ----------
    gramians : SensorGramians, GramianResult or array_like, shape (K, s, s)
        The per-sensor Gramians ``W_{O,i}`` (6.9): the result of
        :func:`obsrs.network.sensor_gramians` (the answer then names the chosen nodes), a
        split :class:`obsrs.GramianResult`, or a plain stack of symmetric positive
        semidefinite matrices (tiny asymmetry and negative eigenvalues within ``1e-8``
        relative are tolerated and cleaned).
    r : int or float
        The number of sensors, ``1 <= r <= K`` (with ``weights``: the budget
        ``sum_i w_i beta_i <= r``). Adding a sensor never raises the cost, so with unit
        weights the optimum uses exactly ``r`` sensors.
    method : str, optional
        One of :data:`PLACEMENT_METHODS`:

        - ``"branch-and-bound"`` (default): exact best-first branch and bound in Rust. Node
          bounds: the concavity bound (concavity of ``log det`` gives, for any ``M0`` positive
          definite, ``log det M <= log det M0 + tr(M0^-1 M) - s``, bounded over the
          completions by the top-k (knapsack) sum of ``tr(M0^-1 W_i)``, ``M0`` an iterate of
          the node's continuous relaxation) and, where the completions have little rank to
          spare (``r * rank W_i`` close to ``s``), the projected bound: ``log det G_F^T G_F``
          of the fixed sensors plus the concavity bound of the placement problem projected
          onto the complement of their range (plus an excess term when the ranks exceed it);
          where every completion exactly fills that complement (``r * rank W_i = s``), the
          scaled Fischer bound: ``log det W_T <= sum_{j in T} log det(G_j^T L G_j) - log det L``
          for every ``L`` positive definite (Fischer's inequality on the square factor of
          ``W_T``), lowered by descent in ``L`` from the relaxation's ``M0^-1``, where it is
          already below the concavity bound. Variable fixing from the bounds' linear forms,
          an incumbent from greedy, swaps, randomised roundings of the root relaxation and
          node roundings; small subtrees are enumerated;
          batches of open nodes are evaluated in parallel (results independent of the number
          of threads). Certifies the optimum.
        - ``"outer-approximation"``: Algorithm 2 of the dissertation, MILP masters (6.12)
          solved by HiGHS through cvxpy with cuts from the gradient (6.11) at each visited
          point, started at the continuous relaxation. Reports the bounds it reaches; on all
          but small instances these stay near the relaxation's.
        - ``"greedy"``: submodular greedy with low-rank gain updates, then a swap local
          search. No certificate.
        - ``"relaxation"``: the convex relaxation ``0 <= beta <= 1`` by cvxpy's ``log_det``,
          rounded to the top-r; its value is the (certified) lower bound.
        - ``"exhaustive"``: every subset of size ``r`` (every maximal affordable subset with
          weights), in Rust over rayon; refused beyond ``max_subsets`` subsets.
    weights : array_like, shape (K,), optional
        Per-sensor costs ``w_i > 0`` for a budget constraint.
    time_limit : float or None, optional
        Seconds (branch and bound, outer approximation); ``None`` for none.
    max_iter : int or None, optional
        Node limit (branch and bound) or master limit (outer approximation).
    gap_tol : float, optional
        Absolute optimality tolerance in nats.
    progress : bool or callable, optional
        ``True`` prints progress lines to stderr (incumbent, bound, gap, and nodes per second
        for the branch and bound); a callable receives ``(iteration, lower, upper, seconds)``
        (``iteration`` is the node count for the branch and bound). The same rows are kept in
        the result's ``history``, to plot the convergence.
    singular_tol : float, optional
        Cholesky pivot (Jacobi-scaled units) at or below which a sum counts as singular
        (cost ``+inf``).
    max_subsets : int, optional
        The exhaustive search's limit.

    Returns
    -------
    Placement
        ``sensors`` (candidate indices), ``nodes`` (their labels), the cost, the certified
        lower bound and the status.

    Raises
    ------
    ValueError
        Bad shapes, non-finite entries, non-symmetric or indefinite Gramians, ``r`` out of
        range, an unknown method, or an exhaustive search that is too large.
    obsrs.SolverError
        A cvxpy / HiGHS solver failure.

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.network import place_sensors
    >>> rng = np.random.default_rng(0)
    >>> G = rng.standard_normal((8, 4, 2))
    >>> W = G @ G.transpose(0, 2, 1)  # eight rank-2 Gramians of 4 states
    >>> p = place_sensors(W, 2)
    >>> p.sensors == place_sensors(W, 2, method="exhaustive").sensors, p.certified
    (True, True)
    """
    _check_method(method)
    g, labels = _as_gramians(gramians)
    k = g.shape[0]
    w = _as_weights(weights, k)
    rr = _check_r(r, k, w)
    if not (math.isfinite(gap_tol) and gap_tol >= 0):
        raise ValueError(f"gap_tol must be finite and >= 0, got {gap_tol}")
    if time_limit is not None and not time_limit > 0:
        raise ValueError(f"time_limit must be > 0 or None, got {time_limit}")
    if max_iter is not None and max_iter < 1:
        raise ValueError(f"max_iter must be >= 1 or None, got {max_iter}")
    prob = _problem(g, rr, w, singular_tol)
    report = _reporter(progress, method)
    if method == "branch-and-bound":
        res = _branch_and_bound(prob, gap_tol, time_limit, max_iter, report)
    elif method == "greedy":
        res = _from_dict(prob.greedy(swap=True), "greedy")
    elif method == "exhaustive":
        res = _from_dict(prob.exhaustive(int(max_subsets)), "exhaustive")
    elif method == "relaxation":
        res = _relaxation(prob, w, rr, gap_tol)
    else:
        res = _outer_approximation(prob, w, rr, gap_tol, time_limit, max_iter, report)
    return _labelled(res, labels)


def minimum_sensors(
    gramians: Any,
    max_cost: float = 0.0,
    method: str = "branch-and-bound",
    *,
    time_limit: float | None = 60.0,
    max_iter: int | None = None,
    progress: bool | ProgressCallback = False,
    singular_tol: float = _obscore.SINGULAR_TOL,
    max_subsets: int = 10_000_000,
) -> MinimumSensors:
    """Find the smallest number of sensors whose optimal cost (6.10) is ``<= max_cost``.

    Chapter 8 accepts a placement when ``det W_O >= 1``, which is ``max_cost = 0``. The
    optimal cost is non-increasing in ``r``, so ``r`` is scanned upwards from the smallest
    value whose ranks can reach ``s``. With ``"branch-and-bound"`` each ``r`` is first a
    decision problem (stop at the first set with cost ``<= max_cost``; prune nodes whose bound
    cannot reach it), and the found ``r`` is then solved to optimality; with
    ``"exhaustive"`` each ``r`` is enumerated. Both give a certified minimum unless a limit
    is reached. The heuristics (``"greedy"``, ``"relaxation"``, ``"outer-approximation"``)
    return the first ``r`` at which *their* placement reaches the threshold, an upper bound
    on the minimum.

    Parameters
    ----------
    gramians : SensorGramians, GramianResult or array_like, shape (K, s, s)
        The per-sensor Gramians, as for :func:`place_sensors`.
    max_cost : float, optional
        The accepted cost (``0`` means ``det W_O >= 1``).
    method : str, optional
        One of :data:`PLACEMENT_METHODS` (see :func:`place_sensors`).
    time_limit, max_iter, progress, singular_tol, max_subsets
        As for :func:`place_sensors`; the limits apply to each solve.

    Returns
    -------
    MinimumSensors
        Unpacks as ``r, placement``; ``r`` is ``None`` when even all ``K`` sensors do not
        reach ``max_cost``. ``placement.nodes`` are the labels of the chosen sensors.

    Raises
    ------
    ValueError
        As for :func:`place_sensors`, or a NaN ``max_cost``.
    obsrs.SolverError
        A cvxpy / HiGHS solver failure.

    Examples
    --------
    >>> import networkx as nx
    >>> from obsrs.network import minimum_sensors, sensor_gramians, sis
    >>> net = sis(nx.path_graph(["a", "b", "c"]), 0.2, 0.5)
    >>> r, placement = minimum_sensors(sensor_gramians(net, 0.1, 10.0, 0.1), max_cost=3.0)
    >>> r, placement.nodes
    (2, ('a', 'c'))
    """
    _check_method(method)
    g, labels = _as_gramians(gramians)
    found = _minimum_sensors(
        g, float(max_cost), method, time_limit, max_iter, progress, singular_tol, max_subsets
    )
    return dataclasses.replace(found, placement=_labelled(found.placement, labels))


def _minimum_sensors(
    g: np.ndarray,
    max_cost: float,
    method: str,
    time_limit: float | None,
    max_iter: int | None,
    progress: bool | ProgressCallback,
    singular_tol: float,
    max_subsets: int,
) -> MinimumSensors:
    k = g.shape[0]
    if math.isnan(max_cost):
        raise ValueError("max_cost must not be NaN")
    report = _reporter(progress, method)
    exact = method in ("branch-and-bound", "exhaustive")
    full = _problem(g, float(k), None, singular_tol)
    ranks = sorted(full.ranks, reverse=True)
    s = g.shape[1]
    r0 = next((i + 1 for i in range(k) if sum(ranks[: i + 1]) >= s), k)
    full_cost = full.cost(list(range(k)))
    tried: list[tuple[int, float, float]] = []
    certified = exact
    if full_cost > max_cost:
        placement = Placement(
            sensors=tuple(range(k)),
            cost=full_cost,
            lower_bound=full_cost,
            gap=0.0,
            history=[],
            status="optimal" if math.isfinite(full_cost) else "infeasible",
            method=method,
            message=f"even all {k} sensors have cost {full_cost:.6g} > max_cost",
        )
        return MinimumSensors(None, placement, [(k, full_cost, full_cost)], True)
    for r in range(r0, k + 1):
        prob = _problem(g, float(r), None, singular_tol)
        if method == "branch-and-bound":
            dec = _branch_and_bound(prob, 0.0, time_limit, max_iter, report, target=max_cost)
            tried.append((r, dec.lower_bound, dec.cost))
            if dec.cost <= max_cost:
                res = _branch_and_bound(
                    prob, 1e-6, time_limit, max_iter, report, initial=list(dec.sensors)
                )
                certified = certified and res.certified
                return MinimumSensors(r, res, tried, certified)
            if dec.status not in ("optimal", "infeasible"):
                certified = False
            continue
        if method == "exhaustive":
            res = _from_dict(prob.exhaustive(int(max_subsets)), "exhaustive")
        elif method == "greedy":
            res = _from_dict(prob.greedy(swap=True), "greedy")
        elif method == "relaxation":
            res = _relaxation(prob, None, float(r), 1e-6)
        else:
            res = _outer_approximation(prob, None, float(r), 1e-6, time_limit, max_iter, report)
        tried.append((r, res.lower_bound, res.cost))
        if res.cost <= max_cost:
            return MinimumSensors(r, res, tried, certified and res.certified)
    # Unreachable in exact arithmetic (the full set reaches max_cost); kept for safety.
    res = _from_dict(full.greedy(swap=False), method)
    return MinimumSensors(None, res, tried, False)


def _place_one(gramians: Any, r: float, method: str, options: dict[str, Any]) -> Placement:
    """One placement problem (a task of :func:`place_sensors_many`)."""
    return place_sensors(gramians, r, method, **options)


def place_sensors_many(
    problems: Sequence[Any],
    r: float | Sequence[float],
    method: str = "branch-and-bound",
    weights: Any = None,
    *,
    executor: Any = None,
    time_limit: float | None = 60.0,
    max_iter: int | None = None,
    gap_tol: float = 1e-6,
    singular_tol: float = _obscore.SINGULAR_TOL,
    max_subsets: int = 10_000_000,
) -> list[Placement]:
    """Solve many independent placement problems (6.10), on ``executor`` when one is given.

    Parameters
    ----------
    problems : sequence
        The per-sensor Gramians of each problem, as :func:`place_sensors` takes them.
    r : int, float or sequence
        The number of sensors (or budget), one for all problems or one per problem.
    method, weights : optional
        As :func:`place_sensors`, the same for every problem.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Where the problems run, one task each (a placement search is long enough to be worth
        a task); without it they run here one after another.
    time_limit, max_iter, gap_tol, singular_tol, max_subsets
        As :func:`place_sensors`, for each problem.

    Returns
    -------
    list of Placement
        In the order of ``problems``; the same as :func:`place_sensors` on each.

    Raises
    ------
    ValueError
        When ``r`` has another length than ``problems``.

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.network import place_sensors_many
    >>> stacks = [np.array([np.diag(v) for v in np.eye(3) * k]) for k in (1.0, 2.0)]
    >>> [p.nodes for p in place_sensors_many(stacks, 3)]
    [(0, 1, 2), (0, 1, 2)]
    """
    from obsrs.batch import map_chunks

    rs = list(r) if isinstance(r, Sequence) else [r] * len(problems)
    if len(rs) != len(problems):
        raise ValueError(f"r has {len(rs)} entries for {len(problems)} problems")
    options = dict(
        weights=weights,
        time_limit=time_limit,
        max_iter=max_iter,
        gap_tol=gap_tol,
        singular_tol=singular_tol,
        max_subsets=max_subsets,
    )
    pieces = [(g, ri, method, options) for g, ri in zip(problems, rs, strict=True)]
    if executor is None:
        return [_place_one(*p) for p in pieces]
    return map_chunks(executor, _place_one, pieces)
