//! The paper's "time to update" rule (Takahashi, Takeda and Asada 1999, section 3.3).
//!
//! With a rough quantization one physical action held for one camera frame usually does not
//! change the (quantized) state, and updating Q after every frame underestimates Q
//! ("state-action deviation problem"). The paper therefore updates eq. 9 only at sampled times:
//! "the moment when the contribution value of the representative state which has maximum value
//! reaches the maximum, and the moment when the situation doesn't change for a specific period".
//! [`TimingRule`] is fed the state at every frame and says when to update. It is pure Rust and
//! works against any [`Dominant`] (`Grid` implements it: the dominant vertex is the one with the
//! largest contribution value `w_i(x)` of eq. 2-3, ties to the lowest flat index), so that the
//! rule can be tested on toy lattices. [`UpdateTiming`] is the rule bound to a state grid, with
//! every input checked: what a user drives, under the same name in Python (`cvq.UpdateTiming`).
//!
//! # The rule, precisely
//!
//! Notation: at every frame `t` the *dominant vertex* is `v_t = argmax_i w_i(x_t)` and its value
//! is `d_t = w_{v_t}(x_t)`. The *anchor* is the frame of the last update (or of [`TimingRule::reset`],
//! which marks the start of an episode: its state is the state "at the last update"); the anchor
//! vertex is the dominant vertex at the anchor. A *dominance period* is a maximal run of
//! consecutive frames with the same dominant vertex.
//!
//! At each [`TimingRule::step`] (one camera frame):
//!
//! 1. `frames_since_update` is incremented (it is 0 at the anchor).
//! 2. **Peak tracking.** If `v_t` differs from the previous frame's dominant vertex, a new
//!    dominance period starts: the running maximum is `M = d_t`, the detector is *armed*, and
//!    the period has not fired. Otherwise `M = max(M, d_t)`. `M` is the running maximum of the
//!    dominant contribution over the frames since the later of (the start of the dominance
//!    period, the anchor): it is restarted at `d` of the anchor frame at every update.
//!    After an update the detector is *disarmed* (moving away from the anchor state is not a
//!    peak: the maximum was at the update itself); it re-arms once `d_t` rises more than
//!    `hysteresis` above its value at the anchor, or when a new dominance period starts.
//! 3. **Peak** (`Reason::Peak`) fires at the first frame where, all of:
//!    - the detector is armed,
//!    - `d_t < M - hysteresis` (the dominant contribution has fallen strictly more than
//!      `hysteresis` below its running maximum, while the same vertex is still dominant),
//!    - no peak has fired yet in this dominance period (one peak per period), and
//!    - `same_vertex` is `true`, or `v_t` differs from the anchor vertex (by default a peak at the
//!      vertex of the last update is ignored: the quantized state has not changed since then).
//!
//!    Online detection means the peak fires after the frame of the maximum, never at it: on a
//!    noise-free straight pass by a vertex it fires at the first frame after the closest one at
//!    which the fall exceeds `hysteresis`, i.e. the very next frame with `hysteresis = 0`, and at
//!    most two frames after the closest frame when `hysteresis` is below the per-frame change of
//!    `d` (the frame after the closest one can sit almost as close on the other side). If the dominance period ends before `d` has
//!    fallen by more than `hysteresis` (a fast pass, or a pass through a corner), there is no
//!    peak for that vertex; the timeout still bounds the interval.
//! 4. **Timeout** (`Reason::Timeout`): "the situation doesn't change" means *no update for
//!    `timeout` frames*: it fires when `frames_since_update` reaches `timeout`, whatever the
//!    state did, so an interval is never longer than `timeout` frames. A standing state with
//!    `timeout = 30` fires at frames 30, 60, 90, ... after the anchor.
//! 5. **Terminal** (`Reason::Terminal`): a terminal frame (goal, ball lost, ...) always fires.
//!
//! Priority when several apply on one frame: `Terminal`, then `Peak`, then `Timeout`. Whenever
//! a step fires, the timing re-anchors at `x_t`: `frames_since_update = 0`, the anchor vertex is
//! `v_t`, `M = d_t` and the detector is disarmed (the dominance period itself continues, so it
//! cannot fire a second peak).
//!
//! An experience is then (x at the anchor, the action held since, the reward, x now, terminal).
//!
//! Calling [`TimingRule::step`] before any [`TimingRule::reset`] anchors at that state as
//! [`TimingRule::reset`] would and fires only if `terminal` is set.

