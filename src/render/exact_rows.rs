//! Rows shaded in f32 whose codes are those of the f64 rows, bit for bit.
//!
//! Where the caller's codes are a non-decreasing function of each of a
//! pixel's r, g and b ([`RenderOptions::monotone_codes`]), a pixel whose
//! f32 value `x` has the bound `b` ([`super::bounded`]) has the f64 value
//! in `[x - b, x + b]` (per channel; alpha is exact, the geometry is f64
//! in both), so where the codes of `max(x - b, 0)` and of `x + b` agree,
//! they are the f64 pixel's codes too. The row is shaded in f32 on the
//! widest f32 lanes (two f64 geometry packets per f32 vector on AVX2),
//! coded at both ends of its bounds, and every pixel whose ends disagree,
//! or whose bound is uncertain, is traced again in f64 and coded alone.
//!
//! [`RenderOptions::monotone_codes`]: super::RenderOptions::monotone_codes

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::bounded::{Bounded, BoundedShader};
use super::tracer::{sample_lanes, Seen, Tracer};
use super::{cancelled, RenderOptions};
use crate::lanes::{self, LaneKernel, Simd, Vector, VectorMask};
use crate::scene::Scene;

/// A scene's f32 shaders beside the f64 tracer that gives its geometry and
/// redoes the pixels the f32 bound cannot decide.
pub(super) struct ExactRows<'a> {
    tracer: &'a Tracer<f64>,
    object: BoundedShader,
    floor: Option<BoundedShader>,
    /// Pixels traced again in f64.
    pub(super) recomputed: AtomicUsize,
}

/// A worker's buffers for one row.
#[derive(Default)]
struct Scratch {
    uncertain: Vec<bool>,
    high: Vec<[f64; 4]>,
}

/// Pixels per run whose codes are compared at once (one `memcmp`), before
/// the pixels of a run that differs are looked at one by one.
const RUN: usize = 16;

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

impl<'a> ExactRows<'a> {
    /// The f32 rows of `scene`, or `None` where they do not apply: shadow
    /// rays (f64 geometry per light), `powf` for every power, or a scene
    /// that f32 cannot carry with a relative error.
    pub(super) fn new(
        scene: &Scene,
        tracer: &'a Tracer<f64>,
        options: &RenderOptions,
    ) -> Option<Self> {
        if !options.monotone_codes
            || options.exact_powers
            || tracer.object_shadows.is_some()
            || tracer.floor_shadows.is_some()
        {
            return None;
        }
        let floor = match &scene.floor {
            None => None,
            Some(m) => Some(BoundedShader::new(m, scene.ambient, &scene.lights)?),
        };
        Some(ExactRows {
            tracer,
            object: BoundedShader::new(&scene.material, scene.ambient, &scene.lights)?,
            floor,
            recomputed: AtomicUsize::new(0),
        })
    }

    /// Row `y` at fixed sampling (rays at `offsets`) coded by `consume`
    /// into `out`: the codes `consume` gives the f64 row. `pixels` is the
    /// caller's buffer of the row's width (its values are left unspecified).
    pub(super) fn coded_row<O: Copy + Default + PartialEq>(
        &self,
        y: usize,
        offsets: &[[f64; 2]],
        cancel: Option<&AtomicBool>,
        pixels: &mut [[f64; 4]],
        consume: &impl Fn(&[[f64; 4]], &mut [O]),
        out: &mut [O],
    ) {
        if cancelled(cancel).is_err() {
            return;
        }
        let width = pixels.len();
        let per_pixel = out.len() / width.max(1);
        SCRATCH.with_borrow_mut(|scratch| {
            let Scratch { uncertain, high } = scratch;
            uncertain.resize(width, false);
            high.resize(width, [0.0; 4]);
            lanes::dispatch(
                self.tracer.isa,
                BoundedRow {
                    rows: self,
                    y: y as u32,
                    offsets,
                    low: pixels,
                    high,
                    uncertain,
                },
            );
            consume(pixels, out);
            let mut high_codes = vec![O::default(); out.len()];
            consume(high, &mut high_codes);
            let mut redo = Vec::new();
            let run = RUN * per_pixel;
            for (i, (low, high)) in out.chunks(run).zip(high_codes.chunks(run)).enumerate() {
                let x0 = i * RUN;
                let unsure = &uncertain[x0..(x0 + RUN).min(width)];
                if low == high && !unsure.contains(&true) {
                    continue;
                }
                for (x, (low, high)) in low
                    .chunks_exact(per_pixel)
                    .zip(high.chunks_exact(per_pixel))
                    .enumerate()
                {
                    // Element by element: a slice comparison is a call to
                    // memcmp per pixel.
                    let differ = low.iter().zip(high).fold(false, |d, (l, h)| d | (l != h));
                    if unsure[x] || differ {
                        redo.push((x0 + x) as u32);
                    }
                }
            }
            if redo.is_empty() {
                return;
            }
            self.recomputed.fetch_add(redo.len(), Ordering::Relaxed);
            lanes::dispatch(
                self.tracer.isa,
                RedoPixels {
                    tracer: self.tracer,
                    y: y as u32,
                    offsets,
                    xs: &redo,
                    out: &mut high[..redo.len()],
                },
            );
            for (&x, pixel) in redo.iter().zip(high.iter()) {
                let x = x as usize;
                consume(
                    std::slice::from_ref(pixel),
                    &mut out[x * per_pixel..(x + 1) * per_pixel],
                );
            }
        });
    }
}

