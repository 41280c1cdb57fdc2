//! Colour differences between two displayed pixels (contract 8.1): CIELAB
//! and CIEDE2000 for SDR, ICtCp and Delta E ITP (ITU-R BT.2124) for HDR.
//!
//! Written out here, in f64, as colour-science 0.4.7 writes them, because
//! palette's versions do not give the reference's values: its `Lab` takes
//! the tabulated D65 white (0.95047, 1, 1.08883), about 1e-4 from the white
//! of the chromaticity the contract names (which moves Delta E by about
//! 1e-3), and its CIEDE2000 has no `(h1' + h2' - 360) / 2` branch of the
//! mean hue (Sharma, Wu and Dalal 2005, eq. 14), so a pair whose hues
//! straddle 0 with a sum over 360 gets a mean hue 360 too high and the
//! wrong rotation term. The transfer functions are the crate's own.

mod pairs;

pub use pairs::{differences, Pairs};

use super::spaces::{apply, xy_to_xyz, Matrix3, D65};
use super::{pq_encode, PQ_PEAK_NITS};

/// Which difference a display class is measured in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Metric {
    /// SDR: CIEDE2000 of CIELAB (D65 white from its chromaticity), kL = kC = kH = 1.
    Ciede2000,
    /// HDR: Delta E ITP of ICtCp (BT.2100 PQ, 10000 cd/m²).
    Itp,
}

impl Metric {
    /// The summary's name for it.
    pub fn name(self) -> &'static str {
        match self {
            Metric::Ciede2000 => "ciede2000",
            Metric::Itp => "itp",
        }
    }

    /// The metric's coordinates of a display-linear colour: CIELAB of `rgb`
    /// through `to_xyz` (white Y = 1), or ICtCp of Rec.2020 `rgb` in cd/m².
    #[inline]
    pub fn coordinates(self, to_xyz: &Matrix3, rgb: [f64; 3]) -> [f64; 3] {
        match self {
            Metric::Ciede2000 => xyz_to_lab(apply(to_xyz, rgb)),
            Metric::Itp => ictcp(rgb),
        }
    }

    /// The difference of two colours' [`Metric::coordinates`]: symmetric,
    /// 0 for equal coordinates, finite for finite ones.
    #[inline]
    pub fn difference(self, a: [f64; 3], b: [f64; 3]) -> f64 {
        match self {
            Metric::Ciede2000 => ciede2000(a, b),
            Metric::Itp => delta_e_itp(a, b),
        }
    }
}

/// XYZ of the D65 white at Y = 1 from its chromaticity (x 0.3127,
/// y 0.3290): X = 0.95045593..., Z = 1.08905775...
pub fn d65_white() -> [f64; 3] {
    xy_to_xyz(D65)
}

/// CIELAB's `f`: the cube root above (6/29)³, the linear toe below, with
/// colour-science's constants ((24/116)³ and 841/108) so the seam falls on
/// the same inputs.
#[inline]
fn lab_f(t: f64) -> f64 {
    const SEAM: f64 = (24.0 / 116.0) * (24.0 / 116.0) * (24.0 / 116.0);
    if t > SEAM {
        cube_root(t)
    } else {
        841.0 / 108.0 * t + 16.0 / 116.0
    }
}

/// The cube root of a positive normal `t`, within 2 ulp: a third of its
/// bits (Kahan's estimate, within 4 %) and three Halley steps
/// `y (y³ + 2t) / (2y³ + t)`, each cubing the relative error (4e-2, 6e-5,
/// 2e-13, then rounding). The three channels' steps run side by side; the
/// `cbrt` and `pow` this build links are each a sixth of a comparison's time.
#[inline]
fn cube_root(t: f64) -> f64 {
    let mut y = f64::from_bits(t.to_bits() / 3 + 0x2A9F_7893_782D_A1CE);
    for _ in 0..3 {
        let y3 = y * y * y;
        y *= (y3 + 2.0 * t) / (2.0 * y3 + t);
    }
    y
}

