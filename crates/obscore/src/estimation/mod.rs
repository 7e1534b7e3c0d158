//! State estimation over lanes: unscented and extended Kalman filters for continuous dynamics
//! observed at discrete times, and the linearisations along a trajectory behind the Fisher
//! information and the Cramér–Rao bounds (Chapter 3, (3.59)–(3.64), Fig. 3.7).
//!
//! # The filtering problem
//!
//! Any [`Dynamics`] model (a compiled tape or a native model) is filtered:
//!
//! ```text
//! ẋ = f(x, u, t)                 between measurements (the batched integrator, `ode`)
//! x(t_k⁺) = x(t_k⁻) + w_k        w_k ~ N(0, Q)    additive, once per measurement interval
//! y_k = h(x(t_k), u(t_k), t_k) + v_k,  v_k ~ N(0, R)
//! ```
//!
//! `h` is the model's output (it may depend on the input). The estimate `x0`, `P0` is valid at
//! `t[0]`; the filter first updates with `y[0]`, then for k = 1, 2, ... predicts from `t[k−1]`
//! to `t[k]` and updates with `y[k]`. `Q` is the covariance added per measurement interval (a
//! discrete covariance, as filterpy's `Q` and pybounds' process noise), not a spectral density.
//!
//! # Lanes
//!
//! Many independent filters ("runs": Monte Carlo trials, or the filters of many vehicles) with
//! the same model, input, times and noise run in one call. Their sigma points (UKF), or their
//! mean and its finite-difference neighbours (EKF), are lanes of one batch integrated together
//! by [`crate::ode::integrate`]; the unscented transform and the Kalman update of each run are
//! small dense computations run in parallel over runs. Each run's arithmetic is sequential, so
//! results do not depend on the number of threads.
//!
//! # Inputs
//!
//! One [`Input`] serves all runs. A lane-independent input (none, constant, sampled) is read at
//! the integrator's stage times and, for the update at t_k, at t_k itself (right limit of a
//! zero-order hold). A state-dependent input ([`Input::Callback`]) is evaluated at each lane's
//! state: at every sigma point for the UKF, at the lanes of the Jacobian model for the EKF. A
//! caller that closes a loop on the estimate (the input of the next interval chosen from the
//! current estimate) uses the step protocol of [`Filter`] and passes a new input to each
//! [`Filter::predict`].
//!
//! # Entry points
//!
//! - [`ukf()`] / [`ekf()`]: the whole loop over a record of measurements, one call.
//! - [`Ukf`] / [`Ekf`]: the filter as a value implementing [`Filter`] ([`Filter::predict`] to the
//!   next measurement time, [`Filter::update`] with its measurements, [`Filter::mean`] and
//!   [`Filter::covariance`] between them), for a caller that interleaves estimation with
//!   something else (a controller choosing the next input from the estimate, a simulator
//!   producing the next measurement).
//! - [`output_sensitivity`]: the sensitivities ∂y(t_k)/∂x0 and ∂x(t_k)/∂x0 by central
//!   differences (pybounds' empirical observability matrix); [`step_linearization`]: the
//!   transition matrix of every grid interval and the output Jacobian at every grid point.
//!
//! # Contract for other crates
//!
//! The names re-exported here ([`ukf()`], [`ekf()`], [`Ukf`], [`Ekf`], [`Filter`],
//! [`FilterState`], [`Noise`], [`UkfParams`], [`SigmaPoints`], [`Jacobians`], [`Estimate`],
//! [`output_sensitivity`], [`step_linearization`]) are the stable interface. A model needs only
//! [`Dynamics`]: its outputs are the measurements, and `rhs`/`output` are called on blocks of
//! lanes exactly as in a simulation. All arrays are row-major and run-first (runs × N × n for a
//! record, runs × n × n for covariances). Errors: bad covariances and shapes are
//! [`Error::Value`]/[`Error::Shape`] naming the argument; a lane leaving the finite numbers is
//! [`Error::Integration`] with `lane` = the run; a covariance losing positive definiteness is
//! [`Error::Solver`] naming the run and the time. `tests/estimation.rs` uses them from outside
//! the crate on a model of its own.
//!
//! # Example
//!
//! A scalar random constant x observed with noise variance 0.5: after k measurements the
//! variance is 1/(1/P0 + k/R).
//!
//! ```
//! use obscore::estimation::{ukf, Noise, UkfParams};
//! use obscore::models::LinearModel;
//! use obscore::{Input, Method};
//!
//! # fn main() -> obscore::Result<()> {
//! let model = LinearModel::new(1, 0, 1, vec![0.0], vec![], vec![1.0], vec![])?;
//! let t = [0.0, 1.0, 2.0];
//! let y = [0.9, 1.2, 1.1]; // one run × 3 times × 1 output
//! let noise = Noise::new(vec![0.5], None, 1, 1)?;
//! let est = ukf(
//!     &model, &mut Input::None, &t, &y, 1, &[0.0], &[2.0], &noise,
//!     &UkfParams::default(), &Method::rk4(),
//! )?;
//! let p_last = est.p[2];
//! assert!((p_last - 1.0 / (0.5 + 3.0 / 0.5)).abs() < 1e-12);
//! # Ok(())
//! # }
//! ```

