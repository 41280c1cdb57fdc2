//! The ACES 2.0 Output Transform (forward), as OpenColorIO 2.6 computes its
//! built-in `ACES-OUTPUT - ACES2065-1_to_CIE-XYZ-D65 - …_2.0` transforms.
//!
//! The algorithm is the Academy's (the reference CTL and its technical
//! documentation): ACES2065-1 into JMh of the simplified Hellwig 2022 colour
//! appearance model, the Daniele tonescale on the achromatic response, chroma
//! compression towards the tonescaled lightness, gamut compression towards the
//! limiting gamut's hull along lines aimed at a lightness-dependent focus, and
//! back from JMh to the limiting primaries. It is written here in f32, in the
//! order of operations of OpenColorIO's CPU renderer (`ops/fixedfunction/ACES2`
//! and `FixedFunctionOpCPU.cpp`, BSD-3-Clause): tables of the limiting gamut's
//! cusp (360 hues plus wrap entries, with the corner hues of the limiting and
//! reach gamuts sampled exactly), the reach gamut's M at the limit J, the upper
//! hull's gamma per hue found by bisection, so that the display values agree
//! with OCIO's to the rounding of f32 (a code differs only where a value sits
//! on a rounding tie), which is what contract 7.1 holds the answers to.
//!
//! Units: input ACES2065-1 linear, 1.0 = 100 cd/m² for the tonescale's 18 %
//! grey anchor; output linear in the limiting primaries, 1.0 = 100 cd/m²,
//! clamped to [0, peak / 100].

use std::sync::OnceLock;

use super::spaces::{self, Primaries};

mod baked;
mod lanes;
pub use lanes::{elementary_functions_batch, encode_batch, Precision};

type F3 = [f32; 3];
/// Row-major: `out[i] = sum_j m[3 i + j] * v[j]`.
type M33 = [f32; 9];

/// ACES AP0 (ACES2065-1), with the ACES white.
pub const ACES_AP0: Primaries = Primaries {
    red: [0.7347, 0.2653],
    green: [0.0, 1.0],
    blue: [0.0001, -0.0770],
    white: [0.32168, 0.33767],
};

/// The model's own sharpened cone primaries (CAM16's, as xy).
const CAM16: Primaries = Primaries {
    red: [0.8336, 0.1735],
    green: [2.3854, -1.4659],
    blue: [0.087, -0.125],
    white: [0.333, 0.333],
};

/// OCIO's `3.14159265358979f`, which rounds to the f32 nearest π.
const PI: f32 = std::f32::consts::PI;
const HUE_LIMIT: f32 = 360.0;

const REFERENCE_LUMINANCE: f32 = 100.0;
const L_A: f32 = 100.0;
const Y_B: f32 = 20.0;
/// Dim surround: F, c, N_c.
const SURROUND: F3 = [0.9, 0.59, 0.9];
const J_SCALE: f32 = 100.0;
const CAM_NL_Y_REFERENCE: f32 = 100.0;
const CAM_NL_OFFSET: f32 = 0.2713 * CAM_NL_Y_REFERENCE;
const CAM_NL_SCALE: f32 = 4.0 * CAM_NL_Y_REFERENCE;

const CHROMA_COMPRESS: f32 = 2.4;
const CHROMA_COMPRESS_FACT: f32 = 3.3;
const CHROMA_EXPAND: f32 = 1.3;
const CHROMA_EXPAND_FACT: f32 = 0.69;
const CHROMA_EXPAND_THR: f32 = 0.5;

const SMOOTH_CUSPS: f32 = 0.12;
const SMOOTH_M: f32 = 0.27;
const CUSP_MID_BLEND: f32 = 1.3;
const FOCUS_GAIN_BLEND: f32 = 0.3;
const FOCUS_DISTANCE: f32 = 1.35;
const FOCUS_DISTANCE_SCALING: f32 = 1.75;
const COMPRESSION_THRESHOLD: f32 = 0.75;

const GAMMA_MINIMUM: f32 = 0.0;
const GAMMA_MAXIMUM: f32 = 5.0;
const GAMMA_SEARCH_STEP: f32 = 0.4;
const GAMMA_ACCURACY: f32 = 1e-5;

const CUSP_CORNER_COUNT: usize = 6;
const TOTAL_CORNER_COUNT: usize = CUSP_CORNER_COUNT + 2;
const MAX_SORTED_CORNERS: usize = 2 * CUSP_CORNER_COUNT;
const REACH_CUSP_TOLERANCE: f32 = 1e-3;
const DISPLAY_CUSP_TOLERANCE: f32 = 1e-7;

/// Hue tables: 360 nominal entries, one wrap entry below and two above.
const NOMINAL_SIZE: usize = 360;
const BASE_INDEX: usize = 1;
const TOTAL_SIZE: usize = NOMINAL_SIZE + 3;
const LOWER_WRAP_INDEX: usize = 0;
const UPPER_WRAP_INDEX: usize = BASE_INDEX + NOMINAL_SIZE;
const FIRST_NOMINAL_INDEX: usize = BASE_INDEX;
const LAST_NOMINAL_INDEX: usize = UPPER_WRAP_INDEX - 1;

type Table1 = [f32; TOTAL_SIZE];
type Table3 = [F3; TOTAL_SIZE];

/// One of the output transforms of contract 7.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Aces2Preset {
    /// `SDR-100nit-REC709_2.0`.
    Sdr100Rec709,
    /// `SDR-100nit-P3-D65_2.0`.
    Sdr100P3D65,
    /// `HDR-1000nit-REC2020_2.0`.
    Hdr1000Rec2020,
}

impl Aces2Preset {
    /// Peak luminance, cd/m².
    pub fn peak_luminance(self) -> f32 {
        match self {
            Aces2Preset::Sdr100Rec709 | Aces2Preset::Sdr100P3D65 => 100.0,
            Aces2Preset::Hdr1000Rec2020 => 1000.0,
        }
    }

    /// The limiting (and encoding) primaries.
    pub fn primaries(self) -> Primaries {
        match self {
            Aces2Preset::Sdr100Rec709 => spaces::REC709,
            Aces2Preset::Sdr100P3D65 => spaces::DISPLAY_P3,
            Aces2Preset::Hdr1000Rec2020 => spaces::REC2020,
        }
    }
}

#[inline]
fn lerpf(a: f32, b: f32, z: f32) -> f32 {
    (b - a) * z + a
}

#[inline]
fn mul_v(v: F3, m: &M33) -> F3 {
    [
        v[0] * m[0] + v[1] * m[1] + v[2] * m[2],
        v[0] * m[3] + v[1] * m[4] + v[2] * m[5],
        v[0] * m[6] + v[1] * m[7] + v[2] * m[8],
    ]
}

fn mul_m(a: &M33, b: &M33) -> M33 {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
        }
    }
    out
}

fn diagonal(s: F3) -> M33 {
    [s[0], 0.0, 0.0, 0.0, s[1], 0.0, 0.0, 0.0, s[2]]
}

fn to_f32(m: &spaces::Matrix3) -> M33 {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = m[i][j] as f32;
        }
    }
    out
}

fn to_f64(m: &M33) -> spaces::Matrix3 {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = f64::from(m[3 * i + j]);
        }
    }
    out
}

/// OCIO inverts a float matrix in double and rounds the result once.
fn invert(m: &M33) -> M33 {
    to_f32(&spaces::inverse(&to_f64(m)))
}

fn rgb_to_xyz(p: &Primaries) -> M33 {
    to_f32(&p.to_xyz())
}

fn xyz_to_rgb(p: &Primaries) -> M33 {
    to_f32(&p.from_xyz())
}

