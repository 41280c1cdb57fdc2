//! Ray intersection with the preview shapes: one canonical shape per file.
//!
//! Everything here is f64 and pure. Each `intersect` returns the nearest hit with
//! `t > 0` along a ray whose direction is unit length, with the hit point refined
//! back onto the surface and the outward unit normal (the plane: facing the ray).

mod cube;
mod cylinder;
mod plane;
mod preset;
pub mod roots;
mod sphere;
mod torus;

use glam::DVec3;

use crate::lanes::{Vector, VectorMask, MAX_LANES};

pub use cube::Cube;
pub use cylinder::Cylinder;
pub use plane::{Floor, Square};
pub use preset::Preset;
pub use sphere::Sphere;
pub use torus::Torus;

/// A half-line `origin + t * direction`, `t > 0`; `direction` is unit length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point, world units.
    pub origin: DVec3,
    /// Unit direction.
    pub direction: DVec3,
}

impl Ray {
    /// The point at parameter `t` (world units along the ray).
    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + t * self.direction
    }
}

/// Where a ray meets a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter, world units from the origin.
    pub t: f64,
    /// Hit point, on the surface to within a few ulps.
    pub point: DVec3,
    /// Unit surface normal (outward for closed shapes).
    pub normal: DVec3,
}

/// Where each of several rays (one origin, one unit direction per lane) meets
/// a surface. Lanes outside `hit` hold unspecified values.
#[derive(Clone, Copy, Debug)]
pub struct LaneHits<V: Vector> {
    /// Which rays hit.
    pub hit: V::Mask,
    /// Ray parameters.
    pub t: V,
    /// Hit points, per axis.
    pub point: [V; 3],
    /// Unit normals, per axis.
    pub normal: [V; 3],
}

impl<V: Vector> LaneHits<V> {
    /// No ray hit.
    #[inline(always)]
    pub fn none() -> Self {
        let zero = V::splat(0.0);
        LaneHits {
            hit: V::Mask::splat(false),
            t: zero,
            point: [zero; 3],
            normal: [zero; 3],
        }
    }

    /// The scalar intersection of each lane's ray, gathered into lanes.
    #[inline(always)]
    pub fn gather(origin: DVec3, direction: [V; 3], shape: &Shape) -> Self {
        let mut hits = [None; MAX_LANES];
        for (i, slot) in hits.iter_mut().enumerate().take(V::N) {
            let ray = Ray {
                origin,
                direction: DVec3::new(
                    direction[0].lane(i),
                    direction[1].lane(i),
                    direction[2].lane(i),
                ),
            };
            *slot = shape.intersect(&ray);
        }
        let hits = &hits;
        LaneHits {
            hit: gather_field::<V>(hits, |_| 1.0).gt(V::splat(0.0)),
            t: gather_field(hits, |h| h.t),
            point: [
                gather_field(hits, |h| h.point.x),
                gather_field(hits, |h| h.point.y),
                gather_field(hits, |h| h.point.z),
            ],
            normal: [
                gather_field(hits, |h| h.normal.x),
                gather_field(hits, |h| h.normal.y),
                gather_field(hits, |h| h.normal.z),
            ],
        }
    }
}

/// Field `f` of each lane's hit (0 for a miss), as a vector.
#[inline(always)]
fn gather_field<V: Vector>(hits: &[Option<Hit>; MAX_LANES], f: impl Fn(&Hit) -> f64) -> V {
    V::from_fn(|i| hits[i].as_ref().map_or(0.0, &f))
}

/// One of the closed set of preview shapes, at the contract's size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Radius-1 sphere.
    Sphere(Sphere),
    /// The [-0.8, 0.8]^3 box.
    Cube(Cube),
    /// The capped cylinder.
    Cylinder(Cylinder),
    /// The ring torus.
    Torus(Torus),
    /// The two-sided square.
    Square(Square),
}

impl Shape {
    /// A bound on how far rounding can put a hit point of this shape's
    /// `intersect` off the surface, per coordinate (error along the surface
    /// needs no offset). Every shape re-projects its point onto the
    /// surface from quantities of the shape's size (the sphere: `n r` with `n`
    /// the normalised point, a few roundings of `r`; the cylinder's side and the
    /// torus likewise; the cube's and the caps' face coordinates are set
    /// exactly), so the error off the surface is a few ulps of `|p|` and of the
    /// shape's extent, whatever the camera distance: `gamma(8) (|p| + extent)`
    /// covers the longest chain (the torus: core point, offset, normalisation,
    /// `core + n r`, six roundings).
    pub fn point_error(&self, point: DVec3) -> DVec3 {
        let extent = match self {
            Shape::Sphere(s) => s.radius,
            Shape::Cube(c) => c.half,
            Shape::Cylinder(c) => c.radius.max(c.half_height),
            Shape::Torus(t) => t.major + t.minor,
            Shape::Square(s) => s.half,
        };
        (point.abs() + DVec3::splat(extent)) * gamma(8)
    }

