//! [`super::Metric::difference`] of many pixel pairs on vector lanes: the
//! same formulas as the scalar functions, with masks for their branches, and
//! `crate::lanes::math`'s f64 functions (about 1e-15 relative) for the
//! elementary ones. Every pixel of a comparison goes through here; the
//! scalar functions stay the definition the tests hold the lanes to.

use super::{Metric, C25_7, LMS_TO_ICTCP, RGB_TO_LMS};
use crate::colour::spaces::Matrix3;
use crate::colour::{PQ_C1, PQ_C2, PQ_C3, PQ_M1, PQ_M2, PQ_PEAK_NITS};
use crate::lanes::math::{atan2, exp2, floor, log2, pow, round};
use crate::lanes::{dispatch, Isa, LaneKernel, Vector};

/// Two images' display-linear colours, pair by pair, to their differences.
pub struct Pairs<'a> {
    /// The metric of both sides' display class.
    pub metric: Metric,
    /// Side A's RGB to XYZ (CIELAB only).
    pub to_xyz_a: &'a Matrix3,
    /// Side B's.
    pub to_xyz_b: &'a Matrix3,
    /// Side A's colours (composited over black).
    pub a: &'a [[f64; 3]],
    /// Side B's, as many.
    pub b: &'a [[f64; 3]],
}

/// The difference of every pair of `pairs` into `out` (as long), on this
/// CPU's widest lanes.
pub fn differences(pairs: &Pairs, out: &mut [f64]) {
    differences_on(Isa::detect(), pairs, out);
}

/// [`differences`] on `isa`'s lanes.
fn differences_on(isa: Isa, pairs: &Pairs, out: &mut [f64]) {
    dispatch(isa, Kernel { pairs, out });
}

struct Kernel<'a, 'b> {
    pairs: &'a Pairs<'a>,
    out: &'b mut [f64],
}

impl LaneKernel for Kernel<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Vector>(self) {
        let Pairs {
            metric,
            to_xyz_a,
            to_xyz_b,
            a,
            b,
        } = *self.pairs;
        // Every pair on the lanes, the last vector padded with its last pair
        // (a pair computed apart, by the scalar functions, could differ from
        // its equal in the last bits and move `max_at` between exact ties).
        for start in (0..a.len()).step_by(V::N) {
            let (ca, cb) = (load::<V>(a, start), load::<V>(b, start));
            let d = match metric {
                Metric::Ciede2000 => ciede2000(lab(to_xyz_a, ca), lab(to_xyz_b, cb)),
                Metric::Itp => itp(ictcp(ca), ictcp(cb)),
            };
            let end = (start + V::N).min(a.len());
            for (i, o) in self.out[start..end].iter_mut().enumerate() {
                *o = d.lane(i);
            }
        }
    }
}

/// The colours from `start` as three vectors of channels, the last colour
/// repeated past the end (a function, not a closure: vector code in a
/// closure is compiled without the kernel's target features).
#[inline(always)]
fn load<V: Vector>(colours: &[[f64; 3]], start: usize) -> [V; 3] {
    let last = colours.len() - 1;
    [
        V::from_fn(|i| colours[(start + i).min(last)][0]),
        V::from_fn(|i| colours[(start + i).min(last)][1]),
        V::from_fn(|i| colours[(start + i).min(last)][2]),
    ]
}

#[inline(always)]
fn apply<V: Vector>(m: &Matrix3, [r, g, b]: [V; 3]) -> [V; 3] {
    // Written out, not a closure over the rows (see `load`).
    [
        V::splat(m[0][0]) * r + V::splat(m[0][1]) * g + V::splat(m[0][2]) * b,
        V::splat(m[1][0]) * r + V::splat(m[1][1]) * g + V::splat(m[1][2]) * b,
        V::splat(m[2][0]) * r + V::splat(m[2][1]) * g + V::splat(m[2][2]) * b,
    ]
}

/// CIELAB's `f` on lanes: the cube root as `2^(log2 t / 3)` and one Halley
/// step (which leaves the ~1e-15 of the first within an ulp or two), the toe
/// below the seam.
#[inline(always)]
fn lab_f<V: Vector>(t: V) -> V {
    let seam = V::splat((24.0 / 116.0) * (24.0 / 116.0) * (24.0 / 116.0));
    let above = t.gt(seam);
    let safe = V::select(above, t, V::splat(1.0));
    let mut y = exp2(log2(safe) * V::splat(1.0 / 3.0));
    let y3 = y * y * y;
    let two = V::splat(2.0);
    y = y * ((y3 + two * safe) / (two * y3 + safe));
    V::select(
        above,
        y,
        V::splat(841.0 / 108.0) * t + V::splat(16.0 / 116.0),
    )
}