/// The primaries as the fixed function receives them: each chromaticity
/// through f32 (its parameters are floats).
fn through_f32(p: &Primaries) -> Primaries {
    let r = |[x, y]: [f64; 2]| [f64::from(x as f32), f64::from(y as f32)];
    Primaries {
        red: r(p.red),
        green: r(p.green),
        blue: r(p.blue),
        white: r(p.white),
    }
}

#[inline]
fn to_radians(v: f32) -> f32 {
    PI * v / 180.0
}

#[inline]
fn from_radians_unwrapped(v: f32) -> f32 {
    let y = 180.0 * v / PI;
    if y < 0.0 {
        y + HUE_LIMIT
    } else {
        y
    }
}

// ---------------------------------------------------------------- the model

#[derive(Clone, Copy, Debug)]
struct JMhParams {
    rgb_to_cam16_c: M33,
    cam16_c_to_rgb: M33,
    cone_response_to_aab: M33,
    aab_to_cone_response: M33,
    f_l_n: f32,
    cz: f32,
    inv_cz: f32,
    a_w_j: f32,
    inv_a_w_j: f32,
}

#[inline]
fn compress_cone(rc: f32) -> f32 {
    let f_l_y = rc.powf(0.42);
    f_l_y / (CAM_NL_OFFSET + f_l_y)
}

#[inline]
fn decompress_cone(ra: f32) -> f32 {
    let ra_lim = ra.min(0.99);
    let f_l_y = (CAM_NL_OFFSET * ra_lim) / (1.0 - ra_lim);
    f_l_y.powf(1.0 / 0.42)
}

#[inline]
fn compress_cone_signed(v: f32) -> f32 {
    compress_cone(v.abs()).copysign(v)
}

#[inline]
fn decompress_cone_signed(v: f32) -> f32 {
    decompress_cone(v.abs()).copysign(v)
}

#[inline]
fn achromatic_to_j(a: f32, cz: f32) -> f32 {
    J_SCALE * a.powf(cz)
}

#[inline]
fn j_to_achromatic(j: f32, inv_cz: f32) -> f32 {
    (j * (1.0 / J_SCALE)).powf(inv_cz)
}

#[inline]
fn a_to_y(a: f32, p: &JMhParams) -> f32 {
    decompress_cone(p.a_w_j * a) / p.f_l_n
}

#[inline]
fn y_to_j_abs(abs_y: f32, p: &JMhParams) -> f32 {
    let ra = compress_cone(abs_y * p.f_l_n);
    achromatic_to_j(ra * p.inv_a_w_j, p.cz)
}

fn y_to_j(y: f32, p: &JMhParams) -> f32 {
    y_to_j_abs(y.abs(), p).copysign(y)
}

#[inline]
fn rgb_to_aab(rgb: F3, p: &JMhParams) -> F3 {
    let m = mul_v(rgb, &p.rgb_to_cam16_c);
    let a = m.map(compress_cone_signed);
    mul_v(a, &p.cone_response_to_aab)
}

#[inline]
fn aab_to_jmh(aab: F3, p: &JMhParams) -> F3 {
    if aab[0] <= 0.0 {
        return [0.0; 3];
    }
    let j = achromatic_to_j(aab[0], p.cz);
    let m = (aab[1] * aab[1] + aab[2] * aab[2]).sqrt();
    let h = from_radians_unwrapped(aab[2].atan2(aab[1]));
    [j, m, h]
}

fn rgb_to_jmh(rgb: F3, p: &JMhParams) -> F3 {
    aab_to_jmh(rgb_to_aab(rgb, p), p)
}

#[inline]
fn jmh_to_aab_trig(jmh: F3, cos_hr: f32, sin_hr: f32, p: &JMhParams) -> F3 {
    [
        j_to_achromatic(jmh[0], p.inv_cz),
        jmh[1] * cos_hr,
        jmh[1] * sin_hr,
    ]
}

#[inline]
fn aab_to_rgb(aab: F3, p: &JMhParams) -> F3 {
    let a = mul_v(aab, &p.aab_to_cone_response);
    let m = a.map(decompress_cone_signed);
    mul_v(m, &p.cam16_c_to_rgb)
}

fn jmh_to_rgb(jmh: F3, p: &JMhParams) -> F3 {
    let hr = to_radians(jmh[2]);
    aab_to_rgb(jmh_to_aab_trig(jmh, hr.cos(), hr.sin(), p), p)
}

fn model_gamma() -> f32 {
    SURROUND[1] * (1.48 + (Y_B / REFERENCE_LUMINANCE).sqrt())
}

