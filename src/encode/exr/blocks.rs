//! The block writer: a band of pixels to the file's blocks, converted to the
//! space once, sampled channel by channel, raw or ZIP-compressed here (the
//! other methods by the exr crate's codecs).

use std::borrow::Cow;

use exr::prelude::*;
use half::slice::HalfFloatSliceExt;

use super::header::Source;
use super::{Compression as Method, ExrOptions, Precision};
use crate::colour::spaces::{self, Matrix3};
use crate::encode::EncodeError;
use crate::film::{Film, LayerPixel};

/// The samples of a block of pixels: the beauty converted once, the layers
/// converted as they are read.
pub(super) struct Samples<'a> {
    pub(super) beauty: Cow<'a, [[f64; 4]]>,
    /// The layers, their colours already in the file's space.
    pub(super) layers: Cow<'a, [LayerPixel]>,
    /// What a pixel that no sample hit has as its depth: the largest finite
    /// value of the channel's type (f32::MAX, or 65504 in half).
    pub(super) no_depth: f32,
}

impl<'a> Samples<'a> {
    pub(super) fn new(
        beauty: &'a [[f64; 4]],
        layers: &'a [LayerPixel],
        matrix: Option<&Matrix3>,
        no_depth: f32,
    ) -> Samples<'a> {
        let layers = match matrix {
            Some(m) if !layers.is_empty() => {
                let limit = f64::from(f32::MAX);
                let convert = |rgb: [f64; 3]| spaces::apply(m, rgb).map(|v| v.clamp(-limit, limit));
                Cow::Owned(
                    layers
                        .iter()
                        .map(|l| LayerPixel {
                            ambient: convert(l.ambient),
                            diffuse: convert(l.diffuse),
                            specular: convert(l.specular),
                            ..*l
                        })
                        .collect(),
                )
            }
            _ => Cow::Borrowed(layers),
        };
        Samples {
            beauty: in_space(beauty, matrix),
            layers,
            no_depth,
        }
    }

    /// Channel `source` of pixels `first..first + out.len()`, as f32.
    pub(super) fn fill(&self, source: Source, first: usize, out: &mut [f32]) {
        let range = first..first + out.len();
        // The film and the layers are within f32's range by construction (the
        // depth aside): the casts only round.
        let layers = || self.layers.get(range.clone()).unwrap_or_default().iter();
        let each = |out: &mut [f32], f: &dyn Fn(&LayerPixel) -> f32| {
            out.iter_mut().zip(layers()).for_each(|(o, l)| *o = f(l));
        };
        match source {
            Source::Beauty(c) => {
                for (o, p) in out.iter_mut().zip(&self.beauty[range.clone()]) {
                    *o = p[c] as f32;
                }
            }
            Source::Ambient(c) => each(out, &|l| l.ambient[c] as f32),
            Source::Diffuse(c) => each(out, &|l| l.diffuse[c] as f32),
            Source::Specular(c) => each(out, &|l| l.specular[c] as f32),
            Source::Normal(c) => each(out, &|l| l.normal[c] as f32),
            Source::Depth => each(out, &|l| {
                if l.depth.is_finite() {
                    (l.depth as f32).clamp(-self.no_depth, self.no_depth)
                } else {
                    self.no_depth
                }
            }),
        }
    }
}

/// Premultiplied pixels converted into the answer's space by `matrix` (alpha
/// untouched: coverage is not a colour), kept within f32's range so that the
/// f32 cast never makes an infinity (a space's rows sum to about 1, so values
/// near f32::MAX could round past it).
pub(super) fn in_space<'a>(
    pixels: &'a [[f64; 4]],
    matrix: Option<&Matrix3>,
) -> Cow<'a, [[f64; 4]]> {
    let Some(m) = matrix else {
        return Cow::Borrowed(pixels);
    };
    let limit = f64::from(f32::MAX);
    Cow::Owned(
        pixels
            .iter()
            .map(|&[r, g, b, a]| {
                let [r, g, b] = spaces::apply(m, [r, g, b]).map(|v| v.clamp(-limit, limit));
                [r, g, b, a]
            })
            .collect(),
    )
}

/// The largest finite half, 65504.
pub(super) const HALF_MAX: f32 = 65504.0;

