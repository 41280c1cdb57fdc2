//! The ring torus around the y axis.
//!
//! Method: the quartic in t is solved by root isolation (`roots::polynomial_roots`),
//! not by the closed-form Ferrari solution, which loses roots on grazing rays and
//! for far cameras. Two further steps keep the quartic well conditioned: the ray's
//! origin is first moved to where it enters the bounding sphere (radius R + r), so
//! the coefficients are O(1) whatever the camera distance, and the search interval
//! is that sphere's chord (length <= 2) widened by a small margin at both ends. The hit is then projected exactly onto the
//! surface, so the normal does not inherit the root's error.

use glam::DVec3;

use super::roots::{first_polynomial_root, first_quartic_root_lanes};
use super::sphere::Sphere;
use super::{Hit, LaneHits, Ray};
use crate::lanes::{Vector, VectorMask};

/// `(|p|² + R² - r²)² = 4 R² (x² + z²)`: a tube of radius `minor` around the
/// circle of radius `major` in the xz-plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Torus {
    /// Radius of the core circle, world units.
    pub major: f64,
    /// Radius of the tube, world units (< major).
    pub minor: f64,
}

impl Torus {
    /// The nearest hit with `t > 0`.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let bound = Sphere {
            radius: self.major + self.minor,
        };
        let (t_in, t_out) = bound.crossings(ray)?;
        if t_out <= 0.0 {
            return None;
        }
        // Start a little outside the bounding sphere: the outer equator lies on that
        // sphere, so a root there would sit exactly at the interval's end, where the
        // sign of p(0) is rounding noise and the root could be skipped.
        let margin = 0.01 * self.minor;
        let start = (t_in - margin).max(0.0);
        let o = ray.at(start);
        let d = ray.direction;
        let (rr, big) = (self.minor * self.minor, self.major * self.major);

        // With |d| = 1, k = o·d, m = |o|² + R² - r²:
        // (s² + 2ks + m)² - 4R² ((ox + s dx)² + (oz + s dz)²) = 0.
        let k = o.dot(d);
        let m = o.length_squared() + big - rr;
        let dxz = d.x * d.x + d.z * d.z;
        let odxz = o.x * d.x + o.z * d.z;
        let oxz = o.x * o.x + o.z * o.z;
        let coefficients = [
            m * m - 4.0 * big * oxz,
            4.0 * k * m - 8.0 * big * odxz,
            4.0 * k * k + 2.0 * m - 4.0 * big * dxz,
            4.0 * k,
            1.0,
        ];
        let length = t_out + margin - start;
        // t > 0: from the camera itself (start = 0) a root at s = 0 is not a hit.
        let lo = if start > 0.0 { 0.0 } else { f64::MIN_POSITIVE };
        let s = first_polynomial_root(&coefficients, lo, length)?;
        let t = start + s;

        // Project onto the surface: nearest core-circle point, then out by r.
        let p = o + s * d;
        let radial = DVec3::new(p.x, 0.0, p.z);
        let radial_len = radial.length();
        if radial_len == 0.0 {
            // On the axis, which is at distance R from the surface: not a real root.
            return None;
        }
        let core = radial * (self.major / radial_len);
        let offset = p - core;
        let normal = offset / offset.length();
        Some(Hit {
            t,
            point: core + normal * self.minor,
            normal,
        })
    }
}

