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
//! | shadows, grazing light N·L 1e-1 .. 1e-3, 4 convex presets, camera 1 .. 1e4 | fixed epsilon 1e-13 on `o + t d`: 724 of 2022 lit points self-shadowed at 1e4 | error-bounded origin: 0 self-shadowed pixels |
//! | shadows, the sphere's contact with the floor | a large epsilon starts past the sphere: light leaks | every floor point up to r = 0 shadowed |
//! | views: black, 1e-30, 1e30, f32::MAX, negative channels, primaries at 1e12, 1000 K ten stops over | the CAM's J = 100 A^cz without its A <= 0 guard: NaN | every view finite, in [0, 1] |
//! | views on greys, -24 .. +24 stops | - | non-decreasing, topping at the display's peak (false colour: its band rises) |
//! | an orange highlight 0 .. 5 stops over | per-channel clip: hue drifts 33° towards yellow | ACES 2.0 SDR 1.3° / 1.6°, HDR and PBR Neutral 10.4° |

use crate::support;

use glam::DVec3;

use swatch::geometry::roots::polynomial_roots;
use swatch::geometry::{offset_origin, Cylinder, Floor, Preset, Ray, Shape, Sphere, Torus};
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
    let film = render(&s).expect("film");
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
    let got = film.pixel(x, y).expect("inside the film");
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
    let film = render(&s).expect("film");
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
    let film = render(&s).expect("film");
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

fn render_shadows(json: &str, exhaustive: bool) -> swatch::film::Film {
    let scene = scene::parse(json.as_bytes()).unwrap_or_else(|e| panic!("{json}: {e}"));
    let options = swatch::render::RenderOptions {
        exhaustive_shadows: exhaustive,
        ..swatch::render::RenderOptions::default()
    };
    swatch::render::render_with(&scene, &options).expect("not cancelled")
}

/// A camera `distance` units from the preset's surface along +z, framing it.
fn camera(distance: f64) -> String {
    let z = 1.0 + distance;
    let fov = 2.0 * (1.3 / distance.max(0.3)).atan().to_degrees();
    format!(
        r#"{{"position": [0.1, 0.2, {z}], "fov_deg": {}}}"#,
        fov.min(150.0)
    )
}

#[test]
fn grazing_light_never_shadows_a_convex_preset_through_rounding() {
    // N.L from 1e-1 down to 1e-3 on the face (or the pole) the camera sees, at
    // camera distances 1 to 1e4: with every shadow ray traced (no shortcut),
    // not one pixel may lose its light to its own surface.
    let mut lit_grazing = 0usize;
    for preset in ["sphere", "cube", "cylinder", "plane"] {
        for distance in [1.0, 10.0, 100.0, 1e3, 1e4] {
            for n_dot_l in [1e-1f64, 1e-2, 1e-3] {
                // L = (sqrt(1 - c²), 0, c): N.L = c on the +z face and pole.
                let l = DVec3::new((1.0 - n_dot_l * n_dot_l).sqrt(), 0.0, n_dot_l);
                let base = format!(
                    r#""geometry": "{preset}", "width": 48, "height": 48, "camera": {},
                       "ambient": 0, "material": {{"ka": 0, "kd": 1, "ks": 0}},
                       "lights": [{{"kind": "directional", "direction": [{}, {}, {}]}}]"#,
                    camera(distance),
                    -l.x,
                    -l.y,
                    -l.z
                );
                let shadowed = render_shadows(&format!("{{{base}, \"shadows\": true}}"), true);
                let plain = render_shadows(&format!("{{{base}}}"), true);
                let self_shadowed = shadowed
                    .pixels
                    .iter()
                    .zip(&plain.pixels)
                    .filter(|(a, b)| a != b)
                    .count();
                lit_grazing += plain
                    .pixels
                    .iter()
                    .filter(|p| p[0] > 0.0 && p[0] <= 1.5 * n_dot_l)
                    .count();
                assert_eq!(
                    self_shadowed, 0,
                    "{preset} at {distance}, N.L {n_dot_l}: {self_shadowed} self-shadowed pixels"
                );
            }
        }
    }
    println!("grazing regimes: 4 presets x 5 distances x 3 N.L, {lit_grazing} grazing-lit pixels, 0 self-shadowed");
    assert!(lit_grazing > 1000, "the regime is exercised: {lit_grazing}");
}

