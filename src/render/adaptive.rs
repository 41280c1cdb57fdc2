//! `samples: "auto"`: spend rays only where a pixel needs them.
//!
//! Pass 1 takes a 2 x 2 stratified estimate of every pixel. The mean of a
//! symmetric 2 x 2 pattern integrates any linear gradient exactly, so a smooth
//! pixel needs nothing more, however steep its gradient. A pixel is refined when
//! - its four rays saw different surfaces (a silhouette, the floor's edge), or
//!   their display-space values jump by more than 16 x tolerance (a spot cone's
//!   edge, a highlight's core): these also refine their 8 neighbours, which
//!   catches a feature narrower than a pixel that only a neighbour's rays touched;
//! - a neighbour's rays saw another set of surfaces than its own: an edge runs
//!   between the two pixels' rays (the horizon between sample rows);
//! - or the twist `|v00 + v11 - v01 - v10|`, the part of the pixel a linear
//!   function cannot explain, exceeds the tolerance (curvature in a highlight).
//!
//! Refined pixels are re-rendered in pass 2 with the full `max`-ray pattern, so
//! they equal a fixed-`max` render of that pixel bit for bit.
//!
//! With [`Refinement::Graded`] (a library variant, for the chart) a refined
//! pixel takes the 4 x 4 grid first, unless it holds an edge: its own four
//! rays met two surfaces or jumped, or a neighbour's pass-1 value lies a jump
//! away (the 4 x 4 grid's outer rays are 1/8 pixel from the border, the 8 x 8
//! grid's 1/16: a sliver of an edge between the two is missed by 16 rays and
//! seen by 64). It keeps the 16-ray value (a fixed-16 render's, bit for bit)
//! unless that step is still uncertain: its 16 rays met more than one surface,
//! or one that none of the 3 x 3 pixels' pass-1 rays share, or its display
//! value moved by more than the tolerance from the four-ray mean. For a
//! smooth pixel the 2 x 2 and 4 x 4 grids are midpoint rules of spacing h and
//! h / 2, whose errors fall as h², so the 16-ray error is about a third of
//! that move. Edges and the uncertain take the full pattern. The cell-centre
//! grids 2 x 2, 4 x 4 and 8 x 8 share no point, so no ray is reused: a pixel
//! that goes on to 64 costs 84 rays.

use std::ops::Range;
use std::sync::atomic::AtomicBool;
use std::sync::OnceLock;

use rayon::prelude::*;

use super::shading::Real;
use super::tracer::{LaneSamples, Tracer, SEEN_BACKGROUND, SEEN_FLOOR, SEEN_OBJECT};
use super::{cancelled, sample_pattern, Cancelled};
use crate::colour::srgb_encode;
use crate::lanes::{self, LaneKernel, Vector, VectorMask, MAX_LANES};
use crate::scene::{Refinement, Scene};

/// The pattern a pixel's value is the mean of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Taken {
    /// Pass 1's 2 x 2 grid.
    Coarse,
    /// The 4 x 4 grid (graded refinement only).
    Middle,
    /// The full `max`-ray pattern.
    Full,
}

/// Rays of the graded refinement's middle step (the 4 x 4 grid).
pub(super) const MIDDLE_RAYS: u32 = 16;

/// Display-space value of a linear premultiplied channel: exposure, clamp, sRGB
/// OETF (a decision aid only; it never reaches an output file).
///
/// The OETF is tabulated at the 2^16-pattern steps of `l`'s f32 bits and
/// interpolated linearly in the low 16 bits, which within a binade is linear
/// in `l`: off the exact f64 OETF by under 3e-6 (a test holds it to that),
/// under a thousandth of the default tolerance, for a table lookup instead of
/// a `powf` per channel (which took a quarter of an adaptive render).
///
/// [`lanes::lerp_bits_with`] gives the same values many at a time.
#[inline(always)]
fn display(table: &DisplayTable, linear: f64, scale: f64) -> f32 {
    lanes::lerp_bits(table, display_linear(linear, scale))
}

