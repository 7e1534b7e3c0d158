//! Bounds on the best completion of a branch-and-bound node from a linearisation point.
//!
//! A node fixes the sensors `F` in and leaves the free candidates `C` with a remaining budget
//! `b`; its completions are `W_F + W_T` with `T ⊆ C` within `b`. Every bound here is an upper
//! bound on `log det(W_F + W_T)` over all completions (scaled units), computed from a positive
//! definite linearisation point `M0` and the quantities of [`Linearisation`]. A bound is valid
//! for every such `M0`; the node relaxation ([`super::relax`]) only chooses a good one. Where
//! the completions have no rank to spare, [`Problem::node_bound`] also takes the Fischer bound
//! of [`super::fischer`] (started at the relaxation's `M0`) when it is smaller.

use faer::{Mat, Side};

use super::fischer::FischerBound;
use super::relax::knapsack_lp;
use super::Problem;
use crate::dense::{cholesky_logdet, forward_solve};

/// What the bounds know of a linearisation point `M0` (scaled units) at a node.
pub(super) struct Linearisation<'a> {
    /// `log det M0`.
    pub logdet: f64,
    /// The size s of the Gramians.
    pub s: usize,
    /// `Σ_{i ∈ F} tr(M0⁻¹ W_i)` over the sensors fixed in.
    pub tr_fixed: f64,
    /// `tr(M0⁻¹ W_j)` for every free candidate j.
    pub traces: &'a [f64],
    /// The budget weights of the free candidates.
    pub weights: &'a [f64],
    pub unit_weights: bool,
    /// The remaining budget b.
    pub budget: f64,
}

/// The concavity bound: for `M0` positive definite and `M` positive semidefinite, concavity of
/// `log det` gives `log det M <= log det M0 + tr(M0⁻¹ M) − s`. With `M = W_F + W_T` the
/// right-hand side is linear in the indicator of `T`, so its maximum over completions is
/// bounded by the fractional knapsack of the traces (the top-b sum for unit weights).
/// Returns (the bound, the knapsack value); `order` is scratch.
pub(super) fn concavity(at: &Linearisation<'_>, order: &mut Vec<usize>) -> (f64, f64) {
    let lin = knapsack_lp(at.traces, at.weights, at.unit_weights, at.budget, order);
    (at.logdet - at.s as f64 + at.tr_fixed + lin, lin)
}

