//! Continuous valued Q-learning (paper, section 3.2): states and actions are represented by
//! their contribution vectors over the representative states and actions, Q(x, u) is
//! interpolated from the table, and one transition updates every Q_ij whose state and action
//! contribute to it. All sums run over the 2^n x 2^m non-zero contributions only.

use crate::error::Result;
use crate::learning::grid::Grid;
use crate::learning::learner::{Acc, Learner, Scratch};
use crate::learning::sweep::SweepCache;
use crate::learning::table::QTable;
use crate::learning::transition::{Transition, Transitions};

#[derive(Debug, Clone)]
pub struct ContinuousQ {
    table: QTable,
}

impl ContinuousQ {
    pub fn new(state: Grid, action: Grid, alpha: f64, gamma: f64) -> Result<Self> {
        Ok(Self::from_table(QTable::new(state, action, alpha, gamma)?))
    }

    pub fn from_table(table: QTable) -> Self {
        ContinuousQ { table }
    }

    /// eq. (8) from state contribution values: sum_i sum_j w_i^x w_j^{x*} Q_ij with
    /// w^{x*} = sum_i' w_i'^x e(argmax_j Q_i'j) (eq. 6). `acc` is an all-zero M-vector that
    /// is left all zero.
    fn max_q_of(t: &QTable, acc: &mut Acc, idx: &[usize], w: &[f64]) -> f64 {
        if t.action_grid().is_discrete() {
            return Self::best_of_set(t, acc, idx, w).1;
        }
        if idx.len() <= 4 {
            // Up to two axes the plain double sum is cheaper than gathering w^{x*}.
            return idx
                .iter()
                .zip(w)
                .map(|(&i, &wi)| {
                    let row: f64 = idx
                        .iter()
                        .zip(w)
                        .map(|(&k, &wk)| wk * t.get(i, t.best_of(k)))
                        .sum();
                    wi * row
                })
                .sum();
        }
        // Two passes over the corners, each reading a corner's entries once: the first
        // gathers w^{x*}'s few non-zero entries (at most 2^n, each greedy action once), the
        // second reads each corner's row, contiguous in memory, at those actions. Reading the
        // table action by action instead (a column over the corners for each action) goes
        // back to every corner's row once per distinct greedy action: from n = 6 on the
        // corners' rows no longer stay in the L1 cache between those passes.
        let (sparse, dense) = (&mut acc.sparse, &mut acc.dense);
        sparse.clear();
        for (&i, &wi) in idx.iter().zip(w) {
            if wi == 0.0 {
                continue; // nothing to gather, and the row below would count 0 times
            }
            let j = t.best_of(i);
            if dense[j] == 0.0 {
                sparse.push((j, 0.0)); // contribution values are > 0 here: j is new
            }
            dense[j] += wi; // eq. (6)
        }
        for (j, wj) in sparse.iter_mut() {
            *wj = std::mem::take(&mut dense[*j]);
        }
        let (width, q) = (t.width(), t.q());
        let mut total = 0.0;
        for (&i, &wi) in idx.iter().zip(w) {
            if wi == 0.0 {
                continue;
            }
            let row = &q[i * width..(i + 1) * width];
            let at: f64 = sparse.iter().map(|&(j, wj)| wj * row[j]).sum();
            total += wi * at;
        }
        total
    }

    /// For a discrete action set, which eq. (6)-(7) cannot blend: the representative action
    /// maximising the interpolated Q, argmax_j sum_i w_i^x Q_ij (eq. 5 with a one-hot w^u),
    /// and that maximum, which stands for eq. (8). Ties go to the lowest j. Row by row, each
    /// corner's row read once (`acc`: see `max_q_of`).
    fn best_of_set(t: &QTable, acc: &mut Acc, idx: &[usize], w: &[f64]) -> (usize, f64) {
        let (width, q) = (t.width(), t.q());
        let sums = &mut acc.dense[..width];
        for (&i, &wi) in idx.iter().zip(w) {
            for (s, &v) in sums.iter_mut().zip(&q[i * width..(i + 1) * width]) {
                *s += wi * v;
            }
        }
        let mut best = (0, f64::NEG_INFINITY);
        for (j, s) in sums.iter_mut().enumerate() {
            let v = std::mem::take(s);
            if v > best.1 {
                best = (j, v);
            }
        }
        best
    }
}

