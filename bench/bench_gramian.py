"""Empirical observability Gramian (2.30): obsrs against the baselines users would write.

Baselines, measured in the same run on the same problem:
  (a) NumPy: all 2·s perturbed lanes at once, classical RK4 with the same step, the Gramian
      accumulated with the same trapezoid rule (the fastest pure-NumPy formulation);
  (b) SciPy: one ``solve_ivp`` (RK45) call per perturbed trajectory with ``t_eval`` on the grid.
      For large cases (b) runs a subset of the trajectories and its time is scaled up linearly
      to all of them; the line says so.

Accuracy: every result is compared with a reference Gramian (obsrs Dormand–Prince with
rtol = 1e-12). (a) and obsrs RK4 use the same step, so they have the same error. (b) is
compared at equal accuracy with obsrs Dormand–Prince run at (b)'s tolerances (adaptive steps
shared by the batch, dense output on the grid); both errors are printed.

Usage: python bench/bench_gramian.py [--quick] [--cases small,tridiag64,...]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sps
from scipy.integrate import solve_ivp

import obsrs


def best_of(fn, repeats):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def trapezoid_weights(t):
    w = np.zeros_like(t)
    h = np.diff(t)
    w[:-1] += h / 2
    w[1:] += h / 2
    return w


def numpy_rk4_gramian(rhs, out, x0, eps, t, dirs):
    """All lanes at once: X is (n, 2s); lanes 2k, 2k+1 are x0 ± eps e_{dirs[k]}."""
    s = len(dirs)
    X = np.repeat(x0[:, None], 2 * s, axis=1)
    for k, d in enumerate(dirs):
        X[d, 2 * k] += eps
        X[d, 2 * k + 1] -= eps
    w = trapezoid_weights(t)
    W = np.zeros((s, s))

    def accumulate(X, wk):
        Y = out(X)  # (p, 2s)
        D = (Y[:, 0::2] - Y[:, 1::2]) / (2 * eps)
        W[...] += wk * (D.T @ D)

    rk4_trapezoid(rhs, X, t, w, accumulate)
    return W


def rk4_trapezoid(rhs, X, t, w, accumulate):
    """RK4 over the grid ``t`` from the lanes ``X``, calling ``accumulate(X, w[k])`` at every
    grid point (the trapezoid weights ``w``); the NumPy baselines' one integration loop."""
    accumulate(X, w[0])
    for k in range(1, t.size):
        h = t[k] - t[k - 1]
        k1 = rhs(X)
        k2 = rhs(X + 0.5 * h * k1)
        k3 = rhs(X + 0.5 * h * k2)
        k4 = rhs(X + h * k3)
        X = X + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        accumulate(X, w[k])


def scipy_gramian(rhs1, out1, x0, eps, t, dirs, rtol, atol, subset=None):
    """One solve_ivp per perturbed trajectory. With ``subset`` only that many directions are
    integrated; returns (W or None, number of trajectories integrated)."""
    s = len(dirs)
    use = dirs if subset is None else dirs[:subset]
    w = trapezoid_weights(t)
    D = []
    for d in use:
        e = np.zeros_like(x0)
        e[d] = eps
        yp = out1(solve_ivp(rhs1, (t[0], t[-1]), x0 + e, t_eval=t, rtol=rtol, atol=atol).y)
        ym = out1(solve_ivp(rhs1, (t[0], t[-1]), x0 - e, t_eval=t, rtol=rtol, atol=atol).y)
        D.append((yp - ym) / (2 * eps))  # (p, N)
    if subset is not None and subset < s:
        return None, 2 * len(use)
    D = np.array(D)  # (s, p, N)
    W = np.einsum("ipk,jpk,k->ij", D, D, w)
    return W, 2 * s


def rel_err(W, ref):
    return float(np.abs(W - ref).max() / np.abs(ref).max())


def case_small(quick):
    """The two-state system (3.56) (u = 0), dt = 1e-4 over 2 s."""
    s = obsrs.System("x1 x2", ["x1**2/2 + x2 + exp(x2)*u1", "x1**2"], ["x1"], inputs="u1")
    x0 = np.array([0.2, -0.3])

    def rhs(X):
        return np.array([X[0] ** 2 / 2 + X[1], X[0] ** 2])

    def rhs1(_, x):
        return [x[0] ** 2 / 2 + x[1], x[0] ** 2]

    return dict(
        name="(3.56), n=2, dt=1e-4, T=2",
        system=s,
        x0=x0,
        T=2.0,
        dt=1e-4,
        eps=1e-3,
        numpy=(rhs, lambda X: X[:1]),
        scipy=(rhs1, lambda Y: Y[:1]),
        scipy_tol=(1e-10, 1e-12),
        subset=None,
        repeats=5,
    )


