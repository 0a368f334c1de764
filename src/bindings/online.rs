use std::sync::{Mutex, MutexGuard};

use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::PyDict;
use pyo3::IntoPyObjectExt;

use super::learner::PyLearner;
use super::memory::PyMemory;
use super::timing::PyUpdateTiming;
use super::{count_arg, Floats};
use crate::learning::online::{OnlineLoop, Schedule};
use crate::learning::pcg64::Pcg64;

/// The env's view of the library's actions: a Box's clipped to the grid's box in the space's
/// float dtype, a Discrete space's as `index + start`.
enum EnvAction {
    Box {
        low: Vec<f64>,
        high: Vec<f64>,
        single: bool,
    },
    Discrete(i64),
}

impl EnvAction {
    fn to_py<'py>(&self, py: Python<'py>, u: &[f64]) -> PyResult<Bound<'py, PyAny>> {
        match self {
            EnvAction::Discrete(start) => {
                (u[0].round_ties_even() as i64 + start).into_bound_py_any(py)
            }
            EnvAction::Box { low, high, single } => {
                let clipped = u
                    .iter()
                    .zip(low)
                    .zip(high)
                    .map(|((&v, &lo), &hi)| v.max(lo).min(hi));
                if *single {
                    PyArray1::from_iter(py, clipped.map(|v| v as f32)).into_bound_py_any(py)
                } else {
                    PyArray1::from_iter(py, clipped).into_bound_py_any(py)
                }
            }
        }
    }
}

fn bad_generator(what: &str) -> PyErr {
    PyValueError::new_err(format!(
        "generator: expected the state of numpy's PCG64 (Generator.bit_generator.state), {what}"
    ))
}

fn item<'py>(d: &Bound<'py, PyDict>, k: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(k)?
        .ok_or_else(|| bad_generator(&format!("missing {k:?}")))
}

/// numpy's `PCG64.state` dict as the core's generator.
fn generator_arg(obj: &Bound<'_, PyAny>) -> PyResult<Pcg64> {
    let d = obj.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err("generator: expected a dict (numpy's bit_generator.state)")
    })?;
    let kind: String = item(d, "bit_generator")?.extract().unwrap_or_default();
    if kind != "PCG64" {
        return Err(bad_generator(&format!("got a {kind:?} state")));
    }
    let inner = item(d, "state")?;
    let inner = inner
        .cast::<PyDict>()
        .map_err(|_| bad_generator("\"state\" is not a dict"))?;
    let int = |v: Bound<'_, PyAny>, k: &str| -> PyResult<u128> {
        v.extract::<u128>()
            .map_err(|_| bad_generator(&format!("{k:?} is not an int in [0, 2**128)")))
    };
    let uinteger = int(item(d, "uinteger")?, "uinteger")?;
    Ok(Pcg64 {
        state: int(item(inner, "state")?, "state")?,
        inc: int(item(inner, "inc")?, "inc")?,
        has_uint32: int(item(d, "has_uint32")?, "has_uint32")? != 0,
        uinteger: u32::try_from(uinteger)
            .map_err(|_| bad_generator("\"uinteger\" exceeds 32 bits"))?,
    })
}

fn probability(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<f64> {
    obj.extract::<f64>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{arg}: expected a number, got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })
}

#[doc = pydoc!("OnlineRun")]
#[pyclass(name = "OnlineRun", module = "cvq._core", frozen)]
pub struct PyOnlineRun {
    learner: Py<PyLearner>,
    memory: Option<Py<PyMemory>>,
    inner: Mutex<OnlineLoop>,
    out: EnvAction,
}

impl PyOnlineRun {
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, OnlineLoop> {
        self.inner
            .lock_py_attached(py)
            .unwrap_or_else(|e| e.into_inner())
    }

    fn action<'py>(
        &self,
        py: Python<'py>,
        u: Option<Vec<f64>>,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        u.map(|u| self.out.to_py(py, &u)).transpose()
    }
}

