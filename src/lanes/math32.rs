//! Elementary functions on f32 lanes, in f32 throughout: for f32 kernels
//! whose output is an 8-bit code and which can spend a few f32 ulps, at
//! twice the lanes of [`super::math`] (which computes in f64 to return the
//! correctly rounded f32).
//!
//! Each function states its error, measured by `tests` against f64 on
//! every exponent range it is used on. The reductions are exact (the
//! exponent split, `x - n` for an integer `n` near `x`, the exponent of a
//! power split off before the product); what remains is a truncated series
//! (truncation under 1e-8 relative) evaluated with f32 roundings.
//!
//! Plain IEEE operations only (no fused multiply-add), as the rest of
//! `crate::lanes`: every instruction set computes the same bits.

use super::Single;

#[inline(always)]
fn sp<S: Single>(x: f32) -> S {
    S::splat(x)
}

/// `1.5 * 2^23`: adding and subtracting it rounds an f32 of magnitude below
/// 2^22 to the nearest integer (ties to even).
const ROUNDER: f32 = 12_582_912.0;

/// The nearest integer of each lane, for `|x| < 2^22`.
#[inline(always)]
pub fn round<S: Single>(x: S) -> S {
    (x + sp(ROUNDER)) - sp(ROUNDER)
}

/// The largest integer `<= x` of each lane, for `|x| < 2^22`.
#[inline(always)]
pub fn floor<S: Single>(x: S) -> S {
    let r = round(x);
    S::select(r.gt(x), r - sp(1.0), r)
}

/// `log2 x = e + l` of positive finite lanes (subnormals included): `e` an
/// integer, `l = log2 m` for `m` in [√½, √2), so `|l| <= ½`.
///
/// `ln m = 2 atanh t`, `t = (m − 1)/(m + 1)`, `|t| <= 0.1716`, is
/// `2t Σ t^2k/(2k + 1)`: stopping at k = 4 leaves `t^10/11 < 2e-9`
/// relative. `m − 1` is exact (Sterbenz); `l` is within about 3 ulps.
#[inline(always)]
pub fn log2_parts<S: Single>(x: S) -> (S, S) {
    // A subnormal has no implicit bit: scale it into the normals first.
    let tiny = x.lt(sp(f32::MIN_POSITIVE));
    let x = S::select(tiny, x * sp(16_777_216.0), x);
    let (m, e) = x.split_exponent();
    let e = S::select(tiny, e - sp(24.0), e);
    let big = m.gt(sp(std::f32::consts::SQRT_2));
    let m = S::select(big, m * sp(0.5), m);
    let e = S::select(big, e + sp(1.0), e);
    let one = sp::<S>(1.0);
    let t = (m - one) / (m + one);
    let u = t * t;
    let mut s = sp::<S>(1.0 / 9.0);
    s = s * u + sp(1.0 / 7.0);
    s = s * u + sp(1.0 / 5.0);
    s = s * u + sp(1.0 / 3.0);
    s = s * u + one;
    (e, t * s * sp(2.0 / std::f32::consts::LN_2))
}

/// `log10 x` of positive finite lanes: within about 4 ulps, or 2e-8
/// absolute near `x = 1`.
#[inline(always)]
pub fn log10<S: Single>(x: S) -> S {
    let (e, l) = log2_parts(x);
    (e + l) * sp(std::f32::consts::LOG10_2)
}

/// `2^-100`, from its bits.
const TWO_TO_MINUS_100: f32 = f32::from_bits(27 << 23);

/// `2^(n + f)` for an integer `n` and `|f| < 2^22`, `f`'s integer part
/// taken out again: 0 below the subnormals, +infinity above the f32 range.
///
/// `f = k + g`, `|g| <= ½`; `2^g` by Taylor in `g` (coefficients
/// `ln2^i / i!`) to `g^7`, leaving `(ln2/2)^8/8! < 5e-9` relative.
#[inline(always)]
fn exp2_split<S: Single>(n: S, f: S) -> S {
    let k = round(f);
    let g = f - k;
    let n = n + k;
    // Powers below 2^-126 are made in two steps: 2^(n + 100), then 2^-100.
    let n = S::select(n.lt(sp(-226.0)), sp(-226.0), n);
    let n = S::select(n.gt(sp(128.0)), sp(128.0), n);
    let low = n.lt(sp(-126.0));
    let scale = S::select(low, n + sp(100.0), n).exp2_int();
    // ln2^i / i!, i = 7 down to 0, rounded once from f64.
    #[allow(clippy::excessive_precision)]
    const TAYLOR: [f32; 8] = [
        1.525_273_380_405_983_8e-5_f64 as f32,
        1.540_353_039_338_160_6e-4_f64 as f32,
        1.333_355_814_642_844_1e-3_f64 as f32,
        9.618_129_107_628_477e-3_f64 as f32,
        5.550_410_866_482_157_6e-2_f64 as f32,
        2.402_265_069_591_007e-1_f64 as f32,
        std::f32::consts::LN_2,
        1.0,
    ];
    let mut p = sp::<S>(TAYLOR[0]);
    for &c in &TAYLOR[1..] {
        p = p * g + sp(c);
    }
    let r = p * scale;
    S::select(low, r * sp(TWO_TO_MINUS_100), r)
}

