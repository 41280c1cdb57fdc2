//! Framing: the signature and the chunks around the image data (IHDR, the
//! space's sRGB or cICP chunk, IDAT, IEND), as the png crate writes them.

use super::{Bits, PngOptions, PngSpace};
use crate::encode::EncodeError;

/// The IEND chunk that ends every PNG file: no data, and its CRC.
pub(super) const IEND: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82];

/// The png crate's encoder for an image of `options`: RGBA at its depth,
/// with the sRGB chunk for sRGB (the png crate adds gAMA/cHRM only when
/// asked, and is not asked).
pub(super) fn encoder<W: std::io::Write>(
    out: W,
    width: u32,
    height: u32,
    options: &PngOptions,
) -> ::png::Encoder<'static, W> {
    let mut encoder = ::png::Encoder::new(out, width, height);
    encoder.set_color(::png::ColorType::Rgba);
    encoder.set_depth(if options.depth() == Bits::Sixteen {
        ::png::BitDepth::Sixteen
    } else {
        ::png::BitDepth::Eight
    });
    if options.space == PngSpace::Srgb {
        encoder.set_source_srgb(::png::SrgbRenderingIntent::Perceptual);
    }
    encoder
}

/// Writes the signature, IHDR (and sRGB) and, for the other spaces, the
/// cICP chunk: the png crate reads cICP but does not write it from `Info`,
/// so it goes in by hand, after IHDR and before the image data (PNG third
/// edition, 11.3.2.6), and with no sRGB chunk beside it.
pub(super) fn write_header<W: std::io::Write>(
    encoder: ::png::Encoder<'static, W>,
    options: &PngOptions,
) -> Result<::png::Writer<W>, EncodeError> {
    let mut writer = encoder.write_header()?;
    if let Some(cicp) = options.space.cicp() {
        writer.write_chunk(::png::chunk::cICP, &cicp)?;
    }
    Ok(writer)
}

/// The PNG file around zlib-compressed image data: signature, IHDR, the
/// colour chunk, IDAT, IEND.
pub(super) fn frame_png(
    width: u32,
    height: u32,
    options: &PngOptions,
    zlib: &[u8],
) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(zlib.len() + 1024);
    {
        let mut writer = write_header(encoder(&mut out, width, height, options), options)?;
        // One IDAT up to the largest chunk PNG allows, as the png crate splits.
        for chunk in zlib.chunks(i32::MAX as usize) {
            writer.write_chunk(::png::chunk::IDAT, chunk)?;
        }
        writer.finish()?;
    }
    Ok(out)
}