fn init_jmh_params(prims: &Primaries) -> JMhParams {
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

// ---------------------------------------------------------------- tonescale

#[derive(Clone, Copy, Debug)]
struct ToneScale {
    n: f32,
    n_r: f32,
    g: f32,
    t_1: f32,
    c_t: f32,
    s_2: f32,
    m_2: f32,
    forward_limit: f32,
    log_peak: f32,
}

fn init_tonescale(peak: f32) -> ToneScale {
    let n = peak;
    let n_r = 100.0f32;
    let g = 1.15f32;
    let c = 0.18f32;
    let c_d = 10.013f32;
    let w_g = 0.14f32;
    let t_1 = 0.04f32;
    let r_hit_min = 128.0f32;
    let r_hit_max = 896.0f32;

    let r_hit = r_hit_min + (r_hit_max - r_hit_min) * ((n / n_r).ln() / (10000.0f32 / 100.0).ln());
    let m_0 = n / n_r;
    let m_1 = 0.5 * (m_0 + (m_0 * (m_0 + 4.0 * t_1)).sqrt());
    let u = ((r_hit / m_1) / ((r_hit / m_1) + 1.0)).powf(g);
    let m = m_1 / u;
    let w_i = (n / 100.0).ln() / 2.0f32.ln();
    let c_t = c_d / n_r * (1.0 + w_i * w_g);
    let g_ip = 0.5 * (c_t + (c_t * (c_t + 4.0 * t_1)).sqrt());
    let g_ipp2 = -(m_1 * (g_ip / m).powf(1.0 / g)) / ((g_ip / m).powf(1.0 / g) - 1.0);
    let w_2 = c / g_ipp2;
    let s_2 = w_2 * m_1 * REFERENCE_LUMINANCE;
    let u_2 = ((r_hit / m_1) / ((r_hit / m_1) + w_2)).powf(g);
    let m_2 = m_1 / u_2;
    ToneScale {
        n,
        n_r,
        g,
        t_1,
        c_t,
        s_2,
        m_2,
        forward_limit: 8.0 * r_hit,
        log_peak: (n / n_r).log10(),
    }
}

#[inline]
fn aces_tonescale(y_in: f32, t: &ToneScale) -> f32 {
    let f = t.m_2 * (y_in / (y_in + t.s_2)).powf(t.g);
    // max: no negative output, and 0 where f + t_1 would divide 0 by 0.
    (f * f / (f + t.t_1)).max(0.0) * t.n_r
}

#[inline]
fn tonescale_a_to_j(a: f32, p: &JMhParams, t: &ToneScale) -> f32 {
    let y_out = aces_tonescale(a_to_y(a, p), t);
    y_to_j_abs(y_out, p).copysign(a)
}

// ---------------------------------------------------------------- chroma compression

#[derive(Clone, Copy, Debug)]
struct ChromaCompress {
    sat: f32,
    sat_thr: f32,
    compr: f32,
    scale: f32,
}

fn init_chroma_compress(peak: f32, t: &ToneScale) -> ChromaCompress {
    ChromaCompress {
        compr: CHROMA_COMPRESS + (CHROMA_COMPRESS * CHROMA_COMPRESS_FACT) * t.log_peak,
        sat: (CHROMA_EXPAND - (CHROMA_EXPAND * CHROMA_EXPAND_FACT) * t.log_peak).max(0.2),
        sat_thr: CHROMA_EXPAND_THR / t.n,
        scale: (0.03379 * peak).powf(0.30596) - 0.45135,
    }
}

#[inline]
fn chroma_compress_norm(cos_hr1: f32, sin_hr1: f32, scale: f32) -> f32 {
    let cos_hr2 = 2.0 * cos_hr1 * cos_hr1 - 1.0;
    let sin_hr2 = 2.0 * cos_hr1 * sin_hr1;
    let cos_hr3 = 4.0 * cos_hr1 * cos_hr1 * cos_hr1 - 3.0 * cos_hr1;
    let sin_hr3 = 3.0 * sin_hr1 - 4.0 * sin_hr1 * sin_hr1 * sin_hr1;
    let m = 11.34072 * cos_hr1
        + 16.46899 * cos_hr2
        + 7.88380 * cos_hr3
        + 14.66441 * sin_hr1
        + -6.37224 * sin_hr2
        + 9.19364 * sin_hr3
        + 77.12896;
    m * scale
}

#[inline]
fn toe_fwd(x: f32, limit: f32, k1_in: f32, k2_in: f32) -> f32 {
    if x > limit {
        return x;
    }
    let k2 = k2_in.max(0.001);
    let k1 = (k1_in * k1_in + k2 * k2).sqrt();
    let k3 = (limit + k1) / (limit + k2);
    let minus_b = k3 * x - k1;
    let minus_ac = k2 * k3 * x;
    0.5 * (minus_b + (minus_b * minus_b + 4.0 * minus_ac).sqrt())
}

#[derive(Clone, Copy, Debug)]
struct Resolved {
    limit_j_max: f32,
    model_gamma_inv: f32,
    reach_max_m: f32,
}

#[inline]
fn chroma_compress_fwd(jmh: F3, j_ts: f32, m_norm: f32, r: &Resolved, c: &ChromaCompress) -> F3 {
    let [j, m, h] = jmh;
    let mut m_cp = m;
    if m != 0.0 {
        let nj = j_ts / r.limit_j_max;
        let snj = (1.0 - nj).max(0.0);
        let limit = nj.powf(r.model_gamma_inv) * r.reach_max_m / m_norm;
        m_cp = m * (j_ts / j).powf(r.model_gamma_inv);
        m_cp /= m_norm;
        m_cp = limit
            - toe_fwd(
                limit - m_cp,
                limit - 0.001,
                snj * c.sat,
                (nj * nj + c.sat_thr).sqrt(),
            );
        m_cp = toe_fwd(m_cp, limit, nj * c.compr, snj);
        m_cp *= m_norm;
    }
    [j_ts, m_cp, h]
}

// ---------------------------------------------------------------- gamut compression

#[derive(Clone, Debug)]
struct GamutCompress {
    mid_j: f32,
    focus_dist: f32,
    lower_hull_gamma_inv: f32,
    search_range: [i32; 2],
    hue_table: Table1,
    cusp_table: Table3,
}

#[derive(Clone, Copy, Debug)]
struct HueParams {
    gamma_bottom_inv: f32,
    jm_cusp: [f32; 2],
    gamma_top_inv: f32,
    focus_j: f32,
    analytical_threshold: f32,
}

#[inline]
fn hue_position(wrapped_hue: f32) -> usize {
    // hue_limit is the table's size: the position is the hue's integer part.
    wrapped_hue as u32 as usize
}

fn lookup_hue_interval(h: f32, hues: &Table1, range: [i32; 2]) -> usize {
    let mut i = FIRST_NOMINAL_INDEX + hue_position(h);
    let mut lo = (LOWER_WRAP_INDEX as i32).max(i as i32 + range[0]) as usize;
    let mut hi = (UPPER_WRAP_INDEX as i32).min(i as i32 + range[1]) as usize;
    while lo + 1 < hi {
        if h > hues[i] {
            lo = i;
        } else {
            hi = i;
        }
        i = (lo + hi) / 2;
    }
    hi.max(1)
}

fn reach_m_from_table(h: f32, table: &Table1) -> f32 {
    let base = hue_position(h);
    let t = h - base as f32;
    let lo = base + FIRST_NOMINAL_INDEX;
    lerpf(table[lo], table[lo + 1], t)
}

#[inline]
fn get_focus_gain(j: f32, analytical_threshold: f32, limit_j_max: f32, focus_dist: f32) -> f32 {
    let mut gain = limit_j_max * focus_dist;
    if j > analytical_threshold {
        let mut adjustment =
            ((limit_j_max - analytical_threshold) / (limit_j_max - j).max(0.0001)).log10();
        adjustment = adjustment * adjustment + 1.0;
        gain *= adjustment;
    }
    gain
}

#[inline]
fn solve_j_intersect(j: f32, m: f32, focus_j: f32, max_j: f32, slope_gain: f32) -> f32 {
    let m_scaled = m / slope_gain;
    let a = m_scaled / focus_j;
    if j < focus_j {
        let b = 1.0 - m_scaled;
        let c = -j;
        let det = b * b - 4.0 * a * c;
        -2.0 * c / (b + det.sqrt())
    } else {
        let b = -(1.0 + m_scaled + max_j * a);
        let c = max_j * m_scaled + j;
        let det = b * b - 4.0 * a * c;
        -2.0 * c / (b - det.sqrt())
    }
}

#[inline]
fn smin_scaled(a: f32, b: f32, scale_reference: f32) -> f32 {
    let s = SMOOTH_CUSPS * scale_reference;
    let h = (s - (a - b).abs()).max(0.0) / s;
    a.min(b) - h * h * h * s * (1.0 / 6.0)
}

#[inline]
fn compression_vector_slope(
    intersect_j: f32,
    focus_j: f32,
    limit_j_max: f32,
    slope_gain: f32,
) -> f32 {
    let direction = if intersect_j < focus_j {
        intersect_j
    } else {
        limit_j_max - intersect_j
    };
    direction * (intersect_j - focus_j) / (focus_j * slope_gain)
}

#[inline]
fn line_boundary_intersection_m(
    j_axis_intersect: f32,
    slope: f32,
    inv_gamma: f32,
    j_max: f32,
    m_max: f32,
    j_reference: f32,
) -> f32 {
    let normalised = j_axis_intersect / j_reference;
    let shifted = j_reference * normalised.powf(inv_gamma);
    shifted * m_max / (j_max - slope * m_max)
}

#[inline]
fn gamut_boundary_intersection(
    jm_cusp: [f32; 2],
    j_max: f32,
    gamma_top_inv: f32,
    gamma_bottom_inv: f32,
    j_intersect_source: f32,
    slope: f32,
    j_intersect_cusp: f32,
) -> f32 {
    let lower = line_boundary_intersection_m(
        j_intersect_source,
        slope,
        gamma_bottom_inv,
        jm_cusp[0],
        jm_cusp[1],
        j_intersect_cusp,
    );
    let upper = line_boundary_intersection_m(
        j_max - j_intersect_source,
        -slope,
        gamma_top_inv,
        j_max - jm_cusp[0],
        jm_cusp[1],
        j_max - j_intersect_cusp,
    );
    smin_scaled(lower, upper, jm_cusp[1])
}

#[inline]
fn remap_m(m: f32, gamut_boundary_m: f32, reach_boundary_m: f32) -> f32 {
    let proportion = (gamut_boundary_m / reach_boundary_m).max(COMPRESSION_THRESHOLD);
    let threshold = proportion * gamut_boundary_m;
    if m <= threshold || proportion >= 1.0 {
        return m;
    }
    let m_offset = m - threshold;
    let gamut_offset = gamut_boundary_m - threshold;
    let reach_offset = reach_boundary_m - threshold;
    let scale = reach_offset / ((reach_offset / gamut_offset) - 1.0);
    let nd = m_offset / scale;
    threshold + scale * nd / (1.0 + nd)
}

#[inline]
fn compute_focus_j(cusp_j: f32, mid_j: f32, limit_j_max: f32) -> f32 {
    lerpf(
        cusp_j,
        mid_j,
        (CUSP_MID_BLEND - cusp_j / limit_j_max).min(1.0),
    )
}

#[inline]
fn hue_params(hue: f32, r: &Resolved, g: &GamutCompress) -> HueParams {
    let hi = lookup_hue_interval(hue, &g.hue_table, g.search_range);
    let t = (hue - g.hue_table[hi - 1]) / (g.hue_table[hi] - g.hue_table[hi - 1]);
    let (lo_c, hi_c) = (g.cusp_table[hi - 1], g.cusp_table[hi]);
    let cusp = [
        lerpf(lo_c[0], hi_c[0], t),
        lerpf(lo_c[1], hi_c[1], t),
        lerpf(lo_c[2], hi_c[2], t),
    ];
    HueParams {
        gamma_bottom_inv: g.lower_hull_gamma_inv,
        jm_cusp: [cusp[0], cusp[1]],
        gamma_top_inv: cusp[2],
        focus_j: compute_focus_j(cusp[0], g.mid_j, r.limit_j_max),
        analytical_threshold: lerpf(cusp[0], r.limit_j_max, FOCUS_GAIN_BLEND),
    }
}

#[inline]
fn compress_gamut(jmh: F3, jx: f32, r: &Resolved, g: &GamutCompress, hp: &HueParams) -> F3 {
    let [j, m, h] = jmh;
    let slope_gain = get_focus_gain(jx, hp.analytical_threshold, r.limit_j_max, g.focus_dist);
    let j_intersect_source = solve_j_intersect(j, m, hp.focus_j, r.limit_j_max, slope_gain);
    let gamut_slope =
        compression_vector_slope(j_intersect_source, hp.focus_j, r.limit_j_max, slope_gain);
    let j_intersect_cusp = solve_j_intersect(
        hp.jm_cusp[0],
        hp.jm_cusp[1],
        hp.focus_j,
        r.limit_j_max,
        slope_gain,
    );
    let gamut_boundary_m = gamut_boundary_intersection(
        hp.jm_cusp,
        r.limit_j_max,
        hp.gamma_top_inv,
        hp.gamma_bottom_inv,
        j_intersect_source,
        gamut_slope,
        j_intersect_cusp,
    );
    if gamut_boundary_m <= 0.0 {
        return [j, 0.0, h];
    }
    let reach_boundary_m = line_boundary_intersection_m(
        j_intersect_source,
        gamut_slope,
        r.model_gamma_inv,
        r.limit_j_max,
        r.reach_max_m,
        r.limit_j_max,
    );
    let remapped = remap_m(m, gamut_boundary_m, reach_boundary_m);
    [j_intersect_source + remapped * gamut_slope, remapped, h]
}

#[inline]
fn gamut_compress_fwd(jmh: F3, r: &Resolved, g: &GamutCompress) -> F3 {
    let [j, m, h] = jmh;
    // Guards of the reference: no negative lightness, and M only compressed
    // where there is chroma below the limit's lightness (0 maps to itself).
    if j <= 0.0 {
        return [0.0, 0.0, h];
    }
    if m <= 0.0 || j > r.limit_j_max {
        return [j, 0.0, h];
    }
    let hp = hue_params(h, r, g);
    compress_gamut(jmh, j, r, g, &hp)
}

// ---------------------------------------------------------------- tables

fn unit_cube_corner(corner: usize) -> F3 {
    // R, Y, G, C, B, M: hues rotate in order.
    let on = |k: usize| {
        if (corner + k) % CUSP_CORNER_COUNT < 3 {
            1.0
        } else {
            0.0
        }
    };
    [on(1), on(5), on(3)]
}

/// Rotates six corners so the lowest hue is at [1], copies the ends to make
/// a cycle, and wraps the end hues out of [0, 360) to keep them monotone.
fn cycle(temp: &[F3; CUSP_CORNER_COUNT], min_index: usize) -> [F3; TOTAL_CORNER_COUNT] {
    let mut out = [[0.0; 3]; TOTAL_CORNER_COUNT];
    for i in 0..CUSP_CORNER_COUNT {
        out[i + 1] = temp[(i + min_index) % CUSP_CORNER_COUNT];
    }
    out[0] = out[CUSP_CORNER_COUNT];
    out[CUSP_CORNER_COUNT + 1] = out[1];
    out[0][2] -= HUE_LIMIT;
    out[CUSP_CORNER_COUNT + 1][2] += HUE_LIMIT;
    out
}

fn limiting_cusp_corners(
    p: &JMhParams,
    peak: f32,
) -> ([F3; TOTAL_CORNER_COUNT], [F3; TOTAL_CORNER_COUNT]) {
    let mut rgb = [[0.0; 3]; CUSP_CORNER_COUNT];
    let mut jmh = [[0.0; 3]; CUSP_CORNER_COUNT];
    let mut min_index = 0;
    for i in 0..CUSP_CORNER_COUNT {
        rgb[i] = unit_cube_corner(i).map(|v| peak / REFERENCE_LUMINANCE * v);
        jmh[i] = rgb_to_jmh(rgb[i], p);
        if jmh[i][2] < jmh[min_index][2] {
            min_index = i;
        }
    }
    let mut rgb_cycle = [[0.0; 3]; TOTAL_CORNER_COUNT];
    for i in 0..CUSP_CORNER_COUNT {
        rgb_cycle[i + 1] = rgb[(i + min_index) % CUSP_CORNER_COUNT];
    }
    rgb_cycle[0] = rgb_cycle[CUSP_CORNER_COUNT];
    rgb_cycle[CUSP_CORNER_COUNT + 1] = rgb_cycle[1];
    (rgb_cycle, cycle(&jmh, min_index))
}

fn reach_corners(p: &JMhParams, limit_j: f32, maximum_source: f32) -> [F3; TOTAL_CORNER_COUNT] {
    let mut jmh = [[0.0; 3]; CUSP_CORNER_COUNT];
    let limit_a = j_to_achromatic(limit_j, p.inv_cz);
    let mut min_index = 0;
    for i in 0..CUSP_CORNER_COUNT {
        let v = unit_cube_corner(i);
        let (mut lower, mut upper) = (0.0f32, maximum_source);
        while upper - lower > REACH_CUSP_TOLERANCE {
            let test = (lower + upper) / 2.0;
            let a = rgb_to_aab(v.map(|c| test * c), p)[0];
            if a < limit_a {
                lower = test;
            } else {
                upper = test;
            }
            if a == limit_a {
                break;
            }
        }
        jmh[i] = rgb_to_jmh(v.map(|c| upper * c), p);
        if jmh[i][2] < jmh[min_index][2] {
            min_index = i;
        }
    }
    cycle(&jmh, min_index)
}

fn sorted_cube_hues(
    reach: &[F3; TOTAL_CORNER_COUNT],
    display: &[F3; TOTAL_CORNER_COUNT],
) -> ([f32; MAX_SORTED_CORNERS], usize) {
    let mut sorted = [0.0; MAX_SORTED_CORNERS];
    let (mut idx, mut ri, mut di) = (0, 1, 1);
    while ri < CUSP_CORNER_COUNT + 1 || di < CUSP_CORNER_COUNT + 1 {
        let (rh, dh) = (reach[ri][2], display[di][2]);
        if rh == dh {
            sorted[idx] = rh;
            ri += 1;
            di += 1;
        } else if rh < dh {
            sorted[idx] = rh;
            ri += 1;
        } else {
            sorted[idx] = dh;
            di += 1;
        }
        idx += 1;
    }
    (sorted, idx)
}

fn hue_sample_interval(samples: usize, lower: f32, upper: f32, table: &mut Table1, base: usize) {
    let delta = (upper - lower) / samples as f32;
    for i in 0..samples {
        table[base + i] = lower + i as f32 * delta;
    }
}

fn build_hue_table(sorted: &[f32; MAX_SORTED_CORNERS], unique: usize) -> Table1 {
    let mut table = [0.0; TOTAL_SIZE];
    let ideal_spacing = NOMINAL_SIZE as f32 / HUE_LIMIT;
    let mut samples_count = [0usize; 2 * CUSP_CORNER_COUNT + 2];
    let mut last_idx = usize::MAX;
    let mut min_index = if sorted[0] == 0.0 { 0 } else { 1 };
    for hue_idx in 0..unique {
        let mut nominal = ((sorted[hue_idx] * ideal_spacing).round() as u32 as usize)
            .max(min_index)
            .min(NOMINAL_SIZE - 1);
        if last_idx == nominal {
            // Unsigned arithmetic, as OCIO's.
            if hue_idx > 1
                && samples_count[hue_idx - 2] != samples_count[hue_idx - 1].wrapping_sub(1)
            {
                samples_count[hue_idx - 1] = samples_count[hue_idx - 1].wrapping_sub(1);
            } else {
                nominal += 1;
            }
        }
        samples_count[hue_idx] = nominal.min(NOMINAL_SIZE - 1);
        last_idx = nominal;
        min_index = nominal;
    }
    let mut total = 0;
    let mut i = 0;
    hue_sample_interval(samples_count[0], 0.0, sorted[0], &mut table, total + 1);
    total += samples_count[0];
    i += 1;
    while i != unique {
        let samples = samples_count[i] - samples_count[i - 1];
        hue_sample_interval(samples, sorted[i - 1], sorted[i], &mut table, total + 1);
        total += samples;
        i += 1;
    }
    hue_sample_interval(
        NOMINAL_SIZE - total,
        sorted[i - 1],
        HUE_LIMIT,
        &mut table,
        total + 1,
    );
    table[LOWER_WRAP_INDEX] = table[LAST_NOMINAL_INDEX] - HUE_LIMIT;
    table[UPPER_WRAP_INDEX] = table[FIRST_NOMINAL_INDEX] + HUE_LIMIT;
    table[UPPER_WRAP_INDEX + 1] = table[FIRST_NOMINAL_INDEX + 1] + HUE_LIMIT;
    table
}

fn display_cusp_for_hue(
    hue: f32,
    rgb_corners: &[F3; TOTAL_CORNER_COUNT],
    jmh_corners: &[F3; TOTAL_CORNER_COUNT],
    p: &JMhParams,
    previous: &mut [f32; 2],
) -> [f32; 2] {
    let mut upper_corner = 1;
    for (i, corner) in jmh_corners.iter().enumerate().skip(1) {
        if corner[2] > hue {
            upper_corner = i;
            break;
        }
    }
    let lower_corner = upper_corner - 1;
    if jmh_corners[lower_corner][2] == hue {
        return [jmh_corners[lower_corner][0], jmh_corners[lower_corner][1]];
    }
    let (cusp_lower, cusp_upper) = (rgb_corners[lower_corner], rgb_corners[upper_corner]);
    let lerp3 = |t: f32| {
        [
            lerpf(cusp_lower[0], cusp_upper[0], t),
            lerpf(cusp_lower[1], cusp_upper[1], t),
            lerpf(cusp_lower[2], cusp_upper[2], t),
        ]
    };
    let mut lower_t = if upper_corner as f32 == previous[0] {
        previous[1]
    } else {
        0.0
    };
    let mut upper_t = 1.0f32;
    while upper_t - lower_t > DISPLAY_CUSP_TOLERANCE {
        let sample_t = (lower_t + upper_t) / 2.0;
        let jmh = rgb_to_jmh(lerp3(sample_t), p);
        if jmh[2] < jmh_corners[lower_corner][2] {
            upper_t = sample_t;
        } else if jmh[2] >= jmh_corners[upper_corner][2] {
            lower_t = sample_t;
        } else if jmh[2] > hue {
            upper_t = sample_t;
        } else {
            lower_t = sample_t;
        }
    }
    let sample_t = (lower_t + upper_t) / 2.0;
    let jmh = rgb_to_jmh(lerp3(sample_t), p);
    *previous = [upper_corner as f32, sample_t];
    [jmh[0], jmh[1]]
}

fn build_cusp_table(
    hue_table: &Table1,
    rgb_corners: &[F3; TOTAL_CORNER_COUNT],
    jmh_corners: &[F3; TOTAL_CORNER_COUNT],
    p: &JMhParams,
) -> Table3 {
    let mut previous = [0.0f32; 2];
    let mut table = [[0.0; 3]; TOTAL_SIZE];
    for i in FIRST_NOMINAL_INDEX..UPPER_WRAP_INDEX {
        let hue = hue_table[i];
        let jm = display_cusp_for_hue(hue, rgb_corners, jmh_corners, p, &mut previous);
        table[i] = [jm[0], jm[1] * (1.0 + SMOOTH_M * SMOOTH_CUSPS), hue];
    }
    let wrap = |table: &mut Table3, to: usize, from: usize| {
        table[to][0] = table[from][0];
        table[to][1] = table[from][1];
        table[to][2] = hue_table[to];
    };
    wrap(&mut table, LOWER_WRAP_INDEX, LAST_NOMINAL_INDEX);
    wrap(&mut table, UPPER_WRAP_INDEX, FIRST_NOMINAL_INDEX);
    wrap(&mut table, UPPER_WRAP_INDEX + 1, FIRST_NOMINAL_INDEX + 1);
    table
}

fn make_reach_m_table(p: &JMhParams, limit_j_max: f32) -> Table1 {
    let mut table = [0.0; TOTAL_SIZE];
    let below_zero = |rgb: F3| rgb[0] < 0.0 || rgb[1] < 0.0 || rgb[2] < 0.0;
    for i in 0..NOMINAL_SIZE {
        let hue = i as f32;
        let search_range = 50.0f32;
        let search_maximum = 1300.0f32;
        let mut low = 0.0f32;
        let mut high = low + search_range;
        let mut outside = false;
        while !outside && high < search_maximum {
            outside = below_zero(jmh_to_rgb([limit_j_max, high, hue], p));
            if !outside {
                low = high;
                high += search_range;
            }
        }
        while high - low > 1e-2 {
            let sample = (high + low) / 2.0;
            if below_zero(jmh_to_rgb([limit_j_max, sample, hue], p)) {
                high = sample;
            } else {
                low = sample;
            }
        }
        table[i + BASE_INDEX] = high;
    }
    table[LOWER_WRAP_INDEX] = table[LAST_NOMINAL_INDEX];
    table[UPPER_WRAP_INDEX] = table[FIRST_NOMINAL_INDEX];
    table[UPPER_WRAP_INDEX + 1] = table[FIRST_NOMINAL_INDEX + 1];
    table
}

fn hue_search_range(cusp_table: &Table3) -> [i32; 2] {
    let mut range = [0i32, 1i32];
    for (i, entry) in cusp_table
        .iter()
        .enumerate()
        .take(UPPER_WRAP_INDEX)
        .skip(FIRST_NOMINAL_INDEX)
    {
        let pos = FIRST_NOMINAL_INDEX + hue_position(entry[2]);
        let delta = i as i32 - pos as i32;
        range[0] = range[0].min(delta);
        range[1] = range[1].max(delta + 1);
    }
    range
}

#[allow(clippy::too_many_arguments)]
fn make_upper_hull_gamma(
    hue_table: &Table1,
    cusp_table: &mut Table3,
    peak: f32,
    limit_j_max: f32,
    mid_j: f32,
    focus_dist: f32,
    lower_hull_gamma_inv: f32,
    limit: &JMhParams,
) {
    const TEST_POSITIONS: [f32; 5] = [0.01, 0.1, 0.5, 0.8, 0.99];
    let luminance_limit = peak / REFERENCE_LUMINANCE;
    for i in FIRST_NOMINAL_INDEX..UPPER_WRAP_INDEX {
        let hue = hue_table[i];
        let jm_cusp = [cusp_table[i][0], cusp_table[i][1]];
        let analytical_threshold = lerpf(jm_cusp[0], limit_j_max, FOCUS_GAIN_BLEND);
        let focus_j = compute_focus_j(jm_cusp[0], mid_j, limit_j_max);
        // (J, J_intersect_source, slope, J_intersect_cusp) per test position.
        let data = TEST_POSITIONS.map(|position| {
            let test_j = lerpf(jm_cusp[0], limit_j_max, position);
            let gain = get_focus_gain(test_j, analytical_threshold, limit_j_max, focus_dist);
            let source = solve_j_intersect(test_j, jm_cusp[1], focus_j, limit_j_max, gain);
            (
                source,
                compression_vector_slope(source, focus_j, limit_j_max, gain),
                solve_j_intersect(jm_cusp[0], jm_cusp[1], focus_j, limit_j_max, gain),
            )
        });
        let fits = |gamma: f32| {
            let top_inv = 1.0 / gamma;
            data.iter().all(|&(source, slope, cusp_j)| {
                let m = gamut_boundary_intersection(
                    jm_cusp,
                    limit_j_max,
                    top_inv,
                    lower_hull_gamma_inv,
                    source,
                    slope,
                    cusp_j,
                );
                let j = source + slope * m;
                let rgb = jmh_to_rgb([j, m, hue], limit);
                rgb[0] > luminance_limit || rgb[1] > luminance_limit || rgb[2] > luminance_limit
            })
        };
        let mut low = GAMMA_MINIMUM;
        let mut high = low + GAMMA_SEARCH_STEP;
        let mut outside = false;
        while !outside && high < GAMMA_MAXIMUM {
            if fits(high) {
                outside = true;
            } else {
                low = high;
                high += GAMMA_SEARCH_STEP;
            }
        }
        while high - low > GAMMA_ACCURACY {
            let test = (high + low) / 2.0;
            if fits(test) {
                high = test;
            } else {
                low = test;
            }
        }
        cusp_table[i][2] = 1.0 / high;
    }
    cusp_table[LOWER_WRAP_INDEX][2] = cusp_table[LAST_NOMINAL_INDEX][2];
    cusp_table[UPPER_WRAP_INDEX][2] = cusp_table[FIRST_NOMINAL_INDEX][2];
    cusp_table[UPPER_WRAP_INDEX + 1][2] = cusp_table[FIRST_NOMINAL_INDEX + 1][2];
}

// ---------------------------------------------------------------- the tables

/// The tables a preset's searches find: the hue samples, the limiting
/// gamut's cusp (J, M) and upper-hull gamma per hue, the reach gamut's M at
/// the limit J per degree, the hue search's window.
#[derive(Clone, Debug)]
struct Tables {
    hue_table: Table1,
    cusp_table: Table3,
    reach_m_table: Table1,
    search_range: [i32; 2],
}

impl Tables {
    /// Every value's bits, in a fixed order (what `baked.rs` stores).
    #[cfg(test)]
    fn to_bits(&self) -> (Vec<u32>, [i32; 2]) {
        let mut bits: Vec<u32> = self.hue_table.iter().map(|v| v.to_bits()).collect();
        bits.extend(self.cusp_table.iter().flatten().map(|v| v.to_bits()));
        bits.extend(self.reach_m_table.iter().map(|v| v.to_bits()));
        (bits, self.search_range)
    }

    /// [`Tables::to_bits`] undone.
    fn from_bits(bits: &[u32; BAKED_LEN], search_range: [i32; 2]) -> Tables {
        let f = |i: usize| f32::from_bits(bits[i]);
        Tables {
            hue_table: std::array::from_fn(f),
            cusp_table: std::array::from_fn(|i| std::array::from_fn(|c| f(TOTAL_SIZE + 3 * i + c))),
            reach_m_table: std::array::from_fn(|i| f(4 * TOTAL_SIZE + i)),
            search_range,
        }
    }
}

/// How many f32 a preset's [`Tables`] hold.
const BAKED_LEN: usize = 5 * TOTAL_SIZE;

/// What the searches of a preset's tables take.
struct TableSetup<'a> {
    peak: f32,
    p_out: &'a JMhParams,
    tonescale: &'a ToneScale,
    limit_j_max: f32,
    mid_j: f32,
    focus_dist: f32,
    lower_hull_gamma_inv: f32,
}

