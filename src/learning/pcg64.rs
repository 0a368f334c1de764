//! numpy's default bit generator, PCG64 (O'Neill 2014: a 128-bit LCG with the XSL-RR output),
//! and the few draws of `numpy.random.Generator` that an agent's exploration makes, value for
//! value: `random()` (53-bit doubles), `uniform(low, high)` and `integers(n)`. The agent's
//! generator is a numpy one; the online loop in the core continues its stream from the state
//! numpy exports (`bit_generator.state`) and hands the state back, so that a run in the core
//! draws exactly what the same run in Python would.

/// The LCG's multiplier (numpy's `PCG_DEFAULT_MULTIPLIER_128`).
const MULTIPLIER: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

/// The state of numpy's `PCG64` as `bit_generator.state` holds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pcg64 {
    pub state: u128,
    /// The LCG's increment (odd).
    pub inc: u128,
    /// Whether the upper half of the last 64-bit output waits to be the next 32-bit draw.
    pub has_uint32: bool,
    pub uinteger: u32,
}

impl Pcg64 {
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_mul(MULTIPLIER).wrapping_add(self.inc);
        let s = self.state;
        let xored = ((s >> 64) as u64) ^ (s as u64);
        xored.rotate_right((s >> 122) as u32)
    }

    /// numpy's `next_uint32`: the two halves of one 64-bit output, the lower one first.
    pub fn next_u32(&mut self) -> u32 {
        if self.has_uint32 {
            self.has_uint32 = false;
            return self.uinteger;
        }
        let v = self.next_u64();
        self.has_uint32 = true;
        self.uinteger = (v >> 32) as u32;
        v as u32
    }

    /// `Generator.random()`: a double in [0, 1) from the top 53 bits of one output.
    pub fn next_double(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// `Generator.uniform(low, high)`: `low + (high - low) * random()`, in this order.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.next_double()
    }

    /// `Generator.integers(n)` for an int64 result and `1 <= n <= 2**32 - 1`: Lemire's
    /// multiply-and-reject on 32-bit draws, as numpy's `random_bounded_uint64_fill` does for
    /// a range that fits 32 bits (none drawn for `n == 1`).
    pub fn below(&mut self, n: u32) -> u32 {
        let rng = n.wrapping_sub(1);
        if rng == 0 {
            return 0;
        }
        let excl = rng as u64 + 1;
        let mut m = self.next_u32() as u64 * excl;
        if (m as u32 as u64) < excl {
            let threshold = ((u32::MAX - rng) as u64 % excl) as u32;
            while (m as u32) < threshold {
                m = self.next_u32() as u64 * excl;
            }
        }
        (m >> 32) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `numpy.random.Generator(numpy.random.PCG64(7)).bit_generator.state`.
    fn seeded_7() -> Pcg64 {
        Pcg64 {
            state: 0x9d0a_ecc4_e7b1_8891_9ae2_415a_6b29_2038,
            inc: 0xc475_1896_ce8a_cebf_6688_7f5a_c070_d959,
            has_uint32: false,
            uinteger: 0,
        }
    }

    /// What numpy 2.4 draws from that state: `random(2)`, `uniform(-1, 2)`, `integers(5,
    /// size=3)`, `random()`, `integers(2)`, and the state it ends in.
    #[test]
    fn draws_are_numpys() {
        let mut g = seeded_7();
        assert_eq!(g.next_double(), 0.625095466604667);
        assert_eq!(g.next_double(), 0.8972138009695755);
        assert_eq!(g.uniform(-1.0, 2.0), 1.3270570707355804);
        assert_eq!([g.below(5), g.below(5), g.below(5)], [4, 1, 0]);
        assert_eq!(g.next_double(), 0.8735534453962619);
        assert_eq!(g.below(2), 0);
        assert_eq!(g.state, 0x2b8f_4147_f50a_92d4_af44_1c64_1d96_41aa);
        assert_eq!((g.has_uint32, g.uinteger), (false, 1289204377));
    }

    #[test]
    fn halves_of_one_output_make_two_32_bit_draws() {
        let (mut a, mut b) = (seeded_7(), seeded_7());
        let v = a.next_u64();
        assert_eq!(b.next_u32(), v as u32);
        assert!(b.has_uint32);
        assert_eq!(b.next_u32(), (v >> 32) as u32);
        assert_eq!(
            (a.state, a.has_uint32),
            (b.state, b.has_uint32),
            "two 32-bit draws consume exactly one output"
        );
    }

    #[test]
    fn doubles_lie_in_the_unit_interval_and_uniform_scales_them() {
        let (mut a, mut b) = (seeded_7(), seeded_7());
        for _ in 0..1000 {
            let d = a.next_double();
            assert!((0.0..1.0).contains(&d));
            assert_eq!(b.uniform(-2.0, 3.0), -2.0 + 5.0 * d);
        }
    }

    #[test]
    fn below_is_in_range_and_one_draws_nothing() {
        let mut g = seeded_7();
        let before = g;
        assert_eq!(g.below(1), 0);
        assert_eq!(g, before);
        let mut seen = [0usize; 3];
        for _ in 0..3000 {
            seen[g.below(3) as usize] += 1;
        }
        assert!(seen.iter().all(|&c| c > 900), "{seen:?}");
    }
}
