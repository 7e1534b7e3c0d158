//! The unscented Kalman filter: scaled unscented transform, additive noise, continuous
//! dynamics between discrete measurements; the sigma points of every run are lanes of one
//! batch of the integrator.
//!
//! One step, for each run with estimate (x, P) at t_{k−1} (Wan & van der Merwe 2000, the
//! algorithm of filterpy's `UnscentedKalmanFilter` with `MerweScaledSigmaPoints`):
//!
//! ```text
//! λ = α²(n + κ) − n,   P = L Lᵀ (lower Cholesky)
//! χ_0 = x,   χ_i = x + √(n+λ) L e_i,   χ_{n+i} = x − √(n+λ) L e_i          (i = 1..n)
//! Wm_0 = λ/(n+λ),  Wc_0 = Wm_0 + 1 − α² + β,  Wm_i = Wc_i = 1/(2(n+λ))
//! predict:  χ_i ← flow of ẋ = f(x, u, t) from t_{k−1} to t_k   (all lanes at once)
//!           x⁻ = Σ Wm_i χ_i,   P⁻ = Σ Wc_i (χ_i − x⁻)(χ_i − x⁻)ᵀ + Q
//! update:   χ_i ← sigma points of (x⁻, P⁻)  (drawn again, so that Q is represented)
//!           z_i = h(χ_i, u(t_k), t_k),  ẑ = Σ Wm_i z_i
//!           S = Σ Wc_i (z_i − ẑ)(z_i − ẑ)ᵀ + R,   Pxz = Σ Wc_i (χ_i − x⁻)(z_i − ẑ)ᵀ
//!           x = x⁻ + Pxz S⁻¹ (y_k − ẑ),   P = P⁻ − Pxz S⁻¹ Pxzᵀ
//! ```
//!
//! Means are accumulated relative to χ_0 (x̄ = χ_0 + Σ_{i≥1} Wm_i (χ_i − χ_0)), which avoids
//! the cancellation of the large weights of a small α.

use rayon::prelude::*;

use super::{
    check_prior, check_record, cholesky_lower, filter_record, first_error, kalman_update, outputs,
    propagate, relabel, symmetrize, Estimate, Filter, FilterState, Noise, UpdateError,
    UpdateScratch,
};
use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::input::Input;
use crate::lanes;
use crate::ode::Method;

/// Default α of the scaled unscented transform.
pub const ALPHA: f64 = 1e-3;
/// Default β (2 is optimal for a Gaussian prior).
pub const BETA: f64 = 2.0;
/// Default κ.
pub const KAPPA: f64 = 0.0;

/// The parameters α, β, κ of the scaled unscented transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UkfParams {
    pub alpha: f64,
    pub beta: f64,
    pub kappa: f64,
}

impl Default for UkfParams {
    /// α = 10⁻³, β = 2, κ = 0.
    fn default() -> Self {
        UkfParams {
            alpha: ALPHA,
            beta: BETA,
            kappa: KAPPA,
        }
    }
}

/// The 2n + 1 scaled sigma points of an n-dimensional Gaussian and their weights.
#[derive(Debug, Clone, PartialEq)]
pub struct SigmaPoints {
    /// The dimension n.
    pub n: usize,
    /// λ = α²(n + κ) − n.
    pub lambda: f64,
    /// Mean weights Wm (2n + 1).
    pub wm: Vec<f64>,
    /// Covariance weights Wc (2n + 1).
    pub wc: Vec<f64>,
}

