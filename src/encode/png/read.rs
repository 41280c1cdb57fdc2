//! PNG files back to their codes, for comparing previews (contract 8.1):
//! a still, non-interlaced image of 8 or 16 bits whose cICP chunk (or its
//! absence) names one of the PNG spaces; and the compare's heat map, an
//! opaque 8-bit sRGB image.

use super::{Bits, PngSpace};
use crate::encode::EncodeError;

/// A PNG's samples as codes: straight-alpha RGBA, row-major from the top
/// left, each code in [0, 2^bits - 1] (grey is spread to R, G and B, and a
/// missing alpha is opaque).
#[derive(Clone, Debug, PartialEq)]
pub struct PngCodes {
    /// Pixels per row, at least 1.
    pub width: u32,
    /// Rows, at least 1.
    pub height: u32,
    /// The samples' depth.
    pub bits: Bits,
    /// The space its cICP chunk names (sRGB without one).
    pub space: PngSpace,
    /// `width * height` pixels of `[r, g, b, a]`.
    pub rgba: Vec<[u16; 4]>,
}

/// Why a PNG file cannot be compared.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The png crate could not read it.
    #[error("not a readable PNG: {0}")]
    Decode(#[from] ::png::DecodingError),
    /// Fewer rows than the header says.
    #[error("the image data ends before its last row")]
    Truncated,
    /// An APNG (acTL chunk).
    #[error("an animated PNG: compare takes still images")]
    Animated,
    /// Adam7 interlacing.
    #[error("an interlaced PNG: compare takes non-interlaced images")]
    Interlaced,
    /// A cICP chunk naming none of the PNG spaces, or narrow range.
    #[error(
        "cICP ({0}, {1}, {2}, {3}) is none of (1, 13, 0, 1) srgb, (12, 13, 0, 1) display-p3, (9, 16, 0, 1) rec2100-pq"
    )]
    Cicp(u8, u8, u8, u8),
    /// Samples of neither 8 nor 16 bits (after palette expansion).
    #[error("{0}-bit samples: compare takes 8 or 16")]
    Depth(u8),
    /// A side past `max_dimension`.
    #[error("{width}x{height} is over the {max} pixel limit on a side")]
    TooLarge {
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// The limit.
        max: u32,
    },
}

/// The space of a cICP chunk's code points (ITU-T H.273), or of none.
fn space_of(cicp: Option<::png::CodingIndependentCodePoints>) -> Result<PngSpace, ReadError> {
    let Some(c) = cicp else {
        return Ok(PngSpace::Srgb);
    };
    let points = (
        c.color_primaries,
        c.transfer_function,
        c.matrix_coefficients,
    );
    match (points, c.is_video_full_range_image) {
        ((1, 13, 0), true) => Ok(PngSpace::Srgb),
        ((12, 13, 0), true) => Ok(PngSpace::DisplayP3),
        ((9, 16, 0), true) => Ok(PngSpace::Rec2100Pq),
        _ => Err(ReadError::Cicp(
            c.color_primaries,
            c.transfer_function,
            c.matrix_coefficients,
            u8::from(c.is_video_full_range_image),
        )),
    }
}

/// The codes of PNG file `bytes`, neither side over `max_dimension`.
pub fn read_png(bytes: &[u8], max_dimension: u32) -> Result<PngCodes, ReadError> {
    let mut decoder = ::png::Decoder::new(std::io::Cursor::new(bytes));
    // Palettes and low-bit grey to 8 bits, tRNS to alpha; 16 bits stay 16.
    decoder.set_transformations(::png::Transformations::EXPAND);
    // The decoder's own budget (64 MiB by default) is below an 8192² RGBA
    // of 16 bits; the side limit below bounds the allocation instead.
    decoder.set_limits(::png::Limits { bytes: usize::MAX });
    let mut reader = decoder.read_info()?;
    let info = reader.info();
    let (width, height) = (info.width, info.height);
    if width > max_dimension || height > max_dimension {
        return Err(ReadError::TooLarge {
            width,
            height,
            max: max_dimension,
        });
    }
    if info.animation_control.is_some() {
        return Err(ReadError::Animated);
    }
    if info.interlaced {
        return Err(ReadError::Interlaced);
    }
    let space = space_of(info.coding_independent_code_points)?;
    let (colour, depth) = reader.output_color_type();
    let bits = match depth {
        ::png::BitDepth::Eight => Bits::Eight,
        ::png::BitDepth::Sixteen => Bits::Sixteen,
        other => return Err(ReadError::Depth(other as u8)),
    };
    // Row by row into the codes: the decoded samples are never all held
    // (at 1024², 4 MiB less to fault in beside the codes' 8).
    let mut rgba = Vec::with_capacity(width as usize * height as usize);
    while let Some(row) = reader.next_row()? {
        extend_codes(&mut rgba, row.data(), colour, bits);
    }
    if rgba.len() != width as usize * height as usize {
        return Err(ReadError::Truncated);
    }
    Ok(PngCodes {
        width,
        height,
        bits,
        space,
        rgba,
    })
}

