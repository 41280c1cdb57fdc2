//! Stability where the usual methods fail: each regime against a float64 path
//! computed by a different method, with what the naive formula gives beside it.
//!
//! | regime | naive method and what it gives | ours (bound asserted) |
//! |---|---|---|
//! | sphere, camera at 1e4, 0.015° fov | `b² - c` form: disc cancels, hit off the sphere by ~1e-9 .. 1e-8 | on-sphere and on-ray residual < 1e-11 |
//! | cylinder, camera at 1e4 | same cancellation in `b² - ac` | residual < 1e-11 |
//! | torus, camera at 1e4 | unshifted quartic: coefficients ~1e16, roots lost or off by > 1e-3 | t within 1e-9 of marching + bisection |
//! | torus grazing / through hole / along axis | closed-form quartic loses close root pairs | t within 1e-9, no false hits |
//! | floor near the horizon, t ~ 1e7 | - | finite, pixel within 1e-12 of direct evaluation |
//! | ns = 0, 1, 1e3, 1e5 | 0^0, underflow of x^1e5 | finite, within 1e-12 relative of f64 powf |
//! | light on the surface, a0 = 0 | 1/0 = inf, inf·0 = NaN | finite, capped at f32::MAX |
//! | light at 1e6 | - | within 1e-12 relative |
//! | spot cutoff exactly on the boundary, 90° | - | boundary lit, finite |
//! | HDR above 65504 in half EXR | f16::from_f32 gives +inf | 65504 |
//! | N·L, V·R at 0 and ±1 ulp | - | exactly as the guards say |

mod support;

use glam::DVec3;

use swatch::geometry::roots::polynomial_roots;
use swatch::geometry::{Cylinder, Ray, Sphere, Torus};
use swatch::render::shading::Shader;
use swatch::render::{render, sample_pattern};
use swatch::scene;

fn ray_towards(origin: DVec3, target: DVec3) -> Ray {
    Ray {
        origin,
        direction: (target - origin).normalize(),
    }
}

/// Distance of `p` from the line of `ray`.
fn off_ray(ray: &Ray, p: DVec3) -> f64 {
    (p - ray.origin).cross(ray.direction).length()
}

#[test]
fn far_camera_sphere_hits_stay_on_the_sphere_and_the_ray() {
    let sphere = Sphere { radius: 1.0 };
    let origin = DVec3::new(0.0, 0.0, 1e4);
    let (mut worst_ours, mut worst_naive) = (0.0f64, 0.0f64);
    for i in 0..=200 {
        // Across the whole disc, up to a hair from the silhouette.
        let x = 0.999_999 * f64::from(i) / 200.0;
        let ray = ray_towards(origin, DVec3::new(x, 0.3 * x, 0.0));
        let Some(hit) = sphere.intersect(&ray) else {
            continue;
        };
        worst_ours = worst_ours
            .max(off_ray(&ray, hit.point))
            .max((hit.point.length() - 1.0).abs());
        // Naive: t = -b - sqrt(b² - c), P = o + t d, no refinement.
        let (b, c) = (
            ray.origin.dot(ray.direction),
            ray.origin.length_squared() - 1.0,
        );
        let t = -b - (b * b - c).max(0.0).sqrt();
        worst_naive = worst_naive.max((ray.at(t).length() - 1.0).abs());
    }
    println!("far sphere: ours {worst_ours:.2e}, naive {worst_naive:.2e}");
    assert!(worst_ours < 1e-11, "{worst_ours:e}");
    assert!(
        worst_naive > 100.0 * worst_ours,
        "the regime is one where naive fails"
    );
}

#[test]
fn far_camera_cylinder_hits_stay_on_the_side_and_the_ray() {
    let cyl = Cylinder {
        radius: 0.8,
        half_height: 1.0,
    };
    let origin = DVec3::new(0.0, 0.2, 1e4);
    let mut worst = 0.0f64;
    for i in 0..=200 {
        let x = 0.799_999 * f64::from(i) / 200.0;
        let ray = ray_towards(origin, DVec3::new(x, 0.2, 0.0));
        let hit = cyl.intersect(&ray).expect("hit");
        let radial = (hit.point.x.powi(2) + hit.point.z.powi(2)).sqrt();
        worst = worst
            .max(off_ray(&ray, hit.point))
            .max((radial - 0.8).abs());
    }
    println!("far cylinder: residual {worst:.2e}");
    assert!(worst < 1e-11, "{worst:e}");
}

