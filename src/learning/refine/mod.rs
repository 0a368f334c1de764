//! Refining the state space where the optimal action is discontinuous: the authors' follow-up
//! to the 1999 paper (Takeda, Nakamura, Imai, Ogasawara and Asada, "Enhanced continuous valued
//! Q-learning for real autonomous robots", Advanced Robotics 2000; "Continuous valued
//! Q-learning method able to incrementally refine state space", IROS 2001).
//!
//! Their finding: function-approximated Q-learning "potentially has a discontinuity problem of
//! optimal actions given a state". Eq. (6)-(7) blend the best representative actions of the
//! vertices around a state; where neighbouring representative states want very different
//! actions, the blend is an action neither wants (a turn left and a turn right average to
//! straight on), and where one vertex's best action is decided by nothing in the data, its
//! arbitrary action is blended into everything around it. Their fix: estimate where the
//! discontinuity of the optimal action takes place and refine the state space there. No code
//! of theirs is public; the measure and the rule below are ours, documented here and in
//! `docs/refinement.md` (which also records how they were chosen).
//!
//! Three pieces, on plain slices and [`Grid`]:
//!
//! * [`discontinuities`], the measure. For every pair of neighbouring representative states
//!   (one step apart on one axis; an *edge* of the grid) it reports how far apart their greedy
//!   representative actions are (`distance`, in [0, 1]: the Euclidean distance of the two
//!   action vectors, each action axis scaled by the span of the representative actions, over
//!   sqrt(m)), and where along the edge the switch from one action to the other sits
//!   (`crossing`, below). For every representative state it reports how decided it is: the
//!   gap between its best and second-best Q (`gap`).
//! * [`refine`], the rule: one round of breakpoint insertions, subject to data support.
//! * [`transfer`], a learned table carried to a refined grid by eq. (5), exact on the old
//!   vertices, so that learning continues rather than restarts.
//!
//! **Where the switch sits on an edge.** Along the edge from vertex a (best action A) to vertex
//! b (best action B), eq. (5) interpolates the Q of each representative action linearly. The
//! greedy choice switches where the two lines cross: at
//! `t* = (Q_aA - Q_aB) / ((Q_aA - Q_aB) + (Q_bB - Q_bA))` of the way from a to b. A vertex whose
//! row is nearly flat (undecided) pulls the crossing towards itself.
//!
//! **The rule.** An edge is discontinuous when its greedy actions differ and
//! `distance >= threshold`.
//! * A vertex whose greedy action differs (by `threshold`) from *both* its neighbours along an
//!   axis is a *spike*: the discontinuity sits at the vertex itself (the optimal action there
//!   depends on the side one comes from, as at the goal of the ball-chasing task, or the vertex's
//!   action is an outlier). Its influence is shrunk: a box of breakpoints is inserted around it
//!   on every axis, at the same fraction `tau` of each adjacent interval, the smallest `tau` in
//!   `0.1, 0.15, ..., 0.5` for which each of the 2^n cells at the vertex holds at least
//!   `min_experiences`.
//! * Every other discontinuous edge gets one breakpoint in its interval at its crossing `t*`,
//!   clamped to `[0.1, 0.9]` and moved towards the middle in steps until each part of the
//!   cells holding the edge holds at least `min_experiences`.
//! * Spikes go first (largest distance first), then edges (largest distance first); an interval
//!   receives at most one breakpoint per round, and the grid at most `max_vertices` vertices.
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

use std::collections::{HashMap, HashSet};

use crate::error::{CoreError, Result};
use crate::input::{check_finite, check_rows, shape_str, ArrayRef};
use crate::learning::grid::Grid;

/// The smallest fraction of an interval a new breakpoint keeps from the interval's ends.
pub const MIN_FRACTION: f64 = 0.1;
/// Positions tried per refinement, from the wanted fraction to the interval's middle.
pub const POSITIONS: usize = 9;

/// A learned table Q (N x M, row-major, one row per representative state) with the
/// representative actions u^j (M x m, row-major), checked against a state grid.
#[derive(Debug, Clone, Copy)]
pub struct Table<'a> {
    q: &'a [f64],
    actions: &'a [f64],
    count: usize,
    dim: usize,
}

