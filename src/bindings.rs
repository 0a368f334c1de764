//! The Python face of the core, `cvq._core`: converts arrays and errors, nothing else. Every
//! learner sits behind a mutex so that the interpreter can be detached during batch work and
//! other threads may read it meanwhile; a bad argument raises before anything is learned.

use std::sync::{Mutex, MutexGuard};

use numpy::ndarray::{Array2, ArrayViewD};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArrayLikeDyn};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple, PyType};
use pyo3::IntoPyObjectExt;

use crate::continuous::ContinuousQ;
use crate::error::CoreError;
use crate::grid::Grid;
use crate::table::{Learner, QTable, Scratch, Transitions};
use crate::tabular::TabularQ;
use crate::timing::{TimingError, UpdateTiming};

impl From<TimingError> for PyErr {
    fn from(e: TimingError) -> PyErr {
        PyValueError::new_err(e.to_string())
    }
}

impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> PyErr {
        PyValueError::new_err(e.to_string())
    }
}

fn shape_str(s: &[usize]) -> String {
    match s {
        [k] => format!("({},)", k),
        _ => format!(
            "({})",
            s.iter()
                .map(|k| k.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn batch_str(b: Option<usize>) -> String {
    b.map_or("one point".to_string(), |b| format!("a batch of {}", b))
}

/// An input converted to an owned, contiguous float64 buffer with its shape.
struct Floats {
    data: Vec<f64>,
    shape: Vec<usize>,
}

fn floats(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<Floats> {
    if obj.is_none() {
        return Err(PyTypeError::new_err(format!(
            "{}: expected an array of numbers, got None",
            arg
        )));
    }
    let arr = obj
        .extract::<PyArrayLikeDyn<'_, f64, AllowTypeChange>>()
        .map_err(|_| {
            let ty = obj
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "?".into());
            PyTypeError::new_err(format!("{}: expected an array of numbers, got {}", arg, ty))
        })?;
    let view: ArrayViewD<'_, f64> = arr.as_array();
    let data = match view.as_slice() {
        Some(contiguous) => contiguous.to_vec(),
        None => view.iter().copied().collect(),
    };
    Ok(Floats {
        shape: view.shape().to_vec(),
        data,
    })
}

/// Reads one point of `n` coordinates, or a batch of them. Returns the flat data and the
/// batch size (None for a single point). For n = 1 a scalar is a single point.
fn points(obj: &Bound<'_, PyAny>, arg: &str, n: usize) -> PyResult<(Vec<f64>, Option<usize>)> {
    let f = floats(obj, arg)?;
    match f.shape.as_slice() {
        [] if n == 1 => Ok((f.data, None)),
        [k] if *k == n => Ok((f.data, None)),
        [b, k] if *k == n => Ok((f.data, Some(*b))),
        s => Err(PyValueError::new_err(format!(
            "{}: expected shape ({},) for one point or (B, {}) for a batch, got {}",
            arg,
            n,
            n,
            shape_str(s)
        ))),
    }
}

/// Reads a batch of `b` rows of `n` values; for n = 1 a 1-D array of length b also serves.
fn rows(obj: &Bound<'_, PyAny>, arg: &str, n: usize) -> PyResult<(Vec<f64>, usize)> {
    let f = floats(obj, arg)?;
    match f.shape.as_slice() {
        [b, k] if *k == n => Ok((f.data, *b)),
        [b] if n == 1 => Ok((f.data, *b)),
        s => Err(PyValueError::new_err(format!(
            "{}: expected shape (B, {}), got {}",
            arg,
            n,
            shape_str(s)
        ))),
    }
}

/// Checks a count of frames, sweeps or actions.
fn count_arg(v: i64, arg: &str) -> PyResult<usize> {
    usize::try_from(v).map_err(|_| {
        PyValueError::new_err(format!("{}: must be a whole number >= 0, got {}", arg, v))
    })
}

/// Reads an optional seed, a whole number in [0, 2**64).
fn seed_arg(obj: Option<&Bound<'_, PyAny>>, arg: &str) -> PyResult<Option<u64>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    if obj.is_instance_of::<pyo3::types::PyBool>() || !obj.hasattr("__index__")? {
        return Err(PyTypeError::new_err(format!(
            "{}: expected an int or None, got {}",
            arg,
            obj.get_type().name()?
        )));
    }
    obj.extract::<u64>()
        .map(Some)
        .map_err(|_| PyValueError::new_err(format!("{}: must lie in [0, 2**64), got {}", arg, obj)))
}

fn flags(obj: Option<&Bound<'_, PyAny>>, b: usize) -> PyResult<Vec<bool>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Vec::new());
    };
    let f = floats(obj, "terminal")?;
    if f.shape.as_slice() != [b] {
        return Err(PyValueError::new_err(format!(
            "terminal: expected shape ({},), got {}",
            b,
            shape_str(&f.shape)
        )));
    }
    if let Some(v) = f.data.iter().find(|&&v| v != 0.0 && v != 1.0) {
        return Err(PyValueError::new_err(format!(
            "terminal: expected booleans (or 0 and 1), got {}",
            v
        )));
    }
    Ok(f.data.iter().map(|&v| v != 0.0).collect())
}

fn out_rows<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    b: Option<usize>,
    width: usize,
) -> PyResult<Bound<'py, PyAny>> {
    match b {
        None => data.into_pyarray(py).into_any().into_bound_py_any(py),
        Some(b) => Array2::from_shape_vec((b, width), data)
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .into_pyarray(py)
            .into_bound_py_any(py),
    }
}