#[inline(always)]
fn lab<V: Vector>(to_xyz: &Matrix3, rgb: [V; 3]) -> [V; 3] {
    let [x, y, z] = apply(to_xyz, rgb);
    let [xn, yn, zn] = super::d65_white();
    let (fx, fy, fz) = (
        lab_f(x / V::splat(xn)),
        lab_f(y / V::splat(yn)),
        lab_f(z / V::splat(zn)),
    );
    [
        V::splat(116.0) * fy - V::splat(16.0),
        V::splat(500.0) * (fx - fy),
        V::splat(200.0) * (fy - fz),
    ]
}

/// `sin r / r = Σ (-u)^k / (2k + 1)!` and `cos r = Σ (-u)^k / (2k)!` in
/// `u = r²`, k from 8 down to 0.
const SIN_SERIES: [f64; 9] = [
    1.0 / 355_687_428_096_000.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 39_916_800.0,
    1.0 / 362_880.0,
    -1.0 / 5_040.0,
    1.0 / 120.0,
    -1.0 / 6.0,
    1.0,
];
const COS_SERIES: [f64; 9] = [
    1.0 / 20_922_789_888_000.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 479_001_600.0,
    -1.0 / 3_628_800.0,
    1.0 / 40_320.0,
    -1.0 / 720.0,
    1.0 / 24.0,
    -1.0 / 2.0,
    1.0,
];

/// `(sin x°, cos x°)` for `|x| < 2^40`: reduced by exact quarter turns in
/// degrees (`r = x - 90 q`, `|r| <= 45`), then Taylor series on
/// `|r π/180| <= π/4` to the 17th and 16th powers (remainders below 1e-16).
#[inline(always)]
fn sin_cos_degrees<V: Vector>(x: V) -> (V, V) {
    let q = round(x * V::splat(1.0 / 90.0));
    let r = (x - q * V::splat(90.0)) * V::splat(std::f64::consts::PI / 180.0);
    let u = r * r;
    let (mut s, mut c) = (V::splat(SIN_SERIES[0]), V::splat(COS_SERIES[0]));
    for (&sk, &ck) in SIN_SERIES[1..].iter().zip(&COS_SERIES[1..]) {
        s = s * u + V::splat(sk);
        c = c * u + V::splat(ck);
    }
    let s = s * r;
    // The quarter turn q mod 4 rotates (sin, cos).
    let quarter = q - V::splat(4.0) * floor(q * V::splat(0.25));
    let odd = quarter.equals(V::splat(1.0)) | quarter.equals(V::splat(3.0));
    let (sin, cos) = (V::select(odd, c, s), V::select(odd, s, c));
    let sin_negative = quarter.ge(V::splat(2.0));
    let cos_negative = quarter.equals(V::splat(1.0)) | quarter.equals(V::splat(2.0));
    (
        V::select(sin_negative, -sin, sin),
        V::select(cos_negative, -cos, cos),
    )
}

/// A hue in degrees in [0, 360), 0 without chroma: the scalar `hue_degrees`.
#[inline(always)]
fn hue<V: Vector>(b: V, a: V) -> V {
    let zero = V::splat(0.0);
    let degrees = atan2(b, a) * V::splat(180.0f64 / std::f64::consts::PI);
    let degrees = V::select(degrees.lt(zero), degrees + V::splat(360.0), degrees);
    V::select(b.equals(zero) & a.equals(zero), zero, degrees)
}

/// `x^7` by multiplications.
#[inline(always)]
fn pow7<V: Vector>(x: V) -> V {
    let x2 = x * x;
    x2 * x2 * x2 * x
}

