//! The `Learner` trait through which both learners are driven, one transition or a batch, and
//! offline replay of a fixed data set (the paper gives "the same data of experiences" to both
//! methods). Implementors supply the unchecked arithmetic of their equations; the checked,
//! single and batched forms follow from it, so every input is validated here once.

use crate::error::{CoreError, Result};
use crate::input::{check_finite, ArrayRef, Layout};
use crate::learning::sweep::{sweeps, SweepCache};
use crate::learning::table::QTable;
use crate::learning::transition::{Transition, Transitions};

/// `v` as one row of the state (`axis = 0`) or action (`axis = 1`) space, or an error.
fn one_row<'v, L: Learner + ?Sized>(
    l: &L,
    arg: &str,
    v: &'v [f64],
    axis: usize,
) -> Result<&'v [f64]> {
    let t = l.table();
    let g = if axis == 0 {
        t.state_grid()
    } else {
        t.action_grid()
    };
    g.check_point(arg, v)?;
    Ok(v)
}

fn describe(l: Layout) -> String {
    match l {
        Layout::One => "one point".to_string(),
        Layout::Batch(b) => format!("a batch of {}", b),
    }
}

/// Reusable buffers for the non-zero state and action contribution values of one query.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    pub xi: Vec<usize>,
    pub xw: Vec<f64>,
    pub ui: Vec<usize>,
    pub uw: Vec<f64>,
    pub ni: Vec<usize>,
    pub nw: Vec<f64>,
    pub acc: Acc,
}

/// Per-action sums of one query (the greedy contribution vector of eq. 6, or eq. 5 at each
/// action of a discrete set), kept here so that no query allocates.
#[derive(Debug, Clone, Default)]
pub struct Acc {
    /// One entry per representative action, all zero between queries.
    pub dense: Vec<f64>,
    /// The (action, sum) pairs a query found non-zero.
    pub sparse: Vec<(usize, f64)>,
}

impl Scratch {
    pub fn for_table(t: &QTable) -> Self {
        let (cs, ca) = (
            t.state_grid().contributions(),
            t.action_grid().contributions(),
        );
        Scratch {
            xi: vec![0; cs],
            xw: vec![0.0; cs],
            ui: vec![0; ca],
            uw: vec![0.0; ca],
            ni: vec![0; cs],
            nw: vec![0.0; cs],
            acc: Acc {
                dense: vec![0.0; t.width()],
                sparse: Vec::with_capacity(cs.min(t.width())),
            },
        }
    }
}

/// A per-state computation writing its outputs into a slice (see `Learner::map_states`).
pub type StateMap<'f> = dyn Fn(&mut Scratch, &[f64], &mut [f64]) + 'f;

/// A Q-learner on a grid of representative states and actions. The trait is object safe, so
/// the Python layer holds either learner as a `Box<dyn Learner>`.
pub trait Learner: Send + Sync {
    fn table(&self) -> &QTable;
    fn table_mut(&mut self) -> &mut QTable;
    /// The class name a user sees ("ContinuousQ", "TabularQ"), also the saved files' `kind`.
    fn kind(&self) -> &'static str;

    fn q_value_with(&self, s: &mut Scratch, x: &[f64], u: &[f64]) -> f64;
    fn max_q_with(&self, s: &mut Scratch, x: &[f64]) -> f64;
    /// Writes the dense M-vector of action contribution values of the greedy policy.
    fn greedy_contribution_with(&self, s: &mut Scratch, x: &[f64], out: &mut [f64]);
    fn greedy_action_with(&self, s: &mut Scratch, x: &[f64], out: &mut [f64]);
    /// Learns one checked transition; returns the TD error r + gamma maxQ(x') - Q(x, u).
    fn update_with(&mut self, s: &mut Scratch, t: &Transition) -> f64;

    fn scratch(&self) -> Scratch {
        Scratch::for_table(self.table())
    }

    fn dims(&self) -> (usize, usize) {
        let t = self.table();
        (t.state_grid().ndim(), t.action_grid().ndim())
    }

