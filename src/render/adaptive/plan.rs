//! The plan between the passes: which pixels pass 1's verdicts send to be
//! rendered again (a verdict of `Neighbourhood` reaches the 8 around it),
//! nine comparisons a pixel made a few word operations.

use rayon::prelude::*;

use super::{Refine, Taken};

/// Pass 1's verdicts and surface sets over each pixel's 3 x 3 window.
///
/// A pixel is re-rendered when it is not settled, or any pixel of its window
/// asks for its neighbourhood or saw another set of surfaces. The pixel is in
/// its own window, so "a neighbour saw another set" is "the window's least
/// and greatest sets differ"; each is a pass along each row (here), then one
/// down three rows ([`Windows::rerender_row`]): a few byte operations per
/// pixel instead of nine comparisons (which took a sixth of an adaptive
/// render). At the image's edges the window is what lies inside.
pub(super) struct Windows {
    pub(super) width: usize,
    /// Per pixel, over it and its left and right neighbours: the least and
    /// greatest `SEEN_*` sets, and 1 where one asks for its neighbourhood.
    pub(super) least: Vec<u8>,
    pub(super) most: Vec<u8>,
    pub(super) asks: Vec<u8>,
}

impl Windows {
    /// The row windows of pass 1's `refine` and `seen` (rows of `width`).
    pub(super) fn new(refine: &[Refine], seen: &[u8], width: usize) -> Self {
        let width = width.max(1);
        let mut windows = Windows {
            width,
            least: vec![0; seen.len()],
            most: vec![0; seen.len()],
            asks: vec![0; seen.len()],
        };
        windows
            .least
            .par_chunks_mut(width)
            .zip(windows.most.par_chunks_mut(width))
            .zip(windows.asks.par_chunks_mut(width))
            .zip(refine.par_chunks(width).zip(seen.par_chunks(width)))
            .for_each(|(((least, most), asks), (refine, seen))| {
                across(seen, least, |s| s, u8::min);
                across(seen, most, |s| s, u8::max);
                across(
                    refine,
                    asks,
                    |r| u8::from(r == Refine::Neighbourhood),
                    |a, b| a | b,
                );
            });
        windows
    }

    /// Rows `y - 1`, `y` and `y + 1` of `v`, an edge row standing in for a
    /// missing one.
    pub(super) fn three<'v>(&self, v: &'v [u8], y: usize) -> [&'v [u8]; 3] {
        let (width, last) = (self.width, v.len() / self.width - 1);
        [y.saturating_sub(1), y, (y + 1).min(last)].map(|r| &v[r * width..][..width])
    }

    /// Row `y`'s plan before grading: [`Taken::Full`] where the pixel is
    /// re-rendered, else [`Taken::Coarse`] (`refine` is row `y` of pass 1's
    /// verdicts; `out` as long).
    pub(super) fn rerender_row(&self, refine: &[Refine], y: usize, out: &mut [Taken]) {
        let [l0, l1, l2] = self.three(&self.least, y);
        let [m0, m1, m2] = self.three(&self.most, y);
        let [a0, a1, a2] = self.three(&self.asks, y);
        let n = out.len().min(refine.len()).min(self.width);
        for x in 0..n {
            let needed = (refine[x] != Refine::Settled)
                | ((a0[x] | a1[x] | a2[x]) != 0)
                | (l0[x].min(l1[x]).min(l2[x]) != m0[x].max(m1[x]).max(m2[x]));
            out[x] = if needed { Taken::Full } else { Taken::Coarse };
        }
    }
}

/// `out[x] = f(v[x - 1], v[x], v[x + 1])` of `key`s, the ends taking
/// themselves for the missing neighbour (`f` is idempotent: min, max, or).
/// Three shifted slices, so that the loop vectorises.
#[inline(always)]
fn across<T: Copy>(v: &[T], out: &mut [u8], key: impl Fn(T) -> u8, f: impl Fn(u8, u8) -> u8) {
    let n = v.len().min(out.len());
    match n {
        0 => {}
        1 => out[0] = key(v[0]),
        _ => {
            out[0] = f(key(v[0]), key(v[1]));
            out[n - 1] = f(key(v[n - 2]), key(v[n - 1]));
            for (((o, &l), &c), &r) in out[1..n - 1]
                .iter_mut()
                .zip(&v[..n - 2])
                .zip(&v[1..n - 1])
                .zip(&v[2..n])
            {
                *o = f(f(key(l), key(c)), key(r));
            }
        }
    }
}
