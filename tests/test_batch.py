"""Batches of initial states and parameters (obsrs.batch) and the executor path.

Every batched result is compared bitwise with the single calls it stands for, and the
executor path bitwise with the serial batch.
"""

from __future__ import annotations

import pickle
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import obsrs
from obsrs.batch import chunk_slices, chunks_for, param_matrix

T, DT, EPS = 1.0, 1e-2, 1e-3


@pytest.fixture(scope="module")
def closed_loop():
    s = obsrs.System("x1 x2", ["x1**2/2 + x2 + exp(x2)*u1", "x1**2"], ["x1"], inputs="u1")
    return s.closed_loop({"u1": "-x1**2 / (2*exp(x2))"})


@pytest.fixture(scope="module")
def pendulum():
    return obsrs.System(
        "q w", ["w", "-k*sin(q) - c*w + u"], ["q"], inputs="u", params={"k": 2.0, "c": 0.1}
    )


def _states(b, n, seed=0):
    return np.random.default_rng(seed).uniform(-0.5, 0.5, (b, n))


def _same(a, b):
    assert a.shape == b.shape
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_observability_batch_members_are_the_single_calls(closed_loop, method):
    x0 = _states(7, 2)
    Ws = obsrs.empirical_observability_gramian(
        closed_loop, x0, T, DT, eps=EPS, method=method, split=True, running=True
    )
    assert Ws.batch == 7 and Ws.primary == "running_split"
    assert Ws.W.shape == (7, 2, 2) and Ws.split.shape == (7, 1, 2, 2)
    assert Ws.running.shape == (7, len(Ws.t), 2, 2)
    for b in range(7):
        one = obsrs.empirical_observability_gramian(
            closed_loop, x0[b], T, DT, eps=EPS, method=method, split=True, running=True
        )
        m = Ws.member(b)
        for field in ("W", "split", "running", "running_split"):
            _same(getattr(m, field), getattr(one, field))
        assert m.batch is None and m.labels == one.labels


def test_params_per_member_are_the_with_params_calls(pendulum):
    x0 = _states(5, 2, seed=3)
    ks = np.linspace(0.5, 3.0, 5)
    u = obsrs.Signal(np.arange(0, 1.2, 0.05), np.sin(np.arange(0, 1.2, 0.05) * 7))
    Ws = obsrs.empirical_observability_gramian(pendulum, x0, T, DT, u=u, params={"k": ks})
    Wc = obsrs.empirical_controllability_gramian(pendulum, x0, T, DT, u=u, params={"k": ks})
    Wl = obsrs.local_observability_gramian(pendulum, x0, T, DT, u=u, params={"k": ks})
    sim = obsrs.simulate(pendulum, x0, T, DT, u=u, params={"k": ks})
    for b, k in enumerate(ks):
        sb = pendulum.with_params(k=k)
        _same(Ws[b], obsrs.empirical_observability_gramian(sb, x0[b], T, DT, u=u))
        _same(Wc[b], obsrs.empirical_controllability_gramian(sb, x0[b], T, DT, u=u))
        _same(Wl[b], obsrs.local_observability_gramian(sb, x0[b], T, DT, u=u))
        _same(sim.x[:, b], obsrs.simulate(sb, x0[b], T, DT, u=u).x)
    # one x0 with a parameter sweep: the identifiability case
    sweep = obsrs.empirical_observability_gramian(pendulum, x0[0], T, DT, params={"k": ks})
    assert sweep.batch == 5
    _same(
        sweep[2], obsrs.empirical_observability_gramian(pendulum.with_params(k=ks[2]), x0[0], T, DT)
    )
    # a (B, q) array in the order of system.params
    arr = np.column_stack([ks, np.full(5, 0.1)])
    _same(obsrs.empirical_observability_gramian(pendulum, x0, T, DT, u=u, params=arr), Ws)


def test_batch_against_the_exact_linear_gramian():
    # ẋ = −a x, y = x: W = (1 − e^{−2aT}) / (2a) per member, for a per member as a parameter
    s = obsrs.System("x", ["-a*x"], ["x"], params={"a": 1.0})
    a = np.array([0.5, 1.0, 2.0])
    W = obsrs.empirical_observability_gramian(s, np.zeros((3, 1)), 2.0, 1e-3, params={"a": a})
    np.testing.assert_allclose(W[:, 0, 0], (1 - np.exp(-4.0 * a)) / (2 * a), rtol=1e-5)


def test_batch_result_pickles_and_channels(closed_loop):
    Ws = obsrs.empirical_observability_gramian(closed_loop, _states(3, 2), T, DT, split=True)
    again = pickle.loads(pickle.dumps(Ws))
    _same(again.W, Ws.W)
    assert again.batch == 3
    assert Ws.channel("y0").shape == (3, 2, 2)
    with pytest.raises(ValueError, match="not a batch"):
        Ws.member(0).member(0)
    with pytest.raises(IndexError, match="out of range"):
        Ws.member(3)


