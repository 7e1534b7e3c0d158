//! Dormand–Prince 5(4) with one adaptive step shared by all lanes and Hairer's dense output.
//!
//! Sharing the step matters for empirical Gramians: the ±ε lanes take identical steps, so the
//! truncation errors of a pair largely cancel in y⁺ − y⁻.

use super::{Block, Buf, Engine, Grid};
use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::input::Input;

const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    // the last row is the fifth-order solution (first same as last)
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// b − b̂: the embedded error estimate.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];
/// Dense-output coefficients (Hairer, Nørsett & Wanner, dopri5 `contd5`).
const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// Forms the state of stage `s` (1..=6) in `xs` (or `xnew` for s = 6).
fn stage_state(b: &mut Block, s: usize, h: f64) {
    let dst = if s == 6 { &mut b.xnew } else { &mut b.xs };
    dst.copy_from_slice(&b.x);
    for j in 0..s {
        let a = A[s][j] * h;
        if a != 0.0 {
            for (d, &kj) in dst.iter_mut().zip(&b.k[j]) {
                *d += a * kj;
            }
        }
    }
}

fn stage_rhs(model: &dyn Dynamics, b: &mut Block, s: usize, t: f64, h: f64) {
    let (lo, hi) = b.k.split_at_mut(s);
    let _ = lo;
    let src = if s == 6 { &b.xnew } else { &b.xs };
    model.rhs(t + C[s] * h, src, &b.u, b.lanes, &mut hi[0], &mut b.ws);
}

/// Largest scaled error norm over the block's lanes, and the lane that has it.
fn error_norm(b: &mut Block, h: f64, rtol: f64, atol: f64) {
    let l = b.lanes;
    let n = b.x.len() / l.max(1);
    let mut worst = 0.0f64;
    let mut worst_lane = b.offset;
    for lane in 0..l {
        let mut acc = 0.0;
        for i in 0..n {
            let idx = i * l + lane;
            let mut e = 0.0;
            for (j, &ej) in E.iter().enumerate() {
                if ej != 0.0 {
                    e += ej * b.k[j][idx];
                }
            }
            let sc = atol + rtol * b.x[idx].abs().max(b.xnew[idx].abs());
            let r = h * e / sc;
            acc += r * r;
        }
        let norm = (acc / n.max(1) as f64).sqrt();
        let norm = if norm.is_finite() {
            norm
        } else {
            f64::INFINITY
        };
        if norm > worst {
            worst = norm;
            worst_lane = b.offset + lane;
        }
    }
    b.err = worst;
    b.err_lane = worst_lane;
}

/// Writes the dense-output state at θ ∈ (0, 1) of the step just taken into `xs`
/// (`x` = start, `xnew` = end of the step).
fn interpolate(b: &mut Block, theta: f64, h: f64) {
    let t1 = 1.0 - theta;
    for idx in 0..b.x.len() {
        let (x0, x1) = (b.x[idx], b.xnew[idx]);
        let r2 = x1 - x0;
        let r3 = h * b.k[0][idx] - r2;
        let r4 = r2 - h * b.k[6][idx] - r3;
        let mut r5 = 0.0;
        for (j, &dj) in D.iter().enumerate() {
            if dj != 0.0 {
                r5 += dj * b.k[j][idx];
            }
        }
        r5 *= h;
        b.xs[idx] = x0 + theta * (r2 + t1 * (r3 + theta * (r4 + t1 * r5)));
    }
}

/// Evaluates k_0 = f(t, x) on every block.
fn first_stage(eng: &mut Engine, t: f64) -> Result<()> {
    let model = eng.model;
    if eng.input.is_state_dependent() {
        eng.callback_inputs(t, Buf::X)?;
    } else {
        let mut u = vec![0.0; eng.m];
        eng.input.shared_at(t, false, &mut u);
        for b in &mut eng.blocks {
            b.fill_u(&u);
        }
    }
    eng.for_blocks(|b| model.rhs(t, &b.x, &b.u, b.lanes, &mut b.k[0], &mut b.ws));
    Ok(())
}

/// Attempts a step of size h from t on every block; leaves the error norm in each block.
fn attempt(eng: &mut Engine, t: f64, h: f64, rtol: f64, atol: f64) -> Result<()> {
    let model = eng.model;
    if eng.input.is_state_dependent() {
        for s in 1..7 {
            eng.for_blocks(|b| stage_state(b, s, h));
            if s == 6 {
                eng.callback_inputs(t + C[s] * h, Buf::New)?;
            } else {
                eng.callback_inputs(t + C[s] * h, Buf::Stage)?;
            }
            eng.for_blocks(|b| stage_rhs(model, b, s, t, h));
        }
        eng.for_blocks(|b| error_norm(b, h, rtol, atol));
    } else {
        let m = eng.m;
        let mut us = vec![0.0; 7 * m];
        for s in 1..7 {
            eng.input
                .shared_at(t + C[s] * h, true, &mut us[s * m..(s + 1) * m]);
        }
        let us = &us;
        eng.for_blocks(|b| {
            for s in 1..7 {
                b.fill_u(&us[s * m..(s + 1) * m]);
                stage_state(b, s, h);
                stage_rhs(model, b, s, t, h);
            }
            error_norm(b, h, rtol, atol);
        });
    }
    Ok(())
}

