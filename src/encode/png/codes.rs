//! Code computation: a pixel's premultiplied linear RGBA to the file's
//! straight-alpha codes, by the exact quantiser of the space's transfer
//! function (`quantise.rs`), after exposure and the space's matrix.

use rayon::prelude::*;

use super::{Bits, PngOptions, PngSpace};
use crate::colour::aces2::{self, Aces2Preset, Precision};
use crate::colour::spaces::{self, Matrix3};
use crate::colour::view::{self, Transform};
use crate::colour::{HDR_REFERENCE_WHITE_NITS, PQ_PEAK_NITS};
use crate::encode::quantise::{EightBit, Quantiser};
use crate::film::Film;
use crate::lanes::{self, Isa, LaneKernel, Vector, VectorMask};

/// Everything per pixel that a PNG's options decide, resolved once.
pub(super) struct Coder {
    pub(super) q: &'static Quantiser,
    /// `2^exposure`.
    pub(super) scale: f64,
    /// Into the space's primaries, for a space other than sRGB.
    pub(super) matrix: Option<Matrix3>,
    /// PQ: scene 1.0 is 203 cd/m², and the quantiser takes `L / 10000`.
    pub(super) pq: bool,
    /// The fixed-size 8-bit sRGB table (the same codes as `q` at 8 bits).
    pub(super) eight: Option<&'static EightBit>,
    /// The display view (contract 7.1) as the space resolves it.
    pub(super) transform: Transform,
}

impl Coder {
    pub(super) fn of(options: &PngOptions) -> Coder {
        Coder {
            q: quantiser(options),
            scale: options.exposure.exp2(),
            matrix: options.space.matrix(),
            pq: options.space == PngSpace::Rec2100Pq,
            eight: (options.depth() == Bits::Eight)
                .then(EightBit::get)
                .flatten(),
            transform: options.view_transform(),
        }
    }

    /// Straight exposed colour through PBR Neutral (or none), then into the
    /// space's primaries and, for PQ, its scale: what the quantiser takes.
    #[inline]
    fn neutral_in_space(&self, straight: [f64; 3]) -> [f64; 3] {
        let mut c = if self.transform == Transform::PbrNeutral {
            view::pbr_neutral(straight)
        } else {
            straight
        };
        if let Some(m) = &self.matrix {
            c = spaces::apply(m, c);
        }
        self.pq_scaled(c)
    }

    /// A colour in the space's primaries as the quantiser takes it: for PQ,
    /// cd/m² (scene 1.0 at 203), then the curve's input L / 10000 (clamped
    /// to [0, 1] by the quantiser), in colour-science's order: multiplied,
    /// then divided, the rounding every PQ code is defined with.
    #[inline]
    fn pq_scaled(&self, c: [f64; 3]) -> [f64; 3] {
        if self.pq {
            c.map(|v| v * HDR_REFERENCE_WHITE_NITS / PQ_PEAK_NITS)
        } else {
            c
        }
    }

    /// A premultiplied pixel's straight colour times `2^exposure`, what a
    /// view takes; `None` where alpha is 0 or NaN (every code 0).
    #[inline]
    fn straight(&self, [r, g, b, a]: [f64; 4]) -> Option<[f64; 3]> {
        if a.is_nan() || a <= 0.0 {
            return None;
        }
        Some(if a == 1.0 && self.scale == 1.0 {
            [r, g, b]
        } else {
            [r / a * self.scale, g / a * self.scale, b / a * self.scale]
        })
    }

