//! AVX2: 4 f64 lanes ([`F64x4`]) and their lane conditions, the 4 x 4
//! pixel transpose, and AVX2's kernels for the quantiser's step tables and
//! the 1-D lookup tables (8 f32 lanes).

use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use super::avx::{F32x4, F32x8, M32x4};
use crate::lanes::lerp::lerp_bits_scalar;
use crate::lanes::step::{BUCKETS, CODE_SHIFT, OFFSET};
use crate::lanes::{Simd, StepTable, Vector, VectorMask, MANTISSA, MAX_LANES, ONE, TWO_52};

/// 4 f64 lanes in an AVX register.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F64x4(__m256d);

/// AVX2 lane conditions: all-ones or all-zero lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M64x4(__m256d);

binary!(F64x4, Add, add, _mm256_add_pd);
binary!(F64x4, Sub, sub, _mm256_sub_pd);
binary!(F64x4, Mul, mul, _mm256_mul_pd);
binary!(F64x4, Div, div, _mm256_div_pd);
binary!(M64x4, BitAnd, bitand, _mm256_and_pd);
binary!(M64x4, BitOr, bitor, _mm256_or_pd);

impl Neg for F64x4 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        // Flip the sign bit, as `-x` does (also for zeros and NaN).
        // SAFETY: see the module comment.
        F64x4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

impl Not for M64x4 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        // SAFETY: see the module comment.
        M64x4(unsafe { _mm256_xor_pd(self.0, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) })
    }
}

impl VectorMask for M64x4 {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        // SAFETY: see the module comment.
        M64x4(unsafe { _mm256_castsi256_pd(_mm256_set1_epi64x(-i64::from(b))) })
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        // SAFETY: see the module comment.
        (unsafe { _mm256_movemask_pd(self.0) } >> i) & 1 != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        // SAFETY: see the module comment.
        unsafe { _mm256_movemask_pd(self.0) != 0 }
    }
    #[inline(always)]
    fn all(self) -> bool {
        // SAFETY: see the module comment.
        unsafe { _mm256_movemask_pd(self.0) == 0b1111 }
    }
}

impl F64x4 {
    #[inline(always)]
    fn compare<const PREDICATE: i32>(self, other: Self) -> M64x4 {
        // SAFETY: see the module comment.
        M64x4(unsafe { _mm256_cmp_pd::<PREDICATE>(self.0, other.0) })
    }
}

