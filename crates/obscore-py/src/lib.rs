//! Thin pyo3 layer over obscore: numpy in, numpy out, GIL released, errors mapped. No numerics
//! live here. One file per core module: `ode` (run specification, simulate, time grid),
//! `input`, `gramian`, `tape`, `models` (the `Dynamics` handle), `placement`, `online`;
//! `errors` maps `obscore::Error`, `convert` marshals arrays.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

mod convert;
mod errors;
mod estimation;
mod gramian;
mod input;
mod models;
mod ode;
mod online;
mod placement;
mod tape;

use obscore::input::InputKind;
use obscore::{Hold, Method};

/// `DEFAULTS`: the default of every option the Rust entry points and the Python functions
/// share, from the core's constants (read-only).
fn defaults(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let d = PyDict::new(py);
    d.set_item("method", ode::METHOD)?;
    d.set_item("rtol", obscore::ode::RTOL)?;
    d.set_item("atol", obscore::ode::ATOL)?;
    d.set_item("substeps", obscore::ode::SUBSTEPS)?;
    d.set_item("max_steps", obscore::ode::MAX_STEPS)?;
    d.set_item("eps", obscore::gramian::EPS)?;
    d.set_item("singular_tol", obscore::placement::SINGULAR_TOL)?;
    d.set_item("ridge", obscore::placement::RIDGE)?;
    d.set_item("gap_tol", obscore::placement::GAP_TOL)?;
    d.set_item("ukf_alpha", obscore::estimation::ukf::ALPHA)?;
    d.set_item("ukf_beta", obscore::estimation::ukf::BETA)?;
    d.set_item("ukf_kappa", obscore::estimation::ukf::KAPPA)?;
    d.set_item("ekf_eps", obscore::estimation::FD_EPS)?;
    convert::frozen(d)
}

#[pymodule]
fn _obscore(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<tape::PyTape>()?;
    m.add_class::<models::PyDynamics>()?;
    m.add_class::<ode::PyRunSpec>()?;
    m.add_class::<placement::PyProblem>()?;
    m.add_class::<placement::PyBnb>()?;
    m.add_class::<online::PyPrivacyGraph>()?;
    m.add_function(wrap_pyfunction!(ode::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(ode::time_grid, m)?)?;
    m.add_function(wrap_pyfunction!(gramian::observability_gramian, m)?)?;
    m.add_function(wrap_pyfunction!(gramian::controllability_gramian, m)?)?;
    m.add_function(wrap_pyfunction!(gramian::output_gram, m)?)?;
    m.add_function(wrap_pyfunction!(gramian::input_fields, m)?)?;
    m.add_function(wrap_pyfunction!(gramian::observability_gramian_batch, m)?)?;
    m.add_function(wrap_pyfunction!(gramian::controllability_gramian_batch, m)?)?;
    m.add_function(wrap_pyfunction!(gramian::output_gram_batch, m)?)?;
    m.add_function(wrap_pyfunction!(placement::_construct, m)?)?;
    m.add_function(wrap_pyfunction!(models::ray_distances, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::ukf, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::ekf, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::output_sensitivity, m)?)?;
    m.add_function(wrap_pyfunction!(estimation::step_linearization, m)?)?;
    m.add_function(wrap_pyfunction!(online::project_box_dense, m)?)?;
    m.add("OPCODES", tape::opcodes(py)?)?;
    m.add("METHODS", PyTuple::new(py, Method::NAMES)?)?;
    m.add("INPUT_KINDS", PyTuple::new(py, InputKind::names())?)?;
    m.add(
        "HOLDS",
        PyTuple::new(py, [Hold::Zero.name(), Hold::Linear.name()])?,
    )?;
    m.add("DEFAULTS", defaults(py)?)?;
    m.add("SINGULAR_TOL", obscore::placement::SINGULAR_TOL)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
