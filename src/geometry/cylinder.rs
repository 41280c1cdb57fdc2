//! The capped cylinder with axis y.

use glam::DVec3;

use super::roots::quadratic;
use super::{Hit, LaneHits, Ray};
use crate::lanes::Vector;

/// A cylinder around the y axis, `x² + z² <= radius²`, `|y| <= half_height`, flat caps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// Radius, world units.
    pub radius: f64,
    /// Half the height, world units.
    pub half_height: f64,
}

impl Cylinder {
    /// The nearest hit with `t > 0`: the side or a cap, whichever comes first.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (o, d) = (ray.origin, ray.direction);
        let mut best: Option<Hit> = None;
        let mut consider = |hit: Hit| {
            if hit.t > 0.0 && best.is_none_or(|b| hit.t < b.t) {
                best = Some(hit);
            }
        };

        // Side: (ox + t dx)² + (oz + t dz)² = r². With a = dx² + dz² and b = o·d in xz,
        // b² - ac = a r² - (ox dz - oz dx)²: the 2-D cross product gives the distance
        // of the line from the axis without the cancellation of b² - ac.
        let a = d.x * d.x + d.z * d.z;
        if a > 0.0 {
            let b_half = o.x * d.x + o.z * d.z;
            let cross = o.x * d.z - o.z * d.x;
            let disc = a * self.radius * self.radius - cross * cross;
            let c = o.x * o.x + o.z * o.z - self.radius * self.radius;
            if let Some((t0, t1)) = quadratic(a, b_half, c, disc) {
                for t in [t0, t1] {
                    let p = ray.at(t);
                    if t > 0.0 && p.y.abs() <= self.half_height {
                        let radial = DVec3::new(p.x, 0.0, p.z);
                        let normal = radial / radial.length();
                        let point = DVec3::new(normal.x * self.radius, p.y, normal.z * self.radius);
                        consider(Hit { t, point, normal });
                        break;
                    }
                }
            }
        }

        // Caps: y = ±half_height.
        if d.y != 0.0 {
            for sign in [1.0, -1.0] {
                let t = (sign * self.half_height - o.y) / d.y;
                let p = ray.at(t);
                if t > 0.0 && p.x * p.x + p.z * p.z <= self.radius * self.radius {
                    let point = DVec3::new(p.x, sign * self.half_height, p.z);
                    consider(Hit {
                        t,
                        point,
                        normal: DVec3::new(0.0, sign, 0.0),
                    });
                }
            }
        }
        best
    }
}

impl Cylinder {
    /// [`Cylinder::intersect`] for `N` rays from one `origin`: the same
    /// operations in the same order on each lane (side, then the top cap,
    /// then the bottom one, each taken where it is nearer), so each lane
    /// equals the scalar hit bit for bit.
    #[inline(always)]
    pub fn intersect_lanes<V: Vector>(&self, origin: DVec3, direction: [V; 3]) -> LaneHits<V> {
        let (o, d) = (origin, direction);
        let (r, h) = (self.radius, self.half_height);
        let zero = V::splat(0.0);
        let splat_o = V::splat3(o.to_array());

        // Side: `quadratic(a, b_half, c, disc)` on lanes.
        let a = d[0] * d[0] + d[2] * d[2];
        let b_half = splat_o[0] * d[0] + splat_o[2] * d[2];
        let cross = splat_o[0] * d[2] - splat_o[2] * d[0];
        let disc = a * V::splat(r) * V::splat(r) - cross * cross;
        let c = V::splat(o.x * o.x + o.z * o.z - r * r);
        let real = a.gt(zero) & !disc.lt(zero);
        let (lo, hi) = super::roots::quadratic_lanes(Some(a), b_half, c, disc);
        // The first of the two within the height (plain code, no closure:
        // see `crate::lanes` on closures and target features).
        let (p_lo, p_hi) = (
            V::add_scaled3(splat_o, lo, d),
            V::add_scaled3(splat_o, hi, d),
        );
        let height = V::splat(h);
        let first = lo.gt(zero) & p_lo[1].abs().le(height);
        let second = hi.gt(zero) & p_hi[1].abs().le(height);
        let side = real & (first | second);
        let mut t = V::select(first, lo, hi);
        let p = V::select3(first, p_lo, p_hi);
        let radial = [p[0], zero, p[2]];
        let length = V::dot(radial, radial).sqrt();
        let n = [p[0] / length, zero / length, p[2] / length];
        let mut point = [n[0] * V::splat(r), p[1], n[2] * V::splat(r)];
        let mut normal = n;
        let mut hit = side;

        // Caps: y = ±half_height, where the ray is not parallel to them.
        let crosses = !d[1].equals(zero);
        for sign in [1.0, -1.0] {
            let t_cap = V::splat(sign * h - o.y) / d[1];
            let p = V::add_scaled3(splat_o, t_cap, d);
            let inside = (p[0] * p[0] + p[2] * p[2]).le(V::splat(r * r));
            let take = crosses & t_cap.gt(zero) & inside & (!hit | t_cap.lt(t));
            t = V::select(take, t_cap, t);
            point = V::select3(take, [p[0], V::splat(sign * h), p[2]], point);
            normal = V::select3(take, [zero, V::splat(sign), zero], normal);
            hit = hit | take;
        }
        LaneHits {
            hit,
            t,
            point,
            normal,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn side_and_caps_have_their_normals() {
        let cyl = Cylinder {
            radius: 0.8,
            half_height: 1.0,
        };
        let side = cyl
            .intersect(&Ray {
                origin: DVec3::new(0.0, 0.5, 5.0),
                direction: DVec3::NEG_Z,
            })
            .expect("side");
        assert_eq!(side.normal, DVec3::Z);
        assert!((side.t - 4.2).abs() < 1e-12);
        let top = cyl
            .intersect(&Ray {
                origin: DVec3::new(0.1, 5.0, 0.0),
                direction: DVec3::NEG_Y,
            })
            .expect("cap");
        assert_eq!(top.normal, DVec3::Y);
        assert!((top.t - 4.0).abs() < 1e-12);
    }

    #[test]
    fn a_far_camera_keeps_the_side_hit_precise() {
        let cyl = Cylinder {
            radius: 0.8,
            half_height: 1.0,
        };
        let ray = Ray {
            origin: DVec3::new(0.0, 0.0, 1e7),
            direction: DVec3::NEG_Z,
        };
        let hit = cyl.intersect(&ray).expect("hit");
        assert!((hit.t - (1e7 - 0.8)).abs() < 1e-8);
    }
}