/// The table's argument: the exposed value clamped to [0, 1] (-0.0 reads as
/// 0.0 in the table, whose display value differs only in the sign of zero,
/// which no jump or twist can see; NaN takes 1.0's entry).
#[inline(always)]
fn display_linear(linear: f64, scale: f64) -> f32 {
    (linear * scale).clamp(0.0, 1.0) as f32
}

/// Entries of [`display_table`]: every f32 whose low 16 bits are zero, from
/// 0 to the one after 1.0.
const DISPLAY_ENTRIES: usize = (0x3F80_0000 >> 16) + 2;

/// The OETF at every f32 whose low 16 bits are zero.
type DisplayTable = [f32; DISPLAY_ENTRIES];

/// The OETF at every f32 whose low 16 bits are zero, from 0 to just past 1.
fn display_table() -> &'static DisplayTable {
    static TABLE: OnceLock<Box<DisplayTable>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut table = Box::new([0.0; DISPLAY_ENTRIES]);
        for (i, entry) in (0u32..).zip(table.iter_mut()) {
            *entry = srgb_encode(f64::from(f32::from_bits(i << 16))) as f32;
        }
        table
    })
}

/// Pass 1's verdict on one pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum Refine {
    /// Four rays suffice.
    #[default]
    Settled,
    /// Re-render this pixel with the full pattern.
    Pixel,
    /// Re-render this pixel and its 8 neighbours (a feature may be narrower
    /// than a pixel and touch only a neighbour's rays).
    Neighbourhood,
}

/// The pass-1 rule for pixels whose four rays met one surface and are not
/// all equal: their display-space jump and twist, for every lane of four ray
/// vectors (in pattern order). Loops over lanes with no branch, inlined into
/// the lane kernel, so they vectorise.
#[inline(always)]
fn display_verdicts<V: Vector>(
    rays: &[[V; 4]; 4],
    tolerance: f64,
    scale: f64,
    table: &DisplayTable,
    isa: lanes::Isa,
) -> [Refine; MAX_LANES] {
    // The 12 colour values of each lane through the table at once (a
    // gather per vector, where a loop of scalar lookups did not vectorise):
    // linear[(ray * 3 + channel) * N + lane].
    let n = V::N;
    let mut linear = [0.0f32; 12 * MAX_LANES];
    for (k, ray) in rays.iter().enumerate() {
        for c in 0..3 {
            let channel = ray[c].to_array();
            for i in 0..n {
                linear[(k * 3 + c) * n + i] = display_linear(channel[i], scale);
            }
        }
    }
    let mut shown = [0.0f32; 12 * MAX_LANES];
    if lanes::lerp_bits_with(isa, table, &linear[..12 * n], &mut shown[..12 * n]).is_err() {
        // Never: the slices are as long as each other and the table is
        // fixed. Were it refused, refining every pixel is still exact.
        return [Refine::Pixel; MAX_LANES];
    }
    // values[channel][ray][lane]
    let mut values = [[[0.0f32; MAX_LANES]; 4]; 4];
    for (k, ray) in rays.iter().enumerate() {
        for c in 0..3 {
            values[c][k][..n].copy_from_slice(&shown[(k * 3 + c) * n..][..n]);
        }
        let alpha = ray[3].to_array();
        for i in 0..n {
            values[3][k][i] = alpha[i] as f32;
        }
    }
    let (mut jump, mut twist) = ([0.0f32; MAX_LANES], [0.0f32; MAX_LANES]);
    for [v0, v1, v2, v3] in &values {
        for i in 0..V::N {
            let (lo, hi) = (
                v0[i].min(v1[i]).min(v2[i].min(v3[i])),
                v0[i].max(v1[i]).max(v2[i].max(v3[i])),
            );
            jump[i] = jump[i].max(hi - lo);
            // Pattern order: (¼,¼), (¾,¼), (¼,¾), (¾,¾).
            twist[i] = twist[i].max((v0[i] + v3[i] - v1[i] - v2[i]).abs());
        }
    }
    let mut verdicts = [Refine::Settled; MAX_LANES];
    for i in 0..V::N {
        verdicts[i] = if f64::from(jump[i]) > 16.0 * tolerance {
            Refine::Neighbourhood
        } else if f64::from(twist[i]) > tolerance {
            Refine::Pixel
        } else {
            Refine::Settled
        };
    }
    verdicts
}