impl Torus {
    /// Which of `N` rays from `origin` may meet the torus: false only where a
    /// ray provably misses it, so that [`Torus::intersect`] (the quartic)
    /// runs only for the others and gives every ray the same hit as before.
    ///
    /// A ray misses when it misses the bounding sphere, or when the part of
    /// it inside both that sphere and the slab `|y| <= r` (where the whole
    /// tube lies) is empty or lies wholly inside the hole's cylinder
    /// `x² + z² < (R - r)²`: x² + z² is convex along a ray, so a segment whose
    /// two ends are inside that cylinder is inside it throughout. Each bound
    /// is widened (radii by a relative 1e-6, ray parameters by 1e-6 plus 1e-9
    /// of their size) far past the rounding of these few operations and of
    /// the quartic's own hits (within ~1e-14 of the surface), so no ray the
    /// quartic would hit is rejected; a few the quartic would miss are kept.
    #[inline(always)]
    pub fn may_hit_lanes<V: Vector>(&self, o: [V; 3], d: [V; 3]) -> V::Mask {
        let zero = V::splat(0.0);
        // The bounding sphere's chord.
        let outer = (self.major + self.minor) * (1.0 + WIDEN);
        let b = V::dot(o, d);
        let perp = V::sub_scaled3(o, b, d);
        let disc = V::splat(outer * outer) - V::dot(perp, perp);
        let half = disc.sqrt();
        let (t_in, t_out) = (-b - half, -b + half);
        // The slab's, in either order (d.y may be negative or ±0).
        let tube = self.minor * (1.0 + WIDEN);
        let (a, c) = (
            (V::splat(-tube) - o[1]) / d[1],
            (V::splat(tube) - o[1]) / d[1],
        );
        let (s_in, s_out) = (a.min(c), c.max(a));
        let lo = ((t_in - widen(t_in)).max(s_in - widen(s_in))).max(zero);
        let hi = (t_out + widen(t_out)).min(s_out + widen(s_out));
        // Squared distance from the axis at the segment's ends.
        let hole = (self.major - self.minor) * (1.0 - WIDEN);
        let hole2 = V::splat(hole * hole);
        let in_hole = axis_distance2(o, d, lo).lt(hole2) & axis_distance2(o, d, hi).lt(hole2);
        // NaN (a ray in the slab's plane through its edge) rejects nothing.
        let sane = s_in.equals(s_in) & s_out.equals(s_out);
        let misses = disc.lt(zero) | (sane & (lo.gt(hi) | in_hole));
        !misses
    }
}

impl Torus {
    /// [`Torus::intersect`] for `N` rays from one `origin`, the quartic
    /// solved on lanes ([`first_quartic_root_lanes`]) for the rays
    /// [`Torus::may_hit_lanes`] keeps: the same operations in the same order
    /// on each lane, so each lane equals the scalar hit bit for bit.
    #[inline(always)]
    pub fn intersect_lanes<V: Vector>(&self, origin: DVec3, d: [V; 3]) -> LaneHits<V> {
        self.intersect_lanes_from(V::splat3(origin.to_array()), d)
    }

    /// [`Torus::intersect_lanes`] with an origin per lane (shadow rays).
    #[inline(always)]
    pub fn intersect_lanes_from<V: Vector>(&self, splat_o: [V; 3], d: [V; 3]) -> LaneHits<V> {
        let candidates = self.may_hit_lanes(splat_o, d);
        if !candidates.any() {
            return LaneHits::none();
        }
        let (zero, one) = (V::splat(0.0), V::splat(1.0));
        let bound = Sphere {
            radius: self.major + self.minor,
        };
        let (real, t_in, t_out) = bound.crossings_lanes(splat_o, d);
        // `if t_out <= 0.0 { return None }` (NaN goes on, as there).
        let live = candidates & real & !t_out.le(zero);
        if !live.any() {
            return LaneHits::none();
        }
        let margin = V::splat(0.01 * self.minor);
        // `(t_in - margin).max(0.0)`: NaN gives 0, as `f64::max` does.
        let entry = t_in - margin;
        let start = entry.max(zero);
        let o = V::add_scaled3(splat_o, start, d);
        let (rr, big) = (self.minor * self.minor, self.major * self.major);
        let k = V::dot(o, d);
        let m = V::dot(o, o) + V::splat(big) - V::splat(rr);
        let dxz = d[0] * d[0] + d[2] * d[2];
        let odxz = o[0] * d[0] + o[2] * d[2];
        let oxz = o[0] * o[0] + o[2] * o[2];
        let (four, four_big) = (V::splat(4.0), V::splat(4.0 * big));
        let coefficients = [
            m * m - four_big * oxz,
            four * k * m - V::splat(8.0 * big) * odxz,
            four * k * k + V::splat(2.0) * m - four_big * dxz,
            four * k,
            one,
        ];
        let length = t_out + margin - start;
        let lo = V::select(start.gt(zero), zero, V::splat(f64::MIN_POSITIVE));
        let (found, s) = first_quartic_root_lanes(&coefficients, lo, length, live);
        let t = start + s;
        // Project onto the surface: nearest core-circle point, then out by r.
        let p = V::add_scaled3(o, s, d);
        let radial = [p[0], zero, p[2]];
        let radial_len = V::dot(radial, radial).sqrt();
        let hit = found & !radial_len.equals(zero);
        let scale = V::splat(self.major) / radial_len;
        let core = V::scale3(radial, scale);
        let offset = V::sub3(p, core);
        let length = V::dot(offset, offset).sqrt();
        let normal = [offset[0] / length, offset[1] / length, offset[2] / length];
        let point = V::add_scaled3(core, V::splat(self.minor), normal);
        LaneHits {
            hit,
            t,
            point,
            normal,
        }
    }
}

