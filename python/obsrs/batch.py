"""Batches of initial states and parameters, and running them on an executor.

The functions that integrate take a batch ``x0`` of shape (B, n) and per-member parameters
``params`` of shape (B, q) (or a mapping from parameter names to (B,) values): all B members'
lanes integrate in one Rust call, and member b's result is bitwise the single call at
``x0[b]`` with ``params[b]`` (RK4 integrates every lane together, a lane's arithmetic not
depending on its neighbours; Dormand–Prince, whose step is shared by the lanes it integrates,
steps each member on its own). The parameters live in the tape's parameter registers, one value
per lane, so nothing is recompiled.

With ``executor=`` (any :class:`concurrent.futures.Executor`, or a ``dask.distributed.Client``:
anything with ``submit(fn, *args)`` returning a future with ``result()``) the batch is cut into
chunks of members, each about :data:`CHUNK_SECONDS` of Rust work or more, which run where the
executor puts them; the chunks' results are concatenated in member order, so the result is
bitwise what the call without an executor returns. Dask is never imported here: a ``Client``
is used through the same ``submit`` protocol.

Examples
--------
>>> import numpy as np, obsrs
>>> from obsrs.batch import chunk_slices
>>> chunk_slices(10, 3)
[slice(0, 4, None), slice(4, 7, None), slice(7, 10, None)]
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from obsrs.errors import IntegrationError

__all__ = [
    "CHUNK_SECONDS",
    "LANE_STEP_SECONDS",
    "batch_states",
    "chunk_slices",
    "chunks_for",
    "map_chunks",
    "param_matrix",
]

#: The least Rust work (seconds, estimated) given to one task of an executor: a Dask task costs
#: about 2 ms, so this keeps the overhead near 2 %.
CHUNK_SECONDS: float = 0.1

#: Estimated cost of one state of one lane through one RK4 step (4 evaluations), in seconds;
#: the chunking rule only needs the order of magnitude.
LANE_STEP_SECONDS: float = 2e-8


def batch_states(name: str, x0: Any, n: int) -> tuple[np.ndarray, bool]:
    """Check initial states: one (n,) or a batch (B, n), finite.

    Parameters
    ----------
    name : str
        The argument's name, for the messages.
    x0 : array_like, shape (n,) or (B, n)
        The states.
    n : int
        The number of states.

    Returns
    -------
    x : ndarray, shape (B, n)
        Contiguous float64 (B = 1 for a single state).
    single : bool
        Whether ``x0`` was one state.

    Raises
    ------
    ValueError
        For another shape, an empty batch or a non-finite entry.

    Examples
    --------
    >>> batch_states("x0", [1.0, 2.0], 2)
    (array([[1., 2.]]), True)
    """
    x = np.asarray(x0, dtype=float)
    single = x.ndim == 1
    x = np.atleast_2d(x)
    if x.ndim != 2 or x.shape[1] != n or x.shape[0] == 0:
        raise ValueError(f"{name} has shape {np.shape(x0)}, expected ({n},) or (B, {n})")
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        b, i = bad[0]
        if single:
            raise ValueError(f"{name} is not finite: {name}[{i}] is {x[b, i]}")
        raise ValueError(f"{name} is not finite: state {i} of initial state {b} is {x[b, i]}")
    return np.ascontiguousarray(x), single


def param_matrix(system: Any, params: Any, members: int | None) -> np.ndarray | None:
    """Return per-member parameters as a (B, q) array in the order of ``system.params``.

    Parameters
    ----------
    system : SystemLike
        A system with parameters (an :class:`obsrs.System`).
    params : None, array_like (B, q) or (q,), or mapping
        The values per member; a mapping from parameter names to (B,) values (or scalars) sets
        those parameters and keeps the system's current values of the others.
    members : int or None
        The batch size B of ``x0``, or None when ``x0`` is one state (B then comes from
        ``params``).

    Returns
    -------
    ndarray, shape (B, q), or None
        None when ``params`` is None.

    Raises
    ------
    ValueError
        For a system without parameters, an unknown name, another shape or a non-finite value.

    Examples
    --------
    >>> import obsrs
    >>> s = obsrs.System("x", ["-k*x + c"], ["x"], params={"k": 1.0, "c": 0.5})
    >>> param_matrix(s, {"k": [1.0, 2.0]}, None)
    array([[1. , 0.5],
           [2. , 0.5]])
    """
    if params is None:
        return None
    current = getattr(system, "params", None)
    if not current:
        raise ValueError("params per batch member need a System with parameters")
    names = list(current)
    if isinstance(params, Mapping):
        unknown = set(map(str, params)) - set(names)
        if unknown:
            raise ValueError(f"unknown parameters {sorted(unknown)}; the system has {names}")
        cols = {str(k): np.atleast_1d(np.asarray(v, dtype=float)) for k, v in params.items()}
        size = max((c.size for c in cols.values()), default=1)
        size = members if members is not None else size
        p = np.empty((size, len(names)))
        for j, name in enumerate(names):
            col = cols.get(name, np.array([current[name]]))
            if col.size not in (1, size):
                raise ValueError(f"params[{name!r}] has {col.size} values, expected {size}")
            p[:, j] = col
    else:
        p = np.asarray(params, dtype=float)
        if p.ndim == 1:
            p = p[None, :]
        if p.ndim != 2 or p.shape[1] != len(names):
            raise ValueError(
                f"params has shape {np.shape(params)}, expected (B, {len(names)}) with the "
                f"columns {names}"
            )
        if members is not None and p.shape[0] == 1 and members > 1:
            p = np.repeat(p, members, axis=0)
    if members is not None and p.shape[0] != members:
        raise ValueError(f"params has {p.shape[0]} rows for a batch of {members} initial states")
    if not np.all(np.isfinite(p)):
        raise ValueError("params must be finite")
    return np.ascontiguousarray(p)


def chunk_slices(members: int, chunks: int) -> list[slice]:
    """Cut ``members`` into ``chunks`` contiguous slices of sizes differing by at most one.

    Parameters
    ----------
    members : int
        The batch size.
    chunks : int
        The number of slices (clipped to 1..members).

    Returns
    -------
    list of slice

    Examples
    --------
    >>> chunk_slices(5, 2)
    [slice(0, 3, None), slice(3, 5, None)]
    """
    chunks = max(1, min(int(chunks), int(members)))
    size, extra = divmod(members, chunks)
    out, start = [], 0
    for k in range(chunks):
        stop = start + size + (1 if k < extra else 0)
        out.append(slice(start, stop))
        start = stop
    return out


def chunks_for(members: int, lane_steps_per_member: float) -> int:
    """Return how many chunks a batch is cut into for an executor.

    Each chunk gets at least :data:`CHUNK_SECONDS` of estimated Rust work (lanes × states ×
    steps × :data:`LANE_STEP_SECONDS`), so the per-task cost of the executor stays small.

    Parameters
    ----------
    members : int
        The batch size.
    lane_steps_per_member : float
        Lanes × states × steps of one member.

    Returns
    -------
    int
        Between 1 and ``members``.

    Examples
    --------
    >>> chunks_for(1000, 4 * 2 * 2000)   # 1000 Gramians of a 2-state system, 2000 steps
    3
    """
    total = members * lane_steps_per_member * LANE_STEP_SECONDS
    return max(1, min(members, int(total // CHUNK_SECONDS)))


def map_chunks(
    executor: Any,
    fn: Callable[..., Any],
    pieces: list[tuple[Any, ...]],
    lane_offsets: list[int] | None = None,
) -> list[Any]:
    """Run ``fn(*args)`` for every tuple of ``pieces`` on ``executor``, results in order.

    Parameters
    ----------
    executor : concurrent.futures.Executor or dask.distributed.Client
        Anything with ``submit(fn, *args)`` returning a future with ``result()``. An exception
        raised in a task (an :class:`obsrs.IntegrationError` on a worker) is raised here, the
        first in chunk order.
    fn : callable
        A picklable function (module level).
    pieces : list of tuple
        The arguments of each task.
    lane_offsets : list of int, optional
        The first lane of each piece in the whole batch: an :class:`obsrs.IntegrationError`
        from piece i then names its lane in the whole batch (its lane + ``lane_offsets[i]``),
        as the single call would.

    Returns
    -------
    list
        ``fn``'s results in the order of ``pieces``.

    Raises
    ------
    TypeError
        When ``executor`` has no ``submit``.
    ValueError
        For a ``ProcessPoolExecutor`` that forks its workers (they would inherit the Rust
        thread pool without its threads).

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> with ThreadPoolExecutor(2) as ex:
    ...     map_chunks(ex, pow, [(2, 3), (3, 2)])
    [8, 9]
    """
    submit = getattr(executor, "submit", None)
    if not callable(submit):
        raise TypeError(
            "executor must be a concurrent.futures.Executor or a dask.distributed.Client "
            f"(something with submit), got {type(executor).__name__}"
        )
    ctx = getattr(executor, "_mp_context", None)
    if ctx is not None and ctx.get_start_method() == "fork":
        raise ValueError(
            "a ProcessPoolExecutor must start its workers with 'spawn' or 'forkserver' "
            "(ProcessPoolExecutor(mp_context=multiprocessing.get_context('spawn'))): a forked "
            "worker inherits the Rust thread pool without its threads and would hang"
        )
    futures = [submit(fn, *args) for args in pieces]
    out: list[Any] = []
    try:
        for f in futures:
            out.append(f.result())
        return out
    except BaseException as e:
        for f in futures:
            cancel = getattr(f, "cancel", None)
            if callable(cancel):
                cancel()
        i = len(out)  # the piece that raised
        offset = lane_offsets[i] if lane_offsets else 0
        if not isinstance(e, IntegrationError) or e.lane is None or not offset:
            raise
        lane = e.lane + offset
        msg = e.message.replace(f"in lane {e.lane} ", f"in lane {lane} ", 1)
        raise IntegrationError(msg, e.time, lane, e.state) from e
