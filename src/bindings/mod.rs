//! The Python face of the core, `cvq._core`: converts arrays and errors, nothing else. The
//! core validates every input; the docstrings come from `python/cvq/_core.pyi` (see build.rs).

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use pyo3::IntoPyObjectExt;

use crate::error::CoreError;
use crate::input::{ArrayRef, Layout};

/// The docstring of a `cvq._core` item, as written in the stub.
macro_rules! pydoc {
    ($name:literal) => {
        include_str!(concat!(env!("OUT_DIR"), "/pydoc/", $name, ".txt"))
    };
}

mod camera;
mod grid;
mod learner;
mod memory;
mod online;
mod refine;
mod timing;

pyo3::create_exception!(
    cvq._core,
    ArgumentError,
    PyValueError,
    pydoc!("ArgumentError")
);

/// A rejected argument becomes an `ArgumentError` (a ValueError) whose message starts with the
/// argument's name and whose `arg` attribute is that name.
impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> PyErr {
        Python::attach(|py| {
            let err = ArgumentError::new_err(e.to_string());
            // setattr on a fresh exception instance cannot fail in practice; the message
            // still names the argument if it did.
            let _ = err.value(py).setattr("arg", e.arg.as_str());
            err
        })
    }
}

/// A user's array as float64: borrowed when it already is contiguous float64, else copied.
pub struct Floats<'py> {
    array: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    copy: Option<Vec<f64>>,
}

impl<'py> Floats<'py> {
    pub fn new(obj: &Bound<'py, PyAny>, arg: &str) -> PyResult<Self> {
        let not_numbers = || {
            let ty = obj
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "?".into());
            PyTypeError::new_err(format!("{arg}: expected an array of numbers, got {ty}"))
        };
        if obj.is_none() {
            return Err(not_numbers());
        }
        let array = obj
            .extract::<PyArrayLikeDyn<'py, f64, AllowTypeChange>>()
            .map_err(|_| not_numbers())?;
        // as_slice also accepts Fortran order, whose memory is not in C order: copy that too.
        let copy = match (array.is_c_contiguous(), array.as_slice()) {
            (true, Ok(_)) => None,
            _ => Some(array.as_array().iter().copied().collect()),
        };
        Ok(Floats { array, copy })
    }

    pub fn view(&self) -> ArrayRef<'_> {
        let data = match &self.copy {
            Some(c) => c.as_slice(),
            // C-contiguous in `new`, and an array cannot change layout since.
            None => self.array.as_slice().unwrap_or(&[]),
        };
        ArrayRef::new(data, self.array.shape())
    }

    /// The leading length of a 2-D array (a batch), else 0.
    pub fn batch_len(&self) -> usize {
        match self.array.shape() {
            [b, _] => *b,
            _ => 0,
        }
    }

    /// An owned copy, for work done with the interpreter detached (another Python thread
    /// could write to the caller's array meanwhile).
    pub fn owned(&self) -> Owned {
        let v = self.view();
        Owned {
            data: v.data.to_vec(),
            shape: v.shape.to_vec(),
        }
    }
}

/// An owned array with its shape.
pub struct Owned {
    data: Vec<f64>,
    shape: Vec<usize>,
}

impl Owned {
    pub fn view(&self) -> ArrayRef<'_> {
        ArrayRef::new(&self.data, &self.shape)
    }
}

/// Reads a field of a saved state; anything wrong with it is a ValueError naming it.
pub fn field<'py>(state: &Bound<'py, PyDict>, key: &str) -> PyResult<Bound<'py, PyAny>> {
    state
        .get_item(key)?
        .ok_or_else(|| PyValueError::new_err(format!("{key}: missing from the state")))
}

/// The dict a `from_state` classmethod was given.
pub fn state_dict<'a, 'py>(state: &'a Bound<'py, PyAny>) -> PyResult<&'a Bound<'py, PyDict>> {
    state
        .cast::<PyDict>()
        .map_err(|_| PyValueError::new_err("state: expected the dict that __getstate__ returns"))
}

