//! The loop over pixels: rays from the camera, nearest hit, shading, box filter.
//!
//! Rows are rendered in parallel with rayon; nothing is allocated per pixel. The
//! same scene always gives the same film, bit for bit: sample patterns are fixed
//! and every pixel is computed independently of the thread that computes it.

mod adaptive;
pub mod camera;
mod layers;
pub mod shading;
mod shadows;

pub use layers::render_with_layers;

use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

use rayon::prelude::*;

use crate::film::{Film, LayerFilm, LayerPixel};
#[cfg(test)]
use crate::geometry::Ray;
#[cfg(test)]
use crate::geometry::{nearest, Surface};
use crate::geometry::{Floor, LaneHits, Shape};
use crate::lanes::{self, Isa, LaneKernel, Vector, VectorMask};
use crate::scene::{Samples, Scene};
use camera::RayGenerator;
#[cfg(test)]
use shading::inputs;
#[cfg(test)]
use shading::to_film;
use shading::{NoShadows, Real, Shader};
use shadows::{On, ShadowTest};

/// The float type of the shading arithmetic (geometry is always f64).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ShadingPrecision {
    /// f32 shading: the contract's minimum.
    Single,
    /// f64 shading (the default): at scalar speed it costs the same as f32.
    #[default]
    Double,
}

/// How to render, beside the scene: cancellation, variants for benchmarks and
/// charts, and what the answer's encoding tells the sampler.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderOptions<'a> {
    /// Set from another thread to stop a render early (a timed-out request).
    pub cancel: Option<&'a AtomicBool>,
    /// The float type of the shading.
    pub precision: ShadingPrecision,
    /// Evaluate every power with `powf` instead of `powi` for whole exponents.
    pub exact_powers: bool,
    /// The vector instructions to use (`None`: the best this CPU has). Every
    /// choice gives the same film, bit for bit; this is for benchmarks.
    pub isa: Option<Isa>,
    /// Trace every shadow ray, with none of the shortcuts that skip rays which
    /// provably cannot be blocked (tests prove the shortcuts exact with it).
    pub exhaustive_shadows: bool,
    /// Stops by which the answer's display transform scales linear values (the
    /// PNG's exposure, 0 for an EXR): adaptive sampling measures its error
    /// after it. Set by the job from the resolved encoding.
    pub display_exposure: f64,
    /// At most this many of rayon's workers take rows of a render streamed
    /// by rows ([`render_rows_into`] at fixed sampling: the PNG jobs);
    /// `None`: every worker. The same bytes whatever it is. The service
    /// gives each render its share of the pool while others run: rows
    /// spread over workers that other renders keep busy only add hand-offs
    /// between them (measured at c = 8 on 2 cores: 1 – 5 % fewer requests
    /// per second).
    /// Banded renders (EXR, adaptive sampling) use the whole pool.
    pub workers: Option<std::num::NonZeroUsize>,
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
    let mut film = None;
    render_bands(scene, options, false, scene.height as usize, |band| {
        film = Some(band.film);
        Ok::<_, Cancelled>(())
    })?;
    film.ok_or(Cancelled)
}

/// Pixels in one band where a job renders by bands (EXR, and PNG with
/// adaptive sampling): 2^15, a 1 MiB f64 film, 64 rows at 512 wide. A
/// process's band film is memory it touches for the first time, and glibc
/// hands the larger bands of before (2^18, 8 MiB) fresh pages: 2,048 page
/// faults for a 512² "auto" PNG's one band, whose whole `swatch render`
/// took 13.1 against 11.4 ms (matte sphere) at 2^15, and about 5,400 of a
/// 1024² EXR's 10,400 (40.6 against 36.5 ms), the same bytes.
pub const BAND_PIXELS: usize = 1 << 15;

/// The fewest rows in a band (unless the image has fewer): adaptive
/// sampling's first pass takes one row above and below each band, 6 % more
/// coarse rays at 32 rows, which bounds it for wide images.
pub const MIN_BAND_ROWS: usize = 32;

/// Rows of about [`BAND_PIXELS`] at `width`, at least [`MIN_BAND_ROWS`].
pub fn band_rows(width: u32) -> usize {
    (BAND_PIXELS / (width as usize).max(1)).max(MIN_BAND_ROWS)
}

