//! Display views (contract 7.1) against references that none of our code
//! computes: `fixtures/generate.py` renders the view scenes
//! (`fixtures/scenes/views`) in numpy and codes them with PBR Neutral's
//! formula in numpy, ACES 2.0 through OpenColorIO 2.6's built-in transforms
//! (its lossless processor, contract 8.2), and the false-colour table.

use crate::support::{f64s, fixtures, json_files, read, u16s};

use swatch::colour::aces2::Aces2Preset;
use swatch::colour::view::{self, View};
use swatch::encode::{Encoding, Format, PngSpace};
use swatch::scene;

fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect()
}

const PRESETS: [(Aces2Preset, &str); 3] = [
    (Aces2Preset::Sdr100Rec709, "srgb"),
    (Aces2Preset::Sdr100P3D65, "display-p3"),
    (Aces2Preset::Hdr1000Rec2020, "rec2100-pq"),
];

/// The transform against OCIO's lossless processor (contract 8.2) at chosen
/// colours, twice: display-linear against OCIO's ops without the display
/// curve, and the exact encoding of ours against OCIO's encoded value.
#[test]
fn aces2_display_values_agree_with_opencolorio_within_2e_5() {
    let dir = fixtures().join("reference");
    let rgb = f64s(&read(&dir.join("aces2_points.rgb.f64")));
    let encoded = f32s(&read(&dir.join("aces2_points.display.f32")));
    let linear = f32s(&read(&dir.join("aces2_points.linear.f32")));
    let count = rgb.len() / 3;
    assert!(count > 1500 && encoded.len() == count * 9 && linear.len() == count * 9);
    for (p, (preset, name)) in PRESETS.into_iter().enumerate() {
        let peak = f64::from(preset.peak_luminance()) / 100.0;
        let (mut worst_linear, mut worst_encoded, mut at, mut over) = (0.0f64, 0.0f64, 0, 0usize);
        for i in 0..count {
            let input = [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]];
            let display = view::aces2_display(preset, input);
            let ours = view::aces2_encoded(preset, input);
            for c in 0..3 {
                let k = 9 * i + 3 * p + c;
                assert!(ours[c].is_finite(), "{name}: {input:?} gives {ours:?}");
                // Relative to the peak: an HDR value of 10 is display white.
                let e = (f64::from(display[c]) - f64::from(linear[k])).abs() / peak;
                over += usize::from(e > 1e-6);
                if e > worst_linear {
                    (worst_linear, at) = (e, i);
                }
                let theirs = f64::from(encoded[k]).clamp(0.0, 1.0);
                worst_encoded = worst_encoded.max((ours[c] - theirs).abs());
            }
        }
        let input = &rgb[3 * at..3 * at + 3];
        println!(
            "ACES 2.0 {name:10}: {count} colours, display-linear max |ours - OCIO| / peak \
             {worst_linear:.2e} (at {input:?}), {over} of {} values more than 1e-6 apart; \
             encoded max {worst_encoded:.2e}",
            3 * count
        );
        // Contract 7.1 expects an implementation to agree to about 1e-4; this
        // one follows OCIO's own operations, and what remains is rounding in
        // the gamut compressor's steep region (saturated colours).
        assert!(
            worst_linear <= 2e-5,
            "{name}: {worst_linear:e} at {input:?}"
        );
        assert!(
            over * 100 <= 3 * count,
            "{name}: {over} values more than 1e-6 apart"
        );
        // Beside the transform's rounding: the contract's sRGB curve against
        // OCIO's moncurve, whose linear segment's slope is 12.923, not 12.92
        // (1e-5 apart near its break), and the exact PQ against OCIO's, a
        // table at every half float interpolated linearly (6.7e-5 apart at
        // worst, 4.4 16-bit codes: contract 7.1 allows 32).
        let bound = match preset {
            Aces2Preset::Hdr1000Rec2020 => 1e-4,
            _ => 2e-5,
        };
        assert!(worst_encoded <= bound, "{name}: encoded {worst_encoded:e}");
    }
}

fn decode_png(bytes: &[u8]) -> Vec<u16> {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes.to_vec()));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let frame = reader.next_frame(&mut buf).expect("png frame");
    let data = &buf[..frame.buffer_size()];
    match frame.bit_depth {
        png::BitDepth::Sixteen => data
            .chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect(),
        _ => data.iter().map(|&b| u16::from(b)).collect(),
    }
}

