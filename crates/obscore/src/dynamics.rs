//! The `Dynamics` trait: what the integrators and Gramians need of a model.
//!
//! A model evaluates ẋ = f(x, u, p, t) and y = h(x, u, p, t) on a block of lanes. Lane data is
//! state-major: `x[i * lanes + l]` is state `i` of lane `l`. Compiled tapes ([`TapeModel`]) and
//! native models (`crate::models`) implement it alike. [`rhs_batch`] evaluates any model on a
//! lane-major batch, the pointwise counterpart of [`crate::tape::eval_batch`].

use std::sync::Arc;

use crate::error::{check_finite, check_len, Error, Result};
use crate::lanes;
use crate::tape::Tape;

/// Scratch memory of one block of lanes, created once by [`Dynamics::workspace`].
#[derive(Debug, Default, Clone)]
pub struct Workspace {
    pub bufs: Vec<Vec<f64>>,
}

/// A model evaluated over blocks of lanes.
pub trait Dynamics: Send + Sync {
    /// Number of states n.
    fn n_states(&self) -> usize;
    /// Number of inputs m.
    fn n_inputs(&self) -> usize;
    /// Number of outputs p.
    fn n_outputs(&self) -> usize;

    /// Scratch for a block of `lanes` lanes (none by default).
    fn workspace(&self, _lanes: usize) -> Workspace {
        Workspace::default()
    }

    /// Scratch floats per lane (used to size blocks so that a block stays in cache).
    fn scratch_per_lane(&self) -> usize {
        0
    }

    /// Scratch for the block of `lanes` lanes starting at lane `offset` of the batch; a model
    /// whose parameters differ by lane ([`Dynamics::with_lane_params`]) writes that block's
    /// values here. The integrators create every block's workspace through this.
    fn workspace_at(&self, _offset: usize, lanes: usize) -> Workspace {
        self.workspace(lanes)
    }

    /// Number of parameters that [`Dynamics::with_lane_params`] can set per lane (0 for a
    /// model that has none or cannot).
    fn n_params(&self) -> usize {
        0
    }

    /// The number of lanes this model must be integrated with, when its parameters are per lane.
    fn fixed_lanes(&self) -> Option<usize> {
        None
    }

    /// A copy of this model with parameters given per lane: `values` is `lanes × n_params`,
    /// lane-major. Only models with parameters (compiled tapes) have it; the values live in the
    /// tape's parameter registers, so nothing is recompiled.
    fn with_lane_params(&self, _values: &[f64], _lanes: usize) -> Result<Arc<dyn Dynamics>> {
        Err(Error::value(
            "params",
            "this model has no parameters to set per batch member (a System has them)",
        ))
    }

    /// ẋ = f(t, x, u): `x` is `n_states × lanes`, `u` is `n_inputs × lanes`, `dx` like `x`.
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], lanes: usize, dx: &mut [f64], ws: &mut Workspace);

    /// ẋ at the Runge–Kutta stage state x + a·k. `stage` is scratch of the size of `x`; a model
    /// that can read x + a·k while loading its inputs overrides this and skips the buffer.
    #[allow(clippy::too_many_arguments)]
    fn rhs_stage(
        &self,
        t: f64,
        x: &[f64],
        a: f64,
        k: &[f64],
        u: &[f64],
        lanes: usize,
        dx: &mut [f64],
        ws: &mut Workspace,
        stage: &mut [f64],
    ) {
        for ((s, &xi), &ki) in stage.iter_mut().zip(x).zip(k) {
            *s = xi + a * ki;
        }
        self.rhs(t, stage, u, lanes, dx, ws);
    }

    /// y = h(t, x, u): `y` is `n_outputs × lanes`.
    fn output(&self, t: f64, x: &[f64], u: &[f64], lanes: usize, y: &mut [f64], ws: &mut Workspace);
}

/// A model given by two compiled tapes, f (n_states outputs) and h (n_outputs outputs), which
/// share the register layout (x, u, p, t).
#[derive(Debug, Clone)]
pub struct TapeModel {
    f: Arc<Tape>,
    h: Arc<Tape>,
    params: Vec<f64>,
    /// per-lane parameters, `n_params × lanes` state-major, and the lane count
    lane_params: Option<(Arc<Vec<f64>>, usize)>,
}

impl TapeModel {
    /// Checks that the tapes agree on states, inputs and parameters and that f has one output per
    /// state; `params` are the parameter values (changeable without recompiling).
    pub fn new(f: Arc<Tape>, h: Arc<Tape>, params: Vec<f64>) -> Result<TapeModel> {
        if f.n_outputs() != f.n_states() {
            return Err(Error::shape(
                "f",
                format!("({},)", f.n_states()),
                format!("({},)", f.n_outputs()),
            ));
        }
        if (h.n_states(), h.n_inputs(), h.n_params()) != (f.n_states(), f.n_inputs(), f.n_params())
        {
            return Err(Error::value(
                "h",
                "the output tape was compiled for other states, inputs or parameters",
            ));
        }
        check_len("params", params.len(), f.n_params())?;
        check_finite("params", &params)?;
        Ok(TapeModel {
            f,
            h,
            params,
            lane_params: None,
        })
    }
}

