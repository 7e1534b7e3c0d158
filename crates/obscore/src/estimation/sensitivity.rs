//! Linearisations along a trajectory, the raw material of the Fisher information and of the
//! Cramér–Rao bounds.
//!
//! [`output_sensitivity`] integrates x0 and x0 ± ε eᵢ together over the whole grid and forms
//!
//! ```text
//! J_k = (y(t_k; x0 + ε eᵢ) − y(t_k; x0 − ε eᵢ)) / (2ε)      (column i),   Ψ_k likewise for x
//! ```
//!
//! the rows of pybounds' empirical observability matrix O and the differences of the empirical
//! Gramian (2.30): with the trapezoid weights w_k of the grid, W = Σ_k w_k J_kᵀ J_k.
//!
//! [`step_linearization`] restarts the perturbations at the nominal state of every grid point,
//! giving the transition matrix of each interval, Φ_k = ∂x(t_{k+1})/∂x(t_k), and the output
//! Jacobian C_k = ∂y/∂x at t_k, both by central differences: the linear time-varying model
//! δx_{k+1} = Φ_k δx_k (+ w_k), δy_k = C_k δx_k (+ v_k) that process noise and sliding windows
//! need. For a linear model both are exact up to rounding; for a nonlinear one C_k Φ_{k−1}…Φ_0
//! and J_k differ by O(ε²).

use super::{outputs, propagate};
use crate::dynamics::Dynamics;
use crate::error::{check_len, check_positive, Result};
use crate::input::Input;
use crate::lanes;
use crate::ode::{integrate, Grid, Method, Observer};

/// The sensitivities of outputs and states to x0 on a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivity {
    /// The grid (N).
    pub t: Vec<f64>,
    /// The nominal states, N × n.
    pub x: Vec<f64>,
    /// The nominal outputs, N × p.
    pub y: Vec<f64>,
    /// J_k = ∂y(t_k)/∂x0, N × p × n.
    pub dy: Vec<f64>,
    /// Ψ_k = ∂x(t_k)/∂x0, N × n × n.
    pub dx: Vec<f64>,
}

/// The linearisation of every grid interval.
#[derive(Debug, Clone, PartialEq)]
pub struct StepLinearization {
    /// The grid (N).
    pub t: Vec<f64>,
    /// The nominal states, N × n.
    pub x: Vec<f64>,
    /// The nominal outputs, N × p.
    pub y: Vec<f64>,
    /// Φ_k = ∂x(t_{k+1})/∂x(t_k), (N − 1) × n × n.
    pub phi: Vec<f64>,
    /// C_k = ∂y(t_k)/∂x(t_k), N × p × n.
    pub c: Vec<f64>,
}

/// The 2n + 1 lanes x, x ± ε eᵢ (lane 0 nominal, 1 + 2i plus, 2 + 2i minus), state-major.
fn perturbed(x: &[f64], eps: f64) -> Vec<f64> {
    let n = x.len();
    let lanes = 2 * n + 1;
    let mut z = lanes::broadcast(x, lanes);
    for i in 0..n {
        z[i * lanes + 1 + 2 * i] += eps;
        z[i * lanes + 2 + 2 * i] -= eps;
    }
    z
}

/// Appends lane 0 of `v` (rows × lanes) and the central differences of its ± lanes
/// (rows × n, row-major) to `nominal` and `diff`.
fn central(
    v: &[f64],
    rows: usize,
    n: usize,
    eps: f64,
    nominal: &mut Vec<f64>,
    diff: &mut Vec<f64>,
) {
    let lanes = 2 * n + 1;
    for r in 0..rows {
        nominal.push(v[r * lanes]);
    }
    for r in 0..rows {
        for i in 0..n {
            diff.push((v[r * lanes + 1 + 2 * i] - v[r * lanes + 2 + 2 * i]) / (2.0 * eps));
        }
    }
}

/// J_k = ∂y(t_k)/∂x0 and Ψ_k = ∂x(t_k)/∂x0 on `grid` by central differences ±ε eᵢ, from one
/// batch of 2n + 1 lanes integrated over the whole grid.
pub fn output_sensitivity(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    x0: &[f64],
    grid: &Grid,
    method: &Method,
    eps: f64,
) -> Result<Sensitivity> {
    let (n, p) = (model.n_states(), model.n_outputs());
    check_len("x0", x0.len(), n)?;
    check_positive("eps", eps)?;
    struct Collect {
        n: usize,
        p: usize,
        eps: f64,
        out: Sensitivity,
    }
    impl Observer for Collect {
        fn observe(&mut self, _k: usize, _t: f64, x: &[f64], y: &[f64]) -> Result<()> {
            let o = &mut self.out;
            central(y, self.p, self.n, self.eps, &mut o.y, &mut o.dy);
            central(x, self.n, self.n, self.eps, &mut o.x, &mut o.dx);
            Ok(())
        }
        fn wants_states(&self) -> bool {
            true
        }
    }
    let nt = grid.len();
    crate::error::check_result_size(
        "sensitivity",
        nt as u128 * ((n + p) * (n + 1)) as u128,
        "use a coarser grid",
    )?;
    let mut obs = Collect {
        n,
        p,
        eps,
        out: Sensitivity {
            t: grid.times().to_vec(),
            x: Vec::with_capacity(nt * n),
            y: Vec::with_capacity(nt * p),
            dy: Vec::with_capacity(nt * p * n),
            dx: Vec::with_capacity(nt * n * n),
        },
    };
    integrate(
        model,
        input,
        &perturbed(x0, eps),
        2 * n + 1,
        grid,
        method,
        &mut obs,
    )?;
    Ok(obs.out)
}

/// Φ_k (the transition matrix of every grid interval) and C_k (the output Jacobian at every
/// grid point) along the trajectory from `x0`, by central differences ±ε eᵢ restarted at the
/// nominal state of every grid point.
pub fn step_linearization(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    x0: &[f64],
    grid: &Grid,
    method: &Method,
    eps: f64,
) -> Result<StepLinearization> {
    let (n, p) = (model.n_states(), model.n_outputs());
    check_len("x0", x0.len(), n)?;
    check_positive("eps", eps)?;
    method.check()?;
    crate::error::check_finite("x0", x0)?;
    let times = grid.times();
    let nt = times.len();
    crate::error::check_result_size(
        "linearization",
        nt as u128 * ((n + p) * (n + 1)) as u128,
        "use a coarser grid",
    )?;
    let lanes = 2 * n + 1;
    let mut out = StepLinearization {
        t: times.to_vec(),
        x: Vec::with_capacity(nt * n),
        y: Vec::with_capacity(nt * p),
        phi: Vec::with_capacity((nt - 1) * n * n),
        c: Vec::with_capacity(nt * p * n),
    };
    let mut x = x0.to_vec();
    let mut start = Vec::new();
    for k in 0..nt {
        let z = perturbed(&x, eps);
        let y = outputs(model, input, times[k], &z, lanes)?;
        central(&y, p, n, eps, &mut out.y, &mut out.c);
        out.x.extend_from_slice(&x);
        if k + 1 == nt {
            break;
        }
        let mut zt = z;
        propagate(
            model,
            input,
            &mut zt,
            &mut start,
            lanes,
            times[k],
            times[k + 1],
            method,
        )?;
        let mut next = Vec::with_capacity(n);
        central(&zt, n, n, eps, &mut next, &mut out.phi);
        x = next;
    }
    Ok(out)
}
