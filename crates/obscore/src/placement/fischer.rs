//! The scaled Fischer (block Hadamard) bound of a node whose completions exactly fill the
//! space: the tighter bound of the square case `r · rank(W_i) = s` (no rank excess).
//!
//! Setting. A problem (the full one with nothing fixed, or the projected problem of
//! [`super::bound::Projected`] in the complement of the fixed sensors) in `d` dimensions whose
//! completions `T` (within the budget `b`) all have `q_T = Σ_{j ∈ T} ρ_j ≤ d`, `ρ_j = rank W_j`,
//! `W_j = G_j G_jᵀ` with `G_j` of `ρ_j` columns. A completion with `q_T < d` is singular. One
//! with `q_T = d` has a square factor `G_T = [G_j]_{j ∈ T}` (`d × d`), and for every positive
//! definite `Λ`
//!
//! ```text
//! log det W_T = log det(G_T G_Tᵀ) = log det(G_Tᵀ Λ G_T) − log det Λ
//!             ≤ Σ_{j ∈ T} log det(G_jᵀ Λ G_j) − log det Λ
//! ```
//!
//! by Fischer's inequality (the determinant of a positive semidefinite block matrix is at most
//! the product of the determinants of its diagonal blocks). With `c_j(Λ) = log det(G_jᵀ Λ G_j)`
//! and any real `α`, `Σ_{j ∈ T} c_j = α d + Σ_{j ∈ T} (c_j − α ρ_j)` on such `T`, so
//!
//! ```text
//! max_T log det W_T ≤ −log det Λ + α d + K(c − α ρ)
//! ```
//!
//! with `K` the fractional knapsack (budget `b`) of the shifted values: valid for every `Λ ≻ 0`
//! and every `α`, and of the form "constant + knapsack of per-candidate values" that
//! [`super::bound::fixings`] uses. For equal ranks `ρ` and unit weights the minimum over `α` is
//! the sum of the `d / ρ` largest `c_j` (every full-rank completion has exactly `d / ρ`
//! members).
//!
//! Relation to the concavity bound. At `Λ = M0⁻¹`, `log det X ≤ tr X − ρ` for the `ρ × ρ`
//! matrix `X = G_jᵀ M0⁻¹ G_j` gives `c_j + ρ_j ≤ tr(M0⁻¹ W_j)`, so at `α = −1` the bound is at
//! most `log det M0 − d + K(tr(M0⁻¹ W))`, the concavity bound at `M0`: the Fischer bound starts
//! below the relaxation's and is then lowered by descent in `Λ`. It is tight for a single set
//! (`Λ = W_T⁻¹` makes `G_Tᵀ Λ G_T = I`, and equality holds), so what remains is the gap between
//! `max_T min_Λ` and `min_Λ max_T`. On 200 rank-2 candidates in 20 dimensions (the benchmark's
//! family B) it is 0.7–0.9 nats below the concavity bound at the root and at nodes along the
//! search.
//!
//! Descent. In whitened coordinates `Y_j = T G_j` (`Λ = Tᵀ T`), the derivative of the bound at a
//! fixed knapsack solution `v` along `Λ' = Tᵀ (I + E) T` is `⟨H, E⟩` with `H = Σ_j v_j P_j − I`,
//! `P_j` the orthogonal projector on `range Y_j`. A step takes `I − η H = C Cᵀ` (Cholesky; the
//! step is halved when it is not positive definite), `Y_j ← Cᵀ Y_j`, `−log det Λ ← −log det Λ −
//! log det(I − η H)`, and is kept when the bound decreases (then `η` grows by half, else it is
//! halved). Every iterate gives a valid bound; the smallest is returned, so stopping early costs
//! tightness, never validity.

use super::relax::knapsack_solve;
use super::{Problem, RELAX_PIVOT_MIN};
use crate::dense::{
    cholesky_in_place, cholesky_logdet, forward_solve, lower_inverse, times_columns,
};

/// A Fischer bound (scaled `log det`) and its linear form for [`super::bound::fixings`]:
/// `bound = lin_const + knapsack(lin)`, and `lin_const + Σ_{j ∈ T} lin_j` bounds every single
/// completion `T`.
pub(super) struct FischerBound {
    pub bound: f64,
    pub pruned: bool,
    pub lin_const: f64,
    pub lin: Vec<f64>,
}