/// Sample bytes of `colour` at `bits` as RGBA codes onto `out`, each
/// pixel read straight from its bytes.
fn extend_codes(out: &mut Vec<[u16; 4]>, samples: &[u8], colour: ::png::ColorType, bits: Bits) {
    let channels = match colour {
        ::png::ColorType::Rgba => 4,
        ::png::ColorType::Rgb => 3,
        ::png::ColorType::GrayscaleAlpha => 2,
        // Grey; an indexed image is RGB(A) after EXPAND.
        _ => 1,
    };
    let (size, opaque) = match bits {
        Bits::Eight => (1, 255),
        Bits::Sixteen => (2, u16::MAX),
    };
    out.extend(samples.chunks_exact(channels * size).map(|pixel| {
        let value = |c: usize| match bits {
            Bits::Eight => u16::from(pixel[c]),
            Bits::Sixteen => u16::from_be_bytes([pixel[2 * c], pixel[2 * c + 1]]),
        };
        match channels {
            4 => [value(0), value(1), value(2), value(3)],
            3 => [value(0), value(1), value(2), opaque],
            2 => [value(0), value(0), value(0), value(1)],
            _ => [value(0), value(0), value(0), opaque],
        }
    }));
}

/// An opaque 8-bit sRGB PNG (an sRGB chunk, no alpha) of `rgb`, three bytes
/// a pixel, row-major: the compare's heat map.
pub fn encode_opaque_srgb8(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::new();
    {
        let mut encoder = ::png::Encoder::new(&mut out, width, height);
        encoder.set_color(::png::ColorType::Rgb);
        encoder.set_depth(::png::BitDepth::Eight);
        encoder.set_source_srgb(::png::SrgbRenderingIntent::Perceptual);
        encoder.set_compression(::png::Compression::Fast);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(rgb)?;
        writer.finish()?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encode::png::{write_png, PngOptions};

    fn options(space: PngSpace, bits: Bits) -> PngOptions {
        PngOptions {
            space,
            bits,
            ..PngOptions::default()
        }
    }

    #[test]
    fn a_written_png_reads_back_to_its_codes_and_space() {
        let samples8: Vec<u8> = (0..2 * 3 * 4).map(|i| (i * 11) as u8).collect();
        for space in [PngSpace::Srgb, PngSpace::DisplayP3] {
            let file = write_png(2, 3, &samples8, &options(space, Bits::Eight)).unwrap();
            let read = read_png(&file, 8192).unwrap();
            assert_eq!(
                (read.width, read.height, read.bits, read.space),
                (2, 3, Bits::Eight, space)
            );
            let flat: Vec<u8> = read.rgba.iter().flatten().map(|&c| c as u8).collect();
            assert_eq!(flat, samples8);
        }
        let samples16: Vec<u8> = (0..2 * 2 * 8).map(|i| (i * 37) as u8).collect();
        let file = write_png(
            2,
            2,
            &samples16,
            &options(PngSpace::Rec2100Pq, Bits::Sixteen),
        )
        .unwrap();
        let read = read_png(&file, 8192).unwrap();
        assert_eq!(
            (read.bits, read.space),
            (Bits::Sixteen, PngSpace::Rec2100Pq)
        );
        assert_eq!(
            read.rgba[0],
            [37, 74 * 256 + 111, 148 * 256 + 185, 222 * 256 + 3]
        );
    }

    #[test]
    fn unknown_cicp_and_oversized_images_are_refused() {
        let c = |p, t, full| {
            Some(::png::CodingIndependentCodePoints {
                color_primaries: p,
                transfer_function: t,
                matrix_coefficients: 0,
                is_video_full_range_image: full,
            })
        };
        assert!(matches!(space_of(c(1, 13, true)), Ok(PngSpace::Srgb)));
        assert!(matches!(
            space_of(c(9, 18, true)),
            Err(ReadError::Cicp(9, 18, 0, 1))
        ));
        assert!(matches!(
            space_of(c(12, 13, false)),
            Err(ReadError::Cicp(12, 13, 0, 0))
        ));
        let file = write_png(3, 1, &[0; 12], &options(PngSpace::Srgb, Bits::Eight)).unwrap();
        assert!(matches!(
            read_png(&file, 2),
            Err(ReadError::TooLarge { .. })
        ));
        assert!(matches!(
            read_png(b"not a png", 8),
            Err(ReadError::Decode(_))
        ));
    }

    #[test]
    fn the_heat_map_is_opaque_srgb() {
        let file = encode_opaque_srgb8(2, 1, &[0, 80, 255, 255, 0, 0]).unwrap();
        let read = read_png(&file, 8).unwrap();
        assert_eq!(read.rgba, [[0, 80, 255, 255], [255, 0, 0, 255]]);
        // An sRGB chunk, which the decoder reports.
        let decoder = ::png::Decoder::new(std::io::Cursor::new(&file));
        assert!(decoder.read_info().unwrap().info().srgb.is_some());
    }
}
