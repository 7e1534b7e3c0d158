"""Figures: the one place that sets up matplotlib, and the figures the experiments share.

matplotlib is imported on first use, never when obsrs is imported. :func:`pyplot` chooses the
non-interactive Agg backend only when nothing else has chosen one (no ``MPLBACKEND`` in the
environment and ``matplotlib.pyplot`` not imported yet), so a script or notebook that picked its
own backend keeps it, and ``obsrs reproduce`` writes its PNG files on a machine without a
display.

Shared figures:

- :func:`plot_over_time`: measures of a Gramian (trace, λ_min, ...) against time, several
  curves per panel (Section 2.3, the running Gramian W(t));
- :func:`draw_network`: a network with its chosen sensors filled and an optional set of nodes
  ringed (Chapter 8: Fig. 8.1, Table 8.1), its edges optionally drawn as wide as their weights
  (Section 6.3: the designed consensus weights);
- :func:`plot_estimate`: a filter's estimate with its ±kσ band against the truth, one panel per
  state, optionally beside a Cramér–Rao bound (Chapter 3, Fig. 3.7; Chapter 7);
- :func:`save_figure`: lay out, write and close a figure.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "draw_network",
    "plot_estimate",
    "plot_over_time",
    "plot_placement_history",
    "pyplot",
    "save_figure",
]

#: The resolution of the written figures.
DPI = 120


def pyplot() -> Any:
    """Return ``matplotlib.pyplot``, with the Agg backend unless a backend is already chosen.

    Returns
    -------
    module
        ``matplotlib.pyplot``.

    Examples
    --------
    >>> from obsrs.plotting import pyplot
    >>> plt = pyplot()
    >>> fig, ax = plt.subplots()
    >>> plt.close(fig)
    """
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | Path, *, dpi: int = DPI) -> Path:
    """Lay out ``fig`` (``tight_layout``), write it to ``path`` and close it.

    The folder of ``path`` is created if needed.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or Path
        The file (its suffix chooses the format).
    dpi : int, optional
        The resolution.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from obsrs.plotting import pyplot, save_figure
    >>> fig, ax = pyplot().subplots()
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_figure(fig, pathlib.Path(d) / "empty.png").stat().st_size > 0
    True
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


def plot_over_time(
    ax: Any,
    t: Any,
    curves: Mapping[str, Any],
    *,
    styles: Sequence[str] | None = None,
    xlabel: str = "t",
    ylabel: str = "",
    title: str = "",
    log: bool = True,
) -> Any:
    """Draw curves against time on ``ax``.

    A measure of the running Gramian W(t), say, next to its exact counterpart.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    t : array_like, shape (N,)
        The times.
    curves : mapping of str to array_like, shape (N,)
        ``{legend label: values}``.
    styles : sequence of str, optional
        One matplotlib format string per curve (default solid lines).
    xlabel, ylabel, title : str, optional
        The labels.
    log : bool, optional
        A logarithmic value axis (default), as Gramian measures span decades.

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``.

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.plotting import plot_over_time, pyplot
    >>> fig, ax = pyplot().subplots()
    >>> t = np.linspace(0.1, 1.0, 10)
    >>> ax = plot_over_time(ax, t, {"t^2": t**2, "t^3": t**3}, styles=["k-", "r--"])
    >>> [line.get_label() for line in ax.get_lines()]
    ['t^2', 't^3']
    >>> pyplot().close(fig)
    """
    tt = np.asarray(t, dtype=float)
    draw = ax.semilogy if log else ax.plot
    for k, (label, values) in enumerate(curves.items()):
        style = styles[k] if styles is not None else "-"
        draw(tt, np.asarray(values, dtype=float), style, label=label)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.legend()
    return ax