fn out_scalars<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    b: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    match b {
        None => data[0].into_bound_py_any(py),
        Some(_) => data.into_pyarray(py).into_bound_py_any(py),
    }
}

fn counts(obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<usize>> {
    let f = floats(obj, "num")?;
    let data = match f.shape.as_slice() {
        [] => vec![f.data[0]; n],
        [k] if *k == n => f.data,
        s => {
            return Err(PyValueError::new_err(format!(
                "num: expected an int or {} ints, got shape {}",
                n,
                shape_str(s)
            )))
        }
    };
    data.iter()
        .map(|&v| {
            if v.fract() == 0.0 && (0.0..1e12).contains(&v) {
                Ok(v as usize)
            } else {
                Err(PyValueError::new_err(format!(
                    "num: each axis needs a whole number of points >= 2, got {}",
                    v
                )))
            }
        })
        .collect()
}

/// Representative states (or actions): the vertices of a grid over a box (paper, sec. 3.1).
///
/// ``Grid(low, high, num)`` places ``num[k] >= 2`` evenly spaced values from ``low[k]`` to
/// ``high[k]`` on each axis; ``Grid.from_points(points)`` takes explicit, strictly increasing
/// breakpoints per axis, and contribution values then use each cell's own width as the unit
/// length (footnote 1). Vertices are numbered in numpy C order (last axis fastest). Inputs
/// outside the box are clamped to its boundary.
#[pyclass(name = "Grid", module = "cvq._core", frozen)]
#[derive(Clone)]
pub struct PyGrid {
    pub inner: Grid,
}

#[pymethods]
impl PyGrid {
    #[new]
    fn new(
        low: &Bound<'_, PyAny>,
        high: &Bound<'_, PyAny>,
        num: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let lo = floats(low, "low")?;
        let hi = floats(high, "high")?;
        if lo.shape.len() > 1 {
            return Err(PyValueError::new_err(format!(
                "low: expected a 1-D array, got shape {}",
                shape_str(&lo.shape)
            )));
        }
        if hi.shape.len() > 1 {
            return Err(PyValueError::new_err(format!(
                "high: expected a 1-D array, got shape {}",
                shape_str(&hi.shape)
            )));
        }
        let num = counts(num, lo.data.len())?;
        Ok(PyGrid {
            inner: Grid::uniform(&lo.data, &hi.data, &num)?,
        })
    }

    /// A grid from explicit, strictly increasing breakpoints, one sequence per axis.
    #[classmethod]
    fn from_points(_cls: &Bound<'_, PyType>, points: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mut axes = Vec::new();
        for (k, item) in points.try_iter()?.enumerate() {
            let f = floats(&item?, "points")?;
            if f.shape.len() != 1 {
                return Err(PyValueError::new_err(format!(
                    "points: axis {} must be a 1-D sequence, got shape {}",
                    k,
                    shape_str(&f.shape)
                )));
            }
            axes.push(f.data);
        }
        Ok(PyGrid {
            inner: Grid::from_points(axes)?,
        })
    }

    /// Number of axes, n.
    #[getter]
    fn ndim(&self) -> usize {
        self.inner.ndim()
    }

    /// Points per axis.
    #[getter]
    fn shape<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.inner.shape())
    }

    /// The lowest representative value on each axis, an (n,) array.
    #[getter]
    fn low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.low().into_pyarray(py)
    }

    /// The highest representative value on each axis, an (n,) array.
    #[getter]
    fn high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.high().into_pyarray(py)
    }

    /// The breakpoints of each axis, a list of 1-D arrays.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(
            py,
            self.inner.axes().iter().map(|a| a.clone().into_pyarray(py)),
        )
    }

    /// Whether the grid is evenly spaced (built by ``Grid(low, high, num)``).
    #[getter]
    fn is_uniform(&self) -> bool {
        self.inner.is_uniform()
    }

    /// The representative vectors x^i, an (N, n) array in flat-index order.
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (n, len) = (self.inner.ndim(), self.inner.len());
        let mut v = vec![0.0; n * len];
        for (i, row) in v.chunks_exact_mut(n).enumerate() {
            self.inner.vertex_into(i, row);
        }
        out_rows(py, v, Some(len), n)
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The sparse contribution vector of eq. (2)-(3): the 2^n vertex indices of the hyper cube
    /// holding ``x`` and their contribution values (non-negative, summing to one, eq. 4).
    /// ``x`` of shape (n,) gives two (2^n,) arrays; (B, n) gives two (B, 2^n) arrays.
    fn weights<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let g = &self.inner;
        let (xs, b) = points(x, "x", g.ndim())?;
        crate::error::check_finite("x", &xs)?;
        let c = g.corners();
        let rows = b.unwrap_or(1);
        let mut idx = vec![0usize; rows * c];
        let mut w = vec![0.0; rows * c];
        for ((x, i), wr) in xs
            .chunks_exact(g.ndim())
            .zip(idx.chunks_exact_mut(c))
            .zip(w.chunks_exact_mut(c))
        {
            g.weights_into(x, i, wr);
        }
        let idx: Vec<i64> = idx.into_iter().map(|i| i as i64).collect();
        let idx_py = match b {
            None => idx.into_pyarray(py).into_bound_py_any(py)?,
            Some(b) => Array2::from_shape_vec((b, c), idx)
                .map_err(|e| PyValueError::new_err(e.to_string()))?
                .into_pyarray(py)
                .into_bound_py_any(py)?,
        };
        Ok((idx_py, out_rows(py, w, b, c)?))
    }

    /// The dense contribution vector (w_1^x, ..., w_N^x) of eq. (2): (N,) or (B, N).
    fn dense_weights<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let g = &self.inner;
        let (xs, b) = points(x, "x", g.ndim())?;
        crate::error::check_finite("x", &xs)?;
        let (len, c) = (g.len(), g.corners());
        let rows = b.unwrap_or(1);
        let mut out = vec![0.0; rows * len];
        let (mut idx, mut w) = (vec![0; c], vec![0.0; c]);
        for (x, o) in xs.chunks_exact(g.ndim()).zip(out.chunks_exact_mut(len)) {
            g.weights_into(x, &mut idx, &mut w);
            for (&i, &wi) in idx.iter().zip(&w) {
                o[i] += wi;
            }
        }
        out_rows(py, out, b, len)
    }

    /// The index of the representative vector with the largest contribution value (ties to
    /// the lowest index): an int for one point, an int64 array for a batch.
    fn nearest<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let g = &self.inner;
        let (xs, b) = points(x, "x", g.ndim())?;
        crate::error::check_finite("x", &xs)?;
        let found: Vec<i64> = xs
            .chunks_exact(g.ndim())
            .map(|x| g.nearest(x) as i64)
            .collect();
        match b {
            None => found[0].into_bound_py_any(py),
            Some(_) => found.into_pyarray(py).into_bound_py_any(py),
        }
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyGrid>()
            .map(|o| o.get().inner.axes() == self.inner.axes())
            .unwrap_or(false)
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for a in self.inner.axes() {
            for v in a {
                // -0.0 == 0.0, so both must hash alike.
                (v + 0.0).to_bits().hash(&mut h);
            }
        }
        h.finish()
    }

    fn __repr__(&self) -> String {
        let g = &self.inner;
        if g.is_uniform() {
            format!(
                "Grid(low={:?}, high={:?}, num={:?})",
                g.low(),
                g.high(),
                g.shape()
            )
        } else {
            format!("Grid.from_points({:?})", g.axes())
        }
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let g = &slf.get().inner;
        if g.is_uniform() {
            let args = (g.low(), g.high(), g.shape()).into_pyobject(py)?;
            Ok((slf.get_type().into_any(), args))
        } else {
            let pts: Vec<Vec<f64>> = g.axes().to_vec();
            Ok((
                slf.get_type().getattr("from_points")?,
                (pts,).into_pyobject(py)?,
            ))
        }
    }
}

