//! Empirical observability (2.30) and controllability (2.31) Gramians, accumulated while the
//! perturbed lanes are integrated: no trajectory is stored.
//!
//! Over the finite horizon [0, t_final] (DESIGN.md, "Numerical conventions"):
//!
//! ```text
//! W_o[i][j] = 1/(4ε²) ∫ (y⁺ⁱ − y⁻ⁱ)ᵀ (y⁺ʲ − y⁻ʲ) dt          x₀^{±i} = x₀ ± ε eᵢ      (2.30)
//! W_c       = Σ_i 1/(4ε²) ∫ (x⁺ⁱ − x⁻ⁱ)(x⁺ⁱ − x⁻ⁱ)ᵀ dt     u^{±i} = ±ε eᵢ δ(t)      (2.31)
//! ```
//!
//! with trapezoid quadrature on the output grid. An impulse ±ε eᵢ δ(t) through the input field
//! gᵢ moves the state to x₀ ± ε gᵢ(x₀) at t = 0⁺, so (2.31) is integrated from those states.
//! Several ε scales are averaged. The split by output (6.9) or by input keeps one Gramian per
//! channel, whose sum is the total; the running Gramian W(t_k) is the integral up to t_k.
//!
//! [`output_gram`] streams the same quadrature for one trajectory whose outputs, read as a
//! matrix Y(t), give W = ∫ YᵀY dt: with the variational system's outputs Y = HΦ this is the
//! local Gramian (2.21), split by the rows of Y (the outputs).

use rayon::prelude::*;

use crate::dense::{add_gram, symmetrize};
use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::input::Input;
use crate::lanes;
use crate::ode::{integrate, Grid, Method, Observer};

/// Default perturbation size ε of the empirical Gramians.
pub const EPS: f64 = 1e-3;

/// Options shared by both Gramians.
#[derive(Debug, Clone, PartialEq)]
pub struct GramianOptions {
    /// Perturbation sizes ε (averaged); at least one, each positive.
    pub eps: Vec<f64>,
    /// Keep one Gramian per output (observability) or per input (controllability).
    pub split: bool,
    /// Keep W(t_k) at every grid point.
    pub running: bool,
}

impl GramianOptions {
    /// The options with perturbation sizes `eps`, the split and the running Gramian as given.
    pub fn new(eps: Vec<f64>, split: bool, running: bool) -> Self {
        GramianOptions {
            eps,
            split,
            running,
        }
    }
}

impl Default for GramianOptions {
    fn default() -> Self {
        GramianOptions {
            eps: vec![EPS],
            split: false,
            running: false,
        }
    }
}

/// A Gramian, its split and its running values.
#[derive(Debug, Clone, PartialEq)]
pub struct Gramian {
    /// Size s of each matrix.
    pub size: usize,
    /// The total, `s × s` row-major.
    pub total: Vec<f64>,
    /// With `split`: `channels × s × s`, summing to `total`.
    pub split: Option<Vec<f64>>,
    /// With `running`: `grid.len() × s × s` (or `grid.len() × channels × s × s` with `split`).
    pub running: Option<Vec<f64>>,
    pub channels: usize,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// rows: signal components; columns: perturbed directions
    Observability,
    /// rows: perturbed inputs; columns: state components
    Controllability,
    /// one lane whose outputs are a `rows × size` matrix, row-major: its rows are the rows
    Matrix,
}

/// One channel (an output of the split, or the total): its sum and its buffered rows.
#[derive(Clone)]
struct Channel {
    acc: Vec<f64>,
    buf: Vec<f64>,
    rows: usize,
}

impl Channel {
    fn flush(&mut self, size: usize) {
        add_gram(&mut self.acc, &self.buf, self.rows, size, 1.0);
        self.rows = 0;
    }
}

/// Accumulates Σ_k w_k DₖᵀDₖ over the grid, where Dₖ holds the rows at t_k: the pair
/// differences of the empirical Gramians, or the output matrix of [`output_gram`].
#[derive(Clone)]
struct GramSum {
    kind: Kind,
    /// perturbed pairs of lanes (0 for [`Kind::Matrix`])
    pairs: usize,
    signal: usize,
    /// where this sum's lanes start in the observed batch, and the batch's lane count (the
    /// stride of a signal row): a batch of Gramians shares one integration
    offset: usize,
    stride: usize,
    /// 1/(2ε) for each scale, divided by √(number of scales); 1 for [`Kind::Matrix`]
    factor: Vec<f64>,
    /// the grid and its trapezoid weights, shared by the members of a batch
    times: std::sync::Arc<Vec<f64>>,
    weights: std::sync::Arc<Vec<f64>>,
    size: usize,
    rows_per_scale: usize,
    channels: usize,
    split: bool,
    running: bool,
    chans: Vec<Channel>,
    cap_rows: usize,
    point: Vec<f64>,
    run: Vec<f64>,
}

