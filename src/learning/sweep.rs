//! What a sweep of offline replay over a fixed data set reads: the order of the transitions
//! (as given, or a seeded fresh permutation each sweep), and the contribution values of the
//! data's states, actions and next states, which do not change between sweeps.

use rand::rngs::Xoshiro256PlusPlus;
use rand::seq::SliceRandom;
use rand::SeedableRng;

use crate::learning::grid::Grid;
use crate::learning::transition::Transitions;

/// The sparse contribution values of every row of a batch on one grid.
#[derive(Debug, Clone)]
pub struct RowWeights {
    count: usize,
    idx: Vec<usize>,
    w: Vec<f64>,
}

impl RowWeights {
    /// `rows` must have been checked against `g`.
    pub fn of(g: &Grid, rows: &[f64]) -> Self {
        let (n, count) = (g.ndim(), g.contributions());
        let b = rows.len() / n;
        let mut idx = vec![0usize; b * count];
        let mut w = vec![0.0; b * count];
        for ((x, i), wr) in rows
            .chunks_exact(n)
            .zip(idx.chunks_exact_mut(count))
            .zip(w.chunks_exact_mut(count))
        {
            g.weights_into(x, i, wr);
        }
        RowWeights { count, idx, w }
    }

    #[inline]
    pub fn row(&self, k: usize) -> (&[usize], &[f64]) {
        let r = k * self.count..(k + 1) * self.count;
        (&self.idx[r.clone()], &self.w[r])
    }
}

/// The contribution values of a data set's states, actions and next states, which do not
/// change between sweeps.
#[derive(Debug, Clone)]
pub struct SweepCache {
    pub x: RowWeights,
    pub u: RowWeights,
    pub x_next: RowWeights,
}

/// The most contribution values a cache may hold (16 bytes each: 256 MiB).
const CACHE_LIMIT: usize = 1 << 24;

impl SweepCache {
    /// The cache of checked transitions, or None when it would be too large.
    pub fn build(state: &Grid, action: &Grid, t: &Transitions) -> Option<Self> {
        let per_row = 2 * state.contributions() + action.contributions();
        if t.len().saturating_mul(per_row) > CACHE_LIMIT {
            return None;
        }
        Some(SweepCache {
            x: RowWeights::of(state, t.x),
            u: RowWeights::of(action, t.u),
            x_next: RowWeights::of(state, t.x_next),
        })
    }
}

/// Runs `epochs` sweeps of `step` over `b` transitions, in order or in a seeded fresh
/// permutation each sweep; returns each sweep's mean absolute TD error.
pub fn sweeps(
    b: usize,
    epochs: usize,
    shuffle: Option<u64>,
    mut step: impl FnMut(usize) -> f64,
) -> Vec<f64> {
    let mut order: Vec<usize> = (0..b).collect();
    let mut rng = shuffle.map(Xoshiro256PlusPlus::seed_from_u64);
    (0..epochs)
        .map(|_| {
            if let Some(r) = rng.as_mut() {
                order.shuffle(r);
            }
            let total: f64 = order.iter().map(|&k| step(k).abs()).sum();
            if b == 0 {
                0.0
            } else {
                total / b as f64
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeded_sweeps_permute_and_repeat() {
        let order = |seed| {
            let mut seen = Vec::new();
            sweeps(50, 2, Some(seed), |k| {
                seen.push(k);
                0.0
            });
            seen
        };
        let a = order(4);
        assert_eq!(a, order(4));
        assert_ne!(a, order(5));
        let mut first: Vec<usize> = a[..50].to_vec();
        first.sort();
        assert_eq!(first, (0..50).collect::<Vec<_>>());
        assert_ne!(&a[..50], &a[50..], "each sweep draws a fresh permutation");
        let mut plain = Vec::new();
        sweeps(5, 1, None, |k| {
            plain.push(k);
            1.0
        });
        assert_eq!(plain, vec![0, 1, 2, 3, 4]);
    }
}
