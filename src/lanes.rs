//! `N` floats side by side, for tracing `N` rays at once.
//!
//! Every operation is an element-wise loop over a fixed-length array, marked
//! `#[inline(always)]`: once the kernel using them is compiled inside a function
//! with AVX2 or AVX-512 enabled (see [`dispatch`]), each loop becomes one vector
//! instruction on 4 or 8 f64 lanes. Each lane performs exactly the IEEE
//! operation the scalar code performs (no fused multiply-add, no reassociation,
//! no approximate reciprocal), so lane `i` of a result is bit for bit the scalar
//! result for input `i`: the scalar path stays the definition, the lanes are only
//! faster.
//!
//! Conditions are [`Mask`]s combined with `&`, `|` and `!`, never with branches:
//! a branch per lane is control flow, which a vectoriser cannot turn into one
//! instruction. Code that may skip work tests a whole mask (`any`, `all`).

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use num_traits::Float;

/// `N` values of the float type `T`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct Lanes<T, const N: usize>(pub [T; N]);

/// `N` lane conditions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(transparent)]
pub struct Mask<const N: usize>(pub [bool; N]);

impl<T: Float, const N: usize> Lanes<T, N> {
    /// Every lane `x`.
    #[inline(always)]
    pub fn splat(x: T) -> Self {
        Lanes([x; N])
    }

    /// Lane-wise `f`.
    #[inline(always)]
    pub fn map<U>(self, f: impl Fn(T) -> U) -> Lanes<U, N> {
        Lanes(self.0.map(f))
    }

    /// Lane-wise square root (correctly rounded, as `f64::sqrt`).
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        self.map(T::sqrt)
    }

    /// `x < other`, lane-wise (false where either is NaN).
    #[inline(always)]
    pub fn lt(self, other: Self) -> Mask<N> {
        let mut m = [false; N];
        for i in 0..N {
            m[i] = self.0[i] < other.0[i];
        }
        Mask(m)
    }

    /// `x <= other`, lane-wise.
    #[inline(always)]
    pub fn le(self, other: Self) -> Mask<N> {
        other.ge(self)
    }

    /// `x > other`, lane-wise.
    #[inline(always)]
    pub fn gt(self, other: Self) -> Mask<N> {
        other.lt(self)
    }

    /// `x >= other`, lane-wise.
    #[inline(always)]
    pub fn ge(self, other: Self) -> Mask<N> {
        let mut m = [false; N];
        for i in 0..N {
            m[i] = self.0[i] >= other.0[i];
        }
        Mask(m)
    }

    /// `x == other`, lane-wise.
    #[inline(always)]
    pub fn eq(self, other: Self) -> Mask<N> {
        let mut m = [false; N];
        for i in 0..N {
            m[i] = self.0[i] == other.0[i];
        }
        Mask(m)
    }

    /// Neither infinite nor NaN, lane-wise.
    #[inline(always)]
    pub fn is_finite(self) -> Mask<N> {
        // |x| < inf is false for NaN and for both infinities.
        self.abs().lt(Self::splat(T::infinity()))
    }

    /// Lane-wise absolute value.
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(T::abs)
    }

    /// `|self|` with the sign of `sign`, lane-wise (as `f64::copysign`).
    #[inline(always)]
    pub fn copysign(self, sign: Self) -> Self {
        let mut r = self.0;
        for i in 0..N {
            r[i] = self.0[i].copysign(sign.0[i]);
        }
        Lanes(r)
    }

    /// `yes` where `mask` holds, `no` elsewhere.
    #[inline(always)]
    pub fn select(mask: Mask<N>, yes: Self, no: Self) -> Self {
        let mut r = no.0;
        for i in 0..N {
            r[i] = if mask.0[i] { yes.0[i] } else { no.0[i] };
        }
        Lanes(r)
    }

    /// Lane-wise dot product of two 3-vectors, `(ax bx + ay by) + az bz` as
    /// glam's `dot` rounds it.
    #[inline(always)]
    pub fn dot(a: [Self; 3], b: [Self; 3]) -> Self {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<T: Float, const N: usize> $trait for Lanes<T, N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                let mut r = self.0;
                for i in 0..N {
                    r[i] = self.0[i] $op other.0[i];
                }
                Lanes(r)
            }
        }
    };
}

lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<T: Float, const N: usize> Neg for Lanes<T, N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|x| -x)
    }
}

