//! Scene-linear OpenEXR: R, G, B, A premultiplied, Rec.709 primaries, D65 white.
//! Values are written as the model computed them: no exposure, no clamp.

use std::borrow::Cow;
use std::io::Cursor;

use exr::meta::attribute::Chromaticities;
use exr::prelude::*;
use half::slice::HalfFloatSliceExt;

use super::EncodeError;
use crate::colour::spaces::{self, Matrix3, Primaries};
use crate::film::{Film, LayerFilm, LayerPixel};

/// EXR sample type.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Precision {
    /// 32-bit float (the default).
    #[default]
    Float,
    /// 16-bit half float; values above 65504 are written as 65504.
    Half,
}

/// EXR compression method.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Compression {
    /// Uncompressed (the default: the fastest to write and to read).
    #[default]
    None,
    /// Run-length encoding, lossless.
    Rle,
    /// Zlib per scan line, lossless.
    Zips,
    /// Zlib per 16 scan lines, lossless.
    Zip,
    /// Wavelet, lossless.
    Piz,
    /// 24-bit float, lossy for f32 channels, lossless for half.
    Pxr24,
}

use self::Compression as Method;

/// The linear RGB space an EXR's samples are written in (contract 6.4); the
/// chromaticities attribute names it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ExrSpace {
    /// Linear Rec.709 / sRGB primaries, D65: the scene's own values (`srgb`).
    #[default]
    Rec709,
    /// Linear P3-D65 (`display-p3`).
    DisplayP3,
    /// Linear Rec.2020, D65 (`rec2020`).
    Rec2020,
    /// Linear ACES AP1, ACES white, adapted from D65 with Bradford (`acescg`).
    Acescg,
}

impl ExrSpace {
    /// The primaries and white of the space.
    pub fn primaries(self) -> Primaries {
        match self {
            ExrSpace::Rec709 => spaces::REC709,
            ExrSpace::DisplayP3 => spaces::DISPLAY_P3,
            ExrSpace::Rec2020 => spaces::REC2020,
            ExrSpace::Acescg => spaces::ACES_AP1,
        }
    }

    /// The matrix from the scene's linear Rec.709 to this space; `None` for
    /// Rec.709 itself, whose values are written untouched.
    pub fn matrix(self) -> Option<Matrix3> {
        (self != ExrSpace::Rec709).then(|| spaces::rgb_to_rgb(&spaces::REC709, &self.primaries()))
    }

    /// The chromaticities attribute of the space.
    pub fn chromaticities(self) -> Chromaticities {
        let p = self.primaries();
        let xy = |[x, y]: [f64; 2]| Vec2(x as f32, y as f32);
        Chromaticities {
            red: xy(p.red),
            green: xy(p.green),
            blue: xy(p.blue),
            white: xy(p.white),
        }
    }
}

/// The AOV layers an EXR carries beside R, G, B, A (contract 6.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Layers {
    /// `ambient.R/G/B`.
    pub ambient: bool,
    /// `diffuse.R/G/B`.
    pub diffuse: bool,
    /// `specular.R/G/B`.
    pub specular: bool,
    /// `N.X/Y/Z`.
    pub normal: bool,
    /// `Z`.
    pub depth: bool,
}

impl Layers {
    /// Whether any layer is asked for.
    pub fn any(self) -> bool {
        self.ambient || self.diffuse || self.specular || self.normal || self.depth
    }

    /// The file's channels with these layers: R, G, B, A and each layer's.
    pub fn channel_count(self) -> usize {
        let three = [self.ambient, self.diffuse, self.specular, self.normal];
        4 + 3 * three.iter().filter(|&&on| on).count() + usize::from(self.depth)
    }
}

/// Where a channel's samples come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Source {
    /// The beauty's channel `c` (R, G, B, A), in the file's space.
    Beauty(usize),
    /// A colour layer's channel `c`, in the file's space.
    Ambient(usize),
    Diffuse(usize),
    Specular(usize),
    /// The normal's component `c`.
    Normal(usize),
    /// The depth.
    Depth,
}