/// Rows `first..first + film.height` of a render (see [`render_bands`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// The image row of the band's top row.
    pub first: u32,
    /// The band's pixels: the image's width, the band's rows.
    pub film: Film,
    /// Their AOV layers, when asked for.
    pub layers: Option<LayerFilm>,
}

/// Renders `scene` a band of `rows` rows at a time, top to bottom, handing
/// each band to `consume`, in order, while the next one renders (the last
/// band may be shorter): the EXR encoder writes a band's blocks and drops
/// it, so a job holds two bands' films instead of the whole image's (512
/// MiB at 4096²).
///
/// Each band's pixels are the rows of the whole film [`render_with`] (or,
/// with `layers`, [`render_with_layers`]) gives, bit for bit: fixed patterns
/// make every pixel independent of the others, and adaptive sampling, whose
/// verdicts look one pixel beyond a row, takes its first pass over the band
/// plus one row above and below (6 % more coarse rays for 32-row bands).
/// With `layers`, shading is f64 whatever `options.precision` says.
pub fn render_bands<E: From<Cancelled> + Send>(
    scene: &Scene,
    options: &RenderOptions,
    layers: bool,
    rows: usize,
    mut consume: impl FnMut(Band) -> Result<(), E> + Send,
) -> Result<(), E> {
    let (width, height) = (scene.width, scene.height as usize);
    let mut each = |render: &(dyn Fn(Range<usize>) -> Result<BandPixels, Cancelled> + Sync)| {
        let band = |range: Range<usize>, (pixels, layer_pixels): BandPixels| {
            let band_height = range.len() as u32;
            Band {
                first: range.start as u32,
                film: Film {
                    width,
                    height: band_height,
                    pixels,
                },
                layers: layer_pixels.map(|pixels| LayerFilm {
                    width,
                    height: band_height,
                    pixels,
                }),
            }
        };
        // Each band is consumed beside the next one's render: an EXR band's
        // blocks are appended to the file one by one, which left a core
        // idle (1024² f32 EXR, whole CLI, 30 alternated runs: 36.2 -> 30.7 ms).
        let mut pending: Option<Band> = None;
        for first in (0..height).step_by(rows.max(1)) {
            let range = first..(first + rows.max(1)).min(height);
            let rendered = match pending.take() {
                None => render(range.clone())?,
                Some(previous) => {
                    let (consumed, rendered) =
                        rayon::join(|| consume(previous), || render(range.clone()));
                    consumed?;
                    rendered?
                }
            };
            pending = Some(band(range, rendered));
        }
        match pending {
            Some(last) => consume(last),
            None => Ok(()),
        }
    };
    if layers {
        let options = RenderOptions {
            precision: ShadingPrecision::Double,
            ..*options
        };
        let tracer = Tracer::<f64>::new(scene, &options);
        return each(&|range| {
            let (pixels, layers) = layers::band(&tracer, scene, range, options.cancel)?;
            Ok((pixels, Some(layers)))
        });
    }
    match options.precision {
        ShadingPrecision::Double => {
            let tracer = Tracer::<f64>::new(scene, options);
            each(&|range| Ok((tracer.run_rows(scene, range, options.cancel)?.0, None)))
        }
        ShadingPrecision::Single => {
            let tracer = Tracer::<f32>::new(scene, options);
            each(&|range| Ok((tracer.run_rows(scene, range, options.cancel)?.0, None)))
        }
    }
}

/// Rows of beauty pixels and, for adaptive sampling, the pattern each took.
type RowsAndPatterns = (Vec<[f64; 4]>, Option<Vec<adaptive::Taken>>);

/// A band's beauty pixels and, when asked for, its layer pixels.
type BandPixels = (Vec<[f64; 4]>, Option<Vec<LayerPixel>>);

