//! AOV layers (contract 6.3): the lighting model's terms apart, the shading
//! normal and the depth, averaged over exactly the samples of the beauty
//! (the fixed pattern, or for adaptive sampling each pixel's coarse or full
//! pattern as the beauty took it), so that per pixel, within the file's
//! rounding, `R = ambient.R + diffuse.R + specular.R + mean(miss ? bg : 0)`.
//!
//! Layers are shaded in f64 whatever the chart variant, with the beauty's
//! shadow tests.

use std::ops::Range;
use std::sync::atomic::AtomicBool;

use glam::DVec3;

use super::adaptive::{Taken, MIDDLE_RAYS};
use super::sampling::{self, Sampling};
use super::shading::{to_film, NoShadows, Terms};
use super::{cancelled, sample_pattern, Cancelled, RenderOptions, Seen, Tracer};
use crate::film::{par_rows, par_rows_beside, Film, LayerFilm, LayerPixel, RowWriter};
use crate::lanes::{self, LaneKernel, Vector, VectorMask};
use crate::scene::Scene;

/// Renders the beauty and its layers over the same samples.
pub fn render_with_layers(
    scene: &Scene,
    options: &RenderOptions,
) -> Result<(Film, LayerFilm), Cancelled> {
    let mut whole = None;
    super::render_bands(
        scene,
        options,
        super::Passes::WithLayers,
        scene.height as usize,
        |band| {
            whole = Some((band.film, band.layers.ok_or(Cancelled)?));
            Ok::<_, Cancelled>(())
        },
    )?;
    whole.ok_or(Cancelled)
}

/// Rows `rows` of the beauty and of its layers (see [`super::render_bands`]).
pub(super) fn band(
    tracer: &Tracer<f64>,
    scene: &Scene,
    sampling: &Sampling,
    rows: Range<usize>,
    cancel: Option<&AtomicBool>,
) -> Result<(Vec<[f64; 4]>, Vec<LayerPixel>), Cancelled> {
    if let Sampling::Fixed(offsets) = sampling {
        return fixed(tracer, scene, rows, offsets, cancel);
    }
    let first = rows.start;
    let (beauty, taken) = sampling::band_rows(tracer, scene, sampling, rows.clone(), cancel)?;
    let max = scene.samples.max_per_pixel();
    let patterns = Patterns {
        coarse: sample_pattern(4),
        middle: sample_pattern(MIDDLE_RAYS),
        full: sample_pattern(max.max(4)),
    };
    let width = scene.width as usize;
    // Adaptive sampling always says which pattern each pixel took.
    let taken = taken.unwrap_or_else(|| vec![Taken::Coarse; width * rows.len()]);
    let forward = scene.camera.forward;
    let pixels = par_rows(width, rows.len(), |band_y, row| {
        if cancelled(cancel).is_err() {
            return;
        }
        let kernel = LayerRow {
            tracer,
            forward,
            y: (first + band_y) as u32,
            patterns: &patterns,
            taken: &taken[band_y * width..(band_y + 1) * width],
            row,
            width,
        };
        lanes::dispatch(tracer.isa, kernel);
    });
    cancelled(cancel)?;
    Ok((beauty, pixels.ok_or(Cancelled)?))
}

/// Fixed sampling: the beauty and its layers in one pass, `N` neighbouring
/// pixels at a time; the beauty is summed as the plain fixed pass sums it (the
/// same samples, in pattern order), so it is that pass's film, bit for bit.
fn fixed(
    tracer: &Tracer<f64>,
    scene: &Scene,
    rows: Range<usize>,
    offsets: &[[f64; 2]],
    cancel: Option<&AtomicBool>,
) -> Result<(Vec<[f64; 4]>, Vec<LayerPixel>), Cancelled> {
    let width = scene.width as usize;
    let mut beauty = vec![[0.0; 4]; width * rows.len()];
    let pixels = par_rows_beside(width, rows.len(), &mut beauty, |band_y, beauty, layers| {
        if cancelled(cancel).is_err() {
            return;
        }
        let kernel = FixedLayerRow {
            tracer,
            forward: scene.camera.forward,
            y: (rows.start + band_y) as u32,
            offsets,
            beauty,
            layers,
        };
        lanes::dispatch(tracer.isa, kernel);
    });
    cancelled(cancel)?;
    Ok((beauty, pixels.ok_or(Cancelled)?))
}