    /// Whether the shape meets the ray at some `t` in `(0, t_max)`: what
    /// `intersect` would say of the segment, without the hit's point and
    /// normal (a shadow ray needs only the answer; the sphere skips its
    /// re-projection, two square roots and a division).
    pub fn occludes(&self, ray: &Ray, t_max: f64) -> bool {
        match self {
            Shape::Sphere(s) => match s.crossings(ray) {
                // As `Sphere::intersect`: the first crossing with t > 0.
                Some((t0, t1)) => {
                    let t = if t0 > 0.0 { t0 } else { t1 };
                    t > 0.0 && t < t_max
                }
                None => false,
            },
            _ => self.intersect(ray).is_some_and(|h| h.t < t_max),
        }
    }

    /// Whether a point of this shape that faces a light (`N.L > 0`) can have
    /// the shape itself between it and the light: only the torus, the one
    /// preset that is not convex (the square is flat and the others convex, so
    /// a ray leaving a point they face away from cannot come back to them).
    pub fn can_shadow_itself(&self) -> bool {
        matches!(self, Shape::Torus(_))
    }

    /// The lowest y of the shape (world units): where a floor under it sits.
    pub fn lowest_y(&self) -> f64 {
        match self {
            Shape::Sphere(s) => -s.radius,
            Shape::Cube(c) => -c.half,
            Shape::Cylinder(c) => -c.half_height,
            Shape::Torus(t) => -t.minor,
            Shape::Square(s) => -s.half,
        }
    }

    /// [`Shape::intersect`] of several rays from one origin, a vector at once,
    /// bit for bit. Each shape owns its lane path: the sphere solves on lanes,
    /// the others intersect lane by lane ([`LaneHits::gather`]) for now.
    #[inline(always)]
    pub fn intersect_lanes<V: Vector>(&self, origin: DVec3, direction: [V; 3]) -> LaneHits<V> {
        match self {
            Shape::Sphere(s) => s.intersect_lanes(origin, direction),
            Shape::Cube(_) | Shape::Cylinder(_) | Shape::Torus(_) | Shape::Square(_) => {
                LaneHits::gather(origin, direction, self)
            }
        }
    }

    /// The nearest hit with `t > 0`, if any.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        match self {
            Shape::Sphere(s) => s.intersect(ray),
            Shape::Cube(c) => c.intersect(ray),
            Shape::Cylinder(c) => c.intersect(ray),
            Shape::Torus(t) => t.intersect(ray),
            Shape::Square(s) => s.intersect(ray),
        }
    }
}

/// `gamma(n) = n u / (1 - n u)` with `u = 2^-53`, the unit roundoff: a bound
/// on the relative error of `n` chained f64 operations (pbrt-v4's `gamma`).
pub fn gamma(n: u32) -> f64 {
    let nu = f64::from(n) * (f64::EPSILON * 0.5);
    nu / (1.0 - nu)
}

/// The origin of a ray that leaves `point` (with per-coordinate error bound
/// `error`) through the side of the surface that `towards` points to, past
/// every position the true surface point could have (pbrt-v4's
/// `OffsetRayOrigin`): along the normal by the error's projection onto it,
/// then one ulp further away in each coordinate that moved, since the
/// addition itself may round back towards the surface.
///
/// Why not a fixed epsilon: the error scales with the coordinates (a far or
/// large scene needs more), and more than the error lets the ray start past a
/// nearby occluder (light leaking at a contact); this is the least offset that
/// no rounding can defeat.
pub fn offset_origin(point: DVec3, error: DVec3, normal: DVec3, towards: DVec3) -> DVec3 {
    let distance = normal.abs().dot(error);
    let mut offset = normal * distance;
    if towards.dot(normal) < 0.0 {
        offset = -offset;
    }
    let moved = point + offset;
    let away = |p: f64, o: f64| {
        if o > 0.0 {
            p.next_up()
        } else if o < 0.0 {
            p.next_down()
        } else {
            p
        }
    };
    DVec3::new(
        away(moved.x, offset.x),
        away(moved.y, offset.y),
        away(moved.z, offset.z),
    )
}

/// Which surface a ray met first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    /// The preset shape.
    Object,
    /// The floor plane.
    Floor,
}

/// The nearest hit across the shape and the optional floor.
pub fn nearest(shape: &Shape, floor: Option<&Floor>, ray: &Ray) -> Option<(Surface, Hit)> {
    let object = shape.intersect(ray).map(|h| (Surface::Object, h));
    let floor = floor
        .and_then(|f| f.intersect(ray))
        .map(|h| (Surface::Floor, h));
    match (object, floor) {
        (Some(o), Some(f)) => Some(if f.1.t < o.1.t { f } else { o }),
        (o, f) => o.or(f),
    }
}
