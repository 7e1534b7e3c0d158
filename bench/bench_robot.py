"""Monte Carlo UKF of the tunnel experiment (Figs. 7.4–7.5): Rust against NumPy, in one run.

The setting of ``obsrs.experiments.ch7_robot.tunnel``: tunnel of width 2, sensors ±π/4, ±3π/4,
u1 = 0.1 + 0.05 cos t, u2 = 0.01 sin t, 100 s, one measurement every 0.1 s (1001), R = 10⁻²,
x̂0 ~ N(x0, diag(0.25, 0.04, 0.01)) truncated at 3σ, α = 10⁻³, β = 2, κ = 0, RK4 with 2
substeps, no process noise; every run has its own x̂0 and measurement noise.

- obsrs: ``obsrs.estimation.ukf`` on the native ``OpticFlowRobot`` (ray casting per sensor per
  sigma point in Rust), all runs in one call.
- NumPy, vectorised: ``obsrs.robot.reference.ukf_numpy``, the same filter loop over NumPy arrays
  with ``ray_cast_numpy``, all runs at once (each step one set of array operations).
- NumPy, per run: the same function called once per run (the loop as written for one robot);
  measured on ``--loop-runs`` runs and scaled linearly to all of them (the line says so).

Agreement: the estimates are compared (the same arithmetic up to rounding, amplified by the
1/α² weights of α = 10⁻³).

Usage: python bench/bench_robot.py [--runs 1000] [--loop-runs 20] [--repeats 2]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from obsrs.estimation import ukf
from obsrs.experiments.ch7_robot import SENSORS, initial_errors
from obsrs.robot import OpenLoop, World, simulate_robot
from obsrs.robot.reference import ukf_numpy

P0 = np.diag([0.25, 0.04, 0.01])


def setting(runs: int, seed: int = 1):
    world = World.tunnel(2.0)
    law = OpenLoop(0.1, 0.05, 0.0, 0.01, 1.0)
    run = simulate_robot(world, [0.0, 0.8, 0.01], 100.0, 0.1, controller=law, sensor_angles=SENSORS)
    rng = np.random.default_rng(seed)
    x0 = run.x[0] + initial_errors(rng, P0, runs)
    Z = run.omega[None] + 0.1 * rng.standard_normal((runs, *run.omega.shape))
    return world, run, x0, Z


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--loop-runs", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    runs = args.runs
    world, run, x0, Z = setting(runs)
    Rm = 1e-2 * np.eye(len(SENSORS))
    print(f"UKF of the tunnel: {runs} runs × {run.t.size} measurements, n = 3, 4 sensors")
    print(f"load before: {os.getloadavg()}, cpus: {os.cpu_count()}")
    t_rs, c_rs = np.inf, np.inf
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        f = ukf(run.model, run.t, Z, x0=x0, P0=P0, R=1e-2, u=run.signal(), substeps=2)
        t_rs = min(t_rs, time.perf_counter() - t0)
        c_rs = min(c_rs, time.process_time() - c0)
    t0, c0 = time.perf_counter(), time.process_time()
    g = ukf_numpy(world, SENSORS, run.t, Z, run.u, x0=x0, P0=P0, R=Rm, substeps=2)
    t_vec, c_vec = time.perf_counter() - t0, time.process_time() - c0
    k = min(args.loop_runs, runs)
    t0, c0 = time.perf_counter(), time.process_time()
    loop = [
        ukf_numpy(
            world, SENSORS, run.t, Z[b : b + 1], run.u, x0=x0[b : b + 1], P0=P0, R=Rm, substeps=2
        )["x"][0]
        for b in range(k)
    ]
    t_loop = (time.perf_counter() - t0) * runs / k
    c_loop = (time.process_time() - c0) * runs / k
    d_vec = np.abs(f.x - g["x"])
    d_loop = float(np.max(np.abs(f.x[:k] - np.array(loop))))
    print("                     wall [s]  ratio   CPU [s]  ratio  (CPU: all threads; steadier")
    print("                                                          on a loaded machine)")
    print(f"obsrs (Rust)        {t_rs:9.3f}         {c_rs:8.3f}         (best of {args.repeats})")
    print(
        f"NumPy, vectorised   {t_vec:9.3f} {t_vec / t_rs:6.1f}×  {c_vec:8.3f} {c_vec / c_rs:6.1f}×"
    )
    scaled = "" if k == runs else f"  (measured on {k} runs, scaled to {runs})"
    print(
        f"NumPy, per run      {t_loop:9.3f} {t_loop / t_rs:6.1f}×  {c_loop:8.3f} "
        f"{c_loop / c_rs:6.1f}×{scaled}"
    )
    print("target ≥ 20× against the NumPy filter loop")
    print(
        f"max |x_rust − x_numpy|: median over runs {np.median(d_vec.max(axis=(1, 2))):.1e}, "
        f"max {d_vec.max():.1e} (vectorised); {d_loop:.1e} (per run, {k} runs)"
    )
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
