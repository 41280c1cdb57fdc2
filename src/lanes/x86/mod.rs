//! The x86-64 intrinsic vectors (AVX2: 4 f64 lanes, AVX-512F: 8; and as many
//! f32 lanes for the f32 shading variant: SSE's 4 and AVX's 8) and the
//! capability tokens that prove their instructions exist.
//!
//! Soundness rests on one invariant, held by types: a vector value exists only
//! inside a kernel run by [`Avx2::run`] or [`Avx512::run`], and those need a
//! token ([`Avx2`], [`Avx512`]) that only run-time feature detection can make
//! (their field is private). So every `unsafe` intrinsic call below runs on a
//! CPU that has it. The vector types are private to `crate::lanes`.
//!
//! One file per instruction set: `avx2.rs` (4 f64 lanes), `avx512.rs` (8),
//! `avx.rs` (the f32 vectors both narrow to); this file holds the capability
//! tokens and the macro their operators share.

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

mod avx;
mod avx2;
mod avx512;

use avx2::F64x4;
use avx512::F64x8;

use crate::lanes::LaneKernel;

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