/// The two learners behind one Python base class; `Learner` calls dispatch on the variant.
#[derive(Clone)]
enum AnyLearner {
    Continuous(ContinuousQ),
    Tabular(TabularQ),
}

macro_rules! dispatch {
    ($self:expr, $l:ident => $e:expr) => {
        match $self {
            AnyLearner::Continuous($l) => $e,
            AnyLearner::Tabular($l) => $e,
        }
    };
}

impl Learner for AnyLearner {
    fn table(&self) -> &QTable {
        dispatch!(self, l => l.table())
    }
    fn table_mut(&mut self) -> &mut QTable {
        dispatch!(self, l => l.table_mut())
    }
    fn q_value_with(&self, s: &mut Scratch, x: &[f64], u: &[f64]) -> f64 {
        dispatch!(self, l => l.q_value_with(s, x, u))
    }
    fn max_q_with(&self, s: &mut Scratch, x: &[f64]) -> f64 {
        dispatch!(self, l => l.max_q_with(s, x))
    }
    fn greedy_contribution_with(&self, s: &mut Scratch, x: &[f64], out: &mut [f64]) {
        dispatch!(self, l => l.greedy_contribution_with(s, x, out))
    }
    fn greedy_action_with(&self, s: &mut Scratch, x: &[f64], out: &mut [f64]) {
        dispatch!(self, l => l.greedy_action_with(s, x, out))
    }
    fn update_with(
        &mut self,
        s: &mut Scratch,
        x: &[f64],
        u: &[f64],
        r: f64,
        xn: &[f64],
        t: bool,
    ) -> f64 {
        dispatch!(self, l => l.update_with(s, x, u, r, xn, t))
    }
    fn replay_epochs(&mut self, t: &Transitions, epochs: usize, shuffle: Option<u64>) -> Vec<f64> {
        dispatch!(self, l => l.replay_epochs(t, epochs, shuffle))
    }
}

