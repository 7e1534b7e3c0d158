"""NumPy references of the robot's numerics: the unscented filter with NumPy ray casting.

:func:`ukf_numpy` is the filter loop of :func:`obsrs.estimation.ukf` (scaled unscented
transform, additive noise, RK4 between measurements, inputs held over each interval) written
over NumPy arrays with :func:`obsrs.robot.ray_cast_numpy` for the measurements: the independent
reference of the tests and the baseline of ``bench/bench_robot.py``. Fixed sensors only.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from obsrs.robot.world import World, ray_cast_numpy

__all__ = ["ukf_numpy"]


def _f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    out = np.empty_like(x)
    out[:, 0] = u[:, 0] * np.cos(x[:, 2])
    out[:, 1] = u[:, 0] * np.sin(x[:, 2])
    out[:, 2] = u[:, 1]
    return out


def _h(walls: np.ndarray, eps: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    d = ray_cast_numpy(walls, x[:, :2], x[:, 2:3] + eps)
    with np.errstate(divide="ignore"):
        return np.where(np.isfinite(d), u[:, :1] * np.sin(eps) / d, 0.0)


def ukf_numpy(
    world: World,
    sensor_angles: Any,
    t: Any,
    z: Any,
    u: Any,
    *,
    x0: Any,
    P0: Any,
    R: Any,
    Q: Any = None,
    alpha: float = 1e-3,
    beta: float = 2.0,
    kappa: float = 0.0,
    substeps: int = 1,
) -> dict[str, np.ndarray]:
    """Run B unscented Kalman filters of the fixed-sensor robot, in NumPy.

    Parameters
    ----------
    world : World
        The walls.
    sensor_angles : array_like, shape (S,)
        The fixed sensor angles.
    t : array_like, shape (N,)
        The measurement times.
    z : array_like, shape (B, N, S)
        The measurements.
    u : array_like, shape (N, 2)
        The inputs, held over [t_k, t_k+1).
    x0 : array_like, shape (B, 3)
        The estimates at t[0].
    P0 : array_like, shape (3, 3)
        Their covariance.
    R : array_like, shape (S, S)
        The measurement noise covariance.
    Q : array_like, shape (3, 3), optional
        The process noise per interval.
    alpha, beta, kappa : float, optional
        The scaled unscented transform (the defaults of :func:`obsrs.estimation.ukf`).
    substeps : int, optional
        RK4 steps per interval.

    Returns
    -------
    dict
        ``x`` (B, N, 3) and ``P`` (B, N, 3, 3) after each update.

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.robot import World
    >>> from obsrs.robot.reference import ukf_numpy
    >>> eps = np.array([np.pi / 2, -np.pi / 2])
    >>> t = np.arange(3) * 0.1
    >>> z = np.tile([0.1 / 1.5, -0.1 / 0.5], (1, 3, 1))  # at y = 0.5 in a tunnel of width 2
    >>> out = ukf_numpy(World.tunnel(2.0), eps, t, z, np.tile([0.1, 0.0], (3, 1)),
    ...                 x0=[[0.0, 0.6, 0.0]], P0=0.01 * np.eye(3), R=1e-4 * np.eye(2))
    >>> bool(abs(out["x"][0, -1, 1] - 0.5) < 0.01)
    True
    """
    walls = world.walls
    eps = np.asarray(sensor_angles, dtype=float)
    ts = np.asarray(t, dtype=float)
    Z = np.asarray(z, dtype=float)
    U = np.asarray(u, dtype=float)
    X = np.array(x0, dtype=float)
    B, N, n = X.shape[0], ts.size, 3
    P = np.broadcast_to(np.asarray(P0, dtype=float), (B, n, n)).copy()
    Rm = np.asarray(R, dtype=float)
    Qm = None if Q is None else np.asarray(Q, dtype=float)
    lam = alpha**2 * (n + kappa) - n
    c = np.sqrt(n + lam)
    wm = np.full(2 * n + 1, 0.5 / (n + lam))
    wc = wm.copy()
    wm[0] = lam / (n + lam)
    wc[0] = wm[0] + 1 - alpha**2 + beta
    xs = np.empty((B, N, n))
    Ps = np.empty((B, N, n, n))

    def sigma(x: np.ndarray, P: np.ndarray) -> np.ndarray:
        L = np.linalg.cholesky(P) * c  # (B, n, n), columns L e_i
        d = np.swapaxes(L, 1, 2)  # rows: the columns of L
        return np.concatenate([x[:, None], x[:, None] + d, x[:, None] - d], axis=1)

    def moments(chi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = chi[:, 0] + np.einsum("i,bij->bj", wm[1:], chi[:, 1:] - chi[:, :1])
        dev = chi - m[:, None]
        return m, np.einsum("i,bij,bik->bjk", wc, dev, dev)

    for k in range(N):
        if k > 0:
            chi = sigma(X, P).reshape(-1, n)
            uk = np.broadcast_to(U[k - 1], (chi.shape[0], 2))
            h = (ts[k] - ts[k - 1]) / substeps
            for _ in range(substeps):
                k1 = _f(chi, uk)
                k2 = _f(chi + 0.5 * h * k1, uk)
                k3 = _f(chi + 0.5 * h * k2, uk)
                k4 = _f(chi + h * k3, uk)
                chi = chi + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            X, P = moments(chi.reshape(B, 2 * n + 1, n))
            if Qm is not None:
                P = P + Qm
        chi = sigma(X, P)
        flat = chi.reshape(-1, n)
        zs = _h(walls, eps, flat, np.broadcast_to(U[k], (flat.shape[0], 2)))
        zs = zs.reshape(B, 2 * n + 1, -1)
        zhat = zs[:, 0] + np.einsum("i,bij->bj", wm[1:], zs[:, 1:] - zs[:, :1])
        dz = zs - zhat[:, None]
        dx = chi - X[:, None]
        S = np.einsum("i,bij,bik->bjk", wc, dz, dz) + Rm
        Pxz = np.einsum("i,bij,bik->bjk", wc, dx, dz)
        K = np.swapaxes(np.linalg.solve(S, np.swapaxes(Pxz, 1, 2)), 1, 2)
        X = X + np.einsum("bij,bj->bi", K, Z[:, k] - zhat)
        P = P - K @ S @ np.swapaxes(K, 1, 2)
        P = 0.5 * (P + np.swapaxes(P, 1, 2))
        xs[:, k], Ps[:, k] = X, P
    return {"x": xs, "P": Ps}
