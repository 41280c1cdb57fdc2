//! Animated PNG (APNG) files: a turntable's frames (contract 7.4), written
//! by the png crate with the chunks, filter and compression of a still, so
//! every frame's samples are those of the still PNG of its render.

use super::PngOptions;
use crate::encode::EncodeError;

/// An APNG being written: frames go in one after another as sample rows
/// (`sample_bytes`' layout), the first as the file's IDAT (the image a
/// viewer without APNG shows), the rest as fdAT, each with its fcTL.
pub struct ApngWriter<'a> {
    writer: ::png::Writer<&'a mut Vec<u8>>,
}

impl<'a> ApngWriter<'a> {
    /// A file of `frames` frames of `width` x `height`, looping forever, each
    /// shown for `1 / fps` s, written into `out`.
    pub fn new(
        out: &'a mut Vec<u8>,
        width: u32,
        height: u32,
        options: &PngOptions,
        frames: u32,
        fps: u16,
    ) -> Result<Self, EncodeError> {
        let mut encoder = super::frame::encoder(out, width, height, options);
        // The still's settings (`PngRows` reproduces the png crate's bytes
        // for exactly these).
        encoder.set_compression(::png::Compression::Fast);
        encoder.set_filter(::png::Filter::Sub);
        // Zero plays: forever.
        encoder.set_animated(frames, 0)?;
        encoder.set_frame_delay(1, fps)?;
        let writer = super::frame::write_header(encoder, options)?;
        Ok(ApngWriter { writer })
    }

    /// Appends the next frame's samples.
    pub fn write_frame(&mut self, samples: &[u8]) -> Result<(), EncodeError> {
        Ok(self.writer.write_image_data(samples)?)
    }

    /// Ends the file (its IEND); an error if frames are missing.
    pub fn finish(self) -> Result<(), EncodeError> {
        Ok(self.writer.finish()?)
    }
}
