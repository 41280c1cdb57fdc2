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

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::shading::Real;
use super::{sample_pattern, Cancelled, Tracer};
use crate::film::Film;
use crate::lanes::{self, LaneKernel, Vector, MAX_LANES};
use crate::scene::Scene;

/// Display-space value of a linear premultiplied channel: exposure, clamp, sRGB
/// OETF in f32 (a decision aid only; it never reaches an output file).
fn display(linear: f64, scale: f64) -> f32 {
    let l = (linear * scale).clamp(0.0, 1.0) as f32;
    if l <= 0.003_130_8 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

/// What pass 1 decides for one pixel from its four coarse rays.
#[derive(Clone, Copy, Debug)]
struct Coarse {
    /// The mean of the four rays.
    mean: [f64; 4],
    /// 0: settled; 1: refine this pixel; 2: refine it and its neighbours.
    uncertain: u8,
    /// Which surfaces the rays saw (`SEEN_*` bits).
    seen: u8,
}

/// The pass-1 rule for one pixel's four rays, in pattern order.
fn classify(samples: [([f64; 4], u8); 4], tolerance: f64, scale: f64) -> Coarse {
    let mut values = [[0.0f32; 4]; 4];
    let mut acc = [0.0; 4];
    let mut seen = 0u8;
    for (i, (rgba, surface)) in samples.iter().enumerate() {
        seen |= surface;
        for c in 0..4 {
            acc[c] += rgba[c];
            values[i][c] = if c == 3 {
                rgba[c] as f32
            } else {
                display(rgba[c], scale)
            };
        }
    }
    let mixed = samples.iter().any(|s| s.1 != samples[0].1);
    let (mut jump, mut twist) = (0.0f32, 0.0f32);
    for c in 0..4 {
        let v = values.map(|s| s[c]);
        let (lo, hi) = v
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        jump = jump.max(hi - lo);
        // Pattern order: (¼,¼), (¾,¼), (¼,¾), (¾,¾).
        twist = twist.max((v[0] + v[3] - v[1] - v[2]).abs());
    }
    let uncertain = if mixed || f64::from(jump) > 16.0 * tolerance {
        2
    } else {
        u8::from(f64::from(twist) > tolerance)
    };
    Coarse {
        mean: acc.map(|v| v * 0.25),
        uncertain,
        seen,
    }
}

/// Pass 1 over one row: the four coarse rays of `N` neighbouring pixels at once.
struct CoarseRow<'a, T, F> {
    tracer: &'a Tracer<T>,
    y: u32,
    coarse: &'a [[f64; 2]],
    width: u32,
    decide: F,
}

impl<T: Real, F: FnMut(usize, [([f64; 4], u8); 4])> LaneKernel for CoarseRow<'_, T, F> {
    type Output = ();

    #[inline(always)]
    fn run<V: Vector>(mut self) {
        let py = f64::from(self.y);
        for x0 in (0..self.width).step_by(V::N) {
            let x = V::from_fn(|i| f64::from(x0 + i as u32));
            let rays: [_; 4] = std::array::from_fn(|k| {
                let [ox, oy] = self.coarse[k];
                let s = self.tracer.trace_lanes(x + V::splat(ox), V::splat(py + oy));
                let seen: [u8; MAX_LANES] =
                    std::array::from_fn(|i| if i < V::N { s.seen(i) } else { 0 });
                (s.rgba.map(V::to_array), seen)
            });
            for i in 0..V::N.min((self.width - x0) as usize) {
                let samples = rays.map(|(rgba, seen)| (rgba.map(|c| c[i]), seen[i]));
                (self.decide)(x0 as usize + i, samples);
            }
        }
    }
}

/// Pass 2 over one row: every flagged pixel with the full pattern, `N` rays at once.
struct RefineRow<'a, T> {
    tracer: &'a Tracer<T>,
    y: u32,
    fine: &'a [[f64; 2]],
    flags: &'a [bool],
    row: &'a mut [[f64; 4]],
}

impl<T: Real> LaneKernel for RefineRow<'_, T> {
    type Output = ();

    #[inline(always)]
    fn run<V: Vector>(self) {
        for (x, (out, &refine)) in self.row.iter_mut().zip(self.flags).enumerate() {
            if refine {
                *out = self.tracer.pixel_lanes::<V>(x as u32, self.y, self.fine);
            }
        }
    }
}

pub(super) fn run<T: Real>(
    tracer: &Tracer<T>,
    scene: &Scene,
    tolerance: f64,
    max: u32,
    cancel: Option<&AtomicBool>,
) -> Result<Film, Cancelled> {
    let (width, height) = (scene.width as usize, scene.height as usize);
    let coarse = sample_pattern(4);
    let fine = sample_pattern(max.max(4));
    let scale = scene.output.exposure.exp2();
    let cancelled = || cancel.is_some_and(|c| c.load(Ordering::Relaxed));

    let mut film = Film::filled(scene.width, scene.height, [0.0; 4]);
    let mut uncertain = vec![0u8; width * height];
    let mut seen = vec![0u8; width * height];
    film.pixels
        .par_chunks_mut(width)
        .zip(uncertain.par_chunks_mut(width))
        .zip(seen.par_chunks_mut(width))
        .enumerate()
        .for_each(|(y, ((row, flags), masks))| {
            if cancelled() {
                return;
            }
            let kernel = CoarseRow {
                tracer,
                y: y as u32,
                coarse: &coarse,
                width: scene.width,
                decide: |x: usize, samples| {
                    let pixel = classify(samples, tolerance, scale);
                    row[x] = pixel.mean;
                    flags[x] = pixel.uncertain;
                    masks[x] = pixel.seen;
                },
            };
            lanes::dispatch(tracer.isa, kernel);
        });
    if cancelled() {
        return Err(Cancelled);
    }

    // Refine flagged pixels, and every neighbour of a pixel flagged 2.
    let refine: Vec<bool> = (0..width * height)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % width, i / width);
            let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
            let (y0, y1) = (y.saturating_sub(1), (y + 1).min(height - 1));
            uncertain[i] > 0
                || (y0..=y1).any(|yy| {
                    (x0..=x1).any(|xx| {
                        let j = yy * width + xx;
                        uncertain[j] == 2 || seen[j] != seen[i]
                    })
                })
        })
        .collect();

    film.pixels
        .par_chunks_mut(width)
        .zip(refine.par_chunks(width))
        .enumerate()
        .for_each(|(y, (row, flags))| {
            if cancelled() {
                return;
            }
            let kernel = RefineRow {
                tracer,
                y: y as u32,
                fine: &fine,
                flags,
                row,
            };
            lanes::dispatch(tracer.isa, kernel);
        });
    if cancelled() {
        return Err(Cancelled);
    }
    Ok(film)
}
