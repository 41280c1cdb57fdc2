//! The sphere of radius `radius` centred at the origin.

use glam::DVec3;

use super::roots::quadratic;
use super::{Hit, LaneHits, Ray};
use crate::lanes::{Simd, Vector};

/// A sphere centred at the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Radius, world units.
    pub radius: f64,
}

impl Sphere {
    /// Both ray parameters where the ray crosses the sphere, ascending (may be <= 0).
    pub fn crossings(&self, ray: &Ray) -> Option<(f64, f64)> {
        let (o, d) = (ray.origin, ray.direction);
        let b_half = o.dot(d);
        // b² - ac = r² - |o - (o·d) d|²: the squared distance from the centre to the
        // line is computed directly, so a far camera (|o|² ≈ b²) does not cancel.
        let perp = o - b_half * d;
        let disc = self.radius * self.radius - perp.length_squared();
        let c = o.length_squared() - self.radius * self.radius;
        quadratic(1.0, b_half, c, disc)
    }

    /// The nearest hit with `t > 0`.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (t0, t1) = self.crossings(ray)?;
        let t = if t0 > 0.0 {
            t0
        } else if t1 > 0.0 {
            t1
        } else {
            return None;
        };
        // Re-project onto the surface: o + t d carries the error of t times |d|.
        // One reciprocal and three products instead of three divisions: the
        // normal is then within an ulp or two of unit length, far inside every
        // shading bound, and the lanes below save two divisions per ray.
        let point = ray.at(t);
        let normal = point * (1.0 / point.length());
        Some(Hit {
            t,
            point: normal * self.radius,
            normal,
        })
    }

    /// [`Sphere::crossings`] for `N` rays from origins `o`, bit for bit:
    /// which rays cross, and both parameters ascending.
    #[inline(always)]
    pub fn crossings_lanes<V: Vector>(&self, o: [V; 3], d: [V; 3]) -> (V::Mask, V, V) {
        let line = self.line_lanes(o, d);
        let (lo, hi) = line.roots();
        (line.real, lo, hi)
    }

    /// The first half of [`Sphere::crossings_lanes`]: which lines cross the
    /// sphere, before the square root and the division that place the
    /// crossings (a caller may skip those where no line crosses).
    #[inline(always)]
    pub fn line_lanes<V: Vector>(&self, o: [V; 3], d: [V; 3]) -> LineLanes<V> {
        let b_half = V::dot(o, d);
        let perp = V::sub_scaled3(o, b_half, d);
        let r2 = self.radius * self.radius;
        let disc = V::splat(r2) - V::dot(perp, perp);
        // `o.length_squared() - r2`, as glam sums it.
        let c = V::dot(o, o) - V::splat(r2);
        LineLanes {
            real: !disc.lt(V::splat(0.0)),
            b_half,
            disc,
            c,
        }
    }

    /// [`Sphere::intersect`] for `N` rays from one `origin`: the same operations
    /// in the same order on each lane, so each lane equals the scalar hit bit for bit.
    #[inline(always)]
    pub fn intersect_lanes<V: Vector>(&self, origin: DVec3, direction: [V; 3]) -> LaneHits<V> {
        let o = V::splat3(origin.to_array());
        let d = direction;
        let zero = V::splat(0.0);
        let line = self.line_lanes(o, d);
        // Most rays of a preview miss the sphere's silhouette (the floor, the
        // background): they skip the square root and the division.
        if !crate::lanes::VectorMask::any(line.real) {
            return LaneHits::none();
        }
        let (lo, hi) = line.roots();
        let real = line.real;
        let near = lo.gt(zero);
        let t = V::select(near, lo, hi);
        let hit = real & (near | hi.gt(zero));
        if !crate::lanes::VectorMask::any(hit) {
            return LaneHits::none();
        }
        let point = V::add_scaled3(o, t, d);
        let inv_length = V::splat(1.0) / V::dot(point, point).sqrt();
        let normal = V::scale3(point, inv_length);
        LaneHits {
            hit,
            t,
            point: V::scale3(normal, V::splat(self.radius)),
            normal,
        }
    }
}