def test_bad_batches_are_clear_errors(closed_loop, pendulum):
    with pytest.raises(ValueError, match=r"x0 has shape \(3, 3\)"):
        obsrs.empirical_observability_gramian(closed_loop, np.zeros((3, 3)), T, DT)
    with pytest.raises(ValueError, match="not finite"):
        obsrs.empirical_observability_gramian(closed_loop, [[0.0, np.nan]], T, DT)
    with pytest.raises(ValueError, match="System with parameters"):
        obsrs.empirical_observability_gramian(closed_loop, np.zeros((2, 2)), T, DT, params=[[1]])
    with pytest.raises(ValueError, match="unknown parameters"):
        obsrs.empirical_observability_gramian(pendulum, [0.0, 0.0], T, DT, params={"m": [1.0]})
    with pytest.raises(ValueError, match=r"expected \(B, 2\)"):
        obsrs.empirical_observability_gramian(pendulum, [0.0, 0.0], T, DT, params=[[1, 2, 3]])
    with pytest.raises(ValueError, match="3 rows for a batch of 2"):
        obsrs.simulate(pendulum, np.zeros((2, 2)), T, DT, params=np.ones((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        obsrs.simulate(pendulum, np.zeros((1, 2)), T, DT, params={"k": [np.inf]})
    with pytest.raises(TypeError, match="submit"):
        obsrs.empirical_observability_gramian(closed_loop, np.zeros((2, 2)), T, DT, executor=3)
    with pytest.raises(ValueError, match="rk4"):
        obsrs.simulate(
            closed_loop, np.zeros((2, 2)), T, DT, method="dopri5", executor=ThreadPoolExecutor(1)
        )


def test_chunks():
    assert [s.stop - s.start for s in chunk_slices(10, 4)] == [3, 3, 2, 2]
    assert chunk_slices(2, 5) == [slice(0, 1), slice(1, 2)]
    assert chunks_for(10, 1.0) == 1
    assert chunks_for(10, 1e9) == 10
    s = obsrs.System("x", ["-k*x"], ["x"], params={"k": 1.0})
    assert param_matrix(s, None, 3) is None
    np.testing.assert_array_equal(param_matrix(s, [2.0], 3), [[2.0], [2.0], [2.0]])


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_thread_executor_is_bitwise_the_serial_batch(closed_loop, pendulum, method, monkeypatch):
    monkeypatch.setattr(obsrs.batch, "CHUNK_SECONDS", 1e-9)  # many small chunks
    x0 = _states(9, 2, seed=5)
    with ThreadPoolExecutor(2) as ex:
        for f in (obsrs.empirical_observability_gramian, obsrs.local_observability_gramian):
            serial = f(closed_loop, x0, T, DT, method=method, running=True)
            chunked = f(closed_loop, x0, T, DT, method=method, running=True, executor=ex)
            _same(chunked.running, serial.running)
        ks = np.linspace(1, 2, 9)
        serial = obsrs.empirical_controllability_gramian(pendulum, x0, T, DT, params={"k": ks})
        chunked = obsrs.empirical_controllability_gramian(
            pendulum, x0, T, DT, params={"k": ks}, executor=ex
        )
        _same(chunked, serial)
        if method == "rk4":
            serial = obsrs.simulate(pendulum, x0, T, DT, params={"k": ks})
            chunked = obsrs.simulate(pendulum, x0, T, DT, params={"k": ks}, executor=ex)
            _same(chunked.x, serial.x)


def test_integration_error_from_a_task_reaches_the_caller(monkeypatch):
    monkeypatch.setattr(obsrs.batch, "CHUNK_SECONDS", 1e-9)
    s = obsrs.System("x", ["x**2"], ["x"])
    with ThreadPoolExecutor(2) as ex, pytest.raises(obsrs.IntegrationError):
        obsrs.empirical_observability_gramian(s, [[0.1], [2.0], [0.2]], 2.0, 0.01, executor=ex)


@pytest.mark.parametrize("what", ["gramian", "simulate"])
def test_integration_error_from_a_chunk_names_the_lane_of_the_whole_batch(monkeypatch, what):
    # one member per chunk; member 3 (x0 = 3) escapes first: its lane is the serial call's
    monkeypatch.setattr(obsrs.batch, "CHUNK_SECONDS", 1e-9)
    s = obsrs.System("x", ["x**2"], ["x"])
    x0 = [[0.1], [0.2], [0.3], [3.0], [0.4]]

    def run(**kw):
        if what == "gramian":
            return obsrs.empirical_observability_gramian(s, x0, 1.0, 0.01, **kw)
        return obsrs.simulate(s, x0, 1.0, 0.01, **kw)

    with pytest.raises(obsrs.IntegrationError) as serial:
        run()
    with ThreadPoolExecutor(2) as ex, pytest.raises(obsrs.IntegrationError) as chunked:
        run(executor=ex)
    assert serial.value.lane == (6 if what == "gramian" else 3)
    assert chunked.value.lane == serial.value.lane
    assert chunked.value.time == serial.value.time
    assert str(chunked.value) == str(serial.value)


def test_codistribution_along_a_batch_is_the_single_calls(pendulum):
    from obsrs.lie import codistribution_along

    x0 = _states(3, 2, seed=7)
    ks = [1.0, 2.0, 3.0]
    many = codistribution_along(pendulum, x0, 1.0, 0.05, u=0.3, params={"k": ks})
    assert isinstance(many, list) and len(many) == 3
    for b, k in enumerate(ks):
        one = codistribution_along(pendulum.with_params(k=k), x0[b], 1.0, 0.05, u=0.3)
        np.testing.assert_array_equal(many[b].truncated, one.truncated)
        np.testing.assert_array_equal(many[b].kappa, one.kappa)
    plain = codistribution_along(pendulum, x0, 1.0, 0.05, u=0.3)
    np.testing.assert_array_equal(
        plain[1].abs_det, codistribution_along(pendulum, x0[1], 1.0, 0.05, u=0.3).abs_det
    )


def test_a_forking_process_pool_is_refused(closed_loop):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ex = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))
    with pytest.raises(ValueError, match="spawn"):
        obsrs.empirical_observability_gramian(closed_loop, np.zeros((2, 2)), T, DT, executor=ex)
    ex.shutdown()
