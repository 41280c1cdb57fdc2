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
//! (only the lanes a light would reach ask), except the two that cost most,
//! which run on vector lanes with the scalar operations in the scalar order:
//! floor points against the sphere, and any point against the torus (whose
//! quartic was most of a torus render's shadows). The lighting model around
//! them stays on the vector lanes.

use glam::DVec3;

use super::shading::{Occluder, Real};
use crate::geometry::{offset_origin, Floor, Ray, Shape, Torus};
use crate::lanes::{Isa, LaneKernel, Simd, Vector, VectorMask, MAX_LANES};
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
    /// The vector instructions of the torus's shadow rays (the render's).
    isa: Isa,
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
        isa: Isa,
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
                isa,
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
        let mut error = self.point_error(point);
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
        (against.object && self.shape.intersect(&ray).is_some_and(|h| h.t < distance))
            || self.floor_blocks(*against, &ray, distance)
    }

    /// The error bound of a shaded point of this test's surface.
    fn point_error(&self, point: DVec3) -> DVec3 {
        match self.on {
            On::Object => self.shape.point_error(point),
            On::Floor => self.floor.map_or(DVec3::ZERO, |f| f.point_error(point)),
        }
    }

    /// Whether the floor, where this light is tested against it, meets `ray`
    /// before `distance`.
    fn floor_blocks(&self, against: Against, ray: &Ray, distance: f64) -> bool {
        against.floor
            && self
                .floor
                .and_then(|f| f.intersect(ray))
                .is_some_and(|h| h.t < distance)
    }

    /// [`ShadowTest::blocks`] for the torus at f64 shading, its rays
    /// against the torus traced on lanes (the quartic is what a torus's
    /// shadows cost): the same origins, and each lane's hit is the scalar
    /// `Torus::intersect`'s bit for bit, so the same answers.
    #[allow(clippy::too_many_arguments)]
    fn torus_blocks(
        &self,
        torus: &Torus,
        against: Against,
        candidates: &[bool; MAX_LANES],
        points: [[f64; MAX_LANES]; 3],
        normals: [[f64; MAX_LANES]; 3],
        to_light: [[f64; MAX_LANES]; 3],
        distance: &[f64; MAX_LANES],
    ) -> [bool; MAX_LANES] {
        let mut blocked = [false; MAX_LANES];
        let mut rays = TorusRays {
            torus,
            origins: [[0.0; MAX_LANES]; 3],
            directions: [[0.0; MAX_LANES]; 3],
            distance: [0.0; MAX_LANES],
            lane: [0; MAX_LANES],
            count: 0,
        };
        for i in (0..MAX_LANES).filter(|&i| candidates[i]) {
            let at = |v: &[[f64; MAX_LANES]; 3]| DVec3::new(v[0][i], v[1][i], v[2][i]);
            let point = at(&points);
            let ray = Ray {
                origin: offset_origin(point, self.point_error(point), at(&normals), at(&to_light)),
                direction: at(&to_light),
            };
            if self.floor_blocks(against, &ray, distance[i]) {
                blocked[i] = true;
            } else if against.object {
                let k = rays.count;
                for c in 0..3 {
                    rays.origins[c][k] = ray.origin.to_array()[c];
                    rays.directions[c][k] = ray.direction.to_array()[c];
                }
                rays.distance[k] = distance[i];
                rays.lane[k] = i;
                rays.count += 1;
            }
        }
        let (count, lane) = (rays.count, rays.lane);
        if count > 0 {
            let hits = crate::lanes::dispatch(self.isa, rays);
            for k in 0..count {
                blocked[lane[k]] |= hits[k];
            }
        }
        blocked
    }
}

/// Shadow rays against the torus, up to [`MAX_LANES`] of them, for
/// [`ShadowTest::torus_blocks`]: whether each meets it before its light.
struct TorusRays<'a> {
    torus: &'a Torus,
    origins: [[f64; MAX_LANES]; 3],
    directions: [[f64; MAX_LANES]; 3],
    distance: [f64; MAX_LANES],
    /// The shading lane each ray is for.
    lane: [usize; MAX_LANES],
    count: usize,
}

