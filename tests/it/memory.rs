//! `job::estimated_peak_bytes`, the memory the service reserves per request,
//! against the peak resident memory (`ru_maxrss` from `wait4`) of the CLI
//! rendering the same request: the estimate must cover what a job really
//! holds, and not overstate it so far that the budget admits too little.

use std::path::Path;
use std::process::{Command, Stdio};

use swatch::encode::Format;

/// What the process holds before any job: the binary, the allocator, rayon's
/// threads (measured: ~5 MiB; the slack also covers allocator rounding).
const BASELINE: u64 = 24 << 20;

/// Peak RSS in bytes of `swatch render request -o out`, measured by a fresh
/// process of this test binary ([`peak_rss_of_one_render`]). Not by this
/// one: a child started with vfork (as `Command` does) takes its parent's
/// high-water mark into its own `ru_maxrss` when it execs (Linux records the
/// old address space's peak), and this process's peak is whatever the tests
/// running beside this one have held (measured: 311 MB for a 9 MB render).
fn peak_rss(request: &Path, out: &Path) -> u64 {
    peak_rss_of("render", request, out)
}

/// [`peak_rss`] of `swatch <command> request -o out` (`render` or `sheet`),
/// or with `job` of `job::run` in a fresh process (nothing written).
fn peak_rss_of(command: &str, request: &Path, out: &Path) -> u64 {
    let exe = std::env::current_exe().expect("the test binary");
    let output = Command::new(exe)
        .args(["--exact", "memory::peak_rss_of_one_render", "--ignored"])
        .args(["--nocapture", "--test-threads=1"])
        .env(
            PEAK_OF,
            format!("{command}\n{}\n{}", request.display(), out.display()),
        )
        .output()
        .expect("run the helper");
    let stdout = String::from_utf8_lossy(&output.stdout);
    stdout
        .lines()
        // The harness may print the test's name on the same line first.
        .find_map(|line| line.split("peak_rss=").nth(1))
        .and_then(|n| n.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("the helper printed no peak: {stdout}"))
}

/// The variable that hands [`peak_rss_of_one_render`] its request and output.
const PEAK_OF: &str = "SWATCH_TEST_PEAK_RSS_OF";

/// [`peak_rss`]'s fresh process: renders once and prints `peak_rss=BYTES`.
#[test]
#[ignore = "a helper that peak_rss runs in a fresh process of this binary"]
fn peak_rss_of_one_render() {
    let Ok(paths) = std::env::var(PEAK_OF) else {
        eprintln!("a helper of peak_rss: {PEAK_OF} names its request and output");
        return;
    };
    let mut lines = paths.lines();
    let (Some(command), Some(request), Some(out)) = (lines.next(), lines.next(), lines.next())
    else {
        panic!("{PEAK_OF} must be the command, request and output, a line each");
    };
    let peak = if command == "job" {
        job_peak_rss(Path::new(request), Path::new(out))
    } else {
        wait4_peak_rss(command, Path::new(request), Path::new(out))
    };
    println!("peak_rss={peak}");
}

/// Peak RSS in bytes of this (fresh) process after `job::run` of `request`
/// as `out`'s format: the service's job, which answers with the file's
/// bytes in memory (the CLI streams an EXR into its file instead).
fn job_peak_rss(request: &Path, out: &Path) -> u64 {
    let body = std::fs::read(request).expect("request");
    let scene = swatch::scene::parse(&body).expect("valid");
    let ext = out.extension().and_then(|e| e.to_str()).expect("extension");
    let format = Format::from_extension(ext).expect("format");
    let encoding = scene.output.encoding(format).expect("encoding");
    let rendered =
        swatch::job::run(&scene, &encoding, &swatch::job::Options::default()).expect("renders");
    std::hint::black_box(&rendered.bytes);
    // VmHWM, not getrusage's ru_maxrss: a process spawned with vfork (as
    // posix_spawn does) inherits at exec the high-water mark of its
    // parent's memory, and the parent is this test binary running the
    // other tests (seen as 163 MiB for a default PNG in a full run).
    // VmHWM belongs to the address space exec made. Linux gives it in kB.
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let kib: u64 = status
        .lines()
        .find_map(|line| line.strip_prefix("VmHWM:"))
        .and_then(|rest| rest.split_whitespace().next()?.parse().ok())
        .expect("a VmHWM line");
    kib * 1024
}