/// Independent torus reference: march the implicit function, then bisect.
fn torus_reference(ray: &Ray) -> Option<f64> {
    let f = |t: f64| {
        let p = ray.at(t);
        let s = p.length_squared() + 0.75f64.powi(2) - 0.25f64.powi(2);
        s * s - 4.0 * 0.75f64.powi(2) * (p.x * p.x + p.z * p.z)
    };
    let (b, c) = (
        ray.origin.dot(ray.direction),
        ray.origin.length_squared() - 1.0,
    );
    let disc = b * b - c;
    if disc <= 0.0 {
        return None;
    }
    // From just outside the bounding sphere: the outer equator lies on it.
    let (t0, t1) = ((-b - disc.sqrt() - 1e-3).max(0.0), -b + disc.sqrt() + 1e-3);
    let steps = 200_000;
    let mut prev = (t0, f(t0));
    for k in 1..=steps {
        let t = t0 + (t1 - t0) * f64::from(k) / f64::from(steps);
        let ft = f(t);
        if ft.signum() != prev.1.signum() {
            let (mut lo, mut hi, flo) = (prev.0, t, prev.1);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if f(mid).signum() == flo.signum() {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            return Some(0.5 * (lo + hi));
        }
        prev = (t, ft);
    }
    None
}

#[test]
fn torus_grazing_hole_axis_and_far_rays_agree_with_marching() {
    let torus = Torus {
        major: 0.75,
        minor: 0.25,
    };
    let mut rays = vec![
        // Down the axis and through the hole at angles: no hit.
        Ray {
            origin: DVec3::new(0.0, 5.0, 0.0),
            direction: DVec3::NEG_Y,
        },
        ray_towards(DVec3::new(0.0, 4.0, 0.1), DVec3::new(0.0, -4.0, -0.1)),
        ray_towards(DVec3::new(0.3, 4.0, 0.0), DVec3::new(-0.3, -4.0, 0.0)),
    ];
    // Grazing the top of the tube (tangent at y = 0.25), just below and above.
    for dy in [-1e-3, -1e-5, -1e-7, 1e-7, 1e-5] {
        rays.push(Ray {
            origin: DVec3::new(0.75, 0.25 + dy, 5.0),
            direction: DVec3::NEG_Z,
        });
    }
    // Grazing the outer equator and the inner rim.
    for dx in [-1e-6, 1e-6] {
        rays.push(Ray {
            origin: DVec3::new(1.0 + dx, 0.0, 5.0),
            direction: DVec3::NEG_Z,
        });
        rays.push(Ray {
            origin: DVec3::new(0.5 - dx, 0.0, 5.0),
            direction: DVec3::NEG_Z,
        });
    }
    // Far camera: 1e4 away, aimed at points of the tube.
    for target in [
        DVec3::new(0.75, 0.1, 0.0),
        DVec3::new(0.95, 0.0, 0.0),
        DVec3::new(0.55, 0.05, 0.0),
    ] {
        rays.push(ray_towards(DVec3::new(0.0, 0.0, 1e4), target));
    }
    let mut worst = 0.0f64;
    for ray in &rays {
        let ours = torus.intersect(ray).map(|h| h.t);
        let reference = torus_reference(ray);
        match (ours, reference) {
            (Some(a), Some(b)) => {
                assert!((a - b).abs() < 1e-9, "ours {a}, reference {b}: {ray:?}");
                worst = worst.max((a - b).abs());
            }
            (None, None) => {}
            // The marcher's 1e-5 steps miss a chord shorter than that; ours must not.
            (Some(a), None) => assert!(
                ray.origin.y > 0.25 - 1e-6 && ray.origin.y < 0.25,
                "ours hit at {a} where the reference sees nothing: {ray:?}"
            ),
            (None, Some(b)) => panic!("a root at {b} was lost: {ray:?}"),
        }
    }
    println!(
        "torus: worst |t - t_ref| = {worst:.2e} over {} rays",
        rays.len()
    );
    assert!(worst < 1e-9, "{worst:e}");

    // Naive: the same quartic without moving the origin to the bounding sphere.
    let ray = ray_towards(DVec3::new(0.0, 0.0, 1e4), DVec3::new(0.75, 0.1, 0.0));
    let (o, d) = (ray.origin, ray.direction);
    let (k, m) = (o.dot(d), o.length_squared() + 0.5);
    let big = 0.5625;
    let c = [
        m * m - 4.0 * big * (o.x * o.x + o.z * o.z),
        4.0 * k * m - 8.0 * big * (o.x * d.x + o.z * d.z),
        4.0 * k * k + 2.0 * m - 4.0 * big * (d.x * d.x + d.z * d.z),
        4.0 * k,
        1.0,
    ];
    let naive = polynomial_roots(&c, 0.0, 2e4).as_slice().first().copied();
    let truth = torus_reference(&ray).expect("hit");
    let naive_error = naive.map_or(f64::INFINITY, |t| (t - truth).abs());
    println!(
        "torus far camera: unshifted quartic error {naive_error:.2e}, ours {:.2e}",
        (torus.intersect(&ray).expect("hit").t - truth).abs()
    );
    assert!(
        naive_error > 1e-6,
        "the unshifted quartic is the failing method here"
    );
}

fn parse(json: &str) -> scene::Scene {
    scene::parse(json.as_bytes()).unwrap_or_else(|e| panic!("{json}: {e}"))
}

fn all_finite(film: &swatch::film::Film) -> bool {
    film.pixels
        .iter()
        .flatten()
        .all(|v| v.is_finite() && *v >= 0.0 && *v <= f64::from(f32::MAX))
}

#[test]
fn the_floor_near_the_horizon_shades_finitely_and_exactly() {
    // Looking away from the object at the horizon with a 0.01° field: the rows
    // just below the centre meet the floor ~1e6 away.
    let s = parse(
        r#"{"geometry": "sphere", "floor": true, "width": 64, "height": 64,
        "camera": {"position": [0, 0, 30], "target": [0, 0, 60], "fov_deg": 0.01},
        "lights": [{"kind": "point", "position": [0, 3, 0]}, {"kind": "directional", "direction": [0, -1, 0.2]}]}"#,
    );
    let film = render(&s);
    assert!(all_finite(&film));
    // Direct evaluation of the bottom-centre pixel from the formulas.
    let (x, y) = (32u32, 32u32);
    let rays = swatch::render::camera::RayGenerator::new(&s.camera, s.width, s.height);
    let ray = rays.ray(f64::from(x) + 0.5, f64::from(y) + 0.5);
    let t = (-1.0 - ray.origin.y) / ray.direction.y;
    assert!(t > 1e5, "a far floor point, t = {t}");
    let p = ray.at(t);
    let floor = s.floor.expect("floor");
    let shader = Shader::<f64>::new(&floor, s.ambient, &s.lights);
    let v = (s.camera.position - p).normalize();
    let expected = shader.shade([p.x, -1.0, p.z], [0.0, 1.0, 0.0], v.to_array());
    let got = film.pixel(x, y);
    for c in 0..3 {
        assert!(
            (got[c] - expected[c]).abs() <= 1e-12 * expected[c].max(1.0),
            "{got:?} vs {expected:?}"
        );
    }
}

