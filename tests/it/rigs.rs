//! Lighting rigs (contract 7.2): a rig's name is exactly the lights of the
//! contract's table, written out (the table is copied here from the
//! contract, apart from the crate's own copy in `scene/wire/rigs.rs`).

use swatch::config::ServeConfig;
use swatch::encode::Format;

/// Contract 7.2's table, as request JSON.
const TABLE: &[(&str, &str)] = &[
    (
        "studio",
        r#"[
        {"kind": "point", "position": [3, 3, 4], "intensity": 0.9},
        {"kind": "point", "position": [-4, 1.5, 3], "intensity": 0.3},
        {"kind": "directional", "direction": [0, -0.5, 1], "intensity": 0.5}]"#,
    ),
    (
        "product",
        r#"[
        {"kind": "point", "position": [2.5, 4, 3], "intensity": 0.6},
        {"kind": "point", "position": [-2.5, 4, 3], "intensity": 0.6},
        {"kind": "directional", "direction": [0, -1, 0], "intensity": 0.3}]"#,
    ),
    (
        "rim",
        r#"[
        {"kind": "directional", "direction": [0, -0.3, 1], "intensity": 1.2},
        {"kind": "point", "position": [2, 1, 4], "intensity": 0.15}]"#,
    ),
    (
        "kelvin-studio",
        r#"[
        {"kind": "point", "position": [3, 3, 4], "intensity": {"kelvin": 3200, "scale": 0.9}},
        {"kind": "point", "position": [-4, 1.5, 3], "intensity": {"kelvin": 5600, "scale": 0.3}},
        {"kind": "directional", "direction": [0, -0.5, 1], "intensity": {"kelvin": 6500, "scale": 0.5}}]"#,
    ),
];

fn render(body: &str) -> (Vec<u8>, String) {
    let scene = swatch::scene::parse(body.as_bytes()).expect("valid");
    let encoding = scene.output.encoding(Format::Png).expect("png");
    let key = swatch::job::request_hash(&scene, &encoding);
    let rendered =
        swatch::job::run(&scene, &encoding, &swatch::job::Options::default()).expect("rendered");
    (rendered.bytes, key)
}

#[test]
fn a_rig_is_its_lights_written_out_to_the_byte_and_the_key() {
    let names: Vec<&str> = swatch::scene::rig_names().collect();
    assert_eq!(
        names,
        ["default", "studio", "product", "rim", "kelvin-studio"]
    );
    let rest = r#""width": 48, "height": 36, "floor": true, "shadows": true, "ambient": 0.05"#;
    for (name, lights) in TABLE {
        let (by_name, name_key) = render(&format!(r#"{{{rest}, "lights": "{name}"}}"#));
        let (written, written_key) = render(&format!(r#"{{{rest}, "lights": {lights}}}"#));
        assert_eq!(by_name, written, "{name}: bytes");
        assert_eq!(name_key, written_key, "{name}: the cache key (ETag)");
    }
    let (by_name, name_key) = render(&format!(r#"{{{rest}, "lights": "default"}}"#));
    let (absent, absent_key) = render(&format!("{{{rest}}}"));
    assert_eq!(
        (by_name, name_key),
        (absent, absent_key),
        "default = lights left out"
    );
}

#[test]
fn the_listing_is_what_the_parser_expands() {
    let listing = swatch::scene::rigs_json();
    for rig in listing["rigs"].as_array().expect("rigs") {
        let name = rig["name"].as_str().expect("name");
        let written = serde_json::json!({ "lights": rig["lights"] }).to_string();
        let named = serde_json::json!({ "lights": name }).to_string();
        let written = swatch::scene::parse(written.as_bytes()).expect("valid");
        let named = swatch::scene::parse(named.as_bytes()).expect("valid");
        assert_eq!(written.lights, named.lights, "{name}");
    }
}

#[test]
fn an_unknown_rig_is_refused_at_lights_with_the_names() {
    let error = swatch::scene::parse(br#"{"lights": "stdio"}"#).expect_err("refused");
    assert_eq!(error.kind, swatch::scene::ErrorKind::Invalid);
    assert_eq!(error.path.as_deref(), Some("lights"));
    assert!(
        error.message.contains("studio") && error.message.contains("kelvin-studio"),
        "{}",
        error.message
    );
    for body in [r#"{"lights": 3}"#, r#"{"lights": {"kind": "point"}}"#] {
        let error = swatch::scene::parse(body.as_bytes()).expect_err("refused");
        assert_eq!(error.path.as_deref(), Some("lights"), "{body}");
    }
}

#[test]
fn the_schema_names_the_rigs() {
    let schema = swatch::server::request_json_schema(&ServeConfig::defaults().limits());
    let validator = jsonschema::validator_for(&schema).expect("compiles");
    for name in swatch::scene::rig_names() {
        assert!(
            validator.is_valid(&serde_json::json!({ "lights": name })),
            "{name}"
        );
    }
    assert!(!validator.is_valid(&serde_json::json!({ "lights": "stdio" })));
    let too_many: Vec<serde_json::Value> = (0..65).map(|_| serde_json::json!({})).collect();
    assert!(
        !validator.is_valid(&serde_json::json!({ "lights": too_many })),
        "maxItems"
    );
}
