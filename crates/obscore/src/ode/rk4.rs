//! Classical fourth-order Runge–Kutta with a fixed step shared by all lanes.

use super::{Block, Buf, Engine, Grid};
use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::lanes;

/// Stage `s` of RK4: xs = x + a·h·k_{s-1}, then k_s = f(t_s, xs, u).
fn stage(model: &dyn Dynamics, b: &mut Block, s: usize, t: f64, h: f64) {
    let ts = t + [0.0, 0.5, 0.5, 1.0][s] * h;
    if s == 0 {
        model.rhs(ts, &b.x, &b.u, b.lanes, &mut b.k[0], &mut b.ws);
        return;
    }
    let a = [0.0, 0.5, 0.5, 1.0][s] * h;
    let (done, rest) = b.k.split_at_mut(s);
    model.rhs_stage(
        ts,
        &b.x,
        a,
        &done[s - 1],
        &b.u,
        b.lanes,
        &mut rest[0],
        &mut b.ws,
        &mut b.xs,
    );
}

fn combine(b: &mut Block, h: f64) {
    let w = h / 6.0;
    let (k0, k1, k2, k3) = (&b.k[0], &b.k[1], &b.k[2], &b.k[3]);
    for i in 0..b.x.len() {
        b.x[i] += w * (k0[i] + 2.0 * (k1[i] + k2[i]) + k3[i]);
    }
}

/// Grid intervals integrated by every block between two rendezvous: the outputs (and states,
/// when the observer wants them) of a chunk are buffered per block, at most about 2^16 floats
/// per block, so the threads meet once per chunk instead of once per stage.
fn chunk_intervals(b: &Block, with_states: bool, n: usize, ny: usize) -> usize {
    let per_point = b.lanes * (ny + if with_states { n } else { 0 });
    (65_536 / per_point.max(1)).clamp(1, 512)
}

/// Where a block stopped: the step, the global lane, the row, and what went wrong.
pub(crate) struct Failure {
    step: usize,
    time: f64,
    lane: usize,
    row: usize,
    message: String,
}