/// Smallest Cholesky pivot of the small `ρ × ρ` blocks (a smaller one counts as that: the
/// block is numerically singular and its `c_j` is about `log 1e-300`).
const BLOCK_PIVOT_MIN: f64 = 1e-300;

/// `det(Yᵀ Y)` for `Y` of `q <= 2` columns of length `d`, floored as in [`block_logdet`] (its
/// logarithm is that function's value).
fn block_det(y: &[f64], d: usize, q: usize) -> f64 {
    let col = |a: usize| &y[a * d..(a + 1) * d];
    let a = crate::dense::dot(col(0), col(0)).max(BLOCK_PIVOT_MIN);
    if q == 1 {
        return a;
    }
    let b = crate::dense::dot(col(0), col(1));
    let c = crate::dense::dot(col(1), col(1));
    (a * (c - b * b / a).max(BLOCK_PIVOT_MIN)).max(f64::MIN_POSITIVE)
}

/// `log det(Yᵀ Y)` for `Y` of `q` columns of length `d` (closed form for `q <= 2`), never
/// below `log BLOCK_PIVOT_MIN` per column.
fn block_logdet(y: &[f64], d: usize, q: usize, gram: &mut [f64]) -> f64 {
    let col = |a: usize| &y[a * d..(a + 1) * d];
    match q {
        1 | 2 => block_det(y, d, q).ln(),
        _ => {
            for a in 0..q {
                for b in 0..=a {
                    let v = crate::dense::dot(col(a), col(b));
                    gram[a * q + b] = v;
                    gram[b * q + a] = v;
                }
            }
            let mut logdet = 0.0;
            // Cholesky with floored pivots (row-major lower triangle in place)
            for i in 0..q {
                for j in 0..i {
                    let mut v = gram[i * q + j];
                    for t in 0..j {
                        v -= gram[i * q + t] * gram[j * q + t];
                    }
                    gram[i * q + j] = v / gram[j * q + j];
                }
                let mut p = gram[i * q + i];
                for t in 0..i {
                    p -= gram[i * q + t] * gram[i * q + t];
                }
                let p = p.max(BLOCK_PIVOT_MIN);
                gram[i * q + i] = p.sqrt();
                logdet += p.ln();
            }
            logdet
        }
    }
}

/// Equal ranks `ρ` and unit weights: the number `d / ρ` of members of every full-rank
/// completion, or `None` when no completion of `n` candidates within the budget `b` has rank d.
fn full_rank_members(rho: usize, d: usize, n: usize, b: f64) -> Option<usize> {
    let m = d.checked_div(rho)?;
    (m * rho == d && m <= n && m as f64 <= b + 1e-9).then_some(m)
}

/// Puts the `m` largest `c` (ties: the lower index) first in `order` (unsorted among
/// themselves), the rest after.
fn select_top(c: &[f64], m: usize, order: &mut Vec<usize>) {
    order.clear();
    order.extend(0..c.len());
    if m < c.len() {
        order.select_nth_unstable_by(m, |x, y| c[*y].total_cmp(&c[*x]).then(x.cmp(y)));
    }
}

