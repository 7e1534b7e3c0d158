"""Drawing the robot's world: walls, paths and sensor rays on matplotlib axes."""

from __future__ import annotations

from typing import Any

from obsrs.robot.world import TUNNEL_HALF_LENGTH, World

__all__ = ["draw_world"]


def draw_world(
    ax: Any, world: World, *, xlim: tuple[float, float] | None = None, color: str = "0.2"
) -> Any:
    """Draw the walls of ``world`` as thick segments and set equal axis scales.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    world : World
        The walls.
    xlim : tuple of float, optional
        The x range shown, for long walls such as a tunnel's (clipped to it; the axis scales
        are then not equal). Default: everything, with equal scales.
    color : str, optional
        The walls' colour.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> from obsrs.plotting import pyplot
    >>> from obsrs.robot import World
    >>> from obsrs.robot.drawing import draw_world
    >>> fig, ax = pyplot().subplots()
    >>> len(draw_world(ax, World.room(4.0, 3.0)).lines)
    4
    >>> pyplot().close(fig)
    """
    w = world.walls
    for x0, y0, x1, y1 in w:
        if xlim is not None and max(abs(x0), abs(x1)) >= 0.1 * TUNNEL_HALF_LENGTH:
            (x0, x1) = (max(min(x0, x1), xlim[0]), min(max(x0, x1), xlim[1]))
        ax.plot([x0, x1], [y0, y1], "-", color=color, lw=3, solid_capstyle="butt")
    if xlim is not None:  # a window on long walls: the scales are not equal
        ax.set_xlim(*xlim)
    else:
        ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x", ylabel="y")
    return ax
