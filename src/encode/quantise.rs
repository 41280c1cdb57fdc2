//! Exact sRGB quantisation: `floor(OETF(L) * (2^bits - 1) + 0.5)` for f64 `L`.
//!
//! The reference is the OETF in f64 (palette's float-to-float transfer function),
//! which is exact to the contract's rule except within ~1e-16 of a rounding tie.
//! Calling it per channel costs a `powf` each, so instead we tabulate, once per
//! bit depth, the f64 thresholds where the code steps up: `threshold[k]` is the
//! smallest f64 whose reference code is > k, found next to the EOTF of the tie
//! `(k + 0.5) / max` by bisection over f64 bit patterns (their order is the order
//! of the values for non-negative floats). A lookup then gives the reference code
//! for every input, bit for bit: a bucket table indexed by the top bits of the
//! input's f32 rounding gives a starting code, and a step or two over the
//! thresholds finishes it.

use std::sync::OnceLock;

use crate::scene::{srgb_decode, srgb_encode};

/// A quantiser for one bit depth.
pub struct Quantiser {
    max: u32,
    /// `thresholds[k]`: smallest L with code(L) >= k + 1, for k in 0..max.
    thresholds: Vec<f64>,
    /// The code of the lowest f32 of each bucket of f32 bit patterns.
    buckets: Vec<u16>,
    shift: u32,
    /// Threshold comparisons that always finish a lookup from a bucket's start
    /// (thresholds are padded with +inf so a comparison never runs off the end).
    steps: usize,
}

const ONE_F32_BITS: u32 = 0x3F80_0000;

/// The contract's rule in f64, for an already clamped `linear` in [0, 1].
pub fn reference_code(linear: f64, max: u32) -> u32 {
    (srgb_encode(linear) * f64::from(max) + 0.5).floor() as u32
}

/// Smallest f64 in [0, 1] whose reference code is >= `k`.
fn threshold(k: u32, max: u32) -> f64 {
    let guess = srgb_decode((f64::from(k) - 0.5) / f64::from(max)).to_bits();
    // The EOTF and OETF invert each other to a few ulps, so a window of 2^12 ulps
    // around the tie brackets the threshold; fall back to all of [0, 1] if not.
    let window = 1u64 << 12;
    let (mut lo, mut hi) = (
        guess.saturating_sub(window),
        (guess + window).min(1f64.to_bits()),
    );
    if reference_code(f64::from_bits(lo), max) >= k || reference_code(f64::from_bits(hi), max) < k {
        (lo, hi) = (0, 1f64.to_bits());
    }
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if reference_code(f64::from_bits(mid), max) >= k {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    f64::from_bits(lo)
}

impl Quantiser {
    fn build(bits: u32, shift: u32) -> Quantiser {
        let max = (1u32 << bits) - 1;
        let thresholds: Vec<f64> = (1..=max).map(|k| threshold(k, max)).collect();
        let mut buckets = Vec::with_capacity((ONE_F32_BITS >> shift) as usize + 1);
        let mut code = 0usize;
        for b in 0..=(ONE_F32_BITS >> shift) {
            let lowest = f64::from(f32::from_bits(b << shift));
            while code < thresholds.len() && lowest >= thresholds[code] {
                code += 1;
            }
            buckets.push(code as u16);
        }
        // From `bucket - 1` a lookup climbs past at most the codes of one bucket,
        // plus one for the f32 rounding of the input into the next bucket.
        let widest = buckets
            .windows(2)
            .map(|w| usize::from(w[1] - w[0]))
            .max()
            .unwrap_or(0);
        let steps = widest + 2;
        let mut thresholds = thresholds;
        thresholds.extend(std::iter::repeat_n(f64::INFINITY, steps + 1));
        Quantiser {
            max,
            thresholds,
            buckets,
            shift,
            steps,
        }
    }

    /// The 8-bit quantiser (tables built on first use, ~35 KB).
    pub fn eight() -> &'static Quantiser {
        static Q: OnceLock<Quantiser> = OnceLock::new();
        // 2^16-pattern buckets keep 7 mantissa bits: under one code step per bucket.
        Q.get_or_init(|| Quantiser::build(8, 16))
    }

    /// The 16-bit quantiser (tables built on first use, ~2.6 MB).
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
    pub fn code(&self, l: f64) -> u16 {
        let l = if l > 0.0 { l.min(1.0) } else { 0.0 };
        let bucket = ((l as f32).to_bits() >> self.shift) as usize;
        // `l as f32` may round up into the next bucket, past at most one threshold
        // (thresholds are far more than an f32 ulp apart): start one code lower.
        let mut code = usize::from(self.buckets[bucket].saturating_sub(1));
        // A fixed number of branch-free steps: each adds 1 while l is past the
        // next threshold (they are sorted, so the first miss ends the climb).
        for _ in 0..self.steps {
            code += usize::from(l >= self.thresholds[code]);
        }
        code as u16
    }

    /// A straight (linear, no OETF) value in [0, 1] quantised the same way: alpha.
    #[inline]
    pub fn linear_code(&self, a: f64) -> u16 {
        let a = if a > 0.0 { a.min(1.0) } else { 0.0 };
        (a * f64::from(self.max) + 0.5).floor() as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_against_reference(q: &Quantiser, stride: u32) {
        let check = |l: f64| {
            assert_eq!(
                u32::from(q.code(l)),
                reference_code(l, q.max()),
                "L = {l:e}"
            )
        };
        let mut bits = 0u32;
        while bits <= ONE_F32_BITS {
            check(f64::from(f32::from_bits(bits)));
            bits += stride;
        }
        // Every threshold and its f64 neighbours, where an off-by-one would show.
        for &t in q.thresholds.iter().filter(|t| t.is_finite()) {
            for d in -3i64..=3 {
                let b = (t.to_bits() as i64 + d).clamp(0, 1f64.to_bits() as i64) as u64;
                check(f64::from_bits(b));
            }
        }
        // And f64 values just below and above f32 values (the bucket rounding).
        let mut bits = 1u32;
        while bits < ONE_F32_BITS {
            let v = f64::from(f32::from_bits(bits));
            check(v * (1.0 - 1e-9));
            check(v * (1.0 + 1e-9));
            bits += stride * 7;
        }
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
        assert_eq!(q.code(f64::NAN), 0);
        assert_eq!(q.code(7.0), 255);
        assert_eq!(q.code(1.0), 255);
        assert_eq!(q.code(0.0), 0);
    }

    #[test]
    fn alpha_ties_round_up_from_the_exact_f64_mean() {
        // 0.9 * 255 = 229.5 (f64's 0.9 is just above): 230, as an f64 reference gives.
        assert_eq!(Quantiser::eight().linear_code(4.5 / 5.0), 230);
        assert_eq!(Quantiser::eight().linear_code(0.5), 128);
    }
}
