"""Batched integration against closed forms and SciPy."""

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import obsrs


def pendulum():
    return obsrs.System("q w", ["w", "-sin(q) - c*w + u"], ["q"], inputs="u", params={"c": 0.1})


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_nonlinear_trajectory_matches_scipy(method):
    s = pendulum()
    x0 = [1.0, 0.0]
    r = s.simulate(x0, 5.0, 0.01, u=0.2, method=method, rtol=1e-10, atol=1e-12)
    ref = solve_ivp(
        lambda t, x: [x[1], -np.sin(x[0]) - 0.1 * x[1] + 0.2],
        (0, 5),
        x0,
        t_eval=r.t,
        rtol=1e-12,
        atol=1e-12,
    )
    np.testing.assert_allclose(r.x, ref.y.T, atol=1e-8)
    np.testing.assert_allclose(r.y[:, 0], ref.y[0], atol=1e-8)


def test_batch_equals_single_runs():
    s = pendulum()
    x0 = np.array([[1.0, 0.0], [0.5, -0.3], [-2.0, 1.0]])
    batch = s.simulate(x0, 2.0, 0.01)
    assert batch.x.shape == (201, 3, 2)
    for k in range(3):
        single = s.simulate(x0[k], 2.0, 0.01)
        np.testing.assert_array_equal(batch.x[:, k], single.x)


def test_sampled_inputs_zoh_and_linear():
    # ẋ = u, x(0) = 0: the integral of the input
    s = obsrs.System("x", ["u"], ["x"], inputs="u")
    times = np.array([0.0, 1.0, 2.0])
    values = np.array([1.0, -1.0, 3.0])
    zoh = s.simulate([0.0], 3.0, 0.1, u=obsrs.Signal(times, values, "zoh"))
    assert zoh.y[10, 0] == pytest.approx(1.0, abs=1e-12)
    assert zoh.y[20, 0] == pytest.approx(0.0, abs=1e-12)
    assert zoh.y[30, 0] == pytest.approx(3.0, abs=1e-12)
    lin = s.simulate([0.0], 2.0, 0.1, u=obsrs.Signal(times, values, "linear"))
    # ∫0^1 (1 - 2t) dt = 0 ; ∫1^2 (-1 + 4(t-1)) dt = 1
    assert lin.y[10, 0] == pytest.approx(0.0, abs=1e-12)
    assert lin.y[20, 0] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_callable_input_equals_closed_loop(method):
    s = obsrs.System("x1 x2", ["x2", "u"], ["x1"], inputs="u")
    law = s.closed_loop({"u": "-2*x1 - 3*x2"})
    a = law.simulate([1.0, 0.0], 3.0, 0.01, method=method)
    calls = []

    def feedback(t, x):
        calls.append(x.shape)
        return -2 * x[:, 0:1] - 3 * x[:, 1:2]

    b = s.simulate([1.0, 0.0], 3.0, 0.01, u=feedback, method=method)
    np.testing.assert_allclose(a.x, b.x, atol=1e-12)
    assert calls[0] == (1, 2)
    # closed form: x1 = 2e^{-t} - e^{-2t}
    np.testing.assert_allclose(a.y[:, 0], 2 * np.exp(-a.t) - np.exp(-2 * a.t), atol=1e-8)


def test_callable_errors_propagate():
    s = obsrs.System("x", ["u"], ["x"], inputs="u")

    def bad(t, x):
        raise KeyError("boom")

    with pytest.raises(KeyError, match="boom"):
        s.simulate([0.0], 1.0, 0.1, u=bad)
    with pytest.raises(ValueError, match="returned shape"):
        s.simulate([0.0], 1.0, 0.1, u=lambda t, x: np.zeros(3))


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_divergence_raises_integration_error_with_time_and_lane(method):
    s = obsrs.System("x", ["x**2"], ["x"])
    with pytest.raises(obsrs.IntegrationError, match=r"lane 1") as info:
        s.simulate([[0.1], [1.0]], 3.0, 1e-3, method=method)
    msg = str(info.value)
    t = float(msg.split("t = ")[1].split()[0])
    assert 0.9 < t < 1.1
    assert "shorter horizon" in msg
    assert ("smaller step dt" in msg) == (method == "rk4")
    assert "smaller eps" not in msg  # a plain simulation has no eps to change
    assert (info.value.lane, info.value.state) == (1, 0)
    assert 0.9 < info.value.time < 1.1
    assert isinstance(info.value, RuntimeError)


def test_input_errors():
    s = pendulum()
    with pytest.raises(ValueError, match=r"x0 has shape \(3,\)"):
        s.simulate([1.0, 2.0, 3.0], 1.0, 0.1)
    with pytest.raises(ValueError, match="x0 is not finite"):
        s.simulate([np.nan, 0.0], 1.0, 0.1)
    with pytest.raises(ValueError, match="t_final: must be positive"):
        s.simulate([0.0, 0.0], -1.0, 0.1)
    with pytest.raises(ValueError, match="dt: must be positive"):
        s.simulate([0.0, 0.0], 1.0, 0.0)
    with pytest.raises(ValueError, match="unknown method"):
        s.simulate([0.0, 0.0], 1.0, 0.1, method="euler")
    with pytest.raises(ValueError, match=r"constant u has shape \(2,\)"):
        s.simulate([0.0, 0.0], 1.0, 0.1, u=[1.0, 2.0])
    with pytest.raises(ValueError, match="increase"):
        s.simulate([0.0, 0.0], 1.0, 0.1, u=obsrs.Signal([0.0, 0.0], [1.0, 2.0]))
    with pytest.raises(ValueError, match="rtol"):
        s.simulate([0.0, 0.0], 1.0, 0.1, method="dopri5", rtol=-1)
    with pytest.raises(ValueError, match="no inputs"):
        obsrs.System("x", ["-x"], ["x"]).simulate([0.0], 1.0, 0.1, u=1.0)


