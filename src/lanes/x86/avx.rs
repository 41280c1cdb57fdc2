//! The f32 vectors the f64 instruction sets narrow to: SSE's 4 lanes
//! ([`F32x4`], AVX2's f32 shading) and AVX's 8 ([`F32x8`], AVX-512's f32
//! shading and both sets' widest f32 kernels), with their lane conditions.

use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use crate::lanes::{Simd, Single, VectorMask, MANTISSA32, MAX_LANES, ONE32};

/// 4 f32 lanes in an SSE register (the AVX2 kernel's f32 shading).
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F32x4(pub(super) __m128);

/// [`F32x4`] lane conditions: all-ones or all-zero lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M32x4(pub(super) __m128);

/// 8 f32 lanes in an AVX register (the AVX-512 kernel's f32 shading).
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F32x8(pub(super) __m256);

/// [`F32x8`] lane conditions: all-ones or all-zero lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M32x8(pub(super) __m256);

binary!(F32x4, Add, add, _mm_add_ps);
binary!(F32x4, Sub, sub, _mm_sub_ps);
binary!(F32x4, Mul, mul, _mm_mul_ps);
binary!(F32x4, Div, div, _mm_div_ps);
binary!(M32x4, BitAnd, bitand, _mm_and_ps);
binary!(M32x4, BitOr, bitor, _mm_or_ps);
binary!(F32x8, Add, add, _mm256_add_ps);
binary!(F32x8, Sub, sub, _mm256_sub_ps);
binary!(F32x8, Mul, mul, _mm256_mul_ps);
binary!(F32x8, Div, div, _mm256_div_ps);
binary!(M32x8, BitAnd, bitand, _mm256_and_ps);
binary!(M32x8, BitOr, bitor, _mm256_or_ps);

/// The f32 vector and mask types over one register width: `$set1` etc. name
/// that width's intrinsics.
macro_rules! f32_vector {
    ($ty:ident, $mask:ident, $n:literal, $reg:ty, $set1:ident, $xor:ident, $and:ident,
     $andnot:ident, $or:ident, $loadu:ident, $storeu:ident, $sqrt:ident, $cmp:ident,
     $blendv:ident, $movemask:ident, $all_ones:expr) => {
        impl Neg for $ty {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                // Flip the sign bit, as `-x` does (also for zeros and NaN).
                // SAFETY: see the module comment.
                $ty(unsafe { $xor(self.0, $set1(-0.0)) })
            }
        }

        impl Not for $mask {
            type Output = Self;
            #[inline(always)]
            fn not(self) -> Self {
                // SAFETY: see the module comment.
                $mask(unsafe { $xor(self.0, $all_ones) })
            }
        }

        impl VectorMask for $mask {
            #[inline(always)]
            fn splat(b: bool) -> Self {
                // SAFETY: see the module comment.
                $mask(unsafe {
                    if b {
                        $all_ones
                    } else {
                        $set1(0.0)
                    }
                })
            }
            #[inline(always)]
            fn lane(self, i: usize) -> bool {
                // SAFETY: see the module comment.
                (unsafe { $movemask(self.0) } >> i) & 1 != 0
            }
            #[inline(always)]
            fn any(self) -> bool {
                // SAFETY: see the module comment.
                unsafe { $movemask(self.0) != 0 }
            }
            #[inline(always)]
            fn all(self) -> bool {
                // SAFETY: see the module comment.
                unsafe { $movemask(self.0) == (1 << $n) - 1 }
            }
        }

        impl $ty {
            #[inline(always)]
            fn compare<const PREDICATE: i32>(self, other: Self) -> $mask {
                // SAFETY: see the module comment.
                $mask(unsafe { $cmp::<PREDICATE>(self.0, other.0) })
            }
        }

        impl Simd for $ty {
            type Scalar = f32;
            type Mask = $mask;
            const N: usize = $n;

            #[inline(always)]
            fn splat(x: f32) -> Self {
                // SAFETY: see the module comment.
                $ty(unsafe { $set1(x) })
            }
            #[inline(always)]
            fn from_fn(f: impl FnMut(usize) -> f32) -> Self {
                let lanes: [f32; $n] = std::array::from_fn(f);
                // SAFETY: see the module comment; the load reads the f32 of `lanes`.
                $ty(unsafe { $loadu(lanes.as_ptr()) })
            }
            #[inline(always)]
            fn lane(self, i: usize) -> f32 {
                self.to_array()[i]
            }
            #[inline(always)]
            fn to_array(self) -> [f32; MAX_LANES] {
                let mut lanes = [0.0; MAX_LANES];
                // SAFETY: see the module comment; the store writes the first
                // `$n` (at most MAX_LANES) f32.
                unsafe { $storeu(lanes.as_mut_ptr(), self.0) };
                lanes
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                // SAFETY: see the module comment.
                $ty(unsafe { $sqrt(self.0) })
            }
            #[inline(always)]
            fn copysign(self, sign: Self) -> Self {
                // SAFETY: see the module comment.
                $ty(unsafe {
                    let bit = $set1(-0.0);
                    $or($andnot(bit, self.0), $and(bit, sign.0))
                })
            }
            #[inline(always)]
            fn lt(self, other: Self) -> $mask {
                self.compare::<_CMP_LT_OQ>(other)
            }
            #[inline(always)]
            fn le(self, other: Self) -> $mask {
                self.compare::<_CMP_LE_OQ>(other)
            }
            #[inline(always)]
            fn gt(self, other: Self) -> $mask {
                self.compare::<_CMP_GT_OQ>(other)
            }
            #[inline(always)]
            fn ge(self, other: Self) -> $mask {
                self.compare::<_CMP_GE_OQ>(other)
            }
            #[inline(always)]
            fn equals(self, other: Self) -> $mask {
                self.compare::<_CMP_EQ_OQ>(other)
            }
            #[inline(always)]
            fn select(mask: $mask, yes: Self, no: Self) -> Self {
                // SAFETY: see the module comment.
                $ty(unsafe { $blendv(no.0, yes.0, mask.0) })
            }
        }
    };
}

