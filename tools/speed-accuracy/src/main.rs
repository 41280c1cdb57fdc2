//! `cargo run --release -p speed-accuracy`: time against error for each method
//! variant on the standard scenes (`fixtures/bench/`, 256²), written to
//! `docs/speed-accuracy.csv` and plotted to `docs/speed-accuracy.png`.
//!
//! The reference is a 256-ray (16 x 16 grid) f64 render with exact `powf`. Errors
//! are over every channel of every pixel: max and mean absolute linear error of
//! the premultiplied film, and the fraction of 8-bit PNG codes that differ from
//! the exactly quantised reference. Time is the median of repeated runs of render
//! plus 8-bit PNG encode, the variants alternated round by round per scene.
//!
//! The `aces-2.0` variants are judged against the same view: the reference
//! film's codes through the scalar transform. "fast lanes" are the lanes the
//! service takes for 8-bit codes (f32 functions, 8 lanes on AVX2), "exact
//! lanes" the ones with correctly rounded functions (its lanes for 16-bit
//! codes), both a row at a time over every pixel; "scalar" is the transform
//! one pixel at a time (its definition). All three time render plus codes
//! (no deflate), so they compare with each other.
//!
//! The "job" variants time the service's own PNG path instead (`job::run`:
//! rows rendered and coded as they come, deflated); its codes are checked
//! equal to the film's, so the point sits on the f64 accuracy line.

use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use plotters::prelude::*;

use swatch::colour::aces2::{self, Aces2Preset};
use swatch::colour::view;
use swatch::encode::png::{quantise, PngOptions};
use swatch::film::Film;
use swatch::render::{render_with, RenderOptions, ShadingPrecision};
use swatch::scene::{Refinement, Samples, Scene};

const SIZE: u32 = 256;

#[derive(Clone, Copy)]
enum Encoder {
    /// The exact quantiser (the default).
    Exact,
    /// palette's f32 -> u8 lookup table.
    PaletteLut,
    /// A 4096-entry table indexed by round(L * 4095): a common shortcut.
    Table4096,
    /// `output.view = "aces-2.0"` as the service codes 8 bits: the transform
    /// on vector lanes with f32 functions (`aces2::Precision::Fast`), a row
    /// at a time.
    Aces2Lanes,
    /// The same lanes with the correctly rounded (f64-narrowed) functions,
    /// as the service codes 16 bits.
    Aces2ExactLanes,
    /// The same view one pixel at a time through the scalar transform
    /// (`view::aces2_encoded`, libm's f32 functions): its definition.
    Aces2Scalar,
}

impl Encoder {
    /// What this encoder's codes are judged against: the exact quantiser of
    /// the same view.
    fn reference(self) -> Encoder {
        match self {
            Encoder::Aces2Lanes | Encoder::Aces2ExactLanes | Encoder::Aces2Scalar => {
                Encoder::Aces2Scalar
            }
            _ => Encoder::Exact,
        }
    }
}

struct Variant {
    name: &'static str,
    samples: Samples,
    precision: ShadingPrecision,
    exact_powers: bool,
    encoder: Encoder,
    /// Shadows on (contract 6.1): compared with a reference with shadows.
    shadows: bool,
    /// Through `job::run` to PNG bytes; false: the film rendered whole,
    /// then coded by `encoder`.
    job: bool,
}