/// Pass 1 over one row: the four coarse rays of a vector of neighbouring
/// pixels at once, then the decision for each pixel. Which surfaces the rays
/// met, whether they met two and whether all four are equal are mask
/// operations on the lanes; only the pixels left after those (one surface,
/// values that differ) go through the display-space rule, lane by lane.
struct CoarseRow<'a, T> {
    tracer: &'a Tracer<T>,
    y: u32,
    coarse: &'a [[f64; 2]],
    tolerance: f64,
    scale: f64,
    /// [`display_table`], fetched once per row.
    table: &'a DisplayTable,
    /// The row's means (of the four rays, in pattern order), verdicts and the
    /// surfaces its rays met (`SEEN_*` bits).
    row: &'a mut [[f64; 4]],
    refine: &'a mut [Refine],
    seen: &'a mut [u8],
}

impl<T: Real> LaneKernel for CoarseRow<'_, T> {
    type Output = ();

    #[inline(always)]
    fn run<V: Vector>(self) {
        let py = f64::from(self.y);
        let width = self.row.len();
        let [c0, c1, c2, c3] = [0, 1, 2, 3].map(|k| self.coarse[k]);
        for x0 in (0..width).step_by(V::N) {
            let x = V::from_fn(|i| (x0 + i) as f64);
            // (No closures here: a closure does not inherit the kernel's
            // target features; see `crate::lanes`.)
            let rays = [
                self.tracer
                    .trace_lanes(x + V::splat(c0[0]), V::splat(py + c0[1])),
                self.tracer
                    .trace_lanes(x + V::splat(c1[0]), V::splat(py + c1[1])),
                self.tracer
                    .trace_lanes(x + V::splat(c2[0]), V::splat(py + c2[1])),
                self.tracer
                    .trace_lanes(x + V::splat(c3[0]), V::splat(py + c3[1])),
            ];
            let mean = mean_of_four(&rays);
            let mean = [
                mean[0].to_array(),
                mean[1].to_array(),
                mean[2].to_array(),
                mean[3].to_array(),
            ];
            let Surfaces {
                floor,
                object,
                background,
                mixed,
                equal,
            } = Surfaces::of(&rays);
            let lanes = V::N.min(width - x0);
            let verdicts = if (!(mixed | equal)).any() {
                let rgba = [rays[0].rgba, rays[1].rgba, rays[2].rgba, rays[3].rgba];
                display_verdicts(
                    &rgba,
                    self.tolerance,
                    self.scale,
                    self.table,
                    self.tracer.isa,
                )
            } else {
                [Refine::Settled; MAX_LANES]
            };
            for i in 0..lanes {
                let refine = if mixed.lane(i) {
                    Refine::Neighbourhood
                } else if equal.lane(i) {
                    // Four identical rays (background, flat colour).
                    Refine::Settled
                } else {
                    verdicts[i]
                };
                self.row[x0 + i] = [mean[0][i], mean[1][i], mean[2][i], mean[3][i]];
                self.refine[x0 + i] = refine;
                self.seen[x0 + i] = (if floor.lane(i) { SEEN_FLOOR } else { 0 })
                    | (if object.lane(i) { SEEN_OBJECT } else { 0 })
                    | (if background.lane(i) {
                        SEEN_BACKGROUND
                    } else {
                        0
                    });
            }
        }
    }
}