def tridiag(n):
    # emgr's benchmark network: A = -gallery('tridiag', n) = tridiag(1, -2, 1)
    return sps.diags([np.ones(n - 1), -2 * np.ones(n), np.ones(n - 1)], [-1, 0, 1]).tocsr()


def tanh_case(n, native, quick):
    A = tridiag(n)
    Ad = A.toarray()
    C = np.ones((1, n))
    x0 = np.full(n, 0.1)
    if native:
        system = obsrs.models.tanh_network(Ad, None, C)
    else:
        xs = [f"x{i}" for i in range(n)]
        f = []
        for i in range(n):
            terms = [f"{A[i, j]}*tanh({xs[j]})" for j in A[i].indices]
            f.append(" + ".join(terms))
        system = obsrs.System(xs, f, [" + ".join(xs)])
    Am = Ad if native else A

    def rhs(X):
        return Am @ np.tanh(X)

    def rhs1(_, x):
        return Am @ np.tanh(x)

    T, dt = 1.0, 1e-3
    return dict(
        name=f"A·tanh(x), tridiagonal, n={n}, "
        + ("dense native model" if native else "System (tape)"),
        system=system,
        x0=x0,
        T=T,
        dt=dt,
        eps=1e-3,
        numpy=(rhs, lambda X: C @ X),
        scipy=(rhs1, lambda Y: C @ Y),
        scipy_tol=(1e-8, 1e-10),
        subset=8 if n > 64 or quick else None,
        repeats=3 if n <= 64 else 1,
    )