/// [`super::ciede2000`] on lanes.
#[inline(always)]
fn ciede2000<V: Vector>([l1, a1, b1]: [V; 3], [l2, a2, b2]: [V; 3]) -> V {
    let (zero, one, two, half) = (V::splat(0.0), V::splat(1.0), V::splat(2.0), V::splat(0.5));
    let (d180, d360) = (V::splat(180.0), V::splat(360.0));
    let c25 = V::splat(C25_7);
    let c_bar = ((a1 * a1 + b1 * b1).sqrt() + (a2 * a2 + b2 * b2).sqrt()) / two;
    let c_bar7 = pow7(c_bar);
    let g = half * (one - (c_bar7 / (c_bar7 + c25)).sqrt());
    let (ap1, ap2) = ((one + g) * a1, (one + g) * a2);
    let (cp1, cp2) = ((ap1 * ap1 + b1 * b1).sqrt(), (ap2 * ap2 + b2 * b2).sqrt());
    let (hp1, hp2) = (hue(b1, ap1), hue(b2, ap2));
    let (dl, dc) = (l2 - l1, cp2 - cp1);
    let product = cp1 * cp2;
    let colourless = product.equals(zero);
    let dh = hp2 - hp1;
    let within = dh.le(d180) & dh.ge(-d180);
    let dh = V::select(
        colourless,
        zero,
        V::select(within, dh, V::select(dh.gt(d180), dh - d360, dh + d360)),
    );
    let d_big_h = two * product.sqrt() * sin_cos_degrees(dh * half).0;
    let l_bar = (l1 + l2) / two;
    let cp_bar = (cp1 + cp2) / two;
    let sum = hp1 + hp2;
    let spread = hp1 - hp2;
    let near = spread.le(d180) & spread.ge(-d180);
    let h_bar = V::select(
        colourless,
        sum,
        V::select(
            near,
            sum / two,
            V::select(sum.lt(d360), (sum + d360) / two, (sum - d360) / two),
        ),
    );
    let t = hue_weight(h_bar);
    let w = (h_bar - V::splat(275.0)) / V::splat(25.0);
    let d_theta = V::splat(30.0) * exp2(-(w * w) * V::splat(std::f64::consts::LOG2_E));
    let cp_bar7 = pow7(cp_bar);
    let r_c = two * (cp_bar7 / (cp_bar7 + c25)).sqrt();
    let l50 = (l_bar - V::splat(50.0)) * (l_bar - V::splat(50.0));
    let s_l = one + V::splat(0.015) * l50 / (V::splat(20.0) + l50).sqrt();
    let s_c = one + V::splat(0.045) * cp_bar;
    let s_h = one + V::splat(0.015) * cp_bar * t;
    let r_t = -(sin_cos_degrees(two * d_theta).0) * r_c;
    let (l, c, h) = (dl / s_l, dc / s_c, d_big_h / s_h);
    let sum = l * l + c * c + h * h + r_t * c * h;
    V::select(sum.gt(zero), sum, zero).sqrt()
}

/// [`super::hue_weight`] on lanes.
#[inline(always)]
fn hue_weight<V: Vector>(h: V) -> V {
    let (s1, c1) = sin_cos_degrees(h);
    let (one, two, three, four) = (V::splat(1.0), V::splat(2.0), V::splat(3.0), V::splat(4.0));
    let (s2, c2) = (two * s1 * c1, two * c1 * c1 - one);
    let (s3, c3) = (s1 * (three - four * s1 * s1), c1 * (four * c1 * c1 - three));
    let (s4, c4) = (two * s2 * c2, two * c2 * c2 - one);
    let (sin30, cos30) = 30f64.to_radians().sin_cos();
    let (sin6, cos6) = 6f64.to_radians().sin_cos();
    let (sin63, cos63) = 63f64.to_radians().sin_cos();
    let (sin30, cos30, sin6, cos6, sin63, cos63) = (
        V::splat(sin30),
        V::splat(cos30),
        V::splat(sin6),
        V::splat(cos6),
        V::splat(sin63),
        V::splat(cos63),
    );
    one - V::splat(0.17) * (c1 * cos30 + s1 * sin30)
        + V::splat(0.24) * c2
        + V::splat(0.32) * (c3 * cos6 - s3 * sin6)
        - V::splat(0.20) * (c4 * cos63 + s4 * sin63)
}

/// PQ's inverse EOTF of `y = L / 10000` (y >= 0) on lanes: the crate's
/// `pq_encode`.
#[inline(always)]
fn pq_encode<V: Vector>(y: V) -> V {
    let yp = pow(y, V::splat(PQ_M1));
    let ratio = (V::splat(PQ_C1) + V::splat(PQ_C2) * yp) / (V::splat(PQ_C3) * yp + V::splat(1.0));
    pow(ratio, V::splat(PQ_M2))
}

/// [`super::ictcp`] on lanes.
#[inline(always)]
fn ictcp<V: Vector>(rgb: [V; 3]) -> [V; 3] {
    let [l, m, s] = apply(&RGB_TO_LMS, rgb);
    let peak = V::splat(1.0 / PQ_PEAK_NITS);
    // Lanes of RGB >= 0 give LMS >= 0 (the matrix is positive).
    apply(
        &LMS_TO_ICTCP,
        [
            pq_encode(l * peak),
            pq_encode(m * peak),
            pq_encode(s * peak),
        ],
    )
}

