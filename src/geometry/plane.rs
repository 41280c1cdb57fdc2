//! Flat surfaces: the two-sided square preset and the infinite floor.

use glam::DVec3;

use super::{Hit, LaneHits, Ray};
use crate::lanes::float::gamma;
use crate::lanes::Vector;

/// The square `|x|, |y| <= half` at `z = 0`; its normal faces the ray's origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Square {
    /// Half the edge length, world units.
    pub half: f64,
}

impl Square {
    /// The hit with `t > 0`, if the ray crosses z = 0 inside the square.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (o, d) = (ray.origin, ray.direction);
        if d.z == 0.0 {
            return None;
        }
        let t = -o.z / d.z;
        let p = ray.at(t);
        if !(t > 0.0 && p.x.abs() <= self.half && p.y.abs() <= self.half) {
            return None;
        }
        // Two-sided: the normal points back towards where the ray came from.
        let normal = if d.z < 0.0 { DVec3::Z } else { DVec3::NEG_Z };
        Some(Hit {
            t,
            point: DVec3::new(p.x, p.y, 0.0),
            normal,
        })
    }
}

/// The infinite floor plane `y = height`, normal +y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Floor {
    /// The plane's y, world units.
    pub height: f64,
}

impl Floor {
    /// A bound on how far rounding can put a floor hit off the plane, per
    /// coordinate: the point's y is set to the plane's exactly, so nothing
    /// across it; x and z carry the error of `o + t d`, which stays in the
    /// plane and needs no offset (they are bounded here by their magnitude
    /// only so the vector is the same kind as [`super::Shape::point_error`]).
    pub fn point_error(&self, point: DVec3) -> DVec3 {
        DVec3::new(point.x.abs(), 0.0, point.z.abs()) * gamma(8)
    }

    /// The hit with `t > 0`, if the ray crosses the plane.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (o, d) = (ray.origin, ray.direction);
        if d.y == 0.0 {
            return None;
        }
        let t = (self.height - o.y) / d.y;
        if !(t > 0.0 && t.is_finite()) {
            return None;
        }
        let p = ray.at(t);
        Some(Hit {
            t,
            point: DVec3::new(p.x, self.height, p.z),
            normal: DVec3::Y,
        })
    }

    /// [`Floor::intersect`] for `N` rays from one `origin`, bit for bit per lane.
    #[inline(always)]
    pub fn intersect_lanes<V: Vector>(&self, origin: DVec3, direction: [V; 3]) -> LaneHits<V> {
        let zero = V::splat(0.0);
        let d = direction;
        let rise = self.height - origin.y;
        // t > 0 only where d.y has the sign of `rise` (a zero or NaN rise
        // gives t = 0 or NaN: no hit): rays away from the plane, the sky of a
        // preview, skip the division. Exact: every hit is still computed.
        let towards = if rise > 0.0 {
            d[1].gt(zero)
        } else if rise < 0.0 {
            d[1].lt(zero)
        } else {
            return LaneHits::none();
        };
        if !crate::lanes::VectorMask::any(towards) {
            return LaneHits::none();
        }
        let t = V::splat(rise) / d[1];
        // d.y = 0 gives t = ±inf or NaN, which the finiteness test refuses too.
        let hit = !d[1].equals(zero) & t.gt(zero) & t.is_finite();
        LaneHits {
            hit,
            t,
            point: [
                V::splat(origin.x) + t * d[0],
                V::splat(self.height),
                V::splat(origin.z) + t * d[2],
            ],
            normal: [zero, V::splat(1.0), zero],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_square_faces_the_viewer_from_both_sides() {
        let square = Square { half: 1.0 };
        let front = square.intersect(&Ray {
            origin: DVec3::new(0.0, 0.0, 3.0),
            direction: DVec3::NEG_Z,
        });
        let back = square.intersect(&Ray {
            origin: DVec3::new(0.0, 0.0, -3.0),
            direction: DVec3::Z,
        });
        assert_eq!(front.map(|h| h.normal), Some(DVec3::Z));
        assert_eq!(back.map(|h| h.normal), Some(DVec3::NEG_Z));
    }

    #[test]
    fn the_floor_is_hit_only_going_towards_it() {
        let floor = Floor { height: -1.0 };
        let down = Ray {
            origin: DVec3::ZERO,
            direction: DVec3::new(0.0, -1.0, -1.0).normalize(),
        };
        let up = Ray {
            origin: DVec3::ZERO,
            direction: DVec3::Y,
        };
        let hit = floor.intersect(&down).expect("hit");
        assert_eq!(hit.point.y, -1.0);
        assert!(floor.intersect(&up).is_none());
    }
}
