//! The published JSON Schema of a request against the parser's verdicts on
//! the fixtures: every valid request validates, and the invalid ones (422)
//! that the schema can see are rejected by it. The ones it cannot see are
//! listed with the rule that JSON Schema cannot express, which the schema's
//! description names.

use crate::support;

use swatch::config::ServeConfig;
use swatch::scene::ErrorKind;

fn validator() -> jsonschema::Validator {
    let schema = swatch::server::request_json_schema(&ServeConfig::defaults().limits());
    assert_eq!(
        schema["$schema"],
        "https://json-schema.org/draft/2020-12/schema"
    );
    jsonschema::validator_for(&schema).expect("the schema compiles")
}

#[test]
fn every_valid_fixture_validates() {
    let validator = validator();
    let fixtures = support::valid_fixtures();
    for (name, body) in &fixtures {
        let instance: serde_json::Value = serde_json::from_slice(body).expect("json");
        let errors: Vec<String> = validator
            .iter_errors(&instance)
            .map(|e| format!("{} at {}", e, e.instance_path()))
            .collect();
        assert!(errors.is_empty(), "{name}: {errors:?}");
    }
    println!("{} valid fixtures validate", fixtures.len());
    // Forms the parser accepts that the fixtures may not show.
    for body in [
        r##"{"width": 39.0, "height": 3.9e1, "samples": 4.0}"##,
        r##"{"floor": null, "camera": null, "lights": [{"kind": null, "intensity": "#fff"}]}"##,
        r##"{"ambient": {"kelvin": 6500}, "background": [0.1, 0.2, 0.3]}"##,
        r##"{"lights": [{"kind": "spot", "position": [0, 0, 0], "direction": [0, -1, 0]}]}"##,
        r##"{"lights": [], "samples": "auto", "tolerance": 1}"##,
        r##"{"output": {"space": "rec2100-pq", "bits": 16}, "floor": {"material": {"kd": "#abc"}}}"##,
    ] {
        assert!(swatch::scene::parse(body.as_bytes()).is_ok(), "{body}");
        let instance: serde_json::Value = serde_json::from_str(body).expect("json");
        assert!(validator.is_valid(&instance), "{body}");
    }
}

/// The invalid fixtures the schema accepts, each with why: the rule is one
/// of `RULES_BEYOND_THE_SCHEMA` (checked below to be in the description).
const BEYOND_THE_SCHEMA: &[(&str, &str)] = &[
    (
        "camera_target_equals_position",
        "camera.position must differ from camera.target",
    ),
    (
        "camera_up_parallel_to_view",
        "camera.up must not be parallel to the view direction",
    ),
];

#[test]
fn the_schema_rejects_the_invalid_fixtures_it_can_see() {
    let validator = validator();
    let mut rejected = 0;
    let mut accepted = Vec::new();
    let mut total = 0;
    for (name, body) in support::json_files("scenes/invalid") {
        // Only JSON the parser calls invalid (422): not syntax errors, not budgets.
        let Ok(instance) = serde_json::from_slice::<serde_json::Value>(&body) else {
            continue;
        };
        match swatch::scene::parse(&body) {
            Err(e) if e.kind == ErrorKind::Invalid => {}
            _ => continue,
        }
        total += 1;
        if validator.is_valid(&instance) {
            accepted.push(name);
        } else {
            rejected += 1;
        }
    }
    println!("the schema rejects {rejected} of {total} invalid (422) fixtures");
    for name in &accepted {
        println!("  accepted by the schema (a rule beyond it): {name}");
    }
    let listed: Vec<&str> = BEYOND_THE_SCHEMA.iter().map(|(n, _)| *n).collect();
    let schema = swatch::server::request_json_schema(&ServeConfig::defaults().limits());
    let description = schema["description"].as_str().unwrap_or("");
    for (name, rule) in BEYOND_THE_SCHEMA {
        assert!(
            swatch::scene::RULES_BEYOND_THE_SCHEMA.contains(rule),
            "{name}: {rule}"
        );
        assert!(
            description.contains(rule),
            "{name}: the description omits {rule}"
        );
    }
    assert_eq!(accepted, listed, "the fixtures the schema accepts changed");
    assert!(
        rejected * 10 >= total * 9,
        "only {rejected} of {total} rejected"
    );
}
