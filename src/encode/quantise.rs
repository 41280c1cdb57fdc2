//! Exact sRGB quantisation: `floor(OETF(L) * (2^bits - 1) + 0.5)` for f32 `L`.
//!
//! The reference is the OETF in f64 (palette's float-to-float transfer function),
//! which is exact to the contract's rule except within ~1e-16 of a rounding tie.
//! Calling it per channel costs a `powf` each, so instead we tabulate, once per
//! bit depth, the f32 thresholds where the code steps up: `threshold[k]` is the
//! smallest f32 whose reference code is > k, found by bisection over the f32 bit
//! patterns (their order is the order of the values for non-negative floats).
//! A lookup then gives the reference code for every f32 input, bit for bit: a
//! bucket table indexed by the top bits of the input gives a starting code, and
//! at most a step or two over the thresholds finishes it.

use std::sync::OnceLock;

use crate::scene::srgb_encode;

/// A quantiser for one bit depth.
pub struct Quantiser {
    max: u32,
    /// `thresholds[k]`: smallest L with code(L) >= k + 1, for k in 0..max.
    thresholds: Vec<f32>,
    /// The code of the lowest value of each bucket of f32 bit patterns.
    buckets: Vec<u16>,
    shift: u32,
}

const ONE_BITS: u32 = 0x3F80_0000;

/// The contract's rule in f64, for an already clamped `linear` in [0, 1].
pub fn reference_code(linear: f32, max: u32) -> u32 {
    (srgb_encode(f64::from(linear)) * f64::from(max) + 0.5).floor() as u32
}

impl Quantiser {
    fn build(bits: u32, shift: u32) -> Quantiser {
        let max = (1u32 << bits) - 1;
        let thresholds: Vec<f32> = (1..=max)
            .map(|k| {
                // Smallest bit pattern in [0, ONE_BITS] whose code is >= k.
                let (mut lo, mut hi) = (0u32, ONE_BITS);
                while lo < hi {
                    let mid = lo + (hi - lo) / 2;
                    if reference_code(f32::from_bits(mid), max) >= k {
                        hi = mid;
                    } else {
                        lo = mid + 1;
                    }
                }
                f32::from_bits(lo)
            })
            .collect();
        let mut buckets = Vec::with_capacity((ONE_BITS >> shift) as usize + 1);
        let mut code = 0usize;
        for b in 0..=(ONE_BITS >> shift) {
            let lowest = f32::from_bits(b << shift);
            while code < thresholds.len() && lowest >= thresholds[code] {
                code += 1;
            }
            buckets.push(code as u16);
        }
        Quantiser {
            max,
            thresholds,
            buckets,
            shift,
        }
    }

    /// The 8-bit quantiser (tables built on first use, ~40 KB).
    pub fn eight() -> &'static Quantiser {
        static Q: OnceLock<Quantiser> = OnceLock::new();
        // 2^16-pattern buckets keep 7 mantissa bits: under one code step per bucket.
        Q.get_or_init(|| Quantiser::build(8, 16))
    }

    /// The 16-bit quantiser (tables built on first use, ~2.3 MB, ~50 ms).
    pub fn sixteen() -> &'static Quantiser {
        static Q: OnceLock<Quantiser> = OnceLock::new();
        // 2^10-pattern buckets keep 13 mantissa bits: about two code steps per bucket.
        Q.get_or_init(|| Quantiser::build(16, 10))
    }

    /// The largest code, `2^bits - 1`.
    pub fn max(&self) -> u32 {
        self.max
    }

    /// The sRGB code of linear `l`; `l` is clamped to [0, 1] first (NaN gives 0).
    #[inline]
    pub fn code(&self, l: f32) -> u16 {
        // `max(0.0)` maps NaN and -0.0 to +0.0, so the bit pattern is a valid index.
        let l = l.max(0.0).min(1.0);
        let mut code = self.buckets[(l.to_bits() >> self.shift) as usize] as usize;
        while code < self.thresholds.len() && l >= self.thresholds[code] {
            code += 1;
        }
        code as u16
    }

    /// A straight (linear, no OETF) value in [0, 1] quantised the same way: alpha.
    #[inline]
    pub fn linear_code(&self, a: f32) -> u16 {
        (f64::from(a.clamp(0.0, 1.0)) * f64::from(self.max) + 0.5).floor() as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_against_reference(q: &Quantiser, stride: u32) {
        let mut checked = 0u64;
        let mut bits = 0u32;
        while bits <= ONE_BITS {
            let l = f32::from_bits(bits);
            assert_eq!(
                u32::from(q.code(l)),
                reference_code(l, q.max()),
                "L = {l:e}"
            );
            bits += stride;
            checked += 1;
        }
        // Every threshold and its neighbours, where an off-by-one would show.
        for &t in &q.thresholds {
            for d in -3i64..=3 {
                let b = (i64::from(t.to_bits()) + d).clamp(0, i64::from(ONE_BITS)) as u32;
                let l = f32::from_bits(b);
                assert_eq!(
                    u32::from(q.code(l)),
                    reference_code(l, q.max()),
                    "L = {l:e}"
                );
            }
        }
        assert!(checked > 1000);
    }

    #[test]
    fn eight_bit_codes_equal_the_f64_rule_at_thresholds_and_a_sweep() {
        check_against_reference(Quantiser::eight(), 997);
    }

    #[test]
    fn sixteen_bit_codes_equal_the_f64_rule_at_thresholds_and_a_sweep() {
        check_against_reference(Quantiser::sixteen(), 9973);
    }

    #[test]
    fn out_of_range_inputs_clamp() {
        let q = Quantiser::eight();
        assert_eq!(q.code(-1.0), 0);
        assert_eq!(q.code(f32::NAN), 0);
        assert_eq!(q.code(7.0), 255);
        assert_eq!(q.code(1.0), 255);
        assert_eq!(q.code(0.0), 0);
    }
}
