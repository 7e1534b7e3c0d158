//! Bindings of `obscore::gramian`: the empirical Gramians (2.30), (2.31), the output Gram
//! integral of the local Gramian (2.21) and the input fields. One helper runs each of them with
//! the GIL released and returns the arrays with the grid the quadrature used.

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{array2, array3, array4, slice1, slice2};
use crate::errors::IntoPy;
use crate::input::finish;
use crate::models::PyDynamics;
use crate::ode::PyRunSpec;
use obscore::gramian::{self, Batch, Gramian, GramianOptions, OutputGramOptions};
use obscore::{Dynamics, Grid, Input, Method};

/// Runs `compute` on the model and the run specification with the GIL released, and returns
/// `{"total" (s, s), "split" (c, s, s), "running" (N, c, s, s), "t" (N,)}` (split and running
/// when asked; c channels with the split, else 1).
fn run<'py, F>(
    py: Python<'py>,
    model: &PyDynamics,
    spec: &PyRunSpec,
    compute: F,
) -> PyResult<Bound<'py, PyDict>>
where
    F: FnOnce(&dyn Dynamics, &mut Input<'_>, &Grid, &Method) -> obscore::Result<Gramian> + Send,
{
    let (mut input, slot) = spec.input_for(py, model)?;
    let dynamics = model.inner.clone();
    let (grid, method) = (&spec.grid, &spec.method);
    let r = py.detach(|| compute(dynamics.as_ref(), &mut input, grid, method));
    let g = finish(r, &slot)?;
    let (s, nt) = (g.size, grid.len());
    let out = PyDict::new(py);
    out.set_item("total", array2(py, g.total, s, s)?)?;
    if let Some(split) = g.split {
        out.set_item("split", array3(py, split, g.channels, s, s)?)?;
    }
    if let Some(run) = g.running {
        out.set_item("running", array4(py, run, nt, g.channels, s, s)?)?;
    }
    out.set_item("t", PyArray1::from_slice(py, grid.times()))?;
    Ok(out)
}

/// observability_gramian(model, x0 (n,), directions or None, eps list, split, running, spec)
#[pyfunction]
#[pyo3(signature = (model, x0, directions, eps, split, running, spec))]
#[allow(clippy::too_many_arguments)]
pub fn observability_gramian<'py>(
    py: Python<'py>,
    model: &PyDynamics,
    x0: PyReadonlyArray1<'py, f64>,
    directions: Option<Vec<usize>>,
    eps: Vec<f64>,
    split: bool,
    running: bool,
    spec: &PyRunSpec,
) -> PyResult<Bound<'py, PyDict>> {
    let (x0, opts) = (slice1(&x0), GramianOptions::new(eps, split, running));
    run(py, model, spec, |m, input, grid, method| {
        gramian::observability(m, input, &x0, directions.as_deref(), grid, method, &opts)
    })
}

/// controllability_gramian(model, x0 (n,), eps list, split, running, spec)
#[pyfunction]
#[pyo3(signature = (model, x0, eps, split, running, spec))]
pub fn controllability_gramian<'py>(
    py: Python<'py>,
    model: &PyDynamics,
    x0: PyReadonlyArray1<'py, f64>,
    eps: Vec<f64>,
    split: bool,
    running: bool,
    spec: &PyRunSpec,
) -> PyResult<Bound<'py, PyDict>> {
    let (x0, opts) = (slice1(&x0), GramianOptions::new(eps, split, running));
    run(py, model, spec, |m, input, grid, method| {
        gramian::controllability(m, input, &x0, grid, method, &opts)
    })
}

/// output_gram(model, x0 (n,), cols, split, running, spec): ∫ YᵀY dt for the outputs read as
/// a matrix Y of `cols` columns.
#[pyfunction]
#[pyo3(signature = (model, x0, cols, split, running, spec))]
pub fn output_gram<'py>(
    py: Python<'py>,
    model: &PyDynamics,
    x0: PyReadonlyArray1<'py, f64>,
    cols: usize,
    split: bool,
    running: bool,
    spec: &PyRunSpec,
) -> PyResult<Bound<'py, PyDict>> {
    let (x0, opts) = (slice1(&x0), OutputGramOptions { split, running });
    run(py, model, spec, |m, input, grid, method| {
        gramian::output_gram(m, input, &x0, cols, grid, method, &opts)
    })
}

/// input_fields(model, t, x0 (n,), u0 (m,)) -> (n, m): g_i(x0) by central differences in u.
#[pyfunction]
pub fn input_fields<'py>(
    py: Python<'py>,
    model: &PyDynamics,
    t: f64,
    x0: PyReadonlyArray1<'py, f64>,
    u0: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let g = gramian::input_fields(model.inner.as_ref(), t, &slice1(&x0), &slice1(&u0)).py()?;
    array2(py, g, model.inner.n_states(), model.inner.n_inputs())
}