/// The relative widening of [`Torus::may_hit_lanes`]'s bounds.
const WIDEN: f64 = 1e-6;

/// How far a ray parameter `t` is widened: 1e-6 plus 1e-9 of `|t|`.
/// (Helpers are functions, not closures: see `crate::lanes`.)
#[inline(always)]
fn widen<V: Vector>(t: V) -> V {
    V::splat(WIDEN) + V::splat(1e-9) * t.abs()
}

/// `x² + z²` of the points at `t` along the rays.
#[inline(always)]
fn axis_distance2<V: Vector>(o: [V; 3], d: [V; 3], t: V) -> V {
    let x = o[0] + t * d[0];
    let z = o[2] + t * d[2];
    x * x + z * z
}

#[cfg(test)]
mod tests {
    use super::*;

    const TORUS: Torus = Torus {
        major: 0.75,
        minor: 0.25,
    };

    #[test]
    fn a_ray_down_the_axis_passes_through_the_hole() {
        let ray = Ray {
            origin: DVec3::new(0.0, 5.0, 0.0),
            direction: DVec3::NEG_Y,
        };
        assert!(TORUS.intersect(&ray).is_none());
    }

    #[test]
    fn a_ray_onto_the_tube_top_hits_at_the_analytic_point() {
        let ray = Ray {
            origin: DVec3::new(0.75, 5.0, 0.0),
            direction: DVec3::NEG_Y,
        };
        let hit = TORUS.intersect(&ray).expect("hit");
        assert!((hit.t - 4.75).abs() < 1e-12, "{}", hit.t);
        assert!((hit.normal - DVec3::Y).length() < 1e-12);
    }

    #[test]
    fn a_ray_entering_through_the_outer_equator_keeps_its_first_root() {
        // The outer equator lies on the bounding sphere: the entry root sits at the
        // start of the search interval unless that interval starts outside it.
        let ray = Ray {
            origin: DVec3::new(0.500_001, 0.0, 5.0),
            direction: DVec3::NEG_Z,
        };
        let hit = TORUS.intersect(&ray).expect("hit");
        let expected = 5.0 - (1.0 - 0.500_001f64.powi(2)).sqrt();
        assert!((hit.t - expected).abs() < 1e-9, "{} vs {expected}", hit.t);
    }

    #[test]
    fn a_far_camera_still_finds_the_outer_wall() {
        let ray = Ray {
            origin: DVec3::new(0.0, 0.0, 1e6),
            direction: DVec3::NEG_Z,
        };
        let hit = TORUS.intersect(&ray).expect("hit");
        assert!((hit.t - (1e6 - 1.0)).abs() < 1e-9, "{}", hit.t);
    }

    #[test]
    fn a_grazing_ray_over_the_tube_finds_its_close_pair_of_roots() {
        // Tangent height is y = 0.25 over the tube at x = 0.75; just below it the ray
        // enters the tube where sqrt(x² + z²) = R + sqrt(r² - y²), about 0.018 before z = 0.
        let ray = Ray {
            origin: DVec3::new(0.75, 0.25 - 1e-7, 5.0),
            direction: DVec3::NEG_Z,
        };
        let hit = TORUS.intersect(&ray).expect("grazing hit");
        let y = 0.25 - 1e-7f64;
        let ring = 0.75 + (0.25f64.powi(2) - y * y).sqrt();
        let expected = 5.0 - (ring * ring - 0.75f64.powi(2)).sqrt();
        assert!((hit.t - expected).abs() < 1e-9, "{} vs {expected}", hit.t);
    }
}
