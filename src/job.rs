//! One render job from validated scene to encoded file: the pipeline the CLI and
//! the HTTP service share, so both give the same bytes for the same request.

use std::time::{Duration, Instant};

use crate::encode::exr::ExrOptions;
use crate::encode::png::PngOptions;
use crate::encode::{encode_exr, encode_png, EncodeError};
use crate::film::Film;
use crate::render::{render_with, Cancelled, RenderOptions};
use crate::scene::{Bits, Format, Output, Scene};

/// An encoded image and what it cost.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// Its media type (`image/png` or `image/x-exr`).
    pub content_type: &'static str,
    /// Wall time of the render.
    pub render_time: Duration,
    /// Wall time of the encode.
    pub encode_time: Duration,
}

/// Why a job produced no file.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The render was cancelled (its time limit passed).
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
    /// The encoder failed.
    #[error(transparent)]
    Encode(#[from] EncodeError),
}

/// The media type of a format.
pub fn content_type(format: Format) -> &'static str {
    match format {
        Format::Png => "image/png",
        Format::Exr => "image/x-exr",
    }
}

/// Encodes `film` in `format` with the request's output settings.
pub fn encode(film: &Film, output: &Output, format: Format) -> Result<Vec<u8>, EncodeError> {
    match format {
        Format::Png => encode_png(
            film,
            &PngOptions {
                exposure: output.exposure,
                sixteen_bit: output.bits == Bits::Sixteen,
            },
        ),
        Format::Exr => encode_exr(
            film,
            &ExrOptions {
                precision: output.precision,
                compression: output.compression,
            },
        ),
    }
}

/// Renders `scene` and encodes it as `format`.
pub fn run(scene: &Scene, format: Format, options: &RenderOptions) -> Result<Rendered, JobError> {
    let start = Instant::now();
    let film = render_with(scene, options)?;
    let rendered = Instant::now();
    let bytes = encode(&film, &scene.output, format)?;
    Ok(Rendered {
        bytes,
        content_type: content_type(format),
        render_time: rendered - start,
        encode_time: rendered.elapsed(),
    })
}
