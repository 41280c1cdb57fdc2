//! The tracer: everything a worker needs to trace rays of one scene, and
//! the row kernel of fixed sampling, `N` neighbouring pixels at a time.

use std::ops::Range;
use std::sync::atomic::AtomicBool;

use rayon::prelude::*;

use super::camera::RayGenerator;
#[cfg(test)]
use super::shading::inputs;
#[cfg(test)]
use super::shading::to_film;
use super::shading::{NoShadows, Real, Shader};
use super::shadows::{On, ShadowTest};
use super::{cancelled, Cancelled, RenderOptions};
use crate::colour::view::Transform;
#[cfg(test)]
use crate::geometry::Ray;
#[cfg(test)]
use crate::geometry::{nearest, Surface};
use crate::geometry::{Floor, LaneHits, Shape};
use crate::lanes::{self, Isa, LaneKernel, Vector, VectorMask};
use crate::scene::Scene;

/// surface each ray met first.
#[derive(Clone, Copy, Debug)]
pub(super) struct LaneSamples<V: Vector> {
    pub(super) rgba: [V; 4],
    pub(super) on_object: V::Mask,
    pub(super) on_floor: V::Mask,
}

impl<V: Vector> LaneSamples<V> {
    /// The surface bits of all the rays (every lane).
    #[inline(always)]
    pub(super) fn surfaces(&self) -> u8 {
        let mut seen = 0;
        if self.on_floor.any() {
            seen |= SEEN_FLOOR;
        }
        if self.on_object.any() {
            seen |= SEEN_OBJECT;
        }
        if !(self.on_floor | self.on_object).all() {
            seen |= SEEN_BACKGROUND;
        }
        seen
    }
}

/// Where a vector of camera rays met the object and the floor.
#[derive(Clone, Copy, Debug)]
pub(super) struct Seen<V: Vector> {
    /// The rays' unit directions.
    pub(super) d: [V; 3],
    pub(super) object: LaneHits<V>,
    pub(super) floor: LaneHits<V>,
    /// Rays whose first surface is the object; likewise the floor.
    pub(super) on_object: V::Mask,
    pub(super) on_floor: V::Mask,
}

/// A ray that met nothing.
pub(super) const SEEN_BACKGROUND: u8 = 1;
/// A ray that met the preset shape first.
pub(super) const SEEN_OBJECT: u8 = 2;
/// A ray that met the floor first.
pub(super) const SEEN_FLOOR: u8 = 4;

/// Everything a worker needs to trace rays of one scene.
pub(super) struct Tracer<T> {
    pub(super) rays: RayGenerator,
    pub(super) shape: Shape,
    pub(super) floor: Option<Floor>,
    pub(super) object: Shader<T>,
    pub(super) floor_shader: Option<Shader<T>>,
    /// The scene's straight-alpha background, premultiplied (a sample
    /// that meets nothing is this).
    pub(super) background_premultiplied: [f64; 4],
    /// The vector instructions the pixel loops are compiled for.
    pub(super) isa: Isa,
    /// `2^display_exposure` of [`RenderOptions`], for adaptive sampling.
    pub(super) display_scale: f64,
    /// [`RenderOptions::display_view`], for adaptive sampling.
    pub(super) display_view: Transform,
    /// Shadow rays for object points, where any light needs them.
    pub(super) object_shadows: Option<ShadowTest>,
    /// Shadow rays for floor points, where any light needs them.
    pub(super) floor_shadows: Option<ShadowTest>,
}

impl<T: Real> Tracer<T> {
    pub(super) fn new(scene: &Scene, options: &RenderOptions) -> Self {
        let exact_powers = options.exact_powers;
        let [r, g, b, a] = scene.background;
        let shape = scene.geometry.shape();
        let floor = scene.floor.map(|_| Floor {
            height: scene.geometry.floor_height(),
        });
        let shadows = |on| {
            scene
                .shadows
                .then(|| {
                    ShadowTest::new(
                        on,
                        shape,
                        floor,
                        &scene.lights,
                        options.exhaustive_shadows,
                        options.isa.unwrap_or_else(Isa::detect),
                    )
                })
                .flatten()
        };
        Tracer {
            rays: RayGenerator::new(&scene.camera, scene.width, scene.height),
            shape,
            floor,
            object_shadows: shadows(On::Object),
            floor_shadows: floor.and_then(|_| shadows(On::Floor)),
            object: Shader::with_powers(
                &scene.material,
                scene.ambient,
                &scene.lights,
                exact_powers,
            ),
            floor_shader: scene
                .floor
                .map(|m| Shader::with_powers(&m, scene.ambient, &scene.lights, exact_powers)),
            background_premultiplied: [r * a, g * a, b * a, a],
            isa: options.isa.unwrap_or_else(Isa::detect),
            display_scale: options.display_exposure.exp2(),
            display_view: options.display_view,
        }
    }

