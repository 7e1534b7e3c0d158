"""Empirical Gramians (2.30), (2.31), computed in Rust while the perturbed copies integrate.

Conventions (DESIGN.md, "Numerical conventions"): finite horizon [0, t_final], central
differences ±ε eᵢ normalised by 1/(4ε²), trapezoid quadrature on the output grid
0, dt, ..., t_final. All 2·s perturbed trajectories run as one batch with one shared step.

Every Gramian function returns a :class:`GramianResult`: the matrix with its time grid, the
perturbed directions, the channel labels and the choices made. It behaves as the array that was
asked for (the total W, the per-channel stack, or the running values), so NumPy functions and
:mod:`obsrs.measures` take it directly.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Unpack

import numpy as np
from numpy.lib.mixins import NDArrayOperatorsMixin

from obsrs import _obscore
from obsrs.batch import batch_states, chunk_slices, chunks_for, map_chunks, param_matrix
from obsrs.inputs import UInput
from obsrs.simulation import (
    DEFAULTS,
    Integrator,
    SystemLike,
    integrates,
    run,
    run_spec,
    time_grid,
)

__all__ = [
    "EPS",
    "GramianResult",
    "empirical_controllability_gramian",
    "empirical_observability_gramian",
    "gramian_result",
    "input_labels",
    "output_labels",
    "run_batch",
    "state_index",
    "state_labels",
    "time_grid",
]

#: Default perturbation size ε of the empirical Gramians (from the Rust core).
EPS: float = DEFAULTS["eps"]

_VIEWS = ("total", "split", "running", "running_split")


@dataclass(frozen=True, eq=False)
class GramianResult(NDArrayOperatorsMixin):
    """A Gramian with what it was computed from.

    As an array (``np.asarray(result)``, ``result @ v``, ``result[i, j]``, ``result.shape``,
    every NumPy function) it is the array that was asked for: the total ``W`` (s, s) by default,
    the per-channel stack ``split`` (K, s, s) with ``split=True``, the running values
    ``running`` (N, s, s) with ``running=True`` and ``running_split`` (N, K, s, s) with both.
    Arithmetic gives plain arrays. The fields are always there:

    Attributes
    ----------
    W : ndarray, shape (s, s)
        The total Gramian over [0, t_final].
    t : ndarray, shape (N,)
        The output grid the quadrature used (from the Rust integrator).
    kind : str
        ``"observability"`` (2.30), ``"controllability"`` (2.31) or ``"local"`` (2.21).
    directions : tuple of int
        The state indices of the rows and columns (the perturbed directions, the test set of
        (8.5)); every state for the controllability Gramian.
    labels : tuple
        The labels of those states (state names; ``(node, component)`` for a network).
    channels : tuple
        Labels of the channels of the split: the outputs (observability, local), the inputs
        (controllability) or the candidate sensors (:func:`obsrs.network.sensor_gramians`).
    eps : tuple of float
        The perturbation sizes ε·scale that were averaged (empty for the local Gramian).
    method : str
        The integrator.
    split : ndarray, shape (K, s, s), or None
        Per-channel Gramians at t_final, summing to ``W`` (6.9).
    running : ndarray, shape (N, s, s), or None
        W(t_k) on the grid, the integral up to t_k.
    running_split : ndarray, shape (N, K, s, s), or None
        Per-channel running Gramians.
    primary : str
        Which of ``"total"``, ``"split"``, ``"running"``, ``"running_split"`` the result is as
        an array (the ndarray methods, ``sum``, ``max``, ``reshape``..., act on it too).
    batch : int or None
        For a batch of initial states (``x0`` of shape (B, n)) or parameters: B, and every
        array above has a leading batch axis (``W`` (B, s, s), ``split`` (B, K, s, s),
        ``running`` (B, N, s, s), ...), so ``result[b]`` is member b's array and
        :meth:`member` gives member b as a single result. None for one Gramian.

    Examples
    --------
    >>> import numpy as np, obsrs
    >>> s = obsrs.System("x1 x2", ["x2", "-x1"], ["x1"])
    >>> W = obsrs.empirical_observability_gramian(s, [0.0, 0.0], 1.0, 0.01)
    >>> W.shape, W.kind, W.labels, float(W.t[-1])
    ((2, 2), 'observability', ('x1', 'x2'), 1.0)
    >>> bool(np.allclose(np.linalg.eigvalsh(W), np.linalg.eigvalsh(W.W)))
    True
    """

    W: np.ndarray
    t: np.ndarray
    kind: str
    directions: tuple[int, ...]
    labels: tuple[Any, ...]
    channels: tuple[Any, ...]
    eps: tuple[float, ...]
    method: str
    split: np.ndarray | None = None
    running: np.ndarray | None = None
    running_split: np.ndarray | None = None
    primary: str = "total"
    batch: int | None = None

    def __post_init__(self) -> None:
        if self.primary not in _VIEWS:
            raise ValueError(f"primary must be one of {_VIEWS}, got {self.primary!r}")
        if self.primary != "total" and getattr(self, self.primary) is None:
            raise ValueError(f"the result has no {self.primary!r} array")

    # -- the array it stands for ---------------------------------------------------------------
    @property
    def array(self) -> np.ndarray:
        """The array this result stands for (see the class docstring)."""
        return self.W if self.primary == "total" else getattr(self, self.primary)

    def __array__(self, dtype: Any = None, copy: bool | None = None) -> np.ndarray:
        a = self.array
        if dtype is not None:
            a = a.astype(dtype, copy=False)
        return a.copy() if copy else a

    def __array_ufunc__(self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any) -> Any:
        args = [x.array if isinstance(x, GramianResult) else x for x in inputs]
        if "out" in kwargs:
            kwargs["out"] = tuple(
                x.array if isinstance(x, GramianResult) else x for x in kwargs["out"]
            )
        return getattr(ufunc, method)(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        # the ndarray methods (sum, max, reshape, ...) act on the array
        if not name.startswith("_") and hasattr(np.ndarray, name):
            return getattr(self.array, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __getitem__(self, key: Any) -> Any:
        return self.array[key]

    def __len__(self) -> int:
        return len(self.array)

    def __iter__(self) -> Any:
        return iter(self.array)

    @property
    def shape(self) -> tuple[int, ...]:
        """The shape of the array the result stands for."""
        return self.array.shape

    @property
    def ndim(self) -> int:
        """The number of dimensions of that array."""
        return self.array.ndim

    @property
    def dtype(self) -> np.dtype:
        """Its dtype (float64)."""
        return self.array.dtype

    @property
    def T(self) -> np.ndarray:  # noqa: N802 - the NumPy name
        """The array with its last two axes swapped (each Gramian transposed)."""
        return np.swapaxes(self.array, -1, -2)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(kind={self.kind!r}, primary={self.primary!r}, "
            f"shape={self.shape}, "
            f"labels={self.labels}, channels={len(self.channels)}, grid={self.t.size} points "
            f"on [{self.t[0]:g}, {self.t[-1]:g}], eps={self.eps}, method={self.method!r})"
        )

    def member(self, b: int) -> GramianResult:
        """Return member ``b`` of a batch as a single result.

        Parameters
        ----------
        b : int
            The index of the initial state (and parameters) in the batch.

        Returns
        -------
        GramianResult
            With ``batch=None``; bitwise the result of the single call at ``x0[b]``.

        Raises
        ------
        ValueError
            For a result that is not a batch.
        IndexError
            For an index out of range.

        Examples
        --------
        >>> import numpy as np, obsrs
        >>> s = obsrs.System("x", ["-x**3"], ["x"])
        >>> Ws = obsrs.empirical_observability_gramian(s, [[0.5], [1.0]], 1.0, 0.01)
        >>> Ws.batch, Ws.shape, Ws.member(1).shape
        (2, (2, 1, 1), (1, 1))
        """
        if self.batch is None:
            raise ValueError("the result is a single Gramian, not a batch")
        if not -self.batch <= b < self.batch:
            raise IndexError(f"member {b} is out of range for a batch of {self.batch}")

        def pick(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[b]

        return dataclasses.replace(
            self,
            W=self.W[b],
            split=pick(self.split),
            running=pick(self.running),
            running_split=pick(self.running_split),
            batch=None,
        )

    def channel(self, label: Any) -> np.ndarray:
        """Return the Gramian of one channel (an output, an input or a candidate sensor).

        Parameters
        ----------
        label : object
            An entry of :attr:`channels`.

        Returns
        -------
        ndarray, shape (s, s)

        Raises
        ------
        ValueError
            Without a split, or for a label that is not a channel.

        Examples
        --------
        >>> import obsrs
        >>> s = obsrs.System("x1 x2", ["x2", "-x1"], ["x1", "x2"])
        >>> W = obsrs.empirical_observability_gramian(s, [0.0, 0.0], 1.0, 0.01, split=True)
        >>> W.channels, W.channel("y1").shape
        (('y0', 'y1'), (2, 2))
        """
        if self.split is None:
            raise ValueError("the result has no per-channel split; compute it with split=True")
        try:
            k = self.channels.index(label)
        except ValueError:
            raise ValueError(
                f"{label!r} is not a channel; the channels are {self.channels}"
            ) from None
        return self.split[..., k, :, :]


def _eps_list(eps: float, scales: Sequence[float] | None) -> list[float]:
    e = float(eps)
    if not np.isfinite(e) or e <= 0:
        raise ValueError(f"eps must be positive and finite, got {eps!r}")
    factors = [1.0] if scales is None else [float(s) for s in scales]
    if not factors:
        raise ValueError("scales must not be empty")
    for s in factors:
        if not np.isfinite(s) or s <= 0:
            raise ValueError(f"scales must be positive and finite, got {s!r}")
    return [e * s for s in factors]


def state_labels(system: SystemLike) -> tuple[Any, ...]:
    """Return the labels of the states of ``system``.

    Parameters
    ----------
    system : SystemLike
        A system: a native model's ``state_labels`` are used as they are (a network's
        ``(node, component)`` pairs), else the names of its state symbols, else
        ``x0, x1, ...``.

    Returns
    -------
    tuple

    Examples
    --------
    >>> import obsrs
    >>> state_labels(obsrs.System("q w", ["w", "-q"], ["q"]))
    ('q', 'w')
    """
    labels = getattr(system, "state_labels", None)
    if labels is not None:
        return tuple(labels)
    states = getattr(system, "states", None)
    if states:
        return tuple(getattr(s, "name", str(s)) for s in states)
    return tuple(f"x{i}" for i in range(system.n_states))


def state_index(system: SystemLike, state: Any, what: str = "direction") -> int:
    """Return the index of ``state`` (an index, a state symbol or a state name) in ``system``.

    Parameters
    ----------
    system : SystemLike
        The system.
    state : int, sympy.Symbol or str
        The state.
    what : str, optional
        What the state is, for the message.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        For an unknown name or an index out of range.

    Examples
    --------
    >>> import obsrs
    >>> state_index(obsrs.System("q w", ["w", "-q"], ["q"]), "w")
    1
    """
    n = system.n_states
    if isinstance(state, (int, np.integer)):
        k = int(state)
    else:
        labels = state_labels(system)
        name = getattr(state, "name", state)
        if name in labels:
            k = labels.index(name)
        elif str(name) in (names := [str(v) for v in labels]):
            k = names.index(str(name))
        else:
            raise ValueError(f"{what} {state!r} is not a state of the system ({list(labels)})")
    if not 0 <= k < n:
        raise ValueError(f"{what} {k} is out of range for {n} states")
    return k


def _directions(system: SystemLike, directions: Sequence[Any] | None) -> list[int] | None:
    if directions is None:
        return None
    out = [state_index(system, d) for d in directions]
    if not out:
        raise ValueError("directions must not be empty")
    if len(set(out)) != len(out):
        raise ValueError(f"directions repeat a state: {out}")
    return out


def _split_flag(split: bool, old: bool | None, old_name: str) -> bool:
    if old is None:
        return bool(split)
    warnings.warn(f"{old_name}= is deprecated; use split=", DeprecationWarning, stacklevel=3)
    return bool(split) or bool(old)


def _view(split: bool, running: bool) -> str:
    if running:
        return "running_split" if split else "running"
    return "split" if split else "total"


def gramian_result(
    out: dict[str, np.ndarray],
    *,
    kind: str,
    directions: Sequence[int],
    labels: Sequence[str],
    channels: Sequence[Any],
    eps: Sequence[float],
    method: str,
    split: bool,
    running: bool,
    batch: int | None = None,
) -> GramianResult:
    """Pack the arrays of a Gramian computation into a :class:`GramianResult`.

    Parameters
    ----------
    out : dict
        What the Rust entry points return: ``total`` (s, s), ``t`` (N,) the grid the
        quadrature used, and as asked ``split`` (K, s, s) and ``running`` (N, c, s, s) with
        c = K channels for a split, else 1.
    kind, directions, labels, channels, eps, method
        The fields of :class:`GramianResult` of the same names.
    split, running : bool
        What was asked; they choose the array the result stands for.
    batch : int, optional
        For a batch of B members: the arrays of ``out`` have a leading axis B (``running``
        (B, N, c, s, s)).

    Returns
    -------
    GramianResult

    Examples
    --------
    >>> import numpy as np
    >>> out = {"total": np.eye(2), "t": np.array([0.0, 1.0])}
    >>> r = gramian_result(out, kind="observability", directions=[0, 1], labels=["a", "b"],
    ...                    channels=["y0"], eps=[1e-3], method="rk4", split=False,
    ...                    running=False)
    >>> r.shape, r.labels
    ((2, 2), ('a', 'b'))
    """
    run = out.get("running")
    c = 1 if batch is None else 2
    run_total = None if run is None else run.sum(axis=c) if split else run.take(0, axis=c)
    return GramianResult(
        W=out["total"],
        t=np.asarray(out["t"], dtype=float),
        kind=kind,
        directions=tuple(int(d) for d in directions),
        labels=tuple(labels),
        channels=tuple(channels),
        eps=tuple(float(e) for e in eps),
        method=method,
        split=out.get("split") if split else None,
        running=run_total,
        running_split=run if (split and running) else None,
        primary=_view(split, running),
        batch=batch,
    )


def _concat(outs: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Concatenate the flat batch outputs of chunks (member order), keeping one grid."""
    if len(outs) == 1:
        return outs[0]
    joined = {k: np.concatenate([o[k] for o in outs]) for k in outs[0] if k != "t"}
    joined["t"] = outs[0]["t"]
    return joined


