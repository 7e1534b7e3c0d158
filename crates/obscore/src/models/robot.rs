//! The optic-flow robot of Chapter 7 in the world frame: a unicycle among walls (line segments)
//! whose sensors measure the translational optic flow Ω_i = u1 sin ε_i / d_i (7.4), d_i the
//! ray-cast distance from the robot along θ + ε_i.
//!
//! States (x, y, θ), inputs (u1, u2) = (speed, turn rate): ẋ = u1 cos θ, ẏ = u1 sin θ, θ̇ = u2.
//! With a rotating sensor the sensor angle ε is a fourth state with ε̇ = u3, and sensor i looks
//! along θ + ε + ε_i (ε_i its offset). A ray that hits no wall gives d = ∞ and Ω = 0.

use crate::dynamics::{Dynamics, Workspace};
use crate::error::{check_finite, Error, Result};

/// Rays closer to parallel with a wall than this (|r × e| / |e|) do not hit it.
const PARALLEL: f64 = 1e-12;

/// Walls as line segments (x0, y0, x1, y1), checked finite and of positive length.
#[derive(Debug, Clone, PartialEq)]
pub struct Walls {
    segs: Vec<[f64; 4]>,
    /// per wall: the direction (x1 − x0, y1 − y0) and the parallel threshold PARALLEL·|e|
    dirs: Vec<[f64; 3]>,
}

impl Walls {
    /// `flat` holds 4 numbers per wall: (x0, y0, x1, y1).
    pub fn new(flat: &[f64]) -> Result<Walls> {
        if flat.len() % 4 != 0 {
            return Err(Error::shape(
                "walls",
                "(W, 4)",
                format!("{} numbers", flat.len()),
            ));
        }
        check_finite("walls", flat)?;
        let segs: Vec<[f64; 4]> = flat
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        for (k, s) in segs.iter().enumerate() {
            if (s[2] - s[0]).hypot(s[3] - s[1]) == 0.0 {
                return Err(Error::value(
                    "walls",
                    format!(
                        "wall {k} has zero length (both ends at ({}, {}))",
                        s[0], s[1]
                    ),
                ));
            }
        }
        let dirs = segs
            .iter()
            .map(|s| {
                let (ex, ey) = (s[2] - s[0], s[3] - s[1]);
                [ex, ey, PARALLEL * ex.hypot(ey)]
            })
            .collect();
        Ok(Walls { segs, dirs })
    }

    /// The number of walls.
    pub fn len(&self) -> usize {
        self.segs.len()
    }

    /// Whether there are no walls.
    pub fn is_empty(&self) -> bool {
        self.segs.is_empty()
    }

    /// The distance along the unit ray from (px, py) in direction (cx, cy) to the nearest wall
    /// it hits, and that wall's index; (∞, None) when it hits none.
    #[inline]
    pub fn cast(&self, px: f64, py: f64, cx: f64, cy: f64) -> (f64, Option<usize>) {
        let mut best = f64::INFINITY;
        let mut which = None;
        for (k, (s, e)) in self.segs.iter().zip(&self.dirs).enumerate() {
            let (ex, ey) = (e[0], e[1]);
            let den = cx * ey - cy * ex; // r × e
            if den.abs() <= e[2] {
                continue;
            }
            let (ax, ay) = (s[0] - px, s[1] - py);
            let t = (ax * ey - ay * ex) / den; // along the ray
            let u = (ax * cy - ay * cx) / den; // along the wall
            if t > 0.0 && (0.0..=1.0).contains(&u) && t < best {
                best = t;
                which = Some(k);
            }
        }
        (best, which)
    }
}

/// Ray-cast distances of a batch of poses: `poses` is L × 3 lane-major (x, y, θ), `angles` the
/// sensor angles from the heading; returns (L × S distances, L × S wall indices, −1 for none).
pub fn distances(walls: &Walls, poses: &[f64], angles: &[f64]) -> Result<(Vec<f64>, Vec<i64>)> {
    if poses.len() % 3 != 0 {
        return Err(Error::shape(
            "pose",
            "(L, 3)",
            format!("{} numbers", poses.len()),
        ));
    }
    check_finite("pose", poses)?;
    check_finite("angles", angles)?;
    let s = angles.len();
    let lanes = poses.len() / 3;
    let mut d = vec![0.0; lanes * s];
    let mut w = vec![-1i64; lanes * s];
    for l in 0..lanes {
        let (x, y, th) = (poses[3 * l], poses[3 * l + 1], poses[3 * l + 2]);
        for (i, &e) in angles.iter().enumerate() {
            let (sn, cs) = (th + e).sin_cos();
            let (di, wi) = walls.cast(x, y, cs, sn);
            d[l * s + i] = di;
            w[l * s + i] = wi.map_or(-1, |k| k as i64);
        }
    }
    Ok((d, w))
}

/// The world-frame optic-flow robot (module documentation) as a native model.
#[derive(Debug, Clone)]
pub struct OpticFlowRobot {
    walls: Walls,
    angles: Vec<f64>,
    sin_angles: Vec<f64>,
    cos_angles: Vec<f64>,
    rotating: bool,
}

