"""Closed-loop simulation of the optic-flow robot among walls, with collisions reported.

:func:`simulate_robot` steps the world-frame unicycle exactly (arcs for inputs held over each
interval), measures the optic flow of each sensor at every sample (ray casting in Rust, noise
of covariance R), feeds the measurements to the controller and stops at the first wall
contact, which it reports (:class:`Collision`): a path never passes through a wall silently.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from obsrs.inputs import Signal
from obsrs.robot.model import OpticFlowRobot
from obsrs.robot.world import World

__all__ = ["ROBOT_RADIUS", "Collision", "RobotRun", "simulate_robot"]

#: Default robot radius: contact when the robot's centre comes this close to a wall.
ROBOT_RADIUS = 0.05


@dataclass(frozen=True)
class Collision:
    """A wall contact: when, which wall, where.

    Attributes
    ----------
    time : float
        The sample time at which the contact was detected (the end of the step).
    wall : int
        The wall's index in ``World.walls``.
    position : tuple of float
        The robot's (x, y) at that time (clipped to the crossing point when the step crossed
        the wall).

    Examples
    --------
    >>> from obsrs.robot import Collision
    >>> Collision(1.5, 2, (0.0, 1.0)).wall
    2
    """

    time: float
    wall: int
    position: tuple[float, float]


@dataclass(frozen=True, eq=False)
class RobotRun:
    """A simulated run of :func:`simulate_robot`.

    Attributes
    ----------
    t : ndarray, shape (N,)
        The sample times (with a collision, up to the last sample before it).
    x : ndarray, shape (N, n)
        The true states (x, y, θ) (+ ε for a rotating sensor).
    u : ndarray, shape (N, m)
        The inputs, held over [t_k, t_k+1).
    z : ndarray, shape (N, S)
        The measured optic flow Ω + noise at each sample (with u_k).
    omega : ndarray, shape (N, S)
        The noise-free optic flow.
    distances : ndarray, shape (N, S)
        The ray-cast distances (∞ where a ray hits no wall).
    walls_hit : ndarray, shape (N, S)
        The wall each ray hits (−1 for none).
    eps : ndarray, shape (N, S)
        The sensor angles from the heading at each sample.
    collision : Collision or None
        The first wall contact (the run stops there).
    model : OpticFlowRobot
        The native model (for the filters: ``ukf(run.model, run.t, run.z, u=run.signal(), ...)``).
    R : ndarray, shape (S, S)
        The measurement noise covariance.
    choices : dict
        dt, radius, seed, the controller.

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.robot import OpenLoop, World, simulate_robot
    >>> run = simulate_robot(World.room(4, 4), [1.0, 2.0, 0.0], 20.0, 0.1,
    ...                      controller=OpenLoop(0.3, 0.0, 0.0, 0.0, 1.0),
    ...                      sensor_angles=[np.pi / 4, -np.pi / 4])
    >>> run.collision.wall, round(run.collision.time, 1)  # the right wall x = 4
    (1, 9.9)
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    z: np.ndarray
    omega: np.ndarray
    distances: np.ndarray
    walls_hit: np.ndarray
    eps: np.ndarray
    collision: Collision | None
    model: OpticFlowRobot
    R: np.ndarray
    choices: dict[str, Any] = field(default_factory=dict)

    @property
    def world(self) -> World:
        """The world the robot ran in."""
        return self.model.world

    def signal(self) -> Signal:
        """Return the inputs as a zero-order-hold :class:`obsrs.Signal` (what the filter uses)."""
        return Signal(self.t, self.u, hold="zoh")

    @property
    def min_clearance(self) -> float:
        """The smallest distance from the robot's centre to a wall over the run."""
        return float(self.world.clearance(self.x[:, :2])[0].min())


