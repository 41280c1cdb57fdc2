//! Display views (contract 7.1): how exposed scene-linear Rec.709 becomes
//! display colour in a PNG. Per pixel, after exposure and before the space's
//! encoding; alpha is never touched.

use std::sync::OnceLock;

use super::aces2::{Aces2, Aces2Preset, ACES_AP0};
use super::spaces::{self, Matrix3};
use crate::lanes::{Vector, VectorMask};

/// `output.view`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum View {
    /// Identity: clamp and encode (contract 5 and 6.4, today's bytes).
    #[default]
    Standard,
    /// Khronos PBR Neutral on linear Rec.709.
    PbrNeutral,
    /// The ACES 2.0 Output Transform of the space's preset.
    Aces2,
    /// Exposure bands of the luminance, as sRGB codes (sRGB only).
    FalseColour,
}

impl View {
    /// Every view, in the contract's order.
    pub const ALL: [View; 4] = [
        View::Standard,
        View::PbrNeutral,
        View::Aces2,
        View::FalseColour,
    ];

    /// The request's name for it.
    pub fn name(self) -> &'static str {
        match self {
            View::Standard => "standard",
            View::PbrNeutral => "pbr-neutral",
            View::Aces2 => "aces-2.0",
            View::FalseColour => "false-colour",
        }
    }

    /// The view `name` names, if any.
    pub fn from_name(name: &str) -> Option<View> {
        View::ALL.into_iter().find(|v| v.name() == name)
    }
}

/// A view resolved for one answer's space: what a pixel's display value is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Transform {
    /// No view: each channel clamped and through the sRGB OETF.
    #[default]
    Standard,
    /// PBR Neutral, then the sRGB OETF.
    PbrNeutral,
    /// ACES 2.0 of the preset through its display encoding.
    Aces2(Aces2Preset),
    /// The false-colour band's sRGB codes.
    FalseColour,
}

impl Transform {
    /// Display values in [0, 1] of exposed linear Rec.709 `c`: a decision
    /// aid for adaptive sampling (contract 7.1: "auto" judges its tolerance
    /// in the view's display values), never an output file's codes.
    pub fn display(self, c: [f64; 3]) -> [f32; 3] {
        let srgb = |v: f64| super::srgb_encode(v.clamp(0.0, 1.0)) as f32;
        match self {
            Transform::Standard => c.map(srgb),
            Transform::PbrNeutral => pbr_neutral(c).map(srgb),
            Transform::Aces2(preset) => aces2_encoded(preset, c).map(|v| v as f32),
            Transform::FalseColour => false_colour(c).map(|v| f32::from(v) / 255.0),
        }
    }
}

/// PBR Neutral's constants (KhronosGroup ToneMapping, PBR_Neutral).
const START_COMPRESSION: f64 = 0.8 - 0.04;
const DESATURATION: f64 = 0.15;

/// Khronos PBR Neutral of linear Rec.709 `c` (each channel >= 0), as
/// contract 7.1 writes it; display-linear, each channel in [0, 1] for any
/// finite input (the compressed peak `p_n` stays below 1).
pub fn pbr_neutral([r, g, b]: [f64; 3]) -> [f64; 3] {
    let x = r.min(g).min(b);
    let offset = if x < 0.08 { x - 6.25 * x * x } else { 0.04 };
    let c = [r - offset, g - offset, b - offset];
    let peak = c[0].max(c[1]).max(c[2]);
    if peak < START_COMPRESSION {
        return c;
    }
    // d = 1 - START_COMPRESSION = 0.24, d^2 = 0.0576, START - d = 0.52.
    let d = 1.0 - START_COMPRESSION;
    let new_peak = 1.0 - d * d / (peak + d - START_COMPRESSION);
    let g = 1.0 / (DESATURATION * (peak - new_peak) + 1.0);
    c.map(|v| v * (new_peak / peak) * g + new_peak * (1.0 - g))
}

