//! A non-decreasing step function from f64 in [0, 1] to 8-bit codes, looked up
//! exactly, several values at once: the PNG encoder's quantiser.
//!
//! Non-negative floats order as their bits, so a value's bucket (its exponent
//! and top mantissa bits) is a shift and a subtraction. Each bucket holds at
//! most one step, and its one table entry packs the code at the bucket's start
//! (top byte) with where in the bucket the step is (the step's bits past the
//! bucket's start, or the bucket's width if it has none): a lookup is one
//! load and one integer comparison of the value's own low bits. The vector
//! kernels gather one entry per lane (a threshold table beside the codes took
//! a second, dependent gather, and measured 1.5 × slower); every lane gives
//! the scalar [`StepTable::code`], which is the definition.

use super::{Isa, LaneKernel, Vector};

/// Buckets in a table (masking a bucket index with `BUCKETS - 1` proves it in
/// range, so the scalar lookup has no bounds check).
pub const BUCKETS: usize = 4096;

/// An entry's code is its top byte; the rest is the step's offset.
pub(super) const CODE_SHIFT: u32 = 56;

/// The offset bits of an entry.
pub(super) const OFFSET: u64 = (1 << CODE_SHIFT) - 1;

/// The table of one step function with at most one step per bucket.
#[derive(Clone, Debug)]
pub struct StepTable {
    /// Per bucket: `code << CODE_SHIFT | offset`, where a value in the bucket
    /// has `code + 1` if its bits past the bucket's start are `>= offset`
    /// (the bucket's width, never reached, where no step is inside); buckets
    /// past the last one given hold 255 with no step.
    entries: Box<[u64; BUCKETS]>,
    /// The first bucket: `bits >> shift` of the lowest value it holds.
    first: u64,
    /// log2 of a bucket's width in f64 bit patterns (at most 52).
    shift: u32,
}

/// The rule of [`StepTable::new`] that its input breaks: each is one the
/// lookup's exactness relies on.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum StepTableError {
    /// A bucket would span more than one exponent.
    #[error("buckets must lie within one exponent (shift {0} > 52)")]
    Shift(u32),
    /// More buckets than the table holds.
    #[error("{0} buckets, more than the table holds")]
    TooManyBuckets(usize),
    /// The buckets do not reach 1.0.
    #[error("the buckets stop short of 1.0")]
    ShortOfOne,
    /// Fewer than 255 thresholds.
    #[error("{0} thresholds, fewer than 255")]
    TooFewThresholds(usize),
    /// A threshold below the one before it.
    #[error("thresholds out of order")]
    Unordered,
    /// A bucket's code is not the code at its lowest value.
    #[error("bucket {bucket}'s code {code} is not the code at its start")]
    WrongCode {
        /// The bucket.
        bucket: usize,
        /// Its code.
        code: u8,
    },
    /// A bucket holds two steps or more.
    #[error("bucket {0} holds more than one step")]
    TwoSteps(usize),
    /// The first bucket (which also serves every value below it) has a step.
    #[error("the first bucket has a step")]
    FirstHasStep,
}

impl StepTable {
    /// The table whose bucket `b` holds the values with `bits >> shift ==
    /// first + b` and has code `bucket_codes[b]` at its lowest value (values
    /// below the first bucket take bucket 0), and whose `thresholds[k]` is the
    /// smallest value with code > k, for k < 255.
    ///
    /// Refused ([`StepTableError`]) unless the buckets reach 1.0, the
    /// thresholds are non-decreasing, the first bucket has code 0 and no step
    /// (so values under it, which share its entry, have code 0), and every
    /// bucket's code is right at its start and the bucket holds at most one
    /// step.
    pub fn new(
        first: u64,
        shift: u32,
        bucket_codes: &[u8],
        thresholds: &[f64],
    ) -> Result<StepTable, StepTableError> {
        if shift > 52 {
            return Err(StepTableError::Shift(shift));
        }
        if bucket_codes.len() > BUCKETS {
            return Err(StepTableError::TooManyBuckets(bucket_codes.len()));
        }
        let to_one = (1f64.to_bits() >> shift).checked_sub(first);
        if to_one.is_none_or(|n| n >= bucket_codes.len() as u64) {
            return Err(StepTableError::ShortOfOne);
        }
        if thresholds.len() < 255 {
            return Err(StepTableError::TooFewThresholds(thresholds.len()));
        }
        let mut steps = [f64::INFINITY; 256];
        steps[..255].copy_from_slice(&thresholds[..255]);
        if !steps.windows(2).all(|w| w[0] <= w[1]) {
            return Err(StepTableError::Unordered);
        }
        let width = 1u64 << shift;
        let mut entries = Box::new([255 << CODE_SHIFT | width; BUCKETS]);
        for (b, (entry, &code)) in entries.iter_mut().zip(bucket_codes).enumerate() {
            let lowest = (first + b as u64) << shift;
            let next = f64::from_bits(lowest + width);
            let k = usize::from(code);
            let start = f64::from_bits(lowest);
            if !((k == 0 || steps[k - 1] <= start) && start < steps[k]) {
                return Err(StepTableError::WrongCode { bucket: b, code });
            }
            if !(k == 255 || steps[k + 1] >= next) {
                return Err(StepTableError::TwoSteps(b));
            }
            let offset = if steps[k] < next {
                steps[k].to_bits() - lowest
            } else {
                width
            };
            if !(b > 0 || (k == 0 && offset == width)) {
                return Err(StepTableError::FirstHasStep);
            }
            *entry = u64::from(code) << CODE_SHIFT | offset;
        }
        Ok(StepTable {
            entries,
            first,
            shift,
        })
    }

