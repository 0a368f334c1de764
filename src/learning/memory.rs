//! The agent's memory for online learning: the experiences seen so far, kept in a ring of
//! fixed capacity, and replayed through eq. (9) as the agent goes (Dyna-style replay: each new
//! experience is learned, stored, then `replays` stored ones drawn uniformly are learned again).
//! This is the "memory-based" variant of the paper's future work; the draws come from a
//! counter-based generator whose whole state is one integer, so a saved agent resumes its
//! replay draw for draw.

use crate::error::{CoreError, Result};
use crate::learning::learner::{Learner, Scratch};
use crate::learning::transition::Transition;

/// SplitMix64 (Steele, Lea, Flood 2014): one u64 of state, a full period of 2^64.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform index in `0..len` (Lemire's multiply-shift; its bias is below len / 2^64).
fn below(state: &mut u64, len: usize) -> usize {
    ((splitmix64(state) as u128 * len as u128) >> 64) as usize
}

/// Experiences as owned row-major arrays, in ring order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Stored {
    pub x: Vec<f64>,
    pub u: Vec<f64>,
    pub r: Vec<f64>,
    pub x_next: Vec<f64>,
    pub terminal: Vec<bool>,
}

/// Stored experiences of `n`-dimensional states and `m`-dimensional actions, at most
/// `capacity` of them; once full, each new experience replaces the oldest.
#[derive(Debug, Clone, PartialEq)]
pub struct Memory {
    n: usize,
    m: usize,
    capacity: usize,
    d: Stored,
    /// Where the next experience goes once the ring is full (the oldest one).
    next: usize,
    rng: u64,
}

impl Memory {
    pub fn new(n: usize, m: usize, capacity: usize, seed: u64) -> Result<Self> {
        if capacity < 1 {
            return Err(CoreError::new("capacity", "must be >= 1"));
        }
        Ok(Memory {
            n,
            m,
            capacity,
            d: Stored::default(),
            next: 0,
            rng: seed,
        })
    }

    pub fn len(&self) -> usize {
        self.d.r.len()
    }

    pub fn is_empty(&self) -> bool {
        self.d.r.is_empty()
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn dims(&self) -> (usize, usize) {
        (self.n, self.m)
    }

    /// The generator's state (saved with the agent).
    pub fn rng_state(&self) -> u64 {
        self.rng
    }

    /// The ring's write position (saved with the agent).
    pub fn position(&self) -> usize {
        self.next
    }

    /// Stored experience `k` (in ring order, not age order).
    pub fn get(&self, k: usize) -> Transition<'_> {
        let (n, m, d) = (self.n, self.m, &self.d);
        Transition::new(
            &d.x[k * n..(k + 1) * n],
            &d.u[k * m..(k + 1) * m],
            d.r[k],
            &d.x_next[k * n..(k + 1) * n],
            d.terminal[k],
        )
    }

    /// Stores a checked experience, replacing the oldest when full.
    pub fn push(&mut self, t: &Transition) {
        let d = &mut self.d;
        if d.r.len() < self.capacity {
            d.x.extend_from_slice(t.x);
            d.u.extend_from_slice(t.u);
            d.r.push(t.r);
            d.x_next.extend_from_slice(t.x_next);
            d.terminal.push(t.terminal);
            return;
        }
        let (k, n, m) = (self.next, self.n, self.m);
        d.x[k * n..(k + 1) * n].copy_from_slice(t.x);
        d.u[k * m..(k + 1) * m].copy_from_slice(t.u);
        d.r[k] = t.r;
        d.x_next[k * n..(k + 1) * n].copy_from_slice(t.x_next);
        d.terminal[k] = t.terminal;
        self.next = (k + 1) % self.capacity;
    }

    /// Learns `count` stored experiences drawn uniformly with replacement, one after the other
    /// (eq. 9, or eq. 1 for the tabular learner); `drawn` receives their ring indices.
    /// Returns the mean |TD error| of the replays (0 when none ran).
    pub fn replay<L: Learner + ?Sized>(
        &mut self,
        l: &mut L,
        s: &mut Scratch,
        count: usize,
        mut drawn: Option<&mut Vec<usize>>,
    ) -> f64 {
        let len = self.len();
        if len == 0 || count == 0 {
            return 0.0;
        }
        let mut total = 0.0;
        for _ in 0..count {
            let k = below(&mut self.rng, len);
            if let Some(d) = drawn.as_mut() {
                d.push(k);
            }
            total += l.update_with(s, &self.get(k)).abs();
        }
        total / count as f64
    }

