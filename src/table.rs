//! What the two learners share: the representative states and actions, the table Q_ij with
//! one row per representative state and one column per representative action, the greedy
//! representative action of every row (kept up to date as entries change, so that a greedy
//! action costs the rows it reads, not N x M), the hyper-parameters and the exploration
//! generator; and the `Learner` trait through which both are driven, single or batched.

use crate::error::{check_finite, check_rows, CoreError, Result};
use crate::grid::Grid;
use crate::rng::Xoshiro256pp;

#[derive(Debug, Clone)]
pub struct QTable {
    state: Grid,
    action: Grid,
    alpha: f64,
    gamma: f64,
    q: Vec<f64>,
    /// argmax_j Q_ij for each representative state i; ties go to the lowest j.
    best: Vec<usize>,
    /// The representative actions u^j, row-major (M, m), for eq. (7).
    actions: Vec<f64>,
    rng: Xoshiro256pp,
}

pub fn check_alpha(alpha: f64) -> Result<f64> {
    if alpha.is_finite() && alpha > 0.0 && alpha <= 1.0 {
        Ok(alpha)
    } else {
        Err(CoreError::new(
            "alpha",
            format!("the learning rate must lie in (0, 1], got {}", alpha),
        ))
    }
}

pub fn check_gamma(gamma: f64) -> Result<f64> {
    if gamma.is_finite() && (0.0..1.0).contains(&gamma) {
        Ok(gamma)
    } else {
        Err(CoreError::new(
            "gamma",
            format!("the discount factor must lie in [0, 1), got {}", gamma),
        ))
    }
}

impl QTable {
    pub fn new(
        state: Grid,
        action: Grid,
        alpha: f64,
        gamma: f64,
        seed: Option<u64>,
    ) -> Result<Self> {
        let alpha = check_alpha(alpha)?;
        let gamma = check_gamma(gamma)?;
        let (n_states, n_actions) = (state.len(), action.len());
        let size = n_states
            .checked_mul(n_actions)
            .filter(|&s| s <= (1usize << 34))
            .ok_or_else(|| {
                CoreError::new(
                    "state_grid",
                    format!(
                        "{} states x {} actions is too large a table",
                        n_states, n_actions
                    ),
                )
            })?;
        let m = action.ndim();
        let mut actions = vec![0.0; n_actions * m];
        for j in 0..n_actions {
            action.vertex_into(j, &mut actions[j * m..(j + 1) * m]);
        }
        let rng = match seed {
            Some(s) => Xoshiro256pp::seed_from_u64(s),
            None => Xoshiro256pp::from_entropy(),
        };
        Ok(QTable {
            state,
            action,
            alpha,
            gamma,
            q: vec![0.0; size], // step 1 of the algorithm: Q = 0 everywhere
            best: vec![0; n_states],
            actions,
            rng,
        })
    }

    pub fn state_grid(&self) -> &Grid {
        &self.state
    }
    pub fn action_grid(&self) -> &Grid {
        &self.action
    }
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
    pub fn gamma(&self) -> f64 {
        self.gamma
    }
    pub fn set_alpha(&mut self, alpha: f64) -> Result<()> {
        self.alpha = check_alpha(alpha)?;
        Ok(())
    }
    pub fn set_gamma(&mut self, gamma: f64) -> Result<()> {
        self.gamma = check_gamma(gamma)?;
        Ok(())
    }

    /// Number of representative actions, M (the row length).
    pub fn width(&self) -> usize {
        self.action.len()
    }

