//! Representative states (or actions): the vertices of a tessellation of a box into hyper
//! boxes (paper, section 3.1). Vertices are numbered in numpy C order (last axis fastest), so a
//! table with one row per vertex reshapes to the grid's shape. The contribution value of each
//! vertex for an input (eq. 2-4) is computed in `contribution`.

use crate::error::{CoreError, Result};
use crate::input::{check_finite, check_rows, ArrayRef};

mod contribution;
#[cfg(test)]
mod tests;

pub use super::simplex::MAX_AXES;
pub use contribution::{interval, Dominant};

/// How a grid turns an input into contribution values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Interpolation {
    /// The paper's (eq. 2-3): the 2^n vertices of the hyper cube holding x.
    #[default]
    Multilinear,
    /// The n + 1 vertices of the Kuhn simplex holding x (`simplex`).
    Simplex,
    /// A finite set of actions 0..k-1: an input is an index, its contribution one-hot.
    Discrete,
}

impl Interpolation {
    pub fn name(self) -> &'static str {
        match self {
            Interpolation::Multilinear => "multilinear",
            Interpolation::Simplex => "simplex",
            Interpolation::Discrete => "discrete",
        }
    }

    /// The kind a user names ("multilinear" or "simplex"; a discrete set has its own
    /// constructor, `Grid::discrete`).
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "multilinear" => Ok(Interpolation::Multilinear),
            "simplex" => Ok(Interpolation::Simplex),
            other => Err(CoreError::new(
                "interpolation",
                format!("expected \"multilinear\" or \"simplex\", got {:?}", other),
            )),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    interpolation: Interpolation,
    axes: Vec<Vec<f64>>,
    /// For an evenly spaced axis, (low, 1/step) finds a cell in O(1) instead of by bisection.
    even: Vec<Option<(f64, f64)>>,
    strides: Vec<usize>,
    len: usize,
}

impl Grid {
    /// `num[k] >= 2` evenly spaced representative values from `low[k]` to `high[k]`.
    pub fn uniform(low: &[f64], high: &[f64], num: &[usize]) -> Result<Self> {
        if low.is_empty() {
            return Err(CoreError::new("low", "needs at least one axis"));
        }
        if high.len() != low.len() {
            return Err(CoreError::new(
                "high",
                format!("has {} axes but low has {}", high.len(), low.len()),
            ));
        }
        if num.len() != low.len() {
            return Err(CoreError::new(
                "num",
                format!("has {} axes but low has {}", num.len(), low.len()),
            ));
        }
        check_finite("low", low)?;
        check_finite("high", high)?;
        let mut axes = Vec::with_capacity(low.len());
        for k in 0..low.len() {
            if num[k] < 2 {
                return Err(CoreError::new(
                    "num",
                    format!(
                        "axis {} has {} points; each axis needs at least 2",
                        k, num[k]
                    ),
                ));
            }
            if low[k] >= high[k] {
                return Err(CoreError::new(
                    "low",
                    format!(
                        "axis {}: low ({}) must be below high ({})",
                        k, low[k], high[k]
                    ),
                ));
            }
            if !(high[k] - low[k]).is_finite() {
                return Err(CoreError::new(
                    "high",
                    format!("axis {}: the span high - low overflows a float", k),
                ));
            }
            let step = (high[k] - low[k]) / (num[k] - 1) as f64;
            let mut pts: Vec<f64> = (0..num[k]).map(|i| low[k] + step * i as f64).collect();
            // The last point must be high itself, not high up to rounding.
            pts[num[k] - 1] = high[k];
            axes.push(pts);
        }
        let mut grid = Self::from_points(axes)?;
        for k in 0..low.len() {
            grid.even[k] = Some((low[k], (num[k] - 1) as f64 / (high[k] - low[k])));
        }
        Ok(grid)
    }

    /// Explicit, strictly increasing breakpoints on each axis.
    pub fn from_points(axes: Vec<Vec<f64>>) -> Result<Self> {
        if axes.is_empty() {
            return Err(CoreError::new("points", "needs at least one axis"));
        }
        if axes.len() > MAX_AXES {
            return Err(CoreError::new(
                "points",
                format!(
                    "has {} axes; at most {} are supported",
                    axes.len(),
                    MAX_AXES
                ),
            ));
        }
        let mut len: usize = 1;
        for (k, pts) in axes.iter().enumerate() {
            if pts.len() < 2 {
                return Err(CoreError::new(
                    "points",
                    format!(
                        "axis {} has {} points; each axis needs at least 2",
                        k,
                        pts.len()
                    ),
                ));
            }
            check_finite("points", pts)?;
            if let Some(i) = pts.windows(2).position(|w| w[0] >= w[1]) {
                return Err(CoreError::new(
                    "points",
                    format!(
                        "axis {} must be strictly increasing, but point {} ({}) >= point {} ({})",
                        k,
                        i,
                        pts[i],
                        i + 1,
                        pts[i + 1]
                    ),
                ));
            }
            len = len
                .checked_mul(pts.len())
                .filter(|&l| l <= (1usize << 40))
                .ok_or_else(|| CoreError::new("num", "the grid has too many vertices"))?;
        }
        let n = axes.len();
        let strides = strides_of(&axes.iter().map(Vec::len).collect::<Vec<_>>());
        Ok(Grid {
            interpolation: Interpolation::Multilinear,
            even: vec![None; n],
            axes,
            strides,
            len,
        })
    }

