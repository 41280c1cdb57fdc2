//! The schedule: which rows render when, and in what order they are handed
//! on. Bands for an EXR and for adaptive sampling (each consumed beside the
//! next one's render), a queue of single rows for a PNG at fixed sampling.

use std::marker::PhantomData;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

use rayon::prelude::*;

use super::sampling::{self, Sampling};
use super::shading::Real;
use super::tracer::Tracer;
use super::{cancelled, layers, Cancelled, RenderOptions, ShadingPrecision};
use crate::film::{Film, LayerFilm, LayerPixel};
use crate::scene::Scene;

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
/// with [`Passes::WithLayers`], [`render_with_layers`]) gives, bit for bit: fixed patterns
/// make every pixel independent of the others, and adaptive sampling, whose
/// verdicts look one pixel beyond a row, takes its first pass over the band
/// plus one row above and below (6 % more coarse rays for 32-row bands).
/// With layers, shading is f64 whatever `options.precision` says.
pub fn render_bands<E: From<Cancelled> + Send>(
    scene: &Scene,
    options: &RenderOptions,
    passes: Passes,
    rows: usize,
    consume: impl FnMut(Band) -> Result<(), E> + Send,
) -> Result<(), E> {
    bands_of(scene, &Sampling::of(scene), options, passes, rows, consume)
}

/// [`render_bands`] with the scene's sampling already resolved.
fn bands_of<E: From<Cancelled> + Send>(
    scene: &Scene,
    sampling: &Sampling,
    options: &RenderOptions,
    passes: Passes,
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
    if passes == Passes::WithLayers {
        let options = RenderOptions {
            precision: ShadingPrecision::Double,
            ..*options
        };
        let tracer = Tracer::<f64>::new(scene, &options);
        return each(&|range| {
            let (pixels, layers) = layers::band(&tracer, scene, sampling, range, options.cancel)?;
            Ok((pixels, Some(layers)))
        });
    }
    with_tracer(
        scene,
        options,
        BandsOf {
            scene,
            sampling,
            cancel: options.cancel,
            each: &mut each,
        },
    )
}

/// The one place the shading precision is matched: `work` runs with the
/// tracer of the float type `options.precision` names.
fn with_tracer<W: WithTracer>(scene: &Scene, options: &RenderOptions, work: W) -> W::Output {
    match options.precision {
        ShadingPrecision::Double => work.with(&Tracer::<f64>::new(scene, options)),
        ShadingPrecision::Single => work.with(&Tracer::<f32>::new(scene, options)),
    }
}

/// Work that runs with a tracer of either shading precision.
trait WithTracer {
    type Output;
    fn with<T: Real>(self, tracer: &Tracer<T>) -> Self::Output;
}

/// A render's bands handed to `each` (see [`render_bands`]).
type EachBand<'a, E> = dyn FnMut(&(dyn Fn(Range<usize>) -> Result<BandPixels, Cancelled> + Sync)) -> Result<(), E>
    + 'a;

/// [`render_bands`]' beauty bands at the scene's sampling.
struct BandsOf<'a, 'b, E> {
    scene: &'a Scene,
    sampling: &'a Sampling,
    cancel: Option<&'a AtomicBool>,
    each: &'a mut EachBand<'b, E>,
}

impl<E> WithTracer for BandsOf<'_, '_, E> {
    type Output = Result<(), E>;
    fn with<T: Real>(self, tracer: &Tracer<T>) -> Result<(), E> {
        let (scene, sampling, cancel) = (self.scene, self.sampling, self.cancel);
        (self.each)(&|range| {
            Ok((
                sampling::band_rows(tracer, scene, sampling, range, cancel)?.0,
                None,
            ))
        })
    }
}

/// What each band of [`render_bands`] holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Passes {
    /// The beauty film alone.
    Beauty,
    /// The beauty and the AOV layers (contract 6.2), shaded in f64.
    WithLayers,
}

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
    let sampling = Sampling::of(scene);
    let Sampling::Fixed(offsets) = &sampling else {
        let rows = band_rows(scene.width);
        let mut out = vec![O::default(); per_row * rows.min(height)];
        return bands_of(scene, &sampling, options, Passes::Beauty, rows, |band| {
            let here = &mut out[..per_row * band.film.height as usize];
            here.par_chunks_mut(per_row)
                .zip(band.film.pixels.par_chunks(width.max(1)))
                .for_each(|(o, row)| consume(row, o));
            emit(here);
            Ok(())
        });
    };
    let pool = rayon::current_num_threads();
    let queue = RowQueue {
        width,
        height,
        per_row,
        offsets,
        cancel: options.cancel,
        workers: options.workers.map_or(pool, |w| w.get().min(pool)),
    };
    with_tracer(
        scene,
        options,
        QueuedRows {
            queue: &queue,
            consume: &consume,
            emit: &mut emit,
            out: PhantomData,
        },
    )
}

/// [`render_rows_into`]'s rows at fixed sampling through a [`RowQueue`],
/// each coded by `consume` and emitted in order through `emit`.
struct QueuedRows<'a, O, C, M> {
    queue: &'a RowQueue<'a>,
    consume: &'a C,
    emit: &'a mut M,
    /// The rows' element type, which `consume` writes and `emit` takes.
    out: PhantomData<fn(&mut [O])>,
}

impl<O, C, M> WithTracer for QueuedRows<'_, O, C, M>
where
    O: Copy + Default + Send + Sync,
    C: Fn(&[[f64; 4]], &mut [O]) + Sync,
    M: FnMut(&[O]) + Send,
{
    type Output = Result<(), Cancelled>;
    fn with<T: Real>(self, tracer: &Tracer<T>) -> Result<(), Cancelled> {
        let row = traced(tracer, self.queue.offsets, self.queue.cancel, self.consume);
        self.queue.render(&row, self.emit)
    }
}

/// A row of `tracer` coded by `consume`.
fn traced<'a, T: Real, O>(
    tracer: &'a Tracer<T>,
    offsets: &'a [[f64; 2]],
    cancel: Option<&'a AtomicBool>,
    consume: &'a (impl Fn(&[[f64; 4]], &mut [O]) + Sync),
) -> impl Fn(usize, &mut [[f64; 4]], &mut [O]) + Sync + 'a {
    move |y, pixels, out| {
        tracer.fixed_row(y, offsets, cancel, pixels);
        consume(pixels, out);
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
    fn render<O: Copy + Default + Send + Sync>(
        &self,
        row: &(impl Fn(usize, &mut [[f64; 4]], &mut [O]) + Sync),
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
                let mut out = spare
                    .take()
                    .unwrap_or_else(|| vec![O::default(); self.per_row]);
                row(y, &mut pixels, &mut out);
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
