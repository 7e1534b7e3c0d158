//! Bindings of `obscore::placement` (sensor placement, Section 6.2). Conversion only: numpy in,
//! plain Python objects out, the GIL released around every solve. A failed solver step raises
//! `obsrs.errors.SolverError` (through `crate::errors`).

use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray3, PyReadonlyArray1, PyReadonlyArray3};
use obscore::placement::{
    BnbOptions, BnbState, BranchAndBound, HistoryEntry, OpenNode, Placement, Problem, Status,
    GAP_TOL, RIDGE, SINGULAR_TOL,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::errors::IntoPy;

fn placement_dict<'py>(py: Python<'py>, p: &Placement) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("sensors", p.sensors.clone())?;
    d.set_item("cost", p.cost)?;
    d.set_item("lower_bound", p.lower_bound)?;
    d.set_item("status", p.status.as_str())?;
    d.set_item("nodes", p.nodes)?;
    let hist: Vec<(u64, f64, f64, f64)> = p
        .history
        .iter()
        .map(|h| (h.iteration, h.lower, h.upper, h.time))
        .collect();
    d.set_item("history", hist)?;
    Ok(d)
}

/// A validated, Jacobi-scaled placement problem (`obscore::placement::Problem`). It pickles as
/// its constructor arguments.
#[pyclass(name = "PlacementProblem", module = "obsrs._obscore", frozen)]
pub struct PyProblem {
    inner: Problem,
    /// (gramians, r, weights, singular_tol, ridge), the arrays copied
    args: Py<PyTuple>,
}

#[pymethods]
impl PyProblem {
    #[new]
    #[pyo3(signature = (gramians, r, weights=None, singular_tol=SINGULAR_TOL, ridge=RIDGE))]
    fn new(
        py: Python<'_>,
        gramians: PyReadonlyArray3<'_, f64>,
        r: f64,
        weights: Option<PyReadonlyArray1<'_, f64>>,
        singular_tol: f64,
        ridge: f64,
    ) -> PyResult<Self> {
        let view = gramians.as_array();
        let shape = view.shape();
        let (k, s0, s1) = (shape[0], shape[1], shape[2]);
        if s0 != s1 {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "gramians has shape ({k}, {s0}, {s1}), expected (K, s, s)"
            )));
        }
        let g: Vec<f64> = view.iter().copied().collect();
        let w: Option<Vec<f64>> = weights
            .as_ref()
            .map(|w| w.as_array().iter().copied().collect());
        let args = (
            view.to_owned().into_pyarray(py),
            r,
            weights.map(|w| w.as_array().to_owned().into_pyarray(py)),
            singular_tol,
            ridge,
        )
            .into_pyobject(py)?
            .unbind();
        let inner = py
            .detach(|| Problem::new(&g, k, s0, w.as_deref(), r, singular_tol, ridge))
            .py()?;
        Ok(PyProblem { inner, args })
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        Ok((
            slf.get_type().into_any(),
            slf.get().args.bind(slf.py()).clone(),
        ))
    }

    #[getter]
    fn k(&self) -> usize {
        self.inner.k()
    }

    #[getter]
    fn s(&self) -> usize {
        self.inner.s()
    }

    #[getter]
    fn log_scale(&self) -> f64 {
        self.inner.log_scale()
    }

    #[getter]
    fn ranks(&self) -> Vec<usize> {
        self.inner.ranks().to_vec()
    }

    /// The cleaned, Jacobi-scaled Gramians (K, s, s).
    fn scaled_gramians<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let (k, s) = (self.inner.k(), self.inner.s());
        let a = Array3::from_shape_vec((k, s, s), self.inner.scaled_gramians().to_vec())
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    fn cost(&self, sensors: Vec<usize>) -> PyResult<f64> {
        self.inner.cost(&sensors).py()
    }

    /// (cost, gradient, regularised) of (6.11) at a continuous beta.
    fn cost_gradient<'py>(
        &self,
        py: Python<'py>,
        beta: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>, bool)> {
        let b: Vec<f64> = beta.as_array().iter().copied().collect();
        let (c, g, reg) = py.detach(|| self.inner.cost_gradient(&b)).py()?;
        Ok((c, PyArray1::from_vec(py, g), reg))
    }

    /// Certified lower bound on the optimal cost from the linearisation point M(beta).
    fn concavity_bound(&self, py: Python<'_>, beta: PyReadonlyArray1<'_, f64>) -> PyResult<f64> {
        let b: Vec<f64> = beta.as_array().iter().copied().collect();
        py.detach(|| self.inner.concavity_bound(&b)).py()
    }

    #[pyo3(signature = (swap=true))]
    fn greedy<'py>(&self, py: Python<'py>, swap: bool) -> PyResult<Bound<'py, PyDict>> {
        let p = py.detach(|| self.inner.greedy(swap));
        placement_dict(py, &p)
    }

    fn exhaustive<'py>(&self, py: Python<'py>, max_subsets: u64) -> PyResult<Bound<'py, PyDict>> {
        let p = py.detach(|| self.inner.exhaustive(max_subsets)).py()?;
        placement_dict(py, &p)
    }
}

