use std::sync::{Mutex, MutexGuard};

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::{PyDict, PyTuple, PyType};
use pyo3::IntoPyObjectExt;

use super::grid::{grid_from_state, grid_state, PyGrid};
use super::{
    array_field, as_i64, damaged, field, number_field, rows_out, scalars_out, seed_arg, Floats,
    Owned, DETACH_AT,
};
use crate::input::{check_count, Layout};
use crate::learning::continuous::ContinuousQ;
use crate::learning::learner::Learner;
use crate::learning::replay::{StableOptions, UntilStable};
use crate::learning::table::QTable;
use crate::learning::tabular::TabularQ;
use crate::learning::transition::BatchArrays;

#[doc = pydoc!("QLearner")]
#[pyclass(name = "QLearner", module = "cvq._core", subclass, frozen)]
pub struct PyLearner {
    inner: Mutex<Box<dyn Learner>>,
    /// State and action dimensions, fixed at construction: read without taking the lock.
    n: usize,
    m: usize,
    /// Whether the actions are a discrete set (greedy actions are then int64 indices).
    discrete: bool,
}

/// How a query's values go back to Python.
enum Out {
    /// One value per state: a float, or `(B,)`.
    Scalars,
    /// `width` values per state: `(width,)` or `(B, width)`.
    Rows(usize),
    /// One action index per state: an int64 0-d array, or `(B,)` int64.
    Indices,
}

#[doc = pydoc!("ContinuousQ")]
#[pyclass(name = "ContinuousQ", module = "cvq._core", extends = PyLearner, frozen)]
pub struct PyContinuousQ;

#[doc = pydoc!("TabularQ")]
#[pyclass(name = "TabularQ", module = "cvq._core", extends = PyLearner, frozen)]
pub struct PyTabularQ;

impl PyLearner {
    fn wrap(learner: Box<dyn Learner>) -> Self {
        let (n, m) = learner.dims();
        let discrete = learner.table().action_grid().is_discrete();
        PyLearner {
            inner: Mutex::new(learner),
            n,
            m,
            discrete,
        }
    }

    /// The learner, waited for with the interpreter detached, so that a thread holding the
    /// lock can never wait on a thread waiting for it while attached.
    pub(super) fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Box<dyn Learner>> {
        // No core code panics while holding the lock, so a poisoned lock still holds a whole table.
        self.inner
            .lock_py_attached(py)
            .unwrap_or_else(|e| e.into_inner())
    }

    /// The learner, from code that runs detached.
    fn lock_detached(&self) -> MutexGuard<'_, Box<dyn Learner>> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A query over one point or a batch of states.
    fn states_query<'py>(
        &self,
        x: &Bound<'py, PyAny>,
        out_as: Out,
        f: impl Fn(&dyn Learner, crate::input::ArrayRef) -> crate::error::Result<(Vec<f64>, Layout)>
            + Send
            + Sync,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = x.py();
        let xs = Floats::new(x, "x")?;
        let (out, layout) = if xs.batch_len() >= DETACH_AT {
            let owned = xs.owned();
            drop(xs); // no borrow of the caller's array while detached
            py.detach(|| f(self.lock_detached().as_ref(), owned.view()))?
        } else {
            f(self.lock(py).as_ref(), xs.view())?
        };
        match out_as {
            Out::Rows(w) => rows_out(py, out, layout, w),
            Out::Scalars => scalars_out(py, out, layout),
            Out::Indices => {
                let idx: Vec<i64> = out.iter().map(|&v| v as i64).collect();
                match layout {
                    Layout::One => numpy::ndarray::arr0(idx[0])
                        .into_pyarray(py)
                        .into_bound_py_any(py),
                    Layout::Batch(_) => idx.into_pyarray(py).into_bound_py_any(py),
                }
            }
        }
    }

    /// Applies a batch of transitions given as the caller's arrays, detached.
    #[allow(clippy::too_many_arguments)]
    fn batch<'py>(
        &self,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        r: &Bound<'py, PyAny>,
        x_next: &Bound<'py, PyAny>,
        terminal: Option<&Bound<'py, PyAny>>,
        f: impl FnOnce(&mut dyn Learner, &BatchArrays) -> crate::error::Result<Vec<f64>> + Send,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let py = x.py();
        let owned = OwnedBatch::new(x, u, r, x_next, terminal)?;
        let out = py.detach(|| f(self.lock_detached().as_mut(), &owned.read(self.n, self.m)?))?;
        Ok(out.into_pyarray(py))
    }
}

