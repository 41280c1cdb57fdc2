//! Every invalid fixture is refused with the kind and path its index names, and
//! every valid fixture parses. No fixture may panic the parser.

use crate::support;

use std::path::PathBuf;

use swatch::scene::{self, ErrorKind};

fn fixtures() -> PathBuf {
    support::fixtures().join("scenes")
}

#[test]
fn every_invalid_fixture_is_refused_with_its_kind_and_path() {
    let index: serde_json::Value = serde_json::from_slice(
        &std::fs::read(fixtures().join("invalid-index.json")).expect("index"),
    )
    .expect("index json");
    let index = index.as_object().expect("map");
    let files: Vec<_> = std::fs::read_dir(fixtures().join("invalid"))
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        files.len(),
        index.len(),
        "every invalid fixture is in the index and back"
    );
    assert!(files.len() >= 50);
    for (file, expected) in index {
        let body = std::fs::read(fixtures().join("invalid").join(file)).expect("fixture");
        let err = scene::parse(&body)
            .err()
            .unwrap_or_else(|| panic!("{file} must be refused"));
        let kind = support::kind_name(err.kind);
        assert_eq!(kind, expected["kind"], "{file}: {err}");
        assert_eq!(
            err.path.as_deref(),
            expected["path"].as_str(),
            "{file}: {err}"
        );
        assert!(!err.message.is_empty());
    }
}

#[test]
fn every_valid_fixture_parses() {
    for (name, body) in support::valid_fixtures() {
        if let Err(e) = scene::parse(&body) {
            panic!("{name}: {e}");
        }
    }
}

#[test]
fn truncations_of_a_valid_request_never_panic_and_are_syntax_errors() {
    let body = std::fs::read(fixtures().join("valid/contract_example.json")).expect("fixture");
    let last_brace = body.iter().rposition(|&b| b == b'}').expect("an object");
    // Every prefix that stops before the closing brace is incomplete JSON.
    for end in 0..=last_brace {
        let cut = &body[..end];
        let err = scene::parse(cut)
            .err()
            .unwrap_or_else(|| panic!("prefix of {end} bytes parsed"));
        assert_eq!(err.kind, ErrorKind::Syntax, "prefix of {end} bytes: {err}");
        assert!(err.message.contains("line"), "{err}");
    }
}

#[test]
fn a_syntax_error_message_gives_line_and_column() {
    let err = scene::parse(b"{\n  \"width\": 64\n  \"height\": 64\n}").expect_err("missing comma");
    assert_eq!(err.kind, ErrorKind::Syntax);
    assert!(err.message.contains("line 3 column 3"), "{}", err.message);
}