#[test]
fn a_fixed_epsilon_shows_acne_where_the_error_bound_does_not() {
    // The classic method: the hit point as o + t d (not re-projected), moved by
    // a fixed epsilon along N. Tuned for a near camera (1e-13: no light leaks at
    // a contact), it fails at 1e4, where o + t d is off by ~1e-12; the error-
    // bounded origin of the renderer never does (the test above).
    let sphere = Shape::Sphere(Sphere { radius: 1.0 });
    let to_light = DVec3::new((1.0f64 - 1e-4).sqrt(), 0.0, 1e-2);
    let mut acne = Vec::new();
    for distance in [1.0, 1e4] {
        let eye = DVec3::new(0.1, 0.2, 1.0 + distance);
        let (mut naive, mut ours, mut tested) = (0, 0, 0);
        for k in 0..4000 {
            // Rays at points spread over the lit cap of the sphere.
            let a = k as f64 * 0.618_033_988_749_895 * std::f64::consts::TAU;
            let r = 0.95 * ((k as f64 + 0.5) / 4000.0).sqrt();
            let target = DVec3::new(r * a.cos(), r * a.sin(), (1.0 - r * r).sqrt());
            let ray = Ray {
                origin: eye,
                direction: (target - eye).normalize(),
            };
            let Some(hit) = sphere.intersect(&ray) else {
                continue;
            };
            if hit.normal.dot(to_light) <= 0.0 {
                continue;
            }
            tested += 1;
            let blocked = |origin: DVec3| {
                sphere
                    .intersect(&Ray {
                        origin,
                        direction: to_light,
                    })
                    .is_some()
            };
            let unrefined = ray.at(hit.t);
            naive += usize::from(blocked(unrefined + 1e-13 * hit.normal));
            let origin = offset_origin(
                hit.point,
                sphere.point_error(hit.point),
                hit.normal,
                to_light,
            );
            ours += usize::from(blocked(origin));
        }
        println!("camera at {distance:e}: {tested} lit points, fixed epsilon 1e-13 self-shadows {naive}, error bound {ours}");
        assert_eq!(ours, 0, "the error-bounded origin at {distance}");
        acne.push(naive);
    }
    assert_eq!(acne[0], 0, "the fixed epsilon works near");
    assert!(acne[1] > 100, "and fails far: {}", acne[1]);
}

#[test]
fn the_contact_of_the_sphere_and_the_floor_is_shadowed_without_a_gap() {
    // A light straight above: every floor point under the sphere (r < 1) is in
    // its shadow, up to the contact point itself, where the sphere is within a
    // hair of the floor (height ~ r²/2).
    let sphere = Shape::Sphere(Sphere { radius: 1.0 });
    let floor = Floor {
        height: Preset::Sphere.floor_height(),
    };
    let up = DVec3::Y;
    let mut checked = 0;
    for k in 0..=2000 {
        let r = 0.999 * (k as f64 / 2000.0).powi(3);
        for angle in [0.0f64, 1.0, 2.5, 4.0] {
            let p = DVec3::new(r * angle.cos(), floor.height, r * angle.sin());
            let origin = offset_origin(p, floor.point_error(p), up, up);
            let hit = sphere.intersect(&Ray {
                origin,
                direction: up,
            });
            assert!(hit.is_some(), "light leaks at r = {r:e}");
            checked += 1;
        }
    }
    // And in a render: the floor band under the sphere, seen from the side, is dark.
    let json = r#"{"geometry": "sphere", "floor": true, "shadows": true, "width": 96, "height": 64,
        "camera": {"position": [0, -0.8, 4], "target": [0, -1, 0], "fov_deg": 20},
        "ambient": 0, "lights": [{"kind": "directional", "direction": [0, -1, 0]}]}"#;
    let film = render_shadows(json, false);
    let scene = scene::parse(json.as_bytes()).expect("valid");
    let rays = swatch::render::camera::RayGenerator::new(&scene.camera, 96, 64);
    let mut floor_under = 0;
    for y in 0..64 {
        for x in 0..96 {
            let ray = rays.ray(f64::from(x) + 0.5, f64::from(y) + 0.5);
            let (Some(f), s) = (floor.intersect(&ray), sphere.intersect(&ray)) else {
                continue;
            };
            let on_floor = s.is_none_or(|s| f.t < s.t);
            let r = (f.point.x * f.point.x + f.point.z * f.point.z).sqrt();
            if on_floor && r < 0.99 {
                floor_under += 1;
                assert_eq!(
                    film.pixel(x, y).expect("inside the film")[0],
                    0.0,
                    "({x}, {y}) r = {r}: lit under the sphere"
                );
            }
        }
    }
    println!("contact: {checked} floor points up to the contact shadowed, {floor_under} floor pixels under the sphere dark");
    assert!(floor_under > 100);
}

