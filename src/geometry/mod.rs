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
