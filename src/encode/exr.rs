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

fn channel(name: &str, values: Vec<f32>, precision: Precision) -> AnyChannel<FlatSamples> {
    let samples = match precision {
        Precision::Float => FlatSamples::F32(values),
        Precision::Half => {
            // f16 rounds values above 65504 to +Inf; clamp first so they stay finite.
            let clamped: Vec<f32> = values
                .into_iter()
                .map(|v| v.clamp(-HALF_MAX, HALF_MAX))
                .collect();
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

/// Encodes `film` as an EXR file (one scan-line part, increasing y).
pub fn encode_exr(film: &Film, options: &ExrOptions) -> std::result::Result<Vec<u8>, EncodeError> {
    encode_exr_layers(film, None, options)
}

/// Encodes `film` and, where `options.layers` asks for them, its AOV layers
/// (`layers` must then be the film's), all channels in one part.
pub fn encode_exr_layers(
    film: &Film,
    layers: Option<&LayerFilm>,
    options: &ExrOptions,
) -> std::result::Result<Vec<u8>, EncodeError> {
    let wanted = if layers.is_some() {
        options.layers
    } else {
        Layers::default()
    };
    let list = channel_list(wanted);
    let layer_pixels = layers.map(|l| l.pixels.as_slice());
    match options.compression {
        Method::None => return encode_blocks(film, layer_pixels, &list, options, Blocking::Raw),
        Method::Zips => return encode_blocks(film, layer_pixels, &list, options, Blocking::Zips),
        Method::Zip => return encode_blocks(film, layer_pixels, &list, options, Blocking::Zip),
        Method::Rle | Method::Piz | Method::Pxr24 => {}
    }
    let size = (film.width as usize, film.height as usize);
    let matrix = options.space.matrix();
    let samples = Samples::new(
        &film.pixels,
        layer_pixels.unwrap_or_default(),
        matrix.as_ref(),
        no_depth(options.precision),
    );
    let channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = list
        .iter()
        .map(|&(name, source)| {
            let mut values = vec![0.0f32; film.pixels.len()];
            samples.fill(source, 0, &mut values);
            channel(name, values, options.precision)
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
    image.attributes.chromaticities = Some(options.space.chromaticities());
    let mut out = Cursor::new(Vec::new());
    image.write().to_buffered(&mut out)?;
    Ok(out.into_inner())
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

/// How [`encode_blocks`] fills a scan-line block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Blocking {
    /// Uncompressed: one line per block, little-endian samples.
    Raw,
    /// ZIPS: zlib, one line per block.
    Zips,
    /// ZIP: zlib, 16 lines per block.
    Zip,
}

impl Blocking {
    /// The header's compression and the scan lines per block it implies.
    fn compression(self) -> (exr::compression::Compression, usize) {
        use exr::compression::Compression as C;
        let compression = match self {
            Blocking::Raw => C::Uncompressed,
            Blocking::Zips => C::ZIP1,
            Blocking::Zip => C::ZIP16,
        };
        (compression, compression.scan_lines_per_block())
    }
}

/// Uncompressed, ZIP (16 lines per block) and ZIPS (1 line) files, with the
/// pixel blocks written here rather than by the exr crate (whose writer goes
/// through a per-line closure, builds a thread pool per file and fixes the
/// deflate level): each block holds the little-endian samples of its lines,
/// channels in name order, as OpenEXR lays them out; for ZIP its bytes are
/// then split into even and odd halves, each byte replaced by its difference
/// from the previous one plus 128, and deflated (zlib), as OpenEXR's ZIP codec
/// prescribes, and a block that does not shrink is stored raw, as the format
/// allows. Blocks are made on the rayon pool; the exr crate writes the header
/// and the offset table.
fn encode_blocks(
    film: &Film,
    layers: Option<&[LayerPixel]>,
    list: &[(&'static str, Source)],
    options: &ExrOptions,
    blocking: Blocking,
) -> std::result::Result<Vec<u8>, EncodeError> {
    let precision = options.precision;
    let matrix = options.space.matrix();
    use exr::block::chunk::{Chunk, CompressedBlock, CompressedScanLineBlock};
    use exr::block::writer::ChunksWriter;
    use exr::image::write::layers::WritableLayers;
    use rayon::prelude::*;

    let (width, height) = (film.width as usize, film.height as usize);
    // Sample-free channels: the header needs only their names and types.
    let empty = |name: &str| {
        let samples = match precision {
            Precision::Float => FlatSamples::F32(Vec::new()),
            Precision::Half => FlatSamples::F16(Vec::new()),
        };
        AnyChannel::new(name, samples)
    };
    let (compression, lines) = blocking.compression();
    let encoding = Encoding {
        compression,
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
    let headers = layer.infer_headers(&attributes);

    let blocks: Vec<Vec<u8>> = film
        .pixels
        .par_chunks(width * lines)
        .enumerate()
        .map(|(block, pixels)| {
            let first = block * width * lines;
            let block_layers = layers.map_or(&[][..], |l| {
                &l[first.min(l.len())..(first + pixels.len()).min(l.len())]
            });
            let samples = Samples::new(pixels, block_layers, matrix.as_ref(), no_depth(precision));
            match blocking {
                Blocking::Raw => raw_block(&samples, pixels.len(), width, precision, list),
                Blocking::Zips | Blocking::Zip => {
                    zip_block(&samples, pixels.len(), width, precision, list)
                }
            }
        })
        .collect();
    // The file is the blocks, 16 bytes of offset and block header per block,
    // and a header of a few hundred bytes: reserve it once instead of growing.
    let pixel_bytes: usize = blocks.iter().map(Vec::len).sum();
    let mut out = Cursor::new(Vec::with_capacity(pixel_bytes + 16 * blocks.len() + 4096));
    let chunks = blocks.into_iter().enumerate().map(|(block, pixels)| Chunk {
        layer_index: 0,
        compressed_block: CompressedBlock::ScanLine(CompressedScanLineBlock {
            y_coordinate: (block * lines) as i32,
            compressed_pixels_le: pixels,
        }),
    });
    exr::block::write(&mut out, headers, true, |_, writer| {
        for (index, chunk) in chunks.enumerate() {
            writer.write_chunk(index, chunk)?;
        }
        Ok(())
    })?;
    Ok(out.into_inner())
}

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
                    half.convert_from_f32_slice(&line);
                    raw.extend(half.iter().flat_map(|v| v.to_le_bytes()));
                }
            }
        }
    }
    raw
}

/// One ZIP block of whole lines `pixels` (see [`encode_blocks`]).
fn zip_block(
    samples: &Samples,
    count: usize,
    width: usize,
    precision: Precision,
    list: &[(&'static str, Source)],
) -> Vec<u8> {
    let raw = raw_block(samples, count, width, precision, list);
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
            zip_block(
                &Samples::new(noisy, &[], None, f32::MAX),
                noisy.len(),
                width as usize,
                Precision::Float,
                &channel_list(Layers::default()),
            )
            .len(),
            noisy.len() * 4 * 4
        );
        for precision in [Precision::Half, Precision::Float] {
            // RLE is lossless and written by the exr crate itself.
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
}
