//! The discontinuity measure of a learned table: the distance between the greedy actions of
//! neighbouring representative states, where along their edge the greedy choice switches, and
//! how decided each representative state is.
//!
//! **Where the switch sits on an edge.** Along the edge from vertex a (best action A) to vertex
//! b (best action B), eq. (5) interpolates the Q of each representative action linearly. The
//! greedy choice switches where the two lines cross: at
//! `t* = (Q_aA - Q_aB) / ((Q_aA - Q_aB) + (Q_bB - Q_bA))` of the way from a to b. A vertex whose
//! row is nearly flat (undecided) pulls the crossing towards itself.

use crate::error::{CoreError, Result};
use crate::input::{check_finite, check_rows, shape_error, ArrayRef};
use crate::learning::grid::{strides_of, Grid};

/// A learned table as the measure reads it, borrowed (unlike the learners' own `QTable`): Q
/// (N x M, row-major, one row per representative state) with the representative actions u^j
/// (M x m, row-major), checked against a state grid.
#[derive(Debug, Clone, Copy)]
pub struct TableView<'a> {
    q: &'a [f64],
    actions: &'a [f64],
    count: usize,
    dim: usize,
}

impl<'a> TableView<'a> {
    /// `q` of `grid.len()` rows of M values and `actions` of M rows of `action_dim` values.
    pub fn new(grid: &Grid, q: &'a [f64], actions: &'a [f64], action_dim: usize) -> Result<Self> {
        grid.check_state_grid("state_grid")?;
        let count = check_rows("actions", actions, action_dim)?;
        if count == 0 {
            return Err(CoreError::new(
                "actions",
                "needs at least one representative action",
            ));
        }
        let rows = check_rows("q", q, count)?;
        if rows != grid.len() {
            return Err(CoreError::new(
                "q",
                format!(
                    "expected {} rows (one per representative state), got {}",
                    grid.len(),
                    rows
                ),
            ));
        }
        check_finite("q", q)?;
        check_finite("actions", actions)?;
        Ok(TableView {
            q,
            actions,
            count,
            dim: action_dim,
        })
    }

    /// The same from a user's arrays: `q` of shape (N, M), `actions` of shape (M, m).
    pub fn from_arrays(grid: &Grid, q: ArrayRef<'a>, actions: ArrayRef<'a>) -> Result<Self> {
        let (count, dim) = actions
            .matrix(None, None)
            .ok_or_else(|| shape_error("actions", "shape (M, m)", actions.shape))?;
        q.matrix(None, Some(count)).ok_or_else(|| {
            let want = format!(
                "shape ({}, {}) (representative states, representative actions)",
                grid.len(),
                count
            );
            shape_error("q", &want, q.shape)
        })?;
        TableView::new(grid, q.data, actions.data, dim)
    }

    /// Number of representative actions, M.
    pub fn actions(&self) -> usize {
        self.count
    }

    fn row(&self, i: usize) -> &'a [f64] {
        &self.q[i * self.count..(i + 1) * self.count]
    }

    fn action(&self, j: usize) -> &'a [f64] {
        &self.actions[j * self.dim..(j + 1) * self.dim]
    }
}

/// The greedy representative action of a row (ties to the lowest index, as the learners) and
/// the gap between its best and second-best Q (infinite with a single action).
pub fn best_and_gap(row: &[f64]) -> (usize, f64) {
    let mut best = 0;
    for (j, &v) in row.iter().enumerate() {
        if v > row[best] {
            best = j;
        }
    }
    let second = row
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != best)
        .map(|(_, &v)| v)
        .fold(f64::NEG_INFINITY, f64::max);
    (best, row[best] - second)
}

/// One pair of neighbouring representative states, `upper` one step above `lower` on `axis`.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    pub axis: usize,
    pub lower: usize,
    pub upper: usize,
    /// How far apart the two greedy actions are, in [0, 1] (0: the same action).
    pub distance: f64,
    /// Where along the edge, from `lower` (0) to `upper` (1), the greedy choice switches.
    pub crossing: f64,
}

/// The discontinuity measure of a learned table (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct Discontinuities {
    /// argmax_j Q_ij per representative state, ties to the lowest j.
    pub best: Vec<usize>,
    /// Best minus second-best Q per representative state: how decided it is.
    pub gap: Vec<f64>,
    /// Every edge of the grid, axis by axis, lower vertices in increasing order.
    pub edges: Vec<Edge>,
}

/// The measure on `table` over `grid`.
pub fn discontinuities(grid: &Grid, table: &TableView) -> Discontinuities {
    let (best, gap): (Vec<usize>, Vec<f64>) =
        (0..grid.len()).map(|i| best_and_gap(table.row(i))).unzip();
    let span: Vec<f64> = (0..table.dim)
        .map(|k| {
            let col = (0..table.count).map(|j| table.action(j)[k]);
            let (lo, hi) = col.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
            hi - lo
        })
        .collect();
    let distance = |a: usize, b: usize| {
        let (ua, ub) = (table.action(a), table.action(b));
        let sum: f64 = (0..table.dim)
            .filter(|&k| span[k] > 0.0)
            .map(|k| ((ua[k] - ub[k]) / span[k]).powi(2))
            .sum();
        (sum / table.dim as f64).sqrt()
    };
    let mut edges = Vec::new();
    let shape = grid.shape();
    let strides = strides_of(&shape);
    for (k, &stride) in strides.iter().enumerate() {
        for lower in 0..grid.len() {
            if (lower / stride) % shape[k] + 1 == shape[k] {
                continue;
            }
            let upper = lower + stride;
            let (a, b) = (best[lower], best[upper]);
            let (ra, rb) = (table.row(lower), table.row(upper));
            // eq. (5) along the edge: Q(., u^a) and Q(., u^b) are linear; they cross at t*.
            let (ga, gb) = (ra[a] - ra[b], rb[b] - rb[a]);
            let crossing = if ga + gb > 0.0 { ga / (ga + gb) } else { 0.5 };
            edges.push(Edge {
                axis: k,
                lower,
                upper,
                distance: distance(a, b),
                crossing,
            });
        }
    }
    Discontinuities { best, gap, edges }
}
