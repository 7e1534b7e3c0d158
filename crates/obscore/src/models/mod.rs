//! Native models: dynamics written in Rust, for systems where an expression per state would be
//! wasteful. They implement [`crate::Dynamics`] like compiled tapes do.

mod consensus;
mod goodwin;
mod linear;
pub mod robot;
mod sensed;
mod sis;
mod tanh_network;

pub use consensus::ConsensusAgents;
pub use goodwin::GoodwinNetwork;
pub use linear::LinearModel;
pub use robot::{OpticFlowRobot, Walls};
pub use sis::SisNetwork;
pub use tanh_network::TanhNetwork;

use crate::error::{check_finite, Error, Result};

/// Checks the dense matrices of ẋ = A·φ(x) + B u, y = C x: A is n × n with n ≥ 1, B n × m and
/// C p × n, all finite.
pub(crate) fn check_abc(
    (n, m, p): (usize, usize, usize),
    a: &[f64],
    b: &[f64],
    c: &[f64],
) -> Result<()> {
    if n == 0 {
        return Err(Error::value("A", "the model needs at least one state"));
    }
    check_matrix("A", a, n, n)?;
    check_matrix("B", b, n, m)?;
    check_matrix("C", c, p, n)
}

/// Checks a row-major matrix argument: `rows × cols` entries, all finite.
pub(crate) fn check_matrix(what: &str, m: &[f64], rows: usize, cols: usize) -> Result<()> {
    if m.len() != rows * cols {
        return Err(Error::shape(
            what,
            format!("({rows}, {cols})"),
            format!("{} entries", m.len()),
        ));
    }
    check_finite(what, m)
}
