//! The unit tests' one pseudo-random generator: xorshift64 (Marsaglia, 2003,
//! shifts 13, 7, 17), seeded, so a test sees the same numbers on every run
//! and every machine. Test builds only.

/// xorshift64: a 64-bit state, never zero.
#[derive(Clone, Debug)]
pub(crate) struct XorShift(u64);

impl XorShift {
    /// A generator from `seed` (zero, the one fixed point, is replaced).
    pub(crate) fn new(seed: u64) -> XorShift {
        XorShift(if seed == 0 {
            0x9E37_79B9_7F4A_7C15
        } else {
            seed
        })
    }

    /// The next state.
    pub(crate) fn next_u64(&mut self) -> u64 {
        let mut s = self.0;
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        self.0 = s;
        s
    }

    /// A uniform f64 in [-1, 1): the state's top 53 bits as a fraction.
    pub(crate) fn signed_unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::XorShift;

    #[test]
    fn the_sequence_is_marsaglias_xorshift64() {
        // x ^= x << 13; x ^= x >> 7; x ^= x << 17 from 1, by hand:
        // 1 -> 1 ^ 8192 = 8193 -> 8193 ^ 64 = 8257 -> 8257 ^ (8257 << 17).
        let mut rng = XorShift::new(1);
        assert_eq!(rng.next_u64(), 8257 ^ (8257 << 17));
        let mut rng = XorShift::new(7);
        let values: Vec<f64> = (0..1000).map(|_| rng.signed_unit()).collect();
        assert!(values.iter().all(|v| (-1.0..1.0).contains(v)));
        assert!(values.iter().any(|&v| v < -0.9) && values.iter().any(|&v| v > 0.9));
    }
}
