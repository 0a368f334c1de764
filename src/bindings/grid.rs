use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple, PyType};

use super::{array_field, as_i64, damaged, field, rows_out, scalars_out, Floats};
use crate::learning::grid::{Grid, Interpolation};

fn key(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}_{name}")
    }
}

/// Writes a grid into a state dict: `<prefix>_axis_<k>` (breakpoints), `<prefix>_uniform` and
/// `<prefix>_interpolation` (its name; states without it are multilinear).
pub fn grid_state(d: &Bound<'_, PyDict>, prefix: &str, g: &Grid) -> PyResult<()> {
    d.set_item(key(prefix, "uniform"), g.is_uniform())?;
    d.set_item(key(prefix, "interpolation"), g.interpolation().name())?;
    for (k, pts) in g.axes().iter().enumerate() {
        d.set_item(
            key(prefix, &format!("axis_{k}")),
            pts.clone().into_pyarray(d.py()),
        )?;
    }
    Ok(())
}

/// Reads back what `grid_state` wrote; anything wrong is a ValueError naming the key.
pub fn grid_from_state(state: &Bound<'_, PyDict>, prefix: &str) -> PyResult<Grid> {
    let axis = |k: usize| key(prefix, &format!("axis_{k}"));
    let mut axes = Vec::new();
    while state.contains(axis(axes.len()))? {
        let k = axis(axes.len());
        axes.push(array_field(state, &k)?.view().vector(&k)?.to_vec());
    }
    if axes.is_empty() {
        return Err(PyValueError::new_err(format!(
            "{}: missing from the state",
            axis(0)
        )));
    }
    let flag = key(prefix, "uniform");
    let v = field(state, &flag)?;
    let uniform = v
        .extract::<bool>()
        .map_err(|_| damaged(&flag, "a bool", &v))?;
    let kind = key(prefix, "interpolation");
    let interpolation = match state.get_item(&kind)? {
        None => Interpolation::Multilinear, // a state without the field holds a multilinear grid
        Some(v) => {
            let name: String = v
                .extract()
                .map_err(|_| damaged(&kind, "an interpolation name", &v))?;
            match name.as_str() {
                "discrete" => Interpolation::Discrete,
                other => Interpolation::parse(other)
                    .map_err(|e| PyValueError::new_err(format!("{kind}: {}", e.msg)))?,
            }
        }
    };
    Ok(Grid::restore(axes, uniform, interpolation)?)
}

fn interpolation_arg(name: &str) -> PyResult<Interpolation> {
    Ok(Interpolation::parse(name)?)
}

#[doc = pydoc!("Grid")]
#[pyclass(name = "Grid", module = "cvq._core", frozen)]
#[derive(Clone)]
pub struct PyGrid {
    pub inner: Grid,
}

impl From<Grid> for PyGrid {
    fn from(inner: Grid) -> Self {
        PyGrid { inner }
    }
}

#[pymethods]
impl PyGrid {
    #[new]
    #[pyo3(signature = (low, high, num, *, interpolation = "multilinear"))]
    fn new(
        low: &Bound<'_, PyAny>,
        high: &Bound<'_, PyAny>,
        num: &Bound<'_, PyAny>,
        interpolation: &str,
    ) -> PyResult<Self> {
        let kind = interpolation_arg(interpolation)?;
        let (lo, hi, n) = (
            Floats::new(low, "low")?,
            Floats::new(high, "high")?,
            Floats::new(num, "num")?,
        );
        let g = Grid::from_arrays(lo.view(), hi.view(), n.view())?;
        Ok(g.with_interpolation(kind)?.into())
    }

    #[doc = pydoc!("Grid.from_points")]
    #[classmethod]
    #[pyo3(signature = (points, *, interpolation = "multilinear"))]
    fn from_points(
        _cls: &Bound<'_, PyType>,
        points: &Bound<'_, PyAny>,
        interpolation: &str,
    ) -> PyResult<Self> {
        let kind = interpolation_arg(interpolation)?;
        let axes = points
            .try_iter()?
            .map(|item| Floats::new(&item?, "points"))
            .collect::<PyResult<Vec<_>>>()?;
        let views: Vec<_> = axes.iter().map(Floats::view).collect();
        Ok(Grid::from_point_arrays(&views)?
            .with_interpolation(kind)?
            .into())
    }

    #[doc = pydoc!("Grid.discrete")]
    #[classmethod]
    fn discrete(_cls: &Bound<'_, PyType>, n: &Bound<'_, PyAny>) -> PyResult<Self> {
        let count = super::count_arg(n, "n")?;
        Ok(Grid::discrete(count)?.into())
    }

