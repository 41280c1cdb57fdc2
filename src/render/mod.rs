//! The loop over pixels: rays from the camera, nearest hit, shading, box filter.
//!
//! Rows are rendered in parallel with rayon; nothing is allocated per pixel. The
//! same scene always gives the same film, bit for bit: sample patterns are fixed
//! and every pixel is computed independently of the thread that computes it.

mod adaptive;
pub mod camera;
pub mod packet;
pub mod shading;

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use glam::DVec3;

use crate::film::Film;
#[cfg(test)]
use crate::geometry::{nearest, Surface};
use crate::geometry::{Floor, LaneHits, Ray, Shape};
use crate::lanes::{self, Isa, LaneKernel, Lanes};
use crate::scene::{Samples, Scene};
use camera::RayGenerator;
#[cfg(test)]
use shading::inputs;
use shading::{to_film, Real, Shader};

/// The float type of the shading arithmetic (geometry is always f64).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ShadingPrecision {
    /// f32 shading: the contract's minimum.
    Single,
    /// f64 shading (the default): at scalar speed it costs the same as f32.
    #[default]
    Double,
}

/// Knobs that are not part of a request.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderOptions<'a> {
    /// Set from another thread to stop a render early (a timed-out request).
    pub cancel: Option<&'a AtomicBool>,
    /// The float type of the shading.
    pub precision: ShadingPrecision,
    /// Evaluate every power with `powf` instead of `powi` for whole exponents.
    pub exact_powers: bool,
}

/// The render was stopped through [`RenderOptions::cancel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the render was cancelled")]
pub struct Cancelled;

/// Renders `scene` with the default options.
pub fn render(scene: &Scene) -> Film {
    match render_with(scene, &RenderOptions::default()) {
        Ok(film) => film,
        // Without a cancel flag nothing can cancel the render.
        Err(Cancelled) => Film::filled(scene.width, scene.height, [0.0; 4]),
    }
}

/// Renders `scene`, honouring `options`.
pub fn render_with(scene: &Scene, options: &RenderOptions) -> Result<Film, Cancelled> {
    match options.precision {
        ShadingPrecision::Double => {
            Tracer::<f64>::new(scene, options.exact_powers).run(scene, options.cancel)
        }
        ShadingPrecision::Single => {
            Tracer::<f32>::new(scene, options.exact_powers).run(scene, options.cancel)
        }
    }
}

/// Offsets within a pixel, in [0, 1)², for `n` rays.
///
/// A square `n` gets the `k x k` grid of cell centres (stratified, and `n = 1` is
/// the pixel centre as the contract requires); any other `n` gets a rank-1
/// lattice, stratified in x with golden-ratio spacing in y. Both are fixed, so
/// the same request gives the same bytes.
pub fn sample_pattern(n: u32) -> Vec<[f64; 2]> {
    let k = (f64::from(n).sqrt().round()) as u32;
    if k * k == n {
        let inv = 1.0 / f64::from(k);
        return (0..n)
            .map(|i| {
                [
                    (f64::from(i % k) + 0.5) * inv,
                    (f64::from(i / k) + 0.5) * inv,
                ]
            })
            .collect();
    }
    const GOLDEN: f64 = 0.618_033_988_749_894_9;
    (0..n)
        .map(|i| {
            [
                (f64::from(i) + 0.5) / f64::from(n),
                (0.5 + f64::from(i) * GOLDEN).fract(),
            ]
        })
        .collect()
}

/// One sample's premultiplied RGBA and which surface it saw (`None`: background).
#[cfg(test)]
#[derive(Clone, Copy, Debug)]
struct SampleValue {
    rgba: [f64; 4],
    surface: Option<Surface>,
}

/// What `N` rays saw: premultiplied RGBA per channel, and per ray a surface
/// bit ([`SEEN_BACKGROUND`], [`SEEN_OBJECT`] or [`SEEN_FLOOR`]).
#[derive(Clone, Copy, Debug)]
struct LaneSamples<const N: usize> {
    rgba: [Lanes<f64, N>; 4],
    seen: [u8; N],
}

