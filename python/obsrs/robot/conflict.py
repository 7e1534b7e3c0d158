"""Controllers of Chapter 7: the conflict-resolution laws (7.19), (7.20) and open-loop inputs.

A controller is called as ``controller(t, z, eps)`` by :func:`obsrs.robot.simulate_robot`:
``z`` (K, S) holds the optic-flow measurements of the samples before t (oldest first) and
``eps`` (K, S) the sensor angles at those samples; it returns the input (u1, u2) (or
(u1, u2, u3) for a rotating sensor).

**The sign of (7.19).** The printed law is u2 = k2(Σ Ω_Ri cos(ε_Ri/2) − Σ Ω_Li cos(ε_Li/2))
+ k3 sin ωt. With signed sensor angles (left ε > 0, right ε < 0) and Ω_i = u1 sin ε_i / d_i
(7.4), Ω_R < 0 for u1 > 0, so the k2 term is negative for an obstacle on either side: the
robot always turns right. The described behaviour (obstacle left ⇒ turn right, obstacle right
⇒ turn left) holds when Ω_R and ε_R are read as magnitudes; for u1 > 0 that reading is exactly
u2 = −k2 Σ_i Ω_i cos(ε_i/2) + k3 sin ωt with signed angles (|Ω_R| = −Ω_R and cos is even),
the form :class:`FixedSensorAvoidance` implements and the same form as (7.20). For u1 < 0 all
Ω_i change sign, so the robot turns the other way and still steers away in the direction it
moves.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "FixedSensorAvoidance",
    "OpenLoop",
    "RotatingSensorAvoidance",
    "avoidance_turn",
    "wrap_angle",
]


def wrap_angle(a: Any) -> Any:
    """Wrap angles into (−π, π].

    Parameters
    ----------
    a : float or array_like
        Angles in radians.

    Returns
    -------
    float or ndarray
        The same angles modulo 2π, in (−π, π].

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.robot import wrap_angle
    >>> wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi / 2, 7.0]))
    array([ 3.14159265,  3.14159265, -1.57079633,  0.71681469])
    """
    w = np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)
    return float(w) if np.ndim(w) == 0 else w


def avoidance_turn(z: Any, eps: Any, k2: float) -> float:
    """Return the steering term −k2 Σ_i Ω_i cos(ε_i/2) of (7.19)–(7.20), ε wrapped first.

    Parameters
    ----------
    z : array_like
        Optic-flow measurements (any shape).
    eps : array_like
        The sensor angles of those measurements (the same shape); wrapped into (−π, π]
        before the weight cos(ε/2) (otherwise the weight turns negative after half a turn
        of a rotating sensor).
    k2 : float
        The gain (positive).

    Returns
    -------
    float
        Negative (turn right) for an obstacle seen on the left while moving forward.

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.robot import avoidance_turn
    >>> avoidance_turn([0.5], [np.pi / 2], 1.0) < 0 < avoidance_turn([-0.5], [-np.pi / 2], 1.0)
    True
    """
    zz, ee = np.asarray(z, dtype=float), wrap_angle(np.asarray(eps, dtype=float))
    return float(-k2 * np.sum(zz * np.cos(np.asarray(ee) / 2.0)))


@dataclass(frozen=True)
class FixedSensorAvoidance:
    """The conflict-resolution law (7.19) for fixed sensors, in the form that steers away.

    u1 = forward + k1 cos ωt, u2 = −k2 Σ_i Ω_i cos(ε_i/2) + k3 sin ωt, with Ω_i the latest
    measurements (see the module documentation for the equivalence with the printed signs).

    Parameters
    ----------
    k1, k2, k3 : float
        The gains of (7.19) (positive).
    omega : float
        The frequency ω.
    forward : float, optional
        A constant forward speed added to u1 (the printed law has none: u1 then has zero mean
        and the robot moves only by the bracket motion).

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.robot import FixedSensorAvoidance
    >>> law = FixedSensorAvoidance(k1=0.1, k2=2.0, k3=0.0, omega=1.0, forward=0.2)
    >>> eps = np.array([[np.pi / 4, -np.pi / 4]])
    >>> left = law(0.0, np.array([[0.4, -0.1]]), eps)  # nearer on the left
    >>> right = law(0.0, np.array([[0.1, -0.4]]), eps)
    >>> bool(left[1] < 0 < right[1]), float(left[0])
    (True, 0.30000000000000004)
    """

    k1: float
    k2: float
    k3: float
    omega: float
    forward: float = 0.0

    def __call__(self, t: float, z: np.ndarray, eps: np.ndarray) -> np.ndarray:
        """Return (u1, u2) at t from the latest measurement row of ``z``."""
        turn = avoidance_turn(z[-1], eps[-1], self.k2) if len(z) else 0.0
        w = self.omega * t
        return np.array([self.forward + self.k1 * np.cos(w), turn + self.k3 * np.sin(w)])


@dataclass(frozen=True)
class RotatingSensorAvoidance:
    """The conflict-resolution law (7.20) for a rotating sensor.

    u1 = U0, u2 = −k2 Σ_{last N samples} Ω cos(ε/2) (ε wrapped into (−π, π]), u3 = ω_s
    (the text's "u3(3)" read as u3).

    Parameters
    ----------
    U0 : float
        The forward speed.
    k2 : float
        The steering gain.
    omega_s : float
        The sensor's rotation rate.
    N : int, optional
        The number of past samples summed (T = N·Δt; the text suggests 4–5).

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.robot import RotatingSensorAvoidance
    >>> law = RotatingSensorAvoidance(U0=0.2, k2=1.0, omega_s=2.0, N=2)
    >>> law(0.3, np.array([[9.0], [0.5], [0.2]]), np.array([[0.0], [1.0], [7.0]])).round(4)
    array([ 0.2   , -0.6261,  2.    ])
    """

    U0: float
    k2: float
    omega_s: float
    N: int = 5

    def __call__(self, t: float, z: np.ndarray, eps: np.ndarray) -> np.ndarray:
        """Return (u1, u2, u3) at t from the last N measurement rows."""
        n = int(self.N)
        turn = avoidance_turn(z[-n:], eps[-n:], self.k2) if len(z) else 0.0
        return np.array([self.U0, turn, self.omega_s])


@dataclass(frozen=True)
class OpenLoop:
    """An open-loop input u(t), ignoring the measurements: u1 = a1 + b1 cos ωt, u2 = a2 + b2 sin ωt.

    (7.17) is ``OpenLoop(0, 0.05, 0, 0.01, ω)``, (7.18) ``OpenLoop(0, 0.1, 0, π/8, ω)``; a
    rotating sensor gets u3 = ``omega_s``.

    Parameters
    ----------
    a1, b1, a2, b2 : float
        Offsets and amplitudes.
    omega : float
        The frequency.
    omega_s : float or None, optional
        The sensor rotation rate u3 (None: fixed sensors, two inputs).

    Examples
    --------
    >>> from obsrs.robot import OpenLoop
    >>> OpenLoop(0.1, 0.05, 0.0, 0.01, 1.0)(0.0, None, None)
    array([0.15, 0.  ])
    """

    a1: float
    b1: float
    a2: float
    b2: float
    omega: float
    omega_s: float | None = None

    def at(self, t: Any) -> np.ndarray:
        """Return the input at the times ``t`` ((N, m) for N times)."""
        tt = np.asarray(t, dtype=float)
        w = self.omega * tt
        cols = [self.a1 + self.b1 * np.cos(w), self.a2 + self.b2 * np.sin(w)]
        if self.omega_s is not None:
            cols.append(np.full_like(w, self.omega_s))
        return np.stack(cols, axis=-1)

    def __call__(self, t: float, z: Any, eps: Any) -> np.ndarray:
        """Return the input at t."""
        return self.at(t)
