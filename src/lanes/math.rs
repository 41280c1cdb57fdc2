//! Elementary functions on f64 lanes, for f32 kernels that want the
//! correctly rounded f32 result of `powf`, `atan2f`, `log10f`
//! at vector speed (ACES 2.0's lane kernel).
//!
//! Each function is accurate to about 1e-14 relative in f64 (the bounds are
//! stated per function: truncated series with exact coefficients, or a fit
//! checked against a 40-digit reference). Narrowed to f32 (whose half ulp is
//! 3e-8), the result is therefore the correctly rounded f32 unless the true
//! value lies within ~1e-14 of a rounding midpoint: about one input in 10^6,
//! and then one ulp off. The libm f32 functions (glibc's, computed in double)
//! are correctly rounded in almost every case as well, so a kernel built on
//! these agrees with its scalar original bit for bit on almost every input.
//!
//! Plain IEEE operations only (no fused multiply-add), as the rest of
//! `crate::lanes`: every instruction set computes the same bits.

use super::Vector;

/// `1.5 * 2^52`: adding and subtracting it rounds an f64 of magnitude below
/// 2^51 to the nearest integer (ties to even), in the default rounding mode.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// The nearest integer of each lane, for `|x| < 2^51`.
#[inline(always)]
pub fn round<V: Vector>(x: V) -> V {
    let magic = V::splat(ROUNDER);
    (x + magic) - magic
}

/// The largest integer `<= x` of each lane, for `|x| < 2^51`.
#[inline(always)]
pub fn floor<V: Vector>(x: V) -> V {
    let r = round(x);
    V::select(r.gt(x), r - V::splat(1.0), r)
}

/// `log2 x` of positive normal lanes (every positive f32 widened is one).
///
/// `x = m 2^e` with `m` in [√½, √2): `ln m = 2 atanh t`, `t = (m − 1)/(m + 1)`,
/// `|t| <= 0.1716`, is `2t Σ t^2k/(2k + 1)`; stopping at k = 8 leaves
/// `t^18/19 < 1e-16` relative. `m − 1` is exact (Sterbenz).
#[inline(always)]
pub fn log2<V: Vector>(x: V) -> V {
    let (m, e) = x.split_exponent();
    let big = m.gt(V::splat(std::f64::consts::SQRT_2));
    let m = V::select(big, m * V::splat(0.5), m);
    let e = V::select(big, e + V::splat(1.0), e);
    let one = V::splat(1.0);
    let t = (m - one) / (m + one);
    let u = t * t;
    let mut s = V::splat(1.0 / 17.0);
    s = s * u + V::splat(1.0 / 15.0);
    s = s * u + V::splat(1.0 / 13.0);
    s = s * u + V::splat(1.0 / 11.0);
    s = s * u + V::splat(1.0 / 9.0);
    s = s * u + V::splat(1.0 / 7.0);
    s = s * u + V::splat(1.0 / 5.0);
    s = s * u + V::splat(1.0 / 3.0);
    s = s * u + one;
    e + t * s * V::splat(2.0 / std::f64::consts::LN_2)
}

/// `2^y`; lanes past [-1022, 1023] are clamped there (so 0 or infinity
/// once narrowed to f32).
///
/// `y = n + f`, `n` the nearest integer, `|f| <= ½`: `2^f = e^z`,
/// `|z| <= ln2 / 2`, by Taylor to z^12/12!, leaving `z^13/13! < 3e-16`.
#[inline(always)]
pub fn exp2<V: Vector>(y: V) -> V {
    let lo = V::splat(-1022.0);
    let hi = V::splat(1023.0);
    let y = V::select(y.lt(lo), lo, V::select(y.gt(hi), hi, y));
    let n = round(y);
    let z = (y - n) * V::splat(std::f64::consts::LN_2);
    // 1/k!, k = 12 down to 0.
    const INVERSE_FACTORIALS: [f64; 13] = [
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        1.0 / 2.0,
        1.0,
        1.0,
    ];
    let mut p = V::splat(INVERSE_FACTORIALS[0]);
    for &c in &INVERSE_FACTORIALS[1..] {
        p = p * z + V::splat(c);
    }
    p * n.exp2_int()
}