/// The four rays' mean per channel, as the scalar sum in pattern order from
/// 0 gives it.
#[inline(always)]
fn mean_of_four<V: Vector>(rays: &[LaneSamples<V>; 4]) -> [V; 4] {
    let quarter = V::splat(0.25);
    let mut mean = [V::splat(0.0); 4];
    for ray in rays {
        mean = [
            mean[0] + ray.rgba[0],
            mean[1] + ray.rgba[1],
            mean[2] + ray.rgba[2],
            mean[3] + ray.rgba[3],
        ];
    }
    // (No closures here, `map` neither: a closure does not inherit the
    // kernel's target features; see `crate::lanes`.)
    [
        mean[0] * quarter,
        mean[1] * quarter,
        mean[2] * quarter,
        mean[3] * quarter,
    ]
}

/// What four rays of each lane's pixel met, as masks.
struct Surfaces<M> {
    /// Some ray met the floor; the object; nothing.
    floor: M,
    object: M,
    background: M,
    /// The rays met different surfaces.
    mixed: M,
    /// The four rays' values are identical.
    equal: M,
}

impl<M: VectorMask> Surfaces<M> {
    #[inline(always)]
    fn of<V: Vector<Mask = M>>(rays: &[LaneSamples<V>; 4]) -> Surfaces<M> {
        let first = &rays[0];
        let none = M::splat(false);
        let (mut floor, mut object, mut background) = (none, none, none);
        let (mut mixed, mut equal) = (none, !none);
        for ray in rays {
            floor = floor | ray.on_floor;
            object = object | ray.on_object;
            background = background | !(ray.on_floor | ray.on_object);
            let (f, o) = (ray.on_floor, ray.on_object);
            mixed = mixed
                | (f & !first.on_floor)
                | (first.on_floor & !f)
                | (o & !first.on_object)
                | (first.on_object & !o);
            for c in 0..4 {
                equal = equal & ray.rgba[c].equals(first.rgba[c]);
            }
        }
        Surfaces {
            floor,
            object,
            background,
            mixed,
            equal,
        }
    }
}

/// The largest display-space change between two linear premultiplied pixels
/// (alpha as it is).
fn display_change(table: &DisplayTable, a: &[f64; 4], b: &[f64; 4], scale: f64) -> f64 {
    let colour = (0..3).fold(0.0f32, |m, c| {
        m.max((display(table, a[c], scale) - display(table, b[c], scale)).abs())
    });
    f64::from(colour).max((a[3] - b[3]).abs())
}

/// Pass 2 over one row: each pixel's planned pattern ([`Taken::Full`] is
/// traced; [`Taken::Middle`] is traced and kept, or followed by the full
/// pattern where it is still uncertain: see the module's documentation),
/// `N` rays at once. `taken` holds the plan on entry, the outcome on return.
struct RefineRow<'a, T> {
    tracer: &'a Tracer<T>,
    y: u32,
    middle: &'a [[f64; 2]],
    fine: &'a [[f64; 2]],
    tolerance: f64,
    scale: f64,
    table: &'a DisplayTable,
    /// Pass 1's surface sets of the rows above, of this row and below (the
    /// row itself where there is none).
    seen: [&'a [u8]; 3],
    /// Pass 1's means on entry, the pixels on return.
    row: &'a mut [[f64; 4]],
    taken: &'a mut [Taken],
}

impl<T: Real> LaneKernel for RefineRow<'_, T> {
    type Output = ();

    #[inline(always)]
    fn run<V: Vector>(self) {
        let width = self.row.len();
        for x in 0..width {
            if self.taken[x] == Taken::Middle {
                let (mean, surfaces) =
                    self.tracer
                        .pixel_and_surfaces_lanes::<V>(x as u32, self.y, self.middle);
                let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
                let shared = self
                    .seen
                    .iter()
                    .all(|row| row[x0..=x1].iter().all(|&s| s & surfaces != 0));
                let settled = surfaces.count_ones() == 1
                    && shared
                    && display_change(self.table, &mean, &self.row[x], self.scale)
                        <= self.tolerance;
                if settled {
                    self.row[x] = mean;
                } else {
                    self.taken[x] = Taken::Full;
                }
            }
            if self.taken[x] == Taken::Full {
                self.row[x] = self.tracer.pixel_lanes::<V>(x as u32, self.y, self.fine);
            }
        }
    }
}

