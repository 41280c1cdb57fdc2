//! Every fixture against the references made by `fixtures/generate.py`
//! (colour-science for colour conversions, an independent numpy float64
//! implementation of the contract for channel math and whole renders).

use crate::support;

use swatch::encode::quantise::Quantiser;
use swatch::encode::{Encoding, ExrSpace, Format, PngSpace, Precision};
use swatch::film::Film;
use swatch::render::shading::Shader;
use swatch::render::{render_with, RenderOptions, ShadingPrecision};
use swatch::scene::{self, Refinement, Samples, Scene};

use crate::support::{f64s, fixtures, json, read, read_exr, u16s, valid_fixtures as valid_scenes};

/// The contract's render metric: absolute below 1, relative above.
fn linear_error(ours: f64, reference: f64) -> f64 {
    (ours - reference).abs() / reference.abs().max(1.0)
}

fn vec3(v: &serde_json::Value) -> glam::DVec3 {
    let a: Vec<f64> = serde_json::from_value(v.clone()).expect("3 numbers");
    glam::DVec3::new(a[0], a[1], a[2])
}

/// Worst error of the shading at the reference's surface points, in `precision`.
fn shading_points_error(precision: ShadingPrecision) -> f64 {
    let cases = json(&fixtures().join("reference/shading_points.json"));
    let cases = cases.as_array().expect("a list");
    assert!(cases.len() >= 100);
    let mut worst = 0.0f64;
    for (i, case) in cases.iter().enumerate() {
        let body = serde_json::to_vec(&case["request"]).expect("json");
        let scene = scene::parse(&body).unwrap_or_else(|e| panic!("case {i}: {e}"));
        let (p, n, v) = (
            vec3(&case["point"]),
            vec3(&case["normal"]),
            vec3(&case["to_eye"]),
        );
        let got: [f64; 3] = match precision {
            ShadingPrecision::Double => {
                let s = Shader::<f64>::new(&scene.material, scene.ambient, &scene.lights);
                s.shade(p.to_array(), n.to_array(), v.to_array())
            }
            ShadingPrecision::Single => {
                let s = Shader::<f32>::new(&scene.material, scene.ambient, &scene.lights);
                let c = |d: glam::DVec3| d.as_vec3().to_array();
                s.shade(c(p), c(n), c(v)).map(f64::from)
            }
        };
        let expected: Vec<f64> =
            serde_json::from_value(case["expected"].clone()).expect("3 numbers");
        for c in 0..3 {
            let e = (got[c] - expected[c]).abs() / expected[c].abs().max(1e-3);
            assert!(e.is_finite(), "case {i}: {got:?} vs {expected:?}");
            worst = worst.max(e);
        }
    }
    worst
}

#[test]
fn shading_at_points_matches_float64_reference_within_1e_12_relative() {
    let worst = shading_points_error(ShadingPrecision::Double);
    println!("f64 shading, worst relative error at 200 points: {worst:.3e}");
    assert!(worst <= 1e-12, "worst relative error {worst:e}");
}

#[test]
fn f32_shading_at_points_matches_float64_reference_within_1e_4_relative() {
    // f32 shading (the chart's variant) loses ~ns * 6e-8 in (V.R)^ns: ns up to 1000 here.
    let worst = shading_points_error(ShadingPrecision::Single);
    println!("f32 shading, worst relative error at 200 points: {worst:.3e}");
    assert!(worst <= 1e-4, "worst relative error {worst:e}");
}

#[test]
fn srgb_decode_of_every_8_bit_code_matches_colour_science_within_2_ulp() {
    let reference = json(&fixtures().join("reference/srgb.json"));
    let decode8: Vec<f64> = serde_json::from_value(reference["decode8"].clone()).expect("list");
    assert_eq!(decode8.len(), 256);
    let worst = (0..256)
        .map(|k| (swatch::colour::srgb_decode(f64::from(k) / 255.0) - decode8[k as usize]).abs())
        .fold(0.0, f64::max);
    println!("sRGB EOTF, worst abs error over 256 codes: {worst:.3e}");
    assert!(worst <= 4.5e-16, "{worst:e}");
}

