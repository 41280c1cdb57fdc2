//! RGB colour spaces by their primaries and white points, and the 3x3 matrices
//! between them, derived in f64 from those chromaticities: never typed in as
//! rounded constants.
//!
//! The derivation is the normalised primary matrix of SMPTE RP 177 (what
//! colour-science's `normalised_primary_matrix` computes), and where the whites
//! differ a von Kries adaptation in the Bradford cone space (colour-science's
//! `matrix_chromatic_adaptation_VonKries(..., "Bradford")`). The Bradford
//! matrix below is that transform's definition (Lam 1985), not a derived value.

/// A 3x3 matrix, row-major: `out[i] = sum_j m[i][j] * in[j]`.
pub type Matrix3 = [[f64; 3]; 3];

/// An RGB space: the CIE 1931 xy chromaticities of its primaries and white.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primaries {
    /// Red primary, xy.
    pub red: [f64; 2],
    /// Green primary, xy.
    pub green: [f64; 2],
    /// Blue primary, xy.
    pub blue: [f64; 2],
    /// White point, xy.
    pub white: [f64; 2],
}

/// CIE D65 as ITU-R BT.709 and IEC 61966-2-1 round it (xy).
pub const D65: [f64; 2] = [0.3127, 0.3290];

/// ITU-R BT.709 / sRGB primaries, D65: the scene's space.
pub const REC709: Primaries = Primaries {
    red: [0.64, 0.33],
    green: [0.30, 0.60],
    blue: [0.15, 0.06],
    white: D65,
};

/// Display P3 (P3-D65): DCI-P3 primaries with the D65 white.
pub const DISPLAY_P3: Primaries = Primaries {
    red: [0.680, 0.320],
    green: [0.265, 0.690],
    blue: [0.150, 0.060],
    white: D65,
};

/// ITU-R BT.2020 (and BT.2100) primaries, D65.
pub const REC2020: Primaries = Primaries {
    red: [0.708, 0.292],
    green: [0.170, 0.797],
    blue: [0.131, 0.046],
    white: D65,
};

/// ACES AP1 (ACEScg), with the ACES white (about 6000 K).
pub const ACES_AP1: Primaries = Primaries {
    red: [0.713, 0.293],
    green: [0.165, 0.830],
    blue: [0.128, 0.044],
    white: [0.32168, 0.33767],
};

/// The Bradford cone-response matrix (XYZ to sharpened LMS).
const BRADFORD: Matrix3 = [
    [0.8951, 0.2664, -0.1614],
    [-0.7502, 1.7135, 0.0367],
    [0.0389, -0.0685, 1.0296],
];

/// `a * b`.
pub fn mul(a: &Matrix3, b: &Matrix3) -> Matrix3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    out
}

/// `m * v`.
pub fn apply(m: &Matrix3, v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// The inverse by cofactors (the matrices here are well conditioned: their
/// determinants are between 0.2 and 1.1, so cofactors lose nothing).
pub fn inverse(m: &Matrix3) -> Matrix3 {
    let c =
        |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let cof = [
        [c(1, 2, 1, 2), -c(1, 2, 0, 2), c(1, 2, 0, 1)],
        [-c(0, 2, 1, 2), c(0, 2, 0, 2), -c(0, 2, 0, 1)],
        [c(0, 1, 1, 2), -c(0, 1, 0, 2), c(0, 1, 0, 1)],
    ];
    let det = m[0][0] * cof[0][0] + m[0][1] * cof[0][1] + m[0][2] * cof[0][2];
    // The adjugate is the transposed cofactor matrix.
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = cof[j][i] / det;
        }
    }
    out
}

/// XYZ of a chromaticity at luminance 1: `(x / y, 1, (1 - x - y) / y)`.
pub fn xy_to_xyz([x, y]: [f64; 2]) -> [f64; 3] {
    [x / y, 1.0, (1.0 - x - y) / y]
}

impl Primaries {
    /// The matrix from linear RGB in these primaries to CIE XYZ, white at Y = 1.
    pub fn to_xyz(&self) -> Matrix3 {
        // Columns are the primaries' xyz (z = 1 - x - y), each scaled so that
        // RGB (1, 1, 1) lands on the white point's XYZ.
        let column = |[x, y]: [f64; 2]| [x, y, 1.0 - x - y];
        let (r, g, b) = (column(self.red), column(self.green), column(self.blue));
        let p = [[r[0], g[0], b[0]], [r[1], g[1], b[1]], [r[2], g[2], b[2]]];
        let s = apply(&inverse(&p), xy_to_xyz(self.white));
        [
            [p[0][0] * s[0], p[0][1] * s[1], p[0][2] * s[2]],
            [p[1][0] * s[0], p[1][1] * s[1], p[1][2] * s[2]],
            [p[2][0] * s[0], p[2][1] * s[1], p[2][2] * s[2]],
        ]
    }

    /// The matrix from CIE XYZ to linear RGB in these primaries.
    pub fn from_xyz(&self) -> Matrix3 {
        inverse(&self.to_xyz())
    }
}

/// Bradford adaptation of XYZ from white `from` to white `to` (xy).
pub fn bradford(from: [f64; 2], to: [f64; 2]) -> Matrix3 {
    let (lms_from, lms_to) = (
        apply(&BRADFORD, xy_to_xyz(from)),
        apply(&BRADFORD, xy_to_xyz(to)),
    );
    let mut scaled = [[0.0; 3]; 3];
    for (i, row) in scaled.iter_mut().enumerate() {
        row[i] = lms_to[i] / lms_from[i];
    }
    mul(&mul(&inverse(&BRADFORD), &scaled), &BRADFORD)
}

/// The matrix from linear RGB in `from` to linear RGB in `to`, through XYZ,
/// with a Bradford adaptation where the white points differ.
pub fn rgb_to_rgb(from: &Primaries, to: &Primaries) -> Matrix3 {
    let to_xyz = from.to_xyz();
    let adapted = if from.white == to.white {
        to_xyz
    } else {
        mul(&bradford(from.white, to.white), &to_xyz)
    };
    mul(&to.from_xyz(), &adapted)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_maps_to_white_and_back() {
        for p in [REC709, DISPLAY_P3, REC2020, ACES_AP1] {
            let white = apply(&p.to_xyz(), [1.0; 3]);
            let expected = xy_to_xyz(p.white);
            for c in 0..3 {
                assert!((white[c] - expected[c]).abs() < 1e-15, "{p:?}");
            }
            let m = mul(&p.from_xyz(), &p.to_xyz());
            for (i, row) in m.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    let id = if i == j { 1.0 } else { 0.0 };
                    assert!((v - id).abs() < 1e-15);
                }
            }
        }
    }

    #[test]
    fn the_rec709_luminance_row_is_the_published_one() {
        // ITU-R BT.709 item 3.3 (derived the same way): Y = 0.2126 R + 0.7152 G + 0.0722 B.
        let y = REC709.to_xyz()[1];
        assert!(
            (y[0] - 0.2126).abs() < 5e-5
                && (y[1] - 0.7152).abs() < 5e-5
                && (y[2] - 0.0722).abs() < 5e-5
        );
    }
}
