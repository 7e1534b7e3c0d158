"""obsrs.robot: the optic-flow robot of Chapter 7 (local model, walls, ray casting, control)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import sympy as sp

from obsrs import System, lie
from obsrs.robot import (
    FixedSensorAvoidance,
    OpenLoop,
    OpticFlowRobot,
    RotatingSensorAvoidance,
    World,
    avoidance_turn,
    local_model,
    ray_cast_numpy,
    simulate_robot,
    wrap_angle,
)

u1 = sp.Symbol("u1")


def zero(M: sp.Matrix) -> bool:
    return all(sp.simplify(e) == 0 for e in M)


# ------------------------------------------------------------------------------------------------
# Theorem 13 on the local model (7.3) (moved here from tests/test_lie.py with the builder)
# ------------------------------------------------------------------------------------------------


def test_theorem13_bracket_and_rows_79():
    S = local_model(0.4)
    d1, th = S.states
    e1 = S.param_symbols[0]
    f1 = S.input_fields[:, 0]
    f2 = S.input_fields[:, 1]
    br = lie.lie_bracket(f1, f2, S.states)
    g0 = sp.cos(th) / sp.cos(th + e1)
    assert zero(br - sp.Matrix([-sp.diff(g0, th), 0]))  # (7.6)
    z1 = S.h[0]
    g2 = -u1 * sp.sin(e1) / d1**2
    rows = sp.Matrix(
        [z1, lie.lie_derivative(z1, f1, S.states), (sp.Matrix([z1]).jacobian([d1, th]) * br)[0]]
    ).jacobian([d1, th])
    g1 = br[0]
    expected = sp.Matrix(
        [
            [g2, 0],
            [g0 * sp.diff(g2, d1), g2 * sp.diff(g0, th)],
            [g1 * sp.diff(g2, d1), g2 * sp.diff(g1, th)],
        ]
    )
    assert zero(rows - expected)  # (7.9)
    # g1 = -sin(e)/cos^2(th + e): never zero when sin(e) != 0, so "[f1, f2] != 0" is automatic
    assert sp.simplify(g1 + sp.sin(e1) / sp.cos(th + e1) ** 2) == 0


@pytest.mark.parametrize("sensors", [1, 2, 3])
def test_theorem13_observable_iff_eps_nonzero_and_u1_nonzero(sensors):
    eps = (0.4, -0.7, 1.2)[:sensors]
    S = local_model(eps)
    n = sensors + 1
    assert lie.generic_rank(S, seed=6).rank == n  # generic eps and inputs
    assert lie.generic_rank(S, params="values", seed=6).rank == n
    x = [1.3, 0.2] + [0.8 + 0.3 * i for i in range(sensors - 1)]
    assert lie.rank_at(S, x, [1.0, 0.0]).rank == n  # u1 != 0, no turning, no bracket
    assert lie.rank_at(S, x, [1.0, 0.5]).rank == n
    # u1 = 0: every output vanishes identically, so no bracket can help (the "or [f1, f2] != 0"
    # alternative of the theorem needs u1 != 0 too, since g2 in (7.8) carries the factor u1)
    assert lie.rank_at(S, x, [0.0, 0.5]).rank == 0
    e1 = S.param_symbols[0]
    for bad in (sp.S.Zero, sp.pi):  # exact: the float pi has sin(pi) = 1.2e-16, rank n
        Sb = System(
            S.states,
            S.f.subs(e1, bad),
            S.h.subs(e1, bad),
            inputs=S.inputs,
            params=dict(list(S.params.items())[1:]),
        )
        # d1 then enters only through z1 = 0: with other sensors theta stays observable
        assert lie.rank_at(Sb, x, [1.0, 0.5]).rank == (n - 1 if sensors > 1 else 0)
    Sb = S.with_params(e1=0.0)
    with pytest.warns(lie.SpecialParametersWarning, match="e1 = 0"):
        gb = lie.generic_rank(Sb, params="values", seed=6)
    assert gb.rank == (n - 1 if sensors > 1 else 0)
    assert gb.generic_params_rank == n  # at generic eps the rank is full again


def test_local_model_shapes_and_bad_input():
    S = local_model(0.3, rotating=True)
    assert [str(s) for s in S.states] == ["eps", "d", "th"] and S.n_inputs == 3
    with pytest.raises(ValueError, match=r"sensor_angles\[1\] = 0.0.*identically zero"):
        local_model([0.5, 0.0])
    with pytest.raises(ValueError, match="identically zero"):
        local_model(np.pi)
    with pytest.raises(ValueError, match="one sensor"):
        local_model([0.1, 0.2], rotating=True)
    with pytest.raises(ValueError, match="at least one"):
        local_model([])


# ------------------------------------------------------------------------------------------------
# Ray casting against hand geometry and the NumPy reference
# ------------------------------------------------------------------------------------------------


def test_ray_casts_against_hand_geometry():
    # the slanted wall x + y = 3 between (3, 0) and (0, 3), seen from the origin at angle phi:
    # d = 3 / (cos phi + sin phi)
    w = World([[3.0, 0.0, 0.0, 3.0]])
    phi = np.array([0.0, 0.3, np.pi / 4, 1.2, np.pi / 2])
    d = w.distances([0.0, 0.0, 0.0], phi)
    np.testing.assert_allclose(d, 3.0 / (np.cos(phi) + np.sin(phi)), rtol=1e-14)
    # heading and sensor angle add: heading 0.5, sensor 0.7 looks along 1.2
    assert w.distances([0.0, 0.0, 0.5], [0.7])[0] == pytest.approx(3 / (np.cos(1.2) + np.sin(1.2)))
    # beyond the segment's ends, looking away, or parallel: no hit
    assert np.all(np.isinf(w.distances([0.0, 0.0, 0.0], [-0.3, np.pi, 3 * np.pi / 4 + np.pi])))
    par = World([[0.0, 1.0, 5.0, 1.0]])
    assert np.isinf(par.distances([0.0, 1.0, 0.0], [0.0])[0])
    # a room: the nearest of several walls, and its index
    room = World.room(4.0, 3.0, obstacles=[[2.0, 0.5, 2.0, 2.5]])
    d, k = room.hits([1.0, 1.0, 0.0], [0.0, np.pi / 2, np.pi, -np.pi / 2, np.arctan2(2, 3)])
    np.testing.assert_allclose(d[:4], [1.0, 2.0, 1.0, 1.0])
    assert list(k[:4]) == [4, 2, 3, 0]
    assert d[4] == pytest.approx(np.hypot(1.0, 2.0 / 3.0))  # hits the obstacle at (2, 5/3)
    # optic flow (7.4)
    om = room.optic_flow([1.0, 1.0, 0.0], 0.2, [np.pi / 2, -np.pi / 2])
    np.testing.assert_allclose(om, [0.2 / 2.0, -0.2 / 1.0])


def test_rust_ray_casting_matches_numpy_on_random_poses():
    rng = np.random.default_rng(3)
    room = World.room(5.0, 4.0, obstacles=[[1.0, 1.0, 2.0, 3.0], [3.0, 2.0, 4.5, 2.5]])
    poses = np.column_stack(
        [rng.uniform(0.1, 4.9, 400), rng.uniform(0.1, 3.9, 400), rng.uniform(-np.pi, np.pi, 400)]
    )
    angles = np.array([0.4, -0.4, 2.0, -2.5, 3.0])
    d = room.distances(poses, angles)
    ref = ray_cast_numpy(room.walls, poses[:, :2], poses[:, 2:3] + angles)
    np.testing.assert_allclose(d, ref, rtol=1e-12)
    # the native model's outputs are the same optic flow, lane by lane
    m = OpticFlowRobot(room, angles)
    sim = m.simulate(poses, 0.1, 0.1, u=[0.3, 0.0])
    np.testing.assert_allclose(sim.y[0], 0.3 * np.sin(angles) / ref, rtol=1e-12)


def test_local_distance_rate_against_world_finite_differences():
    # top wall y = W; the local model's theta is the heading from the normal towards the wall,
    # theta = psi - pi/2, so d = D / cos(theta + eps) with D = W - y. Not turning, the world
    # distance changes at -u1 cos(theta)/cos(theta + eps): (7.2) up to its sign convention.
    W, v, eps = 2.0, 0.3, 0.6
    world = World.tunnel(W)
    S = local_model(eps)
    for psi in (0.2, -0.4, 0.9):
        pose = np.array([0.0, 0.7, psi])
        theta = psi - np.pi / 2
        d = world.distances(pose, [eps])[0]
        assert d == pytest.approx((W - 0.7) / np.cos(theta + eps), rel=1e-13)
        f = S.rhs([d, theta], [v, 0.0])
        for u2 in (0.0, 0.4):
            # turning at u2, the exact rate adds d tan(theta + eps) u2, which the model drops
            vel = np.array([v * np.cos(psi), v * np.sin(psi), u2])
            h = 1e-5
            plus = world.distances(pose + h * vel, [eps])[0]
            minus = world.distances(pose - h * vel, [eps])[0]
            exact = -f[0] + d * np.tan(theta + eps) * u2
            assert (plus - minus) / (2 * h) == pytest.approx(exact, rel=1e-7)


# ------------------------------------------------------------------------------------------------
# Conflict resolution: steering sign, wrapping
# ------------------------------------------------------------------------------------------------


def test_conflict_law_steers_away_from_the_nearer_wall():
    world = World.tunnel(2.0)
    eps = np.array([np.pi / 4, -np.pi / 4, 3 * np.pi / 4, -3 * np.pi / 4])
    law = FixedSensorAvoidance(k1=0.0, k2=1.0, k3=0.0, omega=1.0, forward=0.2)
    for y, sign in ((1.7, -1.0), (0.3, 1.0)):  # near the left (top) wall: turn right
        z = world.optic_flow([0.0, y, 0.0], 0.2, eps)[None]
        u = law(0.0, z, eps[None])
        assert np.sign(u[1]) == sign
        # the printed (7.19) with signed angles turns right on both sides
        zr, zl = z[0][eps < 0], z[0][eps > 0]
        printed = np.sum(zr * np.cos(eps[eps < 0] / 2)) - np.sum(zl * np.cos(eps[eps > 0] / 2))
        assert printed < 0
        # with magnitudes on the right it is the implemented law
        magn = np.sum(np.abs(zr) * np.cos(eps[eps < 0] / 2)) - np.sum(zl * np.cos(eps[eps > 0] / 2))
        assert magn == pytest.approx(u[1])
    # closed loop: started near the left wall heading along the tunnel, the robot turns right
    run = simulate_robot(world, [0.0, 1.6, 0.0], 2.0, 0.05, controller=law, sensor_angles=eps)
    assert run.x[-1, 2] < 0 and run.collision is None
    run = simulate_robot(world, [0.0, 0.4, 0.0], 2.0, 0.05, controller=law, sensor_angles=eps)
    assert run.x[-1, 2] > 0


def test_wrapping_into_minus_pi_pi():
    a = np.array([np.pi, -np.pi, 3 * np.pi, 2 * np.pi - 0.3, -2 * np.pi + 0.3, 0.0, 7.0])
    w = wrap_angle(a)
    assert np.all((w > -np.pi) & (w <= np.pi))
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(w[:6], [np.pi, np.pi, np.pi, -0.3, 0.3, 0.0], atol=1e-12)
    # (7.20): a sensor that has turned once around weighs as before the turn
    assert avoidance_turn([0.5], [2 * np.pi - 0.3], 1.0) == pytest.approx(
        avoidance_turn([0.5], [-0.3], 1.0)
    )
    assert -0.5 * np.cos((2 * np.pi - 0.3) / 2) > 0  # unwrapped, the weight changes sign
    law = RotatingSensorAvoidance(U0=0.2, k2=1.0, omega_s=1.0, N=3)
    z, e = np.array([[0.1], [0.2], [0.3], [0.4]]), np.array([[0.5], [1.0], [7.0], [-1.0]])
    u = law(0.0, z, e)
    expect = -np.sum(z[1:, 0] * np.cos(wrap_angle(e[1:, 0]) / 2))
    assert u[1] == pytest.approx(expect) and u[0] == 0.2 and u[2] == 1.0


# ------------------------------------------------------------------------------------------------
# Simulation: collisions and bad input
# ------------------------------------------------------------------------------------------------


def test_collision_is_detected_and_reported():
    world = World.room(4.0, 4.0)
    run = simulate_robot(
        world,
        [1.0, 2.0, 0.0],
        20.0,
        0.1,
        controller=OpenLoop(0.3, 0.0, 0.0, 0.0, 1.0),
        sensor_angles=[np.pi / 2],
        radius=0.05,
    )
    c = run.collision
    assert c is not None and c.wall == 1
    assert c.time == pytest.approx(np.ceil((2.95 / 0.3) / 0.1) * 0.1)
    assert run.t[-1] == pytest.approx(c.time - 0.1) and 3.9 < run.x[-1, 0] <= 3.95  # last safe
    # a step that jumps over a wall (radius 0, large step) is caught as a crossing
    run = simulate_robot(
        world,
        [3.9, 2.0, 0.0],
        5.0,
        1.0,
        controller=OpenLoop(0.5, 0.0, 0.0, 0.0, 1.0),
        sensor_angles=[np.pi / 2],
        radius=0.0,
    )
    assert run.collision.wall == 1 and run.collision.position == pytest.approx((4.0, 2.0))


def test_bad_input_is_a_clear_error():
    room = World.room(4.0, 4.0)
    law = OpenLoop(0.3, 0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="starts inside wall 0"):
        simulate_robot(room, [1.0, 0.01, 0.0], 1.0, 0.1, controller=law, sensor_angles=[1.0])
    with pytest.raises(ValueError, match="identically zero"):
        simulate_robot(room, [1.0, 1.0, 0.0], 1.0, 0.1, controller=law, sensor_angles=[0.0])
    with pytest.raises(ValueError, match="identically zero"):
        OpticFlowRobot(room, [0.5, np.pi])
    with pytest.raises(ValueError, match=r"walls\[1\] has zero length"):
        World([[0.0, 0.0, 1.0, 0.0], [2.0, 2.0, 2.0, 2.0]])
    with pytest.raises(ValueError, match="zero length"):
        __import__("obsrs")._obscore.Dynamics.optic_flow_robot(
            np.zeros((1, 4)), np.array([1.0]), False
        )
    with pytest.raises(ValueError, match="pose0"):
        simulate_robot(room, [1.0, 1.0], 1.0, 0.1, controller=law, sensor_angles=[1.0])
    with pytest.raises(ValueError, match="width"):
        World.room(-1.0, 2.0)
    with pytest.raises(TypeError, match="no_such"):
        simulate_robot(
            room, [1.0, 1.0, 0.0], 1.0, 0.1, controller=law, sensor_angles=[1.0], no_such=1
        )


def test_rotating_sensor_and_pickling():
    world = World.corridor(8.0, 1.5)
    run = simulate_robot(
        world,
        [0.5, 0.75, 0.0, 0.3],
        3.0,
        0.05,
        controller=RotatingSensorAvoidance(U0=0.2, k2=1.0, omega_s=2.0),
        sensor_angles=0.0,
        rotating=True,
        R=1e-4,
        seed=1,
    )
    np.testing.assert_allclose(run.x[:, 3], 0.3 + 2.0 * run.t, atol=1e-12)
    np.testing.assert_allclose(run.eps[:, 0], run.x[:, 3])
    m = run.model
    assert m.n_states == 4 and m.n_inputs == 3
    for k in (0, 10, 30):
        sim = m.simulate(run.x[k], 0.1, 0.1, u=run.u[k])
        np.testing.assert_allclose(sim.y[0], run.omega[k], rtol=1e-12)
    m2 = pickle.loads(pickle.dumps(m))
    assert m2 == m and m2.rotating
    assert pickle.loads(pickle.dumps(world)) == world


# ------------------------------------------------------------------------------------------------
# Theorems 13 and 14
# ------------------------------------------------------------------------------------------------


def test_theorem13_rank_statements():
    from obsrs.robot.theorems import theorem13

    for eps in ([0.4], [0.4, -0.7], [0.4, -0.7, 1.2]):
        r = theorem13(eps)
        assert r.full("u1 != 0, u2 = 0") and r.full("u1 != 0, u2 != 0") and r.full("generic")
        assert r.ranks["u1 = 0"] == 0


def test_theorem14_on_the_local_model():
    from obsrs.robot.theorems import theorem14_local

    r = theorem14_local()
    # (7.16): f1 alone leaves the rotating model at rank 2; any second field makes it 3
    assert r.ranks == {
        "u1 only": 2,
        "u1, u2": 3,
        "u1, u3": 3,
        "u1, u2, u3": 3,
        "u1 = 0": 0,
        "(7.13) omega_s = 0": 2,  # Definition 2 holds without rotation on the literal model
        "(7.13) omega_s != 0": 2,
    }
    # independent reference for (7.13) at omega_s = 0, two Euler steps: the rows are
    # d(u1 sin e / d_k)/d(d0, th0) with d_1 = d0 + dt u1 g0, d_2 = d_1 + dt u1 g0 (theta fixed)
    e, d0, th, dt = 0.3, 1.0, 0.2, 0.1
    g0 = np.cos(th) / np.cos(th + e)
    dg0 = (-np.sin(th) * np.cos(th + e) + np.cos(th) * np.sin(th + e)) / np.cos(th + e) ** 2
    rows = []
    for k in (1, 2):
        dk = d0 + k * dt * g0
        rows.append([-np.sin(e) / dk**2, -np.sin(e) / dk**2 * k * dt * dg0])
    s = np.linalg.svd(np.array(rows), compute_uv=False)
    np.testing.assert_allclose(r.singular_values["(7.13) omega_s = 0"], s, rtol=1e-10)


def test_theorem14_on_the_world_frame_model_in_a_square_room():
    from obsrs.robot.theorems import theorem14_world

    room = World.room(4.0, 4.0)
    r = theorem14_world(room, [1.0, 1.2, 0.3])
    # no rotation, no turning: the ray stays on the top wall, the position along it is invisible
    assert r.ranks == {"omega_s = 0": 2, "omega_s = 2": 3}
    s0 = r.singular_values["omega_s = 0"]
    assert s0[2] < 1e-12 * s0[0]
    # the invisible direction is x (along the top wall): the x column of J vanishes
    from obsrs.estimation import fisher_information

    fi = fisher_information(
        OpticFlowRobot(room, 0.0, rotating=True),
        [1.0, 1.2, 0.3, 0.6],
        3.0,
        0.05,
        R=1.0,
        u=[0.2, 0.0, 0.0],
    )
    assert np.abs(fi.J[:, :, 0]).max() < 1e-9 * np.abs(fi.J[:, :, 1]).max()
    # turning sweeps the fixed sensor across the walls too
    r2 = theorem14_world(room, [1.0, 1.2, 0.3], omega_s=(0.0,), u2=0.8)
    assert r2.ranks["omega_s = 0"] == 3


# ------------------------------------------------------------------------------------------------
# The UKF on the world-frame model
# ------------------------------------------------------------------------------------------------


def _tunnel_run(t_final=20.0):
    eps = [np.pi / 4, -np.pi / 4, 3 * np.pi / 4, -3 * np.pi / 4]
    law = OpenLoop(0.1, 0.05, 0.0, 0.01, 1.0)
    run = simulate_robot(
        World.tunnel(2.0),
        [0.0, 0.8, 0.01],
        t_final,
        0.1,
        controller=law,
        sensor_angles=eps,
        R=1e-2,
        seed=3,
    )
    return eps, run


def test_ukf_matches_the_numpy_filter_loop():
    from obsrs.estimation import ukf
    from obsrs.robot.reference import ukf_numpy

    eps, run = _tunnel_run()
    P0 = np.diag([0.25, 0.09, 0.01])
    rng = np.random.default_rng(0)
    x0 = run.x[0] + rng.multivariate_normal(np.zeros(3), P0, 3)
    Z = run.omega[None] + 0.1 * rng.standard_normal((3, *run.omega.shape))
    f = ukf(run.model, run.t, Z, x0=x0, P0=P0, R=1e-2, u=run.signal(), substeps=2)
    g = ukf_numpy(run.world, eps, run.t, Z, run.u, x0=x0, P0=P0, R=1e-2 * np.eye(4), substeps=2)
    np.testing.assert_allclose(f.x, g["x"], atol=1e-7)
    np.testing.assert_allclose(f.P, g["P"], atol=1e-9)


def test_ukf_along_tunnel_error_is_constant_by_translation_invariance():
    from obsrs.estimation import fisher_information, ukf

    _, run = _tunnel_run()
    P0 = np.diag([0.25, 0.09, 0.01])
    a = ukf(run.model, run.t, run.z, x0=run.x[0], P0=P0, R=1e-2, u=run.signal(), substeps=2)
    for shift in (0.7, -3.0):
        b = ukf(
            run.model,
            run.t,
            run.z,
            x0=run.x[0] + [shift, 0.0, 0.0],
            P0=P0,
            R=1e-2,
            u=run.signal(),
            substeps=2,
        )
        # the initial along-tunnel error is carried unchanged: x̂ shifts by exactly the offset
        np.testing.assert_allclose(b.x - a.x, np.broadcast_to([shift, 0, 0], a.x.shape), atol=1e-7)
        np.testing.assert_allclose(b.P, a.P, atol=1e-11)
    fi = fisher_information(run.model, run.x[0], run.t[-1], 0.1, R=1e-2, u=run.signal())
    assert np.all(fi.F[0] == 0.0) and np.linalg.matrix_rank(fi.F[1:, 1:]) == 2


def test_results_and_handles_pickle():
    from obsrs import _obscore
    from obsrs.robot.theorems import theorem13

    _, run = _tunnel_run(2.0)
    back = pickle.loads(pickle.dumps(run))
    assert back.model == run.model and np.array_equal(back.z, run.z)
    assert back.choices["controller"] == run.choices["controller"]
    h = _obscore.Dynamics.optic_flow_robot(run.world.walls, np.array([0.5, -0.5]), False)
    h2 = pickle.loads(pickle.dumps(h))
    assert h2.kind == "optic_flow_robot" and h2.n_outputs == 2
    r = theorem13(0.4)
    assert pickle.loads(pickle.dumps(r)).ranks == r.ranks


def test_obsrs_robot_is_importable_lazily():
    import obsrs

    assert obsrs.robot.World is World
