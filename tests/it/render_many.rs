//! `swatch render-many` through the binary: the same bytes as `swatch render`
//! of each request, invalid lines reported with exit code 2, resume, shards.

use crate::support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn swatch(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swatch"))
        .args(args)
        .output()
        .expect("run swatch")
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("swatch-many-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Every file of `dir` (not the `.swatch` records) by name, with its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .expect("read dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).expect("read"),
            )
        })
        .collect()
}

/// A 200-request library from the valid fixtures at small sizes, and two
/// lines that are not requests.
fn library(dir: &Path) -> (PathBuf, Vec<(String, serde_json::Value)>) {
    let fixtures = support::valid_fixtures();
    let mut requests = Vec::new();
    for i in 0..200 {
        let (name, body) = &fixtures[i % fixtures.len()];
        let mut request: serde_json::Value = serde_json::from_slice(body).expect("json");
        request["width"] = (24 + (i % 5) * 4).into();
        request["height"] = (16 + (i % 3) * 4).into();
        requests.push((format!("{i:03}-{name}"), request));
    }
    let mut lines: Vec<String> = requests
        .iter()
        .map(|(name, r)| {
            let mut r = r.clone();
            r["name"] = name.clone().into();
            r.to_string()
        })
        .collect();
    lines.insert(50, "{\"width\": 8}".to_owned()); // no name
    lines.insert(120, "{\"name\": \"bad-width\", \"width\": 0}".to_owned());
    let manifest = dir.join("library.jsonl");
    std::fs::write(&manifest, lines.join("\n") + "\n").expect("write");
    (manifest, requests)
}