    /// One ray, scalar: the definition the lanes are held to (tests only).
    #[cfg(test)]
    pub(super) fn sample(&self, ray: &Ray) -> [f64; 4] {
        let Some((surface, hit)) = nearest(&self.shape, self.floor.as_ref(), ray) else {
            return self.background_premultiplied;
        };
        let shader = match (surface, &self.floor_shader) {
            (Surface::Floor, Some(floor)) => floor,
            _ => &self.object,
        };
        let (p, n, v) = inputs::<T>(hit.point, hit.normal, ray.direction);
        let [r, g, b] = shader.shade(p, n, v);
        [to_film(r), to_film(g), to_film(b), 1.0]
    }

    /// The box-filtered mean of the rays at `offsets` in pixel (x, y), one ray
    /// at a time (tests only: the renderer's lanes must equal it bit for bit).
    #[cfg(test)]
    pub(super) fn pixel(&self, x: u32, y: u32, offsets: &[[f64; 2]]) -> [f64; 4] {
        let mut acc = [0.0; 4];
        for [ox, oy] in offsets {
            let ray = self.rays.ray(f64::from(x) + ox, f64::from(y) + oy);
            let s = self.sample(&ray);
            for c in 0..4 {
                acc[c] += s[c];
            }
        }
        let inv = 1.0 / offsets.len() as f64;
        acc.map(|v| v * inv)
    }

    /// What the rays through image-plane positions `(px, py)` meet first.
    #[inline(always)]
    pub(super) fn hits_lanes<V: Vector>(&self, px: V, py: V) -> Seen<V> {
        let origin = self.rays.origin();
        let d = self.rays.directions(px, py);
        let object = self.shape.intersect_lanes(origin, d);
        let floor = match &self.floor {
            Some(floor) => floor.intersect_lanes(origin, d),
            None => LaneHits::none(),
        };
        // As `nearest`: the floor where it is strictly nearer or the object missed.
        let on_floor = floor.hit & (!object.hit | floor.t.lt(object.t));
        let on_object = object.hit & !on_floor;
        Seen {
            d,
            object,
            floor,
            on_object,
            on_floor,
        }
    }

    /// The rays through image-plane positions `(px, py)`, a vector at once:
    /// what [`Tracer::sample`] gives for each, bit for bit.
    #[inline(always)]
    pub(super) fn trace_lanes<V: Vector>(&self, px: V, py: V) -> LaneSamples<V> {
        let Seen {
            d,
            object,
            floor,
            on_object,
            on_floor,
        } = self.hits_lanes(px, py);
        // V = -ray direction (see `inputs`).
        let to_eye = V::neg3(d);
        let mut rgb = [V::splat(0.0); 3];
        if on_object.any() {
            let (p, n) = (object.point, object.normal);
            rgb = match &self.object_shadows {
                None => T::shade_lanes(&self.object, on_object, p, n, to_eye, &NoShadows),
                Some(test) => T::shade_lanes(&self.object, on_object, p, n, to_eye, test),
            };
        }
        if let Some(shader) = self.floor_shader.as_ref().filter(|_| on_floor.any()) {
            let (p, n) = (floor.point, floor.normal);
            let lit = match &self.floor_shadows {
                None => T::shade_lanes(shader, on_floor, p, n, to_eye, &NoShadows),
                Some(test) => T::shade_lanes(shader, on_floor, p, n, to_eye, test),
            };
            rgb = V::select3(on_floor, lit, rgb);
        }
        LaneSamples {
            rgba: sample_lanes(on_object | on_floor, rgb, self.background_premultiplied),
            on_object,
            on_floor,
        }
    }

    /// The box-filtered mean of the rays at `offsets` in pixel (x, y), tracing
    /// a vector of its rays at once and summing them in pattern order, as
    /// [`Tracer::pixel`] does.
    #[inline(always)]
    pub(super) fn pixel_lanes<V: Vector>(&self, x: u32, y: u32, offsets: &[[f64; 2]]) -> [f64; 4] {
        self.pixel_and_surfaces_lanes::<V>(x, y, offsets).0
    }

    /// [`Tracer::pixel_lanes`], and which surfaces its rays met (`SEEN_*`
    /// bits; inlined, the bits cost nothing where they are dropped).
    #[inline(always)]
    pub(super) fn pixel_and_surfaces_lanes<V: Vector>(
        &self,
        x: u32,
        y: u32,
        offsets: &[[f64; 2]],
    ) -> ([f64; 4], u8) {
        let mut acc = [0.0; 4];
        let mut seen = 0u8;
        for chunk in offsets.chunks(V::N) {
            // Spare lanes repeat the chunk's last ray: they add no surface.
            let offset = |i: usize| chunk[i.min(chunk.len() - 1)];
            let px = V::from_fn(|i| f64::from(x) + offset(i)[0]);
            let py = V::from_fn(|i| f64::from(y) + offset(i)[1]);
            let samples = self.trace_lanes(px, py);
            seen |= samples.surfaces();
            let [r, g, b, a] = samples.rgba;
            let rgba = [r.to_array(), g.to_array(), b.to_array(), a.to_array()];
            for i in 0..chunk.len() {
                for (sum, channel) in acc.iter_mut().zip(&rgba) {
                    *sum += channel[i];
                }
            }
        }
        let inv = 1.0 / offsets.len() as f64;
        (acc.map(|v| v * inv), seen)
    }

