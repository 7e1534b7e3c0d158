"""Chapter 7: the optic-flow robot — observability, estimation and conflict resolution.

Five experiments on :mod:`obsrs.robot`:

- :func:`theorems` (Theorems 13–14): ranks on the local models (7.3), (7.14) and, for
  Theorem 14, on the world-frame model in a square room with the sensor rotating or not;
- :func:`tunnel` (Figs. 7.4–7.5): a UKF (:func:`obsrs.estimation.ukf` on the native
  world-frame model) in a tunnel under (7.17) with a stated forward speed; the along-tunnel
  coordinate is unobservable by translation invariance;
- :func:`conflict` (Figs. 7.8–7.10): the conflict-resolution law (7.19) (steering-away form)
  in a square room with fixed sensors and (7.20) in a corridor with a rotating sensor, each
  with a UKF and its 3σ band;
- :func:`room_paths` (Figs. 7.6–7.7): ten random start/goal pairs, a straight line against
  the oscillatory policy (7.18), κ of the observability Gramian of each path;
- :func:`sensor_placement` (Section 7.3): Monte Carlo over sensor counts and angles scored by
  the Fisher information of (x, y, θ) (a fixed state dimension, comparable across
  configurations).

The world-frame model (unicycle among walls, ray-cast distances, Ω_i = u1 sin ε_i/d_i, noise
R = 10⁻²) is the simulation model the figures need; the text gives only the local model.
Everything the text leaves open is a keyword argument of the experiment, stated in the claims.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from obsrs import lie
from obsrs.estimation import fisher_information, ukf
from obsrs.experiments.claims import Claim
from obsrs.inputs import Signal
from obsrs.plotting import pyplot, save_figure
from obsrs.robot import (
    FixedSensorAvoidance,
    OpenLoop,
    OpticFlowRobot,
    RotatingSensorAvoidance,
    World,
    local_model,
    simulate_robot,
)
from obsrs.robot.drawing import draw_world
from obsrs.robot.theorems import theorem13, theorem14_local, theorem14_world

__all__ = [
    "CHAPTER",
    "EXPERIMENTS",
    "LMIN_FLOOR",
    "SENSORS",
    "conflict",
    "initial_errors",
    "room_paths",
    "sensor_placement",
    "theorems",
    "tunnel",
]

CHAPTER = "Chapter 7: the optic-flow robot"

#: The floor of λmin(F) in the placement score (rank-deficient poses score log10 of it).
LMIN_FLOOR = 1e-6

#: Two symmetric sensors per side (left ε > 0): front ±π/4 and back ±3π/4.
SENSORS = (np.pi / 4, -np.pi / 4, 3 * np.pi / 4, -3 * np.pi / 4)


def _g(v: float, digits: int = 3) -> str:
    return f"{v:.{digits}g}"


def _angles(eps: Any) -> str:
    return "[" + ", ".join(f"{e / np.pi:+.3g}π" for e in eps) + "]"


def _filter(
    run: Any, runs: int, P0: np.ndarray, R: float, seed: int, substeps: int, known: int = 0
) -> Any:
    """UKF over ``runs`` noise realisations of ``run``: x̂0 ~ N(x0, P0), fresh noise each run."""
    rng = np.random.default_rng(seed)
    x0 = run.x[0] + initial_errors(rng, P0, runs)
    if known:
        x0[:, -known:] = run.x[0, -known:]
    Z = run.omega[None] + np.sqrt(R) * rng.standard_normal((runs, *run.omega.shape))
    Z[0] = run.z  # run 0 is the measurement record the controller saw
    truth = np.broadcast_to(run.x, (runs, *run.x.shape))
    return ukf(
        run.model, run.t, Z, x0=x0, P0=P0, R=R, u=run.signal(), truth=truth, substeps=substeps
    )


def initial_errors(rng: np.random.Generator, P0: np.ndarray, runs: int) -> np.ndarray:
    """Draw x̂0 − x0 ~ N(0, P0) (diagonal), each component truncated at ±3σ.

    The truncation keeps every start inside the tunnel or room (a start beyond a wall makes
    the filter's sigma points meaningless there).

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator.
    P0 : ndarray, shape (n, n)
        The (diagonal) initial covariance.
    runs : int
        The number of draws.

    Returns
    -------
    ndarray, shape (runs, n)
    """
    sd = np.sqrt(np.diag(P0))
    return np.clip(rng.standard_normal((runs, sd.size)), -3.0, 3.0) * sd


def _inside(f: Any, states: list[int]) -> np.ndarray:
    """Return the fraction of (run, time) samples with |error| ≤ 3σ, per state."""
    e, sd = f.error[..., states], f.std[..., states]
    return np.mean(np.abs(e) <= 3 * sd + 1e-12, axis=(0, 1))


def _error_panels(axs: Any, f: Any, labels: list[str], states: list[int], title: str) -> None:
    t = f.t
    for ax, i, lab in zip(axs, states, labels, strict=True):
        for b in range(1, f.x.shape[0]):
            ax.plot(t, f.error[b, :, i], color="0.75", lw=0.5)
        band = 3 * f.std[0, :, i]
        ax.fill_between(t, -band, band, color="C0", alpha=0.25, label="±3σ (run 0)")
        ax.plot(t, f.error[0, :, i], "C0-", lw=1, label="error, run 0")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set(xlabel="t [s]", ylabel=lab)
    axs[0].legend(fontsize=7)
    axs[0].set_title(title, fontsize=9, loc="left")


# -- Theorems 13 and 14 -------------------------------------------------------------------------


def theorems(out: str | Path) -> list[Claim]:
    """Theorems 13–14: rank statements on the local models and on the world-frame model.

    Parameters
    ----------
    out : str or Path
        Unused (no figure); the experiment protocol's output folder.

    Returns
    -------
    list of Claim
    """
    claims = []
    rows = {len(e): theorem13(e) for e in ([0.4], [0.4, -0.7], [0.4, -0.7, 1.2])}
    ok = all(r.full("u1 != 0, u2 = 0") and r.full("u1 != 0, u2 != 0") for r in rows.values())
    claims.append(
        Claim(
            "Theorem 13: (7.3) with m sensors at ε_i ≠ 0 is locally observable if u1 ≠ 0",
            "rank m + 1 of dO",
            "; ".join(
                f"m = {m}: rank {r.ranks['u1 != 0, u2 = 0']} (u2 = 0), "
                f"{r.ranks['u1 != 0, u2 != 0']} (u2 ≠ 0) of {r.n}"
                for m, r in rows.items()
            ),
            ok,
            "At d1 = 1.3, θ = 0.2, d_i = 0.8 + 0.3(i − 2), ε = (0.4, −0.7, 1.2)[:m]. Rank n "
            "already with u2 = 0 (no bracket motion), as the text says.",
        )
    )
    zero = all(r.ranks["u1 = 0"] == 0 for r in rows.values())
    claims.append(
        Claim(
            "Theorem 13: … 'or [f1, f2] ≠ 0' (observable through the bracket when u1 = 0)",
            "full rank with u1 = 0 and u2 ≠ 0",
            "rank 0 at u1 = 0 for m = 1, 2, 3 (every output Ω_i = u1 sin ε_i/d_i vanishes)",
            not zero,
            "The alternative is empty: g1 = −sin ε/cos²(θ + ε) ≠ 0 whenever sin ε ≠ 0, so "
            "[f1, f2] ≠ 0 always, but with u1 = 0 nothing is measured. The correct statement: "
            "sin ε_i ≠ 0, cos(θ + ε_i) ≠ 0 and u1 ≠ 0.",
        )
    )
    loc = theorem14_local()
    claims.append(
        Claim(
            "Section 7.2.2, (7.16): with a rotating sensor f1 is needed in all cases and any "
            "second active field gives full rank",
            "rank 3 with (u1, u2), (u1, u3); rank < 3 with u1 alone; 0 with u1 = 0",
            ", ".join(f"{k}: {v}" for k, v in loc.ranks.items() if not k.startswith("(7.13)")),
            loc.ranks["u1 only"] < 3
            and loc.ranks["u1 = 0"] == 0
            and all(loc.ranks[k] == 3 for k in ("u1, u2", "u1, u3", "u1, u2, u3")),
            "At (ε, d, θ) = (0.3, 1.0, 0.2), codistribution to order 4.",
        )
    )
    claims.append(
        Claim(
            "Theorem 14 on the literal model (7.3), m = 1: Definition 2 (7.13) holds if ω_s ≠ 0",
            "rank 2 of (d, θ) for ω_s ≠ 0",
            f"rank {loc.ranks['(7.13) omega_s = 0']} for ω_s = 0 and "
            f"{loc.ranks['(7.13) omega_s != 0']} for ω_s = 0.5 (Euler step 0.1, τ = 1, 2)",
            loc.ranks["(7.13) omega_s != 0"] == 2,
            "It holds, but without content: on the literal local model the discrete matrix "
            "(7.13) has full rank without rotation too: ∂d_{k+τ}/∂θ_k = Δt u1 Σ ∂g0/∂θ ≠ 0. "
            "The theorem's content must rest on the room geometry, checked on the world-frame "
            "model below.",
        )
    )
    room = World.room(4.0, 4.0)
    wr = theorem14_world(room, [1.0, 1.2, 0.3])
    turn = theorem14_world(room, [1.0, 1.2, 0.3], omega_s=(0.0,), u2=0.8)
    claims.append(
        Claim(
            "Theorem 14 on the world-frame model: one sensor in a square room, (7.13) has full "
            "rank if ω_s ≠ 0",
            "rank 3 of (x, y, θ) for ω_s ≠ 0",
            f"rank {wr.ranks['omega_s = 2']} for ω_s = 2 rad/s, "
            f"{wr.ranks['omega_s = 0']} for ω_s = 0 (straight motion; smallest singular value "
            f"{wr.singular_values['omega_s = 0'][2]:.1e}); with ω_s = 0 but turning at "
            f"u2 = 0.8 rad/s: rank {turn.ranks['omega_s = 0']}",
            wr.ranks["omega_s = 2"] == 3 and wr.ranks["omega_s = 0"] == 2,
            "Room 4 × 4, pose (1, 1.2, 0.3), ε0 = 0.6, u1 = 0.2, samples every 0.05 s over 3 s, "
            "stacked output sensitivities (central differences on the native model). While the "
            "ray stays on one wall the position along it is invisible (rank 2); the rotating "
            "sensor sweeps across corners onto other walls. Turning does the same for a fixed "
            "sensor, so ω_s ≠ 0 is sufficient, not necessary.",
        )
    )
    return claims


# -- Figs. 7.4–7.5: the tunnel ------------------------------------------------------------------


def tunnel(
    out: str | Path,
    *,
    width: float = 2.0,
    pose0: tuple[float, float, float] = (0.0, 0.8, 0.01),
    forward: float = 0.1,
    omega: float = 1.0,
    t_final: float = 100.0,
    dt: float = 0.1,
    runs: int = 20,
    R: float = 1e-2,
    P0: tuple[float, float, float] = (0.5**2, 0.2**2, 0.1**2),
    substeps: int = 2,
    seed: int = 0,
) -> list[Claim]:
    """Figs. 7.4–7.5: UKF in a tunnel under (7.17) plus a forward speed.

    Parameters
    ----------
    out : str or Path
        The folder of ``ch7_fig_7_4.png`` and ``ch7_fig_7_5.png``.
    width : float, optional
        The tunnel's width (walls y = 0 and y = width).
    pose0 : tuple of float, optional
        The true initial (x, y, θ).
    forward : float, optional
        The constant speed added to u1 = 0.05 cos ωt of (7.17) (which has zero mean).
    omega : float, optional
        ω of (7.17).
    t_final, dt : float, optional
        The horizon and the measurement interval.
    runs : int, optional
        Monte Carlo runs (x̂0 ~ N(x0, P0) and fresh measurement noise per run).
    R : float, optional
        The measurement noise variance per sensor (the caption's 10⁻²).
    P0 : tuple of float, optional
        The initial variances of (x, y, θ).
    substeps : int, optional
        RK4 steps per measurement interval in the filter.
    seed : int, optional
        The seed.

    Returns
    -------
    list of Claim
    """
    from scipy.special import j1

    out = Path(out)
    world = World.tunnel(width)
    claims = []
    # as printed: zero-mean u1, the robot moves only by the bracket motion; measured over
    # whole periods (the oscillation itself has amplitude A/ω, more than the drift)
    A, Bu = 0.05, 0.01
    period = 2 * np.pi / omega
    periods = max(1, int(t_final // period))
    printed = simulate_robot(
        world,
        list(pose0),
        periods * period,
        period / 200,
        controller=OpenLoop(0.0, A, 0.0, Bu, omega),
        sensor_angles=SENSORS,
    )
    moved = float(np.hypot(*(printed.x[-1, :2] - printed.x[0, :2])))
    drift = moved / printed.t[-1]
    bessel = A * j1(Bu / omega)
    claims.append(
        Claim(
            "(7.17) as printed (u1 = 0.05 cos ωt, u2 = 0.01 sin ωt): the robot moves along "
            "the tunnel",
            "motion along the tunnel (Fig. 7.4)",
            f"mean drift speed {drift:.3e} m/s over {periods} periods at ω = {omega:g} (Bessel "
            f"formula A·J1(B/ω) = {bessel:.3e}): {moved:.4f} m in {printed.t[-1]:.0f} s",
            False,
            f"u1 has zero mean, so the only net motion is the bracket motion, at −90° to the "
            f"mean heading. The experiment adds a forward speed: u1 = {forward:g} + 0.05 cos ωt.",
        )
    )
    # the bracket drift of (7.17) and (7.18) for several ω, in free space, against A·J1(B/ω)
    free = World([[1e5, -1.0, 1e5, 1.0]])
    rows, worst = [], 0.0
    for name, a_, b_ in (("(7.17)", A, Bu), ("(7.18)", 0.1, np.pi / 8)):
        got = []
        for w in (0.5, 1.0, 2.0):
            per = 2 * np.pi / w
            r = simulate_robot(
                free,
                [0.0, 0.0, 0.0],
                10 * per,
                per / 400,
                controller=OpenLoop(0.0, a_, 0.0, b_, w),
                sensor_angles=SENSORS,
            )
            v = float(np.hypot(*(r.x[-1, :2] - r.x[0, :2]))) / r.t[-1]
            ref = a_ * j1(b_ / w)
            worst = max(worst, abs(v / ref - 1))
            got.append(f"{v:.4g} ({ref:.4g})")
        rows.append(f"{name}: " + ", ".join(got))
    claims.append(
        Claim(
            "Section 7.2 (the bracket motion): sinusoidal u1, u2 move the robot on average",
            "net drift of speed A·J1(B/ω) for u1 = A cos ωt, u2 = B sin ωt (Bessel formula)",
            "drift speed (formula) at ω = 0.5, 1, 2: "
            + "; ".join(rows)
            + f"; largest relative deviation {worst:.1e}",
            bool(worst < 1e-3),
            "Ten periods, exact unicycle steps of a 400th of a period, from θ = 0. The drift is "
            "at −90° to the mean heading θ0 + B/ω, so (7.17) as printed moves the robot across "
            "the tunnel, not along it.",
        )
    )
    law = OpenLoop(forward, A, 0.0, Bu, omega)
    run = simulate_robot(
        world, list(pose0), t_final, dt, controller=law, sensor_angles=SENSORS, R=R, seed=seed
    )
    P0m = np.diag(P0)
    f = _filter(run, runs, P0m, R, seed + 1, substeps)
    e0 = np.sqrt(np.mean(f.error[:, 0] ** 2, axis=0))
    e1 = np.sqrt(np.mean(f.error[:, -1] ** 2, axis=0))
    inside = _inside(f, [1, 2])
    choice = (
        f"tunnel width {width:g}, sensors {_angles(SENSORS)}, pose0 {list(pose0)}, "
        f"u1 = {forward:g} + 0.05 cos {omega:g}t, u2 = 0.01 sin {omega:g}t, dt = {dt:g}, "
        f"{t_final:g} s, R = {R:g}, x̂0 ~ N(x0, diag{list(P0)}) truncated at 3σ, no process "
        f"noise, UKF α = {f.options['alpha']:g}, β = 2, κ = 0, RK4 × {substeps}, {runs} runs"
    )
    claims.append(
        Claim(
            "Fig. 7.4: the estimated lateral position and heading converge to the true ones",
            "estimate → truth (y and θ)",
            f"rms error y: {e0[1]:.3f} → {e1[1]:.4f} m, θ: {e0[2]:.3f} → {e1[2]:.4f} rad "
            f"at t = {t_final:g} s",
            bool(e1[1] < e0[1] / 3 and e1[2] < e0[2] / 3),
            "Criterion: the rms error over the runs falls at least threefold. " + choice,
        )
    )
    claims.append(
        Claim(
            "Fig. 7.5: position and heading errors stay within the 3σ bounds",
            "errors inside ±3σ (≈ 99.7% for a consistent filter)",
            f"{100 * inside[0]:.1f}% (y), {100 * inside[1]:.1f}% (θ) of the run × time samples",
            bool(np.all(inside >= 0.95)),
            "The text says 95% confidence, the caption 3σ; 3σ is drawn.",
        )
    )
    # along-tunnel: no information, and the filter is translation invariant
    fi = fisher_information(run.model, run.x[0], run.t[-1], dt, R=R, u=run.signal())
    Fx = np.abs(fi.F[0]).max() / np.abs(fi.F).max()
    shift = 1.0
    g = ukf(
        run.model,
        run.t,
        run.z,
        x0=f.x[0, 0] * 0 + (run.x[0] + [shift, 0, 0]),
        P0=P0m,
        R=R,
        u=run.signal(),
        substeps=substeps,
    )
    h = ukf(run.model, run.t, run.z, x0=run.x[0], P0=P0m, R=R, u=run.signal(), substeps=substeps)
    dev = np.abs(g.x - h.x - [shift, 0, 0]).max()
    dP = np.abs(g.P - h.P).max()
    dx = np.abs(f.error[:, :, 0] - f.error[:, :1, 0]).max()
    claims.append(
        Claim(
            "Figs. 7.4–7.5: only the lateral position is estimated; the along-tunnel error "
            "stays at its initial value",
            "along-tunnel coordinate unobservable (translation invariance)",
            f"Fisher information row of x / max |F| = {Fx:.1e}; a filter started 1 m further "
            f"along gives x̂ + 1 to {dev:.1e} and the same covariance to {dP:.1e}; the x error "
            f"moves by at most {dx:.3f} m from its initial value (dead reckoning with the "
            "heading error)",
            bool(Fx < 1e-12 and dev < 1e-6 and dP < 1e-10),
            "Neither the dynamics nor the ray-cast distances depend on x, so the UKF of a "
            "shifted x̂0 is the shifted UKF exactly, up to rounding (amplified by the small α: "
            "the sigma points sit α√n σ from the mean, with weights ~1/α²); the error in x "
            "changes only through ∫u1(cos θ̂ − cos θ)dt.",
        )
    )
    # figures
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 3.2))
    lo, hi = run.x[:, 0].min() - 1, run.x[:, 0].max() + 1
    draw_world(ax, world, xlim=(lo, hi))
    ax.plot(run.x[:, 0], run.x[:, 1], "C0-", label="true")
    ax.plot(f.x[0, :, 0], f.x[0, :, 1], "k--", label="estimated (run 0)")
    ax.plot(*run.x[0, :2], "C0*", ms=10)
    ax.legend(fontsize=8, loc="center right")
    ax.set_title(f"Fig. 7.4: tunnel, u1 = {forward:g} + 0.05 cos t, u2 = 0.01 sin t", fontsize=9)
    save_figure(fig, out / "ch7_fig_7_4.png")
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    _error_panels(
        axs,
        f,
        ["x error (along)", "y error (lateral)", "θ error"],
        [0, 1, 2],
        f"Fig. 7.5: errors with 3σ bands ({runs} runs, grey)",
    )
    save_figure(fig, out / "ch7_fig_7_5.png")
    return claims


# -- Figs. 7.8–7.10: conflict resolution --------------------------------------------------------


def conflict(
    out: str | Path,
    *,
    room_size: float = 4.0,
    pose0: tuple[float, float, float] = (1.0, 1.0, 0.7),
    k1: float = 0.05,
    k2: float = 5.0,
    k3: float = 0.3,
    omega: float = 1.0,
    forward: float = 0.1,
    corridor: tuple[float, float] = (20.0, 1.5),
    corridor_pose0: tuple[float, float, float, float] = (1.0, 0.5, 0.2, 0.0),
    U0: float = 0.1,
    k2_rot: float = 1.0,
    omega_s: float = 4.0,
    N: int = 5,
    t_final: float = 150.0,
    dt: float = 0.05,
    runs: int = 10,
    R: float = 1e-2,
    P0: tuple[float, float, float] = (0.2**2, 0.2**2, 0.1**2),
    substeps: int = 1,
    starts: int = 10,
    seed: int = 0,
) -> list[Claim]:
    """Figs. 7.8–7.10: conflict resolution with fixed sensors (room) and a rotating one (corridor).

    Parameters
    ----------
    out : str or Path
        The folder of ``ch7_fig_7_8.png``, ``ch7_fig_7_9.png``, ``ch7_fig_7_10.png``.
    room_size : float, optional
        The square room's side.
    pose0 : tuple of float, optional
        The robot's initial (x, y, θ) in the room.
    k1, k2, k3, omega, forward : float, optional
        The gains of (7.19), its frequency, and the forward speed added to u1.
    corridor : tuple of float, optional
        The corridor's length and width.
    corridor_pose0 : tuple of float, optional
        (x, y, θ, ε) in the corridor.
    U0, k2_rot, omega_s : float, optional
        The speed, gain and sensor rotation rate of (7.20).
    N : int, optional
        The samples summed in (7.20).
    t_final, dt : float, optional
        The horizon and the sampling interval.
    runs : int, optional
        Monte Carlo runs of the filter (run 0 filters the controller's own measurements).
    R : float, optional
        The measurement noise variance.
    P0 : tuple of float, optional
        The initial variances of (x, y, θ) (the rotating sensor's angle is known).
    substeps : int, optional
        RK4 steps per interval in the filter.
    starts : int, optional
        Further random starting poses of the room law (robustness; no filter).
    seed : int, optional
        The seed.

    Returns
    -------
    list of Claim
    """
    out = Path(out)
    claims = []
    plt = pyplot()
    room = World.room(room_size, room_size)
    law = FixedSensorAvoidance(k1=k1, k2=k2, k3=k3, omega=omega, forward=forward)
    run = simulate_robot(
        room, list(pose0), t_final, dt, controller=law, sensor_angles=SENSORS, R=R, seed=seed
    )
    f = _filter(run, runs, np.diag(P0), R, seed + 1, substeps)
    inside = _inside(f, [0, 1, 2])
    ch = (
        f"room {room_size:g} × {room_size:g}, sensors {_angles(SENSORS)}, pose0 {list(pose0)}, "
        f"u1 = {forward:g} + {k1:g} cos {omega:g}t, u2 = −{k2:g} Σ Ω_i cos(ε_i/2) + "
        f"{k3:g} sin {omega:g}t (the latest noisy measurements), dt = {dt:g}, {t_final:g} s, "
        f"R = {R:g}, robot radius 0.05"
    )
    claims.append(
        Claim(
            "Fig. 7.8: with (7.19) the robot moves in the room without touching a wall",
            "no wall contact",
            f"{'no contact' if run.collision is None else f'contact with wall {run.collision.wall} at t = {run.collision.time:g} s'}; "  # noqa: E501
            f"smallest clearance {run.min_clearance:.3f} m over {run.t[-1]:g} s, path length "
            f"{np.sum(np.hypot(*np.diff(run.x[:, :2], axis=0).T)):.1f} m",
            run.collision is None,
            ch + ". (7.19) in the steering-away form u2 = −k2 Σ Ω_i cos(ε_i/2) + … with signed "
            "angles: the printed signs turn right for obstacles on either side.",
        )
    )
    claims.append(
        Claim(
            "Fig. 7.9: position and heading errors stay within the 3σ bounds",
            "errors inside ±3σ",
            f"{100 * inside[0]:.1f}% (x), {100 * inside[1]:.1f}% (y), {100 * inside[2]:.1f}% (θ) "
            f"of {runs} runs × {run.t.size} samples; final rms errors "
            f"{np.sqrt(np.mean(f.error[:, -1] ** 2, axis=0)).round(4).tolist()}",
            bool(np.all(inside >= 0.95)),
            f"x̂0 ~ N(x0, diag{list(P0)}) truncated at 3σ, no process noise, UKF α = "
            f"{f.options['alpha']:g}.",
        )
    )
    # the same law from random starts (seeds not used when the gains were chosen)
    srng = np.random.default_rng(seed + 100)
    contacts, clear = 0, []
    for j in range(starts):
        p0 = [*srng.uniform(0.2 * room_size, 0.8 * room_size, 2), srng.uniform(-np.pi, np.pi)]
        r = simulate_robot(
            room, p0, t_final, dt, controller=law, sensor_angles=SENSORS, R=R, seed=seed + 100 + j
        )
        contacts += r.collision is not None
        clear.append(r.min_clearance)
    claims.append(
        Claim(
            "Fig. 7.8 (robustness): (7.19) avoids the walls from other starting poses",
            "no wall contact",
            f"{contacts} contacts in {starts} random starts; smallest clearance "
            f"{min(clear):.3f} m, median {np.median(clear):.3f} m",
            contacts == 0,
            f"Starts uniform in [{0.2 * room_size:g}, {0.8 * room_size:g}]², heading uniform, "
            f"{t_final:g} s each, the gains above (chosen on other seeds). Walls straight ahead "
            "give Ω ≈ 0 (sin ε → 0 for ε → 0): only the oscillation k3 sin ωt and the front "
            "sensors at ±π/4 break a head-on approach.",
        )
    )
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    draw_world(ax, room)
    ax.plot(run.x[:, 0], run.x[:, 1], "C0-", lw=1, label="true")
    ax.plot(f.x[0, :, 0], f.x[0, :, 1], "k--", lw=0.8, label="estimated")
    ax.plot(*run.x[0, :2], "C0*", ms=12)
    ax.legend(fontsize=8)
    ax.set_title("Fig. 7.8: conflict resolution (7.19), fixed sensors", fontsize=9)
    save_figure(fig, out / "ch7_fig_7_8.png")
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    _error_panels(
        axs,
        f,
        ["x error", "y error", "θ error"],
        [0, 1, 2],
        f"Fig. 7.9: errors with 3σ bands, R = {R:g}",
    )
    save_figure(fig, out / "ch7_fig_7_9.png")
    # the corridor with the rotating sensor (7.20)
    cor = World.corridor(*corridor)
    rlaw = RotatingSensorAvoidance(U0=U0, k2=k2_rot, omega_s=omega_s, N=N)
    crun = simulate_robot(
        cor,
        list(corridor_pose0),
        t_final,
        dt,
        controller=rlaw,
        sensor_angles=0.0,
        rotating=True,
        R=R,
        seed=seed,
    )
    P0r = np.diag([*P0, 1e-10])
    cf = _filter(crun, runs, P0r, R, seed + 2, substeps, known=1)
    cin = _inside(cf, [0, 1, 2])
    claims.append(
        Claim(
            "Fig. 7.10: with one rotating sensor and (7.20) the robot navigates the corridor "
            "without collision",
            "no wall contact",
            f"{'no contact' if crun.collision is None else f'contact with wall {crun.collision.wall} at t = {crun.collision.time:g} s'}; "  # noqa: E501
            f"smallest clearance {crun.min_clearance:.3f} m, travelled "
            f"{crun.x[-1, 0] - crun.x[0, 0]:.1f} m along; errors inside ±3σ: "
            f"{100 * cin[0]:.1f}% (x), {100 * cin[1]:.1f}% (y), {100 * cin[2]:.1f}% (θ)",
            crun.collision is None,
            f"corridor {corridor[0]:g} × {corridor[1]:g}, pose0 {list(corridor_pose0)}, "
            f"u1 = {U0:g}, u2 = −{k2_rot:g} Σ over the last {N} samples of Ω cos(ε/2) (ε "
            f"wrapped into (−π, π]), u3 = ω_s = {omega_s:g} rad/s (N·dt·ω_s = "
            f"{N * dt * omega_s:.2g} rad swept per window), UKF state (x, y, θ, ε) with ε known "
            "(variance 1e−10). Head-on walls give Ω ≈ 0 (sin ε → 0): the horizon stops before "
            "the corridor's end.",
        )
    )
    fig, axs = plt.subplots(2, 1, figsize=(10, 5.5))
    draw_world(axs[0], cor)
    axs[0].plot(crun.x[:, 0], crun.x[:, 1], "C0-", lw=1, label="true")
    axs[0].plot(cf.x[0, :, 0], cf.x[0, :, 1], "k--", lw=0.8, label="estimated")
    axs[0].plot(*crun.x[0, :2], "C0*", ms=12)
    axs[0].legend(fontsize=8)
    axs[0].set_title("Fig. 7.10: corridor, one rotating sensor, (7.20)", fontsize=9)
    band = 3 * cf.std[0, :, 1]
    axs[1].fill_between(cf.t, -band, band, color="C0", alpha=0.25, label="±3σ")
    axs[1].plot(cf.t, cf.error[0, :, 1], "C0-", lw=1, label="y error")
    axs[1].plot(cf.t, cf.error[0, :, 0], "C1-", lw=1, label="x error")
    axs[1].set(xlabel="t [s]", ylabel="error [m]")
    axs[1].legend(fontsize=7)
    save_figure(fig, out / "ch7_fig_7_10.png")
    return claims


# -- Figs. 7.6–7.7: straight against oscillatory paths ------------------------------------------


def _kappa(model: OpticFlowRobot, pose: np.ndarray, law: OpenLoop, T: float, dt: float) -> float:
    ts = np.arange(int(round(T / dt)) + 1) * dt
    u = Signal(ts, law.at(ts), hold="zoh")
    F = fisher_information(model, pose, ts[-1], dt, R=1.0, u=u).F
    s = np.linalg.svd(F, compute_uv=False)
    return float(np.sqrt(s[0] / s[-1])) if s[-1] > 0 else float("inf")


def room_paths(
    out: str | Path,
    *,
    room_size: float = 4.0,
    pairs: int = 10,
    speed: float = 0.1,
    omega: float = 1.0,
    dt: float = 0.1,
    seed: int = 0,
) -> list[Claim]:
    """Figs. 7.6–7.7: κ of straight paths against the oscillatory policy (7.18).

    Parameters
    ----------
    out : str or Path
        The folder of ``ch7_fig_7_6.png`` and ``ch7_fig_7_7.png``.
    room_size : float, optional
        The square room's side; starts and goals are drawn uniformly in the inner square
        [0.5, size − 0.5]².
    pairs : int, optional
        The number of start/goal pairs.
    speed : float, optional
        The mean speed of both policies (the straight line's constant speed).
    omega : float, optional
        ω of (7.18).
    dt : float, optional
        The sampling interval of the measurements.
    seed : int, optional
        The seed of the pairs.

    Returns
    -------
    list of Claim
    """
    out = Path(out)
    rng = np.random.default_rng(seed)
    room = World.room(room_size, room_size)
    model = OpticFlowRobot(room, SENSORS)
    lo, hi = 0.5, room_size - 0.5
    rows = []
    paths = []
    amp = np.pi / 8
    for _ in range(pairs):
        a, b = rng.uniform(lo, hi, 2), rng.uniform(lo, hi, 2)
        while np.hypot(*(b - a)) < 1.0:
            b = rng.uniform(lo, hi, 2)
        L = float(np.hypot(*(b - a)))
        heading = float(np.arctan2(*(b - a)[::-1]))
        T = L / speed
        straight = OpenLoop(speed, 0.0, 0.0, 0.0, omega)
        # (7.18) about the same mean speed; θ(t) = θ0 + (π/8)(1 − cos ωt)/ω, so the start
        # heading is set back by the mean offset π/(8ω) to aim the mean heading at the goal
        osc = OpenLoop(speed, 0.1, 0.0, amp, omega)
        p_s = np.array([*a, heading])
        p_o = np.array([*a, heading - amp / omega])
        k_s = _kappa(model, p_s, straight, T, dt)
        k_o = _kappa(model, p_o, osc, T, dt)
        # (7.18) as printed: u1 = 0.1 cos ωt (zero mean, it does not reach the goal)
        k_p = _kappa(model, p_o, OpenLoop(0.0, 0.1, 0.0, amp, omega), T, dt)
        rs = simulate_robot(
            room, list(p_s), T, dt, controller=straight, sensor_angles=SENSORS, radius=0.0
        )
        ro = simulate_robot(
            room, list(p_o), T, dt, controller=osc, sensor_angles=SENSORS, radius=0.0
        )
        rows.append((k_s, k_o, float(np.hypot(*(ro.x[-1, :2] - b))), k_p))
        paths.append((a, b, rs, ro))
    ks = np.array([r[0] for r in rows])
    ko = np.array([r[1] for r in rows])
    kp = np.array([r[3] for r in rows])
    wins = int(np.sum(ks > ko))
    claims = [
        Claim(
            "Figs. 7.6–7.7: the straight line has a larger condition number κ than the "
            "oscillatory policy (7.18), for all ten start/goal pairs",
            f"κ_straight > κ_oscillatory in {pairs} of {pairs}",
            f"{wins} of {pairs}; median κ {np.median(ks):.3g} (straight) against "
            f"{np.median(ko):.3g} (oscillatory); ratios "
            f"{np.round(ks / ko, 2).tolist()}; oscillatory paths end "
            f"{np.median([r[2] for r in rows]):.2f} m (median) from the goal. With (7.18) as "
            f"printed (zero-mean u1, same duration): κ_straight > κ_printed in "
            f"{int(np.sum(ks > kp))} of {pairs}, median κ_printed {np.median(kp):.3g}",
            wins == pairs,
            "Not reproduced with these choices: the comparison is decided by the choices the "
            "text leaves open (speeds, aggregate, sensors). "
            f"κ = sqrt(λmax/λmin) of the observability Gramian of (x, y, θ) over the whole path "
            f"(Fisher information with R = I: the sum of J_kᵀJ_k every {dt:g} s; pointwise dO "
            "has κ = ∞ where u1 = 0 and depends on the speed, so both policies have the same "
            f"mean speed {speed:g} m/s and duration |goal − start|/speed). Straight: u1 = "
            f"{speed:g}, u2 = 0, aimed at the goal; (7.18): u1 = {speed:g} + 0.1 cos {omega:g}t "
            f"(the printed u1 has zero mean), u2 = (π/8) sin {omega:g}t, started with the "
            f"heading set back by π/(8ω). Room {room_size:g} × {room_size:g}, sensors "
            f"{_angles(SENSORS)}, pairs uniform in [{lo:g}, {hi:g}]², seed {seed}.",
        )
    ]
    # κ of the pointwise Lie matrix is not scale-free in u1 (one sensor, local model (7.3))
    S = local_model(np.pi / 4)
    kap = {}
    for v in (0.01, 0.1, 1.0):
        A = np.asarray(lie.rank_at(S, [1.0, 0.3], [v, 0.0], order=1).matrix, dtype=float)
        sv = np.linalg.svd(A, compute_uv=False)
        kap[v] = float(sv[0] / sv[-1])
    claims.append(
        Claim(
            "Figs. 7.6–7.7 (measure): κ = sqrt(λmax/λmin) of the Lie-algebra observability "
            "matrix compares paths",
            "a speed-independent measure of the path",
            "κ of [dz; dL_f z] at d = 1, θ = 0.3, ε = π/4, u2 = 0: "
            + ", ".join(f"{k:.4g} at u1 = {v:g}" for v, k in kap.items()),
            None,
            "Every row carries u1, so κ is infinite where u1 = 0 (twice per period of (7.18)) and "
            "changes non-monotonically with the speed: a comparison needs a fixed speed and an "
            "aggregate, stated above.",
        )
    )
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    draw_world(ax, room)
    for i, (a, b, rs, ro) in enumerate(paths):
        ax.plot(rs.x[:, 0], rs.x[:, 1], "C0-", lw=1, label="straight" if i == 0 else None)
        ax.plot(
            ro.x[:, 0], ro.x[:, 1], "C3-", lw=0.8, label="oscillatory (7.18)" if i == 0 else None
        )
        ax.plot(*a, "k*", ms=8)
        ax.plot(*b, "ko", ms=4, mfc="none")
    ax.legend(fontsize=8)
    ax.set_title("Fig. 7.6: ten start (*) / goal (o) pairs", fontsize=9)
    save_figure(fig, out / "ch7_fig_7_6.png")
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    idx = np.arange(1, pairs + 1)
    ax.semilogy(idx, ks, "C0o-", label="straight")
    ax.semilogy(idx, ko, "C3s-", label="oscillatory (7.18)")
    ax.set(xlabel="start/goal pair", ylabel="κ of the path's Gramian")
    ax.legend(fontsize=8)
    ax.set_title("Fig. 7.7: condition number along each path", fontsize=9)
    save_figure(fig, out / "ch7_fig_7_7.png")
    return claims


# -- Section 7.3: sensor placement --------------------------------------------------------------


def _configs(rng: np.random.Generator, random_per_count: int) -> dict[str, tuple[float, ...]]:
    out: dict[str, tuple[float, ...]] = {
        "1/side symmetric (±π/2)": (np.pi / 2, -np.pi / 2),
        "2/side symmetric (±π/4, ±3π/4)": SENSORS,
        "3/side symmetric (±π/4, ±π/2, ±3π/4)": (*SENSORS, np.pi / 2, -np.pi / 2),
    }
    for m in (1, 2, 3):
        for j in range(random_per_count):
            left = rng.uniform(0.1, np.pi - 0.1, m)
            right = -rng.uniform(0.1, np.pi - 0.1, m)
            out[f"{m}/side random #{j}"] = tuple(np.r_[left, right])
    return out


def sensor_placement(
    out: str | Path,
    *,
    room_size: float = 4.0,
    poses: int = 40,
    random_per_count: int = 8,
    window: float = 3.0,
    dt: float = 0.1,
    speed: float = 0.1,
    R: float = 1e-2,
    full_tol: float = 1e-8,
    admissible: float = 0.95,
    seed: int = 0,
) -> list[Claim]:
    """Section 7.3: Monte Carlo over sensor counts and angles (two symmetric per side enough?).

    Parameters
    ----------
    out : str or Path
        The folder of ``ch7_placement.png``.
    room_size : float, optional
        The square room's side.
    poses : int, optional
        Random poses per configuration (uniform in [0.5, size − 0.5]², heading uniform).
    random_per_count : int, optional
        Random configurations per sensor count per side.
    window, dt : float, optional
        The measurement window (straight motion) and interval.
    speed : float, optional
        The constant speed over the window.
    R : float, optional
        The measurement noise variance.
    full_tol : float, optional
        Full rank: λmin(F) > full_tol · λmax(F).
    admissible : float, optional
        A configuration is admissible when F has full rank at this fraction of the poses.
    seed : int, optional
        The seed.

    Returns
    -------
    list of Claim
    """
    out = Path(out)
    rng = np.random.default_rng(seed)
    room = World.room(room_size, room_size)
    configs = _configs(rng, random_per_count)
    lo, hi = 0.5, room_size - 0.5
    P = np.column_stack(
        [rng.uniform(lo, hi, poses), rng.uniform(lo, hi, poses), rng.uniform(-np.pi, np.pi, poses)]
    )
    results: dict[str, tuple[float, float]] = {}
    for name, eps in configs.items():
        model = OpticFlowRobot(room, eps)
        lmin, full = [], []
        for pose in P:
            F = fisher_information(model, pose, window, dt, R=R, u=[speed, 0.0]).F
            w = np.linalg.eigvalsh(F)
            lmin.append(max(w[0], LMIN_FLOOR))
            full.append(w[0] > full_tol * w[-1])
        results[name] = (float(np.median(np.log10(lmin))), float(np.mean(full)))
    sym = [k for k in results if "symmetric" in k]

    def score(v: tuple[float, float]) -> str:
        floor = np.log10(LMIN_FLOOR)
        return (
            f"{v[0]:.2f}"
            if v[0] > floor + 0.01
            else f"{floor:g} (the floor: rank deficient at most poses)"
        )

    two = results["2/side symmetric (±π/4, ±3π/4)"]
    one = results["1/side symmetric (±π/2)"]
    best_random = {
        m: max(v[0] for k, v in results.items() if k.startswith(f"{m}/side random"))
        for m in (1, 2, 3)
    }
    adm = {
        m: np.mean(
            [v[1] >= admissible for k, v in results.items() if k.startswith(f"{m}/side random")]
        )
        for m in (1, 2, 3)
    }
    claims = [
        Claim(
            "Section 7.3: Monte Carlo over sensor angles and counts finds a symmetric "
            "configuration with two sensors per side admissible",
            "two symmetric sensors per side suffice",
            f"2/side symmetric: full rank at {100 * two[1]:.0f}% of {poses} poses, median "
            f"log10 λmin(F) = {two[0]:.2f}; 1/side (±π/2): {100 * one[1]:.0f}%, "
            f"{one[0]:.2f}; "
            + "; ".join(
                f"{k.split(' (')[0]}: {100 * results[k][1]:.0f}%, {results[k][0]:.2f}"
                for k in sym[2:]
            )
            + "; random configurations admissible: "
            + ", ".join(f"{100 * adm[m]:.0f}% ({m}/side)" for m in (1, 2, 3)),
            two[1] >= admissible,
            f"Measure: the Fisher information F of (x, y, θ) (fixed n = 3, comparable across "
            f"sensor counts, unlike the local model's m + 1 states) from {window:g} s of "
            f"straight motion at {speed:g} m/s sampled every {dt:g} s with R = {R:g}; score "
            f"median over poses of log10 λmin(F), λmin floored at {LMIN_FLOOR:g}; admissible: "
            f"λmin > {full_tol:g}·λmax at "
            f"≥ {100 * admissible:.0f}% of the poses. Room {room_size:g} × {room_size:g}, "
            f"{poses} random poses, {random_per_count} random configurations per count "
            f"(angles uniform in (0.1, π − 0.1) per side), seed {seed}. One sensor per side "
            "fails where both rays see parallel walls (the position along them is invisible). "
            f"Best random median log10 λmin: "
            + ", ".join(f"{m}/side {best_random[m]:.2f}" for m in (1, 2, 3))
            + ". Symmetry matters: random configurations with the same counts are admissible "
            "less often.",
        )
    ]
    # "full position in a rectangular room of known geometry needs at least three sensors":
    # the rank of the instantaneous distance Jacobian ∂d/∂(x, y, θ) (central differences)
    inst = {}
    for name, eps in (
        ("2 sensors (±π/2)", (np.pi / 2, -np.pi / 2)),
        ("3 sensors", SENSORS[:3]),
        ("4 sensors", SENSORS),
    ):
        ranks = []
        for pose in P:
            h = 1e-6
            J = np.column_stack(
                [
                    (room.distances(pose + h * e, eps) - room.distances(pose - h * e, eps))
                    / (2 * h)
                    for e in np.eye(3)
                ]
            )
            sv = np.linalg.svd(J, compute_uv=False)
            ranks.append(int(np.sum(sv > 1e-6 * sv[0])))
        inst[name] = float(np.mean(np.array(ranks) == 3))
    claims.append(
        Claim(
            "Section 7.3: full position in a rectangular room of known geometry needs at least "
            "three sensors",
            "≥ 3 sensors for (x, y, θ) from one set of distances",
            "instantaneous ∂d/∂(x, y, θ) of rank 3 at: "
            + ", ".join(f"{100 * v:.0f}% of the poses ({k})" for k, v in inst.items()),
            inst["2 sensors (±π/2)"] == 0.0 and inst["3 sensors"] > 0.5,
            "Read as fixing (x, y, θ) from the distances of one instant (m rows give rank ≤ m: "
            "necessary trivially); three sensors suffice where their rays meet two "
            "non-parallel walls. With motion, the optic flow over a window carries more: see "
            "the Monte Carlo above (the distances themselves are not measured, Ω = u1 sin ε/d "
            f"is). Sensors {_angles(SENSORS[:3])} for three; the same {poses} poses.",
        )
    )
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for m, c in ((1, "C0"), (2, "C1"), (3, "C2")):
        pts = [v for k, v in results.items() if k.startswith(f"{m}/side random")]
        ax.scatter(
            [p[1] for p in pts], [p[0] for p in pts], color=c, alpha=0.6, label=f"{m}/side random"
        )
    for k in sym:
        v = results[k]
        ax.scatter(
            [v[1]], [v[0]], marker="*", s=160, edgecolor="k", label=k.replace(" symmetric", " sym.")
        )
    ax.axvline(admissible, color="k", lw=0.6, ls="--")
    ax.set(xlabel="fraction of poses with full rank", ylabel="median log10 λmin(F)")
    ax.legend(fontsize=7)
    ax.set_title("Section 7.3: sensor placement Monte Carlo", fontsize=9)
    save_figure(fig, out / "ch7_placement.png")
    return claims


EXPERIMENTS = {
    "theorems-13-14": theorems,
    "figs-7-4-7-5": tunnel,
    "figs-7-6-7-7": room_paths,
    "figs-7-8-7-10": conflict,
    "placement-7-3": sensor_placement,
}
