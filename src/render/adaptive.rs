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

use std::ops::Range;
use std::sync::atomic::AtomicBool;
use std::sync::OnceLock;

use rayon::prelude::*;

use super::shading::Real;
use super::{cancelled, sample_pattern, Cancelled, Tracer};
use crate::colour::srgb_encode;
use crate::lanes::{self, LaneKernel, Vector, MAX_LANES};
use crate::scene::Scene;

/// Display-space value of a linear premultiplied channel: exposure, clamp, sRGB
/// OETF (a decision aid only; it never reaches an output file).
///
/// The OETF is tabulated at the 2^16-pattern steps of `l`'s f32 bits and
/// interpolated linearly in the low 16 bits, which within a binade is linear
/// in `l`: off the exact f64 OETF by under 3e-6 (a test holds it to that),
/// under a thousandth of the default tolerance, for a table lookup instead of
/// a `powf` per channel (which took a quarter of an adaptive render).
fn display(table: &[f32], linear: f64, scale: f64) -> f32 {
    let l = (linear * scale).clamp(0.0, 1.0) as f32;
    let bits = l.to_bits();
    let i = (bits >> 16) as usize;
    let frac = (bits & 0xFFFF) as f32 * (1.0 / 65536.0);
    match (table.get(i), table.get(i + 1)) {
        (Some(&lo), Some(&hi)) => lo + (hi - lo) * frac,
        // l <= 1, so i + 1 is within the table; keep the exact value otherwise.
        _ => srgb_encode(f64::from(l)) as f32,
    }
}

/// The OETF at every f32 whose low 16 bits are zero, from 0 to just past 1.
fn display_table() -> &'static [f32] {
    static TABLE: OnceLock<Vec<f32>> = OnceLock::new();
    TABLE.get_or_init(|| {
        (0..=(1f32.to_bits() >> 16) + 1)
            .map(|i| srgb_encode(f64::from(f32::from_bits(i << 16))) as f32)
            .collect()
    })
}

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

/// What pass 1 decides for one pixel from its four coarse rays.
#[derive(Clone, Copy, Debug)]
struct Coarse {
    /// The mean of the four rays.
    mean: [f64; 4],
    /// Whether and how far to refine.
    refine: Refine,
    /// Which surfaces the rays saw (`SEEN_*` bits).
    seen: u8,
}

/// The pass-1 rule for one pixel's four rays, in pattern order. Inlined into
/// the lane kernel, so the rays' values pass in registers.
#[inline(always)]
fn classify(samples: [([f64; 4], u8); 4], tolerance: f64, scale: f64, table: &[f32]) -> Coarse {
    let mut acc = [0.0; 4];
    let mut seen = 0u8;
    for (rgba, surface) in &samples {
        seen |= surface;
        for c in 0..4 {
            acc[c] += rgba[c];
        }
    }
    let mean = acc.map(|v| v * 0.25);
    let first = samples[0];
    let mixed = samples[1..].iter().fold(false, |m, s| m | (s.1 != first.1));
    if mixed {
        return Coarse {
            mean,
            refine: Refine::Neighbourhood,
            seen,
        };
    }
    // Four identical rays (background, flat colour): no jump and no twist.
    if samples[1..].iter().all(|s| s.0 == first.0) {
        return Coarse {
            mean,
            refine: Refine::Settled,
            seen,
        };
    }
    let mut values = [[0.0f32; 4]; 4];
    for (v, (rgba, _)) in values.iter_mut().zip(&samples) {
        *v = [
            display(table, rgba[0], scale),
            display(table, rgba[1], scale),
            display(table, rgba[2], scale),
            rgba[3] as f32,
        ];
    }
    let (mut jump, mut twist) = (0.0f32, 0.0f32);
    for c in 0..4 {
        let [v0, v1, v2, v3] = values;
        let v = [v0[c], v1[c], v2[c], v3[c]];
        let (lo, hi) = (
            v[0].min(v[1]).min(v[2].min(v[3])),
            v[0].max(v[1]).max(v[2].max(v[3])),
        );
        jump = jump.max(hi - lo);
        // Pattern order: (¼,¼), (¾,¼), (¼,¾), (¾,¾).
        twist = twist.max((v[0] + v[3] - v[1] - v[2]).abs());
    }
    let refine = if f64::from(jump) > 16.0 * tolerance {
        Refine::Neighbourhood
    } else if f64::from(twist) > tolerance {
        Refine::Pixel
    } else {
        Refine::Settled
    };
    Coarse { mean, refine, seen }
}

/// Pass 1 over one row: the four coarse rays of a vector of neighbouring
/// pixels at once, then the decision for each pixel.
struct CoarseRow<'a, T> {
    tracer: &'a Tracer<T>,
    y: u32,
    coarse: &'a [[f64; 2]],
    tolerance: f64,
    scale: f64,
    /// [`display_table`], fetched once per row.
    table: &'a [f32],
    /// The row's means, verdicts and surface sets (see [`Coarse`]).
    row: &'a mut [[f64; 4]],
    refine: &'a mut [Refine],
    seen: &'a mut [u8],
}