/// The f32 shading of one row: each pixel's colour less its bound (at
/// least 0) and plus it, alpha exact, and whether it is uncertain.
struct BoundedRow<'a, 'b> {
    rows: &'a ExactRows<'b>,
    y: u32,
    offsets: &'a [[f64; 2]],
    low: &'a mut [[f64; 4]],
    high: &'a mut [[f64; 4]],
    uncertain: &'a mut [bool],
}

/// Two packets of f64 lanes rounded into one f32 vector, per component.
#[inline(always)]
fn narrow3<V: Vector>(a: [V; 3], b: [V; 3]) -> [V::Single; 3] {
    [
        V::narrow_packets([a[0], b[0]]),
        V::narrow_packets([a[1], b[1]]),
        V::narrow_packets([a[2], b[2]]),
    ]
}

/// Two packets' masks as one mask of f32 lanes.
#[inline(always)]
fn narrow_masks<V: Vector>(a: V::Mask, b: V::Mask) -> <V::Single as Simd>::Mask {
    let (one, zero) = (V::splat(1.0), V::splat(0.0));
    V::narrow_packets([V::select(a, one, zero), V::select(b, one, zero)])
        .gt(<V::Single as Simd>::splat(0.5))
}

/// Packet `k` of an f32 mask.
#[inline(always)]
fn widen_mask<V: Vector>(m: <V::Single as Simd>::Mask, k: usize) -> V::Mask {
    let s = <V::Single as Simd>::splat;
    V::widen_packet(<V::Single as Simd>::select(m, s(1.0), s(0.0)), k).gt(V::splat(0.5))
}

impl BoundedRow<'_, '_> {
    /// The two packets' rays shaded in f32: per packet, the samples (as
    /// `Tracer::trace_lanes` makes them), their bounds (0 off the
    /// surfaces: the background is exact) and uncertain lanes.
    #[inline(always)]
    fn shade<V: Vector>(&self, seen: [&Seen<V>; 2]) -> [([V; 4], V, V::Mask); 2] {
        let tracer = self.rows.tracer;
        let to_eye = narrow3(V::neg3(seen[0].d), V::neg3(seen[1].d));
        let mut rgb = [<V::Single as Simd>::splat(0.0); 3];
        let mut bound = <V::Single as Simd>::splat(0.0);
        let on_object = narrow_masks::<V>(seen[0].on_object, seen[1].on_object);
        let mut uncertain = <<V::Single as Simd>::Mask as VectorMask>::splat(false);
        if on_object.any() {
            let Bounded {
                rgb: lit,
                bound: b,
                uncertain: u,
            } = self.rows.object.shade_lanes(
                on_object,
                narrow3(seen[0].object.point, seen[1].object.point),
                narrow3(seen[0].object.normal, seen[1].object.normal),
                to_eye,
            );
            rgb = lit;
            bound = b;
            uncertain = u & on_object;
        }
        if let Some(shader) = &self.rows.floor {
            let on_floor = narrow_masks::<V>(seen[0].on_floor, seen[1].on_floor);
            if on_floor.any() {
                let Bounded {
                    rgb: lit,
                    bound: b,
                    uncertain: u,
                } = shader.shade_lanes(
                    on_floor,
                    narrow3(seen[0].floor.point, seen[1].floor.point),
                    narrow3(seen[0].floor.normal, seen[1].floor.normal),
                    to_eye,
                );
                rgb = <V::Single as Simd>::select3(on_floor, lit, rgb);
                bound = <V::Single as Simd>::select(on_floor, b, bound);
                uncertain = uncertain | (u & on_floor);
            }
        }
        let bg = tracer.background_premultiplied;
        [
            packet::<V>(seen[0], rgb, bound, uncertain, 0, bg),
            packet::<V>(seen[1], rgb, bound, uncertain, 1, bg),
        ]
    }
}

