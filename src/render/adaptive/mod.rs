//! `samples: "auto"`: spend rays only where a pixel needs them.
//!
//! Pass 1 takes a 2 x 2 stratified estimate of every pixel. The mean of a
//! symmetric 2 x 2 pattern integrates any linear gradient exactly, so a smooth
//! pixel needs nothing more, however steep its gradient. A pixel is refined when
//! - its four rays saw different surfaces (a silhouette, the floor's edge), or
//!   their display-space values jump by more than 16 x tolerance (a spot cone's
//!   edge, a highlight's core): these also refine their 8 neighbours, which
//!   catches a feature narrower than a pixel that only a neighbour's rays touched;
//! - a neighbour's rays saw another set of surfaces than its own: an edge runs
//!   between the two pixels' rays (the horizon between sample rows);
//! - or the twist `|v00 + v11 - v01 - v10|`, the part of the pixel a linear
//!   function cannot explain, exceeds the tolerance (curvature in a highlight).
//!
//! Refined pixels are re-rendered in pass 2 with the full `max`-ray pattern, so
//! they equal a fixed-`max` render of that pixel bit for bit.
//!
//! With [`Refinement::Graded`] (a library variant, for the chart) a refined
//! pixel takes the 4 x 4 grid first, unless it holds an edge: its own four
//! rays met two surfaces or jumped, or a neighbour's pass-1 value lies a jump
//! away (the 4 x 4 grid's outer rays are 1/8 pixel from the border, the 8 x 8
//! grid's 1/16: a sliver of an edge between the two is missed by 16 rays and
//! seen by 64). It keeps the 16-ray value (a fixed-16 render's, bit for bit)
//! unless that step is still uncertain: its 16 rays met more than one surface,
//! or one that none of the 3 x 3 pixels' pass-1 rays share, or its display
//! value moved by more than the tolerance from the four-ray mean. For a
//! smooth pixel the 2 x 2 and 4 x 4 grids are midpoint rules of spacing h and
//! h / 2, whose errors fall as h², so the 16-ray error is about a third of
//! that move. Edges and the uncertain take the full pattern. The cell-centre
//! grids 2 x 2, 4 x 4 and 8 x 8 share no point, so no ray is reused: a pixel
//! that goes on to 64 costs 84 rays.

mod display;
mod plan;
mod rows;

use std::ops::Range;
use std::sync::atomic::AtomicBool;

use rayon::prelude::*;

use super::shading::Real;
use super::tracer::Tracer;
use super::{cancelled, sample_pattern, Cancelled};
use crate::colour::view::Transform;
use crate::lanes;
use crate::scene::{Refinement, Scene};
use display::{display_change, display_table};
use plan::Windows;
use rows::{CoarseRow, RefineRow};

/// The pattern a pixel's value is the mean of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Taken {
    /// Pass 1's 2 x 2 grid.
    Coarse,
    /// The 4 x 4 grid (graded refinement only).
    Middle,
    /// The full `max`-ray pattern.
    Full,
}

/// Rays of the graded refinement's middle step (the 4 x 4 grid).
pub(super) const MIDDLE_RAYS: u32 = 16;

/// Pass 1's verdict on one pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum Refine {
    /// Four rays suffice.
    #[default]
    Settled,
    /// Re-render this pixel with the full pattern.
    Pixel,
    /// Re-render this pixel and its 8 neighbours (a feature may be narrower
    /// than a pixel and touch only a neighbour's rays).
    Neighbourhood,
}

/// Rows `rows` of the film, and the pattern each of their pixels took.
///
/// A pixel's verdict reads its 8 neighbours' pass-1 results, so pass 1 runs
/// over `rows` and one row beyond each end (within the image); those extra
/// rows' means are dropped.
pub(super) fn run<T: Real>(
    tracer: &Tracer<T>,
    scene: &Scene,
    rows: Range<usize>,
    tolerance: f64,
    max: u32,
    refinement: Refinement,
    cancel: Option<&AtomicBool>,
) -> Result<(Vec<[f64; 4]>, Vec<Taken>), Cancelled> {
    let mut band = PassOne::new(scene, rows);
    band.render(tracer, tolerance, cancel)?;
    // With `max` at most 16 there is no step between coarse and full.
    let graded = refinement == Refinement::Graded && max > MIDDLE_RAYS;
    let mut taken = band.plan(graded, tolerance, tracer.display_scale, tracer.display_view);
    band.refine(tracer, &mut taken, tolerance, max, cancel)?;
    // The pattern of each pixel: what the AOV layers must sample too.
    Ok((band.pixels, taken))
}

/// A band's pass 1: the coarse means of its rows (and of one row beyond
/// each end, within the image), and each seen pixel's verdict and surfaces.
struct PassOne {
    width: usize,
    /// The band's rows of the image.
    rows: Range<usize>,
    /// `rows` and the rows beyond them that pass 1 looks at.
    seen_rows: Range<usize>,
    /// The band's means (pass 1), then its pixels (pass 2).
    pixels: Vec<[f64; 4]>,
    /// The means of the row above the band and of the row below it.
    above: Vec<[f64; 4]>,
    below: Vec<[f64; 4]>,
    /// Per seen pixel: what pass 1 decided, and the surfaces its rays met.
    refine: Vec<Refine>,
    seen: Vec<u8>,
}