impl GramSum {
    /// The sum over perturbed pairs of lanes (observability or controllability).
    fn pairs(
        kind: Kind,
        pairs: usize,
        signal: usize,
        grid: &Grid,
        opts: &GramianOptions,
    ) -> GramSum {
        let (size, rows_per_scale) = match kind {
            Kind::Controllability => (signal, pairs),
            _ => (pairs, signal),
        };
        let ns = opts.eps.len() as f64;
        let factor = opts
            .eps
            .iter()
            .map(|e| 1.0 / (2.0 * e * ns.sqrt()))
            .collect();
        let lanes = 2 * pairs * opts.eps.len();
        let keep = (opts.split, opts.running);
        GramSum::new(
            kind,
            pairs,
            signal,
            lanes,
            factor,
            size,
            rows_per_scale,
            grid,
            keep,
        )
    }

    /// The sum of YᵀY for one lane whose `signal` outputs are a `rows × size` matrix Y.
    fn matrix(size: usize, signal: usize, grid: &Grid, opts: &OutputGramOptions) -> GramSum {
        let keep = (opts.split, opts.running);
        let rows = signal / size;
        GramSum::new(
            Kind::Matrix,
            0,
            signal,
            1,
            vec![1.0],
            size,
            rows,
            grid,
            keep,
        )
    }

    /// `keep` = (split, running).
    #[allow(clippy::too_many_arguments)]
    fn new(
        kind: Kind,
        pairs: usize,
        signal: usize,
        lanes: usize,
        factor: Vec<f64>,
        size: usize,
        rows_per_scale: usize,
        grid: &Grid,
        (split, running): (bool, bool),
    ) -> GramSum {
        let channels = if split { rows_per_scale } else { 1 };
        let rows_per_point = factor.len() * rows_per_scale / channels;
        // buffer several grid points before one Gram product (about 256 rows), within a
        // memory budget of 2^22 floats over all channels
        let budget_rows = (1usize << 22) / (channels * size).max(1);
        let points = (256 / rows_per_point.max(1))
            .min(budget_rows / rows_per_point.max(1))
            .max(1);
        let cap_rows = rows_per_point * points;
        GramSum {
            kind,
            pairs,
            signal,
            offset: 0,
            stride: lanes,
            factor,
            times: std::sync::Arc::new(grid.times().to_vec()),
            weights: std::sync::Arc::new(grid.trapezoid_weights()),
            size,
            rows_per_scale,
            channels,
            split,
            running,
            chans: (0..channels)
                .map(|_| Channel {
                    acc: vec![0.0; size * size],
                    buf: vec![0.0; cap_rows * size],
                    rows: 0,
                })
                .collect(),
            cap_rows,
            point: vec![0.0; size * size],
            run: Vec::new(),
        }
    }

    /// Writes the difference rows of point `z` (signal × lanes) for `channel` into `out`,
    /// each scaled by `w`; returns the number of rows written.
    fn rows(&self, z: &[f64], channel: usize, w: f64, out: &mut [f64]) -> usize {
        let (l, s, o) = (self.stride, self.size, self.offset);
        let row_range = if self.split {
            channel..channel + 1
        } else {
            0..self.rows_per_scale
        };
        let mut r = 0;
        for (c, &f) in self.factor.iter().enumerate() {
            let g = f * w;
            for a in row_range.clone() {
                let row = &mut out[r * s..(r + 1) * s];
                match self.kind {
                    // one lane: z[(a * s + b) * l + o] is Y[a, b]
                    Kind::Matrix => {
                        for (b, v) in row.iter_mut().enumerate() {
                            *v = g * z[(a * s + b) * l + o];
                        }
                    }
                    // row a: output a; column b: the pair of direction b (lanes 2b, 2b + 1)
                    Kind::Observability => {
                        let base = a * l + o + 2 * c * self.pairs;
                        let src = &z[base..base + 2 * s];
                        for (v, pair) in row.iter_mut().zip(src.chunks_exact(2)) {
                            *v = g * (pair[0] - pair[1]);
                        }
                    }
                    // row a: the pair of input a; column b: state b
                    Kind::Controllability => {
                        let lp = o + 2 * (c * self.pairs + a);
                        for (b, v) in row.iter_mut().enumerate() {
                            *v = g * (z[b * l + lp] - z[b * l + lp + 1]);
                        }
                    }
                }
                r += 1;
            }
        }
        r
    }

    fn finish(mut self) -> Gramian {
        for c in &mut self.chans {
            c.flush(self.size);
            symmetrize(&mut c.acc, self.size);
        }
        let s2 = self.size * self.size;
        let mut total = vec![0.0; s2];
        for c in &self.chans {
            for (t, v) in total.iter_mut().zip(&c.acc) {
                *t += v;
            }
        }
        let split = if self.split {
            Some(
                self.chans
                    .iter()
                    .flat_map(|c| c.acc.iter().copied())
                    .collect(),
            )
        } else {
            None
        };
        let running = if self.running {
            Some(std::mem::take(&mut self.run))
        } else {
            None
        };
        Gramian {
            size: self.size,
            total,
            split,
            running,
            channels: self.channels,
        }
    }
}