/// The projected (Schur complement) bound of a node whose completions have little rank to
/// spare: the case `r · rank(W_i) ≈ s` where the concavity bound of the full problem is weak.
///
/// Setting. The node fixes `F` in (factor `G_F`, `s × q_F`, of full column rank `q_F`) and
/// every completion `T ⊆ C` within the budget has `q_T = Σ_{j ∈ T} rank W_j ≤ d + e`, where
/// `d = s − q_F` and `e ≥ 0` is the *rank excess* (computed by the rank knapsack). Let `Q`
/// (`s × q_F`) and `U` (`s × d`) be orthonormal bases of `range G_F` and its complement,
/// `A = Qᵀ W_F Q` (positive definite, `det A = det(G_Fᵀ G_F) = pdet W_F`), and for a completion
/// `Y = W_T`: `Y₁₁ = Qᵀ Y Q`, `Y₂₂ = Uᵀ Y U`, `Y₁₂ = Qᵀ Y U`. Since `Uᵀ W_F = 0`,
///
/// ```text
/// det(W_F + W_T) = det(Y₂₂) · det(A + Z),   Z = Y₁₁ − Y₁₂ Y₂₂⁻¹ Y₂₁   (Schur complement)
/// ```
///
/// when `Y₂₂` is nonsingular (when it is singular, some `v = U u ≠ 0` has `vᵀ(W_F + W_T)v = 0`:
/// the completion is singular and every bound holds). `Z ⪰ 0` is the Schur complement of the
/// positive semidefinite `[Qᵀ; Uᵀ] Y [Q U]`, `Z ⪯ Y₁₁`, and `rank Z = rank Y − rank Y₂₂ ≤
/// q_T − d ≤ e`. Hence, with `μ_1 ≥ … ≥ μ_e` the largest eigenvalues of `A^{-1/2} Z A^{-1/2}`
/// (at most `e` are nonzero; each is at most the corresponding one of `A^{-1/2} Y₁₁ A^{-1/2}`),
///
/// ```text
/// log det(W_F + W_T) = log det A + log det Ŵ_T + Σ_{i ≤ e} log(1 + μ_i)
///                    ≤ log det A + log det Ŵ_T + e · log(1 + c(T) / e),
/// Ŵ_j = Uᵀ W_j U (d × d),   c(T) = Σ_{j ∈ T} c_j,   c_j ≤ tr(A⁻¹ Qᵀ W_j Q) = ‖N⁻¹ G_Fᵀ G_j‖²_F
/// ```
///
/// (`N = G_Fᵀ G_F`; the last step is concavity of `log`: `Σ log(1 + μ_i) ≤ e log(1 + Σ μ_i / e)`,
/// and `Σ_{i ≤ e} μ_i ≤ Σ_{i ≤ e} λ_i(Σ_{j ∈ T} X_j) ≤ Σ_{j ∈ T} Σ_{i ≤ e} λ_i(X_j)` by Ky Fan's
/// inequality, `X_j = A^{-1/2} Qᵀ W_j Q A^{-1/2}`: so `c_j` is taken as the sum of the `e`
/// largest eigenvalues of `X_j`, i.e. of `(N⁻¹ G_Fᵀ G_j)ᵀ (N⁻¹ G_Fᵀ G_j)`, at most its trace). The maximum over completions of the two `T`-dependent terms is
/// bounded by the sum of their separate maxima: the first is a placement problem in `d`
/// dimensions with the projected Gramians `Ŵ_j`, bounded by its concavity bound ([`concavity`]
/// at any positive definite `M̂0`, chosen by the same node relaxation); the second is
/// increasing in `c(T)`, bounded through the fractional knapsack of the `c_j` (or, tighter,
/// jointly with the first through a tangent of the excess term: [`joint_excess`]). With `e = 0`
/// (every completion exactly fills the complement: `r · rank W_i = s` with equal ranks) the
/// excess term vanishes and the bound is at most the concavity bound of the full node:
/// `det(W_F + M) ≥ det A · det(Uᵀ M U)` for every `M ⪰ 0` (the Schur complement of `M` is
/// `⪰ 0`), so the projected relaxation's value never exceeds the full one.
///
/// Numerics: `G_F` is used only when `N` is well conditioned (every Cholesky pivot above
/// `1e-10` times the largest diagonal entry); otherwise [`project`] declines and the node keeps
/// the concavity bound of the full problem.
pub(super) struct Projected {
    /// The placement problem of the free candidates in the `d`-dimensional complement
    /// (unscaled: its `log det` is the raw `log det Ŵ_T`).
    pub sub: Problem,
    /// `log det A = log det(G_Fᵀ G_F)`.
    pub logdet_fixed: f64,
    /// The rank excess `e` and the bound of the excess term `e log(1 + max c(T) / e)`.
    pub excess: usize,
    pub excess_term: f64,
    /// The excess values `c_j` of the free candidates (empty when `e = 0`).
    pub cvals: Vec<f64>,
    /// Their budget weights.
    pub weights: Vec<f64>,
}

/// Relative pivot tolerance of the fixed factor `G_Fᵀ G_F` in [`project`].
const PROJ_PIVOT_RTOL: f64 = 1e-10;