/// One row of beauty and layers at fixed sampling.
struct FixedLayerRow<'a, 'b> {
    tracer: &'a Tracer<f64>,
    forward: DVec3,
    y: u32,
    offsets: &'a [[f64; 2]],
    beauty: &'a mut [[f64; 4]],
    layers: &'a mut RowWriter<'b, LayerPixel>,
}

impl LaneKernel for FixedLayerRow<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Vector>(self) {
        let inv = 1.0 / self.offsets.len() as f64;
        let py = f64::from(self.y);
        let bg = self.tracer.background_premultiplied;
        for (x0, out) in (0u32..).step_by(V::N).zip(self.beauty.chunks_mut(V::N)) {
            let x = V::from_fn(|i| f64::from(x0 + i as u32));
            let zero = V::splat(0.0);
            let mut acc = [zero; 4];
            let mut parts = [[zero; 3]; 4];
            let (mut depth, mut hits) = (zero, zero);
            for &[ox, oy] in self.offsets {
                let l = layer_lanes(
                    self.tracer,
                    self.forward,
                    x + V::splat(ox),
                    V::splat(py + oy),
                );
                // The beauty exactly as `trace_lanes` gives it.
                let rgba = super::tracer::sample_lanes(l.hit, l.terms.total, bg);
                acc = [
                    acc[0] + rgba[0],
                    acc[1] + rgba[1],
                    acc[2] + rgba[2],
                    acc[3] + rgba[3],
                ];
                let terms = [l.terms.ambient, l.terms.diffuse, l.terms.specular, l.normal];
                for k in 0..4 {
                    for c in 0..3 {
                        parts[k][c] = parts[k][c] + terms[k][c];
                    }
                }
                depth = depth + l.depth;
                hits = hits + V::select(l.hit, V::splat(1.0), zero);
            }
            let inv = V::splat(inv);
            let mean = [
                (acc[0] * inv).to_array(),
                (acc[1] * inv).to_array(),
                (acc[2] * inv).to_array(),
                (acc[3] * inv).to_array(),
            ];
            let mut arrays = [[[0.0; crate::lanes::MAX_LANES]; 3]; 4];
            for k in 0..4 {
                for c in 0..3 {
                    arrays[k][c] = (parts[k][c] * inv).to_array();
                }
            }
            let (depth, hits) = (depth.to_array(), hits.to_array());
            for (i, o) in out.iter_mut().enumerate() {
                *o = [mean[0][i], mean[1][i], mean[2][i], mean[3][i]];
                let pick = |k: usize| [arrays[k][0][i], arrays[k][1][i], arrays[k][2][i]];
                self.layers.push(LayerPixel {
                    ambient: pick(0).map(to_film),
                    diffuse: pick(1).map(to_film),
                    specular: pick(2).map(to_film),
                    normal: pick(3),
                    depth: if hits[i] > 0.0 {
                        depth[i] / hits[i]
                    } else {
                        f64::INFINITY
                    },
                });
            }
        }
    }
}

/// What a vector of rays gives the layers.
struct LayerLanes<V: Vector> {
    hit: V::Mask,
    terms: Terms<V>,
    normal: [V; 3],
    depth: V,
}

/// Adaptive sampling's patterns, as [`Taken`] names them.
struct Patterns {
    coarse: Vec<[f64; 2]>,
    middle: Vec<[f64; 2]>,
    full: Vec<[f64; 2]>,
}

/// One row of layer pixels.
struct LayerRow<'a, 'b> {
    tracer: &'a Tracer<f64>,
    forward: DVec3,
    y: u32,
    patterns: &'a Patterns,
    /// The pattern each pixel of the row took.
    taken: &'a [Taken],
    row: &'a mut RowWriter<'b, LayerPixel>,
    width: usize,
}

impl LaneKernel for LayerRow<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Vector>(self) {
        for x in 0..self.width {
            let pattern = match self.taken[x] {
                Taken::Coarse => &self.patterns.coarse,
                Taken::Middle => &self.patterns.middle,
                Taken::Full => &self.patterns.full,
            };
            let pixel = layer_pixel::<V>(self.tracer, self.forward, x as u32, self.y, pattern);
            self.row.push(pixel);
        }
    }
}