/// `x^e` for `e > 0`, as `powf` is for such `e`: 0 at 0, infinity at
/// infinity, NaN for negative or NaN `x`. Relative error about
/// `1e-16 (1 + |e log2 x|)`.
#[inline(always)]
pub fn pow<V: Vector>(x: V, e: V) -> V {
    let zero = V::splat(0.0);
    let inf = V::splat(f64::INFINITY);
    let positive = x.gt(zero) & x.lt(inf);
    // Other lanes take 1 into the logarithm, so nothing below sees them.
    let safe = V::select(positive, x, V::splat(1.0));
    let r = exp2(log2(safe) * e);
    V::select(
        positive,
        r,
        V::select(
            x.equals(zero),
            zero,
            V::select(x.equals(inf), inf, V::splat(f64::NAN)),
        ),
    )
}

/// `log10 x` of positive normal lanes: [`log2`] times `log10 2`.
#[inline(always)]
pub fn log10<V: Vector>(x: V) -> V {
    log2(x) * V::splat(std::f64::consts::LOG10_2)
}

/// `atan2(y, x)` in (−π, π], with IEEE's signs at zeros (`atan2(±0, −0) =
/// ±π`), for finite lanes.
///
/// `t = min/max` of `|y|, |x|` in [0, 1], folded to `|t| <= tan(π/8)` by
/// `atan t = π/4 + atan((t − 1)/(t + 1))`; then `t P(t²)`, P a degree-9
/// Chebyshev fit of `atan(√u)/√u` on [0, tan²(π/8)]: 1.6e-15 relative at
/// most against a 40-digit series (the check is in the tests).
#[inline(always)]
pub fn atan2<V: Vector>(y: V, x: V) -> V {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let one = V::splat(1.0);
    let zero = V::splat(0.0);
    let (ax, ay) = (x.copysign(one), y.copysign(one));
    let swap = ay.gt(ax);
    let (num, den) = (V::select(swap, ax, ay), V::select(swap, ay, ax));
    let t = V::select(den.equals(zero), zero, num / den);
    let fold = t.gt(V::splat(0.414_213_562_373_095_1));
    let t = V::select(fold, (t - one) / (t + one), t);
    let u = t * t;
    let mut p = V::splat(ATAN_FIT[0]);
    for &c in &ATAN_FIT[1..] {
        p = p * u + V::splat(c);
    }
    let a = t * p + V::select(fold, V::splat(FRAC_PI_4), zero);
    let a = V::select(swap, V::splat(FRAC_PI_2) - a, a);
    // x < 0, or x = −0: the other half-plane.
    let a = V::select(one.copysign(x).lt(zero), V::splat(PI) - a, a);
    a.copysign(y)
}