impl GramSum {
    /// The points of a chunk without a running Gramian: the rows of each point go straight to
    /// the channel buffers (the per-point path of [`Observer::observe`], without its set-up).
    fn total_chunk(&mut self, k0: usize, y: &[f64], count: usize) {
        let s = self.size;
        let per = y.len() / count.max(1);
        let mut chans = std::mem::take(&mut self.chans);
        for (ch, c) in chans.iter_mut().enumerate() {
            for p in 0..count {
                let w = self.weights[k0 + p].sqrt();
                let r = self.rows(&y[p * per..(p + 1) * per], ch, w, &mut c.buf[c.rows * s..]);
                c.rows += r;
                if c.rows + r > self.cap_rows {
                    c.flush(s);
                }
            }
        }
        self.chans = chans;
    }
}

impl Observer for GramSum {
    fn observe_chunk(&mut self, k0: usize, t: &[f64], x: &[f64], y: &[f64]) -> Result<()> {
        let z = match self.kind {
            Kind::Controllability => x,
            _ => y,
        };
        if !self.running && self.chans.len() < 16 {
            self.total_chunk(k0, z, t.len());
            return Ok(());
        }
        crate::ode::observe_each(self, k0, t, x, y)
    }

    fn observe(&mut self, k: usize, _t: f64, x: &[f64], y: &[f64]) -> Result<()> {
        let z = match self.kind {
            Kind::Controllability => x,
            _ => y,
        };
        debug_assert_eq!(z.len(), self.signal * self.stride);
        let s = self.size;
        if !self.running {
            let w = self.weights[k].sqrt();
            let mut chans = std::mem::take(&mut self.chans);
            let this = &*self;
            // channels are independent, so splitting them over threads changes no result
            let step = |(ch, c): (usize, &mut Channel)| {
                let r = this.rows(z, ch, w, &mut c.buf[c.rows * s..]);
                c.rows += r;
                if c.rows + r > this.cap_rows {
                    c.flush(s);
                }
            };
            if chans.len() >= 16 {
                chans.par_iter_mut().enumerate().for_each(step);
            } else {
                chans.iter_mut().enumerate().for_each(step);
            }
            self.chans = chans;
            return Ok(());
        }
        // running: W(t_k) = acc + (t_k − t_{k−1})/2 · G_k, then the right half of G_k's weight
        let left = if k > 0 {
            0.5 * (self.times[k] - self.times[k - 1])
        } else {
            0.0
        };
        let right = if k + 1 < self.times.len() {
            0.5 * (self.times[k + 1] - self.times[k])
        } else {
            0.0
        };
        for ch in 0..self.channels {
            let mut out = std::mem::take(&mut self.chans[ch].buf);
            let r = self.rows(z, ch, 1.0, &mut out);
            self.point.fill(0.0);
            add_gram(&mut self.point, &out, r, s, 1.0);
            self.chans[ch].buf = out;
            let acc = &mut self.chans[ch].acc;
            for (a, &g) in acc.iter_mut().zip(&self.point) {
                *a += left * g;
            }
            let mut snap = acc.clone();
            symmetrize(&mut snap, s);
            self.run.extend_from_slice(&snap);
            for (a, &g) in acc.iter_mut().zip(&self.point) {
                *a += right * g;
            }
        }
        Ok(())
    }

    fn wants_states(&self) -> bool {
        self.kind == Kind::Controllability
    }
}

/// Refuses a running Gramian too large to hold (grid points × channels × s²).
fn check_running_size(running: bool, grid: &Grid, channels: usize, size: usize) -> Result<()> {
    if !running {
        return Ok(());
    }
    let floats = grid.len() as u128 * channels as u128 * (size * size) as u128;
    crate::error::check_result_size(
        "running",
        floats,
        "use a coarser output grid (larger dt), fewer directions, or running=False",
    )
}

fn check_options(opts: &GramianOptions) -> Result<()> {
    if opts.eps.is_empty() {
        return Err(Error::value(
            "eps",
            "at least one perturbation size is needed",
        ));
    }
    if let Some(&e) = opts.eps.iter().find(|e| !(e.is_finite() && **e > 0.0)) {
        return Err(Error::value(
            "eps",
            format!("perturbation sizes must be positive and finite, got {e}"),
        ));
    }
    Ok(())
}

/// The checked directions (all states when `None`).
fn check_directions(n: usize, directions: Option<&[usize]>) -> Result<Vec<usize>> {
    let dirs: Vec<usize> = directions.map_or_else(|| (0..n).collect(), |d| d.to_vec());
    if dirs.is_empty() {
        return Err(Error::value(
            "directions",
            "at least one direction is needed",
        ));
    }
    if let Some(&d) = dirs.iter().find(|&&d| d >= n) {
        return Err(Error::value(
            "directions",
            format!("state index {d} is out of range for {n} states"),
        ));
    }
    Ok(dirs)
}

