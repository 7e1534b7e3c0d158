"""Sweeps on a Dask cluster: a LocalCluster of 2 worker processes on 127.0.0.1.

Few and quick: the cluster starts once for the module. Results are compared bitwise with
the serial run (batched Gramians, placements) or to rounding (the per-sensor Gramians, whose
Gram products are summed by dask.array in another order).
"""

from __future__ import annotations

import re
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

import obsrs

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        protocol="tcp://",
        host="127.0.0.1",
        dashboard_address=None,
    )
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _closed_loop():
    s = obsrs.System("x1 x2", ["x1**2/2 + x2 + exp(x2)*u1", "x1**2"], ["x1"], inputs="u1")
    return s.closed_loop({"u1": "-x1**2 / (2*exp(x2))"})


def test_batched_gramians_on_the_cluster_are_bitwise_serial(client, monkeypatch):
    monkeypatch.setattr(obsrs.batch, "CHUNK_SECONDS", 1e-9)  # one task per few members
    cl = _closed_loop()
    x0 = np.random.default_rng(1).uniform(-0.5, 0.5, (6, 2))
    for method in ("rk4", "dopri5"):
        serial = obsrs.empirical_observability_gramian(cl, x0, 1.0, 1e-2, method=method)
        remote = obsrs.empirical_observability_gramian(
            cl, x0, 1.0, 1e-2, method=method, executor=client
        )
        np.testing.assert_array_equal(remote.W, serial.W)


def test_integration_error_on_a_worker_reaches_the_caller(client, monkeypatch):
    monkeypatch.setattr(obsrs.batch, "CHUNK_SECONDS", 1e-9)
    s = obsrs.System("x", ["x**2"], ["x"])
    with pytest.raises(obsrs.IntegrationError) as info:
        obsrs.empirical_observability_gramian(s, [[0.1], [2.0]], 2.0, 0.01, executor=client)
    assert type(info.value) is obsrs.IntegrationError and info.value.time > 0


def test_sensor_gramians_with_directions_over_workers(client):
    G = nx.erdos_renyi_graph(24, 0.2, seed=2)
    sis = obsrs.network.sis(G, beta=0.05, delta=0.2)
    dirs = list(range(0, 24, 2))
    one = obsrs.network.sensor_gramians(sis, 0.1, 5.0, 0.1, directions=dirs, scales=[1, 2])
    many = obsrs.network.sensor_gramians(
        sis,
        0.1,
        5.0,
        0.1,
        directions=dirs,
        scales=[1, 2],
        executor=client,
        direction_chunks=3,
    )
    assert many.candidates == one.candidates and many.labels == one.labels
    # cross terms between direction groups on different workers are in the result
    np.testing.assert_allclose(many.split, one.split, rtol=1e-12, atol=1e-14 * abs(one.W).max())
    np.testing.assert_allclose(many.W, one.W, rtol=1e-12, atol=1e-14 * abs(one.W).max())
    p1 = obsrs.network.place_sensors(one, 3)
    assert obsrs.network.place_sensors(many, 3).nodes == p1.nodes
    # many placement problems over the workers
    stacks = [one, one.split[:12], one.split[12:]]
    placed = obsrs.network.place_sensors_many(stacks, [3, 2, 2], executor=client)
    assert [p.nodes for p in placed] == [
        obsrs.network.place_sensors(g, r).nodes for g, r in zip(stacks, [3, 2, 2], strict=True)
    ]


def test_readme_cluster_example_runs_on_the_local_cluster(client):
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    block = re.search(r"<!-- cluster-example -->\s*```python\n(.*?)```", text, re.S)
    assert block, "the README's cluster example is marked <!-- cluster-example -->"
    code = block.group(1).replace('Client("scheduler:8786")', "CLIENT")
    env = {"CLIENT": client}
    exec(compile(code, "README.md", "exec"), env)
    assert env["Ws"].batch == env["x0"].shape[0]
