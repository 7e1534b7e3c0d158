"""Chapter 7: the optic-flow robot — Theorems 13-14, Figs. 7.4-7.10 and the sensor placement.

Builds a room, simulates the conflict-resolution law (7.19) with fixed sensors, filters the
measurements with the UKF on the world-frame model, then runs the chapter's experiments and
prints their claims. Writes the figures into the output folder (default `out/`). Run:
python examples/ch7_optic_flow_robot.py [--out DIR] [--quick]
"""

from __future__ import annotations

import argparse

import numpy as np

from obsrs.estimation import ukf
from obsrs.experiments import ch7_robot as ch7
from obsrs.experiments import print_claims
from obsrs.robot import FixedSensorAvoidance, World, simulate_robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out", help="output folder for the figures")
    ap.add_argument("--quick", action="store_true", help="short horizons and few runs")
    args = ap.parse_args()
    # the library on its own: a room, the steering-away law (7.19), a UKF on the native model
    room = World.room(4.0, 4.0)
    law = FixedSensorAvoidance(k1=0.05, k2=5.0, k3=0.3, omega=1.0, forward=0.1)
    run = simulate_robot(
        room, [1.0, 1.0, 0.7], 60.0, 0.05, controller=law, sensor_angles=ch7.SENSORS, R=1e-2, seed=0
    )
    f = ukf(
        run.model,
        run.t,
        run.z,
        x0=run.x[0] + [0.2, -0.2, 0.1],
        P0=[0.04, 0.04, 0.01],
        R=1e-2,
        u=run.signal(),
        truth=run.x,
    )
    print(
        f"room run: collision {run.collision}, min clearance {run.min_clearance:.3f} m, "
        f"final error {np.round(f.error[-1], 4).tolist()} (3σ {np.round(3 * f.std[-1], 4)})"
    )
    small = {
        "figs-7-4-7-5": {"t_final": 30.0, "runs": 4},
        "figs-7-8-7-10": {"t_final": 40.0, "runs": 3},
        "figs-7-6-7-7": {"pairs": 3},
        "placement-7-3": {"poses": 12, "random_per_count": 2},
    }
    for name, fn in ch7.EXPERIMENTS.items():
        print(f"\n== {name}")
        print_claims(fn(args.out, **(small.get(name, {}) if args.quick else {})))
    print(f"figures written to {args.out}/")


if __name__ == "__main__":
    main()