    /// The codes of a row of premultiplied pixels under ACES 2.0, into `out`
    /// (one byte per 8-bit code, two big-endian per 16-bit one): the row's
    /// visible colours through the lane transform at once
    /// ([`aces2::display_batch`]), then each display-linear value through
    /// the exact quantiser (contract 8.2), the codes [`Coder::view_codes`]
    /// gives one by one with the scalar transform. Only colours a code
    /// depends on are transformed: alpha 0 or NaN codes to zeros whatever
    /// the colour, and a run of equal pixels (a background, an unlit side's
    /// ambient) shares its first pixel's colour.
    fn aces2_rows(&self, preset: Aces2Preset, pixels: &[[f64; 4]], out: &mut [u8]) {
        /// A pixel that no colour codes.
        const HIDDEN: u32 = u32::MAX;
        #[derive(Default)]
        struct Batch {
            ap0: Vec<[f32; 3]>,
            display: Vec<[f32; 3]>,
            /// Per pixel, its colour's place in `ap0`, or [`HIDDEN`].
            slot: Vec<u32>,
            codes: ColourCodes,
        }
        thread_local! {
            static BATCH: std::cell::RefCell<Batch> = std::cell::RefCell::default();
        }
        BATCH.with_borrow_mut(|batch| {
            let Batch {
                ap0,
                display,
                slot,
                codes,
            } = batch;
            ap0.clear();
            slot.clear();
            let to_ap0 = view::rec709_to_ap0();
            let mut previous: Option<[f64; 4]> = None;
            for &pixel in pixels {
                let Some(straight) = self.straight(pixel) else {
                    slot.push(HIDDEN);
                    continue;
                };
                if previous != Some(pixel) {
                    ap0.push(spaces::apply(to_ap0, straight).map(|v| v as f32));
                    previous = Some(pixel);
                }
                slot.push(ap0.len() as u32 - 1);
            }
            display.resize(ap0.len(), [0.0; 3]);
            let wide = self.q.max() > 255;
            // An 8-bit code's step (3.9e-3) is hundreds of times the fast
            // lanes' error (at most 2e-5 measured); a 16-bit sRGB one's
            // (1.5e-5) is not, and there the exact lanes agree with OCIO's
            // lossless curve on 99 % of codes. PQ's reference is itself a
            // half-float table up to 4 codes off the exact curve: against
            // it the fast lanes agree as well as the exact ones (97.7 and
            // 97.8 % identical, both within 5: tools/ocio/run; contract 7.1
            // allows 32), at half the cost.
            let precision = if wide && preset != Aces2Preset::Hdr1000Rec2020 {
                Precision::Exact
            } else {
                Precision::Fast
            };
            aces2::display_batch(preset, Isa::detect(), precision, ap0, display);
            let colours = codes.of(self, preset, display);
            let per_pixel = if wide { 8 } else { 4 };
            for ((o, &at), pixel) in out.chunks_exact_mut(per_pixel).zip(&*slot).zip(pixels) {
                let codes = if at == HIDDEN {
                    [0; 4]
                } else {
                    let [r, g, b] = colours[at as usize];
                    [r, g, b, self.q.linear_code(pixel[3])]
                };
                if wide {
                    for (bytes, code) in o.chunks_exact_mut(2).zip(codes) {
                        bytes.copy_from_slice(&code.to_be_bytes());
                    }
                } else {
                    for (byte, code) in o.iter_mut().zip(codes) {
                        *byte = code as u8;
                    }
                }
            }
        });
    }

    /// The four codes of one premultiplied pixel under a view other than
    /// `standard`: straight colour, exposure, the view, then the space.
    fn view_codes(&self, pixel: [f64; 4]) -> [u16; 4] {
        let Some(straight) = self.straight(pixel) else {
            return [0; 4];
        };
        let a = pixel[3];
        let alpha = self.q.linear_code(a);
        let rgb = match self.transform {
            Transform::Standard | Transform::PbrNeutral => self.neutral_in_space(straight),
            Transform::Aces2(preset) => {
                // The display-linear value's exact code (contract 8.2).
                let [r, g, b] = view::aces2_display(preset, straight)
                    .map(|v| self.q.code(preset.curve_input(v)));
                return [r, g, b, alpha];
            }
            Transform::FalseColour => {
                // Codes, not values: a 16-bit file carries code * 257, the
                // same encoded value (c / 255 = 257 c / 65535).
                let per_code = (self.q.max() / 255) as u16;
                let [r, g, b] = view::false_colour(straight).map(|c| u16::from(c) * per_code);
                return [r, g, b, alpha];
            }
        };
        [
            self.q.code(rgb[0]),
            self.q.code(rgb[1]),
            self.q.code(rgb[2]),
            alpha,
        ]
    }