impl Dynamics for TapeModel {
    fn n_states(&self) -> usize {
        self.f.n_states()
    }
    fn n_inputs(&self) -> usize {
        self.f.n_inputs()
    }
    fn n_outputs(&self) -> usize {
        self.h.n_outputs()
    }
    fn workspace(&self, lanes: usize) -> Workspace {
        // parameter lengths were checked in `new`
        let f = self.f.registers(lanes, &self.params).unwrap_or_default();
        let h = self.h.registers(lanes, &self.params).unwrap_or_default();
        Workspace { bufs: vec![f, h] }
    }
    fn scratch_per_lane(&self) -> usize {
        self.f.n_registers() + self.h.n_registers()
    }
    fn workspace_at(&self, offset: usize, lanes: usize) -> Workspace {
        let mut ws = self.workspace(lanes);
        if let Some((values, total)) = &self.lane_params {
            let base = self.f.n_states() + self.f.n_inputs();
            for buf in &mut ws.bufs {
                for k in 0..self.f.n_params() {
                    let (r, src) = ((base + k) * lanes, k * total + offset);
                    let n = lanes.min(total.saturating_sub(offset));
                    buf[r..r + n].copy_from_slice(&values[src..src + n]);
                }
            }
        }
        ws
    }
    fn n_params(&self) -> usize {
        self.f.n_params()
    }
    fn fixed_lanes(&self) -> Option<usize> {
        self.lane_params.as_ref().map(|(_, l)| *l)
    }
    fn with_lane_params(&self, values: &[f64], lanes: usize) -> Result<Arc<dyn Dynamics>> {
        let q = self.f.n_params();
        check_len("params", values.len(), lanes * q)?;
        check_finite("params", values)?;
        let mut m = self.clone();
        m.lane_params = Some((Arc::new(lanes::to_state_major(values, lanes, q)), lanes));
        Ok(Arc::new(m))
    }
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], lanes: usize, dx: &mut [f64], ws: &mut Workspace) {
        self.f.eval(t, x, u, lanes, &mut ws.bufs[0], dx);
    }
    fn rhs_stage(
        &self,
        t: f64,
        x: &[f64],
        a: f64,
        k: &[f64],
        u: &[f64],
        lanes: usize,
        dx: &mut [f64],
        ws: &mut Workspace,
        _stage: &mut [f64],
    ) {
        self.f.eval_stage(t, x, a, k, u, lanes, &mut ws.bufs[0], dx);
    }
    fn output(
        &self,
        t: f64,
        x: &[f64],
        u: &[f64],
        lanes: usize,
        y: &mut [f64],
        ws: &mut Workspace,
    ) {
        self.h.eval(t, x, u, lanes, &mut ws.bufs[1], y);
    }
}

/// ẋ = f(t, x, u) on a lane-major batch: `x` is `lanes × n`, `u` is `lanes × m` (or empty for
/// u = 0); returns `lanes × n`, lane-major. One workspace serves the whole batch.
///
/// # Example
/// ```
/// use obscore::{dynamics::rhs_batch, models::LinearModel};
/// // ẋ = -2x + u, two lanes
/// let m = LinearModel::new(1, 1, 1, vec![-2.0], vec![1.0], vec![1.0], vec![0.0]).unwrap();
/// assert_eq!(rhs_batch(&m, 0.0, &[1.0, 3.0], &[0.5, 0.0], 2).unwrap(), vec![-1.5, -6.0]);
/// ```
pub fn rhs_batch(
    model: &dyn Dynamics,
    t: f64,
    x: &[f64],
    u: &[f64],
    lanes: usize,
) -> Result<Vec<f64>> {
    let (n, m) = (model.n_states(), model.n_inputs());
    check_len("x", x.len(), lanes * n)?;
    if !u.is_empty() {
        check_len("u", u.len(), lanes * m)?;
    }
    check_finite("t", &[t])?;
    let xs = lanes::to_state_major(x, lanes, n);
    let us = if u.is_empty() {
        vec![0.0; m * lanes]
    } else {
        lanes::to_state_major(u, lanes, m)
    };
    let mut ws = model.workspace(lanes);
    let mut dx = vec![0.0; n * lanes];
    model.rhs(t, &xs, &us, lanes, &mut dx, &mut ws);
    Ok(lanes::to_lane_major(&dx, lanes, n))
}
