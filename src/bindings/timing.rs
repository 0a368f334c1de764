use std::sync::{Mutex, MutexGuard};

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::PyTuple;

use super::grid::PyGrid;
use super::{as_i64, Floats};
use crate::learning::timing::{TimingRule, UpdateTiming};

#[doc = pydoc!("UpdateTiming")]
#[pyclass(name = "UpdateTiming", module = "cvq._core", frozen)]
pub struct PyUpdateTiming {
    inner: Mutex<UpdateTiming>,
}

impl PyUpdateTiming {
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, UpdateTiming> {
        self.inner
            .lock_py_attached(py)
            .unwrap_or_else(|e| e.into_inner())
    }

    fn rule<T>(&self, py: Python<'_>, f: impl FnOnce(&TimingRule) -> T) -> T {
        f(self.lock(py).rule())
    }
}

#[pymethods]
impl PyUpdateTiming {
    #[new]
    #[pyo3(signature = (state_grid, timeout = 30, hysteresis = 0.01, same_vertex = false))]
    fn new(
        state_grid: PyRef<'_, PyGrid>,
        timeout: i64,
        hysteresis: f64,
        same_vertex: bool,
    ) -> PyResult<Self> {
        let t = UpdateTiming::new(state_grid.inner.clone(), timeout, hysteresis, same_vertex)?;
        Ok(PyUpdateTiming {
            inner: Mutex::new(t),
        })
    }

    #[doc = pydoc!("UpdateTiming.reset")]
    fn reset(&self, x: &Bound<'_, PyAny>) -> PyResult<()> {
        let f = Floats::new(x, "x")?;
        Ok(self.lock(x.py()).reset(f.view())?)
    }

    #[doc = pydoc!("UpdateTiming.step")]
    #[pyo3(signature = (x, terminal = false))]
    fn step(&self, x: &Bound<'_, PyAny>, terminal: bool) -> PyResult<bool> {
        let f = Floats::new(x, "x")?;
        Ok(self.lock(x.py()).step(f.view(), terminal)?.is_some())
    }

    #[doc = pydoc!("UpdateTiming.reason")]
    #[getter]
    fn reason(&self, py: Python<'_>) -> Option<&'static str> {
        self.rule(py, |t| t.last_reason().map(|r| r.as_str()))
    }

    #[doc = pydoc!("UpdateTiming.frames_since_update")]
    #[getter]
    fn frames_since_update(&self, py: Python<'_>) -> usize {
        self.rule(py, |t| t.frames_since_update())
    }

    #[doc = pydoc!("UpdateTiming.dominant_vertex")]
    #[getter]
    fn dominant_vertex(&self, py: Python<'_>) -> usize {
        self.rule(py, |t| t.dominant_vertex())
    }

    #[doc = pydoc!("UpdateTiming.anchor_vertex")]
    #[getter]
    fn anchor_vertex(&self, py: Python<'_>) -> usize {
        self.rule(py, |t| t.anchor_vertex())
    }

    #[doc = pydoc!("UpdateTiming.timeout")]
    #[getter]
    fn timeout(&self, py: Python<'_>) -> usize {
        self.rule(py, |t| t.timeout())
    }

    #[doc = pydoc!("UpdateTiming.hysteresis")]
    #[getter]
    fn hysteresis(&self, py: Python<'_>) -> f64 {
        self.rule(py, |t| t.hysteresis())
    }

    #[doc = pydoc!("UpdateTiming.same_vertex")]
    #[getter]
    fn same_vertex(&self, py: Python<'_>) -> bool {
        self.rule(py, |t| t.same_vertex())
    }

    #[doc = pydoc!("UpdateTiming.state_grid")]
    #[getter]
    fn state_grid(&self, py: Python<'_>) -> PyGrid {
        self.lock(py).grid().clone().into()
    }

    #[doc = pydoc!("UpdateTiming.fire_times")]
    fn fire_times<'py>(
        &self,
        py: Python<'py>,
        trajectory: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let f = Floats::new(trajectory, "trajectory")?;
        let fired = self.lock(py).fire_times(f.view())?;
        Ok(as_i64(fired).into_pyarray(py))
    }

    fn __copy__(&self, py: Python<'_>) -> Self {
        PyUpdateTiming {
            inner: Mutex::new(self.lock(py).clone()),
        }
    }

    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> Self {
        self.__copy__(py)
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let (g, t, h, s) = {
            let l = slf.get().lock(py);
            let t = l.rule();
            (
                l.grid().clone(),
                t.timeout(),
                t.hysteresis(),
                t.same_vertex(),
            )
        };
        let args = (PyGrid::from(g), t, h, s).into_pyobject(py)?;
        Ok((slf.get_type().into_any(), args))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let l = self.lock(py);
        let t = l.rule();
        format!(
            "UpdateTiming(state_grid={} vertices {:?}, timeout={}, hysteresis={}, same_vertex={})",
            l.grid().len(),
            l.grid().shape(),
            t.timeout(),
            t.hysteresis(),
            if t.same_vertex() { "True" } else { "False" }
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyUpdateTiming>()
}