/// A batch of transitions copied out of the caller's arrays, for work done detached.
struct OwnedBatch {
    arrays: [Owned; 4],
    terminal: Option<Owned>,
}

impl OwnedBatch {
    fn new(
        x: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
        r: &Bound<'_, PyAny>,
        x_next: &Bound<'_, PyAny>,
        terminal: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(OwnedBatch {
            arrays: [
                Floats::new(x, "x")?.owned(),
                Floats::new(u, "u")?.owned(),
                Floats::new(r, "r")?.owned(),
                Floats::new(x_next, "x_next")?.owned(),
            ],
            terminal: terminal
                .filter(|t| !t.is_none())
                .map(|t| Floats::new(t, "terminal").map(|f| f.owned()))
                .transpose()?,
        })
    }

    /// The shapes read against a learner's `n` state and `m` action axes.
    fn read(&self, n: usize, m: usize) -> crate::error::Result<BatchArrays<'_>> {
        let [x, u, r, x_next] = &self.arrays;
        BatchArrays::read(
            (n, m),
            x.view(),
            u.view(),
            r.view(),
            x_next.view(),
            self.terminal.as_ref().map(|t| t.view()),
        )
    }
}

/// Rebuilds a learner from `__getstate__`'s dict (its grids, alpha, gamma and Q) as the
/// Python class its `kind` names.
fn restore<'py>(
    py: Python<'py>,
    state: &Bound<'py, PyDict>,
) -> PyResult<(Bound<'py, PyAny>, String)> {
    let v = field(state, "kind")?;
    let kind: String = v
        .extract()
        .map_err(|_| damaged("kind", "a learner kind", &v))?;
    let mut table = QTable::new(
        grid_from_state(state, "state")?,
        grid_from_state(state, "action")?,
        number_field(state, "alpha")?,
        number_field(state, "gamma")?,
    )?;
    table.set_q_array(array_field(state, "q")?.view())?;
    let base = |l: Box<dyn Learner>| PyClassInitializer::from(PyLearner::wrap(l));
    let obj = match kind.as_str() {
        "ContinuousQ" => {
            let init = base(Box::new(ContinuousQ::from_table(table))).add_subclass(PyContinuousQ);
            Bound::new(py, init)?.into_any()
        }
        "TabularQ" => {
            let init = base(Box::new(TabularQ::from_table(table))).add_subclass(PyTabularQ);
            Bound::new(py, init)?.into_any()
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "kind: unknown learner kind {other:?} (expected \"ContinuousQ\" or \"TabularQ\")"
            )))
        }
    };
    Ok((obj, kind))
}

#[pymethods]
impl PyLearner {
    #[doc = pydoc!("QLearner.state_grid")]
    #[getter]
    fn state_grid(&self, py: Python<'_>) -> PyGrid {
        self.lock(py).table().state_grid().clone().into()
    }

    #[doc = pydoc!("QLearner.action_grid")]
    #[getter]
    fn action_grid(&self, py: Python<'_>) -> PyGrid {
        self.lock(py).table().action_grid().clone().into()
    }

    #[doc = pydoc!("QLearner.alpha")]
    #[getter]
    fn alpha(&self, py: Python<'_>) -> f64 {
        self.lock(py).table().alpha()
    }

    #[setter]
    fn set_alpha(&self, py: Python<'_>, alpha: f64) -> PyResult<()> {
        Ok(self.lock(py).table_mut().set_alpha(alpha)?)
    }

    #[doc = pydoc!("QLearner.gamma")]
    #[getter]
    fn gamma(&self, py: Python<'_>) -> f64 {
        self.lock(py).table().gamma()
    }

    #[setter]
    fn set_gamma(&self, py: Python<'_>, gamma: f64) -> PyResult<()> {
        Ok(self.lock(py).table_mut().set_gamma(gamma)?)
    }

