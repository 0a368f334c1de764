//! The table both learners share: the representative states and actions, Q_ij with one row
//! per representative state and one column per representative action, the greedy
//! representative action of every row (kept up to date as entries change, so that a greedy
//! action costs the rows it reads, not N x M), and the hyper-parameters alpha and gamma.

use crate::error::{CoreError, Result};
use crate::input::{check_finite, shape_error, ArrayRef};
use crate::learning::grid::Grid;

#[derive(Debug, Clone)]
pub struct QTable {
    state: Grid,
    action: Grid,
    alpha: f64,
    gamma: f64,
    q: Vec<f64>,
    /// argmax_j Q_ij for each representative state i; ties go to the lowest j.
    best: Vec<usize>,
    /// The representative actions u^j, row-major (M, m), for eq. (7).
    actions: Vec<f64>,
}

pub fn check_alpha(alpha: f64) -> Result<f64> {
    if alpha.is_finite() && alpha > 0.0 && alpha <= 1.0 {
        Ok(alpha)
    } else {
        Err(CoreError::new(
            "alpha",
            format!("the learning rate must lie in (0, 1], got {}", alpha),
        ))
    }
}

pub fn check_gamma(gamma: f64) -> Result<f64> {
    if gamma.is_finite() && (0.0..1.0).contains(&gamma) {
        Ok(gamma)
    } else {
        Err(CoreError::new(
            "gamma",
            format!("the discount factor must lie in [0, 1), got {}", gamma),
        ))
    }
}

impl QTable {
    pub fn new(state: Grid, action: Grid, alpha: f64, gamma: f64) -> Result<Self> {
        state.check_state_grid("state_grid")?;
        let alpha = check_alpha(alpha)?;
        let gamma = check_gamma(gamma)?;
        let (n_states, n_actions) = (state.len(), action.len());
        let size = n_states
            .checked_mul(n_actions)
            .filter(|&s| s <= (1usize << 34))
            .ok_or_else(|| {
                CoreError::new(
                    "state_grid",
                    format!(
                        "{} states x {} actions is too large a table",
                        n_states, n_actions
                    ),
                )
            })?;
        let m = action.ndim();
        let mut actions = vec![0.0; n_actions * m];
        for j in 0..n_actions {
            action.vertex_into(j, &mut actions[j * m..(j + 1) * m]);
        }
        Ok(QTable {
            state,
            action,
            alpha,
            gamma,
            q: vec![0.0; size], // step 1 of the algorithm: Q = 0 everywhere
            best: vec![0; n_states],
            actions,
        })
    }

    pub fn state_grid(&self) -> &Grid {
        &self.state
    }
    pub fn action_grid(&self) -> &Grid {
        &self.action
    }
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
    pub fn gamma(&self) -> f64 {
        self.gamma
    }
    pub fn set_alpha(&mut self, alpha: f64) -> Result<()> {
        self.alpha = check_alpha(alpha)?;
        Ok(())
    }
    pub fn set_gamma(&mut self, gamma: f64) -> Result<()> {
        self.gamma = check_gamma(gamma)?;
        Ok(())
    }

    /// Number of representative actions, M (the row length).
    pub fn width(&self) -> usize {
        self.action.len()
    }

    pub fn q(&self) -> &[f64] {
        &self.q
    }

    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.q[i * self.width() + j]
    }

    /// Replaces the whole table; it is left as it was if `values` is rejected.
    pub fn set_q(&mut self, values: &[f64]) -> Result<()> {
        if values.len() != self.q.len() {
            return Err(CoreError::new(
                "q",
                format!(
                    "expected {} x {} = {} values, got {}",
                    self.state.len(),
                    self.width(),
                    self.q.len(),
                    values.len()
                ),
            ));
        }
        check_finite("q", values)?;
        self.q.copy_from_slice(values);
        for i in 0..self.state.len() {
            self.rescan(i);
        }
        Ok(())
    }

    /// Replaces the whole table from a user's (N, M) array; nothing changes if it is rejected.
    pub fn set_q_array(&mut self, values: ArrayRef) -> Result<()> {
        let (rows, cols) = (self.state.len(), self.width());
        values.matrix(Some(rows), Some(cols)).ok_or_else(|| {
            shape_error("q", &format!("shape ({}, {})", rows, cols), values.shape)
        })?;
        self.set_q(values.data)
    }

    /// The greedy representative action index of every representative state.
    pub fn best(&self) -> &[usize] {
        &self.best
    }

    #[inline]
    pub fn best_of(&self, i: usize) -> usize {
        self.best[i]
    }

    /// The representative action vector u^j.
    #[inline]
    pub fn action_vector(&self, j: usize) -> &[f64] {
        let m = self.action.ndim();
        &self.actions[j * m..(j + 1) * m]
    }

    fn rescan(&mut self, i: usize) {
        let row = &self.q[i * self.width()..(i + 1) * self.width()];
        let mut b = 0;
        for (j, &v) in row.iter().enumerate().skip(1) {
            if v > row[b] {
                b = j;
            }
        }
        self.best[i] = b;
    }

    /// Moves Q_ij a fraction `rate` of the way toward `target`, keeping the row's argmax.
    #[inline]
    pub fn relax(&mut self, i: usize, j: usize, rate: f64, target: f64) {
        self.relax_block(&[i], &[1.0], &[j], &[1.0], rate, target);
    }

    /// Moves every Q_ij of a block of rows and columns toward one `target`, each a fraction
    /// `alpha * row_w[i] * col_w[j]` of the way, then repairs the argmax of each row once.
    /// Returns `sum_i row_w[i] sum_j col_w[j] Q_ij` from before the move: for contribution values
    /// that is Q(x, u) of eq. (5), read in the same pass.
    #[allow(clippy::too_many_arguments)]
    pub fn relax_block(
        &mut self,
        rows: &[usize],
        row_w: &[f64],
        cols: &[usize],
        col_w: &[f64],
        alpha: f64,
        target: f64,
    ) -> f64 {
        let width = self.width();
        let mut before = 0.0;
        for (&i, &wi) in rows.iter().zip(row_w) {
            if wi == 0.0 {
                continue;
            }
            let b = self.best[i];
            let row = &mut self.q[i * width..(i + 1) * width];
            let mut best_fell = false;
            let mut row_sum = 0.0;
            for (&j, &wj) in cols.iter().zip(col_w) {
                let old = row[j];
                row_sum += wj * old;
                let new = old + alpha * wi * wj * (target - old);
                row[j] = new;
                best_fell |= j == b && new < old;
            }
            before += wi * row_sum;
            if best_fell {
                // The best entry may have fallen below another: only a rescan can tell.
                self.rescan(i);
            } else {
                let mut b = b;
                for &j in cols {
                    let (v, vb) = (row[j], row[b]);
                    if v > vb || (v == vb && j < b) {
                        b = j;
                    }
                }
                self.best[i] = b;
            }
        }
        before
    }
}