impl PassOne {
    fn new(scene: &Scene, rows: Range<usize>) -> PassOne {
        let (width, height) = (scene.width as usize, scene.height as usize);
        let seen_rows = rows.start.saturating_sub(1)..(rows.end + 1).min(height);
        PassOne {
            width,
            pixels: vec![[0.0; 4]; width * rows.len()],
            above: vec![[0.0; 4]; width],
            below: vec![[0.0; 4]; width],
            refine: vec![Refine::Settled; width * seen_rows.len()],
            seen: vec![0u8; width * seen_rows.len()],
            rows,
            seen_rows,
        }
    }

    /// Pass 1 over the seen rows: the band's means straight into its pixels,
    /// the rows beyond it into the scratch rows.
    fn render<T: Real>(
        &mut self,
        tracer: &Tracer<T>,
        tolerance: f64,
        cancel: Option<&AtomicBool>,
    ) -> Result<(), Cancelled> {
        let (width, seen_rows) = (self.width, self.seen_rows.clone());
        let coarse = sample_pattern(4);
        let mut means: Vec<&mut [[f64; 4]]> = Vec::with_capacity(seen_rows.len());
        if seen_rows.start < self.rows.start {
            means.push(&mut self.above);
        }
        means.extend(self.pixels.chunks_mut(width.max(1)));
        if seen_rows.end > self.rows.end {
            means.push(&mut self.below);
        }
        means
            .into_par_iter()
            .zip(self.refine.par_chunks_mut(width))
            .zip(self.seen.par_chunks_mut(width))
            .enumerate()
            .for_each(|(i, ((row, refine), seen))| {
                if cancelled(cancel).is_err() {
                    return;
                }
                let kernel = CoarseRow {
                    tracer,
                    y: (seen_rows.start + i) as u32,
                    coarse: &coarse,
                    tolerance,
                    scale: tracer.display_scale,
                    table: display_table(),
                    row,
                    refine,
                    seen,
                };
                lanes::dispatch(tracer.isa, kernel);
            });
        cancelled(cancel)
    }

    /// The pass-1 means of seen row `yy` (0 is the first seen row).
    fn mean_row(&self, yy: usize) -> &[[f64; 4]] {
        let image_y = self.seen_rows.start + yy;
        if image_y < self.rows.start {
            &self.above
        } else if image_y >= self.rows.end {
            &self.below
        } else {
            &self.pixels[(image_y - self.rows.start) * self.width..][..self.width]
        }
    }

    /// Whether graded pixel `x` of seen row `y` holds an edge: its own rays
    /// met two surfaces or jumped, or a neighbour's pass-1 value lies a jump
    /// away.
    fn holds_edge(&self, x: usize, y: usize, tolerance: f64, scale: f64, view: Transform) -> bool {
        let width = self.width;
        if self.refine[y * width + x] == Refine::Neighbourhood {
            return true;
        }
        let table = display_table();
        let own = &self.mean_row(y)[x];
        let last = self.seen_rows.len() - 1;
        let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
        (y.saturating_sub(1)..=(y + 1).min(last)).any(|yy| {
            self.mean_row(yy)[x0..=x1]
                .iter()
                .any(|m| display_change(table, own, m, scale, view) > 16.0 * tolerance)
        })
    }

    /// The plan: which pattern each of the band's pixels takes (see the
    /// module's documentation).
    fn plan(&self, graded: bool, tolerance: f64, scale: f64, view: Transform) -> Vec<Taken> {
        let width = self.width;
        let windows = Windows::new(&self.refine, &self.seen, width);
        let mut taken = vec![Taken::Coarse; width * self.rows.len()];
        taken
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(band_y, taken)| {
                let y = self.rows.start + band_y - self.seen_rows.start;
                windows.rerender_row(&self.refine[y * width..][..width], y, taken);
                if graded {
                    for (x, taken) in taken.iter_mut().enumerate() {
                        if *taken == Taken::Full && !self.holds_edge(x, y, tolerance, scale, view) {
                            *taken = Taken::Middle;
                        }
                    }
                }
            });
        taken
    }

    /// Pass 2: the band's pixels that the plan refines, rendered again with
    /// their pattern over the pass-1 means.
    fn refine<T: Real>(
        &mut self,
        tracer: &Tracer<T>,
        taken: &mut [Taken],
        tolerance: f64,
        max: u32,
        cancel: Option<&AtomicBool>,
    ) -> Result<(), Cancelled> {
        let (width, rows, seen_rows) = (self.width, self.rows.clone(), self.seen_rows.clone());
        let last = seen_rows.len() - 1;
        let middle = sample_pattern(MIDDLE_RAYS);
        let fine = sample_pattern(max.max(4));
        let seen = &self.seen;
        self.pixels
            .par_chunks_mut(width)
            .zip(taken.par_chunks_mut(width))
            .enumerate()
            .for_each(|(band_y, (row, taken))| {
                if cancelled(cancel).is_err() {
                    return;
                }
                let y = rows.start + band_y - seen_rows.start;
                let seen_row = |yy: usize| &seen[yy * width..(yy + 1) * width];
                let kernel = RefineRow {
                    tracer,
                    y: (rows.start + band_y) as u32,
                    middle: &middle,
                    fine: &fine,
                    tolerance,
                    scale: tracer.display_scale,
                    table: display_table(),
                    seen: [
                        seen_row(y.saturating_sub(1)),
                        seen_row(y),
                        seen_row((y + 1).min(last)),
                    ],
                    row,
                    taken,
                };
                lanes::dispatch(tracer.isa, kernel);
            });
        cancelled(cancel)
    }
}

