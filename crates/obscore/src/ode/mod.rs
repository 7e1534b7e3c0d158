//! Batched explicit Runge–Kutta integration over lanes.
//!
//! All lanes share the time steps (fixed for RK4, adaptive for Dormand–Prince 5(4), where the
//! step is accepted only when every lane meets the tolerance). Lanes are split into blocks of a
//! size fixed by the model (never by the thread count); blocks are stepped in parallel, and
//! every reduction runs over blocks in order, so results do not depend on the number of threads.
//! At each point of the output grid an [`Observer`] receives the outputs of every lane, so
//! Gramians are accumulated while integrating and no trajectory is stored unless asked.

mod dopri5;
mod rk4;

use rayon::prelude::*;

use crate::dynamics::{Dynamics, Workspace};
use crate::error::{check_finite, check_positive, Error, Result};
use crate::input::Input;
use crate::lanes;

/// Default relative tolerance of Dormand–Prince 5(4).
pub const RTOL: f64 = 1e-8;
/// Default absolute tolerance of Dormand–Prince 5(4).
pub const ATOL: f64 = 1e-10;
/// Default RK4 steps per grid interval.
pub const SUBSTEPS: usize = 1;
/// Default step limit of Dormand–Prince 5(4).
pub const MAX_STEPS: usize = 10_000_000;

/// The output grid t_0 = 0 < t_1 < ... < t_N = t_final.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    times: Vec<f64>,
}

impl Grid {
    /// t_k = k·dt, with a shorter last interval when dt does not divide t_final (an interval
    /// shorter than 1e-9·dt is merged into the one before it). At most 1e8 intervals.
    ///
    /// # Example
    /// ```
    /// let g = obscore::Grid::uniform(1.0, 0.3).unwrap();
    /// assert_eq!(g.times(), &[0.0, 0.3, 0.6, 0.8999999999999999, 1.0]);
    /// ```
    pub fn uniform(t_final: f64, dt: f64) -> Result<Grid> {
        check_positive("t_final", t_final)?;
        check_positive("dt", dt)?;
        let steps = t_final / dt;
        if steps > 1e8 {
            return Err(Error::value(
                "dt",
                format!("{dt} gives {steps:.3e} steps over t_final = {t_final}; at most 1e8"),
            ));
        }
        let n = (steps - 1e-9 * steps.max(1.0)).ceil().max(1.0) as usize;
        let mut times: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        times.push(t_final);
        Ok(Grid { times })
    }

    /// A grid from given times (strictly increasing, finite, at least two).
    pub fn from_times(times: Vec<f64>) -> Result<Grid> {
        check_finite("t", &times)?;
        if times.len() < 2 {
            return Err(Error::value("t", "a time grid needs at least two points"));
        }
        if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
            return Err(Error::value(
                "t",
                format!(
                    "times must increase strictly; t[{}] = {} follows t[{k}] = {}",
                    k + 1,
                    times[k + 1],
                    times[k]
                ),
            ));
        }
        Ok(Grid { times })
    }

    /// The grid points.
    pub fn times(&self) -> &[f64] {
        &self.times
    }
    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.times.len()
    }
    /// Never true for a grid made by [`Grid::uniform`] or [`Grid::from_times`].
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Trapezoid weights: ∫ g dt ≈ Σ_k w_k g(t_k).
    pub fn trapezoid_weights(&self) -> Vec<f64> {
        let t = &self.times;
        let n = t.len();
        (0..n)
            .map(|k| {
                let left = if k > 0 { t[k] - t[k - 1] } else { 0.0 };
                let right = if k + 1 < n { t[k + 1] - t[k] } else { 0.0 };
                0.5 * (left + right)
            })
            .collect()
    }
}

/// Integration method.
#[derive(Debug, Clone, PartialEq)]
pub enum Method {
    /// Classical RK4 with `substeps` equal steps per grid interval.
    Rk4 { substeps: usize },
    /// Dormand–Prince 5(4) with error control over all lanes and dense output on the grid.
    Dopri5 {
        rtol: f64,
        atol: f64,
        max_steps: usize,
        h_max: f64,
    },
}

