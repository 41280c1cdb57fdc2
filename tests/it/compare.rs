//! Delta E comparisons (contract 8.1) against colour-science: every pair of
//! `fixtures/compare` (PNG files, and request pairs whose PNGs are
//! committed) summarised within 1e-6 of `fixtures/reference/compare_*.json`,
//! per pixel within 1e-6 of its `.delta_e.f64`, the heat map's every pixel
//! in its band (but within 1e-7 of an edge), symmetric, finite, and exactly
//! 0 where the images are the same.

use crate::support;

use std::path::PathBuf;

use swatch::encode::png::{read_png, PngCodes};
use swatch::job::compare::{self, Tolerance};

fn pairs_dir() -> PathBuf {
    support::fixtures().join("compare")
}

/// The names of the committed pairs.
fn pairs() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(pairs_dir())
        .expect("fixtures/compare")
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            name.strip_suffix(".a.png").map(str::to_owned)
        })
        .collect();
    names.sort();
    names
}

fn codes(name: &str, side: &str) -> PngCodes {
    let path = pairs_dir().join(format!("{name}.{side}.png"));
    read_png(&support::read(&path), 8192).expect("a readable PNG")
}

fn tolerance(name: &str) -> Tolerance {
    let all = support::json(&pairs_dir().join("tolerances.json"));
    let get = |key: &str, default: f64| all[name][key].as_f64().unwrap_or(default);
    Tolerance {
        threshold: get("threshold", 1.0),
        allow: get("allow", 0.0),
    }
}

#[test]
fn there_are_the_pairs_the_issue_names() {
    let names = pairs();
    for needed in [
        "srgb_material",
        "p3_light",
        "pq_exposure",
        "aa_edge_transparent",
        "identical",
        "views",
        "bits_8_16",
        "near_black",
        "hue_seams",
        "p3_primaries",
        "pq_primaries_extremes",
        "alpha_0_against_1",
    ] {
        assert!(names.iter().any(|n| n == needed), "no pair {needed}");
    }
}

#[test]
fn request_pairs_render_to_their_committed_pngs() {
    for name in pairs() {
        for side in ["a", "b"] {
            let request = pairs_dir().join(format!("{name}.{side}.json"));
            if !request.exists() {
                continue;
            }
            let scene = swatch::scene::parse_compared_request(
                &support::read(&request),
                &swatch::scene::Limits::default(),
            )
            .expect("a valid request");
            let rendered = compare::render_codes(&scene, &swatch::job::Options::default()).unwrap();
            assert!(
                rendered == codes(&name, side),
                "{name}.{side}: the request no longer renders to its PNG: render it again and run fixtures/generate.py"
            );
        }
    }
}

#[test]
fn summaries_and_pixels_are_colour_sciences() {
    let reference_dir = support::fixtures().join("reference");
    let mut worst = 0.0f64;
    for name in pairs() {
        let (a, b) = (codes(&name, "a"), codes(&name, "b"));
        let compared = compare::compare_codes(&a, &b, tolerance(&name)).expect("comparable");
        let expected = support::json(&reference_dir.join(format!("compare_{name}.json")));
        let got = compared.summary.to_json();
        for (key, value) in expected.as_object().expect("an object") {
            match value.as_f64() {
                Some(e) if value.is_f64() => {
                    let g = got[key].as_f64().unwrap();
                    assert!((g - e).abs() <= 1e-6, "{name}.{key}: {g} against {e}");
                    worst = worst.max((g - e).abs());
                }
                _ => assert_eq!(&got[key], value, "{name}.{key}"),
            }
        }
        let per_pixel = support::f64s(&support::read(
            &reference_dir.join(format!("compare_{name}.delta_e.f64")),
        ));
        assert_eq!(per_pixel.len(), compared.delta_e.len(), "{name}");
        let mut mismatched = 0;
        let map = read_png(
            &compare::heat_map(a.width, &compared.delta_e).unwrap(),
            8192,
        )
        .unwrap();
        for (i, (&got, &e)) in compared.delta_e.iter().zip(&per_pixel).enumerate() {
            assert!(
                got.is_finite() && (got - e).abs() <= 1e-6,
                "{name} pixel {i}: {got} against {e}"
            );
            let near_edge = compare::BANDS
                .iter()
                .any(|(edge, _)| (e - edge).abs() <= 1e-7 && *edge > 0.0);
            let [r, g, b, alpha] = map.rgba[i];
            if !near_edge && [r, g, b].map(|c| c as u8) != compare::band(e) {
                mismatched += 1;
            }
            assert_eq!(alpha, 255);
        }
        assert_eq!(mismatched, 0, "{name}: heat-map pixels outside their band");
    }
    println!("worst summary difference from colour-science: {worst:e}");
}

#[test]
fn comparisons_are_symmetric_and_exactly_zero_for_the_same_image() {
    for name in pairs() {
        let (a, b) = (codes(&name, "a"), codes(&name, "b"));
        let forward = compare::delta_e(&a, &b).unwrap();
        let backward = compare::delta_e(&b, &a).unwrap();
        assert_eq!(
            forward, backward,
            "{name}: Delta E of A, B is not that of B, A"
        );
        for image in [&a, &b] {
            let same = compare::compare_codes(image, image, Tolerance::default()).unwrap();
            assert!(same.delta_e.iter().all(|&d| d == 0.0), "{name}");
            assert_eq!(
                (
                    same.summary.max,
                    same.summary.over,
                    same.summary.alpha_mismatch
                ),
                (0.0, 0, 0)
            );
            // The shortcut for equal images says what the whole path says.
            let computed = compare::delta_e(image, image).unwrap();
            let metric = compare::metric_of(image.space);
            let whole = compare::summarise(metric, image.width, &computed, Tolerance::default(), 0);
            assert_eq!(same.summary, whole, "{name}");
        }
    }
}
