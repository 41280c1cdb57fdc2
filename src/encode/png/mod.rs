//! PNG answers: 8 or 16 bits, straight alpha, in one of the PNG spaces
//! (contract 6.4): sRGB with an sRGB chunk (perceptual) and no gAMA, cHRM or
//! iCCP; Display P3 and Rec.2100 PQ with a cICP chunk. Codes come from the
//! exact quantiser (`quantise.rs`) of the space's transfer function.
//!
//! This file holds the options and the entry points; `codes.rs` computes
//! the codes, `rows.rs` streams filtered rows into the deflate, `frame.rs`
//! writes the chunks around them, `animated.rs` writes turntables' APNGs.

mod animated;
mod codes;
mod frame;
mod read;
mod rows;

pub use animated::ApngWriter;
pub use codes::{quantise, quantise_rows, RowCoder};
pub use read::{encode_opaque_srgb8, read_png, PngCodes, ReadError};
pub use rows::{PngFinish, PngRows, StoredRows};

use std::sync::OnceLock;

use rayon::prelude::*;

use super::EncodeError;
use crate::colour::aces2::Aces2Preset;
use crate::colour::spaces::{self, Matrix3};
use crate::colour::view::{self, View};
use crate::film::Film;

/// PNG bit depth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Bits {
    /// 8 bits per channel (the default).
    #[default]
    Eight,
    /// 16 bits per channel.
    Sixteen,
}

/// The colour encoding of a PNG answer (contract 6.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PngSpace {
    /// sRGB (section 5): an sRGB chunk, no conversion.
    #[default]
    Srgb,
    /// Display P3: linear P3-D65, clamped, the sRGB transfer; cICP (12, 13, 0, 1).
    DisplayP3,
    /// HDR: linear Rec.2020 with 1.0 = 203 cd/m², PQ, 16 bits; cICP (9, 16, 0, 1).
    Rec2100Pq,
}

impl PngSpace {
    /// The matrix from the scene's linear Rec.709 to the space's primaries;
    /// `None` for sRGB, whose values are quantised as they are. Derived once
    /// per process (two inverses and a Bradford adaptation: the PNG encoder
    /// asks for it once per row).
    pub fn matrix(self) -> Option<Matrix3> {
        static P3: OnceLock<Matrix3> = OnceLock::new();
        static REC2020: OnceLock<Matrix3> = OnceLock::new();
        match self {
            PngSpace::Srgb => None,
            PngSpace::DisplayP3 => {
                Some(*P3.get_or_init(|| spaces::rgb_to_rgb(&spaces::REC709, &spaces::DISPLAY_P3)))
            }
            PngSpace::Rec2100Pq => {
                Some(*REC2020.get_or_init(|| spaces::rgb_to_rgb(&spaces::REC709, &spaces::REC2020)))
            }
        }
    }

    /// The cICP chunk's code points (ITU-T H.273: primaries, transfer, matrix,
    /// full range), or `None` for sRGB, which is marked by the sRGB chunk.
    pub fn cicp(self) -> Option<[u8; 4]> {
        match self {
            PngSpace::Srgb => None,
            PngSpace::DisplayP3 => Some([12, 13, 0, 1]),
            PngSpace::Rec2100Pq => Some([9, 16, 0, 1]),
        }
    }
}

/// The PNG choices of an answer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PngOptions {
    /// Stops: the image is scaled by `2^exposure` after un-premultiplying,
    /// finite, in [-126, 126].
    pub exposure: f64,
    /// Bit depth (16 for [`PngSpace::Rec2100Pq`]).
    pub bits: Bits,
    /// The colour encoding.
    pub space: PngSpace,
    /// The display view between exposure and the space's encoding
    /// (contract 7.1; `false-colour` only with sRGB, which the parser holds).
    pub view: View,
}

impl PngOptions {
    /// The view as this answer's space resolves it (contract 7.1's ACES 2.0
    /// presets by space).
    pub fn view_transform(&self) -> view::Transform {
        match self.view {
            View::Standard => view::Transform::Standard,
            View::PbrNeutral => view::Transform::PbrNeutral,
            View::FalseColour => view::Transform::FalseColour,
            View::Aces2 => view::Transform::Aces2(match self.space {
                PngSpace::Srgb => Aces2Preset::Sdr100Rec709,
                PngSpace::DisplayP3 => Aces2Preset::Sdr100P3D65,
                PngSpace::Rec2100Pq => Aces2Preset::Hdr1000Rec2020,
            }),
        }
    }

    /// The file's bit depth: `bits`, except that PQ is always 16.
    pub fn depth(&self) -> Bits {
        match self.space {
            PngSpace::Rec2100Pq => Bits::Sixteen,
            PngSpace::Srgb | PngSpace::DisplayP3 => self.bits,
        }
    }
}