def case_sparse2000(quick):
    """A sparse 2000-state network as a System: a ring with chords, ẋᵢ = −xᵢ + Σ_j a_ij tanh(x_j),
    20 sensors, 200 perturbed directions (the Gramian's test set)."""
    n = 400 if quick else 2000
    rng = np.random.default_rng(3)
    rows, cols = [], []
    for i in range(n):
        for j in ((i + 1) % n, (i - 1) % n, int(rng.integers(n))):
            if j != i:
                rows.append(i)
                cols.append(j)
    vals = rng.uniform(-0.5, 0.5, len(rows))
    A = sps.csr_matrix((vals, (rows, cols)), shape=(n, n))
    A.sum_duplicates()
    sensors = np.arange(0, n, n // 20)
    xs = [f"x{i}" for i in range(n)]
    f = []
    for i in range(n):
        row = A[i]
        terms = [f"-{xs[i]}"] + [
            f"({v})*tanh({xs[j]})" for j, v in zip(row.indices, row.data, strict=True)
        ]
        f.append(" + ".join(terms))
    system = obsrs.System(xs, f, [xs[k] for k in sensors])
    dirs = list(range(0, n, n // 200))
    Csel = sps.csr_matrix(
        (np.ones(sensors.size), (np.arange(sensors.size), sensors)), (sensors.size, n)
    )

    def rhs(X):
        return -X + A @ np.tanh(X)

    def rhs1(_, x):
        return -x + A @ np.tanh(x)

    return dict(
        name=f"sparse network, n={n}, System (tape), 20 sensors, {len(dirs)} directions",
        system=system,
        x0=np.full(n, 0.05),
        T=1.0,
        dt=1e-2,
        eps=1e-3,
        dirs=dirs,
        numpy=(rhs, lambda X: Csel @ X),
        scipy=(rhs1, lambda Y: Csel @ Y),
        scipy_tol=(1e-8, 1e-10),
        subset=4,
        repeats=1,
    )


def hnm_case(n, native, quick):
    """emgr's hnm benchmark network: x' = A·tanh(x) + B·u, A = √n·tridiag(1, −2, 1),
    B = tanh(1..n), C = Bᵀ, x0 = 0, T = 1, dt = 0.01, ε = 1e-2, all 2n lanes, RK4 (u = 0 for
    the observability Gramian, as emgr's default nominal input)."""
    A = np.sqrt(n) * tridiag(n)
    Ad = A.toarray()
    b = np.tanh(np.arange(1, n + 1))
    C = b[None, :]
    if native:
        system = obsrs.models.tanh_network(Ad, b[:, None], C)
    else:
        xs = [f"x{i}" for i in range(n)]
        f = []
        for i in range(n):
            terms = [f"({float(A[i, j])!r})*tanh({xs[j]})" for j in A[i].indices]
            f.append(" + ".join(terms) + f" + ({float(b[i])!r})*u")
        system = obsrs.System(
            xs, f, [" + ".join(f"({float(b[i])!r})*{xs[i]}" for i in range(n))], inputs="u"
        )
    Am = Ad if native else A

    def rhs(X):
        return Am @ np.tanh(X)

    def rhs1(_, x):
        return Am @ np.tanh(x)

    return dict(
        name=f"hnm (emgr), n={n}, " + ("native tanh_network" if native else "System (tape)"),
        system=system,
        x0=np.zeros(n),
        T=1.0,
        dt=0.01,
        eps=1e-2,
        numpy=(rhs, lambda X: C @ X),
        scipy=(rhs1, lambda Y: C @ Y),
        scipy_tol=(1e-8, 1e-10),
        subset=4,
        repeats=20 if n <= 64 else 5,
        hnm=n,
    )


_THREAD_PROBE = """
import sys, time, numpy as np
sys.path.insert(0, {bench!r})
import bench_gramian as bg
c = bg.hnm_case({n}, {native}, False)
f = lambda: bg.obsrs.empirical_observability_gramian(c["system"], c["x0"], c["T"], c["dt"],
                                                     eps=c["eps"])
f()
print(bg.best_of(f, c["repeats"])[0])
"""


def threads_time(n, native, threads):
    """Best time of the hnm Gramian in a fresh process with RAYON_NUM_THREADS = threads."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = _THREAD_PROBE.format(bench=str(Path(__file__).resolve().parent), n=n, native=native)
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def run_hnm(n, quick, emgr_path):
    """The hnm case at n: obsrs tape and native, NumPy all lanes, 2 vs 1 threads, emgr."""
    import os

    tape, nat = hnm_case(n, False, quick), hnm_case(n, True, quick)
    t = obsrs.time_grid(tape["T"], tape["dt"])
    dirs = list(range(n))
    times = {}
    for name, c in (("tape", tape), ("native", nat)):
        _ = c["system"].dynamics
        times[name], W = best_of(
            lambda c=c: obsrs.empirical_observability_gramian(
                c["system"], c["x0"], c["T"], c["dt"], eps=c["eps"]
            ),
            c["repeats"],
        )
    # NumPy with A sparse (scipy.sparse, the tape case's) and dense (the native case's): the
    # baseline is the faster of the two (dense wins at small n, sparse at large n)
    t_sp, W_np = best_of(lambda: numpy_rk4_gramian(*tape["numpy"], tape["x0"], 1e-2, t, dirs), 3)
    t_de, _ = best_of(lambda: numpy_rk4_gramian(*nat["numpy"], nat["x0"], 1e-2, t, dirs), 3)
    t_np = min(t_sp, t_de)
    err = rel_err(np.asarray(W), W_np)
    one = threads_time(n, False, 1)
    two = threads_time(n, False, 2)
    print(f"\nhnm (emgr), n={n}: {2 * n} lanes, {t.size} grid points, RK4; load {os.getloadavg()}")
    print(
        f"  NumPy all lanes       {t_np * 1e3:9.2f} ms   (A sparse {t_sp * 1e3:.2f} ms, "
        f"dense {t_de * 1e3:.2f} ms: the faster is the baseline)"
    )
    print(
        f"  obsrs System (tape)   {times['tape'] * 1e3:9.2f} ms   "
        f"NumPy/tape {t_np / times['tape']:6.2f}x"
    )
    print(
        f"  obsrs native          {times['native'] * 1e3:9.2f} ms   NumPy/native "
        f"{t_np / times['native']:6.2f}x   tape/native {times['tape'] / times['native']:5.2f}x"
        f"   (|native - NumPy| {err:.1e})"
    )
    print(
        f"  tape, fresh process   1 thread {one * 1e3:8.2f} ms, 2 threads {two * 1e3:8.2f} ms"
        f"   (1 thread)/(2 threads) {one / two:5.2f}x"
    )
    if emgr_path:
        import importlib.util

        spec = importlib.util.spec_from_file_location("emgr", emgr_path)
        emgr = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(emgr)
        A = np.sqrt(n) * tridiag(n).toarray()
        b = np.tanh(np.arange(1, n + 1))

        def f(x, u, p, t):
            return A @ np.tanh(x) + b[:, None] * u if np.ndim(x) > 1 else A @ np.tanh(x) + b * u

        def g(x, u, p, t):
            return b @ x

        t_em, _ = best_of(
            lambda: emgr.emgr(f, g, [1, n, 1], [0.01, 1.0], "o", xs=np.zeros((n, 1))), 1
        )
        print(
            f"  emgr port             {t_em * 1e3:9.2f} ms   emgr/tape {t_em / times['tape']:6.1f}x"
        )
    print(f"  load {os.getloadavg()}")


def run_case(c):
    system, x0, T, dt, eps = c["system"], c["x0"], c["T"], c["dt"], c["eps"]
    dirs = c.get("dirs")
    dirs_list = list(range(system.n_states)) if dirs is None else dirs
    t = obsrs.time_grid(T, dt)
    t0 = time.perf_counter()
    _ = system.dynamics  # compile once; reported separately
    compile_s = time.perf_counter() - t0
    ref = obsrs.empirical_observability_gramian(
        system, x0, T, dt, eps=eps, directions=dirs, method="dopri5", rtol=1e-12, atol=1e-14
    )
    t_obs, W_obs = best_of(
        lambda: obsrs.empirical_observability_gramian(system, x0, T, dt, eps=eps, directions=dirs),
        c["repeats"],
    )
    t_np, W_np = best_of(lambda: numpy_rk4_gramian(*c["numpy"], x0, eps, t, dirs_list), 1)
    rtol, atol = c["scipy_tol"]
    t_dp, W_dp = best_of(
        lambda: obsrs.empirical_observability_gramian(
            system, x0, T, dt, eps=eps, directions=dirs, method="dopri5", rtol=rtol, atol=atol
        ),
        c["repeats"],
    )
    t0 = time.perf_counter()
    W_sp, done = scipy_gramian(*c["scipy"], x0, eps, t, dirs_list, rtol, atol, c["subset"])
    t_sp = (time.perf_counter() - t0) * (2 * len(dirs_list) / done)
    print(f"\n{c['name']}  ({2 * len(dirs_list)} lanes, {t.size} grid points)")
    print(
        f"  obsrs RK4       {t_obs * 1e3:10.1f} ms   error {rel_err(W_obs, ref):.1e}"
        f"   (compile {compile_s * 1e3:.0f} ms, once)"
    )
    print(
        f"  (a) NumPy RK4   {t_np * 1e3:10.1f} ms   error {rel_err(W_np, ref):.1e}"
        f"   ratio {t_np / t_obs:7.1f}x"
    )
    sp_err = (
        f"error {rel_err(W_sp, ref):.1e}"
        if W_sp is not None
        else (f"({done} of {2 * len(dirs_list)} trajectories run, time scaled)")
    )
    print(f"  (b) solve_ivp   {t_sp * 1e3:10.1f} ms   {sp_err}   ratio {t_sp / t_obs:7.1f}x")
    print(
        f"  obsrs Dopri5    {t_dp * 1e3:10.1f} ms   error {rel_err(W_dp, ref):.1e}"
        f"   (rtol {rtol:g}, as (b))   ratio (b)/this {t_sp / t_dp:7.1f}x"
    )
    return t_np / t_obs, t_sp / t_dp


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes for a fast check")
    parser.add_argument(
        "--cases",
        default="small,tridiag64,tridiag64native,tridiag256,tridiag256native,sparse2000,"
        "hnm16,hnm64,hnm256",
    )
    parser.add_argument("--emgr", default=None, help="path to emgr's py/emgr.py (optional)")
    args = parser.parse_args()
    builders = {
        "small": lambda: case_small(args.quick),
        "tridiag64": lambda: tanh_case(64, False, args.quick),
        "tridiag64native": lambda: tanh_case(64, True, args.quick),
        "tridiag256": lambda: tanh_case(256, False, args.quick),
        "tridiag256native": lambda: tanh_case(256, True, args.quick),
        "sparse2000": lambda: case_sparse2000(args.quick),
    }
    try:  # report the BLAS the NumPy baseline uses
        from threadpoolctl import threadpool_info

        info = threadpool_info()
        blas = ", ".join(f"{i['internal_api']} ({i['num_threads']} threads)" for i in info)
    except ImportError:
        blas = "unknown (pip install threadpoolctl to report it)"
    print(f"NumPy BLAS: {blas}")
    for name in args.cases.split(","):
        if name.startswith("hnm"):
            run_hnm(int(name[3:]), args.quick, args.emgr)
        else:
            run_case(builders[name]())


if __name__ == "__main__":
    main()
