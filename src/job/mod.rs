//! One render job from validated scene to encoded file: the pipeline the CLI and
//! the HTTP service share, so both give the same bytes for the same request.
//! It is their one door to the renderer: [`Options`] are the render settings
//! a caller of a job may choose, [`pool_share`] the share of the pool a job
//! takes beside others. A still is made here, a turntable's APNG in
//! `turntable.rs`, a contact sheet in `sheet.rs`.

pub mod compare;
mod file;
mod sheet;
mod turntable;

pub use sheet::{estimated_sheet_peak_bytes, run_sheet, run_sheet_into_file, sheet_hash};

use std::io::{BufWriter, Seek, Write};
use std::num::NonZeroUsize;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use crate::encode::exr::{lines_per_block, write_exr, write_exr_into, ExrOptions, ExrRows};
use crate::encode::png::{bytes_per_pixel, PngFinish, PngRows, RowCoder};
use crate::encode::{EncodeError, Encoding, Format, PngOptions};
use crate::render::{render_bands, render_rows_into, Cancelled, Passes, RenderOptions};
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
    /// A header the answer carries beside it (a comparison's `Delta-E`).
    pub header: Option<(&'static str, String)>,
}

impl Rendered {
    /// The file of `format`, its render timed from `start` to `rendered` and
    /// its encode from `rendered` to now: the one timing record of every
    /// answer (still, sheet, turntable). Rows are coded and compressed while
    /// later rows render, so the render's time holds most of the encode's
    /// work and the encode's is what is left after the last row.
    pub(crate) fn timed(
        bytes: Vec<u8>,
        format: Format,
        start: Instant,
        rendered: Instant,
    ) -> Rendered {
        Rendered {
            bytes,
            content_type: format.media_type(),
            render_time: rendered - start,
            encode_time: rendered.elapsed(),
            header: None,
        }
    }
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
    /// Writing the file failed ([`run_into_file`]); the caller names the file.
    #[error(transparent)]
    Write(#[from] std::io::Error),
    /// The job was given what its parser refuses (a bug of the caller).
    #[error("{0}")]
    Unanswerable(&'static str),
}

/// What the caller of a job decides about its render; everything else of
/// [`RenderOptions`] follows from the scene and the encoding.
#[derive(Clone, Copy, Debug, Default)]
pub struct Options<'a> {
    /// Set from another thread to stop the job early (a timed-out request):
    /// the job then fails with [`JobError::Cancelled`].
    pub cancel: Option<&'a AtomicBool>,
    /// At most this many of the pool's workers render the job's rows (see
    /// [`RenderOptions::workers`]); `None`: every worker. The bytes are the
    /// same whatever it is.
    pub workers: Option<NonZeroUsize>,
}

/// The workers a job takes while `running` jobs (this one included) render
/// at once: an equal share of the render pool, at least one (the renderer's
/// rule, [`crate::render::pool_share`]).
pub fn pool_share(running: usize) -> NonZeroUsize {
    crate::render::pool_share(running)
}

/// Renders `scene` and encodes it as `encoding` says.
///
/// Adaptive sampling measures its error through the answer's display
/// transform ([`Encoding::display_exposure`]), so a PNG's exposure shapes
/// where it refines and an EXR's rays do not depend on a PNG-only field.
pub fn run(scene: &Scene, encoding: &Encoding, options: &Options) -> Result<Rendered, JobError> {
    let options = &render_options(encoding, options);
    match (encoding, &scene.turntable) {
        (Encoding::Png(png), Some(turntable)) => {
            turntable::run_apng(scene, turntable, png, options)
        }
        (Encoding::Png(png), None) => run_png(scene, png, options),
        (Encoding::Exr(exr), _) => run_exr(scene, exr, options),
    }
}

/// The renderer's settings for a job's `options` and answer.
fn render_options<'a>(encoding: &Encoding, options: &Options<'a>) -> RenderOptions<'a> {
    RenderOptions {
        cancel: options.cancel,
        workers: options.workers,
        display_exposure: encoding.display_exposure(),
        display_view: encoding.display_view(),
        ..RenderOptions::default()
    }
}

