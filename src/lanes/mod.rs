//! Several f64 values side by side, for tracing several rays at once.
//!
//! Kernels are written once against the [`Vector`] trait and compiled for each
//! instruction set by [`dispatch`], which picks one at run time: 8 lanes of
//! AVX-512F, 4 of AVX2, or a portable array of 4 ([`Lanes`]) elsewhere. Each
//! lane performs exactly the IEEE operation the scalar code performs (no fused
//! multiply-add, no reassociation, no approximate reciprocal or square root),
//! so lane `i` of a result is bit for bit the scalar result for input `i`: the
//! scalar path stays the definition, the lanes are only faster.
//!
//! The vector types are explicit intrinsics rather than arrays left to the
//! auto-vectoriser: measured, LLVM packed the arrays' divisions and square
//! roots only two wide, half the AVX2 width and a quarter of AVX-512's.
//!
//! Conditions are masks combined with `&`, `|` and `!`, never with branches:
//! code that may skip work tests a whole mask ([`VectorMask::any`]).
//!
//! Kernels keep vector arithmetic out of closures (`array::map`, `from_fn`):
//! a closure is a function of its own without the kernel's target features, so
//! the intrinsics inside it could not be inlined and each became a call
//! (measured: half the time of an adaptive render went to such calls). The
//! 3-vector helpers below are for that; closures handle scalars only.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// The most lanes any [`Simd`] type has (AVX-512's 16 f32 lanes).
pub const MAX_LANES: usize = 16;

/// The float types lanes hold: f64 (geometry and the default shading) and f32
/// (the shading variant of the speed-accuracy chart).
pub trait Scalar: num_traits::Float + Send + Sync + std::fmt::Debug + 'static {}

impl Scalar for f32 {}
impl Scalar for f64 {}