/// The open file of [`write_exr`]: takes the image's rows in order.
///
/// `W` is where the file goes ([`super::write_exr`]: memory,
/// [`super::write_exr_into`]: any seekable writer).
pub struct ExrRows<'a, W> {
    pub(super) writer: &'a mut exr::block::writer::ChunkWriter<W>,
    pub(super) headers: &'a [exr::meta::header::Header],
    pub(super) list: &'a [(&'static str, Source)],
    pub(super) options: &'a ExrOptions,
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) lines: usize,
    /// The first row not yet written.
    pub(super) next_row: usize,
}

impl<W: std::io::Write + std::io::Seek> ExrRows<'_, W> {
    /// Encodes the next `film.height` rows of the image and appends their
    /// blocks to the file, with the same rows of the layers when the file
    /// has layer channels (`layers` is then `film.pixels.len()` long).
    ///
    /// A band must be the image's width and a whole number of blocks
    /// ([`lines_per_block`]) unless it ends the image. Its blocks are made in
    /// parallel on the rayon pool, then appended in order.
    pub fn write_band(
        &mut self,
        film: &Film,
        layers: Option<&[LayerPixel]>,
    ) -> std::result::Result<(), EncodeError> {
        use exr::block::chunk::{Chunk, CompressedBlock, CompressedScanLineBlock};
        use exr::block::writer::ChunksWriter;
        use rayon::prelude::*;

        let invalid = EncodeError::Rows;
        let rows = film.height as usize;
        let end = self.next_row + rows;
        if film.width as usize != self.width || film.pixels.len() != self.width * rows {
            return Err(invalid("a band of another width"));
        }
        if end > self.height || (end < self.height && !rows.is_multiple_of(self.lines)) {
            return Err(invalid("a band that is not a whole number of blocks"));
        }
        let layers = match layers {
            Some(l) if l.len() == film.pixels.len() => l,
            None if !self.options.layers.any() => &[][..],
            _ => return Err(invalid("layer channels without the band's layers")),
        };
        let (width, lines, first_row) = (self.width, self.lines, self.next_row);
        let precision = self.options.precision;
        let matrix = self.options.space.matrix();
        let (list, headers, method) = (self.list, self.headers, self.options.compression);
        let blocks: Vec<std::result::Result<Vec<u8>, EncodeError>> = film
            .pixels
            .par_chunks((width * lines).max(1))
            .enumerate()
            .map(|(block, pixels)| {
                let first = block * width * lines;
                let block_layers = layers.get(first..first + pixels.len()).unwrap_or_default();
                let samples =
                    Samples::new(pixels, block_layers, matrix.as_ref(), no_depth(precision));
                let raw = raw_block(&samples, pixels.len(), width, precision, list);
                match method {
                    Method::None => Ok(raw),
                    Method::Zips | Method::Zip => Ok(zip_block(raw)),
                    // The exr crate's own codecs, given the block as it lays
                    // out an uncompressed one (little-endian on every target
                    // this builds for).
                    Method::Rle | Method::Piz | Method::Pxr24 => {
                        let block = exr::block::UncompressedBlock {
                            index: exr::block::BlockIndex {
                                layer: 0,
                                pixel_position: Vec2(0, first_row + block * lines),
                                pixel_size: Vec2(width, pixels.len() / width.max(1)),
                                level: Vec2(0, 0),
                            },
                            data: raw,
                        };
                        match block.compress_to_chunk(headers)?.compressed_block {
                            CompressedBlock::ScanLine(b) => Ok(b.compressed_pixels_le),
                            _ => Err(invalid("a scan-line image made another block")),
                        }
                    }
                }
            })
            .collect();
        for (block, pixels) in blocks.into_iter().enumerate() {
            let y = first_row + block * lines;
            let chunk = Chunk {
                layer_index: 0,
                compressed_block: CompressedBlock::ScanLine(CompressedScanLineBlock {
                    y_coordinate: y as i32,
                    compressed_pixels_le: pixels?,
                }),
            };
            self.writer.write_chunk(y / lines, chunk)?;
        }
        self.next_row = end;
        Ok(())
    }
}