impl<'a> Table<'a> {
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
        Ok(Table {
            q,
            actions,
            count,
            dim: action_dim,
        })
    }

    /// The same from a user's arrays: `q` of shape (N, M), `actions` of shape (M, m).
    pub fn from_arrays(grid: &Grid, q: ArrayRef<'a>, actions: ArrayRef<'a>) -> Result<Self> {
        let dim = match actions.shape {
            [_, m] if *m >= 1 => *m,
            s => {
                return Err(CoreError::new(
                    "actions",
                    format!("expected shape (M, m), got {}", shape_str(s)),
                ))
            }
        };
        match q.shape {
            [_, c] if *c == actions.shape[0] => Table::new(grid, q.data, actions.data, dim),
            s => Err(CoreError::new(
                "q",
                format!(
                    "expected shape ({}, {}) (representative states, representative actions), got {}",
                    grid.len(),
                    actions.shape[0],
                    shape_str(s)
                ),
            )),
        }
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
pub fn discontinuities(grid: &Grid, table: &Table) -> Discontinuities {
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

/// The settings of one round of [`refine`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineOptions {
    /// Greedy-action distance (in [0, 1]) from which an edge counts as discontinuous.
    pub threshold: f64,
    /// The least data a cell the refinement makes must hold (see the module documentation).
    pub min_experiences: usize,
    /// The refined grid has at most this many vertices.
    pub max_vertices: usize,
}

impl RefineOptions {
    /// Checks the settings as a user gives them.
    pub fn new(threshold: f64, min_experiences: i64, max_vertices: i64) -> Result<Self> {
        if !(threshold.is_finite() && threshold >= 0.0) {
            return Err(CoreError::new(
                "threshold",
                format!(
                    "must be a finite action distance >= 0 (in [0, 1] to mean anything), got {}",
                    threshold
                ),
            ));
        }
        if min_experiences < 1 {
            return Err(CoreError::new(
                "min_experiences",
                format!(
                    "a cell must hold at least 1 experience, got {}",
                    min_experiences
                ),
            ));
        }
        if max_vertices < 1 {
            return Err(CoreError::new(
                "max_vertices",
                format!("must be >= 1, got {}", max_vertices),
            ));
        }
        Ok(RefineOptions {
            threshold,
            min_experiences: min_experiences as usize,
            max_vertices: usize::try_from(max_vertices).unwrap_or(usize::MAX),
        })
    }
}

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
    if k == 0 {
        return Err(CoreError::new("data", "the data set is empty"));
    }
    check_finite("data", data)?;
    Ok(k)
}

/// The start states of a user's data set: shape (K, n), or (K,) when n == 1.
pub fn data_from_array<'a>(grid: &Grid, data: ArrayRef<'a>) -> Result<&'a [f64]> {
    let n = grid.ndim();
    match data.shape {
        [_, k] if *k == n => {}
        [_] if n == 1 => {}
        s => {
            return Err(CoreError::new(
                "data",
                format!(
                    "expected start states of shape (K, {}) for a {}-axis state grid, got {}",
                    n,
                    n,
                    shape_str(s)
                ),
            ))
        }
    }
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

/// Why a breakpoint was inserted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cause {
    /// Part of the box around a spike vertex (flat index in the grid before the round).
    Spike { vertex: usize },
    /// At the switch of a discontinuous edge.
    Edge { lower: usize, upper: usize },
}

/// One inserted breakpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Insertion {
    pub axis: usize,
    pub position: f64,
    /// Where in its interval the breakpoint sits, from the lower end (0) to the upper (1).
    pub fraction: f64,
    pub cause: Cause,
}

/// The result of one round.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    pub grid: Grid,
    pub insertions: Vec<Insertion>,
    /// Discontinuous edges and spike vertices the measure found.
    pub discontinuous_edges: usize,
    pub spikes: usize,
}

/// One round of refinement of `grid` where `table` is discontinuous, subject to the support
/// of the data's start states `data` (K x n, row-major). Unchanged when nothing qualifies.
pub fn refine(
    grid: &Grid,
    table: &Table,
    data: &[f64],
    opts: &RefineOptions,
) -> Result<Refinement> {
    check_data(grid, data)?;
    let disc = discontinuities(grid, table);
    let plan = Plan::new(grid, &disc, opts.threshold);
    let mut round = Round::new(grid, data, opts);
    for spike in &plan.spikes {
        round.box_around(spike.vertex);
    }
    for e in &plan.edges {
        round.split_edge(e);
    }
    let insertions = round.insertions;
    let grid = if insertions.is_empty() {
        grid.clone()
    } else {
        // The Kuhn triangulation is per cell, so a refined grid keeps its interpolation.
        Grid::from_points(round.axes)?.with_interpolation(grid.interpolation())?
    };
    Ok(Refinement {
        grid,
        insertions,
        discontinuous_edges: plan.discontinuous,
        spikes: plan.spikes.len(),
    })
}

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
    match q.shape {
        [r, c] if *r == old.len() && *c >= 1 => Ok((transfer(old, q.data, new)?, *c)),
        s => Err(CoreError::new(
            "q",
            format!(
                "expected shape ({}, M) (one row per representative state), got {}",
                old.len(),
                shape_str(s)
            ),
        )),
    }
}

fn strides_of(shape: &[usize]) -> Vec<usize> {
    let mut strides = vec![1usize; shape.len()];
    for k in (0..shape.len().saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * shape[k + 1];
    }
    strides
}

/// The interval of breakpoints `pts` that holds `x` (clamped into the box; a point on a
/// breakpoint goes to the interval above it, the top point to the last interval).
fn interval(pts: &[f64], x: f64) -> usize {
    let last = pts.len() - 1;
    pts.partition_point(|&p| p <= x).clamp(1, last) - 1
}

