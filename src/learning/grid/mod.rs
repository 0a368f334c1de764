//! Representative states (or actions): the vertices of a tessellation of a box into hyper
//! boxes, and the contribution value of each vertex for an input (paper, section 3.1).
//!
//! Vertices are numbered in numpy C order (last axis fastest), so a table with one row per
//! vertex reshapes to the grid's shape. Inputs outside the box are clamped to its boundary:
//! the contribution vector of an outside point is that of the nearest point of the box.

use crate::error::{CoreError, Result};
use crate::input::{check_finite, check_rows, ArrayRef, Layout};

/// The largest number of axes: 2^n corners must stay small enough to enumerate.
pub const MAX_AXES: usize = 16;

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

/// The cell of one axis that holds a coordinate, and where in it the coordinate lies.
#[derive(Debug, Clone, Copy)]
struct AxisCell {
    lower: usize,
    /// Position in the cell in units of the cell's own width (footnote 1), in [0, 1].
    t: f64,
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
        let mut strides = vec![1usize; n];
        for k in (0..n.saturating_sub(1)).rev() {
            strides[k] = strides[k + 1] * axes[k + 1].len();
        }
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

    #[inline(always)]
    fn cell(&self, k: usize, x: f64) -> AxisCell {
        let pts = &self.axes[k];
        let last = pts.len() - 1;
        // max/min rather than clamp, whose check that pts[0] <= pts[last] (true by
        // construction) costs a compare and a branch per axis of every query.
        let x = x.max(pts[0]).min(pts[last]);
        let lower = match self.even[k] {
            Some((low, inv_step)) => (((x - low) * inv_step) as usize).min(last - 1),
            None => pts.partition_point(|&p| p <= x).clamp(1, last) - 1,
        };
        // Rounding in the O(1) guess can land one cell off; the points themselves decide.
        let lower = if x < pts[lower] {
            lower - 1
        } else if x > pts[lower + 1] {
            lower + 1
        } else {
            lower
        };
        let t = (x - pts[lower]) / (pts[lower + 1] - pts[lower]);
        AxisCell { lower, t }
    }

    /// The contribution values of eq. (2)-(3): the 2^n vertices of the hyper cube holding `x`
    /// and, for each, the volume of the hyper box diagonal to it. Corner `c` takes the upper
    /// vertex on axis k when bit (n-1-k) of c is set, so indices come out increasing.
    /// `x` must have been checked with `check_point`.
    #[inline]
    pub fn weights_into(&self, x: &[f64], idx: &mut [usize], w: &mut [f64]) {
        match self.interpolation {
            Interpolation::Multilinear => self.multilinear_into(x, idx, w),
            Interpolation::Simplex => self.simplex_into(x, idx, w),
            Interpolation::Discrete => {
                idx[0] = x[0] as usize; // checked: a whole number in [0, N)
                w[0] = 1.0;
            }
        }
    }

    /// The n + 1 contribution values of the Kuhn simplex holding `x` (see `simplex`).
    #[inline]
    fn simplex_into(&self, x: &[f64], idx: &mut [usize], w: &mut [f64]) {
        let n = self.ndim();
        let (mut lower, mut f) = ([0usize; MAX_AXES], [0.0; MAX_AXES]);
        for k in 0..n {
            let AxisCell { lower: l, t } = self.cell(k, x[k]);
            lower[k] = l;
            f[k] = t;
        }
        crate::learning::simplex::weights_into(&lower[..n], &f[..n], &self.strides, idx, w);
    }

    /// Eq. (2)-(3) over the hyper cube; see `weights_into`.
    #[inline]
    fn multilinear_into(&self, x: &[f64], idx: &mut [usize], w: &mut [f64]) {
        let mut base = 0usize;
        idx[0] = 0;
        w[0] = 1.0;
        // Build the 2^n products axis by axis, doubling the filled prefix each time; offsets
        // are relative to the lowest vertex until its index is known.
        let mut filled = 1usize;
        for k in (0..self.ndim()).rev() {
            let AxisCell { lower, t } = self.cell(k, x[k]);
            let stride = self.strides[k];
            base += lower * stride;
            let (lo, hi) = idx[..2 * filled].split_at_mut(filled);
            for (l, h) in lo.iter().zip(hi.iter_mut()) {
                *h = *l + stride;
            }
            let (lo, hi) = w[..2 * filled].split_at_mut(filled);
            for (l, h) in lo.iter_mut().zip(hi.iter_mut()) {
                *h = *l * t; // eq. (3), the upper vertex: 1 - |x^i - x| = t
                *l *= 1.0 - t; // eq. (3), the lower vertex
            }
            filled *= 2;
        }
        for i in &mut idx[..filled] {
            *i += base;
        }
    }

