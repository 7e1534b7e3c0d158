//! The dynamics handle: a compiled-tape model or a native model (`obscore::models`) behind
//! the `obscore::Dynamics` trait, as the integrators and Gramians take it.

use std::sync::Arc;

use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::convert::{array2, indices, matrix, slice1, slice2};
use crate::errors::IntoPy;
use crate::tape::PyTape;
use obscore::graph::Graph;
use obscore::models::{
    ConsensusAgents, GoodwinNetwork, LinearModel, OpticFlowRobot, SisNetwork, TanhNetwork, Walls,
};
use obscore::{Dynamics, TapeModel};

/// A model usable by the integrators and Gramians (`obscore::Dynamics`), made by one of the
/// static constructors. It pickles as the constructor call that made it.
#[pyclass(frozen, name = "Dynamics", module = "obsrs._obscore")]
pub struct PyDynamics {
    pub inner: Arc<dyn Dynamics>,
    /// the constructor's name and (copied) arguments
    recipe: (&'static str, Py<PyTuple>),
    #[pyo3(get)]
    n_states: usize,
    #[pyo3(get)]
    n_inputs: usize,
    #[pyo3(get)]
    n_outputs: usize,
}

impl PyDynamics {
    fn new(inner: Arc<dyn Dynamics>, name: &'static str, args: Bound<'_, PyTuple>) -> PyDynamics {
        PyDynamics {
            n_states: inner.n_states(),
            n_inputs: inner.n_inputs(),
            n_outputs: inner.n_outputs(),
            inner,
            recipe: (name, args.unbind()),
        }
    }
}

/// The sizes (n, m, p) and the entries of A (square), B (n × m) and C (p × n).
#[allow(clippy::type_complexity)]
fn abc(
    a: &PyReadonlyArray2<'_, f64>,
    b: &PyReadonlyArray2<'_, f64>,
    c: &PyReadonlyArray2<'_, f64>,
) -> PyResult<((usize, usize, usize), Vec<f64>, Vec<f64>, Vec<f64>)> {
    check_square(a)?;
    let (n, m, p) = (
        a.as_array().nrows(),
        b.as_array().ncols(),
        c.as_array().nrows(),
    );
    let (bm, cm) = (matrix("B", b, n, m)?, matrix("C", c, p, n)?);
    Ok(((n, m, p), slice2(a), bm, cm))
}

/// An owned copy of a 2-D argument (kept for pickling; the caller may change its array).
fn copy2<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    a: &PyReadonlyArray2<'py, T>,
) -> Bound<'py, PyArray2<T>> {
    a.as_array().to_owned().into_pyarray(py)
}

/// An owned copy of a 1-D argument.
fn copy1<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    a: &PyReadonlyArray1<'py, T>,
) -> Bound<'py, numpy::PyArray1<T>> {
    a.as_array().to_owned().into_pyarray(py)
}

fn check_square(a: &PyReadonlyArray2<'_, f64>) -> PyResult<()> {
    let s = a.as_array().shape().to_vec();
    if s[0] != s[1] {
        return Err(PyValueError::new_err(format!(
            "A has shape ({}, {}), expected a square matrix",
            s[0], s[1]
        )));
    }
    Ok(())
}

/// The graph of `n` nodes with `edges` (M, 2) int64 and `weights` (M,).
fn graph(
    n: usize,
    edges: &PyReadonlyArray2<'_, i64>,
    weights: &PyReadonlyArray1<'_, f64>,
) -> PyResult<Arc<Graph>> {
    let e = edges.as_array();
    if e.nrows() > 0 && e.ncols() != 2 {
        return Err(PyValueError::new_err(format!(
            "edges has shape {:?}, expected (M, 2)",
            e.shape()
        )));
    }
    let w = slice1(weights);
    if w.len() != e.nrows() {
        return Err(PyValueError::new_err(format!(
            "weights has {} entries for {} edges",
            w.len(),
            e.nrows()
        )));
    }
    let node = |v: i64| {
        usize::try_from(v)
            .map_err(|_| PyValueError::new_err(format!("edges has the negative node {v}")))
    };
    let mut list = Vec::with_capacity(w.len());
    for (row, &wl) in e.rows().into_iter().zip(&w) {
        list.push((node(row[0])?, node(row[1])?, wl));
    }
    Ok(Arc::new(Graph::new(n, &list).py()?))
}