def _batch_chunk(entry: str, system: Any, x: np.ndarray, p: Any, args: tuple, spec: Any) -> dict:
    """One chunk of a batch: the Rust entry ``_obscore.<entry>`` on members ``x`` (a task)."""
    fn = getattr(_obscore, entry)
    return run(fn, system.dynamics, x, *args, spec, p, eps=entry != "output_gram_batch")


def run_batch(
    entry: str,
    system: Any,
    x: np.ndarray,
    p: np.ndarray | None,
    args: tuple,
    spec: Any,
    *,
    per_member: int,
    executor: Any = None,
) -> dict[str, np.ndarray]:
    """Run a batched Gramian entry point, on ``executor`` in chunks when one is given.

    Parameters
    ----------
    entry : str
        The name of the ``_obscore`` batch function (``observability_gramian_batch``,
        ``controllability_gramian_batch``, ``output_gram_batch``).
    system : SystemLike
        The system.
    x : ndarray, shape (B, n)
        The members' initial states.
    p : ndarray, shape (B, q), or None
        Their parameters.
    args : tuple
        The entry's arguments between ``x0`` and ``spec``.
    spec : obsrs._obscore.RunSpec
        The run.
    per_member : int
        Lanes per member (for the work estimate of the chunks).
    executor : optional
        See :mod:`obsrs.batch`.

    Returns
    -------
    dict
        ``total`` (B, s, s), ``t``, and ``split`` (B, c, s, s) and ``running``
        (B, N, c, s, s) when asked.

    Examples
    --------
    >>> import numpy as np, obsrs
    >>> s = obsrs.System("x", ["-x"], ["x"])
    >>> spec = obsrs.simulation.run_spec(s, 1.0, 0.1)
    >>> out = run_batch("output_gram_batch", s, np.ones((3, 1)), None, (1, False, False), spec,
    ...                 per_member=1)
    >>> out["total"].shape
    (3, 1, 1)
    """
    members = x.shape[0]
    if executor is None:
        outs = [_batch_chunk(entry, system, x, p, args, spec)]
    else:
        steps = max(len(spec.t) - 1, 1)
        work = per_member * system.n_states * steps
        slices = chunk_slices(members, chunks_for(members, work))
        pieces = [(entry, system, x[sl], None if p is None else p[sl], args, spec) for sl in slices]
        offsets = [sl.start * per_member for sl in slices]
        outs = map_chunks(executor, _batch_chunk, pieces, offsets)
    out = _concat(outs)
    nt = len(out["t"])
    s = out["total"].shape[-1]
    if "split" in out:
        out["split"] = out["split"].reshape(members, -1, s, s)
    if "running" in out:
        out["running"] = out["running"].reshape(members, nt, -1, s, s)
    return out