impl TableSetup<'_> {
    /// The searches, as OCIO runs them when it builds the processor.
    fn search(&self) -> Tables {
        let reach = init_jmh_params(&spaces::ACES_AP1);
        let reach_m_table = make_reach_m_table(&reach, self.limit_j_max);
        let reach_jmh = reach_corners(&reach, self.limit_j_max, self.tonescale.forward_limit);
        let (limiting_rgb, limiting_jmh) = limiting_cusp_corners(self.p_out, self.peak);
        let (sorted, unique) = sorted_cube_hues(&reach_jmh, &limiting_jmh);
        let hue_table = build_hue_table(&sorted, unique);
        let mut cusp_table = build_cusp_table(&hue_table, &limiting_rgb, &limiting_jmh, self.p_out);
        let search_range = hue_search_range(&cusp_table);
        make_upper_hull_gamma(
            &hue_table,
            &mut cusp_table,
            self.peak,
            self.limit_j_max,
            self.mid_j,
            self.focus_dist,
            self.lower_hull_gamma_inv,
            self.p_out,
        );
        Tables {
            hue_table,
            cusp_table,
            reach_m_table,
            search_range,
        }
    }
}

// ---------------------------------------------------------------- the transform

/// The forward output transform of one preset, its tables built once.
#[derive(Clone, Debug)]
pub struct Aces2 {
    p_in: JMhParams,
    p_out: JMhParams,
    tonescale: ToneScale,
    limit_j_max: f32,
    model_gamma_inv: f32,
    reach_m_table: Table1,
    chroma: ChromaCompress,
    gamut: GamutCompress,
    /// AP0 to AP1 and back, no adaptation (the same white): the input clamp
    /// of the built-in transform happens in AP1.
    ap0_to_ap1: M33,
    ap1_to_ap0: M33,
    /// The AP1 clamp's top, `8 (128 + 768 log(peak / 100) / log(100))`.
    upper_bound: f32,
    /// The output clamp's top, `peak / 100`.
    peak_norm: f32,
}

