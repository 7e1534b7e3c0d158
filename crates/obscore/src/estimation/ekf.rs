//! The extended Kalman filter: the mean follows the dynamics, the covariance the
//! linearisation of one measurement interval.
//!
//! ```text
//! predict:  x⁻ = flow of ẋ = f(x, u, t) from t_{k−1} to t_k,   Φ = ∂x⁻/∂x
//!           P⁻ = Φ P Φᵀ + Q
//! update:   H = ∂h/∂x (x⁻, u(t_k), t_k),  S = H P⁻ Hᵀ + R,  Pxz = P⁻ Hᵀ
//!           x = x⁻ + Pxz S⁻¹ (y_k − h(x⁻)),   P = P⁻ − Pxz S⁻¹ Pxzᵀ
//! ```
//!
//! Φ and H come from [`Jacobians`]: the variational equations of a model compiled with its
//! Jacobian tapes (exact derivatives of the integrator's map, for a sympy-described system),
//! or central differences of the model itself (any model, native ones included).

use rayon::prelude::*;

use super::ukf::{check_next_time, not_pd, update_error};
use super::{
    check_prior, check_record, filter_record, first_error, kalman_update, outputs, propagate,
    relabel, symmetrize, Estimate, Filter, FilterState, Noise, UpdateScratch,
};
use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::input::Input;
use crate::lanes;
use crate::ode::Method;

/// Default relative step of the central differences: h_i = FD_EPS · max(1, |x_i|).
pub const FD_EPS: f64 = 1e-6;

/// Where the EKF's Jacobians come from.
#[derive(Clone, Copy)]
pub enum Jacobians<'a> {
    /// A model of the variational equations of the filtered model: n + n² states (x, then Φ
    /// row-major), right-hand side (f, (∂f/∂x) Φ), and p + p·n outputs (h, then (∂h/∂x) Φ
    /// row-major); same inputs. Started from (x, I), it gives Φ of an interval, and its
    /// outputs at (x, I) give h and H. A state-dependent input sees its n + n² states; it is
    /// not differentiated (Φ is the open-loop one): close such loops in the model itself.
    Variational(&'a dyn Dynamics),
    /// Central differences of the model with steps `eps · max(1, |x_i|)`: 2n + 1 lanes per run.
    CentralDifference { eps: f64 },
}

impl Jacobians<'_> {
    fn check(&self, model: &dyn Dynamics) -> Result<()> {
        let (n, m, p) = (model.n_states(), model.n_inputs(), model.n_outputs());
        match self {
            Jacobians::Variational(v) => {
                let want = (n + n * n, m, p + p * n);
                let got = (v.n_states(), v.n_inputs(), v.n_outputs());
                if want != got {
                    return Err(Error::value(
                        "jacobians",
                        format!(
                            "the variational model has (states, inputs, outputs) = {got:?}, \
                             expected {want:?} for a model with {n} states, {m} inputs and {p} \
                             outputs"
                        ),
                    ));
                }
                Ok(())
            }
            Jacobians::CentralDifference { eps } => {
                crate::error::check_positive("eps", *eps)?;
                Ok(())
            }
        }
    }

    /// Lanes per run.
    fn lanes_per_run(&self, n: usize) -> usize {
        match self {
            Jacobians::Variational(_) => 1,
            Jacobians::CentralDifference { .. } => 2 * n + 1,
        }
    }

    /// The dimension of a lane.
    fn dim(&self, n: usize) -> usize {
        match self {
            Jacobians::Variational(_) => n + n * n,
            Jacobians::CentralDifference { .. } => n,
        }
    }

    /// Writes run `x`'s lanes (lane-major, lanes_per_run × dim) into `out`; returns the steps.
    fn lanes(&self, x: &[f64], out: &mut [f64], steps: &mut [f64]) {
        let n = x.len();
        match self {
            Jacobians::Variational(_) => {
                out[..n].copy_from_slice(x);
                out[n..].fill(0.0);
                for i in 0..n {
                    out[n + i * n + i] = 1.0;
                }
            }
            Jacobians::CentralDifference { eps } => {
                for (i, h) in steps.iter_mut().enumerate() {
                    *h = eps * x[i].abs().max(1.0);
                }
                for l in 0..2 * n + 1 {
                    out[l * n..(l + 1) * n].copy_from_slice(x);
                }
                for i in 0..n {
                    out[(1 + 2 * i) * n + i] += steps[i];
                    out[(2 + 2 * i) * n + i] -= steps[i];
                }
            }
        }
    }
}

