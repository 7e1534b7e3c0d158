"""Batched simulation of a System or a native model through the Rust integrators.

The calling convention of every function that integrates (ARCHITECTURE.md): ``f(system, x0,
t_final, dt, *, ...)`` with everything after ``dt`` keyword-only; the integrator keywords
``u, method, rtol, atol, substeps, max_steps, times`` mean the same everywhere and are
documented in :func:`simulate`. Their defaults, the method names and the output grid rule
come from the Rust core (``_obscore.DEFAULTS``, ``_obscore.METHODS``, ``_obscore.time_grid``)
and are written nowhere else.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, TypedDict, Unpack

import numpy as np
from numpy.typing import ArrayLike

from obsrs import _obscore
from obsrs.batch import batch_states, chunk_slices, chunks_for, map_chunks, param_matrix
from obsrs.errors import IntegrationError
from obsrs.inputs import UInput, input_spec

__all__ = [
    "ATOL",
    "DEFAULTS",
    "INTEGRATOR_DEFAULTS",
    "Integrator",
    "MAX_STEPS",
    "METHOD",
    "METHODS",
    "RTOL",
    "SUBSTEPS",
    "SimulationResult",
    "SystemLike",
    "integrates",
    "integration_advice",
    "run",
    "run_spec",
    "simulate",
    "state_vector",
    "time_grid",
    "trajectory_arrays",
]

#: The integrators, by name (from ``obscore::ode::Method::NAMES``).
METHODS: tuple[str, ...] = _obscore.METHODS

#: The defaults shared by the Rust entry points and the Python functions (read-only mapping:
#: method, rtol, atol, substeps, max_steps, eps, singular_tol, ridge, gap_tol).
DEFAULTS = _obscore.DEFAULTS
#: Default integrator.
METHOD: str = DEFAULTS["method"]
#: Default relative tolerance of ``"dopri5"``.
RTOL: float = DEFAULTS["rtol"]
#: Default absolute tolerance of ``"dopri5"``.
ATOL: float = DEFAULTS["atol"]
#: Default RK4 steps per grid interval.
SUBSTEPS: int = DEFAULTS["substeps"]
#: Default step limit of ``"dopri5"``.
MAX_STEPS: int = DEFAULTS["max_steps"]


class SystemLike(Protocol):
    """What the simulation and Gramian functions need.

    An :class:`obsrs.System`, a native model (:mod:`obsrs.models`, :mod:`obsrs.network`) or
    anything else exposing the Rust handle ``dynamics`` and the sizes.

    Examples
    --------
    >>> import obsrs
    >>> s = obsrs.System("x", ["-x"], ["x"])
    >>> type(s.dynamics).__name__, s.n_states, s.n_inputs, s.n_outputs
    ('Dynamics', 1, 0, 1)
    """

    @property
    def dynamics(self) -> _obscore.Dynamics:
        """The Rust handle the integrators run."""

    @property
    def n_states(self) -> int:
        """The number of states."""

    @property
    def n_inputs(self) -> int:
        """The number of inputs."""

    @property
    def n_outputs(self) -> int:
        """The number of outputs."""


#: Deprecated name of :class:`SystemLike`.
Dynamics = SystemLike


@dataclass(frozen=True)
class SimulationResult:
    """Time-first trajectories of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (N,)
        The output grid the integrator used (from Rust).
    x : ndarray, shape (N, n) or (N, L, n) for a batch, or None
        States on the grid; None when simulated with ``store_states=False``.
    y : ndarray, shape (N, p) or (N, L, p)
        Outputs on the grid.

    Examples
    --------
    >>> import obsrs
    >>> r = obsrs.simulate(obsrs.System("x", ["-x"], ["x"]), [[1.0], [2.0]], 1.0, 0.5)
    >>> r.t.shape, r.x.shape, r.y.shape
    ((3,), (3, 2, 1), (3, 2, 1))
    """

    t: np.ndarray
    x: np.ndarray | None
    y: np.ndarray


#: Integrator keywords shared by every function that integrates, with their defaults.
INTEGRATOR_DEFAULTS: dict[str, Any] = {
    "method": METHOD,
    "rtol": RTOL,
    "atol": ATOL,
    "substeps": SUBSTEPS,
    "max_steps": MAX_STEPS,
    "times": None,
}


class Integrator(TypedDict, total=False):
    """The integrator keywords of every function that integrates (see :func:`simulate`).

    The type of ``**integrator`` in a function decorated with :func:`integrates`.

    Examples
    --------
    >>> options: Integrator = {"method": "dopri5", "rtol": 1e-10}
    >>> sorted(options)
    ['method', 'rtol']
    """

    method: str
    rtol: float
    atol: float
    substeps: int
    max_steps: int
    times: ArrayLike | None


_INTEGRATOR_TYPES = {
    "method": str,
    "rtol": float,
    "atol": float,
    "substeps": int,
    "max_steps": int,
    "times": "ArrayLike | None",
}


def integrates(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Give a function that integrates the integrator keywords of the calling convention.

    The function is written ``fn(system, x0, t_final, dt, *, <its own keywords>,
    **integrator: Unpack[Integrator])``. The decorated function's signature lists ``method,
    rtol, atol, substeps, max_steps, times`` explicitly after its own keywords, with the
    defaults of :data:`INTEGRATOR_DEFAULTS` (so ``help()``, ``inspect.signature`` and type
    checkers see them), an unknown keyword is a ``TypeError`` that names it, and ``fn``
    receives all six in ``integrator``, defaults filled in. The keywords are thus declared,
    defaulted, documented (in :func:`simulate`) and handed on in one place.

    Parameters
    ----------
    fn : callable
        The function, with a ``**integrator`` parameter.

    Returns
    -------
    callable
        The function with the explicit signature.

    Examples
    --------
    >>> import inspect
    >>> @integrates
    ... def horizon(system, x0, t_final, dt, *, u=None, **integrator: Unpack[Integrator]):
    ...     return integrator["method"], integrator["rtol"]
    >>> horizon(None, None, 1.0, 0.1, method="dopri5")
    ('dopri5', 1e-08)
    >>> list(inspect.signature(horizon).parameters)[4:]
    ['u', 'method', 'rtol', 'atol', 'substeps', 'max_steps', 'times']
    >>> horizon(None, None, 1.0, 0.1, mehtod="dopri5")
    Traceback (most recent call last):
    ...
    TypeError: horizon() got an unexpected keyword argument 'mehtod'
    """
    sig = inspect.signature(fn)
    params = list(sig.parameters.values())
    var = [p for p in params if p.kind is inspect.Parameter.VAR_KEYWORD]
    if len(var) != 1 or var[0].name != "integrator":
        raise TypeError(f"{fn.__qualname__} must take **integrator to be decorated")
    own = [p for p in params if p.kind is not inspect.Parameter.VAR_KEYWORD]
    clash = {p.name for p in own} & set(INTEGRATOR_DEFAULTS)
    if clash:
        raise TypeError(f"{fn.__qualname__} declares integrator keywords itself: {sorted(clash)}")
    extra = [
        inspect.Parameter(
            k, inspect.Parameter.KEYWORD_ONLY, default=v, annotation=_INTEGRATOR_TYPES[k]
        )
        for k, v in INTEGRATOR_DEFAULTS.items()
    ]
    allowed = frozenset(p.name for p in own) | frozenset(INTEGRATOR_DEFAULTS)

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        for key in kwargs:
            if key not in allowed:
                raise TypeError(f"{fn.__name__}() got an unexpected keyword argument {key!r}")
        for key, default in INTEGRATOR_DEFAULTS.items():
            kwargs.setdefault(key, default)
        return fn(*args, **kwargs)

    wrapper.__signature__ = sig.replace(parameters=own + extra)  # type: ignore[attr-defined]
    return wrapper