impl Sphere {
    /// [`Shape::occludes`](super::Shape::occludes) of the sphere for shadow
    /// rays from floor points, on lanes of f64 or f32 (the commonest shadow
    /// ray: a sphere on its floor), with the scalar operations in the scalar
    /// order, so each lane is what the scalar test says: the first crossing
    /// with `t > 0` lies before the light (`t_max`).
    ///
    /// A floor point's origin needs no offset: its y is the plane's exactly,
    /// so the error bound across the plane is 0 and the shadow ray's robust
    /// origin is the point itself (its normal is +y, exactly).
    #[inline(always)]
    pub fn occludes_from_floor_lanes<V: Simd>(
        &self,
        origin: [V; 3],
        direction: [V; 3],
        t_max: V,
    ) -> V::Mask {
        let zero = V::splat(<V::Scalar as num_traits::Zero>::zero());
        let r2 = self.radius * self.radius;
        let r2 = V::splat(
            num_traits::cast(r2).unwrap_or_else(<V::Scalar as num_traits::Float>::infinity),
        );
        // As `Sphere::crossings`: b² - c from the distance to the line, no cancellation.
        let b_half = V::dot(origin, direction);
        let perp = V::sub_scaled3(origin, b_half, direction);
        let disc = r2 - V::dot(perp, perp);
        let c = V::dot(origin, origin) - r2;
        let (lo, hi) = super::roots::quadratic_lanes(None, b_half, c, disc);
        let t = V::select(lo.gt(zero), lo, hi);
        !disc.lt(zero) & t.gt(zero) & t.lt(t_max)
    }
}

/// Lines against a sphere, lane by lane ([`Sphere::line_lanes`]): the
/// quadratic `t² + 2 b_half t + c = 0` and its reduced discriminant.
#[derive(Clone, Copy, Debug)]
pub struct LineLanes<V: Vector> {
    /// The lines that cross or touch the sphere (`disc >= 0`).
    pub real: V::Mask,
    b_half: V,
    disc: V,
    c: V,
}

impl<V: Vector> LineLanes<V> {
    /// Both parameters ascending, as [`super::roots::quadratic`] with `a = 1`
    /// (dividing by 1 is exact and omitted); meaningful where `real` holds.
    #[inline(always)]
    pub fn roots(self) -> (V, V) {
        super::roots::quadratic_lanes(None, self.b_half, self.c, self.disc)
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;

    #[test]
    fn a_far_camera_hits_the_near_pole_exactly() {
        let sphere = Sphere { radius: 1.0 };
        let ray = Ray {
            origin: DVec3::new(0.0, 0.0, 1e8),
            direction: DVec3::NEG_Z,
        };
        let hit = sphere.intersect(&ray).expect("hit");
        assert!((hit.t - (1e8 - 1.0)).abs() < 1e-7, "{}", hit.t);
        assert_eq!(hit.normal, DVec3::Z);
    }

    #[test]
    fn from_inside_the_exit_point_is_hit() {
        let sphere = Sphere { radius: 1.0 };
        let ray = Ray {
            origin: DVec3::ZERO,
            direction: DVec3::X,
        };
        let hit = sphere.intersect(&ray).expect("hit");
        assert!((hit.t - 1.0).abs() < 1e-15);
        assert_eq!(hit.normal, DVec3::X);
    }

    #[test]
    fn a_ray_beside_the_sphere_misses() {
        let sphere = Sphere { radius: 1.0 };
        let ray = Ray {
            origin: DVec3::new(1.0 + 1e-9, 0.0, 5.0),
            direction: DVec3::NEG_Z,
        };
        assert!(sphere.intersect(&ray).is_none());
    }
}
