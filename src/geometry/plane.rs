//! Flat surfaces: the two-sided square preset and the infinite floor.

use glam::DVec3;

use super::{Hit, LaneHits, Ray};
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
        DVec3::new(point.x.abs(), 0.0, point.z.abs()) * super::gamma(8)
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

    /// Each lane of [`Floor::intersect_lanes`] against the scalar hit,
    /// from above, below and on the plane, with rays towards it, away from
    /// it, level with it (d.y = ±0) and a packet mixing them: the early
    /// return for packets that all point away must change no lane.
    struct Compare<'a> {
        floor: Floor,
        origin: DVec3,
        directions: &'a [DVec3],
    }

    impl crate::lanes::LaneKernel for Compare<'_> {
        type Output = usize;
        #[inline(always)]
        fn run<V: Vector>(self) -> usize {
            use crate::lanes::VectorMask as _;
            let mut hits = 0;
            for chunk in self.directions.chunks(V::N) {
                let pick = |i: usize| chunk[i.min(chunk.len() - 1)];
                let d = [
                    V::from_fn(|i| pick(i).x),
                    V::from_fn(|i| pick(i).y),
                    V::from_fn(|i| pick(i).z),
                ];
                let lanes = self.floor.intersect_lanes(self.origin, d);
                for (i, &direction) in chunk.iter().enumerate() {
                    let ray = Ray {
                        origin: self.origin,
                        direction,
                    };
                    let scalar = self.floor.intersect(&ray);
                    assert_eq!(lanes.hit.lane(i), scalar.is_some(), "{ray:?}");
                    if let Some(h) = scalar {
                        hits += 1;
                        assert_eq!(lanes.t.lane(i).to_bits(), h.t.to_bits(), "{ray:?}");
                        let point = [lanes.point[0], lanes.point[1], lanes.point[2]]
                            .map(|c| c.lane(i).to_bits());
                        assert_eq!(point, h.point.to_array().map(f64::to_bits), "{ray:?}");
                    }
                }
            }
            hits
        }
    }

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
                let ran = crate::lanes::for_each_isa(|isa| {
                    crate::lanes::dispatch(
                        isa,
                        Compare {
                            floor,
                            origin,
                            directions,
                        },
                    );
                });
                assert!(ran >= 1);
            }
        }
        // From above, the rays going down hit; from below, those going up.
        let count = |origin: DVec3, directions: &[DVec3]| {
            crate::lanes::dispatch(
                crate::lanes::Isa::Baseline,
                Compare {
                    floor,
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
