//! The JSON Schema (2020-12) of a render request, generated from the wire
//! types the parser reads (`#[derive(JsonSchema)]` beside `Deserialize`),
//! with the schemas of the hand-written deserialisers (colours, samples,
//! floor, background, integer fields) written here next to their rules.
//!
//! Ranges that depend on the service's limits are marked while generating
//! (`x-swatch-limit`) and filled in from the [`Limits`] being served, so the
//! schema a server publishes states that server's bounds.

use std::borrow::Cow;

use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde_json::{json, Map, Value};

use super::{Limits, WireBackground, WireFloor, WireRequest, WireSamples, WireWhole};
use crate::colour::{KELVIN_RANGE, KELVIN_SCALE_RANGE};

/// What JSON Schema cannot say: the rules the parser checks beyond the schema
/// (each one a 422 with the field's path, or a 413 for the budget).
pub const RULES_BEYOND_THE_SCHEMA: &[&str] = &[
    "camera.position must differ from camera.target",
    "camera.up must not be parallel to the view direction",
    "a direction (a light's, camera.up, or a spot light's default one, -position) must be at least 1e-12 long; the schema asks for one component at least 1e-12 in magnitude, which is enough but not necessary",
    "width x height x samples (\"auto\" counts as 64 rays per pixel), times output.frames for a turntable, must not exceed the ray budget (413)",
    "output.frames makes an animated PNG: it is refused (422) with output.format exr, a space that has only an EXR form, or an Accept header that picks EXR; every frame's camera.position stays within 1e12",
    "a number written past f64's range (1e999) is refused",
];

/// The largest f32, the bound of every otherwise unbounded number (an f32
/// EXR must hold every input).
const F32_MAX: f64 = f32::MAX as f64;

/// A number within ±1e12 (world units): positions and directions.
const COORDINATE: f64 = 1e12;

/// Marks a bound filled from [`Limits`] (see [`fill_limits`]).
const LIMIT_KEY: &str = "x-swatch-limit";

fn hex() -> Value {
    json!({
        "type": "string",
        "pattern": "^#([0-9a-fA-F]{3}|[0-9a-fA-F]{6})$",
        "description": "sRGB hex (#rrggbb or #rgb), decoded with the sRGB EOTF to linear"
    })
}

fn channel(max: f64) -> Value {
    json!({ "type": "number", "minimum": 0, "maximum": max })
}

fn rgb(max: f64) -> Value {
    json!({
        "type": "array",
        "items": channel(max),
        "minItems": 3,
        "maxItems": 3,
        "description": "linear [r, g, b]"
    })
}

/// Implements [`JsonSchema`] for a type from a function giving its schema.
macro_rules! schema_from {
    ($ty:ty, $name:literal, $schema:expr) => {
        impl JsonSchema for $ty {
            fn schema_name() -> Cow<'static, str> {
                Cow::Borrowed($name)
            }
            fn json_schema(_: &mut SchemaGenerator) -> Schema {
                let value: Value = $schema;
                Schema::try_from(value).unwrap_or_else(|_| Schema::default())
            }
        }
    };
}

/// A reflectance (`ka`, `kd`, `ks`): each channel in [0, 1].
pub struct Reflectance;
schema_from!(
    Reflectance,
    "Reflectance",
    json!({
        "description": "a reflectance: a number (grey), linear [r, g, b] or sRGB hex; each channel in [0, 1]",
        "oneOf": [channel(1.0), rgb(1.0), hex()]
    })
);

/// An intensity (`Is`, `Ia`): each channel >= 0, or a colour temperature.
pub struct Intensity;
schema_from!(
    Intensity,
    "Intensity",
    json!({
        "description": "an intensity: a number (grey), linear [r, g, b], sRGB hex, or a black body { kelvin, scale } (contract 6.2); each channel >= 0 and may exceed 1",
        "oneOf": [
            channel(F32_MAX),
            rgb(F32_MAX),
            hex(),
            {
                "type": "object",
                "properties": {
                    "kelvin": { "type": "number", "minimum": KELVIN_RANGE.0, "maximum": KELVIN_RANGE.1 },
                    "scale": { "type": ["number", "null"], "minimum": KELVIN_SCALE_RANGE.0, "maximum": KELVIN_SCALE_RANGE.1, "description": "the luminance Y (default 1)" }
                },
                "required": ["kelvin"],
                "additionalProperties": false
            }
        ]
    })
);

/// A world-space vector.
pub struct Vector;
schema_from!(
    Vector,
    "Vector",
    json!({
        "type": "array",
        "items": { "type": "number", "minimum": -COORDINATE, "maximum": COORDINATE },
        "minItems": 3,
        "maxItems": 3,
        "description": "[x, y, z], world units (right-handed, y up)"
    })
);

