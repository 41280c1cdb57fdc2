//! Shadows (contract 6.1): every shortcut that skips shadow rays is exact.
//! (The numerical regimes, grazing light, a fixed epsilon's acne and the
//! contact line, are in `tests/it/stability.rs`.)

use swatch::geometry::Preset;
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