def plot_placement_history(
    ax: Any,
    placements: Mapping[str, Any],
    *,
    gap: bool = True,
    title: str = "",
) -> Any:
    """Draw the convergence of certified placement searches against time on ``ax``.

    Each :class:`obsrs.network.Placement` keeps ``history`` rows (iteration, lower bound,
    incumbent cost, seconds); this draws the certified gap (incumbent − bound, in nats, on a
    log axis) or, with ``gap=False``, the bound and the incumbent of each search.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    placements : mapping of str to Placement
        ``{legend label: result}``; results without a finite bound in their history are drawn
        from their first finite row.
    gap : bool, optional
        Draw the gap (default) rather than bound and incumbent.
    title : str, optional
        The panel title.

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``.

    Raises
    ------
    ValueError
        A result without a ``history``.

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.network import place_sensors
    >>> from obsrs.plotting import plot_placement_history, pyplot
    >>> rng = np.random.default_rng(0)
    >>> G = [(lambda a: a @ a.T)(rng.standard_normal((3, 1))) for _ in range(8)]
    >>> p = place_sensors(np.array(G), 4, method="branch-and-bound")
    >>> fig, ax = pyplot().subplots()
    >>> ax = plot_placement_history(ax, {"B&B": p})
    >>> [line.get_label() for line in ax.get_lines()]
    ['B&B']
    >>> pyplot().close(fig)
    """
    for k, (label, res) in enumerate(placements.items()):
        rows = getattr(res, "history", None)
        if not rows:
            raise ValueError(f"placements[{label!r}] has no history to draw")
        h = np.array(rows, dtype=float)
        sec, lower, upper = h[:, 3], h[:, 1], h[:, 2]
        ok = np.isfinite(lower) & np.isfinite(upper)
        color = f"C{k}"
        if gap:
            g = np.maximum(upper[ok] - lower[ok], 1e-12)
            ax.semilogy(sec[ok], g, "-", color=color, label=label, drawstyle="steps-post")
        else:
            ax.plot(sec[ok], upper[ok], "-", color=color, label=label, drawstyle="steps-post")
            ax.plot(sec[ok], lower[ok], "--", color=color, drawstyle="steps-post")
    ylabel = "certified gap (nats)" if gap else "cost (6.10): incumbent —, bound --"
    ax.set(xlabel="seconds", ylabel=ylabel, title=title)
    ax.legend()
    return ax


def plot_estimate(
    axes: Any,
    result: Any,
    *,
    states: Sequence[int] | None = None,
    run: int = 0,
    sigmas: float = 3.0,
    truth: Any = None,
    bound: Any = None,
    label: str = "estimate",
) -> Any:
    """Draw a filter's estimate ± ``sigmas``·σ against the truth, one state per panel.

    Parameters
    ----------
    axes : matplotlib.axes.Axes or sequence of them
        One panel per drawn state.
    result : obsrs.estimation.FilterResult
        The filter's result (one run, or a batch: then ``run`` is drawn).
    states : sequence of int, optional
        The states drawn (default all, as many as ``axes``).
    run : int, optional
        The run of a batch.
    sigmas : float, optional
        The half-width of the band in standard deviations.
    truth : array_like, shape (N, n), optional
        The true states (default ``result.truth``).
    bound : array_like, shape (N, n), optional
        Variances of a bound (:func:`obsrs.estimation.posterior_crlb`'s ``variance``): its
        ±``sigmas``·√ band is drawn around the truth, dashed.
    label : str, optional
        The estimate's legend label.

    Returns
    -------
    list of matplotlib.axes.Axes
        The panels.

    Examples
    --------
    >>> import numpy as np, obsrs
    >>> from obsrs.estimation import ukf
    >>> from obsrs.plotting import plot_estimate, pyplot
    >>> s = obsrs.System("x", ["0"], ["x"])
    >>> r = ukf(s, [0.0, 1.0], [[1.0], [1.1]], x0=[0.0], P0=1.0, R=0.1, truth=[[1.0], [1.0]])
    >>> fig, ax = pyplot().subplots()
    >>> [a.get_ylabel() for a in plot_estimate(ax, r)]
    ['x']
    >>> pyplot().close(fig)
    """
    axs = list(np.atleast_1d(axes).ravel())
    x = np.asarray(result.x, dtype=float)
    P = np.asarray(result.P, dtype=float)
    tr = result.truth if truth is None else np.asarray(truth, dtype=float)
    if x.ndim == 3:
        x, P = x[run], P[run]
        if tr is not None and np.ndim(tr) == 3:
            tr = tr[run]
    idx = list(range(min(len(axs), x.shape[1]))) if states is None else list(states)
    t = np.asarray(result.t, dtype=float)
    for ax, i in zip(axs, idx, strict=False):
        sd = np.sqrt(np.clip(P[:, i, i], 0.0, None))
        ax.fill_between(
            t,
            x[:, i] - sigmas * sd,
            x[:, i] + sigmas * sd,
            alpha=0.25,
            color="C0",
            label=f"±{sigmas:g}σ",
        )
        ax.plot(t, x[:, i], "C0-", label=label)
        if tr is not None:
            ax.plot(t, tr[:, i], "k-", lw=1, label="truth")
            if bound is not None:
                b = sigmas * np.sqrt(np.clip(np.asarray(bound)[:, i], 0.0, None))
                ax.plot(t, tr[:, i] - b, "r--", lw=0.8, label=f"±{sigmas:g}√CRLB")
                ax.plot(t, tr[:, i] + b, "r--", lw=0.8)
        ax.set(xlabel="t", ylabel=str(result.labels[i]))
    axs[0].legend(fontsize=7)
    return axs[: len(idx)]