pub(super) fn run(eng: &mut Engine, grid: &Grid, substeps: usize) -> Result<()> {
    if eng.input.is_state_dependent() {
        return run_feedback(eng, grid, substeps);
    }
    let times = grid.times();
    eng.emit(0, times[0])?;
    let model = eng.model;
    let (m, n, ny, lanes) = (eng.m, eng.n, eng.ny, eng.lanes);
    let with_states = eng.observer.wants_states();
    let per_point = lanes * (ny + if with_states { n } else { 0 });
    let chunk = eng
        .blocks
        .iter()
        .map(|b| chunk_intervals(b, with_states, n, ny))
        .min()
        .unwrap_or(1)
        .min((1 << 20) / per_point.max(1))
        // no longer than the grid: a short grid (one filter interval) must not pay for
        // zeroing buffers of hundreds of intervals
        .min(times.len() - 1)
        .max(1);
    let mut gy = vec![0.0; chunk * ny * lanes];
    let mut gx = vec![0.0; if with_states { chunk * n * lanes } else { 0 }];
    for b in &mut eng.blocks {
        b.ybuf = vec![0.0; chunk * ny * b.lanes];
        b.xbuf = vec![0.0; if with_states { chunk * n * b.lanes } else { 0 }];
    }
    let mut us = vec![0.0; chunk * (3 * substeps + 1) * m];
    let mut k = 1;
    while k < times.len() {
        let end = (k + chunk).min(times.len());
        // the inputs of every substep of the chunk, read once here for all blocks: per
        // interval, (start, middle, end) of each substep, then u at its end for the outputs
        let per = (3 * substeps + 1) * m;
        if m > 0 {
            for (c, i) in (k..end).enumerate() {
                let (t0, t1) = (times[i - 1], times[i]);
                let h = (t1 - t0) / substeps as f64;
                let row = &mut us[c * per..(c + 1) * per];
                for j in 0..substeps {
                    let t = t0 + j as f64 * h;
                    let u = &mut row[3 * j * m..3 * (j + 1) * m];
                    eng.input.shared_at(t, false, &mut u[..m]);
                    eng.input.shared_at(t + 0.5 * h, true, &mut u[m..2 * m]);
                    // the end of the last substep is t1 itself: t + h can round past it and
                    // read the next sample of a zero-order hold
                    let end = if j + 1 == substeps { t1 } else { t + h };
                    eng.input.shared_at(end, true, &mut u[2 * m..]);
                }
                eng.input.shared_at(t1, false, &mut row[3 * substeps * m..]);
            }
        }
        let us = &us;
        let work = (end - k) * substeps * 4 * lanes * n.max(1);
        eng.for_blocks_work(work, |b| {
            b.failure = None;
            for (c, i) in (k..end).enumerate() {
                let (t0, t1) = (times[i - 1], times[i]);
                let h = (t1 - t0) / substeps as f64;
                let row = &us[c * per..(c + 1) * per];
                for j in 0..substeps {
                    let t = t0 + j as f64 * h;
                    for s in 0..4 {
                        if m > 0 {
                            let q = 3 * j + [0, 1, 1, 2][s];
                            b.fill_u(&row[q * m..(q + 1) * m]);
                        }
                        stage(model, b, s, t, h);
                    }
                    combine(b, h);
                    if let Some(pos) = b.x.iter().position(|v| !v.is_finite()) {
                        b.failure = Some(Failure {
                            step: i,
                            time: t + h,
                            lane: b.offset + pos % b.lanes,
                            row: pos / b.lanes,
                            message: format!("state {} became {}", pos / b.lanes, b.x[pos]),
                        });
                        return;
                    }
                }
                if m > 0 {
                    b.fill_u(&row[3 * substeps * m..]);
                }
                let l = b.lanes;
                let y = &mut b.ybuf[c * ny * l..(c + 1) * ny * l];
                if ny > 0 {
                    model.output(t1, &b.x, &b.u, l, y, &mut b.ws);
                }
                if let Some(pos) = y.iter().position(|v| !v.is_finite()) {
                    b.failure = Some(Failure {
                        step: i,
                        time: t1,
                        lane: b.offset + pos % l,
                        row: pos / l,
                        message: format!("output {} is {}", pos / l, y[pos]),
                    });
                    return;
                }
                if with_states {
                    b.xbuf[c * n * l..(c + 1) * n * l].copy_from_slice(&b.x);
                }
            }
        });
        // the earliest failure, blocks in order at equal steps (as a step-by-step run finds it)
        let first = eng
            .blocks
            .iter()
            .filter_map(|b| b.failure.as_ref())
            .min_by_key(|f| f.step);
        let stop = first.map_or(end, |f| f.step);
        let count = stop - k;
        for c in 0..count {
            let (gyc, gxc) = (c * ny * lanes, c * n * lanes);
            for b in &eng.blocks {
                let l = b.lanes;
                let y = &b.ybuf[c * ny * l..(c + 1) * ny * l];
                lanes::store_block(y, l, &mut gy[gyc..gyc + ny * lanes], lanes, b.offset, ny);
                if with_states {
                    let x = &b.xbuf[c * n * l..(c + 1) * n * l];
                    lanes::store_block(x, l, &mut gx[gxc..gxc + n * lanes], lanes, b.offset, n);
                }
            }
        }
        if count > 0 {
            let x: &[f64] = if with_states {
                &gx[..count * n * lanes]
            } else {
                &[]
            };
            eng.observer
                .observe_chunk(k, &times[k..stop], x, &gy[..count * ny * lanes])?;
        }
        if let Some(f) = first {
            return Err(Error::Integration {
                time: f.time,
                lane: f.lane,
                state: f.row,
                message: f.message.clone(),
            });
        }
        k = end;
    }
    Ok(())
}

/// RK4 under a state-dependent input (a callback): the callback sees every lane at every
/// stage, so the blocks meet at each stage.
fn run_feedback(eng: &mut Engine, grid: &Grid, substeps: usize) -> Result<()> {
    let times = grid.times();
    eng.emit(0, times[0])?;
    let model = eng.model;
    for k in 1..times.len() {
        let (t0, t1) = (times[k - 1], times[k]);
        let h = (t1 - t0) / substeps as f64;
        for j in 0..substeps {
            let t = t0 + j as f64 * h;
            let end = if j + 1 == substeps { t1 } else { t + h };
            for s in 0..4 {
                let ts = [t, t + 0.5 * h, t + 0.5 * h, end][s];
                if s == 0 {
                    eng.callback_inputs(ts, Buf::X)?;
                } else {
                    // the stage state depends on the previous stage: form it, then ask u
                    eng.for_blocks(|b| {
                        let a = [0.0, 0.5, 0.5, 1.0][s] * h;
                        for ((xs, &xi), &ki) in b.xs.iter_mut().zip(&b.x).zip(&b.k[s - 1]) {
                            *xs = xi + a * ki;
                        }
                    });
                    eng.callback_inputs(ts, Buf::Stage)?;
                }
                eng.for_blocks(|b| {
                    if s == 0 {
                        model.rhs(ts, &b.x, &b.u, b.lanes, &mut b.k[0], &mut b.ws);
                    } else {
                        let (_, rest) = b.k.split_at_mut(s);
                        model.rhs(ts, &b.xs, &b.u, b.lanes, &mut rest[0], &mut b.ws);
                    }
                });
            }
            eng.for_blocks(|b| combine(b, h));
            eng.check_finite_states(end)?;
        }
        eng.emit(k, t1)?;
    }
    Ok(())
}
