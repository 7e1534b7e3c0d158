"""The optic-flow robot of Chapter 7: local models, walls, ray casting, control and simulation.

- :mod:`obsrs.robot.local`: :func:`local_model`, the System (7.3) (fixed sensors) or (7.14)
  (a rotating sensor) the Lie analysis of Theorems 13–14 runs on;
- :mod:`obsrs.robot.world`: :class:`World` (walls as segments; ``room``, ``corridor``,
  ``tunnel``), ray-cast :meth:`World.distances` and :meth:`World.optic_flow` (Rust), and
  :func:`ray_cast_numpy`, the NumPy reference;
- :mod:`obsrs.robot.model`: :class:`OpticFlowRobot`, the world-frame unicycle with optic-flow
  outputs as a native model (the filters of :mod:`obsrs.estimation` run it);
- :mod:`obsrs.robot.conflict`: the conflict-resolution laws (7.19) (in the form that steers
  away) and (7.20), open-loop inputs (7.17)–(7.18), :func:`wrap_angle`;
- :mod:`obsrs.robot.simulate`: :func:`simulate_robot`, closed loop with collisions reported;
- :mod:`obsrs.robot.drawing`: :func:`~obsrs.robot.drawing.draw_world` for the figures;
- :mod:`obsrs.robot.reference`: :func:`~obsrs.robot.reference.ukf_numpy`, the filter loop in
  NumPy (the tests' reference and the benchmark's baseline);
- :mod:`obsrs.robot.theorems`: the rank checks of Theorems 13 and 14 (imported on use).

The local model drops the turning term d tan(θ + ε)(θ̇ + ε̇) of the exact straight-wall rate
ḋ = Ḋ/cos(θ + ε) + d tan(θ + ε)(θ̇ + ε̇), and its θ is the heading relative to the viewed
wall's normal; rooms and corridors need the world-frame model.

Examples
--------
>>> import numpy as np
>>> from obsrs.robot import World
>>> World.tunnel(2.0).optic_flow([0.0, 0.5, 0.0], 0.1, [np.pi / 2, -np.pi / 2]).round(4)
array([ 0.0667, -0.2   ])
"""

from obsrs.robot.conflict import (
    FixedSensorAvoidance,
    OpenLoop,
    RotatingSensorAvoidance,
    avoidance_turn,
    wrap_angle,
)
from obsrs.robot.local import local_model
from obsrs.robot.model import OpticFlowRobot
from obsrs.robot.simulate import ROBOT_RADIUS, Collision, RobotRun, simulate_robot
from obsrs.robot.world import World, ray_cast_numpy

__all__ = [
    "ROBOT_RADIUS",
    "Collision",
    "FixedSensorAvoidance",
    "OpenLoop",
    "OpticFlowRobot",
    "RobotRun",
    "RotatingSensorAvoidance",
    "World",
    "avoidance_turn",
    "local_model",
    "ray_cast_numpy",
    "simulate_robot",
    "wrap_angle",
]