pub mod ekf;
pub mod sensitivity;
pub mod ukf;

#[cfg(test)]
mod tests;

pub use ekf::{ekf, Ekf, Jacobians, FD_EPS};
pub use sensitivity::{output_sensitivity, step_linearization, Sensitivity, StepLinearization};
pub use ukf::{ukf, SigmaPoints, Ukf, UkfParams};

use rayon::prelude::*;

use crate::dense::{cholesky_in_place, cholesky_logdet, forward_solve};
use crate::dynamics::Dynamics;
use crate::error::{check_finite, check_len, Error, Result};
use crate::input::Input;
use crate::lanes;
use crate::ode::{block_lanes, integrate, Grid, Method, Observer};

/// The noise of a filter: measurement covariance `r` (p × p, symmetric positive definite) and
/// process covariance `q` added per measurement interval (n × n, symmetric positive
/// semidefinite), both row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Noise {
    /// R, p × p row-major.
    pub r: Vec<f64>,
    /// Q, n × n row-major; `None` for no process noise.
    pub q: Option<Vec<f64>>,
    n: usize,
    p: usize,
}

impl Noise {
    /// Checks the sizes and that R is symmetric positive definite and Q symmetric positive
    /// semidefinite (the error names the matrix and what is wrong).
    pub fn new(r: Vec<f64>, q: Option<Vec<f64>>, n: usize, p: usize) -> Result<Noise> {
        check_spd("R", &r, p)?;
        if let Some(q) = &q {
            check_psd("Q", q, n)?;
        }
        Ok(Noise { r, q, n, p })
    }

    /// The number of states Q was checked for.
    pub fn n_states(&self) -> usize {
        self.n
    }

    /// The number of outputs R was checked for.
    pub fn n_outputs(&self) -> usize {
        self.p
    }

    fn check_model(&self, model: &dyn Dynamics) -> Result<()> {
        if self.n != model.n_states() || self.p != model.n_outputs() {
            return Err(Error::value(
                "noise",
                format!(
                    "made for {} states and {} outputs, the model has {} and {}",
                    self.n,
                    self.p,
                    model.n_states(),
                    model.n_outputs()
                ),
            ));
        }
        Ok(())
    }
}

/// What a filter holds of its runs between steps.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterState {
    /// The time of the estimates.
    pub t: f64,
    /// The number of runs.
    pub runs: usize,
    /// The estimates, runs × n.
    pub x: Vec<f64>,
    /// Their covariances, runs × n × n.
    pub p: Vec<f64>,
    /// The innovations of the last update, runs × p.
    pub innovation: Vec<f64>,
    /// Their covariances S (R included), runs × p × p.
    pub s: Vec<f64>,
}

