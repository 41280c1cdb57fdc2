//! The simplified Hellwig 2022 colour appearance model of ACES 2.0: its
//! parameters per set of primaries, RGB to JMh and back, and the small f32
//! matrix helpers its setup shares with the rest of the transform.

use super::{
    CAM16, CAM_NL_OFFSET, CAM_NL_SCALE, F3, HUE_LIMIT, J_SCALE, L_A, M33, PI, REFERENCE_LUMINANCE,
    SURROUND, Y_B,
};
use crate::colour::spaces::{self, Primaries};

#[inline]
pub(super) fn lerpf(a: f32, b: f32, z: f32) -> f32 {
    (b - a) * z + a
}

#[inline]
pub(super) fn mul_v(v: F3, m: &M33) -> F3 {
    [
        v[0] * m[0] + v[1] * m[1] + v[2] * m[2],
        v[0] * m[3] + v[1] * m[4] + v[2] * m[5],
        v[0] * m[6] + v[1] * m[7] + v[2] * m[8],
    ]
}

pub(super) fn mul_m(a: &M33, b: &M33) -> M33 {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
        }
    }
    out
}

pub(super) fn diagonal(s: F3) -> M33 {
    [s[0], 0.0, 0.0, 0.0, s[1], 0.0, 0.0, 0.0, s[2]]
}

pub(super) fn to_f32(m: &spaces::Matrix3) -> M33 {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = m[i][j] as f32;
        }
    }
    out
}

pub(super) fn to_f64(m: &M33) -> spaces::Matrix3 {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = f64::from(m[3 * i + j]);
        }
    }
    out
}

/// OCIO inverts a float matrix in double and rounds the result once.
pub(super) fn invert(m: &M33) -> M33 {
    to_f32(&spaces::inverse(&to_f64(m)))
}

pub(super) fn rgb_to_xyz(p: &Primaries) -> M33 {
    to_f32(&p.to_xyz())
}

pub(super) fn xyz_to_rgb(p: &Primaries) -> M33 {
    to_f32(&p.from_xyz())
}

/// The primaries as the fixed function receives them: each chromaticity
/// through f32 (its parameters are floats).
pub(super) fn through_f32(p: &Primaries) -> Primaries {
    let r = |[x, y]: [f64; 2]| [f64::from(x as f32), f64::from(y as f32)];
    Primaries {
        red: r(p.red),
        green: r(p.green),
        blue: r(p.blue),
        white: r(p.white),
    }
}

#[inline]
pub(super) fn to_radians(v: f32) -> f32 {
    PI * v / 180.0
}

#[inline]
pub(super) fn from_radians_unwrapped(v: f32) -> f32 {
    let y = 180.0 * v / PI;
    if y < 0.0 {
        y + HUE_LIMIT
    } else {
        y
    }
}

#[derive(Clone, Copy, Debug)]
pub(super) struct JMhParams {
    pub(super) rgb_to_cam16_c: M33,
    pub(super) cam16_c_to_rgb: M33,
    pub(super) cone_response_to_aab: M33,
    pub(super) aab_to_cone_response: M33,
    pub(super) f_l_n: f32,
    pub(super) cz: f32,
    pub(super) inv_cz: f32,
    pub(super) a_w_j: f32,
    pub(super) inv_a_w_j: f32,
}

#[inline]
pub(super) fn compress_cone(rc: f32) -> f32 {
    let f_l_y = rc.powf(0.42);
    f_l_y / (CAM_NL_OFFSET + f_l_y)
}

#[inline]
pub(super) fn decompress_cone(ra: f32) -> f32 {
    let ra_lim = ra.min(0.99);
    let f_l_y = (CAM_NL_OFFSET * ra_lim) / (1.0 - ra_lim);
    f_l_y.powf(1.0 / 0.42)
}

#[inline]
pub(super) fn compress_cone_signed(v: f32) -> f32 {
    compress_cone(v.abs()).copysign(v)
}

#[inline]
pub(super) fn decompress_cone_signed(v: f32) -> f32 {
    decompress_cone(v.abs()).copysign(v)
}

#[inline]
pub(super) fn achromatic_to_j(a: f32, cz: f32) -> f32 {
    J_SCALE * a.powf(cz)
}

#[inline]
pub(super) fn j_to_achromatic(j: f32, inv_cz: f32) -> f32 {
    (j * (1.0 / J_SCALE)).powf(inv_cz)
}

#[inline]
pub(super) fn a_to_y(a: f32, p: &JMhParams) -> f32 {
    decompress_cone(p.a_w_j * a) / p.f_l_n
}

#[inline]
pub(super) fn y_to_j_abs(abs_y: f32, p: &JMhParams) -> f32 {
    let ra = compress_cone(abs_y * p.f_l_n);
    achromatic_to_j(ra * p.inv_a_w_j, p.cz)
}

pub(super) fn y_to_j(y: f32, p: &JMhParams) -> f32 {
    y_to_j_abs(y.abs(), p).copysign(y)
}