    /// The same breakpoints with another interpolation; a discrete set takes none.
    pub fn with_interpolation(mut self, interpolation: Interpolation) -> Result<Self> {
        if self.is_discrete() && interpolation != Interpolation::Discrete {
            return Err(CoreError::new(
                "interpolation",
                "a discrete set has no interpolation (its contributions are one-hot)",
            ));
        }
        if interpolation == Interpolation::Discrete && !self.is_discrete() {
            return Err(CoreError::new(
                "interpolation",
                "a discrete set is made by Grid.discrete(n), not from breakpoints",
            ));
        }
        self.interpolation = interpolation;
        Ok(self)
    }

    /// A discrete set of `count >= 1` actions, numbered 0..count-1 (a gymnasium
    /// `Discrete(count)` space): one axis whose representative values are the indices, and
    /// an input's contribution is one-hot on its index.
    pub fn discrete(count: usize) -> Result<Self> {
        if !(1..=(1usize << 40)).contains(&count) {
            return Err(CoreError::new(
                "n",
                format!("a discrete set needs at least 1 action, got {}", count),
            ));
        }
        Ok(Grid {
            interpolation: Interpolation::Discrete,
            axes: vec![(0..count).map(|i| i as f64).collect()],
            even: vec![Some((0.0, 1.0))],
            strides: vec![1],
            len: count,
        })
    }

    pub fn interpolation(&self) -> Interpolation {
        self.interpolation
    }

    pub fn is_discrete(&self) -> bool {
        self.interpolation == Interpolation::Discrete
    }

    /// Refuses a discrete set where representative states are needed (the learners' state
    /// grid, the time to update, refinement): its points are action indices, not a space.
    pub fn check_state_grid(&self, arg: &str) -> Result<()> {
        if self.is_discrete() {
            return Err(CoreError::new(
                arg,
                "a discrete set (Grid.discrete) can only be an action grid, not a state grid",
            ));
        }
        Ok(())
    }

    /// `Grid::uniform` from a user's arrays: 1-D `low` and `high`, and `num` as one count for
    /// every axis or one per axis, each a whole number >= 2.
    pub fn from_arrays(low: ArrayRef, high: ArrayRef, num: ArrayRef) -> Result<Self> {
        let (lo, hi) = (low.vector("low")?, high.vector("high")?);
        let counts = match num.shape {
            [] => vec![num.data[0]; lo.len()],
            [k] if *k == lo.len() => num.data.to_vec(),
            s => {
                return Err(CoreError::new(
                    "num",
                    format!(
                        "expected an int or {} ints (one per axis), got shape {}",
                        lo.len(),
                        crate::input::shape_str(s)
                    ),
                ))
            }
        };
        let counts = counts
            .iter()
            .map(|&v| {
                if v.fract() == 0.0 && (2.0..1e12).contains(&v) {
                    Ok(v as usize)
                } else {
                    Err(CoreError::new(
                        "num",
                        format!("each axis needs a whole number of points >= 2, got {}", v),
                    ))
                }
            })
            .collect::<Result<Vec<usize>>>()?;
        Grid::uniform(lo, hi, &counts)
    }

    /// `Grid::from_points` from a user's arrays, one 1-D array per axis.
    pub fn from_point_arrays(axes: &[ArrayRef]) -> Result<Self> {
        let mut out = Vec::with_capacity(axes.len());
        for (k, a) in axes.iter().enumerate() {
            if a.shape.len() != 1 {
                return Err(CoreError::new(
                    "points",
                    format!(
                        "axis {} must be a 1-D sequence, got shape {}",
                        k,
                        crate::input::shape_str(a.shape)
                    ),
                ));
            }
            out.push(a.data.to_vec());
        }
        Grid::from_points(out)
    }

