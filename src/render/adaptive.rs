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
    // 0: settled; 1: refine this pixel; 2: refine it and its neighbours.
    let mut uncertain = vec![0u8; width * height];
    // Which surfaces the pixel's rays saw: bit 0 background, 1 object, 2 floor.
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
            for x in 0..width {
                let mut values = [[0.0f32; 4]; 4];
                let mut acc = [0.0; 4];
                let mut surfaces = [None; 4];
                for (i, [ox, oy]) in coarse.iter().enumerate() {
                    let ray = tracer.rays.ray(x as f64 + ox, y as f64 + oy);
                    let s = tracer.sample(&ray);
                    surfaces[i] = s.surface;
                    for c in 0..4 {
                        acc[c] += s.rgba[c];
                        values[i][c] = if c == 3 {
                            s.rgba[c] as f32
                        } else {
                            display(s.rgba[c], scale)
                        };
                    }
                }
                let mixed = surfaces.iter().any(|s| *s != surfaces[0]);
                masks[x] = surfaces.iter().fold(0u8, |m, s| {
                    m | match s {
                        None => 1,
                        Some(crate::geometry::Surface::Object) => 2,
                        Some(crate::geometry::Surface::Floor) => 4,
                    }
                });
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
                flags[x] = if mixed || f64::from(jump) > 16.0 * tolerance {
                    2
                } else {
                    u8::from(f64::from(twist) > tolerance)
                };
                row[x] = acc.map(|v| v * 0.25);
            }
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
            for x in 0..width {
                if flags[x] {
                    row[x] = tracer.pixel(x as u32, y as u32, &fine);
                }
            }
        });
    if cancelled() {
        return Err(Cancelled);
    }
    Ok(film)
}
