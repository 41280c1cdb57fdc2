//! Named public presets (contract 7.5): `--presets DIR`, one request per
//! `NAME.json`, read and validated once at start-up so that a bad file stops
//! the service with its name and field instead of failing requests later.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use axum::body::Bytes;

use crate::job;
use crate::scene::{self, Limits};

/// One preset: the file's bytes (rendered exactly as a POST of them) and the
/// request as JSON (for the listing).
#[derive(Clone, Debug)]
pub struct Preset {
    /// The file's bytes.
    pub body: Bytes,
    /// The same request, parsed.
    pub request: serde_json::Value,
}

/// The presets by name, in name order.
pub type Presets = BTreeMap<String, Preset>;

/// Why the presets directory cannot be served.
#[derive(Debug, thiserror::Error)]
pub enum PresetError {
    /// The directory or a file could not be read.
    // The cause is in the message, and not also a `source`: `{:#}` of an
    // error chain would print it twice.
    #[error("reading presets from {}: {cause}", .path.display())]
    Read {
        /// The directory or file.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// A file name that is no preset name.
    #[error("preset {}: a preset's name (its file name before .json) is letters, digits, '-', '_' and '.', starting with a letter or digit, at most {MAX_NAME} bytes", .0.display())]
    BadName(PathBuf),
    /// A file that is not a valid request.
    #[error("preset {}: {cause}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The request's error, naming the field.
        cause: scene::Error,
    },
    /// A valid request whose render alone exceeds the memory budget: it
    /// could only ever be a 413.
    #[error("preset {}: its render would need about {} MiB, over the memory budget of {} MiB (--max-memory)", .path.display(), .estimate.div_ceil(1 << 20), .budget >> 20)]
    OverMemory {
        /// The file.
        path: PathBuf,
        /// The render's estimated peak, bytes.
        estimate: u64,
        /// The budget, bytes.
        budget: u64,
    },
}

/// The longest preset name, bytes.
const MAX_NAME: usize = 64;

/// Whether `name` may name a preset (and be one path segment of its URL
/// without escaping).
fn is_preset_name(name: &str) -> bool {
    let mut bytes = name.bytes();
    name.len() <= MAX_NAME
        && bytes.next().is_some_and(|b| b.is_ascii_alphanumeric())
        && bytes.all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
}

/// Every `*.json` in `dir` (other files are ignored), each validated against
/// `limits` and, in its default format, against the memory `budget`.
pub fn load(dir: &Path, limits: &Limits, budget: u64) -> Result<Presets, PresetError> {
    let read_error = |path: &Path| {
        let path = path.to_owned();
        move |cause| PresetError::Read { path, cause }
    };
    let mut presets = Presets::new();
    for entry in std::fs::read_dir(dir).map_err(read_error(dir))? {
        let path = entry.map_err(read_error(dir))?.path();
        if path.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        if !is_preset_name(name) {
            return Err(PresetError::BadName(path));
        }
        let body = std::fs::read(&path).map_err(read_error(&path))?;
        let preset = check(&path, body, limits, budget)?;
        presets.insert(name.to_owned(), preset);
    }
    Ok(presets)
}

fn check(path: &Path, body: Vec<u8>, limits: &Limits, budget: u64) -> Result<Preset, PresetError> {
    let invalid = |cause| PresetError::Invalid {
        path: path.to_owned(),
        cause,
    };
    let scene = scene::parse_with_limits(&body, limits).map_err(invalid)?;
    // What a GET without Accept answers.
    if let Ok(encoding) = super::negotiate::encoding(&scene.output, None) {
        let estimate = job::estimated_peak_bytes(&scene, &encoding);
        if estimate > budget {
            return Err(PresetError::OverMemory {
                path: path.to_owned(),
                estimate,
                budget,
            });
        }
    }
    // The parser took it, so it is JSON.
    let request = serde_json::from_slice(&body).unwrap_or_default();
    Ok(Preset {
        body: Bytes::from(body),
        request,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> TempDir {
            let dir = std::env::temp_dir().join(format!("swatch-{tag}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).expect("dir");
            TempDir(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn names_are_one_plain_path_segment() {
        for name in ["red", "red-ns.64", "A_1", "9"] {
            assert!(is_preset_name(name), "{name}");
        }
        for name in ["", ".hidden", "-x", "a b", "a/b", "é", &"x".repeat(65)] {
            assert!(!is_preset_name(name), "{name}");
        }
    }

    #[test]
    fn a_directory_of_requests_loads_in_name_order() {
        let dir = TempDir::new("presets-ok");
        std::fs::write(
            dir.0.join("red.json"),
            r#"{"material":{"kd":[0.8,0.1,0.1]}}"#,
        )
        .expect("w");
        std::fs::write(
            dir.0.join("blue.json"),
            r##"{"material":{"kd":"#2040c0"}}"##,
        )
        .expect("w");
        std::fs::write(dir.0.join("README"), "not a preset").expect("w");
        let presets = load(&dir.0, &Limits::default(), 1 << 30).expect("loaded");
        assert_eq!(presets.keys().collect::<Vec<_>>(), ["blue", "red"]);
        assert_eq!(presets["red"].request["material"]["kd"][0], 0.8);
    }

    #[test]
    fn a_bad_file_is_named_with_its_field() {
        let dir = TempDir::new("presets-bad");
        std::fs::write(dir.0.join("glossy.json"), r#"{"material":{"ns":-1}}"#).expect("w");
        let error = load(&dir.0, &Limits::default(), 1 << 30).expect_err("refused");
        let text = error.to_string();
        assert!(
            text.contains("glossy.json") && text.contains("material.ns"),
            "{text}"
        );
    }

    #[test]
    fn a_bad_name_or_an_oversized_render_is_refused() {
        let dir = TempDir::new("presets-name");
        std::fs::write(dir.0.join("a b.json"), "{}").expect("w");
        assert!(matches!(
            load(&dir.0, &Limits::default(), 1 << 30),
            Err(PresetError::BadName(_))
        ));
        let dir = TempDir::new("presets-big");
        std::fs::write(dir.0.join("big.json"), r#"{"width":4096,"height":4096}"#).expect("w");
        let error = load(&dir.0, &Limits::default(), 1 << 20).expect_err("refused");
        assert!(matches!(error, PresetError::OverMemory { .. }), "{error}");
        let missing = load(&dir.0.join("nowhere"), &Limits::default(), 1 << 30);
        assert!(matches!(missing, Err(PresetError::Read { .. })));
    }
}
