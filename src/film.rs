//! The rendered image: the only type the renderer and the encoders share.
//!
//! Values are f64, as the model computed them: the f32 (or f16) rounding of the
//! EXR and the quantisation of the PNG then each happen once, from the exact mean,
//! so a coverage of exactly 0.9 quantises as 0.9 and not as f32's 0.8999999762.

use std::mem::MaybeUninit;

use rayon::prelude::*;

/// Linear Rec.709 RGBA, premultiplied by coverage, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels; every value is finite, >= 0 and at most f32::MAX;
    /// alpha is in [0, 1].
    pub pixels: Vec<[f64; 4]>,
}

impl Film {
    /// A film of the given size filled with `value`.
    pub fn filled(width: u32, height: u32, value: [f64; 4]) -> Film {
        Film {
            width,
            height,
            pixels: vec![value; width as usize * height as usize],
        }
    }

    /// The pixel at column `x`, row `y` (row 0 at the top); `None` outside
    /// the film.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[f64; 4]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.pixels
            .get(y as usize * self.width as usize + x as usize)
            .copied()
    }
}

/// One pixel of the AOV layers (contract 6.3), linear, in the scene's
/// Rec.709 primaries: plain means over the pixel's samples (a sample that hits
/// nothing adds 0), except `depth`, the mean over the samples that hit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LayerPixel {
    /// `ka Ia`.
    pub ambient: [f64; 3],
    /// The lights' diffuse terms, attenuated and shadowed.
    pub diffuse: [f64; 3],
    /// The lights' specular terms, attenuated and shadowed.
    pub specular: [f64; 3],
    /// The unit world-space shading normal.
    pub normal: [f64; 3],
    /// `(P - eye) . forward`, world units; `+inf` where no sample hit.
    pub depth: f64,
}

/// The AOV layers of a film, row-major, top row first, the film's size.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerFilm {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels; every value finite except a missed `depth`.
    pub pixels: Vec<LayerPixel>,
}

/// Appends the values of one row, left to right, into memory that was never
/// initialised (see [`par_rows`]).
pub struct RowWriter<'a, T> {
    slots: &'a mut [MaybeUninit<T>],
    written: usize,
}

impl<T> RowWriter<'_, T> {
    /// Writes the next value of the row; past the row's end, nothing.
    #[inline(always)]
    pub fn push(&mut self, value: T) {
        if let Some(slot) = self.slots.get_mut(self.written) {
            slot.write(value);
            self.written += 1;
        }
    }
}

/// A row-major `width * height` buffer whose rows `row(y, writer)` writes in
/// parallel, or `None` if any row was left short (a cancelled render).
///
/// Why not `vec![T::default(); n]`: that fill runs on one thread before the
/// row workers start, and for the 104-byte layer pixels of a 512² render it
/// was a fifth of the whole layered render (a serial 27 MB memset). Here each
/// page is first touched by the worker that writes it.
pub fn par_rows<T: Copy + Send>(
    width: usize,
    height: usize,
    row: impl Fn(usize, &mut RowWriter<'_, T>) + Sync,
) -> Option<Vec<T>> {
    let mut nothing = vec![(); width * height];
    par_rows_beside(width, height, &mut nothing, |y, _, writer| row(y, writer))
}

/// [`par_rows`], each row's closure also given the same row of `beside` (a
/// `width * height` row-major buffer written in the same pass).
pub fn par_rows_beside<T: Copy + Send, U: Send>(
    width: usize,
    height: usize,
    beside: &mut [U],
    row: impl Fn(usize, &mut [U], &mut RowWriter<'_, T>) + Sync,
) -> Option<Vec<T>> {
    let len = width * height;
    let mut buffer = Vec::with_capacity(len);
    let width = width.max(1);
    let complete = buffer.spare_capacity_mut()[..len]
        .par_chunks_mut(width)
        .zip(beside.par_chunks_mut(width))
        .enumerate()
        .map(|(y, (slots, beside))| {
            let mut writer = RowWriter { slots, written: 0 };
            row(y, beside, &mut writer);
            writer.written == writer.slots.len()
        })
        // Every complete row counted: `zip` stops at the shorter buffer, so
        // a `beside` with fewer rows fails the count too.
        .filter(|&complete| complete)
        .count()
        == len / width;
    if !complete {
        // `T: Copy`: what was written needs no drop.
        return None;
    }
    // SAFETY: `len / width` rows each had every slot written (`written`
    // counts slots written in order and equals the row's length); the rows
    // tile `0..len` exactly (`len` is a multiple of `width`, or 0), and
    // `len <= capacity`.
    unsafe { buffer.set_len(len) };
    Some(buffer)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn par_rows_gives_every_row_in_place() {
        let rows = par_rows(7, 5, |y, row| {
            for x in 0..7 {
                row.push((x, y));
            }
        });
        let expected: Vec<_> = (0..5).flat_map(|y| (0..7).map(move |x| (x, y))).collect();
        assert_eq!(rows, Some(expected));
    }

    #[test]
    fn a_short_row_gives_no_buffer() {
        assert_eq!(
            par_rows(4, 3, |y, row| {
                for x in 0..(if y == 1 { 3 } else { 4 }) {
                    row.push(x);
                }
            }),
            None
        );
        // A push past the row's end is dropped, the row still complete.
        let rows = par_rows(2, 2, |_, row| (0..3).for_each(|x| row.push(x)));
        assert_eq!(rows, Some(vec![0, 1, 0, 1]));
        // `beside` with fewer rows than the buffer: refused.
        let mut short = vec![0u8; 2];
        assert_eq!(
            par_rows_beside(2, 2, &mut short, |_, _, row| (0..2)
                .for_each(|x| row.push(x))),
            None
        );
        assert_eq!(par_rows::<u8>(0, 3, |_, _| {}), Some(vec![]));
    }
}
