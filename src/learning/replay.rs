//! Offline replay of a fixed data set (the paper gives "the same data of experiences" to both
//! methods): `fit`'s sweeps, and replay until the greedy policy is stable, sweep by sweep, with
//! the data checked once and whatever a learner can reuse between sweeps (ContinuousQ: every
//! contribution value of the data set) computed once.

use rand::rngs::Xoshiro256PlusPlus;
use rand::seq::SliceRandom;
use rand::SeedableRng;

use crate::error::{CoreError, Result};
use crate::learning::grid::Grid;
use crate::learning::learner::{Learner, Transitions};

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

/// `epochs` sweeps over checked transitions, with `cache` (if any) serving every sweep.
pub fn replay<L: Learner + ?Sized>(
    l: &mut L,
    t: &Transitions,
    epochs: usize,
    shuffle: Option<u64>,
    cache: Option<&SweepCache>,
) -> Vec<f64> {
    let mut s = l.scratch();
    sweeps(t.len(), epochs, shuffle, |k| {
        l.replay_step(&mut s, t, cache, k)
    })
}

/// `fit`'s sweeps with every contribution value computed afresh.
pub fn replay_plain<L: Learner + ?Sized>(
    l: &mut L,
    t: &Transitions,
    epochs: usize,
    shuffle: Option<u64>,
) -> Vec<f64> {
    replay(l, t, epochs, shuffle, None)
}

/// When replay until stable stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StableOptions {
    /// Sweeps at most, >= 1.
    pub max_sweeps: usize,
    /// Sweeps without a change of the greedy snapshot that count as stable, >= 1.
    pub patience: usize,
    /// Sweeps at least before stopping as stable.
    pub min_sweeps: usize,
    /// Sweep k goes through a permutation seeded by `shuffle + k`; None: in order.
    pub shuffle: Option<u64>,
    /// False: always `max_sweeps`.
    pub until_stable: bool,
}

impl Default for StableOptions {
    fn default() -> Self {
        StableOptions {
            max_sweeps: 300,
            patience: 5,
            min_sweeps: 1,
            shuffle: None,
            until_stable: true,
        }
    }
}