fn variants() -> Vec<Variant> {
    let v = |name, samples, precision, exact_powers, encoder| Variant {
        name,
        samples,
        precision,
        exact_powers,
        encoder,
        shadows: false,
        job: false,
    };
    let shadowed = |name, samples| Variant {
        name,
        samples,
        precision: ShadingPrecision::Double,
        exact_powers: false,
        encoder: Encoder::Exact,
        shadows: true,
        job: false,
    };
    let job = |name, samples| Variant {
        name,
        samples,
        precision: ShadingPrecision::Double,
        exact_powers: false,
        encoder: Encoder::Exact,
        shadows: false,
        job: true,
    };
    use Encoder::*;
    use ShadingPrecision::*;
    let auto = |refinement| Samples::Auto {
        tolerance: 0.5 / 255.0,
        max: 64,
        refinement,
    };
    vec![
        v("1 spp (default)", Samples::Fixed(1), Double, false, Exact),
        v("4 spp", Samples::Fixed(4), Double, false, Exact),
        v("16 spp", Samples::Fixed(16), Double, false, Exact),
        v("64 spp", Samples::Fixed(64), Double, false, Exact),
        v(
            "auto (tol 0.5/255)",
            auto(Refinement::Full),
            Double,
            false,
            Exact,
        ),
        v(
            "auto graded 4-16-64",
            auto(Refinement::Graded),
            Double,
            false,
            Exact,
        ),
        v("1 spp f32", Samples::Fixed(1), Single, false, Exact),
        v("16 spp f32", Samples::Fixed(16), Single, false, Exact),
        job("1 spp job", Samples::Fixed(1)),
        job("16 spp job", Samples::Fixed(16)),
        v("1 spp exact powf", Samples::Fixed(1), Double, true, Exact),
        v(
            "1 spp palette u8 LUT",
            Samples::Fixed(1),
            Double,
            false,
            PaletteLut,
        ),
        v(
            "1 spp 4096 LUT",
            Samples::Fixed(1),
            Double,
            false,
            Table4096,
        ),
        v(
            "1 spp aces-2.0 fast lanes",
            Samples::Fixed(1),
            Double,
            false,
            Aces2Lanes,
        ),
        v(
            "1 spp aces-2.0 exact lanes",
            Samples::Fixed(1),
            Double,
            false,
            Aces2ExactLanes,
        ),
        v(
            "1 spp aces-2.0 scalar",
            Samples::Fixed(1),
            Double,
            false,
            Aces2Scalar,
        ),
        shadowed("1 spp shadows", Samples::Fixed(1)),
        shadowed("16 spp shadows", Samples::Fixed(16)),
    ]
}

