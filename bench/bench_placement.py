"""Benchmark of sensor placement (Section 6.2, (6.10)) on random rank-2 Gramians.

Families (W_i = G_i G_i^T, G_i s x 2 standard normal):
  A: K = 40 candidates, s = 10, r = 5: time to certify, nodes; every method against the
     exhaustive optimum; NumPy baselines (batched slogdet enumeration, plain greedy).
  B: K = 200, s = 20, r = 10: incumbent and certified gap after a time budget (default 60 s).
  I: K = 100, s = 15, r = 8 (rank excess 1): certified within the budget?

"branch-and-bound" is the default search (projected and Fischer bounds, fixing, parallel
batches, roundings); "B&B plain" is the search before them (concavity bound only, sequential:
``PlacementBnb(strengthened=False)``), run in the same process as the baseline; the gap over
time of both is printed from their histories. The plain search shares the relaxation's kernels
(blocked whitening, exact projection), so it is faster than the search the issue measured.
Report the machine load (printed) with the ratios.

Run: python bench/bench_placement.py [--budget 60] [--seeds 3] [--oa-time 60] [--skip-oa]
     [--families ABI]
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import time
from pathlib import Path

import numpy as np

from obsrs import _obscore
from obsrs.network import place_sensors
from obsrs.network.placement import _from_dict, _problem

CHECKPOINTS = (1.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0)


def instance(k: int, s: int, seed: int) -> np.ndarray:
    g = np.random.default_rng(seed).standard_normal((k, s, 2))
    return g @ g.transpose(0, 2, 1)


def numpy_exhaustive(w: np.ndarray, r: int, chunk: int = 100_000) -> float:
    """Baseline: all C(K, r) subsets, batched np.linalg.slogdet."""
    k = w.shape[0]
    best = math.inf
    combos = itertools.combinations(range(k), r)
    while True:
        block = np.array(list(itertools.islice(combos, chunk)), dtype=np.intp)
        if block.size == 0:
            return best
        sign, logdet = np.linalg.slogdet(w[block].sum(axis=1))
        c = np.where(sign > 0, -logdet, np.inf)
        best = min(best, float(c.min()))


def numpy_greedy(w: np.ndarray, r: int, ridge: float = 1e-6) -> float:
    """Baseline: plain greedy with a full slogdet per candidate."""
    k, s, _ = w.shape
    m = ridge * np.trace(w.sum(axis=0)) / s * np.eye(s)
    chosen: list[int] = []
    for _ in range(r):
        rest = [i for i in range(k) if i not in chosen]
        vals = np.linalg.slogdet(m[None] + w[rest])[1]
        j = rest[int(np.argmax(vals))]
        chosen.append(j)
        m = m + w[j]
    sign, logdet = np.linalg.slogdet(w[chosen].sum(axis=0))
    return -logdet if sign > 0 else math.inf


def row(family, seed, method, cost, lower, nodes, t, status, ref=None):
    gap = cost - lower if math.isfinite(cost) and math.isfinite(lower) else math.inf
    vs = f"{cost - ref:+9.4f}" if ref is not None and math.isfinite(cost) else "        -"
    print(
        f"{family:<8} {seed:>4} {method:<22} {cost:>11.5f} {lower:>11.5f} {gap:>9.4f} "
        f"{vs} {nodes:>9} {t:>8.2f} {status}"
    )


def header(title):
    print()
    print(title)
    print(
        f"{'family':<8} {'seed':>4} {'method':<22} {'cost':>11} {'lower':>11} {'gap':>9} "
        f"{'vs best':>9} {'nodes/it':>9} {'time s':>8} status"
    )


def run(method, w, r, **kw):
    t0 = time.perf_counter()
    p = place_sensors(w, r, method=method, **kw)
    return p, time.perf_counter() - t0


def plain_bnb(w: np.ndarray, r: int, time_limit: float):
    """The branch and bound as it was before issue 13 (the baseline)."""
    t0 = time.perf_counter()
    bnb = _obscore.PlacementBnb(
        _problem(w, float(r), None, _obscore.SINGULAR_TOL),
        time_limit=time_limit,
        strengthened=False,
    )
    while not bnb.step(1.0):
        pass
    return _from_dict(bnb.result(), "branch-and-bound"), time.perf_counter() - t0


def gap_at(history, t: float) -> float:
    """The certified gap (upper - lower) of the last history row at or before ``t`` seconds."""
    rows = [h for h in history if h[3] <= t]
    if not rows:
        return math.inf
    _, lower, upper, _ = rows[-1]
    return upper - lower if math.isfinite(upper) and math.isfinite(lower) else math.inf


#: Folder for the gap-over-time figures (``--figures``), or None.
FIGURES = None


def gap_over_time(family, seed, runs, budget):
    cps = [c for c in CHECKPOINTS if c <= budget] + ([budget] if budget not in CHECKPOINTS else [])
    print(f"{family} seed {seed} certified gap over time (nats):")
    print("  " + f"{'method':<18}" + "".join(f"{c:>8.0f}s" for c in cps))
    for name, p in runs:
        gaps = [gap_at(p.history, c) if c < budget else p.gap for c in cps]
        print("  " + f"{name:<18}" + "".join(f"{g:>9.3f}" for g in gaps))
    if FIGURES is not None:
        from obsrs.plotting import plot_placement_history, pyplot, save_figure

        fig, ax = pyplot().subplots(figsize=(6, 4))
        plot_placement_history(
            ax, dict(runs), title=f"family {family}, seed {seed}: certified gap over time"
        )
        path = save_figure(fig, Path(FIGURES) / f"placement_gap_{family}_{seed}.png")
        pyplot().close(fig)
        print(f"  figure: {path}")


def uptime() -> str:
    try:
        with open("/proc/loadavg") as f:
            return "load average " + " ".join(f.read().split()[:3])
    except OSError:
        return "load unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=float, default=60.0, help="B&B seconds on family B")
    ap.add_argument("--oa-time", type=float, default=60.0, help="outer approximation seconds")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--skip-oa", action="store_true")
    ap.add_argument("--skip-numpy", action="store_true")
    ap.add_argument("--families", default="ABI", help="which families to run (A, B, I)")
    ap.add_argument("--figures", default=None, help="folder for the gap-over-time figures")
    args = ap.parse_args()
    global FIGURES
    FIGURES = args.figures
    print(f"start: {uptime()} on {os.cpu_count()} cores")
    if "A" in args.families:
        family_a(args)
    if "B" in args.families:
        family_b(args)
    if "I" in args.families:
        family_i(args)
    print(f"end: {uptime()}")


def family_a(args) -> None:
    header("A: K=40, s=10, r=5 ('vs best' = cost minus the exhaustive optimum)")
    summary = []
    for seed in range(args.seeds):
        w = instance(40, 10, seed)
        ex, tex = run("exhaustive", w, 5)
        opt = ex.cost
        row(
            "A", seed, "exhaustive", ex.cost, ex.lower_bound, ex.nodes_explored, tex, ex.status, opt
        )
        bb, tbb = run("branch-and-bound", w, 5)
        row(
            "A",
            seed,
            "branch-and-bound",
            bb.cost,
            bb.lower_bound,
            bb.nodes_explored,
            tbb,
            bb.status,
            opt,
        )
        pl, tpl = plain_bnb(w, 5, math.inf)
        row("A", seed, "B&B plain", pl.cost, pl.lower_bound, pl.nodes_explored, tpl, pl.status, opt)
        gr, tgr = run("greedy", w, 5)
        row(
            "A",
            seed,
            "greedy+swap",
            gr.cost,
            gr.lower_bound,
            gr.nodes_explored,
            tgr,
            gr.status,
            opt,
        )
        rl, trl = run("relaxation", w, 5)
        row("A", seed, "relaxation", rl.cost, rl.lower_bound, 1, trl, rl.status, opt)
        if not args.skip_oa:
            oa, toa = run("outer-approximation", w, 5, time_limit=args.oa_time)
            row(
                "A",
                seed,
                "outer-approximation",
                oa.cost,
                oa.lower_bound,
                oa.nodes_explored,
                toa,
                oa.status,
                opt,
            )
        if not args.skip_numpy:
            t0 = time.perf_counter()
            c = numpy_exhaustive(w, 5)
            row("A", seed, "numpy exhaustive", c, c, 658008, time.perf_counter() - t0, "-", opt)
            t0 = time.perf_counter()
            c = numpy_greedy(w, 5)
            row("A", seed, "numpy greedy", c, -math.inf, 5, time.perf_counter() - t0, "-", opt)
        summary.append((tbb, bb.nodes_explored, gr.cost - opt, tpl, pl.nodes_explored))
    if summary:
        t = [s[0] for s in summary]
        tp = [s[3] for s in summary]
        print(
            f"A summary: B&B certified in {np.mean(t):.2f} s mean / {max(t):.2f} s max, "
            f"{np.mean([s[1] for s in summary]):.0f} nodes mean (B&B plain {np.mean(tp):.2f} s, "
            f"{np.mean([s[4] for s in summary]):.0f} nodes: "
            f"ratio {np.mean(tp) / np.mean(t):.2f}x); "
            f"greedy+swap gap {np.mean([s[2] for s in summary]):.4f} nats mean ({uptime()})"
        )


def family_b(args) -> None:

    header(f"B: K=200, s=20, r=10, {args.budget:.0f} s budget ('vs best' = cost minus best found)")
    for seed in range(args.seeds):
        w = instance(200, 20, 100 + seed)
        bb, tbb = run("branch-and-bound", w, 10, time_limit=args.budget)
        pl, tpl = plain_bnb(w, 10, args.budget)
        gr, tgr = run("greedy", w, 10)
        rl, trl = run("relaxation", w, 10)
        res = [
            ("branch-and-bound", bb, tbb, bb.nodes_explored),
            ("B&B plain", pl, tpl, pl.nodes_explored),
            ("greedy+swap", gr, tgr, gr.nodes_explored),
            ("relaxation", rl, trl, 1),
        ]
        if not args.skip_oa:
            oa, toa = run("outer-approximation", w, 10, time_limit=args.oa_time)
            res.append(("outer-approximation", oa, toa, oa.nodes_explored))
        best = min(p.cost for _, p, _, _ in res)
        lower = max(p.lower_bound for _, p, _, _ in res)
        for name, p, t, n in res:
            row("B", seed, name, p.cost, p.lower_bound, n, t, p.status, best)
        if not args.skip_numpy:
            t0 = time.perf_counter()
            c = numpy_greedy(w, 10)
            row("B", seed, "numpy greedy", c, -math.inf, 10, time.perf_counter() - t0, "-", best)
        print(
            f"B seed {seed}: best cost {best:.5f}, best certified lower bound {lower:.5f}, "
            f"certified gap {best - lower:.4f} nats; greedy+swap leaves {gr.cost - best:.4f} "
            f"to the best found and at most {gr.cost - lower:.4f} to the optimum ({uptime()})"
        )
        gap_over_time("B", seed, [("branch-and-bound", bb), ("B&B plain", pl)], args.budget)


def family_i(args) -> None:
    header(f"I: K=100, s=15, r=8, {args.budget:.0f} s budget ('vs best' = cost minus best found)")
    for seed in range(args.seeds):
        w = instance(100, 15, 200 + seed)
        bb, tbb = run("branch-and-bound", w, 8, time_limit=args.budget)
        pl, tpl = plain_bnb(w, 8, args.budget)
        gr, tgr = run("greedy", w, 8)
        best = min(bb.cost, pl.cost, gr.cost)
        for name, p, t, n in [
            ("branch-and-bound", bb, tbb, bb.nodes_explored),
            ("B&B plain", pl, tpl, pl.nodes_explored),
            ("greedy+swap", gr, tgr, gr.nodes_explored),
        ]:
            row("I", seed, name, p.cost, p.lower_bound, n, t, p.status, best)
        print(
            f"I seed {seed}: branch-and-bound {bb.status} in {tbb:.1f} s (gap {bb.gap:.4f}), "
            f"B&B plain {pl.status} in {tpl:.1f} s (gap {pl.gap:.4f}) ({uptime()})"
        )
        gap_over_time("I", seed, [("branch-and-bound", bb), ("B&B plain", pl)], args.budget)


if __name__ == "__main__":
    main()
