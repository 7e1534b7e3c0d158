"""The strengthened branch and bound of issue 13 against brute force and the plain search.

Ground truth: an independent brute force in NumPy (``itertools`` + ``slogdet``); the Rust side
tests every node bound and every fixing against enumeration of the subtrees.
"""

from __future__ import annotations

import itertools
import math
import pickle

import numpy as np
import pytest

from obsrs import _obscore
from obsrs.network import place_sensors


def gramians(k: int, s: int, q: int, seed: int) -> np.ndarray:
    g = np.random.default_rng(seed).standard_normal((k, s, q))
    return g @ g.transpose(0, 2, 1)


def brute(w: np.ndarray, r: int) -> float:
    best = math.inf
    for sub in itertools.combinations(range(w.shape[0]), r):
        sign, logdet = np.linalg.slogdet(w[list(sub)].sum(axis=0))
        if sign > 0:
            best = min(best, -logdet)
    return best


@pytest.mark.parametrize(("k", "s", "r"), [(14, 6, 3), (14, 5, 3), (13, 7, 4), (18, 8, 4)])
def test_strengthened_and_plain_search_agree_with_brute_force(k, s, r):
    w = gramians(k, s, 2, k + s + r)
    want = brute(w, r)
    prob = _obscore.PlacementProblem(w, float(r))
    for strengthened in (True, False):
        bnb = _obscore.PlacementBnb(prob, strengthened=strengthened)
        while not bnb.step(10.0):
            pass
        res = bnb.result()
        assert res["status"] == "optimal"
        assert res["cost"] == pytest.approx(want, abs=1e-8)
        assert res["lower_bound"] <= res["cost"] + 1e-12


def test_square_rank_one_search_against_brute_force():
    # r * rank = s with rank-1 Gramians: every node without rank excess takes the Fischer
    # bound (the largest-simplex case, det W_T = det(G_T)^2).
    for seed in range(3):
        w = gramians(16, 5, 1, 40 + seed)
        res = place_sensors(w, 5)
        assert res.status == "optimal"
        assert res.cost == pytest.approx(brute(w, 5), abs=1e-8)


def test_plain_search_pickles_with_its_option():
    w = gramians(16, 6, 2, 3)
    prob = _obscore.PlacementProblem(w, 3.0)
    bnb = _obscore.PlacementBnb(prob, max_nodes=3, strengthened=False)
    while not bnb.step(10.0):
        pass
    again = pickle.loads(pickle.dumps(bnb))
    assert again.result() == bnb.result()


def test_history_and_progress_lines(capsys):
    w = gramians(30, 8, 2, 1)
    p = place_sensors(w, 4, progress=True)
    err = capsys.readouterr().err
    assert "incumbent" in err and "bound" in err and "gap" in err
    # the history is (nodes, lower, upper, seconds), bounds monotone, ending at the result
    nodes = [h[0] for h in p.history]
    lower = [h[1] for h in p.history]
    upper = [h[2] for h in p.history]
    assert nodes == sorted(nodes)
    assert all(a <= b + 1e-12 for a, b in itertools.pairwise(lower))
    assert all(a >= b - 1e-12 for a, b in itertools.pairwise(upper))
    assert upper[-1] == p.cost


def test_history_plot_draws_the_certified_gap():
    from obsrs.plotting import plot_placement_history, pyplot

    w = gramians(30, 8, 2, 1)
    p = place_sensors(w, 4)
    fig, (a, b) = pyplot().subplots(1, 2)
    plot_placement_history(a, {"B&B": p})
    (line,) = a.get_lines()
    h = np.array(p.history)
    ok = np.isfinite(h[:, 1]) & np.isfinite(h[:, 2])
    np.testing.assert_array_equal(line.get_xdata(), h[ok, 3])
    np.testing.assert_allclose(line.get_ydata(), np.maximum(h[ok, 2] - h[ok, 1], 1e-12))
    plot_placement_history(b, {"B&B": p}, gap=False)
    upper, lower = b.get_lines()
    np.testing.assert_array_equal(upper.get_ydata(), h[ok, 2])
    np.testing.assert_array_equal(lower.get_ydata(), h[ok, 1])
    pyplot().close(fig)
    with pytest.raises(ValueError, match="no history"):
        plot_placement_history(a, {"empty": object()})