use crate::error::{CoreError, Result};
use crate::input::{check_count, ArrayRef};
pub use crate::learning::grid::Dominant;
use crate::learning::grid::Grid;

/// Why a step fired (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Reason {
    /// The dominant contribution value passed its maximum (paper 3.3, first case).
    Peak,
    /// No update for `timeout` frames (paper 3.3, "the situation doesn't change").
    Timeout,
    /// A terminal frame: always ends an interval.
    Terminal,
}

impl Reason {
    /// `"peak"`, `"timeout"` or `"terminal"` (the Python `UpdateTiming.reason` strings).
    pub fn as_str(self) -> &'static str {
        match self {
            Reason::Peak => "peak",
            Reason::Timeout => "timeout",
            Reason::Terminal => "terminal",
        }
    }
}

impl Reason {
    /// The reason that [`Reason::as_str`] names; `arg` is the argument it came in.
    pub fn parse(arg: &str, name: &str) -> Result<Self> {
        match name {
            "peak" => Ok(Reason::Peak),
            "timeout" => Ok(Reason::Timeout),
            "terminal" => Ok(Reason::Terminal),
            other => Err(CoreError::new(
                arg,
                format!("expected \"peak\", \"timeout\" or \"terminal\", got {other:?}"),
            )),
        }
    }
}

impl std::fmt::Display for Reason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Everything a [`TimingRule`] holds, its place in the open interval included, as plain
/// fields: what [`TimingRule::state`] exports and [`TimingRule::from_state`] checks and restores.
#[derive(Clone, Debug, PartialEq)]
pub struct TimingState {
    pub timeout: usize,
    pub hysteresis: f64,
    pub same_vertex: bool,
    /// whether a first state was fed (by `reset` or `step`)
    pub started: bool,
    pub frames_since_update: usize,
    /// dominant vertex at the last frame fed
    pub current_vertex: usize,
    /// dominant vertex at the last update (anchor)
    pub anchor_vertex: usize,
    /// dominant contribution value at the anchor
    pub anchor_value: f64,
    /// running maximum of the dominant contribution since max(period start, anchor)
    pub running_max: f64,
    pub armed: bool,
    pub period_fired: bool,
    pub last_reason: Option<Reason>,
}

/// Online "time to update" detector of the paper's section 3.3 (rule in the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct TimingRule {
    timeout: usize,
    hysteresis: f64,
    same_vertex: bool,
    started: bool,
    frames_since_update: usize,
    /// dominant vertex at the last frame fed
    current_vertex: usize,
    /// dominant vertex at the last update (anchor)
    anchor_vertex: usize,
    /// dominant contribution value at the anchor
    anchor_value: f64,
    /// running maximum of the dominant contribution since max(period start, anchor)
    running_max: f64,
    armed: bool,
    period_fired: bool,
    last_reason: Option<Reason>,
}

impl TimingRule {
    /// A detector that fires on peaks (falls of more than `hysteresis` below the running
    /// maximum), after `timeout` frames without an update, and on terminal frames.
    /// `same_vertex = true` also counts a peak at the vertex of the last update.
    pub fn new(timeout: usize, hysteresis: f64, same_vertex: bool) -> Result<Self> {
        if timeout < 1 {
            return Err(CoreError::new(
                "timeout",
                format!("must be >= 1 frame, got {timeout}"),
            ));
        }
        if !hysteresis.is_finite() || hysteresis < 0.0 {
            return Err(CoreError::new(
                "hysteresis",
                format!("must be finite and >= 0, got {hysteresis}"),
            ));
        }
        Ok(Self {
            timeout,
            hysteresis,
            same_vertex,
            started: false,
            frames_since_update: 0,
            current_vertex: 0,
            anchor_vertex: 0,
            anchor_value: 0.0,
            running_max: 0.0,
            armed: false,
            period_fired: false,
            last_reason: None,
        })
    }

