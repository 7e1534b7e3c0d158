"""The local optic-flow model of Chapter 7: (7.3) with fixed sensors and (7.14) with a rotating one.

State (d1, θ, d2, ..., dm) for fixed sensors at angles ε_i: the distances d_i seen by the
sensors and the heading θ relative to the viewed surfaces' normal; inputs (u1, u2) = (speed,
turn rate); ḋ_i = u1 cos θ / cos(θ + ε_i) (7.2), θ̇ = u2; outputs Ω_i = u1 sin ε_i / d_i
(7.4). With a rotating sensor (7.14): state (ε, d, θ), inputs (u1, u2, u3), ε̇ = u3.

The model is the straight-wall rate with the turning term d tan(θ + ε)(θ̇ + ε̇) dropped (see
:mod:`obsrs.robot` and the Chapter 7 notes in the experiments); the Lie analysis of Theorems
13–14 runs on it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from obsrs.system import System

__all__ = ["local_model"]


def local_model(sensor_angles: float | Sequence[float], *, rotating: bool = False) -> System:
    """Return the local optic-flow System (7.3) for fixed sensors, or (7.14) for a rotating one.

    Parameters
    ----------
    sensor_angles : float or sequence of float
        The sensor angles ε_i from the heading (radians, left positive), one per sensor; they
        become the parameters ``e1, e2, ...`` with these values. With ``rotating`` there is one
        sensor and its angle is the state ε; the value given is not used by the System (it is
        the initial angle of a simulation) and must be a single number.
    rotating : bool, optional
        The rotating-sensor model (7.14): states (ε, d, θ), inputs (u1, u2, u3).

    Returns
    -------
    obsrs.System
        States ``d1 th d2 ... dm`` (fixed) or ``eps d th`` (rotating); inputs ``u1 u2`` (or
        ``u1 u2 u3``); outputs Ω_i = u1 sin ε_i / d_i.

    Raises
    ------
    ValueError
        No sensor, a non-finite angle, several angles with ``rotating``, or a fixed sensor with
        sin ε = 0 (ε = 0 or π), where Ω ≡ 0.

    Examples
    --------
    >>> from obsrs import lie
    >>> from obsrs.robot import local_model
    >>> S = local_model([0.4, -0.7])
    >>> [str(s) for s in S.states], S.h[1]
    (['d1', 'th', 'd2'], u1*sin(e2)/d2)
    >>> lie.rank_at(S, [1.3, 0.2, 0.8], [1.0, 0.0]).rank
    3
    >>> lie.rank_at(local_model(0.3, rotating=True), [0.3, 1.0, 0.2], [1.0, 0.0, 0.5]).rank
    3
    """
    eps = np.atleast_1d(np.asarray(sensor_angles, dtype=float))
    if eps.ndim != 1 or eps.size == 0:
        raise ValueError(f"sensor_angles must hold at least one angle, got {sensor_angles!r}")
    if not np.all(np.isfinite(eps)):
        raise ValueError(f"sensor_angles must be finite, got {sensor_angles!r}")
    if rotating:
        if eps.size != 1:
            raise ValueError(
                f"rotating: the model (7.14) has one sensor, got {eps.size} sensor_angles"
            )
        return System(
            "eps d th",
            ["u3", "u1*cos(th)/cos(th + eps)", "u2"],
            ["u1*sin(eps)/d"],
            inputs="u1 u2 u3",
        )
    bad = np.flatnonzero(np.abs(np.sin(eps)) < 1e-9)
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"sensor_angles[{i}] = {eps[i]} looks along the heading (sin ε = 0): its optic flow "
            "Ω = u1 sin ε / d is identically zero"
        )
    m = eps.size
    states = ["d1", "th"] + [f"d{i}" for i in range(2, m + 1)]
    f = ["u1*cos(th)/cos(th + e1)", "u2"] + [f"u1*cos(th)/cos(th + e{i})" for i in range(2, m + 1)]
    h = [f"u1*sin(e{i})/d{i}" for i in range(1, m + 1)]
    params = {f"e{i}": float(eps[i - 1]) for i in range(1, m + 1)}
    return System(states, f, h, inputs="u1 u2", params=params)