/// A batch copied out of the caller's arrays, so the interpreter can be detached while it is used.
struct OwnedTransitions {
    x: Vec<f64>,
    u: Vec<f64>,
    r: Vec<f64>,
    x_next: Vec<f64>,
    terminal: Vec<bool>,
}

impl OwnedTransitions {
    fn view(&self) -> Transitions<'_> {
        Transitions {
            x: &self.x,
            u: &self.u,
            r: &self.r,
            x_next: &self.x_next,
            terminal: &self.terminal,
        }
    }
}

/// Batches at least this long are computed with the interpreter detached.
const DETACH_AT: usize = 256;

/// A Q-learner on grids of representative states and actions: the common interface of
/// ``ContinuousQ`` (the paper's method) and ``TabularQ`` (standard Q-learning, its baseline).
#[pyclass(name = "QLearner", module = "cvq._core", subclass, frozen)]
pub struct PyLearner {
    inner: Mutex<AnyLearner>,
    /// State and action dimensions, fixed at construction: read without taking the lock.
    n: usize,
    m: usize,
}

impl PyLearner {
    fn lock(&self) -> MutexGuard<'_, AnyLearner> {
        // No core code panics while holding the lock, so a poisoned lock still holds a whole table.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn dims(&self) -> (usize, usize) {
        (self.n, self.m)
    }

    fn with_detached<T: Send>(
        &self,
        py: Python<'_>,
        big: bool,
        f: impl FnOnce(&mut AnyLearner) -> T + Send,
    ) -> T {
        if big {
            py.detach(|| f(&mut self.lock()))
        } else {
            f(&mut self.lock())
        }
    }

    fn build(
        kind: &str,
        state_grid: &PyGrid,
        action_grid: &PyGrid,
        alpha: f64,
        gamma: f64,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let seed = seed_arg(seed, "seed")?;
        let (state, action) = (state_grid.inner.clone(), action_grid.inner.clone());
        let learner = match kind {
            "ContinuousQ" => {
                AnyLearner::Continuous(ContinuousQ::new(state, action, alpha, gamma, seed)?)
            }
            _ => AnyLearner::Tabular(TabularQ::new(state, action, alpha, gamma, seed)?),
        };
        let (n, m) = (
            learner.table().state_grid().ndim(),
            learner.table().action_grid().ndim(),
        );
        Ok(PyLearner {
            inner: Mutex::new(learner),
            n,
            m,
        })
    }

    fn transitions_from<'py>(
        &self,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        r: &Bound<'py, PyAny>,
        x_next: &Bound<'py, PyAny>,
        terminal: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<OwnedTransitions> {
        let (n, m) = self.dims();
        let (xs, b) = rows(x, "x", n)?;
        let (us, _) = rows(u, "u", m)?;
        let (rs, _) = rows(r, "r", 1)?;
        let (xns, _) = rows(x_next, "x_next", n)?;
        let ts = flags(terminal, b)?;
        Ok(OwnedTransitions {
            x: xs,
            u: us,
            r: rs,
            x_next: xns,
            terminal: ts,
        })
    }
}

#[pymethods]
impl PyLearner {
    /// The grid of representative states.
    #[getter]
    fn state_grid(&self) -> PyGrid {
        PyGrid {
            inner: self.lock().table().state_grid().clone(),
        }
    }

    /// The grid of representative actions.
    #[getter]
    fn action_grid(&self) -> PyGrid {
        PyGrid {
            inner: self.lock().table().action_grid().clone(),
        }
    }

    /// The learning rate alpha, in (0, 1].
    #[getter]
    fn alpha(&self) -> f64 {
        self.lock().table().alpha()
    }