impl FilterState {
    fn new(t: f64, x0: &[f64], p0: &[f64], runs: usize, p: usize) -> FilterState {
        FilterState {
            t,
            runs,
            x: x0.to_vec(),
            p: p0.to_vec(),
            innovation: vec![0.0; runs * p],
            s: vec![0.0; runs * p * p],
        }
    }
}

/// A Kalman filter over independent runs of one model: [`Ukf`] or [`Ekf`].
///
/// Made with its estimates at the first measurement time, it alternates [`Filter::predict`]
/// (to the next measurement time, under the input of that interval) and [`Filter::update`]
/// (with the measurements of every run at that time).
pub trait Filter {
    /// The current estimates.
    fn state(&self) -> &FilterState;
    /// Propagates every run's estimate to `t1` under `input`.
    fn predict(&mut self, input: &mut Input<'_>, t1: f64) -> Result<()>;
    /// Updates every run with its measurement `y` (runs × p) taken at the current time.
    fn update(&mut self, input: &mut Input<'_>, y: &[f64]) -> Result<()>;

    /// The time of the current estimate.
    fn time(&self) -> f64 {
        self.state().t
    }
    /// The estimates, runs × n.
    fn mean(&self) -> &[f64] {
        &self.state().x
    }
    /// The covariances, runs × n × n.
    fn covariance(&self) -> &[f64] {
        &self.state().p
    }
    /// The innovations of the last update, runs × p.
    fn innovation(&self) -> &[f64] {
        &self.state().innovation
    }
    /// Their covariances S (R included), runs × p × p.
    fn innovation_covariance(&self) -> &[f64] {
        &self.state().s
    }
}

/// Runs `filter` over the record `y` (runs × N × p) measured at `t`: update at `t[0]`, then
/// predict and update at every later time.
fn filter_record(
    filter: &mut dyn Filter,
    input: &mut Input<'_>,
    t: &[f64],
    y: &[f64],
    n: usize,
    p: usize,
) -> Result<Estimate> {
    let runs = filter.state().runs;
    let mut est = Estimate::new(t, runs, n, p)?;
    let mut yk = vec![0.0; runs * p];
    for k in 0..t.len() {
        if k > 0 {
            filter.predict(input, t[k])?;
        }
        measurements_at(y, runs, t.len(), p, k, &mut yk);
        filter.update(input, &yk)?;
        let st = filter.state();
        est.record(k, &st.x, &st.p, &st.innovation, &st.s);
    }
    Ok(est)
}

/// The record of a filter over a measurement record: estimates after each update.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// The measurement times t (N).
    pub t: Vec<f64>,
    /// Number of runs.
    pub runs: usize,
    /// x̂ after each update, runs × N × n.
    pub x: Vec<f64>,
    /// P after each update, runs × N × n × n.
    pub p: Vec<f64>,
    /// The innovations y_k − ŷ_k, runs × N × p.
    pub innovation: Vec<f64>,
    /// Their covariances S_k (R included), runs × N × p × p.
    pub s: Vec<f64>,
}

impl Estimate {
    fn new(t: &[f64], runs: usize, n: usize, p: usize) -> Result<Estimate> {
        let nt = t.len();
        let floats = runs as u128 * nt as u128 * (n * n + n + p * p + p) as u128;
        crate::error::check_result_size(
            "estimate",
            floats,
            "filter fewer runs or a shorter record at a time",
        )?;
        Ok(Estimate {
            t: t.to_vec(),
            runs,
            x: vec![0.0; runs * nt * n],
            p: vec![0.0; runs * nt * n * n],
            innovation: vec![0.0; runs * nt * p],
            s: vec![0.0; runs * nt * p * p],
        })
    }

