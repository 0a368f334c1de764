//! Online learning's per-frame loop, the paper's loop: at the opening of each update interval
//! an epsilon-greedy action (eq. 6-7, or a uniformly random one), held until the next time to
//! update (section 3.3), when eq. (9) learns the interval's experience and the memory replays
//! its stored ones. One call per frame drives it: the caller steps the env and hands over what
//! the frame gave, and gets the action for the next frame.
//!
//! The loop draws exactly what `cvq.Agent.learn`'s loop in Python draws, on the agent's numpy
//! generator continued here ([`Pcg64`]): a coin `random() < eps` when `0 < eps < 1`, then a
//! random action (`uniform(low, high)` per axis, or `integers(n)` for a discrete set), at the
//! opening of an interval only; epsilon follows SB3's DQN schedule over the frame count.

use crate::error::{CoreError, Result};
use crate::input::check_finite_number;
use crate::learning::learner::{Learner, Scratch};
use crate::learning::memory::Memory;
use crate::learning::pcg64::Pcg64;
use crate::learning::timing::TimingRule;
use crate::learning::transition::Transition;

/// Epsilon at frame count `done`: linear from `initial` to `last` over the first `fraction` of
/// `total` frames, then `last`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    initial: f64,
    last: f64,
    fraction: f64,
    total: u64,
}

impl Schedule {
    pub fn new(initial: f64, last: f64, fraction: f64, total: u64) -> Result<Self> {
        for (arg, v) in [
            ("exploration_initial_eps", initial),
            ("exploration_final_eps", last),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(CoreError::new(arg, format!("must be in [0, 1], got {v}")));
            }
        }
        if !(fraction > 0.0 && fraction <= 1.0) {
            return Err(CoreError::new(
                "exploration_fraction",
                format!("must be in (0, 1], got {fraction}"),
            ));
        }
        if total < 1 {
            return Err(CoreError::new("total_timesteps", "must be >= 1"));
        }
        Ok(Schedule {
            initial,
            last,
            fraction,
            total,
        })
    }

    pub fn at(&self, done: u64) -> f64 {
        let progress = (done as f64 / (self.fraction * self.total as f64)).min(1.0);
        self.initial + (self.last - self.initial) * progress
    }

    pub fn total(&self) -> u64 {
        self.total
    }
}

/// How a random action is drawn: uniformly in the action grid's box, or a uniform index of a
/// discrete set.
#[derive(Debug, Clone, PartialEq)]
enum RandomAction {
    Box { low: Vec<f64>, high: Vec<f64> },
    Discrete(u32),
}

/// The loop's state between two frames: the open interval (the paper's experience in the
/// making: the state at its opening, the action held, the rewards summed since) and the counts.
#[derive(Debug, Clone)]
pub struct OnlineLoop {
    timing: Option<TimingRule>,
    rng: Pcg64,
    schedule: Schedule,
    replays: usize,
    random: RandomAction,
    num_timesteps: u64,
    /// Whether an interval is open (its action is held on every frame until it closes).
    open: bool,
    /// Whether the next interval opens an episode (the timing re-anchors there).
    new_episode: bool,
    x0: Vec<f64>,
    u: Vec<f64>,
    reward: f64,
    exploration_rate: f64,
    updates: u64,
    s: Scratch,
}

impl OnlineLoop {
    /// A loop for `l` from frame `num_timesteps` to the schedule's total; `timing` None updates
    /// on every frame. The discrete set's size must fit numpy's 32-bit draw.
    pub fn new(
        l: &dyn Learner,
        timing: Option<TimingRule>,
        rng: Pcg64,
        schedule: Schedule,
        replays: usize,
        num_timesteps: u64,
    ) -> Result<Self> {
        if num_timesteps >= schedule.total() {
            return Err(CoreError::new(
                "num_timesteps",
                format!(
                    "must be below total_timesteps ({}), got {num_timesteps}",
                    schedule.total()
                ),
            ));
        }
        let g = l.table().action_grid();
        let random = if g.is_discrete() {
            let n = u32::try_from(g.len())
                .ok()
                .filter(|&n| n < u32::MAX)
                .ok_or_else(|| CoreError::new("learner", "too many discrete actions"))?;
            RandomAction::Discrete(n)
        } else {
            RandomAction::Box {
                low: g.low(),
                high: g.high(),
            }
        };
        let (n, m) = l.dims();
        Ok(OnlineLoop {
            timing,
            rng,
            schedule,
            replays,
            random,
            num_timesteps,
            open: false,
            new_episode: true,
            x0: vec![0.0; n],
            u: vec![0.0; m],
            reward: 0.0,
            exploration_rate: schedule.at(num_timesteps),
            updates: 0,
            s: l.scratch(),
        })
    }