#[pymethods]
impl PyOnlineRun {
    #[new]
    #[pyo3(signature = (learner, total_timesteps, generator, *, timing = None, memory = None,
                        replays = None, exploration_initial_eps = None, exploration_final_eps = None,
                        exploration_fraction = None, num_timesteps = None, action_dtype = "float32",
                        action_start = 0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        learner: &Bound<'_, PyAny>,
        total_timesteps: &Bound<'_, PyAny>,
        generator: &Bound<'_, PyAny>,
        timing: Option<&Bound<'_, PyAny>>,
        memory: Option<&Bound<'_, PyAny>>,
        replays: Option<&Bound<'_, PyAny>>,
        exploration_initial_eps: Option<&Bound<'_, PyAny>>,
        exploration_final_eps: Option<&Bound<'_, PyAny>>,
        exploration_fraction: Option<&Bound<'_, PyAny>>,
        num_timesteps: Option<&Bound<'_, PyAny>>,
        action_dtype: &str,
        action_start: i64,
    ) -> PyResult<Self> {
        let learner = learner.cast::<PyLearner>().map_err(|_| {
            PyTypeError::new_err("learner: expected a cvq learner (ContinuousQ or TabularQ)")
        })?;
        let memory = match memory.filter(|m| !m.is_none()) {
            None => None,
            Some(m) => Some(
                m.cast::<PyMemory>()
                    .map_err(|_| PyTypeError::new_err("memory: expected a cvq.Memory or None"))?,
            ),
        };
        let count = |v: Option<&Bound<'_, PyAny>>, arg: &str| {
            v.filter(|v| !v.is_none())
                .map(|v| count_arg(v, arg))
                .transpose()
        };
        let replays = count(replays, "replays")?.unwrap_or(0);
        if replays > 0 && memory.is_none() {
            return Err(PyValueError::new_err("replays: needs a memory"));
        }
        let total = count(Some(total_timesteps), "total_timesteps")?.unwrap_or(0) as u64;
        let done = count(num_timesteps, "num_timesteps")?.unwrap_or(0) as u64;
        let eps = |v: Option<&Bound<'_, PyAny>>, arg: &str, default: f64| {
            v.filter(|v| !v.is_none())
                .map(|v| probability(v, arg))
                .transpose()
                .map(|p| p.unwrap_or(default))
        };
        let schedule = Schedule::new(
            eps(exploration_initial_eps, "exploration_initial_eps", 1.0)?,
            eps(exploration_final_eps, "exploration_final_eps", 0.5)?,
            eps(exploration_fraction, "exploration_fraction", 1.0)?,
            total,
        )?;
        let rng = generator_arg(generator)?;
        let l = learner.get().lock(py);
        if let Some(m) = &memory {
            PyMemory::same_dims(&m.get().lock(py), l.as_ref())?;
        }
        let rule = match timing.filter(|t| !t.is_none()) {
            None => None,
            Some(t) => {
                let t = t.cast::<PyUpdateTiming>().map_err(|_| {
                    PyTypeError::new_err("timing: expected a cvq.UpdateTiming or None")
                })?;
                let t = t.get().lock(py);
                if t.grid() != l.table().state_grid() {
                    return Err(PyValueError::new_err(
                        "timing: its state grid is not the learner's",
                    ));
                }
                Some(t.rule().clone())
            }
        };
        let g = l.table().action_grid();
        let out = if g.is_discrete() {
            EnvAction::Discrete(action_start)
        } else {
            let single = match action_dtype {
                "float32" => true,
                "float64" => false,
                other => {
                    return Err(PyValueError::new_err(format!(
                        "action_dtype: must be \"float32\" or \"float64\", got {other:?}"
                    )))
                }
            };
            EnvAction::Box {
                low: g.low(),
                high: g.high(),
                single,
            }
        };
        let inner = OnlineLoop::new(l.as_ref(), rule, rng, schedule, replays, done)?;
        drop(l);
        Ok(PyOnlineRun {
            learner: learner.clone().unbind(),
            memory: memory.map(|m| m.clone().unbind()),
            inner: Mutex::new(inner),
            out,
        })
    }

    #[doc = pydoc!("OnlineRun.start")]
    fn start<'py>(&self, observation: &Bound<'py, PyAny>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let py = observation.py();
        let f = Floats::new(observation, "observation")?;
        let u = {
            let mut run = self.lock(py);
            let l = self.learner.get().lock(py);
            let x = f
                .view()
                .point("observation", l.dims().0, "expected one observation")?;
            run.start(l.as_ref(), x)?.map(|u| u.to_vec())
        };
        self.action(py, u)
    }

    #[doc = pydoc!("OnlineRun.step")]
    fn step<'py>(
        &self,
        observation: &Bound<'py, PyAny>,
        reward: &Bound<'py, PyAny>,
        terminated: &Bound<'py, PyAny>,
        truncated: &Bound<'py, PyAny>,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        let py = observation.py();
        let f = Floats::new(observation, "observation")?;
        let r = probability(reward, "reward")?;
        let (term, trunc) = (terminated.is_truthy()?, truncated.is_truthy()?);
        let u = {
            let mut run = self.lock(py);
            let mut mem = self.memory.as_ref().map(|m| m.get().lock(py));
            let mut l = self.learner.get().lock(py);
            let x = f
                .view()
                .point("observation", l.dims().0, "expected one observation")?;
            run.step(l.as_mut(), mem.as_deref_mut(), x, r, term, trunc)?
                .map(|u| u.to_vec())
        };
        self.action(py, u)
    }

    #[doc = pydoc!("OnlineRun.num_timesteps")]
    #[getter]
    fn num_timesteps(&self, py: Python<'_>) -> u64 {
        self.lock(py).num_timesteps()
    }

    #[doc = pydoc!("OnlineRun.exploration_rate")]
    #[getter]
    fn exploration_rate(&self, py: Python<'_>) -> f64 {
        self.lock(py).exploration_rate()
    }

    #[doc = pydoc!("OnlineRun.updates")]
    #[getter]
    fn updates(&self, py: Python<'_>) -> u64 {
        self.lock(py).updates()
    }

    #[doc = pydoc!("OnlineRun.generator")]
    #[getter]
    fn generator<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = self.lock(py).rng();
        let inner = PyDict::new(py);
        inner.set_item("state", g.state)?;
        inner.set_item("inc", g.inc)?;
        let d = PyDict::new(py);
        d.set_item("bit_generator", "PCG64")?;
        d.set_item("state", inner)?;
        d.set_item("has_uint32", g.has_uint32 as i64)?;
        d.set_item("uinteger", g.uinteger)?;
        Ok(d)
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let run = self.lock(py);
        format!(
            "OnlineRun(num_timesteps={}, updates={}, exploration_rate={})",
            run.num_timesteps(),
            run.updates(),
            run.exploration_rate()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyOnlineRun>()
}