    #[setter]
    fn set_alpha(&self, alpha: f64) -> PyResult<()> {
        Ok(self.lock().table_mut().set_alpha(alpha)?)
    }

    /// The discount factor gamma, in [0, 1).
    #[getter]
    fn gamma(&self) -> f64 {
        self.lock().table().gamma()
    }

    #[setter]
    fn set_gamma(&self, gamma: f64) -> PyResult<()> {
        Ok(self.lock().table_mut().set_gamma(gamma)?)
    }

    /// The table Q_ij as an (N, M) array (a copy); assign an array of the same shape to replace it.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (data, n, m) = {
            let l = self.lock();
            (
                l.table().q().to_vec(),
                l.table().state_grid().len(),
                l.table().width(),
            )
        };
        out_rows(py, data, Some(n), m)
    }

    #[setter]
    fn set_q(&self, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let f = floats(value, "q")?;
        let mut l = self.lock();
        let want = [l.table().state_grid().len(), l.table().width()];
        if f.shape.as_slice() != want {
            return Err(PyValueError::new_err(format!(
                "q: expected shape ({}, {}), got {}",
                want[0],
                want[1],
                shape_str(&f.shape)
            )));
        }
        Ok(l.table_mut().set_q(&f.data)?)
    }

    /// argmax_j Q_ij for every representative state i (ties to the lowest j), an (N,) int64
    /// array: the greedy policy on the representative states, e.g. to see when it stops changing.
    fn greedy_indices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let best: Vec<i64> = self
            .lock()
            .table()
            .best()
            .iter()
            .map(|&b| b as i64)
            .collect();
        best.into_pyarray(py)
    }

    /// Q(x, u): eq. (5) for ContinuousQ, Q(s, a) of the nearest vertices for TabularQ. One
    /// pair gives a float; (B, n) and (B, m) batches give a (B,) array.
    fn q_value<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (n, m) = self.dims();
        let (xs, b) = points(x, "x", n)?;
        let (us, bu) = points(u, "u", m)?;
        if b != bu {
            return Err(PyValueError::new_err(format!(
                "u: x and u must both be single points or both batches of the same length, got {} and {}",
                batch_str(b), batch_str(bu)
            )));
        }
        let out = self.with_detached(py, b.unwrap_or(0) >= DETACH_AT, |l| {
            l.q_value_batch(&xs, &us)
        })?;
        out_scalars(py, out, b)
    }

    /// maxQ at x, eq. (8): the value of the greedy contribution vector of eq. (6) (TabularQ:
    /// max_j Q(s, j)). A float for one state, a (B,) array for a batch.
    fn max_q<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (n, _) = self.dims();
        let (xs, b) = points(x, "x", n)?;
        let out = self.with_detached(py, b.unwrap_or(0) >= DETACH_AT, |l| l.max_q_batch(&xs))?;
        out_scalars(py, out, b)
    }

    /// The optimal action contribution vector of eq. (6), (M,) or (B, M): w^{x*} = sum_i w_i^x
    /// e(argmax_j Q_ij), ties to the lowest action index (TabularQ: one-hot at the nearest state's best).
    fn greedy_contribution<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (n, _) = self.dims();
        let (xs, b) = points(x, "x", n)?;
        let width = self.lock().table().width();
        let out = self.with_detached(py, b.unwrap_or(0) >= DETACH_AT, |l| {
            l.greedy_contribution_batch(&xs)
        })?;
        out_rows(py, out, b, width)
    }

    /// The greedy continuous motor command of eq. (7), u* = sum_j w_j^{x*} u^j: (m,) or (B, m).
    /// TabularQ gives the representative action of argmax_j Q(s, j).
    fn greedy_action<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (n, m) = self.dims();
        let (xs, b) = points(x, "x", n)?;
        let out = self.with_detached(py, b.unwrap_or(0) >= DETACH_AT, |l| {
            l.greedy_action_batch(&xs)
        })?;
        out_rows(py, out, b, m)
    }

    /// Learns one transition: eq. (9) for ContinuousQ (every Q_ij moves toward the same target
    /// r + gamma maxQ(x_next), computed before the update), eq. (1) for TabularQ. A terminal
    /// transition bootstraps nothing. Returns the TD error, target - Q(x, u) before the update.
    #[pyo3(signature = (x, u, r, x_next, terminal = false))]
    fn update(
        &self,
        x: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
        r: f64,
        x_next: &Bound<'_, PyAny>,
        terminal: bool,
    ) -> PyResult<f64> {
        let (n, m) = self.dims();
        let (xs, b) = points(x, "x", n)?;
        let (us, bu) = points(u, "u", m)?;
        let (xns, bn) = points(x_next, "x_next", n)?;
        for (arg, batch) in [("x", b), ("u", bu), ("x_next", bn)] {
            if batch.is_some() {
                return Err(PyValueError::new_err(format!(
                    "{}: update takes one transition; use update_batch for a batch",
                    arg
                )));
            }
        }
        Ok(self.lock().update(&xs, &us, r, &xns, terminal)?)
    }

    /// The updates of a batch of transitions, applied in order with the interpreter detached.
    /// ``x``, ``x_next``: (B, n); ``u``: (B, m); ``r``: (B,); ``terminal``: (B,) bools or None.
    /// Every row is checked before any is learned. Returns the (B,) TD errors.
    #[pyo3(signature = (x, u, r, x_next, terminal = None))]
    fn update_batch<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        r: &Bound<'py, PyAny>,
        x_next: &Bound<'py, PyAny>,
        terminal: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let owned = self.transitions_from(x, u, r, x_next, terminal)?;
        let t = owned.view();
        let td = self.with_detached(py, true, |l| l.update_batch(t))?;
        Ok(td.into_pyarray(py))
    }

    /// Offline replay of a fixed data set (the paper gives one set of experiences to both
    /// methods): ``epochs`` sweeps of ``update_batch``, in order, or with ``shuffle=seed`` in a
    /// fresh seeded permutation each sweep. Returns each sweep's mean absolute TD error.
    #[pyo3(signature = (x, u, r, x_next, terminal = None, epochs = 1, shuffle = None))]
    #[allow(clippy::too_many_arguments)]
    fn fit<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        r: &Bound<'py, PyAny>,
        x_next: &Bound<'py, PyAny>,
        terminal: Option<&Bound<'py, PyAny>>,
        epochs: i64,
        shuffle: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let epochs = count_arg(epochs, "epochs")?;
        let shuffle = seed_arg(shuffle, "shuffle")?;
        let owned = self.transitions_from(x, u, r, x_next, terminal)?;
        let t = owned.view();
        let means = self.with_detached(py, true, |l| l.fit(t, epochs, shuffle))?;
        Ok(means.into_pyarray(py))
    }

    /// Uniform random actions in the action box from the learner's own seeded generator (the
    /// paper explores with random actions): (m,) for ``size=None``, else (size, m).
    #[pyo3(signature = (size = None))]
    fn random_action<'py>(
        &self,
        py: Python<'py>,
        size: Option<i64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = size.map(|s| count_arg(s, "size")).transpose()?;
        let mut l = self.lock();
        let m = l.table().action_grid().ndim();
        let mut out = vec![0.0; n.unwrap_or(1) * m];
        for row in out.chunks_exact_mut(m) {
            l.table_mut().random_action_into(row);
        }
        drop(l);
        out_rows(py, out, n, m)
    }

    /// The exploration generator's state (four 64-bit words), for exact save and restore.
    #[getter]
    fn rng_state(&self) -> Vec<u64> {
        self.lock().table().rng_state().to_vec()
    }

    #[setter]
    fn set_rng_state(&self, s: &Bound<'_, PyAny>) -> PyResult<()> {
        let bad = || PyValueError::new_err("rng_state: expected 4 whole numbers in [0, 2**64)");
        let words: Vec<u64> = s
            .try_iter()
            .map_err(|_| bad())?
            .map(|w| w.and_then(|w| w.extract::<u64>()).map_err(|_| bad()))
            .collect::<PyResult<_>>()?;
        let words: [u64; 4] = words.try_into().map_err(|_| bad())?;
        Ok(self.lock().table_mut().set_rng_state(words)?)
    }

    /// Writes the learner to ``path`` (a .npz archive; see ``cvq.load``).
    fn save(slf: &Bound<'_, Self>, path: &Bound<'_, PyAny>) -> PyResult<()> {
        slf.py()
            .import("cvq._persist")?
            .call_method1("save_learner", (slf, path))?;
        Ok(())
    }

    /// Reads a learner written by ``save``; the file must hold this class.
    #[classmethod]
    fn load<'py>(
        cls: &Bound<'py, PyType>,
        path: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        cls.py()
            .import("cvq._persist")?
            .call_method1("load_learner", (path, cls))
    }

    /// The table and the generator state, for pickling.
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("q", self.q(py)?)?;
        d.set_item("rng_state", self.rng_state())?;
        Ok(d)
    }

    /// Restores what ``__getstate__`` returned.
    fn __setstate__(&self, state: &Bound<'_, PyDict>) -> PyResult<()> {
        let q = state
            .get_item("q")?
            .ok_or_else(|| PyValueError::new_err("state: missing 'q'"))?;
        let rng = state
            .get_item("rng_state")?
            .ok_or_else(|| PyValueError::new_err("state: missing 'rng_state'"))?;
        self.set_q(&q)?;
        self.set_rng_state(&rng)
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let py = slf.py();
        let me = slf.get();
        let args = (
            me.state_grid(),
            me.action_grid(),
            me.alpha(),
            me.gamma(),
            0u64,
        )
            .into_pyobject(py)?;
        Ok((slf.get_type().into_any(), args, me.__getstate__(py)?))
    }

    fn __repr__(&self) -> String {
        let l = self.lock();
        let t = l.table();
        format!(
            "{}(state_grid={} vertices {:?}, action_grid={} vertices {:?}, alpha={}, gamma={})",
            self.kind_of(&l),
            t.state_grid().len(),
            t.state_grid().shape(),
            t.width(),
            t.action_grid().shape(),
            t.alpha(),
            t.gamma()
        )
    }
}

