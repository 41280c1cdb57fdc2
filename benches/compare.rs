//! What a Delta E comparison (contract 8.1) costs: `cargo bench --bench compare`.
//!
//! Every table alternates its variants round by round (drift and noise fall
//! on all of them alike) and gives medians and the ratio to its first row:
//!
//! 1. the CLI, a process per run: `swatch render` of the 512² glossy preview
//!    against `swatch compare` of it and a changed material (requests);
//! 2. HTTP on loopback (`swatch serve` on a free port): `POST /v1/render` of
//!    the preview against `POST /v1/compare` of the pair;
//! 3. PNG files at 1024²: `swatch render` of one preview against `swatch
//!    compare a.png b.png` of two that differ in every pixel (opaque, the
//!    exposure changed);
//! 4. in this process: decoding two identical 1024² PNGs against comparing
//!    them (decode included).
//!
//! CLI and HTTP rows need the release binary (`cargo build --release`); they
//! are skipped without it. `cargo bench --bench compare -- ROUNDS` sets the
//! rounds (default 21).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use swatch::encode::png::read_png;
use swatch::job::compare::{compare_codes, Tolerance};

fn median(mut times: Vec<Duration>) -> f64 {
    times.sort();
    times[times.len() / 2].as_secs_f64() * 1e3
}

fn table(title: &str, names: &[&str], times: &[Vec<Duration>]) {
    println!("\n{title}");
    println!("| variant | median ms | / first |");
    println!("|---|---|---|");
    let base = median(times[0].clone());
    for (name, t) in names.iter().zip(times) {
        let m = median(t.clone());
        println!("| {name} | {m:.2} | {:.2} |", m / base);
    }
}

/// Runs each of `variants` once a round, in turn, `rounds` times (after one
/// warm-up round).
fn alternate(rounds: usize, variants: &mut [Box<dyn FnMut() + '_>]) -> Vec<Vec<Duration>> {
    let mut times = vec![Vec::new(); variants.len()];
    for round in 0..=rounds {
        for (i, run) in variants.iter_mut().enumerate() {
            let start = Instant::now();
            run();
            if round > 0 {
                times[i].push(start.elapsed());
            }
        }
    }
    times
}

fn preview(size: u32, changes: serde_json::Value) -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/bench/glossy_sphere_floor_4_lights.json");
    let mut request: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).expect("bench fixture")).expect("json");
    request["width"] = size.into();
    request["height"] = size.into();
    if let (Some(request), Some(changes)) = (request.as_object_mut(), changes.as_object()) {
        for (k, v) in changes {
            request.insert(k.clone(), v.clone());
        }
    }
    request
}

fn run(binary: &Path, args: &[&Path]) {
    let status = Command::new(binary)
        .args(args)
        .stdout(Stdio::null())
        .status()
        .expect("run swatch");
    // compare exits 1 for a difference over the tolerance: still a comparison.
    assert!(matches!(status.code(), Some(0 | 1)), "{args:?}: {status}");
}

