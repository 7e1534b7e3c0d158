"""Batched sweeps: 1000 Gramians in one call against a Python loop and NumPy with all lanes.

The closed loop (3.56) of the README tour, x0 uniform in [-0.5, 0.5]², T = 2, dt = 1e-3,
ε = 1e-3 (RK4). Measured in the same run:
  (a) obsrs, one batched call (all 4000 lanes together);
  (b) a Python loop of single obsrs calls;
  (c) NumPy, all 4000 lanes at once with the same RK4 and trapezoid rule.
Optionally (``--executor``) the batched call on a ProcessPoolExecutor of 2 workers.
The results are compared: (a) and (b) bitwise, (c) to rounding.

Usage: python bench/bench_batch.py [--members 1000] [--repeats 3] [--executor]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

import obsrs
from bench_gramian import best_of, rk4_trapezoid, trapezoid_weights


def numpy_batch(x0, eps, t):
    """All B·4 lanes at once: lanes 4b + {0, 1, 2, 3} are x0_b ± ε e_1, x0_b ± ε e_2."""
    B = x0.shape[0]
    X = np.repeat(x0.T[:, :, None], 4, axis=2)  # (2, B, 4)
    X[0, :, 0] += eps
    X[0, :, 1] -= eps
    X[1, :, 2] += eps
    X[1, :, 3] -= eps
    w = trapezoid_weights(t)

    def rhs(X):
        x1, x2 = X[0], X[1]
        u = -(x1**2) / (2 * np.exp(x2))
        return np.stack([x1**2 / 2 + x2 + np.exp(x2) * u, x1**2])

    W = np.zeros((B, 2, 2))

    def acc(X, wk):
        y = X[0]  # (B, 4)
        D = np.stack([y[:, 0] - y[:, 1], y[:, 2] - y[:, 3]], axis=1) / (2 * eps)  # (B, 2)
        W[...] += wk * D[:, :, None] * D[:, None, :]

    rk4_trapezoid(rhs, X, t, w, acc)
    return W


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--executor", action="store_true", help="also a 2-process pool")
    args = parser.parse_args()
    s = obsrs.System("x1 x2", ["x1**2/2 + x2 + exp(x2)*u1", "x1**2"], ["x1"], inputs="u1")
    cl = s.closed_loop({"u1": "-x1**2 / (2*exp(x2))"})
    _ = cl.dynamics
    B, T, dt, eps = args.members, 2.0, 1e-3, 1e-3
    x0 = np.random.default_rng(0).uniform(-0.5, 0.5, (B, 2))
    t = obsrs.time_grid(T, dt)
    print(f"load (uptime): {os.getloadavg()}")
    print(f"{B} Gramians of the closed loop (3.56), {4 * B} lanes, {t.size} grid points, RK4")

    t_batch, Wb = best_of(
        lambda: obsrs.empirical_observability_gramian(cl, x0, T, dt, eps=eps), args.repeats
    )

    def loop():
        return np.array(
            [obsrs.empirical_observability_gramian(cl, x, T, dt, eps=eps).W for x in x0]
        )

    t_loop, Wl = best_of(loop, 1)
    t_np, Wn = best_of(lambda: numpy_batch(x0, eps, t), 1)
    assert np.array_equal(np.asarray(Wb), Wl), "batch and loop differ"
    err = np.abs(Wn - np.asarray(Wb)).max() / np.abs(Wl).max()
    print(f"  (a) obsrs batched call   {t_batch * 1e3:9.1f} ms")
    print(f"  (b) Python loop          {t_loop * 1e3:9.1f} ms   ratio {t_loop / t_batch:6.1f}x")
    print(
        f"  (c) NumPy all lanes      {t_np * 1e3:9.1f} ms   ratio {t_np / t_batch:6.1f}x"
        f"   (relative difference {err:.1e})"
    )
    if args.executor:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
            obsrs.empirical_observability_gramian(cl, x0[:4], T, dt, eps=eps, executor=ex)
            t_ex, We = best_of(
                lambda: obsrs.empirical_observability_gramian(cl, x0, T, dt, eps=eps, executor=ex),
                args.repeats,
            )
        assert np.array_equal(np.asarray(We), np.asarray(Wb)), "executor result differs"
        print(f"  (d) 2-process executor   {t_ex * 1e3:9.1f} ms   bitwise equal to (a)")
    print(f"load (uptime): {os.getloadavg()}")


if __name__ == "__main__":
    main()