/// A ray that met nothing.
const SEEN_BACKGROUND: u8 = 1;
/// A ray that met the preset shape first.
const SEEN_OBJECT: u8 = 2;
/// A ray that met the floor first.
const SEEN_FLOOR: u8 = 4;

/// Everything a worker needs to trace rays of one scene.
struct Tracer<T> {
    rays: RayGenerator,
    shape: Shape,
    floor: Option<Floor>,
    object: Shader<T>,
    floor_shader: Option<Shader<T>>,
    background: [f64; 4],
    /// The vector instructions the pixel loops are compiled for.
    isa: Isa,
}

impl<T: Real> Tracer<T> {
    fn new(scene: &Scene, exact_powers: bool) -> Self {
        let [r, g, b, a] = scene.background;
        Tracer {
            rays: RayGenerator::new(&scene.camera, scene.width, scene.height),
            shape: Shape::of(scene.geometry),
            floor: scene.floor.map(|_| Floor {
                height: scene.geometry.y_min(),
            }),
            object: Shader::with_powers(
                &scene.material,
                scene.ambient,
                &scene.lights,
                exact_powers,
            ),
            floor_shader: scene
                .floor
                .map(|m| Shader::with_powers(&m, scene.ambient, &scene.lights, exact_powers)),
            background: [r * a, g * a, b * a, a],
            isa: Isa::detect(),
        }
    }

    /// One ray, scalar: the definition the lanes are held to (tests only).
    #[cfg(test)]
    fn sample(&self, ray: &Ray) -> SampleValue {
        let Some((surface, hit)) = nearest(&self.shape, self.floor.as_ref(), ray) else {
            return SampleValue {
                rgba: self.background,
                surface: None,
            };
        };
        let shader = match (surface, &self.floor_shader) {
            (Surface::Floor, Some(floor)) => floor,
            _ => &self.object,
        };
        let (p, n, v) = inputs::<T>(hit.point, hit.normal, ray.direction);
        let [r, g, b] = shader.shade(p, n, v);
        let rgba = [r, g, b].map(to_film);
        SampleValue {
            rgba: [rgba[0], rgba[1], rgba[2], 1.0],
            surface: Some(surface),
        }
    }

    /// The box-filtered mean of the rays at `offsets` in pixel (x, y), one ray
    /// at a time (tests only: the renderer's lanes must equal it bit for bit).
    #[cfg(test)]
    fn pixel(&self, x: u32, y: u32, offsets: &[[f64; 2]]) -> [f64; 4] {
        let mut acc = [0.0; 4];
        for [ox, oy] in offsets {
            let ray = self.rays.ray(f64::from(x) + ox, f64::from(y) + oy);
            let s = self.sample(&ray).rgba;
            for c in 0..4 {
                acc[c] += s[c];
            }
        }
        let inv = 1.0 / offsets.len() as f64;
        acc.map(|v| v * inv)
    }

