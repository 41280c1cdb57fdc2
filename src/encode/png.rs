//! sRGB PNG, 8 or 16 bits, straight alpha, with an sRGB chunk (perceptual) and
//! no gAMA, cHRM or iCCP. This is the only place the sRGB OETF is applied.

use rayon::prelude::*;

use super::quantise::Quantiser;
use super::EncodeError;
use crate::film::Film;

/// PNG choices of a request.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PngOptions {
    /// Stops: the image is scaled by `2^exposure` after un-premultiplying.
    pub exposure: f64,
    /// 8 or 16.
    pub sixteen_bit: bool,
}

/// Quantises a premultiplied film to straight-alpha sRGB codes, row-major RGBA.
///
/// Per pixel (contract section 5): `rgb / alpha` (0 where alpha = 0), times
/// `2^exposure`, clamped to [0, 1], sRGB OETF, `floor(V * max + 0.5)`; alpha
/// quantised the same way without the OETF.
pub fn quantise(film: &Film, options: &PngOptions) -> Vec<u16> {
    let mut out = vec![0u16; film.pixels.len() * 4];
    quantise_with(film, options, &mut out, 1, |o, code| o[0] = code);
    out
}

/// The quantisation loop, writing each code through `store` into `stride`
/// elements of `out` (row-parallel; no intermediate buffer).
fn quantise_with<E: Send>(
    film: &Film,
    options: &PngOptions,
    out: &mut [E],
    stride: usize,
    store: impl Fn(&mut [E], u16) + Sync,
) {
    let q = if options.sixteen_bit {
        Quantiser::sixteen()
    } else {
        Quantiser::eight()
    };
    let scale = options.exposure.exp2();
    let per_pixel = 4 * stride;
    out.par_chunks_mut(per_pixel * film.width as usize)
        .zip(film.pixels.par_chunks(film.width as usize))
        .for_each(|(row_out, row_in)| {
            for (o, &[r, g, b, a]) in row_out.chunks_exact_mut(per_pixel).zip(row_in) {
                // (rgb / alpha) * 2^exposure, in this order, as the contract writes it:
                // folding the two into one factor would round differently.
                // Where every ray hit (a = 1, the common case) and there is no
                // exposure, both operations are exact identities and are skipped.
                let straight = |c: f64| {
                    if a == 1.0 && scale == 1.0 {
                        c
                    } else if a > 0.0 {
                        c / a * scale
                    } else {
                        0.0
                    }
                };
                let codes = [
                    q.code(straight(r)),
                    q.code(straight(g)),
                    q.code(straight(b)),
                    q.linear_code(a),
                ];
                for (slot, code) in o.chunks_exact_mut(stride).zip(codes) {
                    store(slot, code);
                }
            }
        });
}

/// Encodes `film` as a PNG file.
pub fn encode_png(film: &Film, options: &PngOptions) -> Result<Vec<u8>, EncodeError> {
    // The PNG sample bytes directly: one byte per 8-bit code, two (big-endian) per 16-bit.
    let stride = if options.sixteen_bit { 2 } else { 1 };
    let mut bytes = vec![0u8; film.pixels.len() * 4 * stride];
    if options.sixteen_bit {
        quantise_with(film, options, &mut bytes, 2, |o, code| {
            o.copy_from_slice(&code.to_be_bytes())
        });
    } else {
        quantise_with(film, options, &mut bytes, 1, |o, code| o[0] = code as u8);
    }
    let mut out = Vec::with_capacity(bytes.len() / 4 + 1024);
    {
        let mut encoder = ::png::Encoder::new(&mut out, film.width, film.height);
        encoder.set_color(::png::ColorType::Rgba);
        encoder.set_depth(if options.sixteen_bit {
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
        writer.write_image_data(&bytes)?;
        writer.finish()?;
    }
    Ok(out)
}