    #[doc = pydoc!("Grid.interpolation")]
    #[getter]
    fn interpolation(&self) -> &'static str {
        self.inner.interpolation().name()
    }

    #[doc = pydoc!("Grid.is_discrete")]
    #[getter]
    fn is_discrete(&self) -> bool {
        self.inner.is_discrete()
    }

    #[doc = pydoc!("Grid.ndim")]
    #[getter]
    fn ndim(&self) -> usize {
        self.inner.ndim()
    }

    #[doc = pydoc!("Grid.shape")]
    #[getter]
    fn shape<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.inner.shape())
    }

    #[doc = pydoc!("Grid.low")]
    #[getter]
    fn low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.low().into_pyarray(py)
    }

    #[doc = pydoc!("Grid.high")]
    #[getter]
    fn high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.high().into_pyarray(py)
    }

    #[doc = pydoc!("Grid.points")]
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(
            py,
            self.inner.axes().iter().map(|a| a.clone().into_pyarray(py)),
        )
    }

    #[doc = pydoc!("Grid.is_uniform")]
    #[getter]
    fn is_uniform(&self) -> bool {
        self.inner.is_uniform()
    }

    #[doc = pydoc!("Grid.vertices")]
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (n, len) = (self.inner.ndim(), self.inner.len());
        rows_out(
            py,
            self.inner.vertices(),
            crate::input::Layout::Batch(len),
            n,
        )
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    #[doc = pydoc!("Grid.weights")]
    fn weights<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let (idx, w, layout) = self.inner.weights_of(Floats::new(x, "x")?.view())?;
        let c = self.inner.contributions();
        Ok((
            rows_out(py, as_i64(idx), layout, c)?,
            rows_out(py, w, layout, c)?,
        ))
    }

    #[doc = pydoc!("Grid.dense_weights")]
    fn dense_weights<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (w, layout) = self.inner.dense_weights_of(Floats::new(x, "x")?.view())?;
        rows_out(py, w, layout, self.inner.len())
    }

    #[doc = pydoc!("Grid.nearest")]
    fn nearest<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (found, layout) = self.inner.nearest_of(Floats::new(x, "x")?.view())?;
        scalars_out(py, as_i64(found), layout)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyGrid>()
            .map(|o| {
                let o = &o.get().inner;
                o.axes() == self.inner.axes() && o.interpolation() == self.inner.interpolation()
            })
            .unwrap_or(false)
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.inner.interpolation().hash(&mut h);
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
        let kind = match g.interpolation() {
            Interpolation::Multilinear => String::new(),
            Interpolation::Simplex => ", interpolation=\"simplex\"".into(),
            Interpolation::Discrete => return format!("Grid.discrete({})", g.len()),
        };
        if g.is_uniform() {
            format!(
                "Grid(low={}, high={}, num={:?}{kind})",
                g6_list(&g.low()),
                g6_list(&g.high()),
                g.shape()
            )
        } else {
            let axes: Vec<String> = g.axes().iter().map(|a| g6_list(a)).collect();
            format!("Grid.from_points([{}]{kind})", axes.join(", "))
        }
    }

    #[doc = pydoc!("Grid.__getstate__")]
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        grid_state(&d, "", &self.inner)?;
        Ok(d)
    }

    #[doc = pydoc!("Grid.from_state")]
    #[classmethod]
    fn from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let state = super::state_dict(state)?;
        Ok(grid_from_state(state, "")?.into())
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        super::reduce_via_from_state(slf, slf.get().__getstate__(slf.py())?)
    }
}

/// A value as Python's `"%.6g" % v` prints it: reprs are for reading, and a grid built from
/// float32 input would otherwise print its float32 noise (-1.2000000476837158). Display only:
/// the grid keeps the float64 values it was given.
pub fn g6(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 {
            (if v.is_sign_negative() { "-0" } else { "0" }).into()
        } else {
            format!("{v}")
        };
    }
    let sci = format!("{:.5e}", v); // the rounding to 6 significant digits decides the exponent
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let trim = |s: &str| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if (-4..6).contains(&exp) {
        trim(&format!("{:.*}", (5 - exp) as usize, v))
    } else {
        let sign = if exp < 0 { '-' } else { '+' };
        format!("{}e{}{:02}", trim(mantissa), sign, exp.abs())
    }
}

fn g6_list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|&v| g6(v)).collect();
    format!("[{}]", items.join(", "))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGrid>()
}

#[cfg(test)]
mod tests {
    use super::g6;

    #[test]
    fn g6_prints_as_python_percent_g() {
        // Expected strings are Python's "%.6g" % v.
        for (v, want) in [
            (-1.2000000476837158, "-1.2"),
            (256.0, "256"),
            (0.0, "0"),
            (-0.0, "-0"),
            (1e-7, "1e-07"),
            (123456789.0, "1.23457e+08"),
            (999999.5, "1e+06"),
            (0.0001, "0.0001"),
            (0.00012345678, "0.000123457"),
            (0.1 + 0.2, "0.3"),
            (-3.0, "-3"),
            (12.5, "12.5"),
        ] {
            assert_eq!(g6(v), want, "{v}");
        }
    }
}