fn encode_codes(film: &Film, encoder: Encoder) -> Vec<u16> {
    let options = PngOptions {
        exposure: 0.0,
        bits: swatch::encode::Bits::Eight,
        space: swatch::encode::PngSpace::Srgb,
        ..PngOptions::default()
    };
    match encoder {
        Encoder::Exact => quantise(film, &options),
        Encoder::Aces2Lanes | Encoder::Aces2ExactLanes => {
            let precision = match encoder {
                Encoder::Aces2Lanes => aces2::Precision::Fast,
                _ => aces2::Precision::Exact,
            };
            // Each row's colours through the lanes at once, then the exact
            // quantiser: the service's row path without its skipping of
            // hidden pixels and runs, so the two precisions do the same work.
            use rayon::prelude::*;
            let to_ap0 = view::rec709_to_ap0();
            let mut out = vec![0u16; film.pixels.len() * 4];
            out.par_chunks_mut(4 * film.width as usize)
                .zip(film.pixels.par_chunks(film.width as usize))
                .for_each(|(out, row)| {
                    let ap0: Vec<[f32; 3]> = row
                        .iter()
                        .map(|&[r, g, b, a]| {
                            let straight = if a > 0.0 {
                                [r / a, g / a, b / a]
                            } else {
                                [0.0; 3]
                            };
                            swatch::colour::spaces::apply(to_ap0, straight).map(|v| v as f32)
                        })
                        .collect();
                    let mut display = vec![[0.0f32; 3]; ap0.len()];
                    aces2::display_batch(
                        Aces2Preset::Sdr100Rec709,
                        swatch::lanes::Isa::detect(),
                        precision,
                        &ap0,
                        &mut display,
                    );
                    let q = swatch::encode::quantise::Quantiser::eight();
                    for ((o, d), &[.., a]) in out.chunks_exact_mut(4).zip(&display).zip(row) {
                        if a.is_nan() || a <= 0.0 {
                            o.fill(0);
                            continue;
                        }
                        let [cr, cg, cb] = d.map(|v| q.code(f64::from(v)));
                        let ca = (a.clamp(0.0, 1.0) * 255.0 + 0.5).floor() as u16;
                        o.copy_from_slice(&[cr, cg, cb, ca]);
                    }
                });
            out
        }
        Encoder::Aces2Scalar => {
            // Rows over the same threads as `quantise`'s, so the two
            // variants differ only in how a pixel is evaluated.
            use rayon::prelude::*;
            let mut out = vec![0u16; film.pixels.len() * 4];
            out.par_chunks_mut(4 * film.width as usize)
                .zip(film.pixels.par_chunks(film.width as usize))
                .for_each(|(out, row)| {
                    for (o, &[r, g, b, a]) in out.chunks_exact_mut(4).zip(row) {
                        if a.is_nan() || a <= 0.0 {
                            o.fill(0);
                            continue;
                        }
                        let straight = if a == 1.0 {
                            [r, g, b]
                        } else {
                            [r / a, g / a, b / a]
                        };
                        let e = view::aces2_encoded(Aces2Preset::Sdr100Rec709, straight);
                        let [cr, cg, cb] = e.map(|e| (e * 255.0 + 0.5) as u16);
                        let ca = (a.clamp(0.0, 1.0) * 255.0 + 0.5).floor() as u16;
                        o.copy_from_slice(&[cr, cg, cb, ca]);
                    }
                });
            out
        }
        Encoder::PaletteLut | Encoder::Table4096 => {
            use palette::encoding::{FromLinear, Srgb};
            let table: Vec<u8> = (0..4096)
                .map(|i| {
                    (swatch::colour::srgb_encode(f64::from(i) / 4095.0) * 255.0 + 0.5).floor() as u8
                })
                .collect();
            let mut out = Vec::with_capacity(film.pixels.len() * 4);
            for &[r, g, b, a] in &film.pixels {
                for c in [r, g, b] {
                    let l = if a > 0.0 {
                        (c / a).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let code = match encoder {
                        Encoder::PaletteLut => <Srgb as FromLinear<f32, u8>>::from_linear(l as f32),
                        _ => table[(l * 4095.0).round() as usize],
                    };
                    out.push(u16::from(code));
                }
                out.push((a.clamp(0.0, 1.0) * 255.0 + 0.5).floor() as u16);
            }
            out
        }
    }
}

/// A PNG answer at 8 bits in sRGB with no exposure and the standard view:
/// what `encode_codes` codes.
fn png_8bit_srgb() -> swatch::encode::Encoding {
    swatch::encode::Encoding::Png(PngOptions {
        exposure: 0.0,
        bits: swatch::encode::Bits::Eight,
        space: swatch::encode::PngSpace::Srgb,
        ..PngOptions::default()
    })
}

/// The samples of an 8-bit PNG, read back by the png crate.
fn decode_png_codes(bytes: &[u8]) -> anyhow::Result<Vec<u16>> {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info()?;
    let mut buf = vec![0; reader.output_buffer_size().context("png size")?];
    let frame = reader.next_frame(&mut buf)?;
    anyhow::ensure!(frame.bit_depth == png::BitDepth::Eight, "8-bit PNG");
    Ok(buf[..frame.buffer_size()]
        .iter()
        .map(|&b| u16::from(b))
        .collect())
}

/// Timed rounds per scene: each round runs every variant once, in turn.
const ROUNDS: usize = 21;

/// Median times of `runs`, alternated: a warm-up of each, then [`ROUNDS`]
/// rounds that each run every one once, in turn, so that a drift of the
/// machine's speed falls on every variant alike.
fn alternated_medians(runs: &mut [Box<dyn FnMut() + '_>]) -> Vec<Duration> {
    for run in runs.iter_mut() {
        run();
    }
    let mut times = vec![Vec::with_capacity(ROUNDS); runs.len()];
    for _ in 0..ROUNDS {
        for (run, times) in runs.iter_mut().zip(&mut times) {
            let t = Instant::now();
            run();
            times.push(t.elapsed());
        }
    }
    times
        .into_iter()
        .map(|mut t| {
            t.sort();
            t[t.len() / 2]
        })
        .collect()
}

struct Row {
    scene: String,
    variant: &'static str,
    time_ms: f64,
    max_abs: f64,
    mean_abs: f64,
    code_fraction: f64,
    encoder_code_fraction: f64,
    /// Pixels whose four 8-bit codes are all within one of the 64-ray render's.
    within_one_of_64: f64,
}

fn errors(film: &Film, reference: &Film) -> (f64, f64) {
    let (mut max, mut sum) = (0.0f64, 0.0f64);
    for (a, b) in film.pixels.iter().zip(&reference.pixels) {
        for c in 0..4 {
            let e = (a[c] - b[c]).abs();
            max = max.max(e);
            sum += e;
        }
    }
    (max, sum / (film.pixels.len() * 4) as f64)
}

fn share_within_one(a: &[u16], b: &[u16]) -> f64 {
    let close = a
        .chunks_exact(4)
        .zip(b.chunks_exact(4))
        .filter(|(p, q)| p.iter().zip(q.iter()).all(|(x, y)| x.abs_diff(*y) <= 1))
        .count();
    close as f64 / (a.len() / 4) as f64
}

fn fraction_differing(a: &[u16], b: &[u16]) -> f64 {
    a.iter().zip(b).filter(|(x, y)| x != y).count() as f64 / a.len() as f64
}

fn main() -> anyhow::Result<()> {
    // The repository root: this package lives in tools/speed-accuracy.
    let root = &Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut scenes: Vec<_> = std::fs::read_dir(root.join("fixtures/bench"))?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()?;
    scenes.sort();
    let mut rows = Vec::new();
    for path in &scenes {
        let name = path
            .file_stem()
            .context("stem")?
            .to_string_lossy()
            .into_owned();
        let mut request: serde_json::Value = serde_json::from_slice(&std::fs::read(path)?)?;
        request["width"] = SIZE.into();
        request["height"] = SIZE.into();
        let base: Scene = swatch::scene::parse(&serde_json::to_vec(&request)?)?;
        let reference_of = |shadows: bool| {
            let mut s = base.clone();
            s.samples = Samples::Fixed(256);
            s.shadows = shadows;
            render_with(
                &s,
                &RenderOptions {
                    exact_powers: true,
                    ..RenderOptions::default()
                },
            )
        };
        let references = [reference_of(false)?, reference_of(true)?];
        // The yardstick for adaptive sampling: 64 rays, as rendered.
        let sixty_four = |shadows: bool| {
            let mut s = base.clone();
            s.samples = Samples::Fixed(64);
            s.shadows = shadows;
            render_with(&s, &RenderOptions::default())
        };
        let sixty_four = [sixty_four(false)?, sixty_four(true)?];
        // First every variant's codes and errors, then their times, alternated.
        let variants = variants();
        let mut runs: Vec<Box<dyn FnMut() + '_>> = Vec::new();
        let first_row = rows.len();
        for v in &variants {
            let reference = &references[usize::from(v.shadows)];
            let reference_codes = &encode_codes(reference, v.encoder.reference());
            let sixty_four_codes =
                encode_codes(&sixty_four[usize::from(v.shadows)], v.encoder.reference());
            let mut scene = base.clone();
            scene.samples = v.samples;
            scene.shadows = v.shadows;
            let options = RenderOptions {
                precision: v.precision,
                exact_powers: v.exact_powers,
                ..RenderOptions::default()
            };
            let film = render_with(&scene, &options)?;
            let encoder = v.encoder;
            let codes = match v.job {
                false => {
                    let codes = encode_codes(&film, encoder);
                    runs.push(Box::new(move || {
                        if let Ok(f) = render_with(&scene, &options) {
                            std::hint::black_box(encode_codes(&f, encoder));
                            if matches!(encoder, Encoder::Exact) {
                                // The real pipeline also deflates the codes.
                                let _ = swatch::encode::encode(
                                    &f,
                                    &scene
                                        .output
                                        .encoding(swatch::encode::Format::Png)
                                        .expect("srgb"),
                                );
                            }
                        }
                    }));
                    codes
                }
                true => {
                    let encoding = png_8bit_srgb();
                    let run = move |scene: &Scene| {
                        swatch::job::run(scene, &encoding, &swatch::job::Options::default())
                            .map(|r| r.bytes)
                    };
                    let bytes = run(&scene)?;
                    let codes = decode_png_codes(&bytes)?;
                    anyhow::ensure!(
                        codes == encode_codes(&film, Encoder::Exact),
                        "{name} {}: the job's codes are not the film's",
                        v.name
                    );
                    runs.push(Box::new(move || {
                        std::hint::black_box(run(&scene).ok());
                    }));
                    codes
                }
            };
            let (max_abs, mean_abs) = errors(&film, reference);
            rows.push(Row {
                scene: name.clone(),
                variant: v.name,
                time_ms: f64::NAN,
                max_abs,
                mean_abs,
                code_fraction: fraction_differing(&codes, reference_codes),
                encoder_code_fraction: fraction_differing(
                    &codes,
                    &encode_codes(&film, encoder.reference()),
                ),
                within_one_of_64: share_within_one(&codes, &sixty_four_codes),
            });
        }
        let times = alternated_medians(&mut runs);
        for (row, time) in rows[first_row..].iter_mut().zip(times) {
            row.time_ms = time.as_secs_f64() * 1e3;
            eprintln!(
                "{name:30} {:22} {:8.2} ms  max {:.2e}  mean {:.2e}",
                row.variant, row.time_ms, row.max_abs, row.mean_abs
            );
        }
    }

    let mut csv = String::from("scene,variant,time_ms,max_abs_error,mean_abs_error,code_diff_fraction_vs_reference,code_diff_fraction_vs_exact_encode,pixels_within_one_code_of_64_rays\n");
    for r in &rows {
        writeln!(
            csv,
            "{},{},{:.4},{:.4e},{:.4e},{:.6},{:.6},{:.6}",
            r.scene,
            r.variant,
            r.time_ms,
            r.max_abs,
            r.mean_abs,
            r.code_fraction,
            r.encoder_code_fraction,
            r.within_one_of_64
        )?;
    }
    std::fs::create_dir_all(root.join("docs"))?;
    std::fs::write(root.join("docs/speed-accuracy.csv"), csv)?;

    // One point per variant: mean over the scenes.
    let summary: Vec<Point> = variants()
        .iter()
        .map(|v| {
            let mine: Vec<&Row> = rows.iter().filter(|r| r.variant == v.name).collect();
            let n = mine.len() as f64;
            (
                v.name,
                mine.iter().map(|r| r.time_ms).sum::<f64>() / n,
                mine.iter().map(|r| r.mean_abs).sum::<f64>() / n,
                mine.iter().map(|r| r.code_fraction).sum::<f64>() / n,
            )
        })
        .collect();
    plot(&root.join("docs/speed-accuracy.png"), &summary)?;
    println!(
        "{:<24} {:>10} {:>14} {:>14}",
        "variant", "ms/frame", "mean abs err", "codes differ"
    );
    for (name, t, e, f) in &summary {
        println!("{name:<24} {t:>10.2} {e:>14.3e} {:>13.3}%", f * 100.0);
    }
    println!("wrote docs/speed-accuracy.csv and docs/speed-accuracy.png");
    Ok(())
}

/// One chart point: variant, ms per frame, mean abs error, fraction of codes differing.
type Point<'a> = (&'a str, f64, f64, f64);

fn plot(path: &Path, summary: &[Point]) -> anyhow::Result<()> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| anyhow::anyhow!("the embedded font did not load"))?;
    let (w, h) = (1640u32, 620u32);
    let mut buffer = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        // The legend in a column of its own: inside a panel it hid points.
        let (charts, legend) = root.split_horizontally(w - 240);
        let panels = charts.split_evenly((1, 2));
        let floor = 1e-7;
        let t_min = summary.iter().map(|s| s.1).fold(f64::MAX, f64::min) * 0.7;
        let t_max = summary.iter().map(|s| s.1).fold(0.0, f64::max) * 1.5;
        for (i, panel) in panels.iter().enumerate() {
            let (title, pick): (&str, fn(&Point) -> f64) = if i == 0 {
                ("mean abs linear error vs 256-ray f64 reference", |s| s.2)
            } else {
                ("fraction of 8-bit PNG codes differing", |s| s.3)
            };
            let values: Vec<f64> = summary.iter().map(|s| pick(s).max(floor)).collect();
            let y_min = values.iter().copied().fold(f64::MAX, f64::min) * 0.5;
            let y_max = values.iter().copied().fold(0.0, f64::max) * 2.0;
            let mut chart = ChartBuilder::on(panel)
                .caption(title, ("sans-serif", 20))
                .margin(16)
                .x_label_area_size(44)
                .y_label_area_size(70)
                .build_cartesian_2d((t_min..t_max).log_scale(), (y_min..y_max).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("time per 256² frame, render + PNG (ms, median, log)")
                .y_desc(if i == 0 {
                    "mean abs error (log)"
                } else {
                    "fraction of codes (log)"
                })
                .x_labels(8)
                .y_labels(8)
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .light_line_style(WHITE)
                .label_style(("sans-serif", 14))
                .draw()?;
            for (k, (s, &y)) in summary.iter().zip(&values).enumerate() {
                let colour = Palette99::pick(k).mix(0.95);
                chart.draw_series(std::iter::once(Circle::new((s.1, y), 7, colour.filled())))?;
            }
        }
        for (k, s) in summary.iter().enumerate() {
            let colour = Palette99::pick(k).mix(0.95);
            let y = 60 + 24 * k as i32;
            legend.draw(&Circle::new((16, y), 6, colour.filled()))?;
            legend.draw(&Text::new(s.0, (30, y - 8), ("sans-serif", 14)))?;
        }
        root.present()?;
    }
    let file = std::fs::File::create(path)?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    encoder.write_header()?.write_image_data(&buffer)?;
    Ok(())
}