impl OpticFlowRobot {
    /// Fixed sensors at `angles` (each with sin ε ≠ 0, else Ω ≡ 0), or with `rotating` the
    /// offsets of sensors carried by the rotating mount (any values).
    pub fn new(walls: Walls, angles: Vec<f64>, rotating: bool) -> Result<Self> {
        if angles.is_empty() {
            return Err(Error::value(
                "sensor_angles",
                "the robot needs at least one sensor",
            ));
        }
        check_finite("sensor_angles", &angles)?;
        if !rotating {
            if let Some((i, &e)) = angles
                .iter()
                .enumerate()
                .find(|(_, &e)| e.sin().abs() < 1e-9)
            {
                return Err(Error::value(
                    "sensor_angles",
                    format!(
                        "sensor {i} at ε = {e} looks along the heading (sin ε = 0): its optic \
                         flow Ω = u1 sin ε / d is identically zero"
                    ),
                ));
            }
        }
        let sin_angles = angles.iter().map(|e| e.sin()).collect();
        let cos_angles = angles.iter().map(|e| e.cos()).collect();
        Ok(OpticFlowRobot {
            walls,
            angles,
            sin_angles,
            cos_angles,
            rotating,
        })
    }
}

impl Dynamics for OpticFlowRobot {
    fn n_states(&self) -> usize {
        3 + usize::from(self.rotating)
    }
    fn n_inputs(&self) -> usize {
        2 + usize::from(self.rotating)
    }
    fn n_outputs(&self) -> usize {
        self.angles.len()
    }
    fn rhs(&self, _t: f64, x: &[f64], u: &[f64], lanes: usize, dx: &mut [f64], _: &mut Workspace) {
        let (th, u1, u2) = (&x[2 * lanes..3 * lanes], &u[..lanes], &u[lanes..2 * lanes]);
        let (dxy, rest) = dx.split_at_mut(2 * lanes);
        let (dxs, dys) = dxy.split_at_mut(lanes);
        // ẋ = u1 cos θ, ẏ = u1 sin θ: the vectorised sin/cos first, into the outputs
        crate::fastmath::sin_cos_slice(&mut dys[..lanes], &mut dxs[..lanes], th);
        for ((dx, dy), &v) in dxs.iter_mut().zip(dys.iter_mut()).zip(u1) {
            *dx *= v;
            *dy *= v;
        }
        rest[..lanes].copy_from_slice(u2);
        if self.rotating {
            rest[lanes..2 * lanes].copy_from_slice(&u[2 * lanes..3 * lanes]);
        }
    }
    fn output(&self, _: f64, x: &[f64], u: &[f64], lanes: usize, y: &mut [f64], _: &mut Workspace) {
        for l in 0..lanes {
            let (px, py, th) = (x[l], x[lanes + l], x[2 * lanes + l]);
            let base = if self.rotating { x[3 * lanes + l] } else { 0.0 };
            // one sin_cos per lane: the ray directions θ + base + ε_i by the addition formulas
            let (sb, cb) = (th + base).sin_cos();
            let (se0, ce0) = if self.rotating {
                base.sin_cos()
            } else {
                (0.0, 1.0)
            };
            let u1 = u[l];
            for (i, (&se, &ce)) in self.sin_angles.iter().zip(&self.cos_angles).enumerate() {
                let (sn, cs) = (sb * ce + cb * se, cb * ce - sb * se);
                let (d, _) = self.walls.cast(px, py, cs, sn);
                // sin of the sensor angle from the heading: base + ε_i when rotating
                let s_eps = if self.rotating {
                    se0 * ce + ce0 * se
                } else {
                    se
                };
                y[i * lanes + l] = if d.is_finite() { u1 * s_eps / d } else { 0.0 };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> Walls {
        Walls::new(&[
            0.0, 0.0, 4.0, 0.0, 4.0, 0.0, 4.0, 4.0, 4.0, 4.0, 0.0, 4.0, 0.0, 4.0, 0.0, 0.0,
        ])
        .unwrap()
    }

    #[test]
    fn casts_against_hand_geometry() {
        let w = room();
        // from (1, 1) straight up: the top wall (index 2) at distance 3
        let (d, k) = w.cast(1.0, 1.0, 0.0, 1.0);
        assert!((d - 3.0).abs() < 1e-14 && k == Some(2));
        // at 45° towards (4, 4): the corner, sqrt(2)*3
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let (d, _) = w.cast(1.0, 1.0, s, s);
        assert!((d - 3.0 * 2f64.sqrt()).abs() < 1e-12);
        // outside the room looking away: nothing
        let (d, k) = w.cast(5.0, 1.0, 1.0, 0.0);
        assert!(d.is_infinite() && k.is_none());
    }

    #[test]
    fn bad_walls_and_sensors_are_errors() {
        assert!(Walls::new(&[0.0, 0.0, 0.0, 0.0]).is_err());
        assert!(Walls::new(&[0.0, 0.0, 1.0]).is_err());
        assert!(Walls::new(&[0.0, f64::NAN, 1.0, 1.0]).is_err());
        assert!(OpticFlowRobot::new(room(), vec![0.0], false).is_err());
        assert!(OpticFlowRobot::new(room(), vec![std::f64::consts::PI], false).is_err());
        assert!(OpticFlowRobot::new(room(), vec![], false).is_err());
        assert!(OpticFlowRobot::new(room(), vec![0.0], true).is_ok());
    }

    #[test]
    fn output_is_u1_sin_eps_over_d() {
        let m = OpticFlowRobot::new(room(), vec![std::f64::consts::FRAC_PI_2], false).unwrap();
        let x = [1.0, 1.0, 0.0];
        let u = [0.5, 0.0];
        let mut y = [0.0];
        m.output(0.0, &x, &u, 1, &mut y, &mut Workspace::default());
        assert!((y[0] - 0.5 / 3.0).abs() < 1e-14);
    }
}