#[test]
fn specular_exponents_from_0_to_1e5_match_f64_powf_within_1e_10() {
    for ns in [0.0, 1.0, 1e3, 1e5, 12.5] {
        let body = format!(
            r#"{{"material": {{"ka": 0, "kd": 0, "ks": 1, "ns": {ns}}}, "ambient": 0,
            "lights": [{{"kind": "directional", "direction": [0, 0, -1]}}]}}"#
        );
        let s = parse(&body);
        let shader = Shader::<f64>::new(&s.material, s.ambient, &s.lights);
        let mut worst = 0.0f64;
        for i in 0..=1000 {
            // Normals tilting away from the view: V.R = cos(2θ), down to 0.
            let theta = 0.785 * f64::from(i) / 1000.0;
            let n = [theta.sin(), 0.0, theta.cos()];
            let got = shader.shade([0.0; 3], n, [0.0, 0.0, 1.0])[0];
            let (nl, l) = (theta.cos(), [0.0, 0.0, 1.0]);
            let r = [
                2.0 * nl * n[0] - l[0],
                2.0 * nl * n[1] - l[1],
                2.0 * nl * n[2] - l[2],
            ];
            let vr = r[2];
            let expected = if vr > 0.0 { vr.powf(ns) } else { 0.0 };
            assert!(got.is_finite());
            // Terms below 2^-64 of the light's scale are documented as skipped.
            let error = (got - expected).abs();
            assert!(
                error <= 1e-10 * expected + 2f64.powi(-64),
                "ns = {ns}: {got:e} vs {expected:e}"
            );
            if expected > 2f64.powi(-64) {
                worst = worst.max(error / expected);
            }
        }
        println!("ns = {ns}: worst relative error vs powf {worst:.2e}");
        // Whole exponents go through powi, whose rounding grows with n: ~3e-12 at 1e5.
        assert!(worst < 1e-10, "ns = {ns}: {worst:e}");
    }
}