/// A component at least 1e-12 in magnitude, written without `not` (which
/// schema-driven generators such as schemathesis cannot always invert): "an
/// array `contains` one" says "at least 1e-12 long", the parser's rule for a
/// direction, from the safe side (a vector the schema takes, the parser takes).
fn non_zero() -> Value {
    json!({ "anyOf": [
        { "type": "number", "minimum": 1e-12 },
        { "type": "number", "maximum": -1e-12 }
    ] })
}

/// A direction: a vector that is not zero (the parser also refuses one
/// shorter than 1e-12, which JSON Schema cannot measure).
pub struct Direction;
impl JsonSchema for Direction {
    fn schema_name() -> Cow<'static, str> {
        Cow::Borrowed("Direction")
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let vector = generator.subschema_for::<Vector>();
        json_schema!({ "allOf": [vector], "contains": non_zero(), "description": "a non-zero [x, y, z]: some component at least 1e-12 in magnitude" })
    }
}

/// `[a0, a1, a2]`.
pub struct Attenuation;
schema_from!(
    Attenuation,
    "Attenuation",
    json!({
        "type": "array",
        "items": channel(F32_MAX),
        "minItems": 3,
        "maxItems": 3,
        "contains": { "type": "number", "exclusiveMinimum": 0 },
        "description": "[a0, a1, a2] of 1 / (a0 + a1 d + a2 d^2), not all zero"
    })
);

/// `{ properties: { field: {"type": "null"} } }` for each field: absent or
/// null only (the parser reads null as absent).
fn only_null(fields: &[&str]) -> Value {
    let properties: Map<String, Value> = fields
        .iter()
        .map(|f| ((*f).to_owned(), json!({ "type": "null" })))
        .collect();
    json!({ "properties": properties })
}

/// "`name` is present and one of `values`".
fn is_one_of(name: &str, values: Value) -> Value {
    json!({ "properties": { name: { "enum": values } }, "required": [name] })
}

/// Adds `rules` to a schema's `allOf`.
fn add_rules(schema: &mut Schema, rules: Vec<Value>) {
    let mut all: Vec<Value> = match schema.remove("allOf") {
        Some(Value::Array(existing)) => existing,
        _ => Vec::new(),
    };
    all.extend(rules);
    schema.insert("allOf".into(), Value::Array(all));
}

/// A light's fields by kind (an absent kind is a point light), and a spot
/// light without a direction aims at the origin, so it must not sit there.
pub fn light_rules(schema: &mut Schema) {
    let point = json!({
        "anyOf": [
            { "not": { "required": ["kind"] } },
            is_one_of("kind", json!(["point", null]))
        ]
    });
    add_rules(
        schema,
        vec![
            json!({ "if": point, "then": only_null(&["direction", "cutoff_deg", "exponent"]) }),
            json!({
                "if": is_one_of("kind", json!(["directional"])),
                "then": only_null(&["position", "attenuation", "cutoff_deg", "exponent"])
            }),
            json!({
                "if": {
                    "allOf": [
                        is_one_of("kind", json!(["spot"])),
                        { "anyOf": [
                            { "not": { "required": ["direction"] } },
                            { "properties": { "direction": { "type": "null" } } }
                        ] }
                    ]
                },
                "then": { "properties": { "position": { "contains": non_zero() } } }
            }),
        ],
    );
}

/// Which format each space exists for (contract 6.4), and PQ is 16 bits only.
pub fn output_rules(schema: &mut Schema) {
    add_rules(
        schema,
        vec![
            json!({
                "if": is_one_of("space", json!(["rec2020", "acescg"])),
                "then": { "properties": { "format": { "enum": ["exr", null] } } }
            }),
            json!({
                "if": is_one_of("space", json!(["rec2100-pq"])),
                "then": { "properties": {
                    "format": { "enum": ["png", null] },
                    "bits": { "enum": [16, null] }
                } }
            }),
            // Contract 7.1: false colour is written as sRGB codes.
            json!({
                "if": is_one_of("view", json!(["false-colour"])),
                "then": { "properties": { "space": { "enum": ["srgb", null] } } }
            }),
        ],
    );
}

/// `tolerance` only with `samples: "auto"`.
pub fn request_rules(schema: &mut Schema) {
    add_rules(
        schema,
        vec![json!({
            "if": { "properties": { "tolerance": { "type": "number" } }, "required": ["tolerance"] },
            "then": { "properties": { "samples": { "const": "auto" } }, "required": ["samples"] }
        })],
    );
}

/// `output.bits`.
pub struct Bits;
schema_from!(Bits, "Bits", json!({ "type": "integer", "enum": [8, 16] }));

