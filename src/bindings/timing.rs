use std::sync::{Mutex, MutexGuard};

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::{PyDict, PyTuple, PyType};

use super::grid::{grid_from_state, grid_state, PyGrid};
use super::{as_i64, count_arg, damaged, field, number_field, Floats};
use crate::learning::timing::{Reason, TimingRule, TimingState, UpdateTiming};

fn bool_field(state: &Bound<'_, PyDict>, key: &str) -> PyResult<bool> {
    let v = field(state, key)?;
    v.extract::<bool>().map_err(|_| damaged(key, "a bool", &v))
}

fn count_field(state: &Bound<'_, PyDict>, key: &str) -> PyResult<usize> {
    let v = field(state, key)?;
    count_arg(&v, key).map_err(|_| damaged(key, "a whole number >= 0", &v))
}

/// Reads back what `__getstate__` wrote; the core checks that the rule could be in that state.
fn timing_from_state(state: &Bound<'_, PyDict>) -> PyResult<UpdateTiming> {
    let v = field(state, "reason")?;
    let last_reason = if v.is_none() {
        None
    } else {
        let name: String = v
            .extract()
            .map_err(|_| damaged("reason", "a reason name or None", &v))?;
        Some(Reason::parse("reason", &name)?)
    };
    let s = TimingState {
        timeout: count_field(state, "timeout")?,
        hysteresis: number_field(state, "hysteresis")?,
        same_vertex: bool_field(state, "same_vertex")?,
        started: bool_field(state, "started")?,
        frames_since_update: count_field(state, "frames_since_update")?,
        current_vertex: count_field(state, "dominant_vertex")?,
        anchor_vertex: count_field(state, "anchor_vertex")?,
        anchor_value: number_field(state, "anchor_value")?,
        running_max: number_field(state, "running_max")?,
        armed: bool_field(state, "armed")?,
        period_fired: bool_field(state, "period_fired")?,
        last_reason,
    };
    Ok(UpdateTiming::from_state(
        grid_from_state(state, "state")?,
        s,
    )?)
}

#[doc = pydoc!("UpdateTiming")]
#[pyclass(name = "UpdateTiming", module = "cvq._core", frozen)]
pub struct PyUpdateTiming {
    inner: Mutex<UpdateTiming>,
}

impl PyUpdateTiming {
    pub(super) fn lock(&self, py: Python<'_>) -> MutexGuard<'_, UpdateTiming> {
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

    #[doc = pydoc!("UpdateTiming.__getstate__")]
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        // A copy taken under the lock; the Python objects are built after it is released.
        let (grid, s) = {
            let l = self.lock(py);
            (l.grid().clone(), l.rule().state())
        };
        let d = PyDict::new(py);
        d.set_item("timeout", s.timeout)?;
        d.set_item("hysteresis", s.hysteresis)?;
        d.set_item("same_vertex", s.same_vertex)?;
        d.set_item("started", s.started)?;
        d.set_item("frames_since_update", s.frames_since_update)?;
        d.set_item("dominant_vertex", s.current_vertex)?;
        d.set_item("anchor_vertex", s.anchor_vertex)?;
        d.set_item("anchor_value", s.anchor_value)?;
        d.set_item("running_max", s.running_max)?;
        d.set_item("armed", s.armed)?;
        d.set_item("period_fired", s.period_fired)?;
        d.set_item("reason", s.last_reason.map(|r| r.as_str()))?;
        grid_state(&d, "state", &grid)?;
        Ok(d)
    }

    #[doc = pydoc!("UpdateTiming.from_state")]
    #[classmethod]
    fn from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let state = super::state_dict(state)?;
        Ok(PyUpdateTiming {
            inner: Mutex::new(timing_from_state(state)?),
        })
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        super::reduce_via_from_state(slf, slf.get().__getstate__(slf.py())?)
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
