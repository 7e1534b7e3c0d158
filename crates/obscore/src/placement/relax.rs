//! The node relaxation of the branch and bound: `max log det M(x)` over `0 <= x <= 1`,
//! `sum w x <= b`, by a diagonally scaled projected Newton ascent, and the fractional knapsack
//! that maximises a linear function over the same set (the concavity bound's inner problem).

use rayon::prelude::*;

use super::bound::{self, Linearisation};
use super::{Problem, PAR_MIN_WORK, RELAX_PIVOT_MIN};
use crate::dense::{cholesky_logdet, whitened_gram};

/// Maximum of `sum_j c_j v_j` over `0 <= v <= 1`, `sum_j w_j v_j <= b` (fractional knapsack;
/// `c >= 0`, `w > 0`). With unit weights and integer `b` this is the sum of the `b` largest `c`.
pub(super) fn knapsack_lp(c: &[f64], w: &[f64], unit: bool, b: f64, order: &mut Vec<usize>) -> f64 {
    order.clear();
    order.extend(0..c.len());
    if unit {
        order.sort_unstable_by(|&x, &y| c[y].total_cmp(&c[x]).then(x.cmp(&y)));
    } else {
        order.sort_unstable_by(|&x, &y| (c[y] / w[y]).total_cmp(&(c[x] / w[x])).then(x.cmp(&y)));
    }
    let mut left = b;
    let mut total = 0.0;
    for &j in order.iter() {
        if left <= 0.0 || c[j] <= 0.0 {
            break;
        }
        let take = (left / w[j]).min(1.0);
        total += take * c[j];
        left -= take * w[j];
    }
    total
}

/// Projection of `y` onto `{0 <= x <= 1, sum w x <= b}` in the metric `sum d_j (x_j - y_j)^2`:
/// `x_j = clip(y_j - lambda w_j / d_j, 0, 1)` with the multiplier found by bisection.
fn scaled_projection(y: &[f64], d: &[f64], w: &[f64], b: f64, x: &mut [f64]) {
    let at = |lambda: f64, x: &mut [f64]| -> f64 {
        let mut used = 0.0;
        for j in 0..y.len() {
            let v = (y[j] - lambda * w[j] / d[j]).clamp(0.0, 1.0);
            x[j] = v;
            used += w[j] * v;
        }
        used
    };
    if at(0.0, x) <= b {
        return;
    }
    let mut lo = 0.0;
    let mut hi = y
        .iter()
        .zip(d.iter().zip(w))
        .map(|(&yj, (&dj, &wj))| (yj * dj / wj).max(0.0))
        .fold(0.0, f64::max)
        + 1e-300;
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if at(mid, x) > b {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * hi {
            break;
        }
    }
    at(hi, x);
}

/// Result of one node relaxation.
pub(super) struct Relaxed {
    /// Smallest concavity bound over the iterates (scaled `log det`), `+inf` when none.
    pub bound: f64,
    pub pruned: bool,
    /// The linearisation of the bound: `bound = lin_const + knapsack(lin)` with `lin` the
    /// traces `tr(M0⁻¹ W_j)` of the free candidates at the iterate that gave it (empty when
    /// there is none).
    pub lin_const: f64,
    pub lin: Vec<f64>,
}

