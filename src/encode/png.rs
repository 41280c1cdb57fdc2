//! sRGB PNG, 8 or 16 bits, straight alpha, with an sRGB chunk (perceptual) and
//! no gAMA, cHRM or iCCP. Codes come from the exact quantiser (`quantise.rs`),
//! which applies the sRGB OETF of `crate::colour`.

use std::sync::OnceLock;

use rayon::prelude::*;

use super::quantise::{EightBit, Quantiser};
use super::EncodeError;
use crate::colour::spaces::{self, Matrix3};
use crate::colour::{HDR_REFERENCE_WHITE_NITS, PQ_PEAK_NITS};
use crate::film::Film;

/// PNG bit depth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Bits {
    /// 8 bits per channel (the default).
    #[default]
    Eight,
    /// 16 bits per channel.
    Sixteen,
}

/// The colour encoding of a PNG answer (contract 6.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PngSpace {
    /// sRGB (section 5): an sRGB chunk, no conversion.
    #[default]
    Srgb,
    /// Display P3: linear P3-D65, clamped, the sRGB transfer; cICP (12, 13, 0, 1).
    DisplayP3,
    /// HDR: linear Rec.2020 with 1.0 = 203 cd/m², PQ, 16 bits; cICP (9, 16, 0, 1).
    Rec2100Pq,
}

impl PngSpace {
    /// The matrix from the scene's linear Rec.709 to the space's primaries;
    /// `None` for sRGB, whose values are quantised as they are. Derived once
    /// per process (two inverses and a Bradford adaptation: the PNG encoder
    /// asks for it once per row).
    pub fn matrix(self) -> Option<Matrix3> {
        static P3: OnceLock<Matrix3> = OnceLock::new();
        static REC2020: OnceLock<Matrix3> = OnceLock::new();
        match self {
            PngSpace::Srgb => None,
            PngSpace::DisplayP3 => {
                Some(*P3.get_or_init(|| spaces::rgb_to_rgb(&spaces::REC709, &spaces::DISPLAY_P3)))
            }
            PngSpace::Rec2100Pq => {
                Some(*REC2020.get_or_init(|| spaces::rgb_to_rgb(&spaces::REC709, &spaces::REC2020)))
            }
        }
    }

    /// The cICP chunk's code points (ITU-T H.273: primaries, transfer, matrix,
    /// full range), or `None` for sRGB, which is marked by the sRGB chunk.
    pub fn cicp(self) -> Option<[u8; 4]> {
        match self {
            PngSpace::Srgb => None,
            PngSpace::DisplayP3 => Some([12, 13, 0, 1]),
            PngSpace::Rec2100Pq => Some([9, 16, 0, 1]),
        }
    }
}

/// The PNG choices of an answer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PngOptions {
    /// Stops: the image is scaled by `2^exposure` after un-premultiplying,
    /// finite, in [-126, 126].
    pub exposure: f64,
    /// Bit depth (16 for [`PngSpace::Rec2100Pq`]).
    pub bits: Bits,
    /// The colour encoding.
    pub space: PngSpace,
}

impl PngOptions {
    /// The file's bit depth: `bits`, except that PQ is always 16.
    pub fn depth(&self) -> Bits {
        match self.space {
            PngSpace::Rec2100Pq => Bits::Sixteen,
            PngSpace::Srgb | PngSpace::DisplayP3 => self.bits,
        }
    }
}

/// Everything per pixel that a PNG's options decide, resolved once.
struct Coder {
    q: &'static Quantiser,
    /// `2^exposure`.
    scale: f64,
    /// Into the space's primaries, for a space other than sRGB.
    matrix: Option<Matrix3>,
    /// PQ: scene 1.0 is 203 cd/m², and the quantiser takes `L / 10000`.
    pq: bool,
    /// The fixed-size 8-bit sRGB table (the same codes as `q` at 8 bits).
    eight: Option<&'static EightBit>,
}