def test_native_linear_model_matches_expm():
    from scipy.linalg import expm

    A = np.array([[-1.0, 2.0], [-2.0, -0.5]])
    m = obsrs.models.linear(A, np.zeros((2, 1)), np.eye(2))
    r = m.simulate([1.0, 0.0], 2.0, 0.01)
    np.testing.assert_allclose(r.x[-1], expm(A * 2.0) @ [1.0, 0.0], atol=1e-9)


def test_threads_do_not_change_results():
    code = (
        "import numpy as np, obsrs\n"
        "n=64\n"
        "A=-np.eye(n)+0.4*np.eye(n,k=1)-0.3*np.eye(n,k=-1)\n"
        "m=obsrs.models.tanh_network(A, None, np.eye(n)[::3])\n"
        "W=obsrs.empirical_observability_gramian(m, 0.1*np.ones(n), 1.0, 0.01, method='dopri5')\n"
        "print(W.tobytes().hex())\n"
    )
    outs = []
    for threads in ("1", "2"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        res = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        outs.append(res.stdout)
    assert outs[0] == outs[1]


def test_run_spec_is_validated_once_in_rust_with_its_names_from_rust():
    from obsrs import _obscore
    from obsrs.simulation import METHODS, run_spec

    assert METHODS == _obscore.METHODS == ("rk4", "dopri5")
    assert set(_obscore.HOLDS) < set(_obscore.INPUT_KINDS)
    s = pendulum()
    with pytest.raises(ValueError, match='unknown method "euler"; choose one of rk4, dopri5'):
        run_spec(s, 1.0, 0.1, method="euler")
    with pytest.raises(ValueError, match="unknown input kind.*none, constant, zoh"):
        _obscore.RunSpec(1.0, 0.1, u_kind="spline")
    with pytest.raises(ValueError, match="substeps: must be at least 1, got -2"):
        run_spec(s, 1.0, 0.1, substeps=-2)
    with pytest.raises(ValueError, match="max_steps"):
        run_spec(s, 1.0, 0.1, method="dopri5", max_steps=0)
    with pytest.raises(ValueError, match="t_final and dt, or the output times"):
        _obscore.RunSpec(1.0)
    spec = run_spec(s, 1.0, 0.5, u=obsrs.Signal([0.0, 1.0], [0.0, 1.0], hold="linear"))
    assert (spec.method, spec.u_kind) == ("rk4", "linear")
    np.testing.assert_array_equal(spec.t, [0.0, 0.5, 1.0])
    # the defaults of the Python signatures are the Rust table's
    import inspect

    params = inspect.signature(obsrs.simulate).parameters
    for name in ("method", "rtol", "atol", "substeps", "max_steps"):
        assert params[name].default == _obscore.DEFAULTS[name], name


# -- zero-order-hold inputs: RK4 substeps and Dormand–Prince breakpoints (issue reproducers) --
_DTS = [0.02, 0.03, 0.07, 0.1, 1 / 3]


@pytest.mark.parametrize("dt", _DTS)
@pytest.mark.parametrize("substeps", range(1, 11))
def test_rk4_substeps_hold_the_sample_over_the_step(dt, substeps):
    # x' = u with u sampled every dt on the grid: RK4 is exact for a held input
    s = obsrs.System("x", ["u"], ["x"], inputs="u")
    t = obsrs.time_grid(2.0, dt)
    vals = np.cos(7.0 * np.arange(t.size))
    r = obsrs.simulate(s, [0.0], 2.0, dt, u=obsrs.Signal(t, vals), substeps=substeps)
    exact = np.concatenate([[0.0], np.cumsum(vals[:-1] * np.diff(t))])
    np.testing.assert_allclose(r.x[:, 0], exact, rtol=0, atol=1e-12)


def _zoh_exact(ts, vals, t):
    # x' = -x + u, x(0) = 0, u held: relax to u_k over each hold interval
    x, out, k = 0.0, [], 0
    for tt in t:
        while k + 1 < ts.size and ts[k + 1] <= tt:
            x = vals[k] + (x - vals[k]) * np.exp(-(ts[k + 1] - ts[k]))
            k += 1
        out.append(vals[k] + (x - vals[k]) * np.exp(-(tt - ts[k])))
    return np.array(out)


@pytest.mark.parametrize("ts", [0.02, 0.03, 0.07])
@pytest.mark.parametrize("dt", [0.01, 0.02, 0.1 / 3])
def test_dopri5_steps_to_the_samples_of_a_held_input(ts, dt):
    s = obsrs.System("x", ["-x + u"], ["x"], inputs="u")
    times = np.arange(0, 1.2, ts)
    vals = np.sin(3.0 * np.arange(times.size)) + np.arange(times.size) / 7
    r = obsrs.simulate(s, [0.0], 1.0, dt, u=obsrs.Signal(times, vals), method="dopri5")
    err = np.abs(r.x[:, 0] - _zoh_exact(times, vals, r.t)).max()
    assert err < 1e-8  # was ~1e-6 with steps across the jumps