impl PyLearner {
    fn kind_of(&self, l: &AnyLearner) -> &'static str {
        match l {
            AnyLearner::Continuous(_) => "ContinuousQ",
            AnyLearner::Tabular(_) => "TabularQ",
        }
    }
}

/// Continuous valued Q-learning (Takahashi, Takeda and Asada, 1999), section 3.2.
///
/// States and actions are represented by contribution vectors over representative states and
/// actions (eq. 2-4); Q(x, u) = sum_ij w_i^x w_j^u Q_ij (eq. 5); the greedy action is the
/// contribution-weighted mix of each representative state's best representative action
/// (eq. 6-7); maxQ is eq. (8); one transition moves every contributing Q_ij (eq. 9).
///
/// Args:
///     state_grid: representative states (``cvq.Grid``, n axes).
///     action_grid: representative actions (``cvq.Grid``, m axes).
///     alpha: learning rate in (0, 1]; the paper uses 0.2.
///     gamma: discount factor in [0, 1); the paper uses 0.9.
///     seed: seed of the exploration generator (``random_action``, ``fit(shuffle=)`` is separate);
///         None draws one from the operating system.
#[pyclass(name = "ContinuousQ", module = "cvq._core", extends = PyLearner, frozen)]
pub struct PyContinuousQ;