impl Coder {
    fn of(options: &PngOptions) -> Coder {
        Coder {
            q: quantiser(options),
            scale: options.exposure.exp2(),
            matrix: options.space.matrix(),
            pq: options.space == PngSpace::Rec2100Pq,
            eight: (options.depth() == Bits::Eight).then(EightBit::get),
        }
    }

    /// The four codes of one premultiplied pixel.
    #[inline]
    fn codes(&self, pixel: [f64; 4]) -> [u16; 4] {
        let Some(m) = &self.matrix else {
            return codes(self.q, self.scale, pixel);
        };
        let Some(rgb) = self.in_space(m, pixel) else {
            return [0; 4];
        };
        let a = pixel[3];
        if let Some(t) = self.eight {
            let [r, g, b] = rgb.map(|v| u16::from(t.code(v)));
            return [r, g, b, self.q.linear_code(a)];
        }
        [
            self.q.code(rgb[0]),
            self.q.code(rgb[1]),
            self.q.code(rgb[2]),
            self.q.linear_code(a),
        ]
    }

    /// A premultiplied pixel's colour as the quantiser takes it in a space
    /// other than sRGB (`m` into its primaries), or `None` where alpha is 0
    /// or NaN (every code 0).
    #[inline]
    fn in_space(&self, m: &Matrix3, [r, g, b, a]: [f64; 4]) -> Option<[f64; 3]> {
        if a.is_nan() || a <= 0.0 {
            return None;
        }
        // As for sRGB: un-premultiply, then exposure, then (contract 6.4) the
        // space's primaries, clamp and transfer (inside the quantiser).
        let straight = if a == 1.0 && self.scale == 1.0 {
            // Exact identities, as in the sRGB path: skip the divisions.
            [r, g, b]
        } else {
            [r / a * self.scale, g / a * self.scale, b / a * self.scale]
        };
        let mut rgb = spaces::apply(m, straight);
        if self.pq {
            // cd/m², then the PQ input L / 10000 (clamped to [0, 1] by the
            // quantiser: 0 to 10000 cd/m²), in colour-science's order.
            rgb = rgb.map(|v| v * HDR_REFERENCE_WHITE_NITS / PQ_PEAK_NITS);
        }
        Some(rgb)
    }
}

/// Quantises a premultiplied film to straight-alpha sRGB codes, row-major RGBA.
///
/// Per pixel (contract section 5): `rgb / alpha` (0 where alpha = 0), times
/// `2^exposure`, clamped to [0, 1], sRGB OETF, `floor(V * max + 0.5)`; alpha
/// quantised the same way without the OETF.
pub fn quantise(film: &Film, options: &PngOptions) -> Vec<u16> {
    let coder = Coder::of(options);
    let mut out = vec![0u16; film.pixels.len() * 4];
    out.par_chunks_mut(4 * film.width as usize)
        .zip(film.pixels.par_chunks(film.width as usize))
        .for_each(|(row_out, row_in)| {
            for (o, &pixel) in row_out.chunks_exact_mut(4).zip(row_in) {
                o.copy_from_slice(&coder.codes(pixel));
            }
        });
    out
}

fn quantiser(options: &PngOptions) -> &'static Quantiser {
    match (options.space, options.depth()) {
        (PngSpace::Rec2100Pq, _) => Quantiser::pq16(),
        (_, Bits::Sixteen) => Quantiser::sixteen(),
        (_, Bits::Eight) => Quantiser::eight(),
    }
}

/// The four codes of one premultiplied pixel.
#[inline]
fn codes(q: &Quantiser, scale: f64, [r, g, b, a]: [f64; 4]) -> [u16; 4] {
    if a == 1.0 && scale == 1.0 {
        // Every ray hit (the common case) and no exposure: un-premultiplying and
        // scaling are exact identities, and alpha's code is the maximum.
        return [q.code(r), q.code(g), q.code(b), q.max() as u16];
    }
    if a.is_nan() || a <= 0.0 {
        return [0; 4];
    }
    // (rgb / alpha) * 2^exposure, in this order, as the contract writes it:
    // folding the two into one factor would round differently.
    let straight = |c: f64| c / a * scale;
    [
        q.code(straight(r)),
        q.code(straight(g)),
        q.code(straight(b)),
        q.linear_code(a),
    ]
}