def time_grid(t_final: float, dt: float) -> np.ndarray:
    """Return the output grid 0, dt, 2·dt, ..., t_final of every integration.

    The last interval is shorter when ``dt`` does not divide ``t_final`` (an interval shorter
    than 1e-9·dt is merged into the one before). This is the Rust rule itself
    (``obscore::Grid::uniform``); results carry the grid they used as ``.t``.

    Parameters
    ----------
    t_final : float
        The horizon, positive.
    dt : float
        The spacing, positive (at most 1e8 intervals).

    Returns
    -------
    ndarray, shape (N,)
        The grid.

    Raises
    ------
    ValueError
        For a non-positive or non-finite ``t_final`` or ``dt``, or too many intervals.

    Examples
    --------
    >>> time_grid(1.0, 0.3)
    array([0. , 0.3, 0.6, 0.9, 1. ])
    """
    return _obscore.time_grid(float(t_final), float(dt))


def run_spec(
    system: SystemLike,
    t_final: float | None,
    dt: float | None,
    u: UInput = None,
    method: str = METHOD,
    rtol: float = RTOL,
    atol: float = ATOL,
    substeps: int = SUBSTEPS,
    max_steps: int = MAX_STEPS,
    times: np.ndarray | None = None,
) -> _obscore.RunSpec:
    """Build the run specification the Rust entry points take (validated by Rust).

    A building block of the functions that integrate, so its options may also be given by
    position, in the order of the signature.

    Parameters
    ----------
    system : SystemLike
        The system the input ``u`` is checked against.
    t_final, dt : float
        The uniform output grid (ignored when ``times`` is given).
    u, method, rtol, atol, substeps, max_steps, times
        The integrator keywords of :func:`simulate`.

    Returns
    -------
    obsrs._obscore.RunSpec
        Grid (``.t``), integrator and input; pickles.

    Raises
    ------
    ValueError
        For a bad grid, method, tolerance, step count or input (the message names it).

    Examples
    --------
    >>> import obsrs
    >>> spec = run_spec(obsrs.System("x", ["-x"], ["x"]), 1.0, 0.25, method="dopri5")
    >>> spec.method, spec.t
    ('dopri5', array([0.  , 0.25, 0.5 , 0.75, 1.  ]))
    """
    grid = None
    if times is not None:
        grid = np.asarray(times, dtype=float)
        if grid.ndim != 1:
            raise ValueError(f"times must be a 1-D grid, got shape {grid.shape}")
    return _obscore.RunSpec(
        None if t_final is None else float(t_final),
        None if dt is None else float(dt),
        None if grid is None else grid.tolist(),
        method,
        float(rtol),
        float(atol),
        int(substeps),
        int(max_steps),
        **input_spec(u, system.n_states, system.n_inputs),
    )


