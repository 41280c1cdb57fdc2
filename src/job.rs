//! One render job from validated scene to encoded file: the pipeline the CLI and
//! the HTTP service share, so both give the same bytes for the same request.

use std::time::{Duration, Instant};

use crate::encode::exr::ExrOptions;
use crate::encode::png::{bytes_per_pixel, quantise_rows, write_png, PngOptions};
use crate::encode::{encode_exr, encode_png, EncodeError};
use crate::film::Film;
use crate::render::{render_rows_into, render_with, Cancelled, RenderOptions};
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

/// The PNG settings of a request.
fn png_options(output: &Output) -> PngOptions {
    PngOptions {
        exposure: output.exposure,
        sixteen_bit: output.bits == Bits::Sixteen,
    }
}

/// Encodes `film` in `format` with the request's output settings.
pub fn encode(film: &Film, output: &Output, format: Format) -> Result<Vec<u8>, EncodeError> {
    match format {
        Format::Png => encode_png(film, &png_options(output)),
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
///
/// A PNG is made row by row, each rendered row quantised straight into the
/// file's samples ([`render_rows_into`]): the same bytes as encoding the whole
/// film, without the film's memory (8 MiB at 512²) and its page faults. Its
/// `render_time` then includes quantising, and `encode_time` is the deflate.
pub fn run(scene: &Scene, format: Format, options: &RenderOptions) -> Result<Rendered, JobError> {
    let start = Instant::now();
    if format == Format::Png {
        let png = png_options(&scene.output);
        let mut samples =
            vec![0u8; scene.width as usize * scene.height as usize * bytes_per_pixel(&png)];
        render_rows_into(scene, options, &mut samples, |row, out| {
            quantise_rows(row, &png, out)
        })?;
        let rendered = Instant::now();
        let bytes = write_png(scene.width, scene.height, &samples, &png)?;
        return Ok(Rendered {
            bytes,
            content_type: content_type(format),
            render_time: rendered - start,
            encode_time: rendered.elapsed(),
        });
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_streamed_png_has_the_bytes_of_the_encoded_film() {
        for body in [
            &br#"{"width":37,"height":21,"samples":3,"floor":true,"background":[0.1,0.2,0.3,0.4]}"#
                [..],
            br#"{"width":20,"height":9,"output":{"bits":16,"exposure":1.5}}"#,
            br#"{"geometry":"torus","width":24,"height":17,"samples":"auto"}"#,
        ] {
            let scene = crate::scene::parse(body).expect("valid");
            let options = RenderOptions::default();
            let streamed = run(&scene, Format::Png, &options).expect("renders");
            let film = render_with(&scene, &options).expect("renders");
            let whole = encode(&film, &scene.output, Format::Png).expect("encodes");
            assert_eq!(streamed.bytes, whole);
        }
    }
}
