//! Sensor placement by D-optimal design (Section 6.2, equations (6.8)-(6.12)).
//!
//! Given per-sensor observability Gramians `W_i` (positive semidefinite, `s x s`), choose a set
//! `S` of sensors within the budget `sum_{i in S} w_i <= r` (unit weights: `|S| <= r`) that
//! minimises the cost (6.10)
//!
//! ```text
//! F(S) = log det (sum_{i in S} W_i)^{-1} = -log det W_S,      W_S = sum_{i in S} W_i  (6.9)
//! ```
//!
//! A singular `W_S` has cost `+inf` (the sensors do not make the system observable).
//!
//! Internally everything works with the equivalent maximisation of `log det W_S` on a Jacobi
//! scaled problem: `D = diag(sum_i W_i)`, `W_i <- D^{-1/2} W_i D^{-1/2}`. The congruence shifts
//! every `log det` by the constant `sum_j log D_jj` (added back in every reported cost) and
//! leaves the argmin and the gradients (6.11) unchanged; it makes the singularity tolerance
//! and the ridge independent of the units of the states. In scaled units the diagonal of the
//! sum of all Gramians is 1, and a sum is called singular when a Cholesky pivot is not above
//! `singular_tol` (default [`SINGULAR_TOL`]).
//!
//! Methods in this module:
//! - [`Problem::greedy`]: the submodular greedy with low-rank gain updates, followed by a swap
//!   local search. Both run on the ridge-regularised objective `log det(delta I + W_S)` so that
//!   they increase the rank of `W_S` first when the sums are singular (rank-deficient
//!   Gramians are the norm in sparse networks).
//! - [`Problem::exhaustive`]: every maximal subset, batched over rayon, deterministic.
//! - [`BranchAndBound`]: exact best-first branch and bound. The bound of a node is the
//!   projected (Schur complement) bound of `bound.rs` when its completions have little rank to
//!   spare, else the concavity bound explained at [`Problem::concavity_bound`]; both are valid
//!   for every positive definite linearisation point, and the node relaxation is solved only
//!   approximately (by a diagonally scaled projected Newton ascent) to find a good one.
//!   Variable fixing from the bounds' traces, batches of nodes evaluated in parallel
//!   (deterministic).
//!
//! The outer approximation (Algorithm 2) and the cvxpy relaxation live in Python
//! (`obsrs.network.placement`); they use [`Problem::cost_gradient`] and
//! [`Problem::concavity_bound`] from here.
//!
//! Layout: this file holds the problem (validation, Jacobi scaling, cost (6.10), gradient (6.11),
//! concavity bound); `greedy.rs` the greedy, the swap local search and the iterated local
//! search; `exhaustive.rs` the enumeration; `relax.rs` the node relaxation (projected Newton
//! ascent) and the fractional knapsack; `bound.rs` the bounds a linearisation point gives
//! (concavity, projected with its rank-excess term, variable fixing: the one place a stronger
//! bound is added); `bnb.rs` the branch and bound. The dense kernels
//! (Cholesky, triangular solves, whitened Gram matrices) are in [`crate::dense`].

mod bnb;
mod bound;
mod exhaustive;
mod fischer;
mod greedy;
mod relax;
#[cfg(test)]
mod tests;

pub use bnb::{BnbOptions, BnbState, BranchAndBound, OpenNode, BATCH};
pub use exhaustive::binomial;

use faer::{Mat, Side};
use rayon::prelude::*;

use crate::dense::{cholesky_logdet, whitened_gram};
use crate::error::{Error, Result};
use bound::Linearisation;

