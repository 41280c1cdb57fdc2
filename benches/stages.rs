//! Per-stage timings of the standard scenes: `cargo bench --bench stages`.
//!
//! Prints one table: median wall time over repeated runs (machines are noisy:
//! medians, not means), Mpixel/s and ns per pixel per light for the render.
//! `cargo bench --bench stages -- 512` runs one size only.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use swatch::encode::exr::ExrOptions;
use swatch::encode::png::PngOptions;
use swatch::encode::{encode_exr, encode_png};
use swatch::encode::{Compression, Precision};
use swatch::lanes::Isa;
use swatch::render::RenderOptions;

/// Median of repeated runs: at least 7, more while under ~0.4 s in total.
fn median(mut f: impl FnMut()) -> Duration {
    f(); // warm-up: lookup tables, page faults, thread pool
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 7 || (start.elapsed() < Duration::from_millis(400) && times.len() < 200) {
        let t = Instant::now();
        f();
        times.push(t.elapsed());
    }
    times.sort();
    times[times.len() / 2]
}

/// Medians of `a` and `b` run in turn, `rounds` times each after a warm-up
/// of both (alternated, so that drifts of the machine fall on both).
fn alternated(rounds: usize, mut a: impl FnMut(), mut b: impl FnMut()) -> (Duration, Duration) {
    a();
    b();
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        let t = Instant::now();
        a();
        ta.push(t.elapsed());
        let t = Instant::now();
        b();
        tb.push(t.elapsed());
    }
    ta.sort();
    tb.sort();
    (ta[rounds / 2], tb[rounds / 2])
}