    pub fn q(&self) -> &[f64] {
        &self.q
    }

    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.q[i * self.width() + j]
    }

    /// Replaces the whole table; it is left as it was if `values` is rejected.
    pub fn set_q(&mut self, values: &[f64]) -> Result<()> {
        if values.len() != self.q.len() {
            return Err(CoreError::new(
                "q",
                format!(
                    "expected {} x {} = {} values, got {}",
                    self.state.len(),
                    self.width(),
                    self.q.len(),
                    values.len()
                ),
            ));
        }
        check_finite("q", values)?;
        self.q.copy_from_slice(values);
        for i in 0..self.state.len() {
            self.rescan(i);
        }
        Ok(())
    }

    /// The greedy representative action index of every representative state.
    pub fn best(&self) -> &[usize] {
        &self.best
    }

    #[inline]
    pub fn best_of(&self, i: usize) -> usize {
        self.best[i]
    }

    /// The representative action vector u^j.
    #[inline]
    pub fn action_vector(&self, j: usize) -> &[f64] {
        let m = self.action.ndim();
        &self.actions[j * m..(j + 1) * m]
    }

    fn rescan(&mut self, i: usize) {
        let row = &self.q[i * self.width()..(i + 1) * self.width()];
        let mut b = 0;
        for (j, &v) in row.iter().enumerate().skip(1) {
            if v > row[b] {
                b = j;
            }
        }
        self.best[i] = b;
    }

    /// Moves Q_ij a fraction `rate` of the way toward `target`, keeping the row's argmax.
    #[inline]
    pub fn relax(&mut self, i: usize, j: usize, rate: f64, target: f64) {
        self.relax_block(&[i], &[1.0], &[j], &[1.0], rate, target);
    }

    /// Moves every Q_ij of a block of rows and columns toward one `target`, each a fraction
    /// `alpha * row_w[i] * col_w[j]` of the way, then repairs the argmax of each row once.
    /// Returns sum_i row_w[i] sum_j col_w[j] Q_ij from before the move: for contribution values
    /// that is Q(x, u) of eq. (5), read in the same pass.
    #[allow(clippy::too_many_arguments)]
    pub fn relax_block(
        &mut self,
        rows: &[usize],
        row_w: &[f64],
        cols: &[usize],
        col_w: &[f64],
        alpha: f64,
        target: f64,
    ) -> f64 {
        let width = self.width();
        let mut before = 0.0;
        for (&i, &wi) in rows.iter().zip(row_w) {
            if wi == 0.0 {
                continue;
            }
            let b = self.best[i];
            let row = &mut self.q[i * width..(i + 1) * width];
            let mut best_fell = false;
            let mut row_sum = 0.0;
            for (&j, &wj) in cols.iter().zip(col_w) {
                let old = row[j];
                row_sum += wj * old;
                let new = old + alpha * wi * wj * (target - old);
                row[j] = new;
                best_fell |= j == b && new < old;
            }
            before += wi * row_sum;
            if best_fell {
                // The best entry may have fallen below another: only a rescan can tell.
                self.rescan(i);
            } else {
                let mut b = b;
                for &j in cols {
                    let (v, vb) = (row[j], row[b]);
                    if v > vb || (v == vb && j < b) {
                        b = j;
                    }
                }
                self.best[i] = b;
            }
        }
        before
    }

    /// A uniform random action in the action box (the paper explores with random actions).
    pub fn random_action_into(&mut self, out: &mut [f64]) {
        let (lo, hi) = (self.action.low(), self.action.high());
        for k in 0..out.len() {
            out[k] = lo[k] + (hi[k] - lo[k]) * self.rng.next_f64();
        }
    }

    pub fn rng(&mut self) -> &mut Xoshiro256pp {
        &mut self.rng
    }

    pub fn rng_state(&self) -> [u64; 4] {
        self.rng.state()
    }

    pub fn set_rng_state(&mut self, s: [u64; 4]) -> Result<()> {
        self.rng = Xoshiro256pp::from_state(s)
            .ok_or_else(|| CoreError::new("rng_state", "the all-zero state is not valid"))?;
        Ok(())
    }
}

/// A batch of transitions (x, u, r, x', terminal), each array row-major.
#[derive(Debug, Clone, Copy)]
pub struct Transitions<'a> {
    pub x: &'a [f64],
    pub u: &'a [f64],
    pub r: &'a [f64],
    pub x_next: &'a [f64],
    /// Empty means no transition is terminal.
    pub terminal: &'a [bool],
}

impl Transitions<'_> {
    #[inline]
    pub fn is_terminal(&self, k: usize) -> bool {
        self.terminal.get(k).copied().unwrap_or(false)
    }

    /// Checks every transition before any is learned, so that a bad row changes nothing.
    pub fn check(&self, table: &QTable) -> Result<usize> {
        let (n, m) = (table.state_grid().ndim(), table.action_grid().ndim());
        let b = check_rows("x", self.x, n)?;
        let sizes = [
            ("u", check_rows("u", self.u, m)?),
            ("r", self.r.len()),
            ("x_next", check_rows("x_next", self.x_next, n)?),
        ];
        for (arg, len) in sizes {
            if len != b {
                return Err(CoreError::new(
                    arg,
                    format!("has {} transitions but x has {}", len, b),
                ));
            }
        }
        if !self.terminal.is_empty() && self.terminal.len() != b {
            return Err(CoreError::new(
                "terminal",
                format!("has {} transitions but x has {}", self.terminal.len(), b),
            ));
        }
        check_finite("x", self.x)?;
        check_finite("u", self.u)?;
        check_finite("r", self.r)?;
        check_finite("x_next", self.x_next)?;
        Ok(b)
    }
}