    /// Rows `rows` of the film at fixed sampling.
    pub(super) fn run_fixed(
        &self,
        scene: &Scene,
        rows: Range<usize>,
        offsets: &[[f64; 2]],
        cancel: Option<&AtomicBool>,
    ) -> Result<Vec<[f64; 4]>, Cancelled> {
        let width = scene.width as usize;
        let mut pixels = vec![[0.0; 4]; width * rows.len()];
        pixels
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(i, row)| self.fixed_row(rows.start + i, offsets, cancel, row));
        cancelled(cancel)?;
        Ok(pixels)
    }

    /// Row `y` at fixed sampling into `row`, unless the render was cancelled.
    pub(super) fn fixed_row(
        &self,
        y: usize,
        offsets: &[[f64; 2]],
        cancel: Option<&AtomicBool>,
        row: &mut [[f64; 4]],
    ) {
        if cancelled(cancel).is_err() {
            return;
        }
        let kernel = FixedRow {
            tracer: self,
            y: y as u32,
            offsets,
            row,
        };
        lanes::dispatch(self.isa, kernel);
    }
}

/// `Err(Cancelled)` once the cancel flag is set.
pub(super) struct FixedRow<'a, T> {
    pub(super) tracer: &'a Tracer<T>,
    pub(super) y: u32,
    pub(super) offsets: &'a [[f64; 2]],
    pub(super) row: &'a mut [[f64; 4]],
}

impl<T: Real> LaneKernel for FixedRow<'_, T> {
    type Output = ();

    #[inline(always)]
    fn run<V: Vector>(self) {
        for (x0, out) in (0u32..).step_by(V::N).zip(self.row.chunks_mut(V::N)) {
            let x = V::from_fn(|i| f64::from(x0 + i as u32));
            self.tracer.pixel_means(x, self.y, self.offsets, out);
        }
    }
}

impl<T: Real> Tracer<T> {
    /// The pixels at columns `x` (a pixel per lane) of row `y`: the mean of
    /// their rays at `offsets`, summed in pattern order, into `out` (at
    /// most `V::N` pixels). Lanes are independent, so a pixel's value does
    /// not depend on its neighbours in `x`.
    #[inline(always)]
    pub(super) fn pixel_means<V: Vector>(
        &self,
        x: V,
        y: u32,
        offsets: &[[f64; 2]],
        out: &mut [[f64; 4]],
    ) {
        let py = f64::from(y);
        let mut acc = [V::splat(0.0); 4];
        for &[ox, oy] in offsets {
            let s = self.trace_lanes(x + V::splat(ox), V::splat(py + oy));
            acc = [
                acc[0] + s.rgba[0],
                acc[1] + s.rgba[1],
                acc[2] + s.rgba[2],
                acc[3] + s.rgba[3],
            ];
        }
        let inv = V::splat(1.0 / offsets.len() as f64);
        let mean = [
            (acc[0] * inv).to_array(),
            (acc[1] * inv).to_array(),
            (acc[2] * inv).to_array(),
            (acc[3] * inv).to_array(),
        ];
        for (i, o) in out.iter_mut().enumerate() {
            *o = [mean[0][i], mean[1][i], mean[2][i], mean[3][i]];
        }
    }
}

/// A sample's premultiplied RGBA: the shaded value brought to the film's
/// range where the ray hit, the (premultiplied) background elsewhere.
#[inline(always)]
pub(super) fn sample_lanes<V: Vector>(
    hit: V::Mask,
    rgb: [V; 3],
    background_premultiplied: [f64; 4],
) -> [V; 4] {
    let bg = background_premultiplied;
    [
        V::select(hit, film_lanes(rgb[0]), V::splat(bg[0])),
        V::select(hit, film_lanes(rgb[1]), V::splat(bg[1])),
        V::select(hit, film_lanes(rgb[2]), V::splat(bg[2])),
        V::select(hit, V::splat(1.0), V::splat(bg[3])),
    ]
}

/// [`to_film`] on lanes, bit for bit: NaN to 0, then clamped to [0, f32::MAX]
/// (a negative zero stays, as `f64::clamp` leaves it).
#[inline(always)]
pub(super) fn film_lanes<V: Vector>(x: V) -> V {
    let zero = V::splat(0.0);
    let max = V::splat(f64::from(f32::MAX));
    let x = V::select(x.lt(zero) | !x.equals(x), zero, x);
    V::select(x.gt(max), max, x)
}