#[test]
fn hex_colours_decode_to_colour_science_values_within_1e_15_relative() {
    let reference = json(&fixtures().join("reference/srgb.json"));
    let hexes = reference["hex"].as_object().expect("map");
    for (hex, expected) in hexes {
        let body = format!(r#"{{"ambient": "{hex}"}}"#);
        let scene = scene::parse(body.as_bytes()).expect("valid hex");
        let expected: Vec<f64> = serde_json::from_value(expected.clone()).expect("3");
        for (c, (&ours, &theirs)) in scene.ambient.iter().zip(&expected).enumerate() {
            // palette writes the EOTF as (V / 1.055 + 0.055 / 1.055)^2.4 with a fused
            // multiply-add, colour-science as ((V + 0.055) / 1.055)^2.4: a few ulps apart.
            assert!(
                (ours - theirs).abs() <= theirs * 1e-15,
                "{hex}[{c}]: {ours} vs {theirs}"
            );
        }
    }
}

#[test]
fn every_8_and_16_bit_code_equals_colour_science_at_codes_ties_and_breakpoints() {
    let bytes = read(&fixtures().join("reference/srgb_codes.bin"));
    let (q8, q16) = (Quantiser::eight(), Quantiser::sixteen());
    let mut count = 0;
    for r in bytes.chunks_exact(8) {
        let l = f32::from_bits(u32::from_le_bytes([r[0], r[1], r[2], r[3]]));
        let (c8, c16) = (
            u16::from_le_bytes([r[4], r[5]]),
            u16::from_le_bytes([r[6], r[7]]),
        );
        assert_eq!(q8.code(f64::from(l)), c8, "8-bit code of {l:e}");
        assert_eq!(q16.code(f64::from(l)), c16, "16-bit code of {l:e}");
        count += 1;
    }
    println!("{count} inputs: every 8-bit and 16-bit code identical to colour-science");
    assert!(count > 200_000);
}

struct RenderReference {
    linear: Vec<f64>,
    codes: Vec<u16>,
    /// Pixels within one pixel of a shadow's edge (contract 6.1: two correct
    /// implementations may differ there); empty for a scene without shadows.
    edges: Vec<bool>,
}

fn reference_render(name: &str) -> RenderReference {
    let dir = fixtures().join("reference");
    RenderReference {
        linear: f64s(&read(&dir.join(format!("{name}.linear.f64")))),
        // A space with no PNG form (rec2020, acescg) has no codes.
        codes: std::fs::read(dir.join(format!("{name}.codes.u16")))
            .map(|b| u16s(&b))
            .unwrap_or_default(),
        edges: std::fs::read(dir.join(format!("{name}.edges.u8")))
            .map(|b| b.iter().map(|&e| e != 0).collect())
            .unwrap_or_default(),
    }
}

/// Worst linear error on pixels whose coverage agrees, and how many disagree.
fn compare_linear(film: &Film, reference: &[f64]) -> (f64, usize) {
    let (worst, coverage, _) = compare_linear_off_edges(film, reference, &[], 0.0);
    (worst, coverage)
}

/// As [`compare_linear`], skipping shadow-edge pixels; also counts the edge
/// pixels that are off by more than `bound`.
fn compare_linear_off_edges(
    film: &Film,
    reference: &[f64],
    edges: &[bool],
    bound: f64,
) -> (f64, usize, usize) {
    assert_eq!(film.pixels.len() * 4, reference.len());
    let mut worst = 0.0f64;
    let mut coverage_differs = 0;
    let mut edge_differs = 0;
    for (i, (ours, theirs)) in film
        .pixels
        .iter()
        .zip(reference.chunks_exact(4))
        .enumerate()
    {
        assert!(
            ours.iter().all(|v| v.is_finite() && *v >= 0.0),
            "non-finite pixel {ours:?}"
        );
        if (ours[3] - theirs[3]).abs() > 1e-9 {
            coverage_differs += 1;
            continue;
        }
        if edges.get(i).copied().unwrap_or(false) {
            let off = (0..4)
                .map(|c| linear_error(ours[c], theirs[c]))
                .fold(0.0, f64::max);
            edge_differs += usize::from(off > bound);
            continue;
        }
        for c in 0..4 {
            worst = worst.max(linear_error(ours[c], theirs[c]));
        }
    }
    (worst, coverage_differs, edge_differs)
}

fn check_render(name: &str, scene: &Scene, precision: ShadingPrecision, bound: f64) -> Film {
    let reference = reference_render(name);
    let film = render_with(
        scene,
        &RenderOptions {
            precision,
            ..RenderOptions::default()
        },
    )
    .expect("not cancelled");
    let (worst, differs, edge_differs) =
        compare_linear_off_edges(&film, &reference.linear, &reference.edges, bound);
    let pixels = film.pixels.len();
    let edges = reference.edges.iter().filter(|&&e| e).count();
    println!(
        "{name:40} {precision:?}: max linear error {worst:.2e}, coverage differs on {differs}/{pixels}, \
         shadow-edge pixels {edges} of which {edge_differs} differ"
    );
    assert!(
        worst <= bound,
        "{name}: max linear error {worst:e} > {bound:e}"
    );
    // Silhouette pixels where f64 root finders of different methods disagree on a
    // tangent ray: allowed on at most 0.5% of pixels.
    assert!(
        differs * 200 <= pixels,
        "{name}: coverage differs on {differs} of {pixels} pixels"
    );
    film
}

#[test]
fn renders_match_float64_reference_within_5e_5_linear() {
    for (name, body) in valid_scenes() {
        let scene = scene::parse(&body).unwrap_or_else(|e| panic!("{name}: {e}"));
        check_render(&name, &scene, ShadingPrecision::Double, 5e-5);
    }
}

#[test]
fn f32_shaded_renders_match_float64_reference_within_5e_5_linear() {
    for (name, body) in valid_scenes() {
        let scene = scene::parse(&body).unwrap_or_else(|e| panic!("{name}: {e}"));
        check_render(&name, &scene, ShadingPrecision::Single, 5e-5);
    }
}

fn decode_png(bytes: &[u8]) -> (png::Info<'static>, Vec<u16>) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes.to_vec()));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let frame = reader.next_frame(&mut buf).expect("png frame");
    let data = &buf[..frame.buffer_size()];
    let values = match frame.bit_depth {
        png::BitDepth::Sixteen => data
            .chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect(),
        _ => data.iter().map(|&b| u16::from(b)).collect(),
    };
    (reader.info().clone(), values)
}

#[test]
fn png_codes_equal_colour_science_on_999_per_mille_and_never_differ_by_more_than_one() {
    for (name, body) in valid_scenes() {
        let scene = scene::parse(&body).expect("valid");
        // A space with no PNG form (rec2020, acescg) has no PNG reference.
        let Ok(encoding) = scene.output.encoding(Format::Png) else {
            continue;
        };
        let Encoding::Png(options) = encoding else {
            panic!("{name}: a PNG encoding");
        };
        let film = swatch::render::render(&scene).expect("film");
        let bytes = swatch::encode::encode(&film, &encoding).expect("encode");
        let (info, codes) = decode_png(&bytes);
        assert_eq!(info.color_type, png::ColorType::Rgba, "{name}");
        assert!(
            info.gama_chunk.is_none() && info.chrm_chunk.is_none() && info.icc_profile.is_none(),
            "{name}: gAMA/cHRM/iCCP present"
        );
        // Contract 6.4: sRGB carries an sRGB chunk; P3 and PQ a cICP chunk and no sRGB.
        let cicp = info.coding_independent_code_points.map(|c| {
            [
                c.color_primaries,
                c.transfer_function,
                c.matrix_coefficients,
                u8::from(c.is_video_full_range_image),
            ]
        });
        match options.space {
            PngSpace::Srgb => {
                assert!(
                    info.srgb.is_some() && cicp.is_none(),
                    "{name}: sRGB chunk only"
                );
            }
            PngSpace::DisplayP3 => {
                assert!(info.srgb.is_none(), "{name}: no sRGB chunk with cICP");
                assert_eq!(cicp, Some([12, 13, 0, 1]), "{name}");
            }
            PngSpace::Rec2100Pq => {
                assert!(info.srgb.is_none(), "{name}: no sRGB chunk with cICP");
                assert_eq!(cicp, Some([9, 16, 0, 1]), "{name}");
                assert_eq!(
                    info.bit_depth,
                    png::BitDepth::Sixteen,
                    "{name}: PQ is 16 bits"
                );
            }
        }
        let reference = reference_render(&name);
        assert_eq!(codes.len(), reference.codes.len(), "{name}");
        let mut differ = 0usize;
        let mut worst = 0i32;
        for (i, (px_ours, px_ref)) in codes
            .chunks_exact(4)
            .zip(reference.codes.chunks_exact(4))
            .enumerate()
        {
            if reference.edges.get(i).copied().unwrap_or(false) {
                continue;
            }
            let d = px_ours
                .iter()
                .zip(px_ref)
                .map(|(&a, &b)| (i32::from(a) - i32::from(b)).abs())
                .max()
                .unwrap_or(0);
            worst = worst.max(d);
            differ += usize::from(d > 0);
        }
        let pixels = codes.len() / 4;
        println!(
            "{name:40} PNG {:?}: {differ}/{pixels} pixels differ, max code difference {worst}",
            options.space
        );
        assert!(
            differ * 1000 <= pixels,
            "{name}: {differ} of {pixels} pixels differ"
        );
        assert!(worst <= 1, "{name}: a code differs by {worst}");
    }
}

#[test]
fn exr_round_trip_keeps_values_channels_and_chromaticities() {
    use exr::prelude::*;
    for (name, body) in valid_scenes() {
        let scene = scene::parse(&body).expect("valid");
        // rec2100-pq has no EXR form.
        let Ok(encoding) = scene.output.encoding(Format::Exr) else {
            continue;
        };
        let swatch::encode::Encoding::Exr(options) = encoding else {
            panic!("{name}: an EXR encoding");
        };
        let film = swatch::render::render(&scene).expect("film");
        let bytes = swatch::encode::encode(&film, &encoding).expect("encode");
        let image = read_exr(bytes);
        let c = image
            .attributes
            .chromaticities
            .expect("chromaticities attribute");
        // Contract 6.4's primaries and whites, written here from the table.
        let (red, green, blue, white) = match options.space {
            ExrSpace::Rec709 => ((0.64, 0.33), (0.30, 0.60), (0.15, 0.06), (0.3127, 0.3290)),
            ExrSpace::DisplayP3 => (
                (0.680, 0.320),
                (0.265, 0.690),
                (0.150, 0.060),
                (0.3127, 0.3290),
            ),
            ExrSpace::Rec2020 => (
                (0.708, 0.292),
                (0.170, 0.797),
                (0.131, 0.046),
                (0.3127, 0.3290),
            ),
            ExrSpace::Acescg => (
                (0.713, 0.293),
                (0.165, 0.830),
                (0.128, 0.044),
                (0.32168, 0.33767),
            ),
        };
        let v = |(x, y): (f32, f32)| Vec2(x, y);
        assert_eq!(
            (c.red, c.green, c.blue, c.white),
            (v(red), v(green), v(blue), v(white)),
            "{name}"
        );
        // The film in the file's space: our matrix, checked against
        // colour-science's conversion of the reference render.
        let pixels: Vec<[f64; 4]> = match options.space.matrix() {
            None => film.pixels.clone(),
            Some(m) => {
                let converted: Vec<[f64; 4]> = film
                    .pixels
                    .iter()
                    .map(|&[r, g, b, a]| {
                        let [r, g, b] = swatch::colour::spaces::apply(&m, [r, g, b]);
                        [r, g, b, a]
                    })
                    .collect();
                let path = fixtures().join(format!("reference/{name}.space.f64"));
                let reference = f64s(&support::read(&path));
                let (worst, edges) = compare_linear(
                    &Film {
                        width: film.width,
                        height: film.height,
                        pixels: converted.clone(),
                    },
                    &reference,
                );
                println!("{name:40} EXR {:?}: max linear error {worst:.2e} ({edges} edge pixels skipped)", options.space);
                assert!(worst <= 5e-5, "{name}: {worst}");
                converted
            }
        };
        let layer = &image.layer_data;
        assert_eq!(layer.size, Vec2(film.width as usize, film.height as usize));
        let names: Vec<String> = layer
            .channel_data
            .list
            .iter()
            .map(|ch| ch.name.to_string())
            .collect();
        assert_eq!(names, ["A", "B", "G", "R"], "{name}");
        for (channel, index) in layer.channel_data.list.iter().zip([3usize, 2, 1, 0]) {
            let half = options.precision == Precision::Half;
            match (&channel.sample_data, half) {
                (FlatSamples::F32(v), false) => {
                    for (x, p) in v.iter().zip(&pixels) {
                        assert_eq!(
                            *x, p[index] as f32,
                            "{name}: f32 EXR must hold the film rounded once"
                        );
                    }
                }
                (FlatSamples::F16(v), true) => {
                    for (x, p) in v.iter().zip(&pixels) {
                        assert!(x.is_finite(), "{name}: half value {x} is not finite");
                        assert_eq!(
                            x.to_f32(),
                            f16::from_f32((p[index] as f32).clamp(-65504.0, 65504.0)).to_f32()
                        );
                    }
                }
                (_, half) => panic!("{name}: unexpected sample type (half expected: {half})"),
            }
        }
    }
}

#[test]
fn kelvin_colours_equal_colour_science_from_1000_to_40000_k() {
    let reference = json(&fixtures().join("reference/colour.json"));
    let kelvins = reference["kelvin"].as_object().expect("kelvin table");
    assert!(kelvins.len() >= 150);
    let mut worst = 0.0f64;
    for (t, rgb) in kelvins {
        let t: f64 = t.parse().expect("a temperature");
        let ours = swatch::colour::kelvin_rgb(t, 1.0);
        for (c, ours) in ours.iter().enumerate() {
            let theirs = rgb[c].as_f64().expect("a number");
            let error = (ours - theirs).abs() / theirs.abs().max(1e-300);
            if theirs == 0.0 {
                assert_eq!(*ours, 0.0, "{t} K channel {c}: clipped to 0");
            } else {
                worst = worst.max(error);
            }
        }
    }
    println!(
        "kelvin: {} temperatures, max relative error {worst:.1e}",
        kelvins.len()
    );
    assert!(worst <= 1e-6, "{worst}");
}

#[test]
fn space_matrices_equal_colour_science_within_1e_12() {
    use swatch::colour::spaces::{rgb_to_rgb, ACES_AP1, DISPLAY_P3, REC2020, REC709};
    let reference = json(&fixtures().join("reference/colour.json"));
    let mut worst = 0.0f64;
    for (space, primaries) in [
        ("display-p3", DISPLAY_P3),
        ("rec2020", REC2020),
        ("acescg", ACES_AP1),
    ] {
        let ours = rgb_to_rgb(&REC709, &primaries);
        let theirs = &reference["matrices"][space];
        for i in 0..3 {
            for j in 0..3 {
                let d = (ours[i][j] - theirs[i][j].as_f64().expect("number")).abs();
                worst = worst.max(d);
            }
        }
    }
    println!("space matrices: max difference from colour-science {worst:.1e}");
    assert!(worst <= 1e-12, "{worst}");
}

#[test]
fn pq_codes_equal_colour_science_at_every_code_tie_and_neighbour() {
    let bytes = read(&fixtures().join("reference/pq_codes.bin"));
    let q = Quantiser::pq16();
    let mut count = 0;
    for record in bytes.chunks_exact(10) {
        let y = f64::from_le_bytes(record[..8].try_into().expect("8 bytes"));
        let code = u16::from_le_bytes([record[8], record[9]]);
        assert_eq!(q.code(y), code, "y = {y:e} ({:#x})", y.to_bits());
        count += 1;
    }
    println!("PQ: {count} inputs, every code identical");
    assert!(count >= 65536 * 3);
}

#[test]
fn a_highlight_at_eight_times_white_is_brighter_than_white_and_not_clipped_in_pq() {
    use swatch::encode::png::quantise;
    let options = swatch::encode::PngOptions {
        exposure: 0.0,
        bits: swatch::encode::Bits::Sixteen,
        space: PngSpace::Rec2100Pq,
        ..Default::default()
    };
    let film = Film {
        width: 3,
        height: 1,
        pixels: vec![
            [1.0, 1.0, 1.0, 1.0],
            [8.0, 8.0, 8.0, 1.0],
            [100.0, 100.0, 100.0, 1.0],
        ],
    };
    let codes = quantise(&film, &options);
    let (white, highlight, past_peak) = (codes[0], codes[4], codes[8]);
    // colour-science: eotf_inverse_ST2084(203) = 0.580688881 (code 38055),
    // eotf_inverse_ST2084(8 x 203 = 1624) = 0.804723433 (code 52738): brighter
    // than white by 14 683 codes, and below the peak; 100 x 203 cd/m² is past
    // 10000: clamped to the peak, 65535.
    assert_eq!((white, highlight, past_peak), (38055, 52738, 65535));
}

#[test]
fn exr_layers_equal_the_reference_and_add_up_to_the_beauty() {
    use exr::prelude::FlatSamples;
    let colour = json(&fixtures().join("reference/colour.json"));
    let mut layered = 0;
    for (name, body) in valid_scenes() {
        let scene = scene::parse(&body).expect("valid");
        let Ok(swatch::encode::Encoding::Exr(options)) = scene.output.encoding(Format::Exr) else {
            continue;
        };
        if !options.layers.any() {
            continue;
        }
        layered += 1;
        let encoding = swatch::encode::Encoding::Exr(options);
        let bytes = swatch::job::run(&scene, &encoding, &swatch::job::Options::default())
            .expect("renders")
            .bytes;
        let image = read_exr(bytes);
        let half = options.precision == Precision::Half;
        let channel = |n: &str| -> Option<Vec<f64>> {
            image
                .layer_data
                .channel_data
                .list
                .iter()
                .find(|c| c.name.to_string() == n)
                .map(|c| match &c.sample_data {
                    FlatSamples::F32(v) if !half => v.iter().map(|&x| f64::from(x)).collect(),
                    FlatSamples::F16(v) if half => {
                        v.iter().map(|x| f64::from(x.to_f32())).collect()
                    }
                    _ => panic!("{name}: {n} has the wrong sample type"),
                })
        };
        // Channel names, sorted as OpenEXR stores them (contract 6.3).
        let names: Vec<String> = image
            .layer_data
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        let mut sorted = names.clone();
        sorted.sort();
        assert_eq!(names, sorted, "{name}");
        let reference = f64s(&read(
            &fixtures().join(format!("reference/{name}.layers.f64")),
        ));
        let edges = reference_render(&name).edges;
        // The reference is in Rec.709; a colour layer in another space is
        // compared through colour-science's matrix.
        let matrix: Option<[[f64; 3]; 3]> = match options.space {
            ExrSpace::Rec709 => None,
            space => {
                let key = match space {
                    ExrSpace::DisplayP3 => "display-p3",
                    ExrSpace::Rec2020 => "rec2020",
                    _ => "acescg",
                };
                let m = &colour["matrices"][key];
                Some(std::array::from_fn(|i| {
                    std::array::from_fn(|j| m[i][j].as_f64().expect("number"))
                }))
            }
        };
        let file_bound = if half { 2e-3 } else { 5e-5 };
        let mut worst = 0.0f64;
        let groups = [
            (
                options.layers.ambient,
                ["ambient.R", "ambient.G", "ambient.B"],
                0usize,
                true,
            ),
            (
                options.layers.diffuse,
                ["diffuse.R", "diffuse.G", "diffuse.B"],
                3,
                true,
            ),
            (
                options.layers.specular,
                ["specular.R", "specular.G", "specular.B"],
                6,
                true,
            ),
            (options.layers.normal, ["N.X", "N.Y", "N.Z"], 9, false),
        ];
        for (wanted, names, offset, is_colour) in groups {
            let values: Vec<Option<Vec<f64>>> = names.iter().map(|n| channel(n)).collect();
            assert_eq!(
                values.iter().all(Option::is_some),
                wanted,
                "{name}: {names:?}"
            );
            if !wanted {
                continue;
            }
            let values: Vec<Vec<f64>> = values.into_iter().flatten().collect();
            for (i, px) in reference.chunks_exact(13).enumerate() {
                if edges.get(i).copied().unwrap_or(false) {
                    continue;
                }
                let mut expected = [px[offset], px[offset + 1], px[offset + 2]];
                if let (true, Some(m)) = (is_colour, matrix) {
                    expected = std::array::from_fn(|r| {
                        m[r][0] * expected[0] + m[r][1] * expected[1] + m[r][2] * expected[2]
                    });
                }
                for c in 0..3 {
                    worst = worst.max(linear_error(values[c][i], expected[c]));
                }
            }
        }
        assert_eq!(channel("Z").is_some(), options.layers.depth, "{name}: Z");
        if let Some(z) = channel("Z") {
            let missing = if half { 65504.0 } else { f64::from(f32::MAX) };
            for (i, px) in reference.chunks_exact(13).enumerate() {
                if px[12] < 0.0 {
                    assert_eq!(z[i], missing, "{name}: pixel {i} has no hit");
                } else if !edges.get(i).copied().unwrap_or(false) {
                    worst = worst.max(linear_error(z[i], px[12]));
                }
            }
        }
        // The identity of contract 6.3, from the file's own channels:
        // R = ambient.R + diffuse.R + specular.R + mean(miss ? bg.r bg.a : 0).
        if options.layers.ambient && options.layers.diffuse && options.layers.specular {
            let [br, bgc, bb, ba] = scene.background;
            let (a, mut identity) = (channel("A").expect("A"), 0.0f64);
            for (c, (beauty, bgv)) in ["R", "G", "B"].into_iter().zip([br, bgc, bb]).enumerate() {
                let r = channel(beauty).expect("beauty");
                let names = [
                    ["ambient.R", "ambient.G", "ambient.B"],
                    ["diffuse.R", "diffuse.G", "diffuse.B"],
                    ["specular.R", "specular.G", "specular.B"],
                ];
                let parts: Vec<Vec<f64>> = names
                    .iter()
                    .map(|n| channel(n[c]).expect("layer"))
                    .collect();
                for i in 0..r.len() {
                    // The share of samples that missed: (1 - A) / (1 - bg.a).
                    let missed = if ba < 1.0 {
                        (1.0 - a[i]) / (1.0 - ba)
                    } else {
                        0.0
                    };
                    let mut bg_term = [0.0; 3];
                    bg_term[c] = missed * bgv * ba;
                    let bg_term = match matrix {
                        None => bg_term[c],
                        Some(m) => {
                            let v = [br * ba * missed, bgc * ba * missed, bb * ba * missed];
                            m[c][0] * v[0] + m[c][1] * v[1] + m[c][2] * v[2]
                        }
                    };
                    let sum = parts[0][i] + parts[1][i] + parts[2][i] + bg_term;
                    identity = identity.max((r[i] - sum).abs() / r[i].abs().max(1.0));
                }
            }
            println!("{name:40} layers: max error {worst:.2e} vs reference, identity within {identity:.1e}");
            assert!(
                identity <= if half { 4e-3 } else { 1e-6 },
                "{name}: identity {identity}"
            );
        } else {
            println!("{name:40} layers: max error {worst:.2e} vs reference");
        }
        assert!(worst <= file_bound, "{name}: {worst}");
    }
    assert!(layered >= 3, "{layered} layered fixtures");
}

#[test]
fn layers_with_adaptive_sampling_add_up_to_the_beauty() {
    // The layers sample each pixel as the adaptive beauty did (4 rays, or the
    // full pattern where it refined), so the identity holds there too. (A
    // transparent background: its term is 0, R = ambient + diffuse + specular.)
    // Graded refinement (a library variant) too: some pixels take the 4 x 4 grid.
    let body = br#"{"geometry": "torus", "floor": true, "shadows": true, "samples": "auto",
        "width": 48, "height": 36,
        "output": {"format": "exr", "layers": ["ambient", "diffuse", "specular"]}}"#;
    let scene = scene::parse(body).expect("valid");
    adaptive_layers_add_up(&scene);
    adaptive_layers_add_up(&graded(scene));
}