def integration_advice(method: str, eps: bool = False) -> str:
    """Say what a user can change when a trajectory diverges.

    The advice appended to an :class:`obsrs.IntegrationError`: ``eps`` only where there is
    one, the step only for RK4 (Dormand–Prince chooses its own).

    Parameters
    ----------
    method : str
        The integrator that was used.
    eps : bool, optional
        Whether the computation had a perturbation size ε (the empirical Gramians).

    Returns
    -------
    str
        One sentence.

    Examples
    --------
    >>> integration_advice("rk4")
    'Try a shorter horizon or a smaller step dt (or more substeps).'
    >>> integration_advice("dopri5", eps=True)
    'Try a smaller eps or a shorter horizon.'
    """
    parts = ["a smaller eps"] if eps else []
    parts.append("a shorter horizon")
    if method == "rk4":
        parts.append("a smaller step dt (or more substeps)")
    if len(parts) == 1:
        return f"Try {parts[0]}."
    return "Try " + ", ".join(parts[:-1]) + " or " + parts[-1] + "."


def run(entry: Callable[..., Any], *args: Any, eps: bool = False) -> Any:
    """Call a Rust entry point ``entry(*args)`` whose arguments include a run specification.

    An :class:`obsrs.IntegrationError` it raises gets the advice of :func:`integration_advice`
    for the specification's method (and ``eps`` when the computation has one).

    Parameters
    ----------
    entry : callable
        A function of ``obsrs._obscore`` (``simulate``, a Gramian, ``output_gram``).
    *args
        Its arguments, one of them the :class:`obsrs._obscore.RunSpec`.
    eps : bool, optional
        Whether to advise a smaller eps.

    Returns
    -------
    object
        What ``entry`` returns.

    Raises
    ------
    obsrs.IntegrationError
        With the advice appended.

    Examples
    --------
    >>> import numpy as np, obsrs
    >>> from obsrs import _obscore
    >>> s = obsrs.System("x", ["x**2"], ["x"])
    >>> spec = run_spec(s, 2.0, 0.01)
    >>> try:
    ...     run(_obscore.simulate, s.dynamics, np.array([[1.0]]), spec, False)
    ... except obsrs.IntegrationError as e:
    ...     print(e.lane, str(e).split(". ")[-1])
    0 Try a shorter horizon or a smaller step dt (or more substeps).
    """
    try:
        return entry(*args)
    except IntegrationError as exc:
        spec = next(a for a in args if isinstance(a, _obscore.RunSpec))
        raise exc.with_advice(integration_advice(spec.method, eps=eps)) from None


