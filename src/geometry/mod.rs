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

use crate::lanes::float::{gamma, step_towards};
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
    /// bit for bit. Each shape owns its lane path: the sphere, the cube, the
    /// cylinder and the torus solve on lanes; the square (one flat face, cheap
    /// already) intersects lane by lane ([`LaneHits::gather`]).
    #[inline(always)]
    pub fn intersect_lanes<V: Vector>(&self, origin: DVec3, direction: [V; 3]) -> LaneHits<V> {
        match self {
            Shape::Sphere(s) => s.intersect_lanes(origin, direction),
            Shape::Cube(c) => c.intersect_lanes(origin, direction),
            Shape::Cylinder(c) => c.intersect_lanes(origin, direction),
            Shape::Torus(t) => t.intersect_lanes(origin, direction),
            Shape::Square(_) => LaneHits::gather(origin, direction, self),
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
    DVec3::new(
        step_towards(moved.x, offset.x),
        step_towards(moved.y, offset.y),
        step_towards(moved.z, offset.z),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{self, LaneKernel};

    /// What [`Compare`] intersects: a shape, or the floor.
    #[derive(Clone, Copy)]
    enum Target<'a> {
        Shape(&'a Shape),
        Floor(Floor),
    }

    impl Target<'_> {
        fn intersect(self, ray: &Ray) -> Option<Hit> {
            match self {
                Target::Shape(shape) => shape.intersect(ray),
                Target::Floor(floor) => floor.intersect(ray),
            }
        }

        #[inline(always)]
        fn intersect_lanes<V: Vector>(self, origin: DVec3, d: [V; 3]) -> LaneHits<V> {
            match self {
                Target::Shape(shape) => shape.intersect_lanes(origin, d),
                Target::Floor(floor) => floor.intersect_lanes(origin, d),
            }
        }
    }

    /// Each lane of `intersect_lanes` against the scalar `intersect` of its
    /// ray; the number of rays that hit.
    struct Compare<'a> {
        target: Target<'a>,
        origin: DVec3,
        directions: &'a [DVec3],
    }

    impl LaneKernel for Compare<'_> {
        type Output = usize;
        #[inline(always)]
        fn run<V: Vector>(self) -> usize {
            let mut hits = 0;
            for chunk in self.directions.chunks(V::N) {
                let pick = |i: usize| chunk[i.min(chunk.len() - 1)];
                let d = [
                    V::from_fn(|i| pick(i).x),
                    V::from_fn(|i| pick(i).y),
                    V::from_fn(|i| pick(i).z),
                ];
                let lanes = self.target.intersect_lanes(self.origin, d);
                for (i, &direction) in chunk.iter().enumerate() {
                    let ray = Ray {
                        origin: self.origin,
                        direction,
                    };
                    let scalar = self.target.intersect(&ray);
                    assert_eq!(lanes.hit.lane(i), scalar.is_some(), "{ray:?}");
                    if let Some(h) = scalar {
                        hits += 1;
                        let bits = |v: [f64; 3]| v.map(f64::to_bits);
                        let lane = |v: [V; 3]| [v[0].lane(i), v[1].lane(i), v[2].lane(i)];
                        assert_eq!(lanes.t.lane(i).to_bits(), h.t.to_bits(), "{ray:?}");
                        assert_eq!(bits(lane(lanes.point)), bits(h.point.to_array()), "{ray:?}");
                        assert_eq!(
                            bits(lane(lanes.normal)),
                            bits(h.normal.to_array()),
                            "{ray:?}"
                        );
                    }
                }
            }
            hits
        }
    }

    #[test]
    fn lane_intersections_are_the_scalar_ones_bit_for_bit() {
        let mut rng = crate::test_rng::XorShift::new(0x2545_f491_4f6c_dd1d);
        let mut uniform = move || rng.signed_unit();
        let shapes = [
            crate::geometry::Preset::Cube.shape(),
            crate::geometry::Preset::Cylinder.shape(),
            crate::geometry::Preset::Sphere.shape(),
            crate::geometry::Preset::Torus.shape(),
        ];
        // Outside, inside, on a face's plane, far; rays aimed near the shape,
        // along the axes (zero components: parallel to slabs and caps),
        // through edges and corners.
        let origins = [
            DVec3::new(0.3, 2.5, 4.0),
            DVec3::new(0.1, -0.2, 0.3),
            DVec3::new(0.8, 0.8, 3.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(-2.0, 0.0, 1e6),
        ];
        for shape in &shapes {
            for origin in origins {
                let mut directions: Vec<DVec3> = (0..600)
                    .map(|_| {
                        let target = DVec3::new(uniform(), uniform(), uniform()) * 1.2;
                        (target - origin).normalize()
                    })
                    .collect();
                for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
                    directions.extend([axis, -axis]);
                }
                for corner in [DVec3::new(0.8, 0.8, 0.8), DVec3::new(0.8, 1.0, 0.0)] {
                    directions.push((corner - origin).normalize());
                }
                let hits = lanes::for_each_isa(|isa| {
                    lanes::dispatch(
                        isa,
                        Compare {
                            target: Target::Shape(shape),
                            origin,
                            directions: &directions,
                        },
                    )
                });
                assert!(hits[0].1 > 0, "{shape:?} from {origin}: no ray hit");
                assert!(hits.iter().all(|h| h.1 == hits[0].1), "{hits:?}");
            }
        }
    }

    /// The torus's rejection must keep every ray the quartic hits: rays aimed
    /// at points on the surface and just off it (grazing the tube's top and
    /// bottom, the hole's rim, the outer equator), from near, far, above and
    /// level cameras, all compared with the scalar quartic lane by lane.
    #[test]
    fn the_torus_rejection_keeps_every_hit_of_the_quartic() {
        let shape = crate::geometry::Preset::Torus.shape();
        let Shape::Torus(torus) = shape else {
            unreachable!("the torus preset")
        };
        let (big, small) = (torus.major, torus.minor);
        let mut targets = Vec::new();
        for i in 0..48 {
            let theta = f64::from(i) * std::f64::consts::TAU / 48.0 + 0.01;
            for j in 0..24 {
                let phi = f64::from(j) * std::f64::consts::TAU / 24.0;
                let normal =
                    DVec3::new(phi.cos() * theta.cos(), phi.sin(), phi.cos() * theta.sin());
                let core = DVec3::new(theta.cos(), 0.0, theta.sin()) * big;
                for off in [-1e-7, -1e-12, 0.0, 1e-12, 1e-9, 1e-7] {
                    targets.push(core + normal * (small + off));
                }
            }
        }
        let origins = [
            DVec3::new(0.0, 2.0, 3.5),
            DVec3::new(0.0, small, 4.0),
            DVec3::new(0.1, -small + 1e-12, 3.0),
            DVec3::new(0.0, 0.0, 1e6),
            DVec3::new(0.0, 6.0, 0.01),
            DVec3::new(0.6, 0.0, 0.0),
        ];
        for origin in origins {
            let directions: Vec<DVec3> =
                targets.iter().map(|&t| (t - origin).normalize()).collect();
            let hits = lanes::for_each_isa(|isa| {
                lanes::dispatch(
                    isa,
                    Compare {
                        target: Target::Shape(&shape),
                        origin,
                        directions: &directions,
                    },
                )
            });
            assert!(hits[0].1 > 0, "from {origin}: no ray hit");
            assert!(hits.iter().all(|h| h.1 == hits[0].1), "{hits:?}");
        }
    }

    /// [`Floor::intersect_lanes`] lane by lane against the scalar hit, from
    /// above, below and on the plane, with rays towards it, away from it,
    /// level with it (d.y = ±0) and packets mixing them: the early return
    /// for packets that all point away must change no lane.
    #[test]
    fn floor_lanes_are_the_scalar_hits_bit_for_bit() {
        let floor = Floor { height: -1.0 };
        let tilted = |x: f64, y: f64, z: f64| DVec3::new(x, y, z).normalize();
        let down: Vec<DVec3> = (0..16)
            .map(|i| tilted(f64::from(i) - 8.0, -1.0, -3.0))
            .collect();
        let up: Vec<DVec3> = (0..16)
            .map(|i| tilted(f64::from(i) - 8.0, 1.0, -3.0))
            .collect();
        let level = vec![
            DVec3::X,
            DVec3::new(0.0, -0.0, -1.0),
            DVec3::NEG_Z,
            DVec3::Z,
        ];
        let mixed: Vec<DVec3> = down.iter().zip(&up).flat_map(|(&a, &b)| [b, a]).collect();
        let grazing = vec![
            tilted(0.0, -1e-300, -1.0),
            tilted(1.0, -f64::MIN_POSITIVE, 0.0),
        ];
        for origin in [
            DVec3::new(0.0, 1.0, 4.5),
            DVec3::new(0.3, -3.0, 2.0),
            DVec3::new(0.0, -1.0, 1.0),
            DVec3::new(-2.0, 1e6, 1e6),
        ] {
            for directions in [&down, &up, &level, &mixed, &grazing] {
                let hits = crate::lanes::for_each_isa(|isa| {
                    crate::lanes::dispatch(
                        isa,
                        Compare {
                            target: Target::Floor(floor),
                            origin,
                            directions,
                        },
                    )
                });
                // Up and level rays miss, down rays hit: a count, the same on each.
                assert!(hits.iter().all(|h| h.1 == hits[0].1), "{hits:?}");
            }
        }
        // From above, the rays going down hit; from below, those going up.
        let count = |origin: DVec3, directions: &[DVec3]| {
            crate::lanes::dispatch(
                crate::lanes::Isa::Baseline,
                Compare {
                    target: Target::Floor(floor),
                    origin,
                    directions,
                },
            )
        };
        assert_eq!(count(DVec3::new(0.0, 1.0, 4.5), &down), 16);
        assert_eq!(count(DVec3::new(0.0, 1.0, 4.5), &up), 0);
        assert_eq!(count(DVec3::new(0.3, -3.0, 2.0), &up), 16);
        assert_eq!(count(DVec3::new(0.0, -1.0, 1.0), &mixed), 0);
    }
}