impl<const N: usize> Mask<N> {
    /// Every lane `b`.
    #[inline(always)]
    pub fn splat(b: bool) -> Self {
        Mask([b; N])
    }

    /// Whether some lane holds.
    #[inline(always)]
    pub fn any(self) -> bool {
        // A fold with `|`, not `Iterator::any`: no early exit, one reduction.
        self.0.iter().fold(false, |a, &b| a | b)
    }

    /// Whether every lane holds.
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().fold(true, |a, &b| a & b)
    }
}

impl<const N: usize> BitAnd for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        let mut m = self.0;
        for i in 0..N {
            m[i] = self.0[i] & other.0[i];
        }
        Mask(m)
    }
}

impl<const N: usize> BitOr for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, other: Self) -> Self {
        let mut m = self.0;
        for i in 0..N {
            m[i] = self.0[i] | other.0[i];
        }
        Mask(m)
    }
}

impl<const N: usize> Not for Mask<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Mask(self.0.map(|b| !b))
    }
}

/// Work that runs on `N` lanes, for [`dispatch`] to pick `N` and the
/// instruction set at run time.
pub trait LaneKernel {
    /// What the work returns.
    type Output;
    /// Runs the work `N` lanes at a time. Implementations mark this
    /// `#[inline(always)]`, so it is compiled inside the caller's target features.
    fn run<const N: usize>(self) -> Self::Output;
}

/// The widest vector instructions this CPU offers, detected once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512F: 8 f64 lanes per register.
    Avx512,
    /// AVX2: 4 f64 lanes.
    Avx2,
    /// Whatever the build targets (SSE2 on x86-64): lanes of 4 in two registers.
    Baseline,
}

impl Isa {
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
}

/// Runs `kernel` with the lane count and target features of `isa`.
///
/// An `isa` the CPU lacks falls back to the baseline, so no request can reach an
/// illegal instruction.
#[inline]
pub fn dispatch<K: LaneKernel>(isa: Isa, kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    {
        if isa == Isa::Avx512 && std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F, checked just above.
            return unsafe { run_avx512(kernel) };
        }
        if isa != Isa::Baseline && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { run_avx2(kernel) };
        }
    }
    let _ = isa;
    kernel.run::<4>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn run_avx512<K: LaneKernel>(kernel: K) -> K::Output {
    kernel.run::<8>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<K: LaneKernel>(kernel: K) -> K::Output {
    kernel.run::<4>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_round_as_scalars_do() {
        let a = Lanes([0.1, 2.0, -3.5, 1e300]);
        let b = Lanes([0.2, 3.0, 0.0, 1e10]);
        assert_eq!((a + b).0, [0.1 + 0.2, 5.0, -3.5, 1e300 + 1e10]);
        assert_eq!((a / b).0[2], f64::NEG_INFINITY);
        assert_eq!((a * b).is_finite().0, [true, true, true, false]);
        assert_eq!(a.copysign(-b).0, [-0.1, -2.0, -3.5, -1e300]);
        assert_eq!(a.copysign(b).0, [0.1, 2.0, 3.5, 1e300]);
        assert_eq!(Lanes::select(a.lt(b), a, b).0, [0.1, 2.0, -3.5, 1e10]);
        assert!(a.gt(b).any() && !a.gt(b).all());
        assert_eq!(Lanes::<f64, 8>::splat(f64::NAN).is_finite(), Mask::splat(false));
    }

    struct Sum<'a>(&'a [f64]);

    impl LaneKernel for Sum<'_> {
        type Output = (usize, f64);
        #[inline(always)]
        fn run<const N: usize>(self) -> (usize, f64) {
            let mut acc = Lanes::<f64, N>::splat(0.0);
            for chunk in self.0.chunks_exact(N) {
                let mut v = [0.0; N];
                v.copy_from_slice(chunk);
                acc = acc + Lanes(v);
            }
            (N, acc.0.iter().sum())
        }
    }

    #[test]
    fn every_isa_runs_the_same_kernel() {
        let data: Vec<f64> = (0..64).map(f64::from).collect();
        for isa in [Isa::detect(), Isa::Avx2, Isa::Baseline] {
            let (n, sum) = dispatch(isa, Sum(&data));
            assert!(n == 4 || n == 8);
            assert_eq!(sum, 2016.0, "{isa:?}");
        }
    }
}