/// Cells of a tensor grid given by its axes, with the start states each holds.
struct Cells {
    /// Per axis, the interval of every start state.
    at: Vec<Vec<usize>>,
    counts: Vec<usize>,
}

impl Cells {
    fn new(axes: &[Vec<f64>], data: &[f64]) -> Self {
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
    fn recount(&self, axes: &[Vec<f64>], data: &[f64], changed: &[usize]) -> Vec<usize> {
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

/// Whether an edge counts as discontinuous: its greedy actions differ, by `threshold` or more.
fn jumps(e: &Edge, threshold: f64) -> bool {
    e.distance >= threshold && e.distance > 0.0
}

/// A spike vertex: its greedy action differs from both neighbours along some axis.
struct Spike {
    vertex: usize,
    score: f64,
}

/// What the measure asks for, in the order it is tried.
struct Plan {
    spikes: Vec<Spike>,
    edges: Vec<Edge>,
    discontinuous: usize,
}

impl Plan {
    fn new(grid: &Grid, disc: &Discontinuities, threshold: f64) -> Self {
        let n = grid.ndim();
        let (mut below, mut above) = (vec![0.0; grid.len() * n], vec![0.0; grid.len() * n]);
        for e in &disc.edges {
            above[e.lower * n + e.axis] = e.distance;
            below[e.upper * n + e.axis] = e.distance;
        }
        let spike_on = |v: usize, k: usize| {
            let jump = |d: f64| d >= threshold && d > 0.0;
            jump(below[v * n + k]) && jump(above[v * n + k])
        };
        let mut spikes: Vec<Spike> = (0..grid.len())
            .filter_map(|v| {
                let score = (0..n)
                    .filter(|&k| spike_on(v, k))
                    .map(|k| below[v * n + k].min(above[v * n + k]))
                    .fold(f64::NEG_INFINITY, f64::max);
                (score > f64::NEG_INFINITY).then_some(Spike { vertex: v, score })
            })
            .collect();
        spikes.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.vertex.cmp(&b.vertex)));
        let discontinuous = disc.edges.iter().filter(|e| jumps(e, threshold)).count();
        // One edge per interval (the most discontinuous; the first on a tie), not at a spike.
        let shape = grid.shape();
        let strides = strides_of(&shape);
        let mut best: HashMap<(usize, usize), &Edge> = HashMap::new();
        for e in disc.edges.iter().filter(|e| {
            jumps(e, threshold) && !spike_on(e.lower, e.axis) && !spike_on(e.upper, e.axis)
        }) {
            let key = (e.axis, (e.lower / strides[e.axis]) % shape[e.axis]);
            let slot = best.entry(key).or_insert(e);
            if slot.distance < e.distance {
                *slot = e;
            }
        }
        let mut per_interval: Vec<Edge> = best.into_values().cloned().collect();
        per_interval.sort_by(|a, b| {
            b.distance
                .total_cmp(&a.distance)
                .then(a.axis.cmp(&b.axis))
                .then(a.lower.cmp(&b.lower))
        });
        Plan {
            spikes,
            edges: per_interval,
            discontinuous,
        }
    }
}

/// The cells to test after a trial insertion, besides the rule for every divided cell.
enum Target<'t> {
    /// The 2^n cells that have this point (a vertex) as a corner.
    Corner(&'t [f64]),
    /// Every part of these cells of the round's starting grid (flat cell indices).
    Parents(&'t HashSet<usize>),
}

/// One round: the grid as it started, the breakpoints accepted so far, and the data.
struct Round<'a> {
    orig: Vec<Vec<f64>>,
    orig_shape: Vec<usize>,
    orig_cells: Cells,
    axes: Vec<Vec<f64>>,
    data: &'a [f64],
    /// (axis, interval of the starting grid) that already received a breakpoint.
    split: HashSet<(usize, usize)>,
    insertions: Vec<Insertion>,
    opts: RefineOptions,
}

impl<'a> Round<'a> {
    fn new(grid: &Grid, data: &'a [f64], opts: &RefineOptions) -> Self {
        let orig = grid.axes().to_vec();
        Round {
            orig_shape: grid.shape(),
            orig_cells: Cells::new(&orig, data),
            axes: orig.clone(),
            orig,
            data,
            split: HashSet::new(),
            insertions: Vec::new(),
            opts: *opts,
        }
    }

    fn vertex_coords(&self, v: usize) -> Vec<usize> {
        let strides = strides_of(&self.orig_shape);
        (0..self.orig.len())
            .map(|k| (v / strides[k]) % self.orig_shape[k])
            .collect()
    }