/// Splits `p` as `hi + lo` with `hi` holding the top 12 bits of the
/// mantissa (Veltkamp), so that `hi e` is exact for an integer `|e| < 2^12`.
#[inline(always)]
fn split_12<S: Single>(p: S) -> (S, S) {
    let c = p * sp(4097.0);
    let hi = c - (c - p);
    (hi, p - hi)
}

/// `x^p` for `p > 0` (at most a few thousand), as `powf` is for such `p`: 0
/// at 0, infinity at infinity, NaN for negative or NaN `x`.
///
/// `x^p = 2^(p e + p l)` with `log2 x = e + l` ([`log2_parts`]); `p e` is
/// split as `hi e + lo e` with `hi e` exact, and its integer part goes to
/// the exponent untouched, so the error does not grow with `|e|`: within
/// about `3 + 2 |p|` ulps (`tests`).
#[inline(always)]
pub fn pow<S: Single>(x: S, p: S) -> S {
    let zero = sp::<S>(0.0);
    let inf = sp::<S>(f32::INFINITY);
    let positive = x.gt(zero) & x.lt(inf);
    let safe = S::select(positive, x, sp(1.0));
    let (e, l) = log2_parts(safe);
    let (hi, lo) = split_12(p);
    let whole = hi * e;
    let n = round(whole);
    let f = (whole - n) + (lo * e + p * l);
    let r = exp2_split(n, f);
    S::select(
        positive,
        r,
        S::select(
            x.equals(zero),
            zero,
            S::select(x.equals(inf), inf, sp(f32::NAN)),
        ),
    )
}