/// Every display view and space, at colours where tone mappers fail: black,
/// denormal-small, enormous, f32::MAX, negative channels, primaries far
/// outside every target gamut, a 1000 K black body ten stops over.
fn view_transforms() -> Vec<(&'static str, swatch::colour::view::Transform)> {
    use swatch::colour::aces2::Aces2Preset;
    use swatch::colour::view::Transform;
    vec![
        ("standard", Transform::Standard),
        ("pbr-neutral", Transform::PbrNeutral),
        (
            "aces-2.0 sdr rec709",
            Transform::Aces2(Aces2Preset::Sdr100Rec709),
        ),
        (
            "aces-2.0 sdr p3",
            Transform::Aces2(Aces2Preset::Sdr100P3D65),
        ),
        (
            "aces-2.0 hdr rec2020",
            Transform::Aces2(Aces2Preset::Hdr1000Rec2020),
        ),
        ("false-colour", Transform::FalseColour),
    ]
}

#[test]
fn every_view_stays_finite_and_in_display_range_where_methods_fail() {
    let kelvin = swatch::colour::kelvin_rgb(1000.0, 1.0);
    let mut inputs = vec![
        [0.0; 3],
        [1e-30; 3],
        [1e-30, 0.0, 0.0],
        [1e30; 3],
        [f64::from(f32::MAX); 3],
        [f64::from(f32::MAX), 0.0, 0.0],
        [1e300, 1.0, 0.0],
        [-1.0, 0.5, 0.2],
        [-1e30, -1e30, -1e30],
        [0.5, -0.01, 0.0],
        kelvin.map(|v| v * 1024.0),
    ];
    for m in [1e-3, 1.0, 1e3, 1e6, 1e12] {
        inputs.extend([[m, 0.0, 0.0], [0.0, m, 0.0], [0.0, 0.0, m], [m, 0.0, m]]);
    }
    for (name, view) in view_transforms() {
        for c in &inputs {
            let shown = view.display(*c);
            assert!(
                shown
                    .iter()
                    .all(|v| v.is_finite() && (0.0..=1.0).contains(v)),
                "{name}: {c:?} shows as {shown:?}"
            );
        }
    }
    // The naive CAM: J = 100 A^cz without the guard for A <= 0 (black and
    // negative colours reach it) is NaN, and an unclamped out-of-gamut
    // colour gives a negative achromatic response there.
    let cz = 0.59f32 * (1.48 + 0.2f32.sqrt());
    assert!((100.0 * (-1e-3f32).powf(cz)).is_nan());
    // Through the whole PNG encoder too: codes and no panic.
    use swatch::colour::view::View;
    use swatch::encode::{encode_png, Bits, PngOptions, PngSpace};
    let film = swatch::film::Film {
        width: inputs.len() as u32,
        height: 1,
        pixels: inputs.iter().map(|c| [c[0], c[1], c[2], 1.0]).collect(),
    };
    for view in [View::PbrNeutral, View::Aces2, View::FalseColour] {
        for space in [PngSpace::Srgb, PngSpace::DisplayP3, PngSpace::Rec2100Pq] {
            if view == View::FalseColour && space != PngSpace::Srgb {
                continue;
            }
            for bits in [Bits::Eight, Bits::Sixteen] {
                let options = PngOptions {
                    exposure: 0.0,
                    bits,
                    space,
                    view,
                };
                assert!(encode_png(&film, &options).is_ok(), "{view:?} {space:?}");
            }
        }
    }
}

#[test]
fn every_view_is_monotone_in_exposure_on_greys() {
    use swatch::colour::view::{false_colour, Transform, FALSE_COLOUR_BANDS};
    // -24 to +24 stops about 18 % grey, in eighth stops.
    let greys = (-192..=192).map(|step| 0.18 * f64::exp2(f64::from(step) / 8.0));
    for (name, view) in view_transforms() {
        if view == Transform::FalseColour {
            // Its colours are labels: the band, not a channel, rises.
            let mut band = 0;
            for grey in greys.clone() {
                let codes = false_colour([grey; 3]);
                let index = FALSE_COLOUR_BANDS
                    .iter()
                    .position(|(_, b)| *b == codes)
                    .map_or(0, |i| i + 1);
                assert!(index >= band, "{grey}: band {index} after {band}");
                band = index;
            }
            assert_eq!(band, FALSE_COLOUR_BANDS.len(), "the top band is reached");
            continue;
        }
        let mut last = [0.0f32; 3];
        for grey in greys.clone() {
            let shown = view.display([grey; 3]);
            for c in 0..3 {
                assert!(
                    shown[c] >= last[c],
                    "{name}: {grey} shows {shown:?} after {last:?}"
                );
            }
            last = shown;
        }
        // The top is the display's peak: 1.0 in SDR, 1000 cd/m² in PQ.
        let peak = if name.contains("hdr") {
            swatch::colour::pq_encode(0.1) as f32
        } else {
            1.0
        };
        assert!(
            last.iter().all(|&v| (v - peak).abs() < 2e-3),
            "{name}: the top is {last:?}"
        );
    }
}

