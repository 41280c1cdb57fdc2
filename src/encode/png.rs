//! sRGB PNG, 8 or 16 bits, straight alpha, with an sRGB chunk (perceptual) and
//! no gAMA, cHRM or iCCP. Codes come from the exact quantiser (`quantise.rs`),
//! which applies the sRGB OETF of `crate::colour`.

use rayon::prelude::*;

use super::quantise::{EightBit, Quantiser};
use super::EncodeError;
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

/// The PNG choices of an answer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PngOptions {
    /// Stops: the image is scaled by `2^exposure` after un-premultiplying,
    /// finite, in [-126, 126].
    pub exposure: f64,
    /// Bit depth.
    pub bits: Bits,
}

/// Quantises a premultiplied film to straight-alpha sRGB codes, row-major RGBA.
///
/// Per pixel (contract section 5): `rgb / alpha` (0 where alpha = 0), times
/// `2^exposure`, clamped to [0, 1], sRGB OETF, `floor(V * max + 0.5)`; alpha
/// quantised the same way without the OETF.
pub fn quantise(film: &Film, options: &PngOptions) -> Vec<u16> {
    let q = quantiser(options);
    let scale = options.exposure.exp2();
    let mut out = vec![0u16; film.pixels.len() * 4];
    out.par_chunks_mut(4 * film.width as usize)
        .zip(film.pixels.par_chunks(film.width as usize))
        .for_each(|(row_out, row_in)| {
            for (o, &pixel) in row_out.chunks_exact_mut(4).zip(row_in) {
                o.copy_from_slice(&codes(q, scale, pixel));
            }
        });
    out
}

fn quantiser(options: &PngOptions) -> &'static Quantiser {
    if options.bits == Bits::Sixteen {
        Quantiser::sixteen()
    } else {
        Quantiser::eight()
    }
}

/// The four codes of one premultiplied pixel.
#[inline]
fn codes(q: &Quantiser, scale: f64, [r, g, b, a]: [f64; 4]) -> [u16; 4] {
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

/// PNG sample bytes of whole rows `pixels` into `out`: one byte per 8-bit
/// code, two (big-endian) per 16-bit code.
pub fn quantise_rows(pixels: &[[f64; 4]], options: &PngOptions, out: &mut [u8]) {
    let q = quantiser(options);
    let scale = options.exposure.exp2();
    if options.bits == Bits::Sixteen {
        for (o, &pixel) in out.chunks_exact_mut(8).zip(pixels) {
            for (slot, code) in o.chunks_exact_mut(2).zip(codes(q, scale, pixel)) {
                slot.copy_from_slice(&code.to_be_bytes());
            }
        }
    } else if scale == 1.0 {
        // The encoder's common case, on the fixed-size 8-bit table.
        let t = EightBit::get();
        for (o, &[r, g, b, a]) in out.chunks_exact_mut(4).zip(pixels) {
            let rgba = if a == 1.0 {
                [t.code(r), t.code(g), t.code(b), 255]
            } else {
                codes(q, scale, [r, g, b, a]).map(|c| c as u8)
            };
            o.copy_from_slice(&rgba);
        }
    } else {
        for (o, &pixel) in out.chunks_exact_mut(4).zip(pixels) {
            for (slot, code) in o.iter_mut().zip(codes(q, scale, pixel)) {
                *slot = code as u8;
            }
        }
    }
}

/// Bytes per pixel of the PNG samples: 4 at 8 bits, 8 at 16.
pub fn bytes_per_pixel(options: &PngOptions) -> usize {
    if options.bits == Bits::Sixteen {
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
    bytes
        .par_chunks_mut(width * bytes_per_pixel(options))
        .zip(film.pixels.par_chunks(width))
        .for_each(|(out, row)| quantise_rows(row, options, out));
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
///
/// Filtering and deflating are one sequential stream. (Overlapping them with
/// quantising, bands quantised on the pool while this thread deflated,
/// measured slower on two cores: 2.5-2.9 ms against 2.1 ms at 512².)
pub fn write_png(
    width: u32,
    height: u32,
    samples: &[u8],
    options: &PngOptions,
) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(samples.len() / 4 + 1024);
    {
        let mut encoder = ::png::Encoder::new(&mut out, width, height);
        encoder.set_color(::png::ColorType::Rgba);
        encoder.set_depth(if options.bits == Bits::Sixteen {
            ::png::BitDepth::Sixteen
        } else {
            ::png::BitDepth::Eight
        });
        // Writes only the sRGB chunk: the png crate adds gAMA/cHRM only when asked.
        encoder.set_source_srgb(::png::SrgbRenderingIntent::Perceptual);
        // fdeflate's fast mode with the Sub filter: smooth shading compresses well
        // under Sub, and it is several times faster than adaptive filtering.
        encoder.set_compression(::png::Compression::Fast);
        encoder.set_filter(::png::Filter::Sub);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(samples)?;
        writer.finish()?;
    }
    Ok(out)
}