/// Peak RSS in bytes of `swatch <command> request -o out`, a child of this process.
// The child is reaped by `wait4`, which `Child::wait` cannot stand in for
// (it gives no rusage).
#[allow(clippy::zombie_processes)]
fn wait4_peak_rss(command: &str, request: &Path, out: &Path) -> u64 {
    let child = Command::new(env!("CARGO_BIN_EXE_swatch"))
        .arg(command)
        .arg(request)
        .arg("-o")
        .arg(out)
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn swatch");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: plain syscall with valid out-pointers; `usage` is zeroable POD.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let waited = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(waited, pid, "wait4");
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "swatch failed"
    );
    // Linux reports ru_maxrss in KiB.
    usage.ru_maxrss as u64 * 1024
}

#[test]
fn the_estimate_covers_the_measured_peak_and_does_not_overstate_it() {
    let dir = std::env::temp_dir().join(format!("swatch-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cases = [
        ("png", r#"{}"#),
        ("png", r#"{"output":{"bits":16}}"#),
        ("png", r#"{"samples":"auto"}"#),
        ("exr", r#"{}"#),
        (
            "exr",
            r#"{"output":{"precision":"half","compression":"zip"}}"#,
        ),
        ("exr", r#"{"output":{"compression":"piz"}}"#),
        ("exr", r#"{"samples":"auto"}"#),
        (
            "exr",
            r#"{"output":{"layers":["ambient","diffuse","specular","normal","depth"]}}"#,
        ),
    ];
    println!(
        "{:<4} {:<70} {:>10} {:>10} {:>6}",
        "fmt", "request", "peak MiB", "est MiB", "ratio"
    );
    for (i, (ext, extra)) in cases.iter().enumerate() {
        let mut request: serde_json::Value = serde_json::from_str(extra).expect("json");
        request["width"] = 1536.into();
        request["height"] = 1536.into();
        request["floor"] = true.into();
        let body = serde_json::to_vec(&request).expect("json");
        let path = dir.join(format!("{i}.json"));
        std::fs::write(&path, &body).expect("write");
        let scene = swatch::scene::parse(&body).expect("valid");
        let format = Format::from_extension(ext).expect("format");
        let encoding = scene.output.encoding(format).expect("encoding");
        let estimate = swatch::job::estimated_peak_bytes(&scene, &encoding);
        // The service's job (the file in memory), as the estimate is for it.
        let peak = peak_rss_of("job", &path, &dir.join(format!("{i}.{ext}")));
        let mib = |b: u64| b as f64 / f64::from(1 << 20);
        println!(
            "{ext:<4} {extra:<70} {:>10.1} {:>10.1} {:>6.2}",
            mib(peak),
            mib(estimate),
            estimate as f64 / peak as f64
        );
        assert!(
            peak <= estimate + BASELINE,
            "{extra}: peak {peak} over estimate {estimate}"
        );
        // A PNG's bound is its incompressible case (zlib and file both
        // about the samples' size: the stored fallback), which a smooth
        // render never reaches: the default 8-bit one compresses ~8 x, so
        // its peak is under half its bound. Three times, not twice, for PNGs.
        let over = if *ext == "png" { 3 } else { 2 };
        assert!(
            estimate <= over * peak,
            "{extra}: estimate {estimate} over {over} x the peak {peak}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Contract 7.3's streaming: a 16 x 16 sheet of 256² cells (a 4216² PNG)
/// holds the file and a row or two of cells, never the 256 cells: the
/// process peaks under 1.2 x the sheet's file plus one row of the cells'
/// f64 films (16 x 256² x 32 bytes, 32 MiB), with the process itself in it.
/// And the service's estimate of sheets and turntables covers their peaks.
#[test]
fn a_sheet_of_256_cells_peaks_near_its_file_and_estimates_cover_the_peaks() {
    let dir = std::env::temp_dir().join(format!("swatch-memory-sheet-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cells: Vec<serde_json::Value> = (0..256)
        .map(|i| {
            let geometry = ["sphere", "cube", "cylinder", "torus"][i % 4];
            serde_json::json!({ "geometry": geometry, "material": { "ns": 1 + i * 4 } })
        })
        .collect();
    let sheet = serde_json::json!({
        "base": { "width": 256, "height": 256, "floor": true },
        "cells": cells, "columns": 16
    });
    let request = dir.join("sheet.json");
    std::fs::write(&request, sheet.to_string()).expect("write");
    let out = dir.join("sheet.png");
    let peak = peak_rss_of("sheet", &request, &out);
    let file = std::fs::metadata(&out).expect("written").len();
    let row_films: u64 = 16 * 256 * 256 * 32;
    let bound = file as f64 * 1.2 + row_films as f64;
    let mib = |b: f64| b / f64::from(1 << 20);
    let parsed = swatch::scene::parse_sheet(sheet.to_string().as_bytes(), &Default::default())
        .expect("valid");
    let encoding = parsed.first().output.encoding(Format::Png).expect("png");
    let estimate = swatch::job::estimated_sheet_peak_bytes(&parsed, &encoding);
    println!(
        "16 x 16 sheet of 256² cells ({} x {} PNG): file {:.1} MiB, peak {:.1} MiB, bound (1.2 x file + a row of films) {:.1} MiB, estimate {:.1} MiB",
        parsed.width(),
        parsed.height(),
        mib(file as f64),
        mib(peak as f64),
        mib(bound),
        mib(estimate as f64)
    );
    assert!((peak as f64) < bound, "peak {peak} over {bound}");
    assert!(
        peak <= estimate + BASELINE,
        "peak {peak} over the estimate {estimate}"
    );
    // An EXR sheet and two turntables against their estimates.
    let small_sheet = serde_json::json!({
        "base": { "width": 384, "height": 384, "floor": true, "output": { "layers": ["depth", "normal"] } },
        "sweep": { "field": "material.ns", "values": [1, 4, 16, 64, 256, 1024, 4096, 16384, 65536] }
    });
    // 24 frames, and 12 at "auto" (64 rays a pixel: 24 would be over the
    // CLI's ray budget).
    let turntable = |extra: serde_json::Value| {
        let mut request = serde_json::json!({ "width": 512, "height": 384, "floor": true, "output": { "frames": 24 } });
        if let Some(samples) = extra.get("samples") {
            request["samples"] = samples.clone();
            request["output"]["frames"] = 12.into();
        }
        request
    };
    for (command, ext, body) in [
        ("sheet", "exr", small_sheet),
        ("render", "png", turntable(serde_json::json!({}))),
        (
            "render",
            "png",
            turntable(serde_json::json!({ "samples": "auto" })),
        ),
    ] {
        let request = dir.join(format!("{command}-{ext}.json"));
        std::fs::write(&request, body.to_string()).expect("write");
        let peak = peak_rss_of(command, &request, &dir.join(format!("{command}.{ext}")));
        let format = Format::from_extension(ext).expect("format");
        let estimate = if command == "sheet" {
            let parsed =
                swatch::scene::parse_sheet(body.to_string().as_bytes(), &Default::default())
                    .expect("valid");
            let encoding = parsed.first().output.encoding(format).expect("encoding");
            swatch::job::estimated_sheet_peak_bytes(&parsed, &encoding)
        } else {
            let scene = swatch::scene::parse(body.to_string().as_bytes()).expect("valid");
            let encoding = scene.output.encoding(format).expect("encoding");
            swatch::job::estimated_peak_bytes(&scene, &encoding)
        };
        println!(
            "{command} {ext} {body}: peak {:.1} MiB, estimate {:.1} MiB",
            mib(peak as f64),
            mib(estimate as f64)
        );
        assert!(
            peak <= estimate + BASELINE,
            "{body}: peak {peak} over {estimate}"
        );
        assert!(
            estimate <= 6 * peak,
            "{body}: estimate {estimate} over 6 x the peak {peak}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The CLI's bound: one 4096² f32 EXR (268 MB) is rendered a band at a time
/// and each band's blocks go straight into the output's temporary file, so
/// the process holds two bands and never the file: it peaks under 64 MiB
/// (about 24 MiB measured; 1.04 x the file when the file was built in
/// memory first, 3.4 x with a whole f64 film and a copy of the samples).
#[test]
fn a_4096_square_exr_never_holds_its_file() {
    let dir = std::env::temp_dir().join(format!("swatch-memory-big-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let request = dir.join("big.json");
    std::fs::write(&request, r#"{"width":4096,"height":4096,"floor":true}"#).expect("write");
    let out = dir.join("big.exr");
    let peak = peak_rss(&request, &out);
    let file = std::fs::metadata(&out).expect("written").len();
    let _ = std::fs::remove_dir_all(&dir);
    let bound = f64::from(64 << 20);
    let mib = |b: f64| b / f64::from(1 << 20);
    println!(
        "4096² f32 EXR: file {:.1} MiB, peak {:.1} MiB ({:.3} x the file), bound {:.1} MiB",
        mib(file as f64),
        mib(peak as f64),
        peak as f64 / file as f64,
        mib(bound)
    );
    // The samples, 16 bytes of offset and block header per line, a header.
    let pixels_and_blocks = 4096 * 4096 * 16 + 4096 * 16;
    assert!(
        (pixels_and_blocks..pixels_and_blocks + 4096).contains(&file),
        "{file}"
    );
    assert!((peak as f64) < bound, "peak {peak} over {bound}");
}

/// The server's peak resident memory so far (`VmHWM`), bytes.
fn vm_hwm(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("status");
    let kib: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmHWM");
    kib * 1024
}

/// One POST over a plain socket: the status, the Retry-After header, and the
/// body's length (read and dropped as it arrives, so the client holds none).
fn post(addr: &str, body: &str) -> (u16, Option<String>, u64) {
    use std::io::{BufRead, BufReader, Read, Write};
    let mut stream = std::net::TcpStream::connect(addr).expect("connect");
    write!(
        stream,
        "POST /v1/render HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .expect("write");
    let mut reader = BufReader::new(stream);
    let mut line = String::new();
    reader.read_line(&mut line).expect("status line");
    let status = line
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let (mut retry, mut length) = (None, 0u64);
    loop {
        line.clear();
        reader.read_line(&mut line).expect("header");
        let header = line.trim_end();
        if header.is_empty() {
            break;
        }
        let lower = header.to_ascii_lowercase();
        if let Some(v) = lower.strip_prefix("retry-after:") {
            retry = Some(v.trim().to_owned());
        }
        if let Some(v) = lower.strip_prefix("content-length:") {
            length = v.trim().parse().unwrap_or(0);
        }
    }
    let read =
        std::io::copy(&mut reader.by_ref().take(length), &mut std::io::sink()).expect("body");
    assert_eq!(read, length, "a truncated answer");
    (status, retry, read)
}

/// Issue 11's bound: with a 1 GiB budget and two render slots, six 4096² f32
/// EXR requests at once all end as whole files or 503 + Retry-After, an 8192²
/// one is 413, and the server's peak RSS stays under 1.25 GiB.
#[test]
fn six_large_exr_requests_stay_inside_the_memory_budget() {
    let port = 18_300 + (std::process::id() % 500) as u16;
    let addr = format!("127.0.0.1:{port}");
    let mut server = Command::new(env!("CARGO_BIN_EXE_swatch"))
        .args([
            "serve",
            "--addr",
            &addr,
            "--max-memory",
            "1GiB",
            "--concurrency",
            "2",
        ])
        .args(["--max-dimension", "8192", "--timeout-ms", "20000"])
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn the server");
    let started = std::time::Instant::now();
    while std::net::TcpStream::connect(&addr).is_err() {
        assert!(started.elapsed().as_secs() < 10, "the server did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let big = r#"{"width": 4096, "height": 4096, "output": {"format": "exr"}}"#;
    let replies: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..6).map(|_| s.spawn(|| post(&addr, big))).collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("client"))
            .collect()
    });
    let too_big = post(
        &addr,
        r#"{"width": 8192, "height": 8192, "output": {"format": "exr"}}"#,
    );
    let peak = vm_hwm(server.id());
    let _ = server.kill();
    let _ = server.wait();
    // The samples (RGBA f32) plus the header, offset table and chunk headers.
    let samples: u64 = 4096 * 4096 * 16;
    let mut whole = 0;
    for (status, retry, length) in &replies {
        match status {
            200 => {
                assert!(
                    *length > samples && *length < samples + (1 << 20),
                    "{length}"
                );
                whole += 1;
            }
            503 => assert_eq!(retry.as_deref(), Some("1")),
            other => panic!("a 4096² EXR answered {other}"),
        }
    }
    assert_eq!(too_big.0, 413, "an 8192² EXR is over any 1 GiB budget");
    println!(
        "six 4096² f32 EXR at once, 1 GiB budget: {whole} whole files, {} x 503; 8192²: 413; peak RSS {:.0} MiB",
        6 - whole,
        peak as f64 / f64::from(1 << 20)
    );
    assert!(whole >= 1, "none rendered");
    assert!(peak < 5 << 28, "peak RSS {peak} over 1.25 GiB");
}