/// The exact-rank knapsack: an upper bound/// The exact-rank knapsack: an upper bound on `max Σ_{j ∈ T} c_j` over the sets `T` with
/// `Σ_{j ∈ T} ρ_j = d` within the budget, as `min_α α d + K(c − α ρ)` (see the module
/// docstring). Returns (the bound, the `α` that gave it) and the knapsack's solution at that
/// `α` in `pick` (weights in `[0, 1]`); `−inf` when no set of rank `d` fits.
#[allow(clippy::too_many_arguments)]
pub(super) fn exact_rank_knapsack(
    c: &[f64],
    rho: &[usize],
    w: &[f64],
    unit: bool,
    b: f64,
    d: usize,
    order: &mut Vec<usize>,
    pick: &mut Vec<f64>,
) -> (f64, f64) {
    let n = c.len();
    pick.clear();
    pick.resize(n, 0.0);
    let df = d as f64;
    let uniform = rho.first().is_some_and(|&r0| rho.iter().all(|&r| r == r0));
    if unit && uniform {
        let r0 = rho[0];
        let Some(m) = full_rank_members(r0, d, n, b) else {
            return (f64::NEG_INFINITY, 0.0);
        };
        select_top(c, m, order);
        let top = &order[..m];
        let sum: f64 = top.iter().map(|&j| c[j]).sum();
        if sum == f64::NEG_INFINITY || sum.is_nan() {
            return (f64::NEG_INFINITY, 0.0);
        }
        for &j in top {
            pick[j] = 1.0;
        }
        // α at the (m+1)-th value: exactly the top m shifted values are positive
        let alpha = if m < n {
            let cm = c[order[m]];
            if cm.is_finite() {
                cm / r0 as f64
            } else {
                top.iter().map(|&j| c[j]).fold(f64::INFINITY, f64::min) / r0 as f64 - 1.0
            }
        } else {
            top.iter().map(|&j| c[j]).fold(f64::INFINITY, f64::min) / r0 as f64 - 1.0
        };
        return (sum, alpha);
    }
    // General ranks or weights: the dual function g(α) = α d + K(c − α ρ) is convex and
    // piecewise linear with subgradient d − Σ ρ_j v_j(α); bisection on its sign.
    let mut shifted = vec![0.0; n];
    let mut eval = |alpha: f64, pick: &mut Vec<f64>| -> (f64, f64) {
        for j in 0..n {
            shifted[j] = c[j] - alpha * rho[j] as f64;
        }
        let v = knapsack_solve(&shifted, w, unit, b, order, Some(&mut pick[..]));
        let rank: f64 = (0..n).map(|j| pick[j] * rho[j] as f64).sum();
        (alpha * df + v, df - rank)
    };
    let finite: Vec<f64> = (0..n)
        .filter(|&j| c[j].is_finite() && rho[j] > 0)
        .map(|j| c[j] / rho[j] as f64)
        .collect();
    if finite.is_empty() {
        return (f64::NEG_INFINITY, 0.0);
    }
    let cmin = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let cmax = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut best = (f64::INFINITY, 0.0);
    let keep = |v: f64, alpha: f64, best: &mut (f64, f64)| {
        if v < best.0 {
            *best = (v, alpha);
        }
    };
    let (v, _) = eval(-1.0, pick);
    keep(v, -1.0, &mut best);
    let mut hi = cmax + 1.0;
    let mut lo = cmin - 1.0;
    let (v, mut slope_lo) = eval(lo, pick);
    keep(v, lo, &mut best);
    let mut widen = 0;
    while slope_lo > 0.0 && widen < 60 {
        lo -= 2.0 * (lo.abs() + 1.0);
        let (v, s) = eval(lo, pick);
        keep(v, lo, &mut best);
        slope_lo = s;
        widen += 1;
    }
    if slope_lo > 0.0 {
        // the budget cannot reach rank d even fractionally: no full-rank set
        return (f64::NEG_INFINITY, 0.0);
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let (v, s) = eval(mid, pick);
        keep(v, mid, &mut best);
        if s > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
        if hi - lo <= 1e-12 * (1.0 + mid.abs()) {
            break;
        }
    }
    let (v, _) = eval(best.1, pick);
    (v.min(best.0), best.1)
}