impl Learner for ContinuousQ {
    fn table(&self) -> &QTable {
        &self.table
    }
    fn table_mut(&mut self) -> &mut QTable {
        &mut self.table
    }
    fn kind(&self) -> &'static str {
        "ContinuousQ"
    }

    fn q_value_with(&self, s: &mut Scratch, x: &[f64], u: &[f64]) -> f64 {
        let t = &self.table;
        t.state_grid().weights_into(x, &mut s.xi, &mut s.xw);
        t.action_grid().weights_into(u, &mut s.ui, &mut s.uw);
        self.q_of((&s.xi, &s.xw), (&s.ui, &s.uw)) // eq. (5)
    }

    fn max_q_with(&self, s: &mut Scratch, x: &[f64]) -> f64 {
        let t = &self.table;
        t.state_grid().weights_into(x, &mut s.xi, &mut s.xw);
        Self::max_q_of(t, &mut s.acc, &s.xi, &s.xw)
    }

    fn greedy_contribution_with(&self, s: &mut Scratch, x: &[f64], out: &mut [f64]) {
        let t = &self.table;
        t.state_grid().weights_into(x, &mut s.xi, &mut s.xw);
        out.fill(0.0);
        if t.action_grid().is_discrete() {
            out[Self::best_of_set(t, &mut s.acc, &s.xi, &s.xw).0] = 1.0; // one-hot: a set cannot blend
            return;
        }
        for (&i, &wi) in s.xi.iter().zip(&s.xw) {
            out[t.best_of(i)] += wi; // eq. (6)
        }
    }

    fn greedy_action_with(&self, s: &mut Scratch, x: &[f64], out: &mut [f64]) {
        let t = &self.table;
        t.state_grid().weights_into(x, &mut s.xi, &mut s.xw);
        out.fill(0.0);
        if t.action_grid().is_discrete() {
            out[0] = Self::best_of_set(t, &mut s.acc, &s.xi, &s.xw).0 as f64; // the action's index
            return;
        }
        // eq. (7) with eq. (6) substituted: u* = sum_i w_i^x u^{argmax_j Q_ij}.
        for (&i, &wi) in s.xi.iter().zip(&s.xw) {
            for (o, &a) in out.iter_mut().zip(t.action_vector(t.best_of(i))) {
                *o += wi * a;
            }
        }
    }

    fn update_with(&mut self, s: &mut Scratch, tr: &Transition) -> f64 {
        let t = &self.table;
        t.state_grid().weights_into(tr.x, &mut s.xi, &mut s.xw);
        t.action_grid().weights_into(tr.u, &mut s.ui, &mut s.uw);
        if !tr.terminal {
            t.state_grid().weights_into(tr.x_next, &mut s.ni, &mut s.nw);
        }
        let next = (!tr.terminal).then_some((&s.ni[..], &s.nw[..]));
        self.learn(&mut s.acc, (&s.xi, &s.xw), (&s.ui, &s.uw), tr.r, next)
    }

    /// The contribution values of a data set do not change between sweeps: compute them once.
    fn sweep_cache(&self, t: &Transitions) -> Option<SweepCache> {
        SweepCache::build(self.table.state_grid(), self.table.action_grid(), t)
    }

    fn replay_step(
        &mut self,
        s: &mut Scratch,
        t: &Transitions,
        cache: Option<&SweepCache>,
        k: usize,
    ) -> f64 {
        let Some(c) = cache else {
            let (n, m) = self.dims();
            return self.update_with(s, &t.get(k, n, m));
        };
        let next = (!t.is_terminal(k)).then(|| c.x_next.row(k));
        self.learn(&mut s.acc, c.x.row(k), c.u.row(k), t.r[k], next)
    }
}