/// [`super::delta_e_itp`] on lanes.
#[inline(always)]
fn itp<V: Vector>([i1, t1, p1]: [V; 3], [i2, t2, p2]: [V; 3]) -> V {
    let half = V::splat(0.5);
    let (di, dt, dp) = (i2 - i1, half * t2 - half * t1, p2 - p1);
    V::splat(720.0) * (di * di + dt * dt + dp * dp).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colour::spaces;
    use crate::lanes::for_each_isa;
    use crate::test_rng::XorShift;

    /// Random display-linear pairs, with greys, black, the toe and equal pairs.
    fn pairs(rng: &mut XorShift, scale: f64, n: usize) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let mut a = Vec::new();
        let mut b = Vec::new();
        for i in 0..n {
            let mut colour = || [0, 1, 2].map(|_| (rng.signed_unit() * 0.5 + 0.5).powi(3) * scale);
            let x = colour();
            let y = match i % 5 {
                0 => x,
                1 => [x[0]; 3],
                2 => x.map(|c| c * 1.001 + 1e-4 * scale),
                _ => colour(),
            };
            a.push(if i % 7 == 0 { [x[1]; 3] } else { x });
            b.push(if i % 11 == 0 { [0.0; 3] } else { y });
        }
        (a, b)
    }

    #[test]
    fn lanes_are_the_scalar_differences() {
        let mut rng = XorShift::new(20261224);
        let p3 = spaces::DISPLAY_P3.to_xyz();
        let srgb = spaces::REC709.to_xyz();
        for (metric, scale) in [(Metric::Ciede2000, 1.0), (Metric::Itp, PQ_PEAK_NITS)] {
            let (a, b) = pairs(&mut rng, scale, 20_003);
            let scalar: Vec<f64> = a
                .iter()
                .zip(&b)
                .map(|(&x, &y)| {
                    metric.difference(metric.coordinates(&srgb, x), metric.coordinates(&p3, y))
                })
                .collect();
            let pairs = Pairs {
                metric,
                to_xyz_a: &srgb,
                to_xyz_b: &p3,
                a: &a,
                b: &b,
            };
            for (isa, lanes) in for_each_isa(|isa| {
                let mut out = vec![f64::NAN; a.len()];
                differences_on(isa, &pairs, &mut out);
                out
            }) {
                // A grey's a* and b* are roundings (1e-14 or so, whichever
                // path computes them), and CIEDE2000's 2 sqrt(C1' C2') turns
                // them into up to ~1e-7 against a saturated colour: such
                // pairs are held to 1e-6, the others as below.
                let grey = |c: [f64; 3]| c[0] == c[1] && c[1] == c[2];
                let (mut worst, mut worst_grey) = (0.0f64, 0.0f64);
                for (i, (l, s)) in lanes.iter().zip(&scalar).enumerate() {
                    let e = (l - s).abs() / s.max(1.0);
                    if grey(a[i]) || grey(b[i]) {
                        worst_grey = worst_grey.max(e);
                    } else {
                        worst = worst.max(e);
                    }
                }
                // ITP's PQ raises to 78.84: the lanes' pow (1e-16 relative
                // per unit of |e log2 x|) leaves ~1e-10 of 720 ΔE ITP.
                let bound = if metric == Metric::Itp { 1e-9 } else { 1e-12 };
                assert!(worst < bound, "{metric:?} {isa:?}: {worst:e}");
                assert!(
                    worst_grey < 1e-6,
                    "{metric:?} {isa:?}: greys {worst_grey:e}"
                );
                assert!(lanes.iter().all(|d| d.is_finite() && *d >= 0.0));
            }
        }
    }

    #[test]
    fn sin_cos_in_degrees_are_libms() {
        struct Angles<'a>(&'a [f64]);
        impl LaneKernel for Angles<'_> {
            type Output = Vec<(f64, f64)>;
            #[inline(always)]
            fn run<V: Vector>(self) -> Vec<(f64, f64)> {
                let mut out = Vec::new();
                for chunk in self.0.chunks(V::N) {
                    let (s, c) =
                        sin_cos_degrees(V::from_fn(|i| chunk.get(i).copied().unwrap_or(0.0)));
                    out.extend((0..chunk.len()).map(|i| (s.lane(i), c.lane(i))));
                }
                out
            }
        }
        let angles: Vec<f64> = (-7200..=7200)
            .map(|i| f64::from(i) * 0.1 + 0.0123)
            .collect();
        for (isa, got) in for_each_isa(|isa| dispatch(isa, Angles(&angles))) {
            for (&x, (s, c)) in angles.iter().zip(got) {
                // The reference reduced exactly in degrees first
                // (`rem_euclid` of these is exact): its radians carry one
                // small rounding, not the 1e-15 of a radian near 4π.
                let (es, ec) = x.rem_euclid(360.0).to_radians().sin_cos();
                assert!(
                    (s - es).abs() < 2e-15 && (c - ec).abs() < 2e-15,
                    "{isa:?} {x}: {s} {c}"
                );
            }
        }
    }
}