/// `out[x] = f(v[x - 1], v[x], v[x + 1])` of `key`s, the ends taking
/// themselves for the missing neighbour (`f` is idempotent: min, max, or).
/// Three shifted slices, so that the loop vectorises.
#[inline(always)]
fn across<T: Copy>(v: &[T], out: &mut [u8], key: impl Fn(T) -> u8, f: impl Fn(u8, u8) -> u8) {
    let n = v.len().min(out.len());
    match n {
        0 => {}
        1 => out[0] = key(v[0]),
        _ => {
            out[0] = f(key(v[0]), key(v[1]));
            out[n - 1] = f(key(v[n - 2]), key(v[n - 1]));
            for (((o, &l), &c), &r) in out[1..n - 1]
                .iter_mut()
                .zip(&v[..n - 2])
                .zip(&v[1..n - 1])
                .zip(&v[2..n])
            {
                *o = f(f(key(l), key(c)), key(r));
            }
        }
    }
}

/// Pass 1's verdicts and surface sets over each pixel's 3 x 3 window.
///
/// A pixel is re-rendered when it is not settled, or any pixel of its window
/// asks for its neighbourhood or saw another set of surfaces. The pixel is in
/// its own window, so "a neighbour saw another set" is "the window's least
/// and greatest sets differ"; each is a pass along each row (here), then one
/// down three rows ([`Windows::rerender_row`]): a few byte operations per
/// pixel instead of nine comparisons (which took a sixth of an adaptive
/// render). At the image's edges the window is what lies inside.
struct Windows {
    width: usize,
    /// Per pixel, over it and its left and right neighbours: the least and
    /// greatest `SEEN_*` sets, and 1 where one asks for its neighbourhood.
    least: Vec<u8>,
    most: Vec<u8>,
    asks: Vec<u8>,
}

impl Windows {
    /// The row windows of pass 1's `refine` and `seen` (rows of `width`).
    fn new(refine: &[Refine], seen: &[u8], width: usize) -> Self {
        let width = width.max(1);
        let mut windows = Windows {
            width,
            least: vec![0; seen.len()],
            most: vec![0; seen.len()],
            asks: vec![0; seen.len()],
        };
        windows
            .least
            .par_chunks_mut(width)
            .zip(windows.most.par_chunks_mut(width))
            .zip(windows.asks.par_chunks_mut(width))
            .zip(refine.par_chunks(width).zip(seen.par_chunks(width)))
            .for_each(|(((least, most), asks), (refine, seen))| {
                across(seen, least, |s| s, u8::min);
                across(seen, most, |s| s, u8::max);
                across(
                    refine,
                    asks,
                    |r| u8::from(r == Refine::Neighbourhood),
                    |a, b| a | b,
                );
            });
        windows
    }

    /// Rows `y - 1`, `y` and `y + 1` of `v`, an edge row standing in for a
    /// missing one.
    fn three<'v>(&self, v: &'v [u8], y: usize) -> [&'v [u8]; 3] {
        let (width, last) = (self.width, v.len() / self.width - 1);
        [y.saturating_sub(1), y, (y + 1).min(last)].map(|r| &v[r * width..][..width])
    }

    /// Row `y`'s plan before grading: [`Taken::Full`] where the pixel is
    /// re-rendered, else [`Taken::Coarse`] (`refine` is row `y` of pass 1's
    /// verdicts; `out` as long).
    fn rerender_row(&self, refine: &[Refine], y: usize, out: &mut [Taken]) {
        let [l0, l1, l2] = self.three(&self.least, y);
        let [m0, m1, m2] = self.three(&self.most, y);
        let [a0, a1, a2] = self.three(&self.asks, y);
        let n = out.len().min(refine.len()).min(self.width);
        for x in 0..n {
            let needed = (refine[x] != Refine::Settled)
                | ((a0[x] | a1[x] | a2[x]) != 0)
                | (l0[x].min(l1[x]).min(l2[x]) != m0[x].max(m1[x]).max(m2[x]));
            out[x] = if needed { Taken::Full } else { Taken::Coarse };
        }
    }
}