impl SigmaPoints {
    /// The weights for dimension `n` and parameters `params` (α > 0, n + λ > 0).
    ///
    /// # Example
    /// ```
    /// use obscore::estimation::{SigmaPoints, UkfParams};
    /// let s = SigmaPoints::new(2, &UkfParams { alpha: 1.0, beta: 2.0, kappa: 1.0 }).unwrap();
    /// assert_eq!(s.lambda, 1.0);
    /// assert!((s.wm.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    /// ```
    pub fn new(n: usize, params: &UkfParams) -> Result<SigmaPoints> {
        let UkfParams { alpha, beta, kappa } = *params;
        if !(alpha.is_finite() && alpha > 0.0) {
            return Err(Error::value(
                "alpha",
                format!("must be positive and finite, got {alpha}"),
            ));
        }
        if !beta.is_finite() || !kappa.is_finite() {
            return Err(Error::value(
                "beta, kappa",
                format!("must be finite, got beta = {beta}, kappa = {kappa}"),
            ));
        }
        let nf = n as f64;
        let lambda = alpha * alpha * (nf + kappa) - nf;
        if nf + lambda <= 0.0 {
            return Err(Error::value(
                "kappa",
                format!(
                    "alpha = {alpha}, kappa = {kappa} give n + λ = α²(n + κ) = {} ≤ 0 for \
                     n = {n}; choose κ > −n",
                    nf + lambda
                ),
            ));
        }
        let c = 0.5 / (nf + lambda);
        let mut wm = vec![c; 2 * n + 1];
        let mut wc = vec![c; 2 * n + 1];
        wm[0] = lambda / (nf + lambda);
        wc[0] = wm[0] + 1.0 - alpha * alpha + beta;
        Ok(SigmaPoints { n, lambda, wm, wc })
    }

    /// The number of points, 2n + 1.
    pub fn count(&self) -> usize {
        2 * self.n + 1
    }

    /// Writes the points of (x, P) as rows of `out` ((2n + 1) × n, lane-major); `l` is n × n
    /// scratch. False when P is not positive definite.
    pub fn draw(&self, x: &[f64], p: &[f64], l: &mut [f64], out: &mut [f64]) -> bool {
        let n = self.n;
        if !cholesky_lower(p, n, l) {
            return false;
        }
        let c = (n as f64 + self.lambda).sqrt();
        out[..n].copy_from_slice(x);
        for i in 0..n {
            let (plus, minus) = (1 + i, 1 + n + i);
            for a in 0..n {
                let d = c * l[a * n + i];
                out[plus * n + a] = x[a] + d;
                out[minus * n + a] = x[a] - d;
            }
        }
        true
    }

    /// The weighted mean Σ Wm_i z_i of the rows of `z` ((2n + 1) × d), accumulated relative
    /// to row 0.
    pub fn mean(&self, z: &[f64], d: usize, out: &mut [f64]) {
        out[..d].copy_from_slice(&z[..d]);
        for a in 0..d {
            let z0 = z[a];
            let mut acc = 0.0;
            for i in 1..self.count() {
                acc += self.wm[i] * (z[i * d + a] - z0);
            }
            out[a] += acc;
        }
    }

    /// `out` (da × db) = Σ Wc_i (a_i − ma)(b_i − mb)ᵀ over the rows of `a` ((2n+1) × da) and
    /// `b` ((2n+1) × db).
    pub fn cross(&self, a: &[f64], ma: &[f64], b: &[f64], mb: &[f64], out: &mut [f64]) {
        let (da, db) = (ma.len(), mb.len());
        out[..da * db].fill(0.0);
        for i in 0..self.count() {
            let w = self.wc[i];
            let (ai, bi) = (&a[i * da..(i + 1) * da], &b[i * db..(i + 1) * db]);
            for r in 0..da {
                let v = w * (ai[r] - ma[r]);
                for (o, (&bc, &m)) in out[r * db..(r + 1) * db].iter_mut().zip(bi.iter().zip(mb)) {
                    *o += v * (bc - m);
                }
            }
        }
    }
}

/// An unscented Kalman filter over `runs` independent runs of one model (a [`Filter`]; [`ukf()`]
/// runs a whole record in one call).
pub struct Ukf<'m> {
    model: &'m dyn Dynamics,
    points: SigmaPoints,
    noise: Noise,
    method: Method,
    st: FilterState,
    /// sigma points, lane-major (runs · (2n + 1)) × n
    sig: Vec<f64>,
    /// the batch's buffers, reused at every step (state-major sigma points, the start of a
    /// propagation, lane-major outputs)
    sm: Vec<f64>,
    start: Vec<f64>,
    zl: Vec<f64>,
}