/// The file's channels in name order (as OpenEXR stores and sorts them:
/// byte order, so upper case before lower case).
fn channel_list(layers: Layers) -> Vec<(&'static str, Source)> {
    let beauty = [
        ("R", Source::Beauty(0)),
        ("G", Source::Beauty(1)),
        ("B", Source::Beauty(2)),
        ("A", Source::Beauty(3)),
    ];
    /// Whether a layer is wanted, its channel names in component order, its source.
    type Triple = (bool, [&'static str; 3], fn(usize) -> Source);
    let triples: [Triple; 4] = [
        (
            layers.ambient,
            ["ambient.R", "ambient.G", "ambient.B"],
            Source::Ambient,
        ),
        (
            layers.diffuse,
            ["diffuse.R", "diffuse.G", "diffuse.B"],
            Source::Diffuse,
        ),
        (
            layers.specular,
            ["specular.R", "specular.G", "specular.B"],
            Source::Specular,
        ),
        (layers.normal, ["N.X", "N.Y", "N.Z"], Source::Normal),
    ];
    let mut list = beauty.to_vec();
    for (wanted, names, source) in triples {
        if wanted {
            list.extend(names.into_iter().enumerate().map(|(c, n)| (n, source(c))));
        }
    }
    if layers.depth {
        list.push(("Z", Source::Depth));
    }
    list.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    list
}

/// The samples of a block of pixels: the beauty converted once, the layers
/// converted as they are read.
struct Samples<'a> {
    beauty: Cow<'a, [[f64; 4]]>,
    /// The layers, their colours already in the file's space.
    layers: Cow<'a, [LayerPixel]>,
    /// What a pixel that no sample hit has as its depth: the largest finite
    /// value of the channel's type (f32::MAX, or 65504 in half).
    no_depth: f32,
}

impl<'a> Samples<'a> {
    fn new(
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
    fn fill(&self, source: Source, first: usize, out: &mut [f32]) {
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

/// The EXR choices of an answer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct ExrOptions {
    /// f32 or f16 samples.
    pub precision: Precision,
    /// Block compression.
    pub compression: Method,
    /// The space of the samples.
    pub space: ExrSpace,
    /// The AOV layers beside the beauty.
    pub layers: Layers,
}

/// Premultiplied pixels converted into the answer's space by `matrix` (alpha
/// untouched: coverage is not a colour), kept within f32's range so that the
/// f32 cast never makes an infinity (a space's rows sum to about 1, so values
/// near f32::MAX could round past it).
fn in_space<'a>(pixels: &'a [[f64; 4]], matrix: Option<&Matrix3>) -> Cow<'a, [[f64; 4]]> {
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

/// Encodes `film` as an EXR file (one scan-line part, increasing y).
pub fn encode_exr(film: &Film, options: &ExrOptions) -> std::result::Result<Vec<u8>, EncodeError> {
    encode_exr_layers(film, None, options)
}

/// Encodes `film` and, where `options.layers` asks for them, its AOV layers
/// (`layers` must then be the film's), all channels in one part. Without
/// `layers` the file has the beauty's channels only.
pub fn encode_exr_layers(
    film: &Film,
    layers: Option<&LayerFilm>,
    options: &ExrOptions,
) -> std::result::Result<Vec<u8>, EncodeError> {
    let options = ExrOptions {
        layers: if layers.is_some() {
            options.layers
        } else {
            Layers::default()
        },
        ..*options
    };
    write_exr(film.width, film.height, &options, |rows| {
        rows.write_band(film, layers.map(|l| l.pixels.as_slice()))
    })
}

/// Scan lines per block of `compression`, as OpenEXR fixes them (1 for none,
/// RLE and ZIPS, 16 for ZIP and PXR24, 32 for PIZ): a band handed to
/// [`ExrRows::write_band`] is a whole number of blocks.
pub fn lines_per_block(compression: Method) -> usize {
    self::compression(compression).scan_lines_per_block()
}

/// Writes an EXR file whose rows `produce` hands over in order, a band at a
/// time through [`ExrRows::write_band`], so that the caller never holds more
/// than a band of pixels: the file grows block by block (compressed blocks
/// are kept compressed) and nothing else of the image is kept.
///
/// The file is the same, byte for byte, however the rows are banded. An
/// error of `produce` abandons the file and is returned as it is.
pub fn write_exr<E: From<EncodeError>>(
    width: u32,
    height: u32,
    options: &ExrOptions,
    produce: impl FnOnce(&mut ExrRows<'_, '_>) -> std::result::Result<(), E>,
) -> std::result::Result<Vec<u8>, E> {
    let (w, h) = (width as usize, height as usize);
    let list = channel_list(options.layers);
    let headers = headers(w, h, &list, options);
    let lines = lines_per_block(options.compression);
    let blocks = h.div_ceil(lines);
    let sample = match options.precision {
        Precision::Float => 4,
        Precision::Half => 2,
    };
    // The file is the blocks, 16 bytes of offset and block header per block,
    // and a header of a few hundred bytes. Reserved once at its uncompressed
    // size (an upper bound: a block that does not shrink is stored raw)
    // instead of grown by doubling, which would copy it and hold up to twice
    // its size; pages a compressed file never reaches are never touched.
    let capacity = w * h * list.len() * sample + 16 * blocks + 4096;
    let mut out = Cursor::new(Vec::with_capacity(capacity));
    let mut failure = None;
    exr::block::write(&mut out, headers, true, |meta, writer| {
        let mut rows = ExrRows {
            writer,
            headers: &meta.headers,
            list: &list,
            options,
            width: w,
            height: h,
            lines,
            next_row: 0,
        };
        match produce(&mut rows) {
            Ok(()) if rows.next_row == h => Ok(()),
            Ok(()) => {
                failure = Some(E::from(EncodeError::Rows("rows missing from the image")));
                Err(exr::error::Error::Aborted)
            }
            Err(error) => {
                failure = Some(error);
                Err(exr::error::Error::Aborted)
            }
        }
    })
    .map_err(|error| match failure.take() {
        Some(failure) => failure,
        None => E::from(EncodeError::from(error)),
    })?;
    let mut bytes = out.into_inner();
    bytes.shrink_to_fit();
    Ok(bytes)
}

/// The one part's header: the channels in name order, scan-line blocks of
/// the method's height, increasing y, the space's chromaticities.
fn headers(
    width: usize,
    height: usize,
    list: &[(&'static str, Source)],
    options: &ExrOptions,
) -> exr::meta::Headers {
    use exr::image::write::layers::WritableLayers;
    // Sample-free channels: the header needs only their names and types.
    let empty = |name: &str| {
        let samples = match options.precision {
            Precision::Float => FlatSamples::F32(Vec::new()),
            Precision::Half => FlatSamples::F16(Vec::new()),
        };
        AnyChannel::new(name, samples)
    };
    let encoding = Encoding {
        compression: compression(options.compression),
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let channels: SmallVec<[AnyChannel<FlatSamples>; 4]> =
        list.iter().map(|&(name, _)| empty(name)).collect();
    let layer = Layer::new(
        (width, height),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(channels),
    );
    let mut attributes = ImageAttributes::new(IntegerBounds::from_dimensions((width, height)));
    attributes.chromaticities = Some(options.space.chromaticities());
    layer.infer_headers(&attributes)
}

/// The open file of [`write_exr`]: takes the image's rows in order.
pub struct ExrRows<'a, 'w> {
    writer: &'a mut exr::block::writer::ChunkWriter<&'w mut Cursor<Vec<u8>>>,
    headers: &'a [exr::meta::header::Header],
    list: &'a [(&'static str, Source)],
    options: &'a ExrOptions,
    width: usize,
    height: usize,
    lines: usize,
    /// The first row not yet written.
    next_row: usize,
}

impl ExrRows<'_, '_> {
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
fn no_depth(precision: Precision) -> f32 {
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
const ZIP_LEVEL: u8 = 2;

/// The little-endian samples of `count` pixels of whole lines, channels in
/// name order (`list`).
fn raw_block(
    samples: &Samples,
    count: usize,
    width: usize,
    precision: Precision,
    list: &[(&'static str, Source)],
) -> Vec<u8> {
    let bytes_per_sample = match precision {
        Precision::Float => 4,
        Precision::Half => 2,
    };
    let mut raw = Vec::with_capacity(count * list.len() * bytes_per_sample);
    let mut line = vec![0.0f32; width];
    let mut half = vec![f16::ZERO; width];
    for row in (0..count).step_by(width.max(1)) {
        for &(_, source) in list {
            samples.fill(source, row, &mut line);
            match precision {
                Precision::Float => raw.extend(line.iter().flat_map(|v| v.to_le_bytes())),
                Precision::Half => {
                    for v in line.iter_mut() {
                        *v = v.clamp(-HALF_MAX, HALF_MAX);
                    }
                    // The slice conversion uses the CPU's F16C instructions
                    // where it has them (found at run time), 8 values per
                    // instruction; it rounds to nearest even, as
                    // `f16::from_f32` does, so the bits are the same.
                    half.convert_from_f32_slice(&line);
                    raw.extend(half.iter().flat_map(|v| v.to_le_bytes()));
                }
            }
        }
    }
    raw
}

/// One ZIP block from its raw samples ([`raw_block`]): the bytes split into
/// even and odd halves, each byte replaced by its difference from the
/// previous one plus 128, deflated (zlib), as OpenEXR's ZIP codec
/// prescribes; a block that does not shrink is stored raw, as the format
/// allows. Written here rather than by the exr crate, whose deflate level is
/// fixed (see [`ZIP_LEVEL`]).
fn zip_block(raw: Vec<u8>) -> Vec<u8> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every channel's samples as f32, in the file's (name) order.
    fn decode(bytes: Vec<u8>) -> Vec<Vec<f32>> {
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
            .expect("readable");
        // Rec.709 primaries and D65, as the contract names them (f32 in the file).
        let rec709 = Chromaticities {
            red: Vec2(0.64, 0.33),
            green: Vec2(0.30, 0.60),
            blue: Vec2(0.15, 0.06),
            white: Vec2(0.3127, 0.3290),
        };
        assert_eq!(image.attributes.chromaticities, Some(rec709));
        image
            .layer_data
            .channel_data
            .list
            .iter()
            .map(|c| c.sample_data.values_as_f32().collect())
            .collect()
    }

    #[test]
    fn our_blocks_decode_to_the_samples_the_exr_crate_writes() {
        // Smooth rows compress; the noisy last rows do not and are stored raw.
        // 37 rows: two full 16-line blocks and a partial one.
        let (width, height) = (29u32, 37u32);
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut random = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            // Random bits of a finite f32 in [0, 2): incompressible.
            f64::from(f32::from_bits((state >> 32) as u32 & 0x3FFF_FFFF))
        };
        let pixels = (0..width * height)
            .map(|i| {
                let smooth = f64::from(i % width) / f64::from(width);
                if i / width >= 32 {
                    [random(), random(), random(), random()]
                } else {
                    [smooth, 0.5 * smooth, 0.25, 1.0 - 0.5 * smooth]
                }
            })
            .collect();
        let film = Film {
            width,
            height,
            pixels,
        };
        // The noisy rows do not shrink, so that block is stored raw.
        let noisy = &film.pixels[32 * width as usize..];
        assert_eq!(
            zip_block(raw_block(
                &Samples::new(noisy, &[], None, f32::MAX),
                noisy.len(),
                width as usize,
                Precision::Float,
                &channel_list(Layers::default()),
            ))
            .len(),
            noisy.len() * 4 * 4
        );
        for precision in [Precision::Half, Precision::Float] {
            // RLE is lossless and compressed by the exr crate's own codec.
            let plain = decode(
                encode_exr(
                    &film,
                    &ExrOptions {
                        precision,
                        compression: Method::Rle,
                        space: ExrSpace::Rec709,
                        layers: Layers::default(),
                    },
                )
                .expect("encodes"),
            );
            for compression in [Method::None, Method::Zip, Method::Zips] {
                let options = ExrOptions {
                    precision,
                    compression,
                    space: ExrSpace::Rec709,
                    layers: Layers::default(),
                };
                let zipped = decode(encode_exr(&film, &options).expect("encodes"));
                assert_eq!(zipped, plain, "{options:?}");
            }
        }
    }

    #[test]
    fn banded_files_have_the_bytes_of_the_whole_film() {
        // 37 rows: PIZ's 32-line blocks, ZIP's 16 and single lines, with a
        // short last block; every layer, in another space than the scene's.
        let (width, height) = (11u32, 37u32);
        let n = (width * height) as usize;
        let value = |i: usize, k: f64| (i as f64 * 0.37 + k).sin().abs() * 3.0;
        let film = Film {
            width,
            height,
            pixels: (0..n)
                .map(|i| [value(i, 0.0), value(i, 1.0), value(i, 2.0), 1.0])
                .collect(),
        };
        let layers = LayerFilm {
            width,
            height,
            pixels: (0..n)
                .map(|i| LayerPixel {
                    ambient: [value(i, 3.0); 3],
                    diffuse: [value(i, 4.0), 0.5, 0.25],
                    specular: [value(i, 5.0), 0.0, 1e-3],
                    normal: [0.0, 1.0, 0.0],
                    depth: if i % 5 == 0 {
                        f64::INFINITY
                    } else {
                        value(i, 6.0)
                    },
                })
                .collect(),
        };
        let all = Layers {
            ambient: true,
            diffuse: true,
            specular: true,
            normal: true,
            depth: true,
        };
        for compression in [
            Method::None,
            Method::Rle,
            Method::Zips,
            Method::Zip,
            Method::Piz,
            Method::Pxr24,
        ] {
            for precision in [Precision::Float, Precision::Half] {
                let options = ExrOptions {
                    precision,
                    compression,
                    space: ExrSpace::Acescg,
                    layers: all,
                };
                let whole = encode_exr_layers(&film, Some(&layers), &options).expect("encodes");
                let lines = lines_per_block(compression);
                let banded = write_exr(width, height, &options, |rows| {
                    let step = width as usize * lines;
                    for (pixels, layers) in film.pixels.chunks(step).zip(layers.pixels.chunks(step))
                    {
                        let band = Film {
                            width,
                            height: (pixels.len() / width as usize) as u32,
                            pixels: pixels.to_vec(),
                        };
                        rows.write_band(&band, Some(layers))?;
                    }
                    Ok::<_, EncodeError>(())
                })
                .expect("encodes");
                assert!(whole == banded, "{options:?}");
            }
        }
    }

    #[test]
    fn a_band_out_of_shape_or_a_failed_producer_gives_no_file() {
        let options = ExrOptions {
            compression: Method::Zip,
            ..ExrOptions::default()
        };
        let band = |rows: u32| Film::filled(4, rows, [0.5; 4]);
        // 8 rows of 16-line blocks before the image's end.
        let short = write_exr(4, 20, &options, |rows| rows.write_band(&band(8), None));
        assert!(matches!(short, Err(EncodeError::Rows(_))), "{short:?}");
        // Fewer rows than the image has.
        let missing = write_exr(4, 20, &options, |rows| rows.write_band(&band(16), None));
        assert!(matches!(missing, Err(EncodeError::Rows(_))), "{missing:?}");
        // Layer channels without layers.
        let layered = ExrOptions {
            layers: Layers {
                depth: true,
                ..Layers::default()
            },
            ..options
        };
        let bare = write_exr(4, 2, &layered, |rows| rows.write_band(&band(2), None));
        assert!(matches!(bare, Err(EncodeError::Rows(_))), "{bare:?}");
        // The producer's own error comes back as it was.
        #[derive(Debug, PartialEq)]
        struct Stop;
        impl From<EncodeError> for Stop {
            fn from(_: EncodeError) -> Stop {
                panic!("the producer's error was replaced")
            }
        }
        assert_eq!(write_exr(4, 20, &options, |_| Err(Stop)), Err(Stop));
        // And a whole image in one band is fine.
        assert!(write_exr(4, 20, &options, |rows| rows.write_band(&band(20), None)).is_ok());
    }
}
