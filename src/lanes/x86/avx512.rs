//! AVX-512F: 8 f64 lanes ([`F64x8`]), 16 f32 lanes ([`F32x16`], the widest
//! f32 kernels') and their one-bit-per-lane conditions, and AVX-512F's
//! kernels for the quantiser's step tables and the 1-D lookup tables.

use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use super::avx::{F32x8, M32x8};
use crate::lanes::lerp::lerp_bits_scalar;
use crate::lanes::step::{BUCKETS, CODE_SHIFT, OFFSET};
use crate::lanes::{
    Simd, Single, StepTable, Vector, VectorMask, MANTISSA, MANTISSA32, MAX_LANES, ONE, ONE32,
    TWO_52,
};

/// 8 f64 lanes in an AVX-512 register.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F64x8(__m512d);

/// AVX-512 lane conditions: one bit per lane.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M64x8(__mmask8);

binary!(F64x8, Add, add, _mm512_add_pd);
binary!(F64x8, Sub, sub, _mm512_sub_pd);
binary!(F64x8, Mul, mul, _mm512_mul_pd);
binary!(F64x8, Div, div, _mm512_div_pd);

impl Neg for F64x8 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        // SAFETY: see the module comment.
        F64x8(unsafe {
            _mm512_castsi512_pd(_mm512_xor_si512(
                _mm512_castpd_si512(self.0),
                _mm512_set1_epi64(i64::MIN),
            ))
        })
    }
}

impl BitAnd for M64x8 {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        M64x8(self.0 & other.0)
    }
}

impl BitOr for M64x8 {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, other: Self) -> Self {
        M64x8(self.0 | other.0)
    }
}

impl Not for M64x8 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        M64x8(!self.0)
    }
}

impl VectorMask for M64x8 {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        M64x8(if b { 0xFF } else { 0 })
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        (self.0 >> i) & 1 != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0 != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0 == 0xFF
    }
}

impl F64x8 {
    #[inline(always)]
    fn compare<const PREDICATE: i32>(self, other: Self) -> M64x8 {
        // SAFETY: see the module comment.
        M64x8(unsafe { _mm512_cmp_pd_mask::<PREDICATE>(self.0, other.0) })
    }
}