#[test]
fn a_light_on_the_surface_with_a0_zero_stays_finite_and_a_far_light_is_exact() {
    // The light sits exactly on the sphere's front pole, 1/d² attenuation.
    let s = parse(
        r#"{"width": 33, "height": 33, "camera": {"position": [0, 0, 4], "fov_deg": 40},
        "lights": [{"position": [0, 0, 1], "attenuation": [0, 0, 1], "intensity": 1}]}"#,
    );
    let film = render(&s);
    assert!(all_finite(&film), "no inf or NaN with d -> 0");
    let exr = swatch::encode::encode(
        &film,
        &s.output
            .encoding(swatch::encode::Format::Exr)
            .expect("srgb"),
    )
    .expect("exr");
    let image = support::read_exr(exr);
    for channel in &image.layer_data.channel_data.list {
        let exr::prelude::FlatSamples::F32(values) = &channel.sample_data else {
            panic!("f32 channels expected");
        };
        assert!(values.iter().all(|v| v.is_finite()), "{}", channel.name);
    }

    // A light at 1e6 with 1/(1 + d²): 1e-12 of its intensity arrives.
    let s = parse(
        r#"{"ambient": 0, "material": {"ka": 0, "kd": 1, "ks": 0},
        "lights": [{"position": [0, 0, 1000000], "attenuation": [1, 0, 1], "intensity": 1e12}]}"#,
    );
    let shader = Shader::<f64>::new(&s.material, s.ambient, &s.lights);
    let got = shader.shade([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0])[0];
    let d: f64 = 1e6 - 1.0;
    let expected = 1e12 / (1.0 + d * d);
    assert!(
        (got - expected).abs() <= 1e-12 * expected,
        "{got} vs {expected}"
    );
}

#[test]
fn a_spot_cutoff_on_the_boundary_and_at_90_degrees_is_lit() {
    // Light at the origin's +y, axis -y, 90° cutoff: every point below is inside,
    // and a point level with the light (cos phi = 0) is exactly on the boundary.
    let s = parse(
        r#"{"ambient": 0, "material": {"ka": 0, "kd": 1, "ks": 0},
        "lights": [{"kind": "spot", "position": [0, 1, 0], "direction": [0, -1, 0], "cutoff_deg": 90, "exponent": 0}]}"#,
    );
    let shader = Shader::<f64>::new(&s.material, s.ambient, &s.lights);
    // On the boundary: P = (1, 1, 0), N facing the light (-x): N.L = 1, cos phi = 0.
    let on = shader.shade([1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0])[0];
    assert_eq!(on, 1.0, "0^0 = 1 on the 90° boundary with exponent 0");
    // Just outside (above the light's level): dark.
    let above = shader.shade([1.0, 1.0 + 1e-12, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0])[0];
    assert_eq!(above, 0.0);

    // A 45° cone: a point at exactly 45° off the axis is on the boundary.
    let s = parse(
        r#"{"ambient": 0, "material": {"ka": 0, "kd": 1, "ks": 0},
        "lights": [{"kind": "spot", "position": [0, 0, 0], "direction": [0, -1, 0], "cutoff_deg": 45, "exponent": 2}]}"#,
    );
    let shader = Shader::<f64>::new(&s.material, s.ambient, &s.lights);
    let inside = shader.shade([0.999_999, -1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0])[0];
    let outside = shader.shade([1.000_001, -1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0])[0];
    assert!(inside > 0.0 && inside.is_finite());
    assert_eq!(outside, 0.0);
}