/// Writes the ±ε eᵢ perturbed copies of `x0` into lanes `offset..offset + 2·s·scales` of the
/// state-major batch `x` (`n × stride`).
fn perturb_directions(
    x: &mut [f64],
    stride: usize,
    offset: usize,
    x0: &[f64],
    dirs: &[usize],
    eps: &[f64],
) {
    let l1 = 2 * dirs.len() * eps.len();
    for (i, &v) in x0.iter().enumerate() {
        x[i * stride + offset..i * stride + offset + l1].fill(v);
    }
    let s = dirs.len();
    for (c, &e) in eps.iter().enumerate() {
        for (p, &d) in dirs.iter().enumerate() {
            let lp = offset + 2 * (c * s + p);
            x[d * stride + lp] += e;
            x[d * stride + lp + 1] -= e;
        }
    }
}

/// Writes the impulse-response starts x₀ ± ε gⱼ(x₀) into lanes `offset..offset + 2·m·scales`
/// of the state-major batch `x` (`n × stride`); `g` is `n × m` row-major.
fn perturb_inputs(
    x: &mut [f64],
    stride: usize,
    offset: usize,
    x0: &[f64],
    g: &[f64],
    m: usize,
    eps: &[f64],
) {
    let l1 = 2 * m * eps.len();
    for (i, &v) in x0.iter().enumerate() {
        x[i * stride + offset..i * stride + offset + l1].fill(v);
    }
    for (c, &e) in eps.iter().enumerate() {
        for j in 0..m {
            let lp = offset + 2 * (c * m + j);
            for i in 0..x0.len() {
                x[i * stride + lp] += e * g[i * m + j];
                x[i * stride + lp + 1] -= e * g[i * m + j];
            }
        }
    }
}

/// Empirical observability Gramian (2.30) at `x0` under `input`, perturbing the states listed
/// in `directions` (all when `None`); the result is `s × s` with s = number of directions.
pub fn observability(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    x0: &[f64],
    directions: Option<&[usize]>,
    grid: &Grid,
    method: &Method,
    opts: &GramianOptions,
) -> Result<Gramian> {
    let batch = Batch::new(model, x0, 1, None)?;
    let mut out = observability_batch(model, input, &batch, directions, grid, method, opts)?;
    Ok(out.remove(0))
}

/// A batch of nominal initial states (`members × n`, lane-major) and optionally parameters per
/// member (`members × q`, lane-major), for the `*_batch` functions: one integration of all the
/// members' perturbed lanes, each member's Gramian accumulated on its own lanes.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch<'a> {
    pub x0: &'a [f64],
    pub members: usize,
    pub params: Option<&'a [f64]>,
}

impl<'a> Batch<'a> {
    /// Checks the sizes against the model: `x0` is `members × n`, `params` `members × q`.
    pub fn new(
        model: &dyn Dynamics,
        x0: &'a [f64],
        members: usize,
        params: Option<&'a [f64]>,
    ) -> Result<Batch<'a>> {
        let n = model.n_states();
        if members == 0 {
            return Err(Error::value(
                "x0",
                "a batch needs at least one initial state",
            ));
        }
        if members == 1 && params.is_none() {
            crate::error::check_len("x0", x0.len(), n)?;
        } else if x0.len() != members * n {
            return Err(Error::shape(
                "x0",
                format!("({members}, {n})"),
                format!("{} entries", x0.len()),
            ));
        }
        if let Some(p) = params {
            let q = model.n_params();
            if q == 0 {
                // the model says why it has no per-lane parameters
                model.with_lane_params(&[], 0)?;
            }
            if p.len() != members * q {
                return Err(Error::shape(
                    "params",
                    format!("({members}, {q})"),
                    format!("{} entries", p.len()),
                ));
            }
        }
        Ok(Batch {
            x0,
            members,
            params,
        })
    }

    fn member(&self, b: usize, n: usize) -> &'a [f64] {
        &self.x0[b * n..(b + 1) * n]
    }

    /// The model with each member's parameters on its `per_member` lanes (the model itself
    /// without per-member parameters).
    fn model_for(
        &self,
        model: &dyn Dynamics,
        members: std::ops::Range<usize>,
        per_member: usize,
    ) -> Result<Option<std::sync::Arc<dyn Dynamics>>> {
        let Some(p) = self.params else {
            return Ok(None);
        };
        let q = model.n_params();
        let mut lane_params = Vec::with_capacity(members.len() * per_member * q);
        for b in members {
            for _ in 0..per_member {
                lane_params.extend_from_slice(&p[b * q..(b + 1) * q]);
            }
        }
        let lanes = lane_params.len() / q.max(1);
        model.with_lane_params(&lane_params, lanes).map(Some)
    }
}

/// Writes member b's perturbed lanes into the state-major start `x` (`n × stride`) at `offset`.
type LanesOf<'a> = dyn Fn(usize, &mut [f64], usize, usize) -> Result<()> + Sync + 'a;

/// Observes a batch: each member's [`GramSum`] reads its own lanes of the shared outputs.
struct Members(Vec<GramSum>);

