use super::*;
use crate::gramian::{self, GramianOptions};
use crate::models::LinearModel;

/// ẋ = -x + u, y = x: scalar test problem with a closed form.
fn decay() -> LinearModel {
    LinearModel::new(1, 1, 1, vec![-1.0], vec![1.0], vec![1.0], vec![0.0]).unwrap()
}

#[test]
fn grid_has_short_last_interval() {
    let g = Grid::uniform(1.0, 0.3).unwrap();
    assert_eq!(g.times().len(), 5);
    assert!((g.times()[4] - 1.0).abs() < 1e-15);
    let w: f64 = g.trapezoid_weights().iter().sum();
    assert!((w - 1.0).abs() < 1e-15);
    assert!(Grid::uniform(1.0, 0.0).is_err());
    assert!(Grid::uniform(-1.0, 0.1).is_err());
    assert_eq!(Grid::uniform(1.0, 0.1).unwrap().len(), 11);
}

#[test]
fn rk4_and_dopri5_match_closed_form() {
    let model = decay();
    let grid = Grid::uniform(2.0, 0.01).unwrap();
    for method in [Method::rk4(), Method::dopri5(1e-10, 1e-12)] {
        let mut rec = Recorder::default();
        // two lanes: x0 = 1 and x0 = -2, with u = 0.5: x(t) = 0.5 + (x0 - 0.5) e^{-t}
        integrate(
            &model,
            &mut Input::Constant(vec![0.5]),
            &[1.0, -2.0],
            2,
            &grid,
            &method,
            &mut rec,
        )
        .unwrap();
        for (k, &t) in grid.times().iter().enumerate() {
            for (l, x0) in [1.0f64, -2.0].iter().enumerate() {
                let exact = 0.5 + (x0 - 0.5) * (-t).exp();
                assert!((rec.y[k * 2 + l] - exact).abs() < 1e-9, "{method:?} t={t}");
            }
        }
    }
}

#[test]
fn dopri5_dense_output_is_accurate_between_steps() {
    // harmonic oscillator, coarse tolerance steps are long; grid is fine
    let model = LinearModel::new(
        2,
        0,
        1,
        vec![0.0, 1.0, -1.0, 0.0],
        vec![],
        vec![1.0, 0.0],
        vec![],
    )
    .unwrap();
    let grid = Grid::uniform(10.0, 0.01).unwrap();
    let mut rec = Recorder::default();
    integrate(
        &model,
        &mut Input::None,
        &[1.0, 0.0],
        1,
        &grid,
        &Method::dopri5(1e-8, 1e-10),
        &mut rec,
    )
    .unwrap();
    let worst = grid
        .times()
        .iter()
        .zip(&rec.y)
        .map(|(t, y)| (y - t.cos()).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "dense output error {worst}");
}

#[test]
fn divergence_names_time_and_lane() {
    // ẋ = x², blows up at t = 1/x0
    let tape = crate::tape::Tape::new(
        1,
        0,
        0,
        vec![crate::tape::Instr {
            op: crate::tape::OpCode::Powi,
            a: 0,
            b: 0,
            c: 2.0,
        }],
        vec![2],
    )
    .unwrap();
    let h = crate::tape::Tape::new(1, 0, 0, vec![], vec![0]).unwrap();
    let model =
        crate::dynamics::TapeModel::new(std::sync::Arc::new(tape), std::sync::Arc::new(h), vec![])
            .unwrap();
    let grid = Grid::uniform(3.0, 1e-3).unwrap();
    for method in [Method::rk4(), Method::dopri5(1e-6, 1e-9)] {
        let mut rec = Recorder::default();
        let err = integrate(
            &model,
            &mut Input::None,
            &[0.1, 1.0],
            2,
            &grid,
            &method,
            &mut rec,
        )
        .unwrap_err();
        match err {
            Error::Integration { time, lane, .. } => {
                assert_eq!(lane, 1, "{method:?}");
                assert!(time > 0.9 && time < 1.1, "{method:?} {time}");
            }
            e => panic!("unexpected {e}"),
        }
    }
}

