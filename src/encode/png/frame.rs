//! Framing: the signature and the chunks around the image data (IHDR, the
//! space's sRGB or cICP chunk, IDAT, IEND), as the png crate writes them.

use super::{Bits, PngOptions, PngSpace};
use crate::encode::EncodeError;

/// The IEND chunk that ends every PNG file: no data, and its CRC.
pub(super) const IEND: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82];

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
        let mut encoder = ::png::Encoder::new(&mut out, width, height);
        encoder.set_color(::png::ColorType::Rgba);
        encoder.set_depth(if options.depth() == Bits::Sixteen {
            ::png::BitDepth::Sixteen
        } else {
            ::png::BitDepth::Eight
        });
        if options.space == PngSpace::Srgb {
            // Writes only the sRGB chunk: the png crate adds gAMA/cHRM only when asked.
            encoder.set_source_srgb(::png::SrgbRenderingIntent::Perceptual);
        }
        let mut writer = encoder.write_header()?;
        if let Some(cicp) = options.space.cicp() {
            // The png crate reads cICP but does not write it from `Info`: it
            // goes in by hand, after IHDR and before the image data (PNG third
            // edition, 11.3.2.6), and with no sRGB chunk beside it.
            writer.write_chunk(::png::chunk::cICP, &cicp)?;
        }
        // One IDAT up to the largest chunk PNG allows, as the png crate splits.
        for chunk in zlib.chunks(i32::MAX as usize) {
            writer.write_chunk(::png::chunk::IDAT, chunk)?;
        }
        writer.finish()?;
    }
    Ok(out)
}