    /// Start of an episode: `x` is the state "at the last update" (the anchor).
    /// A new dominance period starts at `x`, and the detector is disarmed.
    pub fn reset(&mut self, g: &impl Dominant, x: &[f64]) {
        let (v, w) = g.dominant(x);
        self.started = true;
        self.current_vertex = v;
        self.period_fired = false;
        self.last_reason = None;
        self.anchor(v, w);
    }

    fn anchor(&mut self, v: usize, w: f64) {
        self.frames_since_update = 0;
        self.anchor_vertex = v;
        self.anchor_value = w;
        self.running_max = w;
        self.armed = false;
    }

    /// Feed one frame; `Some(reason)` means "update now" (the timing then re-anchors at `x`).
    pub fn step(&mut self, g: &impl Dominant, x: &[f64], terminal: bool) -> Option<Reason> {
        if !self.started {
            self.reset(g, x);
            let r = if terminal {
                Some(Reason::Terminal)
            } else {
                None
            };
            self.last_reason = r;
            return r;
        }
        let (v, w) = g.dominant(x);
        self.frames_since_update = self.frames_since_update.saturating_add(1);
        if v != self.current_vertex {
            self.current_vertex = v;
            self.running_max = w;
            self.armed = true;
            self.period_fired = false;
        } else {
            if w > self.running_max {
                self.running_max = w;
            }
            if !self.armed && w > self.anchor_value + self.hysteresis {
                self.armed = true;
            }
        }
        let peak = self.armed
            && !self.period_fired
            && w < self.running_max - self.hysteresis
            && (self.same_vertex || v != self.anchor_vertex);
        let reason = if terminal {
            Some(Reason::Terminal)
        } else if peak {
            Some(Reason::Peak)
        } else if self.frames_since_update >= self.timeout {
            Some(Reason::Timeout)
        } else {
            None
        };
        if let Some(r) = reason {
            if r == Reason::Peak {
                self.period_fired = true;
            }
            self.anchor(v, w);
        }
        self.last_reason = reason;
        reason
    }

    /// Frames fed since the last update (0 right after an update or a reset).
    pub fn frames_since_update(&self) -> usize {
        self.frames_since_update
    }

    /// Dominant vertex of the last state fed (by `reset` or `step`).
    pub fn dominant_vertex(&self) -> usize {
        self.current_vertex
    }

    /// Dominant vertex at the last update (or reset).
    pub fn anchor_vertex(&self) -> usize {
        self.anchor_vertex
    }

    /// Why the last `step` fired; `None` if it did not fire (or after `reset`).
    pub fn last_reason(&self) -> Option<Reason> {
        self.last_reason
    }

    /// The `timeout` in frames.
    pub fn timeout(&self) -> usize {
        self.timeout
    }

    /// The `hysteresis` on the contribution value.
    pub fn hysteresis(&self) -> f64 {
        self.hysteresis
    }

    /// Whether a peak at the vertex of the last update counts.
    pub fn same_vertex(&self) -> bool {
        self.same_vertex
    }

    /// The detector's whole state, mid-interval included.
    pub fn state(&self) -> TimingState {
        TimingState {
            timeout: self.timeout,
            hysteresis: self.hysteresis,
            same_vertex: self.same_vertex,
            started: self.started,
            frames_since_update: self.frames_since_update,
            current_vertex: self.current_vertex,
            anchor_vertex: self.anchor_vertex,
            anchor_value: self.anchor_value,
            running_max: self.running_max,
            armed: self.armed,
            period_fired: self.period_fired,
            last_reason: self.last_reason,
        }
    }

    /// A detector that goes on where the one that exported `s` stood. A state no detector can
    /// reach is refused, naming the field: an interval already `timeout` frames long (it
    /// would have fired), a contribution value that is not finite, or an unstarted detector
    /// with an open interval.
    pub fn from_state(s: TimingState) -> Result<Self> {
        let mut t = Self::new(s.timeout, s.hysteresis, s.same_vertex)?;
        if s.frames_since_update >= s.timeout {
            return Err(CoreError::new(
                "frames_since_update",
                format!(
                    "must be below timeout ({}), got {}",
                    s.timeout, s.frames_since_update
                ),
            ));
        }
        for (arg, v) in [
            ("anchor_value", s.anchor_value),
            ("running_max", s.running_max),
        ] {
            if !v.is_finite() {
                return Err(CoreError::new(arg, format!("must be finite, got {v}")));
            }
        }
        if !s.started && s.frames_since_update > 0 {
            return Err(CoreError::new(
                "frames_since_update",
                format!(
                    "must be 0 before the first state, got {}",
                    s.frames_since_update
                ),
            ));
        }
        t.started = s.started;
        t.frames_since_update = s.frames_since_update;
        t.current_vertex = s.current_vertex;
        t.anchor_vertex = s.anchor_vertex;
        t.anchor_value = s.anchor_value;
        t.running_max = s.running_max;
        t.armed = s.armed;
        t.period_fired = s.period_fired;
        t.last_reason = s.last_reason;
        Ok(t)
    }