@integrates
def empirical_observability_gramian(
    system: SystemLike,
    x0: Any,
    t_final: float,
    dt: float,
    *,
    eps: float = EPS,
    u: UInput = None,
    directions: Sequence[Any] | None = None,
    scales: Sequence[float] | None = None,
    split: bool = False,
    running: bool = False,
    params: Any = None,
    executor: Any = None,
    per_output: bool | None = None,
    **integrator: Unpack[Integrator],
) -> GramianResult:
    """Empirical observability Gramian (2.30) at ``x0`` under the input ``u``.

    W_ij = 1/(4ε²) ∫₀^T (y⁺ⁱ − y⁻ⁱ)ᵀ (y⁺ʲ − y⁻ʲ) dt, with x₀^{±i} = x₀ ± ε eᵢ, accumulated in
    Rust while the 2·s perturbed copies integrate (no trajectory is stored).

    Parameters
    ----------
    system : SystemLike
        An :class:`obsrs.System` or a native model.
    x0 : array_like, shape (n,) or (B, n)
        The nominal initial state, or a batch of B: one Gramian each, all B·2·s perturbed
        lanes integrated in one call (:mod:`obsrs.batch`); the result then has a leading
        batch axis.
    t_final, dt : float
        Horizon and output grid spacing (trapezoid quadrature on 0, dt, ..., t_final).
    eps : float, optional
        The perturbation size ε.
    u : optional
        The input as for :func:`obsrs.simulate`, the same for every copy.
    directions : sequence of int, symbol or str, optional
        The perturbed states, the test set of (8.5); the result is the matching s×s block.
        Default: all states.
    scales : sequence of float, optional
        Multipliers of ``eps``; the Gramians for each ε·scale are averaged.
    split : bool, optional
        Also compute the per-output Gramians W_k with W = Σ_k W_k (6.9); the result is then the
        stack (p, s, s) as an array.
    running : bool, optional
        Also keep W(t_k) on the grid, the integral up to t_k; the result is then (N, s, s) as an
        array ((N, p, s, s) with ``split``).
    params : array_like (B, q) or mapping, optional
        Parameters per batch member (an :class:`obsrs.System`'s, columns in the order of
        ``system.params``; or a mapping name → (B,) values, the others kept): per-lane values
        in the compiled tape, nothing recompiled. With one ``x0`` it is used for every member.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Run the batch there in chunks of at least ~0.1 s of work each; the result is bitwise
        the one without an executor.
    method, rtol, atol, substeps, max_steps, times
        The integrator keywords of :func:`obsrs.simulate`.
    per_output : bool, optional
        Deprecated name of ``split``.

    Returns
    -------
    GramianResult
        ``.W`` (s, s), ``.t``, ``.directions``, ``.channels`` (the outputs) and, as asked,
        ``.split``, ``.running``, ``.running_split``.

    Raises
    ------
    ValueError
        On bad shapes, directions or options.
    obsrs.IntegrationError
        When a perturbed trajectory diverges.

    Examples
    --------
    For ẋ = −x, y = x the Gramian is ∫₀^T e^{−2t} dt = (1 − e^{−2T})/2:

    >>> import numpy as np, obsrs
    >>> s = obsrs.System("x", ["-x"], ["x"])
    >>> W = obsrs.empirical_observability_gramian(s, [0.0], 2.0, 1e-3)
    >>> bool(np.isclose(W[0, 0], (1 - np.exp(-4.0)) / 2, rtol=1e-6))
    True

    A batch of initial states and parameters in one call:

    >>> s = obsrs.System("x", ["-k*x"], ["x"], params={"k": 1.0})
    >>> Ws = obsrs.empirical_observability_gramian(s, [0.0], 2.0, 1e-3, params={"k": [1, 2]})
    >>> Ws.batch, np.round(Ws[:, 0, 0], 4)
    (2, array([0.4908, 0.2499]))
    """
    split = _split_flag(split, per_output, "per_output")
    x, single = batch_states("x0", x0, system.n_states)
    pm = param_matrix(system, params, None if single else x.shape[0])
    spec = run_spec(system, t_final, dt, u, **integrator)
    dirs = _directions(system, directions)
    epss = _eps_list(eps, scales)
    batch = None
    if single and pm is None and executor is None:
        obs = _obscore.observability_gramian
        out = run(obs, system.dynamics, x[0], dirs, epss, split, bool(running), spec, eps=True)
    else:
        if single:
            x = np.repeat(x, 1 if pm is None else pm.shape[0], axis=0)
        batch = x.shape[0]
        per = 2 * (system.n_states if dirs is None else len(dirs)) * len(epss)
        args = (dirs, epss, split, bool(running))
        out = run_batch(
            "observability_gramian_batch",
            system,
            x,
            pm,
            args,
            spec,
            per_member=per,
            executor=executor,
        )
    dirs = list(range(system.n_states)) if dirs is None else dirs
    names = state_labels(system)
    return gramian_result(
        out,
        kind="observability",
        directions=dirs,
        labels=[names[d] for d in dirs],
        channels=output_labels(system),
        eps=epss,
        method=integrator["method"],
        split=split,
        running=bool(running),
        batch=batch,
    )


