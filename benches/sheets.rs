//! Contact sheets and turntables against the renders they are made of:
//! `cargo bench --bench sheets` (contract 7.3 and 7.4).
//!
//! Prints one table of medians over alternated runs (each round times every
//! variant once, in turn, so drift and noise fall on all of them alike):
//!
//! - a sheet of n cells (`run_sheet`) against the n single renders of the
//!   same cells one after another in this process (`job::run`, PNG bytes
//!   each) and against `render-many` of the same n requests (the batch
//!   library, files written to a temporary directory, `--force`);
//! - a turntable of 36 frames against 36 times its still (render and
//!   encode, `job::run`).
//!
//! `cargo bench --bench sheets -- ROUNDS` sets the rounds (default 15).

use std::hint::black_box;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use swatch::encode::Format;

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

/// n cells of `size`²: the four shapes, a floor, a sweep of ns and kd.
fn cells(n: usize, size: u32) -> (Value, Vec<Value>) {
    let base = json!({ "width": size, "height": size, "floor": true, "lights": "studio" });
    let patches: Vec<Value> = (0..n)
        .map(|i| {
            let geometry = ["sphere", "cube", "cylinder", "torus"][i % 4];
            json!({
                "geometry": geometry,
                "material": { "ns": 2 + 8 * i, "kd": [0.2 + 0.05 * (i % 10) as f64, 0.3, 0.5] }
            })
        })
        .collect();
    let sheet = json!({ "base": base, "cells": patches, "gap": 4 });
    let singles = patches
        .iter()
        .map(|p| {
            let mut request = base.clone();
            for (k, v) in p.as_object().expect("patch") {
                request[k] = v.clone();
            }
            request
        })
        .collect();
    (sheet, singles)
}

fn run(scene: &swatch::scene::Scene) -> usize {
    let encoding = scene.output.encoding(Format::Png).expect("png");
    swatch::job::run(scene, &encoding, &swatch::job::Options::default())
        .expect("renders")
        .bytes
        .len()
}

fn main() {
    let rounds: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(15);
    let dir = std::env::temp_dir().join(format!("swatch-bench-sheets-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    println!(
        "{:<44} {:>10} {:>12} {:>14} {:>10} {:>10}",
        "case", "sheet ms", "singles ms", "render-many ms", "vs singles", "vs many"
    );
    for (n, size) in [(16, 256), (64, 128), (256, 64)] {
        let (sheet_json, singles) = cells(n, size);
        let sheet = swatch::scene::parse_sheet(
            sheet_json.to_string().as_bytes(),
            &swatch::scene::Limits::default(),
        )
        .expect("valid sheet");
        let encoding = sheet.first().output.encoding(Format::Png).expect("png");
        let scenes: Vec<_> = singles
            .iter()
            .map(|r| swatch::scene::parse(r.to_string().as_bytes()).expect("valid"))
            .collect();
        let items: Vec<swatch::batch::Item> = singles
            .iter()
            .enumerate()
            .map(|(i, r)| swatch::batch::Item {
                name: format!("cell-{i:03}"),
                body: r.to_string().into_bytes(),
                source: format!("cell {i}"),
                defect: None,
            })
            .collect();
        let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
        for round in 0..=rounds {
            let sheet_time = timed(|| {
                black_box(
                    swatch::job::run_sheet(&sheet, &encoding, &swatch::job::Options::default())
                        .expect("renders"),
                );
            });
            let singles_time = timed(|| {
                for scene in &scenes {
                    black_box(run(scene));
                }
            });
            let many_time = timed(|| {
                let summary = swatch::batch::render_many(&items, &dir, true, None, &|_, _, _| {});
                assert_eq!(summary.rendered, n);
            });
            // Round 0 warms the pool, the tables and the page cache.
            if round > 0 {
                a.push(sheet_time);
                b.push(singles_time);
                c.push(many_time);
            }
        }
        let (a, b, c) = (median(a), median(b), median(c));
        println!(
            "{:<44} {:>10.2} {:>12.2} {:>14.2} {:>10.3} {:>10.3}",
            format!("sheet of {n} cells of {size}² (PNG)"),
            ms(a),
            ms(b),
            ms(c),
            a.as_secs_f64() / b.as_secs_f64(),
            a.as_secs_f64() / c.as_secs_f64()
        );
    }
    println!();
    println!(
        "{:<44} {:>10} {:>12} {:>14} {:>10}",
        "case", "APNG ms", "still ms", "36 x still ms", "ratio"
    );
    for (frames, size, samples) in [(36, 256, json!(1)), (36, 256, json!("auto"))] {
        let still = json!({ "width": size, "height": size, "floor": true, "samples": samples });
        let mut animated = still.clone();
        animated["output"] = json!({ "frames": frames });
        let still = swatch::scene::parse(still.to_string().as_bytes()).expect("valid");
        let animated = swatch::scene::parse(animated.to_string().as_bytes()).expect("valid");
        let (mut a, mut s) = (Vec::new(), Vec::new());
        for round in 0..=rounds {
            let apng = timed(|| {
                black_box(run(&animated));
            });
            let one = timed(|| {
                black_box(run(&still));
            });
            if round > 0 {
                a.push(apng);
                s.push(one);
            }
        }
        let (a, s) = (median(a), median(s));
        println!(
            "{:<44} {:>10.2} {:>12.3} {:>14.2} {:>10.3}",
            format!("turntable {frames} x {size}², samples {samples}"),
            ms(a),
            ms(s),
            ms(s) * f64::from(frames),
            a.as_secs_f64() / (s.as_secs_f64() * f64::from(frames))
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