/// Runs a batch computation like [`run`] and returns `{"total" (B, s, s), "split"
/// (B·c, s, s), "running" (B·N, c, s, s), "t" (N,)}` (the Python layer restores the batch axis
/// of split and running).
fn run_batch<'py, F>(
    py: Python<'py>,
    model: &PyDynamics,
    spec: &PyRunSpec,
    compute: F,
) -> PyResult<Bound<'py, PyDict>>
where
    F: FnOnce(&dyn Dynamics, &mut Input<'_>, &Grid, &Method) -> obscore::Result<Vec<Gramian>>
        + Send,
{
    let (mut input, slot) = spec.input_for(py, model)?;
    let dynamics = model.inner.clone();
    let (grid, method) = (&spec.grid, &spec.method);
    let r = py.detach(|| compute(dynamics.as_ref(), &mut input, grid, method));
    let gs = finish(r, &slot)?;
    let (b, nt) = (gs.len(), grid.len());
    let (s, c) = gs.first().map_or((0, 1), |g| (g.size, g.channels));
    let out = PyDict::new(py);
    let mut total = Vec::with_capacity(b * s * s);
    let (mut split, mut running) = (Vec::new(), Vec::new());
    let (mut has_split, mut has_running) = (false, false);
    for g in gs {
        total.extend_from_slice(&g.total);
        if let Some(v) = g.split {
            has_split = true;
            split.extend_from_slice(&v);
        }
        if let Some(v) = g.running {
            has_running = true;
            running.extend_from_slice(&v);
        }
    }
    out.set_item("total", array3(py, total, b, s, s)?)?;
    if has_split {
        out.set_item("split", array3(py, split, b * c, s, s)?)?;
    }
    if has_running {
        out.set_item("running", array4(py, running, b * nt, c, s, s)?)?;
    }
    out.set_item("t", PyArray1::from_slice(py, grid.times()))?;
    Ok(out)
}

/// The flat initial states (B, n) and per-member parameters (B, q) of a batch.
fn batch_arrays(
    x0: &PyReadonlyArray2<'_, f64>,
    params: &Option<PyReadonlyArray2<'_, f64>>,
) -> (Vec<f64>, usize, Option<Vec<f64>>) {
    (
        slice2(x0),
        x0.as_array().nrows(),
        params.as_ref().map(|p| slice2(p)),
    )
}

/// observability_gramian_batch(model, x0 (B, n), directions or None, eps list, split, running,
/// spec, params (B, q) or None): one Gramian per member, all lanes integrated together.
#[pyfunction]
#[pyo3(signature = (model, x0, directions, eps, split, running, spec, params=None))]
#[allow(clippy::too_many_arguments)]
pub fn observability_gramian_batch<'py>(
    py: Python<'py>,
    model: &PyDynamics,
    x0: PyReadonlyArray2<'py, f64>,
    directions: Option<Vec<usize>>,
    eps: Vec<f64>,
    split: bool,
    running: bool,
    spec: &PyRunSpec,
    params: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (x0, members, params) = batch_arrays(&x0, &params);
    let opts = GramianOptions::new(eps, split, running);
    run_batch(py, model, spec, |m, input, grid, method| {
        let batch = Batch::new(m, &x0, members, params.as_deref())?;
        gramian::observability_batch(m, input, &batch, directions.as_deref(), grid, method, &opts)
    })
}

/// controllability_gramian_batch(model, x0 (B, n), eps list, split, running, spec,
/// params (B, q) or None)
#[pyfunction]
#[pyo3(signature = (model, x0, eps, split, running, spec, params=None))]
#[allow(clippy::too_many_arguments)]
pub fn controllability_gramian_batch<'py>(
    py: Python<'py>,
    model: &PyDynamics,
    x0: PyReadonlyArray2<'py, f64>,
    eps: Vec<f64>,
    split: bool,
    running: bool,
    spec: &PyRunSpec,
    params: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (x0, members, params) = batch_arrays(&x0, &params);
    let opts = GramianOptions::new(eps, split, running);
    run_batch(py, model, spec, |m, input, grid, method| {
        let batch = Batch::new(m, &x0, members, params.as_deref())?;
        gramian::controllability_batch(m, input, &batch, grid, method, &opts)
    })
}

/// output_gram_batch(model, x0 (B, n), cols, split, running, spec, params (B, q) or None)
#[pyfunction]
#[pyo3(signature = (model, x0, cols, split, running, spec, params=None))]
#[allow(clippy::too_many_arguments)]
pub fn output_gram_batch<'py>(
    py: Python<'py>,
    model: &PyDynamics,
    x0: PyReadonlyArray2<'py, f64>,
    cols: usize,
    split: bool,
    running: bool,
    spec: &PyRunSpec,
    params: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (x0, members, params) = batch_arrays(&x0, &params);
    let opts = OutputGramOptions { split, running };
    run_batch(py, model, spec, |m, input, grid, method| {
        let batch = Batch::new(m, &x0, members, params.as_deref())?;
        gramian::output_gram_batch(m, input, &batch, cols, grid, method, &opts)
    })
}