/// Builds the projected bound's data of a node (see [`Projected`]), or `None` when it does not
/// apply (nothing fixed, a complement of dimension 0, an ill-conditioned `G_F`, or a rank excess
/// above `max_excess`). `rank_free` is the rank knapsack's value of the free candidates.
pub(super) fn project(
    p: &Problem,
    fixed: &[usize],
    free: &[usize],
    b: f64,
    rank_free: f64,
    max_excess: usize,
) -> Option<Projected> {
    let s = p.s;
    let qf: usize = fixed.iter().map(|&i| p.ranks[i]).sum();
    if fixed.is_empty() || qf == 0 || qf >= s {
        return None;
    }
    let d = s - qf;
    let excess = (qf as f64 + rank_free - s as f64 - 1e-9).ceil().max(0.0) as usize;
    if excess > max_excess {
        return None;
    }
    // G_F: qf columns of length s.
    let mut gf = Vec::with_capacity(qf * s);
    for &i in fixed {
        gf.extend_from_slice(p.factor(i));
    }
    let col = |c: usize| c * s..(c + 1) * s;
    let mut n = vec![0.0; qf * qf];
    for a in 0..qf {
        for c in 0..=a {
            let v = crate::dense::dot(&gf[col(a)], &gf[col(c)]);
            n[a * qf + c] = v;
            n[c * qf + a] = v;
        }
    }
    let dmax = (0..qf).map(|a| n[a * qf + a]).fold(0.0, f64::max);
    let mut l = n.clone();
    let logdet_fixed = cholesky_logdet(&mut l, qf, PROJ_PIVOT_RTOL * dmax)?;
    // Q = G_F L^{-T}: row-wise, each row x of G_F (length qf) gives the row L^{-1} x of Q.
    let mut qm = vec![0.0; s * qf]; // row-major s x qf
    let mut row = vec![0.0; qf];
    for r in 0..s {
        for c in 0..qf {
            row[c] = gf[c * s + r];
        }
        forward_solve(&l, qf, &mut row);
        qm[r * qf..(r + 1) * qf].copy_from_slice(&row);
    }
    // Complement basis: eigenvectors of P = I - Q Q^T with eigenvalue 1.
    let pm = Mat::<f64>::from_fn(s, s, |r, c| {
        let qq = crate::dense::dot(&qm[r * qf..(r + 1) * qf], &qm[c * qf..(c + 1) * qf]);
        f64::from(u8::from(r == c)) - qq
    });
    let eig = pm.self_adjoint_eigen(Side::Lower).ok()?;
    let lam = eig.S().column_vector();
    let uvec = eig.U();
    let keep: Vec<usize> = (0..s).filter(|&j| lam[j] > 0.5).collect();
    if keep.len() != d {
        return None;
    }
    // Projected factors U^T G_j (one product for all free candidates) and the excess values c_j.
    let ut: Vec<f64> = keep
        .iter()
        .flat_map(|&e| (0..s).map(move |r| uvec[(r, e)]))
        .collect();
    let mut gcat = Vec::new();
    for &j in free {
        gcat.extend_from_slice(p.factor(j));
    }
    let mut g = vec![0.0; gcat.len() / s * d];
    crate::dense::times_columns(&ut, d, s, &gcat, &mut g);
    let mut ranks = Vec::with_capacity(free.len());
    let mut cvals = Vec::with_capacity(free.len());
    let mut h = vec![0.0; qf];
    let mut xh = Vec::new();
    for &j in free {
        let gj = p.factor(j);
        let qj = p.ranks[j];
        ranks.push(qj);
        xh.clear();
        for t in 0..qj {
            let v = &gj[t * s..(t + 1) * s];
            if excess > 0 {
                for (a, ha) in h.iter_mut().enumerate() {
                    *ha = crate::dense::dot(&gf[a * s..(a + 1) * s], v);
                }
                forward_solve(&l, qf, &mut h);
                backward_solve(&l, qf, &mut h);
                xh.extend_from_slice(&h);
            }
        }
        cvals.push(if excess > 0 {
            top_eigen_sum(&xh, qf, qj, excess)
        } else {
            0.0
        });
    }
    let weights: Vec<f64> = free.iter().map(|&j| p.weights[j]).collect();
    let excess_term = if excess > 0 {
        let top = knapsack_lp(&cvals, &weights, p.unit_weights, b, &mut Vec::new());
        excess as f64 * (top / excess as f64).ln_1p()
    } else {
        0.0
    };
    let sub = Problem::from_factors(d, g, ranks, weights.clone(), p.unit_weights, b, p);
    Some(Projected {
        sub,
        logdet_fixed,
        excess,
        excess_term,
        cvals: if excess > 0 { cvals } else { Vec::new() },
        weights,
    })
}