#[test]
fn callback_input_equals_constant_feedback() {
    // u = -2x through a callback equals ẋ = -3x
    let model = decay();
    let grid = Grid::uniform(1.0, 0.01).unwrap();
    for method in [Method::rk4(), Method::dopri5(1e-10, 1e-12)] {
        let mut rec = Recorder::default();
        let mut input = Input::Callback(Box::new(|_t, x: &[f64], lanes, u: &mut [f64]| {
            for l in 0..lanes {
                u[l] = -2.0 * x[l];
            }
            Ok(())
        }));
        integrate(&model, &mut input, &[1.0], 1, &grid, &method, &mut rec).unwrap();
        let end = *rec.y.last().unwrap();
        assert!((end - (-3.0f64).exp()).abs() < 1e-8, "{method:?} {end}");
    }
}

#[test]
fn blocks_and_threads_do_not_change_results() {
    let n = 40;
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        a[i * n + i] = -1.0;
        if i + 1 < n {
            a[i * n + i + 1] = 0.5;
            a[(i + 1) * n + i] = -0.3;
        }
    }
    let c: Vec<f64> = (0..n).map(|i| if i % 3 == 0 { 1.0 } else { 0.0 }).collect();
    let model = crate::models::TanhNetwork::new(n, 0, 1, a, vec![], c).unwrap();
    let x0: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64).sin()).collect();
    let grid = Grid::uniform(1.0, 0.01).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            gramian::observability(
                &model,
                &mut Input::None,
                &x0,
                None,
                &grid,
                &Method::dopri5(1e-8, 1e-10),
                &GramianOptions::default(),
            )
            .unwrap()
            .total
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn zero_order_hold_holds_over_the_whole_interval_with_substeps() {
    // ẋ = u with u_k = k held on [t_k, t_{k+1}): RK4 is exact, x(t_k) = Σ_{j<k} j·(t_{j+1} − t_j).
    // With 2 substeps, t_6 + h + h rounds past t_7 = 0.35000000000000003: the last stage must
    // still read u_6.
    let times: Vec<f64> = (0..11).map(|k| k as f64 * 0.05).collect();
    let values: Vec<f64> = (0..11).map(|k| k as f64).collect();
    let model =
        crate::models::LinearModel::new(1, 1, 1, vec![0.0], vec![1.0], vec![1.0], vec![0.0])
            .unwrap();
    let mut input = Input::sampled(times.clone(), values, 1, crate::Hold::Zero).unwrap();
    let grid = Grid::from_times(times.clone()).unwrap();
    let traj = simulate(
        &model,
        &mut input,
        &[0.0],
        1,
        &grid,
        &Method::Rk4 { substeps: 2 },
        true,
    )
    .unwrap();
    let mut exact = 0.0;
    for k in 0..times.len() {
        assert!(
            (traj.x[k] - exact).abs() < 1e-12,
            "t = {}: {} vs {exact}",
            times[k],
            traj.x[k]
        );
        if k + 1 < times.len() {
            exact += k as f64 * (times[k + 1] - times[k]);
        }
    }
}

/// ẋ = −x + u, y = x under a zero-order hold u_k = sin(3k) + k/7 sampled at t_k = k·ts, and the
/// exact solution on the grid (each hold interval is solved in closed form).
fn zoh_decay_case(ts: f64, t_final: f64) -> (Input<'static>, Vec<f64>, Vec<f64>) {
    let k_max = (t_final / ts).ceil() as usize + 1;
    let times: Vec<f64> = (0..=k_max).map(|k| k as f64 * ts).collect();
    let values: Vec<f64> = (0..=k_max)
        .map(|k| (3.0 * k as f64).sin() + k as f64 / 7.0)
        .collect();
    let input = Input::sampled(times.clone(), values.clone(), 1, crate::Hold::Zero).unwrap();
    (input, times, values)
}