impl Observer for Members {
    fn observe(&mut self, k: usize, t: f64, x: &[f64], y: &[f64]) -> Result<()> {
        // members are independent, so splitting them over threads changes no result
        if self.0.len() >= 8 {
            self.0
                .par_iter_mut()
                .with_min_len(32)
                .try_for_each(|g| g.observe(k, t, x, y))
        } else {
            self.0.iter_mut().try_for_each(|g| g.observe(k, t, x, y))
        }
    }
    fn observe_chunk(&mut self, k0: usize, t: &[f64], x: &[f64], y: &[f64]) -> Result<()> {
        // each member takes the whole chunk in turn, so its sums stay in cache
        if self.0.len() >= 8 {
            self.0
                .par_iter_mut()
                .with_min_len(8)
                .try_for_each(|g| g.observe_chunk(k0, t, x, y))
        } else {
            self.0
                .iter_mut()
                .try_for_each(|g| g.observe_chunk(k0, t, x, y))
        }
    }
    fn wants_states(&self) -> bool {
        self.0.first().is_some_and(|g| g.wants_states())
    }
}

/// Integrates the members `range` of a batch together (`lanes_of(b)` writes member b's
/// perturbed lanes at an offset of the state-major start) and returns their Gramians.
#[allow(clippy::too_many_arguments)]
fn integrate_members(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    batch: &Batch<'_>,
    range: std::ops::Range<usize>,
    per_member: usize,
    grid: &Grid,
    method: &Method,
    make: &(dyn Fn() -> GramSum + Sync),
    lanes_of: &LanesOf<'_>,
) -> Result<Vec<Gramian>> {
    let n = model.n_states();
    let lanes = range.len() * per_member;
    let own = batch.model_for(model, range.clone(), per_member)?;
    let m: &dyn Dynamics = own.as_deref().unwrap_or(model);
    let mut x = vec![0.0; n * lanes];
    let mut sums = Vec::with_capacity(range.len());
    let proto = make();
    for (j, b) in range.enumerate() {
        lanes_of(b, &mut x, lanes, j * per_member)?;
        let mut g = proto.clone();
        g.offset = j * per_member;
        g.stride = lanes;
        sums.push(g);
    }
    let mut obs = Members(sums);
    integrate(m, input, &x, lanes, grid, method, &mut obs)?;
    Ok(obs.0.into_iter().map(GramSum::finish).collect())
}

/// Runs a batch: with RK4 every member's lanes integrate together (a lane's arithmetic does not
/// depend on the lanes beside it, so member b equals the single call at its `x0`, bitwise);
/// with Dormand–Prince, whose step is shared by the lanes it integrates, each member takes its
/// own steps (members in parallel), so again member b equals the single call. A sampled or
/// constant input is copied for each member; a Python callback (not copyable) integrates all
/// members together under Dormand–Prince too.
#[allow(clippy::too_many_arguments)]
fn run_batch(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    batch: &Batch<'_>,
    per_member: usize,
    grid: &Grid,
    method: &Method,
    make: &(dyn Fn() -> GramSum + Sync),
    lanes_of: &LanesOf<'_>,
) -> Result<Vec<Gramian>> {
    let all = 0..batch.members;
    if batch.members == 1 || matches!(method, Method::Rk4 { .. }) || input.try_clone().is_none() {
        return integrate_members(
            model, input, batch, all, per_member, grid, method, make, lanes_of,
        );
    }
    // one copy of the (lane-independent) input per member, each integrated on its own
    let inputs: Vec<Input<'static>> = all.filter_map(|_| input.try_clone()).collect();
    let results: Vec<Result<Vec<Gramian>>> = inputs
        .into_par_iter()
        .enumerate()
        .map(|(b, mut inp)| {
            integrate_members(
                model,
                &mut inp,
                batch,
                b..b + 1,
                per_member,
                grid,
                method,
                make,
                lanes_of,
            )
        })
        .collect();
    let mut out = Vec::with_capacity(batch.members);
    // the first error in member order, whatever the thread that met it
    for r in results {
        out.extend(r?);
    }
    Ok(out)
}