    /// Learns a new experience, stores it, then replays `replays` stored ones (the new one among
    /// the candidates). The experience must have been checked against the learner's grids.
    /// Returns the TD error of the new experience's update.
    pub fn learn<L: Learner + ?Sized>(
        &mut self,
        l: &mut L,
        s: &mut Scratch,
        t: &Transition,
        replays: usize,
    ) -> f64 {
        let td = l.update_with(s, t); // eq. (9)
        self.push(t);
        self.replay(l, s, replays, None);
        td
    }

    /// Rebuilds a memory from its saved parts (arrays in ring order), checking their sizes.
    pub fn restore(
        (n, m): (usize, usize),
        capacity: usize,
        d: Stored,
        position: usize,
        rng: u64,
    ) -> Result<Self> {
        let mut mem = Memory::new(n, m, capacity, rng)?;
        let len = d.r.len();
        let sizes = [
            ("x", d.x.len(), len * n),
            ("u", d.u.len(), len * m),
            ("x_next", d.x_next.len(), len * n),
            ("terminal", d.terminal.len(), len),
        ];
        for (arg, got, want) in sizes {
            if got != want {
                return Err(CoreError::new(
                    arg,
                    format!("holds {} values, expected {}", got, want),
                ));
            }
        }
        if len > capacity || position >= capacity || (len < capacity && position != 0) {
            return Err(CoreError::new(
                "position",
                format!(
                    "{} does not fit {} experiences in a capacity of {}",
                    position, len, capacity
                ),
            ));
        }
        mem.d = d;
        mem.next = position;
        Ok(mem)
    }

    /// The stored arrays in ring order.
    pub fn stored(&self) -> &Stored {
        &self.d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::continuous::ContinuousQ;
    use crate::learning::grid::Grid;

    fn learner() -> ContinuousQ {
        ContinuousQ::new(
            Grid::uniform(&[0.0, 0.0], &[1.0, 1.0], &[4, 3]).unwrap(),
            Grid::uniform(&[-1.0], &[1.0], &[3]).unwrap(),
            0.3,
            0.8,
        )
        .unwrap()
    }

    #[test]
    fn the_ring_keeps_the_newest_and_replays_what_it_draws() {
        let mut l = learner();
        let mut s = l.scratch();
        let mut mem = Memory::new(2, 1, 3, 9).unwrap();
        for k in 0..5 {
            let x = [0.1 * k as f64, 0.5];
            mem.learn(
                &mut l,
                &mut s,
                &Transition::new(&x, &[0.5], k as f64, &x, false),
                0,
            );
        }
        assert_eq!(mem.len(), 3);
        let kept: Vec<f64> = (0..3).map(|k| mem.get(k).r).collect();
        assert_eq!(kept, vec![3.0, 4.0, 2.0], "the two oldest were replaced");
        // the replay is eq. (9) on the drawn experiences, in the order drawn
        let (mut a, mut b) = (l.clone(), l.clone());
        let mut drawn = Vec::new();
        let mut replayed = mem.clone();
        replayed.replay(&mut a, &mut s, 50, Some(&mut drawn));
        assert_eq!(drawn.len(), 50);
        assert!(drawn.iter().all(|&k| k < 3) && (0..3).all(|k| drawn.contains(&k)));
        for &k in &drawn {
            b.update_with(&mut s, &mem.get(k));
        }
        assert_eq!(a.table().q(), b.table().q());
        assert_ne!(replayed.rng_state(), mem.rng_state());
    }

    #[test]
    fn restore_round_trips_and_rejects_bad_parts() {
        let mut l = learner();
        let mut s = l.scratch();
        let mut mem = Memory::new(2, 1, 4, 1).unwrap();
        for k in 0..6 {
            let x = [0.2, 0.1 * k as f64];
            mem.learn(
                &mut l,
                &mut s,
                &Transition::new(&x, &[0.0], 1.0, &x, k == 5),
                2,
            );
        }
        let d = mem.stored().clone();
        let back = Memory::restore((2, 1), 4, d.clone(), mem.position(), mem.rng_state());
        assert_eq!(back.unwrap(), mem);
        let short = Stored {
            x: d.x[1..].to_vec(),
            ..d
        };
        let bad = Memory::restore((2, 1), 4, short, 0, 0);
        assert_eq!(bad.unwrap_err().arg, "x");
        assert_eq!(Memory::new(2, 1, 0, 0).unwrap_err().arg, "capacity");
    }
}