#[cfg(test)]
mod tests {
    use super::display::display;
    use super::*;
    use crate::colour::srgb_encode;
    use crate::render::tracer::{SEEN_BACKGROUND, SEEN_FLOOR, SEEN_OBJECT};

    /// The nine comparisons per pixel the windows replace, as they were
    /// written: re-render a pixel that is not settled, or whose 3 x 3 window
    /// (clipped to the image) holds one that asks for its neighbourhood or
    /// saw another set of surfaces.
    fn rerender_by_comparisons(
        refine: &[Refine],
        seen: &[u8],
        width: usize,
        y: usize,
    ) -> Vec<bool> {
        let last = seen.len() / width - 1;
        let (y0, y1) = (y.saturating_sub(1), (y + 1).min(last));
        (0..width)
            .map(|x| {
                let i = y * width + x;
                let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
                let mut needed = refine[i] != Refine::Settled;
                for yy in y0..=y1 {
                    for j in yy * width + x0..=yy * width + x1 {
                        needed |= (refine[j] == Refine::Neighbourhood) | (seen[j] != seen[i]);
                    }
                }
                needed
            })
            .collect()
    }

    #[test]
    fn the_windows_plan_what_nine_comparisons_do() {
        // A small xorshift: sparse verdicts and runs of one surface set, as
        // pass 1 gives, and dense noise.
        let mut rng = crate::test_rng::XorShift::new(0x9E37_79B9_7F4A_7C15);
        let mut next = move || rng.next_u64();
        let (mut planned, mut pixels) = (0, 0);
        for (width, height) in [(1, 1), (1, 9), (9, 1), (2, 2), (7, 5), (33, 17), (64, 3)] {
            for density in [2u64, 8, 64] {
                let n = width * height;
                let refine: Vec<Refine> = (0..n)
                    .map(|_| match next() % (density * 2) {
                        0 => Refine::Neighbourhood,
                        1 => Refine::Pixel,
                        _ => Refine::Settled,
                    })
                    .collect();
                let mut set = SEEN_OBJECT;
                let seen: Vec<u8> = (0..n)
                    .map(|_| {
                        if next() % density == 0 {
                            set = [
                                SEEN_BACKGROUND,
                                SEEN_OBJECT,
                                SEEN_FLOOR,
                                SEEN_OBJECT | SEEN_FLOOR,
                            ][(next() % 4) as usize];
                        }
                        set
                    })
                    .collect();
                let windows = Windows::new(&refine, &seen, width);
                for y in 0..height {
                    let mut out = vec![Taken::Middle; width];
                    windows.rerender_row(&refine[y * width..][..width], y, &mut out);
                    let expected = rerender_by_comparisons(&refine, &seen, width, y);
                    let got: Vec<bool> = out.iter().map(|&t| t == Taken::Full).collect();
                    assert_eq!(got, expected, "{width} x {height}, 1/{density}, row {y}");
                    assert!(out.iter().all(|&t| t != Taken::Middle));
                    planned += got.iter().filter(|&&b| b).count();
                    pixels += width;
                }
            }
        }
        // Both outcomes were exercised.
        assert!(0 < planned && planned < pixels, "{planned} of {pixels}");
    }

    #[test]
    fn the_display_table_is_within_3e_6_of_the_oetf() {
        let mut worst = 0.0f64;
        for k in 0..=200_000u32 {
            let l = f64::from(k) / 200_000.0;
            let l = l * l; // dense near 0, where the curve bends most
            let exact = srgb_encode(f64::from(l as f32));
            worst = worst.max((f64::from(display(display_table(), l, 1.0)) - exact).abs());
        }
        assert!(worst < 3e-6, "{worst:e}");
        let t = display_table();
        assert_eq!(display(t, 2.0, 1.0), 1.0);
        assert_eq!(display(t, -1.0, 1.0), 0.0);
        assert_eq!(display(t, 0.25, 4.0), 1.0);
    }
}
