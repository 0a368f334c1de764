use std::sync::{Mutex, MutexGuard};

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::{PyDict, PyTuple};

use super::learner::PyLearner;
use super::{array_field, as_i64, count_arg, damaged, field, Floats};
use crate::learning::learner::Learner;
use crate::learning::memory::{Memory, Stored};
use crate::learning::transition::Transition;

#[doc = pydoc!("Memory")]
#[pyclass(name = "Memory", module = "cvq._core", frozen)]
pub struct PyMemory {
    inner: Mutex<Memory>,
}

impl PyMemory {
    pub(super) fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Memory> {
        self.inner
            .lock_py_attached(py)
            .unwrap_or_else(|e| e.into_inner())
    }

    /// The learner's lock, after checking that its dimensions are the memory's.
    pub(super) fn same_dims(mem: &Memory, l: &dyn Learner) -> PyResult<()> {
        if l.dims() != mem.dims() {
            return Err(PyValueError::new_err(format!(
                "learner: has {:?} state and action axes but the memory holds {:?}",
                l.dims(),
                mem.dims()
            )));
        }
        Ok(())
    }
}

fn flags_field(state: &Bound<'_, PyDict>, key: &str) -> PyResult<Vec<bool>> {
    let v = field(state, key)?;
    let f = Floats::new(&v, key).map_err(|_| damaged(key, "an array of flags", &v))?;
    Ok(f.view().data.iter().map(|&b| b != 0.0).collect())
}

fn int_field(state: &Bound<'_, PyDict>, key: &str) -> PyResult<u64> {
    let v = field(state, key)?;
    v.extract::<u64>()
        .map_err(|_| damaged(key, "a whole number in [0, 2**64)", &v))
}

#[pymethods]
impl PyMemory {
    #[new]
    #[pyo3(signature = (learner, capacity, seed = None))]
    fn new(
        learner: PyRef<'_, PyLearner>,
        capacity: &Bound<'_, PyAny>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let capacity = count_arg(capacity, "capacity")?;
        let seed = super::seed_arg(seed, "seed")?.unwrap_or(0);
        let dims = learner.lock(learner.py()).dims();
        Ok(PyMemory {
            inner: Mutex::new(Memory::new(dims.0, dims.1, capacity, seed)?),
        })
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.lock(py).len()
    }

    #[getter]
    fn capacity(&self, py: Python<'_>) -> usize {
        self.lock(py).capacity()
    }

    #[doc = pydoc!("Memory.learn")]
    #[pyo3(signature = (learner, x, u, r, x_next, terminal = false, replays = 0))]
    #[allow(clippy::too_many_arguments)]
    fn learn(
        &self,
        py: Python<'_>,
        learner: PyRef<'_, PyLearner>,
        x: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
        r: f64,
        x_next: &Bound<'_, PyAny>,
        terminal: bool,
        replays: i64,
    ) -> PyResult<f64> {
        let replays = crate::input::check_count("replays", replays)?;
        let (xs, us, xn) = (
            Floats::new(x, "x")?,
            Floats::new(u, "u")?,
            Floats::new(x_next, "x_next")?,
        );
        let mut mem = self.lock(py);
        let mut l = learner.lock(py);
        Self::same_dims(&mem, l.as_ref())?;
        let t = Transition::new(xs.view().data, us.view().data, r, xn.view().data, terminal);
        l.check_transition(&t)?;
        let mut s = l.scratch();
        Ok(mem.learn(l.as_mut(), &mut s, &t, replays))
    }

    #[doc = pydoc!("Memory.replay")]
    fn replay<'py>(
        &self,
        py: Python<'py>,
        learner: PyRef<'py, PyLearner>,
        count: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let count = count_arg(count, "count")?;
        let mut mem = self.lock(py);
        let mut l = learner.lock(py);
        Self::same_dims(&mem, l.as_ref())?;
        let mut s = l.scratch();
        let mut drawn = Vec::with_capacity(count);
        mem.replay(l.as_mut(), &mut s, count, Some(&mut drawn));
        Ok(as_i64(drawn).into_pyarray(py))
    }

    #[doc = pydoc!("Memory.arrays")]
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let mem = self.lock(py);
        let (n, m) = mem.dims();
        let d = mem.stored();
        let (x, u, r, xn, t) = (&d.x, &d.u, &d.r, &d.x_next, &d.terminal);
        let b = r.len();
        let rows = |v: &[f64], w: usize| super::array_out(py, v.to_vec(), &[b, w]);
        PyTuple::new(
            py,
            [
                rows(x, n)?,
                rows(u, m)?,
                r.to_vec().into_pyarray(py).into_any(),
                rows(xn, n)?,
                t.to_vec().into_pyarray(py).into_any(),
            ],
        )
    }

    #[doc = pydoc!("Memory.__getstate__")]
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (x, u, r, xn, t) = self.arrays(py)?.extract::<(
            Bound<'py, PyAny>,
            Bound<'py, PyAny>,
            Bound<'py, PyAny>,
            Bound<'py, PyAny>,
            Bound<'py, PyAny>,
        )>()?;
        let mem = self.lock(py);
        let d = PyDict::new(py);
        d.set_item("n", mem.dims().0)?;
        d.set_item("m", mem.dims().1)?;
        d.set_item("capacity", mem.capacity())?;
        d.set_item("position", mem.position())?;
        d.set_item("rng", mem.rng_state())?;
        for (k, v) in [
            ("x", x),
            ("u", u),
            ("r", r),
            ("x_next", xn),
            ("terminal", t),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    #[doc = pydoc!("Memory.from_state")]
    #[staticmethod]
    fn from_state(state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let state = super::state_dict(state)?;
        let count = |k: &str| int_field(state, k).map(|v| v as usize);
        let data = |k: &str| array_field(state, k).map(|f| f.view().data.to_vec());
        let stored = Stored {
            x: data("x")?,
            u: data("u")?,
            r: data("r")?,
            x_next: data("x_next")?,
            terminal: flags_field(state, "terminal")?,
        };
        let mem = Memory::restore(
            (count("n")?, count("m")?),
            count("capacity")?,
            stored,
            count("position")?,
            int_field(state, "rng")?,
        )?;
        Ok(PyMemory {
            inner: Mutex::new(mem),
        })
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let mem = self.lock(py);
        format!("Memory({} of {} experiences)", mem.len(), mem.capacity())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMemory>()
}