    /// The four codes of one premultiplied pixel.
    #[inline]
    pub(super) fn codes(&self, pixel: [f64; 4]) -> [u16; 4] {
        if self.transform != Transform::Standard {
            return self.view_codes(pixel);
        }
        let Some(m) = &self.matrix else {
            return codes(self.q, self.scale, pixel);
        };
        let Some(rgb) = self.in_space(m, pixel) else {
            return [0; 4];
        };
        let a = pixel[3];
        if let Some(t) = self.eight {
            let [r, g, b] = rgb.map(|v| u16::from(t.code(v)));
            return [r, g, b, self.q.linear_code(a)];
        }
        [
            self.q.code(rgb[0]),
            self.q.code(rgb[1]),
            self.q.code(rgb[2]),
            self.q.linear_code(a),
        ]
    }

    /// A premultiplied pixel's colour as the quantiser takes it in a space
    /// other than sRGB (`m` into its primaries), or `None` where alpha is 0
    /// or NaN (every code 0).
    #[inline]
    pub(super) fn in_space(&self, m: &Matrix3, [r, g, b, a]: [f64; 4]) -> Option<[f64; 3]> {
        if a.is_nan() || a <= 0.0 {
            return None;
        }
        // As for sRGB: un-premultiply, then exposure, then (contract 6.4) the
        // space's primaries, clamp and transfer (inside the quantiser).
        let straight = if a == 1.0 && self.scale == 1.0 {
            // Exact identities, as in the sRGB path: skip the divisions.
            [r, g, b]
        } else {
            [r / a * self.scale, g / a * self.scale, b / a * self.scale]
        };
        Some(self.pq_scaled(spaces::apply(m, straight)))
    }
}

/// The exact codes of a row's display-linear ACES 2.0 colours, and the
/// buffers they are made in (kept per thread with the row's batch).
#[derive(Default)]
struct ColourCodes {
    values: Vec<f64>,
    eight: Vec<u8>,
    codes: Vec<[u16; 3]>,
}

impl ColourCodes {
    /// Each colour's three codes: at 8 bits by the step table's vector
    /// kernel over the row's values at once, otherwise one by one.
    fn of(&mut self, coder: &Coder, preset: Aces2Preset, display: &[[f32; 3]]) -> &[[u16; 3]] {
        self.codes.clear();
        let Some(table) = coder.eight else {
            let code = |v: f32| coder.q.code(preset.curve_input(v));
            self.codes.extend(display.iter().map(|c| c.map(code)));
            return &self.codes;
        };
        self.values.clear();
        self.values.extend(
            display
                .as_flattened()
                .iter()
                .map(|&v| preset.curve_input(v)),
        );
        self.eight.resize(self.values.len(), 0);
        table.codes(&self.values, &mut self.eight);
        self.codes.extend(
            self.eight
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]].map(u16::from)),
        );
        &self.codes
    }
}

/// Quantises a premultiplied film to straight-alpha sRGB codes, row-major RGBA.
///
/// Per pixel (contract section 5): `rgb / alpha` (0 where alpha = 0), times
/// `2^exposure`, clamped to [0, 1], sRGB OETF, `floor(V * max + 0.5)`; alpha
/// quantised the same way without the OETF.
pub fn quantise(film: &Film, options: &PngOptions) -> Vec<u16> {
    let coder = Coder::of(options);
    let mut out = vec![0u16; film.pixels.len() * 4];
    out.par_chunks_mut(4 * film.width as usize)
        .zip(film.pixels.par_chunks(film.width as usize))
        .for_each(|(row_out, row_in)| {
            for (o, &pixel) in row_out.chunks_exact_mut(4).zip(row_in) {
                o.copy_from_slice(&coder.codes(pixel));
            }
        });
    out
}

pub(super) fn quantiser(options: &PngOptions) -> &'static Quantiser {
    match (options.space, options.depth()) {
        (PngSpace::Rec2100Pq, _) => Quantiser::pq16(),
        (_, Bits::Sixteen) => Quantiser::sixteen(),
        (_, Bits::Eight) => Quantiser::eight(),
    }
}

/// The four codes of one premultiplied pixel.
#[inline]
pub(super) fn codes(q: &Quantiser, scale: f64, [r, g, b, a]: [f64; 4]) -> [u16; 4] {
    if a == 1.0 && scale == 1.0 {
        // Every ray hit (the common case) and no exposure: un-premultiplying and
        // scaling are exact identities, and alpha's code is the maximum.
        return [q.code(r), q.code(g), q.code(b), q.max() as u16];
    }
    if a.is_nan() || a <= 0.0 {
        return [0; 4];
    }
    // (rgb / alpha) * 2^exposure, in this order, as the contract writes it:
    // folding the two into one factor would round differently.
    let straight = |c: f64| c / a * scale;
    [
        q.code(straight(r)),
        q.code(straight(g)),
        q.code(straight(b)),
        q.linear_code(a),
    ]
}