    /// A grid as saved: its breakpoints and whether it was built evenly spaced. An evenly
    /// spaced grid is rebuilt by `uniform` (so its O(1) cell lookup returns) only if that
    /// reproduces the saved breakpoints exactly.
    pub fn restore(
        axes: Vec<Vec<f64>>,
        uniform: bool,
        interpolation: Interpolation,
    ) -> Result<Self> {
        if interpolation == Interpolation::Discrete {
            let g = Grid::discrete(axes.first().map_or(0, Vec::len))?;
            if g.axes != axes {
                return Err(CoreError::new(
                    "points",
                    "a discrete set's points must be 0, 1, ..., n - 1",
                ));
            }
            return Ok(g);
        }
        Grid::restore_breakpoints(axes, uniform)?.with_interpolation(interpolation)
    }

    fn restore_breakpoints(axes: Vec<Vec<f64>>, uniform: bool) -> Result<Self> {
        if uniform && axes.iter().all(|a| a.len() >= 2) {
            let low: Vec<f64> = axes.iter().map(|a| a[0]).collect();
            let high: Vec<f64> = axes.iter().map(|a| a[a.len() - 1]).collect();
            let num: Vec<usize> = axes.iter().map(Vec::len).collect();
            if let Ok(g) = Grid::uniform(&low, &high, &num) {
                if g.axes == axes {
                    return Ok(g);
                }
            }
        }
        Grid::from_points(axes)
    }

    /// Number of axes, n.
    pub fn ndim(&self) -> usize {
        self.axes.len()
    }

    /// Number of representative vectors, N.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of vertices of one hyper cube, 2^n: the non-zero contribution values at most.
    pub fn corners(&self) -> usize {
        1 << self.ndim()
    }

    /// Number of contribution values a query has (some may be 0): 2^n for multilinear,
    /// n + 1 for simplex, 1 for a discrete set.
    pub fn contributions(&self) -> usize {
        match self.interpolation {
            Interpolation::Multilinear => self.corners(),
            Interpolation::Simplex => self.ndim() + 1,
            Interpolation::Discrete => 1,
        }
    }

    pub fn shape(&self) -> Vec<usize> {
        self.axes.iter().map(Vec::len).collect()
    }

    pub fn axes(&self) -> &[Vec<f64>] {
        &self.axes
    }

    pub fn low(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a[0]).collect()
    }

    pub fn high(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a[a.len() - 1]).collect()
    }

    /// Whether the grid was built evenly spaced (persisted so a round trip is exact).
    pub fn is_uniform(&self) -> bool {
        self.even.iter().all(Option::is_some)
    }

    /// The representative vector x^i of vertex `index`.
    pub fn vertex_into(&self, index: usize, out: &mut [f64]) {
        for (k, pts) in self.axes.iter().enumerate() {
            out[k] = pts[(index / self.strides[k]) % pts.len()];
        }
    }

    /// Checks an input's length and values before any table is touched.
    pub fn check_point(&self, arg: &str, x: &[f64]) -> Result<()> {
        if x.len() != self.ndim() {
            return Err(CoreError::new(
                arg,
                format!("expected {} coordinates, got {}", self.ndim(), x.len()),
            ));
        }
        self.check_values(arg, x)
    }

    /// Finite values; for a discrete set, action indices: whole numbers in [0, N).
    pub fn check_values(&self, arg: &str, values: &[f64]) -> Result<()> {
        check_finite(arg, values)?;
        if !self.is_discrete() {
            return Ok(());
        }
        let n = self.len as f64;
        match values
            .iter()
            .position(|&v| v.fract() != 0.0 || !(0.0..n).contains(&v))
        {
            None => Ok(()),
            Some(i) => Err(CoreError::new(
                arg,
                format!(
                    "expected action indices, whole numbers in [0, {}), got {} at position {}",
                    self.len, values[i], i
                ),
            )),
        }
    }

    /// The representative vectors x^i, row-major (N, n) in flat-index order.
    pub fn vertices(&self) -> Vec<f64> {
        let n = self.ndim();
        let mut v = vec![0.0; n * self.len];
        for (i, row) in v.chunks_exact_mut(n).enumerate() {
            self.vertex_into(i, row);
        }
        v
    }

    /// Checks a row-major batch of points against this grid: the number of rows.
    pub fn check_batch(&self, arg: &str, xs: &[f64]) -> Result<usize> {
        let b = check_rows(arg, xs, self.ndim())?;
        self.check_values(arg, xs)?;
        Ok(b)
    }
}

/// The strides of a C-order array of `shape`: how far apart in flat index neighbours on each
/// axis are.
pub fn strides_of(shape: &[usize]) -> Vec<usize> {
    let mut strides = vec![1usize; shape.len()];
    for k in (0..shape.len().saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * shape[k + 1];
    }
    strides
}