/// The layers of one ray vector: each term where a ray hit, 0 elsewhere.
#[inline(always)]
fn layer_lanes<V: Vector>(tracer: &Tracer<f64>, forward: DVec3, px: V, py: V) -> LayerLanes<V> {
    let Seen {
        d,
        object,
        floor,
        on_object,
        on_floor,
    } = tracer.hits_lanes(px, py);
    let to_eye = V::neg3(d);
    let zero = V::splat(0.0);
    let none = Terms {
        total: [zero; 3],
        ambient: [zero; 3],
        diffuse: [zero; 3],
        specular: [zero; 3],
    };
    let mut t = none;
    if on_object.any() {
        t = terms(
            &tracer.object,
            tracer.object_shadows.as_ref(),
            on_object,
            &object,
            to_eye,
        );
    }
    let mut normal = V::select3(on_object, object.normal, [zero; 3]);
    let mut point = object.point;
    if let Some(shader) = tracer.floor_shader.as_ref().filter(|_| on_floor.any()) {
        let f = terms(
            shader,
            tracer.floor_shadows.as_ref(),
            on_floor,
            &floor,
            to_eye,
        );
        let pick = |a: [V; 3], b: [V; 3]| V::select3(on_floor, a, b);
        t = Terms {
            total: pick(f.total, t.total),
            ambient: pick(f.ambient, t.ambient),
            diffuse: pick(f.diffuse, t.diffuse),
            specular: pick(f.specular, t.specular),
        };
        normal = pick(floor.normal, normal);
        point = pick(floor.point, point);
    }
    let hit = on_object | on_floor;
    let eye = V::splat3(tracer.rays.origin().to_array());
    let depth = V::dot(V::sub3(point, eye), V::splat3(forward.to_array()));
    let none = [zero; 3];
    LayerLanes {
        hit,
        terms: Terms {
            total: V::select3(hit, t.total, none),
            ambient: V::select3(hit, t.ambient, none),
            diffuse: V::select3(hit, t.diffuse, none),
            specular: V::select3(hit, t.specular, none),
        },
        normal: V::select3(hit, normal, none),
        depth: V::select(hit, depth, zero),
    }
}

/// [`super::shading::Shader::shade_terms_lanes`] at the hits of `mask`, with
/// the beauty's shadow test (a function, not a closure: vector code in a
/// closure loses the kernel's target features, see `crate::lanes`).
#[inline(always)]
fn terms<V: Vector>(
    shader: &super::shading::Shader<f64>,
    shadows: Option<&super::shadows::ShadowTest>,
    mask: V::Mask,
    hits: &crate::geometry::LaneHits<V>,
    to_eye: [V; 3],
) -> Terms<V> {
    let (p, n) = (hits.point, hits.normal);
    match shadows {
        None => shader.shade_terms_lanes(mask, p, n, to_eye, &NoShadows),
        Some(test) => shader.shade_terms_lanes(mask, p, n, to_eye, test),
    }
}

/// The layers of pixel (x, y) over `offsets`, in pattern order.
#[inline(always)]
fn layer_pixel<V: Vector>(
    tracer: &Tracer<f64>,
    forward: DVec3,
    x: u32,
    y: u32,
    offsets: &[[f64; 2]],
) -> LayerPixel {
    let mut sums = [[0.0f64; 3]; 4];
    let (mut depth, mut hits) = (0.0f64, 0u32);
    for chunk in offsets.chunks(V::N) {
        let offset = |i: usize| chunk[i.min(chunk.len() - 1)];
        let px = V::from_fn(|i| f64::from(x) + offset(i)[0]);
        let py = V::from_fn(|i| f64::from(y) + offset(i)[1]);
        let l = layer_lanes(tracer, forward, px, py);
        let arrays = |v: [V; 3]| v.map(|c| c.to_array());
        let parts = [
            arrays(l.terms.ambient),
            arrays(l.terms.diffuse),
            arrays(l.terms.specular),
            arrays(l.normal),
        ];
        let z = l.depth.to_array();
        for i in 0..chunk.len() {
            for (sum, part) in sums.iter_mut().zip(&parts) {
                for c in 0..3 {
                    // Colours go to the film's range as the beauty's do.
                    sum[c] += part[c][i];
                }
            }
            if l.hit.lane(i) {
                depth += z[i];
                hits += 1;
            }
        }
    }
    let inv = 1.0 / offsets.len() as f64;
    let mean = |s: [f64; 3]| s.map(|v| v * inv);
    let film = |s: [f64; 3]| s.map(|v| to_film(v * inv));
    LayerPixel {
        ambient: film(sums[0]),
        diffuse: film(sums[1]),
        specular: film(sums[2]),
        normal: mean(sums[3]),
        depth: if hits == 0 {
            f64::INFINITY
        } else {
            depth / f64::from(hits)
        },
    }
}
