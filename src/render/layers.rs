//! AOV layers (contract 6.3): the lighting model's terms apart, the shading
//! normal and the depth, averaged over exactly the samples of the beauty
//! (the fixed pattern, or for adaptive sampling each pixel's coarse or full
//! pattern as the beauty took it), so that per pixel, within the file's
//! rounding, `R = ambient.R + diffuse.R + specular.R + mean(miss ? bg : 0)`.
//!
//! Layers are shaded in f64 whatever the chart variant, with the beauty's
//! shadow tests.

use glam::DVec3;
use rayon::prelude::*;

use super::shading::{to_film, NoShadows, Terms};
use super::{cancelled, sample_pattern, Cancelled, RenderOptions, Seen, Tracer};
use crate::film::{Film, LayerFilm, LayerPixel};
use crate::lanes::{self, LaneKernel, Vector, VectorMask};
use crate::scene::{Samples, Scene};

/// Renders the beauty and its layers over the same samples.
pub fn render_with_layers(
    scene: &Scene,
    options: &RenderOptions,
) -> Result<(Film, LayerFilm), Cancelled> {
    let options = RenderOptions {
        precision: super::ShadingPrecision::Double,
        ..*options
    };
    let tracer = Tracer::<f64>::new(scene, &options);
    let (film, fine) = tracer.run_with_patterns(scene, options.cancel)?;
    let (coarse, full) = match scene.samples {
        Samples::Fixed(n) => (sample_pattern(n), None),
        Samples::Auto { max, .. } => (sample_pattern(4), Some(sample_pattern(max.max(4)))),
    };
    let width = scene.width as usize;
    let mut pixels = vec![LayerPixel::default(); width * scene.height as usize];
    let forward = scene.camera.forward;
    pixels
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| {
            if cancelled(options.cancel).is_err() {
                return;
            }
            let fine_row = fine.as_ref().map(|f| &f[y * width..(y + 1) * width]);
            let kernel = LayerRow {
                tracer: &tracer,
                forward,
                y: y as u32,
                coarse: &coarse,
                full: full.as_deref(),
                fine: fine_row,
                row,
            };
            lanes::dispatch(tracer.isa, kernel);
        });
    cancelled(options.cancel)?;
    Ok((
        film,
        LayerFilm {
            width: scene.width,
            height: scene.height,
            pixels,
        },
    ))
}

/// What a vector of rays gives the layers.
struct LayerLanes<V: Vector> {
    hit: V::Mask,
    terms: Terms<V>,
    normal: [V; 3],
    depth: V,
}

/// One row of layer pixels.
struct LayerRow<'a> {
    tracer: &'a Tracer<f64>,
    forward: DVec3,
    y: u32,
    coarse: &'a [[f64; 2]],
    full: Option<&'a [[f64; 2]]>,
    /// Adaptive sampling: which pixels of the row took `full`.
    fine: Option<&'a [bool]>,
    row: &'a mut [LayerPixel],
}

impl LaneKernel for LayerRow<'_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Vector>(self) {
        for (x, out) in self.row.iter_mut().enumerate() {
            let pattern = match (self.fine.map(|f| f[x]), self.full) {
                (Some(true), Some(full)) => full,
                _ => self.coarse,
            };
            *out = layer_pixel::<V>(self.tracer, self.forward, x as u32, self.y, pattern);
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
    let keep = |v: [V; 3]| V::select3(hit, v, [zero; 3]);
    LayerLanes {
        hit,
        terms: Terms {
            total: keep(t.total),
            ambient: keep(t.ambient),
            diffuse: keep(t.diffuse),
            specular: keep(t.specular),
        },
        normal: keep(normal),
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