impl Simd for F64x8 {
    type Scalar = f64;
    type Mask = M64x8;
    const N: usize = 8;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        // SAFETY: see the module comment.
        F64x8(unsafe { _mm512_set1_pd(x) })
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        let lanes: [f64; 8] = std::array::from_fn(f);
        // SAFETY: see the module comment; the load reads the eight f64 of `lanes`.
        F64x8(unsafe { _mm512_loadu_pd(lanes.as_ptr()) })
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        let mut lanes = [0.0; 8];
        // SAFETY: see the module comment; the store writes the eight f64 of `lanes`.
        unsafe { _mm512_storeu_pd(lanes.as_mut_ptr(), self.0) };
        lanes[i]
    }
    #[inline(always)]
    fn to_array(self) -> [f64; MAX_LANES] {
        let mut lanes = [0.0; MAX_LANES];
        // SAFETY: see the module comment; the store writes all eight f64.
        unsafe { _mm512_storeu_pd(lanes.as_mut_ptr(), self.0) };
        lanes
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: see the module comment.
        F64x8(unsafe { _mm512_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        // SAFETY: see the module comment.
        F64x8(unsafe {
            let bit = _mm512_set1_epi64(i64::MIN);
            _mm512_castsi512_pd(_mm512_or_si512(
                _mm512_andnot_si512(bit, _mm512_castpd_si512(self.0)),
                _mm512_and_si512(bit, _mm512_castpd_si512(sign.0)),
            ))
        })
    }
    #[inline(always)]
    fn lt(self, other: Self) -> M64x8 {
        self.compare::<_CMP_LT_OQ>(other)
    }
    #[inline(always)]
    fn le(self, other: Self) -> M64x8 {
        self.compare::<_CMP_LE_OQ>(other)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> M64x8 {
        self.compare::<_CMP_GT_OQ>(other)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> M64x8 {
        self.compare::<_CMP_GE_OQ>(other)
    }
    #[inline(always)]
    fn equals(self, other: Self) -> M64x8 {
        self.compare::<_CMP_EQ_OQ>(other)
    }
    #[inline(always)]
    fn select(mask: M64x8, yes: Self, no: Self) -> Self {
        // SAFETY: see the module comment.
        F64x8(unsafe { _mm512_mask_blend_pd(mask.0, no.0, yes.0) })
    }
}

impl Vector for F64x8 {
    type Narrow = F32x8;
    type Single = F32x16;
    #[inline(always)]
    fn narrow(self) -> F32x8 {
        // Rounds to nearest, ties to even (the default MXCSR), as `as f32`.
        // SAFETY: see the module comment.
        F32x8(unsafe { _mm512_cvtpd_ps(self.0) })
    }
    #[inline(always)]
    fn widen(narrow: F32x8) -> Self {
        // SAFETY: see the module comment.
        F64x8(unsafe { _mm512_cvtps_pd(narrow.0) })
    }
    #[inline(always)]
    fn narrow_mask(mask: M64x8) -> M32x8 {
        // SAFETY: see the module comment.
        M32x8(unsafe {
            let bits = _mm256_set1_epi32(i32::from(mask.0));
            let lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(bits, lane), lane))
        })
    }
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        // SAFETY: see the module comment; as F64x4's, 8 lanes wide.
        unsafe {
            let bits = _mm512_castpd_si512(self.0);
            let m = _mm512_or_si512(
                _mm512_and_si512(bits, _mm512_set1_epi64(MANTISSA as i64)),
                _mm512_set1_epi64(ONE as i64),
            );
            let biased = _mm512_or_si512(
                _mm512_srli_epi64::<52>(bits),
                _mm512_castpd_si512(_mm512_set1_pd(TWO_52)),
            );
            let e = _mm512_sub_pd(_mm512_castsi512_pd(biased), _mm512_set1_pd(TWO_52 + 1023.0));
            (F64x8(_mm512_castsi512_pd(m)), F64x8(e))
        }
    }
    #[inline(always)]
    fn exp2_int(self) -> Self {
        // SAFETY: see the module comment.
        unsafe {
            let biased = _mm512_add_pd(self.0, _mm512_set1_pd(TWO_52 + 1023.0));
            F64x8(_mm512_castsi512_pd(_mm512_slli_epi64::<52>(
                _mm512_castpd_si512(biased),
            )))
        }
    }
    #[inline(always)]
    fn step_codes(table: &StepTable, xs: &[f64], out: &mut [u8]) {
        // SAFETY: see the module comment: these lanes exist only inside a
        // kernel that `Avx512::run` runs, so the CPU has AVX-512F.
        unsafe { step_codes_avx512(table, xs, out) }
    }
    #[inline(always)]
    fn lerp_bits(table: &[f32], xs: &[f32], out: &mut [f32]) {
        // SAFETY: as above.
        unsafe { lerp_bits_avx512(table, xs, out) }
    }
}

/// [`crate::lanes::lerp_bits`] of 16 values at a time. The index is clamped to
/// `table.len() - 2` as in the scalar lookup, so both gathers read inside the
/// table (the caller holds its length within 2 ..= 2^31, so it fits an i32).
#[target_feature(enable = "avx512f")]
unsafe fn lerp_bits_avx512(table: &[f32], xs: &[f32], out: &mut [f32]) {
    let whole = xs.len().min(out.len()) / 16 * 16;
    let magnitude = _mm512_set1_epi32(0x7FFF_FFFF);
    let last = _mm512_set1_epi32((table.len() - 2) as i32);
    let low = _mm512_set1_epi32(0xFFFF);
    let (scale, one) = (_mm512_set1_ps(1.0 / 65536.0), _mm512_set1_epi32(1));
    for (x16, o16) in xs[..whole]
        .chunks_exact(16)
        .zip(out[..whole].chunks_exact_mut(16))
    {
        // SAFETY: `x16` and `o16` hold 16 f32; the gathers read inside the
        // table (see above).
        unsafe {
            let x = _mm512_castps_si512(_mm512_loadu_ps(x16.as_ptr()));
            let bits = _mm512_and_si512(x, magnitude);
            let i = _mm512_min_epu32(_mm512_srli_epi32::<16>(bits), last);
            let frac = _mm512_mul_ps(_mm512_cvtepi32_ps(_mm512_and_si512(bits, low)), scale);
            let lo = _mm512_i32gather_ps::<4>(i, table.as_ptr().cast());
            let hi = _mm512_i32gather_ps::<4>(_mm512_add_epi32(i, one), table.as_ptr().cast());
            let value = _mm512_add_ps(lo, _mm512_mul_ps(_mm512_sub_ps(hi, lo), frac));
            _mm512_storeu_ps(o16.as_mut_ptr(), value);
        }
    }
    lerp_bits_scalar(table, &xs[whole..], &mut out[whole..]);
}