/// Bytes per pixel of the PNG samples: 4 at 8 bits, 8 at 16.
pub fn bytes_per_pixel(options: &PngOptions) -> usize {
    if options.depth() == Bits::Sixteen {
        8
    } else {
        4
    }
}

/// The PNG sample bytes of `film`, row-major straight-alpha RGBA: the codes of
/// [`quantise`], one byte each at 8 bits, two (big-endian) at 16.
pub fn sample_bytes(film: &Film, options: &PngOptions) -> Vec<u8> {
    let width = film.width as usize;
    let mut bytes = vec![0u8; film.pixels.len() * bytes_per_pixel(options)];
    let coder = RowCoder::new(options);
    bytes
        .par_chunks_mut(width * bytes_per_pixel(options))
        .zip(film.pixels.par_chunks(width))
        .for_each(|(out, row)| coder.code_row(row, out));
    bytes
}

/// Encodes `film` as a PNG file.
pub fn encode_png(film: &Film, options: &PngOptions) -> Result<Vec<u8>, EncodeError> {
    write_png(
        film.width,
        film.height,
        &sample_bytes(film, options),
        options,
    )
}

/// A PNG file of already quantised samples (`sample_bytes`' layout).
pub fn write_png(
    width: u32,
    height: u32,
    samples: &[u8],
    options: &PngOptions,
) -> Result<Vec<u8>, EncodeError> {
    let mut rows = PngRows::new(width, height, options)?;
    rows.write_rows(samples)?;
    rows.finish_with(samples)
}

#[cfg(test)]
mod tests {
    use super::codes::{codes, Coder};
    use super::*;
    use crate::encode::quantise::reference_code;

    /// The contract's rule for one premultiplied pixel, written out in f64
    /// with the OETF itself (no tables): straight colour, exposure, clamp.
    fn contract_codes([r, g, b, a]: [f64; 4], scale: f64) -> [u8; 4] {
        if a.is_nan() || a <= 0.0 {
            return [0; 4];
        }
        let code = |c: f64| {
            let v = c / a * scale;
            let v = if v > 0.0 { v.min(1.0) } else { 0.0 };
            reference_code(v, 255) as u8
        };
        let alpha = (a.min(1.0) * 255.0 + 0.5).floor() as u8;
        [code(r), code(g), code(b), alpha]
    }

    /// The png crate's own writer (`write_image_data`) for the same samples
    /// and settings: what [`PngRows`] must reproduce byte for byte.
    fn png_crate_file(width: u32, height: u32, samples: &[u8], options: &PngOptions) -> Vec<u8> {
        let mut out = Vec::new();
        let mut encoder = ::png::Encoder::new(&mut out, width, height);
        encoder.set_color(::png::ColorType::Rgba);
        encoder.set_depth(if options.depth() == Bits::Sixteen {
            ::png::BitDepth::Sixteen
        } else {
            ::png::BitDepth::Eight
        });
        if options.space == PngSpace::Srgb {
            encoder.set_source_srgb(::png::SrgbRenderingIntent::Perceptual);
        }
        encoder.set_compression(::png::Compression::Fast);
        encoder.set_filter(::png::Filter::Sub);
        let mut writer = encoder.write_header().expect("header");
        if let Some(cicp) = options.space.cicp() {
            writer.write_chunk(::png::chunk::cICP, &cicp).expect("cICP");
        }
        writer.write_image_data(samples).expect("data");
        writer.finish().expect("finish");
        out
    }

    #[test]
    fn png_rows_give_the_png_crates_bytes_however_the_rows_arrive() {
        let mut rng = crate::test_rng::XorShift::new(0x2545_f491_4f6c_dd1d);
        let mut noise = move || rng.next_u64() as u8;
        let sixteen = PngOptions {
            bits: Bits::Sixteen,
            ..PngOptions::default()
        };
        let p3 = PngOptions {
            space: PngSpace::DisplayP3,
            ..PngOptions::default()
        };
        let pq = PngOptions {
            space: PngSpace::Rec2100Pq,
            ..PngOptions::default()
        };
        for (width, height, options, kind) in [
            (37u32, 21u32, PngOptions::default(), "gradient"),
            (1, 5, PngOptions::default(), "gradient"),
            (64, 33, PngOptions::default(), "noise"),
            (40, 9, PngOptions::default(), "zeros"),
            (29, 13, sixteen, "gradient"),
            (29, 13, sixteen, "noise"),
            (16, 7, p3, "gradient"),
            (16, 7, pq, "gradient"),
        ] {
            let bytes = width as usize * height as usize * bytes_per_pixel(&options);
            let samples: Vec<u8> = match kind {
                "noise" => (0..bytes).map(|_| noise()).collect(),
                "zeros" => vec![0; bytes],
                _ => (0..bytes)
                    .map(|i| (i / 4 % 251 + i % 4 * 7) as u8)
                    .collect(),
            };
            let expected = png_crate_file(width, height, &samples, &options);
            if kind == "noise" {
                // The stored fallback: larger than the samples.
                assert!(expected.len() > bytes, "{} <= {bytes}", expected.len());
            }
            assert!(write_png(width, height, &samples, &options).expect("png") == expected);
            let row = bytes / height as usize;
            for rows_at_once in [1, 3, height as usize] {
                let mut stream = PngRows::new(width, height, &options).expect("stream");
                for band in samples.chunks(row * rows_at_once) {
                    stream.write_rows(band).expect("rows");
                }
                let file = match stream.finish().expect("file") {
                    PngFinish::File(file) => {
                        assert!(kind != "noise", "noise compressed");
                        file
                    }
                    // Noise, and the 1-pixel-wide image (its compressed
                    // data's headers outweigh its 25 bytes).
                    PngFinish::Stored(mut stored) => {
                        for band in samples.chunks(row * rows_at_once) {
                            stored.write_rows(band).expect("rows");
                        }
                        stored.finish().expect("file")
                    }
                };
                assert!(
                    file == expected,
                    "{width}x{height} {kind}, {rows_at_once} rows at once"
                );
            }
        }
    }