/// An extended Kalman filter over `runs` independent runs of one model (a [`Filter`]; [`ekf()`]
/// runs a whole record in one call).
pub struct Ekf<'m> {
    model: &'m dyn Dynamics,
    jac: Jacobians<'m>,
    noise: Noise,
    method: Method,
    st: FilterState,
}

impl<'m> Ekf<'m> {
    /// A filter of `runs` runs with estimates `x0` (runs × n) and covariances `p0`
    /// (runs × n × n) valid at `t0`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: &'m dyn Dynamics,
        jacobians: Jacobians<'m>,
        t0: f64,
        x0: &[f64],
        p0: &[f64],
        runs: usize,
        noise: &Noise,
        method: &Method,
    ) -> Result<Ekf<'m>> {
        let (n, p) = (model.n_states(), model.n_outputs());
        noise.check_model(model)?;
        jacobians.check(model)?;
        check_prior(x0, p0, runs, n)?;
        method.check()?;
        crate::error::check_finite("t0", &[t0])?;
        Ok(Ekf {
            model,
            jac: jacobians,
            noise: noise.clone(),
            method: method.clone(),
            st: FilterState::new(t0, x0, p0, runs, p),
        })
    }

    /// The lanes of every run (lane-major) and their finite-difference steps (runs × n).
    fn batch(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.model.n_states();
        let (k, d) = (self.jac.lanes_per_run(n), self.jac.dim(n));
        let mut z = vec![0.0; self.st.runs * k * d];
        let mut steps = vec![0.0; self.st.runs * n];
        let jac = self.jac;
        z.par_chunks_mut(k * d)
            .zip(steps.par_chunks_mut(n))
            .zip(self.st.x.par_chunks(n))
            .with_min_len(8)
            .for_each(|((out, h), x)| jac.lanes(x, out, h));
        (z, steps)
    }

    /// The model the lanes run on.
    fn lane_model(&self) -> &'m dyn Dynamics {
        match self.jac {
            Jacobians::Variational(v) => v,
            Jacobians::CentralDifference { .. } => self.model,
        }
    }
}