impl Problem {
    /// The Fischer bound of the candidates `free` of this problem with budget `b`, nothing
    /// fixed, when every completion has rank at most `s` (the caller checks this: see the
    /// module docstring), started at `Λ = M0⁻¹` with `M0 = Σ_j x_j W_j` (the relaxed point) and
    /// lowered by `iters` descent steps; it stops as soon as the bound is below `level`.
    /// `None` when `M0` is not positive definite.
    pub(super) fn fischer(
        &self,
        free: &[usize],
        b: f64,
        x: &[f64],
        iters: usize,
        level: f64,
    ) -> Option<FischerBound> {
        let d = self.s;
        let n = free.len();
        let mut l = vec![0.0; d * d];
        self.add_weighted(free, x, &mut l);
        let logdet_m0 = cholesky_logdet(&mut l, d, RELAX_PIVOT_MIN)?;
        // Y_j = L⁻¹ G_j (Λ = M0⁻¹ = L⁻ᵀ L⁻¹), columns concatenated.
        let rho: Vec<usize> = free.iter().map(|&i| self.ranks[i]).collect();
        let mut off = Vec::with_capacity(n + 1);
        off.push(0);
        for &q in &rho {
            off.push(off.last().unwrap() + q * d);
        }
        let mut gcat = Vec::with_capacity(off[n]);
        for &i in free {
            gcat.extend_from_slice(self.factor(i));
        }
        let mut linv = vec![0.0; d * d];
        lower_inverse(&l, d, &mut linv);
        let mut y = vec![0.0; off[n]];
        times_columns(&linv, d, d, &gcat, &mut y);
        let wts: Vec<f64> = free.iter().map(|&i| self.weights[i]).collect();
        let unit = self.unit_weights;
        let qmax = rho.iter().copied().max().unwrap_or(1).max(1);
        let mut gram = vec![0.0; qmax * qmax];
        let mut c = vec![0.0; n];
        let mut order = Vec::new();
        let mut pick = Vec::new();
        // Equal ranks ≤ 2 and unit weights: every full-rank completion has m = d / ρ members,
        // and during the descent the top m are chosen by their determinants (log is monotone):
        // `c` then holds det(Y_jᵀ Y_j), and only the m chosen take a logarithm until the end.
        let fast = unit && n > 0 && rho[0] <= 2 && rho.iter().all(|&q| q == rho[0]);
        // the bound at the current Y and constant −log det Λ
        let mut value = |y: &[f64],
                         konst: f64,
                         c: &mut [f64],
                         order: &mut Vec<usize>,
                         pick: &mut Vec<f64>|
         -> (f64, f64) {
            if !fast {
                for j in 0..n {
                    c[j] = block_logdet(&y[off[j]..off[j + 1]], d, rho[j], &mut gram);
                }
                let (v, alpha) = exact_rank_knapsack(c, &rho, &wts, unit, b, d, order, pick);
                return (konst + v, alpha);
            }
            for j in 0..n {
                c[j] = block_det(&y[off[j]..off[j + 1]], d, rho[0]);
            }
            pick.clear();
            pick.resize(n, 0.0);
            let Some(m) = full_rank_members(rho[0], d, n, b) else {
                return (f64::NEG_INFINITY, 0.0);
            };
            select_top(c, m, order);
            let mut sum = 0.0;
            for &j in &order[..m] {
                sum += c[j].ln();
                pick[j] = 1.0;
            }
            (konst + sum, f64::NAN)
        };
        let mut konst = logdet_m0;
        let (mut phi, mut alpha) = value(&y, konst, &mut c, &mut order, &mut pick);
        // only decreasing steps are kept: the current point is the best one
        let settle = |bound: f64, konst: f64, alpha: f64, c: &mut [f64], order: &mut Vec<usize>| {
            // the logarithms of the determinants and the bound from them (the fast path)
            if !fast || bound == f64::NEG_INFINITY {
                return (bound, alpha);
            }
            for v in c.iter_mut() {
                *v = v.ln();
            }
            let mut pick = Vec::new();
            let (v, alpha) = exact_rank_knapsack(c, &rho, &wts, unit, b, d, order, &mut pick);
            (konst + v, alpha)
        };
        let finish = |bound: f64, konst: f64, alpha: f64, c: &[f64], pruned: bool| {
            if bound == f64::NEG_INFINITY {
                return FischerBound {
                    bound,
                    pruned: true,
                    lin_const: f64::NEG_INFINITY,
                    lin: vec![f64::NEG_INFINITY; c.len()],
                };
            }
            let lin = c
                .iter()
                .zip(&rho)
                .map(|(&cj, &q)| cj - alpha * q as f64)
                .collect();
            FischerBound {
                bound,
                pruned,
                lin_const: konst + alpha * d as f64,
                lin,
            }
        };
        if phi < level {
            let (bound, alpha) = settle(phi, konst, alpha, &mut c, &mut order);
            return Some(finish(bound, konst, alpha, &c, true));
        }
        let mut h = vec![0.0; d * d];
        let mut a = vec![0.0; d * d];
        let mut upper = vec![0.0; d * d];
        let mut yt = y.clone();
        let mut ct = c.clone();
        let mut pick_t = Vec::new();
        let mut z = vec![0.0; qmax];
        let mut qrows = vec![0.0; d * qmax];
        let mut gh = vec![0.0; qmax * qmax];
        let mut eta = 0.3;
        let mut fresh = true;
        for _ in 0..iters {
            if fresh {
                // H = Σ v_j P_j − I, P_j = Y_j (Y_jᵀ Y_j)⁻¹ Y_jᵀ = Q Qᵀ with Q = Y_j R⁻¹
                // (R the Cholesky factor of the block's Gram matrix).
                h.iter_mut().for_each(|v| *v = 0.0);
                for i in 0..d {
                    h[i * d + i] = -1.0;
                }
                for j in 0..n {
                    let v = pick[j];
                    if v <= 0.0 {
                        continue;
                    }
                    let q = rho[j];
                    let yj = &y[off[j]..off[j + 1]];
                    // Gram and its Cholesky factor (row-major lower in `gram`)
                    for p in 0..q {
                        for r in 0..=p {
                            let g =
                                crate::dense::dot(&yj[p * d..(p + 1) * d], &yj[r * d..(r + 1) * d]);
                            gh[p * q + r] = g;
                            gh[r * q + p] = g;
                        }
                    }
                    if !cholesky_in_place(&mut gh[..q * q], q, 0.0) {
                        continue;
                    }
                    // rows of Q: R z = (row r of Y_j)
                    for r in 0..d {
                        for p in 0..q {
                            z[p] = yj[p * d + r];
                        }
                        forward_solve(&gh[..q * q], q, &mut z[..q]);
                        qrows[r * q..(r + 1) * q].copy_from_slice(&z[..q]);
                    }
                    for r1 in 0..d {
                        let q1 = &qrows[r1 * q..(r1 + 1) * q];
                        for r2 in 0..=r1 {
                            let q2 = &qrows[r2 * q..(r2 + 1) * q];
                            let dotp: f64 = q1.iter().zip(q2).map(|(u, w)| u * w).sum();
                            h[r1 * d + r2] += v * dotp;
                        }
                    }
                }
                for r1 in 0..d {
                    for r2 in 0..r1 {
                        h[r2 * d + r1] = h[r1 * d + r2];
                    }
                }
                let norm: f64 = h.iter().map(|v| v * v).sum::<f64>().sqrt();
                if norm < 1e-9 {
                    break;
                }
                fresh = false;
            }
            // A = I − η H = C Cᵀ
            for (t, (av, hv)) in a.iter_mut().zip(&h).enumerate() {
                *av = -eta * hv + if t % (d + 1) == 0 { 1.0 } else { 0.0 };
            }
            let Some(logdet_a) = cholesky_logdet(&mut a, d, RELAX_PIVOT_MIN) else {
                eta *= 0.5;
                continue;
            };
            // Y' = Cᵀ Y (`upper` = Cᵀ row-major, zero below the diagonal)
            for i in 0..d {
                for k in i..d {
                    upper[i * d + k] = a[k * d + i];
                }
            }
            times_columns(&upper, d, d, &y, &mut yt);
            let kt = konst - logdet_a;
            let (phit, alphat) = value(&yt, kt, &mut ct, &mut order, &mut pick_t);
            if phit < phi {
                std::mem::swap(&mut y, &mut yt);
                std::mem::swap(&mut c, &mut ct);
                std::mem::swap(&mut pick, &mut pick_t);
                konst = kt;
                phi = phit;
                alpha = alphat;
                if phi < level {
                    let (bound, alpha) = settle(phi, konst, alpha, &mut c, &mut order);
                    return Some(finish(bound, konst, alpha, &c, bound < level));
                }
                eta *= 1.5;
                fresh = true;
            } else {
                eta *= 0.5;
                if eta < 1e-8 {
                    break;
                }
            }
        }
        let (bound, alpha) = settle(phi, konst, alpha, &mut c, &mut order);
        Some(finish(bound, konst, alpha, &c, bound < level))
    }
}