/// Whether every pixel of the row is opaque, or `None` where none can be
/// seen (every alpha 0 or NaN), having written the row's zeros into `out`.
/// Branch-free scans (they vectorise): most rows are opaque, and a row of
/// background with alpha 0 has nothing to look up.
fn scan_alpha(pixels: &[[f64; 4]], out: &mut [u8]) -> Option<bool> {
    let opaque = pixels.iter().fold(true, |opaque, p| opaque & (p[3] == 1.0));
    if !opaque
        && pixels
            .iter()
            .fold(true, |clear, p| clear & ((p[3] <= 0.0) | p[3].is_nan()))
    {
        out[..pixels.len() * 4].fill(0);
        return None;
    }
    Some(opaque)
}

/// A row's premultiplied pixels through PBR Neutral into the space's
/// primaries, `V::N` at a time ([`view::pbr_neutral_lanes`]): `c / a * scale`
/// in the contract's order (exact where a = 1), the view, the matrix as
/// [`spaces::apply`] computes it; alpha as it is. Pixels with alpha 0 or NaN
/// get zeros (they are coded again by the caller).
struct PbrNeutralRow<'a> {
    pixels: &'a [[f64; 4]],
    scale: f64,
    matrix: Option<&'a Matrix3>,
    out: &'a mut [[f64; 4]],
}

impl LaneKernel for PbrNeutralRow<'_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Vector>(self) {
        let scale = V::splat(self.scale);
        let zero = V::splat(0.0);
        for (pixels, out) in self.pixels.chunks(V::N).zip(self.out.chunks_mut(V::N)) {
            let [r, g, b, a] = V::load_pixels(pixels);
            let lit = a.gt(zero);
            let mut straight = [r, g, b];
            // c / a is c where a = 1 (exactly), as is c * 1.
            if !a.equals(V::splat(1.0)).all() {
                straight = [straight[0] / a, straight[1] / a, straight[2] / a];
            }
            if self.scale != 1.0 {
                straight = [
                    straight[0] * scale,
                    straight[1] * scale,
                    straight[2] * scale,
                ];
            }
            let mut c = view::pbr_neutral_lanes(straight);
            if let Some(m) = self.matrix {
                c = [
                    V::splat(m[0][0]) * c[0] + V::splat(m[0][1]) * c[1] + V::splat(m[0][2]) * c[2],
                    V::splat(m[1][0]) * c[0] + V::splat(m[1][1]) * c[1] + V::splat(m[1][2]) * c[2],
                    V::splat(m[2][0]) * c[0] + V::splat(m[2][1]) * c[1] + V::splat(m[2][2]) * c[2],
                ];
            }
            V::store_pixels(
                [
                    V::select(lit, c[0], zero),
                    V::select(lit, c[1], zero),
                    V::select(lit, c[2], zero),
                    V::select(lit, a, zero),
                ],
                out,
            );
        }
    }
}