    #[test]
    fn png_rows_refuse_rows_out_of_shape() {
        let options = PngOptions::default();
        let mut stream = PngRows::new(4, 2, &options).expect("stream");
        assert!(matches!(
            stream.write_rows(&[0; 15]),
            Err(EncodeError::Rows(_))
        ));
        stream.write_rows(&[0; 16]).expect("one row");
        assert!(matches!(stream.finish(), Err(EncodeError::Rows(_))));
        let mut stream = PngRows::new(4, 2, &options).expect("stream");
        assert!(matches!(
            stream.write_rows(&[0; 48]),
            Err(EncodeError::Rows(_))
        ));
        // The stored fallback's rows (a 1 x 2 image's data is too small to
        // compress), counted the same way.
        let mut stream = PngRows::new(1, 2, &options).expect("stream");
        stream.write_rows(&[7; 8]).expect("two rows");
        let PngFinish::Stored(mut stored) = stream.finish().expect("ends") else {
            panic!("a 1 x 2 image compressed")
        };
        assert!(matches!(
            stored.write_rows(&[0; 3]),
            Err(EncodeError::Rows(_))
        ));
        assert!(matches!(
            stored.write_rows(&[0; 12]),
            Err(EncodeError::Rows(_))
        ));
        stored.write_rows(&[7; 4]).expect("one row");
        assert!(matches!(stored.finish(), Err(EncodeError::Rows(_))));
    }

    /// Premultiplied pixels of values at and beside every code's rounding tie
    /// (found through the EOTF, not the quantiser's tables), a sweep, and the
    /// awkward ones, under every kind of alpha.
    fn awkward_pixels() -> Vec<[f64; 4]> {
        let mut values = vec![0.0, -0.0, -1.0, f64::NAN, f64::INFINITY, 1.0, 1.5, 5e-324];
        for k in 1..=255u32 {
            let tie = crate::colour::srgb_decode((f64::from(k) - 0.5) / 255.0);
            for d in -2i64..=2 {
                values.push(f64::from_bits((tie.to_bits() as i64 + d) as u64));
            }
        }
        values.extend((0..2000).map(|i| f64::from(i) / 1999.0));
        let alphas = [1.0, 1.0, 1.0, 0.5, 0.0, f64::NAN, 0.25, 1.0, 0.999];
        let mut pixels = Vec::new();
        for (i, w) in values.windows(3).enumerate() {
            let a = alphas[i % alphas.len()];
            // Premultiplied: colour times alpha where alpha is a number.
            let p = if a.is_nan() { 0.0 } else { a };
            pixels.push([w[0] * p, w[1] * p, w[2] * p, a]);
        }
        pixels
    }