#[test]
fn a_library_renders_to_the_bytes_of_each_render_resumes_and_shards() {
    let dir = temp("library");
    let (manifest, requests) = library(&dir);
    let out = dir.join("out");
    let run = swatch(&[
        "render-many",
        manifest.to_str().unwrap(),
        "--out-dir",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "invalid lines exit 2: {stderr}");
    assert!(
        stderr.contains("200 rendered, 0 skipped (already there), 2 invalid, 0 failed"),
        "{stderr}"
    );
    assert!(
        stderr.contains("library.jsonl:51: each line needs a string \"name\""),
        "{stderr}"
    );
    assert!(
        stderr.contains("library.jsonl:121: width: must be in"),
        "{stderr}"
    );
    let rendered = files(&out);
    assert_eq!(
        rendered.len(),
        200,
        "{:?}",
        rendered.keys().collect::<Vec<_>>()
    );
    assert!(
        !rendered.keys().any(|n| n.ends_with(".tmp")),
        "a temporary file was left"
    );

    // The same bytes as `swatch render` of each request.
    let single = dir.join("single");
    std::fs::create_dir_all(&single).expect("dir");
    for (name, request) in &requests {
        let path = single.join(format!("{name}.json"));
        std::fs::write(&path, request.to_string()).expect("write");
        let format = request["output"]["format"].as_str().unwrap_or_else(|| {
            match request["output"]["space"].as_str() {
                Some("rec2020" | "acescg") => "exr",
                _ => "png",
            }
        });
        let file = format!("{name}.{format}");
        let target = single.join(&file);
        let one = swatch(&[
            "render",
            path.to_str().unwrap(),
            "-o",
            target.to_str().unwrap(),
        ]);
        assert!(
            one.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&one.stderr)
        );
        assert!(
            rendered.get(&file) == Some(&std::fs::read(&target).expect("read")),
            "{file}: render-many and render differ"
        );
    }

    // Resume: nothing to do; a damaged file and an edited request render again.
    let again = swatch(&[
        "render-many",
        manifest.to_str().unwrap(),
        "--out-dir",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(stderr.contains("0 rendered, 200 skipped"), "{stderr}");
    let damaged = out.join(rendered.keys().next().expect("a file"));
    std::fs::write(&damaged, b"damaged").expect("write");
    let text = std::fs::read_to_string(&manifest).expect("read");
    let edited = text.replacen("\"name\":\"001-", "\"ambient\":0.2,\"name\":\"001-", 1);
    assert_ne!(edited, text);
    std::fs::write(&manifest, edited).expect("write");
    let resumed = swatch(&[
        "render-many",
        manifest.to_str().unwrap(),
        "--out-dir",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(stderr.contains("2 rendered, 198 skipped"), "{stderr}");
    assert!(std::fs::read(&damaged).expect("read") != b"damaged");
    std::fs::write(&manifest, text).expect("write");
    let forced = swatch(&[
        "render-many",
        manifest.to_str().unwrap(),
        "--out-dir",
        out.to_str().unwrap(),
        "--force",
    ]);
    assert!(String::from_utf8_lossy(&forced.stderr).contains("200 rendered, 0 skipped"));
    let unsharded = files(&out);

    // Three shards together: exactly the unsharded set, each file once.
    let mut union = BTreeMap::new();
    for k in 0..3 {
        let part = dir.join(format!("shard-{k}"));
        let shard = format!("{k}/3");
        let run = swatch(&[
            "render-many",
            manifest.to_str().unwrap(),
            "--out-dir",
            part.to_str().unwrap(),
            "--shard",
            &shard,
        ]);
        assert!(
            matches!(run.status.code(), Some(0 | 2)),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        for (name, bytes) in files(&part) {
            assert!(
                union.insert(name.clone(), bytes).is_none(),
                "{name} in two shards"
            );
        }
    }
    assert!(union == unsharded, "the shards do not make the whole");
    for bad in ["3/3", "1", "a/b", "0/0"] {
        let run = swatch(&[
            "render-many",
            manifest.to_str().unwrap(),
            "--out-dir",
            out.to_str().unwrap(),
            "--shard",
            bad,
        ]);
        assert_eq!(run.status.code(), Some(2), "--shard {bad} accepted");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_directory_of_request_files_is_a_library_too() {
    let dir = temp("directory");
    let requests = dir.join("requests");
    std::fs::create_dir_all(&requests).expect("dir");
    std::fs::write(requests.join("red.json"), r#"{"width": 16, "height": 16}"#).expect("write");
    std::fs::write(
        requests.join("hdr.json"),
        r#"{"width": 16, "height": 16, "output": {"space": "acescg"}}"#,
    )
    .expect("write");
    std::fs::write(requests.join("notes.txt"), "not a request").expect("write");
    let out = dir.join("out");
    let run = swatch(&[
        "render-many",
        requests.to_str().unwrap(),
        "--out-dir",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let names: Vec<String> = files(&out).into_keys().collect();
    assert_eq!(names, ["hdr.exr", "red.png"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A library may hold contact sheets and turntables (contract 7.3, 7.4):
/// their files are `swatch sheet`'s and `swatch render`'s, a second run
/// skips them, and an invalid cell is reported with its path.
#[test]
fn render_many_takes_sheets_and_turntables() {
    let dir = temp("sheets");
    let manifest = dir.join("library.jsonl");
    let sheet =
        r#"{"base":{"width":16,"height":12},"sweep":{"field":"material.ns","values":[2,40,900]}}"#;
    let turntable = r#"{"width":16,"height":12,"output":{"frames":5}}"#;
    let bad = r#"{"cells":[{},{"material":{"kd":7}}]}"#;
    let with_name = |name: &str, body: &str| {
        let mut v: serde_json::Value = serde_json::from_str(body).expect("json");
        v["name"] = name.into();
        v.to_string()
    };
    std::fs::write(
        &manifest,
        [
            with_name("sheet", sheet),
            with_name("turntable", turntable),
            with_name("bad", bad),
        ]
        .join("\n"),
    )
    .expect("write");
    let out = dir.join("out");
    let run = || {
        swatch(&[
            "render-many",
            manifest.to_str().expect("utf-8"),
            "--out-dir",
            out.to_str().expect("utf-8"),
        ])
    };
    let first = run();
    assert_eq!(first.status.code(), Some(2), "the bad cell is invalid");
    let stderr = String::from_utf8_lossy(&first.stderr);
    assert!(stderr.contains("cells[1].material.kd"), "{stderr}");
    let single = |command: &str, body: &str, name: &str| {
        let request = dir.join(format!("{name}.json"));
        std::fs::write(&request, body).expect("write");
        let target = dir.join(format!("{name}.png"));
        let status = Command::new(env!("CARGO_BIN_EXE_swatch"))
            .args([command, request.to_str().expect("utf-8"), "-o"])
            .arg(&target)
            .status()
            .expect("run");
        assert!(status.success());
        std::fs::read(target).expect("written")
    };
    let written = files(&out);
    assert_eq!(written["sheet.png"], single("sheet", sheet, "sheet"));
    assert_eq!(
        written["turntable.png"],
        single("render", turntable, "turntable")
    );
    assert!(!written.contains_key("bad.png"));
    let second = run();
    let stdout = String::from_utf8_lossy(&second.stdout);
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(
        format!("{stdout}{stderr}").contains("2 skipped"),
        "{stdout}{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `render-many --baseline` (contract 8.1): each entry against
/// `BASE/NAME.png`, a line each in `compare.jsonl` (the summary, or
/// `"missing"`), exit 1 when any fails, 0 when all pass.
#[test]
fn a_baseline_compares_every_entry_and_fails_on_a_difference() {
    let dir = temp("baseline");
    let manifest = dir.join("library.jsonl");
    let lines = [
        r#"{"name": "same", "width": 24, "height": 16}"#,
        r#"{"name": "changed", "width": 24, "height": 16, "material": {"kd": [0.2, 0.6, 0.2]}}"#,
        r#"{"name": "new", "width": 24, "height": 16, "geometry": "cube"}"#,
    ];
    std::fs::write(&manifest, lines.join("\n") + "\n").unwrap();
    let base = dir.join("base");
    std::fs::create_dir_all(&base).unwrap();
    let base_lines: Vec<String> = lines[..2]
        .iter()
        .map(|l| l.replace(r#", "material": {"kd": [0.2, 0.6, 0.2]}"#, ""))
        .collect();
    let base_manifest = dir.join("base.jsonl");
    std::fs::write(&base_manifest, base_lines.join("\n") + "\n").unwrap();
    let out = swatch(&[
        "render-many",
        base_manifest.to_str().unwrap(),
        "--out-dir",
        base.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out_dir = dir.join("out");
    let args = [
        "render-many",
        manifest.to_str().unwrap(),
        "--out-dir",
        out_dir.to_str().unwrap(),
        "--baseline",
        base.to_str().unwrap(),
    ];
    let out = swatch(&args);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(out_dir.join("compare.jsonl")).expect("compare.jsonl");
    let entries: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(entries.len(), 3);
    let by_name = |name: &str| {
        entries
            .iter()
            .find(|e| e["name"] == name)
            .expect(name)
            .clone()
    };
    assert_eq!(
        (
            by_name("same")["max"].as_f64(),
            by_name("same")["pass"].as_bool()
        ),
        (Some(0.0), Some(true))
    );
    assert_eq!(by_name("changed")["pass"], false);
    assert!(by_name("changed")["over"].as_u64().unwrap() > 0);
    assert_eq!(by_name("new")["error"], "missing");
    // A tolerance everything changed fits in, and no new entry: exit 0.
    std::fs::write(&manifest, lines[..2].join("\n") + "\n").unwrap();
    let mut args = args.to_vec();
    args.extend(["--threshold", "100"]);
    let out = swatch(&args);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