/// PNG sample bytes of whole rows `pixels` into `out`: one byte per 8-bit
/// code, two (big-endian) per 16-bit code.
pub fn quantise_rows(pixels: &[[f64; 4]], options: &PngOptions, out: &mut [u8]) {
    let coder = Coder::of(options);
    let (q, scale) = (coder.q, coder.scale);
    if options.depth() == Bits::Sixteen {
        for (o, &pixel) in out.chunks_exact_mut(8).zip(pixels) {
            for (slot, code) in o.chunks_exact_mut(2).zip(coder.codes(pixel)) {
                slot.copy_from_slice(&code.to_be_bytes());
            }
        }
    } else if let (Some(m), Some(eight)) = (&coder.matrix, coder.eight) {
        // 8-bit Display P3: every pixel into the space's primaries, then the
        // row's colour values through the 8-bit table on vector lanes at
        // once (the same codes as one by one); alpha is coded apart.
        let mut rgb = vec![0.0; pixels.len() * 3];
        for (o, &pixel) in rgb.chunks_exact_mut(3).zip(pixels) {
            // Alpha 0 or NaN: its codes are zeros below, whatever these are.
            o.copy_from_slice(&coder.in_space(m, pixel).unwrap_or([0.0; 3]));
        }
        let mut colour = vec![0u8; rgb.len()];
        eight.codes(&rgb, &mut colour);
        for ((o, c), &pixel) in out
            .chunks_exact_mut(4)
            .zip(colour.chunks_exact(3))
            .zip(pixels)
        {
            let a = pixel[3];
            if a.is_nan() || a <= 0.0 {
                o.fill(0);
            } else {
                o[..3].copy_from_slice(c);
                o[3] = q.linear_code(a) as u8;
            }
        }
    } else if scale == 1.0 {
        // The encoder's common case: every sample of the row through the
        // 8-bit table on vector lanes, alpha too, which is exact where alpha
        // is 1 (its OETF code, 255, is its linear code); other pixels are
        // then coded again one by one.
        // A branch-free scan first (it vectorises): most rows are opaque,
        // and a row of background with alpha 0 has nothing to look up.
        let opaque = pixels.iter().fold(true, |opaque, p| opaque & (p[3] == 1.0));
        if !opaque
            && pixels
                .iter()
                .fold(true, |clear, p| clear & ((p[3] <= 0.0) | p[3].is_nan()))
        {
            out[..pixels.len() * 4].fill(0);
            return;
        }
        EightBit::get().codes(pixels.as_flattened(), &mut out[..pixels.len() * 4]);
        if !opaque {
            for (o, &pixel) in out.chunks_exact_mut(4).zip(pixels) {
                if pixel[3] != 1.0 {
                    o.copy_from_slice(&codes(q, scale, pixel).map(|c| c as u8));
                }
            }
        }
    } else {
        for (o, &pixel) in out.chunks_exact_mut(4).zip(pixels) {
            for (slot, code) in o.iter_mut().zip(codes(q, scale, pixel)) {
                *slot = code as u8;
            }
        }
    }
}

/// Bytes per pixel of the PNG samples: 4 at 8 bits, 8 at 16.
pub fn bytes_per_pixel(options: &PngOptions) -> usize {
    if options.depth() == Bits::Sixteen {
        8
    } else {
        4
    }
}

/// The PNG sample bytes of `film`, row-major straight-alpha RGBA: the codes of
/// [`quantise`], one byte each at 8 bits, two (big-endian) at 16.
pub fn sample_bytes(film: &Film, options: &PngOptions) -> Vec<u8> {
    let width = film.width as usize;
    let mut bytes = vec![0u8; film.pixels.len() * bytes_per_pixel(options)];
    bytes
        .par_chunks_mut(width * bytes_per_pixel(options))
        .zip(film.pixels.par_chunks(width))
        .for_each(|(out, row)| quantise_rows(row, options, out));
    bytes
}