/// Renders `scene` row by row without keeping a film or the caller's output:
/// each row, as [`render_with`] would have it, is handed to `consume` with a
/// buffer of `per_row` elements to fill (rows in parallel, in no fixed
/// order; buffers are reused, so `consume` must write every element), and
/// the filled buffers go to `emit` in runs of whole rows, top to bottom,
/// each row once (single rows at fixed sampling, bands with adaptive
/// sampling).
///
/// For fixed sampling nothing but a few rows is held, so a caller that turns
/// rows straight into bytes and compresses them (the PNG encoder) touches a
/// few row buffers, not the whole image's samples (1 MiB at 512², whose page
/// faults cost a CLI run about 0.5 ms of CPU); and rows are emitted while
/// later rows render, so a sequential consumer of the rows (the PNG deflate)
/// adds only the last rows' share to the wall time. Adaptive sampling needs
/// its neighbours' first pass, so it renders bands of about
/// [`BAND_PIXELS`] ([`render_bands`]) and hands each band's rows over, then
/// emits it, beside the next band's render: two bands' films and one's
/// output are held, not the image's.
pub fn render_rows_into<O: Copy + Default + Send + Sync>(
    scene: &Scene,
    options: &RenderOptions,
    per_row: usize,
    consume: impl Fn(&[[f64; 4]], &mut [O]) + Sync,
    mut emit: impl FnMut(&[O]) + Send,
) -> Result<(), Cancelled> {
    let width = scene.width as usize;
    let height = scene.height as usize;
    let per_row = per_row.max(1);
    let Samples::Fixed(n) = scene.samples else {
        let rows = band_rows(scene.width);
        let mut out = vec![O::default(); per_row * rows.min(height)];
        return render_bands(scene, options, false, rows, |band| {
            let here = &mut out[..per_row * band.film.height as usize];
            here.par_chunks_mut(per_row)
                .zip(band.film.pixels.par_chunks(width.max(1)))
                .for_each(|(o, row)| consume(row, o));
            emit(here);
            Ok(())
        });
    };
    let offsets = sample_pattern(n);
    let pool = rayon::current_num_threads();
    let queue = RowQueue {
        width,
        height,
        per_row,
        offsets: &offsets,
        cancel: options.cancel,
        workers: options.workers.map_or(pool, |w| w.get().min(pool)),
    };
    match options.precision {
        ShadingPrecision::Double => {
            queue.render(&Tracer::<f64>::new(scene, options), &consume, &mut emit)
        }
        ShadingPrecision::Single => {
            queue.render(&Tracer::<f32>::new(scene, options), &consume, &mut emit)
        }
    }
}

/// How [`render_rows_into`] renders at fixed sampling and emits in order:
/// one queue of rows for every worker.
struct RowQueue<'a> {
    width: usize,
    height: usize,
    /// Elements of output per row.
    per_row: usize,
    offsets: &'a [[f64; 2]],
    cancel: Option<&'a AtomicBool>,
    /// Workers that take rows (at most the pool's).
    workers: usize,
}

