//! The optic-flow robot (`obscore::models::robot`) used from outside the crate: a tunnel,
//! ray-cast distances against hand geometry, and a simulation whose outputs are the optic flow
//! u1 sin ε / d of (7.4).

use obscore::models::robot::{distances, OpticFlowRobot, Walls};
use obscore::{simulate, Grid, Input, Method};
use std::f64::consts::FRAC_PI_2;

fn tunnel() -> Walls {
    Walls::new(&[-1e6, 0.0, 1e6, 0.0, -1e6, 2.0, 1e6, 2.0]).unwrap()
}

#[test]
fn distances_in_a_tunnel() {
    let poses = [0.0, 0.5, 0.0, 3.0, 1.5, 0.3];
    let (d, k) = distances(&tunnel(), &poses, &[FRAC_PI_2, -FRAC_PI_2]).unwrap();
    assert!((d[0] - 1.5).abs() < 1e-12 && (d[1] - 0.5).abs() < 1e-12);
    assert_eq!(&k[..2], &[1, 0]);
    // heading 0.3: the left ray meets y = 2 after 0.5 / sin(0.3 + π/2) = 0.5 / cos(0.3)
    assert!((d[2] - 0.5 / 0.3f64.cos()).abs() < 1e-12);
    assert!(distances(&tunnel(), &[0.0, 0.5], &[1.0]).is_err());
}

#[test]
fn simulated_optic_flow_along_the_tunnel() {
    let model = OpticFlowRobot::new(tunnel(), vec![FRAC_PI_2, -FRAC_PI_2], false).unwrap();
    let grid = Grid::uniform(2.0, 0.5).unwrap();
    let mut u = Input::Constant(vec![0.2, 0.0]);
    let m = Method::Rk4 { substeps: 2 };
    let traj = simulate(&model, &mut u, &[0.0, 0.5, 0.0], 1, &grid, &m, true).unwrap();
    let last = traj.t.len() - 1;
    assert!((traj.x[3 * last] - 0.4).abs() < 1e-12); // x = u1 t
    for k in 0..traj.t.len() {
        assert!((traj.y[2 * k] - 0.2 / 1.5).abs() < 1e-12);
        assert!((traj.y[2 * k + 1] + 0.2 / 0.5).abs() < 1e-12);
    }
    assert!(OpticFlowRobot::new(tunnel(), vec![0.0], false).is_err());
}