/// Empirical observability Gramians (2.30) of a batch: one per member's `x0` (and parameters),
/// all perturbed lanes integrated together (see [`run_batch`]); member b's Gramian is bitwise
/// the one [`observability`] returns for it.
///
/// # Example
/// ```
/// use obscore::gramian::{observability, observability_batch, Batch, GramianOptions};
/// use obscore::{models::LinearModel, Grid, Input, Method};
/// let m = LinearModel::new(1, 0, 1, vec![-1.0], vec![], vec![1.0], vec![]).unwrap();
/// let grid = Grid::uniform(1.0, 0.01).unwrap();
/// let (method, opts) = (Method::rk4(), GramianOptions::default());
/// let x0 = [0.0, 0.5, 1.0];
/// let batch = Batch::new(&m, &x0, 3, None).unwrap();
/// let ws = observability_batch(&m, &mut Input::None, &batch, None, &grid, &method, &opts).unwrap();
/// let one = observability(&m, &mut Input::None, &[0.5], None, &grid, &method, &opts).unwrap();
/// assert_eq!(ws[1], one);
/// ```
pub fn observability_batch(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    batch: &Batch<'_>,
    directions: Option<&[usize]>,
    grid: &Grid,
    method: &Method,
    opts: &GramianOptions,
) -> Result<Vec<Gramian>> {
    check_options(opts)?;
    let n = model.n_states();
    let dirs = check_directions(n, directions)?;
    let s = dirs.len();
    let per_member = 2 * s * opts.eps.len();
    let channels = if opts.split { model.n_outputs() } else { 1 };
    check_running_size(opts.running, grid, channels * batch.members, s)?;
    let p = model.n_outputs();
    let make = || GramSum::pairs(Kind::Observability, s, p, grid, opts);
    let lanes_of = |b: usize, x: &mut [f64], stride: usize, offset: usize| {
        perturb_directions(x, stride, offset, batch.member(b, n), &dirs, &opts.eps);
        Ok(())
    };
    run_batch(
        model, input, batch, per_member, grid, method, &make, &lanes_of,
    )
}

/// The input fields g_i(x0) = ∂f/∂u_i at (x0, u0), by a central difference (exact for
/// control-affine systems up to rounding). Returns `n × m` row-major.
pub fn input_fields(model: &dyn Dynamics, t: f64, x0: &[f64], u0: &[f64]) -> Result<Vec<f64>> {
    let (n, m) = (model.n_states(), model.n_inputs());
    crate::error::check_len("x0", x0.len(), n)?;
    crate::error::check_len("u", u0.len(), m)?;
    let lanes = 2 * m;
    let x = lanes::broadcast(x0, lanes);
    let mut u = lanes::broadcast(u0, lanes);
    let steps: Vec<f64> = u0.iter().map(|v| 1e-4 * v.abs().max(1.0)).collect();
    for j in 0..m {
        u[j * lanes + 2 * j] += steps[j];
        u[j * lanes + 2 * j + 1] -= steps[j];
    }
    let mut ws = model.workspace_at(0, lanes);
    let mut dx = vec![0.0; n * lanes];
    model.rhs(t, &x, &u, lanes, &mut dx, &mut ws);
    let mut g = vec![0.0; n * m];
    for i in 0..n {
        for j in 0..m {
            g[i * m + j] = (dx[i * lanes + 2 * j] - dx[i * lanes + 2 * j + 1]) / (2.0 * steps[j]);
        }
    }
    crate::error::check_finite("input fields", &g)?;
    Ok(g)
}

/// Empirical controllability Gramian (2.31) at `x0`: impulses ±ε through each input field on
/// top of the nominal `input` (whose value at t = 0 linearises the fields), `n × n`.
pub fn controllability(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    x0: &[f64],
    grid: &Grid,
    method: &Method,
    opts: &GramianOptions,
) -> Result<Gramian> {
    let batch = Batch::new(model, x0, 1, None)?;
    let mut out = controllability_batch(model, input, &batch, grid, method, opts)?;
    Ok(out.remove(0))
}

/// Empirical controllability Gramians (2.31) of a batch, as [`observability_batch`]: member b's
/// Gramian is bitwise the one [`controllability`] returns for it (its input fields at its own
/// `x0` and parameters).
pub fn controllability_batch(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    batch: &Batch<'_>,
    grid: &Grid,
    method: &Method,
    opts: &GramianOptions,
) -> Result<Vec<Gramian>> {
    check_options(opts)?;
    let (n, m) = (model.n_states(), model.n_inputs());
    if m == 0 {
        return Err(Error::value(
            "inputs",
            "the controllability Gramian needs a system with inputs",
        ));
    }
    input.check(m)?;
    let mut u0 = vec![0.0; m];
    input.shared_at(grid.times()[0], false, &mut u0);
    let per_member = 2 * m * opts.eps.len();
    check_running_size(
        opts.running,
        grid,
        if opts.split { m } else { 1 } * batch.members,
        n,
    )?;
    let make = || GramSum::pairs(Kind::Controllability, m, n, grid, opts);
    let lanes_of = |b: usize, x: &mut [f64], stride: usize, offset: usize| {
        let x0 = batch.member(b, n);
        let own = batch.model_for(model, b..b + 1, 2 * m)?;
        let g = input_fields(own.as_deref().unwrap_or(model), grid.times()[0], x0, &u0)?;
        perturb_inputs(x, stride, offset, x0, &g, m, &opts.eps);
        Ok(())
    };
    run_batch(
        model, input, batch, per_member, grid, method, &make, &lanes_of,
    )
}

/// What [`output_gram`] keeps beside the total.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OutputGramOptions {
    /// Keep one Gramian per row of the output matrix.
    pub split: bool,
    /// Keep W(t_k) at every grid point.
    pub running: bool,
}