impl Aces2 {
    /// The transform of `preset` with its tables as baked into the binary
    /// (`baked.rs`, what [`Aces2::build`] finds, bit for bit: a test
    /// rebuilds them). Microseconds, where the searches take milliseconds.
    pub fn new(preset: Aces2Preset) -> Aces2 {
        Aces2::with_tables(preset, |_| baked::tables(preset))
    }

    /// The transform of `preset`, its tables found by their searches
    /// (bisections over 360 hues: ~25 M instructions, some 8 ms, per preset).
    pub fn build(preset: Aces2Preset) -> Aces2 {
        Aces2::with_tables(preset, |setup| setup.search())
    }

    fn with_tables(preset: Aces2Preset, tables: impl FnOnce(&TableSetup) -> Tables) -> Aces2 {
        let peak = preset.peak_luminance();
        let limiting = through_f32(&preset.primaries());
        let p_in = init_jmh_params(&ACES_AP0);
        let p_out = init_jmh_params(&limiting);
        let tonescale = init_tonescale(peak);
        let limit_j_max = y_to_j(peak, &p_in);
        let model_gamma_inv = 1.0 / model_gamma();
        let chroma = init_chroma_compress(peak, &tonescale);

        let mid_j = y_to_j(tonescale.c_t * REFERENCE_LUMINANCE, &p_in);
        let focus_dist =
            FOCUS_DISTANCE + FOCUS_DISTANCE * FOCUS_DISTANCE_SCALING * tonescale.log_peak;
        let lower_hull_gamma_inv = 1.0 / (1.14 + 0.07 * tonescale.log_peak);
        let Tables {
            hue_table,
            cusp_table,
            reach_m_table,
            search_range,
        } = tables(&TableSetup {
            peak,
            p_out: &p_out,
            tonescale: &tonescale,
            limit_j_max,
            mid_j,
            focus_dist,
            lower_hull_gamma_inv,
        });
        let ap0_to_ap1 = to_f32(&spaces::rgb_to_rgb(&ACES_AP0, &spaces::ACES_AP1));
        let ap1_to_ap0 = to_f32(&spaces::inverse(&spaces::rgb_to_rgb(
            &ACES_AP0,
            &spaces::ACES_AP1,
        )));
        Aces2 {
            p_in,
            p_out,
            tonescale,
            limit_j_max,
            model_gamma_inv,
            reach_m_table,
            chroma,
            gamut: GamutCompress {
                mid_j,
                focus_dist,
                lower_hull_gamma_inv,
                search_range,
                hue_table,
                cusp_table,
            },
            ap0_to_ap1,
            ap1_to_ap0,
            upper_bound: 8.0 * (128.0 + 768.0 * ((peak / 100.0).ln() / 100.0f32.ln())),
            peak_norm: peak / 100.0,
        }
    }

