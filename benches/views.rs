//! What a display view (contract 7.1) costs: `cargo bench --bench views`.
//!
//! The 512² glossy preview (`fixtures/bench/glossy_sphere_floor_4_lights`)
//! with each view, timed three ways, every way over alternated rounds (each
//! round times every variant once, in turn, so drift and noise fall on all of
//! them alike), medians and the ratio to `standard`:
//!
//! - the whole CLI: `target/release/swatch render` of the request to a file,
//!   a process per run (skipped when the release binary is not built);
//! - the job in this process (`job::run`: render and encode to PNG bytes);
//! - the encode alone, the film already rendered (`encode_png`).
//!
//! `cargo bench --bench views -- ROUNDS` sets the rounds (default 31).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use swatch::encode::{encode_png, Encoding, Format};

const VIEWS: [&str; 4] = ["standard", "pbr-neutral", "aces-2.0", "false-colour"];

fn median(mut times: Vec<Duration>) -> Duration {
    times.sort();
    times[times.len() / 2]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn timed(f: impl FnOnce()) -> Duration {
    let t = Instant::now();
    f();
    t.elapsed()
}

fn request(view: &str, space: &str) -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/bench/glossy_sphere_floor_4_lights.json");
    let mut request: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).expect("bench fixture")).expect("json");
    request["width"] = 512.into();
    request["height"] = 512.into();
    request["output"] = serde_json::json!({ "view": view, "space": space });
    request
}

fn table(title: &str, names: &[String], times: &[Vec<Duration>]) {
    println!("\n{title}");
    println!("| variant | median ms | / standard |");
    println!("|---|---|---|");
    let base = ms(median(times[0].clone()));
    for (name, t) in names.iter().zip(times) {
        let m = ms(median(t.clone()));
        println!("| {name} | {m:.2} | {:.3} |", m / base);
    }
}

fn main() {
    let rounds: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(31);
    for space in ["srgb", "display-p3", "rec2100-pq"] {
        let views: Vec<&str> = VIEWS
            .iter()
            .copied()
            .filter(|v| *v != "false-colour" || space == "srgb")
            .collect();
        let names: Vec<String> = views.iter().map(|v| format!("{v} {space}")).collect();
        let scenes: Vec<_> = views
            .iter()
            .map(|v| {
                let body = serde_json::to_vec(&request(v, space)).expect("json");
                swatch::scene::parse(&body).expect("valid")
            })
            .collect();
        let encodings: Vec<Encoding> = scenes
            .iter()
            .map(|s| s.output.encoding(Format::Png).expect("png"))
            .collect();

        // The whole CLI, a process per run.
        let binary = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/release/swatch");
        if binary.exists() {
            let dir = std::env::temp_dir().join(format!("swatch-views-{}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("temp dir");
            let files: Vec<PathBuf> = views
                .iter()
                .map(|v| {
                    let path = dir.join(format!("{v}-{space}.json"));
                    std::fs::write(&path, serde_json::to_vec(&request(v, space)).expect("json"))
                        .expect("write");
                    path
                })
                .collect();
            let mut times = vec![Vec::new(); views.len()];
            for _ in 0..rounds {
                for (i, file) in files.iter().enumerate() {
                    let out = dir.join("out.png");
                    times[i].push(timed(|| {
                        let status = std::process::Command::new(&binary)
                            .arg("render")
                            .arg(file)
                            .arg("-o")
                            .arg(&out)
                            .status()
                            .expect("run swatch");
                        assert!(status.success());
                    }));
                }
            }
            std::fs::remove_dir_all(&dir).ok();
            table(
                &format!("whole CLI, 512² glossy preview, {space} ({rounds} alternated rounds)"),
                &names,
                &times,
            );
        }

        // The job in this process.
        let mut times = vec![Vec::new(); views.len()];
        for (scene, encoding) in scenes.iter().zip(&encodings) {
            drop(black_box(swatch::job::run(
                scene,
                encoding,
                &Default::default(),
            )));
        }
        for _ in 0..rounds {
            for (i, (scene, encoding)) in scenes.iter().zip(&encodings).enumerate() {
                times[i].push(timed(|| {
                    drop(black_box(
                        swatch::job::run(scene, encoding, &Default::default()).ok(),
                    ))
                }));
            }
        }
        table(
            &format!("job::run (render + PNG), {space} ({rounds} alternated rounds)"),
            &names,
            &times,
        );

        // The encode alone.
        let film = swatch::render::render(&scenes[0]).expect("film");
        let mut times = vec![Vec::new(); views.len()];
        for _ in 0..rounds {
            for (i, encoding) in encodings.iter().enumerate() {
                let Encoding::Png(options) = encoding else {
                    continue;
                };
                times[i].push(timed(|| drop(black_box(encode_png(&film, options).ok()))));
            }
        }
        table(
            &format!("encode_png alone (film rendered), {space} ({rounds} alternated rounds)"),
            &names,
            &times,
        );
    }
}