def state_vector(name: str, x: Any, n: int) -> np.ndarray:
    """Check a state vector: finite, of length n, else a ValueError naming ``name``.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    x : array_like
        The vector.
    n : int
        The expected length.

    Returns
    -------
    ndarray, shape (n,)
        ``x`` as a contiguous float64 array.

    Raises
    ------
    ValueError
        For another shape or a non-finite entry.

    Examples
    --------
    >>> state_vector("x0", [1, 2], 2)
    array([1., 2.])
    """
    v = np.asarray(x, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{name} has shape {v.shape}, expected ({n},)")
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}] is {v[bad[0]]}; all entries must be finite")
    return np.ascontiguousarray(v)


@integrates
def simulate(
    system: SystemLike,
    x0: Any,
    t_final: float,
    dt: float,
    *,
    u: UInput = None,
    store_states: bool = True,
    params: Any = None,
    executor: Any = None,
    **integrator: Unpack[Integrator],
) -> SimulationResult:
    """Integrate ``system`` from ``x0`` on the grid 0, dt, ..., t_final (or on ``times``).

    All initial states of a batch integrate together in Rust with the GIL released.

    Parameters
    ----------
    system : SystemLike
        An :class:`obsrs.System` or a native model.
    x0 : array_like, shape (n,) or (L, n)
        One initial state, or a batch of L.
    t_final : float
        The horizon.
    dt : float
        The output grid spacing; the last interval is shorter when ``dt`` does not divide
        ``t_final``.
    u : None, float, array_like, Signal or callable, optional
        The input (:mod:`obsrs.inputs`): none, constant, sampled, or ``u(t, x)``.
    method : {"rk4", "dopri5"}, optional
        Classical RK4 taking ``substeps`` steps per grid interval, or Dormand–Prince 5(4)
        adapting one step shared by the batch (``rtol``, ``atol``, at most ``max_steps``
        steps) and interpolating onto the grid.
    rtol, atol : float, optional
        Tolerances of ``"dopri5"``.
    substeps : int, optional
        RK4 steps per grid interval.
    max_steps : int, optional
        Step limit of ``"dopri5"``.
    times : array_like, optional
        An explicit output grid (strictly increasing); replaces ``t_final`` and ``dt``.
    store_states : bool, optional
        Keep the states (``x``); outputs are always kept.
    params : array_like (L, q) or mapping, optional
        Parameters per initial state (an :class:`obsrs.System`'s, columns in the order of
        ``system.params``, or a mapping name → (L,) values): per-lane values in the compiled
        tape, nothing recompiled (:mod:`obsrs.batch`). With one ``x0`` it is repeated.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Integrate the batch there in chunks of lanes (``method="rk4"`` only: Dormand–Prince
        shares one step over the batch, so chunks would step differently); the result is
        bitwise the one without it.

    Returns
    -------
    SimulationResult
        ``t`` (N,), ``x`` (N, n) or (N, L, n), ``y`` (N, p) or (N, L, p).

    Raises
    ------
    ValueError
        On bad shapes, non-finite initial states or options.
    obsrs.IntegrationError
        When a trajectory leaves the finite numbers (the message gives time, lane, state).

    Examples
    --------
    >>> import obsrs
    >>> s = obsrs.System("x", ["-x"], ["x"])
    >>> r = obsrs.simulate(s, [1.0], 1.0, 0.5)
    >>> r.t
    array([0. , 0.5, 1. ])
    >>> round(float(r.y[-1, 0]), 6)  # e^{-1} up to the RK4 error at dt = 0.5
    0.368171
    >>> s = obsrs.System("x", ["-k*x"], ["x"], params={"k": 1.0})
    >>> r = obsrs.simulate(s, [1.0], 1.0, 0.5, params={"k": [1.0, 2.0]})
    >>> r.y.shape, bool(r.y[-1, 1, 0] < r.y[-1, 0, 0])
    ((3, 2, 1), True)
    """
    x, single = batch_states("x0", x0, system.n_states)
    pm = param_matrix(system, params, None if single else x.shape[0])
    if pm is not None and single:
        x, single = np.repeat(x, pm.shape[0], axis=0), False
    spec = run_spec(system, t_final, dt, u, **integrator)
    if executor is None:
        out = _simulate_chunk(system, x, spec, bool(store_states), pm)
    else:
        if spec.method != "rk4":
            raise ValueError(
                f"simulate(executor=...) needs method='rk4'; {spec.method!r} shares one step "
                "over the batch, so chunks would not step alike"
            )
        work = system.n_states * max(len(spec.t) - 1, 1) * integrator["substeps"]
        slices = chunk_slices(x.shape[0], chunks_for(x.shape[0], work))
        pieces = [
            (system, x[sl], spec, bool(store_states), None if pm is None else pm[sl])
            for sl in slices
        ]
        outs = map_chunks(executor, _simulate_chunk, pieces, [sl.start for sl in slices])
        out = {"t": outs[0]["t"]}
        for key in ("x", "y"):
            if key in outs[0]:
                out[key] = np.concatenate([o[key] for o in outs], axis=1)
    xs = out.get("x")
    ys = out["y"]
    if single:
        ys = ys[:, 0, :]
        xs = None if xs is None else xs[:, 0, :]
    return SimulationResult(t=out["t"], x=xs, y=ys)