#[pymethods]
impl PyDynamics {
    /// A model from the tapes of f and h and parameter values.
    #[staticmethod]
    fn from_tapes<'py>(
        py: Python<'py>,
        f: Bound<'py, PyTape>,
        h: Bound<'py, PyTape>,
        params: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<PyDynamics> {
        let ft = f.get().inner.clone();
        let ht = h.get().inner.clone();
        let m = TapeModel::new(ft, ht, slice1(&params)).py()?;
        let args = PyTuple::new(
            py,
            [f.into_any(), h.into_any(), copy1(py, &params).into_any()],
        )?;
        Ok(PyDynamics::new(Arc::new(m), "from_tapes", args))
    }

    /// ẋ = A x + B u, y = C x + D u.
    #[staticmethod]
    fn linear<'py>(
        py: Python<'py>,
        a: PyReadonlyArray2<'py, f64>,
        b: PyReadonlyArray2<'py, f64>,
        c: PyReadonlyArray2<'py, f64>,
        d: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<PyDynamics> {
        let ((n, m, p), am, bm, cm) = abc(&a, &b, &c)?;
        let model = LinearModel::new(n, m, p, am, bm, cm, matrix("D", &d, p, m)?).py()?;
        let args = PyTuple::new(py, [&a, &b, &c, &d].map(|x| copy2(py, x)))?;
        Ok(PyDynamics::new(Arc::new(model), "linear", args))
    }

    /// ẋ = A tanh(x) + B u, y = C x.
    #[staticmethod]
    fn tanh_network<'py>(
        py: Python<'py>,
        a: PyReadonlyArray2<'py, f64>,
        b: PyReadonlyArray2<'py, f64>,
        c: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<PyDynamics> {
        let ((n, m, p), am, bm, cm) = abc(&a, &b, &c)?;
        let model = TanhNetwork::new(n, m, p, am, bm, cm).py()?;
        let args = PyTuple::new(py, [&a, &b, &c].map(|x| copy2(py, x)))?;
        Ok(PyDynamics::new(Arc::new(model), "tanh_network", args))
    }

    /// The SIS epidemic network (8.3): graph (n nodes, edges (M, 2) int64, weights (M,)),
    /// beta and delta (1 or n values), outputs (K,) int64 (sensed nodes).
    #[staticmethod]
    fn sis<'py>(
        py: Python<'py>,
        n: usize,
        edges: PyReadonlyArray2<'py, i64>,
        weights: PyReadonlyArray1<'py, f64>,
        beta: PyReadonlyArray1<'py, f64>,
        delta: PyReadonlyArray1<'py, f64>,
        outputs: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<PyDynamics> {
        let g = graph(n, &edges, &weights)?;
        let outs = indices("outputs", &outputs)?;
        let m = SisNetwork::new(g, &slice1(&beta), &slice1(&delta), outs).py()?;
        let args = (
            n,
            copy2(py, &edges),
            copy1(py, &weights),
            copy1(py, &beta),
            copy1(py, &delta),
            copy1(py, &outputs),
        )
            .into_pyobject(py)?;
        Ok(PyDynamics::new(Arc::new(m), "sis", args))
    }

    /// The Goodwin-oscillator network (8.28): graph as for `sis`, cooperativity p, rates b (3,),
    /// outputs (K,) int64 (sensed states, node-major 3·i + c).
    #[staticmethod]
    fn goodwin<'py>(
        py: Python<'py>,
        n: usize,
        edges: PyReadonlyArray2<'py, i64>,
        weights: PyReadonlyArray1<'py, f64>,
        p: f64,
        b: PyReadonlyArray1<'py, f64>,
        outputs: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<PyDynamics> {
        let g = graph(n, &edges, &weights)?;
        let rates = slice1(&b);
        let rates: [f64; 3] = rates.as_slice().try_into().map_err(|_| {
            PyValueError::new_err(format!("b has {} entries, expected 3", rates.len()))
        })?;
        let outs = indices("outputs", &outputs)?;
        let m = GoodwinNetwork::new(g, p, rates, outs).py()?;
        let args = (
            n,
            copy2(py, &edges),
            copy1(py, &weights),
            p,
            copy1(py, &b),
            copy1(py, &outputs),
        )
            .into_pyobject(py)?;
        Ok(PyDynamics::new(Arc::new(m), "goodwin", args))
    }