f32_vector!(
    F32x4,
    M32x4,
    4,
    __m128,
    _mm_set1_ps,
    _mm_xor_ps,
    _mm_and_ps,
    _mm_andnot_ps,
    _mm_or_ps,
    _mm_loadu_ps,
    _mm_storeu_ps,
    _mm_sqrt_ps,
    _mm_cmp_ps,
    _mm_blendv_ps,
    _mm_movemask_ps,
    _mm_castsi128_ps(_mm_set1_epi32(-1))
);
f32_vector!(
    F32x8,
    M32x8,
    8,
    __m256,
    _mm256_set1_ps,
    _mm256_xor_ps,
    _mm256_and_ps,
    _mm256_andnot_ps,
    _mm256_or_ps,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    _mm256_sqrt_ps,
    _mm256_cmp_ps,
    _mm256_blendv_ps,
    _mm256_movemask_ps,
    _mm256_castsi256_ps(_mm256_set1_epi32(-1))
);

macro_rules! single {
    ($ty:ident, $int:ident, $cast_in:ident, $cast_out:ident, $set1:ident, $and:ident, $or:ident,
     $srli:ident, $slli:ident, $add:ident, $sub:ident, $to_f32:ident, $to_i32:ident,
     $truncate:ident, $max:ident, $min:ident, $gather:ident) => {
        impl Single for $ty {
            #[inline(always)]
            fn split_exponent(self) -> (Self, Self) {
                // SAFETY: see the module comment.
                unsafe {
                    let bits = $cast_in(self.0);
                    let m = $or($and(bits, $set1(MANTISSA32 as i32)), $set1(ONE32 as i32));
                    let e = $sub($and($srli::<23>(bits), $set1(0xFF)), $set1(127));
                    ($ty($cast_out(m)), $ty($to_f32(e)))
                }
            }
            #[inline(always)]
            fn exp2_int(self) -> Self {
                // SAFETY: see the module comment. The conversion of an
                // integer-valued lane is exact in any rounding mode.
                unsafe {
                    let n = $add($to_i32(self.0), $set1(127));
                    $ty($cast_out($slli::<23>(n)))
                }
            }
            #[inline(always)]
            fn gather(table: &[f32], index: Self) -> Self {
                // An empty table has nothing to read; past i32, every index is inside.
                let Some(last) = table.len().checked_sub(1) else {
                    return Self::splat(f32::NAN);
                };
                let last = i32::try_from(last).unwrap_or(i32::MAX);
                // SAFETY: see the module comment (these lanes exist only inside
                // AVX2 or AVX-512 kernels, so the CPU has AVX2's gathers); the
                // index is clamped to 0 ..= last (truncation gives i32::MIN
                // for NaN and out-of-range lanes), so every load is inside
                // `table`.
                $ty(unsafe {
                    let i = $min($max($truncate(index.0), $set1(0)), $set1(last));
                    $gather::<4>(table.as_ptr(), i)
                })
            }
        }
    };
}

single!(
    F32x4,
    __m128i,
    _mm_castps_si128,
    _mm_castsi128_ps,
    _mm_set1_epi32,
    _mm_and_si128,
    _mm_or_si128,
    _mm_srli_epi32,
    _mm_slli_epi32,
    _mm_add_epi32,
    _mm_sub_epi32,
    _mm_cvtepi32_ps,
    _mm_cvtps_epi32,
    _mm_cvttps_epi32,
    _mm_max_epi32,
    _mm_min_epi32,
    _mm_i32gather_ps
);
single!(
    F32x8,
    __m256i,
    _mm256_castps_si256,
    _mm256_castsi256_ps,
    _mm256_set1_epi32,
    _mm256_and_si256,
    _mm256_or_si256,
    _mm256_srli_epi32,
    _mm256_slli_epi32,
    _mm256_add_epi32,
    _mm256_sub_epi32,
    _mm256_cvtepi32_ps,
    _mm256_cvtps_epi32,
    _mm256_cvttps_epi32,
    _mm256_max_epi32,
    _mm256_min_epi32,
    _mm256_i32gather_ps
);