    /// Convenience form of `weights_into` returning owned vectors.
    pub fn weights(&self, x: &[f64]) -> (Vec<usize>, Vec<f64>) {
        let mut idx = vec![0; self.contributions()];
        let mut w = vec![0.0; self.contributions()];
        self.weights_into(x, &mut idx, &mut w);
        (idx, w)
    }

    /// The vertex with the largest contribution value, and that value; ties go to the lowest
    /// index.
    pub fn dominant(&self, x: &[f64]) -> (usize, f64) {
        match self.interpolation {
            Interpolation::Multilinear => self.dominant_multilinear(x),
            Interpolation::Discrete => (x[0] as usize, 1.0),
            Interpolation::Simplex => {
                let (mut idx, mut w) = ([0usize; MAX_AXES + 1], [0.0; MAX_AXES + 1]);
                let c = self.contributions();
                self.simplex_into(x, &mut idx[..c], &mut w[..c]);
                let mut best = 0;
                for k in 1..c {
                    if w[k] > w[best] || (w[k] == w[best] && idx[k] < idx[best]) {
                        best = k;
                    }
                }
                (idx[best], w[best])
            }
        }
    }

    /// The multilinear contribution factorises over the axes, so the nearest vertex on each
    /// axis wins; a tie (the input exactly between two vertices) goes to the lower one, i.e.
    /// the lowest index.
    fn dominant_multilinear(&self, x: &[f64]) -> (usize, f64) {
        let mut index = 0usize;
        let mut value = 1.0;
        for (k, &xk) in x.iter().enumerate().take(self.ndim()) {
            let AxisCell { lower, t } = self.cell(k, xk);
            let (i, l) = if t > 0.5 {
                (lower + 1, t)
            } else {
                (lower, 1.0 - t)
            };
            index += i * self.strides[k];
            value *= l;
        }
        (index, value)
    }