/// Rows `rows` of the film, and the pattern each of their pixels took.
///
/// A pixel's verdict reads its 8 neighbours' pass-1 results, so pass 1 runs
/// over `rows` and one row beyond each end (within the image); those extra
/// rows' means are dropped.
pub(super) fn run<T: Real>(
    tracer: &Tracer<T>,
    scene: &Scene,
    rows: Range<usize>,
    tolerance: f64,
    max: u32,
    refinement: Refinement,
    cancel: Option<&AtomicBool>,
) -> Result<(Vec<[f64; 4]>, Vec<Taken>), Cancelled> {
    let mut band = PassOne::new(scene, rows);
    band.render(tracer, tolerance, cancel)?;
    // With `max` at most 16 there is no step between coarse and full.
    let graded = refinement == Refinement::Graded && max > MIDDLE_RAYS;
    let mut taken = band.plan(graded, tolerance, tracer.display_scale);
    band.refine(tracer, &mut taken, tolerance, max, cancel)?;
    // The pattern of each pixel: what the AOV layers must sample too.
    Ok((band.pixels, taken))
}

/// A band's pass 1: the coarse means of its rows (and of one row beyond
/// each end, within the image), and each seen pixel's verdict and surfaces.
struct PassOne {
    width: usize,
    /// The band's rows of the image.
    rows: Range<usize>,
    /// `rows` and the rows beyond them that pass 1 looks at.
    seen_rows: Range<usize>,
    /// The band's means (pass 1), then its pixels (pass 2).
    pixels: Vec<[f64; 4]>,
    /// The means of the row above the band and of the row below it.
    above: Vec<[f64; 4]>,
    below: Vec<[f64; 4]>,
    /// Per seen pixel: what pass 1 decided, and the surfaces its rays met.
    refine: Vec<Refine>,
    seen: Vec<u8>,
}

impl PassOne {
    fn new(scene: &Scene, rows: Range<usize>) -> PassOne {
        let (width, height) = (scene.width as usize, scene.height as usize);
        let seen_rows = rows.start.saturating_sub(1)..(rows.end + 1).min(height);
        PassOne {
            width,
            pixels: vec![[0.0; 4]; width * rows.len()],
            above: vec![[0.0; 4]; width],
            below: vec![[0.0; 4]; width],
            refine: vec![Refine::Settled; width * seen_rows.len()],
            seen: vec![0u8; width * seen_rows.len()],
            rows,
            seen_rows,
        }
    }

    /// Pass 1 over the seen rows: the band's means straight into its pixels,
    /// the rows beyond it into the scratch rows.
    fn render<T: Real>(
        &mut self,
        tracer: &Tracer<T>,
        tolerance: f64,
        cancel: Option<&AtomicBool>,
    ) -> Result<(), Cancelled> {
        let (width, seen_rows) = (self.width, self.seen_rows.clone());
        let coarse = sample_pattern(4);
        let mut means: Vec<&mut [[f64; 4]]> = Vec::with_capacity(seen_rows.len());
        if seen_rows.start < self.rows.start {
            means.push(&mut self.above);
        }
        means.extend(self.pixels.chunks_mut(width.max(1)));
        if seen_rows.end > self.rows.end {
            means.push(&mut self.below);
        }
        means
            .into_par_iter()
            .zip(self.refine.par_chunks_mut(width))
            .zip(self.seen.par_chunks_mut(width))
            .enumerate()
            .for_each(|(i, ((row, refine), seen))| {
                if cancelled(cancel).is_err() {
                    return;
                }
                let kernel = CoarseRow {
                    tracer,
                    y: (seen_rows.start + i) as u32,
                    coarse: &coarse,
                    tolerance,
                    scale: tracer.display_scale,
                    table: display_table(),
                    row,
                    refine,
                    seen,
                };
                lanes::dispatch(tracer.isa, kernel);
            });
        cancelled(cancel)
    }