/// `atan2(y, x)` in radians, as `atan2f` (the signs of zeros included):
/// within about 3 ulps.
///
/// Folded to `t = min/max` of the magnitudes in [0, 1], then to
/// `|t| <= tan(π/8)` by `atan t = π/4 + atan((t − 1)/(t + 1))`; Taylor to
/// t^17 (`tan(π/8)^19/19 < 3e-9` relative to `t`).
#[inline(always)]
pub fn atan2<S: Single>(y: S, x: S) -> S {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let one = sp::<S>(1.0);
    let zero = sp::<S>(0.0);
    let (ax, ay) = (x.copysign(one), y.copysign(one));
    let swap = ay.gt(ax);
    let (num, den) = (S::select(swap, ax, ay), S::select(swap, ay, ax));
    let t = S::select(den.equals(zero), zero, num / den);
    let fold = t.gt(sp(0.414_213_57));
    let t = S::select(fold, (t - one) / (t + one), t);
    let u = t * t;
    let mut p = sp::<S>(1.0 / 17.0);
    for c in [
        -1.0 / 15.0,
        1.0 / 13.0,
        -1.0 / 11.0,
        1.0 / 9.0,
        -1.0 / 7.0,
        1.0 / 5.0,
        -1.0 / 3.0,
        1.0,
    ] {
        p = p * u + sp(c);
    }
    let a = t * p + S::select(fold, sp(FRAC_PI_4), zero);
    let a = S::select(swap, sp::<S>(FRAC_PI_2) - a, a);
    let a = S::select(one.copysign(x).lt(zero), sp::<S>(PI) - a, a);
    a.copysign(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{for_each_isa, LaneKernel, Simd, Vector};
    use crate::test_rng::XorShift;

    /// Each function of each input on the ISA's widest f32 lanes.
    struct Eval<'a> {
        inputs: &'a [[f32; 2]],
        which: usize,
    }

    impl LaneKernel for Eval<'_> {
        type Output = Vec<f32>;
        #[inline(always)]
        fn run<V: Vector>(self) -> Vec<f32> {
            type S<V> = <V as Vector>::Single;
            let n = S::<V>::N;
            let mut out = Vec::with_capacity(self.inputs.len());
            for chunk in self.inputs.chunks(n) {
                let a = S::<V>::from_fn(|i| chunk.get(i).map_or(1.0, |p| p[0]));
                let b = S::<V>::from_fn(|i| chunk.get(i).map_or(1.0, |p| p[1]));
                let r = match self.which {
                    0 => pow(a, b),
                    1 => log10(a),
                    _ => atan2(a, b),
                }
                .to_array();
                out.extend_from_slice(&r[..chunk.len()]);
            }
            out
        }
    }

    fn ulps(got: f32, exact: f64) -> f64 {
        // Past the f32 range the only right answer is infinity.
        let rounded = exact as f32;
        if exact == 0.0 || rounded.is_infinite() || exact.is_nan() {
            return if got == rounded { 0.0 } else { f64::INFINITY };
        }
        // One ulp of the exact value as an f32 (the subnormals' fixed one).
        let e = (exact.abs() as f32).max(f32::MIN_POSITIVE);
        let ulp = f64::from(f32::from_bits(e.to_bits() + 1)) - f64::from(e);
        (f64::from(got) - exact).abs() / ulp
    }

    /// The worst error in ulps of function `which` on `inputs` over every
    /// ISA (which must agree bit for bit), with `floor` absolute error
    /// forgiven (for results near a zero).
    fn worst(
        which: usize,
        inputs: &[[f32; 2]],
        exact: impl Fn(f64, f64) -> f64,
        floor: f64,
    ) -> f64 {
        let runs = for_each_isa(|isa| crate::lanes::dispatch(isa, Eval { inputs, which }));
        let base = &runs[0].1;
        let mut worst = 0.0f64;
        for (isa, got) in &runs {
            for ((g, b), [a, c]) in got.iter().zip(base).zip(inputs) {
                assert_eq!(g.to_bits(), b.to_bits(), "{isa:?} {which} of {a:e}, {c:e}");
                let x = exact(f64::from(*a), f64::from(*c));
                if (f64::from(*g) - x).abs() <= floor {
                    continue;
                }
                worst = worst.max(ulps(*g, x));
            }
        }
        worst
    }

    #[test]
    fn pow_is_within_its_bound_over_every_exponent() {
        let mut rng = XorShift::new(3232);
        for (p_lo, p_hi) in [(0.05, 0.5), (0.5, 1.0), (1.0, 2.5), (2.5, 8.0)] {
            let inputs: Vec<[f32; 2]> = (0..200_000)
                .map(|_| {
                    // Results inside the f32 range (its edges are below).
                    let x = 2f64.powf(rng.signed_unit() * (120.0f64 / p_hi).min(149.0)) as f32;
                    let p = (p_lo + (p_hi - p_lo) * (rng.signed_unit() * 0.5 + 0.5)) as f32;
                    [x, p]
                })
                .chain([
                    [0.0, 0.42],
                    [1.0, 2.0],
                    [f32::MIN_POSITIVE / 8.0, 1.0],
                    [1e-40, 0.42],
                ])
                .collect();
            let w = worst(0, &inputs, f64::powf, 0.0);
            eprintln!("pow, p in [{p_lo}, {p_hi}]: worst {w:.2} ulps");
            assert!(w <= 3.0 + 2.0 * p_hi, "{w} ulps for p up to {p_hi}");
        }
        // The edges as powf has them.
        let edges = [
            [0.0, 0.42],
            [f32::INFINITY, 2.0],
            [-1.0, 0.5],
            [f32::NAN, 1.0],
        ];
        let got = crate::lanes::dispatch(
            crate::lanes::Isa::detect(),
            Eval {
                inputs: &edges,
                which: 0,
            },
        );
        assert_eq!(got[0], 0.0);
        assert_eq!(got[1], f32::INFINITY);
        assert!(got[2].is_nan() && got[3].is_nan());
    }

    #[test]
    fn log10_and_atan2_are_within_their_bounds() {
        let mut rng = XorShift::new(3233);
        // Every finite positive f32, subnormals included.
        let positive: Vec<[f32; 2]> = (0..200_000)
            .map(|_| [2f64.powf(rng.signed_unit() * 137.0 - 10.0) as f32, 1.0])
            .collect();
        let w = worst(1, &positive, |x, _| x.log10(), 2e-8);
        eprintln!("log10: worst {w:.2} ulps");
        assert!(w <= 4.0, "log10 {w}");

        let pairs: Vec<[f32; 2]> = (0..200_000)
            .map(|_| {
                let s =
                    |r: &mut XorShift| (r.signed_unit() * 2f64.powf(r.signed_unit() * 20.0)) as f32;
                [s(&mut rng), s(&mut rng)]
            })
            .chain([
                [0.0, 1.0],
                [1.0, 0.0],
                [0.0, -1.0],
                [-1.0, -1.0],
                [1.0, 1.0],
            ])
            .collect();
        let w = worst(2, &pairs, f64::atan2, 0.0);
        eprintln!("atan2: worst {w:.2} ulps");
        assert!(w <= 4.0, "atan2 {w}");
    }
}
