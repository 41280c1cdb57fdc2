//! Row streaming: filtered rows deflated as they arrive, into a file framed
//! around its compressed data in place (`frame.rs`).

use super::frame::{frame_png, IEND};
use super::{bytes_per_pixel, PngOptions};
use crate::encode::EncodeError;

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
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) options: PngOptions,
    /// Writes the zlib stream after the file's chunks before IDAT and
    /// IDAT's length (a placeholder) and type, which end at `idat_data_start`.
    pub(super) compressor: fdeflate::Compressor<Vec<u8>>,
    pub(super) idat_data_start: usize,
    /// The filter type byte, then the row filtered.
    pub(super) line: Vec<u8>,
    pub(super) rows: RowCount,
}

/// Whole rows of a PNG's samples counted as they arrive, so that a stream
/// takes neither a partial row, nor more rows than the image has, nor ends
/// short of them.
#[derive(Clone, Copy)]
pub(super) struct RowCount {
    pub(super) row_bytes: usize,
    pub(super) height: usize,
    /// Rows taken so far.
    pub(super) taken: usize,
}

impl RowCount {
    /// Counts `samples` in, if they are whole rows that fit.
    pub(super) fn take(&mut self, samples: &[u8]) -> Result<(), EncodeError> {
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
    pub(super) fn all(&self) -> Result<(), EncodeError> {
        if self.taken != self.height {
            return Err(EncodeError::Rows("fewer PNG rows than the image has"));
        }
        Ok(())
    }
}

/// PNG's Sub filter type.
pub(super) const SUB: u8 = 1;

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
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) options: PngOptions,
    pub(super) stored: fdeflate::StoredOnlyCompressor<std::io::Cursor<Vec<u8>>>,
    pub(super) rows: RowCount,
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