/// `N` lanes of a [`Scalar`] and the operations the kernels need, each lane
/// rounding as the scalar operation does. Code written against it for any
/// scalar (the lighting model) runs on `Lanes<T, 1>` as its scalar case.
pub trait Simd:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The float type of a lane.
    type Scalar: Scalar;
    /// Lane conditions.
    type Mask: VectorMask;
    /// Number of lanes, at most [`MAX_LANES`].
    const N: usize;

    /// Every lane `x`.
    fn splat(x: Self::Scalar) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> Self::Scalar) -> Self;
    /// Lane `i` (`i < N`).
    fn lane(self, i: usize) -> Self::Scalar;
    /// The lanes in order, then zeros up to [`MAX_LANES`].
    fn to_array(self) -> [Self::Scalar; MAX_LANES];
    /// Correctly rounded square root.
    fn sqrt(self) -> Self;
    /// `|self|` with the sign bit of `sign` (as `f64::copysign`).
    fn copysign(self, sign: Self) -> Self;
    /// `self < other` (false where either is NaN); likewise below.
    fn lt(self, other: Self) -> Self::Mask;
    /// `self <= other`.
    fn le(self, other: Self) -> Self::Mask;
    /// `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self >= other`.
    fn ge(self, other: Self) -> Self::Mask;
    /// `self == other`.
    fn equals(self, other: Self) -> Self::Mask;
    /// `yes` where `mask` holds, `no` elsewhere.
    fn select(mask: Self::Mask, yes: Self, no: Self) -> Self;

    /// `self` where `self < other`, else `other`: `f64::min` where `other`
    /// is not NaN (a NaN `self` gives `other`, a NaN `other` itself).
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        Self::select(self.lt(other), self, other)
    }

    /// `self` where `self > other`, else `other` (NaN as in [`Simd::min`]).
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        Self::select(self.gt(other), self, other)
    }

    /// `|self|`: the sign bit cleared (NaN stays NaN).
    #[inline(always)]
    fn abs(self) -> Self {
        self.copysign(Self::splat(<Self::Scalar as num_traits::One>::one()))
    }

    /// Neither infinite nor NaN.
    #[inline(always)]
    fn is_finite(self) -> Self::Mask {
        // |x| < inf is false for NaN and for both infinities.
        let one = <Self::Scalar as num_traits::One>::one();
        self.copysign(Self::splat(one))
            .lt(Self::splat(<Self::Scalar as num_traits::Float>::infinity()))
    }

    /// Dot product of two 3-vectors, `(ax bx + ay by) + az bz` as glam rounds it.
    #[inline(always)]
    fn dot(a: [Self; 3], b: [Self; 3]) -> Self {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }

    /// Lane-wise `f`, through scalars (for the rare operation with no vector form).
    #[inline(always)]
    fn map(self, f: impl Fn(Self::Scalar) -> Self::Scalar) -> Self {
        let lanes = self.to_array();
        Self::from_fn(|i| f(lanes[i]))
    }

    /// A 3-vector with every lane `v`.
    #[inline(always)]
    fn splat3(v: [Self::Scalar; 3]) -> [Self; 3] {
        [Self::splat(v[0]), Self::splat(v[1]), Self::splat(v[2])]
    }

    /// `a - b` per component.
    #[inline(always)]
    fn sub3(a: [Self; 3], b: [Self; 3]) -> [Self; 3] {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }

    /// `a * k` per component.
    #[inline(always)]
    fn scale3(a: [Self; 3], k: Self) -> [Self; 3] {
        [a[0] * k, a[1] * k, a[2] * k]
    }

    /// `a + k * d` per component (a point along a ray).
    #[inline(always)]
    fn add_scaled3(a: [Self; 3], k: Self, d: [Self; 3]) -> [Self; 3] {
        [a[0] + k * d[0], a[1] + k * d[1], a[2] + k * d[2]]
    }

    /// `a - k * d` per component.
    #[inline(always)]
    fn sub_scaled3(a: [Self; 3], k: Self, d: [Self; 3]) -> [Self; 3] {
        [a[0] - k * d[0], a[1] - k * d[1], a[2] - k * d[2]]
    }

    /// `k * n - l` per component (a reflected vector).
    #[inline(always)]
    fn scaled_sub3(k: Self, n: [Self; 3], l: [Self; 3]) -> [Self; 3] {
        [k * n[0] - l[0], k * n[1] - l[1], k * n[2] - l[2]]
    }

    /// `-a` per component.
    #[inline(always)]
    fn neg3(a: [Self; 3]) -> [Self; 3] {
        [-a[0], -a[1], -a[2]]
    }

    /// `yes` where `mask` holds, `no` elsewhere, per component.
    #[inline(always)]
    fn select3(mask: Self::Mask, yes: [Self; 3], no: [Self; 3]) -> [Self; 3] {
        [
            Self::select(mask, yes[0], no[0]),
            Self::select(mask, yes[1], no[1]),
            Self::select(mask, yes[2], no[2]),
        ]
    }
}

/// f64 lanes: what the geometry, the camera and the pixel loops run on.
pub trait Vector: Simd<Scalar = f64> {
    /// As many f32 lanes, in the same instruction set: the f32 shading variant.
    type Narrow: Single;
    /// The widest f32 lanes of the same instruction set (8 on AVX2, 16 on
    /// AVX-512, as many as the f64 lanes in the portable fallback): for f32
    /// kernels that never meet an f64.
    type Single: Single;
    /// Each lane rounded to f32 (to nearest, ties to even: `as f32`).
    fn narrow(self) -> Self::Narrow;
    /// Each lane widened to f64 (exact).
    fn widen(narrow: Self::Narrow) -> Self;
    /// The same lane conditions for [`Vector::Narrow`].
    fn narrow_mask(mask: Self::Mask) -> <Self::Narrow as Simd>::Mask;
    /// `(m, e)` with `self = m 2^e`, `m` in [1, 2) and `e` an integer, for
    /// positive normal lanes (read from the bits: exact); other lanes get
    /// values without meaning.
    fn split_exponent(self) -> (Self, Self);
    /// `2^n` for lanes holding an integer `n` in [-1022, 1023] (built from
    /// the bits: exact); other lanes get values without meaning.
    fn exp2_int(self) -> Self;
    /// [`StepTable::code`] of each of `xs` into `out` (as long), on this
    /// instruction set's lanes: [`StepTable::codes_with`]'s kernel.
    #[inline(always)]
    fn step_codes(table: &StepTable, xs: &[f64], out: &mut [u8]) {
        table.codes_scalar(xs, out);
    }
    /// [`lerp_bits`] of each of `xs` into `out` on this instruction set's
    /// widest f32 lanes, for a table of 2 ..= 2^31 entries:
    /// [`lerp_bits_with`]'s kernel.
    #[inline(always)]
    fn lerp_bits(table: &[f32], xs: &[f32], out: &mut [f32]) {
        lerp::lerp_bits_scalar(table, xs, out);
    }
    /// The four channels of up to `N` RGBA pixels as four vectors, pixel
    /// `i` in lane `i` (lanes past `pixels.len()` are 0): a transpose.
    #[inline(always)]
    fn load_pixels(pixels: &[[f64; 4]]) -> [Self; 4] {
        load_pixels_lane_by_lane(pixels)
    }
    /// [`Vector::load_pixels`] undone: lane `i` of each plane into pixel `i`
    /// of `out` (at most `N` pixels).
    #[inline(always)]
    fn store_pixels(planes: [Self; 4], out: &mut [[f64; 4]]) {
        store_pixels_lane_by_lane(planes, out);
    }
}