pub fn damaged(key: &str, what: &str, v: &Bound<'_, PyAny>) -> PyErr {
    let shown = v.repr().map(|r| r.to_string()).unwrap_or_default();
    PyValueError::new_err(format!("{key}: expected {what}, got {shown}"))
}

pub fn number_field(state: &Bound<'_, PyDict>, key: &str) -> PyResult<f64> {
    let v = field(state, key)?;
    v.extract::<f64>().map_err(|_| damaged(key, "a number", &v))
}

pub fn array_field<'py>(state: &Bound<'py, PyDict>, key: &str) -> PyResult<Floats<'py>> {
    let v = field(state, key)?;
    Floats::new(&v, key).map_err(|_| damaged(key, "an array of numbers", &v))
}

/// Batches at least this long are computed with the interpreter detached.
pub const DETACH_AT: usize = 256;

/// `data` (C order) as a numpy array of `shape`.
pub fn array_out<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| PyValueError::new_err(e.to_string()))?
        .into_pyarray(py)
        .into_bound_py_any(py)
}

/// Rows of `width` values: `(width,)` for one point, `(B, width)` for a batch.
pub fn rows_out<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    layout: Layout,
    width: usize,
) -> PyResult<Bound<'py, PyAny>> {
    match layout {
        Layout::One => data.into_pyarray(py).into_bound_py_any(py),
        Layout::Batch(b) => array_out(py, data, &[b, width]),
    }
}

/// One value per point: a Python scalar for one point, a `(B,)` array for a batch.
pub fn scalars_out<'py, T>(
    py: Python<'py>,
    data: Vec<T>,
    layout: Layout,
) -> PyResult<Bound<'py, PyAny>>
where
    T: numpy::Element + for<'a> IntoPyObject<'a> + Copy,
{
    match layout {
        Layout::One => data[0].into_bound_py_any(py),
        Layout::Batch(_) => data.into_pyarray(py).into_bound_py_any(py),
    }
}

/// `__reduce__` of a class rebuilt by its `from_state` classmethod from its `__getstate__` dict,
/// so that pickle and copy go through the same state as the `.npz` files.
pub fn reduce_via_from_state<'py, T: pyo3::PyClass>(
    slf: &Bound<'py, T>,
    state: Bound<'py, PyDict>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
    Ok((
        slf.as_any().get_type().getattr("from_state")?,
        PyTuple::new(slf.py(), [state])?,
    ))
}

/// Indices as numpy's int64.
pub fn as_i64(v: Vec<usize>) -> Vec<i64> {
    v.into_iter().map(|i| i as i64).collect()
}

/// Reads a count, a whole number >= 0 (an int, not a float or a bool).
pub fn count_arg(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<usize> {
    if obj.is_instance_of::<pyo3::types::PyBool>() || !obj.hasattr("__index__")? {
        return Err(PyTypeError::new_err(format!(
            "{}: expected an int, got {}",
            arg,
            obj.get_type().name()?
        )));
    }
    let v: i64 = obj
        .extract()
        .map_err(|_| PyValueError::new_err(format!("{}: out of range, got {}", arg, obj)))?;
    Ok(crate::input::check_count(arg, v)?)
}

/// Reads an optional seed, a whole number in [0, 2**64).
pub fn seed_arg(obj: Option<&Bound<'_, PyAny>>, arg: &str) -> PyResult<Option<u64>> {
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

#[pymodule]
#[pyo3(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.setattr("__doc__", pydoc!("module"))?;
    m.add("ArgumentError", m.py().get_type::<ArgumentError>())?;
    grid::register(m)?;
    learner::register(m)?;
    memory::register(m)?;
    online::register(m)?;
    timing::register(m)?;
    camera::register(m)?;
    refine::register(m)?;
    Ok(())
}
