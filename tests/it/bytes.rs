//! Behaviour guard: every valid fixture, as PNG and as EXR, at fixed and at
//! adaptive sampling (and one fixture in every EXR compression and precision),
//! gives exactly the bytes recorded in `fixtures/bytes.sha256`.
//!
//! This is a regression snapshot, not evidence of accuracy (that is
//! `tests/it/reference.rs`, against colour-science and a float64 reference): it
//! proves that a change which should not alter output does not. The hashes were
//! recorded from the release before the structure rework and a request
//! without the v1.1 fields must keep them to the byte. `SWATCH_BLESS=1` rewrites
//! the file, for a change that alters output on purpose (say so in the commit).
//!
//! The same variants' request keys (the ETag, and what `render-many` skips
//! on) are held to `fixtures/keys.txt`, recorded before the cache key's names
//! were written out by hand: a renamed enum variant must not change them.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use sha2::{Digest, Sha256};

use crate::support;

use crate::support::root;

/// The request variants: name -> request JSON.
fn variants() -> BTreeMap<String, serde_json::Value> {
    let mut out = BTreeMap::new();
    for (stem, body) in support::valid_fixtures() {
        let body: serde_json::Value = serde_json::from_slice(&body).expect("json");
        // A v1.1 space exists in one format only for some spaces (contract 6.4).
        let space = body["output"]["space"].as_str().unwrap_or("srgb");
        let formats: &[&str] = match space {
            "rec2020" | "acescg" => &["exr"],
            "rec2100-pq" => &["png"],
            _ => &["png", "exr"],
        };
        for sampling in ["fixed", "auto"] {
            for &format in formats {
                let mut v = body.clone();
                if sampling == "auto" {
                    v["samples"] = "auto".into();
                }
                if v.get("output").is_none() {
                    v["output"] = serde_json::json!({});
                }
                v["output"]["format"] = format.into();
                out.insert(format!("{stem}.{sampling}.{format}"), v);
            }
        }
        if stem == "glossy_floor_four_lights" {
            for precision in ["float", "half"] {
                for compression in ["none", "rle", "zips", "zip", "piz", "pxr24"] {
                    let mut v = body.clone();
                    v["width"] = 83.into();
                    v["height"] = 45.into();
                    v["output"] = serde_json::json!({
                        "format": "exr", "precision": precision, "compression": compression
                    });
                    out.insert(format!("{stem}.{precision}.{compression}.exr"), v);
                }
            }
        }
    }
    out
}

fn render(name: &str, request: &serde_json::Value, dir: &Path) -> String {
    let input = dir.join(format!("{name}.json"));
    std::fs::write(&input, serde_json::to_vec(request).expect("json")).expect("write");
    let ext = request["output"]["format"].as_str().expect("format");
    let output = dir.join(format!("{name}.{ext}"));
    let status = Command::new(env!("CARGO_BIN_EXE_swatch"))
        .arg("render")
        .arg(&input)
        .arg("-o")
        .arg(&output)
        .status()
        .expect("run swatch");
    assert!(status.success(), "{name}: {status}");
    let bytes = std::fs::read(&output).expect("output");
    format!("{:x}", Sha256::digest(&bytes))
}

/// The `hash  name` lines of `file` (under the root) as name -> hash; with
/// `SWATCH_BLESS` set, `actual` is written there instead and `None` returned.
fn recorded_unless_blessed(
    file: &str,
    actual: &BTreeMap<String, String>,
) -> Option<BTreeMap<String, String>> {
    let path = root().join(file);
    if std::env::var_os("SWATCH_BLESS").is_some() {
        let text: String = actual.iter().map(|(n, h)| format!("{h}  {n}\n")).collect();
        std::fs::write(&path, text).expect("bless");
        return None;
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
    let lines = text.lines().map(|line| {
        let (hash, name) = line.split_once("  ").expect("hash  name");
        (name.to_owned(), hash.to_owned())
    });
    Some(lines.collect())
}

#[test]
fn every_fixture_renders_to_the_recorded_bytes() {
    let dir = std::env::temp_dir().join(format!("swatch-bytes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let actual: BTreeMap<String, String> = variants()
        .iter()
        .map(|(name, request)| (name.clone(), render(name, request, &dir)))
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    let Some(recorded) = recorded_unless_blessed("fixtures/bytes.sha256", &actual) else {
        return;
    };
    assert!(recorded.len() >= 96, "{} recorded variants", recorded.len());
    let changed: Vec<&String> = recorded
        .keys()
        .filter(|name| actual.get(*name) != recorded.get(*name))
        .collect();
    assert!(changed.is_empty(), "bytes changed: {changed:?}");
    assert_eq!(
        actual.keys().collect::<Vec<_>>(),
        recorded.keys().collect::<Vec<_>>(),
        "the variant set changed: bless on purpose"
    );
}

/// The request key of every variant: `scene::parse`, the variant's named
/// format, `job::request_hash`.
fn request_keys() -> BTreeMap<String, String> {
    variants()
        .iter()
        .map(|(name, request)| {
            let body = serde_json::to_vec(request).expect("json");
            let scene = swatch::scene::parse(&body).unwrap_or_else(|e| panic!("{name}: {e}"));
            let format = match request["output"]["format"].as_str() {
                Some("exr") => swatch::encode::Format::Exr,
                _ => swatch::encode::Format::Png,
            };
            let encoding = scene.output.encoding(format).expect("the variant's format");
            (name.clone(), swatch::job::request_hash(&scene, &encoding))
        })
        .collect()
}

#[test]
fn every_fixture_keeps_its_recorded_request_key() {
    let actual = request_keys();
    let Some(recorded) = recorded_unless_blessed("fixtures/keys.txt", &actual) else {
        return;
    };
    assert!(recorded.len() >= 96, "{} recorded keys", recorded.len());
    let distinct: std::collections::BTreeSet<&String> = recorded.values().collect();
    assert_eq!(distinct.len(), recorded.len(), "two variants share a key");
    assert_eq!(actual, recorded, "request keys changed");
}