#[inline]
pub(super) fn rgb_to_aab(rgb: F3, p: &JMhParams) -> F3 {
    let m = mul_v(rgb, &p.rgb_to_cam16_c);
    let a = m.map(compress_cone_signed);
    mul_v(a, &p.cone_response_to_aab)
}

#[inline]
pub(super) fn aab_to_jmh(aab: F3, p: &JMhParams) -> F3 {
    if aab[0] <= 0.0 {
        return [0.0; 3];
    }
    let j = achromatic_to_j(aab[0], p.cz);
    let m = (aab[1] * aab[1] + aab[2] * aab[2]).sqrt();
    let h = from_radians_unwrapped(aab[2].atan2(aab[1]));
    [j, m, h]
}

pub(super) fn rgb_to_jmh(rgb: F3, p: &JMhParams) -> F3 {
    aab_to_jmh(rgb_to_aab(rgb, p), p)
}

#[inline]
pub(super) fn jmh_to_aab_trig(jmh: F3, cos_hr: f32, sin_hr: f32, p: &JMhParams) -> F3 {
    [
        j_to_achromatic(jmh[0], p.inv_cz),
        jmh[1] * cos_hr,
        jmh[1] * sin_hr,
    ]
}

#[inline]
pub(super) fn aab_to_rgb(aab: F3, p: &JMhParams) -> F3 {
    let a = mul_v(aab, &p.aab_to_cone_response);
    let m = a.map(decompress_cone_signed);
    mul_v(m, &p.cam16_c_to_rgb)
}

pub(super) fn jmh_to_rgb(jmh: F3, p: &JMhParams) -> F3 {
    let hr = to_radians(jmh[2]);
    aab_to_rgb(jmh_to_aab_trig(jmh, hr.cos(), hr.sin(), p), p)
}

pub(super) fn model_gamma() -> f32 {
    SURROUND[1] * (1.48 + (Y_B / REFERENCE_LUMINANCE).sqrt())
}

pub(super) fn init_jmh_params(prims: &Primaries) -> JMhParams {
    let base_cone_response_to_aab: M33 = [
        2.0,
        1.0,
        1.0 / 20.0,
        1.0,
        -12.0 / 11.0,
        1.0 / 11.0,
        1.0 / 9.0,
        1.0 / 9.0,
        -2.0 / 9.0,
    ];
    let matrix_16 = xyz_to_rgb(&CAM16);
    let rgb_to_xyz_m = rgb_to_xyz(prims);
    let xyz_w = mul_v([REFERENCE_LUMINANCE; 3], &rgb_to_xyz_m);
    let y_w = xyz_w[1];
    let rgb_w = mul_v(xyz_w, &matrix_16);

    let k = 1.0 / (5.0 * L_A + 1.0);
    let k4 = k * k * k * k;
    let f_l = 0.2 * k4 * (5.0 * L_A) + 0.1 * (1.0 - k4).powf(2.0) * (5.0 * L_A).powf(1.0 / 3.0);
    let f_l_n = f_l / REFERENCE_LUMINANCE;
    let cz = model_gamma();
    let inv_cz = 1.0 / cz;

    let d_rgb = [
        f_l_n * y_w / rgb_w[0],
        f_l_n * y_w / rgb_w[1],
        f_l_n * y_w / rgb_w[2],
    ];
    let rgb_wc = [
        d_rgb[0] * rgb_w[0],
        d_rgb[1] * rgb_w[1],
        d_rgb[2] * rgb_w[2],
    ];
    let rgb_aw = rgb_wc.map(compress_cone_signed);

    let cone_response_to_aab = mul_m(&diagonal([CAM_NL_SCALE; 3]), &base_cone_response_to_aab);
    let a_w = cone_response_to_aab[0] * rgb_aw[0]
        + cone_response_to_aab[1] * rgb_aw[1]
        + cone_response_to_aab[2] * rgb_aw[2];
    let a_w_j = compress_cone(f_l);
    let inv_a_w_j = 1.0 / a_w_j;

    // RGB to CAM16 in f32 as OCIO multiplies its float matrices, the
    // adaptation's D folded in.
    let rgb_to_rgb = mul_m(&xyz_to_rgb(&CAM16), &rgb_to_xyz_m);
    let rgb_to_cam16 = mul_m(&rgb_to_rgb, &diagonal([REFERENCE_LUMINANCE; 3]));
    let rgb_to_cam16_c = mul_m(&diagonal(d_rgb), &rgb_to_cam16);
    let cam16_c_to_rgb = invert(&rgb_to_cam16_c);

    let s = 43.0 * SURROUND[2];
    let c = &cone_response_to_aab;
    let cone_to_aab: M33 = [
        c[0] / a_w,
        c[1] / a_w,
        c[2] / a_w,
        c[3] * s,
        c[4] * s,
        c[5] * s,
        c[6] * s,
        c[7] * s,
        c[8] * s,
    ];
    JMhParams {
        rgb_to_cam16_c,
        cam16_c_to_rgb,
        cone_response_to_aab: cone_to_aab,
        aab_to_cone_response: invert(&cone_to_aab),
        f_l_n,
        cz,
        inv_cz,
        a_w_j,
        inv_a_w_j,
    }
}
