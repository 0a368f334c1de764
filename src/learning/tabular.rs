//! Standard one-step Q-learning (paper, eq. 1) on the same grids, the paper's baseline: a state
//! or an action is quantized to its nearest representative (the vertex with the largest
//! contribution value; ties to the lowest index), and the greedy action is the representative
//! action of argmax_j Q_sj.

use crate::error::Result;
use crate::learning::grid::Grid;
use crate::learning::learner::{Learner, Scratch};
use crate::learning::table::QTable;
use crate::learning::transition::Transition;

#[derive(Debug, Clone)]
pub struct TabularQ {
    table: QTable,
}

impl TabularQ {
    pub fn new(state: Grid, action: Grid, alpha: f64, gamma: f64) -> Result<Self> {
        Ok(Self::from_table(QTable::new(state, action, alpha, gamma)?))
    }

    pub fn from_table(table: QTable) -> Self {
        TabularQ { table }
    }

    fn state_of(&self, x: &[f64]) -> usize {
        self.table.state_grid().nearest(x)
    }
}

impl Learner for TabularQ {
    fn table(&self) -> &QTable {
        &self.table
    }
    fn table_mut(&mut self) -> &mut QTable {
        &mut self.table
    }
    fn kind(&self) -> &'static str {
        "TabularQ"
    }

    fn q_value_with(&self, _: &mut Scratch, x: &[f64], u: &[f64]) -> f64 {
        self.table
            .get(self.state_of(x), self.table.action_grid().nearest(u))
    }

    fn max_q_with(&self, _: &mut Scratch, x: &[f64]) -> f64 {
        let s = self.state_of(x);
        self.table.get(s, self.table.best_of(s)) // max_a' Q(s', a') of eq. (1)
    }

    fn greedy_contribution_with(&self, _: &mut Scratch, x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        out[self.table.best_of(self.state_of(x))] = 1.0;
    }

    fn greedy_action_with(&self, _: &mut Scratch, x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(
            self.table
                .action_vector(self.table.best_of(self.state_of(x))),
        );
    }

    fn update_with(&mut self, s: &mut Scratch, t: &Transition) -> f64 {
        let target = if t.terminal {
            t.r
        } else {
            t.r + self.table.gamma() * self.max_q_with(s, t.x_next)
        };
        let (i, j) = (self.state_of(t.x), self.table.action_grid().nearest(t.u));
        let td = target - self.table.get(i, j);
        // eq. (1): Q(s,a) <- (1 - alpha) Q(s,a) + alpha (r + gamma max_a' Q(s',a'))
        let alpha = self.table.alpha();
        self.table.relax(i, j, alpha, target);
        td
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> TabularQ {
        let s = Grid::uniform(&[0.0, 0.0], &[256.0, 220.0], &[9, 9]).unwrap();
        let a = Grid::uniform(&[-1.0, -1.0], &[1.0, 1.0], &[5, 5]).unwrap();
        TabularQ::new(s, a, 0.2, 0.9).unwrap()
    }

    #[test]
    fn eq1_on_the_nearest_pair() {
        let mut l = paper();
        // x = (40, 30) is nearest vertex (1, 1) = 10; u = (0.4, -0.6) nearest (0.5, -0.5) = 3*5+1.
        let td = l
            .update(&Transition::new(
                &[40.0, 30.0],
                &[0.4, -0.6],
                1.0,
                &[0.0, 0.0],
                false,
            ))
            .unwrap();
        assert_eq!(td, 1.0);
        assert!((l.table().get(10, 16) - 0.2).abs() < 1e-15);
        assert_eq!(l.table().q().iter().filter(|&&v| v != 0.0).count(), 1);
        assert_eq!(l.greedy_action(&[35.0, 25.0]).unwrap(), vec![0.5, -0.5]);
        // The next update bootstraps from the best entry of the next state.
        let td2 = l
            .update(&Transition::new(
                &[0.0, 0.0],
                &[0.0, 0.0],
                0.0,
                &[40.0, 30.0],
                false,
            ))
            .unwrap();
        assert!((td2 - 0.9 * 0.2).abs() < 1e-15);
    }

    #[test]
    fn a_discrete_set_is_indexed_by_its_actions() {
        let s = Grid::uniform(&[0.0, 0.0], &[256.0, 220.0], &[9, 9]).unwrap();
        let mut l = TabularQ::new(s, Grid::discrete(3).unwrap(), 0.2, 0.9).unwrap();
        l.update(&Transition::new(
            &[40.0, 30.0],
            &[2.0],
            1.0,
            &[0.0, 0.0],
            true,
        ))
        .unwrap();
        assert!((l.table().get(10, 2) - 0.2).abs() < 1e-15);
        assert_eq!(l.greedy_action(&[35.0, 25.0]).unwrap(), vec![2.0]);
        assert_eq!(
            l.q_value(&[35.0, 25.0], &[2.0]).unwrap(),
            l.table().get(10, 2)
        );
        let e = l.q_value(&[35.0, 25.0], &[0.5]).unwrap_err();
        assert_eq!(e.arg, "u");
    }
}
