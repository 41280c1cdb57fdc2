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

/// The OpenAPI document's `SheetRequest` (contract 7.3) against the sheet
/// parser: sheets it accepts validate, and those it refuses for what the
/// schema can see (cells and sweep both or neither, ranges, a cell that is
/// no request object, an unknown field) are rejected by the schema too.
#[test]
fn the_sheet_schema_agrees_with_the_sheet_parser() {
    let limits = ServeConfig::defaults().limits();
    let document = swatch::server::openapi_document(&limits);
    let root = serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$ref": "#/components/schemas/SheetRequest",
        "components": document["components"],
    });
    let validator = jsonschema::validator_for(&root).expect("the sheet schema compiles");
    let valid = [
        r#"{"cells": [{}]}"#,
        r#"{"base": null, "cells": [{"material": {"ns": 8}}, {"lights": "studio", "floor": true}]}"#,
        r#"{"base": {"width": 32, "height": 32}, "sweep": {"field": "material.ns", "values": [1, 8, 64]}, "columns": 3, "gap": 0, "background": [0.1, 0.1, 0.1]}"#,
        r#"{"cells": [{"material": {"kd": null}}], "sweep": null, "background": [0, 0, 0, 0.5]}"#,
    ];
    for body in valid {
        assert!(
            swatch::scene::parse_sheet(body.as_bytes(), &limits).is_ok(),
            "{body}"
        );
        let instance: serde_json::Value = serde_json::from_str(body).expect("json");
        let errors: Vec<String> = validator
            .iter_errors(&instance)
            .map(|e| format!("{e} at {}", e.instance_path()))
            .collect();
        assert!(errors.is_empty(), "{body}: {errors:?}");
    }
    let invalid = [
        r#"{}"#,
        r#"{"cells": [{}], "sweep": {"field": "material.ns", "values": [1]}}"#,
        r#"{"cells": []}"#,
        r#"{"cells": [5]}"#,
        r#"{"cells": [{"teapot": true}]}"#,
        r#"{"cells": [{"output": {"8": null}}]}"#,
        r#"{"cells": [{}], "columns": 0}"#,
        r#"{"cells": [{}], "columns": 65}"#,
        r#"{"cells": [{}], "gap": 257}"#,
        r#"{"cells": [{}], "rows": 2}"#,
        r#"{"sweep": {"field": "material.ns", "values": []}}"#,
        r#"{"sweep": {"values": [1]}}"#,
        r#"{"cells": [{}], "background": [0, 0]}"#,
        r#"{"base": {"width": 0}, "cells": [{}]}"#,
    ];
    for body in invalid {
        let parsed = swatch::scene::parse_sheet(body.as_bytes(), &limits);
        assert_eq!(
            parsed.map(|_| ()).map_err(|e| e.kind),
            Err(ErrorKind::Invalid),
            "{body}"
        );
        let instance: serde_json::Value = serde_json::from_str(body).expect("json");
        assert!(!validator.is_valid(&instance), "the schema accepts {body}");
    }
}