    /// Stores the state of every run after the update at time index k.
    fn record(&mut self, k: usize, x: &[f64], p: &[f64], nu: &[f64], s: &[f64]) {
        let nt = self.t.len();
        let (n, m) = (x.len() / self.runs, nu.len() / self.runs);
        for r in 0..self.runs {
            let at = r * nt + k;
            self.x[at * n..(at + 1) * n].copy_from_slice(&x[r * n..(r + 1) * n]);
            self.p[at * n * n..(at + 1) * n * n].copy_from_slice(&p[r * n * n..(r + 1) * n * n]);
            self.innovation[at * m..(at + 1) * m].copy_from_slice(&nu[r * m..(r + 1) * m]);
            self.s[at * m * m..(at + 1) * m * m].copy_from_slice(&s[r * m * m..(r + 1) * m * m]);
        }
    }
}

/// Checks that the record is consistent: increasing finite times, finite measurements of the
/// right size (runs × N × p).
fn check_record(t: &[f64], y: &[f64], runs: usize, p: usize) -> Result<()> {
    if t.is_empty() {
        return Err(Error::value("t", "at least one measurement time is needed"));
    }
    if runs == 0 {
        return Err(Error::value("x0", "at least one filter run is needed"));
    }
    check_finite("t", t)?;
    if let Some(k) = t.windows(2).position(|w| w[1] <= w[0]) {
        return Err(Error::value(
            "t",
            format!(
                "measurement times must increase strictly; t[{}] = {} follows t[{k}] = {}",
                k + 1,
                t[k + 1],
                t[k]
            ),
        ));
    }
    let nt = t.len();
    if y.len() != runs * nt * p {
        return Err(Error::shape(
            "y",
            format!("({runs}, {nt}, {p})"),
            format!("{} entries", y.len()),
        ));
    }
    if let Some(pos) = y.iter().position(|v| !v.is_finite()) {
        let (r, k, j) = (pos / (nt * p), (pos / p) % nt, pos % p);
        return Err(Error::value(
            "y",
            format!(
                "measurement {j} of run {r} at t[{k}] = {} is {} (all measurements must be \
                 finite)",
                t[k], y[pos]
            ),
        ));
    }
    Ok(())
}

/// The measurements of every run at time index k (runs × p) from the record (runs × N × p).
fn measurements_at(y: &[f64], runs: usize, nt: usize, p: usize, k: usize, out: &mut [f64]) {
    for r in 0..runs {
        let at = (r * nt + k) * p;
        out[r * p..(r + 1) * p].copy_from_slice(&y[at..at + p]);
    }
}

/// Checks the initial estimates: `x0` runs × n and `p0` runs × n × n, finite, each P0
/// symmetric positive definite.
fn check_prior(x0: &[f64], p0: &[f64], runs: usize, n: usize) -> Result<()> {
    check_len("x0", x0.len(), runs * n)?;
    check_len("P0", p0.len(), runs * n * n)?;
    check_finite("x0", x0)?;
    for r in 0..runs {
        let what = if runs == 1 {
            "P0".to_string()
        } else {
            format!("P0 of run {r}")
        };
        check_spd(&what, &p0[r * n * n..(r + 1) * n * n], n)?;
    }
    Ok(())
}

/// Checks that the s × s row-major matrix `a` is finite and symmetric (to 1e-10 of its largest
/// entry).
pub fn check_symmetric(what: &str, a: &[f64], s: usize) -> Result<()> {
    check_len(what, a.len(), s * s)?;
    check_finite(what, a)?;
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..s {
        for j in i + 1..s {
            let (u, l) = (a[i * s + j], a[j * s + i]);
            if (u - l).abs() > 1e-10 * scale {
                return Err(Error::value(
                    what,
                    format!(
                        "must be symmetric (a covariance); {what}[{i}, {j}] = {u} but \
                         {what}[{j}, {i}] = {l}"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Checks that `a` (s × s) is symmetric positive definite, naming it otherwise.
pub fn check_spd(what: &str, a: &[f64], s: usize) -> Result<()> {
    check_symmetric(what, a, s)?;
    let mut l = a.to_vec();
    if cholesky_logdet(&mut l, s, 0.0).is_none() {
        let eig = min_eigen_hint(a, s);
        return Err(Error::value(
            what,
            format!("must be positive definite (a covariance), but is not{eig}"),
        ));
    }
    Ok(())
}

/// Checks that `a` (s × s) is symmetric positive semidefinite, naming it otherwise.
pub fn check_psd(what: &str, a: &[f64], s: usize) -> Result<()> {
    check_symmetric(what, a, s)?;
    let scale = (0..s).fold(0.0f64, |m, i| m.max(a[i * s + i].abs()));
    let tol = 1e-12 * scale.max(f64::MIN_POSITIVE) * s as f64;
    // Cholesky that allows zero pivots: a zero pivot needs a zero remaining column
    let mut l = vec![0.0; s * s];
    for j in 0..s {
        let d = a[j * s + j] - (0..j).map(|k| l[j * s + k] * l[j * s + k]).sum::<f64>();
        if d < -tol {
            return Err(Error::value(
                what,
                format!(
                    "must be positive semidefinite (a process covariance), but is not (pivot \
                     {j} is {d:.3e})"
                ),
            ));
        }
        if d <= tol {
            for i in j + 1..s {
                let v = a[i * s + j] - (0..j).map(|k| l[i * s + k] * l[j * s + k]).sum::<f64>();
                if v.abs() > tol.sqrt() * scale.sqrt().max(1.0) {
                    return Err(Error::value(
                        what,
                        format!(
                            "must be positive semidefinite (a process covariance), but is not \
                             (a zero pivot at {j} with {what}[{i}, {j}] coupling to it)"
                        ),
                    ));
                }
            }
            continue;
        }
        let ljj = d.sqrt();
        l[j * s + j] = ljj;
        for i in j + 1..s {
            let v = a[i * s + j] - (0..j).map(|k| l[i * s + k] * l[j * s + k]).sum::<f64>();
            l[i * s + j] = v / ljj;
        }
    }
    Ok(())
}

/// ", its smallest eigenvalue is about …" for the 1×1 and 2×2 cases, where it is cheap and
/// exact; empty otherwise.
fn min_eigen_hint(a: &[f64], s: usize) -> String {
    match s {
        1 => format!(" (it is {})", a[0]),
        2 => {
            let (p, q, r) = (a[0], a[1], a[3]);
            let m = 0.5 * (p + r) - (0.25 * (p - r) * (p - r) + q * q).sqrt();
            format!(" (its smallest eigenvalue is {m:.6e})")
        }
        _ => String::new(),
    }
}

/// The lower Cholesky factor of the s × s row-major `a` into `l` (upper triangle zeroed), or
/// false when `a` is not positive definite.
fn cholesky_lower(a: &[f64], s: usize, l: &mut [f64]) -> bool {
    l[..s * s].copy_from_slice(&a[..s * s]);
    if !cholesky_in_place(l, s, 0.0) {
        return false;
    }
    for i in 0..s {
        for j in i + 1..s {
            l[i * s + j] = 0.0;
        }
    }
    true
}

/// a ← (a + aᵀ)/2 for the s × s row-major `a`.
fn symmetrize(a: &mut [f64], s: usize) {
    crate::dense::symmetrize(a, s);
}

/// Why the Kalman update of one run failed.
enum UpdateError {
    /// The innovation covariance S is not positive definite.
    Innovation,
    /// The updated covariance is not positive definite, or something became non-finite.
    Covariance,
}

/// Scratch of one Kalman update.
struct UpdateScratch {
    l: Vec<f64>,
    b: Vec<f64>,
    e: Vec<f64>,
    c: Vec<f64>,
}

impl UpdateScratch {
    fn new(n: usize, p: usize) -> Self {
        UpdateScratch {
            l: vec![0.0; p * p],
            b: vec![0.0; p * n],
            e: vec![0.0; p],
            c: vec![0.0; n * n],
        }
    }

    /// The state of [`UpdateScratch::new`] again (the factors' unused triangles zero).
    fn reset(&mut self) {
        self.l.fill(0.0);
        self.c.fill(0.0);
    }
}

/// The Kalman update of one run. `x` (n), `p` (n × n) the prediction, `z` (p) the predicted
/// measurement, `s` (p × p, R included) its covariance, `pxz` (n × p) the cross covariance,
/// `y` (p) the measurement. With S = L Lᵀ and B = L⁻¹ Pxzᵀ: x ← x + Bᵀ L⁻¹ (y − z),
/// P ← P − BᵀB (= P − Pxz S⁻¹ Pxzᵀ, symmetric by construction). Writes the innovation into
/// `nu`.
#[allow(clippy::too_many_arguments)]
fn kalman_update(
    x: &mut [f64],
    p: &mut [f64],
    z: &[f64],
    s: &[f64],
    pxz: &[f64],
    y: &[f64],
    nu: &mut [f64],
    w: &mut UpdateScratch,
) -> std::result::Result<(), UpdateError> {
    let (n, m) = (x.len(), z.len());
    if !cholesky_lower(s, m, &mut w.l) {
        return Err(UpdateError::Innovation);
    }
    for a in 0..m {
        nu[a] = y[a] - z[a];
    }
    w.e.copy_from_slice(nu);
    forward_solve(&w.l, m, &mut w.e);
    // B[:, i] = L⁻¹ Pxz[i, :]ᵀ, stored column by column: b[i * m + a] = B[a, i]
    for i in 0..n {
        let col = &mut w.b[i * m..(i + 1) * m];
        col.copy_from_slice(&pxz[i * m..(i + 1) * m]);
        forward_solve(&w.l, m, col);
    }
    for i in 0..n {
        let bi = &w.b[i * m..(i + 1) * m];
        x[i] += bi.iter().zip(&w.e).map(|(b, e)| b * e).sum::<f64>();
        for j in 0..=i {
            let bj = &w.b[j * m..(j + 1) * m];
            let v = p[i * n + j] - bi.iter().zip(bj).map(|(a, b)| a * b).sum::<f64>();
            p[i * n + j] = v;
            p[j * n + i] = v;
        }
    }
    if !x.iter().chain(p.iter()).all(|v| v.is_finite()) || !cholesky_lower(p, n, &mut w.c) {
        return Err(UpdateError::Covariance);
    }
    Ok(())
}

/// Captures the states of the last grid point of a one-interval integration.
struct EndStates<'a> {
    out: &'a mut [f64],
}

impl Observer for EndStates<'_> {
    fn observe(&mut self, k: usize, _t: f64, x: &[f64], _y: &[f64]) -> Result<()> {
        if k == 1 {
            self.out.copy_from_slice(x);
        }
        Ok(())
    }
    fn wants_states(&self) -> bool {
        true
    }
    fn wants_outputs(&self) -> bool {
        false
    }
}

/// Integrates the state-major batch `x` (n × lanes) from `t0` to `t1` in place (one interval
/// of the batched integrator; with RK4, `substeps` steps). `start` is scratch for the initial
/// states (kept by callers that propagate at every step).
#[allow(clippy::too_many_arguments)]
pub(crate) fn propagate(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    x: &mut [f64],
    start: &mut Vec<f64>,
    lanes: usize,
    t0: f64,
    t1: f64,
    method: &Method,
) -> Result<()> {
    let grid = Grid::from_times(vec![t0, t1])?;
    start.clear();
    start.extend_from_slice(x);
    let mut obs = EndStates { out: x };
    integrate(model, input, start, lanes, &grid, method, &mut obs)
}

/// u(t) for every lane of the state-major batch `x` (n × lanes): the callback's value for a
/// state-dependent input, the shared value otherwise (right limit at a sample time, as the
/// integrator's outputs use). Returns m × lanes, state-major.
pub(crate) fn input_at(
    input: &mut Input<'_>,
    t: f64,
    x: &[f64],
    lanes: usize,
    m: usize,
) -> Result<Vec<f64>> {
    let mut u = vec![0.0; m * lanes];
    if let Input::Callback(cb) = input {
        cb(t, x, lanes, &mut u)?;
        if let Some(pos) = u.iter().position(|v| !v.is_finite()) {
            return Err(Error::value(
                "u",
                format!(
                    "the feedback returned {} for input {} of lane {} at t = {t}",
                    u[pos],
                    pos / lanes,
                    pos % lanes
                ),
            ));
        }
    } else {
        let mut shared = vec![0.0; m];
        input.shared_at(t, false, &mut shared);
        lanes::broadcast_into(&shared, lanes, &mut u);
    }
    Ok(u)
}

/// y = h(t, x, u(t)) for the state-major batch `x` (n × lanes), evaluated in blocks of lanes
/// (in parallel); returns p × lanes, state-major. A non-finite output is an
/// [`Error::Integration`] at time t naming the lane.
pub(crate) fn outputs(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    t: f64,
    x: &[f64],
    lanes: usize,
) -> Result<Vec<f64>> {
    let (n, m, p) = (model.n_states(), model.n_inputs(), model.n_outputs());
    let u = input_at(input, t, x, lanes, m)?;
    let bl = block_lanes(model, lanes).max(1);
    let starts: Vec<usize> = (0..lanes).step_by(bl).collect();
    let eval = |&off: &usize| {
        let l = bl.min(lanes - off);
        let mut xb = vec![0.0; n * l];
        let mut ub = vec![0.0; m * l];
        let mut yb = vec![0.0; p * l];
        lanes::copy_block(x, lanes, off, &mut xb, l, n);
        lanes::copy_block(&u, lanes, off, &mut ub, l, m);
        let mut ws = model.workspace(l);
        model.output(t, &xb, &ub, l, &mut yb, &mut ws);
        yb
    };
    let blocks: Vec<Vec<f64>> = if starts.len() > 1 {
        starts.par_iter().map(eval).collect()
    } else {
        starts.iter().map(eval).collect()
    };
    let mut y = vec![0.0; p * lanes];
    for (&off, yb) in starts.iter().zip(&blocks) {
        let l = bl.min(lanes - off);
        lanes::store_block(yb, l, &mut y, lanes, off, p);
    }
    if let Some(pos) = y.iter().position(|v| !v.is_finite()) {
        return Err(Error::Integration {
            time: t,
            lane: pos % lanes,
            state: pos / lanes,
            message: format!("output {} is {}", pos / lanes, y[pos]),
        });
    }
    Ok(y)
}

/// Re-labels an integration error of a batch of runs × `per_run` lanes: the lane becomes the
/// run, and the message says which lane of the run (`what` names it, "sigma point").
fn relabel(err: Error, per_run: usize, filter: &str, what: &str) -> Error {
    match err {
        Error::Integration {
            time,
            lane,
            state,
            message,
        } => Error::Integration {
            time,
            lane: lane / per_run,
            state,
            message: format!(
                "{message} ({what} {} of {filter} run {}; the filter diverged)",
                lane % per_run,
                lane / per_run
            ),
        },
        other => other,
    }
}

/// The error of the lowest failing run (so that it does not depend on the thread count).
fn first_error(results: Vec<Result<()>>) -> Result<()> {
    results.into_iter().find(|r| r.is_err()).unwrap_or(Ok(()))
}