/// Encodes `film` as a PNG file.
pub fn encode_png(film: &Film, options: &PngOptions) -> Result<Vec<u8>, EncodeError> {
    write_png(
        film.width,
        film.height,
        &sample_bytes(film, options),
        options,
    )
}

/// A PNG file of already quantised samples (`sample_bytes`' layout).
pub fn write_png(
    width: u32,
    height: u32,
    samples: &[u8],
    options: &PngOptions,
) -> Result<Vec<u8>, EncodeError> {
    let mut rows = PngRows::new(width, height, options)?;
    rows.write_rows(samples)?;
    rows.finish_with(samples)
}

/// A PNG's image data, compressed as whole rows of samples arrive top to
/// bottom, so that a renderer can deflate one band while it renders the next
/// ([`crate::render`]'s `render_rows_into`). The bytes are the png crate's for
/// the same samples (`write_image_data` with fdeflate's fast mode and the Sub
/// filter, whose loop this is: one `write_data` per filtered row, which the
/// output depends on); the png crate still writes every chunk.
///
/// fdeflate's fast mode with the Sub filter: smooth shading compresses well
/// under Sub, and it is several times faster than adaptive filtering.
pub struct PngRows {
    width: u32,
    height: u32,
    options: PngOptions,
    /// Writes the zlib stream after the file's chunks before IDAT and
    /// IDAT's length (a placeholder) and type, which end at `idat_data_start`.
    compressor: fdeflate::Compressor<Vec<u8>>,
    idat_data_start: usize,
    /// The filter type byte, then the row filtered.
    line: Vec<u8>,
    rows: RowCount,
}

/// Whole rows of a PNG's samples counted as they arrive, so that a stream
/// takes neither a partial row, nor more rows than the image has, nor ends
/// short of them.
#[derive(Clone, Copy)]
struct RowCount {
    row_bytes: usize,
    height: usize,
    /// Rows taken so far.
    taken: usize,
}

impl RowCount {
    /// Counts `samples` in, if they are whole rows that fit.
    fn take(&mut self, samples: &[u8]) -> Result<(), EncodeError> {
        if self.row_bytes == 0 || !samples.len().is_multiple_of(self.row_bytes) {
            return Err(EncodeError::Rows("not whole PNG rows"));
        }
        let taken = self.taken + samples.len() / self.row_bytes;
        if taken > self.height {
            return Err(EncodeError::Rows("more PNG rows than the image has"));
        }
        self.taken = taken;
        Ok(())
    }

    /// `Ok` once every row of the image is taken.
    fn all(&self) -> Result<(), EncodeError> {
        if self.taken != self.height {
            return Err(EncodeError::Rows("fewer PNG rows than the image has"));
        }
        Ok(())
    }
}

/// PNG's Sub filter type.
const SUB: u8 = 1;

impl PngRows {
    /// A stream for a `width` × `height` image with `options`.
    pub fn new(width: u32, height: u32, options: &PngOptions) -> Result<PngRows, EncodeError> {
        let row_bytes = width as usize * bytes_per_pixel(options);
        // The file is framed around the compressed data in place: the
        // chunks before IDAT and IDAT's length and type go first, the
        // deflate appends to them, and `finish` adds the rest, instead of
        // copying the whole compressed stream into a new file (a copy and
        // its page faults, 121 KB at 512²). Room for a quarter of the raw
        // rows is reserved (untouched pages cost nothing) so the stream
        // seldom moves as it grows.
        // (With no image data the png crate writes no IDAT: the file so far.)
        let mut head = frame_png(width, height, options, &[])?;
        debug_assert!(head.ends_with(&IEND));
        head.truncate(head.len() - IEND.len());
        head.reserve((row_bytes + 1) * height as usize / 4 + 4096);
        head.extend_from_slice(&[0; 4]);
        head.extend_from_slice(b"IDAT");
        Ok(PngRows {
            width,
            height,
            options: *options,
            idat_data_start: head.len(),
            compressor: fdeflate::Compressor::new(head).map_err(::png::EncodingError::from)?,
            line: vec![SUB; row_bytes + 1],
            rows: RowCount {
                row_bytes,
                height: height as usize,
                taken: 0,
            },
        })
    }