    /// A box around spike `vertex`: both sides on every axis, smallest fraction supported.
    fn box_around(&mut self, vertex: usize) {
        let mi = self.vertex_coords(vertex);
        let corner: Vec<f64> = mi
            .iter()
            .enumerate()
            .map(|(k, &i)| self.orig[k][i])
            .collect();
        for s in 0..POSITIONS {
            let tau = MIN_FRACTION + (0.5 - MIN_FRACTION) * s as f64 / (POSITIONS - 1) as f64;
            let mut wanted = Vec::new();
            for (k, &i) in mi.iter().enumerate() {
                if i > 0 && !self.split.contains(&(k, i - 1)) {
                    wanted.push((k, i - 1, 1.0 - tau));
                }
                if i + 1 < self.orig_shape[k] && !self.split.contains(&(k, i)) {
                    wanted.push((k, i, tau));
                }
            }
            if wanted.is_empty() {
                return;
            }
            match self.attempt(&wanted, Target::Corner(&corner)) {
                Attempt::Accepted => {
                    self.record(&wanted, Cause::Spike { vertex });
                    return;
                }
                Attempt::TooMany => return,
                Attempt::Unsupported => {}
            }
        }
    }

    /// One breakpoint at the switch of edge `e`, moved towards the middle until supported.
    fn split_edge(&mut self, e: &Edge) {
        let mi = self.vertex_coords(e.lower);
        let j = mi[e.axis];
        if self.split.contains(&(e.axis, j)) {
            return;
        }
        let cell_shape: Vec<usize> = self.orig_shape.iter().map(|s| s - 1).collect();
        let strides = strides_of(&cell_shape);
        // The cells of the starting grid that have this edge: interval j on the edge's axis,
        // and on every other axis the one or two intervals meeting at the edge's coordinate.
        let ranges: Vec<Vec<usize>> = mi
            .iter()
            .enumerate()
            .map(|(k, &i)| {
                if k == e.axis {
                    vec![i]
                } else {
                    [i.wrapping_sub(1), i]
                        .into_iter()
                        .filter(|&c| c < cell_shape[k])
                        .collect()
                }
            })
            .collect();
        let parents: HashSet<usize> = product(&ranges)
            .iter()
            .map(|c| c.iter().zip(&strides).map(|(i, s)| i * s).sum())
            .collect();
        let t0 = e.crossing.clamp(MIN_FRACTION, 1.0 - MIN_FRACTION);
        for s in 0..POSITIONS {
            let t = t0 + (0.5 - t0) * s as f64 / (POSITIONS - 1) as f64;
            let wanted = [(e.axis, j, t)];
            match self.attempt(&wanted, Target::Parents(&parents)) {
                Attempt::Accepted => {
                    self.record(
                        &wanted,
                        Cause::Edge {
                            lower: e.lower,
                            upper: e.upper,
                        },
                    );
                    return;
                }
                Attempt::TooMany => return,
                Attempt::Unsupported => {}
            }
        }
    }

    fn position(&self, k: usize, j: usize, t: f64) -> f64 {
        self.orig[k][j] + t * (self.orig[k][j + 1] - self.orig[k][j])
    }

    fn trial(&self, wanted: &[(usize, usize, f64)]) -> Vec<Vec<f64>> {
        let mut axes = self.axes.clone();
        for &(k, j, t) in wanted {
            let c = self.position(k, j, t);
            let at = axes[k].partition_point(|&p| p < c);
            axes[k].insert(at, c);
        }
        axes
    }

    fn attempt(&self, wanted: &[(usize, usize, f64)], target: Target) -> Attempt {
        let axes = self.trial(wanted);
        let vertices = axes
            .iter()
            .try_fold(1usize, |acc, a| acc.checked_mul(a.len()));
        if vertices.is_none_or(|v| v > self.opts.max_vertices) {
            return Attempt::TooMany;
        }
        let changed: Vec<usize> = {
            let mut c: Vec<usize> = wanted.iter().map(|w| w.0).collect();
            c.sort_unstable();
            c.dedup();
            c
        };
        let counts = self.counts_on(&axes, &changed);
        if self.supported(&axes, &counts, &target) {
            Attempt::Accepted
        } else {
            Attempt::Unsupported
        }
    }

    /// The counts on the trial `axes`: the start states are located anew on every axis that
    /// differs from the starting grid (breakpoints accepted earlier in the round, or tried now).
    fn counts_on(&self, axes: &[Vec<f64>], changed: &[usize]) -> Vec<usize> {
        let differs: Vec<usize> = (0..axes.len())
            .filter(|&k| changed.contains(&k) || axes[k].len() != self.orig[k].len())
            .collect();
        self.orig_cells.recount(axes, self.data, &differs)
    }