/// f32 lanes and the bit-level steps of f32 elementary functions
/// ([`math32`]), each exact.
pub trait Single: Simd<Scalar = f32> {
    /// `(m, e)` with `self = m 2^e`, `m` in [1, 2) and `e` an integer, for
    /// positive normal lanes (read from the bits: exact); other lanes get
    /// values without meaning.
    fn split_exponent(self) -> (Self, Self);
    /// `2^n` for lanes holding an integer `n` in [-126, 127] (built from the
    /// bits: exact), +infinity for 128; other lanes get values without
    /// meaning.
    fn exp2_int(self) -> Self;
    /// `table[i]` for each lane holding an integer-valued `i` (truncated
    /// and clamped into the table, so that no lane reads outside it): a
    /// gather, for tables of 1 ..= 2^24 entries (NaN from an empty one).
    fn gather(table: &[f32], index: Self) -> Self;
}

/// A gather's index of a lane, clamped into a table of `len` entries.
#[inline(always)]
fn gather_index(i: f32, len: usize) -> usize {
    // `as` saturates (NaN to 0).
    (i as usize).min(len.saturating_sub(1))
}

/// An f32's mantissa bits.
const MANTISSA32: u32 = 0x007F_FFFF;
/// The bits of 1.0f32 (its exponent field).
const ONE32: u32 = 0x3F80_0000;

impl<const N: usize> Single for Lanes<f32, N> {
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        let m = self
            .0
            .map(|x| f32::from_bits((x.to_bits() & MANTISSA32) | ONE32));
        let e = self.0.map(|x| ((x.to_bits() >> 23) & 0xFF) as f32 - 127.0);
        (Lanes(m), Lanes(e))
    }
    #[inline(always)]
    fn exp2_int(self) -> Self {
        Lanes(self.0.map(|n| f32::from_bits(((n + 127.0) as u32) << 23)))
    }
    #[inline(always)]
    fn gather(table: &[f32], index: Self) -> Self {
        Lanes(index.0.map(|i| {
            table
                .get(gather_index(i, table.len()))
                .copied()
                .unwrap_or(f32::NAN)
        }))
    }
}

/// [`Vector::load_pixels`] one lane at a time: any ISA, any count.
#[inline(always)]
pub(crate) fn load_pixels_lane_by_lane<V: Vector>(pixels: &[[f64; 4]]) -> [V; 4] {
    std::array::from_fn(|c| V::from_fn(|i| pixels.get(i).map_or(0.0, |p| p[c])))
}

/// [`Vector::store_pixels`] one lane at a time: any ISA, any count.
#[inline(always)]
pub(crate) fn store_pixels_lane_by_lane<V: Vector>(planes: [V; 4], out: &mut [[f64; 4]]) {
    let planes = planes.map(|p| p.to_array());
    for (i, o) in out.iter_mut().enumerate() {
        *o = [planes[0][i], planes[1][i], planes[2][i], planes[3][i]];
    }
}

