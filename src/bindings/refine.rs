//! `cvq._core.discontinuities`, `refine_grid`, `transfer_table`, `cell_counts` and
//! `check_refinement`: conversions of arrays and errors only, the method lives in
//! `crate::learning::refine`. The docstrings come from `python/cvq/_core.pyi`.

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::grid::PyGrid;
use super::{array_out, as_i64, Floats};
use crate::learning::refine::{self, Cause, RefineOptions, TableView};

#[doc = pydoc!("discontinuities")]
#[pyfunction]
fn discontinuities<'py>(
    py: Python<'py>,
    state_grid: &Bound<'py, PyGrid>,
    q: &Bound<'py, PyAny>,
    actions: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let grid = &state_grid.get().inner;
    let (q, actions) = (Floats::new(q, "q")?, Floats::new(actions, "actions")?);
    let d = refine::discontinuities(
        grid,
        &TableView::from_arrays(grid, q.view(), actions.view())?,
    );
    let out = PyDict::new(py);
    out.set_item("best", as_i64(d.best).into_pyarray(py))?;
    out.set_item("gap", d.gap.into_pyarray(py))?;
    let column = |f: fn(&refine::Edge) -> usize| as_i64(d.edges.iter().map(f).collect());
    out.set_item("axis", column(|e| e.axis).into_pyarray(py))?;
    out.set_item("lower", column(|e| e.lower).into_pyarray(py))?;
    out.set_item("upper", column(|e| e.upper).into_pyarray(py))?;
    let values = |f: fn(&refine::Edge) -> f64| d.edges.iter().map(f).collect::<Vec<f64>>();
    out.set_item("distance", values(|e| e.distance).into_pyarray(py))?;
    out.set_item("crossing", values(|e| e.crossing).into_pyarray(py))?;
    Ok(out)
}

#[doc = pydoc!("refine_grid")]
#[pyfunction]
#[pyo3(signature = (state_grid, q, actions, data, threshold, min_experiences, max_vertices))]
#[allow(clippy::too_many_arguments)]
fn refine_grid<'py>(
    py: Python<'py>,
    state_grid: &Bound<'py, PyGrid>,
    q: &Bound<'py, PyAny>,
    actions: &Bound<'py, PyAny>,
    data: &Bound<'py, PyAny>,
    threshold: f64,
    min_experiences: i64,
    max_vertices: i64,
) -> PyResult<(PyGrid, Bound<'py, PyDict>)> {
    let grid = &state_grid.get().inner;
    let opts = RefineOptions::new(threshold, min_experiences, max_vertices)?;
    let (q, actions, data) = (
        Floats::new(q, "q")?.owned(),
        Floats::new(actions, "actions")?.owned(),
        Floats::new(data, "data")?.owned(),
    );
    let r = py.detach(|| {
        let table = TableView::from_arrays(grid, q.view(), actions.view())?;
        refine::refine(
            grid,
            &table,
            refine::data_from_array(grid, data.view())?,
            &opts,
        )
    })?;
    let report = PyDict::new(py);
    let insertions = r
        .insertions
        .iter()
        .map(|ins| {
            let d = PyDict::new(py);
            d.set_item("axis", ins.axis)?;
            d.set_item("position", ins.position)?;
            d.set_item("fraction", ins.fraction)?;
            match ins.cause {
                Cause::Spike { vertex } => {
                    d.set_item("cause", "spike")?;
                    d.set_item("vertex", vertex)?;
                }
                Cause::Edge { lower, upper } => {
                    d.set_item("cause", "edge")?;
                    d.set_item("lower", lower)?;
                    d.set_item("upper", upper)?;
                }
            }
            Ok(d)
        })
        .collect::<PyResult<Vec<_>>>()?;
    report.set_item("insertions", insertions)?;
    report.set_item("discontinuous_edges", r.discontinuous_edges)?;
    report.set_item("spikes", r.spikes)?;
    Ok((r.grid.into(), report))
}

#[doc = pydoc!("transfer_table")]
#[pyfunction]
fn transfer_table<'py>(
    py: Python<'py>,
    old_grid: &Bound<'py, PyGrid>,
    q: &Bound<'py, PyAny>,
    new_grid: &Bound<'py, PyGrid>,
) -> PyResult<Bound<'py, PyAny>> {
    let (old, new) = (&old_grid.get().inner, &new_grid.get().inner);
    let q = Floats::new(q, "q")?;
    let (table, m) = refine::transfer_array(old, q.view(), new)?;
    array_out(py, table, &[new.len(), m])
}

#[doc = pydoc!("cell_counts")]
#[pyfunction]
fn cell_counts<'py>(
    py: Python<'py>,
    state_grid: &Bound<'py, PyGrid>,
    data: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let grid = &state_grid.get().inner;
    let data = Floats::new(data, "data")?;
    let counts = refine::cell_counts(grid, refine::data_from_array(grid, data.view())?)?;
    let cells: Vec<usize> = grid.shape().iter().map(|s| s - 1).collect();
    array_out(py, as_i64(counts), &cells)
}

#[doc = pydoc!("check_refinement")]
#[pyfunction]
fn check_refinement(
    state_grid: &Bound<'_, PyGrid>,
    data: &Bound<'_, PyAny>,
    threshold: f64,
    min_experiences: i64,
    max_vertices: i64,
) -> PyResult<()> {
    let grid = &state_grid.get().inner;
    RefineOptions::new(threshold, min_experiences, max_vertices)?;
    refine::data_from_array(grid, Floats::new(data, "data")?.view())?;
    Ok(())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(discontinuities, m)?)?;
    m.add_function(wrap_pyfunction!(refine_grid, m)?)?;
    m.add_function(wrap_pyfunction!(transfer_table, m)?)?;
    m.add_function(wrap_pyfunction!(cell_counts, m)?)?;
    m.add_function(wrap_pyfunction!(check_refinement, m)?)?;
    Ok(())
}
