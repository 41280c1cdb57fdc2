//! A turntable (contract 7.4): its frames rendered one after another, each
//! as the still of its orbiting camera ([`Scene::frame`]), into one APNG.

use std::time::Instant;

use super::{png_render_bytes, stream_png_rows, JobError, Rendered};
use crate::encode::png::{bytes_per_pixel, ApngWriter};
use crate::encode::{Format, PngOptions};
use crate::render::RenderOptions;
use crate::scene::{Scene, Turntable};

/// Renders every frame of `turntable` into an APNG. A frame's samples are
/// compressed into the file while the next frame renders beside them (a
/// join on the pool, as a still's rows are deflated while later rows
/// render), so the job holds the file and two frames' samples. The file's
/// bytes are reserved at their stored-deflate bound up front: growing it by
/// doubling would copy it and hold up to twice its size, while pages a
/// compressed file never reaches are never touched.
pub(super) fn run_apng(
    scene: &Scene,
    turntable: &Turntable,
    png: &PngOptions,
    options: &RenderOptions,
) -> Result<Rendered, JobError> {
    let start = Instant::now();
    let mut file = Vec::with_capacity(file_bound(scene, turntable, png) as usize);
    let fps = u16::try_from(turntable.fps).unwrap_or(u16::MAX);
    let mut writer = ApngWriter::new(
        &mut file,
        scene.width,
        scene.height,
        png,
        turntable.frames,
        fps,
    )?;
    let mut current = frame_samples(&scene.frame(0), png, options)?;
    for k in 1..turntable.frames {
        let (next, written) = rayon::join(
            || frame_samples(&scene.frame(k), png, options),
            || writer.write_frame(&current),
        );
        written?;
        current = next?;
    }
    let rendered = Instant::now();
    writer.write_frame(&current)?;
    writer.finish()?;
    Ok(Rendered::timed(file, Format::Png, start, rendered))
}

/// One frame's PNG samples, row-major, as the still's encoder sees them.
fn frame_samples(
    frame: &Scene,
    png: &PngOptions,
    options: &RenderOptions,
) -> Result<Vec<u8>, JobError> {
    let size = frame.width as usize * frame.height as usize * bytes_per_pixel(png);
    let mut samples = Vec::with_capacity(size);
    stream_png_rows(frame, png, options, |band| {
        samples.extend_from_slice(band);
        Ok(())
    })?;
    Ok(samples)
}

/// The largest the file can be, bytes: every frame in stored deflate blocks
/// (the png crate's fallback when compressing does not pay): its filtered
/// rows (a filter byte each), 5 bytes per 65,535-byte stored block, zlib's
/// 6; its fcTL (38) and fdAT framing (16); and the header chunks.
fn file_bound(scene: &Scene, turntable: &Turntable, png: &PngOptions) -> u64 {
    let row = u64::from(scene.width) * bytes_per_pixel(png) as u64 + 1;
    let data = row * u64::from(scene.height);
    let frame = data + 5 * data.div_ceil(65_535) + 6 + 38 + 16;
    u64::from(turntable.frames) * frame + 1024
}

/// An honest upper estimate of a turntable's peak memory, bytes: the file
/// at its bound ([`file_bound`]; a smooth render compresses several times,
/// and untouched pages are never resident), and beside it four frames'
/// samples: the frame being compressed, the next one rendering, the png
/// crate's compressed copy of a frame and its fdAT buffer (each at most
/// about the samples), plus what rendering one frame holds.
pub(super) fn estimated_peak_bytes(scene: &Scene, turntable: &Turntable, png: &PngOptions) -> u64 {
    let samples = u64::from(scene.width) * u64::from(scene.height) * bytes_per_pixel(png) as u64;
    file_bound(scene, turntable, png) + 4 * samples + png_render_bytes(scene)
}