impl Problem {
    /// Approximate node relaxation by a diagonally scaled projected Newton ascent, returning
    /// the smallest concavity bound seen. `prune_below`: stop as soon as the bound is below.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn relax(
        &self,
        base: &[f64],
        fixed: &[usize],
        free: &[usize],
        b: f64,
        x: &mut [f64],
        iters: usize,
        prune_below: f64,
    ) -> Relaxed {
        let p = self;
        let s = p.s;
        let ss = s * s;
        let n = free.len();
        let wts: Vec<f64> = free.iter().map(|&i| p.weights[i]).collect();
        let ones = vec![1.0; n];
        let y: Vec<f64> = x.to_vec();
        scaled_projection(&y, &ones, &wts, b, x);
        let used: f64 = x.iter().zip(&wts).map(|(a, c)| a * c).sum();
        // Fill an empty start (e.g. an exclude child) uniformly.
        let total_w: f64 = wts.iter().sum();
        let unif = (b / total_w).min(1.0);
        if used < 0.5 * b.min(total_w) {
            let extra = ((b - used) / total_w).max(0.0);
            for v in x.iter_mut() {
                *v = (*v + extra).min(1.0);
            }
            let y: Vec<f64> = x.to_vec();
            scaled_projection(&y, &ones, &wts, b, x);
        }
        let form = |x: &[f64], m: &mut Vec<f64>| {
            m.clear();
            m.extend_from_slice(base);
            for (t, &i) in free.iter().enumerate() {
                if x[t] != 0.0 {
                    for (a, w) in m.iter_mut().zip(p.wmat(i)) {
                        *a += x[t] * w;
                    }
                }
            }
        };
        let mut m = Vec::with_capacity(ss);
        let mut l = Vec::with_capacity(ss);
        let mut logdet = None;
        for attempt in 0..3 {
            if attempt == 1 {
                for v in x.iter_mut() {
                    *v = 0.5 * *v + 0.5 * unif;
                }
            } else if attempt == 2 {
                for v in x.iter_mut() {
                    *v = unif;
                }
            }
            form(x, &mut m);
            l.clone_from(&m);
            logdet = cholesky_logdet(&mut l, s, RELAX_PIVOT_MIN);
            if logdet.is_some() {
                break;
            }
        }
        let Some(mut logdet) = logdet else {
            return Relaxed {
                bound: f64::INFINITY,
                pruned: false,
                lin_const: f64::INFINITY,
                lin: Vec::new(),
            };
        };
        let q = p.max_rank().max(1);
        let mut ybuf = vec![0.0; q * s];
        let mut gram = vec![0.0; q * q];
        let mut g = vec![0.0; n];
        let mut h = vec![0.0; n];
        let mut d = vec![0.0; n];
        let mut yv = vec![0.0; n];
        let mut xp = vec![0.0; n];
        let mut dir = vec![0.0; ss];
        let mut mt = vec![0.0; ss];
        let mut lt = vec![0.0; ss];
        let mut order = Vec::new();
        let mut best = f64::INFINITY;
        let mut lin_const = f64::INFINITY;
        let mut best_lin: Vec<f64> = Vec::new();
        let par = n * ss * q >= PAR_MIN_WORK;
        for _it in 0..iters.max(1) {
            // Gradient and Hessian diagonal: g_j = tr(M^-1 W_j), h_j = tr((M^-1 W_j)^2).
            if par {
                let gh: Vec<(f64, f64)> = free
                    .par_iter()
                    .with_min_len(8)
                    .map_init(
                        || (vec![0.0; q * s], vec![0.0; q * q]),
                        |(yb, gr), &i| {
                            let qi = p.ranks[i];
                            whitened_gram(&l, s, p.factor(i), qi, yb, gr);
                            let tr: f64 = (0..qi).map(|a| gr[a * qi + a]).sum();
                            let fro: f64 = gr[..qi * qi].iter().map(|v| v * v).sum();
                            (tr, fro)
                        },
                    )
                    .collect();
                for (t, (a, c)) in gh.into_iter().enumerate() {
                    g[t] = a;
                    h[t] = c;
                }
            } else {
                for (t, &i) in free.iter().enumerate() {
                    let qi = p.ranks[i];
                    whitened_gram(&l, s, p.factor(i), qi, &mut ybuf, &mut gram);
                    g[t] = (0..qi).map(|a| gram[a * qi + a]).sum();
                    h[t] = gram[..qi * qi].iter().map(|v| v * v).sum();
                }
            }
            let mut tr_fixed = 0.0;
            for &i in fixed {
                let qi = p.ranks[i];
                whitened_gram(&l, s, p.factor(i), qi, &mut ybuf, &mut gram);
                tr_fixed += (0..qi).map(|a| gram[a * qi + a]).sum::<f64>();
            }
            let at = Linearisation {
                logdet,
                s,
                tr_fixed,
                traces: &g,
                weights: &wts,
                unit_weights: p.unit_weights,
                budget: b,
            };
            let (u, lin) = bound::concavity(&at, &mut order);
            if u < best {
                best = u;
                lin_const = u - lin;
                best_lin.clone_from(&g);
            }
            if best < prune_below {
                return Relaxed {
                    bound: best,
                    pruned: true,
                    lin_const,
                    lin: best_lin,
                };
            }
            let xg: f64 = x.iter().zip(&g).map(|(a, c)| a * c).sum();
            if lin - xg <= 1e-9 {
                break;
            }
            // Scaled projected Newton step with backtracking.
            let hmax = h.iter().cloned().fold(0.0, f64::max);
            for t in 0..n {
                d[t] = h[t].max(1e-8 * hmax).max(1e-300);
                yv[t] = x[t] + g[t] / d[t];
            }
            scaled_projection(&yv, &d, &wts, b, &mut xp);
            let slope: f64 = (0..n).map(|t| g[t] * (xp[t] - x[t])).sum();
            if slope <= 1e-12 {
                break;
            }
            dir.iter_mut().for_each(|v| *v = 0.0);
            for (t, &i) in free.iter().enumerate() {
                let c = xp[t] - x[t];
                if c != 0.0 {
                    for (a, w) in dir.iter_mut().zip(p.wmat(i)) {
                        *a += c * w;
                    }
                }
            }
            let mut step = 1.0;
            let mut accepted = None;
            for _ in 0..30 {
                for ((a, &mm), &dd) in mt.iter_mut().zip(&m).zip(&dir) {
                    *a = mm + step * dd;
                }
                lt.copy_from_slice(&mt);
                if let Some(v) = cholesky_logdet(&mut lt, s, RELAX_PIVOT_MIN) {
                    if v >= logdet + 1e-4 * step * slope {
                        accepted = Some(v);
                        break;
                    }
                }
                step *= 0.5;
            }
            let Some(v) = accepted else { break };
            for t in 0..n {
                x[t] += step * (xp[t] - x[t]);
            }
            std::mem::swap(&mut m, &mut mt);
            std::mem::swap(&mut l, &mut lt);
            logdet = v;
        }
        Relaxed {
            bound: best,
            pruned: false,
            lin_const,
            lin: best_lin,
        }
    }
}