    /// The rays through image-plane positions `(px, py)`, `N` at once: what
    /// [`Tracer::sample`] gives for each, bit for bit. The sphere and the floor
    /// are intersected on lanes; the other shapes ray by ray.
    #[inline(always)]
    fn trace_lanes<const N: usize>(&self, px: Lanes<f64, N>, py: Lanes<f64, N>) -> LaneSamples<N> {
        let origin = self.rays.origin();
        let d = self.rays.directions(px, py);
        let object = match &self.shape {
            Shape::Sphere(sphere) => sphere.intersect_lanes(origin, d),
            shape => {
                let mut hits = LaneHits::none();
                for i in 0..N {
                    let ray = Ray {
                        origin,
                        direction: DVec3::new(d[0].0[i], d[1].0[i], d[2].0[i]),
                    };
                    if let Some(hit) = shape.intersect(&ray) {
                        hits.set(i, &hit);
                    }
                }
                hits
            }
        };
        let floor = match &self.floor {
            Some(floor) => floor.intersect_lanes(origin, d),
            None => LaneHits::none(),
        };
        // As `nearest`: the floor where it is strictly nearer or the object missed.
        let on_floor = floor.hit & (!object.hit | floor.t.lt(object.t));
        let on_object = object.hit & !on_floor;
        let real = |v: [Lanes<f64, N>; 3]| v.map(|c| c.map(T::of));
        // V = -ray direction (see `inputs`).
        let to_eye = real(d.map(|c| -c));
        let mut rgb = [Lanes::splat(T::zero()); 3];
        if on_object.any() {
            rgb = self
                .object
                .shade_lanes(on_object, real(object.point), real(object.normal), to_eye);
        }
        if let Some(shader) = self.floor_shader.as_ref().filter(|_| on_floor.any()) {
            let lit = shader.shade_lanes(on_floor, real(floor.point), real(floor.normal), to_eye);
            rgb = [0, 1, 2].map(|c| Lanes::select(on_floor, lit[c], rgb[c]));
        }
        let hit = on_object | on_floor;
        let bg = self.background.map(Lanes::splat);
        let [r, g, b] = rgb.map(|c| c.map(to_film));
        let mut seen = [SEEN_BACKGROUND; N];
        for i in 0..N {
            if on_floor.0[i] {
                seen[i] = SEEN_FLOOR;
            } else if on_object.0[i] {
                seen[i] = SEEN_OBJECT;
            }
        }
        LaneSamples {
            rgba: [
                Lanes::select(hit, r, bg[0]),
                Lanes::select(hit, g, bg[1]),
                Lanes::select(hit, b, bg[2]),
                Lanes::select(hit, Lanes::splat(1.0), bg[3]),
            ],
            seen,
        }
    }

    /// The box-filtered mean of the rays at `offsets` in pixel (x, y), tracing
    /// `N` of its rays at once and summing them in pattern order, as
    /// [`Tracer::pixel`] does.
    #[inline(always)]
    fn pixel_lanes<const N: usize>(&self, x: u32, y: u32, offsets: &[[f64; 2]]) -> [f64; 4] {
        let mut acc = [0.0; 4];
        for chunk in offsets.chunks(N) {
            let offset = |i: usize| chunk[i.min(chunk.len() - 1)];
            let px = Lanes::<f64, N>(std::array::from_fn(|i| f64::from(x) + offset(i)[0]));
            let py = Lanes(std::array::from_fn(|i| f64::from(y) + offset(i)[1]));
            let s = self.trace_lanes(px, py);
            for i in 0..chunk.len() {
                for c in 0..4 {
                    acc[c] += s.rgba[c].0[i];
                }
            }
        }
        let inv = 1.0 / offsets.len() as f64;
        acc.map(|v| v * inv)
    }

    fn run(&self, scene: &Scene, cancel: Option<&AtomicBool>) -> Result<Film, Cancelled> {
        match scene.samples {
            Samples::Fixed(n) => self.run_fixed(scene, &sample_pattern(n), cancel),
            Samples::Auto { tolerance, max } => adaptive::run(self, scene, tolerance, max, cancel),
        }
    }

    fn run_fixed(
        &self,
        scene: &Scene,
        offsets: &[[f64; 2]],
        cancel: Option<&AtomicBool>,
    ) -> Result<Film, Cancelled> {
        let mut film = Film::filled(scene.width, scene.height, [0.0; 4]);
        film.pixels
            .par_chunks_mut(scene.width as usize)
            .enumerate()
            .for_each(|(y, row)| {
                if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                    return;
                }
                let kernel = FixedRow {
                    tracer: self,
                    y: y as u32,
                    offsets,
                    row,
                };
                lanes::dispatch(self.isa, kernel);
            });
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Err(Cancelled);
        }
        Ok(film)
    }
}

/// One row of a fixed-sampling render, `N` neighbouring pixels at a time.
struct FixedRow<'a, T> {
    tracer: &'a Tracer<T>,
    y: u32,
    offsets: &'a [[f64; 2]],
    row: &'a mut [[f64; 4]],
}