impl<const N: usize> Vector for Lanes<f64, N> {
    type Narrow = Lanes<f32, N>;
    type Single = Lanes<f32, N>;
    #[inline(always)]
    fn narrow(self) -> Lanes<f32, N> {
        Lanes(self.0.map(|x| x as f32))
    }
    #[inline(always)]
    fn widen(narrow: Lanes<f32, N>) -> Self {
        Lanes(narrow.0.map(f64::from))
    }
    #[inline(always)]
    fn narrow_mask(mask: Mask<N>) -> Mask<N> {
        mask
    }
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        let m = self
            .0
            .map(|x| f64::from_bits((x.to_bits() & MANTISSA) | ONE));
        let e = self
            .0
            .map(|x| ((x.to_bits() >> 52) & 0x7FF) as f64 - 1023.0);
        (Lanes(m), Lanes(e))
    }
    #[inline(always)]
    fn exp2_int(self) -> Self {
        Lanes(self.0.map(|n| f64::from_bits(((n + 1023.0) as u64) << 52)))
    }
}

/// An f64's mantissa bits.
const MANTISSA: u64 = 0x000F_FFFF_FFFF_FFFF;
/// The bits of 1.0 (its exponent field).
const ONE: u64 = 0x3FF0_0000_0000_0000;
/// `2^52`: an f64 whose last mantissa bit is 1, so that adding a small
/// integer to it writes that integer into the low mantissa bits.
const TWO_52: f64 = 4_503_599_627_370_496.0;

/// Lane conditions of a [`Simd`].
pub trait VectorMask:
    Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self>
{
    /// Every lane `b`.
    fn splat(b: bool) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> bool;
    /// Whether some lane holds.
    fn any(self) -> bool;
    /// Whether every lane holds.
    fn all(self) -> bool;
}

/// `N` values in an array: the portable [`Vector`], and the reference the
/// intrinsic types are tested against.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct Lanes<T, const N: usize>(pub [T; N]);

/// `N` conditions in an array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(transparent)]
pub struct Mask<const N: usize>(pub [bool; N]);

macro_rules! array_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<T: Scalar, const N: usize> $trait for Lanes<T, N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                Lanes(std::array::from_fn(|i| self.0[i] $op other.0[i]))
            }
        }
    };
}

array_op!(Add, add, +);
array_op!(Sub, sub, -);
array_op!(Mul, mul, *);
array_op!(Div, div, /);

impl<T: Scalar, const N: usize> Neg for Lanes<T, N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Lanes(self.0.map(|x| -x))
    }
}

impl<T: Scalar, const N: usize> Lanes<T, N> {
    #[inline(always)]
    fn compare(self, other: Self, f: impl Fn(T, T) -> bool) -> Mask<N> {
        Mask(std::array::from_fn(|i| f(self.0[i], other.0[i])))
    }
}

impl<T: Scalar, const N: usize> Simd for Lanes<T, N> {
    type Scalar = T;
    type Mask = Mask<N>;
    const N: usize = N;

    #[inline(always)]
    fn splat(x: T) -> Self {
        Lanes([x; N])
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> T) -> Self {
        Lanes(std::array::from_fn(f))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> T {
        self.0[i]
    }
    #[inline(always)]
    fn to_array(self) -> [T; MAX_LANES] {
        std::array::from_fn(|i| if i < N { self.0[i] } else { T::zero() })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Lanes(self.0.map(T::sqrt))
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        Lanes(std::array::from_fn(|i| self.0[i].copysign(sign.0[i])))
    }
    #[inline(always)]
    fn lt(self, other: Self) -> Mask<N> {
        self.compare(other, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, other: Self) -> Mask<N> {
        self.compare(other, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> Mask<N> {
        self.compare(other, |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> Mask<N> {
        self.compare(other, |a, b| a >= b)
    }
    #[inline(always)]
    fn equals(self, other: Self) -> Mask<N> {
        self.compare(other, |a, b| a == b)
    }
    #[inline(always)]
    fn select(mask: Mask<N>, yes: Self, no: Self) -> Self {
        Lanes(std::array::from_fn(|i| {
            if mask.0[i] {
                yes.0[i]
            } else {
                no.0[i]
            }
        }))
    }
}

impl<const N: usize> BitAnd for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        Mask(std::array::from_fn(|i| self.0[i] & other.0[i]))
    }
}

impl<const N: usize> BitOr for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, other: Self) -> Self {
        Mask(std::array::from_fn(|i| self.0[i] | other.0[i]))
    }
}

impl<const N: usize> Not for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Mask(self.0.map(|b| !b))
    }
}