    #[test]
    fn eight_bit_rows_have_the_contract_codes_for_every_alpha_and_awkward_value() {
        let pixels = awkward_pixels();
        for scale_stops in [0.0, 1.0, -2.5] {
            let options = PngOptions {
                exposure: scale_stops,
                ..PngOptions::default()
            };
            let scale = f64::exp2(scale_stops);
            // Odd widths: every vector kernel ends on a tail.
            for width in [1, 7, 13, pixels.len()] {
                for row in pixels.chunks(width) {
                    let mut out = vec![0xAA; row.len() * 4];
                    quantise_rows(row, &options, &mut out);
                    for (o, &pixel) in out.chunks_exact(4).zip(row) {
                        assert_eq!(
                            o,
                            contract_codes(pixel, scale),
                            "{pixel:?} at 2^{scale_stops}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn display_p3_rows_on_lanes_give_each_pixels_codes() {
        // The row path (primaries per pixel, the table on vector lanes,
        // alpha apart) against the per-pixel coder (one lookup at a time).
        let mut pixels = awkward_pixels();
        // Colours the P3 matrix takes out of range on either side.
        pixels.extend([
            [1.0, 0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0, 1.0],
            [0.0, 0.0, 1.0, 0.5],
        ]);
        let mut differing_from_srgb = 0;
        for scale_stops in [0.0, 1.0, -2.5] {
            let options = PngOptions {
                exposure: scale_stops,
                space: PngSpace::DisplayP3,
                ..PngOptions::default()
            };
            let coder = Coder::of(&options);
            for width in [1, 7, 13, pixels.len()] {
                for row in pixels.chunks(width) {
                    let mut out = vec![0xAA; row.len() * 4];
                    quantise_rows(row, &options, &mut out);
                    for (o, &pixel) in out.chunks_exact(4).zip(row) {
                        let expected = coder.codes(pixel).map(|c| c as u8);
                        assert_eq!(o, expected, "{pixel:?} at 2^{scale_stops}");
                        let srgb = codes(coder.q, coder.scale, pixel).map(|c| c as u8);
                        differing_from_srgb += usize::from(o != srgb);
                    }
                }
            }
        }
        // The matrix was applied (P3 codes are not sRGB's).
        assert!(differing_from_srgb > 1000, "{differing_from_srgb}");
    }

    #[test]
    fn view_rows_give_each_pixels_codes() {
        // The row paths of the views (ACES 2.0's batch of visible colours,
        // PBR Neutral on lanes, runs of equal pixels) against the per-pixel
        // coder, the scalar view one pixel at a time: HDR values, runs, every
        // kind of alpha.
        let mut pixels = Vec::new();
        for (i, p) in awkward_pixels().into_iter().enumerate() {
            let hdr = p.map(|v| v * 16.0);
            pixels.push(p);
            if i % 5 == 0 {
                // A run: the same pixel again, and again after a hidden one.
                pixels.extend([p, p, [0.0; 4], p]);
            }
            pixels.push([hdr[0], hdr[1], hdr[2], p[3]]);
        }
        for view in [View::PbrNeutral, View::Aces2, View::FalseColour] {
            for space in [PngSpace::Srgb, PngSpace::DisplayP3, PngSpace::Rec2100Pq] {
                if view == View::FalseColour && space != PngSpace::Srgb {
                    continue;
                }
                for bits in [Bits::Eight, Bits::Sixteen] {
                    for exposure in [0.0, 1.5, -3.0] {
                        let options = PngOptions {
                            exposure,
                            bits,
                            space,
                            view,
                        };
                        let coder = Coder::of(&options);
                        let wide = options.depth() == Bits::Sixteen;
                        let (mut differ, mut worst, mut total) = (0usize, 0u16, 0usize);
                        for width in [1, 7, pixels.len()] {
                            for row in pixels.chunks(width) {
                                let per_pixel = if wide { 8 } else { 4 };
                                let mut out = vec![0xAA; row.len() * per_pixel];
                                quantise_rows(row, &options, &mut out);
                                for (o, &pixel) in out.chunks_exact(per_pixel).zip(row) {
                                    let got: Vec<u16> = if wide {
                                        o.chunks_exact(2)
                                            .map(|b| u16::from_be_bytes([b[0], b[1]]))
                                            .collect()
                                    } else {
                                        o.iter().map(|&b| u16::from(b)).collect()
                                    };
                                    let expected = coder.codes(pixel);
                                    let off = got
                                        .iter()
                                        .zip(expected)
                                        .map(|(&g, e)| g.abs_diff(e))
                                        .max()
                                        .unwrap_or(0);
                                    assert_eq!(got[3], expected[3], "alpha of {pixel:?}");
                                    differ += usize::from(off > 0);
                                    total += 1;
                                    worst = worst.max(off);
                                }
                            }
                        }
                        if view == View::Aces2 && space == PngSpace::Rec2100Pq {
                            // PQ takes the fast lanes (f32 functions within a
                            // few ulps): a 16-bit PQ code may move by one
                            // (0.4 % of these pixels).
                            assert!(
                                worst <= 1 && differ * 100 <= total,
                                "{options:?}: {differ} of {total} differ, worst {worst}"
                            );
                        } else if view == View::Aces2 {
                            // The lanes' transcendentals are correctly
                            // rounded, libm's within 0.82 ulp: a value on a
                            // rounding tie may take the other code.
                            assert!(
                                worst <= 1 && differ * 1000 <= total,
                                "{options:?}: {differ} of {total} differ, worst {worst}"
                            );
                        } else {
                            assert_eq!(differ, 0, "{options:?}");
                        }
                    }
                }
            }
        }
    }
}