    /// The support test of the module documentation on the trial grid `axes`.
    fn supported(&self, axes: &[Vec<f64>], counts: &[usize], target: &Target) -> bool {
        let n = axes.len();
        let min = self.opts.min_experiences;
        // Per axis and trial interval: its parent interval, whether it is new, and whether
        // it touches the target corner.
        let info: Vec<Vec<(usize, bool, bool)>> = (0..n)
            .map(|k| {
                let (a, o) = (&axes[k], &self.orig[k]);
                (0..a.len() - 1)
                    .map(|i| {
                        let p = interval(o, 0.5 * (a[i] + a[i + 1]));
                        let new = a[i] != o[p] || a[i + 1] != o[p + 1];
                        let touches = match target {
                            Target::Corner(c) => a[i] == c[k] || a[i + 1] == c[k],
                            Target::Parents(_) => false,
                        };
                        (p, new, touches)
                    })
                    .collect()
            })
            .collect();
        let shape: Vec<usize> = info.iter().map(Vec::len).collect();
        let parent_shape: Vec<usize> = self.orig.iter().map(|o| o.len() - 1).collect();
        let parent_strides = strides_of(&parent_shape);
        let mut idx = vec![0usize; n];
        for &count in counts {
            let mut parent = 0;
            let (mut new, mut corner) = (false, true);
            for k in 0..n {
                let (p, nw, t) = info[k][idx[k]];
                parent += p * parent_strides[k];
                new |= nw;
                corner &= t;
            }
            let targeted = match target {
                Target::Corner(_) => corner,
                Target::Parents(set) => set.contains(&parent),
            };
            if count < min && (targeted || (new && self.orig_cells.counts[parent] >= min)) {
                return false;
            }
            // Next cell in C order.
            for k in (0..n).rev() {
                idx[k] += 1;
                if idx[k] < shape[k] {
                    break;
                }
                idx[k] = 0;
            }
        }
        true
    }

