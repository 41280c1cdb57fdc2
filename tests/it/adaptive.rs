//! `samples: "auto"` against the fixed 64-ray render (the reference of the
//! issue): at least 99% of pixels within one 8-bit code, on the standard scenes
//! and the fixtures. Cost is measured in the chart, not here (no timed tests).

use crate::support;

use swatch::encode::png::{quantise, PngOptions};
use swatch::scene::{self, Refinement, Samples};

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

/// The share of pixels whose four 8-bit codes are all within one of 64 rays',
/// for `samples: "auto"` with `refinement`.
fn share_within_one_code(request: &serde_json::Value, refinement: Refinement) -> f64 {
    let auto = auto_scene(request, refinement);
    let mut fixed = auto.clone();
    fixed.samples = Samples::Fixed(64);
    let options = png_options(&auto);
    let (a, b) = (
        quantise(&render_png_film(&auto, &options), &options),
        quantise(&render_png_film(&fixed, &options), &options),
    );
    let pixels = a.len() / 4;
    let within = a
        .chunks_exact(4)
        .zip(b.chunks_exact(4))
        .filter(|(p, q)| p.iter().zip(q.iter()).all(|(x, y)| x.abs_diff(*y) <= 1))
        .count();
    within as f64 / pixels as f64
}

/// `request` with `samples: "auto"` (default tolerance), parsed, and
/// `refinement` set (graded refinement is a library variant: the wire has
/// no field for it).
fn auto_scene(request: &serde_json::Value, refinement: Refinement) -> scene::Scene {
    let mut request = request.clone();
    request["samples"] = "auto".into();
    if let Some(obj) = request.as_object_mut() {
        obj.remove("tolerance");
    }
    let mut auto = scene::parse(&serde_json::to_vec(&request).expect("json")).expect("valid");
    let Samples::Auto { tolerance, max, .. } = auto.samples else {
        panic!("not adaptive: {:?}", auto.samples);
    };
    auto.samples = Samples::Auto {
        tolerance,
        max,
        refinement,
    };
    auto
}

/// The 8-bit sRGB PNG the scene's output asks for (its exposure).
fn png_options(scene: &scene::Scene) -> PngOptions {
    PngOptions {
        exposure: scene.output.png.exposure,
        bits: swatch::encode::Bits::Eight,
        space: swatch::encode::PngSpace::Srgb,
        ..PngOptions::default()
    }
}

/// As the job renders a PNG: adaptive sampling sees the PNG's exposure.
fn render_png_film(s: &scene::Scene, options: &PngOptions) -> swatch::film::Film {
    let o = swatch::render::RenderOptions {
        display_exposure: options.exposure,
        ..Default::default()
    };
    swatch::render::render_with(s, &o).expect("not cancelled")
}

#[test]
fn auto_sampling_is_within_one_code_of_64_rays_on_99_percent_of_pixels() {
    for (name, request) in scenes() {
        let share = share_within_one_code(&request, Refinement::Full);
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

#[test]
fn graded_refinement_is_as_close_to_64_rays_as_the_full_one() {
    // On every scene at least the default's share of pixels within one code
    // of 64 rays, and at least 99.5 % on the bench scenes (the bar;
    // a few 40² and 48² fixtures, mostly edge pixels, are below it with
    // either refinement).
    for (name, request) in scenes() {
        let full = share_within_one_code(&request, Refinement::Full);
        let graded = share_within_one_code(&request, Refinement::Graded);
        println!(
            "{name:40} within one code of 64 rays: graded {:.3}%, full {:.3}%",
            graded * 100.0,
            full * 100.0
        );
        assert!(graded >= full, "{name}: graded {graded} < full {full}");
        if BENCH.contains(&name.as_str()) {
            assert!(graded >= 0.995, "{name}: only {:.3}%", graded * 100.0);
        }
    }
}

/// The bench scenes' names.
const BENCH: [&str; 5] = [
    "cube",
    "cylinder",
    "glossy_sphere_floor_4_lights",
    "matte_sphere",
    "torus",
];

#[test]
fn every_graded_pixel_is_a_fixed_patterns_pixel_bit_for_bit() {
    // Deterministic bytes: each pixel is the 4-, 16- or 64-ray render's pixel,
    // and on these scenes each of the three is taken somewhere.
    let mut taken = [0usize; 3];
    for (name, request) in scenes() {
        let graded = auto_scene(&request, Refinement::Graded);
        let options = png_options(&graded);
        let film = render_png_film(&graded, &options);
        let fixed = [4, 16, 64].map(|n| {
            let mut s = graded.clone();
            s.samples = Samples::Fixed(n);
            render_png_film(&s, &options)
        });
        for (i, pixel) in film.pixels.iter().enumerate() {
            let Some(k) = fixed.iter().position(|f| f.pixels[i] == *pixel) else {
                panic!("{name}: pixel {i} is no fixed pattern's: {pixel:?}");
            };
            // A pixel two patterns agree on counts as the cheaper.
            taken[k] += 1;
        }
    }
    println!(
        "graded pixels: 4 rays {}, 16 rays {}, 64 rays {}",
        taken[0], taken[1], taken[2]
    );
    assert!(taken.iter().all(|&n| n > 0), "{taken:?}");
}

#[test]
fn auto_gives_the_same_film_on_every_instruction_set() {
    // Pass 1's display lookups, the plan and pass 2 run on each ISA's
    // vectors: the film (and so the bytes) must not depend on which.
    use swatch::lanes::Isa;
    use swatch::render::{render_with, RenderOptions};
    let mut compared = 0;
    for (name, request) in scenes() {
        for refinement in [Refinement::Full, Refinement::Graded] {
            let auto = auto_scene(&request, refinement);
            let film_on = |isa| {
                let options = RenderOptions {
                    display_exposure: auto.output.png.exposure,
                    isa: Some(isa),
                    ..Default::default()
                };
                render_with(&auto, &options).expect("not cancelled")
            };
            let baseline = film_on(Isa::Baseline);
            for isa in Isa::ALL.into_iter().filter(|&i| i.effective() == i) {
                let film = film_on(isa);
                let same = film
                    .pixels
                    .iter()
                    .zip(&baseline.pixels)
                    .all(|(a, b)| a.map(f64::to_bits) == b.map(f64::to_bits));
                assert!(same, "{name} {refinement:?} on {isa:?}");
                compared += 1;
            }
        }
    }
    println!("{compared} films compared");
    assert!(compared >= 2 * 41);
}