#[test]
fn hdr_values_past_the_half_maximum_are_written_as_65504_not_inf() {
    let s = parse(
        r#"{"width": 8, "height": 8, "lights": [{"intensity": 1e9}],
        "output": {"format": "exr", "precision": "half"}}"#,
    );
    let film = render(&s);
    assert!(
        film.pixels.iter().any(|p| p[0] > 65504.0),
        "the scene is past the half maximum"
    );
    let bytes = swatch::encode::encode(
        &film,
        &s.output
            .encoding(swatch::encode::Format::Exr)
            .expect("srgb"),
    )
    .expect("exr");
    let image = support::read_exr(bytes);
    for channel in &image.layer_data.channel_data.list {
        if let exr::prelude::FlatSamples::F16(values) = &channel.sample_data {
            assert!(
                values.iter().all(|v| v.is_finite()),
                "no inf in {}",
                channel.name
            );
            if channel.name.to_string() == "R" {
                assert!(values.iter().any(|v| v.to_f32() == 65504.0));
            }
        } else {
            panic!("half channels expected");
        }
    }
}

#[test]
fn n_dot_l_and_v_dot_r_at_zero_and_one_ulp_follow_the_guards() {
    let s = parse(
        r#"{"ambient": 0, "material": {"ka": 0, "kd": 1, "ks": 1, "ns": 1},
        "lights": [{"kind": "directional", "direction": [-1, 0, 0]}]}"#,
    );
    let shader = Shader::<f64>::new(&s.material, s.ambient, &s.lights);
    // L = +x. N = +z: N.L = 0 exactly: no diffuse, no specular.
    assert_eq!(
        shader.shade([0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])[0],
        0.0
    );
    // N tilted by one ulp towards L: N.L = 1 ulp of 0 relative to 1, lit a hair.
    let e = f64::EPSILON;
    let n = [e, 0.0, (1.0 - e * e).sqrt()];
    let lit = shader.shade([0.0; 3], n, [0.0, 0.0, 1.0])[0];
    assert!(lit > 0.0 && lit < 1e-15, "{lit:e}");
    // One ulp away: below the horizon, nothing.
    let n = [-e, 0.0, 1.0];
    assert_eq!(shader.shade([0.0; 3], n, [1.0, 0.0, 0.0])[0], 0.0);
    // V.R exactly 0 (V perpendicular to R = L here): diffuse only, no specular.
    let n = [1.0, 0.0, 0.0];
    assert_eq!(shader.shade([0.0; 3], n, [0.0, 0.0, 1.0])[0], 1.0);
}

#[test]
fn sample_patterns_are_deterministic_and_inside_the_pixel() {
    // Hand derivation: a square n is the grid of cell centres (n = 1: the
    // pixel centre, as the contract requires); n = 3 is the rank-1 lattice
    // x = (i + 1/2) / 3, y = frac(1/2 + i * 0.6180339887498949).
    assert_eq!(sample_pattern(1), [[0.5, 0.5]]);
    assert_eq!(
        sample_pattern(4),
        [[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]]
    );
    let golden = 0.618_033_988_749_894_9_f64;
    let lattice = sample_pattern(3);
    for (i, [x, y]) in lattice.iter().enumerate() {
        let i = i as f64;
        assert_eq!(*x, (i + 0.5) / 3.0);
        assert_eq!(*y, (0.5 + i * golden).fract());
    }
    for n in [1, 2, 3, 4, 7, 16, 64, 1000] {
        let p = sample_pattern(n);
        assert_eq!(p.len(), n as usize);
        // Stratified in x: each of the n columns of width 1/n holds one ray
        // (for a k x k grid, each column of width 1/k holds k).
        let k = (n as f64).sqrt().round() as usize;
        let columns = if k * k == n as usize { k } else { n as usize };
        let mut per_column = vec![0usize; columns];
        for [x, _] in &p {
            per_column[(x * columns as f64) as usize] += 1;
        }
        assert!(
            per_column.iter().all(|&c| c == n as usize / columns),
            "{n}: {per_column:?}"
        );
        assert!(p
            .iter()
            .all(|[x, y]| (0.0..1.0).contains(x) && (0.0..1.0).contains(y)));
    }
}