impl Default for Method {
    /// RK4 with [`SUBSTEPS`] steps per grid interval.
    fn default() -> Self {
        Method::rk4()
    }
}

impl Method {
    /// The method names, as the Python layer spells them (the one table of them).
    pub const NAMES: [&'static str; 2] = ["rk4", "dopri5"];

    /// RK4 with [`SUBSTEPS`] steps per grid interval.
    pub fn rk4() -> Method {
        Method::Rk4 { substeps: SUBSTEPS }
    }

    /// Dormand–Prince 5(4) with the given tolerances, at most [`MAX_STEPS`] steps.
    pub fn dopri5(rtol: f64, atol: f64) -> Method {
        Method::Dopri5 {
            rtol,
            atol,
            max_steps: MAX_STEPS,
            h_max: f64::INFINITY,
        }
    }

    /// The method called `name` (one of [`Method::NAMES`]) with its options, validated; the
    /// options of the other method are ignored.
    ///
    /// # Example
    /// ```
    /// use obscore::{ode, Method};
    /// let m = Method::from_name("dopri5", 1e-6, 1e-9, ode::SUBSTEPS, ode::MAX_STEPS).unwrap();
    /// assert_eq!(m.name(), "dopri5");
    /// assert!(Method::from_name("euler", 1e-6, 1e-9, 1, 1).is_err());
    /// ```
    pub fn from_name(
        name: &str,
        rtol: f64,
        atol: f64,
        substeps: usize,
        max_steps: usize,
    ) -> Result<Method> {
        let method = match name {
            "rk4" => Method::Rk4 { substeps },
            "dopri5" => Method::Dopri5 {
                rtol,
                atol,
                max_steps,
                h_max: f64::INFINITY,
            },
            other => {
                return Err(Error::value(
                    "method",
                    format!(
                        "unknown method {other:?}; choose one of {}",
                        Method::NAMES.join(", ")
                    ),
                ))
            }
        };
        method.check()?;
        Ok(method)
    }

    /// The name of the method (an entry of [`Method::NAMES`]).
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk4 { .. } => Method::NAMES[0],
            Method::Dopri5 { .. } => Method::NAMES[1],
        }
    }

    /// Checks the options: at least one substep and one step, positive finite tolerances.
    pub fn check(&self) -> Result<()> {
        match *self {
            Method::Rk4 { substeps: 0 } => Err(Error::value("substeps", "must be at least 1")),
            Method::Dopri5 {
                rtol,
                atol,
                max_steps,
                h_max,
            } => {
                check_positive("rtol", rtol)?;
                check_positive("atol", atol)?;
                if max_steps == 0 {
                    return Err(Error::value("max_steps", "must be at least 1"));
                }
                if h_max.is_nan() || h_max <= 0.0 {
                    return Err(Error::value(
                        "h_max",
                        format!("must be positive, got {h_max}"),
                    ));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

/// Receives the lanes at every grid point (on a thread of the rayon pool that integrates).
pub trait Observer: Send {
    /// Called for k = 0..grid.len() with `y` (`n_outputs × lanes`) and, when
    /// [`Observer::wants_states`], `x` (`n_states × lanes`; empty otherwise).
    fn observe(&mut self, k: usize, t: f64, x: &[f64], y: &[f64]) -> Result<()>;

    /// The points k0, k0 + 1, ... at the times `t` at once (fixed-step methods hand over a
    /// chunk): `x` and `y` hold one point's arrays after another. Calls [`Observer::observe`]
    /// for each point unless overridden.
    fn observe_chunk(&mut self, k0: usize, t: &[f64], x: &[f64], y: &[f64]) -> Result<()> {
        observe_each(self, k0, t, x, y)
    }

    fn wants_states(&self) -> bool {
        false
    }

    /// False when the observer ignores `y`: the outputs are then not evaluated (and `y` is
    /// empty), as when only the end states of an interval are wanted.
    fn wants_outputs(&self) -> bool {
        true
    }
}

/// [`Observer::observe`] for each point of a chunk (what [`Observer::observe_chunk`] does unless
/// overridden; an override that handles some chunks itself calls it for the others).
pub fn observe_each<O: Observer + ?Sized>(
    obs: &mut O,
    k0: usize,
    t: &[f64],
    x: &[f64],
    y: &[f64],
) -> Result<()> {
    let (nx, ny) = (x.len() / t.len().max(1), y.len() / t.len().max(1));
    for (c, &tc) in t.iter().enumerate() {
        obs.observe(
            k0 + c,
            tc,
            &x[c * nx..(c + 1) * nx],
            &y[c * ny..(c + 1) * ny],
        )?;
    }
    Ok(())
}

/// The least work (lane-state evaluations) for which the blocks of a call run in parallel.
pub const PARALLEL_WORK: usize = 16_384;

/// Lanes per block. The model's scratch (a tape's register file) is what the evaluation reads
/// at random, so a block keeps it within about 1 MiB; states and stages are streamed. Larger
/// blocks amortise the per-instruction dispatch of a tape, but a batch is split into at least
/// two blocks (so both cores work) when it has 32 lanes or more. Between 8 and 128 lanes, a
/// multiple of 8, fixed by the model and the batch size alone (never by the thread count).
pub fn block_lanes(model: &dyn Dynamics, lanes: usize) -> usize {
    let per_lane = model.scratch_per_lane() + model.n_states() + model.n_outputs();
    let by_cache = (131_072 / per_lane.max(1)).clamp(8, 128);
    let half = if lanes >= 32 {
        lanes.div_ceil(2).next_multiple_of(8)
    } else {
        128
    };
    by_cache.min(half) / 8 * 8
}

/// One block of lanes and its stage storage.
pub(crate) struct Block {
    pub lanes: usize,
    pub offset: usize,
    pub x: Vec<f64>,
    pub xs: Vec<f64>,
    pub xnew: Vec<f64>,
    pub k: Vec<Vec<f64>>,
    pub u: Vec<f64>,
    pub y: Vec<f64>,
    pub ws: Workspace,
    pub err: f64,
    pub err_lane: usize,
    /// outputs and states of a chunk of grid points (fixed-step methods)
    pub ybuf: Vec<f64>,
    pub xbuf: Vec<f64>,
    pub failure: Option<rk4::Failure>,
}

/// Which state buffer of a block an operation reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Buf {
    /// the current state
    X,
    /// the stage (or dense-output) state
    Stage,
    /// the proposed end-of-step state
    New,
}

impl Block {
    pub fn buf(&self, which: Buf) -> &[f64] {
        match which {
            Buf::X => &self.x,
            Buf::Stage => &self.xs,
            Buf::New => &self.xnew,
        }
    }

    fn fill_u(&mut self, u: &[f64]) {
        lanes::broadcast_into(u, self.lanes, &mut self.u);
    }

    /// The integration error at time `t` for the first non-finite entry of `v` (state-major
    /// over this block): its row, its global lane and `what(row, value)`.
    fn check_finite(&self, v: &[f64], t: f64, what: impl Fn(usize, f64) -> String) -> Result<()> {
        match v.iter().position(|x| !x.is_finite()) {
            None => Ok(()),
            Some(pos) => Err(Error::Integration {
                time: t,
                lane: self.offset + pos % self.lanes,
                state: pos / self.lanes,
                message: what(pos / self.lanes, v[pos]),
            }),
        }
    }
}

/// The integration engine shared by the methods: blocks, input handling, output gathering.
pub(crate) struct Engine<'m, 'i, 'o> {
    pub model: &'m dyn Dynamics,
    pub input: &'m mut Input<'i>,
    pub observer: &'o mut dyn Observer,
    pub blocks: Vec<Block>,
    pub lanes: usize,
    pub n: usize,
    pub m: usize,
    pub ny: usize,
    /// scratch for the whole batch (callback inputs, gathered outputs)
    pub gx: Vec<f64>,
    pub gu: Vec<f64>,
    pub gy: Vec<f64>,
    pub ushared: Vec<f64>,
}

impl<'m, 'i, 'o> Engine<'m, 'i, 'o> {
    fn new(
        model: &'m dyn Dynamics,
        input: &'m mut Input<'i>,
        x0: &[f64],
        lanes: usize,
        stages: usize,
        observer: &'o mut dyn Observer,
    ) -> Result<Self> {
        let (n, m) = (model.n_states(), model.n_inputs());
        let ny = if observer.wants_outputs() {
            model.n_outputs()
        } else {
            0
        };
        if lanes == 0 {
            return Err(Error::value(
                "x0",
                "a batch needs at least one initial state",
            ));
        }
        if x0.len() != n * lanes {
            return Err(Error::shape(
                "x0",
                format!("({lanes}, {n})"),
                format!("{} entries", x0.len()),
            ));
        }
        if let Some(pos) = x0.iter().position(|v| !v.is_finite()) {
            return Err(Error::value(
                "x0",
                format!(
                    "state {} of initial state {} is {}",
                    pos / lanes,
                    pos % lanes,
                    x0[pos]
                ),
            ));
        }
        input.check(m)?;
        if let Some(fixed) = model.fixed_lanes() {
            if fixed != lanes {
                return Err(Error::value(
                    "params",
                    format!("the model has parameters for {fixed} lanes, integrated with {lanes}"),
                ));
            }
        }
        let bl = block_lanes(model, lanes);
        let mut blocks = Vec::new();
        let mut offset = 0;
        while offset < lanes {
            let l = bl.min(lanes - offset);
            let mut x = vec![0.0; n * l];
            lanes::copy_block(x0, lanes, offset, &mut x, l, n);
            blocks.push(Block {
                lanes: l,
                offset,
                x,
                xs: vec![0.0; n * l],
                xnew: vec![0.0; n * l],
                k: (0..stages).map(|_| vec![0.0; n * l]).collect(),
                u: vec![0.0; m * l],
                y: vec![0.0; ny * l],
                ws: model.workspace_at(offset, l),
                err: 0.0,
                err_lane: 0,
                ybuf: Vec::new(),
                xbuf: Vec::new(),
                failure: None,
            });
            offset += l;
        }
        let state_dep = input.is_state_dependent();
        let gather_states = state_dep || observer.wants_states();
        Ok(Engine {
            model,
            input,
            observer,
            blocks,
            lanes,
            n,
            m,
            ny,
            gx: vec![0.0; if gather_states { n * lanes } else { 0 }],
            gu: vec![0.0; if state_dep { m * lanes } else { 0 }],
            gy: vec![0.0; ny * lanes],
            ushared: vec![0.0; m],
        })
    }

    /// Runs `f` on every block, in parallel when there is more than one and the call is worth
    /// a join (a stage's worth of work over the batch, see [`Engine::for_blocks_work`]).
    pub fn for_blocks<F>(&mut self, f: F)
    where
        F: Fn(&mut Block) + Sync + Send,
    {
        let work = self.lanes * self.n.max(1);
        self.for_blocks_work(work, f)
    }

    /// Runs `f` on every block, in parallel only when there is more than one block and `work`
    /// (lane-state evaluations in the call) is at least [`PARALLEL_WORK`]: a join costs
    /// microseconds, a lane-state evaluation nanoseconds. The blocks are the same either way,
    /// so this changes no result.
    pub fn for_blocks_work<F>(&mut self, work: usize, f: F)
    where
        F: Fn(&mut Block) + Sync + Send,
    {
        if self.blocks.len() == 1 || work < PARALLEL_WORK {
            self.blocks.iter_mut().for_each(f);
        } else {
            self.blocks.par_iter_mut().for_each(f);
        }
    }

    /// For a state-dependent input: evaluates u(t, x) with x taken from each block's buffer
    /// chosen by `which` and writes it into the blocks' `u`.
    pub fn callback_inputs(&mut self, t: f64, which: Buf) -> Result<()> {
        let lanes = self.lanes;
        for b in &self.blocks {
            lanes::store_block(b.buf(which), b.lanes, &mut self.gx, lanes, b.offset, self.n);
        }
        if let Input::Callback(cb) = self.input {
            cb(t, &self.gx, lanes, &mut self.gu)?;
        }
        if let Some(pos) = self.gu.iter().position(|v| !v.is_finite()) {
            return Err(Error::value(
                "u",
                format!(
                    "the feedback returned {} for input {} of lane {} at t = {t}",
                    self.gu[pos],
                    pos / lanes,
                    pos % lanes
                ),
            ));
        }
        for b in &mut self.blocks {
            lanes::copy_block(&self.gu, lanes, b.offset, &mut b.u, b.lanes, self.m);
        }
        Ok(())
    }

    /// Evaluates y(t) from the blocks' `x` and hands every lane to the observer.
    pub fn emit(&mut self, k: usize, t: f64) -> Result<()> {
        self.emit_from(k, t, Buf::X)
    }

    /// As [`Engine::emit`], with the states taken from the buffer `which` selects.
    pub fn emit_from(&mut self, k: usize, t: f64, which: Buf) -> Result<()> {
        if self.input.is_state_dependent() {
            self.callback_inputs(t, which)?;
        } else {
            self.input.shared_at(t, false, &mut self.ushared);
            let u = self.ushared.clone();
            for b in &mut self.blocks {
                b.fill_u(&u);
            }
        }
        let model = self.model;
        if self.ny > 0 {
            self.for_blocks(|b| {
                let x = match which {
                    Buf::X => &b.x,
                    Buf::Stage => &b.xs,
                    Buf::New => &b.xnew,
                };
                model.output(t, x, &b.u, b.lanes, &mut b.y, &mut b.ws);
            });
        }
        let (lanes, ny, n) = (self.lanes, self.ny, self.n);
        for b in &self.blocks {
            b.check_finite(&b.y, t, |j, v| format!("output {j} is {v}"))?;
            lanes::store_block(&b.y, b.lanes, &mut self.gy, lanes, b.offset, ny);
        }
        if self.observer.wants_states() {
            if self.gx.len() != n * lanes {
                self.gx = vec![0.0; n * lanes];
            }
            for b in &self.blocks {
                lanes::store_block(b.buf(which), b.lanes, &mut self.gx, lanes, b.offset, n);
            }
        }
        let x: &[f64] = if self.observer.wants_states() {
            &self.gx
        } else {
            &[]
        };
        self.observer.observe(k, t, x, &self.gy)
    }

    /// Checks the blocks' `x` after a step that ended at time `t`.
    pub fn check_finite_states(&self, t: f64) -> Result<()> {
        for b in &self.blocks {
            b.check_finite(&b.x, t, |i, v| format!("state {i} became {v}"))?;
        }
        Ok(())
    }
}

/// Integrates `lanes` copies of `model` from `x0` (state-major `n × lanes`) over `grid` under
/// `input`, calling `observer` at every grid point (k = 0 included).
pub fn integrate(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    x0: &[f64],
    lanes: usize,
    grid: &Grid,
    method: &Method,
    observer: &mut dyn Observer,
) -> Result<()> {
    method.check()?;
    if input.is_state_dependent() {
        // a callback (Python) is called on the caller's thread
        return integrate_here(model, input, x0, lanes, grid, method, observer);
    }
    if block_lanes(model, lanes) >= lanes {
        // one block: nothing to split, no thread to wake
        return integrate_here(model, input, x0, lanes, grid, method, observer);
    }
    // run on a thread of the pool: the blocks' joins are then work-stealing on a worker (one
    // thread keeps everything local), not a hand-off from an outside thread at every join
    rayon::scope(|_| integrate_here(model, input, x0, lanes, grid, method, observer))
}

fn integrate_here(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    x0: &[f64],
    lanes: usize,
    grid: &Grid,
    method: &Method,
    observer: &mut dyn Observer,
) -> Result<()> {
    // code run before us in this thread (BLAS, faer) may have left AVX-512 state dirty, which
    // slows every libm call of the tapes (see `dense::clear_upper_registers`)
    crate::dense::clear_upper_registers();
    match *method {
        Method::Rk4 { substeps } => {
            let mut eng = Engine::new(model, input, x0, lanes, 4, observer)?;
            rk4::run(&mut eng, grid, substeps)
        }
        Method::Dopri5 {
            rtol,
            atol,
            max_steps,
            h_max,
        } => {
            let mut eng = Engine::new(model, input, x0, lanes, 7, observer)?;
            dopri5::run(&mut eng, grid, rtol, atol, max_steps, h_max)
        }
    }
}

/// An observer that stores every lane's outputs (and optionally states) on the grid.
#[derive(Debug, Default, Clone)]
pub struct Recorder {
    pub store_states: bool,
    /// `grid.len() × n_outputs × lanes`
    pub y: Vec<f64>,
    /// `grid.len() × n_states × lanes` when `store_states`
    pub x: Vec<f64>,
}

impl Observer for Recorder {
    fn observe(&mut self, _k: usize, _t: f64, x: &[f64], y: &[f64]) -> Result<()> {
        self.y.extend_from_slice(y);
        if self.store_states {
            self.x.extend_from_slice(x);
        }
        Ok(())
    }
    fn wants_states(&self) -> bool {
        self.store_states
    }
}

#[cfg(test)]
mod tests;

/// Trajectories of a batch on the grid, time first and lane-major:
/// `x[(k * lanes + l) * n + i]`, `y[(k * lanes + l) * p + j]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub t: Vec<f64>,
    pub lanes: usize,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

/// Simulates a batch from lane-major initial states `x0` (`lanes × n`), storing the outputs and
/// (with `store_states`) the states at every grid point.
pub fn simulate(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    x0: &[f64],
    lanes: usize,
    grid: &Grid,
    method: &Method,
    store_states: bool,
) -> Result<Trajectory> {
    let (n, p) = (model.n_states(), model.n_outputs());
    if x0.len() != lanes * n {
        return Err(Error::shape(
            "x0",
            format!("({lanes}, {n})"),
            format!("{} entries", x0.len()),
        ));
    }
    let sm = lanes::to_state_major(x0, lanes, n);
    /// Stores every grid point lane-major, as [`Trajectory`] holds them.
    struct LaneMajor {
        store_states: bool,
        lanes: usize,
        n: usize,
        p: usize,
        x: Vec<f64>,
        y: Vec<f64>,
    }
    impl Observer for LaneMajor {
        fn observe(&mut self, _k: usize, _t: f64, x: &[f64], y: &[f64]) -> Result<()> {
            lanes::extend_lane_major(&mut self.y, y, self.lanes, self.p);
            if self.store_states {
                lanes::extend_lane_major(&mut self.x, x, self.lanes, self.n);
            }
            Ok(())
        }
        fn wants_states(&self) -> bool {
            self.store_states
        }
    }
    let nt = grid.len();
    let per_point = (lanes * if store_states { n + p } else { p }) as u128;
    crate::error::check_result_size(
        "trajectory",
        nt as u128 * per_point,
        "use a coarser grid, fewer initial states or store_states=False",
    )?;
    let mut obs = LaneMajor {
        store_states,
        lanes,
        n,
        p,
        x: Vec::with_capacity(if store_states { nt * lanes * n } else { 0 }),
        y: Vec::with_capacity(nt * lanes * p),
    };
    integrate(model, input, &sm, lanes, grid, method, &mut obs)?;
    Ok(Trajectory {
        t: grid.times().to_vec(),
        lanes,
        x: obs.x,
        y: obs.y,
    })
}