/// Packet `k` of the f32 lanes as samples, bounds and uncertain lanes
/// (no closure: see `crate::lanes`).
#[inline(always)]
fn packet<V: Vector>(
    seen: &Seen<V>,
    rgb: [V::Single; 3],
    bound: V::Single,
    uncertain: <V::Single as Simd>::Mask,
    k: usize,
    background_premultiplied: [f64; 4],
) -> ([V; 4], V, V::Mask) {
    let hit = seen.on_object | seen.on_floor;
    let rgb = [
        V::widen_packet(rgb[0], k),
        V::widen_packet(rgb[1], k),
        V::widen_packet(rgb[2], k),
    ];
    (
        sample_lanes(hit, rgb, background_premultiplied),
        V::select(hit, V::widen_packet(bound, k), V::splat(0.0)),
        widen_mask::<V>(uncertain, k),
    )
}

/// Pixel columns `x0 ..` as f64 lanes, as `FixedRow` forms them.
#[inline(always)]
fn columns<V: Vector>(x0: usize) -> V {
    V::from_fn(|i| f64::from((x0 + i) as u32))
}

impl LaneKernel for BoundedRow<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn run<V: Vector>(self) {
        let tracer = self.rows.tracer;
        let packets = V::PER_SINGLE;
        let step = V::N * packets;
        let inv = 1.0 / self.offsets.len() as f64;
        let py = f64::from(self.y);
        let width = self.low.len();
        for x0 in (0..width).step_by(step) {
            let mut acc = [[V::splat(0.0); 4]; 2];
            let mut bound = [V::splat(0.0); 2];
            let mut uncertain = [V::Mask::splat(false); 2];
            let (x_a, x_b) = (columns::<V>(x0), columns::<V>(x0 + (packets - 1) * V::N));
            for &[ox, oy] in self.offsets {
                let y = V::splat(py + oy);
                let seen_a = tracer.hits_lanes(x_a + V::splat(ox), y);
                let seen_b = if packets == 2 {
                    tracer.hits_lanes(x_b + V::splat(ox), y)
                } else {
                    seen_a
                };
                let shaded = self.shade([&seen_a, &seen_b]);
                for k in 0..packets {
                    let (s, b, u) = shaded[k];
                    acc[k] = [
                        acc[k][0] + s[0],
                        acc[k][1] + s[1],
                        acc[k][2] + s[2],
                        acc[k][3] + s[3],
                    ];
                    bound[k] = bound[k] + b;
                    uncertain[k] = uncertain[k] | u;
                }
            }
            let inv = V::splat(inv);
            let above = V::splat(1.0 + 1e-9);
            for k in 0..packets {
                let start = x0 + k * V::N;
                if start >= width {
                    break;
                }
                let n = V::N.min(width - start);
                let mean = [
                    acc[k][0] * inv,
                    acc[k][1] * inv,
                    acc[k][2] * inv,
                    acc[k][3] * inv,
                ];
                let largest = V::select(mean[0].gt(mean[1]), mean[0], mean[1]);
                let largest = V::select(largest.gt(mean[2]), largest, mean[2]);
                // The mean of the bounds, and the two means' own roundings
                // (a few 2^-53 of the larger).
                let b = bound[k] * inv * above + largest * V::splat(1e-12);
                V::store_pixels(
                    [
                        less_at_least_0(mean[0], b),
                        less_at_least_0(mean[1], b),
                        less_at_least_0(mean[2], b),
                        mean[3],
                    ],
                    &mut self.low[start..start + n],
                );
                V::store_pixels(
                    [mean[0] + b, mean[1] + b, mean[2] + b, mean[3]],
                    &mut self.high[start..start + n],
                );
                let unsure = &mut self.uncertain[start..start + n];
                if uncertain[k].any() {
                    for (i, u) in unsure.iter_mut().enumerate() {
                        *u = uncertain[k].lane(i);
                    }
                } else {
                    unsure.fill(false);
                }
            }
        }
    }
}

/// `max(c - b, 0)` (no closure: see `crate::lanes`).
#[inline(always)]
fn less_at_least_0<V: Vector>(c: V, b: V) -> V {
    let l = c - b;
    V::select(l.gt(V::splat(0.0)), l, V::splat(0.0))
}

/// Pixels `xs` of row `y` traced in f64, into `out` (one per pixel).
struct RedoPixels<'a> {
    tracer: &'a Tracer<f64>,
    y: u32,
    offsets: &'a [[f64; 2]],
    xs: &'a [u32],
    out: &'a mut [[f64; 4]],
}

impl LaneKernel for RedoPixels<'_> {
    type Output = ();

    /// `V::N` pixels at a time, a pixel per lane, each lane's rays summed
    /// in pattern order: lane `i` is what `FixedRow` gives pixel `xs[i]`,
    /// bit for bit (lanes are independent).
    #[inline(always)]
    fn run<V: Vector>(self) {
        for (xs, out) in self.xs.chunks(V::N).zip(self.out.chunks_mut(V::N)) {
            // Spare lanes repeat the last pixel.
            let x = V::from_fn(|i| f64::from(xs[i.min(xs.len() - 1)]));
            self.tracer.pixel_means(x, self.y, self.offsets, out);
        }
    }
}
