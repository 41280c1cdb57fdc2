//! Shadows (contract 6.1): the visibility of each light from a shaded point,
//! against the object and the floor, with the shadow ray's origin offset by
//! the hit point's floating-point error (`geometry::offset_origin`).
//!
//! Model no more than a scene needs: a light gets shadow rays on a surface
//! only against the surfaces that can stand between it and a point of that
//! surface which faces it. Each shortcut is exact (the tests render every
//! shortcut scene both ways and compare bit for bit):
//! - on the object, against the object itself: only the torus; every other
//!   preset is convex or flat, so a ray leaving a point it faces away from
//!   cannot come back to it;
//! - on the object, against the floor: only a light below the floor plane (a
//!   point or spot light with `y` under the floor, or a directional light
//!   travelling upwards): every object point lies on or above the plane, and
//!   a segment between two points on or above it does not cross it;
//! - on the floor, against the floor: never (a plane cannot shadow itself);
//!   against the object: every light (a light below the floor reaches no
//!   floor point anyway, `N.L <= 0`, and gets no ray).
//!
//! The rays themselves are traced lane by lane with the scalar intersections
//! (only the lanes a light would reach ask); the lighting model around them
//! stays on the vector lanes.

use glam::DVec3;

use super::shading::{Occluder, Real};
use crate::geometry::{offset_origin, Floor, Ray, Shape};
use crate::lanes::{Simd, VectorMask, MAX_LANES};
use crate::scene::Light;

/// Which surface the shaded points lie on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum On {
    /// The preset shape.
    Object,
    /// The floor plane.
    Floor,
}

/// What one light's shadow rays are tested against.
#[derive(Clone, Copy, Debug, Default)]
struct Against {
    object: bool,
    floor: bool,
}

/// The shadow test for the points of one surface.
#[derive(Clone, Debug)]
pub(super) struct ShadowTest {
    on: On,
    shape: Shape,
    floor: Option<Floor>,
    lights: Vec<Against>,
}

impl ShadowTest {
    /// The test for points `on` a surface, or `None` when no light needs a
    /// shadow ray there. `exhaustive` turns the shortcuts off (tests only).
    pub(super) fn new(
        on: On,
        shape: Shape,
        floor: Option<Floor>,
        lights: &[Light],
        exhaustive: bool,
    ) -> Option<ShadowTest> {
        let against: Vec<Against> = lights
            .iter()
            .map(|light| {
                let below_floor = floor.is_some_and(|f| match *light {
                    Light::Point { position, .. } | Light::Spot { position, .. } => {
                        position.y < f.height
                    }
                    Light::Directional { direction, .. } => direction.y > 0.0,
                });
                match on {
                    On::Object => Against {
                        object: exhaustive || shape.can_shadow_itself(),
                        floor: floor.is_some() && (exhaustive || below_floor),
                    },
                    On::Floor => Against {
                        object: true,
                        floor: false,
                    },
                }
            })
            .collect();
        against
            .iter()
            .any(|a| a.object || a.floor)
            .then_some(ShadowTest {
                on,
                shape,
                floor,
                lights: against,
            })
    }

    /// Whether the open segment from `point` along `to_light`, `distance`
    /// long, meets a surface this light is tested against.
    ///
    /// `narrowing` is the unit roundoff of the shading's float type beyond
    /// f64's (0 for f64): f32 shading hands over a point rounded to f32.
    fn blocks(
        &self,
        light: usize,
        point: DVec3,
        normal: DVec3,
        to_light: DVec3,
        distance: f64,
        narrowing: f64,
    ) -> bool {
        let Some(against) = self.lights.get(light) else {
            return false;
        };
        let mut error = match self.on {
            On::Object => self.shape.point_error(point),
            On::Floor => self.floor.map_or(DVec3::ZERO, |f| f.point_error(point)),
        };
        if narrowing > 0.0 {
            // The f32 point and normal carry their own rounding (a few ulps
            // of f32 at the shape's scale): cover it too.
            error += (point.abs() + DVec3::ONE) * (4.0 * narrowing);
        }
        let ray = Ray {
            origin: offset_origin(point, error, normal, to_light),
            direction: to_light,
        };
        // The offset moved the origin by a few ulps towards the light, so the
        // segment is a few ulps shorter than `distance`: nothing can fit there.
        let before_light = |t: f64| t < distance;
        (against.object
            && self
                .shape
                .intersect(&ray)
                .is_some_and(|h| before_light(h.t)))
            || (against.floor
                && self
                    .floor
                    .and_then(|f| f.intersect(&ray))
                    .is_some_and(|h| before_light(h.t)))
    }
}

impl<V: Simd> Occluder<V> for ShadowTest
where
    V::Scalar: Real,
{
    const ACTIVE: bool = true;

    #[inline(always)]
    fn blocked(
        &self,
        light: usize,
        candidates: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_light: [V; 3],
        distance: V,
    ) -> V::Mask {
        let lanes = |v: [V; 3]| v.map(|c| c.to_array());
        let (p, n, l, d) = (
            lanes(point),
            lanes(normal),
            lanes(to_light),
            distance.to_array(),
        );
        let mut blocked = [false; MAX_LANES];
        for (i, b) in blocked.iter_mut().enumerate().take(V::N) {
            if candidates.lane(i) {
                let at = |v: &[[V::Scalar; MAX_LANES]; 3]| {
                    DVec3::new(
                        v[0][i].to_f64_exact(),
                        v[1][i].to_f64_exact(),
                        v[2][i].to_f64_exact(),
                    )
                };
                let narrowing = if V::Scalar::ROUNDOFF > f64::EPSILON {
                    V::Scalar::ROUNDOFF
                } else {
                    0.0
                };
                *b = self.blocks(
                    light,
                    at(&p),
                    at(&n),
                    at(&l),
                    d[i].to_f64_exact(),
                    narrowing,
                );
            }
        }
        let one = <V::Scalar as num_traits::One>::one();
        let zero = <V::Scalar as num_traits::Zero>::zero();
        V::from_fn(|i| if blocked[i] { one } else { zero }).gt(V::splat(zero))
    }
}