    /// Compresses whole rows of samples, the next ones of the image.
    pub fn write_rows(&mut self, samples: &[u8]) -> Result<(), EncodeError> {
        self.rows.take(samples)?;
        let bpp = bytes_per_pixel(&self.options);
        for row in samples.chunks_exact(self.rows.row_bytes) {
            // Sub: each byte less the byte one pixel to its left (wrapping).
            let filtered = &mut self.line[1..];
            filtered[..bpp].copy_from_slice(&row[..bpp]);
            for ((f, &x), &left) in filtered[bpp..].iter_mut().zip(&row[bpp..]).zip(row) {
                *f = x.wrapping_sub(left);
            }
            self.compressor
                .write_data(&self.line)
                .map_err(::png::EncodingError::from)?;
        }
        Ok(())
    }

    /// The file, once every row is written, unless the compressed data came
    /// out larger than stored blocks of the unfiltered rows (noise, or a
    /// tiny image): then the png crate writes those, and so do we, from the
    /// rows again ([`PngFinish::Stored`]), which this stream did not keep.
    pub fn finish(self) -> Result<PngFinish, EncodeError> {
        self.rows.all()?;
        let mut file = self
            .compressor
            .finish()
            .map_err(::png::EncodingError::from)?;
        let start = self.idat_data_start;
        let compressed = file.len() - start;
        let raw = (self.rows.row_bytes + 1) * self.rows.height;
        if compressed > fdeflate::StoredOnlyCompressor::<()>::compressed_size(raw) {
            return Ok(PngFinish::Stored(StoredRows {
                width: self.width,
                height: self.height,
                options: self.options,
                stored: fdeflate::StoredOnlyCompressor::new(std::io::Cursor::new(Vec::new()))
                    .map_err(::png::EncodingError::from)?,
                rows: RowCount {
                    taken: 0,
                    ..self.rows
                },
            }));
        }
        let length = match u32::try_from(compressed) {
            Ok(length) if length <= i32::MAX as u32 => length,
            _ => {
                // Over one chunk's limit: several IDATs, as the png crate splits.
                let zlib = file.split_off(start);
                return Ok(PngFinish::File(frame_png(
                    self.width,
                    self.height,
                    &self.options,
                    &zlib,
                )?));
            }
        };
        file[start - 8..start - 4].copy_from_slice(&length.to_be_bytes());
        let crc = crc32fast::hash(&file[start - 4..]);
        file.extend_from_slice(&crc.to_be_bytes());
        file.extend_from_slice(&IEND);
        Ok(PngFinish::File(file))
    }

    /// The file, once every row is written; `samples` are all the rows
    /// again, for the stored fallback.
    pub fn finish_with(self, samples: &[u8]) -> Result<Vec<u8>, EncodeError> {
        match self.finish()? {
            PngFinish::File(file) => Ok(file),
            PngFinish::Stored(mut stored) => {
                stored.write_rows(samples)?;
                stored.finish()
            }
        }
    }
}

/// How a [`PngRows`] stream ends.
pub enum PngFinish {
    /// The file.
    File(Vec<u8>),
    /// The compressed data was larger than stored blocks: every row again,
    /// top to bottom, into these.
    Stored(StoredRows),
}

/// A PNG's image data as stored (uncompressed) deflate blocks of unfiltered
/// rows: the png crate's fallback when compressing would make it larger.
pub struct StoredRows {
    width: u32,
    height: u32,
    options: PngOptions,
    stored: fdeflate::StoredOnlyCompressor<std::io::Cursor<Vec<u8>>>,
    rows: RowCount,
}

