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

use crate::film::Film;
use crate::geometry::{nearest, Floor, Ray, Shape, Surface};
use crate::scene::{Samples, Scene};
use camera::RayGenerator;
use packet::Packet;
use shading::{inputs, to_film, Real, Shader};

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
#[derive(Clone, Copy, Debug)]
struct SampleValue {
    rgba: [f64; 4],
    surface: Option<Surface>,
}

/// Everything a worker needs to trace rays of one scene.
struct Tracer<T> {
    rays: RayGenerator,
    shape: Shape,
    floor: Option<Floor>,
    object: Shader<T>,
    floor_shader: Option<Shader<T>>,
    background: [f64; 4],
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
        }
    }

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

    /// Pixels `x0 ..= x0 + 3` of row `y` (as many as `out` holds), shading their
    /// rays four at a time: the same values as [`Tracer::pixel`], bit for bit.
    #[allow(clippy::needless_range_loop)] // one lane index across five arrays
    fn pixels4(&self, x0: u32, y: u32, offsets: &[[f64; 2]], out: &mut [[f64; 4]]) {
        let mut acc = [[0.0; 4]; 4];
        for [ox, oy] in offsets {
            let mut object = Packet::<T>::new();
            let mut floor = Packet::<T>::new();
            let mut on_floor = [false; 4];
            let mut samples = [self.background; 4];
            for i in 0..out.len() {
                let ray = self
                    .rays
                    .ray(f64::from(x0 + i as u32) + ox, f64::from(y) + oy);
                if let Some((surface, hit)) = nearest(&self.shape, self.floor.as_ref(), &ray) {
                    let (p, n, v) = inputs::<T>(hit.point, hit.normal, ray.direction);
                    on_floor[i] = surface == Surface::Floor && self.floor_shader.is_some();
                    if on_floor[i] {
                        floor.set(i, p, n, v)
                    } else {
                        object.set(i, p, n, v)
                    }
                }
            }
            let lit_object = self.object.shade4(&object);
            let lit_floor = match &self.floor_shader {
                Some(shader) if floor.active.iter().any(|&a| a) => shader.shade4(&floor),
                _ => [[T::zero(); 3]; 4],
            };
            for i in 0..out.len() {
                let rgb = if on_floor[i] {
                    Some(lit_floor[i])
                } else if object.active[i] {
                    Some(lit_object[i])
                } else {
                    None
                };
                if let Some([r, g, b]) = rgb {
                    samples[i] = [to_film(r), to_film(g), to_film(b), 1.0];
                }
                for c in 0..4 {
                    acc[i][c] += samples[i][c];
                }
            }
        }
        let inv = 1.0 / offsets.len() as f64;
        for (o, a) in out.iter_mut().zip(acc) {
            *o = a.map(|v| v * inv);
        }
    }

    /// The box-filtered mean of the rays at `offsets` in pixel (x, y).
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
                for (x0, out) in (0..).step_by(4).zip(row.chunks_mut(4)) {
                    self.pixels4(x0, y as u32, offsets, out);
                }
            });
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Err(Cancelled);
        }
        Ok(film)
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
    fn packets_give_the_scalar_pixels_bit_for_bit() {
        for body in [
            &br#"{"width":37,"height":21,"samples":3,"floor":true}"#[..],
            br#"{"geometry":"torus","width":30,"height":17,"floor":{"material":{"ks":0.4,"ns":9}},
                "lights":[{"kind":"spot","position":[0,3,1]},{"attenuation":[0.5,0.1,0.2]}]}"#,
            br#"{"geometry":"plane","width":16,"height":16,"background":[0.1,0.2,0.3,0.5]}"#,
        ] {
            let scene = crate::scene::parse(body).expect("valid");
            let Samples::Fixed(n) = scene.samples else {
                panic!("fixed")
            };
            let offsets = sample_pattern(n);
            let tracer = Tracer::<f64>::new(&scene, false);
            let film = render(&scene);
            for y in 0..scene.height {
                for x in 0..scene.width {
                    assert_eq!(film.pixel(x, y), tracer.pixel(x, y, &offsets), "({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn the_same_scene_gives_the_same_film() {
        let scene = crate::scene::parse(br#"{"width":48,"height":32,"samples":5,"floor":true}"#)
            .expect("valid");
        assert_eq!(render(&scene), render(&scene));
    }
}
