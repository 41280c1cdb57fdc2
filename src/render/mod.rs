//! The renderer: rays from the camera, nearest hit, shading, box filter.
//!
//! Rows are rendered in parallel with rayon; nothing is allocated per pixel. The
//! same scene always gives the same film, bit for bit: sample patterns are fixed
//! and every pixel is computed independently of the thread that computes it.
//! This file holds the entry points and their options; `schedule.rs` decides
//! which rows render when, `tracer.rs` traces them.

mod adaptive;
pub mod camera;
mod layers;
mod sampling;
mod schedule;
pub mod shading;
mod shadows;
mod tracer;

pub use layers::render_with_layers;
pub use schedule::{
    band_rows, render_bands, render_rows_into, Band, Passes, BAND_PIXELS, MIN_BAND_ROWS,
};

use std::sync::atomic::{AtomicBool, Ordering};

use crate::film::Film;
use crate::lanes::Isa;
use crate::scene::Scene;
use tracer::{Seen, Tracer};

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
    /// The view the answer's display transform applies after that exposure
    /// (contract 7.1): adaptive sampling judges its tolerance in its display
    /// values. Set by the job from the resolved encoding.
    pub display_view: crate::colour::view::Transform,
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

/// Renders `scene` with the default options. Nothing can cancel it (no
/// cancel flag is set), but the error is returned, not hidden in a film.
pub fn render(scene: &Scene) -> Result<Film, Cancelled> {
    render_with(scene, &RenderOptions::default())
}

/// Renders `scene`, honouring `options`.
pub fn render_with(scene: &Scene, options: &RenderOptions) -> Result<Film, Cancelled> {
    let mut film = None;
    render_bands(
        scene,
        options,
        Passes::Beauty,
        scene.height as usize,
        |band| {
            film = Some(band.film);
            Ok::<_, Cancelled>(())
        },
    )?;
    film.ok_or(Cancelled)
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
fn cancelled(cancel: Option<&AtomicBool>) -> Result<(), Cancelled> {
    match cancel {
        Some(flag) if flag.load(Ordering::Relaxed) => Err(Cancelled),
        _ => Ok(()),
    }
}

/// One row of a fixed-sampling render, `N` neighbouring pixels at a time.
#[cfg(test)]
mod tests {
    use super::shading::Real;
    use super::*;
    use crate::lanes::{self, LaneKernel, Vector};
    use crate::scene::Samples;
    use std::sync::Mutex;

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
            let pixels = (scene.width * scene.height) as usize;
            let runs = [
                lanes_equal_scalar::<f64>(&scene, n),
                lanes_equal_scalar::<f32>(&scene, n),
            ];
            for (isa, compared) in runs.into_iter().flatten() {
                assert_eq!(compared, pixels, "{isa:?}");
            }
        }
    }

    /// Every pixel of `scene` at `n` rays: the rows and the pixel kernel on
    /// each instruction set against the scalar [`Tracer::pixel`]; how many
    /// pixels each compared.
    fn lanes_equal_scalar<T: Real>(scene: &Scene, n: u32) -> Vec<(lanes::Isa, usize)> {
        let offsets = sample_pattern(n);
        let mut tracer = Tracer::<T>::new(scene, &RenderOptions::default());
        lanes::for_each_isa(|isa| {
            tracer.isa = isa;
            let fixed = sampling::Sampling::Fixed(offsets.clone());
            let rows = 0..scene.height as usize;
            let (pixels, _) =
                sampling::band_rows(&tracer, scene, &fixed, rows, None).expect("not cancelled");
            let film = Film {
                width: scene.width,
                height: scene.height,
                pixels,
            };
            for y in 0..scene.height {
                for x in 0..scene.width {
                    let scalar = tracer.pixel(x, y, &offsets);
                    assert_eq!(film.pixel(x, y), Some(scalar), "({x}, {y}) {isa:?}");
                    let lanes = lanes::dispatch(isa, PixelLanes(&tracer, x, y, &offsets));
                    assert_eq!(lanes, scalar, "({x}, {y}) {isa:?}");
                }
            }
            film.pixels.len()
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
        assert_eq!(render(&scene).expect("film"), render(&scene).expect("film"));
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
                        let passes = if with_layers {
                            Passes::WithLayers
                        } else {
                            Passes::Beauty
                        };
                        render_bands(&scene, &options, passes, rows, |band| {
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