    /// The code of `x`, clamped to [0, 1] first (NaN gives the code of 0).
    #[inline]
    pub fn code(&self, x: f64) -> u8 {
        let x = if x > 0.0 { x.min(1.0) } else { 0.0 };
        let bits = x.to_bits();
        let bucket = (bits >> self.shift).saturating_sub(self.first) as usize;
        let entry = self.entries[bucket & (BUCKETS - 1)];
        // A value below the first bucket shares its entry, which has no step.
        let past = bits & ((1 << self.shift) - 1) >= entry & OFFSET;
        (entry >> CODE_SHIFT) as u8 + u8::from(past)
    }

    /// `out[i] = self.code(xs[i])`, on the vectors of `isa` (or the best one
    /// below it that this CPU has).
    pub fn codes_with(&self, isa: Isa, xs: &[f64], out: &mut [u8]) {
        assert_eq!(xs.len(), out.len(), "one code per value");
        super::dispatch(
            isa,
            StepCodes {
                table: self,
                xs,
                out,
            },
        );
    }

    /// [`StepTable::codes_with`] on the best vectors this CPU has.
    pub fn codes(&self, xs: &[f64], out: &mut [u8]) {
        self.codes_with(Isa::detect(), xs, out);
    }

    /// The scalar loop: the portable path and the vector kernels' tails.
    pub(super) fn codes_scalar(&self, xs: &[f64], out: &mut [u8]) {
        for (o, &x) in out.iter_mut().zip(xs) {
            *o = self.code(x);
        }
    }

    /// The table, for the vector kernels: entries, first bucket, shift.
    pub(super) fn parts(&self) -> (&[u64; BUCKETS], u64, u32) {
        (&self.entries, self.first, self.shift)
    }
}

/// [`StepTable::codes_with`] as lane work: [`Vector::step_codes`] of the
/// dispatched instruction set.
struct StepCodes<'a> {
    table: &'a StepTable,
    xs: &'a [f64],
    out: &'a mut [u8],
}

impl LaneKernel for StepCodes<'_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Vector>(self) {
        V::step_codes(self.table, self.xs, self.out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small step function: code k from k/255 (buckets 2^45 bit patterns wide).
    fn linear_steps() -> StepTable {
        let shift = 45;
        let first = (1f64 / 1024.0).to_bits() >> shift;
        let thresholds: Vec<f64> = (1..=255).map(|k| f64::from(k) / 255.0).collect();
        let code_of = |x: f64| thresholds.iter().filter(|&&t| x >= t).count() as u8;
        let last = 1f64.to_bits() >> shift;
        let buckets: Vec<u8> = (first..=last)
            .map(|b| code_of(f64::from_bits(b << shift)))
            .collect();
        // Below 1/1024 every value has code 0, as bucket 0's start does.
        StepTable::new(first, shift, &buckets, &thresholds).expect("a valid table")
    }

    #[test]
    fn the_scalar_lookup_is_the_step_function() {
        let t = linear_steps();
        for i in 0..=100_000 {
            let x = f64::from(i) / 100_000.0;
            let expected = (1..=255).filter(|&k| x >= f64::from(k) / 255.0).count();
            assert_eq!(usize::from(t.code(x)), expected, "x = {x}");
        }
        for (x, code) in [
            (-1.0, 0),
            (f64::NAN, 0),
            (-0.0, 0),
            (2.0, 255),
            (f64::INFINITY, 255),
        ] {
            assert_eq!(t.code(x), code, "x = {x}");
        }
    }

    #[test]
    fn every_isa_gives_the_scalar_codes() {
        let t = linear_steps();
        // Thresholds and their neighbours, awkward values, a sweep; an odd
        // count so every kernel has a tail.
        let mut xs = vec![
            f64::NAN,
            -0.0,
            0.0,
            -1.0,
            1.0,
            1.5,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        xs.extend([f64::MIN_POSITIVE, 5e-324, 1e-300, f64::MAX]);
        for k in 1..=255 {
            let th = f64::from(k) / 255.0;
            for d in [-1i64, 0, 1] {
                xs.push(f64::from_bits((th.to_bits() as i64 + d) as u64));
            }
        }
        xs.extend((0..10_001).map(|i| f64::from(i) / 9_999.0 - 0.0001));
        let expected: Vec<u8> = xs.iter().map(|&x| t.code(x)).collect();
        let runs = crate::lanes::for_each_isa(|isa| {
            (0..9)
                .map(|start| {
                    let mut out = vec![0xAA; xs.len() - start];
                    t.codes_with(isa, &xs[start..], &mut out);
                    out
                })
                .collect::<Vec<_>>()
        });
        for (isa, outs) in runs {
            for (start, out) in outs.iter().enumerate() {
                assert_eq!(out[..], expected[start..], "{isa:?} from {start}");
            }
        }
    }

    #[test]
    fn a_bucket_with_two_steps_is_refused() {
        let shift = 52; // one bucket per exponent: [0.5, 1) holds many steps
        let first = 0.25f64.to_bits() >> shift;
        let thresholds: Vec<f64> = (1..=255).map(|k| 0.25 + f64::from(k) / 340.0).collect();
        let refused = StepTable::new(first, shift, &[0, 0, 255], &thresholds);
        assert!(
            matches!(refused, Err(StepTableError::TwoSteps(_))),
            "{:?}",
            refused.err()
        );
    }
}
