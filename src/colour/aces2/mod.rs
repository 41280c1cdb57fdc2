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
mod batch;
mod cam;
mod chroma;
mod gamut;
mod hues;
mod lanes;
mod tables;
mod tonescale;

pub use batch::display_batch;
pub use lanes::Precision;
pub use tables::searched_tables;

use cam::{
    aab_to_rgb, achromatic_to_j, compress_cone, from_radians_unwrapped, init_jmh_params,
    jmh_to_aab_trig, model_gamma, mul_v, rgb_to_aab, through_f32, to_f32, y_to_j, JMhParams,
};
use chroma::{
    chroma_compress_fwd, chroma_compress_norm, init_chroma_compress, ChromaCompress, Resolved,
};
use gamut::{gamut_compress_fwd, reach_m_from_table, GamutCompress};
use tables::{TableSetup, Tables};
use tonescale::{init_tonescale, tonescale_a, ToneScale};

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

    /// A display-linear value of the transform (1.0 = 100 cd/m²) as the
    /// encoding's quantiser takes it, for contract 8.2's exact encoding: SDR
    /// the value itself (display white is 1.0), HDR `L / 10000 cd/m²`
    /// (cd/m² first, then divided: the order every PQ code is defined with).
    #[inline]
    pub fn curve_input(self, v: f32) -> f64 {
        match self {
            Aces2Preset::Sdr100Rec709 | Aces2Preset::Sdr100P3D65 => f64::from(v),
            Aces2Preset::Hdr1000Rec2020 => {
                f64::from(v) * f64::from(REFERENCE_LUMINANCE) / super::PQ_PEAK_NITS
            }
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

// ---------------------------------------------------------------- the transform

/// The forward output transform of one preset, its tables built once.
#[derive(Clone, Debug)]
pub struct Aces2 {
    p_in: JMhParams,
    p_out: JMhParams,
    tonescale: ToneScale,
    limit_j_max: f32,
    /// The achromatic response at `limit_j_max` (`J = J_SCALE A^cz`).
    limit_a: f32,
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

    /// The transform of `preset`, made once per process on first use.
    pub fn shared(preset: Aces2Preset) -> &'static Aces2 {
        static TRANSFORMS: [OnceLock<Aces2>; 3] =
            [OnceLock::new(), OnceLock::new(), OnceLock::new()];
        let slot = match preset {
            Aces2Preset::Sdr100Rec709 => 0,
            Aces2Preset::Sdr100P3D65 => 1,
            Aces2Preset::Hdr1000Rec2020 => 2,
        };
        TRANSFORMS[slot].get_or_init(|| Aces2::new(preset))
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
        let limit_a = compress_cone(peak * p_in.f_l_n) * p_in.inv_a_w_j;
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
            limit_a,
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

        let p = &self.p_in;
        let aab = rgb_to_aab(rgb_in, p);
        // JMh without J, which only chroma compression's ratios read (see
        // chroma_compress_fwd); A <= 0 is M = h = 0.
        let (m, h) = if aab[0] > 0.0 {
            let m = (aab[1] * aab[1] + aab[2] * aab[2]).sqrt();
            (m, from_radians_unwrapped(aab[2].atan2(aab[1])))
        } else {
            (0.0, 0.0)
        };
        let resolved = Resolved {
            limit_j_max: self.limit_j_max,
            model_gamma_inv: self.model_gamma_inv,
            reach_max_m: reach_m_from_table(h, &self.reach_m_table),
        };
        // The hue's cosine and sine are a / M and b / M (no trigonometry);
        // where M = 0 (greys, black) h = 0, whose cosine is 1.
        let (cos_hr, sin_hr) = if m > 0.0 {
            (aab[1] / m, aab[2] / m)
        } else {
            (1.0, 0.0)
        };
        let m_norm = chroma_compress_norm(cos_hr, sin_hr, self.chroma.scale);
        let a_ts = tonescale_a(aab[0], p, &self.tonescale);
        let j_ts = achromatic_to_j(a_ts, p.cz).copysign(aab[0]);
        let m_cp = chroma_compress_fwd(
            m,
            j_ts,
            a_ts / aab[0],
            a_ts / self.limit_a,
            m_norm,
            &resolved,
            &self.chroma,
        );
        let tonemapped = [j_ts, m_cp, h];
        let compressed = gamut_compress_fwd(tonemapped, &resolved, &self.gamut);
        let aab_out = jmh_to_aab_trig(compressed, cos_hr, sin_hr, &self.p_out);
        let rgb = aab_to_rgb(aab_out, &self.p_out);
        rgb.map(|v| clamp(v, 0.0, self.peak_norm))
    }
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

    #[test]
    fn baked_tables_are_what_the_searches_find() {
        for (preset, name) in [
            (Aces2Preset::Sdr100Rec709, "SDR_100_REC709"),
            (Aces2Preset::Sdr100P3D65, "SDR_100_P3_D65"),
            (Aces2Preset::Hdr1000Rec2020, "HDR_1000_REC2020"),
        ] {
            let found = Aces2::build(preset);
            let baked = Aces2::new(preset);
            assert!(
                found.tables().to_bits() == baked.tables().to_bits(),
                "{name}: baked.rs is stale; rewrite it with `cargo run -p bake`"
            );
        }
    }
}