/// Reusable buffers for the 2^n state and 2^m action contribution values.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    pub xi: Vec<usize>,
    pub xw: Vec<f64>,
    pub ui: Vec<usize>,
    pub uw: Vec<f64>,
    pub ni: Vec<usize>,
    pub nw: Vec<f64>,
}

impl Scratch {
    pub fn for_table(t: &QTable) -> Self {
        let (cs, ca) = (t.state_grid().corners(), t.action_grid().corners());
        Scratch {
            xi: vec![0; cs],
            xw: vec![0.0; cs],
            ui: vec![0; ca],
            uw: vec![0.0; ca],
            ni: vec![0; cs],
            nw: vec![0.0; cs],
        }
    }
}

/// A per-state computation writing its outputs into a slice (see `Learner::map_states`).
pub type StateMap<L> = dyn Fn(&L, &mut Scratch, &[f64], &mut [f64]);

/// A Q-learner on a grid of representative states and actions. Implementors give the
/// unchecked arithmetic of their equations; the checked, single and batched forms follow.
pub trait Learner: Sized {
    fn table(&self) -> &QTable;
    fn table_mut(&mut self) -> &mut QTable;

    fn q_value_with(&self, s: &mut Scratch, x: &[f64], u: &[f64]) -> f64;
    fn max_q_with(&self, s: &mut Scratch, x: &[f64]) -> f64;
    /// Writes the dense M-vector of action contribution values of the greedy policy.
    fn greedy_contribution_with(&self, s: &mut Scratch, x: &[f64], out: &mut [f64]);
    fn greedy_action_with(&self, s: &mut Scratch, x: &[f64], out: &mut [f64]);
    /// Learns one transition; returns the TD error r + gamma maxQ(x') - Q(x, u).
    fn update_with(
        &mut self,
        s: &mut Scratch,
        x: &[f64],
        u: &[f64],
        r: f64,
        x_next: &[f64],
        terminal: bool,
    ) -> f64;

    fn scratch(&self) -> Scratch {
        Scratch::for_table(self.table())
    }

    fn check_state(&self, arg: &str, x: &[f64]) -> Result<()> {
        self.table().state_grid().check_point(arg, x)
    }

    fn check_action(&self, arg: &str, u: &[f64]) -> Result<()> {
        self.table().action_grid().check_point(arg, u)
    }

    fn q_value(&self, x: &[f64], u: &[f64]) -> Result<f64> {
        self.check_state("x", x)?;
        self.check_action("u", u)?;
        Ok(self.q_value_with(&mut self.scratch(), x, u))
    }

    fn max_q(&self, x: &[f64]) -> Result<f64> {
        self.check_state("x", x)?;
        Ok(self.max_q_with(&mut self.scratch(), x))
    }

    fn greedy_action(&self, x: &[f64]) -> Result<Vec<f64>> {
        self.check_state("x", x)?;
        let mut out = vec![0.0; self.table().action_grid().ndim()];
        self.greedy_action_with(&mut self.scratch(), x, &mut out);
        Ok(out)
    }

    fn greedy_contribution(&self, x: &[f64]) -> Result<Vec<f64>> {
        self.check_state("x", x)?;
        let mut out = vec![0.0; self.table().width()];
        self.greedy_contribution_with(&mut self.scratch(), x, &mut out);
        Ok(out)
    }

    /// Applies `f` to every state of a row-major batch, writing `width` outputs per state.
    fn map_states(&self, xs: &[f64], width: usize, f: &StateMap<Self>) -> Result<Vec<f64>> {
        let n = self.table().state_grid().ndim();
        let b = check_rows("x", xs, n)?;
        check_finite("x", xs)?;
        let mut out = vec![0.0; b * width];
        let mut s = self.scratch();
        for (x, o) in xs.chunks_exact(n).zip(out.chunks_exact_mut(width)) {
            f(self, &mut s, x, o);
        }
        Ok(out)
    }

