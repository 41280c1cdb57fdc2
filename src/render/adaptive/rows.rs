//! The row kernels of the two passes: four rays per pixel and their verdict
//! (pass 1), then each pixel's planned pattern over its means (pass 2).

use super::display::{display_change, display_verdicts, DisplayTable};
use super::{Refine, Taken};
use crate::lanes::{LaneKernel, Vector, VectorMask, MAX_LANES};
use crate::render::shading::Real;
use crate::render::tracer::{LaneSamples, Tracer, SEEN_BACKGROUND, SEEN_FLOOR, SEEN_OBJECT};

/// Pass 1 over one row: the four coarse rays of a vector of neighbouring
/// pixels at once, then the decision for each pixel. Which surfaces the rays
/// met, whether they met two and whether all four are equal are mask
/// operations on the lanes; only the pixels left after those (one surface,
/// values that differ) go through the display-space rule, lane by lane.
pub(super) struct CoarseRow<'a, T> {
    pub(super) tracer: &'a Tracer<T>,
    pub(super) y: u32,
    pub(super) coarse: &'a [[f64; 2]],
    pub(super) tolerance: f64,
    pub(super) scale: f64,
    /// [`display_table`], fetched once per row.
    pub(super) table: &'a DisplayTable,
    /// The row's means (of the four rays, in pattern order), verdicts and the
    /// surfaces its rays met (`SEEN_*` bits).
    pub(super) row: &'a mut [[f64; 4]],
    pub(super) refine: &'a mut [Refine],
    pub(super) seen: &'a mut [u8],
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
                    self.tracer.display_view,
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
pub(super) fn mean_of_four<V: Vector>(rays: &[LaneSamples<V>; 4]) -> [V; 4] {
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
pub(super) struct Surfaces<M> {
    /// Some ray met the floor; the object; nothing.
    pub(super) floor: M,
    pub(super) object: M,
    pub(super) background: M,
    /// The rays met different surfaces.
    pub(super) mixed: M,
    /// The four rays' values are identical.
    pub(super) equal: M,
}

impl<M: VectorMask> Surfaces<M> {
    #[inline(always)]
    pub(super) fn of<V: Vector<Mask = M>>(rays: &[LaneSamples<V>; 4]) -> Surfaces<M> {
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

/// Pass 2 over one row: each pixel's planned pattern ([`Taken::Full`] is
/// traced; [`Taken::Middle`] is traced and kept, or followed by the full
/// pattern where it is still uncertain: see the module's documentation),
/// `N` rays at once. `taken` holds the plan on entry, the outcome on return.
pub(super) struct RefineRow<'a, T> {
    pub(super) tracer: &'a Tracer<T>,
    pub(super) y: u32,
    pub(super) middle: &'a [[f64; 2]],
    pub(super) fine: &'a [[f64; 2]],
    pub(super) tolerance: f64,
    pub(super) scale: f64,
    pub(super) table: &'a DisplayTable,
    /// Pass 1's surface sets of the rows above, of this row and below (the
    /// row itself where there is none).
    pub(super) seen: [&'a [u8]; 3],
    /// Pass 1's means on entry, the pixels on return.
    pub(super) row: &'a mut [[f64; 4]],
    pub(super) taken: &'a mut [Taken],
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
                    && display_change(
                        self.table,
                        &mean,
                        &self.row[x],
                        self.scale,
                        self.tracer.display_view,
                    ) <= self.tolerance;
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
