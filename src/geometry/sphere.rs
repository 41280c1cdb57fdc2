//! The sphere of radius `radius` centred at the origin.

use super::roots::quadratic;
use super::{Hit, Ray};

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
        let point = ray.at(t);
        let normal = point / point.length();
        Some(Hit {
            t,
            point: normal * self.radius,
            normal,
        })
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
