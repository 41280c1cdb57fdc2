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

/// Peak RSS in bytes of `swatch render request -o out`.
// The child is reaped by `wait4`, which `Child::wait` cannot stand in for
// (it gives no rusage).
#[allow(clippy::zombie_processes)]
fn peak_rss(request: &Path, out: &Path) -> u64 {
    let child = Command::new(env!("CARGO_BIN_EXE_swatch"))
        .arg("render")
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
fn the_estimate_covers_the_measured_peak_and_stays_within_twice_it() {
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
        let peak = peak_rss(&path, &dir.join(format!("{i}.{ext}")));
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
        assert!(
            estimate <= 2 * peak,
            "{extra}: estimate {estimate} over twice the peak {peak}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
