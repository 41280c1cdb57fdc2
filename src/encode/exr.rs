//! Scene-linear OpenEXR: R, G, B, A premultiplied, Rec.709 primaries, D65 white.
//! Values are written as the model computed them: no exposure, no clamp.

use std::io::Cursor;

use exr::meta::attribute::Chromaticities;
use exr::prelude::*;
use half::slice::HalfFloatSliceExt;

use super::EncodeError;
use crate::film::Film;
use crate::scene::{Compression as Method, Precision};

/// EXR choices of a request.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExrOptions {
    /// f32 or f16 samples.
    pub precision: Precision,
    /// Block compression.
    pub compression: Method,
}

/// Rec.709 / sRGB primaries with the D65 white point (CIE 1931 xy).
pub const REC709_CHROMATICITIES: Chromaticities = Chromaticities {
    red: Vec2(0.64, 0.33),
    green: Vec2(0.30, 0.60),
    blue: Vec2(0.15, 0.06),
    white: Vec2(0.3127, 0.3290),
};

/// The largest finite half, 65504.
const HALF_MAX: f32 = 65504.0;

fn compression(method: Method) -> exr::compression::Compression {
    use exr::compression::Compression as C;
    match method {
        Method::None => C::Uncompressed,
        Method::Rle => C::RLE,
        Method::Zips => C::ZIP1,
        Method::Zip => C::ZIP16,
        Method::Piz => C::PIZ,
        Method::Pxr24 => C::PXR24,
    }
}

fn channel(name: &str, values: Vec<f32>, precision: Precision) -> AnyChannel<FlatSamples> {
    let samples = match precision {
        Precision::Float => FlatSamples::F32(values),
        Precision::Half => {
            // f16 rounds values above 65504 to +Inf; clamp first so they stay finite.
            let clamped: Vec<f32> = values.into_iter().map(|v| v.min(HALF_MAX)).collect();
            let mut half = vec![f16::ZERO; clamped.len()];
            // The slice conversion uses the CPU's F16C instructions where it has
            // them (found at run time), 8 values per instruction; it rounds to
            // nearest even, as `f16::from_f32` does, so the bits are the same.
            half.convert_from_f32_slice(&clamped);
            FlatSamples::F16(half)
        }
    };
    AnyChannel::new(name, samples)
}

/// Encodes `film` as an EXR file (one scan-line layer, increasing y).
pub fn encode_exr(film: &Film, options: &ExrOptions) -> std::result::Result<Vec<u8>, EncodeError> {
    let size = (film.width as usize, film.height as usize);
    let px = &film.pixels;
    let channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = ["R", "G", "B", "A"]
        .iter()
        .enumerate()
        .map(|(c, name)| {
            // The film is within f32's range by construction: the cast only rounds.
            channel(
                name,
                px.iter().map(|p| p[c] as f32).collect(),
                options.precision,
            )
        })
        .collect();
    let encoding = Encoding {
        compression: compression(options.compression),
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        size,
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(channels),
    );
    let mut image = Image::from_layer(layer);
    image.attributes.chromaticities = Some(REC709_CHROMATICITIES);
    let mut out = Cursor::new(Vec::new());
    let writer = image.write();
    if options.compression == Method::None {
        // Nothing to compress: skip building a thread pool.
        writer.non_parallel().to_buffered(&mut out)?;
    } else {
        writer.to_buffered(&mut out)?;
    }
    Ok(out.into_inner())
}