    fn max_q_batch(&self, xs: &[f64]) -> Result<Vec<f64>> {
        self.map_states(xs, 1, &|l, s, x, o| o[0] = l.max_q_with(s, x))
    }

    fn greedy_action_batch(&self, xs: &[f64]) -> Result<Vec<f64>> {
        let m = self.table().action_grid().ndim();
        self.map_states(xs, m, &|l, s, x, o| l.greedy_action_with(s, x, o))
    }

    fn greedy_contribution_batch(&self, xs: &[f64]) -> Result<Vec<f64>> {
        let width = self.table().width();
        self.map_states(xs, width, &|l, s, x, o| l.greedy_contribution_with(s, x, o))
    }

    fn q_value_batch(&self, xs: &[f64], us: &[f64]) -> Result<Vec<f64>> {
        let (n, m) = (
            self.table().state_grid().ndim(),
            self.table().action_grid().ndim(),
        );
        let b = check_rows("x", xs, n)?;
        if check_rows("u", us, m)? != b {
            return Err(CoreError::new(
                "u",
                format!("has {} rows but x has {}", us.len() / m, b),
            ));
        }
        check_finite("x", xs)?;
        check_finite("u", us)?;
        let mut s = self.scratch();
        Ok(xs
            .chunks_exact(n)
            .zip(us.chunks_exact(m))
            .map(|(x, u)| self.q_value_with(&mut s, x, u))
            .collect())
    }

    fn update(
        &mut self,
        x: &[f64],
        u: &[f64],
        r: f64,
        x_next: &[f64],
        terminal: bool,
    ) -> Result<f64> {
        self.check_state("x", x)?;
        self.check_action("u", u)?;
        check_finite("r", &[r])?;
        self.check_state("x_next", x_next)?;
        let mut s = self.scratch();
        Ok(self.update_with(&mut s, x, u, r, x_next, terminal))
    }

    /// The updates of a batch applied in order; nothing is learned if any row is bad.
    fn update_batch(&mut self, t: Transitions) -> Result<Vec<f64>> {
        let b = t.check(self.table())?;
        let mut s = self.scratch();
        Ok((0..b).map(|k| self.update_row(&mut s, &t, k)).collect())
    }

    /// Learns transition `k` of a checked batch.
    fn update_row(&mut self, s: &mut Scratch, t: &Transitions, k: usize) -> f64 {
        let (n, m) = (
            self.table().state_grid().ndim(),
            self.table().action_grid().ndim(),
        );
        self.update_with(
            s,
            &t.x[k * n..(k + 1) * n],
            &t.u[k * m..(k + 1) * m],
            t.r[k],
            &t.x_next[k * n..(k + 1) * n],
            t.is_terminal(k),
        )
    }

    /// Offline replay of a fixed data set for `epochs` sweeps, in order or, with
    /// `shuffle = Some(seed)`, in a fresh permutation each sweep. Returns each sweep's
    /// mean absolute TD error.
    fn fit(&mut self, t: Transitions, epochs: usize, shuffle: Option<u64>) -> Result<Vec<f64>> {
        t.check(self.table())?;
        Ok(self.replay_epochs(&t, epochs, shuffle))
    }

    /// The sweeps of `fit` on checked transitions; a learner may override it to reuse work
    /// that does not change between sweeps.
    fn replay_epochs(&mut self, t: &Transitions, epochs: usize, shuffle: Option<u64>) -> Vec<f64> {
        replay_plain(self, t, epochs, shuffle)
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
    let mut rng = shuffle.map(Xoshiro256pp::seed_from_u64);
    (0..epochs)
        .map(|_| {
            if let Some(r) = rng.as_mut() {
                r.shuffle(&mut order);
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

/// `fit`'s sweeps with every contribution value computed afresh.
pub fn replay_plain<L: Learner>(
    l: &mut L,
    t: &Transitions,
    epochs: usize,
    shuffle: Option<u64>,
) -> Vec<f64> {
    let mut s = l.scratch();
    sweeps(t.r.len(), epochs, shuffle, |k| l.update_row(&mut s, t, k))
}