/// Default singularity tolerance: a Cholesky pivot of a Jacobi-scaled sum at or below this is
/// treated as zero (the sum is singular and its cost is `+inf`).
pub const SINGULAR_TOL: f64 = 1e-10;
/// Default ridge `delta` (scaled units) of the heuristics' objective `log det(delta I + W_S)`.
pub const RIDGE: f64 = 1e-6;
/// Default optimality tolerance (nats) of the branch and bound ([`BnbOptions::gap_tol`]).
pub const GAP_TOL: f64 = 1e-6;
/// Relative tolerance of the symmetry check.
pub const SYM_RTOL: f64 = 1e-8;
/// Relative tolerance of the positive semidefiniteness check.
pub const PSD_RTOL: f64 = 1e-8;
/// Eigenvalues of a per-sensor Gramian below this fraction of its largest one are dropped
/// (the Gramian is replaced by its low-rank factorisation `G_i G_i^T`).
const RANK_RTOL: f64 = 1e-12;
/// Smallest Cholesky pivot accepted when a linearisation point is factorised for a bound.
const RELAX_PIVOT_MIN: f64 = 1e-280;
/// Work (in flops) below which loops over candidates stay sequential.
const PAR_MIN_WORK: usize = 1 << 16;

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Certified optimal (gap within the tolerance).
    Optimal,
    /// Certified: every subset within the budget has a singular Gramian sum.
    Infeasible,
    /// Stopped by the time limit; `lower_bound` is still certified.
    TimeLimit,
    /// Stopped by the node / iteration limit; `lower_bound` is still certified.
    IterationLimit,
    /// A heuristic result without optimality certificate.
    Heuristic,
}

impl Status {
    /// The name used by the Python layer.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::Infeasible => "infeasible",
            Status::TimeLimit => "time_limit",
            Status::IterationLimit => "iteration_limit",
            Status::Heuristic => "heuristic",
        }
    }

    /// The status called `name` (the inverse of [`Status::as_str`]).
    pub fn from_name(name: &str) -> Option<Status> {
        [
            Status::Optimal,
            Status::Infeasible,
            Status::TimeLimit,
            Status::IterationLimit,
            Status::Heuristic,
        ]
        .into_iter()
        .find(|s| s.as_str() == name)
    }
}

/// One line of a solve's history: (iteration or node count, lower bound, upper bound, seconds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HistoryEntry {
    pub iteration: u64,
    pub lower: f64,
    pub upper: f64,
    pub time: f64,
}

/// The result of a placement method. Costs are in the original (unscaled) units of (6.10).
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// Chosen sensors, sorted.
    pub sensors: Vec<usize>,
    /// `-log det W_S`, `+inf` when `W_S` is singular.
    pub cost: f64,
    /// Certified lower bound on the optimal cost (`-inf` when the method has none).
    pub lower_bound: f64,
    pub status: Status,
    /// Nodes (branch and bound), subsets (exhaustive) or gain evaluations (greedy).
    pub nodes: u64,
    pub history: Vec<HistoryEntry>,
}

/// A validated, Jacobi-scaled placement problem.
#[derive(Clone, Debug)]
pub struct Problem {
    k: usize,
    s: usize,
    /// Cleaned, scaled Gramians `G_i G_i^T`, row-major, `k * s * s`.
    w: Vec<f64>,
    /// Factors: sensor `i` has `ranks[i]` columns of length `s` at `g[goff[i]..]`.
    g: Vec<f64>,
    goff: Vec<usize>,
    ranks: Vec<usize>,
    weights: Vec<f64>,
    unit_weights: bool,
    budget: f64,
    /// `sum_j log D_jj`: `log det(original) = log det(scaled) + log_scale`.
    log_scale: f64,
    /// `sqrt(D_jj)` (1 where a state is seen by no sensor).
    scale: Vec<f64>,
    singular_tol: f64,
    ridge: f64,
}