/// CIE 1976 L*a*b* of XYZ (Y of the white = 1) with the D65 white of
/// [`d65_white`]; L* in [0, 100] for Y in [0, 1].
#[inline]
pub fn xyz_to_lab([x, y, z]: [f64; 3]) -> [f64; 3] {
    let [xn, yn, zn] = d65_white();
    let (fx, fy, fz) = (lab_f(x / xn), lab_f(y / yn), lab_f(z / zn));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// 25⁷, CIEDE2000's chroma constant.
const C25_7: f64 = 6_103_515_625.0;

/// A hue angle in degrees, [0, 360): 0 for a colour with no chroma, as
/// colour-science sets it (atan2(0, 0) is 0 anyway; the test says so).
#[inline]
fn hue_degrees(b: f64, a: f64) -> f64 {
    if b == 0.0 && a == 0.0 {
        0.0
    } else {
        b.atan2(a).to_degrees().rem_euclid(360.0)
    }
}

/// CIEDE2000's hue weighting T of the mean hue `h` (degrees):
/// 1 - 0.17 cos(h - 30°) + 0.24 cos 2h + 0.32 cos(3h + 6°) - 0.20 cos(4h - 63°),
/// from one sine and cosine of h by the multiple-angle identities (four
/// cosines cost a third of the formula; the identities agree to 1e-15).
#[inline]
fn hue_weight(h: f64) -> f64 {
    let (s1, c1) = h.to_radians().sin_cos();
    let (s2, c2) = (2.0 * s1 * c1, 2.0 * c1 * c1 - 1.0);
    let (s3, c3) = (s1 * (3.0 - 4.0 * s1 * s1), c1 * (4.0 * c1 * c1 - 3.0));
    let (s4, c4) = (2.0 * s2 * c2, 2.0 * c2 * c2 - 1.0);
    let (sin30, cos30) = 30f64.to_radians().sin_cos();
    let (sin6, cos6) = 6f64.to_radians().sin_cos();
    let (sin63, cos63) = 63f64.to_radians().sin_cos();
    1.0 - 0.17 * (c1 * cos30 + s1 * sin30) + 0.24 * c2 + 0.32 * (c3 * cos6 - s3 * sin6)
        - 0.20 * (c4 * cos63 + s4 * sin63)
}

/// CIEDE2000 of two CIELAB colours, kL = kC = kH = 1 (CIE 142-2001, with
/// Sharma, Wu and Dalal's conventions for the hue difference and mean).
pub fn ciede2000([l1, a1, b1]: [f64; 3], [l2, a2, b2]: [f64; 3]) -> f64 {
    // sqrt(a² + b²), not hypot: Lab values are far from overflow, and
    // hypot's scaling costs a tenth of the whole.
    let c_bar = ((a1 * a1 + b1 * b1).sqrt() + (a2 * a2 + b2 * b2).sqrt()) / 2.0;
    let c_bar7 = c_bar.powi(7);
    let g = 0.5 * (1.0 - (c_bar7 / (c_bar7 + C25_7)).sqrt());
    let (ap1, ap2) = ((1.0 + g) * a1, (1.0 + g) * a2);
    let (cp1, cp2) = ((ap1 * ap1 + b1 * b1).sqrt(), (ap2 * ap2 + b2 * b2).sqrt());
    let (hp1, hp2) = (hue_degrees(b1, ap1), hue_degrees(b2, ap2));
    let (dl, dc) = (l2 - l1, cp2 - cp1);
    let chroma_product = cp1 * cp2;
    let dh = hp2 - hp1;
    let dh = if chroma_product == 0.0 {
        0.0
    } else if dh.abs() <= 180.0 {
        dh
    } else if dh > 180.0 {
        dh - 360.0
    } else {
        dh + 360.0
    };
    let d_big_h = 2.0 * chroma_product.sqrt() * (dh / 2.0).to_radians().sin();
    let l_bar = (l1 + l2) / 2.0;
    let cp_bar = (cp1 + cp2) / 2.0;
    let sum = hp1 + hp2;
    let h_bar = if chroma_product == 0.0 {
        sum
    } else if (hp1 - hp2).abs() <= 180.0 {
        sum / 2.0
    } else if sum < 360.0 {
        (sum + 360.0) / 2.0
    } else {
        (sum - 360.0) / 2.0
    };
    let t = hue_weight(h_bar);
    let d_theta = 30.0 * (-((h_bar - 275.0) / 25.0).powi(2)).exp();
    let cp_bar7 = cp_bar.powi(7);
    let r_c = 2.0 * (cp_bar7 / (cp_bar7 + C25_7)).sqrt();
    let l50 = (l_bar - 50.0).powi(2);
    let s_l = 1.0 + 0.015 * l50 / (20.0 + l50).sqrt();
    let s_c = 1.0 + 0.045 * cp_bar;
    let s_h = 1.0 + 0.015 * cp_bar * t;
    let r_t = -(2.0 * d_theta).to_radians().sin() * r_c;
    let (l, c, h) = (dl / s_l, dc / s_c, d_big_h / s_h);
    // The rotation term can make the sum a rounding below 0 for a tiny
    // difference; the square root of that would be NaN.
    (l * l + c * c + h * h + r_t * c * h).max(0.0).sqrt()
}

/// BT.2100's Rec.2020 RGB to LMS, in 4096ths.
const RGB_TO_LMS: Matrix3 = [
    [1688.0 / 4096.0, 2146.0 / 4096.0, 262.0 / 4096.0],
    [683.0 / 4096.0, 2951.0 / 4096.0, 462.0 / 4096.0],
    [99.0 / 4096.0, 309.0 / 4096.0, 3688.0 / 4096.0],
];

/// BT.2100's PQ-encoded L'M'S' to ICtCp, in 4096ths.
const LMS_TO_ICTCP: Matrix3 = [
    [2048.0 / 4096.0, 2048.0 / 4096.0, 0.0],
    [6610.0 / 4096.0, -13613.0 / 4096.0, 7003.0 / 4096.0],
    [17933.0 / 4096.0, -17390.0 / 4096.0, -543.0 / 4096.0],
];

/// ICtCp (ITU-R BT.2100 PQ) of linear Rec.2020 RGB in cd/m², each at least 0
/// (PQ is of the LMS over 10000 cd/m²).
#[inline]
pub fn ictcp(rgb: [f64; 3]) -> [f64; 3] {
    let lms = apply(&RGB_TO_LMS, rgb);
    apply(&LMS_TO_ICTCP, lms.map(|c| pq_encode(c / PQ_PEAK_NITS)))
}

/// Delta E ITP (ITU-R BT.2124) of two ICtCp colours: 720 √(ΔI² + (ΔCt/2)² + ΔCp²).
#[inline]
pub fn delta_e_itp([i1, t1, p1]: [f64; 3], [i2, t2, p2]: [f64; 3]) -> f64 {
    let (di, dt, dp) = (i2 - i1, 0.5 * t2 - 0.5 * t1, p2 - p1);
    720.0 * (di * di + dt * dt + dp * dp).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sharma, Wu and Dalal's test data (Color Res. Appl. 30, 2005, table 1):
    /// pairs and their CIEDE2000 to 4 decimals, hand-copied from the paper,
    /// the seams of the hue mean among them.
    const SHARMA: [([f64; 3], [f64; 3], f64); 10] = [
        ([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485], 2.0425),
        ([50.0, -1.0, 2.0], [50.0, 0.0, 0.0], 2.3669),
        ([50.0, 2.49, -0.001], [50.0, -2.49, 0.0009], 7.1792),
        ([50.0, 2.49, -0.001], [50.0, -2.49, 0.0011], 7.2195),
        ([50.0, -0.001, 2.49], [50.0, 0.0011, -2.49], 4.7461),
        ([50.0, 2.5, 0.0], [73.0, 25.0, -18.0], 27.1492),
        ([50.0, 2.5, 0.0], [50.0, 3.1736, 0.5854], 1.0),
        (
            [60.2574, -34.0099, 36.2677],
            [60.4626, -34.1751, 39.4387],
            1.2644,
        ),
        (
            [22.7233, 20.0904, -46.694],
            [23.0331, 14.973, -42.5619],
            2.0373,
        ),
        ([2.0776, 0.0795, -1.135], [0.9033, -0.0636, -0.5514], 0.9082),
    ];

    #[test]
    fn ciede2000_gives_sharmas_values_both_ways() {
        for (a, b, expected) in SHARMA {
            assert!((ciede2000(a, b) - expected).abs() < 5e-5, "{a:?} {b:?}");
            assert_eq!(ciede2000(a, b), ciede2000(b, a), "{a:?} {b:?}");
        }
    }

    #[test]
    fn the_cube_root_is_within_two_ulp() {
        let mut t = (24.0f64 / 116.0).powi(3);
        while t < 64.0 {
            let (ours, libm) = (cube_root(t), t.cbrt());
            assert!(
                (ours - libm).abs() <= 2.0 * f64::EPSILON * libm,
                "{t}: {ours} {libm}"
            );
            t *= 1.000_37;
        }
    }

    #[test]
    fn the_hue_weight_is_the_four_cosines() {
        let cos = |degrees: f64| degrees.to_radians().cos();
        for i in 0..=7200 {
            let h = f64::from(i) * 0.1 - 180.0;
            let direct =
                1.0 - 0.17 * cos(h - 30.0) + 0.24 * cos(2.0 * h) + 0.32 * cos(3.0 * h + 6.0)
                    - 0.20 * cos(4.0 * h - 63.0);
            assert!((hue_weight(h) - direct).abs() < 1e-14, "{h}");
        }
    }

    #[test]
    fn equal_colours_differ_by_exactly_nothing() {
        for lab in [[0.0; 3], [50.0, -0.0, 0.0], [100.0, 80.0, -120.0]] {
            assert_eq!(ciede2000(lab, lab), 0.0);
        }
        let hdr = ictcp([10000.0, 0.0, 5.0]);
        assert_eq!(delta_e_itp(hdr, hdr), 0.0);
    }

    #[test]
    fn the_white_is_the_chromaticitys() {
        let [x, y, z] = d65_white();
        // x / y and (1 - x - y) / y by hand: 0.3127 / 0.3290, 0.3583 / 0.3290.
        assert!((x - 0.950_455_927_051_671_7).abs() < 1e-15);
        assert_eq!(y, 1.0);
        assert!((z - 1.089_057_750_759_878_4).abs() < 1e-15);
        let white = xyz_to_lab([x, y, z]);
        assert!(
            (white[0] - 100.0).abs() < 1e-12 && white[1].abs() < 1e-12 && white[2].abs() < 1e-12
        );
    }

    #[test]
    fn ictcp_of_black_and_of_pq_white() {
        // PQ(0) is c1^m2 = (3424/4096)^78.84375, about 7.3e-7 (not 0): every
        // channel of L'M'S' is that, so I is that and Ct, Cp are 0 (rows of
        // the second matrix sum to 4096 and 0).
        let black = ictcp([0.0; 3]);
        assert!((black[0] - pq_encode(0.0)).abs() < 1e-18);
        assert!(black[1].abs() < 1e-18 && black[2].abs() < 1e-18);
        // The rows of the first matrix sum to 4096: grey stays grey, and
        // 10000 cd/m² is PQ 1 on every cone.
        let white = ictcp([PQ_PEAK_NITS; 3]);
        assert!((white[0] - 1.0).abs() < 1e-12 && white[1].abs() < 1e-12);
    }
}