/// Sum of the `e` largest eigenvalues of `Xᵀ X` for `X` given as `q` columns of length `m`
/// (closed form for `q <= 2`).
fn top_eigen_sum(x: &[f64], m: usize, q: usize, e: usize) -> f64 {
    let col = |a: usize| &x[a * m..(a + 1) * m];
    let tr: f64 = (0..q).map(|a| crate::dense::dot(col(a), col(a))).sum();
    if e >= q {
        return tr;
    }
    if q == 2 {
        let (a, c) = (
            crate::dense::dot(col(0), col(0)),
            crate::dense::dot(col(1), col(1)),
        );
        let b = crate::dense::dot(col(0), col(1));
        let half = 0.5 * (a - c);
        return (0.5 * (a + c) + (half * half + b * b).sqrt()).min(tr);
    }
    let gram = Mat::<f64>::from_fn(q, q, |a, c| crate::dense::dot(col(a), col(c)));
    match gram.self_adjoint_eigenvalues(Side::Lower) {
        Ok(mut lam) => {
            lam.sort_by(|u, v| v.total_cmp(u));
            // rounding can only lower the sum slightly: keep it at most the trace
            (lam[..e].iter().sum::<f64>() * (1.0 + 1e-12)).min(tr)
        }
        Err(_) => tr,
    }
}

/// Solves `Lᵀ y = b` in place (`L` from [`cholesky_logdet`], row-major lower triangle).
fn backward_solve(l: &[f64], s: usize, y: &mut [f64]) {
    for i in (0..s).rev() {
        let mut v = y[i];
        for k in i + 1..s {
            v -= l[k * s + i] * y[k];
        }
        y[i] = v / l[i * s + i];
    }
}

/// Default largest rank excess for which the projected bound is used ([`super::BnbOptions`]'s
/// `max_excess`). Measured on 100 candidates, s = 15, r = 8 (excess 1 at every node), 3000
/// nodes: certified gap 1.58 nats with the projected bound (3.9 s) against 2.01 with the
/// concavity bound of the full node (6.7 s, a noisier moment of the shared machine).
pub(super) const MAX_EXCESS: usize = 2;

/// A node bound and what it came from.
pub(super) struct NodeBound {
    /// Upper bound on the scaled `log det` of every completion (`+inf`: none found).
    pub bound: f64,
    /// The bound fell below the pruning level during the relaxation.
    pub pruned: bool,
    /// `bound = lin_const + knapsack(lin)` (see [`super::relax::Relaxed`]): the linear bound
    /// on the completions that [`fixings`] uses.
    pub lin_const: f64,
    pub lin: Vec<f64>,
    /// Whether the projected bound was the one returned (read by the tests).
    #[cfg_attr(not(test), allow(dead_code))]
    pub projected: bool,
}

/// Iterations of a node's bound: the relaxation's ascent (`relax`, or `relax_with_fischer`
/// where the Fischer bound applies and takes over the tightening) and the Fischer bound's
/// descent (`fischer`; 0: the Fischer bound is not used).
#[derive(Clone, Copy, Debug)]
pub(super) struct NodeIters {
    pub relax: usize,
    pub fischer: usize,
    pub relax_with_fischer: usize,
}

impl NodeIters {
    /// The same number of iterations everywhere (the tests' nodes).
    #[cfg(test)]
    pub fn all(iters: usize) -> NodeIters {
        NodeIters {
            relax: iters,
            fischer: iters,
            relax_with_fischer: iters,
        }
    }

    fn relax_for(&self, fischer_applies: bool) -> usize {
        if fischer_applies && self.fischer > 0 {
            self.relax_with_fischer
        } else {
            self.relax
        }
    }
}