/// A resumable branch and bound (`obscore::placement::BranchAndBound`). It pickles with its
/// problem, its options and its search state, so that it continues where it was.
#[pyclass(name = "PlacementBnb", module = "obsrs._obscore")]
pub struct PyBnb {
    inner: BranchAndBound,
    problem: Py<PyProblem>,
    /// (gap_tol, time_limit, max_nodes, target, initial, strengthened) as given
    options: Py<PyTuple>,
}

impl PyBnb {
    fn with(inner: BranchAndBound, problem: Bound<'_, PyProblem>, options: Py<PyTuple>) -> Self {
        PyBnb {
            inner,
            problem: problem.unbind(),
            options,
        }
    }
}

/// One open node as a tuple (bound, depth, seq, fixed, excluded, x).
type NodeTuple = (f64, u32, u64, Vec<u32>, Vec<u64>, Vec<f32>);
/// The search state as a tuple (see `obscore::placement::BnbState`).
type StateTuple = (
    Vec<NodeTuple>,
    f64,
    Vec<usize>,
    f64,
    u64,
    u64,
    f64,
    Vec<(u64, f64, f64, f64)>,
    Option<String>,
    u64,
);

/// The options of a search and the tuple (of the constructor's arguments) they pickle as.
/// `strengthened = false` is the plain search of `BnbOptions::plain` (the benchmark baseline).
fn options(
    py: Python<'_>,
    gap_tol: f64,
    time_limit: f64,
    max_nodes: Option<u64>,
    target: Option<f64>,
    initial: Option<Vec<usize>>,
    strengthened: bool,
) -> PyResult<(BnbOptions, Py<PyTuple>)> {
    let args = (
        gap_tol,
        time_limit,
        max_nodes,
        target,
        initial.clone(),
        strengthened,
    );
    let base = if strengthened {
        BnbOptions::default()
    } else {
        BnbOptions::plain()
    };
    let opts = BnbOptions {
        gap_tol,
        time_limit,
        max_nodes: max_nodes.unwrap_or(u64::MAX),
        target,
        initial,
        ..base
    };
    Ok((opts, args.into_pyobject(py)?.unbind()))
}

fn state_tuple(st: BnbState) -> StateTuple {
    (
        st.open
            .into_iter()
            .map(|n| (n.bound, n.depth, n.seq, n.fixed, n.excluded, n.x))
            .collect(),
        st.best,
        st.best_set,
        st.max_closed,
        st.nodes,
        st.seq,
        st.elapsed,
        st.history
            .iter()
            .map(|h| (h.iteration, h.lower, h.upper, h.time))
            .collect(),
        st.status.map(|s| s.as_str().to_string()),
        st.next_log,
    )
}