/// The request at `path` at 512².
fn scene_at_512(path: &Path) -> swatch::scene::Scene {
    let mut request: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json");
    request["width"] = 512.into();
    request["height"] = 512.into();
    swatch::scene::parse(&serde_json::to_vec(&request).expect("json")).expect("valid")
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    let sizes: Vec<u32> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![256, 512, 1024]
    } else {
        sizes
    };
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/bench");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .expect("fixtures/bench")
        .map(|e| e.expect("entry").path())
        .collect();
    names.sort();

    println!(
        "{:<30} {:>5} {:>9} {:>9} {:>8} {:>11} {:>9} {:>9} {:>9} {:>9} {:>11}",
        "scene",
        "size",
        "parse µs",
        "render ms",
        "Mpix/s",
        "ns/px/light",
        "quant8 ms",
        "png8 ms",
        "exr32 ms",
        "exr16z ms",
        "job png8 ms",
    );
    for size in sizes {
        for path in &names {
            let mut request: serde_json::Value =
                serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json");
            request["width"] = size.into();
            request["height"] = size.into();
            let body = serde_json::to_vec(&request).expect("json");
            let scene = swatch::scene::parse(&body).expect("valid");
            let parse = median(|| {
                black_box(swatch::scene::parse(black_box(&body)).ok());
            });
            let film = swatch::render::render(&scene).expect("film");
            let render = median(|| {
                black_box(swatch::render::render(black_box(&scene)).expect("film"));
            });
            let png_options = PngOptions {
                exposure: 0.0,
                bits: swatch::encode::Bits::Eight,
                space: swatch::encode::PngSpace::Srgb,
                ..PngOptions::default()
            };
            let quantise = median(|| {
                black_box(swatch::encode::png::sample_bytes(&film, &png_options));
            });
            let png = median(|| {
                black_box(encode_png(&film, &png_options).ok());
            });
            let exr32 = median(|| {
                let o = ExrOptions {
                    precision: Precision::Float,
                    compression: Compression::None,
                    space: swatch::encode::ExrSpace::Rec709,
                    layers: swatch::encode::Layers::default(),
                };
                black_box(encode_exr(&film, &o).ok());
            });
            let exr16 = median(|| {
                let o = ExrOptions {
                    precision: Precision::Half,
                    compression: Compression::Zip,
                    space: swatch::encode::ExrSpace::Rec709,
                    layers: swatch::encode::Layers::default(),
                };
                black_box(encode_exr(&film, &o).ok());
            });
            // What the CLI and the service run: render and PNG together, rows
            // quantised and deflated as they are rendered.
            let encoding = swatch::encode::Encoding::Png(png_options);
            let job = median(|| {
                black_box(
                    swatch::job::run(&scene, &encoding, &swatch::job::Options::default()).ok(),
                );
            });
            let pixels = f64::from(size) * f64::from(size);
            let lights = scene.lights.len().max(1) as f64;
            println!(
                "{:<30} {:>5} {:>9.1} {:>9.2} {:>8.1} {:>11.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>11.2}",
                path.file_stem().expect("stem").to_string_lossy(),
                size,
                parse.as_secs_f64() * 1e6,
                ms(render),
                pixels / render.as_secs_f64() / 1e6,
                render.as_secs_f64() * 1e9 / pixels / lights,
                ms(quantise),
                ms(png),
                ms(exr32),
                ms(exr16),
                ms(job),
            );
        }
    }
    // The same render on each instruction set (all give the same film, bit for bit).
    let path = dir.join("glossy_sphere_floor_4_lights.json");
    let mut request: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json");
    request["width"] = 512.into();
    request["height"] = 512.into();
    let scene = swatch::scene::parse(&serde_json::to_vec(&request).expect("json")).expect("valid");
    // Every standard scene at 512² on each instruction set (an ISA this CPU
    // lacks falls back to the best below it, which the header names).
    println!(
        "\n512² render ms by instruction set (best available: {:?})",
        Isa::detect()
    );
    println!(
        "{:<30} {:>9} {:>9} {:>9}",
        "scene", "Avx512", "Avx2", "Baseline"
    );
    for name in &names {
        let each = scene_at_512(name);
        let times: Vec<f64> = [Isa::Avx512, Isa::Avx2, Isa::Baseline]
            .into_iter()
            .map(|isa| {
                let options = RenderOptions {
                    isa: Some(isa),
                    ..RenderOptions::default()
                };
                ms(median(|| {
                    black_box(swatch::render::render_with(black_box(&each), &options).ok());
                }))
            })
            .collect();
        let stem = name.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
        println!(
            "{:<30} {:>9.2} {:>9.2} {:>9.2}",
            stem, times[0], times[1], times[2]
        );
    }
    // What shadows cost (contract 6.1): the same scene with "shadows": true.
    let mut shadowed = request.clone();
    shadowed["shadows"] = true.into();
    let shadowed =
        swatch::scene::parse(&serde_json::to_vec(&shadowed).expect("json")).expect("valid");
    let plain = median(|| {
        black_box(swatch::render::render(black_box(&scene)).expect("film"));
    });
    let with = median(|| {
        black_box(swatch::render::render(black_box(&shadowed)).expect("film"));
    });
    println!(
        "\nglossy_sphere_floor_4_lights 512² shadows: off {:.2} ms, on {:.2} ms ({:.2}x)",
        ms(plain),
        ms(with),
        with.as_secs_f64() / plain.as_secs_f64()
    );
    // What the lights cost: the same scene without them (camera rays,
    // intersection, ambient and the film are left). f32 lanes can only
    // speed up the lights' share, so it bounds what f32 shading can gain.
    let mut dark = request.clone();
    dark["lights"] = serde_json::json!([]);
    let dark = swatch::scene::parse(&serde_json::to_vec(&dark).expect("json")).expect("valid");
    let (lit, unlit) = alternated(
        41,
        || drop(black_box(swatch::render::render(black_box(&scene)))),
        || drop(black_box(swatch::render::render(black_box(&dark)))),
    );
    let rest = unlit.as_secs_f64() / lit.as_secs_f64();
    println!(
        "\nglossy_sphere_floor_4_lights 512² render: four lights {:.2} ms, none {:.2} ms ({rest:.3} of it); \
         shading twice as fast would leave {:.3}x",
        ms(lit),
        ms(unlit),
        rest + (1.0 - rest) / 2.0
    );

    // What AOV layers cost (contract 6.3): all five, f32, no compression.
    let options = RenderOptions::default();
    let beauty = median(|| {
        black_box(swatch::render::render_with(black_box(&scene), &options).ok());
    });
    let layered = median(|| {
        black_box(swatch::render::render_with_layers(black_box(&scene), &options).ok());
    });
    let all = swatch::encode::Layers {
        ambient: true,
        diffuse: true,
        specular: true,
        normal: true,
        depth: true,
    };
    let exr_options = |layers| ExrOptions {
        precision: Precision::Float,
        compression: Compression::None,
        space: swatch::encode::ExrSpace::Rec709,
        layers,
    };
    let (film, layers) = swatch::render::render_with_layers(&scene, &options).expect("renders");
    let plain_encode = median(|| {
        black_box(encode_exr(&film, &exr_options(swatch::encode::Layers::default())).ok());
    });
    let layered_encode = median(|| {
        black_box(swatch::encode::encode_exr_layers(&film, Some(&layers), &exr_options(all)).ok());
    });
    println!(
        "\nglossy_sphere_floor_4_lights 512² layers (all five, f32 EXR): render {:.2} -> {:.2} ms, \
         encode {:.2} -> {:.2} ms (4 -> 17 channels)",
        ms(beauty),
        ms(layered),
        ms(plain_encode),
        ms(layered_encode)
    );

    // What an output space costs to encode (contract 6.4): one 3x3 per pixel.
    let film = swatch::render::render(&scene).expect("film");
    println!("\nglossy_sphere_floor_4_lights 512² encode by output space (film already rendered)");
    let png = |space, bits| PngOptions {
        exposure: 0.0,
        bits,
        space,
        ..PngOptions::default()
    };
    let exr = |space| ExrOptions {
        precision: Precision::Float,
        compression: Compression::None,
        space,
        layers: swatch::encode::Layers::default(),
    };
    use swatch::encode::{Bits, ExrSpace, PngSpace};
    type Row<'a> = (&'static str, Box<dyn Fn() + 'a>);
    let rows: [Row; 8] = [
        (
            "png8 srgb",
            Box::new(|| {
                drop(black_box(
                    encode_png(&film, &png(PngSpace::Srgb, Bits::Eight)).ok(),
                ))
            }),
        ),
        (
            "png8 display-p3",
            Box::new(|| {
                drop(black_box(
                    encode_png(&film, &png(PngSpace::DisplayP3, Bits::Eight)).ok(),
                ))
            }),
        ),
        (
            "png16 srgb",
            Box::new(|| {
                drop(black_box(
                    encode_png(&film, &png(PngSpace::Srgb, Bits::Sixteen)).ok(),
                ))
            }),
        ),
        (
            "png16 rec2100-pq",
            Box::new(|| {
                drop(black_box(
                    encode_png(&film, &png(PngSpace::Rec2100Pq, Bits::Sixteen)).ok(),
                ))
            }),
        ),
        (
            "exr32 srgb",
            Box::new(|| drop(black_box(encode_exr(&film, &exr(ExrSpace::Rec709)).ok()))),
        ),
        (
            "exr32 display-p3",
            Box::new(|| drop(black_box(encode_exr(&film, &exr(ExrSpace::DisplayP3)).ok()))),
        ),
        (
            "exr32 rec2020",
            Box::new(|| drop(black_box(encode_exr(&film, &exr(ExrSpace::Rec2020)).ok()))),
        ),
        (
            "exr32 acescg",
            Box::new(|| drop(black_box(encode_exr(&film, &exr(ExrSpace::Acescg)).ok()))),
        ),
    ];
    for (name, f) in rows {
        let t = median(f);
        println!("  {name:<18} {:>7.2} ms", ms(t));
    }
}