def _simulate_chunk(
    system: SystemLike, x: np.ndarray, spec: Any, store_states: bool, pm: Any
) -> dict[str, np.ndarray]:
    """Simulate lanes ``x`` (one task of :func:`simulate` on an executor)."""
    return run(_obscore.simulate, system.dynamics, x, spec, store_states, pm)


def trajectory_arrays(system: Any, trajectory: Any, t: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Return (t, x) of one trajectory, checked against the system.

    Used by the functions evaluated along trajectories ((2.7), (3.3)).

    Parameters
    ----------
    system : SystemLike
        The system (its ``n_states``).
    trajectory : SimulationResult or array_like, shape (N, n)
        A simulation result (with states; it brings its own t), or the states on a grid.
    t : array_like, shape (N,), optional
        The times of the rows; required with an array, refused with a result.

    Returns
    -------
    t : ndarray, shape (N,)
    x : ndarray, shape (N, n)

    Raises
    ------
    ValueError
        For missing states or times, other shapes or non-finite values.

    Examples
    --------
    >>> import obsrs
    >>> s = obsrs.System("x", ["-x"], ["x"])
    >>> t, x = trajectory_arrays(s, s.simulate([1.0], 1.0, 0.5))
    >>> t.shape, x.shape
    ((3,), (3, 1))
    """
    if hasattr(trajectory, "x") and hasattr(trajectory, "t"):
        if trajectory.x is None:
            raise ValueError("the simulation result has no states; simulate with store_states")
        if t is not None:
            raise ValueError("t must not be given with a simulation result (it has its own t)")
        xs = np.asarray(trajectory.x, dtype=float)
        ts = np.asarray(trajectory.t, dtype=float)
    else:
        xs = np.asarray(trajectory, dtype=float)
        if t is None:
            raise ValueError("t (the times of the trajectory's rows) is required with an array")
        ts = np.atleast_1d(np.asarray(t, dtype=float))
    n = system.n_states
    if xs.ndim == 1:
        xs = xs[None, :]
    if xs.ndim != 2 or xs.shape[1] != n:
        raise ValueError(
            f"the trajectory has shape {xs.shape}, expected (N, {n}) (one row per time; a "
            "batched simulation must be passed one lane at a time)"
        )
    if ts.shape != (xs.shape[0],):
        raise ValueError(f"t has shape {ts.shape}, expected ({xs.shape[0]},) like the trajectory")
    if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ts))):
        raise ValueError("the trajectory and its times must be finite")
    return ts, xs