type Corners<'a> = (&'a [usize], &'a [f64]);

impl ContinuousQ {
    /// eq. (9) from the contribution values of x, u and (unless terminal) x'.
    fn learn(
        &mut self,
        acc: &mut Acc,
        x: Corners,
        u: Corners,
        r: f64,
        next: Option<Corners>,
    ) -> f64 {
        // The target uses the table before this update (Q^t in eq. 9).
        let t = &self.table;
        let target = match next {
            Some((ni, nw)) => r + t.gamma() * Self::max_q_of(t, acc, ni, nw),
            None => r,
        };
        let alpha = self.table.alpha();
        // Q_ij <- (1 - a w_i w_j) Q_ij + a w_i w_j (r + gamma maxQ), for every contributing pair;
        // the same pass reads Q(x, u) before the update (eq. 5) for the TD error.
        let before = self.table.relax_block(x.0, x.1, u.0, u.1, alpha, target);
        target - before
    }

    /// eq. (5) from contribution values.
    fn q_of(&self, (xi, xw): Corners, (ui, uw): Corners) -> f64 {
        let t = &self.table;
        let width = t.width();
        let q = t.q();
        let mut total = 0.0;
        for (&i, &wi) in xi.iter().zip(xw) {
            let row = &q[i * width..(i + 1) * width];
            let mut sum = 0.0;
            for (&j, &wj) in ui.iter().zip(uw) {
                sum += wj * row[j];
            }
            total += wi * sum;
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::rngs::Xoshiro256PlusPlus;
    use rand::{RngExt, SeedableRng};

    fn paper() -> ContinuousQ {
        let s = Grid::uniform(&[0.0, 0.0], &[256.0, 220.0], &[9, 9]).unwrap();
        let a = Grid::uniform(&[-1.0, -1.0], &[1.0, 1.0], &[5, 5]).unwrap();
        ContinuousQ::new(s, a, 0.2, 0.9).unwrap()
    }

    fn random_table(l: &mut ContinuousQ, seed: u64) {
        let mut r = Xoshiro256PlusPlus::seed_from_u64(seed);
        let v: Vec<f64> = (0..l.table().q().len())
            .map(|_| r.random::<f64>() * 2.0 - 1.0)
            .collect();
        l.table_mut().set_q(&v).unwrap();
    }

    fn vertex(g: &Grid, i: usize) -> Vec<f64> {
        let mut v = vec![0.0; g.ndim()];
        g.vertex_into(i, &mut v);
        v
    }

    /// Literal eq. (5), (6), (8) over all N x M entries, to check the sparse sums.
    #[allow(clippy::needless_range_loop)] // index loops read like the equations' sums
    fn dense_max_q(l: &ContinuousQ, x: &[f64]) -> f64 {
        let t = l.table();
        let (n_s, n_a) = (t.state_grid().len(), t.width());
        let mut wx = vec![0.0; n_s];
        let (idx, w) = t.state_grid().weights(x);
        for (i, wi) in idx.into_iter().zip(w) {
            wx[i] += wi;
        }
        let mut wstar = vec![0.0; n_a];
        for i in 0..n_s {
            let row = &t.q()[i * n_a..(i + 1) * n_a];
            let mut b = 0;
            for j in 1..n_a {
                if row[j] > row[b] {
                    b = j;
                }
            }
            wstar[b] += wx[i];
        }
        let mut total = 0.0;
        for i in 0..n_s {
            for j in 0..n_a {
                total += wx[i] * wstar[j] * t.get(i, j);
            }
        }
        total
    }

    proptest! {
        #[test]
        fn q_at_vertex_pair_is_the_entry(seed in any::<u64>(), i in 0usize..81, j in 0usize..25) {
            let mut l = paper();
            random_table(&mut l, seed);
            let (x, u) = (vertex(l.table().state_grid(), i), vertex(l.table().action_grid(), j));
            prop_assert_eq!(l.q_value(&x, &u).unwrap(), l.table().get(i, j));
        }

        #[test]
        fn greedy_action_at_vertex_is_its_best(seed in any::<u64>(), i in 0usize..81) {
            let mut l = paper();
            random_table(&mut l, seed);
            let x = vertex(l.table().state_grid(), i);
            let row = &l.table().q()[i * 25..(i + 1) * 25];
            let best = (0..25).fold(0, |b, j| if row[j] > row[b] { j } else { b });
            prop_assert_eq!(l.greedy_action(&x).unwrap(), vertex(l.table().action_grid(), best));
            prop_assert_eq!(l.max_q(&x).unwrap(), row[best]);
        }

        #[test]
        fn sparse_max_q_matches_dense(seed in any::<u64>(), x in prop::collection::vec(-20.0f64..280.0, 2)) {
            let mut l = paper();
            random_table(&mut l, seed);
            prop_assert!((l.max_q(&x).unwrap() - dense_max_q(&l, &x)).abs() < 1e-12);
        }

        #[test]
        fn sparse_max_q_matches_dense_in_three_axes(seed in any::<u64>(), x in prop::collection::vec(-0.2f64..1.2, 3)) {
            // Three axes take the path that gathers each distinct greedy action once.
            let s = Grid::uniform(&[0.0; 3], &[1.0; 3], &[4, 3, 5]).unwrap();
            let a = Grid::uniform(&[-1.0], &[1.0], &[3]).unwrap();
            let mut l = ContinuousQ::new(s, a, 0.2, 0.9).unwrap();
            random_table(&mut l, seed);
            prop_assert!((l.max_q(&x).unwrap() - dense_max_q(&l, &x)).abs() < 1e-12);
        }

        #[test]
        fn greedy_contribution_sums_to_one(seed in any::<u64>(), x in prop::collection::vec(0.0f64..256.0, 2)) {
            let mut l = paper();
            random_table(&mut l, seed);
            let w = l.greedy_contribution(&x).unwrap();
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn update_moves_q_toward_target_and_keeps_argmax(seed in any::<u64>(), steps in 1usize..60) {
            let mut l = paper();
            random_table(&mut l, seed);
            let mut r = Xoshiro256PlusPlus::seed_from_u64(seed ^ 1);
            for _ in 0..steps {
                let x = [r.random::<f64>() * 256.0, r.random::<f64>() * 220.0];
                let xn = [r.random::<f64>() * 256.0, r.random::<f64>() * 220.0];
                let u = [r.random::<f64>() * 2.0 - 1.0, r.random::<f64>() * 2.0 - 1.0];
                let before = l.q_value(&x, &u).unwrap();
                let target = 1.0 + 0.9 * l.max_q(&xn).unwrap();
                let old = l.table().q().to_vec();
                let td = l.update(&Transition::new(&x, &u, 1.0, &xn, false)).unwrap();
                prop_assert!((td - (target - before)).abs() < 1e-12);
                // Each entry moves toward the one target, and only contributing entries move.
                let (xi, xw) = l.table().state_grid().weights(&x);
                let (ui, uw) = l.table().action_grid().weights(&u);
                for (k, (&a, &b)) in old.iter().zip(l.table().q()).enumerate() {
                    let (i, j) = (k / 25, k % 25);
                    let wi = xi.iter().position(|&v| v == i).map_or(0.0, |p| xw[p]);
                    let wj = ui.iter().position(|&v| v == j).map_or(0.0, |p| uw[p]);
                    let expect = a + 0.2 * wi * wj * (target - a);
                    prop_assert!((b - expect).abs() < 1e-12);
                    prop_assert!((b - target).abs() <= (a - target).abs() + 1e-12);
                }
            }
            // The incrementally kept argmax equals a fresh one.
            let kept = l.table().best().to_vec();
            let q = l.table().q().to_vec();
            l.table_mut().set_q(&q).unwrap();
            prop_assert_eq!(kept, l.table().best().to_vec());
        }
    }

    fn on_a_set() -> ContinuousQ {
        let s = Grid::uniform(&[0.0, 0.0], &[256.0, 220.0], &[9, 9]).unwrap();
        ContinuousQ::new(s, Grid::discrete(4).unwrap(), 0.2, 0.9).unwrap()
    }

    /// Literal eq. (5) at every representative action of a discrete set, over all N states.
    fn dense_q_per_action(l: &ContinuousQ, x: &[f64]) -> Vec<f64> {
        let t = l.table();
        let (idx, w) = t.state_grid().weights(x);
        let mut wx = vec![0.0; t.state_grid().len()];
        for (i, wi) in idx.into_iter().zip(w) {
            wx[i] += wi;
        }
        (0..t.width())
            .map(|j| wx.iter().enumerate().map(|(i, wi)| wi * t.get(i, j)).sum())
            .collect()
    }

    proptest! {
        #[test]
        fn a_discrete_set_takes_the_argmax_of_eq5(seed in any::<u64>(), x in prop::collection::vec(-20.0f64..280.0, 2)) {
            let mut l = on_a_set();
            random_table(&mut l, seed);
            let per = dense_q_per_action(&l, &x);
            let best = (0..4).fold(0, |b, j| if per[j] > per[b] { j } else { b });
            prop_assert!((l.max_q(&x).unwrap() - per[best]).abs() < 1e-12);
            prop_assert_eq!(l.greedy_action(&x).unwrap(), vec![best as f64]);
            let mut onehot = vec![0.0; 4];
            onehot[best] = 1.0;
            prop_assert_eq!(l.greedy_contribution(&x).unwrap(), onehot);
            for (j, &p) in per.iter().enumerate() {
                prop_assert!((l.q_value(&x, &[j as f64]).unwrap() - p).abs() < 1e-12);
            }
        }

        #[test]
        fn a_discrete_update_moves_only_its_column(seed in any::<u64>(), u in 0usize..4) {
            let mut l = on_a_set();
            random_table(&mut l, seed);
            let (x, xn) = ([40.0, 30.0], [100.0, 50.0]);
            let old = l.table().q().to_vec();
            let target = 0.5 + 0.9 * l.max_q(&xn).unwrap();
            let before = l.q_value(&x, &[u as f64]).unwrap();
            let td = l.update(&Transition::new(&x, &[u as f64], 0.5, &xn, false)).unwrap();
            prop_assert!((td - (target - before)).abs() < 1e-12);
            let (xi, xw) = l.table().state_grid().weights(&x);
            for (k, (&a, &b)) in old.iter().zip(l.table().q()).enumerate() {
                let (i, j) = (k / 4, k % 4);
                let wi = xi.iter().position(|&v| v == i).map_or(0.0, |p| xw[p]);
                let expect = if j == u { a + 0.2 * wi * (target - a) } else { a }; // eq. (9), w^u one-hot
                prop_assert!((b - expect).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn a_discrete_set_refuses_bad_indices_and_state_use() {
        let mut l = on_a_set();
        for bad in [1.5, -1.0, 4.0] {
            let e = l
                .update(&Transition::new(
                    &[1.0, 1.0],
                    &[bad],
                    0.0,
                    &[1.0, 1.0],
                    false,
                ))
                .unwrap_err();
            assert_eq!(e.arg, "u", "{bad}");
        }
        let bad = Transitions {
            x: &[1.0, 1.0, 2.0, 2.0],
            u: &[0.0, 7.0],
            r: &[1.0, 1.0],
            x_next: &[1.0, 1.0, 2.0, 2.0],
            terminal: &[],
        };
        assert_eq!(l.update_batch(&bad).unwrap_err().arg, "u");
        assert!(l.table().q().iter().all(|&v| v == 0.0));
        let set = Grid::discrete(3).unwrap();
        let a = Grid::uniform(&[-1.0], &[1.0], &[3]).unwrap();
        assert_eq!(
            ContinuousQ::new(set.clone(), a, 0.2, 0.9).unwrap_err().arg,
            "state_grid"
        );
        assert!(set
            .clone()
            .with_interpolation(crate::learning::grid::Interpolation::Simplex)
            .is_err());
        assert_eq!(Grid::discrete(0).unwrap_err().arg, "n");
        assert_eq!(set.weights(&[2.0]), (vec![2], vec![1.0]));
        assert_eq!(set.dominant(&[1.0]), (1, 1.0));
    }

    #[test]
    fn terminal_bootstraps_nothing() {
        let mut l = paper();
        l.table_mut().set_q(&vec![5.0; 81 * 25]).unwrap();
        let td = l
            .update(&Transition::new(
                &[10.0, 10.0],
                &[0.0, 0.0],
                1.0,
                &[100.0, 100.0],
                true,
            ))
            .unwrap();
        assert!((td - (1.0 - 5.0)).abs() < 1e-12);
    }

    #[test]
    fn bad_input_is_rejected_before_learning() {
        let mut l = paper();
        assert_eq!(
            l.update(&Transition::new(
                &[1.0],
                &[0.0, 0.0],
                0.0,
                &[1.0, 1.0],
                false
            ))
            .unwrap_err()
            .arg,
            "x"
        );
        assert_eq!(
            l.update(&Transition::new(
                &[1.0, 1.0],
                &[0.0, f64::NAN],
                0.0,
                &[1.0, 1.0],
                false
            ))
            .unwrap_err()
            .arg,
            "u"
        );
        let x = [1.0, 1.0, 2.0, 2.0];
        let bad = Transitions {
            x: &x,
            u: &[0.0; 4],
            r: &[1.0, f64::INFINITY],
            x_next: &x,
            terminal: &[],
        };
        assert_eq!(l.update_batch(&bad).unwrap_err().arg, "r");
        assert!(l.table().q().iter().all(|&v| v == 0.0));
    }

    #[test]
    fn batch_equals_loop_and_fit_is_reproducible() {
        let mut r = Xoshiro256PlusPlus::seed_from_u64(9);
        let b = 200;
        let mut gen = |k: usize, s: f64, o: f64| {
            (0..k)
                .map(|_| r.random::<f64>() * s + o)
                .collect::<Vec<f64>>()
        };
        let (x, u, rw, xn) = (
            gen(2 * b, 256.0, 0.0),
            gen(2 * b, 2.0, -1.0),
            gen(b, 1.0, 0.0),
            gen(2 * b, 256.0, 0.0),
        );
        let term: Vec<bool> = (0..b).map(|k| k % 7 == 0).collect();
        let t = Transitions {
            x: &x,
            u: &u,
            r: &rw,
            x_next: &xn,
            terminal: &term,
        };
        let mut a = paper();
        let td_a = a.update_batch(&t).unwrap();
        let mut c = paper();
        let td_c: Vec<f64> = (0..b)
            .map(|k| {
                c.update(&Transition::new(
                    &x[2 * k..2 * k + 2],
                    &u[2 * k..2 * k + 2],
                    rw[k],
                    &xn[2 * k..2 * k + 2],
                    term[k],
                ))
                .unwrap()
            })
            .collect();
        assert_eq!(td_a, td_c);
        assert_eq!(a.table().q(), c.table().q());
        let (mut f1, mut f2) = (paper(), paper());
        assert_eq!(
            f1.fit(&t, 3, Some(4)).unwrap(),
            f2.fit(&t, 3, Some(4)).unwrap()
        );
        assert_eq!(f1.table().q(), f2.table().q());
        // Sweeps that reuse cached contribution values equal sweeps that recompute them.
        let mut plain = paper();
        let means = plain.replay(&t, 3, Some(4), None);
        let mut cached = paper();
        assert_eq!(means, cached.fit(&t, 3, Some(4)).unwrap());
        assert_eq!(plain.table().q(), cached.table().q());
        assert_eq!(plain.table().best(), cached.table().best());
    }
}
