//! `samples: "auto"`: spend rays only where a pixel needs them.
//!
//! Pass 1 takes a 2 x 2 stratified estimate of every pixel. A pixel is uncertain
//! when its four rays saw different surfaces (a silhouette, the floor's edge) or
//! their display-space values spread by more than the tolerance (a highlight or
//! a steep gradient). Uncertain pixels and their 8 neighbours, which catches a
//! feature narrower than a pixel that only a neighbour's rays touched, are
//! re-rendered in pass 2 with the full `max`-ray pattern.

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
    let mut uncertain = vec![false; width * height];
    film.pixels
        .par_chunks_mut(width)
        .zip(uncertain.par_chunks_mut(width))
        .enumerate()
        .for_each(|(y, (row, flags))| {
            if cancelled() {
                return;
            }
            for x in 0..width {
                let mut acc = [0.0; 4];
                let (mut lo, mut hi) = ([f32::MAX; 4], [f32::MIN; 4]);
                let mut first_surface = None;
                let mut mixed = false;
                for (i, [ox, oy]) in coarse.iter().enumerate() {
                    let ray = tracer.rays.ray(x as f64 + ox, y as f64 + oy);
                    let s = tracer.sample(&ray);
                    if i == 0 {
                        first_surface = Some(s.surface);
                    } else if first_surface != Some(s.surface) {
                        mixed = true;
                    }
                    for c in 0..4 {
                        acc[c] += s.rgba[c];
                        let v = if c == 3 {
                            s.rgba[c] as f32
                        } else {
                            display(s.rgba[c], scale)
                        };
                        lo[c] = lo[c].min(v);
                        hi[c] = hi[c].max(v);
                    }
                }
                let spread = (0..4).map(|c| hi[c] - lo[c]).fold(0.0f32, f32::max);
                flags[x] = mixed || f64::from(spread) > tolerance;
                row[x] = acc.map(|v| v * 0.25);
            }
        });
    if cancelled() {
        return Err(Cancelled);
    }

    // Dilate by one pixel in each direction.
    let refine: Vec<bool> = (0..width * height)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % width, i / width);
            let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
            let (y0, y1) = (y.saturating_sub(1), (y + 1).min(height - 1));
            (y0..=y1).any(|yy| (x0..=x1).any(|xx| uncertain[yy * width + xx]))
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
