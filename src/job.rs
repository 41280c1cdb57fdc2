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

/// The request's content hash: SHA-256 over the renderer's version and the
/// canonical form of the validated request and its encoding, first 16 bytes
/// in hex. The same hash always renders to the same bytes: the service's
/// ETag, and what `render-many` records to skip work already done.
pub fn request_hash(scene: &Scene, encoding: &Encoding) -> String {
    use sha2::{Digest, Sha256};
    let canonical = crate::scene::canonical_json(scene, encoding);
    let mut hasher = Sha256::new();
    hasher.update(concat!("swatch ", env!("CARGO_PKG_VERSION"), "\n"));
    hasher.update(canonical.as_bytes());
    hasher.finalize()[..16]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Bytes per pixel of the f64 RGBA film.
const FILM_BYTES: u64 = 32;
/// Bytes per pixel of the f64 layer film ([`crate::film::LayerPixel`]).
const LAYER_BYTES: u64 = 104;
/// Bytes per pixel adaptive sampling holds beside its film: the coarse
/// verdicts of pass 1 and the refine mask (measured: 36 B/px for a PNG
/// with "auto", of which 32 are the film).
const ADAPTIVE_BYTES: u64 = 16;

/// An honest upper estimate of the memory a job holds at its peak, bytes,
/// from the request alone (the service reserves it before rendering):
///
/// - PNG: the file's samples (`w·h·4`, or `·8` at 16 bits) twice (the samples
///   and the deflated file, which is at most about as large), plus with
///   `samples: "auto"` the film and pass 1's per-pixel state (32 + 16 B/px).
/// - EXR: the film (32 B/px), the layer film with layers (104 B/px), the
///   file (`w·h·channels·4`, or `·2` in half) and the encoder's copy of the
///   samples as it builds blocks (the same again), plus with `"auto"` the
///   16 B/px of pass 1.
///
/// `tests/memory.rs` holds it to measured peaks.
pub fn estimated_peak_bytes(scene: &Scene, encoding: &Encoding) -> u64 {
    let pixels = u64::from(scene.width) * u64::from(scene.height);
    let adaptive = matches!(scene.samples, crate::scene::Samples::Auto { .. });
    let per_pixel = match encoding {
        Encoding::Png(png) => {
            let samples = bytes_per_pixel(png) as u64;
            2 * samples
                + if adaptive {
                    FILM_BYTES + ADAPTIVE_BYTES
                } else {
                    0
                }
        }
        Encoding::Exr(exr) => {
            let sample = match exr.precision {
                crate::encode::Precision::Float => 4,
                crate::encode::Precision::Half => 2,
            };
            let file = exr.layers.channel_count() as u64 * sample;
            let layers = if exr.layers.any() { LAYER_BYTES } else { 0 };
            FILM_BYTES + layers + 2 * file + if adaptive { ADAPTIVE_BYTES } else { 0 }
        }
    };
    pixels * per_pixel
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
