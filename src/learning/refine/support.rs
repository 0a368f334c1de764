//! The support of a refinement in the data: how many of the data's start states each cell of
//! a grid holds.
//!
//! **Data support.** A cell *holds* the data's start states that lie in it, each counted once:
//! a start state's contribution values (eq. 2-3) sum to one over the vertices of the one cell
//! eq. (2) uses for it, so this is the data counted by contribution value, cell by cell. A
//! point on a breakpoint counts in the cell above it (the top cell for the upper bound).
//! The grid stays a tensor product of per-axis breakpoints, so a breakpoint crosses the whole
//! state space, also regions the data never reach (for the ball-chasing task, the image rows
//! above the horizon hold no experience at all). Hence the test: the cells the refinement is
//! for (at a spike; holding a discontinuous edge) hold at least `min_experiences` after it, and
//! every other cell a breakpoint divides either held fewer than `min_experiences` before (it is
//! outside the data's support, and dividing it takes no experience from anyone), or keeps at
//! least `min_experiences` in each part. A supported cell is never made thin.

use crate::error::{CoreError, Result};
use crate::input::{check_finite, check_nonempty, check_rows, shape_error, ArrayRef};
use crate::learning::grid::{interval, strides_of, Grid};

/// Checks the start states of a data set against `grid`: at least one row of n finite values.
pub fn check_data(grid: &Grid, data: &[f64]) -> Result<usize> {
    grid.check_state_grid("state_grid")?;
    let k = check_rows("data", data, grid.ndim()).map_err(|_| {
        CoreError::new(
            "data",
            format!(
                "expected start states with {} coordinates each (the state grid's axes), got {} values",
                grid.ndim(),
                data.len()
            ),
        )
    })?;
    check_nonempty("data", k)?;
    check_finite("data", data)?;
    Ok(k)
}

/// The start states of a user's data set: shape (K, n), or (K,) when n == 1.
pub fn data_from_array<'a>(grid: &Grid, data: ArrayRef<'a>) -> Result<&'a [f64]> {
    let n = grid.ndim();
    data.row_count(n).ok_or_else(|| {
        let want = format!(
            "start states of shape (K, {}) for a {}-axis state grid",
            n, n
        );
        shape_error("data", &want, data.shape)
    })?;
    check_data(grid, data.data)?;
    Ok(data.data)
}

/// How many of the data's start states each cell of `grid` holds, flat in C order over the
/// cells (shape: the grid's shape minus one on every axis).
pub fn cell_counts(grid: &Grid, data: &[f64]) -> Result<Vec<usize>> {
    check_data(grid, data)?;
    let cells = Cells::new(grid.axes(), data);
    Ok(cells.counts)
}

/// Cells of a tensor grid given by its axes, with the start states each holds.
pub(super) struct Cells {
    /// Per axis, the interval of every start state.
    at: Vec<Vec<usize>>,
    pub(super) counts: Vec<usize>,
}

impl Cells {
    pub(super) fn new(axes: &[Vec<f64>], data: &[f64]) -> Self {
        let n = axes.len();
        let at: Vec<Vec<usize>> = (0..n)
            .map(|k| {
                data.chunks_exact(n)
                    .map(|x| interval(&axes[k], x[k]))
                    .collect()
            })
            .collect();
        let counts = Self::count(axes, &at);
        Cells { at, counts }
    }

    fn count(axes: &[Vec<f64>], at: &[Vec<usize>]) -> Vec<usize> {
        let shape: Vec<usize> = axes.iter().map(|a| a.len() - 1).collect();
        let strides = strides_of(&shape);
        let mut flat = vec![0usize; at[0].len()];
        for (column, &stride) in at.iter().zip(&strides) {
            for (f, &i) in flat.iter_mut().zip(column) {
                *f += i * stride;
            }
        }
        let mut counts = vec![0usize; shape.iter().product()];
        for f in flat {
            counts[f] += 1;
        }
        counts
    }

    /// The counts on `axes`, re-locating the start states on the axes in `changed` only.
    pub(super) fn recount(&self, axes: &[Vec<f64>], data: &[f64], changed: &[usize]) -> Vec<usize> {
        let n = axes.len();
        let mut at = self.at.clone();
        for &k in changed {
            for (slot, x) in at[k].iter_mut().zip(data.chunks_exact(n)) {
                *slot = interval(&axes[k], x[k]);
            }
        }
        Self::count(axes, &at)
    }
}