impl RowQueue<'_> {
    /// Each worker takes the next row from one queue, so rows finish close
    /// to top-to-bottom order (rayon's halving would finish the lower half
    /// before the upper, and hold it back), and a worker that finishes the
    /// row that was next to emit emits every row ready in order, unless
    /// another worker is emitting: the other keeps rendering, with no wait
    /// at band edges (bands rendered one after another, each emitted
    /// beside the next one's render, measured slower than no overlap).
    /// An emitted row's buffer goes back to a free list for the next row
    /// rendered, so the rows held are those rendered but not yet emitted.
    fn render<T: Real, O: Copy + Default + Send + Sync>(
        &self,
        tracer: &Tracer<T>,
        consume: &(impl Fn(&[[f64; 4]], &mut [O]) + Sync),
        emit: &mut (impl FnMut(&[O]) + Send),
    ) -> Result<(), Cancelled> {
        let next_row = AtomicUsize::new(0);
        let ready = Mutex::new(Ready {
            next: 0,
            rows: (0..self.height).map(|_| None).collect(),
            free: Vec::new(),
        });
        let lock = || ready.lock().unwrap_or_else(PoisonError::into_inner);
        let emitter = Mutex::new(emit);
        let drain = |emit: &mut dyn FnMut(&[O])| {
            let mut emitted: Option<Vec<O>> = None;
            loop {
                // The lock is taken and released before the row is emitted:
                // a guard in a `while let` scrutinee would live through the
                // body, and every worker that finished a row would wait on
                // it for the whole deflate (the lock is not fair: the
                // emitter takes it again first).
                let next = {
                    let mut ready = lock();
                    ready.free.extend(emitted.take());
                    ready.take_next()
                };
                let Some(row) = next else { break };
                emit(&row);
                emitted = Some(row);
            }
        };
        let workers = self.workers.min(self.height).max(1);
        (0..workers).into_par_iter().for_each(|_| {
            let mut pixels = vec![[0.0; 4]; self.width];
            let mut spare = None;
            loop {
                let y = next_row.fetch_add(1, Ordering::Relaxed);
                if y >= self.height {
                    break;
                }
                tracer.fixed_row(y, self.offsets, self.cancel, &mut pixels);
                let mut out = spare
                    .take()
                    .unwrap_or_else(|| vec![O::default(); self.per_row]);
                consume(&pixels, &mut out);
                // The next row to emit may be this one, or one whose worker
                // found the emitter busy: either way it is ready now.
                let next_ready = {
                    let mut ready = lock();
                    ready.rows[y] = Some(out);
                    spare = ready.free.pop();
                    ready.rows.get(ready.next).is_some_and(Option::is_some)
                };
                if next_ready {
                    if let Ok(mut emit) = emitter.try_lock() {
                        drain(&mut **emit);
                    }
                }
            }
        });
        // Rows left when the last emitting worker saw no next row ready.
        drain(&mut **emitter.lock().unwrap_or_else(PoisonError::into_inner));
        cancelled(self.cancel)
    }
}

/// Rendered rows waiting to be emitted in order, and emitted rows' buffers.
struct Ready<O> {
    /// The next row to emit.
    next: usize,
    rows: Vec<Option<Vec<O>>>,
    /// Buffers of emitted rows, for rows still to render.
    free: Vec<Vec<O>>,
}

impl<O> Ready<O> {
    fn take_next(&mut self) -> Option<Vec<O>> {
        let row = self.rows.get_mut(self.next)?.take()?;
        self.next += 1;
        Some(row)
    }
}

/// The workers one of `running` renders at once (this one included) takes
/// rows with ([`RenderOptions::workers`]): an equal share of rayon's pool, at
/// least one. Alone, a render spreads over the whole pool (its latency);
/// beside others, each keeps to its share, since rows spread over workers
/// that other renders keep busy only add hand-offs between them.
pub fn pool_share(running: usize) -> std::num::NonZeroUsize {
    share_of(rayon::current_num_threads(), running)
}