    /// The tables this transform holds.
    #[cfg(test)]
    fn tables(&self) -> Tables {
        Tables {
            hue_table: self.gamut.hue_table,
            cusp_table: self.gamut.cusp_table,
            reach_m_table: self.reach_m_table,
            search_range: self.gamut.search_range,
        }
    }

    /// ACES2065-1 to display-linear RGB in the preset's primaries, 1.0 =
    /// 100 cd/m², in [0, peak / 100]. NaN-free: the input clamp in AP1 maps
    /// NaN and negatives to 0 and caps the top, as OCIO's range op does.
    pub fn apply(&self, ap0: [f32; 3]) -> [f32; 3] {
        // The built-in transform's input clamp: into AP1, clamp, back.
        let ap1 = mul_v(ap0, &self.ap0_to_ap1).map(|v| clamp(v, 0.0, self.upper_bound));
        let rgb_in = mul_v(ap1, &self.ap1_to_ap0);

        let aab = rgb_to_aab(rgb_in, &self.p_in);
        let jmh = aab_to_jmh(aab, &self.p_in);
        let resolved = Resolved {
            limit_j_max: self.limit_j_max,
            model_gamma_inv: self.model_gamma_inv,
            reach_max_m: reach_m_from_table(jmh[2], &self.reach_m_table),
        };
        let h_rad = to_radians(jmh[2]);
        let (cos_hr, sin_hr) = (h_rad.cos(), h_rad.sin());
        let m_norm = chroma_compress_norm(cos_hr, sin_hr, self.chroma.scale);
        let j_ts = tonescale_a_to_j(aab[0], &self.p_in, &self.tonescale);
        let tonemapped = chroma_compress_fwd(jmh, j_ts, m_norm, &resolved, &self.chroma);
        let compressed = gamut_compress_fwd(tonemapped, &resolved, &self.gamut);
        let aab_out = jmh_to_aab_trig(compressed, cos_hr, sin_hr, &self.p_out);
        let rgb = aab_to_rgb(aab_out, &self.p_out);
        rgb.map(|v| clamp(v, 0.0, self.peak_norm))
    }
}