impl<T: Real> LaneKernel for FixedRow<'_, T> {
    type Output = ();

    #[inline(always)]
    fn run<const N: usize>(self) {
        let inv = 1.0 / self.offsets.len() as f64;
        let py = f64::from(self.y);
        for (x0, out) in (0u32..).step_by(N).zip(self.row.chunks_mut(N)) {
            let x = Lanes::<f64, N>(std::array::from_fn(|i| f64::from(x0 + i as u32)));
            let mut acc = [Lanes::splat(0.0); 4];
            for &[ox, oy] in self.offsets {
                let s = self
                    .tracer
                    .trace_lanes(x + Lanes::splat(ox), Lanes::splat(py + oy));
                for c in 0..4 {
                    acc[c] = acc[c] + s.rgba[c];
                }
            }
            for (i, o) in out.iter_mut().enumerate() {
                *o = [0, 1, 2, 3].map(|c| acc[c].0[i] * inv);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_sample_is_the_pixel_centre() {
        assert_eq!(sample_pattern(1), vec![[0.5, 0.5]]);
    }

    #[test]
    fn patterns_are_stratified_in_x() {
        for n in [2, 3, 4, 5, 16, 17, 64] {
            let p = sample_pattern(n);
            assert_eq!(p.len(), n as usize);
            assert!(p
                .iter()
                .all(|[x, y]| (0.0..1.0).contains(x) && (0.0..1.0).contains(y)));
            let mean_x: f64 = p.iter().map(|s| s[0]).sum::<f64>() / f64::from(n);
            assert!((mean_x - 0.5).abs() < 1e-12, "n = {n}: mean x {mean_x}");
        }
    }

    #[test]
    fn lanes_give_the_scalar_pixels_bit_for_bit_on_every_isa() {
        let glossy = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/fixtures/bench/glossy_sphere_floor_4_lights.json"
        ))
        .expect("bench scene");
        let mut glossy: serde_json::Value = serde_json::from_slice(&glossy).expect("json");
        glossy["width"] = 45.into();
        glossy["height"] = 31.into();
        let glossy = serde_json::to_vec(&glossy).expect("json");
        for body in [
            &br#"{"width":37,"height":21,"samples":3,"floor":true}"#[..],
            &glossy,
            br#"{"geometry":"torus","width":30,"height":17,"floor":{"material":{"ks":0.4,"ns":9}},
                "lights":[{"kind":"spot","position":[0,3,1]},{"attenuation":[0.5,0.1,0.2]}]}"#,
            br#"{"geometry":"cylinder","width":19,"height":23,"samples":2,"floor":true}"#,
            br#"{"geometry":"plane","width":16,"height":16,"background":[0.1,0.2,0.3,0.5]}"#,
        ] {
            let scene = crate::scene::parse(body).expect("valid");
            let Samples::Fixed(n) = scene.samples else {
                panic!("fixed")
            };
            let offsets = sample_pattern(n);
            let mut tracer = Tracer::<f64>::new(&scene, false);
            for isa in [Isa::detect(), Isa::Avx2, Isa::Baseline] {
                tracer.isa = isa;
                let film = tracer.run(&scene, None).expect("not cancelled");
                for y in 0..scene.height {
                    for x in 0..scene.width {
                        let scalar = tracer.pixel(x, y, &offsets);
                        assert_eq!(film.pixel(x, y), scalar, "({x}, {y}) {isa:?}");
                        let lanes = lanes::dispatch(isa, PixelLanes(&tracer, x, y, &offsets));
                        assert_eq!(lanes, scalar, "({x}, {y}) {isa:?}");
                    }
                }
            }
        }
    }

    /// [`Tracer::pixel_lanes`] as a kernel.
    struct PixelLanes<'a>(&'a Tracer<f64>, u32, u32, &'a [[f64; 2]]);

    impl LaneKernel for PixelLanes<'_> {
        type Output = [f64; 4];
        #[inline(always)]
        fn run<const N: usize>(self) -> [f64; 4] {
            self.0.pixel_lanes::<N>(self.1, self.2, self.3)
        }
    }

    #[test]
    fn the_same_scene_gives_the_same_film() {
        let scene = crate::scene::parse(br#"{"width":48,"height":32,"samples":5,"floor":true}"#)
            .expect("valid");
        assert_eq!(render(&scene), render(&scene));
    }
}