/// One POST on a fresh connection, its body read to the end.
fn post(port: u16, path: &str, body: &str) {
    let mut stream = std::net::TcpStream::connect(("127.0.0.1", port)).expect("connect");
    write!(
        stream,
        "POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .expect("send");
    let mut reply = Vec::new();
    stream.read_to_end(&mut reply).expect("read");
    assert!(
        reply.starts_with(b"HTTP/1.1 200"),
        "{}",
        String::from_utf8_lossy(&reply[..reply.len().min(300)])
    );
}

fn main() {
    let rounds: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(21);
    let dir = std::env::temp_dir().join(format!("swatch-bench-compare-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let binary = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/release/swatch");
    let a = preview(512, serde_json::json!({}));
    let b = preview(
        512,
        serde_json::json!({ "material": { "kd": [0.7, 0.25, 0.1], "ns": 24 } }),
    );
    let (a_json, b_json) = (dir.join("a.json"), dir.join("b.json"));
    std::fs::write(&a_json, a.to_string()).unwrap();
    std::fs::write(&b_json, b.to_string()).unwrap();
    let out = dir.join("out.png");
    if binary.exists() {
        let times = alternate(
            rounds,
            &mut [
                Box::new(|| run(&binary, &["render".as_ref(), &a_json, "-o".as_ref(), &out])),
                Box::new(|| run(&binary, &["compare".as_ref(), &a_json, &b_json])),
            ],
        );
        table(
            "CLI, 512² requests",
            &["swatch render a.json", "swatch compare a.json b.json"],
            &times,
        );
        http(&binary, rounds, &a, &b);
        pngs(&binary, rounds, &dir);
    } else {
        println!("(no target/release/swatch: the CLI and HTTP tables are skipped)");
    }
    in_process(rounds, &a, &b);
    decode(rounds, &dir);
    let _ = std::fs::remove_dir_all(&dir);
}

fn http(binary: &Path, rounds: usize, a: &serde_json::Value, b: &serde_json::Value) {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut server = Command::new(binary)
        .args(["serve", "--addr", &format!("127.0.0.1:{port}")])
        .stderr(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .expect("swatch serve");
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        std::thread::sleep(Duration::from_millis(20));
    }
    let render = a.to_string();
    let pair = serde_json::json!({ "a": a, "b": b }).to_string();
    let times = alternate(
        rounds,
        &mut [
            Box::new(|| post(port, "/v1/render", &render)),
            Box::new(|| post(port, "/v1/compare", &pair)),
        ],
    );
    let _ = server.kill();
    let _ = server.wait();
    table(
        "HTTP on loopback, 512² requests",
        &["POST /v1/render", "POST /v1/compare"],
        &times,
    );
}

fn pngs(binary: &Path, rounds: usize, dir: &Path) {
    let opaque = serde_json::json!({ "background": [0.2, 0.2, 0.25] });
    let a = preview(1024, opaque.clone());
    let mut b = preview(1024, opaque);
    b["output"] = serde_json::json!({ "exposure": 0.25 });
    let (a_json, a_png, b_png) = (
        dir.join("a1024.json"),
        dir.join("a1024.png"),
        dir.join("b1024.png"),
    );
    std::fs::write(&a_json, a.to_string()).unwrap();
    let b_json = dir.join("b1024.json");
    std::fs::write(&b_json, b.to_string()).unwrap();
    run(binary, &["render".as_ref(), &a_json, "-o".as_ref(), &a_png]);
    run(binary, &["render".as_ref(), &b_json, "-o".as_ref(), &b_png]);
    let (ca, cb) = (
        read_png(&std::fs::read(&a_png).unwrap(), 8192).unwrap(),
        read_png(&std::fs::read(&b_png).unwrap(), 8192).unwrap(),
    );
    let differing = ca.rgba.iter().zip(&cb.rgba).filter(|(x, y)| x != y).count();
    println!(
        "\n1024² PNGs: {differing} of {} pixels differ",
        ca.rgba.len()
    );
    let out = dir.join("render1024.png");
    let times = alternate(
        rounds,
        &mut [
            Box::new(|| run(binary, &["render".as_ref(), &a_json, "-o".as_ref(), &out])),
            Box::new(|| run(binary, &["compare".as_ref(), &a_png, &b_png])),
            Box::new(|| run(binary, &["compare".as_ref(), &a_png, &a_png])),
        ],
    );
    table(
        "CLI, 1024²",
        &[
            "swatch render a.json",
            "swatch compare a.png b.png (every pixel differs)",
            "swatch compare a.png a.png",
        ],
        &times,
    );
}

/// The comparison's parts in this process: one render (as `POST
/// /v1/render` makes it), one side's codes, the comparison of two sides'
/// codes, and the whole job.
fn in_process(rounds: usize, a: &serde_json::Value, b: &serde_json::Value) {
    use swatch::job::{self, compare};
    let options = job::Options::default();
    let scene = swatch::scene::parse(a.to_string().as_bytes()).unwrap();
    let encoding = scene.output.encoding(swatch::encode::Format::Png).unwrap();
    let pair = serde_json::json!({ "a": a, "b": b }).to_string();
    let comparison =
        swatch::scene::parse_compare(pair.as_bytes(), &swatch::scene::Limits::default()).unwrap();
    let (ca, cb) = (
        compare::render_codes(&comparison.a, &options).unwrap(),
        compare::render_codes(&comparison.b, &options).unwrap(),
    );
    let times = alternate(
        rounds,
        &mut [
            Box::new(|| {
                std::hint::black_box(job::run(&scene, &encoding, &options).unwrap());
            }),
            Box::new(|| {
                std::hint::black_box(compare::render_codes(&comparison.a, &options).unwrap());
            }),
            Box::new(|| {
                std::hint::black_box(compare_codes(&ca, &cb, Tolerance::default()).unwrap());
            }),
            Box::new(|| {
                let answer = compare::CompareAnswer::Summary;
                std::hint::black_box(compare::run_compare(&comparison, answer, &options).unwrap());
            }),
        ],
    );
    table(
        "In process, 512² requests",
        &[
            "job::run of a (render + PNG)",
            "render_codes of a",
            "compare_codes of a and b",
            "run_compare (both renders, the summary)",
        ],
        &times,
    );
}

fn decode(rounds: usize, dir: &Path) {
    let path = dir.join("a1024.png");
    let Ok(file) = std::fs::read(&path) else {
        return;
    };
    let times = alternate(
        rounds,
        &mut [
            Box::new(|| {
                std::hint::black_box((
                    read_png(&file, 8192).unwrap(),
                    read_png(&file, 8192).unwrap(),
                ));
            }),
            Box::new(|| {
                let (a, b) = (
                    read_png(&file, 8192).unwrap(),
                    read_png(&file, 8192).unwrap(),
                );
                std::hint::black_box(compare_codes(&a, &b, Tolerance::default()).unwrap());
            }),
        ],
    );
    table(
        "In process, two identical 1024² PNGs",
        &["decode both", "decode both and compare"],
        &times,
    );
}