// ---------------------------------------------------------------- display encodings

/// OpenColorIO's `ssePower` (SSE.h): `exp2(e * log2(x))` with its degree-5
/// log2 and degree-4 exp2 minimax polynomials (about 15 bits of mantissa),
/// 0 for `x <= 0`. OCIO's default CPU processor (OPTIMIZATION_DEFAULT
/// includes FAST_LOG_EXP_POW) evaluates the display curves with it, so the
/// answer reproduces it operation for operation, in f32, rather than the
/// exact curve that it approximates to ~1e-5.
fn ocio_power(x: f32, e: f32) -> f32 {
    if x.is_nan() || x <= 0.0 {
        return 0.0;
    }
    e_exp2(e * e_log2(x))
}

// OCIO's coefficients verbatim (doubles rounded to f32, as `(float)` does).
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
fn e_log2(x: f32) -> f32 {
    let bits = x.to_bits();
    let mantissa = f32::from_bits((bits & !0x7F80_0000) | 0x3F80_0000);
    let mut l =
        4.487361286440374006195e-2_f64 as f32 * mantissa + (-4.165637071209677112635e-1_f64 as f32);
    l = l * mantissa + 1.631148826119436277100_f64 as f32;
    l = l * mantissa + (-3.550793018041176193407_f64 as f32);
    l = l * mantissa + 5.091710879305474367557_f64 as f32;
    l = l * mantissa + (-2.800364054395965731506_f64 as f32);
    let exponent = ((bits & 0x7F80_0000) >> 23) as i32 - 127;
    l + exponent as f32
}

#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
fn e_exp2(x: f32) -> f32 {
    if x < -126.0 {
        return 0.0;
    }
    if x >= 128.0 {
        return f32::INFINITY;
    }
    // floor by truncation, one lower for negatives (as cvttps and the mask).
    let floor = x as i32 - i32::from(x < 0.0);
    let zf = f32::from_bits(((floor + 127) as u32) << 23);
    let fraction = x - floor as f32;
    let mut m =
        1.353416792833547468620e-2_f64 as f32 * fraction + 5.201146058412685018921e-2_f64 as f32;
    m = m * fraction + 2.414427569091865207710e-1_f64 as f32;
    m = m * fraction + 6.930038344665415134202e-1_f64 as f32;
    m = m * fraction + 1.000002593370603213644_f64 as f32;
    zf * m
}

/// `DISPLAY - CIE-XYZ-D65_to_sRGB` and `…_to_DisplayP3`'s curve: the inverse
/// moncurve of gamma 2.4, offset 0.055, with OCIO's f32 parameters.
pub fn ocio_srgb_encode(v: f32) -> f32 {
    let (break_point, slope) = srgb_parameters();
    if v > break_point {
        ocio_power(v, SRGB_INVERSE_GAMMA) * SRGB_SCALE - SRGB_OFFSET
    } else {
        v * slope
    }
}

/// The sRGB curve's constants as OCIO's f32 code holds them.
const SRGB_INVERSE_GAMMA: f32 = (1.0 / 2.4f64) as f32;
const SRGB_SCALE: f32 = (1.0 + 0.055f64) as f32;
const SRGB_OFFSET: f32 = 0.055f64 as f32;