impl<T: Real> LaneKernel for CoarseRow<'_, T> {
    type Output = ();

    #[inline(always)]
    fn run<V: Vector>(self) {
        let py = f64::from(self.y);
        let width = self.row.len();
        for x0 in (0..width).step_by(V::N) {
            let x = V::from_fn(|i| (x0 + i) as f64);
            let mut rays = [([[0.0; MAX_LANES]; 4], [0u8; MAX_LANES]); 4];
            for (ray, &[ox, oy]) in rays.iter_mut().zip(self.coarse) {
                let s = self.tracer.trace_lanes(x + V::splat(ox), V::splat(py + oy));
                let [r, g, b, a] = s.rgba;
                ray.0 = [r.to_array(), g.to_array(), b.to_array(), a.to_array()];
                for (i, seen) in ray.1.iter_mut().enumerate().take(V::N) {
                    *seen = s.seen(i);
                }
            }
            for i in 0..V::N.min(width - x0) {
                let sample = |k: usize| {
                    let (rgba, seen) = &rays[k];
                    ([rgba[0][i], rgba[1][i], rgba[2][i], rgba[3][i]], seen[i])
                };
                let pixel = classify(
                    [sample(0), sample(1), sample(2), sample(3)],
                    self.tolerance,
                    self.scale,
                    self.table,
                );
                self.row[x0 + i] = pixel.mean;
                self.refine[x0 + i] = pixel.refine;
                self.seen[x0 + i] = pixel.seen;
            }
        }
    }
}

/// Pass 2 over one row: every pixel to re-render with the full pattern, `N`
/// rays at once.
struct RefineRow<'a, T> {
    tracer: &'a Tracer<T>,
    y: u32,
    fine: &'a [[f64; 2]],
    rerender: &'a [bool],
    row: &'a mut [[f64; 4]],
}

impl<T: Real> LaneKernel for RefineRow<'_, T> {
    type Output = ();

    #[inline(always)]
    fn run<V: Vector>(self) {
        for (x, (out, &again)) in self.row.iter_mut().zip(self.rerender).enumerate() {
            if again {
                *out = self.tracer.pixel_lanes::<V>(x as u32, self.y, self.fine);
            }
        }
    }
}

/// Rows `rows` of the film, and which of their pixels took the full pattern.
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
    cancel: Option<&AtomicBool>,
) -> Result<(Vec<[f64; 4]>, Vec<bool>), Cancelled> {
    let (width, height) = (scene.width as usize, scene.height as usize);
    let coarse = sample_pattern(4);
    let fine = sample_pattern(max.max(4));
    let scale = tracer.display_scale;

    // Pass 1 over `seen_rows`: the band's means straight into its pixels,
    // the rows beyond it into scratch rows.
    let seen_rows = rows.start.saturating_sub(1)..(rows.end + 1).min(height);
    let mut pixels = vec![[0.0; 4]; width * rows.len()];
    let (mut above, mut below) = (vec![[0.0; 4]; width], vec![[0.0; 4]; width]);
    let mut means: Vec<&mut [[f64; 4]]> = Vec::with_capacity(seen_rows.len());
    if seen_rows.start < rows.start {
        means.push(&mut above);
    }
    means.extend(pixels.chunks_mut(width.max(1)));
    if seen_rows.end > rows.end {
        means.push(&mut below);
    }
    let mut refine = vec![Refine::Settled; width * seen_rows.len()];
    let mut seen = vec![0u8; width * seen_rows.len()];
    means
        .into_par_iter()
        .zip(refine.par_chunks_mut(width))
        .zip(seen.par_chunks_mut(width))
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
                scale,
                table: display_table(),
                row,
                refine,
                seen,
            };
            lanes::dispatch(tracer.isa, kernel);
        });
    cancelled(cancel)?;

    // Re-render every pixel not settled, and every neighbour of a pixel that
    // asks for its neighbourhood or saw another set of surfaces (rows are
    // indexed within `seen_rows`).
    let mut rerender = vec![false; width * rows.len()];
    let last = seen_rows.len() - 1;
    rerender
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(band_y, row)| {
            let y = rows.start + band_y - seen_rows.start;
            let (y0, y1) = (y.saturating_sub(1), (y + 1).min(last));
            for (x, again) in row.iter_mut().enumerate() {
                let i = y * width + x;
                let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
                let mut needed = refine[i] != Refine::Settled;
                for yy in y0..=y1 {
                    for j in yy * width + x0..=yy * width + x1 {
                        needed |= (refine[j] == Refine::Neighbourhood) | (seen[j] != seen[i]);
                    }
                }
                *again = needed;
            }
        });

    pixels
        .par_chunks_mut(width)
        .zip(rerender.par_chunks(width))
        .enumerate()
        .for_each(|(band_y, (row, rerender))| {
            if cancelled(cancel).is_err() {
                return;
            }
            let kernel = RefineRow {
                tracer,
                y: (rows.start + band_y) as u32,
                fine: &fine,
                rerender,
                row,
            };
            lanes::dispatch(tracer.isa, kernel);
        });
    cancelled(cancel)?;
    // Which pixels took the full pattern: what the AOV layers must sample too.
    Ok((pixels, rerender))
}

#[cfg(test)]
mod tests {
    use super::*;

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