def draw_network(
    ax: Any,
    G: Any,
    sensors: Collection[Any] = (),
    *,
    pos: Mapping[Any, Any] | None = None,
    rings: Sequence[Any] = (),
    title: str = "",
    node_size: int = 420,
    font_size: int = 9,
    title_size: int = 9,
    edge_weights: Sequence[float] | None = None,
) -> Mapping[Any, Any]:
    """Draw a network with its chosen sensors filled (red) and other nodes grey.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    G : graph-like
        A networkx graph, or anything :func:`obsrs.network.as_graph` reads.
    sensors : collection of node labels, optional
        The measuring nodes (e.g. :attr:`obsrs.network.Placement.nodes`).
    pos : mapping of node label to (x, y), optional
        The layout; default a spring layout with seed 3.
    rings : sequence of node labels, optional
        Nodes to ring in blue (e.g. a test set of perturbed directions).
    title : str, optional
        The panel's title.
    node_size, font_size, title_size : int, optional
        Sizes of the nodes, their labels and the title.
    edge_weights : sequence of float, optional
        One value per edge in ``G.edges`` order (``graph.incidence`` order for other
        graph-likes): each edge is drawn with a width between 0.4 and 6 points in proportion to
        its value.

    Returns
    -------
    mapping
        The layout used (node label -> position), to draw the same network again.

    Examples
    --------
    >>> import networkx as nx
    >>> from obsrs.plotting import draw_network, pyplot
    >>> fig, ax = pyplot().subplots()
    >>> pos = draw_network(ax, nx.path_graph(4), sensors={0, 3}, rings=[1], title="P4")
    >>> sorted(pos)
    [0, 1, 2, 3]
    >>> pos = draw_network(ax, nx.path_graph(4), edge_weights=[3.0, 1.0, 0.2], pos=pos)
    >>> pyplot().close(fig)
    """
    import networkx as nx

    g = G if hasattr(G, "is_directed") else _to_networkx(G)
    pos = nx.spring_layout(g, seed=3) if pos is None else pos
    chosen = set(sensors)
    colors = ["tab:red" if v in chosen else "lightgray" for v in g.nodes]
    if edge_weights is None:
        nx.draw_networkx_edges(g, pos, ax=ax, alpha=0.4)
    else:
        if hasattr(G, "is_directed"):
            edgelist = list(G.edges)
        else:
            from obsrs.network.graph import as_graph

            h = as_graph(G)
            edgelist = [(h.nodes[i], h.nodes[j]) for i, j in h.edges]
        ew = np.asarray(edge_weights, dtype=float)
        if ew.shape != (len(edgelist),):
            raise ValueError(f"edge_weights has shape {ew.shape}, expected ({len(edgelist)},)")
        top = float(ew.max()) if ew.size and ew.max() > 0 else 1.0
        widths = 0.4 + 5.6 * np.clip(ew, 0.0, None) / top
        nx.draw_networkx_edges(g, pos, edgelist=edgelist, ax=ax, width=list(widths), alpha=0.6)
    nx.draw_networkx_nodes(g, pos, ax=ax, node_color=colors, edgecolors="k", node_size=node_size)
    if len(rings):
        nx.draw_networkx_nodes(
            g,
            pos,
            nodelist=list(rings),
            ax=ax,
            node_color="none",
            edgecolors="tab:blue",
            linewidths=2.5,
            node_size=int(node_size * 5 / 3),
        )
    nx.draw_networkx_labels(g, pos, ax=ax, font_size=font_size)
    if title:
        ax.set_title(title, fontsize=title_size)
    ax.axis("off")
    return pos


def _to_networkx(G: Any) -> Any:
    import networkx as nx

    from obsrs.network.graph import as_graph

    g = as_graph(G)
    out = nx.Graph()
    out.add_nodes_from(g.nodes)
    out.add_edges_from((g.nodes[i], g.nodes[j]) for i, j in g.edges)
    return out
