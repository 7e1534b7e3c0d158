"""Tests of obsrs.lie against closed forms of the dissertation, hand-derived matrices, full
symbolic sympy ranks and published observability / identifiability verdicts.

Where the dissertation's text and the mathematics disagree, the test checks the mathematics and
the comment says what the text claims: (2.19)'s entry −u̇1 is +u̇1; (3.51) is observable at the
origin with higher derivatives; (5.34) leaves the bearing-only system unobservable.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from obsrs import Signal, System, lie, linear
from obsrs.model_library import all_models, hiv_wu, lorenz_x, rossler_y, unicycle_bearing
from obsrs.robot import local_model

x1, x2, x3, u1, u2 = sp.symbols("x1 x2 x3 u1 u2")


def zero(M: sp.Matrix) -> bool:
    return all(sp.simplify(e) == 0 for e in M)


# ------------------------------------------------------------------------------------------------
# Lie calculus
# ------------------------------------------------------------------------------------------------


def test_lie_derivative_scalar_vector_and_order():
    f = [x2, -x1]
    assert lie.lie_derivative(x1**2, f, [x1, x2]) == 2 * x1 * x2
    assert sp.expand(lie.lie_derivative(x1, f, "x1 x2", order=2)) == -x1
    assert lie.lie_derivative(x1, f, [x1, x2], order=0) == x1
    v = lie.lie_derivative([x1, x2], f, [x1, x2])
    assert v == sp.Matrix([x2, -x1])


def test_mixed_lie_derivative_applies_first_field_first():
    f1 = [1, 0]
    f2 = [0, x1]
    h = x2
    # L_f1 h = 0; L_f2 h = x1; so L_f1 L_f2 h = 1 while L_f2 L_f1 h = 0
    assert lie.lie_derivative_along(h, [f2, f1], [x1, x2]) == 1
    assert lie.lie_derivative_along(h, [f1, f2], [x1, x2]) == 0


def test_bracket_sign_convention_and_ad():
    X = [x1, x2]
    f = sp.Matrix([x2, 0])
    g = sp.Matrix([0, x1])
    # [f, g] = dg/dx f - df/dx g = (0, x2) - (x1, 0)
    assert lie.lie_bracket(f, g, X) == sp.Matrix([-x1, x2])
    assert lie.lie_bracket(g, f, X) == -lie.lie_bracket(f, g, X)
    assert lie.ad(f, g, 0, X) == g
    assert lie.ad(f, g, 2, X) == lie.lie_bracket(f, lie.lie_bracket(f, g, X), X)


def test_lie_calculus_errors_name_the_argument():
    with pytest.raises(ValueError, match="f has shape"):
        lie.lie_derivative(x1, [1, 2, 3], [x1, x2])
    with pytest.raises(ValueError, match="order"):
        lie.lie_derivative(x1, [1, 2], [x1, x2], order=-1)
    with pytest.raises(ValueError, match="fields\\[1\\]"):
        lie.lie_derivative_along(x1, [[1, 0], [1]], [x1, x2])
    with pytest.raises(ValueError, match="k must"):
        lie.ad([1, 0], [0, 1], 1.5, [x1, x2])


# ------------------------------------------------------------------------------------------------
# (2.18)-(2.19)
# ------------------------------------------------------------------------------------------------


def sys_218() -> System:
    return System("x1 x2 x3", ["u1", "u2", "u1*x2 - u2*x1"], ["x3"], inputs="u1 u2")


def test_218_codistribution_and_rank_depend_on_u_and_udot():
    cod = lie.observability_codistribution(sys_218(), input_derivatives=1)
    d1, d2 = cod.input_symbols[1]
    assert (d1.name, d2.name) == ("u1_d1", "u2_d1")
    # (2.19) prints the (3, 2) entry as -u1_dot; the derivative of -u2*x1 + u1*x2 along the
    # system with u constant in x gives +u1_dot: d/dt(u1 x2 - u2 x1) = u1' x2 - u2' x1.
    expected = sp.Matrix([[0, 0, 1], [-u2, u1, 0], [-d2, d1, 0]])
    assert cod.matrix == expected
    assert sp.expand(cod.matrix.det()) == sp.expand(u1 * d2 - u2 * d1)
    assert [str(lab) for lab in cod.labels] == ["d(h1)", "d(L_f h1)", "d(L_f^2 h1)"]
    S = sys_218()
    assert lie.generic_rank(S, seed=1).rank == 2  # constant inputs: y' = const along lines
    assert lie.generic_rank(S, input_derivatives=1, seed=1).rank == 3
    x = [0.3, -0.7, 1.1]
    assert lie.rank_at(S, x, [[0, 0], [0, 0]], input_derivatives=1).rank == 1  # u = 0
    assert lie.rank_at(S, x, [[1, 2], [2, 4]], input_derivatives=1).rank == 2  # u1 u2' = u2 u1'
    assert lie.rank_at(S, x, [[1, 2], [2, 1]], input_derivatives=1).rank == 3
    # piecewise-constant inputs (2.10)-(2.12): L_f1 h = x2, L_f2 h = -x1 give full rank
    pw = lie.observability_codistribution(S, piecewise_constant=True)
    assert pw.matrix.rank() == 3
    assert lie.generic_rank(S, piecewise_constant=True, seed=2).rank == 3


# ------------------------------------------------------------------------------------------------
# (3.51)-(3.55)
# ------------------------------------------------------------------------------------------------


def sys_351() -> System:
    return System("x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1")


def test_351_truncated_codistribution_matches_354():
    cod = lie.observability_codistribution(sys_351(), truncate=True)
    assert cod.truncated and cod.shape == (2, 2)
    assert zero(cod.matrix - 2 * sp.Matrix([[x1, x2], [u1 + x2, x1]]))
    # unobservable at the origin for every (constant) input: det dO'(0) = 0 identically in u1
    assert sp.expand(cod.matrix.det().subs({x1: 0, x2: 0})) == 0
    for u in (-2.0, 0.0, 3.0):
        assert lie.rank_at(sys_351(), [0.0, 0.0], [u]).rank <= 1
    # (3.18)/(3.55): under the state feedback u1 = -2 x2 + k1 x1 + k2 x2 (the nominal control
    # plus the tuning gains), det dO' of the closed loop is 4 times the text's polynomial
    k1, k2 = sp.symbols("k1 k2")
    base = System(
        "x1 x2", ["u1", "x1"], ["x1**2 + x2**2"], inputs="u1", params={"k1": 0.1, "k2": 0.2}
    )
    cl = base.closed_loop({"u1": -2 * x2 + k1 * x1 + k2 * x2})
    det = lie.observability_codistribution(cl, truncate=True).matrix.det()
    text = (x2**2 - x1**2) + (-2 * x1 * x2) * k1 + (x1**2 - x2**2) * k2
    assert sp.expand(det - 4 * text) == 0
    assert sp.expand(text - (-2 * x1 * x2 * k1 + (x1**2 - x2**2) * (k2 - 1))) == 0  # (3.55)


def test_351_linearisation_rank_one_nonlinear_rank_two():
    S = sys_351()
    for a in (0.5, -2.0):
        F, _, H = S.jacobians_at([a, 0.0], [0.0])
        np.testing.assert_allclose(F, [[0, 0], [1, 0]])
        np.testing.assert_allclose(H, [[2 * a, 0]])
        O = linear.observability_matrix(F, H)
        np.testing.assert_allclose(O, [[2 * a, 0], [0, 0]])  # (3.53)
        assert not linear.is_observable(F, H)
        assert lie.rank_at(S, [a, 0.0], [0.0]).rank == 2
        assert lie.rank_at(S, [a, 0.0], [0.7]).rank == 2


def test_351_origin_with_more_derivatives():
    # The text's "not observable at the origin, no matter the control input" holds for dO'
    # (n - 1 = 1 derivative, Assumption 1); the second derivative gives d(y'') = (0, 2 u1) at
    # the origin, so the full dO has rank 2 there whenever u1 != 0.
    S = sys_351()
    assert lie.rank_at(S, [0.0, 0.0], [1.5], order=2).rank == 2
    assert lie.rank_at(S, [0.0, 0.0], [0.0], order=4).rank == 0


# ------------------------------------------------------------------------------------------------
# (3.56)-(3.58), Proposition 1
# ------------------------------------------------------------------------------------------------


def sys_356() -> System:
    return System("x1 x2", ["x1**2/2 + x2 + exp(x2)*u1", "x1**2"], ["x1"], inputs="u1")


def test_356_M_formula_358_for_a_general_feedback():
    k1, k2 = sp.symbols("k1 k2")
    law = k1 * x1**2 + k2 * sp.sin(x2) * x1
    base = System(
        "x1 x2",
        ["x1**2/2 + x2 + exp(x2)*u1", "x1**2"],
        ["x1"],
        inputs="u1",
        params={"k1": 0.3, "k2": -0.4},
    )
    cl = base.closed_loop({"u1": law})
    cod = lie.observability_codistribution(cl, params="generic")
    M = cod.matrix * cod.matrix.T
    a = x1 + sp.exp(x2) * sp.diff(law, x1)
    b = 1 + sp.exp(x2) * (law + sp.diff(law, x2))
    assert zero(M - sp.Matrix([[1, a], [a, a**2 + b**2]]))


def test_356_orthogonal_feedback_gives_identity_M_and_kappa_one():
    cl = sys_356().closed_loop({"u1": -(x1**2) / (2 * sp.exp(x2))})
    cod = lie.observability_codistribution(cl)
    assert zero(cod.matrix * cod.matrix.T - sp.eye(2))
    sim = cl.simulate([0.3, -0.2], 1.0, 0.01)
    along = lie.codistribution_on(cl, sim)
    N = sim.t.size
    np.testing.assert_allclose(along.M, np.broadcast_to(np.eye(2), (N, 2, 2)), atol=1e-12)
    np.testing.assert_allclose(along.kappa, 1.0, atol=1e-10)
    np.testing.assert_allclose(along.abs_det, 1.0, atol=1e-12)
    np.testing.assert_allclose(along.volume, 1.0, atol=1e-12)
    assert [str(lab) for lab in along.truncated_labels] == ["d(h1)", "d(L_f h1)"]
    assert np.all(along.rank == 2)


# ------------------------------------------------------------------------------------------------
# (3.59)-(3.62)
# ------------------------------------------------------------------------------------------------


def sys_359_closed() -> System:
    s = System("x1 x2 x3", ["u1", "u2", "x1*u2 - x2*u1"], ["x3"], inputs="u1 u2")
    return s.closed_loop({"u1": "-x1"})  # u2 = w stays an input (3.61)


def test_359_codistribution_is_362_and_full_rank_iff_w_nonzero():
    cl = sys_359_closed()
    w = cl.inputs[0]
    cod = lie.observability_codistribution(cl)
    assert zero(cod.matrix - sp.Matrix([[0, 0, 1], [x2 + w, x1, 0], [-x2, -x1, 0]]))
    assert sp.expand(cod.matrix.det()) == sp.expand(-x1 * w)
    # along the nominal trajectory from (1, 1, -1), x1 = e^-t never vanishes
    sim0 = cl.simulate([1.0, 1.0, -1.0], 2.0, 0.05, u=0.0)
    along0 = lie.codistribution_on(cl, sim0, u=0.0)
    np.testing.assert_allclose(along0.abs_det, 0.0, atol=1e-12)
    simw = cl.simulate([1.0, 1.0, -1.0], 2.0, 0.05, u=0.5)
    alongw = lie.codistribution_on(cl, simw, u=0.5)
    np.testing.assert_allclose(alongw.abs_det, 0.5 * np.abs(simw.x[:, 0]), rtol=1e-12)
    assert lie.generic_rank(cl, seed=3).rank == 3
    assert lie.rank_at(cl, [1.0, 1.0, -1.0], [0.0]).rank == 2
    assert lie.rank_at(cl, [1.0, 1.0, -1.0], [0.2]).rank == 3
    # a time-varying w: the third row gains w' and det dO = -x1 (w + w')
    cod1 = lie.observability_codistribution(cl, input_derivatives=1)
    wd = cod1.input_symbols[1][0]
    assert sp.expand(cod1.matrix.det()) == sp.expand(-x1 * (w + wd))


# ------------------------------------------------------------------------------------------------
# (5.28)-(5.34)
# ------------------------------------------------------------------------------------------------


def sys_528() -> System:
    return System("x1 x2", ["u1", "u2"], ["x1/x2"], inputs="u1 u2")


def test_528_stabilising_feedback_makes_bearing_unobservable():
    cl = sys_528().closed_loop({"u1": "-x1", "u2": "-x2"})
    cod = lie.observability_codistribution(cl, order=3)
    assert all(sp.simplify(e) == 0 for e in cod.functions[1:])  # (5.32): y' = y'' = ... = 0
    assert lie.generic_rank(cl, seed=4).rank == 1
    assert lie.generic_rank(sys_528(), seed=4).rank == 2  # open loop, generic constant u


def test_534_oscillatory_feedback_does_not_restore_rank():
    # The text says the feedback (5.34) makes the system observable. It does not: any law
    # u_i = -k_i(t) x_i gives x_i(t) = x_i(0) exp(-∫k_i), so y(t) = y(0) exp(∫(k2 - k1)) and the
    # scaling x -> λ x is invisible; every row of dO is a multiple of dy.
    t = sp.Symbol("t")
    om = 5
    law = {
        "u1": -(1 + sp.exp(-t) * sp.sin(om * t)) * x1,
        "u2": -(1 + sp.exp(-t) * sp.cos(om * t)) * x2,
    }
    cl = sys_528().closed_loop(law)
    assert cl.time is not None
    cod = lie.observability_codistribution(cl, order=3)
    assert cod.matrix.rank(simplify=True) == 1
    assert lie.generic_rank(cl, order=3, seed=5).rank == 1
    assert lie.unobservable_directions(cl, seed=5).dimension == 1
    # an additive excitation u = -x + e^-t (sin 5t, cos 5t) does break the scaling
    add = sys_528().closed_loop(
        {"u1": -x1 + sp.exp(-t) * sp.sin(om * t), "u2": -x2 + sp.exp(-t) * sp.cos(om * t)}
    )
    assert lie.generic_rank(add, seed=5).rank == 2


# ------------------------------------------------------------------------------------------------
# Theorem 13, (7.3)-(7.12)
# ------------------------------------------------------------------------------------------------


# Theorem 13 on the optic-flow model (7.3): tests/test_robot.py (obsrs.robot.local_model).


# ------------------------------------------------------------------------------------------------
# Published models
# ------------------------------------------------------------------------------------------------

MODELS = all_models()


@pytest.mark.parametrize("model", MODELS, ids=[m.name for m in MODELS])
def test_published_verdicts(model):
    g = lie.generic_rank(
        model.system, input_derivatives=model.input_derivatives, params=model.params, seed=11
    )
    assert g.n == model.n_unknowns
    assert g.rank == model.expected_rank, model.verdict
    assert g.full == model.full


def test_at_least_ten_models_one_with_ten_states():
    assert len(MODELS) >= 10
    assert max(m.system.n_states for m in MODELS) >= 10


SMALL = [m for m in MODELS if m.symbolic_ok and m.n_unknowns <= 6]  # larger: bench_lie.py


@pytest.mark.parametrize("model", SMALL, ids=[m.name for m in SMALL])
def test_generic_rank_agrees_with_symbolic_rank(model):
    # independent reference: the full symbolic dO (sympy), at a random rational point, exact rank
    cod = lie.observability_codistribution(
        model.system, input_derivatives=model.input_derivatives, params=model.params
    )
    rng = np.random.default_rng(0)
    vals = {s: sp.Rational(int(rng.integers(2, 50)), int(rng.integers(1, 9))) for s in cod.symbols}
    A = cod.matrix.xreplace(vals)
    if all(e.is_Rational for e in A):
        assert A.rank() == model.expected_rank
    else:  # trigonometric values: floats at 30 digits
        sv = np.linalg.svd(np.array(A.evalf(30).tolist(), dtype=float), compute_uv=False)
        assert int((sv > 1e-9 * sv[0]).sum()) == model.expected_rank


def test_hiv_wu_null_space_is_the_scaling_symmetry():
    m = hiv_wu()
    ns = lie.unobservable_directions(m.system, params="states", seed=3)
    assert ns.dimension == 2 and ns.rank == 12 and not ns.symbolic
    names = [c.name for c in ns.columns]
    B = ns.basis
    moving = {names[i] for i in range(len(names)) if np.any(np.abs(B[i]) > 1e-9)}
    assert moving == set(m.unobservable)
    # the generators of the two scalings (module docstring) span the null space at the point
    v = dict(zip(names, ns.point, strict=True))
    g1 = np.zeros(len(names))
    for k in ("x2", "x3", "q1", "q2"):
        g1[names.index(k)] = -v[k]
    g1[names.index("k2")] = v["k2"]
    g2 = np.zeros(len(names))
    g2[names.index("x2")] = -v["x2"]
    g2[names.index("k1")] = v["k1"]
    g2[names.index("w1")] = -v["k1"]
    g2[names.index("q1")] = -v["q1"]
    for g in (g1, g2):
        resid = g - B @ (B.T @ g)
        assert np.linalg.norm(resid) < 1e-8 * np.linalg.norm(g)


def test_lorenz_and_rossler_determinants():
    cod = lie.observability_codistribution(lorenz_x().system, truncate=True)
    sigma = sp.Symbol("sigma")
    assert sp.expand(cod.matrix.det() + sigma**2 * sp.Symbol("x")) == 0
    assert lie.rank_at(lorenz_x().system, [0.0, 1.0, 2.0]).rank == 2
    cod = lie.observability_codistribution(rossler_y().system, truncate=True)
    assert abs(sp.expand(cod.matrix.det())) == 1


# ------------------------------------------------------------------------------------------------
# The bound, the methods, the error paths
# ------------------------------------------------------------------------------------------------


def test_probability_bound_statement_and_degree():
    g = lie.generic_rank(sys_218(), seed=1)
    # rows have degrees 0, 1, 2 in (x, u): D = 3 for a 3-minor
    assert g.degree_bound == 3
    assert "Schwartz–Zippel" in g.statement and "D = 3" in g.statement
    pmin = min(g.primes)
    assert g.probability_bound == pytest.approx((3 / (pmin - 1)) ** 2)
    assert g.probability_bound < 1e-15
    assert len(g.primes) == 2 and all(p % 4 == 1 and 2**29 < p < 2**30 for p in g.primes)
    full = lie.generic_rank(sys_218(), input_derivatives=1, seed=1)
    assert full.probability_bound == 0.0 and "certain" in full.statement
    one = lie.generic_rank(sys_218(), trials=1, seed=1)
    assert one.probability_bound == pytest.approx(3 / (min(one.primes) - 1))


def test_numeric_method_agrees_with_modular_and_handles_atan2():
    for m in MODELS[:6]:
        gm = lie.generic_rank(m.system, params=m.params, input_derivatives=m.input_derivatives)
        gn = lie.generic_rank(
            m.system, params=m.params, input_derivatives=m.input_derivatives, method="numeric"
        )
        assert gm.method == "modular" and gn.method == "numeric"
        assert gm.rank == gn.rank, m.name
        assert gn.probability_bound is None and gn.margins[0] > 1e3 * gn.margins[1]
    b = lie.generic_rank(unicycle_bearing().system, seed=2)
    assert b.method == "numeric" and b.rank == 2 and "tolerance" in b.statement


def test_exponential_lattice_respects_relations():
    # exp(x1) exp(x2) = exp(x1 + x2): treating the three as independent would give rank 2
    S = System("x1 x2", ["0", "0"], ["exp(x1)*exp(x2) - exp(x1 + x2) + x1 + x2"])
    assert lie.generic_rank(S, seed=1).rank == 1
    S2 = System("x1 x2", ["0", "0"], ["sin(x1)**2 + cos(x1)**2 + x2"])
    assert lie.generic_rank(S2, seed=1).rank == 1
    S3 = System("x1 x2", ["0", "0"], ["exp(x1)", "exp(2*x1 + 1) - exp(x2)"])
    assert lie.generic_rank(S3, seed=1).rank == 2


def test_rank_at_exact_and_errors():
    S = sys_351()
    r = lie.rank_at(S, [1.0, 2.0], [0.5])
    assert r.exact and r.rank == 2
    np.testing.assert_allclose(r.matrix, 2 * np.array([[1.0, 2.0], [0.5 + 2.0, 1.0]]))
    with pytest.raises(ValueError, match="x has shape"):
        lie.rank_at(S, [1.0], [0.5])
    with pytest.raises(ValueError, match="u has shape"):
        lie.rank_at(S, [1.0, 2.0], [0.5, 1.0])
    with pytest.raises(ValueError, match="singular"):
        lie.rank_at(System("x", ["1/x"], ["x"]), [0.0])
    r356 = lie.rank_at(sys_356(), [0.2, 0.1], [0.3])
    assert not r356.exact and r356.rank == 2


def test_argument_errors_name_the_argument():
    S = sys_351()
    with pytest.raises(ValueError, match="params"):
        lie.generic_rank(S, params="known")
    with pytest.raises(ValueError, match="order"):
        lie.generic_rank(S, order=-1)
    with pytest.raises(ValueError, match="input_derivatives"):
        lie.observability_codistribution(S, input_derivatives=-1)
    with pytest.raises(ValueError, match="trials"):
        lie.generic_rank(S, trials=0)
    with pytest.raises(ValueError, match="method"):
        lie.generic_rank(S, method="symbolic")
    with pytest.raises(ValueError, match="Abs"):
        lie.generic_rank(System("x", ["-x"], ["Abs(x)"]))
    with pytest.raises(ValueError, match="control-affine"):
        lie.observability_codistribution(
            System("x", ["u**2"], ["x"], inputs="u"), piecewise_constant=True
        )
    with pytest.raises(ValueError, match="obsrs.System"):
        lie.generic_rank(object())
    with pytest.raises(ValueError, match="prune"):
        lie.observability_codistribution(S, prune=True)


def test_identifiability_columns_and_unidentifiable_lotka_volterra():
    lv = [m for m in MODELS if m.name.startswith("Lotka")][0]
    g = lie.generic_rank(lv.system, params="states", seed=9)
    assert [c.name for c in g.columns] == ["x1", "x2", "a", "b", "c", "d"]
    assert g.rank == 5 and g.probability_bound < 1e-12
    ns = lie.unobservable_directions(lv.system, params="states", seed=9)
    assert ns.dimension == 1 and not ns.symbolic
    # the scaling x2 -> λ x2, b -> b/λ: the direction (0, x2, 0, -b, 0, 0) at the point
    v = dict(zip([c.name for c in ns.columns], ns.point, strict=True))
    ref = np.array([0, v["x2"], 0, -v["b"], 0, 0])
    ref /= np.linalg.norm(ref)
    np.testing.assert_allclose(np.abs(ns.basis[:, 0]), np.abs(ref), atol=1e-10)
    # a small system goes symbolic: the (5.28) bearing under u = -x, null direction ∝ x
    cl = sys_528().closed_loop({"u1": "-x1", "u2": "-x2"})
    nss = lie.unobservable_directions(cl, seed=1)
    assert nss.symbolic and nss.dimension == 1
    w = nss.basis[:, 0]
    assert sp.simplify(w[0] * x2 - w[1] * x1) == 0


def test_unobservable_directions_at_a_point():
    ns = lie.unobservable_directions(sys_351(), [0.0, 0.0], [1.0])
    assert not ns.symbolic and ns.dimension == 1
    np.testing.assert_allclose(np.abs(ns.basis[:, 0]), [0.0, 1.0], atol=1e-12)
    assert lie.is_locally_observable(sys_351())
    assert not lie.is_locally_observable(sys_351(), [0.0, 0.0], [1.0])


def test_codistribution_along_matches_symbolic_rows():
    S = sys_351()
    sim = S.simulate([0.4, -0.3], 1.0, 0.1, u=0.7)
    along = lie.codistribution_on(S, sim, u=0.7)
    cod = lie.observability_codistribution(S)
    f = sp.lambdify([x1, x2, u1], cod.matrix)
    for k in (0, 4, 10):
        np.testing.assert_allclose(along.rows[k], f(*sim.x[k], 0.7), rtol=1e-13)
    det = 4 * (sim.x[:, 0] ** 2 - sim.x[:, 1] ** 2 - 0.7 * sim.x[:, 1])
    np.testing.assert_allclose(along.abs_det, np.abs(det), rtol=1e-10)
    np.testing.assert_allclose(along.inner, np.einsum("kia,kja->kij", along.rows, along.rows))
    with pytest.raises(ValueError, match="trajectory has shape"):
        lie.codistribution_on(S, np.zeros((3, 3)), t=np.arange(3.0))


def test_accessibility_distribution_32():
    acc = lie.accessibility_distribution(sys_351())
    # f0 = (0, x1), f1 = (1, 0): ad_f0 f1 = [f0, f1] = -(df0/dx) f1 = (0, -1)
    assert acc.matrix == sp.Matrix([[1, 0], [0, -1]])
    assert acc.labels == ((0, 1), (1, 1))
    assert acc.generic_rank(seed=1).rank == 2 and acc.rank_at([0.0, 0.0]).rank == 2
    assert acc.rank == 2 and acc.full
    acc528 = lie.accessibility_distribution(sys_528())
    assert acc528.generic_rank(seed=1).rank == 2  # (5.29)
    of = lie.accessibility_distribution(local_model([0.4, -0.7]))
    # drift-free: (3.2) holds f1, f2 only, rank 2 of 3 (the bracket [f1, f2] is not in (3.2))
    assert of.generic_rank(seed=1).rank == 2 and of.rank == 2 and not of.full
    with pytest.raises(ValueError, match="input"):
        lie.accessibility_distribution(lorenz_x().system)


def test_codistribution_along_with_input_derivatives_and_time():
    # (3.59) with a ramp w(t) = 0.5 t: det dO = -x1 (w + w') with w' from the samples
    from obsrs import Signal

    cl = sys_359_closed()
    ts = np.linspace(0.0, 2.0, 41)
    sig = Signal(ts, 0.5 * ts, hold="linear")
    sim = cl.simulate([1.0, 1.0, -1.0], 2.0, 0.05, u=sig)
    along = lie.codistribution_on(cl, sim, u=sig, input_derivatives=1)
    w = 0.5 * sim.t
    np.testing.assert_allclose(along.abs_det, np.abs(sim.x[:, 0] * (w + 0.5)), rtol=1e-9)
    # (5.34): rank 1 at every grid point of the time-varying closed loop
    t = sp.Symbol("t")
    law = {
        "u1": -(1 + sp.exp(-t) * sp.sin(5 * t)) * x1,
        "u2": -(1 + sp.exp(-t) * sp.cos(5 * t)) * x2,
    }
    cl2 = sys_528().closed_loop(law)
    sim2 = cl2.simulate([5.0, 5.0], 1.0, 0.05)
    along2 = lie.codistribution_on(cl2, sim2)
    assert along2.truncated.shape[1] == 1 and np.all(along2.rank == 1)
    full = np.linalg.matrix_rank(along2.rows, tol=1e-9)
    assert np.all(full == 1)


# ------------------------------------------------------------------------------------------------
# Along trajectories: the spine form, the deprecated form, the one tape
# ------------------------------------------------------------------------------------------------


def test_codistribution_along_simulates_from_x0_like_on_a_given_trajectory():
    S = sys_351()
    along = lie.codistribution_along(S, [0.4, -0.3], 1.0, 0.1, u=0.7, substeps=2)
    sim = S.simulate([0.4, -0.3], 1.0, 0.1, u=0.7, substeps=2)
    on = lie.codistribution_on(S, sim, u=0.7)
    assert along == on
    np.testing.assert_array_equal(along.rows, on.rows)
    np.testing.assert_array_equal(along.t, sim.t)
    # the deprecated form (trajectory second, u third) still works, and warns
    with pytest.warns(DeprecationWarning, match="codistribution_on"):
        old = lie.codistribution_along(S, sim, 0.7)
    np.testing.assert_array_equal(old.kappa, on.kappa)
    with pytest.warns(DeprecationWarning):
        old_t = lie.codistribution_along(S, sim.x, u=0.7, t=sim.t)
    np.testing.assert_array_equal(old_t.rows, on.rows)
    # an explicit grid, and a feedback law given as an expression (the closed loop is simulated)
    grid = np.array([0.0, 0.25, 1.0])
    on_grid = lie.codistribution_along(S, [0.4, -0.3], times=grid, u=0.7)
    np.testing.assert_array_equal(on_grid.t, grid)
    law = lie.codistribution_along(S, [0.4, -0.3], 1.0, 0.1, u="-x1")
    cl = S.closed_loop(["-x1"])
    ref = lie.codistribution_on(cl, cl.simulate([0.4, -0.3], 1.0, 0.1))
    np.testing.assert_array_equal(law.rows, ref.rows)
    with pytest.raises(TypeError, match="t_final and dt"):
        lie.codistribution_along(S, [0.4, -0.3])
    with pytest.raises(TypeError, match="unexpected keyword"):
        lie.codistribution_along(S, [0.4, -0.3], 1.0, 0.1, tolerance=1e-9)


def test_codistribution_rows_are_compiled_once_per_system():
    S = sys_351()
    sim = S.simulate([0.4, -0.3], 1.0, 0.1, u=0.7)
    import obsrs.tape

    calls = []
    real = obsrs.tape.compile_tape

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    obsrs.tape.compile_tape = counting
    try:
        a = lie.codistribution_on(S, sim, u=0.7)
        b = lie.codistribution_on(S, sim, u=0.2)
        c = lie.codistribution_on(S.with_params(), sim, u=0.7)  # copies share the cache
    finally:
        obsrs.tape.compile_tape = real
    assert len(calls) == 1
    np.testing.assert_array_equal(a.rows, c.rows)
    assert not np.array_equal(a.rows, b.rows)


def test_along_rank_and_kappa_use_the_one_rule_of_measures():
    # (2.18)-(2.19) under u = (cos t, sin 2t): dO' is 3 x 3, full rank except where
    # u1 u2' = u2 u1', where the rank rule and kappa = inf agree
    from obsrs import measures

    S = sys_218()
    t = np.linspace(0.0, 3.0, 61)
    sig = Signal(t, np.stack([np.cos(t), np.sin(2 * t)], -1), hold="linear")
    sim = S.simulate([1.0, 0.5, 0.0], 3.0, 0.05, u=sig)
    along = lie.codistribution_on(S, sim, u=sig, input_derivatives=1)
    np.testing.assert_array_equal(along.rank, measures.matrix_rank(along.truncated))
    np.testing.assert_array_equal(along.kappa, measures.matrix_condition(along.truncated))
    assert along.tol is None
    sv = np.linalg.svd(along.truncated, compute_uv=False)
    full = along.rank == 3
    np.testing.assert_allclose(along.kappa[full], sv[full, 0] / sv[full, -1], rtol=1e-12)
    assert np.all(np.isinf(along.kappa[~full]))
    # a given tolerance is absolute, as in numpy.linalg.matrix_rank
    coarse = lie.codistribution_on(S, sim, u=sig, input_derivatives=1, tol=0.5)
    np.testing.assert_array_equal(coarse.rank, np.linalg.matrix_rank(along.truncated, tol=0.5))
    assert coarse.tol == 0.5
    # (3.59) with w = 0: rows 2 and 3 are opposite, dO' has rank 2 and no finite kappa (the
    # rank rule decides; the smallest singular value is a rounding error, not 0)
    cl = sys_359_closed()
    a0 = lie.codistribution_on(cl, cl.simulate([1.0, 1.0, -1.0], 2.0, 0.05, u=0.0), u=0.0)
    assert np.all(a0.rank == 2) and np.all(np.isinf(a0.kappa))


# ------------------------------------------------------------------------------------------------
# Result objects: one style, one set of field names
# ------------------------------------------------------------------------------------------------


def test_result_fields_agree_and_tolerance_alias_warns():
    r = lie.rank_at(sys_356(), [0.2, 0.1], [0.3])
    assert not r.exact and r.tol == pytest.approx(1e-25)
    with pytest.warns(DeprecationWarning, match="RankAt.tol"):
        assert r.tolerance == r.tol
    assert [c.name for c in r.columns] == ["x1", "x2"]
    assert int(r) == r.rank == 2 and [0, 1, 2][r] == 2  # __index__
    acc = lie.accessibility_distribution(sys_351())
    g = acc.generic_rank(seed=1)
    assert isinstance(g, lie.GenericRank) and g.full and g.probability_bound == 0.0
    assert g.independent_rows == ((0, 1), (1, 1))
    ra = acc.rank_at([0.0, 0.0])
    assert isinstance(ra, lie.RankAt) and ra.exact and ra.tol is None
    np.testing.assert_array_equal(ra.matrix, [[1.0, 0.0], [0.0, -1.0]])  # one field per row
    # not rational at the point: the float rank of measures.matrix_rank, with its tolerance
    S = System("x1 x2", ["0", "exp(x1)*u1"], ["x1"], inputs="u1")
    acc2 = lie.accessibility_distribution(S)
    rf = acc2.rank_at([0.3, 0.0])
    assert not rf.exact and rf.rank == 1 and rf.tol is None
    assert acc2.rank_at([0.3, 0.0], tol=10.0).rank == 0


def test_is_locally_observable_has_explicit_keywords():
    S = sys_351()
    assert lie.is_locally_observable(S, trials=3, seed=1, method="modular")
    assert lie.is_locally_observable(S, [1.0, 2.0], [0.5], tol=1e-20)
    with pytest.raises(TypeError, match="unexpected keyword"):
        lie.is_locally_observable(S, trails=3)  # a misspelt option is not forwarded
    with pytest.raises(ValueError, match="trials, seed only apply to the generic test"):
        lie.is_locally_observable(S, [1.0, 2.0], [0.5], trials=3, seed=1)
    with pytest.raises(ValueError, match="u, t only apply to a point"):
        lie.is_locally_observable(S, u=[0.5], t=1.0)


# ------------------------------------------------------------------------------------------------
# Identifiability does not depend on the parameter values the user typed (issue 7, item 5)
# ------------------------------------------------------------------------------------------------


def equal_parameters(system: System, value: float = 0.5) -> System:
    return system.with_params(**{p.name: value for p in system.param_symbols})


def test_hiv_wu_identifiability_at_equal_parameter_values():
    # Wu, Zhu, Miao & Perelson (2008): 12 of 14 (two scaling symmetries). With every parameter
    # equal to 0.5 the rank of dO at those values is 11 -- a special point -- so a test that
    # evaluated at the typed values would report a third, spurious symmetry.
    m = hiv_wu()
    for sysm in (m.system, equal_parameters(m.system), equal_parameters(m.system, 1.0)):
        g = lie.generic_rank(sysm, params="states", seed=3)
        assert g.rank == m.expected_rank == 12
        ns = lie.unobservable_directions(sysm, params="states", seed=3)
        assert ns.rank == 12 and ns.dimension == 2
        names = [c.name for c in ns.columns]
        moving = {names[i] for i in range(len(names)) if np.any(np.abs(ns.basis[i]) > 1e-9)}
        assert moving == set(m.unobservable)
        # the point is random: its parameter part is not the typed values
        assert not np.allclose(ns.param_values, sysm.param_values)
        np.testing.assert_array_equal(ns.point[4:], ns.param_values)
        assert lie.is_locally_observable(sysm, params="states", seed=3) is False
    # the hazard that is avoided: at the typed equal values the rank is one lower
    eq = equal_parameters(m.system)
    x = np.array([0.7, 1.1, 0.9, 1.3])
    assert lie.rank_at(eq, x, params="states").rank == 11
    assert lie.rank_at(m.system, x, params="states").rank == 12


@pytest.mark.parametrize("name", ["lotka_volterra", "c2m", "sir_prevalence", "michaelis_menten"])
@pytest.mark.parametrize("value", [None, 0.5, 1.0])
def test_identifiability_verdicts_at_random_and_equal_values(name, value):
    from obsrs.model_library import MODELS

    m = MODELS[name]()
    sysm = m.system if value is None else equal_parameters(m.system, value)
    g = lie.generic_rank(
        sysm, params="states", input_derivatives=m.input_derivatives, seed=value is None
    )
    assert g.rank == m.expected_rank
    ns = lie.unobservable_directions(
        sysm, params="states", input_derivatives=m.input_derivatives, seed=5, symbolic=False
    )
    assert ns.rank == m.expected_rank and ns.dimension == m.n_unknowns - m.expected_rank


def test_values_mode_is_about_the_values_and_says_when_they_are_special():
    # observability with known parameters: the verdict at the given values, with a warning and
    # the generic-parameter rank when the values lower it
    S = local_model(0.4)
    assert lie.generic_rank(S, params="values", seed=1).generic_params_rank is None
    bad = S.with_params(e1=0.0)
    with pytest.warns(lie.SpecialParametersWarning):
        g = lie.generic_rank(bad, params="values", seed=1)
    assert g.rank == 0 and g.generic_params_rank == 2 and "special point" in g.statement
    assert lie.generic_rank(bad, params="generic", seed=1).rank == 2


# ------------------------------------------------------------------------------------------------
# The package layout, pickling, doctests
# ------------------------------------------------------------------------------------------------

PUBLIC = {
    "calculus": ["ad", "lie_bracket", "lie_derivative", "lie_derivative_along"],
    "codistribution": ["Codistribution", "RowLabel", "observability_codistribution"],
    "generic": ["GenericRank", "SpecialParametersWarning", "generic_rank"],
    "pointwise": [
        "NullSpace",
        "RankAt",
        "is_locally_observable",
        "rank_at",
        "unobservable_directions",
    ],
    "along": ["AlongTrajectory", "codistribution_along", "codistribution_on"],
    "accessibility": ["AccessibilityDistribution", "accessibility_distribution"],
}


def test_public_names_live_in_their_modules_and_in_obsrs_lie():
    import importlib

    names = set()
    for mod, public in PUBLIC.items():
        module = importlib.import_module(f"obsrs.lie.{mod}")
        assert sorted(module.__all__) == sorted(public)
        for name in public:
            assert getattr(lie, name) is getattr(module, name)
        names |= set(public)
    assert names | {"PARAM_MODES"} == set(lie.__all__)


def test_results_pickle_to_equal_working_objects():
    import pickle

    S = sys_351()
    sim = S.simulate([0.4, -0.3], 1.0, 0.1, u=0.7)
    results = [
        lie.observability_codistribution(S, truncate=True),
        lie.generic_rank(S, seed=1),
        lie.rank_at(S, [1.0, 2.0], [0.5]),
        lie.unobservable_directions(sys_351(), [0.0, 0.0], [1.0]),
        lie.unobservable_directions(hiv_wu().system, params="states", seed=3),
        lie.codistribution_on(S, sim, u=0.7),
    ]
    for r in results:
        back = pickle.loads(pickle.dumps(r))
        assert back == r and type(back) is type(r)
    acc = lie.accessibility_distribution(S)
    back = pickle.loads(pickle.dumps(acc))
    assert back == acc and back.rank == acc.rank
    np.testing.assert_array_equal(back.rank_at([0.3, 0.1]).matrix, acc.rank_at([0.3, 0.1]).matrix)
    along = results[-1]
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(along)).kappa, along.kappa)


def test_the_exact_engine_on_its_own():
    import random

    from obsrs.lie._exact.echelon import Echelon
    from obsrs.lie._exact.fields import ModField, random_prime
    from obsrs.lie._exact.lattice import exp_lattice, integer_echelon

    rng = random.Random(0)
    p = random_prime(rng)
    assert 2**29 < p < 2**30 and p % 4 == 1 and sp.isprime(p)
    F = ModField(p, rng)
    assert F.i * F.i % p == p - 1  # a square root of -1 in F_p
    # rank mod p of an integer matrix of rank 2 = its rank over Q (p divides no minor here)
    A = np.array([[1, 2, 3], [2, 4, 6], [1, 0, 1]], dtype=np.int64)
    ech = Echelon(F, 3)
    assert [ech.add(r) for r in A] == [True, False, True] and ech.rank == 2
    assert integer_echelon([[2, 4], [3, 6]]) == [[1, 2]]
    # exp(x), exp(2x + 1), exp(y): every exponent is an integer combination of the basis
    x, y = sp.symbols("x y")
    args = [x, 2 * x + 1, y]
    N, r, beta = exp_lattice(args, rng)
    assert r == 3  # x, y and the constant 1 (i does not occur)
    for a, row in zip(args, N, strict=True):
        assert sp.expand(sum(k * b for k, b in zip(row, beta, strict=True)) - a) == 0


def test_doctests_of_the_lie_package():
    import doctest
    import importlib
    import pkgutil

    import obsrs.lie as pkg

    modules = [pkg] + [
        importlib.import_module(f"obsrs.lie.{m.name}")
        for m in pkgutil.iter_modules(pkg.__path__)
        if not m.name.startswith("_")
    ]
    failed = sum(doctest.testmod(m, optionflags=doctest.ELLIPSIS).failed for m in modules)
    assert failed == 0


def test_published_case_is_the_fixture_name_and_the_old_name_stays():
    from obsrs import model_library

    assert model_library.PublishedModel is model_library.PublishedCase
    assert all(isinstance(m, model_library.PublishedCase) for m in MODELS)
    import pickle

    for m in MODELS[:3]:
        back = pickle.loads(pickle.dumps(m))
        assert back == m and back != MODELS[3]
        x = np.linspace(0.5, 1.5, m.system.n_states)
        u = np.ones(m.system.n_inputs) if m.system.n_inputs else None
        np.testing.assert_array_equal(back.system.rhs(x, u), m.system.rhs(x, u))
    import doctest

    assert doctest.testmod(model_library).failed == 0