/// x(t) from x(0) = 0 for the case above: piecewise e^{−(t − t_k)} relaxations to u_k.
fn zoh_decay_exact(times: &[f64], values: &[f64], t: f64) -> f64 {
    let mut x = 0.0;
    let mut k = 0;
    while k + 1 < times.len() && times[k + 1] <= t {
        x = values[k] + (x - values[k]) * (-(times[k + 1] - times[k])).exp();
        k += 1;
    }
    values[k] + (x - values[k]) * (-(t - times[k])).exp()
}

#[test]
fn rk4_substeps_read_the_held_sample_for_every_substep_count_and_dt() {
    // ẋ = u (RK4 exact for a held u): every substep count 1..=10 and steps that are not dyadic;
    // the signal is sampled at the grid points k·dt, as Grid::uniform computes them
    let model = LinearModel::new(1, 1, 1, vec![0.0], vec![1.0], vec![1.0], vec![0.0]).unwrap();
    for dt in [0.02, 0.03, 0.07, 0.1, 1.0 / 3.0, 0.011] {
        let grid = Grid::uniform(2.0, dt).unwrap();
        let times = grid.times().to_vec();
        let values: Vec<f64> = (0..times.len()).map(|k| (k % 5) as f64 - 2.0).collect();
        for substeps in 1..=10 {
            let mut input =
                Input::sampled(times.clone(), values.clone(), 1, crate::Hold::Zero).unwrap();
            let traj = simulate(
                &model,
                &mut input,
                &[0.0],
                1,
                &grid,
                &Method::Rk4 { substeps },
                true,
            )
            .unwrap();
            let mut exact = 0.0;
            for k in 0..times.len() {
                assert!(
                    (traj.x[k] - exact).abs() < 1e-12,
                    "dt = {dt}, substeps = {substeps}, t = {}: {} vs {exact}",
                    times[k],
                    traj.x[k]
                );
                if k + 1 < times.len() {
                    exact += values[k] * (times[k + 1] - times[k]);
                }
            }
        }
    }
}

#[test]
fn rk4_zero_order_hold_matches_the_piecewise_closed_form() {
    // ẋ = −x + u with u held over each grid interval: RK4's error is the smooth O(h⁴) one
    let model = decay();
    for dt in [0.02, 0.03, 0.07] {
        let grid = Grid::uniform(1.0, dt).unwrap();
        let times = grid.times().to_vec();
        let values: Vec<f64> = (0..times.len()).map(|k| (3.0 * k as f64).sin()).collect();
        for substeps in 1..=10 {
            let mut input =
                Input::sampled(times.clone(), values.clone(), 1, crate::Hold::Zero).unwrap();
            let traj = simulate(
                &model,
                &mut input,
                &[0.0],
                1,
                &grid,
                &Method::Rk4 { substeps },
                false,
            )
            .unwrap();
            let h = dt / substeps as f64;
            for (k, &t) in times.iter().enumerate() {
                let exact = zoh_decay_exact(&times, &values, t);
                assert!(
                    (traj.y[k] - exact).abs() < 0.05 * h.powi(4) + 1e-14,
                    "dt = {dt}, substeps = {substeps}, t = {t}: {} vs {exact}",
                    traj.y[k]
                );
            }
        }
    }
}

#[test]
fn dopri5_steps_to_the_samples_of_a_zero_order_hold() {
    // without breakpoints the steps straddle the jumps of u and the error is ~1e-6 at rtol 1e-8
    let model = decay();
    for ts in [0.02, 0.03, 0.07, 0.25] {
        let (mut input, times, values) = zoh_decay_case(ts, 1.0);
        for dt in [0.01, 0.02, 0.1 / 3.0] {
            let grid = Grid::uniform(1.0, dt).unwrap();
            let traj = simulate(
                &model,
                &mut input,
                &[0.0],
                1,
                &grid,
                &Method::dopri5(1e-8, 1e-10),
                false,
            )
            .unwrap();
            let worst = grid
                .times()
                .iter()
                .enumerate()
                .map(|(k, &t)| (traj.y[k] - zoh_decay_exact(&times, &values, t)).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-8, "ts = {ts}, dt = {dt}: error {worst:e}");
        }
    }
}

