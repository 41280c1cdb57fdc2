//! `samples: "auto"` against the fixed 64-ray render (the reference of the
//! issue): at least 99% of pixels within one 8-bit code, on the standard scenes
//! and the fixtures. Cost is measured in the chart, not here (no timed tests).

mod support;

use swatch::encode::png::{quantise, PngOptions};
use swatch::scene::{self, Samples};

/// The bench scenes at 128² and every valid fixture, as JSON.
fn scenes() -> Vec<(String, serde_json::Value)> {
    let mut out = Vec::new();
    for dir in ["bench", "scenes/valid"] {
        for (name, body) in support::json_files(dir) {
            let mut value: serde_json::Value = serde_json::from_slice(&body).expect("json");
            if dir == "bench" {
                value["width"] = 128.into();
                value["height"] = 128.into();
            }
            out.push((name, value));
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[test]
fn auto_sampling_is_within_one_code_of_64_rays_on_99_percent_of_pixels() {
    for (name, mut request) in scenes() {
        request["samples"] = "auto".into();
        if let Some(obj) = request.as_object_mut() {
            obj.remove("tolerance");
        }
        let auto = scene::parse(&serde_json::to_vec(&request).expect("json")).expect("valid");
        assert!(matches!(auto.samples, Samples::Auto { .. }));
        let mut fixed = auto.clone();
        fixed.samples = Samples::Fixed(64);
        let options = PngOptions {
            exposure: auto.output.png.exposure,
            bits: swatch::encode::Bits::Eight,
            space: swatch::encode::PngSpace::Srgb,
        };
        // As the job renders a PNG: adaptive sampling sees the PNG's exposure.
        let render = |s: &scene::Scene| {
            let o = swatch::render::RenderOptions {
                display_exposure: options.exposure,
                ..Default::default()
            };
            swatch::render::render_with(s, &o).expect("not cancelled")
        };
        let (a, b) = (
            quantise(&render(&auto), &options),
            quantise(&render(&fixed), &options),
        );
        let pixels = a.len() / 4;
        let within = a
            .chunks_exact(4)
            .zip(b.chunks_exact(4))
            .filter(|(p, q)| p.iter().zip(q.iter()).all(|(x, y)| x.abs_diff(*y) <= 1))
            .count();
        let share = within as f64 / pixels as f64;
        println!(
            "{name:40} auto within one code of 64 rays: {:.3}%",
            share * 100.0
        );
        assert!(
            share >= 0.99,
            "{name}: only {:.3}% of pixels within one code",
            share * 100.0
        );
    }
}
