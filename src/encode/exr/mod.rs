//! Scene-linear OpenEXR: R, G, B, A premultiplied, in the linear space the
//! answer names (Rec.709, P3-D65, Rec.2020 or ACES AP1; the chromaticities
//! attribute says which), with the AOV layers asked for. Values are written
//! as the model computed them: no exposure, no clamp.
//!
//! This file holds the options and the entry points; `header.rs` the
//! channels and attributes, `blocks.rs` the block writer.

use std::io::Cursor;

use exr::meta::attribute::Chromaticities;
use exr::prelude::*;

use super::EncodeError;
use crate::colour::spaces::{self, Matrix3, Primaries};
use crate::film::{Film, LayerFilm};

/// EXR sample type.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Precision {
    /// 32-bit float (the default).
    #[default]
    Float,
    /// 16-bit half float; values above 65504 are written as 65504.
    Half,
}

impl Precision {
    /// Bytes of one sample in the file (and of one EXR channel value in memory).
    pub fn bytes_per_sample(self) -> usize {
        match self {
            Precision::Float => 4,
            Precision::Half => 2,
        }
    }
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

mod blocks;
mod header;

pub use blocks::ExrRows;
use header::{channel_list, headers};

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
    header::compression(compression).scan_lines_per_block()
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
    produce: impl FnOnce(&mut ExrRows<'_, &mut Cursor<Vec<u8>>>) -> std::result::Result<(), E>,
) -> std::result::Result<Vec<u8>, E> {
    let (w, h) = (width as usize, height as usize);
    let blocks = h.div_ceil(lines_per_block(options.compression));
    let sample = options.precision.bytes_per_sample();
    let channels = channel_list(options.layers).len();
    // The file is the blocks, 16 bytes of offset and block header per block,
    // and a header of a few hundred bytes. Reserved once at its uncompressed
    // size (an upper bound: a block that does not shrink is stored raw)
    // instead of grown by doubling, which would copy it and hold up to twice
    // its size; pages a compressed file never reaches are never touched.
    let capacity = w * h * channels * sample + 16 * blocks + 4096;
    let out = write_exr_into(
        Cursor::new(Vec::with_capacity(capacity)),
        width,
        height,
        options,
        produce,
    )?;
    let mut bytes = out.into_inner();
    bytes.shrink_to_fit();
    Ok(bytes)
}

/// [`write_exr`] into `out` from its current position (a file through a
/// `BufWriter`, or memory), which is returned at the end: each band's blocks
/// reach `out` at their final offsets as the band is written, and the offset
/// table, which only then is known, is written last over the zeros that held
/// its place. The bytes are those [`write_exr`] returns.
///
/// A file written this way never holds the image in memory (16 MiB at 1024²
/// in f32), so nothing is copied twice and no pages of a second copy are
/// faulted in and freed. An error leaves `out` with a partial file: write to
/// a temporary and rename it only on success.
pub fn write_exr_into<W: std::io::Write + std::io::Seek, E: From<EncodeError>>(
    mut out: W,
    width: u32,
    height: u32,
    options: &ExrOptions,
    produce: impl FnOnce(&mut ExrRows<'_, &mut W>) -> std::result::Result<(), E>,
) -> std::result::Result<W, E> {
    let (w, h) = (width as usize, height as usize);
    let list = channel_list(options.layers);
    let headers = headers(w, h, &list, options);
    let lines = lines_per_block(options.compression);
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
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::blocks::{raw_block, zip_block, Samples};
    use super::*;
    use crate::film::LayerPixel;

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
        let mut rng = crate::test_rng::XorShift::new(0x9e37_79b9_7f4a_7c15);
        // Random bits of a finite f32 in [0, 2): incompressible.
        let mut random =
            move || f64::from(f32::from_bits((rng.next_u64() >> 32) as u32 & 0x3FFF_FFFF));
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