#[test]
fn dopri5_is_exact_for_a_held_input() {
    // ẋ = u with a held u: exact up to rounding once no step crosses a sample time
    let model = LinearModel::new(1, 1, 1, vec![0.0], vec![1.0], vec![1.0], vec![0.0]).unwrap();
    let times: Vec<f64> = (0..60).map(|k| k as f64 * 0.02).collect();
    let values: Vec<f64> = (0..60).map(|k| ((k * 7) % 5) as f64 - 2.0).collect();
    let mut input = Input::sampled(times.clone(), values.clone(), 1, crate::Hold::Zero).unwrap();
    let grid = Grid::uniform(1.0, 0.02).unwrap();
    let traj = simulate(
        &model,
        &mut input,
        &[0.0],
        1,
        &grid,
        &Method::dopri5(1e-8, 1e-10),
        false,
    )
    .unwrap();
    let mut exact = 0.0;
    for (k, &t) in grid.times().iter().enumerate() {
        assert!(
            (traj.y[k] - exact).abs() < 1e-12,
            "t = {t}: {} vs {exact}",
            traj.y[k]
        );
        if k + 1 < grid.len() {
            exact += values[k] * (grid.times()[k + 1] - t);
        }
    }
}

/// ẋ = −x with an output that is always NaN: only an observer that reads y sees it.
struct NanOutput;

impl Dynamics for NanOutput {
    fn n_states(&self) -> usize {
        1
    }
    fn n_inputs(&self) -> usize {
        0
    }
    fn n_outputs(&self) -> usize {
        1
    }
    fn rhs(&self, _: f64, x: &[f64], _: &[f64], lanes: usize, dx: &mut [f64], _: &mut Workspace) {
        for l in 0..lanes {
            dx[l] = -x[l];
        }
    }
    fn output(&self, _: f64, _: &[f64], _: &[f64], lanes: usize, y: &mut [f64], _: &mut Workspace) {
        y[..lanes].fill(f64::NAN);
    }
}

/// Keeps the last states and never reads the outputs.
#[derive(Default)]
struct LastStates {
    x: Vec<f64>,
}

impl Observer for LastStates {
    fn observe(&mut self, _: usize, _: f64, x: &[f64], y: &[f64]) -> Result<()> {
        assert!(
            y.is_empty(),
            "outputs were evaluated for an observer that ignores them"
        );
        self.x = x.to_vec();
        Ok(())
    }
    fn wants_states(&self) -> bool {
        true
    }
    fn wants_outputs(&self) -> bool {
        false
    }
}

#[test]
fn outputs_are_not_evaluated_for_an_observer_that_ignores_them() {
    let grid = Grid::uniform(1.0, 0.1).unwrap();
    let x0 = [1.0, 2.0];
    for method in [Method::rk4(), Method::dopri5(1e-10, 1e-12)] {
        let mut last = LastStates::default();
        integrate(
            &NanOutput,
            &mut Input::None,
            &x0,
            2,
            &grid,
            &method,
            &mut last,
        )
        .unwrap();
        for (l, &x) in x0.iter().enumerate() {
            assert!((last.x[l] - x * (-1.0f64).exp()).abs() < 1e-5, "{method:?}");
        }
        // an observer that reads y gets the NaN output as an error
        let err = integrate(
            &NanOutput,
            &mut Input::None,
            &x0,
            2,
            &grid,
            &method,
            &mut Recorder::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("output 0"), "{err}");
    }
}