    /// The index of the representative vector nearest to `x` (largest contribution value).
    pub fn nearest(&self, x: &[f64]) -> usize {
        self.dominant(x).0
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

    /// The sparse contribution vectors of one point or a batch: 2^n indices and values per
    /// row (eq. 2-3), and the layout the input had.
    pub fn weights_of(&self, x: ArrayRef) -> Result<(Vec<usize>, Vec<f64>, Layout)> {
        let layout = x.points("x", self.ndim())?;
        self.check_values("x", x.data)?;
        let c = self.contributions();
        let mut idx = vec![0usize; layout.rows() * c];
        let mut w = vec![0.0; layout.rows() * c];
        for ((x, i), wr) in x
            .data
            .chunks_exact(self.ndim())
            .zip(idx.chunks_exact_mut(c))
            .zip(w.chunks_exact_mut(c))
        {
            self.weights_into(x, i, wr);
        }
        Ok((idx, w, layout))
    }

    /// The dense contribution vectors (w_1^x, ..., w_N^x) of eq. (2): N values per row.
    pub fn dense_weights_of(&self, x: ArrayRef) -> Result<(Vec<f64>, Layout)> {
        let layout = x.points("x", self.ndim())?;
        self.check_values("x", x.data)?;
        let (len, c) = (self.len, self.contributions());
        let mut out = vec![0.0; layout.rows() * len];
        let (mut idx, mut w) = (vec![0; c], vec![0.0; c]);
        for (x, o) in x
            .data
            .chunks_exact(self.ndim())
            .zip(out.chunks_exact_mut(len))
        {
            self.weights_into(x, &mut idx, &mut w);
            for (&i, &wi) in idx.iter().zip(&w) {
                o[i] += wi;
            }
        }
        Ok((out, layout))
    }

    /// The dominant vertex of each point (see `dominant`).
    pub fn nearest_of(&self, x: ArrayRef) -> Result<(Vec<usize>, Layout)> {
        let layout = x.points("x", self.ndim())?;
        self.check_values("x", x.data)?;
        let found = x
            .data
            .chunks_exact(self.ndim())
            .map(|p| self.nearest(p))
            .collect();
        Ok((found, layout))
    }

    /// Checks a row-major batch of points against this grid: the number of rows.
    pub fn check_batch(&self, arg: &str, xs: &[f64]) -> Result<usize> {
        let b = check_rows(arg, xs, self.ndim())?;
        self.check_values(arg, xs)?;
        Ok(b)
    }
}

/// The dominant representative state of an input: the vertex with the largest contribution
/// value (eq. 2-3) and that value. The time to update (section 3.3, `timing`) watches it; any
/// tessellation that can say it will do, so the rule can be tested on toy lattices.
pub trait Dominant {
    /// `(flat vertex index, contribution value in [0, 1])`, ties to the lowest index.
    fn dominant(&self, x: &[f64]) -> (usize, f64);
}

impl<T: Dominant + ?Sized> Dominant for &T {
    fn dominant(&self, x: &[f64]) -> (usize, f64) {
        (**self).dominant(x)
    }
}

impl Dominant for Grid {
    fn dominant(&self, x: &[f64]) -> (usize, f64) {
        Grid::dominant(self, x)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::TestCaseError;

    fn paper_state_grid() -> Grid {
        Grid::uniform(&[0.0, 0.0], &[256.0, 220.0], &[9, 9]).unwrap()
    }

    #[test]
    fn flat_index_is_c_order() {
        let g = Grid::uniform(&[0.0, 0.0, 0.0], &[1.0, 2.0, 3.0], &[2, 3, 4]).unwrap();
        let mut v = [0.0; 3];
        g.vertex_into(12 + 2 * 4 + 3, &mut v);
        assert_eq!(v, [1.0, 2.0, 3.0]);
        assert_eq!(g.len(), 24);
    }

    #[test]
    fn paper_example_two_dimensional_areas() {
        // Fig. 1: the four areas of the boxes diagonal to each vertex.
        let g = Grid::uniform(&[0.0, 0.0], &[1.0, 1.0], &[2, 2]).unwrap();
        let (idx, w) = g.weights(&[0.25, 0.75]);
        assert_eq!(idx, vec![0, 1, 2, 3]);
        let expect = [0.75 * 0.25, 0.75 * 0.75, 0.25 * 0.25, 0.25 * 0.75];
        for (a, b) in w.iter().zip(expect) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn outside_is_clamped() {
        let g = paper_state_grid();
        assert_eq!(g.weights(&[-10.0, 300.0]), g.weights(&[0.0, 220.0]));
    }

    #[test]
    fn uneven_cells_use_their_own_width() {
        let g = Grid::from_points(vec![vec![0.0, 1.0, 5.0]]).unwrap();
        let (idx, w) = g.weights(&[2.0]);
        assert_eq!(idx, vec![1, 2]);
        assert!((w[0] - 0.75).abs() < 1e-15 && (w[1] - 0.25).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_grids() {
        assert_eq!(Grid::uniform(&[0.0], &[1.0], &[1]).unwrap_err().arg, "num");
        assert_eq!(Grid::uniform(&[1.0], &[1.0], &[3]).unwrap_err().arg, "low");
        assert_eq!(
            Grid::uniform(&[0.0], &[f64::NAN], &[3]).unwrap_err().arg,
            "high"
        );
        assert_eq!(
            Grid::uniform(&[0.0], &[1.0, 2.0], &[3]).unwrap_err().arg,
            "high"
        );
        assert_eq!(
            Grid::from_points(vec![vec![0.0, 2.0, 1.0]])
                .unwrap_err()
                .arg,
            "points"
        );
        assert_eq!(Grid::from_points(vec![]).unwrap_err().arg, "points");
        assert!(Grid::from_points(vec![vec![0.0, 1.0]; MAX_AXES + 1]).is_err());
    }

    #[test]
    fn dominant_ties_go_to_lowest_index() {
        let g = Grid::uniform(&[0.0], &[1.0], &[2]).unwrap();
        assert_eq!(g.dominant(&[0.5]), (0, 0.5));
        assert_eq!(g.dominant(&[0.50001]).0, 1);
    }

    /// Grids of `axes` axes with 2-6 uneven breakpoints each, interpolated as `kind`.
    pub(crate) fn arb_grid_of(
        axes: std::ops::Range<usize>,
        kind: Interpolation,
    ) -> impl Strategy<Value = Grid> {
        prop::collection::vec(
            prop::collection::vec(0.01f64..3.0, 1..6).prop_map(|gaps| {
                let mut pts = vec![-1.0];
                for g in gaps {
                    let last = *pts.last().unwrap();
                    pts.push(last + g);
                }
                pts
            }),
            axes,
        )
        .prop_map(move |axes| {
            Grid::from_points(axes)
                .unwrap()
                .with_interpolation(kind)
                .unwrap()
        })
    }

    /// Such a grid and a point in and around its box.
    pub(crate) fn arb_grid_and_point_of(
        axes: std::ops::Range<usize>,
        kind: Interpolation,
    ) -> impl Strategy<Value = (Grid, Vec<f64>)> {
        arb_grid_of(axes, kind).prop_flat_map(|g| {
            let n = g.ndim();
            (Just(g), prop::collection::vec(-3.0f64..20.0, n))
        })
    }

    /// Eq. (3)-(4): non-negative contribution values of vertices of the grid summing to one.
    pub(crate) fn assert_partition_of_unity(
        g: &Grid,
        x: &[f64],
    ) -> std::result::Result<(), TestCaseError> {
        let (idx, w) = g.weights(x);
        prop_assert_eq!(idx.len(), g.contributions());
        prop_assert!(w.iter().all(|&v| v >= 0.0));
        prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        prop_assert!(idx.iter().all(|&i| i < g.len()));
        Ok(())
    }

    /// Interpolating the vertices' coordinates returns the (clamped) input.
    pub(crate) fn assert_linear_precision(
        g: &Grid,
        x: &[f64],
    ) -> std::result::Result<(), TestCaseError> {
        let (idx, w) = g.weights(x);
        let mut v = vec![0.0; g.ndim()];
        let mut sum = vec![0.0; g.ndim()];
        for (&i, &wi) in idx.iter().zip(&w) {
            g.vertex_into(i, &mut v);
            for k in 0..g.ndim() {
                sum[k] += wi * v[k];
            }
        }
        let (lo, hi) = (g.low(), g.high());
        for k in 0..g.ndim() {
            prop_assert!((sum[k] - x[k].clamp(lo[k], hi[k])).abs() < 1e-9);
        }
        Ok(())
    }

    /// At vertex i the contribution is exactly e_i, and i dominates with value one.
    pub(crate) fn assert_exact_at_vertex(
        g: &Grid,
        i: usize,
    ) -> std::result::Result<(), TestCaseError> {
        let mut v = vec![0.0; g.ndim()];
        g.vertex_into(i, &mut v);
        let (idx, w) = g.weights(&v);
        for (&j, &wj) in idx.iter().zip(&w) {
            prop_assert_eq!(wj, if j == i { 1.0 } else { 0.0 });
        }
        prop_assert_eq!(g.dominant(&v), (i, 1.0));
        Ok(())
    }

    fn arb_grid() -> impl Strategy<Value = Grid> {
        arb_grid_of(1..5, Interpolation::Multilinear)
    }

    fn arb_grid_and_point() -> impl Strategy<Value = (Grid, Vec<f64>)> {
        arb_grid_and_point_of(1..5, Interpolation::Multilinear)
    }

    proptest! {
        #[test]
        fn weights_are_a_partition_of_unity((g, x) in arb_grid_and_point()) {
            assert_partition_of_unity(&g, &x)?;
            let (idx, _) = g.weights(&x);
            prop_assert!(idx.windows(2).all(|p| p[0] < p[1]));
        }

        #[test]
        fn weights_reproduce_the_input((g, x) in arb_grid_and_point()) {
            assert_linear_precision(&g, &x)?;
        }

        #[test]
        fn every_vertex_has_contribution_exactly_one(g in arb_grid(), pick in any::<prop::sample::Index>()) {
            assert_exact_at_vertex(&g, pick.index(g.len()))?;
        }

        #[test]
        fn dominant_is_the_largest_weight((g, x) in arb_grid_and_point()) {
            let (idx, w) = g.weights(&x);
            let (d, wd) = g.dominant(&x);
            let best = w.iter().cloned().fold(f64::MIN, f64::max);
            prop_assert!((wd - best).abs() < 1e-12);
            let pos = idx.iter().position(|&i| i == d).unwrap();
            prop_assert!((w[pos] - best).abs() < 1e-12);
        }

        #[test]
        fn uniform_matches_explicit_points(num in prop::collection::vec(2usize..7, 1..4), x in prop::collection::vec(-0.5f64..1.5, 3)) {
            let n = num.len();
            let lo = vec![0.0; n];
            let hi: Vec<f64> = (0..n).map(|k| 1.0 + k as f64).collect();
            let g = Grid::uniform(&lo, &hi, &num).unwrap();
            let h = Grid::from_points(g.axes().to_vec()).unwrap();
            let (i1, w1) = g.weights(&x[..n]);
            let (i2, w2) = h.weights(&x[..n]);
            prop_assert_eq!(i1, i2);
            for (a, b) in w1.iter().zip(&w2) { prop_assert!((a - b).abs() < 1e-15); }
        }
    }
}