    pub fn num_timesteps(&self) -> u64 {
        self.num_timesteps
    }

    /// The epsilon of the last action chosen (the schedule's at the start before any).
    pub fn exploration_rate(&self) -> f64 {
        self.exploration_rate
    }

    /// Experiences learned (eq. 9) so far, replays not counted.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    pub fn rng(&self) -> Pcg64 {
        self.rng
    }

    /// The start of an episode at observation `x`: the action for its first frame, or None when
    /// the frames are spent. An interval left open is dropped.
    pub fn start(&mut self, l: &dyn Learner, x: &[f64]) -> Result<Option<&[f64]>> {
        l.table().state_grid().check_point("observation", x)?;
        self.open = false;
        self.new_episode = true;
        if self.num_timesteps >= self.schedule.total() {
            return Ok(None);
        }
        self.choose(l, x);
        Ok(Some(&self.u))
    }

    /// One frame of the held action led to observation `x` with `reward`: learn if it is a
    /// time to update (eq. 9, then the memory's replays), and return the next frame's action:
    /// the held one, or a new one at `x` when the interval closed. None at the episode's end
    /// (call [`OnlineLoop::start`] after the env's reset) or when the frames are spent.
    /// Bad input changes nothing.
    pub fn step(
        &mut self,
        l: &mut dyn Learner,
        memory: Option<&mut Memory>,
        x: &[f64],
        reward: f64,
        terminated: bool,
        truncated: bool,
    ) -> Result<Option<&[f64]>> {
        if !self.open {
            return Err(CoreError::new(
                "step",
                "no action is held: call start at the episode's first observation",
            ));
        }
        l.table().state_grid().check_point("observation", x)?;
        check_finite_number("reward", reward)?;
        let summed = self.reward + reward; // summed over the interval; eq. (9) discounts once
        check_finite_number("reward", summed)?;
        self.reward = summed;
        let end = terminated || truncated;
        let fire = match self.timing.as_mut() {
            Some(t) => t.step(l.table().state_grid(), x, end).is_some(),
            None => true,
        };
        if fire {
            let t = Transition::new(&self.x0, &self.u, self.reward, x, terminated);
            match memory {
                Some(mem) => {
                    mem.learn(l, &mut self.s, &t, self.replays);
                }
                None => {
                    l.update_with(&mut self.s, &t); // eq. (9) / (1)
                }
            }
            self.updates += 1;
            self.open = false;
        }
        self.num_timesteps += 1;
        if end {
            self.new_episode = true;
            return Ok(None);
        }
        if self.num_timesteps >= self.schedule.total() {
            return Ok(None);
        }
        if !self.open {
            self.choose(l, x);
        }
        Ok(Some(&self.u))
    }

    /// Opens an interval at `x` with an epsilon-greedy action (eq. 6-7, or a random one).
    fn choose(&mut self, l: &dyn Learner, x: &[f64]) {
        let eps = self.schedule.at(self.num_timesteps);
        self.exploration_rate = eps;
        let random = if eps <= 0.0 {
            false
        } else if eps >= 1.0 {
            true
        } else {
            self.rng.next_double() < eps
        };
        if !random {
            l.greedy_action_with(&mut self.s, x, &mut self.u);
        } else {
            match &self.random {
                RandomAction::Box { low, high } => {
                    for ((u, &lo), &hi) in self.u.iter_mut().zip(low).zip(high) {
                        *u = self.rng.uniform(lo, hi);
                    }
                }
                RandomAction::Discrete(n) => self.u[0] = self.rng.below(*n) as f64,
            }
        }
        self.x0.copy_from_slice(x);
        self.reward = 0.0;
        self.open = true;
        if self.new_episode {
            if let Some(t) = self.timing.as_mut() {
                t.reset(l.table().state_grid(), x);
            }
            self.new_episode = false;
        }
    }
}

#[cfg(test)]
mod tests;