impl<const N: usize> VectorMask for Mask<N> {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        Mask([b; N])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        self.0[i]
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(false, |a, &b| a | b)
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0.iter().fold(true, |a, &b| a & b)
    }
}

#[cfg(target_arch = "x86_64")]
mod x86;

pub mod float;
mod step;
pub use step::{StepTable, StepTableError};
mod lerp;
pub mod math;
pub mod math32;
pub use lerp::{lerp_bits, lerp_bits_with, LerpError};

/// Work that runs on vector lanes, for [`dispatch`] to pick the vector type
/// and instruction set at run time.
pub trait LaneKernel {
    /// What the work returns.
    type Output;
    /// Runs the work `V::N` lanes at a time. Implementations mark this
    /// `#[inline(always)]`, so it is compiled inside the caller's target features.
    fn run<V: Vector>(self) -> Self::Output;
}

/// The widest vector instructions to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512F: 8 f64 lanes per register.
    Avx512,
    /// AVX2: 4 f64 lanes.
    Avx2,
    /// Portable code (SSE2 on x86-64): 4 lanes in an array.
    Baseline,
}

impl Isa {
    /// Every instruction set, widest first.
    pub const ALL: [Isa; 3] = [Isa::Avx512, Isa::Avx2, Isa::Baseline];

    /// The best available on this CPU.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// The instruction set [`dispatch`] really uses when asked for `self` on
    /// this CPU (it falls back to the best one below that the CPU has).
    pub fn effective(self) -> Isa {
        match (self, Isa::detect()) {
            (Isa::Baseline, _) | (_, Isa::Baseline) => Isa::Baseline,
            (Isa::Avx2, _) | (_, Isa::Avx2) => Isa::Avx2,
            (Isa::Avx512, Isa::Avx512) => Isa::Avx512,
        }
    }
}

/// Runs `kernel` with the vector type and target features of `isa`.
///
/// An `isa` the CPU lacks falls back to the next one it has, so no request can
/// reach an illegal instruction; [`Isa::effective`] says which one runs.
#[inline]
pub fn dispatch<K: LaneKernel>(isa: Isa, kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    {
        if isa == Isa::Avx512 {
            if let Some(avx512) = x86::Avx512::detect() {
                return avx512.run(kernel);
            }
        }
        if isa != Isa::Baseline {
            if let Some(avx2) = x86::Avx2::detect() {
                return avx2.run(kernel);
            }
        }
    }
    let _ = isa;
    kernel.run::<Lanes<f64, 4>>()
}