/// The inverse moncurve's break point and slope (ComputeParamsRev, in f64
/// then f32), once per process rather than two `pow`s each per channel.
fn srgb_parameters() -> (f32, f32) {
    const GAMMA: f64 = 2.4;
    const OFFSET: f64 = 0.055;
    static PARAMETERS: OnceLock<(f32, f32)> = OnceLock::new();
    *PARAMETERS.get_or_init(|| {
        (
            (OFFSET * GAMMA / ((GAMMA - 1.0) * (1.0 + OFFSET))).powf(GAMMA) as f32,
            (((GAMMA - 1.0) / OFFSET).powf(GAMMA - 1.0) * ((1.0 + OFFSET) / GAMMA).powf(GAMMA))
                as f32,
        )
    })
}

/// `DISPLAY - CIE-XYZ-D65_to_REC.2100-PQ`'s curve as OCIO's packages build
/// it (with OCIO_LUT_SUPPORT): ST 2084 of `v` in units of 100 cd/m²,
/// tabulated in f64 at every half-float input and interpolated linearly
/// between the two halves around `v` (Lut1DRendererHalfCode), for `v >= 0`.
pub fn ocio_pq_encode(v: f32) -> f32 {
    static LUT: OnceLock<Vec<f32>> = OnceLock::new();
    let lut = LUT.get_or_init(|| {
        (0..=HALF_MAX_BITS + 1)
            .map(|bits| pq_of(half_to_f32(bits)))
            .collect()
    });
    let v = if v.is_nan() || v < 0.0 {
        0.0
    } else {
        v.min(half_to_f32(HALF_MAX_BITS))
    };
    let a = half_floor_bits(v);
    let b = if a == HALF_MAX_BITS { a } else { a + 1 };
    let (fa, fb) = (half_to_f32(a), half_to_f32(b));
    let mut fraction = (v - fa) / (fb - fa);
    if fraction.is_nan() {
        fraction = 0.0;
    }
    let (la, lb) = (lut[a as usize], lut[b as usize]);
    // OCIO's lerpf(lut[b], lut[a], 1 - fraction).
    (la - lb) * (1.0 - fraction) + lb
}

const HALF_MAX_BITS: u32 = 0x7BFF;

/// The half float of `bits` (non-negative, finite) as f32.
fn half_to_f32(bits: u32) -> f32 {
    let (exponent, mantissa) = (bits >> 10, bits & 0x3FF);
    if exponent == 0 {
        // Subnormal: mantissa * 2^-24, exact in f32.
        mantissa as f32 * f32::from_bits((127 - 24) << 23)
    } else {
        f32::from_bits(((exponent + 127 - 15) << 23) | (mantissa << 13))
    }
}

/// The bits of the largest half float <= `v` (`v` in [0, 65504]).
fn half_floor_bits(v: f32) -> u32 {
    if v < f32::from_bits((127 - 14) << 23) {
        // Below the smallest normal half: steps of 2^-24 (the scaling is exact).
        (v * f32::from_bits((127 + 24) << 23)) as u32
    } else {
        let bits = v.to_bits();
        let exponent = (bits >> 23) as i32 - 127;
        (((exponent + 15) as u32) << 10) | ((bits >> 13) & 0x3FF)
    }
}

/// OCIO's LIN_TO_PQ table entry (ST_2084::GenerateLinearToPQOps), in f64.
fn pq_of(input: f32) -> f32 {
    const M1: f64 = 0.25 * 2610.0 / 4096.0;
    const M2: f64 = 128.0 * 2523.0 / 4096.0;
    const C2: f64 = 32.0 * 2413.0 / 4096.0;
    const C3: f64 = 32.0 * 2392.0 / 4096.0;
    const C1: f64 = C3 - C2 + 1.0;
    let l = (f64::from(input) * 0.01).abs();
    let y = l.powf(M1);
    let ratpoly = (C1 + C2 * y) / (1.0 + C3 * y);
    ratpoly.max(0.0).powf(M2) as f32
}

/// OCIO's range op: NaN to the lower bound.
#[inline]
fn clamp(v: f32, lo: f32, hi: f32) -> f32 {
    if v > lo {
        v.min(hi)
    } else {
        lo
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_anchor_and_white_follow_the_tonescale() {
        // ACES 2.0 maps scene 0.18 to 10.013 cd/m² (c_d) at 100 nits peak,
        // and keeps greys achromatic.
        let t = Aces2::new(Aces2Preset::Sdr100Rec709);
        let grey = t.apply([0.18; 3]);
        for c in grey {
            assert!((c - 0.10013).abs() < 2e-4, "{grey:?}");
        }
        let black = t.apply([0.0; 3]);
        assert_eq!(black, [0.0; 3]);
        let nan = t.apply([f32::NAN, 1.0, f32::INFINITY]);
        assert!(nan.iter().all(|v| v.is_finite()), "{nan:?}");
    }

    #[test]
    fn hdr_peak_is_ten_times_sdr() {
        let t = Aces2::new(Aces2Preset::Hdr1000Rec2020);
        let top = t.apply([1e6; 3]);
        for c in top {
            assert!(c <= 10.0 && c > 9.0, "{top:?}");
        }
    }

    const PRESETS: [(Aces2Preset, &str); 3] = [
        (Aces2Preset::Sdr100Rec709, "SDR_100_REC709"),
        (Aces2Preset::Sdr100P3D65, "SDR_100_P3_D65"),
        (Aces2Preset::Hdr1000Rec2020, "HDR_1000_REC2020"),
    ];

    #[test]
    fn baked_tables_are_what_the_searches_find() {
        for (preset, name) in PRESETS {
            let found = Aces2::build(preset);
            let baked = Aces2::new(preset);
            assert!(
                found.tables().to_bits() == baked.tables().to_bits(),
                "{name}: baked.rs is stale; rewrite it with \
                 `cargo test --lib write_baked_aces2_tables -- --ignored`"
            );
        }
    }

    /// Writes `baked.rs` from the searches.
    #[test]
    #[ignore = "writes src/colour/aces2/baked.rs"]
    fn write_baked_aces2_tables() {
        use std::fmt::Write;
        let mut out = String::from(BAKED_HEADER);
        for (preset, name) in PRESETS {
            let (bits, range) = Aces2::build(preset).tables().to_bits();
            writeln!(out, "\nconst {name}_RANGE: [i32; 2] = {range:?};").unwrap();
            writeln!(
                out,
                "\n#[rustfmt::skip]\nconst {name}: [u32; BAKED_LEN] = ["
            )
            .unwrap();
            for line in bits.chunks(8) {
                let words: Vec<String> = line.iter().map(|b| format!("0x{b:08x},")).collect();
                writeln!(out, "    {}", words.join(" ")).unwrap();
            }
            out.push_str("];\n");
        }
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/src/colour/aces2/baked.rs");
        std::fs::write(path, out).expect("write baked.rs");
    }

    const BAKED_HEADER: &str = "\
//! The searched tables of each ACES 2.0 preset ([`super::Tables`]: hue
//! samples, cusps and upper-hull gammas, reach M), bit for bit what
//! [`super::Aces2::build`] finds, so that a process does not spend ~8 ms a
//! preset searching. Generated; do not edit: after a change to the
//! searches, `cargo test --lib write_baked_aces2_tables -- --ignored`
//! rewrites it, and `baked_tables_are_what_the_searches_find` fails until
//! then.

use super::{Aces2Preset, Tables, BAKED_LEN};

/// The baked tables of `preset`.
pub(super) fn tables(preset: Aces2Preset) -> Tables {
    match preset {
        Aces2Preset::Sdr100Rec709 => Tables::from_bits(&SDR_100_REC709, SDR_100_REC709_RANGE),
        Aces2Preset::Sdr100P3D65 => Tables::from_bits(&SDR_100_P3_D65, SDR_100_P3_D65_RANGE),
        Aces2Preset::Hdr1000Rec2020 => {
            Tables::from_bits(&HDR_1000_REC2020, HDR_1000_REC2020_RANGE)
        }
    }
}
";
}