impl Problem {
    /// Validates and prepares a problem.
    ///
    /// `gramians` is the row-major stack `(k, s, s)`; `weights` (default all ones) are the
    /// per-sensor costs of the budget `sum w_i beta_i <= budget`. Errors (never panics): wrong
    /// length, non-finite entries, a Gramian that is not symmetric (relative tolerance
    /// [`SYM_RTOL`]) or not positive semidefinite (an eigenvalue below `-PSD_RTOL` times its
    /// largest one), non-positive weights or budget, a budget below the cheapest sensor.
    /// Eigenvalues within the tolerance (and below `1e-12` of the largest) are set to zero.
    pub fn new(
        gramians: &[f64],
        k: usize,
        s: usize,
        weights: Option<&[f64]>,
        budget: f64,
        singular_tol: f64,
        ridge: f64,
    ) -> Result<Problem> {
        if k == 0 || s == 0 {
            return Err(Error::shape(
                "gramians",
                "(K, s, s) with K >= 1 and s >= 1",
                format!("({k}, {s}, {s})"),
            ));
        }
        let ss = s * s;
        if gramians.len() != k * ss {
            return Err(Error::shape(
                "gramians",
                format!("({k}, {s}, {s}) = {} values", k * ss),
                format!("{} values", gramians.len()),
            ));
        }
        if let Some(p) = gramians.iter().position(|v| !v.is_finite()) {
            let (i, rem) = (p / ss, p % ss);
            return Err(Error::value(
                "gramians",
                format!(
                    "entry [{i}, {}, {}] is {} (all entries must be finite)",
                    rem / s,
                    rem % s,
                    gramians[p]
                ),
            ));
        }
        if !(singular_tol.is_finite() && singular_tol >= 0.0) {
            return Err(Error::value(
                "singular_tol",
                format!("must be finite and >= 0, got {singular_tol}"),
            ));
        }
        if !(ridge.is_finite() && ridge > 0.0) {
            return Err(Error::value(
                "ridge",
                format!("must be finite and > 0, got {ridge}"),
            ));
        }
        let (weights, unit_weights) = match weights {
            None => (vec![1.0; k], true),
            Some(wt) => {
                if wt.len() != k {
                    return Err(Error::shape(
                        "weights",
                        format!("({k},)"),
                        format!("({},)", wt.len()),
                    ));
                }
                if let Some(i) = wt.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                    return Err(Error::value(
                        "weights",
                        format!("weights[{i}] is {} (weights must be finite and > 0)", wt[i]),
                    ));
                }
                (wt.to_vec(), wt.iter().all(|&v| v == 1.0))
            }
        };
        let wmin = weights.iter().cloned().fold(f64::INFINITY, f64::min);
        if !(budget.is_finite() && budget >= wmin) {
            return Err(Error::value(
                "r",
                format!(
                    "the budget must be finite and at least the cheapest sensor ({wmin}), \
                     got {budget}"
                ),
            ));
        }
        // Symmetry and diagonal checks.
        let mut sym = vec![0.0; k * ss];
        for i in 0..k {
            let a = &gramians[i * ss..(i + 1) * ss];
            let amax = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for r in 0..s {
                for c in 0..s {
                    let (x, y) = (a[r * s + c], a[c * s + r]);
                    if (x - y).abs() > SYM_RTOL * amax {
                        return Err(Error::value(
                            "gramians",
                            format!(
                                "gramians[{i}] is not symmetric: entry [{r}, {c}] = {x} but \
                                 [{c}, {r}] = {y} (relative tolerance {SYM_RTOL})"
                            ),
                        ));
                    }
                    sym[i * ss + r * s + c] = 0.5 * (x + y);
                }
            }
            for r in 0..s {
                if sym[i * ss + r * s + r] < -PSD_RTOL * amax {
                    return Err(Error::value(
                        "gramians",
                        format!(
                            "gramians[{i}] is not positive semidefinite: diagonal entry {r} is {}",
                            sym[i * ss + r * s + r]
                        ),
                    ));
                }
            }
        }
        // Jacobi scaling.
        let mut scale = vec![1.0; s];
        let mut log_scale = 0.0;
        for (j, sc) in scale.iter_mut().enumerate() {
            let d: f64 = (0..k).map(|i| sym[i * ss + j * s + j]).sum();
            if d > 0.0 {
                *sc = d.sqrt();
                log_scale += d.ln();
            } else {
                log_scale = f64::NEG_INFINITY;
            }
        }
        for i in 0..k {
            for r in 0..s {
                for c in 0..s {
                    sym[i * ss + r * s + c] /= scale[r] * scale[c];
                }
            }
        }
        // Factorisation and PSD check.
        let mut w = vec![0.0; k * ss];
        let mut g = Vec::new();
        let mut goff = Vec::with_capacity(k);
        let mut ranks = Vec::with_capacity(k);
        for i in 0..k {
            let a = &sym[i * ss..(i + 1) * ss];
            let m = Mat::<f64>::from_fn(s, s, |r, c| a[r * s + c]);
            let eig = m.self_adjoint_eigen(Side::Lower).map_err(|e| {
                Error::solver(format!("eigendecomposition of gramians[{i}] failed: {e:?}"))
            })?;
            let u = eig.U();
            let lam = eig.S().column_vector();
            let lmax = (0..s).map(|j| lam[j]).fold(0.0f64, f64::max);
            let lmin = (0..s).map(|j| lam[j]).fold(f64::INFINITY, f64::min);
            if lmin < -PSD_RTOL * lmax - 1e-14 {
                return Err(Error::value(
                    "gramians",
                    format!(
                        "gramians[{i}] is not positive semidefinite: eigenvalue {:.3e} \
                         (largest {:.3e}, relative tolerance {PSD_RTOL}, Jacobi-scaled units)",
                        lmin, lmax
                    ),
                ));
            }
            goff.push(g.len());
            let mut q = 0;
            for j in (0..s).rev() {
                let l = lam[j];
                if l > RANK_RTOL * lmax && l > 0.0 {
                    let sq = l.sqrt();
                    for r in 0..s {
                        g.push(u[(r, j)] * sq);
                    }
                    q += 1;
                }
            }
            ranks.push(q);
            let gi = &g[goff[i]..goff[i] + q * s];
            let wi = &mut w[i * ss..(i + 1) * ss];
            for r in 0..s {
                for c in 0..=r {
                    let v: f64 = (0..q).map(|t| gi[t * s + r] * gi[t * s + c]).sum();
                    wi[r * s + c] = v;
                    wi[c * s + r] = v;
                }
            }
        }
        Ok(Problem {
            k,
            s,
            w,
            g,
            goff,
            ranks,
            weights,
            unit_weights,
            budget,
            log_scale,
            scale,
            singular_tol,
            ridge,
        })
    }

    /// A problem made of given factors (`ranks[i]` columns of length `s` each, concatenated),
    /// unscaled (`log_scale = 0`), with the tolerances of `like`: the projected sub-problems
    /// of the branch and bound's bound ([`bound::Projected`]).
    pub(super) fn from_factors(
        s: usize,
        g: Vec<f64>,
        ranks: Vec<usize>,
        weights: Vec<f64>,
        unit_weights: bool,
        budget: f64,
        like: &Problem,
    ) -> Problem {
        let k = ranks.len();
        let ss = s * s;
        let mut goff = Vec::with_capacity(k);
        let mut off = 0;
        for &q in &ranks {
            goff.push(off);
            off += q * s;
        }
        let mut w = vec![0.0; k * ss];
        for i in 0..k {
            let q = ranks[i];
            let gi = &g[goff[i]..goff[i] + q * s];
            let wi = &mut w[i * ss..(i + 1) * ss];
            for r in 0..s {
                for c in 0..=r {
                    let v: f64 = (0..q).map(|t| gi[t * s + r] * gi[t * s + c]).sum();
                    wi[r * s + c] = v;
                    wi[c * s + r] = v;
                }
            }
        }
        Problem {
            k,
            s,
            w,
            g,
            goff,
            ranks,
            weights,
            unit_weights,
            budget,
            log_scale: 0.0,
            scale: vec![1.0; s],
            singular_tol: like.singular_tol,
            ridge: like.ridge,
        }
    }

    pub fn k(&self) -> usize {
        self.k
    }

    pub fn s(&self) -> usize {
        self.s
    }

    /// Numerical ranks of the per-sensor Gramians.
    pub fn ranks(&self) -> &[usize] {
        &self.ranks
    }

    /// `sum_j log D_jj` of the Jacobi scaling (`-inf` when a state is seen by no sensor).
    pub fn log_scale(&self) -> f64 {
        self.log_scale
    }

    /// `sqrt(D_jj)` of the Jacobi scaling.
    pub fn scale(&self) -> &[f64] {
        &self.scale
    }

    /// The cleaned, Jacobi-scaled Gramians, row-major `(k, s, s)`.
    pub fn scaled_gramians(&self) -> &[f64] {
        &self.w
    }

    pub fn budget(&self) -> f64 {
        self.budget
    }

    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    pub(super) fn wmat(&self, i: usize) -> &[f64] {
        let ss = self.s * self.s;
        &self.w[i * ss..(i + 1) * ss]
    }

    pub(super) fn factor(&self, i: usize) -> &[f64] {
        &self.g[self.goff[i]..self.goff[i] + self.ranks[i] * self.s]
    }

    pub(super) fn max_rank(&self) -> usize {
        self.ranks.iter().copied().max().unwrap_or(0)
    }

    /// Scaled `log det` to cost in original units.
    pub(super) fn to_cost(&self, logdet: f64) -> f64 {
        if logdet == f64::NEG_INFINITY || self.log_scale == f64::NEG_INFINITY {
            f64::INFINITY
        } else if logdet == f64::INFINITY {
            f64::NEG_INFINITY
        } else {
            -(logdet + self.log_scale)
        }
    }

    pub(super) fn check_subset(&self, subset: &[usize]) -> Result<()> {
        let mut seen = vec![false; self.k];
        for &i in subset {
            if i >= self.k {
                return Err(Error::value(
                    "sensors",
                    format!("index {i} out of range for {} candidates", self.k),
                ));
            }
            if seen[i] {
                return Err(Error::value("sensors", format!("index {i} appears twice")));
            }
            seen[i] = true;
        }
        Ok(())
    }

    fn check_beta(&self, beta: &[f64]) -> Result<()> {
        crate::error::check_len("beta", beta.len(), self.k)?;
        if let Some(i) = beta.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(Error::value(
                "beta",
                format!("beta[{i}] is {} (must be finite and >= 0)", beta[i]),
            ));
        }
        Ok(())
    }

    /// Scaled `log det(ridge I + sum_{i in S} W_i)` (`-inf` when singular).
    pub(super) fn logdet_set(
        &self,
        subset: &[usize],
        ridge: f64,
        tol: f64,
        buf: &mut Vec<f64>,
    ) -> f64 {
        let s = self.s;
        buf.clear();
        buf.resize(s * s, 0.0);
        for &i in subset {
            for (b, w) in buf.iter_mut().zip(self.wmat(i)) {
                *b += w;
            }
        }
        for j in 0..s {
            buf[j * s + j] += ridge;
        }
        cholesky_logdet(buf, s, tol).unwrap_or(f64::NEG_INFINITY)
    }

    /// Cost (6.10) of a set of sensors in original units: `-log det W_S`, `+inf` if singular.
    pub fn cost(&self, subset: &[usize]) -> Result<f64> {
        self.check_subset(subset)?;
        let mut buf = Vec::new();
        Ok(self.to_cost(self.logdet_set(subset, 0.0, self.singular_tol, &mut buf)))
    }

    /// `M(beta) = sum beta_i W_i` (scaled) into `buf`.
    fn sum_beta(&self, beta: &[f64], buf: &mut Vec<f64>) {
        let s = self.s;
        buf.clear();
        buf.resize(s * s, 0.0);
        for (i, &b) in beta.iter().enumerate() {
            if b != 0.0 {
                for (x, w) in buf.iter_mut().zip(self.wmat(i)) {
                    *x += b * w;
                }
            }
        }
    }

    /// `tr(M^{-1} W_i)` for every `i`, given the Cholesky factor `l` of `M` (scaled units).
    pub(super) fn traces(&self, l: &[f64]) -> Vec<f64> {
        let s = self.s;
        let q = self.max_rank().max(1);
        let one = |i: usize, y: &mut Vec<f64>, gram: &mut Vec<f64>| {
            let qi = self.ranks[i];
            whitened_gram(l, s, self.factor(i), qi, y, gram);
            (0..qi).map(|a| gram[a * qi + a]).sum::<f64>()
        };
        if self.k * s * s * q >= PAR_MIN_WORK {
            (0..self.k)
                .into_par_iter()
                .with_min_len(8)
                .map_init(
                    || (vec![0.0; q * s], vec![0.0; q * q]),
                    |(y, gram), i| one(i, y, gram),
                )
                .collect()
        } else {
            let (mut y, mut gram) = (vec![0.0; q * s], vec![0.0; q * q]);
            (0..self.k).map(|i| one(i, &mut y, &mut gram)).collect()
        }
    }

    /// Cost (6.10) and gradient (6.11) at a continuous point `beta >= 0`:
    /// `F = -log det M(beta)`, `dF/dbeta_j = -tr(M^{-1} W_j)` (the gradient is invariant under
    /// the Jacobi scaling). When `M(beta)` is singular, both are taken of the regularised
    /// `F_delta = -log det(delta D + M(beta))` (original units, `delta` the ridge), which is
    /// convex and below `F`, so its linearisations are valid cuts as well; the flag says so.
    pub fn cost_gradient(&self, beta: &[f64]) -> Result<(f64, Vec<f64>, bool)> {
        self.check_beta(beta)?;
        let s = self.s;
        let mut m = Vec::new();
        self.sum_beta(beta, &mut m);
        let mut l = m.clone();
        let (logdet, regularised) = match cholesky_logdet(&mut l, s, self.singular_tol) {
            Some(v) => (v, false),
            None => {
                l.copy_from_slice(&m);
                for j in 0..s {
                    l[j * s + j] += self.ridge;
                }
                let v = cholesky_logdet(&mut l, s, 0.0).ok_or_else(|| {
                    Error::solver("the regularised Gramian sum is not positive definite")
                })?;
                (v, true)
            }
        };
        let grad = self.traces(&l).into_iter().map(|t| -t).collect();
        Ok((self.to_cost(logdet), grad, regularised))
    }

    /// The concavity bound at the linearisation point `M0 = sum beta_i W_i` (scaled units).
    ///
    /// For any `M0` positive definite and any `M` positive semidefinite, concavity of
    /// `log det` gives `log det M <= log det M0 + tr(M0^{-1} M) - s`. With `M = W_F + W_T`
    /// (`F` fixed in, `T` a completion within the remaining budget) the right-hand side is
    /// linear in the indicator of `T`, so `max_T` of it is bounded by the fractional knapsack
    /// of the values `tr(M0^{-1} W_i)` (the top-k sum for unit weights). Any positive
    /// definite `M0` gives a valid bound; the continuous relaxation's optimum gives the best
    /// one (then the bound equals the relaxation's value). Returned as a lower bound on the
    /// optimal cost in original units (`-inf` when `M(beta)` is singular).
    pub fn concavity_bound(&self, beta: &[f64]) -> Result<f64> {
        self.check_beta(beta)?;
        let s = self.s;
        let mut l = Vec::new();
        self.sum_beta(beta, &mut l);
        let Some(logdet) = cholesky_logdet(&mut l, s, RELAX_PIVOT_MIN) else {
            return Ok(f64::NEG_INFINITY);
        };
        let traces = self.traces(&l);
        let at = Linearisation {
            logdet,
            s,
            tr_fixed: 0.0,
            traces: &traces,
            weights: &self.weights,
            unit_weights: self.unit_weights,
            budget: self.budget,
        };
        Ok(self.to_cost(bound::concavity(&at, &mut Vec::new()).0))
    }
}