impl LaneKernel for TorusRays<'_> {
    type Output = [bool; MAX_LANES];

    #[inline(always)]
    fn run<V: Vector>(self) -> [bool; MAX_LANES] {
        let mut blocked = [false; MAX_LANES];
        for first in (0..self.count).step_by(V::N) {
            // Lanes past the last ray repeat it (their answers are dropped).
            let pick = |i: usize| (first + i).min(self.count - 1);
            let o = self.origins.map(|c| V::from_fn(|i| c[pick(i)]));
            let d = self.directions.map(|c| V::from_fn(|i| c[pick(i)]));
            let hits = self.torus.intersect_lanes_from(o, d);
            for i in 0..V::N.min(self.count - first) {
                blocked[first + i] = hits.hit.lane(i) && hits.t.lane(i) < self.distance[first + i];
            }
        }
        blocked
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
        if let (On::Floor, Shape::Sphere(sphere), Some(against)) =
            (self.on, self.shape, self.lights.get(light))
        {
            if V::Scalar::ROUNDOFF <= f64::EPSILON && against.object && !against.floor {
                return candidates & sphere.occludes_from_floor_lanes(point, to_light, distance);
            }
        }
        let lanes = |v: [V; 3]| v.map(|c| c.to_array());
        let (p, n, l, d) = (
            lanes(point),
            lanes(normal),
            lanes(to_light),
            distance.to_array(),
        );
        let mut blocked = [false; MAX_LANES];
        if let (Shape::Torus(torus), Some(&against)) = (&self.shape, self.lights.get(light)) {
            if V::Scalar::ROUNDOFF <= f64::EPSILON {
                let f64s = |v: [[V::Scalar; MAX_LANES]; 3]| v.map(|c| c.map(|x| x.to_f64_exact()));
                let mut wanted = [false; MAX_LANES];
                for (i, w) in wanted.iter_mut().enumerate().take(V::N) {
                    *w = candidates.lane(i);
                }
                let blocked = self.torus_blocks(
                    torus,
                    against,
                    &wanted,
                    f64s(p),
                    f64s(n),
                    f64s(l),
                    &d.map(|x| x.to_f64_exact()),
                );
                let one = <V::Scalar as num_traits::One>::one();
                let zero = <V::Scalar as num_traits::Zero>::zero();
                return V::from_fn(|i| if blocked[i] { one } else { zero }).gt(V::splat(zero));
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Sphere;
    use crate::lanes::{dispatch, for_each_isa, LaneKernel, Vector};

    /// Floor points and light directions compared lane by lane with the scalar test.
    struct Compare<'a>(&'a [(DVec3, DVec3, f64)]);

    impl LaneKernel for Compare<'_> {
        type Output = usize;
        #[inline(always)]
        fn run<V: Vector>(self) -> usize {
            let sphere = Shape::Sphere(Sphere { radius: 1.0 });
            let floor = Floor { height: -1.0 };
            let mut agreed = 0;
            for chunk in self.0.chunks_exact(V::N) {
                let lane = |f: &dyn Fn(&(DVec3, DVec3, f64)) -> f64| V::from_fn(|i| f(&chunk[i]));
                let p = [lane(&|c| c.0.x), lane(&|c| c.0.y), lane(&|c| c.0.z)];
                let l = [lane(&|c| c.1.x), lane(&|c| c.1.y), lane(&|c| c.1.z)];
                let d = lane(&|c| c.2);
                let blocked = Sphere { radius: 1.0 }.occludes_from_floor_lanes(p, l, d);
                for (i, &(p, l, d)) in chunk.iter().enumerate() {
                    let origin = offset_origin(p, floor.point_error(p), DVec3::Y, l);
                    assert_eq!(origin, p, "a floor point needs no offset");
                    let scalar = sphere.occludes(
                        &Ray {
                            origin,
                            direction: l,
                        },
                        d,
                    );
                    assert_eq!(blocked.lane(i), scalar, "{p} towards {l}, {d}");
                    agreed += 1;
                }
            }
            agreed
        }
    }

    #[test]
    fn the_sphere_test_on_lanes_is_the_scalar_test_on_every_isa() {
        let mut rng = crate::test_rng::XorShift::new(0x9e37_79b9_7f4a_7c15);
        let mut next = || rng.signed_unit();
        let mut cases = Vec::new();
        for k in 0..4096 {
            let p = DVec3::new(2.0 * next(), -1.0, 2.0 * next());
            // Up towards lights above; a few straight up through the contact.
            let l = if k % 64 == 0 {
                DVec3::Y
            } else {
                DVec3::new(next(), next().abs() + 0.05, next()).normalize()
            };
            let d = if k % 3 == 0 {
                f64::INFINITY
            } else {
                0.5 + 4.0 * next().abs()
            };
            cases.push((p, l, d));
        }
        let blocked = cases
            .iter()
            .filter(|(p, l, d)| {
                Shape::Sphere(Sphere { radius: 1.0 }).occludes(
                    &Ray {
                        origin: *p,
                        direction: *l,
                    },
                    *d,
                )
            })
            .count();
        assert!(
            blocked > 300 && blocked < 3800,
            "both answers occur: {blocked}"
        );
        for (isa, agreed) in for_each_isa(|isa| dispatch(isa, Compare(&cases))) {
            assert_eq!(agreed, cases.len(), "{isa:?}");
        }
    }

    /// The torus's shadow rays on lanes give the scalar answers: points on
    /// the torus (from camera rays, as the renderer finds them) and on the
    /// floor, towards a high, a grazing and a directional light, with the
    /// floor tested too (exhaustive), compared ray by ray on every ISA.
    #[test]
    fn the_torus_shadow_rays_on_lanes_answer_as_the_scalar_ones() {
        let scene = crate::scene::parse(
            br#"{"geometry":"torus","floor":true,"shadows":true,"lights":[
                {"kind":"point","position":[0.4,2.5,0.3]},
                {"kind":"point","position":[3,0.05,-0.5]},
                {"kind":"directional","direction":[-0.3,-1,0.2]}]}"#,
        )
        .expect("valid");
        let shape = scene.geometry.shape();
        let floor = Floor {
            height: scene.geometry.floor_height(),
        };
        let points = torus_and_floor_points(&shape, &floor);
        let (mut blocked, mut total) = (0, 0);
        for isa in Isa::ALL.into_iter().filter(|isa| isa.effective() == *isa) {
            for on in [On::Object, On::Floor] {
                let test = ShadowTest::new(on, shape, Some(floor), &scene.lights, true, isa)
                    .expect("rays");
                let Shape::Torus(torus) = &test.shape else {
                    unreachable!("a torus")
                };
                let on_surface: Vec<_> = points.iter().filter(|p| p.0 == on).collect();
                for light in 0..scene.lights.len() {
                    let rays = towards(&scene.lights[light], &on_surface);
                    for chunk in rays.chunks(MAX_LANES) {
                        let mut candidates = [false; MAX_LANES];
                        let (mut p, mut n, mut l) = (
                            [[0.0; MAX_LANES]; 3],
                            [[0.0; MAX_LANES]; 3],
                            [[0.0; MAX_LANES]; 3],
                        );
                        let mut d = [0.0; MAX_LANES];
                        for (i, ray) in chunk.iter().enumerate() {
                            candidates[i] = true;
                            for c in 0..3 {
                                p[c][i] = ray.0.to_array()[c];
                                n[c][i] = ray.1.to_array()[c];
                                l[c][i] = ray.2.to_array()[c];
                            }
                            d[i] = ray.3;
                        }
                        let against = test.lights[light];
                        let lanes = test.torus_blocks(torus, against, &candidates, p, n, l, &d);
                        for (i, &(p, n, l, d)) in chunk.iter().enumerate() {
                            let scalar = test.blocks(light, p, n, l, d, 0.0);
                            assert_eq!(lanes[i], scalar, "{on:?} {p} towards {l} ({isa:?})");
                            blocked += usize::from(scalar);
                            total += 1;
                        }
                    }
                }
            }
        }
        assert!(
            blocked > total / 20 && blocked < total - total / 20,
            "{blocked} of {total}"
        );
    }

    /// Points on the torus (where camera rays from above meet it) and on the
    /// floor, with their normals.
    fn torus_and_floor_points(shape: &Shape, floor: &Floor) -> Vec<(On, DVec3, DVec3)> {
        let mut points = Vec::new();
        for k in 0..600 {
            let (u, v) = (f64::from(k % 30) / 29.0, f64::from(k / 30) / 19.0);
            let origin = DVec3::new(0.3, 2.2, 2.6);
            let target = DVec3::new(2.4 * u - 1.2, -0.3, 2.4 * v - 1.2);
            let ray = Ray {
                origin,
                direction: (target - origin).normalize(),
            };
            if let Some(hit) = shape.intersect(&ray) {
                points.push((On::Object, hit.point, hit.normal));
            }
            points.push((
                On::Floor,
                DVec3::new(3.0 * u - 1.5, floor.height, 3.0 * v - 1.5),
                DVec3::Y,
            ));
        }
        points
    }

    /// Each point's shadow ray towards `light`: point, normal, direction
    /// to the light and distance.
    fn towards(light: &Light, points: &[&(On, DVec3, DVec3)]) -> Vec<(DVec3, DVec3, DVec3, f64)> {
        points
            .iter()
            .map(|&&(_, p, n)| {
                let (l, d) = match *light {
                    Light::Point { position, .. } | Light::Spot { position, .. } => {
                        ((position - p).normalize(), (position - p).length())
                    }
                    Light::Directional { direction, .. } => (-direction.normalize(), f64::INFINITY),
                };
                (p, n, l, d)
            })
            .collect()
    }
}
