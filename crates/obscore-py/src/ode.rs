//! Bindings of `obscore::ode`: the run specification (grid, method, input), `simulate` and
//! `time_grid`. Arguments arrive normalised by `obsrs` (float64, C order); this layer only
//! marshals them, releases the GIL and maps errors.

use numpy::{PyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::convert::{array3, slice2};
use crate::errors::IntoPy;
use crate::input::{finish, slot, ErrSlot, InputSpec};
use crate::models::PyDynamics;
use obscore::ode::{self, Grid, Method};
use obscore::Input;

/// The default method (the first of `Method::NAMES`).
pub const METHOD: &str = Method::NAMES[0];

/// What every run needs besides the model and the initial states: the output grid, the
/// integrator and the input. Validated once, when it is made.
#[pyclass(frozen, name = "RunSpec", module = "obsrs._obscore")]
pub struct PyRunSpec {
    pub grid: Grid,
    pub method: Method,
    pub input: InputSpec,
    /// the constructor's t_final and dt, None when made from explicit times
    uniform: Option<(f64, f64)>,
}

impl PyRunSpec {
    /// The input of one run of `model`, and the slot its callback's errors go to.
    pub fn input_for<'a>(
        &self,
        py: Python<'_>,
        model: &PyDynamics,
    ) -> PyResult<(Input<'a>, ErrSlot)> {
        let (n, m) = (model.inner.n_states(), model.inner.n_inputs());
        let slot = slot();
        let input = self.input.build(py, n, m, &slot);
        input.check(m).py()?;
        Ok((input, slot))
    }
}

#[pymethods]
impl PyRunSpec {
    /// RunSpec(t_final, dt, times=None, method="rk4", rtol, atol, substeps, max_steps,
    /// u_kind="none", u_times=None, u_values=None, u_callback=None)
    #[new]
    #[pyo3(signature = (t_final=None, dt=None, times=None, method=METHOD, rtol=ode::RTOL,
                        atol=ode::ATOL, substeps=ode::SUBSTEPS as i64,
                        max_steps=ode::MAX_STEPS as i64,
                        u_kind="none", u_times=None, u_values=None, u_callback=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        t_final: Option<f64>,
        dt: Option<f64>,
        times: Option<Vec<f64>>,
        method: &str,
        rtol: f64,
        atol: f64,
        substeps: i64,
        max_steps: i64,
        u_kind: &str,
        u_times: Option<Vec<f64>>,
        u_values: Option<Vec<f64>>,
        u_callback: Option<Py<PyAny>>,
    ) -> PyResult<Self> {
        let (grid, uniform) = match (times, t_final, dt) {
            (Some(t), _, _) => (Grid::from_times(t).py()?, None),
            (None, Some(t_final), Some(dt)) => {
                (Grid::uniform(t_final, dt).py()?, Some((t_final, dt)))
            }
            _ => {
                return Err(PyValueError::new_err(
                    "a run needs t_final and dt, or the output times",
                ))
            }
        };
        let count = |what: &str, v: i64| {
            usize::try_from(v)
                .map_err(|_| PyValueError::new_err(format!("{what}: must be at least 1, got {v}")))
        };
        let (substeps, max_steps) = (count("substeps", substeps)?, count("max_steps", max_steps)?);
        Ok(PyRunSpec {
            grid,
            method: Method::from_name(method, rtol, atol, substeps, max_steps).py()?,
            input: InputSpec::new(u_kind, u_times, u_values, u_callback)?,
            uniform,
        })
    }

    /// The output grid (N,) every run of this specification uses.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.grid.times())
    }

    /// The integrator's name.
    #[getter]
    fn method(&self) -> &'static str {
        self.method.name()
    }

    /// The input's kind (a name of `INPUT_KINDS`).
    #[getter]
    fn u_kind(&self) -> &'static str {
        self.input.kind()
    }

    fn __repr__(&self) -> String {
        let t = self.grid.times();
        format!(
            "RunSpec(method={:?}, grid of {} points on [{}, {}], u_kind={:?})",
            self.method.name(),
            t.len(),
            t[0],
            t[t.len() - 1],
            self.input.kind()
        )
    }

    /// Pickles by its constructor arguments (a callback input pickles if the callable does).
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let this = slf.get();
        let (t_final, dt) = this.uniform.unzip();
        let times = this.uniform.is_none().then(|| this.grid.times().to_vec());
        let (rtol, atol, substeps, max_steps) = match this.method {
            Method::Rk4 { substeps } => (ode::RTOL, ode::ATOL, substeps, ode::MAX_STEPS),
            Method::Dopri5 {
                rtol,
                atol,
                max_steps,
                ..
            } => (rtol, atol, ode::SUBSTEPS, max_steps),
        };
        let (kind, u_times, u_values, u_callback) = this.input.parts(py);
        let args = (
            t_final,
            dt,
            times,
            this.method.name(),
            rtol,
            atol,
            substeps,
            max_steps,
            kind,
            u_times,
            u_values,
            u_callback,
        )
            .into_pyobject(py)?;
        Ok((slf.get_type().into_any(), args))
    }
}

/// simulate(model, x0 (L, n), spec, store_states, params (L, q) or None) -> {"t", "y" (N, L, p),
/// "x" (N, L, n)}; `params` gives each lane its own parameter values.
#[pyfunction]
#[pyo3(signature = (model, x0, spec, store_states, params=None))]
pub fn simulate<'py>(
    py: Python<'py>,
    model: &PyDynamics,
    x0: PyReadonlyArray2<'py, f64>,
    spec: &PyRunSpec,
    store_states: bool,
    params: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let lanes = x0.as_array().nrows();
    let (n, p) = (model.inner.n_states(), model.inner.n_outputs());
    if x0.as_array().ncols() != n {
        return Err(PyValueError::new_err(format!(
            "x0 has shape ({lanes}, {}), expected (L, {n})",
            x0.as_array().ncols()
        )));
    }
    let x0 = slice2(&x0);
    let (mut input, slot) = spec.input_for(py, model)?;
    let dynamics = match params {
        None => model.inner.clone(),
        Some(p) => {
            let q = model.inner.n_params();
            if p.as_array().dim() != (lanes, q) {
                let (a, b) = p.as_array().dim();
                return Err(PyValueError::new_err(format!(
                    "params has shape ({a}, {b}), expected ({lanes}, {q}): one row per initial state"
                )));
            }
            model.inner.with_lane_params(&slice2(&p), lanes).py()?
        }
    };
    let (grid, method) = (&spec.grid, &spec.method);
    let r = py.detach(|| {
        obscore::simulate(
            dynamics.as_ref(),
            &mut input,
            &x0,
            lanes,
            grid,
            method,
            store_states,
        )
    });
    let traj = finish(r, &slot)?;
    let nt = traj.t.len();
    let out = PyDict::new(py);
    out.set_item("t", PyArray1::from_vec(py, traj.t))?;
    out.set_item("y", array3(py, traj.y, nt, lanes, p)?)?;
    if store_states {
        out.set_item("x", array3(py, traj.x, nt, lanes, n)?)?;
    }
    Ok(out)
}

/// time_grid(t_final, dt) -> (N,): the uniform output grid 0, dt, ..., t_final of every run.
#[pyfunction]
pub fn time_grid(py: Python<'_>, t_final: f64, dt: f64) -> PyResult<Bound<'_, PyArray1<f64>>> {
    let grid = Grid::uniform(t_final, dt).py()?;
    Ok(PyArray1::from_slice(py, grid.times()))
}