    /// Q(x, u) of one checked pair: eq. (5), or eq. (1)'s entry.
    fn q_value(&self, x: &[f64], u: &[f64]) -> Result<f64> {
        Ok(self.q_value_batch(one_row(self, "x", x, 0)?, one_row(self, "u", u, 1)?)?[0])
    }

    /// maxQ of one checked state: eq. (8), or eq. (1)'s max.
    fn max_q(&self, x: &[f64]) -> Result<f64> {
        Ok(self.max_q_batch(one_row(self, "x", x, 0)?)?[0])
    }

    /// The greedy motor command of one checked state (eq. 6-7).
    fn greedy_action(&self, x: &[f64]) -> Result<Vec<f64>> {
        self.greedy_action_batch(one_row(self, "x", x, 0)?)
    }

    /// The greedy action contribution vector of one checked state (eq. 6).
    fn greedy_contribution(&self, x: &[f64]) -> Result<Vec<f64>> {
        self.greedy_contribution_batch(one_row(self, "x", x, 0)?)
    }

    /// Applies `f` to every state of a row-major batch, writing `width` outputs per state.
    fn map_states(&self, xs: &[f64], width: usize, f: &StateMap) -> Result<Vec<f64>> {
        let n = self.dims().0;
        let b = self.table().state_grid().check_batch("x", xs)?;
        let mut out = vec![0.0; b * width];
        let mut s = self.scratch();
        for (x, o) in xs.chunks_exact(n).zip(out.chunks_exact_mut(width)) {
            f(&mut s, x, o);
        }
        Ok(out)
    }

    fn max_q_batch(&self, xs: &[f64]) -> Result<Vec<f64>> {
        self.map_states(xs, 1, &|s, x, o| o[0] = self.max_q_with(s, x))
    }

    fn greedy_action_batch(&self, xs: &[f64]) -> Result<Vec<f64>> {
        let m = self.dims().1;
        self.map_states(xs, m, &|s, x, o| self.greedy_action_with(s, x, o))
    }

    fn greedy_contribution_batch(&self, xs: &[f64]) -> Result<Vec<f64>> {
        let width = self.table().width();
        self.map_states(xs, width, &|s, x, o| self.greedy_contribution_with(s, x, o))
    }

    fn q_value_batch(&self, xs: &[f64], us: &[f64]) -> Result<Vec<f64>> {
        let (n, m) = self.dims();
        let b = self.table().state_grid().check_batch("x", xs)?;
        if self.table().action_grid().check_batch("u", us)? != b {
            return Err(CoreError::new(
                "u",
                format!("has {} rows but x has {}", us.len() / m, b),
            ));
        }
        let mut s = self.scratch();
        Ok(xs
            .chunks_exact(n)
            .zip(us.chunks_exact(m))
            .map(|(x, u)| self.q_value_with(&mut s, x, u))
            .collect())
    }

    /// Q(x, u) for one pair, or for two batches of the same length, from a user's arrays.
    fn q_value_of(&self, x: ArrayRef, u: ArrayRef) -> Result<(Vec<f64>, Layout)> {
        let (n, m) = self.dims();
        let lx = x.points("x", n)?;
        // One action per state of a batch may come as (B,) when actions have one axis.
        let lu = match (lx, u.shape) {
            (Layout::Batch(b), [k]) if m == 1 && *k == b => Layout::Batch(b),
            _ => u.points("u", m)?,
        };
        if lx != lu {
            return Err(CoreError::new(
                "u",
                format!(
                    "x and u must both be single points or both batches of the same length, \
                     got {} and {}",
                    describe(lx),
                    describe(lu)
                ),
            ));
        }
        Ok((self.q_value_batch(x.data, u.data)?, lx))
    }

    /// maxQ (eq. 8, or eq. 1's max) of one state or a batch, from a user's array.
    fn max_q_of(&self, x: ArrayRef) -> Result<(Vec<f64>, Layout)> {
        let l = x.points("x", self.dims().0)?;
        Ok((self.max_q_batch(x.data)?, l))
    }