/// Runs `check` once for each instruction set this CPU has (the portable
/// baseline always among them, first) and returns what each run computed,
/// for the test to assert on; says on stderr which ran and which were
/// skipped, so a test "on every instruction set" shows what it covered.
#[cfg(test)]
pub(crate) fn for_each_isa<R>(mut check: impl FnMut(Isa) -> R) -> Vec<(Isa, R)> {
    let mut ran = Vec::new();
    for isa in Isa::ALL {
        if isa.effective() == isa {
            eprintln!("ran on {isa:?}");
            ran.push((isa, check(isa)));
        } else {
            eprintln!("skipped {isa:?}: this CPU lacks it");
        }
    }
    ran
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The name of the vector type a kernel runs with.
    struct VectorName;

    impl LaneKernel for VectorName {
        type Output = &'static str;
        #[inline(always)]
        fn run<V: Vector>(self) -> &'static str {
            std::any::type_name::<V>()
        }
    }

    #[test]
    fn dispatch_runs_the_vector_type_of_the_effective_isa() {
        for isa in Isa::ALL {
            let name = dispatch(isa, VectorName);
            let expected = match isa.effective() {
                Isa::Avx512 => "F64x8",
                Isa::Avx2 => "F64x4",
                Isa::Baseline => "Lanes<f64, 4>",
            };
            eprintln!("asked for {isa:?}: ran {name}");
            assert!(name.ends_with(expected), "{isa:?} ran {name}");
        }
        assert_eq!(Isa::Baseline.effective(), Isa::Baseline);
        assert_eq!(Isa::detect().effective(), Isa::detect());
    }

    /// Pixels through `load_pixels` and `store_pixels` on every ISA, every
    /// count up to the lanes: the same pixels, and the planes hold them.
    struct PixelsRoundTrip<'a>(&'a [[f64; 4]]);

    impl LaneKernel for PixelsRoundTrip<'_> {
        type Output = Vec<[f64; 4]>;
        #[inline(always)]
        fn run<V: Vector>(self) -> Vec<[f64; 4]> {
            let mut out = Vec::new();
            for n in 0..=V::N {
                let pixels = &self.0[..n];
                let planes = V::load_pixels(pixels);
                for (c, plane) in planes.iter().enumerate() {
                    for i in 0..V::N {
                        let expected = pixels.get(i).map_or(0.0, |p| p[c]);
                        assert_eq!(plane.lane(i).to_bits(), expected.to_bits(), "{n} {c} {i}");
                    }
                }
                let mut back = vec![[7.0; 4]; n];
                V::store_pixels(planes, &mut back);
                assert_eq!(back, pixels, "{n}");
                out.extend(back);
            }
            out
        }
    }

    #[test]
    fn pixels_load_and_store_as_planes_on_every_isa() {
        let pixels: Vec<[f64; 4]> = (0..MAX_LANES)
            .map(|i| std::array::from_fn(|c| (10 * i + c) as f64 + 0.5))
            .collect();
        let runs = for_each_isa(|isa| dispatch(isa, PixelsRoundTrip(&pixels)));
        assert!(runs.iter().all(|(_, r)| !r.is_empty()));
    }

    /// Every operation on awkward values, compared lane by lane with f64.
    struct EveryOperation;

    impl LaneKernel for EveryOperation {
        type Output = usize;
        #[inline(always)]
        fn run<V: Vector>(self) -> usize {
            let values = [
                0.0,
                -0.0,
                1.0,
                -2.5,
                0.1,
                1e300,
                -1e-310,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NAN,
                f64::MAX,
                f64::MIN_POSITIVE,
            ];
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
            let mut checked = 0;
            for (k, &a) in values.iter().enumerate() {
                let x = V::from_fn(|i| values[(k + i) % values.len()]);
                let y = V::splat(a);
                for i in 0..V::N {
                    let (p, q) = (x.lane(i), a);
                    assert!(same((x + y).lane(i), p + q));
                    assert!(same((x - y).lane(i), p - q));
                    assert!(same((x * y).lane(i), p * q));
                    assert!(same((x / y).lane(i), p / q));
                    assert!(same((-x).lane(i), -p));
                    assert!(same(x.sqrt().lane(i), p.sqrt()));
                    assert!(same(x.copysign(y).lane(i), p.copysign(q)));
                    assert_eq!(x.lt(y).lane(i), p < q);
                    assert_eq!(x.le(y).lane(i), p <= q);
                    assert_eq!(x.gt(y).lane(i), p > q);
                    assert_eq!(x.ge(y).lane(i), p >= q);
                    assert_eq!(x.equals(y).lane(i), p == q);
                    assert_eq!(x.is_finite().lane(i), p.is_finite());
                    let m = x.lt(y);
                    assert!(same(V::select(m, x, y).lane(i), if p < q { p } else { q }));
                    assert_eq!(
                        (!m).lane(i),
                        p.partial_cmp(&q) != Some(std::cmp::Ordering::Less)
                    );
                    assert!(!(m & x.ge(y)).lane(i));
                    assert_eq!((m | x.ge(y)).lane(i), p < q || p >= q);
                    checked += 1;
                }
            }
            let all = V::splat(1.0).gt(V::splat(0.0));
            assert!(all.all() && all.any() && !(!all).any());
            assert!(V::Mask::splat(true).all() && !V::Mask::splat(false).any());
            checked
        }
    }

    /// Every operation of the f32 lanes on awkward values, compared lane by
    /// lane with f32, and the conversions with `as f32` and `f64::from`.
    struct EveryNarrowOperation;

    impl LaneKernel for EveryNarrowOperation {
        type Output = usize;
        #[inline(always)]
        fn run<V: Vector>(self) -> usize {
            let wide = [
                0.0,
                -0.0,
                1.0,
                -2.5,
                0.1,
                1e300,
                -1e-310,
                f64::INFINITY,
                f64::NAN,
                f64::MAX,
                // Ties of f32 rounding: to even, down and up.
                1.0 + f64::from(f32::EPSILON) / 2.0,
                1.0 + 1.5 * f64::from(f32::EPSILON),
                3.4e38,
            ];
            let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
            let mut checked = 0;
            for (k, &a) in wide.iter().enumerate() {
                let x64 = V::from_fn(|i| wide[(k + i) % wide.len()]);
                let x = x64.narrow();
                let y = <V::Narrow as Simd>::splat(a as f32);
                let mask = V::narrow_mask(x64.lt(V::splat(a)));
                for i in 0..V::N {
                    let (p, q) = (wide[(k + i) % wide.len()] as f32, a as f32);
                    assert!(same(x.lane(i), p));
                    assert_eq!(V::widen(x).lane(i).to_bits(), f64::from(p).to_bits());
                    assert_eq!(mask.lane(i), wide[(k + i) % wide.len()] < a);
                    assert!(same((x + y).lane(i), p + q));
                    assert!(same((x - y).lane(i), p - q));
                    assert!(same((x * y).lane(i), p * q));
                    assert!(same((x / y).lane(i), p / q));
                    assert!(same((-x).lane(i), -p));
                    assert!(same(x.sqrt().lane(i), p.sqrt()));
                    assert!(same(x.copysign(y).lane(i), p.copysign(q)));
                    assert_eq!(x.lt(y).lane(i), p < q);
                    assert_eq!(x.le(y).lane(i), p <= q);
                    assert_eq!(x.gt(y).lane(i), p > q);
                    assert_eq!(x.ge(y).lane(i), p >= q);
                    assert_eq!(x.equals(y).lane(i), p == q);
                    let m = x.lt(y);
                    let chosen = <V::Narrow as Simd>::select(m, x, y).lane(i);
                    assert!(same(chosen, if p < q { p } else { q }));
                    assert_eq!(
                        (!m).lane(i),
                        p.partial_cmp(&q) != Some(std::cmp::Ordering::Less)
                    );
                    assert_eq!((m | x.ge(y)).lane(i), p < q || p >= q);
                    assert!(!(m & x.ge(y)).lane(i));
                    checked += 1;
                }
            }
            let all = <V::Narrow as Simd>::splat(1.0).gt(<V::Narrow as Simd>::splat(0.0));
            assert!(all.all() && all.any() && !(!all).any());
            assert!(V::narrow_mask(V::Mask::splat(true)).all());
            assert!(!V::narrow_mask(V::Mask::splat(false)).any());
            assert_eq!(<V::Narrow as Simd>::N, V::N);
            checked
        }
    }

    #[test]
    fn every_isa_rounds_each_f32_lane_as_f32_does() {
        for (isa, checked) in for_each_isa(|isa| dispatch(isa, EveryNarrowOperation)) {
            assert!(checked >= 52, "{isa:?}: {checked} operations checked");
        }
    }

    #[test]
    fn every_isa_rounds_each_lane_as_f64_does() {
        for (isa, checked) in for_each_isa(|isa| dispatch(isa, EveryOperation)) {
            assert!(checked >= 48, "{isa:?}: {checked} operations checked");
        }
    }
}