    fn record(&mut self, wanted: &[(usize, usize, f64)], cause: Cause) {
        self.axes = self.trial(wanted);
        for &(k, j, t) in wanted {
            self.split.insert((k, j));
            self.insertions.push(Insertion {
                axis: k,
                position: self.position(k, j, t),
                fraction: t,
                cause,
            });
        }
    }
}

enum Attempt {
    Accepted,
    Unsupported,
    TooMany,
}

/// Every combination of one entry per range, in C order.
fn product(ranges: &[Vec<usize>]) -> Vec<Vec<usize>> {
    ranges.iter().fold(vec![Vec::new()], |acc, r| {
        acc.iter()
            .flat_map(|pre| {
                r.iter().map(move |&v| {
                    let mut p = pre.clone();
                    p.push(v);
                    p
                })
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Representative actions of a 1-D action grid -1, 0, 1.
    const ACTIONS_1D: [f64; 3] = [-1.0, 0.0, 1.0];

    /// A table whose best action at a vertex is `+1` left of `switch` and `-1` right of it,
    /// with values falling off linearly with the distance from the switch (1-D actions).
    fn switch_table(grid: &Grid, axis: usize, switch: f64) -> Vec<f64> {
        let mut x = vec![0.0; grid.ndim()];
        (0..grid.len())
            .flat_map(|i| {
                grid.vertex_into(i, &mut x);
                let s = (switch - x[axis]).signum() * (switch - x[axis]).abs().min(1.0);
                vec![-s, 0.0, s]
            })
            .collect()
    }

    fn uniform_data(grid: &Grid, per_axis: usize) -> Vec<f64> {
        let (lo, hi) = (grid.low(), grid.high());
        let n = grid.ndim();
        let ranges: Vec<Vec<usize>> = (0..n).map(|_| (0..per_axis).collect()).collect();
        product(&ranges)
            .into_iter()
            .flat_map(|c| {
                (0..n)
                    .map(|k| lo[k] + (hi[k] - lo[k]) * (c[k] as f64 + 0.5) / per_axis as f64)
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    fn opts(threshold: f64, min: i64) -> RefineOptions {
        RefineOptions::new(threshold, min, 1 << 20).unwrap()
    }

    #[test]
    fn greedy_ties_go_to_the_lowest_action_and_gap_is_best_minus_second() {
        assert_eq!(best_and_gap(&[1.0, 3.0, 3.0, 2.0]), (1, 0.0));
        assert_eq!(best_and_gap(&[0.5, -1.0, 0.25]), (0, 0.25));
        assert_eq!(best_and_gap(&[7.0]), (0, f64::INFINITY));
    }

    #[test]
    fn measure_reports_distance_and_crossing_on_a_one_dimensional_switch() {
        let g = Grid::uniform(&[0.0], &[1.0], &[5]).unwrap();
        let q = switch_table(&g, 0, 0.6);
        let t = Table::new(&g, &q, &ACTIONS_1D, 1).unwrap();
        let d = discontinuities(&g, &t);
        assert_eq!(d.best, vec![2, 2, 2, 0, 0]);
        assert_eq!(d.edges.len(), 4);
        let hit: Vec<&Edge> = d.edges.iter().filter(|e| e.distance > 0.0).collect();
        assert_eq!(hit.len(), 1);
        assert_eq!((hit[0].lower, hit[0].upper), (2, 3));
        assert!((hit[0].distance - 1.0).abs() < 1e-12);
        // Q(., +1) = 0.6 - x on this edge, Q(., -1) = x - 0.6: they cross at x = 0.6.
        assert!((g.low()[0] + 0.5 + 0.25 * hit[0].crossing - 0.6).abs() < 1e-12);
        assert!((d.gap[2] - 0.1).abs() < 1e-12);
    }

    #[test]
    fn refinement_puts_breakpoints_at_the_switch_in_one_two_and_three_dimensions() {
        for n in 1..=3 {
            let g = Grid::uniform(&vec![0.0; n], &vec![1.0; n], &vec![5; n]).unwrap();
            let switch = 0.6;
            let axis = n - 1;
            let q = switch_table(&g, axis, switch);
            let t = Table::new(&g, &q, &ACTIONS_1D, 1).unwrap();
            let data = uniform_data(&g, 24);
            let r = refine(&g, &t, &data, &opts(0.5, 2)).unwrap();
            assert!(!r.insertions.is_empty(), "{n}-D: nothing inserted");
            for ins in &r.insertions {
                assert_eq!(ins.axis, axis);
                assert!((ins.position - switch).abs() < 0.03, "{n}-D: {ins:?}");
            }
            for k in 0..n {
                let want = if k == axis { 6 } else { 5 };
                assert_eq!(r.grid.axes()[k].len(), want, "{n}-D axis {k}");
            }
        }
    }

    #[test]
    fn a_table_without_discontinuity_leaves_the_grid_unchanged() {
        for n in 1..=3 {
            let g = Grid::uniform(&vec![0.0; n], &vec![1.0; n], &vec![4; n]).unwrap();
            let q: Vec<f64> = (0..g.len())
                .flat_map(|i| vec![-1.0 - i as f64, 1.0 + 0.01 * i as f64, -1.0])
                .collect();
            let t = Table::new(&g, &q, &ACTIONS_1D, 1).unwrap();
            let r = refine(&g, &t, &uniform_data(&g, 6), &opts(0.0, 1)).unwrap();
            assert_eq!(r.discontinuous_edges, 0);
            assert!(r.insertions.is_empty());
            assert_eq!(r.grid, g);
        }
    }

    #[test]
    fn a_spike_gets_a_box_on_every_axis() {
        // 2-D, 5 x 5 vertices; every vertex wants +1 except the centre, which wants -1.
        let g = Grid::uniform(&[0.0, 0.0], &[4.0, 4.0], &[5, 5]).unwrap();
        let q: Vec<f64> = (0..g.len())
            .flat_map(|i| {
                if i == 12 {
                    vec![1.0, 0.0, 0.9]
                } else {
                    vec![0.0, 0.0, 1.0]
                }
            })
            .collect();
        let t = Table::new(&g, &q, &ACTIONS_1D, 1).unwrap();
        let data = uniform_data(&g, 37);
        let mut last = 0.0;
        for min in [1, 4, 9, 14] {
            let r = refine(&g, &t, &data, &opts(0.5, min)).unwrap();
            assert_eq!(r.spikes, 1);
            assert_eq!(r.insertions.len(), 4, "min {min}");
            let d = (r.insertions[0].position - 2.0).abs();
            for ins in &r.insertions {
                assert_eq!(ins.cause, Cause::Spike { vertex: 12 });
                assert!(
                    ((ins.position - 2.0).abs() - d).abs() < 1e-12,
                    "not a box: {ins:?}"
                );
            }
            assert!((0.1 - 1e-12..=0.5 + 1e-12).contains(&d));
            assert!(
                d >= last,
                "a larger min_experiences cannot give a smaller box"
            );
            last = d;
            // The four cells at the centre hold min_experiences each.
            let counts = cell_counts(&r.grid, &data).unwrap();
            let cells: Vec<usize> = r.grid.shape().iter().map(|s| s - 1).collect();
            let at = |k: usize, x: f64| r.grid.axes()[k].iter().position(|&p| p == x).unwrap();
            let (cx, cy) = (at(0, 2.0), at(1, 2.0));
            for (i, j) in [(cx - 1, cy - 1), (cx - 1, cy), (cx, cy - 1), (cx, cy)] {
                assert!(counts[i * cells[1] + j] >= min as usize, "min {min}");
            }
        }
        assert!(
            last > 0.1,
            "the largest min_experiences should need more than the smallest box"
        );
    }

    #[test]
    fn no_supported_cell_is_made_thin_and_targets_stay_supported() {
        // Data only in the left half of a 1-D line: the switch at 0.3 is refined, one at 0.8
        // (no data) is not.
        let g = Grid::uniform(&[0.0], &[1.0], &[5]).unwrap();
        let q: Vec<f64> = [1.0, 1.0, -1.0, -1.0, 1.0]
            .iter()
            .flat_map(|&s| vec![-s, 0.0, s])
            .collect();
        let t = Table::new(&g, &q, &ACTIONS_1D, 1).unwrap();
        let data: Vec<f64> = (0..50).map(|i| 0.01 * i as f64).collect();
        let r = refine(&g, &t, &data, &opts(0.5, 5)).unwrap();
        assert!(r
            .insertions
            .iter()
            .all(|ins| ins.position < 0.5 && matches!(ins.cause, Cause::Edge { .. })));
        assert_eq!(r.insertions.len(), 1);
    }

    #[test]
    fn refinement_stops_at_the_vertex_cap() {
        let g = Grid::uniform(&[0.0, 0.0], &[1.0, 1.0], &[5, 5]).unwrap();
        let q = switch_table(&g, 1, 0.6);
        let t = Table::new(&g, &q, &ACTIONS_1D, 1).unwrap();
        let data = uniform_data(&g, 20);
        let capped = RefineOptions::new(0.5, 1, 29).unwrap();
        assert!(refine(&g, &t, &data, &capped)
            .unwrap()
            .insertions
            .is_empty());
        let room = RefineOptions::new(0.5, 1, 30).unwrap();
        assert_eq!(refine(&g, &t, &data, &room).unwrap().grid.len(), 30);
    }

    #[test]
    fn bad_arguments_are_named() {
        let g = Grid::uniform(&[0.0, 0.0], &[1.0, 1.0], &[3, 3]).unwrap();
        assert_eq!(
            RefineOptions::new(-0.1, 1, 10).unwrap_err().arg,
            "threshold"
        );
        assert_eq!(
            RefineOptions::new(f64::NAN, 1, 10).unwrap_err().arg,
            "threshold"
        );
        assert_eq!(
            RefineOptions::new(0.1, 0, 10).unwrap_err().arg,
            "min_experiences"
        );
        assert_eq!(
            RefineOptions::new(0.1, -3, 10).unwrap_err().arg,
            "min_experiences"
        );
        assert_eq!(
            RefineOptions::new(0.1, 1, 0).unwrap_err().arg,
            "max_vertices"
        );
        assert_eq!(check_data(&g, &[]).unwrap_err().arg, "data");
        assert_eq!(check_data(&g, &[0.5, 0.5, 0.5]).unwrap_err().arg, "data");
        assert_eq!(check_data(&g, &[0.5, f64::NAN]).unwrap_err().arg, "data");
        let shape3 = [2, 3];
        let bad = ArrayRef::new(&[0.0; 6], &shape3);
        assert_eq!(data_from_array(&g, bad).unwrap_err().arg, "data");
        let q = vec![0.0; 9 * 3];
        assert_eq!(
            Table::new(&g, &q[..26], &ACTIONS_1D, 1).unwrap_err().arg,
            "q"
        );
        assert_eq!(
            Table::new(&g, &q, &ACTIONS_1D[..2], 1).unwrap_err().arg,
            "q"
        );
        let mut nan = q.clone();
        nan[4] = f64::NAN;
        assert_eq!(Table::new(&g, &nan, &ACTIONS_1D, 1).unwrap_err().arg, "q");
        let line = Grid::uniform(&[0.0], &[1.0], &[3]).unwrap();
        assert_eq!(transfer(&g, &q, &line).unwrap_err().arg, "state_grid");
        assert_eq!(transfer(&g, &q[..26], &g).unwrap_err().arg, "q");
    }

    /// Literal eq. (5) at x for representative action j: the dense sum over all vertices.
    fn literal_q(old: &Grid, q: &[f64], cols: usize, x: &[f64], j: usize) -> f64 {
        let (idx, w) = old.weights(x);
        let mut dense = vec![0.0; old.len()];
        for (&i, &wi) in idx.iter().zip(&w) {
            dense[i] = wi;
        }
        (0..old.len()).map(|i| dense[i] * q[i * cols + j]).sum()
    }

    /// 2-5 distinct breakpoints from a grid of 0.05 over [-1, 7].
    fn arb_axis() -> impl Strategy<Value = Vec<f64>> {
        prop::collection::btree_set(0u16..160, 2..6).prop_map(|set| {
            set.into_iter()
                .map(|i| -1.0 + 0.05 * f64::from(i))
                .collect()
        })
    }

    fn arb_refined() -> impl Strategy<Value = (Grid, Grid, Vec<f64>)> {
        prop::collection::vec(arb_axis(), 1..4).prop_flat_map(|axes| {
            let old = Grid::from_points(axes.clone()).unwrap();
            let n = old.ndim();
            (
                Just(old.clone()),
                prop::collection::vec(prop::collection::vec(0.01f64..0.99, 0..3), n),
                prop::collection::vec(-5.0f64..5.0, old.len() * 2),
            )
                .prop_map(move |(old, fracs, q)| {
                    let axes: Vec<Vec<f64>> = old
                        .axes()
                        .iter()
                        .zip(&fracs)
                        .map(|(a, f)| {
                            let mut pts = a.clone();
                            for (i, &t) in f.iter().enumerate() {
                                let j = i % (a.len() - 1);
                                pts.push(a[j] + t * (a[j + 1] - a[j]));
                            }
                            pts.sort_by(f64::total_cmp);
                            pts.dedup();
                            pts
                        })
                        .collect();
                    (old, Grid::from_points(axes).unwrap(), q)
                })
        })
    }

    proptest! {
        #[test]
        fn transfer_is_exact_on_old_vertices_and_eq5_elsewhere((old, new, q) in arb_refined()) {
            let out = transfer(&old, &q, &new).unwrap();
            let mut x = vec![0.0; new.ndim()];
            for i in 0..new.len() {
                new.vertex_into(i, &mut x);
                let same = (0..old.len()).find(|&v| {
                    let mut y = vec![0.0; old.ndim()];
                    old.vertex_into(v, &mut y);
                    y == x
                });
                for j in 0..2 {
                    match same {
                        Some(v) => prop_assert_eq!(out[i * 2 + j], q[v * 2 + j]),
                        None => prop_assert!((out[i * 2 + j] - literal_q(&old, &q, 2, &x, j)).abs() < 1e-12),
                    }
                }
            }
        }

        #[test]
        fn contribution_values_sum_to_one_on_refined_grids(
            (old, new, q) in arb_refined(),
            x in prop::collection::vec(-2.0f64..12.0, 3),
        ) {
            let _ = (old, q);
            let (idx, w) = new.weights(&x[..new.ndim()]);
            prop_assert!(w.iter().all(|&v| v >= 0.0));
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12); // eq. (4)
            prop_assert!(idx.iter().all(|&i| i < new.len()));
        }

        #[test]
        fn refinement_never_makes_a_supported_cell_thin(
            n in 1usize..4,
            num in 3usize..6,
            seed in any::<u64>(),
            min in 1i64..12,
            threshold in 0.0f64..0.8,
            skew in 0.2f64..1.0,
        ) {
            let g = Grid::uniform(&vec![0.0; n], &vec![1.0; n], &vec![num; n]).unwrap();
            // Random table, data crowded towards the low corner (some cells thin or empty).
            let mut s = seed | 1;
            let mut next = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 11) as f64 / (1u64 << 53) as f64 };
            let q: Vec<f64> = (0..g.len() * 3).map(|_| next()).collect();
            let data: Vec<f64> = (0..300 * n).map(|_| next().powf(1.0 / skew)).collect();
            let t = Table::new(&g, &q, &ACTIONS_1D, 1).unwrap();
            let o = RefineOptions::new(threshold, min, 1 << 20).unwrap();
            let r = refine(&g, &t, &data, &o).unwrap();
            let before = cell_counts(&g, &data).unwrap();
            let after = cell_counts(&r.grid, &data).unwrap();
            let cells_before: Vec<usize> = g.shape().iter().map(|s| s - 1).collect();
            let cells_after: Vec<usize> = r.grid.shape().iter().map(|s| s - 1).collect();
            let strides_before = strides_of(&cells_before);
            let strides_after = strides_of(&cells_after);
            for (flat, &count) in after.iter().enumerate() {
                let mut parent = 0;
                for k in 0..n {
                    let i = (flat / strides_after[k]) % cells_after[k];
                    let a = &r.grid.axes()[k];
                    parent += interval(&g.axes()[k], 0.5 * (a[i] + a[i + 1])) * strides_before[k];
                }
                prop_assert!(count >= o.min_experiences || before[parent] < o.min_experiences,
                    "cell {} holds {} < {} but its parent held {}", flat, count, min, before[parent]);
            }
            prop_assert_eq!(after.iter().sum::<usize>(), 300);
        }

        #[test]
        fn cell_of_a_point_is_the_cell_eq2_uses(axes in prop::collection::vec(arb_axis(), 1..4), x in prop::collection::vec(-2.0f64..9.0, 3)) {
            let g = Grid::from_points(axes).unwrap();
            let n = g.ndim();
            let (idx, w) = g.weights(&x[..n]);
            let counts = cell_counts(&g, &x[..n]).unwrap();
            let cell = counts.iter().position(|&c| c == 1).unwrap();
            // The cell's lowest corner must carry a contribution value of the point, unless
            // the point sits on that corner's upper faces (then the weights vanish there).
            let cells: Vec<usize> = g.shape().iter().map(|s| s - 1).collect();
            let cs = strides_of(&cells);
            let vs = strides_of(&g.shape());
            let lowest: usize = (0..n).map(|k| ((cell / cs[k]) % cells[k]) * vs[k]).sum();
            let corners: Vec<usize> = product(&vec![vec![0, 1]; n]).iter()
                .map(|c| lowest + c.iter().zip(&vs).map(|(b, s)| b * s).sum::<usize>())
                .collect();
            for (&i, &wi) in idx.iter().zip(&w) {
                if wi > 0.0 {
                    prop_assert!(corners.contains(&i));
                }
            }
        }
    }
}
