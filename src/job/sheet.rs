//! A contact sheet (contract 7.3): one image of cells laid out row by row,
//! `gap` pixels of background between them. Each cell is rendered exactly
//! as its own request would be (the same renderer call and, for a PNG, the
//! same quantiser), so its pixels in the sheet are that render's codes or
//! floats; only the cells of one row of the sheet are held at a time.

use std::io::{Seek, Write};
use std::time::Instant;

use super::{
    band_rows, banded, content_hash, exr_into_file, png_render_bytes, render_options,
    stream_png_rows, streamed_png, ExrPixel, JobError, Options, Rendered, ADAPTIVE_BYTES,
};
use crate::encode::exr::{lines_per_block, write_exr, ExrOptions, ExrRows};
use crate::encode::png::{bytes_per_pixel, quantise_rows};
use crate::encode::{EncodeError, Encoding, Format, PngOptions};
use crate::film::{Film, LayerPixel};
use crate::render::{render_with, render_with_layers, RenderOptions};
use crate::scene::{Scene, Sheet};

/// Renders `sheet` and encodes it as `encoding` says (the first cell's
/// output, which every cell shares).
pub fn run_sheet(
    sheet: &Sheet,
    encoding: &Encoding,
    options: &Options,
) -> Result<Rendered, JobError> {
    let options = &render_options(encoding, options);
    match encoding {
        Encoding::Png(png) => run_png(sheet, png, options),
        Encoding::Exr(exr) => run_exr(sheet, exr, options),
    }
}

/// [`run_sheet`] into `file` (empty, at its start), with the same bytes: an
/// EXR sheet's blocks go to the file as each band is laid out, as
/// [`super::run_into_file`] writes a still's.
pub fn run_sheet_into_file(
    sheet: &Sheet,
    encoding: &Encoding,
    options: &Options,
    file: &mut std::fs::File,
) -> Result<(), JobError> {
    match encoding {
        Encoding::Exr(exr) => {
            let options = &render_options(encoding, options);
            let layout = Layout::of(sheet);
            let mut last_write = Instant::now();
            exr_into_file(
                file,
                layout.width as u32,
                layout.height as u32,
                exr,
                |rows| sheet_bands(sheet, &layout, exr, options, rows, &mut last_write),
            )
        }
        Encoding::Png(_) => {
            let rendered = run_sheet(sheet, encoding, options)?;
            file.write_all(&rendered.bytes)?;
            Ok(())
        }
    }
}

/// The sheet's content hash (its ETag): as [`super::request_hash`], over the
/// canonical sheet ([`crate::scene::canonical_sheet_json`]).
pub fn sheet_hash(sheet: &Sheet, encoding: &Encoding) -> String {
    content_hash(&crate::scene::canonical_sheet_json(sheet, encoding))
}

/// The sheet's size and its cells', in pixels.
#[derive(Clone, Copy)]
struct Layout {
    columns: usize,
    rows: usize,
    cell_width: usize,
    cell_height: usize,
    gap: usize,
    width: usize,
    height: usize,
}

impl Layout {
    fn of(sheet: &Sheet) -> Layout {
        let first = sheet.first();
        Layout {
            columns: sheet.columns as usize,
            rows: sheet.rows() as usize,
            cell_width: first.width as usize,
            cell_height: first.height as usize,
            gap: sheet.gap as usize,
            // Within the dimension limit (the parser checked), so a u32.
            width: sheet.width() as usize,
            height: sheet.height() as usize,
        }
    }

    /// Sheet rows one row of cells spans: the cells' rows, then (below
    /// every row of cells but the last) `gap` rows of background.
    fn rows_below(&self, last: bool) -> usize {
        self.cell_height + if last { 0 } else { self.gap }
    }

    /// Writes row `y` (`< rows_below`) of one row of cells into `line`: that
    /// row of each cell (`None` past the last cell: background) with `gap`
    /// background pixels between cells, or a whole row of background in a
    /// gap. A pixel is `background.len()` elements (a PNG's 4 or 8 sample
    /// bytes, a film's one pixel).
    fn fill_row<P: Copy>(
        &self,
        cells: &[Option<&[P]>],
        background: &[P],
        y: usize,
        line: &mut Vec<P>,
    ) {
        let fill = |line: &mut Vec<P>, pixels: usize| {
            for _ in 0..pixels {
                line.extend_from_slice(background);
            }
        };
        line.clear();
        if y >= self.cell_height {
            fill(line, self.width);
            return;
        }
        let w = self.cell_width * background.len();
        for (c, cell) in cells.iter().enumerate() {
            if c > 0 {
                fill(line, self.gap);
            }
            match cell {
                Some(pixels) => line.extend_from_slice(&pixels[y * w..(y + 1) * w]),
                None => fill(line, self.cell_width),
            }
        }
    }
}

