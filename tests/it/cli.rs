//! The `swatch render` command: valid files for every fixture, exit code 2 and
//! no file for an invalid request.

use crate::support;

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn swatch() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swatch"))
}

fn fixture_dir() -> PathBuf {
    support::fixtures().join("scenes")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("swatch-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

#[test]
fn render_writes_a_readable_file_for_every_fixture_in_both_formats() {
    let out = temp_dir("all");
    for entry in std::fs::read_dir(fixture_dir().join("valid")).expect("dir") {
        let path = entry.expect("entry").path();
        let body: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
        let named = body["output"]["format"].as_str();
        // Contract 6.4: rec2020 and acescg exist only as EXR, rec2100-pq only as PNG.
        let only = match body["output"]["space"].as_str() {
            Some("rec2020" | "acescg") => Some("exr"),
            Some("rec2100-pq") => Some("png"),
            _ => None,
        };
        for ext in ["png", "exr"] {
            let target = out.join(format!(
                "{}.{ext}",
                path.file_stem().expect("stem").to_string_lossy()
            ));
            let run = swatch()
                .arg("render")
                .arg(&path)
                .arg("-o")
                .arg(&target)
                .output()
                .expect("run");
            if named.is_none() && only.is_some_and(|only| only != ext) {
                // The extension asks for a format the space lacks: an invalid
                // request that names the field, and no file.
                assert_eq!(run.status.code(), Some(2), "{}", path.display());
                let stderr = String::from_utf8_lossy(&run.stderr);
                assert!(stderr.contains("output.space"), "{stderr}");
                assert!(!target.exists(), "{}", target.display());
                continue;
            }
            let status = run.status;
            assert!(status.success(), "{}: {status}", path.display());
            let bytes = std::fs::read(&target).expect("output written");
            // The request's output.format wins over the extension.
            let format = named.unwrap_or(ext);
            match format {
                "png" => {
                    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
                        .expect("valid PNG");
                    assert_eq!(img.width() as u64, body["width"].as_u64().unwrap_or(512));
                }
                _ => {
                    assert_eq!(&bytes[..4], &[0x76, 0x2f, 0x31, 0x01], "EXR magic number");
                    exr::prelude::read_first_rgba_layer_from_file(
                        &target,
                        |r, _| vec![[0f32; 4]; r.width() * r.height()],
                        |v, p, (r, g, b, a): (f32, f32, f32, f32)| {
                            v[p.y() * p.width() + p.x()] = [r, g, b, a]
                        },
                    )
                    .expect("valid EXR");
                }
            }
        }
    }
}

#[test]
fn render_reads_the_request_from_stdin() {
    let out = temp_dir("stdin").join("stdin.png");
    let mut child = swatch()
        .args(["render", "-", "-o"])
        .arg(&out)
        .stdin(Stdio::piped())
        .spawn()
        .expect("spawn");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(br#"{"width": 16, "height": 8}"#)
        .expect("write");
    assert!(child.wait().expect("wait").success());
    let img = image::open(&out).expect("png");
    assert_eq!((img.width(), img.height()), (16, 8));
}

#[test]
fn an_invalid_request_exits_2_names_the_field_and_writes_nothing() {
    let dir = temp_dir("invalid");
    let request = fixture_dir().join("invalid/spot_cutoff_120.json");
    let target = dir.join("never.png");
    let output = swatch()
        .arg("render")
        .arg(&request)
        .arg("-o")
        .arg(&target)
        .output()
        .expect("run");
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("lights[1].cutoff_deg"), "{stderr}");
    assert!(!target.exists(), "no output file on failure");
    let leftovers = std::fs::read_dir(&dir).expect("dir").count();
    assert_eq!(leftovers, 0, "no temporary file left behind");
}

#[test]
fn an_unknown_extension_without_a_format_is_an_invalid_request() {
    let dir = temp_dir("ext");
    let request = fixture_dir().join("valid/defaults_only_size.json");
    let output = swatch()
        .arg("render")
        .arg(&request)
        .arg("-o")
        .arg(dir.join("x.jpg"))
        .output()
        .expect("run");
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains(".png or .exr"));
}

#[test]
fn each_command_in_the_help_says_what_it_does() {
    let output = swatch().arg("--help").output().expect("run");
    assert!(output.status.success());
    let help = String::from_utf8_lossy(&output.stdout);
    // One line per command: its name, then its own summary (a doc comment
    // once drifted onto the command above it).
    let summary = |command: &str| -> String {
        help.lines()
            .map(str::trim_start)
            .find_map(|line| line.strip_prefix(command))
            .filter(|rest| rest.starts_with(' '))
            .map(|rest| rest.trim().to_owned())
            .unwrap_or_else(|| panic!("no line for {command}:\n{help}"))
    };
    assert!(
        summary("render-many").starts_with("Render a library"),
        "{help}"
    );
    assert!(
        summary("healthcheck").starts_with("Exit 0 if the service"),
        "{help}"
    );
    for command in ["serve", "render", "openapi"] {
        assert!(
            !summary(command).is_empty(),
            "{command} has no summary:\n{help}"
        );
    }
}

/// `swatch openapi` prints the document of the default limits (the committed
/// `docs/openapi.json`), whatever `SWATCH_*` variables its environment has.
#[test]
fn openapi_prints_the_default_limits_whatever_the_environment() {
    let print = |env: &[(&str, &str)]| {
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_swatch"))
            .arg("openapi")
            .envs(env.iter().copied())
            .output()
            .expect("run swatch openapi");
        assert!(output.status.success(), "{output:?}");
        String::from_utf8(output.stdout).expect("utf-8")
    };
    let plain = print(&[]);
    let with_env = print(&[("SWATCH_MAX_DIMENSION", "100"), ("SWATCH_MAX_RAYS", "1000")]);
    assert_eq!(plain, with_env, "the environment changed the document");
    let committed = String::from_utf8(crate::support::read(
        &crate::support::root().join("docs/openapi.json"),
    ))
    .expect("utf-8");
    assert_eq!(
        plain.trim_end(),
        committed.trim_end(),
        "docs/openapi.json is stale"
    );
}

/// `swatch compare` (contract 8.1): PNG files and request files, the line
/// and the JSON, exit 0 on pass, 1 on fail, 2 on invalid input naming the
/// file, and no heat map written on an error.
#[test]
fn compare_exits_by_the_verdict_and_2_on_invalid_input() {
    let pairs = crate::support::fixtures().join("compare");
    let dir = temp_dir("compare");
    let heat = dir.join("heat.png");
    let run = |args: &[&std::ffi::OsStr]| swatch().arg("compare").args(args).output().expect("run");
    let a = pairs.join("srgb_material.a.png");
    let b = pairs.join("srgb_material.b.json");
    // Over the default tolerance: FAIL, exit 1, the heat map written.
    let out = run(&[
        a.as_os_str(),
        b.as_os_str(),
        "--heatmap".as_ref(),
        heat.as_os_str(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout)
        .trim_end()
        .ends_with("FAIL"));
    assert!(heat.exists());
    // The pair's tolerance: PASS, and the JSON is colour-science's summary.
    let out = run(&[
        a.as_os_str(),
        b.as_os_str(),
        "--json".as_ref(),
        "--threshold".as_ref(),
        "2".as_ref(),
        "--allow".as_ref(),
        "0.5".as_ref(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let expected = crate::support::json(
        &crate::support::fixtures().join("reference/compare_srgb_material.json"),
    );
    assert!((summary["mean"].as_f64().unwrap() - expected["mean"].as_f64().unwrap()).abs() < 1e-6);
    assert_eq!(summary["over"], expected["over"]);
    // Invalid input: exit 2, the file named, nothing written.
    std::fs::remove_file(&heat).unwrap();
    let pq = pairs.join("pq_exposure.a.png");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"material":{"ns":-1}}"#).unwrap();
    let small = dir.join("small.json");
    std::fs::write(&small, r#"{"width":8,"height":8}"#).unwrap();
    for (other, named) in [
        (&pq, "pq_exposure.a.png"),
        (&bad, "material.ns"),
        (&small, "small.json"),
    ] {
        let out = run(&[
            a.as_os_str(),
            other.as_os_str(),
            "--heatmap".as_ref(),
            heat.as_os_str(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(named), "{stderr}");
        assert!(!heat.exists(), "a heat map was written on an error");
    }
    let out = run(&[
        a.as_os_str(),
        a.as_os_str(),
        "--threshold".as_ref(),
        "0".as_ref(),
    ]);
    assert_eq!(out.status.code(), Some(2));
}
