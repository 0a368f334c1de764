//! One round of refinement: where the measure finds a discontinuity, breakpoints are inserted
//! into the state grid, as the data's support allows (see `support`).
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

use std::collections::{HashMap, HashSet};

use super::measure::{discontinuities, Discontinuities, Edge, TableView};
use super::support::{check_data, Cells};
use crate::error::{CoreError, Result};
use crate::learning::grid::{interval, strides_of, Grid};

/// The smallest fraction of an interval a new breakpoint keeps from the interval's ends.
pub const MIN_FRACTION: f64 = 0.1;
/// Positions tried per refinement, from the wanted fraction to the interval's middle.
pub const POSITIONS: usize = 9;

/// The settings of one round of [`refine`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineOptions {
    /// Greedy-action distance (in [0, 1]) from which an edge counts as discontinuous.
    pub threshold: f64,
    /// The least data a cell the refinement makes must hold (see `support`).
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
    table: &TableView,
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
pub(super) fn product(ranges: &[Vec<usize>]) -> Vec<Vec<usize>> {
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