    /// The pass-1 means of seen row `yy` (0 is the first seen row).
    fn mean_row(&self, yy: usize) -> &[[f64; 4]] {
        let image_y = self.seen_rows.start + yy;
        if image_y < self.rows.start {
            &self.above
        } else if image_y >= self.rows.end {
            &self.below
        } else {
            &self.pixels[(image_y - self.rows.start) * self.width..][..self.width]
        }
    }

    /// Whether graded pixel `x` of seen row `y` holds an edge: its own rays
    /// met two surfaces or jumped, or a neighbour's pass-1 value lies a jump
    /// away.
    fn holds_edge(&self, x: usize, y: usize, tolerance: f64, scale: f64) -> bool {
        let width = self.width;
        if self.refine[y * width + x] == Refine::Neighbourhood {
            return true;
        }
        let table = display_table();
        let own = &self.mean_row(y)[x];
        let last = self.seen_rows.len() - 1;
        let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
        (y.saturating_sub(1)..=(y + 1).min(last)).any(|yy| {
            self.mean_row(yy)[x0..=x1]
                .iter()
                .any(|m| display_change(table, own, m, scale) > 16.0 * tolerance)
        })
    }

    /// The plan: which pattern each of the band's pixels takes (see the
    /// module's documentation).
    fn plan(&self, graded: bool, tolerance: f64, scale: f64) -> Vec<Taken> {
        let width = self.width;
        let windows = Windows::new(&self.refine, &self.seen, width);
        let mut taken = vec![Taken::Coarse; width * self.rows.len()];
        taken
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(band_y, taken)| {
                let y = self.rows.start + band_y - self.seen_rows.start;
                windows.rerender_row(&self.refine[y * width..][..width], y, taken);
                if graded {
                    for (x, taken) in taken.iter_mut().enumerate() {
                        if *taken == Taken::Full && !self.holds_edge(x, y, tolerance, scale) {
                            *taken = Taken::Middle;
                        }
                    }
                }
            });
        taken
    }

    /// Pass 2: the band's pixels that the plan refines, rendered again with
    /// their pattern over the pass-1 means.
    fn refine<T: Real>(
        &mut self,
        tracer: &Tracer<T>,
        taken: &mut [Taken],
        tolerance: f64,
        max: u32,
        cancel: Option<&AtomicBool>,
    ) -> Result<(), Cancelled> {
        let (width, rows, seen_rows) = (self.width, self.rows.clone(), self.seen_rows.clone());
        let last = seen_rows.len() - 1;
        let middle = sample_pattern(MIDDLE_RAYS);
        let fine = sample_pattern(max.max(4));
        let seen = &self.seen;
        self.pixels
            .par_chunks_mut(width)
            .zip(taken.par_chunks_mut(width))
            .enumerate()
            .for_each(|(band_y, (row, taken))| {
                if cancelled(cancel).is_err() {
                    return;
                }
                let y = rows.start + band_y - seen_rows.start;
                let seen_row = |yy: usize| &seen[yy * width..(yy + 1) * width];
                let kernel = RefineRow {
                    tracer,
                    y: (rows.start + band_y) as u32,
                    middle: &middle,
                    fine: &fine,
                    tolerance,
                    scale: tracer.display_scale,
                    table: display_table(),
                    seen: [
                        seen_row(y.saturating_sub(1)),
                        seen_row(y),
                        seen_row((y + 1).min(last)),
                    ],
                    row,
                    taken,
                };
                lanes::dispatch(tracer.isa, kernel);
            });
        cancelled(cancel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The nine comparisons per pixel the windows replace, as they were
    /// written: re-render a pixel that is not settled, or whose 3 x 3 window
    /// (clipped to the image) holds one that asks for its neighbourhood or
    /// saw another set of surfaces.
    fn rerender_by_comparisons(
        refine: &[Refine],
        seen: &[u8],
        width: usize,
        y: usize,
    ) -> Vec<bool> {
        let last = seen.len() / width - 1;
        let (y0, y1) = (y.saturating_sub(1), (y + 1).min(last));
        (0..width)
            .map(|x| {
                let i = y * width + x;
                let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
                let mut needed = refine[i] != Refine::Settled;
                for yy in y0..=y1 {
                    for j in yy * width + x0..=yy * width + x1 {
                        needed |= (refine[j] == Refine::Neighbourhood) | (seen[j] != seen[i]);
                    }
                }
                needed
            })
            .collect()
    }

    #[test]
    fn the_windows_plan_what_nine_comparisons_do() {
        // A small xorshift: sparse verdicts and runs of one surface set, as
        // pass 1 gives, and dense noise.
        let mut rng = crate::test_rng::XorShift::new(0x9E37_79B9_7F4A_7C15);
        let mut next = move || rng.next_u64();
        let (mut planned, mut pixels) = (0, 0);
        for (width, height) in [(1, 1), (1, 9), (9, 1), (2, 2), (7, 5), (33, 17), (64, 3)] {
            for density in [2u64, 8, 64] {
                let n = width * height;
                let refine: Vec<Refine> = (0..n)
                    .map(|_| match next() % (density * 2) {
                        0 => Refine::Neighbourhood,
                        1 => Refine::Pixel,
                        _ => Refine::Settled,
                    })
                    .collect();
                let mut set = SEEN_OBJECT;
                let seen: Vec<u8> = (0..n)
                    .map(|_| {
                        if next() % density == 0 {
                            set = [
                                SEEN_BACKGROUND,
                                SEEN_OBJECT,
                                SEEN_FLOOR,
                                SEEN_OBJECT | SEEN_FLOOR,
                            ][(next() % 4) as usize];
                        }
                        set
                    })
                    .collect();
                let windows = Windows::new(&refine, &seen, width);
                for y in 0..height {
                    let mut out = vec![Taken::Middle; width];
                    windows.rerender_row(&refine[y * width..][..width], y, &mut out);
                    let expected = rerender_by_comparisons(&refine, &seen, width, y);
                    let got: Vec<bool> = out.iter().map(|&t| t == Taken::Full).collect();
                    assert_eq!(got, expected, "{width} x {height}, 1/{density}, row {y}");
                    assert!(out.iter().all(|&t| t != Taken::Middle));
                    planned += got.iter().filter(|&&b| b).count();
                    pixels += width;
                }
            }
        }
        // Both outcomes were exercised.
        assert!(0 < planned && planned < pixels, "{planned} of {pixels}");
    }

    #[test]
    fn the_display_table_is_within_3e_6_of_the_oetf() {
        let mut worst = 0.0f64;
        for k in 0..=200_000u32 {
            let l = f64::from(k) / 200_000.0;
            let l = l * l; // dense near 0, where the curve bends most
            let exact = srgb_encode(f64::from(l as f32));
            worst = worst.max((f64::from(display(display_table(), l, 1.0)) - exact).abs());
        }
        assert!(worst < 3e-6, "{worst:e}");
        let t = display_table();
        assert_eq!(display(t, 2.0, 1.0), 1.0);
        assert_eq!(display(t, -1.0, 1.0), 0.0);
        assert_eq!(display(t, 0.25, 4.0), 1.0);
    }
}