    #[doc = pydoc!("QLearner.q")]
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (data, n, m) = {
            let l = self.lock(py);
            let t = l.table();
            (t.q().to_vec(), t.state_grid().len(), t.width())
        };
        rows_out(py, data, Layout::Batch(n), m)
    }

    #[setter]
    fn set_q(&self, py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let f = Floats::new(value, "q")?;
        Ok(self.lock(py).table_mut().set_q_array(f.view())?)
    }

    #[doc = pydoc!("QLearner.greedy_indices")]
    fn greedy_indices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        as_i64(self.lock(py).table().best().to_vec()).into_pyarray(py)
    }

    #[doc = pydoc!("QLearner.q_value")]
    fn q_value<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (xs, us) = (Floats::new(x, "x")?, Floats::new(u, "u")?);
        let (out, layout) = if xs.batch_len() >= DETACH_AT {
            let (xo, uo) = (xs.owned(), us.owned());
            drop((xs, us)); // no borrow of the caller's arrays while detached
            py.detach(|| self.lock_detached().q_value_of(xo.view(), uo.view()))?
        } else {
            self.lock(py).q_value_of(xs.view(), us.view())?
        };
        scalars_out(py, out, layout)
    }

    #[doc = pydoc!("QLearner.max_q")]
    fn max_q<'py>(&self, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        self.states_query(x, Out::Scalars, |l, x| l.max_q_of(x))
    }

    #[doc = pydoc!("QLearner.greedy_contribution")]
    fn greedy_contribution<'py>(&self, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let width = self.lock(x.py()).table().width();
        self.states_query(x, Out::Rows(width), |l, x| l.greedy_contribution_of(x))
    }

    #[doc = pydoc!("QLearner.greedy_action")]
    fn greedy_action<'py>(&self, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let out_as = if self.discrete {
            Out::Indices
        } else {
            Out::Rows(self.m)
        };
        self.states_query(x, out_as, |l, x| l.greedy_action_of(x))
    }

    #[doc = pydoc!("QLearner.update")]
    #[pyo3(signature = (x, u, r, x_next, terminal = false))]
    fn update(
        &self,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
        r: f64,
        x_next: &Bound<'_, PyAny>,
        terminal: bool,
    ) -> PyResult<f64> {
        let (xs, us, xn) = (
            Floats::new(x, "x")?,
            Floats::new(u, "u")?,
            Floats::new(x_next, "x_next")?,
        );
        Ok(self
            .lock(py)
            .update_of(xs.view(), us.view(), r, xn.view(), terminal)?)
    }

    #[doc = pydoc!("QLearner.update_batch")]
    #[pyo3(signature = (x, u, r, x_next, terminal = None))]
    fn update_batch<'py>(
        &self,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        r: &Bound<'py, PyAny>,
        x_next: &Bound<'py, PyAny>,
        terminal: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.batch(x, u, r, x_next, terminal, |l, b| {
            l.update_batch(&b.transitions())
        })
    }

    #[doc = pydoc!("QLearner.fit")]
    #[pyo3(signature = (x, u, r, x_next, terminal = None, epochs = 1, shuffle = None))]
    #[allow(clippy::too_many_arguments)]
    fn fit<'py>(
        &self,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        r: &Bound<'py, PyAny>,
        x_next: &Bound<'py, PyAny>,
        terminal: Option<&Bound<'py, PyAny>>,
        epochs: i64,
        shuffle: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let epochs = check_count("epochs", epochs)?;
        let shuffle = seed_arg(shuffle, "shuffle")?;
        self.batch(x, u, r, x_next, terminal, |l, b| {
            l.fit(&b.transitions(), epochs, shuffle)
        })
    }

    #[doc = pydoc!("QLearner.fit_until_stable")]
    #[pyo3(signature = (x, u, r, x_next, terminal = None, *, max_sweeps = 300, patience = 5,
                        min_sweeps = 1, shuffle = None, until_stable = true, callback = None))]
    #[allow(clippy::too_many_arguments)]
    fn fit_until_stable<'py>(
        &self,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        r: &Bound<'py, PyAny>,
        x_next: &Bound<'py, PyAny>,
        terminal: Option<&Bound<'py, PyAny>>,
        max_sweeps: i64,
        patience: i64,
        min_sweeps: i64,
        shuffle: Option<&Bound<'py, PyAny>>,
        until_stable: bool,
        callback: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let py = x.py();
        let opts = StableOptions {
            max_sweeps: check_count("max_sweeps", max_sweeps)?,
            patience: check_count("patience", patience)?,
            min_sweeps: check_count("min_sweeps", min_sweeps)?,
            shuffle: seed_arg(shuffle, "shuffle")?,
            until_stable,
        };
        let callback = callback.filter(|c| !c.is_none());
        let owned = OwnedBatch::new(x, u, r, x_next, terminal)?;
        let batch = owned.read(self.n, self.m)?;
        let mut run = py.detach(|| {
            UntilStable::new(self.lock_detached().as_ref(), batch.transitions(), opts)
        })?;
        // Each sweep runs detached and releases the learner before the callback, which may
        // then read it (a progress bar showing the greedy policy, say).
        while !run.finished() {
            let (td, changed) = py.detach(|| run.sweep(self.lock_detached().as_mut()));
            if let Some(cb) = callback {
                let sweep = run.report().sweeps - 1;
                let go = cb.call1((sweep, td, changed))?;
                if go.is_instance_of::<pyo3::types::PyBool>() && !go.is_truthy()? {
                    run.stop();
                }
            }
        }
        let report = run.into_report();
        let d = PyDict::new(py);
        d.set_item("sweeps", report.sweeps)?;
        d.set_item("converged", report.converged)?;
        d.set_item("td", report.td)?;
        d.set_item("changed", report.changed)?;
        d.set_item("patience", report.patience)?;
        Ok(d)
    }

    #[doc = pydoc!("QLearner.__getstate__")]
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        // A copy taken under the lock; the Python objects are built after it is released.
        let (kind, table) = {
            let l = self.lock(py);
            (l.kind(), l.table().clone())
        };
        let d = PyDict::new(py);
        d.set_item("kind", kind)?;
        d.set_item("alpha", table.alpha())?;
        d.set_item("gamma", table.gamma())?;
        let (n, m) = (table.state_grid().len(), table.width());
        d.set_item("q", rows_out(py, table.q().to_vec(), Layout::Batch(n), m)?)?;
        grid_state(&d, "state", table.state_grid())?;
        grid_state(&d, "action", table.action_grid())?;
        Ok(d)
    }

    #[doc = pydoc!("QLearner.from_state")]
    #[classmethod]
    fn from_state<'py>(
        cls: &Bound<'py, PyType>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = cls.py();
        let state = super::state_dict(state)?;
        let (obj, kind) = restore(py, state)?;
        if !obj.is_instance(cls)? {
            return Err(PyValueError::new_err(format!(
                "kind: the state holds a {kind}, not a {}",
                cls.name()?
            )));
        }
        Ok(obj)
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        super::reduce_via_from_state(slf, slf.get().__getstate__(slf.py())?)
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let l = self.lock(py);
        let t = l.table();
        format!(
            "{}(state_grid={} vertices {:?}, action_grid={} vertices {:?}, alpha={}, gamma={})",
            l.kind(),
            t.state_grid().len(),
            t.state_grid().shape(),
            t.width(),
            t.action_grid().shape(),
            t.alpha(),
            t.gamma()
        )
    }
}

