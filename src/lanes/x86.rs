//! The x86-64 intrinsic vectors (AVX2: 4 f64 lanes, AVX-512F: 8) and the
//! capability tokens that prove their instructions exist.
//!
//! Soundness rests on one invariant, held by types: a vector value exists only
//! inside a kernel run by [`Avx2::run`] or [`Avx512::run`], and those need a
//! token ([`Avx2`], [`Avx512`]) that only run-time feature detection can make
//! (their field is private). So every `unsafe` intrinsic call below runs on a
//! CPU that has it. The vector types are private to `crate::lanes`.

use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use super::{LaneKernel, Simd, VectorMask, MAX_LANES};

/// 4 f64 lanes in an AVX register.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F64x4(__m256d);

/// AVX2 lane conditions: all-ones or all-zero lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M64x4(__m256d);

/// 8 f64 lanes in an AVX-512 register.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct F64x8(__m512d);

/// AVX-512 lane conditions: one bit per lane.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M64x8(__mmask8);

macro_rules! binary {
    ($ty:ident, $trait:ident, $method:ident, $intrinsic:ident) => {
        impl $trait for $ty {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                // SAFETY: see the module comment.
                $ty(unsafe { $intrinsic(self.0, other.0) })
            }
        }
    };
}

binary!(F64x4, Add, add, _mm256_add_pd);
binary!(F64x4, Sub, sub, _mm256_sub_pd);
binary!(F64x4, Mul, mul, _mm256_mul_pd);
binary!(F64x4, Div, div, _mm256_div_pd);
binary!(M64x4, BitAnd, bitand, _mm256_and_pd);
binary!(M64x4, BitOr, bitor, _mm256_or_pd);
binary!(F64x8, Add, add, _mm512_add_pd);
binary!(F64x8, Sub, sub, _mm512_sub_pd);
binary!(F64x8, Mul, mul, _mm512_mul_pd);
binary!(F64x8, Div, div, _mm512_div_pd);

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

/// Proof that this CPU has AVX2 (made only by [`Avx2::detect`]).
#[derive(Clone, Copy, Debug)]
pub struct Avx2(());

impl Avx2 {
    /// The token, if the CPU has AVX2.
    pub fn detect() -> Option<Avx2> {
        std::arch::is_x86_feature_detected!("avx2").then_some(Avx2(()))
    }

    /// Runs `kernel` on 4 f64 lanes of AVX2.
    #[inline]
    pub fn run<K: LaneKernel>(self, kernel: K) -> K::Output {
        // SAFETY: the token exists, so the CPU has AVX2.
        unsafe { run_avx2(kernel) }
    }
}

/// Proof that this CPU has AVX-512F (made only by [`Avx512::detect`]).
#[derive(Clone, Copy, Debug)]
pub struct Avx512(());

impl Avx512 {
    /// The token, if the CPU has AVX-512F.
    pub fn detect() -> Option<Avx512> {
        std::arch::is_x86_feature_detected!("avx512f").then_some(Avx512(()))
    }

    /// Runs `kernel` on 8 f64 lanes of AVX-512F.
    #[inline]
    pub fn run<K: LaneKernel>(self, kernel: K) -> K::Output {
        // SAFETY: the token exists, so the CPU has AVX-512F.
        unsafe { run_avx512(kernel) }
    }
}

#[target_feature(enable = "avx512f")]
unsafe fn run_avx512<K: LaneKernel>(kernel: K) -> K::Output {
    kernel.run::<F64x8>()
}

#[target_feature(enable = "avx2")]
unsafe fn run_avx2<K: LaneKernel>(kernel: K) -> K::Output {
    kernel.run::<F64x4>()
}
