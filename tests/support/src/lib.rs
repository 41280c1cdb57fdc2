//! Helpers shared by the integration-test binaries (ripgrep's `tests/util.rs`
//! is the model): fixture paths and loaders, and the EXR read-back chain.
//! A crate of its own (a dev-dependency), so that `tests/it` and
//! `tests/api` share it without a `#[path]`; each binary names it
//! `support` (`use swatch_test_support as support;`).

use std::path::{Path, PathBuf};

/// The repository root.
pub fn root() -> &'static Path {
    // This crate sits at tests/support.
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// `fixtures/` under the root.
pub fn fixtures() -> PathBuf {
    root().join("fixtures")
}

/// A file's bytes, or a panic that names the file.
pub fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A file's JSON, or a panic that names the file.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&read(path)).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every `.json` file of `fixtures/<dir>` as (file stem, bytes), sorted by name.
pub fn json_files(dir: &str) -> Vec<(String, Vec<u8>)> {
    let dir = fixtures().join(dir);
    let mut out: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .map(|p| {
            let stem = p.file_stem().expect("stem").to_string_lossy().into_owned();
            (stem, read(&p))
        })
        .collect();
    out.sort();
    out
}

/// Every valid request fixture (`fixtures/scenes/valid`), sorted by name.
pub fn valid_fixtures() -> Vec<(String, Vec<u8>)> {
    let out = json_files("scenes/valid");
    assert!(out.len() >= 12, "expected a dozen valid fixtures or more");
    out
}

/// An EXR file read back by the exr crate: every channel of its first layer,
/// with its attributes.
pub fn read_exr(
    bytes: Vec<u8>,
) -> exr::image::Image<exr::image::Layer<exr::image::AnyChannels<exr::image::FlatSamples>>> {
    use exr::prelude::*;
    read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .expect("a readable EXR")
}

/// The error kinds of `fixtures/scenes/invalid-index.json`: each kind's name
/// there, the parser's kind and the status the contract gives it (section 5:
/// 400 for a body that is not JSON, 422 for one that does not fit, 413 over
/// a limit). The one table both suites read.
pub const ERROR_KINDS: [(&str, swatch::scene::ErrorKind, u16); 3] = [
    ("syntax", swatch::scene::ErrorKind::Syntax, 400),
    ("invalid", swatch::scene::ErrorKind::Invalid, 422),
    ("over_limit", swatch::scene::ErrorKind::OverLimit, 413),
];

/// The index's name of a parser error kind.
pub fn kind_name(kind: swatch::scene::ErrorKind) -> &'static str {
    ERROR_KINDS
        .iter()
        .find(|(_, k, _)| *k == kind)
        .map(|(name, _, _)| *name)
        .unwrap_or_else(|| panic!("{kind:?} is not in ERROR_KINDS"))
}

/// The status the contract gives the index's kind `name`.
pub fn status_of_kind(name: &str) -> u16 {
    ERROR_KINDS
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, _, status)| *status)
        .unwrap_or_else(|| panic!("unknown kind {name}"))
}

/// Little-endian f64s of a reference file.
pub fn f64s(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect()
}

/// Little-endian u16s (codes) of a reference file.
pub fn u16s(bytes: &[u8]) -> Vec<u16> {
    bytes
        .chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect()
}