#[pymethods]
impl PyContinuousQ {
    #[new]
    #[pyo3(signature = (state_grid, action_grid, alpha = 0.2, gamma = 0.9, seed = None))]
    fn new(
        state_grid: PyRef<'_, PyGrid>,
        action_grid: PyRef<'_, PyGrid>,
        alpha: f64,
        gamma: f64,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let base = PyLearner::build("ContinuousQ", &state_grid, &action_grid, alpha, gamma, seed)?;
        Ok(PyClassInitializer::from(base).add_subclass(PyContinuousQ))
    }
}

/// Standard one-step Q-learning (eq. 1) on the same grids, the paper's baseline.
///
/// A state or action is quantized to its nearest representative (the vertex with the largest
/// contribution value, ties to the lowest index); the greedy action is the representative
/// action of argmax_j Q(s, j). The interface is that of ``ContinuousQ``.
///
/// Args:
///     state_grid: representative states (``cvq.Grid``).
///     action_grid: representative actions (``cvq.Grid``).
///     alpha: learning rate in (0, 1].
///     gamma: discount factor in [0, 1).
///     seed: seed of the exploration generator; None draws one from the operating system.
#[pyclass(name = "TabularQ", module = "cvq._core", extends = PyLearner, frozen)]
pub struct PyTabularQ;

#[pymethods]
impl PyTabularQ {
    #[new]
    #[pyo3(signature = (state_grid, action_grid, alpha = 0.2, gamma = 0.9, seed = None))]
    fn new(
        state_grid: PyRef<'_, PyGrid>,
        action_grid: PyRef<'_, PyGrid>,
        alpha: f64,
        gamma: f64,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let base = PyLearner::build("TabularQ", &state_grid, &action_grid, alpha, gamma, seed)?;
        Ok(PyClassInitializer::from(base).add_subclass(PyTabularQ))
    }
}

/// The paper's "time to update" (section 3.3): fed the state at every camera frame, it says
/// when the learner should apply eq. (9).
///
/// It fires (``step`` returns True) when the contribution value of the dominant representative
/// state (the vertex with the largest contribution) passes its maximum along the trajectory:
/// online, when it has fallen more than ``hysteresis`` below its running maximum while the
/// same vertex stays dominant; at most once per dominance period and, unless
/// ``same_vertex=True``, only at a vertex other than the one of the last update (the quantized
/// state must have changed). It also fires when ``timeout`` frames have passed without an
/// update ("the situation doesn't change for a specific period"), and always on a terminal
/// frame (goal, ball lost). After each firing the timing re-anchors at the current state.
/// An experience is then (x at the last update, the action held since, the reward, x now,
/// terminal).
///
/// Args:
///     state_grid: the representative states (``cvq.Grid``) whose contribution values are watched.
///     timeout: frames without an update after which it fires anyway (>= 1).
///     hysteresis: how far (in contribution value, 0..1) the dominant contribution must fall
///         below its maximum to count as a peak; absorbs sensor noise.
///     same_vertex: also count a peak at the vertex of the last update.
#[pyclass(name = "UpdateTiming", module = "cvq._core", frozen)]
pub struct PyUpdateTiming {
    grid: Grid,
    inner: Mutex<UpdateTiming>,
}