/// A PNG is made row by row, each rendered row quantised straight into a
/// row of the file's samples ([`render_rows_into`]) and deflated in order
/// while later rows render: the same bytes as encoding the whole film,
/// without the film's memory (8 MiB at 512²) or the samples' (1 MiB), and
/// their page faults (with adaptive sampling, a band's film at a time). So
/// `render_time` includes quantising and most of the deflate, and
/// `encode_time` is the rest (the last rows, framing).
///
/// When the deflate comes out larger than stored blocks (the png crate's
/// fallback: noise, or a tiny image) the rows are rendered again into those:
/// rendering is deterministic, and keeping every image's samples for this
/// would cost more than the rare second render.
fn run_png(scene: &Scene, png: &PngOptions, options: &RenderOptions) -> Result<Rendered, JobError> {
    streamed_png(scene.width, scene.height, png, |write| {
        stream_png_rows(scene, png, options, write)
    })
}

/// A sample-row writer of a streamed PNG.
type WriteRows<'a> = dyn FnMut(&[u8]) -> Result<(), EncodeError> + Send + 'a;

/// A PNG of `width` x `height` whose sample rows `stream` hands to its
/// writer top to bottom, deflated as they come ([`run_png`]); `stream`
/// runs again into stored blocks when the deflate does not pay.
fn streamed_png(
    width: u32,
    height: u32,
    png: &PngOptions,
    stream: impl Fn(&mut WriteRows<'_>) -> Result<(), JobError>,
) -> Result<Rendered, JobError> {
    let start = Instant::now();
    let mut rows = PngRows::new(width, height, png)?;
    stream(&mut |band| rows.write_rows(band))?;
    let rendered = Instant::now();
    let bytes = match rows.finish()? {
        PngFinish::File(bytes) => bytes,
        PngFinish::Stored(mut stored) => {
            stream(&mut |band| stored.write_rows(band))?;
            stored.finish()?
        }
    };
    Ok(Rendered::timed(bytes, Format::Png, start, rendered))
}

/// Renders `scene` into `write` as PNG sample rows, top to bottom; the
/// first error of `write` ends the job (the render runs to its end, and
/// nothing more is written).
pub(crate) fn stream_png_rows(
    scene: &Scene,
    png: &PngOptions,
    options: &RenderOptions,
    mut write: impl FnMut(&[u8]) -> Result<(), EncodeError> + Send,
) -> Result<(), JobError> {
    let per_row = scene.width as usize * bytes_per_pixel(png);
    let mut failed = None;
    let coder = RowCoder::new(png);
    render_rows_into(
        scene,
        options,
        per_row,
        |row, out| coder.code_row(row, out),
        |band| {
            if failed.is_none() {
                failed = write(band).err();
            }
        },
    )?;
    match failed {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}

/// An EXR is rendered and written a band of [`band_rows`] rows at a time
/// ([`render_bands`], [`write_exr`]): the job holds the file and two bands,
/// never the whole film (512 MiB at 4096², 1.6 GiB more with layers), and
/// the bytes are those of encoding the whole film. Each band is written
/// while the next one renders, as a PNG's rows are deflated while later
/// rows render, so as for a PNG `render_time` runs until the last band is
/// rendered and `encode_time` is the rest (its blocks, the file's end).
fn run_exr(scene: &Scene, exr: &ExrOptions, options: &RenderOptions) -> Result<Rendered, JobError> {
    let start = Instant::now();
    let mut last_write = start;
    let bytes = write_exr(scene.width, scene.height, exr, |file| {
        exr_bands(scene, exr, options, file, &mut last_write)
    })?;
    Ok(Rendered::timed(bytes, Format::Exr, start, last_write))
}

/// The bands of an EXR job into its open file, each written while the next
/// renders; `last_write` is when the last band was handed over.
fn exr_bands<W: Write + Seek + Send>(
    scene: &Scene,
    exr: &ExrOptions,
    options: &RenderOptions,
    file: &mut ExrRows<'_, W>,
    last_write: &mut Instant,
) -> Result<(), JobError> {
    let rows = band_rows(scene.width, exr);
    let passes = if exr.layers.any() {
        Passes::WithLayers
    } else {
        Passes::Beauty
    };
    render_bands(scene, options, passes, rows, |band| {
        *last_write = Instant::now();
        file.write_band(&band.film, band.layers.as_ref().map(|l| &l.pixels[..]))?;
        Ok::<_, JobError>(())
    })
}

/// Bytes of the buffer between an EXR job and its file: a few blocks of a
/// wide image per `write` call (a 1024-wide f32 scan line is 16 KiB).
const FILE_BUFFER: usize = 256 * 1024;

/// [`run`] into `file` (empty, at its start), with the same bytes. An EXR's
/// blocks go to the file as each band is encoded ([`write_exr_into`]), so
/// the file is never also built in memory; other answers are made as
/// [`run`] makes them and written whole. An error leaves a partial file:
/// the caller writes to a temporary and renames it only on success
/// ([`crate::batch::replace_atomically`]).
pub fn run_into_file(
    scene: &Scene,
    encoding: &Encoding,
    options: &Options,
    file: &mut std::fs::File,
) -> Result<(), JobError> {
    match (encoding, &scene.turntable) {
        (Encoding::Exr(exr), None) => {
            let options = &render_options(encoding, options);
            let mut last_write = Instant::now();
            exr_into_file(file, scene.width, scene.height, exr, |rows| {
                exr_bands(scene, exr, options, rows, &mut last_write)
            })
        }
        _ => {
            let rendered = run(scene, encoding, options)?;
            file.write_all(&rendered.bytes)?;
            Ok(())
        }
    }
}

/// An EXR of `width` x `height` whose bands `produce` hands over, written
/// into `file` ([`write_exr_into`] through a buffer, write-back started as
/// it goes: `file.rs`).
fn exr_into_file(
    file: &mut std::fs::File,
    width: u32,
    height: u32,
    exr: &ExrOptions,
    produce: impl FnOnce(
        &mut ExrRows<'_, &mut BufWriter<file::WritebackFile<'_>>>,
    ) -> Result<(), JobError>,
) -> Result<(), JobError> {
    let out = BufWriter::with_capacity(FILE_BUFFER, file::WritebackFile::new(file));
    let mut out = write_exr_into(out, width, height, exr, produce)?;
    out.flush()?;
    Ok(())
}

/// Rows per band of an EXR job: [`crate::render::band_rows`] rounded down to a whole number of
/// the compression's blocks (at least one).
pub(crate) fn band_rows(width: u32, exr: &ExrOptions) -> usize {
    let lines = lines_per_block(exr.compression);
    (crate::render::band_rows(width) / lines).max(1) * lines
}

/// The request's content hash: SHA-256 over the renderer's version and the
/// canonical form of the validated request and its encoding, first 16 bytes
/// in hex. The same hash always renders to the same bytes: the service's
/// ETag, and what `render-many` records to skip work already done.
pub fn request_hash(scene: &Scene, encoding: &Encoding) -> String {
    content_hash(&crate::scene::canonical_json(scene, encoding))
}

/// SHA-256 of the renderer's version and `canonical`, first 16 bytes in hex.
fn content_hash(canonical: &str) -> String {
    use sha2::{Digest, Sha256};
    let mut hasher = Sha256::new();
    hasher.update(concat!("swatch ", env!("CARGO_PKG_VERSION"), "\n"));
    hasher.update(canonical.as_bytes());
    hasher.finalize()[..16]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Bytes per pixel of the f64 RGBA film.
pub(crate) const FILM_BYTES: u64 = 32;
/// Bytes per pixel of the f64 layer film ([`crate::film::LayerPixel`]).
pub(crate) const LAYER_BYTES: u64 = 104;
/// Bytes per pixel adaptive sampling holds beside its film: the coarse
/// verdicts of pass 1 and the refine mask (measured: 36 B/px for a PNG
/// with "auto", of which 32 are the film).
pub(crate) const ADAPTIVE_BYTES: u64 = 16;

/// An EXR answer's bytes per pixel, for the estimates of stills and sheets.
pub(crate) struct ExrPixel {
    /// In the file, uncompressed: `channels x` 4 (f32) or 2 (half).
    pub(crate) file: u64,
    /// In the films a banded render holds: [`FILM_BYTES`], and
    /// [`LAYER_BYTES`] beside it when the answer has layers.
    pub(crate) film: u64,
}

impl ExrPixel {
    pub(crate) fn of(exr: &crate::encode::ExrOptions) -> ExrPixel {
        let sample = exr.precision.bytes_per_sample() as u64;
        let layers = if exr.layers.any() { LAYER_BYTES } else { 0 };
        ExrPixel {
            file: exr.layers.channel_count() as u64 * sample,
            film: FILM_BYTES + layers,
        }
    }
}

/// An honest upper estimate of the memory a job holds at its peak, bytes,
/// from the request alone (the service reserves it before rendering):
///
/// - PNG: the file's samples (`w·h·4`, or `·8` at 16 bits) twice: the zlib
///   stream and the file framed around it at the end, each at most about
///   the samples' size (the stored fallback; a smooth render compresses
///   several times, and the samples themselves are never held), plus with
///   `samples: "auto"` two bands ([`crate::render::band_rows`] rows; one
///   when the image is one band): the film of the band being encoded and of
///   the one rendering beside it, and pass 1's per-pixel state (2 × 32 + 16
///   B/px).
/// - EXR: the file at its uncompressed size (`w·h·channels·4`, or `·2` in
///   half; a compressed file is smaller, but a block that does not shrink is
///   stored raw), plus two bands (`band_rows` rows; one when the image is
///   one band): the films (32 B/px) and, with layers, layer films (104
///   B/px) of the band being written and of the one rendering beside it,
///   the written band's encoded blocks before they are appended (the file's
///   bytes per pixel again), and with `"auto"` the 16 B/px of pass 1.
///
/// `tests/it/memory.rs` holds it to measured peaks.
pub fn estimated_peak_bytes(scene: &Scene, encoding: &Encoding) -> u64 {
    if let (Some(turntable), Encoding::Png(png)) = (&scene.turntable, encoding) {
        return turntable::estimated_peak_bytes(scene, turntable, png);
    }
    let pixels = u64::from(scene.width) * u64::from(scene.height);
    let adaptive = matches!(scene.samples, crate::scene::Samples::Auto { .. });
    let pass_one = if adaptive { ADAPTIVE_BYTES } else { 0 };
    match encoding {
        Encoding::Png(png) => {
            let samples = bytes_per_pixel(png) as u64;
            pixels * 2 * samples + png_render_bytes(scene)
        }
        Encoding::Exr(exr) => {
            let ExrPixel { file, film } = ExrPixel::of(exr);
            let (band, films) = banded(scene, band_rows(scene.width, exr));
            pixels * file + band * (films * film + file + pass_one)
        }
    }
}

/// What rendering a PNG holds beside its samples: nothing at fixed
/// sampling (a few rows), and with `samples: "auto"` two bands' films and
/// pass 1's state (see [`estimated_peak_bytes`]).
pub(crate) fn png_render_bytes(scene: &Scene) -> u64 {
    if !matches!(scene.samples, crate::scene::Samples::Auto { .. }) {
        return 0;
    }
    let (band, films) = banded(scene, crate::render::band_rows(scene.width));
    band * (films * FILM_BYTES + ADAPTIVE_BYTES)
}

/// The pixels of one band of `rows` rows of `scene` (the whole image when
/// it is shorter), and how many band films a banded render holds at once:
/// the band being consumed and the next one rendering beside it
/// ([`crate::render::render_bands`]), or the one band of a short image.
pub(crate) fn banded(scene: &Scene, rows: usize) -> (u64, u64) {
    let pixels = u64::from(scene.width) * u64::from(scene.height);
    let band = pixels.min(u64::from(scene.width) * rows as u64);
    let films = if scene.height as usize > rows { 2 } else { 1 };
    (band, films)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encode::encode;
    use crate::render::render_with;

    #[test]
    fn a_streamed_png_has_the_bytes_of_the_encoded_film() {
        for body in [
            &br#"{"width":37,"height":21,"samples":3,"floor":true,"background":[0.1,0.2,0.3,0.4]}"#
                [..],
            br#"{"width":20,"height":9,"output":{"bits":16,"exposure":1.5}}"#,
            br#"{"geometry":"torus","width":24,"height":17,"samples":"auto"}"#,
            // Two bands of 128 and 12 rows.
            br#"{"geometry":"cube","width":2048,"height":140,"samples":"auto","floor":true}"#,
            // Tiny: stored blocks (the rows rendered again), fixed and adaptive.
            br#"{"width":1,"height":1}"#,
            br#"{"width":2,"height":3,"samples":"auto","floor":true}"#,
        ] {
            let scene = crate::scene::parse(body).expect("valid");
            let encoding = scene
                .output
                .encoding(crate::encode::Format::Png)
                .expect("srgb");
            let streamed = run(&scene, &encoding, &Options::default()).expect("renders");
            let options = RenderOptions {
                display_exposure: encoding.display_exposure(),
                ..RenderOptions::default()
            };
            let film = render_with(&scene, &options).expect("renders");
            let whole = encode(&film, &encoding).expect("encodes");
            assert_eq!(streamed.bytes, whole);
            // The first deflate block's type (zlib's two header bytes, then
            // BFINAL and BTYPE in the low bits): 0, stored, for the tiny ones.
            let idat = whole.windows(4).position(|w| w == b"IDAT").expect("IDAT") + 4;
            let stored = (whole[idat + 2] >> 1) & 3 == 0;
            assert_eq!(
                stored,
                scene.width <= 2,
                "{}",
                String::from_utf8_lossy(body)
            );
        }
    }

    #[test]
    fn a_job_or_sheet_into_a_file_writes_the_bytes_of_its_answer() {
        // EXRs stream into the file (raw blocks, ZIP, PIZ, half, layers, a
        // space, "auto", a short last band); a PNG is written whole.
        let dir = std::env::temp_dir().join(format!("swatch-job-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let cases = [
            (r#"{"width":300,"height":71,"floor":true}"#, Format::Exr),
            (
                r#"{"width":300,"height":71,"floor":true,"output":{"compression":"zip","precision":"half"}}"#,
                Format::Exr,
            ),
            (
                r#"{"width":64,"height":40,"geometry":"torus","output":{"compression":"piz"}}"#,
                Format::Exr,
            ),
            (
                r#"{"width":96,"height":33,"samples":"auto","output":{"layers":["normal","depth","specular"],"space":"acescg"}}"#,
                Format::Exr,
            ),
            (
                r#"{"width":90,"height":30,"floor":true,"shadows":true}"#,
                Format::Png,
            ),
        ];
        for (k, (body, format)) in cases.into_iter().enumerate() {
            let scene = crate::scene::parse(body.as_bytes()).expect("valid");
            let encoding = scene.output.encoding(format).expect("has the format");
            let answer = run(&scene, &encoding, &Options::default()).expect("renders");
            let path = dir.join(format!("{k}.{}", format.name()));
            let mut file = std::fs::File::create(&path).expect("create");
            run_into_file(&scene, &encoding, &Options::default(), &mut file).expect("renders");
            drop(file);
            let written = std::fs::read(&path).expect("read");
            assert!(
                written == answer.bytes,
                "{body}: {} bytes against {}",
                written.len(),
                answer.bytes.len()
            );
        }
        // Sheets: an EXR (ZIP, layers, a gap, rows of cells in bands) streams
        // in; a PNG is written whole.
        for (k, (body, format)) in [
            (r#"{"base":{"width":40,"height":30,"floor":true,"output":{"compression":"zip","layers":["depth","diffuse"]}},"sweep":{"field":"material.ns","values":[1,8,64]},"gap":3}"#, Format::Exr),
            (r#"{"base":{"width":40,"height":30},"sweep":{"field":"material.ns","values":[1,8,64]}}"#, Format::Png),
        ]
        .into_iter()
        .enumerate()
        {
            let sheet = crate::scene::parse_sheet(body.as_bytes(), &crate::scene::Limits::default())
                .expect("valid");
            let encoding = sheet.first().output.encoding(format).expect("has the format");
            let answer = run_sheet(&sheet, &encoding, &Options::default()).expect("renders");
            let path = dir.join(format!("sheet{k}.{}", format.name()));
            let mut file = std::fs::File::create(&path).expect("create");
            run_sheet_into_file(&sheet, &encoding, &Options::default(), &mut file).expect("renders");
            drop(file);
            let written = std::fs::read(&path).expect("read");
            assert!(written == answer.bytes, "{body}: {} bytes against {}", written.len(), answer.bytes.len());
        }
        // A turntable has no EXR encoding, so no job can be asked for one.
        let scene = crate::scene::parse(br#"{"width":16,"height":16,"output":{"frames":4}}"#)
            .expect("valid");
        assert_eq!(
            scene.output.encoding(Format::Exr),
            Err(crate::scene::NoAnswer::Animated)
        );
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn a_banded_exr_has_the_bytes_of_the_encoded_film() {
        // 2048 x 140: bands of 32 rows (16-line ZIP blocks) and of 12; the
        // adaptive one's second band reads its first pass one row back.
        for body in [
            &br#"{"width":2048,"height":140,"floor":true,"output":{"compression":"zip"}}"#[..],
            br#"{"width":2048,"height":140,"samples":"auto","geometry":"torus","output":{"layers":["diffuse","depth"],"space":"rec2020"}}"#,
        ] {
            let scene = crate::scene::parse(body).expect("valid");
            let encoding = scene
                .output
                .encoding(crate::encode::Format::Exr)
                .expect("exr");
            let Encoding::Exr(exr) = encoding else {
                unreachable!("asked for an EXR")
            };
            assert_eq!(band_rows(scene.width, &exr), 32);
            let banded = run(&scene, &encoding, &Options::default()).expect("renders");
            let options = RenderOptions::default();
            let whole = if exr.layers.any() {
                let (film, layers) =
                    crate::render::render_with_layers(&scene, &options).expect("renders");
                crate::encode::encode_exr_layers(&film, Some(&layers), &exr)
            } else {
                encode(&render_with(&scene, &options).expect("renders"), &encoding)
            }
            .expect("encodes");
            assert!(banded.bytes == whole, "{}", String::from_utf8_lossy(body));
        }
    }
}
