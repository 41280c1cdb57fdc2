//! Shadows (contract 6.1): every shortcut that skips shadow rays is exact, a
//! convex preset never shadows itself through rounding (grazing light, near and
//! far cameras) while a fixed epsilon does, and the sphere's contact with the
//! floor is shadowed with no gap.

mod support;

use glam::DVec3;
use swatch::geometry::{offset_origin, Floor, Preset, Ray, Shape};
use swatch::render::{render_with, RenderOptions};
use swatch::scene;

fn render(json: &str, exhaustive: bool) -> swatch::film::Film {
    let scene = scene::parse(json.as_bytes()).unwrap_or_else(|e| panic!("{json}: {e}"));
    let options = RenderOptions {
        exhaustive_shadows: exhaustive,
        ..RenderOptions::default()
    };
    render_with(&scene, &options).expect("not cancelled")
}

#[test]
fn every_shortcut_that_skips_shadow_rays_is_exact() {
    // Lights above and below the floor, of every kind, on every preset, with
    // and without a floor: the film with the shortcuts is the film with every
    // ray traced, bit for bit.
    let lights = r#"[
        {"kind": "point", "position": [2, 3, 3], "intensity": 1.2},
        {"kind": "spot", "position": [-2, 4, 1], "direction": [2, -4, -1], "cutoff_deg": 40, "intensity": 1},
        {"kind": "directional", "direction": [0.5, -1, -0.5], "intensity": 0.4},
        {"kind": "point", "position": [1, -3, 2], "intensity": 0.8},
        {"kind": "directional", "direction": [-0.3, 1, -0.6], "intensity": 0.5}
    ]"#;
    let mut compared = 0;
    for preset in Preset::ALL {
        for floor in [false, true] {
            let json = format!(
                r#"{{"geometry": "{}", "floor": {floor}, "shadows": true, "width": 40, "height": 32,
                   "camera": {{"position": [1, 1.5, 4]}}, "lights": {lights}}}"#,
                preset.name()
            );
            let (fast, full) = (render(&json, false), render(&json, true));
            assert_eq!(fast.pixels, full.pixels, "{json}");
            compared += 1;
        }
    }
    assert_eq!(compared, 10);
}

#[test]
fn a_convex_preset_without_a_floor_costs_no_shadow_rays_and_is_unshadowed() {
    // The shortcut's consequence: the film equals the film without shadows.
    for preset in ["sphere", "cube", "cylinder", "plane"] {
        let base = format!(
            r#""geometry": "{preset}", "width": 32, "height": 32, "lights": [{{"position": [1, 2, 3]}}]"#
        );
        let with = render(&format!("{{{base}, \"shadows\": true}}"), false);
        let without = render(&format!("{{{base}}}"), false);
        assert_eq!(with.pixels, without.pixels, "{preset}");
    }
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
                let shadowed = render(&format!("{{{base}, \"shadows\": true}}"), true);
                let plain = render(&format!("{{{base}}}"), true);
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
    let sphere = Shape::Sphere(swatch::geometry::Sphere { radius: 1.0 });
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
    let sphere = Shape::Sphere(swatch::geometry::Sphere { radius: 1.0 });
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
    let film = render(json, false);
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
                    film.pixel(x, y)[0],
                    0.0,
                    "({x}, {y}) r = {r}: lit under the sphere"
                );
            }
        }
    }
    println!("contact: {checked} floor points up to the contact shadowed, {floor_under} floor pixels under the sphere dark");
    assert!(floor_under > 100);
}
