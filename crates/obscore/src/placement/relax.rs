//! The node relaxation of the branch and bound: `max log det M(x)` over `0 <= x <= 1`,
//! `sum w x <= b`, by a diagonally scaled projected Newton ascent, and the fractional knapsack
//! that maximises a linear function over the same set (the concavity bound's inner problem).

use rayon::prelude::*;

use super::bound::{self, Linearisation};
use super::{Problem, PAR_MIN_WORK, RELAX_PIVOT_MIN};
use crate::dense::{cholesky_logdet, lower_inverse, times_columns, whitened_gram};

/// Maximum of `sum_j c_j v_j` over `0 <= v <= 1`, `sum_j w_j v_j <= b` (fractional knapsack;
/// `c >= 0`, `w > 0`). With unit weights and integer `b` this is the sum of the `b` largest `c`.
/// `order` returns the candidates by decreasing ratio `c_j / w_j`; with unit weights only its
/// first `ceil(b) + 1` entries are sorted (all a walk within the budget reads, even skipping
/// one candidate).
pub(super) fn knapsack_lp(c: &[f64], w: &[f64], unit: bool, b: f64, order: &mut Vec<usize>) -> f64 {
    knapsack_solve(c, w, unit, b, order, None)
}

/// [`knapsack_lp`] that also writes its solution `v` into `pick` (when given; length of `c`).
pub(super) fn knapsack_solve(
    c: &[f64],
    w: &[f64],
    unit: bool,
    b: f64,
    order: &mut Vec<usize>,
    mut pick: Option<&mut [f64]>,
) -> f64 {
    if let Some(v) = pick.as_deref_mut() {
        v.fill(0.0);
    }
    order.clear();
    order.extend(0..c.len());
    if unit {
        let by = |x: &usize, y: &usize| c[*y].total_cmp(&c[*x]).then(x.cmp(y));
        let head = if b.is_finite() && b >= 0.0 {
            (b.ceil() as usize).saturating_add(1)
        } else {
            c.len()
        };
        if head < c.len() {
            order.select_nth_unstable_by(head, by);
            order[..head].sort_unstable_by(by);
        } else {
            order.sort_unstable_by(by);
        }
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
        if let Some(v) = pick.as_deref_mut() {
            v[j] = take;
        }
    }
    total
}

/// Projection of `y` onto `{0 <= x <= 1, sum w x <= b}` in the metric `sum d_j (x_j - y_j)^2`:
/// `x_j = clip(y_j - lambda r_j, 0, 1)`, `r_j = w_j / d_j`, with the multiplier `lambda >= 0`
/// where the budget used, a piecewise linear nonincreasing function of `lambda`, meets `b`:
/// found exactly by walking its sorted breakpoints (`(y_j − 1) / r_j`, where `x_j` leaves 1,
/// and `y_j / r_j`, where it reaches 0). `scratch` holds the breakpoints.
pub(super) fn scaled_projection(
    y: &[f64],
    d: &[f64],
    w: &[f64],
    b: f64,
    x: &mut [f64],
    scratch: &mut Vec<(f64, usize)>,
) {
    let n = y.len();
    let used_at = |lambda: f64, x: &mut [f64]| -> f64 {
        let mut used = 0.0;
        for j in 0..n {
            let v = (y[j] - lambda * w[j] / d[j]).clamp(0.0, 1.0);
            x[j] = v;
            used += w[j] * v;
        }
        used
    };
    let used0 = used_at(0.0, x);
    if used0 <= b {
        return;
    }
    // Events along lambda > 0: (breakpoint, j) with j < n: x_j starts to fall from 1;
    // j >= n: x_{j-n} reaches 0.
    scratch.clear();
    let mut slope = 0.0; // d used / d lambda at lambda = 0+
    for j in 0..n {
        let r = w[j] / d[j];
        if y[j] > 1.0 {
            scratch.push(((y[j] - 1.0) / r, j));
        } else if y[j] > 0.0 {
            slope -= w[j] * r;
        }
        if y[j] > 0.0 {
            scratch.push((y[j] / r, n + j));
        }
    }
    scratch.sort_unstable_by(|a, c| a.0.total_cmp(&c.0).then(a.1.cmp(&c.1)));
    let (mut lam, mut used) = (0.0, used0);
    let mut lambda = f64::NAN;
    for &(bp, e) in scratch.iter() {
        let next = used + slope * (bp - lam);
        if next <= b {
            lambda = if slope < 0.0 {
                lam + (b - used) / slope
            } else {
                bp
            };
            break;
        }
        (lam, used) = (bp, next);
        let j = e % n;
        let wr = w[j] * w[j] / d[j];
        if e < n {
            slope -= wr;
        } else {
            slope += wr;
        }
    }
    if !lambda.is_finite() {
        lambda = lam;
    }
    // Rounding can leave the budget exceeded by a few ulps: step lambda up until it is not.
    let mut step = 1e-15 * lambda.abs().max(1e-300);
    for _ in 0..200 {
        if used_at(lambda, x) <= b {
            return;
        }
        lambda += step;
        step *= 2.0;
    }
}

/// Columns whitened together by one product `L⁻¹ G` in [`Problem::relax`] when its work is
/// split over threads (a constant: the blocks, not the threads, decide the arithmetic).
const SOLVE_COLUMNS: usize = 256;

/// Largest number of factor values [`Problem::relax`] gathers to whiten all free candidates by
/// one product (8 MB per node evaluated at a time); larger problems whiten per candidate.
pub(super) const GATHER_MAX: usize = 1 << 20;