impl Simd for F64x4 {
    type Scalar = f64;
    type Mask = M64x4;
    const N: usize = 4;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        // SAFETY: see the module comment.
        F64x4(unsafe { _mm256_set1_pd(x) })
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        let lanes: [f64; 4] = std::array::from_fn(f);
        // SAFETY: see the module comment; the load reads the four f64 of `lanes`.
        F64x4(unsafe { _mm256_loadu_pd(lanes.as_ptr()) })
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        let mut lanes = [0.0; 4];
        // SAFETY: see the module comment; the store writes the four f64 of `lanes`.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), self.0) };
        lanes[i]
    }
    #[inline(always)]
    fn to_array(self) -> [f64; MAX_LANES] {
        let mut lanes = [0.0; MAX_LANES];
        // SAFETY: see the module comment; the store writes the first four f64.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), self.0) };
        lanes
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: see the module comment.
        F64x4(unsafe { _mm256_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        // SAFETY: see the module comment.
        F64x4(unsafe {
            let bit = _mm256_set1_pd(-0.0);
            _mm256_or_pd(_mm256_andnot_pd(bit, self.0), _mm256_and_pd(bit, sign.0))
        })
    }
    #[inline(always)]
    fn lt(self, other: Self) -> M64x4 {
        self.compare::<_CMP_LT_OQ>(other)
    }
    #[inline(always)]
    fn le(self, other: Self) -> M64x4 {
        self.compare::<_CMP_LE_OQ>(other)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> M64x4 {
        self.compare::<_CMP_GT_OQ>(other)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> M64x4 {
        self.compare::<_CMP_GE_OQ>(other)
    }
    #[inline(always)]
    fn equals(self, other: Self) -> M64x4 {
        self.compare::<_CMP_EQ_OQ>(other)
    }
    #[inline(always)]
    fn select(mask: M64x4, yes: Self, no: Self) -> Self {
        // SAFETY: see the module comment.
        F64x4(unsafe { _mm256_blendv_pd(no.0, yes.0, mask.0) })
    }
}

impl Vector for F64x4 {
    type Narrow = F32x4;
    type Single = F32x8;
    #[inline(always)]
    fn narrow(self) -> F32x4 {
        // Rounds to nearest, ties to even (the default MXCSR), as `as f32`.
        // SAFETY: see the module comment.
        F32x4(unsafe { _mm256_cvtpd_ps(self.0) })
    }
    #[inline(always)]
    fn widen(narrow: F32x4) -> Self {
        // SAFETY: see the module comment.
        F64x4(unsafe { _mm256_cvtps_pd(narrow.0) })
    }
    #[inline(always)]
    fn narrow_mask(mask: M64x4) -> M32x4 {
        // All-ones lanes stay all-ones (a NaN), zero lanes zero: narrowed as
        // bits, not as values, through the lane bits.
        // SAFETY: see the module comment.
        M32x4(unsafe {
            let bits = _mm_set1_epi32(_mm256_movemask_pd(mask.0));
            let lane = _mm_setr_epi32(1, 2, 4, 8);
            _mm_castsi128_ps(_mm_cmpeq_epi32(_mm_and_si128(bits, lane), lane))
        })
    }
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        // SAFETY: see the module comment (AVX2's 64-bit integer lanes).
        unsafe {
            let bits = _mm256_castpd_si256(self.0);
            let m = _mm256_or_si256(
                _mm256_and_si256(bits, _mm256_set1_epi64x(MANTISSA as i64)),
                _mm256_set1_epi64x(ONE as i64),
            );
            // The biased exponent into 2^52's low mantissa bits: 2^52 + e
            // exactly (AVX2 has no i64 to f64 conversion).
            let biased = _mm256_or_si256(
                _mm256_srli_epi64::<52>(bits),
                _mm256_castpd_si256(_mm256_set1_pd(TWO_52)),
            );
            let e = _mm256_sub_pd(_mm256_castsi256_pd(biased), _mm256_set1_pd(TWO_52 + 1023.0));
            (F64x4(_mm256_castsi256_pd(m)), F64x4(e))
        }
    }
    #[inline(always)]
    fn exp2_int(self) -> Self {
        // SAFETY: see the module comment.
        unsafe {
            // n + 1023 lands in 2^52's low mantissa bits; shifted up by 52
            // it is the exponent field, 2^52's own bits shifted out.
            let biased = _mm256_add_pd(self.0, _mm256_set1_pd(TWO_52 + 1023.0));
            F64x4(_mm256_castsi256_pd(_mm256_slli_epi64::<52>(
                _mm256_castpd_si256(biased),
            )))
        }
    }
    #[inline(always)]
    fn load_pixels(pixels: &[[f64; 4]]) -> [Self; 4] {
        let Ok(four) = <&[[f64; 4]; 4]>::try_from(pixels) else {
            // A row's tail: lane by lane.
            return crate::lanes::load_pixels_lane_by_lane(pixels);
        };
        // SAFETY: see the module comment; each load reads one pixel's four f64.
        let rows = four
            .each_ref()
            .map(|p| F64x4(unsafe { _mm256_loadu_pd(p.as_ptr()) }));
        transpose(rows)
    }
    #[inline(always)]
    fn store_pixels(planes: [Self; 4], out: &mut [[f64; 4]]) {
        let Ok(four) = <&mut [[f64; 4]; 4]>::try_from(&mut *out) else {
            return crate::lanes::store_pixels_lane_by_lane(planes, out);
        };
        for (o, row) in four.iter_mut().zip(transpose(planes)) {
            // SAFETY: see the module comment; the store writes one pixel's four f64.
            unsafe { _mm256_storeu_pd(o.as_mut_ptr(), row.0) };
        }
    }
    #[inline(always)]
    fn step_codes(table: &StepTable, xs: &[f64], out: &mut [u8]) {
        // SAFETY: see the module comment: these lanes exist only inside a
        // kernel that `Avx2::run` runs, so the CPU has AVX2.
        unsafe { step_codes_avx2(table, xs, out) }
    }
    #[inline(always)]
    fn lerp_bits(table: &[f32], xs: &[f32], out: &mut [f32]) {
        // SAFETY: as above.
        unsafe { lerp_bits_avx2(table, xs, out) }
    }
}

/// The 4 x 4 transpose (its own inverse): rows of pixels to planes of
/// channels and back, in eight shuffles.
#[inline(always)]
fn transpose([p0, p1, p2, p3]: [F64x4; 4]) -> [F64x4; 4] {
    // SAFETY: see the module comment.
    unsafe {
        let t0 = _mm256_unpacklo_pd(p0.0, p1.0); // r0 r1 b0 b1
        let t1 = _mm256_unpackhi_pd(p0.0, p1.0); // g0 g1 a0 a1
        let t2 = _mm256_unpacklo_pd(p2.0, p3.0); // r2 r3 b2 b3
        let t3 = _mm256_unpackhi_pd(p2.0, p3.0); // g2 g3 a2 a3
        [
            F64x4(_mm256_permute2f128_pd::<0x20>(t0, t2)),
            F64x4(_mm256_permute2f128_pd::<0x20>(t1, t3)),
            F64x4(_mm256_permute2f128_pd::<0x31>(t0, t2)),
            F64x4(_mm256_permute2f128_pd::<0x31>(t1, t3)),
        ]
    }
}

/// [`crate::lanes::lerp_bits`] of 8 values at a time. The index is clamped to
/// `table.len() - 2` as in the scalar lookup, so both gathers read inside the
/// table (the caller holds its length within 2 ..= 2^31, so it fits an i32).
#[target_feature(enable = "avx2")]
unsafe fn lerp_bits_avx2(table: &[f32], xs: &[f32], out: &mut [f32]) {
    let whole = xs.len().min(out.len()) / 8 * 8;
    let magnitude = _mm256_set1_epi32(0x7FFF_FFFF);
    let last = _mm256_set1_epi32((table.len() - 2) as i32);
    let low = _mm256_set1_epi32(0xFFFF);
    let (scale, one) = (_mm256_set1_ps(1.0 / 65536.0), _mm256_set1_epi32(1));
    for (x8, o8) in xs[..whole]
        .chunks_exact(8)
        .zip(out[..whole].chunks_exact_mut(8))
    {
        // SAFETY: `x8` and `o8` hold 8 f32; the gathers read inside the
        // table (see above).
        unsafe {
            let x = _mm256_castps_si256(_mm256_loadu_ps(x8.as_ptr()));
            let bits = _mm256_and_si256(x, magnitude);
            let i = _mm256_min_epu32(_mm256_srli_epi32::<16>(bits), last);
            let frac = _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_and_si256(bits, low)), scale);
            let lo = _mm256_i32gather_ps::<4>(table.as_ptr(), i);
            let hi = _mm256_i32gather_ps::<4>(table.as_ptr(), _mm256_add_epi32(i, one));
            let value = _mm256_add_ps(lo, _mm256_mul_ps(_mm256_sub_ps(hi, lo), frac));
            _mm256_storeu_ps(o8.as_mut_ptr(), value);
        }
    }
    lerp_bits_scalar(table, &xs[whole..], &mut out[whole..]);
}

