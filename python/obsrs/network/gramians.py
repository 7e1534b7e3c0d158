"""Per-sensor empirical observability Gramians of networks (6.9), (8.5).

With one candidate sensor per output, the empirical observability Gramian splits as
W_O = Σ_k W_{O,k} (6.9), where W_{O,k} uses only output k:

    W_{O,k}[i, j] = 1/(4ε²) ∫₀^{t_f} (y_k^{+i} − y_k^{−i})(y_k^{+j} − y_k^{−j}) dt    (8.5)

with y^{±i} the output from x₀ ± ε eᵢ. All K Gramians come from the same 2·s perturbed
trajectories (s = number of perturbed directions, the "test set" of (8.5)), integrated as one
batch in Rust; the split is accumulated while integrating, so no trajectory is stored.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Unpack

import numpy as np

from obsrs import _obscore
from obsrs.gramians import EPS, GramianResult, empirical_observability_gramian
from obsrs.inputs import UInput
from obsrs.network.models import NetworkModel
from obsrs.simulation import Integrator, integrates

__all__ = ["SensorGramians", "sensor_gramians"]


@dataclass(frozen=True, eq=False)
class SensorGramians(GramianResult):
    """The per-sensor Gramians W_{O,k} (6.9), (8.5) of :func:`sensor_gramians`.

    A :class:`obsrs.gramians.GramianResult` whose channels are the candidate sensors; as an
    array it is the stack (K, s, s) (or (N, K, s, s) with ``running``), the input of
    :func:`obsrs.network.place_sensors`, which reports its choice in these labels.

    Attributes
    ----------
    candidates : tuple
        The candidate labels: node labels of the graph for a network (``(node, component)``
        pairs when several components are sensed), output indices otherwise.

    Examples
    --------
    >>> import networkx as nx, numpy as np
    >>> from obsrs.network import goodwin, place_sensors, sensor_gramians
    >>> net = goodwin(nx.path_graph(["a", "b", "c"]))
    >>> Ws = sensor_gramians(net, 0.7245, 5.0, 0.1, measured_state=[0, 1])
    >>> Ws.candidates[:3], np.asarray(Ws).shape
    ((('a', 0), ('a', 1), ('b', 0)), (6, 9, 9))
    >>> place_sensors(Ws, 3).nodes
    (('a', 1), ('b', 0), ('c', 1))
    """

    @property
    def candidates(self) -> tuple[Any, ...]:
        """The candidate labels, one per Gramian of the stack (the ``channels``)."""
        return self.channels


@integrates
def sensor_gramians(
    system: Any,
    x0: Any,
    t_final: float,
    dt: float,
    *,
    eps: float = EPS,
    candidates: Sequence[Any] | None = None,
    directions: Sequence[Any] | None = None,
    measured_state: Any = None,
    u: UInput = None,
    scales: Sequence[float] | None = None,
    running: bool = False,
    executor: Any = None,
    direction_chunks: int | None = None,
    **integrator: Unpack[Integrator],
) -> SensorGramians:
    """Compute the per-sensor Gramians W_{O,k} (6.9), (8.5) from one batched simulation.

    Parameters
    ----------
    system : network model or SystemLike
        A network from :mod:`obsrs.network` (``sis``, ``goodwin``, ``consensus_agents``), or any
        System / native model (then each output is one candidate sensor).
    x0 : array_like, shape (n,), or float
        The initial state, or one number for every state (e.g. the Goodwin equilibrium ζ).
    t_final, dt : float
        Horizon and output grid (trapezoid quadrature on 0, dt, ..., t_final).
    eps : float, optional
        The perturbation size ε of (8.5) (``scales`` averages several).
    candidates : sequence, optional
        For a network, the candidate measuring nodes (labels; default all nodes, in
        ``graph.nodes`` order); otherwise output indices (default all outputs).
    directions : sequence, optional
        The perturbed states, the test set of (8.5); default all states. The Gramians are
        s × s with s = ``len(directions)``.
    measured_state : int or sequence of int, optional
        For a network, the component(s) sensed at a candidate node (default the model's: the
        infection probability for SIS, the mRNA x_{i1} for Goodwin); with several components,
        candidate k = (node, component) in node-major order.
    u, scales, running
        As :func:`obsrs.empirical_observability_gramian`; ``running`` keeps W_{O,k}(t).
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        For a network too large for one machine: the perturbed directions are split into
        ``direction_chunks`` groups, each group's trajectories integrate on a worker (its
        scaled output differences stay there), and the Gram products, cross terms between
        groups included, are assembled with ``dask.array`` (Dask is needed then, and imported
        only then). Equal to the single-machine result to rounding (bitwise with RK4 for the
        differences; the sums run in another order). Not with ``running``.
    direction_chunks : int, optional
        The number of direction groups with ``executor`` (default: 2 per worker of a Dask
        client, else 4).
    method, rtol, atol, substeps, max_steps, times
        The integrator keywords of :func:`obsrs.simulate`.

    Returns
    -------
    SensorGramians
        The stack (K, s, s) (K = number of candidate sensors), whose sum over axis 0 is the
        Gramian of all of them together (6.9), with the candidate labels; (N, K, s, s) as an
        array with ``running``.

    Raises
    ------
    ValueError
        Unknown candidates or directions, or ``measured_state`` for a model that is not a
        network.
    obsrs.IntegrationError
        A perturbed trajectory diverged (try a smaller ``eps``).

    Examples
    --------
    >>> import networkx as nx, obsrs
    >>> sis = obsrs.models.sis(nx.path_graph(["a", "b", "c"]), beta=0.1, delta=0.3)
    >>> Ws = obsrs.network.sensor_gramians(sis, 0.05, 5.0, 0.1)
    >>> Ws.shape, Ws.candidates
    ((3, 3, 3), ('a', 'b', 'c'))
    """
    if np.ndim(x0) == 0:
        x0 = np.full(system.n_states, float(x0))
    keep = None
    if isinstance(system, NetworkModel):
        sensed = system.with_sensors(candidates, measured_state)
        labels: list[Any] = list(sensed.output_labels)  # nodes, or (node, component) pairs
    else:
        if measured_state is not None:
            raise ValueError(
                "measured_state applies to network models; for this model every output is a "
                "candidate sensor"
            )
        sensed = system
        labels = list(range(system.n_outputs))
        if candidates is not None:
            keep = [int(k) for k in candidates]
            bad = [k for k in keep if not 0 <= k < system.n_outputs]
            if bad:
                raise ValueError(
                    f"candidates {bad} are not outputs of the model ({system.n_outputs} outputs)"
                )
            labels = keep
    if sensed.n_outputs == 0:
        raise ValueError("there are no candidate sensors")
    if executor is not None:
        if running:
            raise ValueError("running=True is not available with executor=")
        return _distributed(
            sensed,
            x0,
            t_final,
            dt,
            eps,
            u,
            directions,
            scales,
            labels,
            keep,
            executor,
            direction_chunks,
            integrator,
        )
    w = empirical_observability_gramian(
        sensed,
        x0,
        t_final,
        dt,
        eps=eps,
        u=u,
        directions=directions,
        scales=scales,
        split=True,
        running=running,
        **integrator,
    )
    fields = {f.name: getattr(w, f.name) for f in dataclasses.fields(w)}
    if keep is not None:
        fields["split"] = w.split[keep]
        fields["W"] = fields["split"].sum(axis=0)
        if w.running_split is not None:
            fields["running_split"] = w.running_split[:, keep]
            fields["running"] = fields["running_split"].sum(axis=1)
    fields["channels"] = tuple(labels)
    return SensorGramians(**fields)


def _differences(
    sensed: Any,
    x0: np.ndarray,
    dirs: list[int],
    epss: list[float],
    spec: Any,
    keep: list[int] | None,
) -> np.ndarray:
    """Return the scaled output differences of directions ``dirs`` (a task on a worker).

    Returns D of shape (ns·N, K, len(dirs)) with D[t, k, i] = √w_t (y_k^{+i} − y_k^{−i})(t) /
    (2ε√ns), so that W_k = Σ_t D[t, k]ᵀ D[t, k] is (8.5) averaged over the ns scales.
    """
    from obsrs.simulation import run

    s = len(dirs)
    x = np.repeat(np.asarray(x0, dtype=float)[None, :], 2 * s * len(epss), axis=0)
    for c, e in enumerate(epss):
        for j, d in enumerate(dirs):
            x[2 * (c * s + j), d] += e
            x[2 * (c * s + j) + 1, d] -= e
    out = run(
        _obscore.simulate, sensed.dynamics, np.ascontiguousarray(x), spec, False, None, eps=True
    )
    t = out["t"]
    y = out["y"]  # (N, lanes, p)
    if keep is not None:
        y = y[:, :, keep]
    h = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += 0.5 * h
    w[1:] += 0.5 * h
    parts = []
    for c, e in enumerate(epss):
        f = 1.0 / (2.0 * e * np.sqrt(len(epss)))
        lanes = slice(2 * c * s, 2 * (c + 1) * s)
        yc = y[:, lanes, :]
        diff = (yc[:, 0::2, :] - yc[:, 1::2, :]) * f  # (N, s, K)
        parts.append(np.sqrt(w)[:, None, None] * diff)
    return np.ascontiguousarray(np.concatenate(parts).transpose(0, 2, 1))


def _distributed(
    sensed: Any,
    x0: Any,
    t_final: float,
    dt: float,
    eps: float,
    u: UInput,
    directions: Sequence[Any] | None,
    scales: Sequence[float] | None,
    labels: list[Any],
    keep: list[int] | None,
    executor: Any,
    direction_chunks: int | None,
    integrator: dict[str, Any],
) -> SensorGramians:
    """sensor_gramians with the directions over workers and the Gram products in dask.array."""
    import dask
    import dask.array as da

    from obsrs.batch import chunk_slices
    from obsrs.gramians import _directions, _eps_list, state_labels
    from obsrs.simulation import run_spec, state_vector

    x = state_vector("x0", x0, sensed.n_states)
    dirs = _directions(sensed, directions) or list(range(sensed.n_states))
    epss = _eps_list(eps, scales)
    spec = run_spec(sensed, t_final, dt, u, **integrator)
    if direction_chunks is None:
        info = getattr(executor, "scheduler_info", None)
        workers = len(info().get("workers", {})) if callable(info) else 2
        direction_chunks = 2 * max(workers, 1)
    groups = [dirs[sl] for sl in chunk_slices(len(dirs), direction_chunks)]
    nt, k = len(spec.t) * len(epss), len(labels)
    blocks = [
        da.from_delayed(
            dask.delayed(_differences, pure=True)(sensed, x, g, epss, spec, keep),
            shape=(nt, k, len(g)),
            dtype=float,
        )
        for g in groups
    ]
    D = da.concatenate(blocks, axis=2)  # (ns·N, K, s), chunked by direction group
    split = da.einsum("tki,tkj->kij", D, D)
    (split,) = dask.compute(split, scheduler=executor)
    split = 0.5 * (split + split.transpose(0, 2, 1))
    names = state_labels(sensed)
    return SensorGramians(
        W=split.sum(axis=0),
        t=np.asarray(spec.t, dtype=float),
        kind="observability",
        directions=tuple(dirs),
        labels=tuple(names[d] for d in dirs),
        channels=tuple(labels),
        eps=tuple(epss),
        method=integrator["method"],
        split=split,
        primary="split",
    )
