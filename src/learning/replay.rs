//! Offline replay of a fixed data set (the paper gives "the same data of experiences" to both
//! methods) until the greedy policy is stable, sweep by sweep, with the data checked once and
//! whatever a learner can reuse between sweeps (ContinuousQ: every contribution value of the
//! data set, `SweepCache`) computed once.

use crate::error::{CoreError, Result};
use crate::input::check_nonempty;
use crate::learning::learner::Learner;
use crate::learning::sweep::SweepCache;
use crate::learning::transition::Transitions;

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
        check_nonempty("x", t.check(l.table())?)?;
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
        let td = l.replay(&self.t, 1, seed, self.cache.as_ref())[0];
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
    use crate::learning::grid::Grid;
    use crate::learning::tabular::TabularQ;
    use rand::rngs::Xoshiro256PlusPlus;
    use rand::{RngExt, SeedableRng};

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

    /// What replay until stable must equal: `fit(epochs=1, shuffle=seed + k)` per sweep, and the
    /// comparison of the greedy snapshots in between.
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