    /// Offline segmentation of a trajectory (row-major `T x n`): the frame indices that fire,
    /// using a fresh detector with this one's settings (`self` is not changed). Row 0 is the
    /// reset state and never fires; rows 1.. are stepped with `terminal = false`.
    /// A trailing partial row is ignored and `n == 0` gives no frames; see
    /// [`UpdateTiming::fire_times`] for a checked version.
    pub fn fire_times(&self, g: &impl Dominant, trajectory: &[f64], n: usize) -> Vec<usize> {
        if n == 0 {
            return Vec::new();
        }
        let mut t = self.clone();
        let mut out = Vec::new();
        for (i, x) in trajectory.chunks_exact(n).enumerate() {
            if i == 0 {
                t.reset(g, x);
            } else if t.step(g, x, false).is_some() {
                out.push(i);
            }
        }
        out
    }
}

/// The time to update of a user: a [`TimingRule`] watching the representative states of a
/// [`Grid`], with every input checked (the Python `UpdateTiming`).
#[derive(Clone, Debug, PartialEq)]
pub struct UpdateTiming {
    grid: Grid,
    rule: TimingRule,
}

impl UpdateTiming {
    /// `timeout` is taken as given by a user (a count), so a negative one is an error here.
    pub fn new(grid: Grid, timeout: i64, hysteresis: f64, same_vertex: bool) -> Result<Self> {
        grid.check_state_grid("state_grid")?;
        let rule = TimingRule::new(check_count("timeout", timeout)?, hysteresis, same_vertex)?;
        Ok(UpdateTiming { grid, rule })
    }

    /// A timing on `grid` that goes on from an exported [`TimingState`] (checked as by
    /// [`TimingRule::from_state`]; its vertices must lie on `grid`).
    pub fn from_state(grid: Grid, s: TimingState) -> Result<Self> {
        grid.check_state_grid("state_grid")?;
        for (arg, v) in [
            ("dominant_vertex", s.current_vertex),
            ("anchor_vertex", s.anchor_vertex),
        ] {
            if v >= grid.len() {
                return Err(CoreError::new(
                    arg,
                    format!(
                        "must be a vertex of the state grid (< {}), got {v}",
                        grid.len()
                    ),
                ));
            }
        }
        let rule = TimingRule::from_state(s)?;
        Ok(UpdateTiming { grid, rule })
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    pub fn rule(&self) -> &TimingRule {
        &self.rule
    }

    fn state<'a>(&self, x: ArrayRef<'a>) -> Result<&'a [f64]> {
        x.point("x", self.grid.ndim(), "expected one state, got a batch")
    }

    /// [`TimingRule::reset`] at one checked state.
    pub fn reset(&mut self, x: ArrayRef) -> Result<()> {
        let x = self.state(x)?;
        self.rule.reset(&self.grid, x);
        Ok(())
    }

    /// [`TimingRule::step`] at one checked state.
    pub fn step(&mut self, x: ArrayRef, terminal: bool) -> Result<Option<Reason>> {
        let x = self.state(x)?;
        Ok(self.rule.step(&self.grid, x, terminal))
    }

    /// [`TimingRule::fire_times`] of a checked (T, n) trajectory.
    pub fn fire_times(&self, trajectory: ArrayRef) -> Result<Vec<usize>> {
        let n = self.grid.ndim();
        trajectory.finite_rows("trajectory", n)?;
        Ok(self.rule.fire_times(&self.grid, trajectory.data, n))
    }
}

#[cfg(test)]
mod tests;