impl<'m> Ukf<'m> {
    /// A filter of `runs` runs with estimates `x0` (runs × n) and covariances `p0`
    /// (runs × n × n) valid at `t0`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: &'m dyn Dynamics,
        t0: f64,
        x0: &[f64],
        p0: &[f64],
        runs: usize,
        noise: &Noise,
        params: &UkfParams,
        method: &Method,
    ) -> Result<Ukf<'m>> {
        let (n, p) = (model.n_states(), model.n_outputs());
        noise.check_model(model)?;
        check_prior(x0, p0, runs, n)?;
        method.check()?;
        crate::error::check_finite("t0", &[t0])?;
        let points = SigmaPoints::new(n, params)?;
        let lanes = runs * points.count();
        Ok(Ukf {
            model,
            sig: vec![0.0; lanes * n],
            sm: vec![0.0; lanes * n],
            start: Vec::new(),
            zl: vec![0.0; lanes * p],
            points,
            noise: noise.clone(),
            method: method.clone(),
            st: FilterState::new(t0, x0, p0, runs, p),
        })
    }

    /// Draws the sigma points of every run from (x, P).
    fn draw(&mut self) -> Result<()> {
        let (n, k, t) = (self.points.n, self.points.count(), self.st.t);
        let points = &self.points;
        let results: Vec<Result<()>> = self
            .sig
            .par_chunks_mut(k * n)
            .zip(self.st.x.par_chunks(n).zip(self.st.p.par_chunks(n * n)))
            .enumerate()
            .with_min_len(8)
            .map_init(
                || vec![0.0; n * n],
                |l, (r, (out, (x, p)))| {
                    // the Cholesky factor's scratch, reused by the runs of one task
                    l.fill(0.0);
                    if points.draw(x, p, l, out) {
                        Ok(())
                    } else {
                        Err(not_pd("UKF", r, t))
                    }
                },
            )
            .collect();
        first_error(results)
    }
}

impl Filter for Ukf<'_> {
    fn state(&self) -> &FilterState {
        &self.st
    }

    /// Propagates every run's sigma points to `t1` through the dynamics (one batch of
    /// runs · (2n + 1) lanes) and forms the predicted mean and covariance (+ Q).
    fn predict(&mut self, input: &mut Input<'_>, t1: f64) -> Result<()> {
        check_next_time(self.st.t, t1)?;
        self.draw()?;
        let (n, k) = (self.points.n, self.points.count());
        let lanes = self.st.runs * k;
        lanes::to_state_major_into(&self.sig, lanes, n, &mut self.sm);
        propagate(
            self.model,
            input,
            &mut self.sm,
            &mut self.start,
            lanes,
            self.st.t,
            t1,
            &self.method,
        )
        .map_err(|e| relabel(e, k, "UKF", "sigma point"))?;
        lanes::to_lane_major_into(&self.sm, lanes, n, &mut self.sig);
        let points = &self.points;
        let q = self.noise.q.as_deref();
        self.st
            .x
            .par_chunks_mut(n)
            .zip(self.st.p.par_chunks_mut(n * n))
            .zip(self.sig.par_chunks(k * n))
            .with_min_len(8)
            .for_each(|((x, p), sig)| {
                points.mean(sig, n, x);
                points.cross(sig, x, sig, x, p);
                if let Some(q) = q {
                    for (a, b) in p.iter_mut().zip(q) {
                        *a += b;
                    }
                }
                symmetrize(p, n);
            });
        self.st.t = t1;
        Ok(())
    }

    /// Updates every run with its measurement `y` (runs × p) taken at the current time.
    fn update(&mut self, input: &mut Input<'_>, y: &[f64]) -> Result<()> {
        let (n, k, p) = (self.points.n, self.points.count(), self.model.n_outputs());
        crate::error::check_len("y", y.len(), self.st.runs * p)?;
        crate::error::check_finite("y", y)?;
        self.draw()?;
        let lanes = self.st.runs * k;
        lanes::to_state_major_into(&self.sig, lanes, n, &mut self.sm);
        let zs = outputs(self.model, input, self.st.t, &self.sm, lanes)
            .map_err(|e| relabel(e, k, "UKF", "sigma point"))?;
        lanes::to_lane_major_into(&zs, lanes, p, &mut self.zl);
        let z = &self.zl;
        let (points, r, t) = (&self.points, &self.noise.r, self.st.t);
        let st = &mut self.st;
        let results: Vec<Result<()>> =
            st.x.par_chunks_mut(n)
                .zip(st.p.par_chunks_mut(n * n))
                .zip(st.innovation.par_chunks_mut(p))
                .zip(st.s.par_chunks_mut(p * p))
                .zip(self.sig.par_chunks(k * n).zip(z.par_chunks(k * p)))
                .zip(y.par_chunks(p))
                .enumerate()
                .with_min_len(8)
                // scratch reused by the runs of one task (every buffer is overwritten or reset)
                .map_init(
                    || (vec![0.0; p], vec![0.0; n * p], UpdateScratch::new(n, p)),
                    |(zhat, pxz, w), (run, (((((x, pc), nu), s), (sig, zr)), yr))| {
                        points.mean(zr, p, zhat);
                        points.cross(zr, zhat, zr, zhat, s);
                        for (a, b) in s.iter_mut().zip(r) {
                            *a += b;
                        }
                        points.cross(sig, x, zr, zhat, pxz);
                        w.reset();
                        kalman_update(x, pc, zhat, s, pxz, yr, nu, w)
                            .map_err(|e| update_error(e, "UKF", run, t))
                    },
                )
                .collect();
        first_error(results)
    }
}