/// `scene` (adaptive) with graded refinement.
fn graded(mut scene: scene::Scene) -> scene::Scene {
    if let Samples::Auto { tolerance, max, .. } = scene.samples {
        scene.samples = Samples::Auto {
            tolerance,
            max,
            refinement: Refinement::Graded,
        };
    }
    scene
}

fn adaptive_layers_add_up(scene: &scene::Scene) {
    let encoding = scene.output.encoding(Format::Exr).expect("exr");
    let bytes = swatch::job::run(scene, &encoding, &swatch::job::Options::default())
        .expect("renders")
        .bytes;
    let image = read_exr(bytes);
    let channel = |n: &str| -> Vec<f64> {
        let c = image
            .layer_data
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == n);
        c.expect("channel")
            .sample_data
            .values_as_f32()
            .map(f64::from)
            .collect()
    };
    let mut worst = 0.0f64;
    for c in ["R", "G", "B"] {
        let r = channel(c);
        let parts = ["ambient", "diffuse", "specular"].map(|l| channel(&format!("{l}.{c}")));
        for i in 0..r.len() {
            let sum = parts[0][i] + parts[1][i] + parts[2][i];
            worst = worst.max((r[i] - sum).abs() / r[i].abs().max(1.0));
        }
    }
    println!("adaptive layers: identity within {worst:.1e}");
    assert!(worst <= 1e-6, "{worst}");
}

#[test]
fn the_beauty_of_a_layered_render_is_the_plain_renders_bit_for_bit() {
    for body in [
        &br#"{"geometry": "sphere", "floor": true, "shadows": true, "width": 37, "height": 23, "samples": 3,
             "background": [0.1, 0.2, 0.3, 0.4]}"#[..],
        br#"{"geometry": "torus", "width": 31, "height": 17, "samples": "auto"}"#,
        br#"{"geometry": "cube", "floor": true, "width": 29, "height": 19,
             "lights": [{"kind": "spot", "position": [0, 4, 1], "cutoff_deg": 40}]}"#,
    ] {
        let parsed = scene::parse(body).expect("valid");
        for scene in [parsed.clone(), graded(parsed)] {
            let options = RenderOptions::default();
            let (beauty, _) =
                swatch::render::render_with_layers(&scene, &options).expect("renders");
            let plain = render_with(&scene, &options).expect("renders");
            assert_eq!(beauty.pixels, plain.pixels, "{}", String::from_utf8_lossy(body));
        }
    }
}