impl Filter for Ekf<'_> {
    fn state(&self) -> &FilterState {
        &self.st
    }

    /// Propagates every run's mean and its linearisation to `t1`: P ← Φ P Φᵀ + Q.
    fn predict(&mut self, input: &mut Input<'_>, t1: f64) -> Result<()> {
        check_next_time(self.st.t, t1)?;
        let n = self.model.n_states();
        let (k, d) = (self.jac.lanes_per_run(n), self.jac.dim(n));
        let (z, steps) = self.batch();
        let lanes = self.st.runs * k;
        let mut sm = lanes::to_state_major(&z, lanes, d);
        let t0 = self.st.t;
        propagate(
            self.lane_model(),
            input,
            &mut sm,
            &mut Vec::new(),
            lanes,
            t0,
            t1,
            &self.method,
        )
        .map_err(|e| relabel(e, k, "EKF", "lane"))?;
        let z = lanes::to_lane_major(&sm, lanes, d);
        let (jac, q, t) = (self.jac, self.noise.q.as_deref(), t1);
        let results: Vec<Result<()>> = self
            .st
            .x
            .par_chunks_mut(n)
            .zip(self.st.p.par_chunks_mut(n * n))
            .zip(z.par_chunks(k * d).zip(steps.par_chunks(n)))
            .enumerate()
            .with_min_len(8)
            .map(|(run, ((x, p), (zr, h)))| {
                let mut phi = vec![0.0; n * n];
                match jac {
                    Jacobians::Variational(_) => {
                        x.copy_from_slice(&zr[..n]);
                        phi.copy_from_slice(&zr[n..n + n * n]);
                    }
                    Jacobians::CentralDifference { .. } => {
                        x.copy_from_slice(&zr[..n]);
                        for i in 0..n {
                            let (plus, minus) = (&zr[(1 + 2 * i) * n..], &zr[(2 + 2 * i) * n..]);
                            for a in 0..n {
                                phi[a * n + i] = (plus[a] - minus[a]) / (2.0 * h[i]);
                            }
                        }
                    }
                }
                // P ← Φ P Φᵀ + Q
                let mut tmp = vec![0.0; n * n];
                for a in 0..n {
                    for b in 0..n {
                        tmp[a * n + b] = (0..n).map(|c| phi[a * n + c] * p[c * n + b]).sum();
                    }
                }
                for a in 0..n {
                    for b in 0..n {
                        let v: f64 = (0..n).map(|c| tmp[a * n + c] * phi[b * n + c]).sum();
                        p[a * n + b] = v + q.map_or(0.0, |q| q[a * n + b]);
                    }
                }
                symmetrize(p, n);
                if p.iter().all(|v| v.is_finite()) {
                    Ok(())
                } else {
                    Err(not_pd("EKF", run, t))
                }
            })
            .collect();
        first_error(results)?;
        self.st.t = t1;
        Ok(())
    }

    /// Updates every run with its measurement `y` (runs × p) taken at the current time.
    fn update(&mut self, input: &mut Input<'_>, y: &[f64]) -> Result<()> {
        let (n, p) = (self.model.n_states(), self.model.n_outputs());
        crate::error::check_len("y", y.len(), self.st.runs * p)?;
        crate::error::check_finite("y", y)?;
        let (k, d) = (self.jac.lanes_per_run(n), self.jac.dim(n));
        let (z, steps) = self.batch();
        let lanes = self.st.runs * k;
        let sm = lanes::to_state_major(&z, lanes, d);
        let ys = outputs(self.lane_model(), input, self.st.t, &sm, lanes)
            .map_err(|e| relabel(e, k, "EKF", "lane"))?;
        let po = self.lane_model().n_outputs();
        let yl = lanes::to_lane_major(&ys, lanes, po);
        let (jac, r, t) = (self.jac, &self.noise.r, self.st.t);
        let st = &mut self.st;
        let results: Vec<Result<()>> = st
            .x
            .par_chunks_mut(n)
            .zip(st.p.par_chunks_mut(n * n))
            .zip(st.innovation.par_chunks_mut(p))
            .zip(st.s.par_chunks_mut(p * p))
            .zip(yl.par_chunks(k * po).zip(steps.par_chunks(n)))
            .zip(y.par_chunks(p))
            .enumerate()
            .with_min_len(8)
            .map(|(run, (((((x, pc), nu), s), (out, h)), yr))| {
                // zhat = h(x⁻), hj = H (p × n)
                let zhat = out[..p].to_vec();
                let mut hj = vec![0.0; p * n];
                match jac {
                    Jacobians::Variational(_) => hj.copy_from_slice(&out[p..p + p * n]),
                    Jacobians::CentralDifference { .. } => {
                        for i in 0..n {
                            let (plus, minus) = (&out[(1 + 2 * i) * p..], &out[(2 + 2 * i) * p..]);
                            for a in 0..p {
                                hj[a * n + i] = (plus[a] - minus[a]) / (2.0 * h[i]);
                            }
                        }
                    }
                }
                // Pxz = P Hᵀ (n × p), S = H Pxz + R
                let mut pxz = vec![0.0; n * p];
                for a in 0..n {
                    for b in 0..p {
                        pxz[a * p + b] = (0..n).map(|c| pc[a * n + c] * hj[b * n + c]).sum();
                    }
                }
                for a in 0..p {
                    for b in 0..p {
                        s[a * p + b] = (0..n).map(|c| hj[a * n + c] * pxz[c * p + b]).sum::<f64>()
                            + r[a * p + b];
                    }
                }
                symmetrize(s, p);
                let mut w = UpdateScratch::new(n, p);
                kalman_update(x, pc, &zhat, s, &pxz, yr, nu, &mut w)
                    .map_err(|e| update_error(e, "EKF", run, t))
            })
            .collect();
        first_error(results)
    }
}

/// Filters the record `y` (runs × N × p, measured at the times `t`) with `runs` extended
/// Kalman filters started from `x0` (runs × n), `p0` (runs × n × n) at `t[0]`, with the
/// Jacobians from `jacobians`. Returns the estimates after each update.
#[allow(clippy::too_many_arguments)]
pub fn ekf(
    model: &dyn Dynamics,
    jacobians: Jacobians<'_>,
    input: &mut Input<'_>,
    t: &[f64],
    y: &[f64],
    runs: usize,
    x0: &[f64],
    p0: &[f64],
    noise: &Noise,
    method: &Method,
) -> Result<Estimate> {
    let (n, p) = (model.n_states(), model.n_outputs());
    check_record(t, y, runs, p)?;
    input.check(model.n_inputs())?;
    let mut filter = Ekf::new(model, jacobians, t[0], x0, p0, runs, noise, method)?;
    filter_record(&mut filter, input, t, y, n, p)
}