/// [`pbr_neutral`] of `V::N` colours at once: the same IEEE operations in
/// the same order, the branches as selects, so each lane is the scalar
/// result bit for bit (up to the sign of a zero, which no code sees).
#[inline(always)]
pub fn pbr_neutral_lanes<V: Vector>([r, g, b]: [V; 3]) -> [V; 3] {
    let x = b.min(g.min(r));
    let offset = V::select(
        x.lt(V::splat(0.08)),
        x - V::splat(6.25) * x * x,
        V::splat(0.04),
    );
    let c = [r - offset, g - offset, b - offset];
    let peak = c[2].max(c[1].max(c[0]));
    let keep = peak.lt(V::splat(START_COMPRESSION));
    if keep.all() {
        // Nothing to compress in these lanes (most of a preview's pixels).
        return c;
    }
    let d = V::splat(1.0 - START_COMPRESSION);
    let one = V::splat(1.0);
    let new_peak = one - d * d / (peak + d - V::splat(START_COMPRESSION));
    let g = one / (V::splat(DESATURATION) * (peak - new_peak) + one);
    let ratio = new_peak / peak;
    let lift = new_peak * (one - g);
    [
        V::select(keep, c[0], c[0] * ratio * g + lift),
        V::select(keep, c[1], c[1] * ratio * g + lift),
        V::select(keep, c[2], c[2] * ratio * g + lift),
    ]
}

/// The false-colour bands: lower edge in stops about 18 % grey (s =
/// log2(Y / 0.18), the edge included), and the band's sRGB codes.
pub const FALSE_COLOUR_BANDS: [(f64, [u8; 3]); 8] = [
    (-6.0, [96, 0, 160]),
    (-4.0, [0, 80, 255]),
    (-2.0, [0, 176, 208]),
    (-0.5, [128, 128, 128]),
    (0.5, [0, 192, 64]),
    (2.0, [240, 224, 0]),
    // log2(1 / 0.18): display white, where `standard` clips.
    (2.473_931_188_332_412, [255, 128, 0]),
    (4.5, [255, 0, 0]),
];

/// The false-colour codes of exposed linear Rec.709 `c`: black below -6
/// stops (and for Y <= 0, or NaN).
pub fn false_colour([r, g, b]: [f64; 3]) -> [u8; 3] {
    let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    if y.is_nan() || y <= 0.0 {
        return [0; 3];
    }
    let s = (y / 0.18).log2();
    FALSE_COLOUR_BANDS
        .iter()
        .rev()
        .find(|(edge, _)| s >= *edge)
        .map_or([0; 3], |&(_, codes)| codes)
}

/// Linear Rec.709 to ACES2065-1 (Bradford from D65 to the ACES white).
pub fn rec709_to_ap0() -> &'static Matrix3 {
    static M: OnceLock<Matrix3> = OnceLock::new();
    M.get_or_init(|| spaces::rgb_to_rgb(&spaces::REC709, &ACES_AP0))
}

/// ACES 2.0 of exposed linear Rec.709 `c`: display-linear in the preset's
/// primaries, 1.0 = 100 cd/m², in [0, peak / 100].
pub fn aces2_display(preset: Aces2Preset, c: [f64; 3]) -> [f32; 3] {
    let ap0 = spaces::apply(rec709_to_ap0(), c).map(|v| v as f32);
    Aces2::shared(preset).apply(ap0)
}