/// The depth of a pixel no sample hit: the largest finite value of the type.
pub(super) fn no_depth(precision: Precision) -> f32 {
    match precision {
        Precision::Float => f32::MAX,
        Precision::Half => HALF_MAX,
    }
}

/// Deflate level of the ZIP blocks. OpenEXR's own default is zlib level 4, as
/// is the exr crate's fixed level. Measured on the 512² half-float glossy scene
/// (two cores, blocks in parallel; two runs of this noisy VM): level 1 3.3-4.3
/// ms / 258 KB, 2 5.6-7.5 ms / 193 KB, 3 7.1-10.8 ms / 170 KB, 4 9.1-11.8 ms /
/// 171 KB, 6 19 ms / 155 KB (for scale: `rle` 572 KB, `piz` 410 KB, `none`
/// 2.1 MB). Level 2 keeps a 512² preview under 10 ms on a slow run for 13 %
/// more bytes than level 4, and is still the smallest method offered. Readers
/// accept any zlib stream.
pub(super) const ZIP_LEVEL: u8 = 2;

/// The little-endian samples of `count` pixels of whole lines, channels in
/// name order (`list`).
pub(super) fn raw_block(
    samples: &Samples,
    count: usize,
    width: usize,
    precision: Precision,
    list: &[(&'static str, Source)],
) -> Vec<u8> {
    let mut raw = Vec::with_capacity(count * list.len() * precision.bytes_per_sample());
    let mut line = vec![0.0f32; width];
    let mut half = vec![f16::ZERO; width];
    for row in (0..count).step_by(width.max(1)) {
        for &(_, source) in list {
            samples.fill(source, row, &mut line);
            match precision {
                Precision::Float => append_le(&mut raw, &line, |v| v.to_le_bytes()),
                Precision::Half => {
                    for v in line.iter_mut() {
                        *v = v.clamp(-HALF_MAX, HALF_MAX);
                    }
                    // The slice conversion uses the CPU's F16C instructions
                    // where it has them (found at run time), 8 values per
                    // instruction; it rounds to nearest even, as
                    // `f16::from_f32` does, so the bits are the same.
                    half.convert_from_f32_slice(&line);
                    append_le(&mut raw, &half, |v| v.to_le_bytes());
                }
            }
        }
    }
    raw
}

/// Appends each value's `N` little-endian bytes to `raw`. The bytes go into
/// a slice sized once, `N` at a time, which the compiler turns into plain
/// stores; `extend` over a `flat_map` pushed them one byte at a time, with a
/// capacity check per byte (the block writer was 5 % of a 1024² f32 EXR
/// render's CPU samples then).
fn append_le<T: Copy, const N: usize>(
    raw: &mut Vec<u8>,
    values: &[T],
    bytes: impl Fn(T) -> [u8; N],
) {
    let start = raw.len();
    raw.resize(start + N * values.len(), 0);
    for (out, &v) in raw[start..].chunks_exact_mut(N).zip(values) {
        out.copy_from_slice(&bytes(v));
    }
}

/// One ZIP block from its raw samples ([`raw_block`]): the bytes split into
/// even and odd halves, each byte replaced by its difference from the
/// previous one plus 128, deflated (zlib), as OpenEXR's ZIP codec
/// prescribes; a block that does not shrink is stored raw, as the format
/// allows. Written here rather than by the exr crate, whose deflate level is
/// fixed (see [`ZIP_LEVEL`]).
pub(super) fn zip_block(raw: Vec<u8>) -> Vec<u8> {
    // Even-indexed bytes, then odd-indexed ones.
    let mut split = Vec::with_capacity(raw.len());
    split.extend(raw.iter().step_by(2));
    split.extend(raw.iter().skip(1).step_by(2));
    // Each byte becomes its difference from the previous one, plus 128 (mod 256).
    let mut previous = split.first().copied().unwrap_or(0);
    for byte in split.iter_mut().skip(1) {
        let current = *byte;
        *byte = current.wrapping_sub(previous).wrapping_add(128);
        previous = current;
    }
    let compressed = miniz_oxide::deflate::compress_to_vec_zlib(&split, ZIP_LEVEL);
    if compressed.len() < raw.len() {
        compressed
    } else {
        raw
    }
}
