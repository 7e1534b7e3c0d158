"""The world-frame optic-flow robot as a native Rust model (``obscore::models::robot``).

States (x, y, θ) (+ the sensor angle ε with a rotating mount), inputs (u1, u2) (+ u3 = ε̇),
outputs Ω_i = u1 sin ε_i / d_i with d_i ray-cast against the world's walls in Rust, per sensor
and per lane: the integrators, Gramians and filters (:func:`obsrs.estimation.ukf`) run it like
any System, over many robots or sigma points at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from obsrs import _obscore
from obsrs.models import NativeModel, read_only
from obsrs.robot.world import World

__all__ = ["OpticFlowRobot"]


class OpticFlowRobot(NativeModel):
    """The unicycle among walls measuring optic flow (the world-frame model of Chapter 7).

    ẋ = u1 cos θ, ẏ = u1 sin θ, θ̇ = u2 (and ε̇ = u3 when ``rotating``); y_i = u1 sin ε_i / d_i,
    d_i the distance along θ + ε_i to the nearest wall (Ω_i = 0 when the ray hits none).

    Parameters
    ----------
    world : World
        The walls.
    sensor_angles : float or sequence of float
        Fixed sensors: their angles from the heading (sin ε ≠ 0). Rotating: the offsets of the
        sensors on the rotating mount (default one sensor at offset 0), whose angle is the
        fourth state.
    rotating : bool, optional
        The rotating-sensor model (states x, y, θ, ε; inputs u1, u2, u3).

    Attributes
    ----------
    world : World
    sensor_angles : ndarray
    rotating : bool
    state_labels, output_labels : tuple of str

    Raises
    ------
    ValueError
        No sensor, a fixed sensor with sin ε = 0 (Ω ≡ 0 there), or bad walls.

    Examples
    --------
    >>> import numpy as np, pickle
    >>> from obsrs.robot import OpticFlowRobot, World
    >>> m = OpticFlowRobot(World.room(4.0, 4.0), [np.pi / 2, -np.pi / 2])
    >>> m.n_states, m.n_inputs, m.n_outputs
    (3, 2, 2)
    >>> sim = m.simulate([1.0, 1.0, 0.0], 1.0, 0.5, u=[0.3, 0.0])
    >>> np.round(sim.y[0], 4)  # 0.3/3 (left wall at 3), -0.3/1 (right wall at 1)
    array([ 0.1, -0.3])
    >>> pickle.loads(pickle.dumps(m)) == m
    True
    """

    def __init__(
        self, world: World, sensor_angles: float | Sequence[float] = 0.0, *, rotating: bool = False
    ):
        if not isinstance(world, World):
            raise TypeError(f"world must be an obsrs.robot.World, got {type(world).__name__}")
        eps = np.atleast_1d(np.asarray(sensor_angles, dtype=float))
        if eps.ndim != 1:
            raise ValueError(f"sensor_angles must be 1-D, got shape {eps.shape}")
        object.__setattr__(self, "world", world)
        object.__setattr__(self, "sensor_angles", read_only(eps))
        object.__setattr__(self, "rotating", bool(rotating))
        object.__setattr__(self, "name", "optic_flow_robot")
        labels = ("x", "y", "theta", "eps") if rotating else ("x", "y", "theta")
        object.__setattr__(self, "state_labels", labels)
        object.__setattr__(self, "output_labels", tuple(f"Omega{i + 1}" for i in range(eps.size)))
        self._freeze()

    def _data(self) -> dict[str, Any]:
        return {"world": self.world, "sensor_angles": self.sensor_angles, "rotating": self.rotating}

    def _build(self) -> _obscore.Dynamics:
        return _obscore.Dynamics.optic_flow_robot(
            self.world.walls, np.ascontiguousarray(self.sensor_angles), self.rotating
        )

    def __repr__(self) -> str:
        kind = "rotating" if self.rotating else "fixed"
        return (
            f"OpticFlowRobot({self.world.name}, {kind} sensors at "
            f"{np.round(self.sensor_angles, 4).tolist()})"
        )