def _arc(x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """Return the exact unicycle step for inputs held over dt."""
    px, py, th = x[:3]
    v, w = u[0], u[1]
    out = x.copy()
    if abs(w) > 1e-12:
        out[0] = px + v / w * (np.sin(th + w * dt) - np.sin(th))
        out[1] = py - v / w * (np.cos(th + w * dt) - np.cos(th))
    else:
        out[0] = px + v * dt * np.cos(th)
        out[1] = py + v * dt * np.sin(th)
    out[2] = th + w * dt
    if x.size == 4:
        out[3] = x[3] + u[2] * dt
    return out


def simulate_robot(
    world: World,
    pose0: Any,
    t_final: float,
    dt: float,
    *,
    controller: Callable[[float, np.ndarray, np.ndarray], Any],
    sensor_angles: float | Sequence[float],
    rotating: bool = False,
    R: Any = 0.0,
    seed: int | None = None,
    radius: float = ROBOT_RADIUS,
) -> RobotRun:
    """Simulate the optic-flow robot under ``controller`` on the grid 0, dt, ..., t_final.

    At each sample t_k the controller is called with the measurements of the samples before
    t_k (so a feedback law is causal), the input u_k is held over [t_k, t_k+1) and the
    unicycle is stepped exactly; the measurement at t_k is Ω(x_k, u_k) + v_k. The run stops at
    the first contact: the robot's centre within ``radius`` of a wall, or a step crossing one.

    Parameters
    ----------
    world : World
        The walls.
    pose0 : array_like, shape (3,) or (4,)
        (x, y, θ) (and the sensor angle ε with ``rotating``).
    t_final, dt : float
        The horizon and the sampling interval.
    controller : callable
        ``controller(t, z, eps) -> u`` (see :mod:`obsrs.robot.conflict`).
    sensor_angles : float or sequence of float
        As for :class:`OpticFlowRobot`.
    rotating : bool, optional
        A rotating sensor (ε̇ = u3).
    R : float or array_like, optional
        The measurement noise covariance (scalar: R·I); 0 for exact measurements.
    seed : int, optional
        The noise seed.
    radius : float, optional
        The robot's radius for contact (default :data:`ROBOT_RADIUS`).

    Returns
    -------
    RobotRun

    Raises
    ------
    ValueError
        A robot that starts inside a wall (closer than ``radius``), a fixed sensor at sin ε = 0,
        a bad pose, horizon or step.

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.robot import FixedSensorAvoidance, World, simulate_robot
    >>> law = FixedSensorAvoidance(k1=0.0, k2=2.0, k3=0.0, omega=1.0, forward=0.3)
    >>> run = simulate_robot(World.room(4, 4), [0.5, 1.0, 0.3], 30.0, 0.05, controller=law,
    ...                      sensor_angles=[np.pi / 4, -np.pi / 4, 3 * np.pi / 4, -3 * np.pi / 4])
    >>> run.collision is None, run.min_clearance > 0.05
    (True, True)
    """
    model = OpticFlowRobot(world, sensor_angles, rotating=rotating)
    n, m, S = model.n_states, model.n_inputs, model.n_outputs
    x0 = np.asarray(pose0, dtype=float)
    if x0.shape != (n,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"pose0 must be {n} finite numbers {model.state_labels}, got {pose0!r}")
    T, h = float(t_final), float(dt)
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"dt must be positive, got {dt!r}")
    if not (np.isfinite(T) and T >= 0):
        raise ValueError(f"t_final must be non-negative, got {t_final!r}")
    rad = float(radius)
    if not rad >= 0:
        raise ValueError(f"radius must be non-negative, got {radius!r}")
    gap, wall = world.clearance(x0[:2])
    if gap <= rad:
        raise ValueError(
            f"pose0 starts inside wall {wall} (clearance {gap:.4g} <= radius {rad:g}): "
            f"{tuple(world.walls[wall])}"
        )
    Rm = np.asarray(R, dtype=float)
    Rm = Rm * np.eye(S) if Rm.ndim == 0 else (np.diag(Rm) if Rm.ndim == 1 else Rm)
    if Rm.shape != (S, S):
        raise ValueError(f"R has shape {np.shape(R)}, expected a scalar, ({S},) or ({S}, {S})")
    L = np.linalg.cholesky(Rm) if np.any(Rm) else np.zeros((S, S))
    rng = np.random.default_rng(seed)
    t = np.arange(int(np.floor(T / h + 1e-9)) + 1) * h
    N = t.size
    X, U = np.empty((N, n)), np.empty((N, m))
    Z, OM, D = np.empty((N, S)), np.empty((N, S)), np.empty((N, S))
    K, E = np.empty((N, S), dtype=np.int64), np.empty((N, S))
    offsets = model.sensor_angles
    x = x0.copy()
    collision = None
    last = N
    for k in range(N):
        uk = np.asarray(controller(t[k], Z[:k], E[:k]), dtype=float).reshape(-1)
        if uk.shape != (m,) or not np.all(np.isfinite(uk)):
            raise ValueError(
                f"controller returned {uk!r} at t = {t[k]}, expected {m} finite inputs"
            )
        eps = offsets + (x[3] if rotating else 0.0)
        d, kk = world.hits(x[:3], eps)
        with np.errstate(divide="ignore"):
            om = np.where(np.isfinite(d), uk[0] * np.sin(eps) / d, 0.0)
        X[k], U[k], D[k], K[k], E[k], OM[k] = x, uk, d, kk, eps, om
        Z[k] = om + L @ rng.standard_normal(S)
        if k + 1 == N:
            break
        nxt = _arc(x, uk, h)
        crossed = world.crossing(x[:2], nxt[:2])
        gap, wall = world.clearance(nxt[:2])
        if crossed is not None or gap <= rad:
            w = crossed if crossed is not None else wall
            pos = nxt[:2]
            if crossed is not None:  # where the step meets the wall
                step = nxt[:2] - x[:2]
                dd = world.distances(np.r_[x[:2], np.arctan2(step[1], step[0])], [0.0])[0]
                pos = x[:2] + step / np.hypot(*step) * dd
            collision = Collision(float(t[k + 1]), int(w), (float(pos[0]), float(pos[1])))
            last = k + 1
            break
        x = nxt
    sl = slice(0, last)
    return RobotRun(
        t=t[sl],
        x=X[sl],
        u=U[sl],
        z=Z[sl],
        omega=OM[sl],
        distances=D[sl],
        walls_hit=K[sl],
        eps=E[sl],
        collision=collision,
        model=model,
        R=Rm,
        choices={"dt": h, "radius": rad, "seed": seed, "controller": controller},
    )