def output_labels(system: SystemLike) -> tuple[Any, ...]:
    """Return the labels of the outputs of ``system``.

    Parameters
    ----------
    system : SystemLike
        A system: a native model's ``output_labels`` are used, else ``y0, y1, ...``.

    Returns
    -------
    tuple

    Examples
    --------
    >>> import obsrs
    >>> output_labels(obsrs.System("q w", ["w", "-q"], ["q", "w"]))
    ('y0', 'y1')
    """
    labels = getattr(system, "output_labels", None)
    if labels is not None:
        return tuple(labels)
    return tuple(f"y{k}" for k in range(system.n_outputs))


def input_labels(system: SystemLike) -> tuple[str, ...]:
    """Return the names of the inputs of ``system``.

    Parameters
    ----------
    system : SystemLike
        A system: its input symbols are used, else ``u0, u1, ...``.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> import obsrs
    >>> input_labels(obsrs.System("x", ["-x + v"], ["x"], inputs="v"))
    ('v',)
    """
    inputs = getattr(system, "inputs", None)
    if inputs:
        return tuple(getattr(s, "name", str(s)) for s in inputs)
    return tuple(f"u{j}" for j in range(system.n_inputs))


@integrates
def empirical_controllability_gramian(
    system: SystemLike,
    x0: Any,
    t_final: float,
    dt: float,
    *,
    eps: float = EPS,
    u: UInput = None,
    scales: Sequence[float] | None = None,
    split: bool = False,
    running: bool = False,
    params: Any = None,
    executor: Any = None,
    per_input: bool | None = None,
    **integrator: Unpack[Integrator],
) -> GramianResult:
    """Empirical controllability Gramian (2.31) at ``x0``.

    W_c = Σᵢ 1/(4ε²) ∫₀^T (x⁺ⁱ − x⁻ⁱ)(x⁺ⁱ − x⁻ⁱ)ᵀ dt for impulses u^{±i} = ±ε eᵢ δ(t) on top
    of the nominal input ``u``. An impulse through the input field gᵢ moves the state to
    x₀ ± ε gᵢ(x₀) at t = 0⁺, which is where those trajectories start. For a stable linear
    system this is the exact Gramian (2.20)'s dual, as the dissertation states.

    Parameters
    ----------
    system : SystemLike
        An :class:`obsrs.System` or a native model with at least one input.
    x0 : array_like, shape (n,) or (B, n)
        The nominal initial state, or a batch (one Gramian each, in one call).
    t_final, dt : float
        Horizon and output grid spacing.
    eps : float, optional
        The impulse size ε.
    u : optional
        The nominal input as for :func:`obsrs.simulate`.
    scales : sequence of float, optional
        Multipliers of ``eps``, averaged.
    split : bool, optional
        Also compute the per-input terms (m, n, n), summing to the total.
    running : bool, optional
        Also keep W_c(t_k) on the grid.
    params : array_like (B, q) or mapping, optional
        Parameters per batch member (an :class:`obsrs.System`'s, columns in the order of
        ``system.params``; or a mapping name → (B,) values, the others kept): per-lane values
        in the compiled tape, nothing recompiled. With one ``x0`` it is used for every member.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Run the batch there in chunks of at least ~0.1 s of work each; the result is bitwise
        the one without an executor.
    method, rtol, atol, substeps, max_steps, times
        The integrator keywords of :func:`obsrs.simulate`.
    per_input : bool, optional
        Deprecated name of ``split``.

    Returns
    -------
    GramianResult
        With ``kind="controllability"`` and the inputs as ``channels``.

    Examples
    --------
    For ẋ = −x + u the Gramian is ∫₀^T e^{−2t} dt:

    >>> import numpy as np, obsrs
    >>> s = obsrs.System("x", ["-x + u"], ["x"], inputs="u")
    >>> Wc = obsrs.empirical_controllability_gramian(s, [0.0], 2.0, 1e-3)
    >>> bool(np.isclose(Wc[0, 0], (1 - np.exp(-4.0)) / 2, rtol=1e-6)), Wc.channels
    (True, ('u',))
    """
    split = _split_flag(split, per_input, "per_input")
    x, single = batch_states("x0", x0, system.n_states)
    if system.n_inputs == 0:
        raise ValueError("the controllability Gramian needs a system with inputs")
    pm = param_matrix(system, params, None if single else x.shape[0])
    spec = run_spec(system, t_final, dt, u, **integrator)
    epss = _eps_list(eps, scales)
    batch = None
    if single and pm is None and executor is None:
        ctrl = _obscore.controllability_gramian
        out = run(ctrl, system.dynamics, x[0], epss, split, bool(running), spec, eps=True)
    else:
        if single:
            x = np.repeat(x, 1 if pm is None else pm.shape[0], axis=0)
        batch = x.shape[0]
        out = run_batch(
            "controllability_gramian_batch",
            system,
            x,
            pm,
            (epss, split, bool(running)),
            spec,
            per_member=2 * system.n_inputs * len(epss),
            executor=executor,
        )
    return gramian_result(
        out,
        kind="controllability",
        directions=range(system.n_states),
        labels=state_labels(system),
        channels=input_labels(system),
        eps=epss,
        method=integrator["method"],
        split=split,
        running=bool(running),
        batch=batch,
    )