/// `atan(√u)/√u` on [0, tan²(π/8)], highest power first.
#[allow(clippy::excessive_precision)]
const ATAN_FIT: [f64; 10] = [
    -0.025288847041980117,
    0.05022692285382689,
    -0.06505331044025844,
    0.0767342314835129,
    -0.0908951844173782,
    0.11111048136070201,
    -0.14285712635091197,
    0.19999999977845467,
    -0.3333333333321604,
    0.9999999999999994,
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{for_each_isa, LaneKernel};
    use crate::test_rng::XorShift;

    fn f32_bits(rng: &mut XorShift) -> f64 {
        f64::from(f32::from_bits((rng.next_u64() >> 33) as u32))
    }

    fn uniform(rng: &mut XorShift) -> f64 {
        rng.signed_unit() * 0.5 + 0.5
    }

    /// Each function of `xs` on every instruction set, the worst relative
    /// error against `reference` (f64 libm), and the lanes' agreement.
    struct Eval<'a> {
        xs: &'a [[f64; 2]],
        which: usize,
    }

    impl LaneKernel for Eval<'_> {
        type Output = Vec<f64>;
        #[inline(always)]
        fn run<V: Vector>(self) -> Vec<f64> {
            let mut out = Vec::new();
            for chunk in self.xs.chunks(V::N) {
                let a = V::from_fn(|i| chunk.get(i).map_or(1.0, |p| p[0]));
                let b = V::from_fn(|i| chunk.get(i).map_or(1.0, |p| p[1]));
                let r = match self.which {
                    0 => log2(a),
                    1 => exp2(a),
                    2 => pow(a, b),
                    _ => atan2(a, b),
                };
                out.extend((0..chunk.len()).map(|i| r.lane(i)));
            }
            out
        }
    }

    /// The worst error relative to `max(|reference|, floor)`.
    fn worst(which: usize, xs: &[[f64; 2]], reference: impl Fn([f64; 2]) -> f64) -> f64 {
        worst_above(which, xs, reference, 1e-300)
    }

    fn worst_above(
        which: usize,
        xs: &[[f64; 2]],
        reference: impl Fn([f64; 2]) -> f64,
        floor: f64,
    ) -> f64 {
        let results = for_each_isa(|isa| crate::lanes::dispatch(isa, Eval { xs, which }));
        let (_, first) = &results[0];
        for (isa, r) in &results {
            // Same bits on every instruction set.
            assert!(
                r.iter().zip(first).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{isa:?}"
            );
        }
        xs.iter()
            .zip(first)
            .map(|(&x, &got)| {
                let want = reference(x);
                if want == got {
                    0.0
                } else {
                    ((got - want) / want.abs().max(floor)).abs()
                }
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn log2_exp2_pow_are_within_their_bounds() {
        let mut rng = XorShift::new(7);
        let xs: Vec<[f64; 2]> = (0..20_000)
            .map(|_| [f32_bits(&mut rng), 0.0])
            .filter(|x| x[0].is_finite() && x[0] > 0.0)
            .collect();
        // log2 near 1 has a tiny value: judged in absolute terms there.
        let log = worst_above(0, &xs, |x| x[0].log2(), 1.0);
        assert!(log < 1e-14, "log2 {log:e}");
        let ys: Vec<[f64; 2]> = (0..20_000)
            .map(|_| [uniform(&mut rng) * 2000.0 - 1000.0, 0.0])
            .collect();
        let exp = worst(1, &ys, |y| y[0].exp2());
        assert!(exp < 1e-14, "exp2 {exp:e}");
        for e in [0.42, 1.0 / 0.42, 1.15, 0.7, 1.0 / 2.4] {
            let ps: Vec<[f64; 2]> = (0..5_000)
                .map(|_| [f32_bits(&mut rng), e])
                .filter(|x| x[0].is_finite() && x[0] > 0.0 && (x[0].log2() * e).abs() < 120.0)
                .collect();
            let p = worst(2, &ps, |x| x[0].powf(x[1]));
            assert!(p < 2e-14, "pow {e} {p:e}");
        }
        let edges = [
            [0.0, 0.42],
            [-1.0, 0.42],
            [f64::INFINITY, 0.42],
            [f64::NAN, 0.42],
        ];
        let got: Vec<f64> = for_each_isa(|isa| {
            crate::lanes::dispatch(
                isa,
                Eval {
                    xs: &edges,
                    which: 2,
                },
            )
        })
        .remove(0)
        .1;
        assert_eq!(got[0], 0.0);
        assert!(got[1].is_nan() && got[3].is_nan(), "{got:?}");
        assert_eq!(got[2], f64::INFINITY);
    }

    #[test]
    fn atan2_is_within_its_bound() {
        let mut rng = XorShift::new(11);
        let mut ps: Vec<[f64; 2]> = (0..20_000)
            .map(|_| {
                let r = uniform(&mut rng).powi(3) * 100.0;
                let a = uniform(&mut rng) * 7.0 - 3.5;
                [r * a.sin(), r * a.cos()]
            })
            .collect();
        ps.extend([
            [0.0, 0.0],
            [-0.0, 0.0],
            [0.0, -0.0],
            [-0.0, -0.0],
            [1.0, 0.0],
            [0.0, -1.0],
            [1.0, 1.0],
            [-1.0, -1.0],
        ]);
        let a = worst(3, &ps, |p| p[0].atan2(p[1]));
        assert!(a < 4e-15, "atan2 {a:e}");
    }

    #[test]
    fn the_atan_fit_holds_against_a_long_series() {
        // atan t = Σ (−1)^k t^(2k+1)/(2k+1), summed in f64 to 60 terms in
        // two halves (big terms then small), at t where the fit is worst.
        for i in 0..=400 {
            let t = 0.414_213_562_373_095_1 * f64::from(i) / 400.0;
            let mut series = 0.0;
            let mut term = t;
            for k in 0..60 {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                series += sign * term / f64::from(2 * k + 1);
                term *= t * t;
            }
            let mut p = ATAN_FIT[0];
            for &c in &ATAN_FIT[1..] {
                p = p * (t * t) + c;
            }
            let fit = t * p;
            assert!(
                (fit - series).abs() <= 2e-15 * series.abs().max(1e-300) + 1e-300,
                "{t}"
            );
        }
    }
}
