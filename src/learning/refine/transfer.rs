//! A learned table carried to a refined grid by eq. (5), so that learning continues rather than
//! restarts.

use crate::error::{CoreError, Result};
use crate::input::{check_finite, shape_error, ArrayRef};
use crate::learning::grid::Grid;

/// Eq. (5) at every vertex of `new`: Q'(i', j) = sum_i w_i(x^{i'}) Q_ij, the representative
/// actions unchanged. A vertex of `new` that is a vertex of `old` has contribution exactly one
/// there (eq. 3), so its row is copied bit for bit. `q` is `old.len()` rows of M values.
pub fn transfer(old: &Grid, q: &[f64], new: &Grid) -> Result<Vec<f64>> {
    old.check_state_grid("old_grid")?;
    new.check_state_grid("new_grid")?;
    if new.ndim() != old.ndim() {
        return Err(CoreError::new(
            "state_grid",
            format!(
                "the new grid has {} axes but the table's grid has {}",
                new.ndim(),
                old.ndim()
            ),
        ));
    }
    if q.is_empty() || !q.len().is_multiple_of(old.len()) {
        return Err(CoreError::new(
            "q",
            format!(
                "expected {} rows (one per representative state), got {} values",
                old.len(),
                q.len()
            ),
        ));
    }
    check_finite("q", q)?;
    let cols = q.len() / old.len();
    let mut out = vec![0.0; new.len() * cols];
    let mut x = vec![0.0; new.ndim()];
    let (mut idx, mut w) = (vec![0; old.contributions()], vec![0.0; old.contributions()]);
    for (i, row) in out.chunks_exact_mut(cols).enumerate() {
        new.vertex_into(i, &mut x);
        old.weights_into(&x, &mut idx, &mut w);
        for (&v, &wv) in idx.iter().zip(&w) {
            for (o, &qv) in row.iter_mut().zip(&q[v * cols..(v + 1) * cols]) {
                *o += wv * qv; // eq. (5) with the action's own contribution vector e_j
            }
        }
    }
    Ok(out)
}

/// [`transfer`] from a user's (N, M) array: the new table and M.
pub fn transfer_array(old: &Grid, q: ArrayRef, new: &Grid) -> Result<(Vec<f64>, usize)> {
    let (_, m) = q.matrix(Some(old.len()), None).ok_or_else(|| {
        let want = format!(
            "shape ({}, M) (one row per representative state)",
            old.len()
        );
        shape_error("q", &want, q.shape)
    })?;
    Ok((transfer(old, q.data, new)?, m))
}