fn state_from_tuple(t: StateTuple) -> PyResult<BnbState> {
    let (open, best, best_set, max_closed, nodes, seq, elapsed, history, status, next_log) = t;
    let status = match status {
        None => None,
        Some(name) => Some(Status::from_name(&name).ok_or_else(|| {
            pyo3::exceptions::PyValueError::new_err(format!("unknown search status {name:?}"))
        })?),
    };
    Ok(BnbState {
        open: open
            .into_iter()
            .map(|(bound, depth, seq, fixed, excluded, x)| OpenNode {
                bound,
                depth,
                seq,
                fixed,
                excluded,
                x,
            })
            .collect(),
        best,
        best_set,
        max_closed,
        nodes,
        seq,
        elapsed,
        history: history
            .into_iter()
            .map(|(iteration, lower, upper, time)| HistoryEntry {
                iteration,
                lower,
                upper,
                time,
            })
            .collect(),
        status,
        next_log,
    })
}

#[pymethods]
impl PyBnb {
    #[new]
    #[pyo3(signature = (problem, gap_tol=GAP_TOL, time_limit=f64::INFINITY, max_nodes=None,
                        target=None, initial=None, strengthened=true))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        problem: Bound<'_, PyProblem>,
        gap_tol: f64,
        time_limit: f64,
        max_nodes: Option<u64>,
        target: Option<f64>,
        initial: Option<Vec<usize>>,
        strengthened: bool,
    ) -> PyResult<Self> {
        let (opts, args) = options(
            py,
            gap_tol,
            time_limit,
            max_nodes,
            target,
            initial,
            strengthened,
        )?;
        let p = problem.get().inner.clone();
        let inner = py.detach(|| BranchAndBound::new(p, opts)).py()?;
        Ok(PyBnb::with(inner, problem, args))
    }

    /// The search continued from `state` (what `__reduce__` saves).
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    fn _resume(
        py: Python<'_>,
        problem: Bound<'_, PyProblem>,
        gap_tol: f64,
        time_limit: f64,
        max_nodes: Option<u64>,
        target: Option<f64>,
        initial: Option<Vec<usize>>,
        strengthened: bool,
        state: StateTuple,
    ) -> PyResult<Self> {
        let (opts, args) = options(
            py,
            gap_tol,
            time_limit,
            max_nodes,
            target,
            initial,
            strengthened,
        )?;
        let state = state_from_tuple(state)?;
        let inner = BranchAndBound::resume(problem.get().inner.clone(), opts, state).py()?;
        Ok(PyBnb::with(inner, problem, args))
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let this = slf.borrow();
        let mut args: Vec<Bound<'py, PyAny>> = vec![this.problem.bind(py).clone().into_any()];
        args.extend(this.options.bind(py).iter());
        args.push(
            state_tuple(this.inner.state())
                .into_pyobject(py)?
                .into_any(),
        );
        let ctor = (slf.get_type(), "_resume", PyTuple::new(py, args)?).into_pyobject(py)?;
        Ok((py.import("obsrs._obscore")?.getattr("_construct")?, ctor))
    }

    /// Runs for at most `seconds`; returns True when finished.
    fn step(&mut self, py: Python<'_>, seconds: f64) -> bool {
        let inner = &mut self.inner;
        py.detach(|| inner.step(seconds))
    }

    /// (incumbent cost, certified lower bound, nodes, open nodes, seconds).
    fn progress(&self) -> (f64, f64, u64, usize, f64) {
        let (c, l) = self.inner.bounds();
        (
            c,
            l,
            self.inner.nodes(),
            self.inner.open(),
            self.inner.elapsed(),
        )
    }

    fn result<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        placement_dict(py, &self.inner.result())
    }
}

/// `_construct(owner, name, args)`: `owner.name(*args)`, the callable the pickles of the
/// classes made by a named constructor (`Dynamics.linear`, `PlacementBnb._resume`) point to.
#[pyfunction]
pub fn _construct<'py>(
    owner: &Bound<'py, PyAny>,
    name: &str,
    args: &Bound<'py, PyTuple>,
) -> PyResult<Bound<'py, PyAny>> {
    owner.getattr(name)?.call1(args.clone())
}
