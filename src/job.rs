//! One render job from validated scene to encoded file: the pipeline the CLI and
//! the HTTP service share, so both give the same bytes for the same request.

use std::time::{Duration, Instant};

use crate::encode::png::{bytes_per_pixel, quantise_rows, write_png};
use crate::encode::{encode_exr, encode_exr_layers, EncodeError, Encoding};
use crate::render::{render_rows_into, render_with, render_with_layers, Cancelled, RenderOptions};
use crate::scene::Scene;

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

/// Renders `scene` and encodes it as `encoding` says.
///
/// Adaptive sampling measures its error through the answer's display
/// transform ([`Encoding::display_exposure`]), so a PNG's exposure shapes
/// where it refines and an EXR's rays do not depend on a PNG-only field.
///
/// A PNG is made row by row, each rendered row quantised straight into the
/// file's samples ([`render_rows_into`]): the same bytes as encoding the whole
/// film, without the film's memory (8 MiB at 512²) and its page faults (with
/// adaptive sampling the renderer still makes a film, see there). Its
/// `render_time` then includes quantising, and `encode_time` is the deflate.
pub fn run(
    scene: &Scene,
    encoding: &Encoding,
    options: &RenderOptions,
) -> Result<Rendered, JobError> {
    let options = &RenderOptions {
        display_exposure: encoding.display_exposure(),
        ..*options
    };
    let start = Instant::now();
    let (bytes, rendered) = match encoding {
        Encoding::Png(png) => {
            let mut samples =
                vec![0u8; scene.width as usize * scene.height as usize * bytes_per_pixel(png)];
            render_rows_into(scene, options, &mut samples, |row, out| {
                quantise_rows(row, png, out)
            })?;
            let rendered = Instant::now();
            (
                write_png(scene.width, scene.height, &samples, png)?,
                rendered,
            )
        }
        Encoding::Exr(exr) if exr.layers.any() => {
            let (film, layers) = render_with_layers(scene, options)?;
            let rendered = Instant::now();
            (encode_exr_layers(&film, Some(&layers), exr)?, rendered)
        }
        Encoding::Exr(exr) => {
            let film = render_with(scene, options)?;
            let rendered = Instant::now();
            (encode_exr(&film, exr)?, rendered)
        }
    };
    Ok(Rendered {
        bytes,
        content_type: encoding.media_type(),
        render_time: rendered - start,
        encode_time: rendered.elapsed(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encode::encode;

    #[test]
    fn a_streamed_png_has_the_bytes_of_the_encoded_film() {
        for body in [
            &br#"{"width":37,"height":21,"samples":3,"floor":true,"background":[0.1,0.2,0.3,0.4]}"#
                [..],
            br#"{"width":20,"height":9,"output":{"bits":16,"exposure":1.5}}"#,
            br#"{"geometry":"torus","width":24,"height":17,"samples":"auto"}"#,
        ] {
            let scene = crate::scene::parse(body).expect("valid");
            let encoding = scene
                .output
                .encoding(crate::encode::Format::Png)
                .expect("srgb");
            let streamed = run(&scene, &encoding, &RenderOptions::default()).expect("renders");
            let options = RenderOptions {
                display_exposure: encoding.display_exposure(),
                ..RenderOptions::default()
            };
            let film = render_with(&scene, &options).expect("renders");
            let whole = encode(&film, &encoding).expect("encodes");
            assert_eq!(streamed.bytes, whole);
        }
    }
}