impl PyUpdateTiming {
    fn lock(&self) -> MutexGuard<'_, UpdateTiming> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn state(&self, x: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        let (xs, b) = points(x, "x", self.grid.ndim())?;
        if b.is_some() {
            return Err(PyValueError::new_err("x: expected one state, got a batch"));
        }
        self.grid.check_point("x", &xs)?;
        Ok(xs)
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
        let timeout = count_arg(timeout, "timeout")?;
        Ok(PyUpdateTiming {
            grid: state_grid.inner.clone(),
            inner: Mutex::new(UpdateTiming::new(timeout, hysteresis, same_vertex)?),
        })
    }

    /// Starts an episode: ``x`` counts as the state at the last update.
    fn reset(&self, x: &Bound<'_, PyAny>) -> PyResult<()> {
        let x = self.state(x)?;
        self.lock().reset(&self.grid, &x);
        Ok(())
    }

    /// Feeds one camera frame's state; True means "update now" (the timing then re-anchors at
    /// ``x``). Called before any ``reset``, it starts the episode at ``x`` as ``reset`` would.
    #[pyo3(signature = (x, terminal = false))]
    fn step(&self, x: &Bound<'_, PyAny>, terminal: bool) -> PyResult<bool> {
        let x = self.state(x)?;
        Ok(self.lock().step(&self.grid, &x, terminal).is_some())
    }

    /// Why the last ``step`` fired: "peak", "timeout", "terminal", or None if it did not.
    #[getter]
    fn reason(&self) -> Option<&'static str> {
        self.lock().last_reason().map(|r| r.as_str())
    }

    /// Frames since the last update (0 right after one).
    #[getter]
    fn frames_since_update(&self) -> usize {
        self.lock().frames_since_update()
    }

    /// The dominant representative state of the last frame fed.
    #[getter]
    fn dominant_vertex(&self) -> usize {
        self.lock().dominant_vertex()
    }

    /// The dominant representative state at the last update.
    #[getter]
    fn anchor_vertex(&self) -> usize {
        self.lock().anchor_vertex()
    }

    /// Frames without an update after which the timing fires anyway.
    #[getter]
    fn timeout(&self) -> usize {
        self.lock().timeout()
    }

    /// How far the dominant contribution value must fall below its maximum to count as a peak.
    #[getter]
    fn hysteresis(&self) -> f64 {
        self.lock().hysteresis()
    }

    /// Whether a peak at the vertex of the last update also counts.
    #[getter]
    fn same_vertex(&self) -> bool {
        self.lock().same_vertex()
    }

    /// The representative states whose contribution values are watched.
    #[getter]
    fn state_grid(&self) -> PyGrid {
        PyGrid {
            inner: self.grid.clone(),
        }
    }

    /// Offline segmentation of a (T, n) trajectory with a fresh timing of these settings: the
    /// frame indices that fire. Row 0 is the reset state; the others are not terminal.
    fn fire_times<'py>(
        &self,
        py: Python<'py>,
        trajectory: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let n = self.grid.ndim();
        let (xs, _) = rows(trajectory, "trajectory", n)?;
        crate::error::check_finite("trajectory", &xs)?;
        let fired = self.lock().try_fire_times(&self.grid, &xs, n)?;
        Ok(fired
            .into_iter()
            .map(|i| i as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py))
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let me = slf.get();
        let (t, h, s) = {
            let l = me.lock();
            (l.timeout(), l.hysteresis(), l.same_vertex())
        };
        let args = (me.state_grid(), t, h, s).into_pyobject(slf.py())?;
        Ok((slf.get_type().into_any(), args))
    }

    fn __repr__(&self) -> String {
        let l = self.lock();
        format!(
            "UpdateTiming(state_grid={} vertices {:?}, timeout={}, hysteresis={}, same_vertex={})",
            self.grid.len(),
            self.grid.shape(),
            l.timeout(),
            l.hysteresis(),
            if l.same_vertex() { "True" } else { "False" }
        )
    }
}

/// The Rust core of cvq: Grid (representative states and actions, contribution values,
/// eq. 2-4), ContinuousQ (eq. 5-9), TabularQ (eq. 1) and UpdateTiming (section 3.3).
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyGrid>()?;
    m.add_class::<PyLearner>()?;
    m.add_class::<PyContinuousQ>()?;
    m.add_class::<PyTabularQ>()?;
    m.add_class::<PyUpdateTiming>()?;
    Ok(())
}