/// ACES 2.0 of exposed linear Rec.709 `c` through the preset's display
/// encoding: the exact encoding (contract 8.2) of the display-linear value,
/// in [0, 1], that section 5 quantises (the sRGB OETF, or PQ of cd/m²).
pub fn aces2_encoded(preset: Aces2Preset, c: [f64; 3]) -> [f64; 3] {
    aces2_display(preset, c).map(|v| {
        let x = preset.curve_input(v).clamp(0.0, 1.0);
        match preset {
            Aces2Preset::Hdr1000Rec2020 => super::pq_encode(x),
            Aces2Preset::Sdr100Rec709 | Aces2Preset::Sdr100P3D65 => super::srgb_encode(x),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for v in View::ALL {
            assert_eq!(View::from_name(v.name()), Some(v));
        }
        assert_eq!(View::from_name("aces"), None);
    }

    struct PbrLanes<'a>(&'a [[f64; 3]]);

    impl crate::lanes::LaneKernel for PbrLanes<'_> {
        type Output = Vec<[f64; 3]>;
        #[inline(always)]
        fn run<V: Vector>(self) -> Vec<[f64; 3]> {
            let mut out = Vec::new();
            for chunk in self.0.chunks(V::N) {
                let c = [0, 1, 2].map(|k| V::from_fn(|i| chunk.get(i).map_or(0.0, |p| p[k])));
                let r = pbr_neutral_lanes(c).map(|v| v.to_array());
                out.extend((0..chunk.len()).map(|i| [r[0][i], r[1][i], r[2][i]]));
            }
            out
        }
    }

    #[test]
    fn pbr_neutral_lanes_are_the_scalar_view_bit_for_bit() {
        let mut rng = crate::test_rng::XorShift::new(71);
        let mut colours: Vec<[f64; 3]> = (0..50_000)
            .map(|_| {
                let scale = 10f64.powf(rng.signed_unit() * 4.0);
                [0, 1, 2].map(|_| (rng.signed_unit() * 0.5 + 0.5) * scale)
            })
            .collect();
        // Both sides of the toe (0.08) and of the compression start (0.76).
        for v in [0.0, 0.08, 0.0799, 0.76, 0.8, 0.8001, 1.0, 1e30] {
            colours.push([v; 3]);
            colours.push([v, 0.5, 0.9]);
        }
        for (isa, lanes) in
            crate::lanes::for_each_isa(|isa| crate::lanes::dispatch(isa, PbrLanes(&colours)))
        {
            for (c, l) in colours.iter().zip(&lanes) {
                let want = pbr_neutral(*c);
                assert!(
                    want.iter().zip(l).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{isa:?} {c:?}: {want:?} vs {l:?}"
                );
            }
        }
    }

    #[test]
    fn pbr_neutral_keeps_low_values_and_compresses_highlights_below_one() {
        // Below the toe (min < 0.08) the offset is x - 6.25 x^2; hand values.
        let c = pbr_neutral([0.5, 0.04, 0.2]);
        let f = 0.04 - 6.25 * 0.04 * 0.04;
        assert_eq!(c, [0.5 - f, 0.04 - f, 0.2 - f]);
        // Above: p = 4 - 0.04, p_n = 1 - 0.0576 / (p - 0.52).
        let p: f64 = 3.96;
        let pn = 1.0 - 0.0576 / (p - 0.52);
        let g = 1.0 / (0.15 * (p - pn) + 1.0);
        let out = pbr_neutral([4.0, 4.0, 4.0]);
        assert!((out[0] - (p * (pn / p) * g + pn * (1.0 - g))).abs() < 1e-15);
        assert!(pbr_neutral([1e30, 1.0, 0.0])
            .iter()
            .all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn false_colour_band_edges_are_included() {
        assert_eq!(false_colour([0.18; 3]), [128, 128, 128]);
        assert_eq!(false_colour([1.0; 3]), [255, 128, 0]);
        assert_eq!(false_colour([0.18 * 2f64.powf(4.5); 3]), [255, 0, 0]);
        assert_eq!(false_colour([0.18 / 64.0; 3]), [96, 0, 160]);
        assert_eq!(false_colour([0.0; 3]), [0, 0, 0]);
        assert!((FALSE_COLOUR_BANDS[6].0 - (1.0f64 / 0.18).log2()).abs() < 1e-15);
    }
}