impl StableOptions {
    pub fn check(&self) -> Result<()> {
        for (arg, v) in [("max_sweeps", self.max_sweeps), ("patience", self.patience)] {
            if v < 1 {
                return Err(CoreError::new(arg, format!("must be >= 1, got {}", v)));
            }
        }
        if let Some(s) = self.shuffle {
            if s.checked_add(self.max_sweeps as u64 - 1).is_none() {
                return Err(CoreError::new(
                    "shuffle",
                    format!(
                        "shuffle + max_sweeps - 1 must stay below 2**64 (one seed per sweep), \
                         got shuffle {}",
                        s
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// What replay until stable did: per sweep, the mean |TD error| and how many representative
/// states changed their greedy action.
#[derive(Debug, Clone, PartialEq)]
pub struct Stability {
    pub sweeps: usize,
    pub converged: bool,
    pub td: Vec<f64>,
    pub changed: Vec<usize>,
    pub patience: usize,
}

/// Replay until stable, one sweep at a time, so that a caller can report progress (or stop)
/// between sweeps without holding the learner.
#[derive(Debug)]
pub struct UntilStable<'t> {
    t: Transitions<'t>,
    opts: StableOptions,
    cache: Option<SweepCache>,
    /// The greedy snapshot (`QTable::best`) after the last sweep.
    prev: Vec<usize>,
    stable: usize,
    report: Stability,
    stopped: bool,
}

impl<'t> UntilStable<'t> {
    /// Checks the options and the data (once, for every sweep) and prepares the cache.
    pub fn new<L: Learner + ?Sized>(
        l: &L,
        t: Transitions<'t>,
        opts: StableOptions,
    ) -> Result<Self> {
        opts.check()?;
        if t.check(l.table())? == 0 {
            return Err(CoreError::new("x", "the data set is empty"));
        }
        let table = l.table();
        let cache = if opts.max_sweeps >= 2 {
            l.sweep_cache(&t)
        } else {
            None
        };
        Ok(UntilStable {
            t,
            opts,
            cache,
            prev: table.best().to_vec(),
            stable: 0,
            report: Stability {
                sweeps: 0,
                converged: false,
                td: Vec::new(),
                changed: Vec::new(),
                patience: opts.patience,
            },
            stopped: false,
        })
    }

    pub fn finished(&self) -> bool {
        self.stopped || self.report.converged || self.report.sweeps >= self.opts.max_sweeps
    }

    /// Ends the replay before it is finished (a caller's request).
    pub fn stop(&mut self) {
        self.stopped = true;
    }

    /// One sweep, exactly as `fit(epochs=1, shuffle=shuffle + k)` would run sweep k, then the
    /// comparison of the greedy snapshot with the previous one: (mean |TD error|, changed).
    pub fn sweep<L: Learner + ?Sized>(&mut self, l: &mut L) -> (f64, usize) {
        let k = self.report.sweeps;
        let seed = self.opts.shuffle.map(|s| s + k as u64); // checked in `StableOptions::check`
        let td = replay(l, &self.t, 1, seed, self.cache.as_ref())[0];
        let best = l.table().best();
        let changed = best.iter().zip(&self.prev).filter(|(a, b)| a != b).count();
        self.prev.copy_from_slice(best);
        self.stable = if changed == 0 { self.stable + 1 } else { 0 };
        let r = &mut self.report;
        r.td.push(td);
        r.changed.push(changed);
        r.sweeps += 1;
        r.converged = self.opts.until_stable
            && self.stable >= self.opts.patience
            && r.sweeps >= self.opts.min_sweeps;
        (td, changed)
    }

    pub fn report(&self) -> &Stability {
        &self.report
    }

    pub fn into_report(self) -> Stability {
        self.report
    }
}

/// Replays `t` into `l` until its greedy policy is stable (see `UntilStable`); after each sweep
/// `on_sweep(k, td, changed)` may return false to stop.
pub fn until_stable<L: Learner + ?Sized>(
    l: &mut L,
    t: Transitions,
    opts: StableOptions,
    mut on_sweep: impl FnMut(usize, f64, usize) -> bool,
) -> Result<Stability> {
    let mut run = UntilStable::new(l, t, opts)?;
    while !run.finished() {
        let (td, changed) = run.sweep(l);
        if !on_sweep(run.report().sweeps - 1, td, changed) {
            run.stop();
        }
    }
    Ok(run.into_report())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::continuous::ContinuousQ;
    use crate::learning::tabular::TabularQ;
    use rand::{RngExt, SeedableRng};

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

    fn grids() -> (Grid, Grid) {
        (
            Grid::uniform(&[0.0, 0.0], &[1.0, 1.0], &[5, 4]).unwrap(),
            Grid::uniform(&[-1.0], &[1.0], &[3]).unwrap(),
        )
    }

    /// A small data set with a reward that depends on the state, so the policy settles.
    struct Data {
        x: Vec<f64>,
        u: Vec<f64>,
        r: Vec<f64>,
        xn: Vec<f64>,
        term: Vec<bool>,
    }

    impl Data {
        fn new(b: usize, seed: u64) -> Self {
            let mut g = Xoshiro256PlusPlus::seed_from_u64(seed);
            let x: Vec<f64> = (0..2 * b).map(|_| g.random::<f64>()).collect();
            let u: Vec<f64> = (0..b).map(|_| g.random::<f64>() * 2.0 - 1.0).collect();
            let r = (0..b).map(|k| x[2 * k] * u[k]).collect();
            let xn = (0..2 * b).map(|_| g.random::<f64>()).collect();
            let term = (0..b).map(|k| k % 11 == 0).collect();
            Data { x, u, r, xn, term }
        }

        fn transitions(&self) -> Transitions<'_> {
            Transitions {
                x: &self.x,
                u: &self.u,
                r: &self.r,
                x_next: &self.xn,
                terminal: &self.term,
            }
        }
    }

    /// The loop the Python package ran before: `fit(epochs=1, shuffle=seed + k)` per sweep.
    fn python_loop<L: Learner>(l: &mut L, t: &Transitions, o: StableOptions) -> Stability {
        let mut prev = l.table().best().to_vec();
        let (mut td, mut changed, mut stable, mut converged) = (vec![], vec![], 0, false);
        for k in 0..o.max_sweeps {
            td.push(l.fit(t, 1, o.shuffle.map(|s| s + k as u64)).unwrap()[0]);
            let cur = l.table().best().to_vec();
            changed.push(cur.iter().zip(&prev).filter(|(a, b)| a != b).count());
            prev = cur;
            stable = if changed[k] == 0 { stable + 1 } else { 0 };
            if o.until_stable && stable >= o.patience && k + 1 >= o.min_sweeps {
                converged = true;
                break;
            }
        }
        Stability {
            sweeps: td.len(),
            converged,
            td,
            changed,
            patience: o.patience,
        }
    }

    fn equals_the_loop<L: Learner + Clone>(l: L) {
        let d = Data::new(300, 3);
        let t = d.transitions();
        for shuffle in [None, Some(7)] {
            for (patience, min_sweeps, until) in [(3, 1, true), (2, 20, true), (3, 1, false)] {
                let o = StableOptions {
                    max_sweeps: 60,
                    patience,
                    min_sweeps,
                    shuffle,
                    until_stable: until,
                };
                let (mut a, mut b) = (l.clone(), l.clone());
                let want = python_loop(&mut a, &t, o);
                let got = until_stable(&mut b, t, o, |_, _, _| true).unwrap();
                assert_eq!(got, want);
                assert_eq!(a.table().q(), b.table().q());
                assert!(got.sweeps > 1, "the test must run several sweeps");
            }
        }
    }

    #[test]
    fn until_stable_equals_the_per_sweep_loop() {
        let (s, a) = grids();
        equals_the_loop(ContinuousQ::new(s.clone(), a.clone(), 0.3, 0.8).unwrap());
        equals_the_loop(TabularQ::new(s, a, 0.3, 0.8).unwrap());
    }

    #[test]
    fn until_stable_stops_on_request_and_rejects_bad_options() {
        let (s, a) = grids();
        let mut l = ContinuousQ::new(s, a, 0.3, 0.8).unwrap();
        let d = Data::new(50, 1);
        let t = d.transitions();
        let mut seen = vec![];
        let o = StableOptions::default();
        let got = until_stable(&mut l, t, o, |k, _, _| {
            seen.push(k);
            k < 2
        })
        .unwrap();
        assert_eq!((got.sweeps, got.converged, seen), (3, false, vec![0, 1, 2]));
        let q = l.table().q().to_vec();
        for (bad, arg) in [
            (StableOptions { max_sweeps: 0, ..o }, "max_sweeps"),
            (StableOptions { patience: 0, ..o }, "patience"),
            (
                StableOptions {
                    shuffle: Some(u64::MAX),
                    ..o
                },
                "shuffle",
            ),
        ] {
            assert_eq!(
                until_stable(&mut l, t, bad, |_, _, _| true)
                    .unwrap_err()
                    .arg,
                arg
            );
        }
        let empty = Transitions {
            x: &[],
            u: &[],
            r: &[],
            x_next: &[],
            terminal: &[],
        };
        assert_eq!(
            until_stable(&mut l, empty, o, |_, _, _| true)
                .unwrap_err()
                .arg,
            "x"
        );
        assert_eq!(l.table().q(), &q[..], "a rejected call learns nothing");
    }
}
