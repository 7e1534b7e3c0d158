"""Walls as line segments, and the distances and optic flow a robot among them measures.

A :class:`World` holds walls (x0, y0, x1, y1). Ray casting runs in Rust
(``obscore::models::robot``); :func:`ray_cast_numpy` is the same computation in NumPy, the
reference of the tests and the baseline of ``bench/bench_robot.py``. Angles are radians,
counter-clockwise; a sensor at angle ε looks along θ + ε (left of the heading for ε > 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from obsrs import _obscore
from obsrs.models import read_only

__all__ = ["World", "ray_cast_numpy"]

#: Half-length of the walls of :meth:`World.tunnel` (an "infinite" tunnel in practice).
TUNNEL_HALF_LENGTH = 1.0e6


def _walls(walls: Any) -> np.ndarray:
    w = np.asarray(walls, dtype=float)
    if w.ndim == 1 and w.size == 4:
        w = w[None]
    if w.ndim != 2 or w.shape[1] != 4 or w.shape[0] == 0:
        raise ValueError(
            f"walls must have shape (W, 4) (x0, y0, x1, y1 per wall, W >= 1), got {w.shape}"
        )
    if not np.all(np.isfinite(w)):
        raise ValueError("walls must be finite")
    length = np.hypot(w[:, 2] - w[:, 0], w[:, 3] - w[:, 1])
    zero = np.flatnonzero(length == 0.0)
    if zero.size:
        k = int(zero[0])
        raise ValueError(f"walls[{k}] has zero length (both ends at {tuple(w[k, :2].tolist())})")
    return read_only(w)


def _poses(pose: Any) -> tuple[np.ndarray, bool]:
    p = np.asarray(pose, dtype=float)
    single = p.ndim == 1
    pb = np.atleast_2d(p)
    if pb.ndim != 2 or pb.shape[1] < 3:
        raise ValueError(f"pose must be (x, y, θ) or a batch (L, 3), got shape {p.shape}")
    return np.ascontiguousarray(pb[:, :3]), single


def ray_cast_numpy(walls: Any, points: Any, directions: Any) -> np.ndarray:
    """Return the distances along rays to the nearest wall, in NumPy (∞ where none is hit).

    Parameters
    ----------
    walls : array_like, shape (W, 4)
        The walls (x0, y0, x1, y1).
    points : array_like, shape (L, 2)
        The ray origins.
    directions : array_like, shape (L, S)
        The ray angles (radians), S rays per origin.

    Returns
    -------
    ndarray, shape (L, S)

    Examples
    --------
    >>> from obsrs.robot import ray_cast_numpy
    >>> ray_cast_numpy([[0.0, -1.0, 0.0, 1.0]], [[-2.0, 0.0]], [[0.0, 3.1]])
    array([[ 2., inf]])
    """
    w = np.asarray(walls, dtype=float)
    p = np.asarray(points, dtype=float)
    a = np.asarray(directions, dtype=float)
    cx, cy = np.cos(a)[..., None], np.sin(a)[..., None]  # (L, S, 1)
    ex, ey = w[:, 2] - w[:, 0], w[:, 3] - w[:, 1]  # (W,)
    ax = w[:, 0] - p[:, 0, None]  # (L, W)
    ay = w[:, 1] - p[:, 1, None]
    den = cx * ey - cy * ex  # (L, S, W)
    ok = np.abs(den) > 1e-12 * np.hypot(ex, ey)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ax[:, None] * ey - ay[:, None] * ex) / den
        s = (ax[:, None] * cy - ay[:, None] * cx) / den
    hit = ok & (t > 0.0) & (s >= 0.0) & (s <= 1.0)
    return np.where(hit, t, np.inf).min(axis=-1)


@dataclass(frozen=True, eq=False)
class World:
    """Walls as line segments: rooms, corridors, tunnels, obstacles.

    Parameters
    ----------
    walls : array_like, shape (W, 4)
        One wall per row, (x0, y0, x1, y1); finite, of positive length.
    name : str, optional
        A short description (the constructors set it).

    Attributes
    ----------
    walls : ndarray, shape (W, 4)
        Read-only.
    name : str

    Raises
    ------
    ValueError
        A wall of zero length, non-finite entries or a bad shape.

    Examples
    --------
    >>> import numpy as np
    >>> from obsrs.robot import World
    >>> room = World.room(4.0, 3.0)
    >>> room.distances([1.0, 1.0, 0.0], [np.pi / 2, -np.pi / 2])
    array([2., 1.])
    >>> World([[0.0, 0.0, 0.0, 0.0]])
    Traceback (most recent call last):
    ...
    ValueError: walls[0] has zero length (both ends at (0.0, 0.0))
    """

    walls: np.ndarray
    name: str = "walls"

    def __post_init__(self) -> None:
        object.__setattr__(self, "walls", _walls(self.walls))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, World):
            return NotImplemented
        return self.name == other.name and np.array_equal(self.walls, other.walls)

    __hash__ = None  # type: ignore[assignment]

    # -- constructors -------------------------------------------------------------------------
    @classmethod
    def room(
        cls, width: float, height: float, *, obstacles: Sequence[Sequence[float]] = ()
    ) -> World:
        """Return the closed rectangular room [0, width] × [0, height], with optional obstacles.

        Parameters
        ----------
        width, height : float
            The room's size (positive).
        obstacles : sequence of (x0, y0, x1, y1), optional
            Extra walls inside the room.

        Returns
        -------
        World
            Walls bottom, right, top, left (indices 0–3), then the obstacles.

        Examples
        --------
        >>> from obsrs.robot import World
        >>> World.room(2.0, 1.0).walls[2]
        array([2., 1., 0., 1.])
        """
        w, h = _positive("width", width), _positive("height", height)
        walls = [[0, 0, w, 0], [w, 0, w, h], [w, h, 0, h], [0, h, 0, 0], *obstacles]
        return cls(np.array(walls, dtype=float), name=f"room {w:g} x {h:g}")

    @classmethod
    def corridor(cls, length: float, width: float) -> World:
        """Return a corridor: a closed room [0, length] × [0, width], long along x.

        Parameters
        ----------
        length, width : float
            Its length (along x) and width (positive).

        Returns
        -------
        World

        Examples
        --------
        >>> from obsrs.robot import World
        >>> World.corridor(10.0, 1.5).name
        'corridor 10 x 1.5'
        """
        out = cls.room(length, width)
        return cls(out.walls, name=f"corridor {length:g} x {width:g}")

    @classmethod
    def tunnel(cls, width: float) -> World:
        """Return the tunnel of Figs 7.4–7.5: walls y = 0 and y = width along the x axis.

        The walls run over |x| ≤ 10⁶ (:data:`TUNNEL_HALF_LENGTH`): nothing the robot measures
        depends on x, the along-tunnel coordinate.

        Parameters
        ----------
        width : float
            The distance between the walls (positive).

        Returns
        -------
        World
            Walls 0 (y = 0) and 1 (y = width).

        Examples
        --------
        >>> import numpy as np
        >>> from obsrs.robot import World
        >>> World.tunnel(2.0).distances([5.0, 0.5, 0.0], [np.pi / 2])
        array([1.5])
        """
        w, L = _positive("width", width), TUNNEL_HALF_LENGTH
        return cls(np.array([[-L, 0, L, 0], [-L, w, L, w]], dtype=float), name=f"tunnel {w:g}")

    # -- measurements -------------------------------------------------------------------------
    def distances(self, pose: Any, angles: Any) -> np.ndarray:
        """Return the ray-cast distances from ``pose`` along θ + ε for each sensor angle ε.

        Parameters
        ----------
        pose : array_like, shape (3,) or (L, 3)
            (x, y, θ), or a batch of L poses (extra columns, such as a sensor angle, are
            ignored).
        angles : float or array_like, shape (S,)
            The sensor angles from the heading.

        Returns
        -------
        ndarray, shape (S,) or (L, S)
            ∞ where a ray hits no wall.

        Examples
        --------
        >>> import numpy as np
        >>> from obsrs.robot import World
        >>> World.room(4.0, 4.0).distances([[1.0, 1.0, 0.0], [2.0, 3.0, np.pi]], [0.1]).round(4)
        array([[3.0151],
               [2.01  ]])
        """
        d, _ = self.hits(pose, angles)
        return d

    def hits(self, pose: Any, angles: Any) -> tuple[np.ndarray, np.ndarray]:
        """Return the distances and the index of the wall each ray hits (−1 for none).

        Parameters
        ----------
        pose, angles
            As for :meth:`distances`.

        Returns
        -------
        tuple of ndarray
            Distances and wall indices, shaped as :meth:`distances`.

        Examples
        --------
        >>> from obsrs.robot import World
        >>> World.room(4.0, 4.0).hits([1.0, 1.0, 0.0], [1.5707963])[1]
        array([2])
        """
        pb, single = _poses(pose)
        eps = np.ascontiguousarray(np.atleast_1d(np.asarray(angles, dtype=float)))
        if eps.ndim != 1:
            raise ValueError(f"angles must be a number or a 1-D array, got shape {eps.shape}")
        d, k = _obscore.ray_distances(self.walls, pb, eps)
        return (d[0], k[0]) if single else (d, k)

    def optic_flow(self, pose: Any, v: Any, angles: Any) -> np.ndarray:
        """Return the translational optic flow Ω_i = v sin ε_i / d_i (7.4) (0 where d = ∞).

        Parameters
        ----------
        pose : array_like, shape (3,) or (L, 3)
            (x, y, θ), or a batch.
        v : float or array_like, shape (L,)
            The speed u1.
        angles : float or array_like, shape (S,)
            The sensor angles.

        Returns
        -------
        ndarray, shape (S,) or (L, S)

        Examples
        --------
        >>> import numpy as np
        >>> from obsrs.robot import World
        >>> World.room(4.0, 4.0).optic_flow([1.0, 1.0, 0.0], 0.3, [np.pi / 2])
        array([0.1])
        """
        d = self.distances(pose, angles)
        eps = np.atleast_1d(np.asarray(angles, dtype=float))
        vv = np.asarray(v, dtype=float)
        if d.ndim == 2 and vv.ndim == 1:
            vv = vv[:, None]
        with np.errstate(divide="ignore"):
            return np.where(np.isfinite(d), vv * np.sin(eps) / d, 0.0)

    def clearance(self, points: Any) -> np.ndarray:
        """Return the distance from each point to the nearest wall and that wall's index.

        Parameters
        ----------
        points : array_like, shape (2,) or (L, 2)
            Positions (x, y) (a pose's θ is ignored).

        Returns
        -------
        tuple of ndarray
            Distances (L,) (or a float) and wall indices.

        Examples
        --------
        >>> from obsrs.robot import World
        >>> World.room(4.0, 4.0).clearance([1.0, 0.25])
        (0.25, 0)
        """
        p = np.asarray(points, dtype=float)
        single = p.ndim == 1
        pb = np.atleast_2d(p)[:, :2]
        a, b = self.walls[:, :2], self.walls[:, 2:]
        e = b - a
        s = np.clip(((pb[:, None] - a) * e).sum(-1) / (e * e).sum(-1), 0.0, 1.0)
        near = a + s[..., None] * e
        dist = np.hypot(*(pb[:, None] - near).transpose(2, 0, 1))
        k = dist.argmin(axis=1)
        dmin = dist[np.arange(len(pb)), k]
        return (float(dmin[0]), int(k[0])) if single else (dmin, k)

    def crossing(self, p0: Any, p1: Any) -> int | None:
        """Return the index of a wall the segment p0 → p1 crosses (None if it crosses none).

        Parameters
        ----------
        p0, p1 : array_like, shape (2,)
            The segment's ends.

        Returns
        -------
        int or None
            The first wall crossed (nearest to p0).

        Examples
        --------
        >>> from obsrs.robot import World
        >>> World.room(4.0, 4.0).crossing([3.9, 1.0], [4.1, 1.0])
        1
        """
        q0 = np.asarray(p0, dtype=float)[:2]
        step = np.asarray(p1, dtype=float)[:2] - q0
        length = float(np.hypot(*step))
        if length == 0.0:
            return None
        d, k = _obscore.ray_distances(
            self.walls,
            np.array([[q0[0], q0[1], np.arctan2(step[1], step[0])]]),
            np.zeros(1),
        )
        return int(k[0, 0]) if d[0, 0] <= length else None


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v
