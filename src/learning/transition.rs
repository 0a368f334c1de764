//! Experiences as the learners take them: one transition (x, u, r, x', terminal) of section
//! 3.3, a batch of them as row-major slices, and a batch as a user's arrays. A batch is checked
//! whole against a table before any row is learned.

use crate::error::{CoreError, Result};
use crate::input::{check_finite, check_rows, ArrayRef};
use crate::learning::table::QTable;

/// One experience: (x, u, r, x', terminal) (paper, section 3.3).
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    pub x: &'a [f64],
    pub u: &'a [f64],
    pub r: f64,
    pub x_next: &'a [f64],
    /// A terminal transition bootstraps nothing.
    pub terminal: bool,
}

impl<'a> Transition<'a> {
    pub fn new(x: &'a [f64], u: &'a [f64], r: f64, x_next: &'a [f64], terminal: bool) -> Self {
        Transition {
            x,
            u,
            r,
            x_next,
            terminal,
        }
    }
}

/// A batch of transitions, each array row-major.
#[derive(Debug, Clone, Copy)]
pub struct Transitions<'a> {
    pub x: &'a [f64],
    pub u: &'a [f64],
    pub r: &'a [f64],
    pub x_next: &'a [f64],
    /// Empty means no transition is terminal.
    pub terminal: &'a [bool],
}

impl<'a> Transitions<'a> {
    pub fn len(&self) -> usize {
        self.r.len()
    }

    pub fn is_empty(&self) -> bool {
        self.r.is_empty()
    }

    #[inline]
    pub fn is_terminal(&self, k: usize) -> bool {
        self.terminal.get(k).copied().unwrap_or(false)
    }

    /// Transition `k` of a batch whose rows are `n` (states) and `m` (actions) wide.
    #[inline]
    pub fn get(&self, k: usize, n: usize, m: usize) -> Transition<'a> {
        Transition {
            x: &self.x[k * n..(k + 1) * n],
            u: &self.u[k * m..(k + 1) * m],
            r: self.r[k],
            x_next: &self.x_next[k * n..(k + 1) * n],
            terminal: self.is_terminal(k),
        }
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
        table.action_grid().check_values("u", self.u)?;
        check_finite("r", self.r)?;
        check_finite("x_next", self.x_next)?;
        Ok(b)
    }
}

/// A batch of transitions as a user gives it: (B, n) states, (B, m) actions, (B,) rewards,
/// (B, n) next states and optional (B,) terminal flags. Shapes are read here; values are
/// checked with everything else by `Transitions::check`.
#[derive(Debug, Clone)]
pub struct BatchArrays<'a> {
    x: &'a [f64],
    u: &'a [f64],
    r: &'a [f64],
    x_next: &'a [f64],
    terminal: Vec<bool>,
}

impl<'a> BatchArrays<'a> {
    pub fn read(
        (n, m): (usize, usize),
        x: ArrayRef<'a>,
        u: ArrayRef<'a>,
        r: ArrayRef<'a>,
        x_next: ArrayRef<'a>,
        terminal: Option<ArrayRef>,
    ) -> Result<Self> {
        let b = x.rows("x", n)?;
        u.rows("u", m)?;
        r.rows("r", 1)?;
        x_next.rows("x_next", n)?;
        let terminal = match terminal {
            Some(t) => t.flags("terminal", b)?,
            None => Vec::new(),
        };
        Ok(BatchArrays {
            x: x.data,
            u: u.data,
            r: r.data,
            x_next: x_next.data,
            terminal,
        })
    }

    pub fn transitions(&self) -> Transitions<'_> {
        Transitions {
            x: self.x,
            u: self.u,
            r: self.r,
            x_next: self.x_next,
            terminal: &self.terminal,
        }
    }
}