/// `use_values` of the row `pixels` through PBR Neutral into the space's
/// primaries on vector lanes ([`PbrNeutralRow`]: zeros where alpha is 0 or
/// NaN), in a buffer each thread keeps.
fn pbr_neutral_row(coder: &Coder, pixels: &[[f64; 4]], use_values: impl FnOnce(&[[f64; 4]])) {
    thread_local! {
        static SHOWN: std::cell::RefCell<Vec<[f64; 4]>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    SHOWN.with_borrow_mut(|shown| {
        shown.resize(pixels.len(), [0.0; 4]);
        lanes::dispatch(
            Isa::detect(),
            PbrNeutralRow {
                pixels,
                scale: coder.scale,
                matrix: coder.matrix.as_ref(),
                out: shown,
            },
        );
        use_values(shown);
    });
}

/// PNG sample bytes of whole rows `pixels` into `out`: one byte per 8-bit
/// code, two (big-endian) per 16-bit code. Chooses the row coder for
/// `options` each call: a job builds its [`RowCoder`] once instead.
pub fn quantise_rows(pixels: &[[f64; 4]], options: &PngOptions, out: &mut [u8]) {
    RowCoder::new(options).code_row(pixels, out);
}

/// How a PNG's rows are coded, chosen once per image from its options:
/// the view, the depth, the space and the exposure decide which path every
/// row takes, and each path gives the codes [`Coder::view_codes`] (or
/// [`Coder::codes`]) gives pixel by pixel.
pub struct RowCoder {
    coder: Coder,
    path: RowPath,
}

/// The paths of [`RowCoder`].
#[derive(Clone, Copy)]
enum RowPath {
    /// ACES 2.0: the row's colours through the lane transform at once.
    Aces2(Aces2Preset),
    /// 8-bit PBR Neutral: the view on lanes, then the 8-bit table.
    PbrNeutralEight(&'static EightBit),
    /// 16-bit PBR Neutral: the view on lanes, then the quantiser.
    PbrNeutralSixteen,
    /// Another view at 8 bits: pixel by pixel through the view.
    ViewEight,
    /// The standard view at 16 bits: pixel by pixel through the quantiser.
    Sixteen,
    /// 8-bit Display P3: into the space, then the 8-bit table on lanes.
    SpaceEight(&'static EightBit, Matrix3),
    /// 8-bit sRGB without exposure: every sample through the 8-bit table.
    TableEight(&'static EightBit),
    /// 8-bit with exposure (or no table): pixel by pixel.
    PixelEight,
}

impl RowCoder {
    /// The coder of `options`' rows.
    pub fn new(options: &PngOptions) -> RowCoder {
        let coder = Coder::of(options);
        let sixteen = options.depth() == Bits::Sixteen;
        let path = match (coder.transform, coder.eight) {
            (Transform::Aces2(preset), _) => RowPath::Aces2(preset),
            (Transform::PbrNeutral, Some(eight)) => RowPath::PbrNeutralEight(eight),
            (Transform::PbrNeutral, None) => RowPath::PbrNeutralSixteen,
            (Transform::FalseColour, _) if !sixteen => RowPath::ViewEight,
            _ if sixteen => RowPath::Sixteen,
            (_, Some(eight)) => match coder.matrix {
                Some(m) => RowPath::SpaceEight(eight, m),
                None if coder.scale == 1.0 => RowPath::TableEight(eight),
                None => RowPath::PixelEight,
            },
            _ => RowPath::PixelEight,
        };
        RowCoder { coder, path }
    }

    /// The sample bytes of whole rows `pixels` into `out` (as long as
    /// [`super::bytes_per_pixel`] of each pixel).
    pub fn code_row(&self, pixels: &[[f64; 4]], out: &mut [u8]) {
        let coder = &self.coder;
        match self.path {
            RowPath::Aces2(preset) => coder.aces2_rows(preset, pixels, out),
            RowPath::PbrNeutralEight(eight) => pbr_neutral_eight(coder, eight, pixels, out),
            RowPath::PbrNeutralSixteen => pbr_neutral_sixteen(coder, pixels, out),
            RowPath::ViewEight => view_eight(coder, pixels, out),
            RowPath::Sixteen => {
                for (o, &pixel) in out.chunks_exact_mut(8).zip(pixels) {
                    for (slot, code) in o.chunks_exact_mut(2).zip(coder.codes(pixel)) {
                        slot.copy_from_slice(&code.to_be_bytes());
                    }
                }
            }
            RowPath::SpaceEight(eight, m) => space_eight(coder, eight, &m, pixels, out),
            RowPath::TableEight(eight) => table_eight(coder, eight, pixels, out),
            RowPath::PixelEight => {
                for (o, &pixel) in out.chunks_exact_mut(4).zip(pixels) {
                    for (slot, code) in o.iter_mut().zip(coder.codes(pixel)) {
                        *slot = code as u8;
                    }
                }
            }
        }
    }
}

/// 8-bit PBR Neutral: each pixel through the view (it couples the channels)
/// and into the space, then the row through the 8-bit table on vector lanes
/// at once, alpha too, as the standard view's common case: exact where
/// alpha is 1 (its OETF code, 255, is its linear code); other pixels are
/// then coded again one by one.
fn pbr_neutral_eight(coder: &Coder, eight: &EightBit, pixels: &[[f64; 4]], out: &mut [u8]) {
    let Some(opaque) = scan_alpha(pixels, out) else {
        return;
    };
    pbr_neutral_row(coder, pixels, |shown| {
        eight.codes(shown.as_flattened(), &mut out[..pixels.len() * 4]);
    });
    if !opaque {
        for (o, &pixel) in out.chunks_exact_mut(4).zip(pixels) {
            if pixel[3] != 1.0 {
                for (slot, code) in o.iter_mut().zip(coder.view_codes(pixel)) {
                    *slot = code as u8;
                }
            }
        }
    }
}

/// 16-bit PBR Neutral: opaque finite pixels (a render's, but for its edges)
/// through the view and into the space on lanes, as at 8 bits, then each
/// value through the quantiser (PQ's scale first, as
/// `Coder::neutral_in_space` takes it); any other pixel one by one, where
/// the scalar view's handling of NaN and infinities holds.
fn pbr_neutral_sixteen(coder: &Coder, pixels: &[[f64; 4]], out: &mut [u8]) {
    let q = coder.q;
    pbr_neutral_row(coder, pixels, |shown| {
        for ((o, v), &pixel) in out.chunks_exact_mut(8).zip(shown).zip(pixels) {
            let codes = if pixel[3] == 1.0 && pixel.iter().all(|c| c.is_finite()) {
                let [r, g, b] = coder.pq_scaled([v[0], v[1], v[2]]).map(|v| q.code(v));
                [r, g, b, q.max() as u16]
            } else {
                coder.view_codes(pixel)
            };
            for (slot, code) in o.chunks_exact_mut(2).zip(codes) {
                slot.copy_from_slice(&code.to_be_bytes());
            }
        }
    });
}

/// A view couples the channels: each pixel through it, one by one; a run of
/// equal pixels (a background, an unlit side's ambient) takes the codes of
/// the first, which are the same.
fn view_eight(coder: &Coder, pixels: &[[f64; 4]], out: &mut [u8]) {
    let mut last: Option<([f64; 4], [u16; 4])> = None;
    for (o, &pixel) in out.chunks_exact_mut(4).zip(pixels) {
        let codes = match last {
            Some((p, codes)) if p == pixel => codes,
            _ => coder.view_codes(pixel),
        };
        last = Some((pixel, codes));
        for (slot, code) in o.iter_mut().zip(codes) {
            *slot = code as u8;
        }
    }
}

/// 8-bit Display P3: every pixel into the space's primaries, then the row's
/// colour values through the 8-bit table on vector lanes at once (the same
/// codes as one by one); alpha is coded apart.
fn space_eight(coder: &Coder, eight: &EightBit, m: &Matrix3, pixels: &[[f64; 4]], out: &mut [u8]) {
    let mut rgb = vec![0.0; pixels.len() * 3];
    for (o, &pixel) in rgb.chunks_exact_mut(3).zip(pixels) {
        // Alpha 0 or NaN: its codes are zeros below, whatever these are.
        o.copy_from_slice(&coder.in_space(m, pixel).unwrap_or([0.0; 3]));
    }
    let mut colour = vec![0u8; rgb.len()];
    eight.codes(&rgb, &mut colour);
    for ((o, c), &pixel) in out
        .chunks_exact_mut(4)
        .zip(colour.chunks_exact(3))
        .zip(pixels)
    {
        let a = pixel[3];
        if a.is_nan() || a <= 0.0 {
            o.fill(0);
        } else {
            o[..3].copy_from_slice(c);
            o[3] = coder.q.linear_code(a) as u8;
        }
    }
}

/// The encoder's common case: every sample of the row through the 8-bit
/// table on vector lanes, alpha too, which is exact where alpha is 1 (its
/// OETF code, 255, is its linear code); other pixels are then coded again
/// one by one.
fn table_eight(coder: &Coder, eight: &EightBit, pixels: &[[f64; 4]], out: &mut [u8]) {
    let Some(opaque) = scan_alpha(pixels, out) else {
        return;
    };
    eight.codes(pixels.as_flattened(), &mut out[..pixels.len() * 4]);
    if !opaque {
        for (o, &pixel) in out.chunks_exact_mut(4).zip(pixels) {
            if pixel[3] != 1.0 {
                o.copy_from_slice(&codes(coder.q, coder.scale, pixel).map(|c| c as u8));
            }
        }
    }
}