#[test]
fn view_codes_agree_with_the_references_within_the_contracts_bounds() {
    let scenes = json_files("scenes/views");
    let mut covered = std::collections::BTreeSet::new();
    println!("| fixture | view | space | bits | identical | within 1 | worst |");
    for (name, body) in scenes {
        let scene = scene::parse(&body).unwrap_or_else(|e| panic!("{name}: {e}"));
        let Ok(Encoding::Png(options)) = scene.output.encoding(Format::Png) else {
            panic!("{name}: a PNG answer");
        };
        let film = swatch::render::render(&scene).expect("film");
        let bytes = swatch::encode::encode(&film, &Encoding::Png(options)).expect("png");
        let ours = decode_png(&bytes);
        let reference = u16s(&read(
            &fixtures().join(format!("reference/{name}.codes.u16")),
        ));
        assert_eq!(ours.len(), reference.len(), "{name}");
        let (mut identical, mut within_one, mut worst) = (0usize, 0usize, 0i32);
        let pixels = ours.len() / 4;
        for (a, b) in ours.chunks_exact(4).zip(reference.chunks_exact(4)) {
            let d = a
                .iter()
                .zip(b)
                .map(|(&x, &y)| (i32::from(x) - i32::from(y)).abs())
                .max()
                .unwrap_or(0);
            identical += usize::from(d == 0);
            within_one += usize::from(d <= 1);
            worst = worst.max(d);
        }
        let bits = if options.depth() == swatch::encode::Bits::Sixteen {
            16
        } else {
            8
        };
        println!(
            "| {name} | {} | {:?} | {bits} | {:.3} % | {:.3} % | {worst} |",
            options.view.name(),
            options.space,
            100.0 * identical as f64 / pixels as f64,
            100.0 * within_one as f64 / pixels as f64,
        );
        covered.insert((options.view.name(), format!("{:?}", options.space)));
        match (options.view, bits) {
            (View::Aces2, 8) => {
                assert!(
                    identical * 1000 >= pixels * 999,
                    "{name}: {identical}/{pixels}"
                );
                assert!(worst <= 2, "{name}: worst {worst}");
            }
            (View::Aces2, _) => assert!(worst <= 32, "{name}: worst {worst}"),
            (View::PbrNeutral | View::FalseColour, _) => {
                assert!(
                    within_one * 1000 >= pixels * 999,
                    "{name}: {within_one}/{pixels}"
                );
                assert!(worst <= 2, "{name}: worst {worst}");
            }
            (View::Standard, _) => panic!("{name}: a view fixture without a view"),
        }
    }
    // Every view in every space it exists in.
    for space in [PngSpace::Srgb, PngSpace::DisplayP3, PngSpace::Rec2100Pq] {
        for view in [View::PbrNeutral, View::Aces2] {
            assert!(
                covered.contains(&(view.name(), format!("{space:?}"))),
                "{view:?} {space:?}"
            );
        }
    }
    assert!(covered.contains(&("false-colour", "Srgb".to_string())));
}

/// Over the pixels where `standard` clips (every channel of `b` at or past
/// 1): the worst |difference| of ACES 2.0 sRGB display values between two
/// films, how many differ by more than `tolerance`, and how many there are.
fn highlight_error(
    a: &swatch::film::Film,
    b: &swatch::film::Film,
    tolerance: f64,
) -> (f64, usize, usize) {
    let (mut worst, mut over, mut count) = (0.0f64, 0usize, 0usize);
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        if q[3] < 1.0 || q[..3].iter().any(|&v| v < 1.0) {
            continue;
        }
        let (x, y) = (
            view::aces2_encoded(Aces2Preset::Sdr100Rec709, [p[0], p[1], p[2]]),
            view::aces2_encoded(Aces2Preset::Sdr100Rec709, [q[0], q[1], q[2]]),
        );
        let e = (0..3).map(|c| (x[c] - y[c]).abs()).fold(0.0, f64::max);
        worst = worst.max(e);
        over += usize::from(e > tolerance);
        count += 1;
    }
    (worst, over, count)
}

#[test]
fn auto_sampling_refines_under_aces_a_highlight_that_standard_clips() {
    use swatch::render::{render_with, RenderOptions};
    let body = |samples: &str| {
        format!(
            r#"{{"geometry": "sphere", "width": 96, "height": 72, "samples": {samples},
                "material": {{"ka": 0.05, "kd": [0.9, 0.3, 0.05], "ks": 1, "ns": 400}},
                "lights": [{{"position": [2, 2, 4], "intensity": 40}}],
                "output": {{"view": "aces-2.0"}}}}"#
        )
    };
    let adaptive = scene::parse(body(r#""auto", "tolerance": 0.0005"#).as_bytes()).expect("valid");
    let reference = scene::parse(body("64").as_bytes()).expect("valid");
    let film = |scene: &scene::Scene, view| {
        render_with(
            scene,
            &RenderOptions {
                display_view: view,
                ..RenderOptions::default()
            },
        )
        .expect("film")
    };
    let Ok(Encoding::Png(options)) = adaptive.output.encoding(Format::Png) else {
        panic!("a PNG answer");
    };
    let truth = film(&reference, view::Transform::Standard);
    let under_standard = film(&adaptive, view::Transform::Standard);
    let under_aces = film(&adaptive, options.view_transform());
    let tolerance = 0.0005;
    let (standard_worst, standard_over, pixels) =
        highlight_error(&under_standard, &truth, tolerance);
    let (aces_worst, aces_over, _) = highlight_error(&under_aces, &truth, tolerance);
    println!(
        "{pixels} pixels past display white, ACES display error against 64 rays: guided by \
         standard worst {standard_worst:.4}, {standard_over} over the tolerance; guided by \
         aces-2.0 worst {aces_worst:.4}, {aces_over} over"
    );
    assert!(pixels > 100, "{pixels}");
    // Standard sees nothing inside the clipped highlight and settles it at
    // four rays; the view's values show its gradient, so it refines there.
    let refined = under_aces
        .pixels
        .iter()
        .zip(&under_standard.pixels)
        .zip(&truth.pixels)
        .filter(|((a, s), t)| t[..3].iter().all(|&v| v >= 1.0) && a != s)
        .count();
    println!("{refined} of them refined under aces-2.0 and not under standard");
    assert!(refined * 10 > pixels, "{refined} of {pixels}");
    assert!(
        aces_worst < standard_worst,
        "{aces_worst} vs {standard_worst}"
    );
    assert!(aces_over < standard_over, "{aces_over} vs {standard_over}");
}