/// [`StepTable::code`] of 4 values at a time. Indices are in range by
/// construction, as in the scalar lookup: a bucket index is masked to
/// `BUCKETS - 1`.
#[target_feature(enable = "avx2")]
unsafe fn step_codes_avx2(table: &StepTable, xs: &[f64], out: &mut [u8]) {
    let (entries, first, shift) = table.parts();
    let whole = xs.len() / 4 * 4;
    let (zero, one) = (_mm256_setzero_pd(), _mm256_set1_pd(1.0));
    let count = _mm_cvtsi64_si128(i64::from(shift));
    let first = _mm256_set1_epi64x(first as i64);
    let last_bucket = _mm256_set1_epi64x(BUCKETS as i64 - 1);
    let within = _mm256_set1_epi64x((1i64 << shift) - 1);
    let offset = _mm256_set1_epi64x(OFFSET as i64);
    let step = _mm256_set1_epi64x(1);
    // Byte 0 of each 64-bit lane to bytes 0-1 (low half) and 2-3 (high half).
    let pick = _mm256_setr_epi8(
        0, 8, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, //
        -1, -1, 0, 8, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1,
    );
    for (x4, o4) in xs[..whole]
        .chunks_exact(4)
        .zip(out[..whole].chunks_exact_mut(4))
    {
        // SAFETY: `x4` holds 4 f64 and `o4` 4 bytes; the gather reads inside
        // the table (see above).
        unsafe {
            let x = _mm256_loadu_pd(x4.as_ptr());
            let bits = _mm256_castpd_si256(_mm256_min_pd(_mm256_max_pd(x, zero), one));
            let bucket = _mm256_sub_epi64(_mm256_srl_epi64(bits, count), first);
            // AVX2 has no 64-bit max: keep the lanes above zero.
            let positive = _mm256_cmpgt_epi64(bucket, _mm256_setzero_si256());
            let bucket = _mm256_and_si256(_mm256_and_si256(bucket, positive), last_bucket);
            let entry = _mm256_i64gather_epi64::<8>(entries.as_ptr().cast(), bucket);
            // Offsets are below 2^56, so the signed comparison is the
            // unsigned one; -1 where the value is short of the step.
            let short = _mm256_cmpgt_epi64(
                _mm256_and_si256(entry, offset),
                _mm256_and_si256(bits, within),
            );
            let code = _mm256_srli_epi64::<{ CODE_SHIFT as i32 }>(entry);
            let code = _mm256_add_epi64(_mm256_add_epi64(code, step), short);
            let bytes = _mm256_shuffle_epi8(code, pick);
            let bytes = _mm_or_si128(
                _mm256_castsi256_si128(bytes),
                _mm256_extracti128_si256::<1>(bytes),
            );
            let word = _mm_cvtsi128_si32(bytes) as u32;
            o4.copy_from_slice(&word.to_le_bytes()[..4]);
        }
    }
    table.codes_scalar(&xs[whole..], &mut out[whole..]);
}