/// `output.layers`.
pub struct LayerList;
impl JsonSchema for LayerList {
    fn schema_name() -> Cow<'static, str> {
        Cow::Borrowed("LayerList")
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let layer = generator.subschema_for::<super::WireLayer>();
        json_schema!({ "type": "array", "items": layer, "uniqueItems": true, "maxItems": 5 })
    }
}

schema_from!(
    WireWhole,
    "Dimension",
    // An integer field takes any whole number (`39.0` is 39): JSON Schema's
    // "integer" means exactly that.
    json!({ "type": "integer", "minimum": 1, LIMIT_KEY: "max_dimension" })
);

schema_from!(
    WireSamples,
    "Samples",
    json!({
        "description": "rays per pixel, or \"auto\": adaptive, up to 64",
        "oneOf": [
            { "type": "integer", "minimum": 1, LIMIT_KEY: "max_samples" },
            { "const": "auto" }
        ]
    })
);

impl JsonSchema for super::WireLights {
    fn schema_name() -> Cow<'static, str> {
        Cow::Borrowed("Lights")
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let light = generator.subschema_for::<super::WireLight>();
        let rigs: Vec<&str> = super::rig_names().collect();
        json_schema!({
            "description": "a list of lights ([] is valid: ambient only), or the name of a lighting rig (contract 7.2; GET /v1/rigs lists each one's lights)",
            "oneOf": [
                { "type": "array", "items": light, LIMIT_KEY: "max_lights" },
                { "enum": rigs }
            ]
        })
    }
}

impl JsonSchema for WireFloor {
    fn schema_name() -> Cow<'static, str> {
        Cow::Borrowed("Floor")
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let object = generator.subschema_for::<super::WireFloorObject>();
        json_schema!({
            "description": "the plane y = the shape's lowest point: true (default material), false (none) or { material }",
            "oneOf": [{ "type": "boolean" }, object]
        })
    }
}

schema_from!(
    WireBackground,
    "Background",
    json!({
        "description": "linear RGBA, straight alpha; [r, g, b] means alpha 1",
        "type": "array",
        "prefixItems": [channel(F32_MAX), channel(F32_MAX), channel(F32_MAX), channel(1.0)],
        "items": false,
        "minItems": 3,
        "maxItems": 4
    })
);

/// The request's JSON Schema for a server with `limits`. With
/// `definitions_path` (`"/components/schemas/"`) the shared definitions are
/// referenced there instead of `#/$defs/`, and returned apart, for an
/// OpenAPI document; without it they stay in the schema's `$defs`.
pub fn request_schema(
    limits: &Limits,
    definitions_path: Option<&str>,
) -> (Value, Map<String, Value>) {
    let settings = schemars::generate::SchemaSettings::draft2020_12().with(|s| {
        if let Some(path) = definitions_path {
            s.definitions_path = path.to_owned().into();
        }
    });
    let mut generator = settings.into_generator();
    let mut root = generator.root_schema_for::<WireRequest>().to_value();
    let mut definitions = generator.take_definitions(true);
    if let Some(Value::Object(defs)) = root.get_mut("$defs").map(Value::take) {
        definitions.extend(defs);
    }
    if let Value::Object(map) = &mut root {
        map.remove("$defs");
        let rules = RULES_BEYOND_THE_SCHEMA
            .iter()
            .map(|r| format!("- {r}"))
            .collect::<Vec<_>>()
            .join("\n");
        let description = format!(
            "A swatch render request (contract sections 4 and 6). Every field is optional (null means absent); unknown fields are refused. Rules JSON Schema cannot express, checked by the service (422 with the field's path, 413 for the budget):\n{rules}"
        );
        map.insert("description".into(), Value::String(description));
    }
    fill_limits(&mut root, limits);
    for value in definitions.values_mut() {
        fill_limits(value, limits);
    }
    if let (Value::Object(_), None) = (&root, definitions_path) {
        if !definitions.is_empty() {
            root["$defs"] = Value::Object(definitions.clone());
        }
    }
    (root, definitions)
}

/// Replaces every `x-swatch-limit` marker with the bound it names.
fn fill_limits(value: &mut Value, limits: &Limits) {
    match value {
        Value::Object(map) => {
            if let Some(Value::String(name)) = map.remove(LIMIT_KEY) {
                let (key, bound) = match name.as_str() {
                    "max_dimension" => ("maximum", u64::from(limits.max_dimension)),
                    "max_samples" => ("maximum", u64::from(limits.max_samples)),
                    "max_lights" => ("maxItems", limits.max_lights as u64),
                    _ => return,
                };
                map.insert(key.into(), bound.into());
            }
            map.values_mut().for_each(|v| fill_limits(v, limits));
        }
        Value::Array(items) => items.iter_mut().for_each(|v| fill_limits(v, limits)),
        _ => {}
    }
}