/// [`StepTable::code`] of 8 values at a time. Indices are in range by
/// construction, as in the scalar lookup: a bucket index is masked to
/// `BUCKETS - 1`.
#[target_feature(enable = "avx512f")]
unsafe fn step_codes_avx512(table: &StepTable, xs: &[f64], out: &mut [u8]) {
    let (entries, first, shift) = table.parts();
    let whole = xs.len() / 8 * 8;
    let (zero, one) = (_mm512_setzero_pd(), _mm512_set1_pd(1.0));
    let count = _mm_cvtsi64_si128(i64::from(shift));
    let first = _mm512_set1_epi64(first as i64);
    let last_bucket = _mm512_set1_epi64(BUCKETS as i64 - 1);
    let within = _mm512_set1_epi64((1i64 << shift) - 1);
    let offset = _mm512_set1_epi64(OFFSET as i64);
    let step = _mm512_set1_epi64(1);
    for (x8, o8) in xs[..whole]
        .chunks_exact(8)
        .zip(out[..whole].chunks_exact_mut(8))
    {
        // SAFETY: `x8` holds 8 f64 and `o8` 8 bytes; the gather reads inside
        // the table (see above).
        unsafe {
            let x = _mm512_loadu_pd(x8.as_ptr());
            // maxpd returns its second operand for NaN and for -0.0 against
            // 0.0: `if x > 0 { x } else { 0 }`, as the scalar clamp.
            let bits = _mm512_castpd_si512(_mm512_min_pd(_mm512_max_pd(x, zero), one));
            // Both operands are below 2^63: a signed max with 0 is the
            // scalar saturating subtraction.
            let bucket = _mm512_sub_epi64(_mm512_srl_epi64(bits, count), first);
            let bucket = _mm512_and_si512(
                _mm512_max_epi64(bucket, _mm512_setzero_si512()),
                last_bucket,
            );
            let entry = _mm512_i64gather_epi64::<8>(bucket, entries.as_ptr().cast());
            let past = _mm512_cmpge_epu64_mask(
                _mm512_and_si512(bits, within),
                _mm512_and_si512(entry, offset),
            );
            let code = _mm512_srli_epi64::<{ CODE_SHIFT }>(entry);
            let code = _mm512_mask_add_epi64(code, past, code, step);
            _mm_storel_epi64(o8.as_mut_ptr().cast(), _mm512_cvtepi64_epi8(code));
        }
    }
    table.codes_scalar(&xs[whole..], &mut out[whole..]);
}

/// 16 f32 lanes in an AVX-512 register (the widest f32 kernels: the ACES
/// 2.0 fast lanes).
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F32x16(__m512);

/// [`F32x16`] lane conditions: one bit per lane.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M32x16(__mmask16);

binary!(F32x16, Add, add, _mm512_add_ps);
binary!(F32x16, Sub, sub, _mm512_sub_ps);
binary!(F32x16, Mul, mul, _mm512_mul_ps);
binary!(F32x16, Div, div, _mm512_div_ps);

impl Neg for F32x16 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        // Flip the sign bit, as `-x` does (also for zeros and NaN).
        // SAFETY: see the module comment.
        F32x16(unsafe {
            _mm512_castsi512_ps(_mm512_xor_si512(
                _mm512_castps_si512(self.0),
                _mm512_set1_epi32(i32::MIN),
            ))
        })
    }
}

impl BitAnd for M32x16 {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        M32x16(self.0 & other.0)
    }
}

impl BitOr for M32x16 {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, other: Self) -> Self {
        M32x16(self.0 | other.0)
    }
}

impl Not for M32x16 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        M32x16(!self.0)
    }
}

impl VectorMask for M32x16 {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        M32x16(if b { 0xFFFF } else { 0 })
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        (self.0 >> i) & 1 != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0 != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0 == 0xFFFF
    }
}

impl F32x16 {
    #[inline(always)]
    fn compare<const PREDICATE: i32>(self, other: Self) -> M32x16 {
        // SAFETY: see the module comment.
        M32x16(unsafe { _mm512_cmp_ps_mask::<PREDICATE>(self.0, other.0) })
    }
}