impl NodeBound {
    /// Keeps the Fischer bound `fb` (shifted by `shift`) when it is the smaller (with its
    /// linear form for the fixing); skipped when the node is already pruned.
    fn tighten(&mut self, fb: Option<FischerBound>, shift: f64, level: f64) {
        let Some(fb) = fb else { return };
        if self.pruned || fb.bound + shift >= self.bound || fb.bound.is_nan() {
            return;
        }
        self.bound = fb.bound + shift;
        self.pruned = fb.pruned || self.bound < level;
        self.lin_const = fb.lin_const + shift;
        self.lin = fb.lin;
    }
}

impl Problem {
    /// The bound of a node (`F` = `fixed`, free candidates `free`, budget `b`, base `W_F`),
    /// chosen by cost: the projected bound of [`Projected`] when it applies (its relaxation
    /// lives in `d < s` dimensions, so it is also the cheaper one; with a rank excess, the
    /// smaller of the separate and the joint ([`joint_excess`]) treatment of the excess term),
    /// else the concavity bound at the node relaxation's iterates.
    /// `x` (over `free`) is the warm start and returns the relaxed point of the bound kept;
    /// `max_excess` is the largest rank excess for which the projected bound is tried.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn node_bound(
        &self,
        base: &[f64],
        fixed: &[usize],
        free: &[usize],
        b: f64,
        rank_free: f64,
        x: &mut [f64],
        iters: NodeIters,
        level: f64,
        max_excess: usize,
    ) -> NodeBound {
        let proj = project(self, fixed, free, b, rank_free, max_excess);
        let Some(pr) = proj else {
            // Nothing fixed and no rank to spare: the Fischer bound of the full problem.
            let fischer =
                iters.fischer > 0 && fixed.is_empty() && rank_free <= self.s as f64 + 1e-9;
            let r = self.relax(base, fixed, free, b, x, iters.relax_for(fischer), level);
            let mut nb = NodeBound {
                bound: r.bound,
                pruned: r.pruned,
                lin_const: r.lin_const,
                lin: r.lin,
                projected: false,
            };
            if fischer {
                nb.tighten(self.fischer(free, b, x, iters.fischer, level), 0.0, level);
            }
            return nb;
        };
        let d = pr.sub.s;
        let shift = pr.logdet_fixed + pr.excess_term;
        let zeros = vec![0.0; d * d];
        let idx: Vec<usize> = (0..free.len()).collect();
        let iters_relax = iters.relax_for(pr.excess == 0);
        let r = pr
            .sub
            .relax(&zeros, &[], &idx, b, x, iters_relax, level - shift);
        let bp = r.bound + shift;
        if r.pruned || pr.excess == 0 {
            let mut nb = NodeBound {
                bound: bp,
                pruned: r.pruned,
                lin_const: r.lin_const + shift,
                lin: r.lin,
                projected: true,
            };
            if !r.pruned && pr.excess == 0 && iters.fischer > 0 {
                // No rank excess: the Fischer bound of the projected problem.
                let fb = pr.sub.fischer(&idx, b, x, iters.fischer, level - shift);
                nb.tighten(fb, shift, level);
            }
            return nb;
        }
        // The joint linearisation of the excess term (see [`joint_excess`]).
        let (mut bp, mut jconst, mut jlin) = (bp, r.lin_const + shift, r.lin.clone());
        if r.lin.len() == free.len() && r.lin_const.is_finite() {
            let (v, c0, lin) = joint_excess(&pr, &r.lin, self.unit_weights, b);
            if v + pr.logdet_fixed + r.lin_const < bp {
                bp = v + pr.logdet_fixed + r.lin_const;
                jconst = pr.logdet_fixed + r.lin_const + c0;
                jlin = lin;
            }
        }
        NodeBound {
            bound: bp,
            pruned: bp < level,
            lin_const: jconst,
            lin: jlin,
            projected: true,
        }
    }
}