fn learner_init(
    learner: crate::error::Result<impl Learner + 'static>,
) -> PyResult<PyClassInitializer<PyLearner>> {
    Ok(PyClassInitializer::from(PyLearner::wrap(Box::new(
        learner?,
    ))))
}

#[pymethods]
impl PyContinuousQ {
    #[new]
    #[pyo3(signature = (state_grid, action_grid, alpha = 0.2, gamma = 0.9))]
    fn new(
        state_grid: PyRef<'_, PyGrid>,
        action_grid: PyRef<'_, PyGrid>,
        alpha: f64,
        gamma: f64,
    ) -> PyResult<PyClassInitializer<Self>> {
        let (s, a) = (state_grid.inner.clone(), action_grid.inner.clone());
        Ok(learner_init(ContinuousQ::new(s, a, alpha, gamma))?.add_subclass(PyContinuousQ))
    }
}

#[pymethods]
impl PyTabularQ {
    #[new]
    #[pyo3(signature = (state_grid, action_grid, alpha = 0.2, gamma = 0.9))]
    fn new(
        state_grid: PyRef<'_, PyGrid>,
        action_grid: PyRef<'_, PyGrid>,
        alpha: f64,
        gamma: f64,
    ) -> PyResult<PyClassInitializer<Self>> {
        let (s, a) = (state_grid.inner.clone(), action_grid.inner.clone());
        Ok(learner_init(TabularQ::new(s, a, alpha, gamma))?.add_subclass(PyTabularQ))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLearner>()?;
    m.add_class::<PyContinuousQ>()?;
    m.add_class::<PyTabularQ>()
}