    /// Agents ẋᵢ = f(xᵢ) + uᵢ with consensus on `synchronized` states (6.2)–(6.5): graph as for
    /// `sis`, the agent's f tape, params (n_params or n·n_params), outputs (sensed states).
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    fn consensus_agents<'py>(
        py: Python<'py>,
        n: usize,
        edges: PyReadonlyArray2<'py, i64>,
        weights: PyReadonlyArray1<'py, f64>,
        agent: Bound<'py, PyTape>,
        params: PyReadonlyArray1<'py, f64>,
        synchronized: PyReadonlyArray1<'py, i64>,
        outputs: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<PyDynamics> {
        let g = graph(n, &edges, &weights)?;
        let m = ConsensusAgents::new(
            g,
            agent.get().inner.clone(),
            slice1(&params),
            indices("synchronized", &synchronized)?,
            indices("outputs", &outputs)?,
        )
        .py()?;
        let args = (
            n,
            copy2(py, &edges),
            copy1(py, &weights),
            agent,
            copy1(py, &params),
            copy1(py, &synchronized),
            copy1(py, &outputs),
        )
            .into_pyobject(py)?;
        Ok(PyDynamics::new(Arc::new(m), "consensus_agents", args))
    }

    /// The world-frame optic-flow robot (Ch. 7): walls (W, 4) as (x0, y0, x1, y1), sensor
    /// angles (S,) (offsets on the rotating mount when `rotating`).
    #[staticmethod]
    fn optic_flow_robot<'py>(
        py: Python<'py>,
        walls: PyReadonlyArray2<'py, f64>,
        angles: PyReadonlyArray1<'py, f64>,
        rotating: bool,
    ) -> PyResult<PyDynamics> {
        let w = Walls::new(&slice2(&walls)).py()?;
        let m = OpticFlowRobot::new(w, slice1(&angles), rotating).py()?;
        let args = (copy2(py, &walls), copy1(py, &angles), rotating).into_pyobject(py)?;
        Ok(PyDynamics::new(Arc::new(m), "optic_flow_robot", args))
    }

    /// The name of the constructor that made this model ("from_tapes", "linear", ...).
    #[getter]
    fn kind(&self) -> &'static str {
        self.recipe.0
    }

    /// f(t, x, u) on a batch: x (L, n), u (L, m) or None for u = 0; returns (L, n). Evaluated
    /// by `obscore::dynamics::rhs_batch` with the GIL released.
    #[pyo3(signature = (t, x, u=None))]
    fn rhs<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        x: PyReadonlyArray2<'py, f64>,
        u: Option<PyReadonlyArray2<'py, f64>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (n, m) = (self.n_states, self.n_inputs);
        let lanes = x.as_array().nrows();
        let xs = matrix("x", &x, lanes, n)?;
        let us = match &u {
            Some(u) => matrix("u", u, lanes, m)?,
            None => Vec::new(),
        };
        let model = self.inner.clone();
        let dx = py
            .detach(|| obscore::dynamics::rhs_batch(model.as_ref(), t, &xs, &us, lanes))
            .py()?;
        array2(py, dx, lanes, n)
    }

    fn __repr__(&self) -> String {
        format!(
            "Dynamics.{}(n_states={}, n_inputs={}, n_outputs={})",
            self.recipe.0, self.n_states, self.n_inputs, self.n_outputs
        )
    }

    /// Pickles as the constructor call that made it (`Dynamics.<kind>(*args)`).
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let (name, args) = &slf.get().recipe;
        let ctor = (slf.get_type(), *name, args.bind(py)).into_pyobject(py)?;
        Ok((py.import("obsrs._obscore")?.getattr("_construct")?, ctor))
    }
}

/// Distances (L, S) and wall indices (L, S) of [`ray_distances`].
type Hits<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>);

/// Ray-cast distances (`obscore::models::robot::distances`): walls (W, 4), poses (L, 3),
/// angles (S,); returns distances (L, S) (∞ for no hit) and wall indices (L, S) (−1 for none).
#[pyfunction]
pub fn ray_distances<'py>(
    py: Python<'py>,
    walls: PyReadonlyArray2<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
    angles: PyReadonlyArray1<'py, f64>,
) -> PyResult<Hits<'py>> {
    let w = Walls::new(&slice2(&walls)).py()?;
    let lanes = poses.as_array().nrows();
    let p = matrix("pose", &poses, lanes, 3)?;
    let a = slice1(&angles);
    let s = a.len();
    let (d, k) = py
        .detach(|| obscore::models::robot::distances(&w, &p, &a))
        .py()?;
    let k = numpy::ndarray::Array2::from_shape_vec((lanes, s), k)
        .map_err(|e| PyValueError::new_err(e.to_string()))?
        .into_pyarray(py);
    Ok((array2(py, d, lanes, s)?, k))
}