/// `threads / running`, at least one (and `running` at least one).
fn share_of(threads: usize, running: usize) -> std::num::NonZeroUsize {
    std::num::NonZeroUsize::new(threads / running.max(1)).unwrap_or(std::num::NonZeroUsize::MIN)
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

/// What a vector of rays saw: premultiplied RGBA per channel, and which
/// surface each ray met first.
#[derive(Clone, Copy, Debug)]
struct LaneSamples<V: Vector> {
    rgba: [V; 4],
    on_object: V::Mask,
    on_floor: V::Mask,
}

impl<V: Vector> LaneSamples<V> {
    /// The surface bits of all the rays (every lane).
    #[inline(always)]
    fn surfaces(&self) -> u8 {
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
struct Seen<V: Vector> {
    /// The rays' unit directions.
    d: [V; 3],
    object: LaneHits<V>,
    floor: LaneHits<V>,
    /// Rays whose first surface is the object; likewise the floor.
    on_object: V::Mask,
    on_floor: V::Mask,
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
    /// `2^display_exposure` of [`RenderOptions`], for adaptive sampling.
    display_scale: f64,
    /// Shadow rays for object points, where any light needs them.
    object_shadows: Option<ShadowTest>,
    /// Shadow rays for floor points, where any light needs them.
    floor_shadows: Option<ShadowTest>,
}

impl<T: Real> Tracer<T> {
    fn new(scene: &Scene, options: &RenderOptions) -> Self {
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
            background: [r * a, g * a, b * a, a],
            isa: options.isa.unwrap_or_else(Isa::detect),
            display_scale: options.display_exposure.exp2(),
        }
    }

    /// One ray, scalar: the definition the lanes are held to (tests only).
    #[cfg(test)]
    fn sample(&self, ray: &Ray) -> [f64; 4] {
        let Some((surface, hit)) = nearest(&self.shape, self.floor.as_ref(), ray) else {
            return self.background;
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
    fn pixel(&self, x: u32, y: u32, offsets: &[[f64; 2]]) -> [f64; 4] {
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
    fn hits_lanes<V: Vector>(&self, px: V, py: V) -> Seen<V> {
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
    fn trace_lanes<V: Vector>(&self, px: V, py: V) -> LaneSamples<V> {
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
            rgba: sample_lanes(on_object | on_floor, rgb, self.background),
            on_object,
            on_floor,
        }
    }

    /// The box-filtered mean of the rays at `offsets` in pixel (x, y), tracing
    /// a vector of its rays at once and summing them in pattern order, as
    /// [`Tracer::pixel`] does.
    #[inline(always)]
    fn pixel_lanes<V: Vector>(&self, x: u32, y: u32, offsets: &[[f64; 2]]) -> [f64; 4] {
        self.pixel_and_surfaces_lanes::<V>(x, y, offsets).0
    }

    /// [`Tracer::pixel_lanes`], and which surfaces its rays met (`SEEN_*`
    /// bits; inlined, the bits cost nothing where they are dropped).
    #[inline(always)]
    fn pixel_and_surfaces_lanes<V: Vector>(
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

    /// Rows `rows` of the film, and for adaptive sampling which of their
    /// pixels took the full pattern.
    fn run_rows(
        &self,
        scene: &Scene,
        rows: Range<usize>,
        cancel: Option<&AtomicBool>,
    ) -> Result<RowsAndPatterns, Cancelled> {
        match scene.samples {
            Samples::Fixed(n) => Ok((
                self.run_fixed(scene, rows, &sample_pattern(n), cancel)?,
                None,
            )),
            Samples::Auto {
                tolerance,
                max,
                refinement,
            } => adaptive::run(self, scene, rows, tolerance, max, refinement, cancel)
                .map(|(pixels, taken)| (pixels, Some(taken))),
        }
    }

    /// Rows `rows` of the film at fixed sampling.
    fn run_fixed(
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
    fn fixed_row(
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
fn cancelled(cancel: Option<&AtomicBool>) -> Result<(), Cancelled> {
    match cancel {
        Some(flag) if flag.load(Ordering::Relaxed) => Err(Cancelled),
        _ => Ok(()),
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
    fn run<V: Vector>(self) {
        let inv = 1.0 / self.offsets.len() as f64;
        let py = f64::from(self.y);
        for (x0, out) in (0u32..).step_by(V::N).zip(self.row.chunks_mut(V::N)) {
            let x = V::from_fn(|i| f64::from(x0 + i as u32));
            let mut acc = [V::splat(0.0); 4];
            for &[ox, oy] in self.offsets {
                let s = self.tracer.trace_lanes(x + V::splat(ox), V::splat(py + oy));
                acc = [
                    acc[0] + s.rgba[0],
                    acc[1] + s.rgba[1],
                    acc[2] + s.rgba[2],
                    acc[3] + s.rgba[3],
                ];
            }
            let inv = V::splat(inv);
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
}

/// A sample's premultiplied RGBA: the shaded value brought to the film's
/// range where the ray hit, the (premultiplied) background elsewhere.
#[inline(always)]
fn sample_lanes<V: Vector>(hit: V::Mask, rgb: [V; 3], background: [f64; 4]) -> [V; 4] {
    let bg = background;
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
fn film_lanes<V: Vector>(x: V) -> V {
    let zero = V::splat(0.0);
    let max = V::splat(f64::from(f32::MAX));
    let x = V::select(x.lt(zero) | !x.equals(x), zero, x);
    V::select(x.gt(max), max, x)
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
    fn a_render_alone_takes_the_pool_and_beside_others_its_share() {
        let share = |threads, running| share_of(threads, running).get();
        assert_eq!(share(2, 1), 2);
        assert_eq!(share(2, 2), 1);
        assert_eq!(share(2, 8), 1);
        assert_eq!(share(16, 3), 5);
        assert_eq!(share(16, 4), 4);
        // Never none: a count of 0 (no render seen running) is one render.
        assert_eq!(share(8, 0), 8);
        assert_eq!(share(1, 5), 1);
    }

    /// `workers` bounds the workers that render rows, and the rows are the
    /// same whatever it is: on a pool of 3, one worker (the job's own) takes
    /// every row with `Some(1)`, and more than one may without it.
    #[test]
    fn rows_honour_the_worker_bound_and_keep_their_values() {
        let scene =
            crate::scene::parse(br#"{"width":64,"height":96,"floor":true}"#).expect("valid");
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .expect("pool");
        let rows_with = |workers| {
            let threads = Mutex::new(std::collections::BTreeSet::new());
            let mut rows = Vec::new();
            let options = RenderOptions {
                workers,
                ..RenderOptions::default()
            };
            pool.install(|| {
                render_rows_into(
                    &scene,
                    &options,
                    64 * 4,
                    |row, out: &mut [f64]| {
                        threads
                            .lock()
                            .expect("lock")
                            .insert(rayon::current_thread_index());
                        out.copy_from_slice(row.as_flattened());
                    },
                    |band| rows.extend_from_slice(band),
                )
            })
            .expect("not cancelled");
            (rows, threads.into_inner().expect("lock"))
        };
        let (one, one_thread) = rows_with(std::num::NonZeroUsize::new(1));
        assert_eq!(one_thread.len(), 1, "{one_thread:?}");
        let (all, _) = rows_with(None);
        assert_eq!(one.len(), 64 * 96 * 4);
        let bits = |rows: &[f64]| rows.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&one), bits(&all));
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
            br#"{"geometry":"cube","width":21,"height":19,"samples":2,"floor":true}"#,
            br#"{"geometry":"plane","width":16,"height":16,"background":[0.1,0.2,0.3,0.5]}"#,
        ] {
            let scene = crate::scene::parse(body).expect("valid");
            let Samples::Fixed(n) = scene.samples else {
                panic!("fixed")
            };
            // f64 shading, and f32 shading on as many f32 lanes.
            assert!(lanes_equal_scalar::<f64>(&scene, n) >= 1);
            assert!(lanes_equal_scalar::<f32>(&scene, n) >= 1);
        }
    }

    /// Every pixel of `scene` at `n` rays: the rows and the pixel kernel on
    /// each instruction set against the scalar [`Tracer::pixel`].
    fn lanes_equal_scalar<T: Real>(scene: &Scene, n: u32) -> usize {
        let offsets = sample_pattern(n);
        let mut tracer = Tracer::<T>::new(scene, &RenderOptions::default());
        lanes::for_each_isa(|isa| {
            tracer.isa = isa;
            let (pixels, _) = tracer
                .run_rows(scene, 0..scene.height as usize, None)
                .expect("not cancelled");
            let film = Film {
                width: scene.width,
                height: scene.height,
                pixels,
            };
            for y in 0..scene.height {
                for x in 0..scene.width {
                    let scalar = tracer.pixel(x, y, &offsets);
                    assert_eq!(film.pixel(x, y), scalar, "({x}, {y}) {isa:?}");
                    let lanes = lanes::dispatch(isa, PixelLanes(&tracer, x, y, &offsets));
                    assert_eq!(lanes, scalar, "({x}, {y}) {isa:?}");
                }
            }
        })
    }

    /// [`Tracer::pixel_lanes`] as a kernel.
    struct PixelLanes<'a, T>(&'a Tracer<T>, u32, u32, &'a [[f64; 2]]);

    impl<T: Real> LaneKernel for PixelLanes<'_, T> {
        type Output = [f64; 4];
        #[inline(always)]
        fn run<V: Vector>(self) -> [f64; 4] {
            self.0.pixel_lanes::<V>(self.1, self.2, self.3)
        }
    }

    #[test]
    fn the_same_scene_gives_the_same_film() {
        let scene = crate::scene::parse(br#"{"width":48,"height":32,"samples":5,"floor":true}"#)
            .expect("valid");
        assert_eq!(render(&scene), render(&scene));
    }

    #[test]
    fn rows_are_consumed_and_emitted_once_each_top_to_bottom() {
        // Fixed (the row queue) and adaptive (bands), a height the pool's
        // workers share unevenly, and a single row.
        for body in [
            &br#"{"width":13,"height":67,"samples":2,"floor":true}"#[..],
            br#"{"width":13,"height":1}"#,
            br#"{"width":9,"height":140,"samples":"auto","geometry":"torus"}"#,
        ] {
            let scene = crate::scene::parse(body).expect("valid");
            let options = RenderOptions::default();
            let whole = render_with(&scene, &options).expect("renders");
            // Each row's elements: its pixels, and which consume of the
            // render wrote them (buffers are reused: each is overwritten).
            let consumes = std::sync::atomic::AtomicU32::new(0);
            let mut emitted = Vec::new();
            render_rows_into(
                &scene,
                &options,
                scene.width as usize,
                |row, o: &mut [([f64; 4], u32)]| {
                    assert_eq!(o.len(), row.len());
                    let count = consumes.fetch_add(1, Ordering::Relaxed);
                    for (slot, &pixel) in o.iter_mut().zip(row) {
                        *slot = (pixel, count);
                    }
                },
                |band| emitted.extend_from_slice(band),
            )
            .expect("renders");
            assert_eq!(
                consumes.into_inner(),
                scene.height,
                "{}",
                String::from_utf8_lossy(body)
            );
            let pixels: Vec<_> = emitted.iter().map(|&(p, _)| p).collect();
            assert!(pixels == whole.pixels, "{}", String::from_utf8_lossy(body));
            // Every row came from one consume, and no consume wrote two rows.
            let mut writers: Vec<u32> = emitted
                .chunks(scene.width as usize)
                .map(|row| {
                    assert!(row.iter().all(|&(_, c)| c == row[0].1));
                    row[0].1
                })
                .collect();
            writers.sort_unstable();
            writers.dedup();
            assert_eq!(writers.len(), scene.height as usize);
        }
    }

    #[test]
    fn bands_are_the_rows_of_the_whole_film() {
        // Fixed and adaptive (whose verdicts read the rows beyond a band),
        // with and without layers, in f64 and f32, bands of 1, 5 and 7 rows
        // (19 is not a multiple of either: a short last band).
        // Graded refinement (a library variant) on the cylinder.
        use crate::scene::Refinement::{Full, Graded};
        for (body, refinement) in [
            (
                &br#"{"width":23,"height":19,"samples":4,"floor":true,"shadows":true}"#[..],
                Full,
            ),
            (
                br#"{"width":23,"height":19,"samples":"auto","floor":true,"geometry":"torus"}"#,
                Full,
            ),
            (
                br#"{"width":23,"height":19,"samples":"auto","geometry":"cube"}"#,
                Full,
            ),
            (
                br#"{"width":23,"height":19,"samples":"auto","floor":true,"geometry":"cylinder"}"#,
                Graded,
            ),
        ] {
            let mut scene = crate::scene::parse(body).expect("valid");
            if let Samples::Auto { tolerance, max, .. } = scene.samples {
                scene.samples = Samples::Auto {
                    tolerance,
                    max,
                    refinement,
                };
            }
            for precision in [ShadingPrecision::Double, ShadingPrecision::Single] {
                let options = RenderOptions {
                    precision,
                    ..RenderOptions::default()
                };
                let whole = render_with(&scene, &options).expect("renders");
                let (layered, layers) = render_with_layers(&scene, &options).expect("renders");
                for rows in [1, 5, 7] {
                    for with_layers in [false, true] {
                        let mut next = 0;
                        render_bands(&scene, &options, with_layers, rows, |band| {
                            assert_eq!(band.first, next);
                            let at = band.first as usize * 23;
                            let range = at..at + band.film.pixels.len();
                            let expected = if with_layers { &layered } else { &whole };
                            assert_eq!(band.film.pixels, expected.pixels[range.clone()]);
                            match band.layers {
                                Some(l) => assert_eq!(l.pixels, layers.pixels[range]),
                                None => assert!(!with_layers),
                            }
                            next += band.film.height;
                            Ok::<_, Cancelled>(())
                        })
                        .expect("renders");
                        assert_eq!(next, 19);
                    }
                }
            }
        }
    }
}