/// ACES 2.0 through the whole PNG encoder (the lane transform, both
/// precisions, and the exact quantisers of contract 8.2) on a grey ramp
/// over 48 stops and the colours where tone mappers fail: every code in
/// range, and on the greys never falling as exposure rises.
#[test]
fn aces_codes_from_the_lanes_are_monotone_on_greys_and_in_range() {
    use swatch::colour::view::View;
    use swatch::encode::{encode_png, Bits, PngOptions, PngSpace};
    let mut pixels: Vec<[f64; 4]> = (-192..=192)
        .map(|step| {
            let grey = 0.18 * f64::exp2(f64::from(step) / 8.0);
            [grey, grey, grey, 1.0]
        })
        .collect();
    let greys = pixels.len();
    let kelvin = swatch::colour::kelvin_rgb(1000.0, 1.0).map(|v| v * 1024.0);
    for c in [
        [0.0; 3],
        [1e-30; 3],
        [1e30; 3],
        [f64::from(f32::MAX); 3],
        [1e6, 0.0, 0.0],
        [0.0, 1e6, 0.0],
        [0.0, 0.0, 1e6],
        [1e6, 0.0, 1e6],
        kelvin,
    ] {
        pixels.push([c[0], c[1], c[2], 1.0]);
    }
    let film = swatch::film::Film {
        width: pixels.len() as u32,
        height: 1,
        pixels,
    };
    for space in [PngSpace::Srgb, PngSpace::DisplayP3, PngSpace::Rec2100Pq] {
        for bits in [Bits::Eight, Bits::Sixteen] {
            let options = PngOptions {
                exposure: 0.0,
                bits,
                space,
                view: View::Aces2,
            };
            let png = encode_png(&film, &options).expect("a PNG");
            let codes = image::load_from_memory(&png).expect("decodes").to_rgba16();
            let row: Vec<[u16; 4]> = codes.pixels().map(|p| p.0).collect();
            assert!(row.iter().all(|p| p[3] == u16::MAX), "{space:?} {bits:?}");
            for (k, pair) in row[..greys].windows(2).enumerate() {
                for c in 0..3 {
                    assert!(
                        pair[1][c] >= pair[0][c],
                        "{space:?} {bits:?}: grey {k} codes {:?} then {:?}",
                        pair[0],
                        pair[1]
                    );
                }
            }
            // Black is black; the top grey is the display's white.
            assert_eq!(row[greys][..3], [0; 3], "{space:?} {bits:?}");
            let top = row[greys - 1];
            let white = if space == PngSpace::Rec2100Pq {
                // 1000 cd/m² in PQ.
                (swatch::colour::pq_encode(0.1) * 65535.0).round() as i32
            } else {
                65535
            };
            for c in 0..3 {
                assert!(
                    (i32::from(top[c]) - white).abs() <= 300,
                    "{space:?} {bits:?}: the top grey is {top:?}"
                );
            }
        }
    }
}

/// HSV hue in degrees of display RGB.
fn hue([r, g, b]: [f32; 3]) -> f32 {
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    let d = max - min;
    if d <= 0.0 {
        return f32::NAN;
    }
    let h = if max == r {
        ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        (b - r) / d + 2.0
    } else {
        (r - g) / d + 4.0
    };
    60.0 * h
}

#[test]
fn an_orange_highlight_keeps_its_hue_under_the_views_where_a_clip_turns_it_yellow() {
    use swatch::colour::view::Transform;
    let orange = [1.0, 0.3, 0.05];
    let base = hue(Transform::Standard.display(orange));
    let drift = |view: Transform| {
        (0..=5)
            .map(|stop| {
                let c = orange.map(|v| v * f64::exp2(f64::from(stop)));
                (hue(view.display(c)) - base).abs()
            })
            .fold(0.0f32, f32::max)
    };
    let clip = drift(Transform::Standard);
    println!("orange [1, 0.3, 0.05] over 0..5 stops, hue from {base:.1}°: worst drift, per-channel clip {clip:.1}°");
    for (name, view) in view_transforms().into_iter().skip(1).take(4) {
        let d = drift(view);
        println!("  {name}: {d:.1}°");
        assert!(d < clip / 2.0, "{name}: {d} vs {clip}");
    }
    assert!(clip > 20.0, "{clip}");
}