/// The lane with the largest error in the last attempt (blocks in order).
fn worst_lane(eng: &Engine) -> usize {
    let mut best = (f64::NEG_INFINITY, 0);
    for b in &eng.blocks {
        if b.err > best.0 {
            best = (b.err, b.err_lane);
        }
    }
    best.1
}

/// Hairer's initial step from the d0/d1 heuristic, max over lanes (k_0 must be current).
fn initial_step(eng: &Engine, rtol: f64, atol: f64) -> f64 {
    let (mut d0, mut d1) = (0.0f64, 0.0f64);
    for b in &eng.blocks {
        let l = b.lanes;
        for lane in 0..l {
            let (mut s0, mut s1) = (0.0, 0.0);
            let n = b.x.len() / l;
            for i in 0..n {
                let sc = atol + rtol * b.x[i * l + lane].abs();
                s0 += (b.x[i * l + lane] / sc).powi(2);
                s1 += (b.k[0][i * l + lane] / sc).powi(2);
            }
            d0 = d0.max((s0 / n.max(1) as f64).sqrt());
            d1 = d1.max((s1 / n.max(1) as f64).sqrt());
        }
    }
    if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    }
}

pub(super) fn run(
    eng: &mut Engine,
    grid: &Grid,
    rtol: f64,
    atol: f64,
    max_steps: usize,
    h_max: f64,
) -> Result<()> {
    let times = grid.times();
    let t_end = *times.last().unwrap_or(&0.0);
    eng.emit(0, times[0])?;
    let mut t = times[0];
    first_stage(eng, t)?;
    let mut h = initial_step(eng, rtol, atol)
        .min(h_max)
        .min(t_end - t)
        .max(1e-12 * t_end);
    // the input's jumps and kinks (the samples of a Signal): steps end exactly on them and the
    // step-size control restarts after each, so no step straddles a discontinuity of u
    let breaks = eng.input.breakpoints(t, t_end);
    let mut ib = 0;
    let mut next = 1;
    let mut steps = 0usize;
    let mut rejected_last = false;
    while next < times.len() {
        if steps >= max_steps {
            return Err(Error::Integration { time: t, lane: 0, state: 0, message: format!("no progress after {max_steps} steps (the problem may be stiff; try method=\"rk4\" with a small dt, or loosen rtol)") });
        }
        steps += 1;
        // the next point the step must not cross: a breakpoint of u, or the end
        let stop = breaks.get(ib).copied().unwrap_or(t_end);
        let last = t + h >= stop - 1e-14 * t_end.abs().max(stop.abs());
        let h_step = if last { stop - t } else { h };
        attempt(eng, t, h_step, rtol, atol)?;
        let err = eng.blocks.iter().fold(0.0f64, |a, b| a.max(b.err));
        if err <= 1.0 {
            let t_new = if last { stop } else { t + h_step };
            // dense output on the grid points inside the step
            while next < times.len() && times[next] < t_new {
                let theta = (times[next] - t) / h_step;
                eng.for_blocks(|b| interpolate(b, theta, h_step));
                eng.emit_from(next, times[next], Buf::Stage)?;
                next += 1;
            }
            for b in &mut eng.blocks {
                std::mem::swap(&mut b.x, &mut b.xnew);
                b.k.swap(0, 6);
            }
            t = t_new;
            eng.check_finite_states(t)?;
            if next < times.len() && times[next] <= t {
                eng.emit(next, times[next])?;
                next += 1;
            }
            // first same as last: k_0 of the next step is k_6 of this one, unless u may jump
            // at t (a sampled or state-dependent input)
            if !matches!(eng.input, Input::None | Input::Constant(_)) {
                first_stage(eng, t)?;
            }
            let fac = if err == 0.0 {
                10.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 10.0)
            };
            let fac = if rejected_last { fac.min(1.0) } else { fac };
            rejected_last = false;
            if last && ib < breaks.len() {
                // past a breakpoint: restart the step-size control (no memory of rejections;
                // the step cut short to land here does not shrink the next one)
                ib += 1;
                h = h.max(h_step * fac).min(h_max);
            } else {
                h = (h_step * fac).min(h_max);
            }
        } else {
            let fac = if err.is_finite() {
                (0.9 * err.powf(-0.2)).clamp(0.2, 1.0)
            } else {
                0.1
            };
            h = h_step * fac;
            rejected_last = true;
            if h < 1e-14 * t.abs().max(1.0) || h < 1e-300 {
                let lane = worst_lane(eng);
                return Err(Error::Integration {
                    time: t,
                    lane,
                    state: 0,
                    message: format!("step size fell to {h:.3e} (the solution may blow up here)"),
                });
            }
        }
    }
    Ok(())
}