    /// The greedy motor command (eq. 6-7) of one state or a batch, from a user's array.
    fn greedy_action_of(&self, x: ArrayRef) -> Result<(Vec<f64>, Layout)> {
        let l = x.points("x", self.dims().0)?;
        Ok((self.greedy_action_batch(x.data)?, l))
    }

    /// The greedy action contribution vector (eq. 6) of one state or a batch.
    fn greedy_contribution_of(&self, x: ArrayRef) -> Result<(Vec<f64>, Layout)> {
        let l = x.points("x", self.dims().0)?;
        Ok((self.greedy_contribution_batch(x.data)?, l))
    }

    /// Learns one transition given as a user's arrays (each a single point).
    fn update_of(
        &mut self,
        x: ArrayRef,
        u: ArrayRef,
        r: f64,
        x_next: ArrayRef,
        terminal: bool,
    ) -> Result<f64> {
        let (n, m) = self.dims();
        let one = "update takes one transition; use update_batch for a batch";
        let t = Transition {
            x: x.point("x", n, one)?,
            u: u.point("u", m, one)?,
            r,
            x_next: x_next.point("x_next", n, one)?,
            terminal,
        };
        self.update(&t)
    }

    /// Checks one transition against the grids (each argument named in the error).
    fn check_transition(&self, t: &Transition) -> Result<()> {
        let (sg, ag) = (self.table().state_grid(), self.table().action_grid());
        sg.check_point("x", t.x)?;
        ag.check_point("u", t.u)?;
        check_finite("r", &[t.r])?;
        sg.check_point("x_next", t.x_next)
    }

    /// Learns one transition after checking it.
    fn update(&mut self, t: &Transition) -> Result<f64> {
        self.check_transition(t)?;
        let mut s = self.scratch();
        Ok(self.update_with(&mut s, t))
    }

    /// The updates of a batch applied in order; nothing is learned if any row is bad.
    fn update_batch(&mut self, t: &Transitions) -> Result<Vec<f64>> {
        let b = t.check(self.table())?;
        let (n, m) = self.dims();
        let mut s = self.scratch();
        Ok((0..b)
            .map(|k| self.update_with(&mut s, &t.get(k, n, m)))
            .collect())
    }

    /// Offline replay of a fixed data set for `epochs` sweeps, in order or, with
    /// `shuffle = Some(seed)`, in a fresh permutation each sweep. Returns each sweep's
    /// mean absolute TD error.
    fn fit(&mut self, t: &Transitions, epochs: usize, shuffle: Option<u64>) -> Result<Vec<f64>> {
        t.check(self.table())?;
        let cache = if epochs >= 2 {
            self.sweep_cache(t)
        } else {
            None
        };
        Ok(self.replay(t, epochs, shuffle, cache.as_ref()))
    }

    /// `epochs` sweeps of `replay_step` over checked transitions, with `cache` (if any) serving
    /// every sweep; returns each sweep's mean absolute TD error.
    fn replay(
        &mut self,
        t: &Transitions,
        epochs: usize,
        shuffle: Option<u64>,
        cache: Option<&SweepCache>,
    ) -> Vec<f64> {
        let mut s = self.scratch();
        sweeps(t.len(), epochs, shuffle, |k| {
            self.replay_step(&mut s, t, cache, k)
        })
    }

    /// Work on checked transitions that does not change between sweeps, for a learner that
    /// can reuse it (see `replay_step`); None to compute everything afresh.
    fn sweep_cache(&self, _t: &Transitions) -> Option<SweepCache> {
        None
    }

    /// Learns transition `k` of checked transitions during replay, from `cache` if given.
    fn replay_step(
        &mut self,
        s: &mut Scratch,
        t: &Transitions,
        _cache: Option<&SweepCache>,
        k: usize,
    ) -> f64 {
        let (n, m) = self.dims();
        self.update_with(s, &t.get(k, n, m))
    }
}