impl Simd for F32x16 {
    type Scalar = f32;
    type Mask = M32x16;
    const N: usize = 16;

    #[inline(always)]
    fn splat(x: f32) -> Self {
        // SAFETY: see the module comment.
        F32x16(unsafe { _mm512_set1_ps(x) })
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f32) -> Self {
        let lanes: [f32; 16] = std::array::from_fn(f);
        // SAFETY: see the module comment; the load reads the 16 f32 of `lanes`.
        F32x16(unsafe { _mm512_loadu_ps(lanes.as_ptr()) })
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f32 {
        self.to_array()[i]
    }
    #[inline(always)]
    fn to_array(self) -> [f32; MAX_LANES] {
        let mut lanes = [0.0; MAX_LANES];
        // SAFETY: see the module comment; the store writes 16 (= MAX_LANES) f32.
        unsafe { _mm512_storeu_ps(lanes.as_mut_ptr(), self.0) };
        lanes
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: see the module comment.
        F32x16(unsafe { _mm512_sqrt_ps(self.0) })
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        // SAFETY: see the module comment.
        F32x16(unsafe {
            let bit = _mm512_set1_epi32(i32::MIN);
            _mm512_castsi512_ps(_mm512_or_si512(
                _mm512_andnot_si512(bit, _mm512_castps_si512(self.0)),
                _mm512_and_si512(bit, _mm512_castps_si512(sign.0)),
            ))
        })
    }
    #[inline(always)]
    fn lt(self, other: Self) -> M32x16 {
        self.compare::<_CMP_LT_OQ>(other)
    }
    #[inline(always)]
    fn le(self, other: Self) -> M32x16 {
        self.compare::<_CMP_LE_OQ>(other)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> M32x16 {
        self.compare::<_CMP_GT_OQ>(other)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> M32x16 {
        self.compare::<_CMP_GE_OQ>(other)
    }
    #[inline(always)]
    fn equals(self, other: Self) -> M32x16 {
        self.compare::<_CMP_EQ_OQ>(other)
    }
    #[inline(always)]
    fn select(mask: M32x16, yes: Self, no: Self) -> Self {
        // SAFETY: see the module comment.
        F32x16(unsafe { _mm512_mask_blend_ps(mask.0, no.0, yes.0) })
    }
}

impl Single for F32x16 {
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        // SAFETY: see the module comment; as F32x8's, 16 lanes wide.
        unsafe {
            let bits = _mm512_castps_si512(self.0);
            let m = _mm512_or_si512(
                _mm512_and_si512(bits, _mm512_set1_epi32(MANTISSA32 as i32)),
                _mm512_set1_epi32(ONE32 as i32),
            );
            let e = _mm512_sub_epi32(
                _mm512_and_si512(_mm512_srli_epi32::<23>(bits), _mm512_set1_epi32(0xFF)),
                _mm512_set1_epi32(127),
            );
            (
                F32x16(_mm512_castsi512_ps(m)),
                F32x16(_mm512_cvtepi32_ps(e)),
            )
        }
    }
    #[inline(always)]
    fn exp2_int(self) -> Self {
        // SAFETY: see the module comment. The conversion of an
        // integer-valued lane is exact in any rounding mode.
        unsafe {
            let n = _mm512_add_epi32(_mm512_cvtps_epi32(self.0), _mm512_set1_epi32(127));
            F32x16(_mm512_castsi512_ps(_mm512_slli_epi32::<23>(n)))
        }
    }
    #[inline(always)]
    fn gather(table: &[f32], index: Self) -> Self {
        // An empty table has nothing to read; past i32, every index is inside.
        let Some(last) = table.len().checked_sub(1) else {
            return Self::splat(f32::NAN);
        };
        let last = i32::try_from(last).unwrap_or(i32::MAX);
        // SAFETY: see the module comment; the index is clamped to
        // 0 ..= last (truncation gives i32::MIN for NaN and out-of-range
        // lanes), so every load is inside `table`.
        F32x16(unsafe {
            let i = _mm512_cvttps_epi32(index.0);
            let i = _mm512_min_epi32(
                _mm512_max_epi32(i, _mm512_setzero_si512()),
                _mm512_set1_epi32(last),
            );
            _mm512_i32gather_ps::<4>(i, table.as_ptr().cast())
        })
    }
}