/// W = ∫₀^T Y(t)ᵀ Y(t) dt along the trajectory of `model` from `x0` under `input`, by the
/// trapezoid rule on `grid`, where the outputs at t, read row-major as a matrix Y(t) of `cols`
/// columns (n_outputs / cols rows), are accumulated while integrating (no trajectory is
/// stored). The split keeps one Gramian per row of Y, Σ_k Y_kᵀ Y_k summed over time.
///
/// With the variational system (x, Φ) whose outputs are HΦ (`cols` = n), this is the local
/// observability Gramian (2.21), split by output (6.9).
pub fn output_gram(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    x0: &[f64],
    cols: usize,
    grid: &Grid,
    method: &Method,
    opts: &OutputGramOptions,
) -> Result<Gramian> {
    let batch = Batch::new(model, x0, 1, None)?;
    let mut out = output_gram_batch(model, input, &batch, cols, grid, method, opts)?;
    Ok(out.remove(0))
}

/// [`output_gram`] for a batch of initial states (and parameters): one lane per member, all
/// integrated together with RK4 (each member alone with Dormand–Prince); member b's result is
/// bitwise the single call's.
pub fn output_gram_batch(
    model: &dyn Dynamics,
    input: &mut Input<'_>,
    batch: &Batch<'_>,
    cols: usize,
    grid: &Grid,
    method: &Method,
    opts: &OutputGramOptions,
) -> Result<Vec<Gramian>> {
    let (n, p) = (model.n_states(), model.n_outputs());
    if cols == 0 || p % cols != 0 || p == 0 {
        return Err(Error::value(
            "cols",
            format!("{p} outputs do not form a matrix of {cols} columns"),
        ));
    }
    let rows = p / cols;
    check_running_size(
        opts.running,
        grid,
        if opts.split { rows } else { 1 } * batch.members,
        cols,
    )?;
    let make = || GramSum::matrix(cols, p, grid, opts);
    let lanes_of = |b: usize, x: &mut [f64], stride: usize, offset: usize| {
        for (i, &v) in batch.member(b, n).iter().enumerate() {
            x[i * stride + offset] = v;
        }
        Ok(())
    };
    run_batch(model, input, batch, 1, grid, method, &make, &lanes_of)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::LinearModel;

    /// diag(-1, -2) with y = [x1 + x2, x2] and B = [1, 1]ᵀ (the closed forms are checked in
    /// `tests/linear_gramians.rs`).
    fn model() -> LinearModel {
        LinearModel::new(
            2,
            1,
            2,
            vec![-1.0, 0.0, 0.0, -2.0],
            vec![1.0, 1.0],
            vec![1.0, 1.0, 0.0, 1.0],
            vec![0.0, 0.0],
        )
        .unwrap()
    }

    #[test]
    fn directions_give_the_sub_block_and_scales_average() {
        let grid = Grid::uniform(2.0, 1e-2).unwrap();
        let full = observability(
            &model(),
            &mut Input::None,
            &[0.0, 0.0],
            None,
            &grid,
            &Method::rk4(),
            &GramianOptions::default(),
        )
        .unwrap();
        let opts = GramianOptions {
            eps: vec![1e-3, 1e-1],
            ..Default::default()
        };
        let sub = observability(
            &model(),
            &mut Input::None,
            &[0.0, 0.0],
            Some(&[1]),
            &grid,
            &Method::rk4(),
            &opts,
        )
        .unwrap();
        assert_eq!(sub.size, 1);
        assert!((sub.total[0] - full.total[3]).abs() < 1e-10);
    }

    #[test]
    fn output_gram_integrates_the_output_matrix() {
        // ẋ = -x with the outputs Y = [[x, 2x], [x, 3x]]: W = ∫ x² [[2, 5], [5, 13]] dt with
        // ∫ x² dt = x0² (1 - e^{-2t}) / 2; the rows give [[1, 2], [2, 4]] and [[1, 3], [3, 9]]
        let m = LinearModel::new(
            1,
            0,
            4,
            vec![-1.0],
            vec![],
            vec![1.0, 2.0, 1.0, 3.0],
            vec![],
        )
        .unwrap();
        let grid = Grid::uniform(2.0, 1e-3).unwrap();
        let opts = OutputGramOptions {
            split: true,
            running: true,
        };
        let x0 = 0.7;
        let g = output_gram(&m, &mut Input::None, &[x0], 2, &grid, &Method::rk4(), &opts).unwrap();
        let int = |t: f64| x0 * x0 * (1.0 - (-2.0 * t).exp()) / 2.0;
        let (total, rows) = (
            [2.0, 5.0, 5.0, 13.0],
            [[1.0, 2.0, 2.0, 4.0], [1.0, 3.0, 3.0, 9.0]],
        );
        let split = g.split.as_ref().unwrap();
        let run = g.running.as_ref().unwrap();
        assert_eq!((g.size, g.channels, run.len()), (2, 2, grid.len() * 8));
        // the trapezoid rule's error is about dt²/6 · x0² relative to ∫ x² dt
        let close = |got: f64, want: f64| (got - want).abs() < 1e-6 * want;
        for i in 0..4 {
            assert!(
                close(g.total[i], total[i] * int(2.0)),
                "{i}: {}",
                g.total[i]
            );
            for k in 0..2 {
                assert!(close(split[4 * k + i], rows[k][i] * int(2.0)));
                assert!(close(run[1000 * 8 + 4 * k + i], rows[k][i] * int(1.0)));
            }
        }
        let plain = output_gram(
            &m,
            &mut Input::None,
            &[x0],
            2,
            &grid,
            &Method::rk4(),
            &OutputGramOptions::default(),
        )
        .unwrap();
        assert!(plain.split.is_none() && plain.running.is_none());
        for i in 0..4 {
            assert!((plain.total[i] - g.total[i]).abs() < 1e-12 * g.total[i]);
        }
        let bad = output_gram(&m, &mut Input::None, &[x0], 3, &grid, &Method::rk4(), &opts);
        assert!(bad.unwrap_err().to_string().contains("columns"));
    }

    #[test]
    fn a_batch_member_is_bitwise_the_single_call() {
        // a nonlinear native model (tanh network) under a sampled input, both integrators
        let net = crate::models::TanhNetwork::new(
            3,
            1,
            1,
            vec![-2.0, 1.0, 0.0, 1.0, -2.0, 1.0, 0.0, 1.0, -2.0],
            vec![0.5, 1.0, -0.5],
            vec![1.0, 0.0, 1.0],
        )
        .unwrap();
        let grid = Grid::uniform(1.0, 0.01).unwrap();
        let members = 11;
        let x0: Vec<f64> = (0..members * 3)
            .map(|k| ((k * 37) % 17) as f64 / 17.0 - 0.5)
            .collect();
        let input = || {
            let times: Vec<f64> = (0..20).map(|k| k as f64 * 0.05).collect();
            let values: Vec<f64> = (0..20).map(|k| (k as f64).sin()).collect();
            Input::sampled(times, values, 1, crate::Hold::Zero).unwrap()
        };
        let opts = GramianOptions::new(vec![1e-3, 1e-2], true, false);
        for method in [Method::rk4(), Method::dopri5(1e-8, 1e-10)] {
            let batch = Batch::new(&net, &x0, members, None).unwrap();
            let ws = observability_batch(&net, &mut input(), &batch, None, &grid, &method, &opts)
                .unwrap();
            let cs =
                controllability_batch(&net, &mut input(), &batch, &grid, &method, &opts).unwrap();
            assert_eq!(ws.len(), members);
            for b in 0..members {
                let x = &x0[3 * b..3 * b + 3];
                let one =
                    observability(&net, &mut input(), x, None, &grid, &method, &opts).unwrap();
                assert_eq!(ws[b], one, "{method:?} member {b}");
                let one = controllability(&net, &mut input(), x, &grid, &method, &opts).unwrap();
                assert_eq!(cs[b], one, "{method:?} member {b}");
            }
        }
        let bad = Batch::new(&net, &x0[..5], 2, None).unwrap_err();
        assert!(bad.to_string().contains("x0"), "{bad}");
        let bad = Batch::new(&net, &x0[..6], 2, Some(&[1.0, 2.0])).unwrap_err();
        assert!(bad.to_string().contains("params"), "{bad}");
    }

    #[test]
    fn oversized_running_gramian_is_refused() {
        // 10^5 grid points × 200² entries = 4·10^9 values: refused before integrating
        let n = 200;
        let a: Vec<f64> = (0..n * n)
            .map(|k| if k % (n + 1) == 0 { -1.0 } else { 0.0 })
            .collect();
        let big = LinearModel::new(n, 0, 1, a, vec![], vec![1.0; n], vec![]).unwrap();
        let grid = Grid::uniform(1.0, 1e-5).unwrap();
        let opts = GramianOptions {
            running: true,
            ..Default::default()
        };
        let err = observability(
            &big,
            &mut Input::None,
            &vec![0.0; n],
            None,
            &grid,
            &Method::rk4(),
            &opts,
        )
        .unwrap_err();
        assert!(err.to_string().contains("GiB"), "{err}");
    }

    #[test]
    fn bad_options_are_errors() {
        let grid = Grid::uniform(1.0, 0.1).unwrap();
        let m = model();
        let bad_eps = GramianOptions {
            eps: vec![0.0],
            ..Default::default()
        };
        assert!(observability(
            &m,
            &mut Input::None,
            &[0.0, 0.0],
            None,
            &grid,
            &Method::rk4(),
            &bad_eps
        )
        .is_err());
        let e = observability(
            &m,
            &mut Input::None,
            &[0.0],
            None,
            &grid,
            &Method::rk4(),
            &GramianOptions::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("x0"));
        let e = observability(
            &m,
            &mut Input::None,
            &[0.0, 0.0],
            Some(&[2]),
            &grid,
            &Method::rk4(),
            &GramianOptions::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("out of range"));
    }
}
