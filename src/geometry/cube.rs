//! The axis-aligned cube `[-half, half]^3`.

use glam::DVec3;

use super::{Hit, LaneHits, Ray};
use crate::lanes::{Vector, VectorMask};

/// An axis-aligned cube centred at the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cube {
    /// Half the edge length, world units.
    pub half: f64,
}

impl Cube {
    /// The nearest hit with `t > 0` (slab test).
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (o, d) = (ray.origin.to_array(), ray.direction.to_array());
        let (mut t_near, mut near_axis) = (f64::NEG_INFINITY, 0);
        let (mut t_far, mut far_axis) = (f64::INFINITY, 0);
        for axis in 0..3 {
            if d[axis] == 0.0 {
                // Parallel to this slab: inside it for every t, or never.
                if o[axis].abs() > self.half {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / d[axis];
            let (mut t0, mut t1) = ((-self.half - o[axis]) * inv, (self.half - o[axis]) * inv);
            if t0 > t1 {
                std::mem::swap(&mut t0, &mut t1);
            }
            // Strict comparisons: on an edge the first axis (x, then y, then z) keeps
            // the face, so the normal is always one face's normal, never a blend.
            if t0 > t_near {
                t_near = t0;
                near_axis = axis;
            }
            if t1 < t_far {
                t_far = t1;
                far_axis = axis;
            }
        }
        if t_near > t_far || t_far <= 0.0 {
            return None;
        }
        let (t, axis, sign) = if t_near > 0.0 {
            (t_near, near_axis, -d[near_axis].signum())
        } else {
            (t_far, far_axis, d[far_axis].signum())
        };
        let mut point = ray.at(t).to_array();
        // Snap the face coordinate: the hit lies on the face plane exactly.
        point[axis] = sign * self.half;
        for (i, p) in point.iter_mut().enumerate() {
            if i != axis {
                *p = p.clamp(-self.half, self.half);
            }
        }
        let mut normal = [0.0; 3];
        normal[axis] = sign;
        Some(Hit {
            t,
            point: DVec3::from(point),
            normal: DVec3::from(normal),
        })
    }
}

impl Cube {
    /// [`Cube::intersect`] for `N` rays from one `origin`: the same
    /// operations in the same order on each lane, the branches turned into
    /// selects, so each lane equals the scalar hit bit for bit.
    #[inline(always)]
    pub fn intersect_lanes<V: Vector>(&self, origin: DVec3, direction: [V; 3]) -> LaneHits<V> {
        let (o, d, half) = (origin.to_array(), direction, self.half);
        let (zero, one) = (V::splat(0.0), V::splat(1.0));
        let mut outside = V::Mask::splat(false);
        let (mut t_near, mut near_axis) = (V::splat(f64::NEG_INFINITY), zero);
        let (mut t_far, mut far_axis) = (V::splat(f64::INFINITY), zero);
        for axis in 0..3 {
            // Parallel lanes take no part in the slabs (their t are ±inf or NaN).
            let parallel = d[axis].equals(zero);
            if o[axis].abs() > half {
                outside = outside | parallel;
            }
            let inv = one / d[axis];
            let (a, b) = (
                V::splat(-half - o[axis]) * inv,
                V::splat(half - o[axis]) * inv,
            );
            let swap = a.gt(b);
            let (t0, t1) = (V::select(swap, b, a), V::select(swap, a, b));
            let label = V::splat(axis as f64);
            let nearer = t0.gt(t_near) & !parallel;
            t_near = V::select(nearer, t0, t_near);
            near_axis = V::select(nearer, label, near_axis);
            let farther = t1.lt(t_far) & !parallel;
            t_far = V::select(farther, t1, t_far);
            far_axis = V::select(farther, label, far_axis);
        }
        let hit = !(outside | t_near.gt(t_far) | t_far.le(zero));
        if !hit.any() {
            return LaneHits::none();
        }
        let front = t_near.gt(zero);
        let t = V::select(front, t_near, t_far);
        let axis = V::select(front, near_axis, far_axis);
        // Plain code, no closures: see `crate::lanes` on closures and
        // target features.
        let on = [
            axis.equals(zero),
            axis.equals(one),
            axis.equals(V::splat(2.0)),
        ];
        let d_axis = V::select(on[0], d[0], V::select(on[1], d[1], d[2]));
        // `-signum(d)` entering, `signum(d)` leaving; d is not 0 on the axis
        // that set t, so signum is copysign(1, d).
        let sign = one.copysign(d_axis);
        let sign = V::select(front, -sign, sign);
        let p = V::add_scaled3(V::splat3(o), t, d);
        let (lo, hi) = (V::splat(-half), V::splat(half));
        let face = sign * hi;
        let mut point = p;
        let mut normal = [zero; 3];
        for i in 0..3 {
            let clamped = V::select(p[i].lt(lo), lo, V::select(p[i].gt(hi), hi, p[i]));
            point[i] = V::select(on[i], face, clamped);
            normal[i] = V::select(on[i], sign, zero);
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
    fn each_face_gets_its_own_normal() {
        let cube = Cube { half: 0.8 };
        for n in [
            DVec3::X,
            DVec3::NEG_X,
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::Z,
            DVec3::NEG_Z,
        ] {
            let ray = Ray {
                origin: n * 5.0 + DVec3::splat(0.1),
                direction: -n,
            };
            let hit = cube.intersect(&ray).expect("hit");
            assert_eq!(hit.normal, n);
            // The origin is offset by 0.1 on every axis, so along the face normal too.
            let expected = 4.2 + 0.1 * (n.x + n.y + n.z);
            assert!((hit.t - expected).abs() < 1e-12, "{n}: {}", hit.t);
        }
    }

    #[test]
    fn an_edge_hit_has_a_face_normal() {
        let cube = Cube { half: 0.8 };
        let ray = Ray {
            origin: DVec3::new(5.8, 5.8, 0.0),
            direction: DVec3::new(-1.0, -1.0, 0.0).normalize(),
        };
        let hit = cube.intersect(&ray).expect("hit");
        assert_eq!(hit.normal.length(), 1.0);
        assert!(hit.normal == DVec3::X || hit.normal == DVec3::Y);
    }

    #[test]
    fn a_ray_parallel_to_a_face_outside_misses() {
        let cube = Cube { half: 0.8 };
        let ray = Ray {
            origin: DVec3::new(0.81, 0.0, 5.0),
            direction: DVec3::NEG_Z,
        };
        assert!(cube.intersect(&ray).is_none());
    }
}
