"""Rank checks of Theorems 13 and 14 (Chapter 7) on the local and the world-frame models.

- :func:`theorem13`: the rank of the observability codistribution of (7.3) at a point for
  the input cases of the theorem (u1 ≠ 0 with and without turning, u1 = 0);
- :func:`theorem14_local`: the rank of (7.16) on the rotating-sensor model (7.14) for the
  input cases of Section 7.2.2, and of the discrete matrix (7.13) of Definition 2 on the
  literal model with Euler steps, ω_s = 0 against ω_s ≠ 0;
- :func:`theorem14_world`: Definition 2 on the world-frame model: the rank of the stacked
  output sensitivities ∂z(t_k)/∂(x, y, θ)(t_0) of a robot in a room, with the sensor rotating
  or not.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from obsrs import lie
from obsrs.robot.local import local_model
from obsrs.robot.model import OpticFlowRobot
from obsrs.robot.world import World

__all__ = ["RankCheck", "theorem13", "theorem14_local", "theorem14_world"]

#: Relative singular-value tolerance of the numerical ranks (σ_i > tol · σ_max).
RANK_TOL = 1e-8


@dataclass(frozen=True)
class RankCheck:
    """Ranks of an observability matrix for several cases, against the state dimension.

    Attributes
    ----------
    n : int
        The number of states whose observability is checked.
    ranks : dict
        Case name → rank.
    singular_values : dict
        Case name → singular values (numeric checks; empty for the symbolic ones).
    choices : dict
        The points, inputs, steps and tolerances used.

    Examples
    --------
    >>> from obsrs.robot.theorems import theorem13
    >>> r = theorem13([0.4, -0.7])
    >>> r.n, r.ranks["u1 != 0, u2 = 0"], r.ranks["u1 = 0"]
    (3, 3, 0)
    """

    n: int
    ranks: dict[str, int]
    singular_values: dict[str, np.ndarray] = field(default_factory=dict)
    choices: dict[str, Any] = field(default_factory=dict)

    def full(self, case: str) -> bool:
        """Whether the rank of ``case`` is n."""
        return self.ranks[case] == self.n


def theorem13(
    sensor_angles: float | Sequence[float], *, point: Sequence[float] | None = None
) -> RankCheck:
    """Check Theorem 13 (fixed sensors) on the local model (7.3) at a point.

    Parameters
    ----------
    sensor_angles : float or sequence of float
        The sensor angles (sin ε ≠ 0).
    point : sequence of float, optional
        (d1, θ, d2, ..., dm); default d1 = 1.3, θ = 0.2, d_i = 0.8 + 0.3(i − 2).

    Returns
    -------
    RankCheck
        Ranks for "u1 != 0, u2 = 0" (no bracket motion), "u1 != 0, u2 != 0" and "u1 = 0"
        (every output vanishes: rank 0, so the theorem's "or [f1, f2] ≠ 0" alternative is
        empty), and "generic" (generic point and inputs).

    Examples
    --------
    >>> from obsrs.robot.theorems import theorem13
    >>> theorem13(0.4).ranks
    {'u1 != 0, u2 = 0': 2, 'u1 != 0, u2 != 0': 2, 'u1 = 0': 0, 'generic': 2}
    """
    S = local_model(sensor_angles)
    m = S.n_outputs
    x = list(point) if point is not None else [1.3, 0.2] + [0.8 + 0.3 * i for i in range(m - 1)]
    cases = {"u1 != 0, u2 = 0": [1.0, 0.0], "u1 != 0, u2 != 0": [1.0, 0.5], "u1 = 0": [0.0, 0.5]}
    ranks = {k: int(lie.rank_at(S, x, u).rank) for k, u in cases.items()}
    ranks["generic"] = int(lie.generic_rank(S, seed=6).rank)
    return RankCheck(S.n_states, ranks, choices={"point": x, "inputs": cases})


def theorem14_local(
    *,
    point: Sequence[float] = (0.3, 1.0, 0.2),
    dt: float = 0.1,
    steps: int = 2,
    u1: float = 1.0,
    omega_s: float = 0.5,
) -> RankCheck:
    """Check the rotating-sensor analysis (7.14)–(7.16) and Definition 2 on the local model.

    Parameters
    ----------
    point : sequence of float, optional
        (ε, d, θ) at which the ranks are taken.
    dt : float, optional
        The Euler step of the discrete model of Definition 2.
    steps : int, optional
        τ2 (τ1 = 1): the rows of (7.13) are the output sensitivities after 1 and τ2 steps.
    u1 : float, optional
        The speed.
    omega_s : float, optional
        The rotation rate of the rotating case.

    Returns
    -------
    RankCheck
        n = 3 for the continuous cases "u1 only", "u1, u2", "u1, u3", "u1, u2, u3",
        "u1 = 0"; the discrete (7.13) cases "(7.13) omega_s = 0" and "(7.13) omega_s != 0"
        are about (d, θ) (n = 2 there: ε is known), reported with their singular values.

    Examples
    --------
    >>> from obsrs.robot.theorems import theorem14_local
    >>> r = theorem14_local()
    >>> r.ranks["u1 only"], r.ranks["u1, u3"], r.ranks["(7.13) omega_s = 0"]
    (2, 3, 2)
    """
    S = local_model(point[0], rotating=True)
    cases = {
        "u1 only": [u1, 0.0, 0.0],
        "u1, u2": [u1, 0.4, 0.0],
        "u1, u3": [u1, 0.0, omega_s],
        "u1, u2, u3": [u1, 0.4, omega_s],
        "u1 = 0": [0.0, 0.4, omega_s],
    }
    ranks = {k: int(lie.rank_at(S, list(point), u, order=4).rank) for k, u in cases.items()}
    sv: dict[str, np.ndarray] = {}
    # Definition 2 on the literal model, Euler steps: d_{k+1} = d_k + dt u1 g0(ε_k, θ_k),
    # θ_{k+1} = θ_k (u2 = 0), ε_k = ε0 + ω_s k dt; rows ∂z_{k+τ}/∂(d_k, θ_k), τ = 1, steps
    eps_s, d_s, th_s = sp.symbols("eps d th")
    for name, w in (("(7.13) omega_s = 0", 0.0), ("(7.13) omega_s != 0", omega_s)):
        d, th = d_s, th_s
        rows = []
        for k in range(1, int(steps) + 1):
            e_prev = eps_s + w * (k - 1) * dt
            d = d + dt * u1 * sp.cos(th) / sp.cos(th + e_prev)
            if k in (1, int(steps)):
                rows.append(u1 * sp.sin(eps_s + w * k * dt) / d)
        J = sp.Matrix(rows).jacobian([d_s, th_s])
        Jn = np.array(J.subs({eps_s: point[0], d_s: point[1], th_s: point[2]}).evalf(), dtype=float)
        s = np.linalg.svd(Jn, compute_uv=False)
        sv[name] = s
        ranks[name] = int(np.sum(s > RANK_TOL * s[0]))
    choices = {
        "point": tuple(point),
        "inputs": cases,
        "dt": dt,
        "steps": steps,
        "omega_s": omega_s,
        "lie_order": 4,
    }
    return RankCheck(3, ranks, sv, choices)


def theorem14_world(
    world: World,
    pose0: Sequence[float],
    *,
    omega_s: Sequence[float] = (0.0, 2.0),
    u1: float = 0.2,
    u2: float = 0.0,
    eps0: float = 0.6,
    t_final: float = 3.0,
    dt: float = 0.05,
) -> RankCheck:
    """Check Theorem 14 on the world-frame model: one sensor, rotating at ω_s or not.

    The rank of the stacked output sensitivities J_k = ∂z(t_k)/∂(x, y, θ)(0) over the samples
    of [0, t_final] (central differences on the native model, the sensor angle known), for each
    ω_s. While the ray stays on one wall, z depends on the state only through the distance to
    that wall and the heading (the position along the wall is invisible): rank 2 of 3. A
    rotating sensor sweeps across corners onto other walls (rank 3); with ω_s = 0 and u2 = 0
    the ray stays on one wall unless the robot's motion carries it past a corner.

    Parameters
    ----------
    world : World
        The room (Theorem 14: a square room).
    pose0 : sequence of float
        (x, y, θ) at t = 0.
    omega_s : sequence of float, optional
        The rotation rates compared.
    u1, u2 : float, optional
        The constant speed and turn rate.
    eps0 : float, optional
        The sensor angle at t = 0.
    t_final, dt : float, optional
        The window and the sampling interval.

    Returns
    -------
    RankCheck
        n = 3; cases ``"omega_s = <value>"`` with ranks and singular values of the stacked J.

    Examples
    --------
    >>> from obsrs.robot import World
    >>> from obsrs.robot.theorems import theorem14_world
    >>> r = theorem14_world(World.room(4.0, 4.0), [1.0, 1.2, 0.3])
    >>> r.ranks
    {'omega_s = 0': 2, 'omega_s = 2': 3}
    """
    from obsrs.estimation import fisher_information

    model = OpticFlowRobot(world, 0.0, rotating=True)
    ranks: dict[str, int] = {}
    sv: dict[str, np.ndarray] = {}
    x0 = [*pose0[:3], eps0]
    for w in omega_s:
        fi = fisher_information(model, x0, t_final, dt, R=1.0, u=[u1, u2, float(w)])
        J = fi.J[:, :, :3].reshape(-1, 3)
        s = np.linalg.svd(J, compute_uv=False)
        key = f"omega_s = {w:g}"
        sv[key] = s
        ranks[key] = int(np.sum(s > RANK_TOL * s[0]))
    choices = {
        "world": world.name,
        "pose0": tuple(pose0),
        "u1": u1,
        "u2": u2,
        "eps0": eps0,
        "t_final": t_final,
        "dt": dt,
        "rank_tol": RANK_TOL,
    }
    return RankCheck(3, ranks, sv, choices)