/// The background's film pixel: premultiplied, as a ray that misses gets it.
fn premultiplied([r, g, b, a]: [f64; 4]) -> [f64; 4] {
    [r * a, g * a, b * a, a]
}

/// A PNG sheet: each row of cells rendered (one cell after another, each
/// cell's rows in parallel on the pool) into its samples while the row
/// above is laid out and deflated beside it, streamed as a still's rows
/// are ([`streamed_png`], with its fallback to stored blocks).
fn run_png(sheet: &Sheet, png: &PngOptions, options: &RenderOptions) -> Result<Rendered, JobError> {
    let layout = Layout::of(sheet);
    let (width, height) = (layout.width as u32, layout.height as u32);
    streamed_png(width, height, png, |write| {
        stream_sheet_rows(sheet, &layout, png, options, write)
    })
}

/// Renders the sheet's PNG sample rows, top to bottom, into `write`; its
/// first error ends the writing (the render runs on, as a still's does).
fn stream_sheet_rows(
    sheet: &Sheet,
    layout: &Layout,
    png: &PngOptions,
    options: &RenderOptions,
    mut write: impl FnMut(&[u8]) -> Result<(), EncodeError> + Send,
) -> Result<(), JobError> {
    let bpp = bytes_per_pixel(png);
    let mut background = vec![0u8; bpp];
    quantise_rows(&[premultiplied(sheet.background)], png, &mut background);
    let render_row = |r: usize| -> Result<Vec<Option<Vec<u8>>>, JobError> {
        (0..layout.columns)
            .map(|c| {
                sheet
                    .cells
                    .get(r * layout.columns + c)
                    .map(|cell| cell_samples(cell, png, options))
                    .transpose()
            })
            .collect()
    };
    let mut failed: Option<EncodeError> = None;
    let mut line = Vec::with_capacity(layout.width * bpp);
    let mut lay_out = |cells: &[Option<Vec<u8>>], last: bool| {
        let cells: Vec<Option<&[u8]>> = cells.iter().map(|c| c.as_deref()).collect();
        for y in 0..layout.rows_below(last) {
            if failed.is_some() {
                return;
            }
            layout.fill_row(&cells, &background, y, &mut line);
            failed = write(&line).err();
        }
    };
    let mut current = render_row(0)?;
    for r in 0..layout.rows {
        let last = r + 1 == layout.rows;
        let (next, ()) = rayon::join(
            || (!last).then(|| render_row(r + 1)).transpose(),
            || lay_out(&current, last),
        );
        if let Some(next) = next? {
            current = next;
        }
    }
    match failed {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}

/// A cell's PNG samples: the rows of the still PNG of its request.
fn cell_samples(
    cell: &Scene,
    png: &PngOptions,
    options: &RenderOptions,
) -> Result<Vec<u8>, JobError> {
    let mut samples =
        Vec::with_capacity(cell.width as usize * cell.height as usize * bytes_per_pixel(png));
    stream_png_rows(cell, png, options, |band| {
        samples.extend_from_slice(band);
        Ok(())
    })?;
    Ok(samples)
}

/// An EXR sheet: each row of cells rendered into films (the floats of each
/// cell's own EXR), laid out into sheet rows and written in bands of whole
/// blocks, so the job holds the file, one row of cells' films and a band.
fn run_exr(sheet: &Sheet, exr: &ExrOptions, options: &RenderOptions) -> Result<Rendered, JobError> {
    let start = Instant::now();
    let layout = Layout::of(sheet);
    let mut last_write = start;
    let bytes = write_exr(layout.width as u32, layout.height as u32, exr, |file| {
        sheet_bands(sheet, &layout, exr, options, file, &mut last_write)
    })?;
    Ok(Rendered::timed(bytes, Format::Exr, start, last_write))
}

/// The sheet's bands into its open EXR file, a row of cells at a time;
/// `last_write` is when the last band was handed over.
fn sheet_bands<W: Write + Seek>(
    sheet: &Sheet,
    layout: &Layout,
    exr: &ExrOptions,
    options: &RenderOptions,
    file: &mut ExrRows<'_, W>,
    last_write: &mut Instant,
) -> Result<(), JobError> {
    let with_layers = exr.layers.any();
    let lines = lines_per_block(exr.compression);
    // Flush in bands of about a still's band, whole blocks.
    let flush_rows = (band_rows(layout.width as u32, exr) / lines).max(1) * lines;
    let background = premultiplied(sheet.background);
    // A gap's layers are those of a pixel no ray hits.
    let no_hit = LayerPixel {
        depth: f64::INFINITY,
        ..LayerPixel::default()
    };
    let band_pixels = flush_rows * layout.width;
    let mut band = Film {
        width: layout.width as u32,
        height: 0,
        pixels: Vec::with_capacity(band_pixels),
    };
    let mut band_layers: Vec<LayerPixel> = Vec::new();
    let mut line = Vec::with_capacity(layout.width);
    let mut layer_line = Vec::with_capacity(layout.width);
    let mut write = |band: &mut Film, band_layers: &mut Vec<LayerPixel>| {
        file.write_band(band, with_layers.then_some(&band_layers[..]))?;
        band.pixels.clear();
        band.height = 0;
        band_layers.clear();
        *last_write = Instant::now();
        Ok::<_, JobError>(())
    };
    for r in 0..layout.rows {
        let last = r + 1 == layout.rows;
        let mut films = Vec::with_capacity(layout.columns);
        for c in 0..layout.columns {
            let Some(cell) = sheet.cells.get(r * layout.columns + c) else {
                films.push(None);
                continue;
            };
            films.push(Some(if with_layers {
                let (film, layers) = render_with_layers(cell, options)?;
                (film.pixels, layers.pixels)
            } else {
                (render_with(cell, options)?.pixels, Vec::new())
            }));
        }
        let pixels: Vec<Option<&[[f64; 4]]>> = films
            .iter()
            .map(|f| f.as_ref().map(|(p, _)| &p[..]))
            .collect();
        let layers: Vec<Option<&[LayerPixel]>> = films
            .iter()
            .map(|f| f.as_ref().map(|(_, l)| &l[..]))
            .collect();
        for y in 0..layout.rows_below(last) {
            layout.fill_row(&pixels, &[background], y, &mut line);
            band.pixels.extend_from_slice(&line);
            if with_layers {
                layout.fill_row(&layers, &[no_hit], y, &mut layer_line);
                band_layers.extend_from_slice(&layer_line);
            }
            band.height += 1;
            // A band of whole blocks, written as soon as it is full.
            if band.height as usize == flush_rows {
                write(&mut band, &mut band_layers)?;
            }
        }
    }
    if band.height > 0 {
        write(&mut band, &mut band_layers)?;
    }
    Ok(())
}

/// An honest upper estimate of a sheet job's peak memory, bytes, from the
/// request alone (reserved once against `--max-memory` for the whole sheet):
///
/// - PNG: the sheet's file as a still's (twice its samples, see
///   [`super::estimated_peak_bytes`]), two rows of cells' samples (the row
///   being laid out, the next one rendering), and what rendering one cell
///   holds.
/// - EXR: the file at its uncompressed size, one row of cells' films (and
///   layer films), the band being gathered (a still's band of rows, whole
///   blocks) and its encoded blocks, and one cell's render beside its film.
pub fn estimated_sheet_peak_bytes(sheet: &Sheet, encoding: &Encoding) -> u64 {
    let layout = Layout::of(sheet);
    let first = sheet.first();
    let sheet_pixels = layout.width as u64 * layout.height as u64;
    let cell_pixels = layout.cell_width as u64 * layout.cell_height as u64;
    let row_pixels = layout.columns as u64 * cell_pixels;
    match encoding {
        Encoding::Png(png) => {
            let samples = bytes_per_pixel(png) as u64;
            sheet_pixels * 2 * samples + 2 * row_pixels * samples + png_render_bytes(first)
        }
        Encoding::Exr(exr) => {
            let ExrPixel {
                file,
                film: per_pixel,
            } = ExrPixel::of(exr);
            let lines = lines_per_block(exr.compression);
            let flush = ((band_rows(layout.width as u32, exr) / lines).max(1) * lines) as u64;
            let band = flush * layout.width as u64;
            let (cell_band, films) = banded(first, crate::render::band_rows(first.width));
            let adaptive = if matches!(first.samples, crate::scene::Samples::Auto { .. }) {
                ADAPTIVE_BYTES
            } else {
                0
            };
            sheet_pixels * file
                + row_pixels * per_pixel
                + band * (per_pixel + file)
                + cell_band * (films * per_pixel + adaptive)
        }
    }
}
