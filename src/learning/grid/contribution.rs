//! The contribution value of each representative vertex for an input (paper, section 3.1):
//! eq. (2)-(3) over the hyper cube holding it (multilinear), the n + 1 vertices of its Kuhn
//! simplex (`simplex`), or one-hot for a discrete set. Inputs outside the box are clamped to
//! its boundary: the contribution vector of an outside point is that of the nearest point of
//! the box.

use super::{Grid, Interpolation, MAX_AXES};
use crate::error::Result;
use crate::input::{ArrayRef, Layout};
use crate::learning::simplex;

/// The cell of one axis that holds a coordinate, and where in it the coordinate lies.
#[derive(Debug, Clone, Copy)]
struct AxisCell {
    lower: usize,
    /// Position in the cell in units of the cell's own width (footnote 1), in [0, 1].
    t: f64,
}

/// The interval of breakpoints `pts` that holds `x` (clamped into the box; a point on a
/// breakpoint goes to the interval above it, the top point to the last interval).
#[inline]
pub fn interval(pts: &[f64], x: f64) -> usize {
    let last = pts.len() - 1;
    pts.partition_point(|&p| p <= x).clamp(1, last) - 1
}

impl Grid {
    #[inline(always)]
    fn cell(&self, k: usize, x: f64) -> AxisCell {
        let pts = &self.axes[k];
        let last = pts.len() - 1;
        // max/min rather than clamp, whose check that pts[0] <= pts[last] (true by
        // construction) costs a compare and a branch per axis of every query.
        let x = x.max(pts[0]).min(pts[last]);
        let lower = match self.even[k] {
            Some((low, inv_step)) => (((x - low) * inv_step) as usize).min(last - 1),
            None => interval(pts, x),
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
        simplex::weights_into(&lower[..n], &f[..n], &self.strides, idx, w);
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