/// The whitened factors `L⁻¹ G_j` of a node's free candidates at each relaxation iterate:
/// gathered once and whitened together by one product per iterate (split over threads in
/// blocks of a fixed number of columns, so that the result does not depend on the threads), or,
/// beyond `gather_max` values, one candidate at a time.
pub(super) struct Whitening {
    gathered: bool,
    goff: Vec<usize>,
    gcat: Vec<f64>,
    ycat: Vec<f64>,
    linv: Vec<f64>,
}

impl Whitening {
    pub(super) fn new(p: &Problem, free: &[usize], gather_max: usize) -> Whitening {
        let s = p.s;
        let total: usize = free.iter().map(|&i| p.ranks[i] * s).sum();
        let gathered = total <= gather_max;
        let (mut goff, mut gcat) = (Vec::new(), Vec::new());
        if gathered {
            goff.reserve(free.len() + 1);
            gcat.reserve(total);
            goff.push(0);
            for &i in free {
                gcat.extend_from_slice(p.factor(i));
                goff.push(gcat.len());
            }
        }
        Whitening {
            gathered,
            goff,
            ycat: vec![0.0; gcat.len()],
            gcat,
            linv: vec![0.0; if gathered { s * s } else { 0 }],
        }
    }

    /// `g_t = tr(M⁻¹ W_j)` and `h_t = tr((M⁻¹ W_j)²)` of the free candidates `j = free[t]`, with
    /// `L` the Cholesky factor of `M`.
    pub(super) fn traces(
        &mut self,
        p: &Problem,
        l: &[f64],
        free: &[usize],
        par: bool,
        g: &mut [f64],
        h: &mut [f64],
    ) {
        let s = p.s;
        if self.gathered {
            lower_inverse(l, s, &mut self.linv);
            let linv = &self.linv;
            if par {
                self.ycat
                    .par_chunks_mut(SOLVE_COLUMNS * s)
                    .zip(self.gcat.par_chunks(SOLVE_COLUMNS * s))
                    .for_each(|(dst, src)| times_columns(linv, s, s, src, dst));
            } else {
                times_columns(linv, s, s, &self.gcat, &mut self.ycat);
            }
            for t in 0..free.len() {
                (g[t], h[t]) = trace_and_frobenius(&self.ycat[self.goff[t]..self.goff[t + 1]], s);
            }
            return;
        }
        let q = p.max_rank().max(1);
        let one = |yb: &mut Vec<f64>, &i: &usize| {
            let y = &mut yb[..p.ranks[i] * s];
            y.copy_from_slice(p.factor(i));
            for col in y.chunks_exact_mut(s) {
                crate::dense::forward_solve(l, s, col);
            }
            trace_and_frobenius(y, s)
        };
        let gh: Vec<(f64, f64)> = if par {
            free.par_iter()
                .with_min_len(8)
                .map_init(|| vec![0.0; q * s], one)
                .collect()
        } else {
            let mut yb = vec![0.0; q * s];
            free.iter().map(|i| one(&mut yb, i)).collect()
        };
        for (t, (a, c)) in gh.into_iter().enumerate() {
            g[t] = a;
            h[t] = c;
        }
    }
}

/// `(tr(YᵀY), ‖YᵀY‖²_F)` for `Y` given as columns of length `s`: `tr(M⁻¹ W_j)` and
/// `tr((M⁻¹ W_j)²)` for the whitened factor `Y = L⁻¹ G_j`.
fn trace_and_frobenius(y: &[f64], s: usize) -> (f64, f64) {
    let q = y.len() / s;
    let (mut tr, mut fro) = (0.0, 0.0);
    for a in 0..q {
        let ya = &y[a * s..(a + 1) * s];
        let aa = crate::dense::dot(ya, ya);
        tr += aa;
        fro += aa * aa;
        for c in 0..a {
            let ac = crate::dense::dot(ya, &y[c * s..(c + 1) * s]);
            fro += 2.0 * ac * ac;
        }
    }
    (tr, fro)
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
    /// `m += Σ_t x_t W_{items[t]}` (the zero weights skipped).
    pub(super) fn add_weighted(&self, items: &[usize], x: &[f64], m: &mut [f64]) {
        for (&i, &xt) in items.iter().zip(x) {
            if xt != 0.0 {
                for (a, w) in m.iter_mut().zip(self.wmat(i)) {
                    *a += xt * w;
                }
            }
        }
    }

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
        let mut events = Vec::new();
        let y: Vec<f64> = x.to_vec();
        scaled_projection(&y, &ones, &wts, b, x, &mut events);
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
            scaled_projection(&y, &ones, &wts, b, x, &mut events);
        }
        let form = |x: &[f64], m: &mut Vec<f64>| {
            m.clear();
            m.extend_from_slice(base);
            p.add_weighted(free, x, m);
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
        let mut step_x = vec![0.0; n];
        let mut mt = vec![0.0; ss];
        let mut lt = vec![0.0; ss];
        let mut order = Vec::new();
        let mut best = f64::INFINITY;
        let mut lin_const = f64::INFINITY;
        let mut best_lin: Vec<f64> = Vec::new();
        let par = n * ss * q >= PAR_MIN_WORK;
        let mut white = Whitening::new(p, free, GATHER_MAX);
        for _it in 0..iters.max(1) {
            // Gradient and Hessian diagonal: g_j = tr(M^-1 W_j), h_j = tr((M^-1 W_j)^2).
            white.traces(p, &l, free, par, &mut g, &mut h);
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
            scaled_projection(&yv, &d, &wts, b, &mut xp, &mut events);
            let slope: f64 = (0..n).map(|t| g[t] * (xp[t] - x[t])).sum();
            if slope <= 1e-12 {
                break;
            }
            dir.iter_mut().for_each(|v| *v = 0.0);
            for t in 0..n {
                step_x[t] = xp[t] - x[t];
            }
            p.add_weighted(free, &step_x, &mut dir);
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