/// The excess term bounded jointly with the projected concavity bound.
///
/// With `h(c) = e log(1 + c / e)` (concave, increasing) and any `c0 ≥ 0`, `h(c) ≤ h(c0) +
/// h'(c0)(c − c0)`, so for every completion `T` the projected bound's two `T`-dependent terms
/// are at most `Σ_{j ∈ T} g_j + h(c0) − c0 h'(c0) + h'(c0) Σ_{j ∈ T} c_j`: linear in `T`, bounded
/// by the knapsack of `g_j + h'(c0) c_j`. Valid for every `c0`; the smallest over a geometric grid
/// of `c0` is returned as (bound without `log det A` and the projected constant, the constant
/// `h(c0) − c0 h'(c0)` of the best, its linear values).
fn joint_excess(pr: &Projected, g: &[f64], unit: bool, b: f64) -> (f64, f64, Vec<f64>) {
    let e = pr.excess as f64;
    let cmax = knapsack_lp(&pr.cvals, &pr.weights, unit, b, &mut Vec::new());
    let mut order = Vec::new();
    let mut best = (f64::INFINITY, 0.0, Vec::new());
    let mut lin = vec![0.0; g.len()];
    for t in 0..=16 {
        let c0 = cmax * 2f64.powi(t - 12);
        let slope = 1.0 / (1.0 + c0 / e);
        let konst = e * (c0 / e).ln_1p() - c0 * slope;
        for j in 0..g.len() {
            lin[j] = g[j] + slope * pr.cvals[j];
        }
        let v = konst + knapsack_lp(&lin, &pr.weights, unit, b, &mut order);
        if v < best.0 {
            best = (v, konst, lin.clone());
        }
    }
    best
}

/// Variable fixing from a node's linear bound (reduced-cost fixing).
///
/// Every bound of a node is, at the iterate that gave it, of the form `U = c + K(b)` with
/// `K(b) = max Σ_j v_j t_j` over `0 ≤ t ≤ 1`, `Σ w_j t_j ≤ b` (the fractional knapsack of the
/// traces `v_j = tr(M0⁻¹ W_j) ≥ 0`, projected or not), and `c + Σ_{j ∈ T} v_j` bounds
/// `log det(W_F + W_T)` for *each* completion `T` separately (the concavity inequality; the
/// excess term of [`Projected`] is included in `c` as its maximum over all completions, so it
/// bounds every `T` too). Hence for a free candidate `j`:
/// - every completion containing `j` has `log det ≤ c + v_j + K_{−j}(b − w_j)` (the knapsack of
///   the others with the budget left after `j`); if that is below the pruning level `L`, no
///   completion containing `j` can reach `L`: `j` is fixed to 0 (excluded);
/// - every completion without `j` has `log det ≤ c + K_{−j}(b)`; if that is below `L`, every
///   completion reaching `L` contains `j`: `j` is fixed to 1.
///
/// The statements hold for each `j` separately and their conclusions are about the set of
/// completions reaching `L`, so they hold jointly. A completion with `log det ≥ L` is never
/// removed, so an optimal set survives unless the incumbent is already within the gap
/// tolerance of it (`L` = incumbent + `gap_tol`). Returns (fixed to 0, fixed to 1) as
/// positions into `v`; O(n²) for n free candidates.
pub(super) fn fixings(
    c: f64,
    v: &[f64],
    w: &[f64],
    unit: bool,
    b: f64,
    level: f64,
) -> (Vec<usize>, Vec<usize>) {
    let n = v.len();
    let mut order = Vec::new();
    knapsack_lp(v, w, unit, b, &mut order);
    // knapsack of all but `skip` with budget `budget`, along the sorted order
    let ks = |skip: usize, budget: f64| -> f64 {
        let mut left = budget;
        let mut total = 0.0;
        for &j in &order {
            if j == skip {
                continue;
            }
            if left <= 0.0 || v[j] <= 0.0 {
                break;
            }
            let take = (left / w[j]).min(1.0);
            total += take * v[j];
            left -= take * w[j];
        }
        total
    };
    let (mut out, mut inn) = (Vec::new(), Vec::new());
    if !c.is_finite() || v.len() != w.len() {
        return (out, inn);
    }
    for j in 0..n {
        if w[j] > b + 1e-12 || c + v[j] + ks(j, b - w[j]) < level {
            out.push(j);
        } else if c + ks(j, b) < level {
            inn.push(j);
        }
    }
    (out, inn)
}