/// The next measurement time must follow the current one.
pub(super) fn check_next_time(t: f64, t1: f64) -> Result<()> {
    if !(t1.is_finite() && t1 > t) {
        return Err(Error::value(
            "t",
            format!("the next measurement time {t1} must follow the current time {t}"),
        ));
    }
    Ok(())
}

/// The error for a covariance that lost positive definiteness.
pub(super) fn not_pd(filter: &str, run: usize, t: f64) -> Error {
    Error::solver(format!(
        "{filter} run {run}: the covariance at t = {t} is not positive definite; the filter \
         has diverged (try a smaller measurement interval, more substeps, process noise Q, \
         or a larger R)"
    ))
}

/// The error of a failed Kalman update.
pub(super) fn update_error(e: UpdateError, filter: &str, run: usize, t: f64) -> Error {
    match e {
        UpdateError::Innovation => Error::solver(format!(
            "{filter} run {run}: the innovation covariance S at t = {t} is not positive \
             definite (R and the predicted output spread have left the numbers); the filter \
             has diverged"
        )),
        UpdateError::Covariance => Error::solver(format!(
            "{filter} run {run}: the covariance after the update at t = {t} is not positive \
             definite or not finite; the filter has diverged (try a larger R, process noise \
             Q, or a smaller P0)"
        )),
    }
}

/// Filters the record `y` (runs × N × p, measured at the times `t`) with `runs` unscented
/// Kalman filters started from `x0` (runs × n), `p0` (runs × n × n) at `t[0]`; all runs share
/// the model, the input, the noise and the integrator. Returns the estimates after each
/// update.
#[allow(clippy::too_many_arguments)]
pub fn ukf(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    t: &[f64],
    y: &[f64],
    runs: usize,
    x0: &[f64],
    p0: &[f64],
    noise: &Noise,
    params: &UkfParams,
    method: &Method,
) -> Result<Estimate> {
    let (n, p) = (model.n_states(), model.n_outputs());
    check_record(t, y, runs, p)?;
    input.check(model.n_inputs())?;
    let mut filter = Ukf::new(model, t[0], x0, p0, runs, noise, params, method)?;
    filter_record(&mut filter, input, t, y, n, p)
}
