"""The Chapter 7 experiments with small settings: their claims and figures."""

from __future__ import annotations

from obsrs.experiments import ch7_robot as ch7


def by_claim(claims):
    return {c.claim: c for c in claims}


def test_theorems(tmp_path):
    claims = ch7.theorems(tmp_path)
    held = [c.holds for c in claims]
    # Theorem 13's bracket alternative is empty; everything else holds
    assert held.count(False) == 1 and all(h is True for h in held if h is not False)
    assert "rank 0 at u1 = 0" in next(c.measured for c in claims if "or [f1, f2]" in c.claim)


def test_tunnel_small(tmp_path):
    claims = ch7.tunnel(tmp_path, t_final=30.0, runs=4)
    c = by_claim(claims)
    printed = next(v for k, v in c.items() if k.startswith("(7.17) as printed"))
    assert printed.holds is False and "2.500e-04" in printed.measured  # the Bessel drift
    along = next(v for k, v in c.items() if "along-tunnel" in k)
    assert along.holds
    assert c["Fig. 7.5: position and heading errors stay within the 3σ bounds"].holds
    for f in ("ch7_fig_7_4.png", "ch7_fig_7_5.png"):
        assert (tmp_path / f).stat().st_size > 1000


def test_conflict_small(tmp_path):
    claims = ch7.conflict(tmp_path, t_final=40.0, runs=3)
    assert all(c.holds for c in claims), [c for c in claims if not c.holds]
    for f in ("ch7_fig_7_8.png", "ch7_fig_7_9.png", "ch7_fig_7_10.png"):
        assert (tmp_path / f).stat().st_size > 1000


def test_room_paths_small(tmp_path):
    claim, measure = ch7.room_paths(tmp_path, pairs=3)
    assert claim.holds in (True, False) and "of 3" in claim.measured
    # the dissertation-independent numbers of the κ caveat (spec B4): 30.8, 3.65, 8.6
    assert all(v in measure.measured for v in ("30.84 at u1 = 0.01", "3.645", "8.603"))
    for f in ("ch7_fig_7_6.png", "ch7_fig_7_7.png"):
        assert (tmp_path / f).stat().st_size > 1000


def test_sensor_placement_small(tmp_path):
    claim, three = ch7.sensor_placement(tmp_path, poses=12, random_per_count=2)
    assert three.holds and "0% of the poses (2 sensors" in three.measured
    assert claim.holds  # two symmetric sensors per side: full rank everywhere sampled
    assert "1/side (±π/2)" in claim.measured
    assert (tmp_path / "ch7_placement.png").stat().st_size > 1000