impl StoredRows {
    /// Writes whole rows of samples, the next ones of the image.
    pub fn write_rows(&mut self, samples: &[u8]) -> Result<(), EncodeError> {
        self.rows.take(samples)?;
        for row in samples.chunks_exact(self.rows.row_bytes) {
            // Filter type None, then the row as it is.
            self.stored
                .write_data(&[0])
                .map_err(::png::EncodingError::from)?;
            self.stored
                .write_data(row)
                .map_err(::png::EncodingError::from)?;
        }
        Ok(())
    }

    /// The file, once every row is written.
    pub fn finish(self) -> Result<Vec<u8>, EncodeError> {
        self.rows.all()?;
        let zlib = self
            .stored
            .finish()
            .map_err(::png::EncodingError::from)?
            .into_inner();
        frame_png(self.width, self.height, &self.options, &zlib)
    }
}

/// The IEND chunk that ends every PNG file: no data, and its CRC.
const IEND: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82];

/// The PNG file around zlib-compressed image data: signature, IHDR, the
/// colour chunk, IDAT, IEND.
fn frame_png(
    width: u32,
    height: u32,
    options: &PngOptions,
    zlib: &[u8],
) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(zlib.len() + 1024);
    {
        let mut encoder = ::png::Encoder::new(&mut out, width, height);
        encoder.set_color(::png::ColorType::Rgba);
        encoder.set_depth(if options.depth() == Bits::Sixteen {
            ::png::BitDepth::Sixteen
        } else {
            ::png::BitDepth::Eight
        });
        if options.space == PngSpace::Srgb {
            // Writes only the sRGB chunk: the png crate adds gAMA/cHRM only when asked.
            encoder.set_source_srgb(::png::SrgbRenderingIntent::Perceptual);
        }
        let mut writer = encoder.write_header()?;
        if let Some(cicp) = options.space.cicp() {
            // The png crate reads cICP but does not write it from `Info`: it
            // goes in by hand, after IHDR and before the image data (PNG third
            // edition, 11.3.2.6), and with no sRGB chunk beside it.
            writer.write_chunk(::png::chunk::cICP, &cicp)?;
        }
        // One IDAT up to the largest chunk PNG allows, as the png crate splits.
        for chunk in zlib.chunks(i32::MAX as usize) {
            writer.write_chunk(::png::chunk::IDAT, chunk)?;
        }
        writer.finish()?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encode::quantise::reference_code;

    /// The contract's rule for one premultiplied pixel, written out in f64
    /// with the OETF itself (no tables): straight colour, exposure, clamp.
    fn contract_codes([r, g, b, a]: [f64; 4], scale: f64) -> [u8; 4] {
        if a.is_nan() || a <= 0.0 {
            return [0; 4];
        }
        let code = |c: f64| {
            let v = c / a * scale;
            let v = if v > 0.0 { v.min(1.0) } else { 0.0 };
            reference_code(v, 255) as u8
        };
        let alpha = (a.min(1.0) * 255.0 + 0.5).floor() as u8;
        [code(r), code(g), code(b), alpha]
    }

    /// The png crate's own writer (`write_image_data`) for the same samples
    /// and settings: what [`PngRows`] must reproduce byte for byte.
    fn png_crate_file(width: u32, height: u32, samples: &[u8], options: &PngOptions) -> Vec<u8> {
        let mut out = Vec::new();
        let mut encoder = ::png::Encoder::new(&mut out, width, height);
        encoder.set_color(::png::ColorType::Rgba);
        encoder.set_depth(if options.depth() == Bits::Sixteen {
            ::png::BitDepth::Sixteen
        } else {
            ::png::BitDepth::Eight
        });
        if options.space == PngSpace::Srgb {
            encoder.set_source_srgb(::png::SrgbRenderingIntent::Perceptual);
        }
        encoder.set_compression(::png::Compression::Fast);
        encoder.set_filter(::png::Filter::Sub);
        let mut writer = encoder.write_header().expect("header");
        if let Some(cicp) = options.space.cicp() {
            writer.write_chunk(::png::chunk::cICP, &cicp).expect("cICP");
        }
        writer.write_image_data(samples).expect("data");
        writer.finish().expect("finish");
        out
    }

    #[test]
    fn png_rows_give_the_png_crates_bytes_however_the_rows_arrive() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut noise = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed as u8
        };
        let sixteen = PngOptions {
            bits: Bits::Sixteen,
            ..PngOptions::default()
        };
        let p3 = PngOptions {
            space: PngSpace::DisplayP3,
            ..PngOptions::default()
        };
        let pq = PngOptions {
            space: PngSpace::Rec2100Pq,
            ..PngOptions::default()
        };
        for (width, height, options, kind) in [
            (37u32, 21u32, PngOptions::default(), "gradient"),
            (1, 5, PngOptions::default(), "gradient"),
            (64, 33, PngOptions::default(), "noise"),
            (40, 9, PngOptions::default(), "zeros"),
            (29, 13, sixteen, "gradient"),
            (29, 13, sixteen, "noise"),
            (16, 7, p3, "gradient"),
            (16, 7, pq, "gradient"),
        ] {
            let bytes = width as usize * height as usize * bytes_per_pixel(&options);
            let samples: Vec<u8> = match kind {
                "noise" => (0..bytes).map(|_| noise()).collect(),
                "zeros" => vec![0; bytes],
                _ => (0..bytes)
                    .map(|i| (i / 4 % 251 + i % 4 * 7) as u8)
                    .collect(),
            };
            let expected = png_crate_file(width, height, &samples, &options);
            if kind == "noise" {
                // The stored fallback: larger than the samples.
                assert!(expected.len() > bytes, "{} <= {bytes}", expected.len());
            }
            assert!(write_png(width, height, &samples, &options).expect("png") == expected);
            let row = bytes / height as usize;
            for rows_at_once in [1, 3, height as usize] {
                let mut stream = PngRows::new(width, height, &options).expect("stream");
                for band in samples.chunks(row * rows_at_once) {
                    stream.write_rows(band).expect("rows");
                }
                let file = match stream.finish().expect("file") {
                    PngFinish::File(file) => {
                        assert!(kind != "noise", "noise compressed");
                        file
                    }
                    // Noise, and the 1-pixel-wide image (its compressed
                    // data's headers outweigh its 25 bytes).
                    PngFinish::Stored(mut stored) => {
                        for band in samples.chunks(row * rows_at_once) {
                            stored.write_rows(band).expect("rows");
                        }
                        stored.finish().expect("file")
                    }
                };
                assert!(
                    file == expected,
                    "{width}x{height} {kind}, {rows_at_once} rows at once"
                );
            }
        }
    }

    #[test]
    fn png_rows_refuse_rows_out_of_shape() {
        let options = PngOptions::default();
        let mut stream = PngRows::new(4, 2, &options).expect("stream");
        assert!(matches!(
            stream.write_rows(&[0; 15]),
            Err(EncodeError::Rows(_))
        ));
        stream.write_rows(&[0; 16]).expect("one row");
        assert!(matches!(stream.finish(), Err(EncodeError::Rows(_))));
        let mut stream = PngRows::new(4, 2, &options).expect("stream");
        assert!(matches!(
            stream.write_rows(&[0; 48]),
            Err(EncodeError::Rows(_))
        ));
        // The stored fallback's rows (a 1 x 2 image's data is too small to
        // compress), counted the same way.
        let mut stream = PngRows::new(1, 2, &options).expect("stream");
        stream.write_rows(&[7; 8]).expect("two rows");
        let PngFinish::Stored(mut stored) = stream.finish().expect("ends") else {
            panic!("a 1 x 2 image compressed")
        };
        assert!(matches!(
            stored.write_rows(&[0; 3]),
            Err(EncodeError::Rows(_))
        ));
        assert!(matches!(
            stored.write_rows(&[0; 12]),
            Err(EncodeError::Rows(_))
        ));
        stored.write_rows(&[7; 4]).expect("one row");
        assert!(matches!(stored.finish(), Err(EncodeError::Rows(_))));
    }

    /// Premultiplied pixels of values at and beside every code's rounding tie
    /// (found through the EOTF, not the quantiser's tables), a sweep, and the
    /// awkward ones, under every kind of alpha.
    fn awkward_pixels() -> Vec<[f64; 4]> {
        let mut values = vec![0.0, -0.0, -1.0, f64::NAN, f64::INFINITY, 1.0, 1.5, 5e-324];
        for k in 1..=255u32 {
            let tie = crate::colour::srgb_decode((f64::from(k) - 0.5) / 255.0);
            for d in -2i64..=2 {
                values.push(f64::from_bits((tie.to_bits() as i64 + d) as u64));
            }
        }
        values.extend((0..2000).map(|i| f64::from(i) / 1999.0));
        let alphas = [1.0, 1.0, 1.0, 0.5, 0.0, f64::NAN, 0.25, 1.0, 0.999];
        let mut pixels = Vec::new();
        for (i, w) in values.windows(3).enumerate() {
            let a = alphas[i % alphas.len()];
            // Premultiplied: colour times alpha where alpha is a number.
            let p = if a.is_nan() { 0.0 } else { a };
            pixels.push([w[0] * p, w[1] * p, w[2] * p, a]);
        }
        pixels
    }

    #[test]
    fn eight_bit_rows_have_the_contract_codes_for_every_alpha_and_awkward_value() {
        let pixels = awkward_pixels();
        for scale_stops in [0.0, 1.0, -2.5] {
            let options = PngOptions {
                exposure: scale_stops,
                ..PngOptions::default()
            };
            let scale = f64::exp2(scale_stops);
            // Odd widths: every vector kernel ends on a tail.
            for width in [1, 7, 13, pixels.len()] {
                for row in pixels.chunks(width) {
                    let mut out = vec![0xAA; row.len() * 4];
                    quantise_rows(row, &options, &mut out);
                    for (o, &pixel) in out.chunks_exact(4).zip(row) {
                        assert_eq!(
                            o,
                            contract_codes(pixel, scale),
                            "{pixel:?} at 2^{scale_stops}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn display_p3_rows_on_lanes_give_each_pixels_codes() {
        // The row path (primaries per pixel, the table on vector lanes,
        // alpha apart) against the per-pixel coder (one lookup at a time).
        let mut pixels = awkward_pixels();
        // Colours the P3 matrix takes out of range on either side.
        pixels.extend([
            [1.0, 0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0, 1.0],
            [0.0, 0.0, 1.0, 0.5],
        ]);
        let mut differing_from_srgb = 0;
        for scale_stops in [0.0, 1.0, -2.5] {
            let options = PngOptions {
                exposure: scale_stops,
                space: PngSpace::DisplayP3,
                ..PngOptions::default()
            };
            let coder = Coder::of(&options);
            for width in [1, 7, 13, pixels.len()] {
                for row in pixels.chunks(width) {
                    let mut out = vec![0xAA; row.len() * 4];
                    quantise_rows(row, &options, &mut out);
                    for (o, &pixel) in out.chunks_exact(4).zip(row) {
                        let expected = coder.codes(pixel).map(|c| c as u8);
                        assert_eq!(o, expected, "{pixel:?} at 2^{scale_stops}");
                        let srgb = codes(coder.q, coder.scale, pixel).map(|c| c as u8);
                        differing_from_srgb += usize::from(o != srgb);
                    }
                }
            }
        }
        // The matrix was applied (P3 codes are not sRGB's).
        assert!(differing_from_srgb > 1000, "{differing_from_srgb}");
    }
}
