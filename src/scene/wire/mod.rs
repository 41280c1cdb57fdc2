//! The wire form of a render request: serde structs (every field optional,
//! unknown fields refused) and [`parse`], which reads a body into them and
//! lowers them (`lower.rs`, with the defaults of `defaults.rs`) into a
//! validated [`Scene`]; `schema.rs` describes the same structs as JSON Schema.
//!
//! Parsing happens in three passes so each failure gets the right kind:
//! 1. syntax only (`IgnoredAny`): a body that is not JSON is [`ErrorKind::Syntax`]
//!    with line and column; numbers are scanned, not converted, so `1e999` passes;
//! 2. typed deserialisation with path tracking: wrong types, unknown fields and
//!    numbers outside f64 (`1e999`) are [`ErrorKind::Invalid`] with their path;
//! 3. lowering: every range of the contract, with the path of the field.

mod checks;
mod compare;
mod defaults;
mod lower;
mod paths;
mod rigs;
mod schema;
mod sheet;

use schemars::JsonSchema;
use serde::de::{self, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

use super::hex::decode_hex;
use super::{Error, ErrorKind, Scene};
use crate::colour::{KELVIN_RANGE, KELVIN_SCALE_RANGE};

pub use compare::{compare_schema, parse_compare, parse_compared_request, COMPARE_RULES};
pub use rigs::{rig_names, rigs_json};
pub use schema::{request_schema, RULES_BEYOND_THE_SCHEMA};
pub use sheet::{parse_sheet, sheet_schema, MAX_CELLS};

/// Size bounds a request must keep; the service sets them from its configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Largest `width x height x samples` (rays per image).
    pub max_rays: u64,
    /// Largest width or height in pixels.
    pub max_dimension: u32,
    /// Largest number of lights.
    pub max_lights: usize,
    /// Largest fixed sample count, and the cap for `samples: "auto"`.
    pub max_samples: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            // The CLI's bound (the service sets its own): 8192² at 4 rays, 2048² at 64.
            max_rays: 256 * 1024 * 1024,
            max_dimension: 8192,
            max_lights: 64,
            max_samples: 1024,
        }
    }
}

/// Parses and validates a request body with the default [`Limits`].
pub fn parse(body: &[u8]) -> Result<Scene, Error> {
    parse_with_limits(body, &Limits::default())
}

/// Parses and validates a request body against `limits`.
pub fn parse_with_limits(body: &[u8], limits: &Limits) -> Result<Scene, Error> {
    read::<WireRequest>(body)?.lower(limits)
}

/// Passes 1 and 2 of the module's parse: syntax, then the typed wire form
/// with the path of whatever does not fit (a request's, or a sheet's).
fn read<T: serde::de::DeserializeOwned>(body: &[u8]) -> Result<T, Error> {
    if let Err(e) = serde_json::from_slice::<IgnoredAny>(body) {
        return Err(Error {
            kind: ErrorKind::Syntax,
            path: None,
            message: format!("the body is not valid JSON: {e}"),
        });
    }
    let mut deserializer = serde_json::Deserializer::from_slice(body);
    serde_path_to_error::deserialize(&mut deserializer).map_err(|e| {
        let path = e.path().to_string();
        let path = if path == "." { String::new() } else { path };
        Error::invalid(path, e.into_inner().to_string())
    })
}

// ---------------------------------------------------------------------------
// Wire structs: every field optional, unknown fields refused.

#[derive(Deserialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(transform = schema::request_rules)]
#[schemars(
    title = "RenderRequest",
    description = "A swatch render request (contract sections 4 and 6); every field is optional, and null means absent."
)]
struct WireRequest {
    geometry: Option<WirePreset>,
    floor: Option<WireFloor>,
    width: Option<WireWhole>,
    height: Option<WireWhole>,
    samples: Option<WireSamples>,
    /// Only with `samples: "auto"`: display-space units.
    #[schemars(extend("exclusiveMinimum" = 0, "maximum" = 1))]
    tolerance: Option<f64>,
    camera: Option<WireCamera>,
    /// `Ia`, per channel.
    #[schemars(with = "Option<schema::Intensity>")]
    ambient: Option<WireColour>,
    material: Option<WireMaterial>,
    /// A list (`[]` is valid: ambient only) or a rig's name (contract 7.2).
    lights: Option<WireLights>,
    background: Option<WireBackground>,
    /// Each light's term times its visibility (contract 6.1).
    shadows: Option<bool>,
    output: Option<WireOutput>,
}

#[derive(Deserialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "FloorMaterial")]
struct WireFloorObject {
    material: Option<WireMaterial>,
}

/// `lights`: a list of lights, or the name of a rig (contract 7.2).
enum WireLights {
    List(Vec<WireLight>),
    Rig(String),
}

/// `floor`: `true`/`false` or `{ "material": ... }`.
enum WireFloor {
    Flag(bool),
    Object(WireFloorObject),
}

#[derive(Deserialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Camera")]
struct WireCamera {
    /// World units.
    #[schemars(with = "Option<schema::Vector>")]
    position: Option<[f64; 3]>,
    /// Must differ from `position`.
    #[schemars(with = "Option<schema::Vector>")]
    target: Option<[f64; 3]>,
    /// Non-zero, not parallel to the view direction.
    #[schemars(with = "Option<schema::Direction>")]
    up: Option<[f64; 3]>,
    /// Vertical field of view, degrees.
    #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 180))]
    fov_deg: Option<f64>,
}

#[derive(Deserialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Material")]
struct WireMaterial {
    #[schemars(with = "Option<schema::Reflectance>")]
    ka: Option<WireColour>,
    #[schemars(with = "Option<schema::Reflectance>")]
    kd: Option<WireColour>,
    #[schemars(with = "Option<schema::Reflectance>")]
    ks: Option<WireColour>,
    /// The Phong exponent.
    #[schemars(range(min = 0.0, max = f32::MAX))]
    ns: Option<f64>,
}

#[derive(Deserialize, Clone, Copy, PartialEq, Eq, JsonSchema)]
#[serde(rename_all = "lowercase")]
enum LightKind {
    Point,
    Spot,
    Directional,
}

#[derive(Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Light", transform = schema::light_rules)]
struct WireLight {
    kind: Option<LightKind>,
    /// Point and spot only.
    #[schemars(with = "Option<schema::Vector>")]
    position: Option<[f64; 3]>,
    /// Spot and directional only; non-zero.
    #[schemars(with = "Option<schema::Direction>")]
    direction: Option<[f64; 3]>,
    /// `Is`, per channel; may exceed 1.
    #[schemars(with = "Option<schema::Intensity>")]
    intensity: Option<WireColour>,
    /// Point and spot only: `[a0, a1, a2]` of `1 / (a0 + a1 d + a2 d^2)`, not all zero.
    #[schemars(with = "Option<schema::Attenuation>")]
    attenuation: Option<[f64; 3]>,
    /// Spot only: the cone's half-angle, degrees.
    #[schemars(extend("exclusiveMinimum" = 0, "maximum" = 90))]
    cutoff_deg: Option<f64>,
    /// Spot only: `cos^e` of the angle off the axis.
    #[schemars(range(min = 0.0, max = f32::MAX))]
    exponent: Option<f64>,
}

#[derive(Deserialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Output", transform = schema::output_rules)]
struct WireOutput {
    /// Absent: `Accept` decides, else PNG.
    format: Option<WireFormat>,
    /// PNG only: stops.
    #[schemars(range(min = -126.0, max = 126.0))]
    exposure: Option<f64>,
    /// PNG only: 8 or 16 (16, and only 16, with `rec2100-pq`).
    #[schemars(with = "Option<schema::Bits>")]
    bits: Option<WireWhole>,
    precision: Option<WirePrecision>,
    compression: Option<WireCompression>,
    space: Option<WireSpace>,
    /// PNG only: the display view after exposure (contract 7.1);
    /// `false-colour` with `srgb` only.
    view: Option<WireView>,
    /// EXR only: each layer at most once.
    #[schemars(with = "Option<schema::LayerList>")]
    layers: Option<Vec<WireLayer>>,
    /// PNG only: an animated PNG of this many frames orbiting the camera
    /// about `camera.target` along `camera.up` (contract 7.4).
    #[schemars(with = "Option<u32>", range(min = 2, max = 360))]
    frames: Option<WireWhole>,
    /// Frames per second of a turntable.
    #[schemars(with = "Option<u32>", range(min = 1, max = 60))]
    fps: Option<WireWhole>,
}

#[derive(Deserialize, Clone, Copy, PartialEq, Eq, JsonSchema)]
#[serde(rename_all = "lowercase")]
#[schemars(rename = "Layer")]
enum WireLayer {
    Ambient,
    Diffuse,
    Specular,
    Normal,
    Depth,
}

#[derive(Deserialize, Clone, Copy, JsonSchema)]
#[serde(rename_all = "kebab-case")]
#[schemars(rename = "Space")]
enum WireSpace {
    Srgb,
    DisplayP3,
    Rec2020,
    Acescg,
    Rec2100Pq,
}

/// How scene-linear colour becomes display colour in a PNG (contract 7.1):
/// `standard` clips (the default), `pbr-neutral` is Khronos PBR Neutral,
/// `aces-2.0` the ACES 2.0 Output Transform of the space (SDR 100 nit Rec.709,
/// SDR 100 nit P3-D65, HDR 1000 nit Rec.2020 PQ) as OpenColorIO 2.6 computes
/// it, `false-colour` exposure bands of the luminance (srgb only). No effect
/// on an EXR.
#[derive(Deserialize, Clone, Copy, JsonSchema)]
#[schemars(rename = "View")]
enum WireView {
    #[serde(rename = "standard")]
    Standard,
    #[serde(rename = "pbr-neutral")]
    PbrNeutral,
    #[serde(rename = "aces-2.0")]
    Aces2,
    #[serde(rename = "false-colour")]
    FalseColour,
}

#[derive(Deserialize, Clone, Copy, JsonSchema)]
#[serde(rename_all = "lowercase")]
#[schemars(rename = "Format")]
enum WireFormat {
    Png,
    Exr,
}

#[derive(Deserialize, Clone, Copy, JsonSchema)]
#[serde(rename_all = "lowercase")]
#[schemars(rename = "Precision")]
enum WirePrecision {
    Float,
    Half,
}

#[derive(Deserialize, Clone, Copy, JsonSchema)]
#[serde(rename_all = "lowercase")]
#[schemars(rename = "Compression")]
enum WireCompression {
    None,
    Rle,
    Zips,
    Zip,
    Piz,
    Pxr24,
}

#[derive(Deserialize, Clone, Copy, JsonSchema)]
#[serde(rename_all = "lowercase")]
#[schemars(rename = "Geometry")]
enum WirePreset {
    Sphere,
    Cube,
    Cylinder,
    Torus,
    Plane,
}

/// A colour in any of the contract's forms: `[r, g, b]`, a number or hex
/// (already decoded to linear), or a colour temperature (section 6.2).
enum WireColour {
    Rgb([f64; 3]),
    Kelvin(WireKelvin),
}

/// `{ "kelvin": T, "scale": s }`.
#[derive(Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Kelvin")]
struct WireKelvin {
    /// The black body's temperature, kelvin.
    #[schemars(range(min = KELVIN_RANGE.0, max = KELVIN_RANGE.1))]
    kelvin: f64,
    /// The colour's luminance Y.
    #[schemars(range(min = KELVIN_SCALE_RANGE.0, max = KELVIN_SCALE_RANGE.1))]
    scale: Option<f64>,
}

/// An integer field (contract section 4): any JSON number whose value is a
/// whole number, so `39` and `39.0` (and `3.9e1`) are both 39, as JSON Schema
/// counts integers; the field's own range is checked where it is lowered, so
/// `-1` gets the same message as `0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct WireWhole(i128);

/// The largest magnitude a whole-valued float is read at: every such f64 is an
/// exact i128, and all are far outside every integer field's range.
const WHOLE_LIMIT: f64 = 9_223_372_036_854_775_808.0; // 2^63

/// `samples`: a positive integer or `"auto"`.
enum WireSamples {
    Count(WireWhole),
    Auto,
}

/// [`WireWhole`] from a JSON float: whole values only.
fn whole_from_f64<E: de::Error>(v: f64, expected: &dyn de::Expected) -> Result<WireWhole, E> {
    if v.fract() == 0.0 && v.abs() < WHOLE_LIMIT {
        Ok(WireWhole(v as i128))
    } else {
        Err(E::invalid_value(de::Unexpected::Float(v), expected))
    }
}

impl<'de> Deserialize<'de> for WireWhole {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = WireWhole;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a whole number")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<WireWhole, E> {
                Ok(WireWhole(i128::from(v)))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<WireWhole, E> {
                Ok(WireWhole(i128::from(v)))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<WireWhole, E> {
                whole_from_f64(v, &self)
            }
        }
        d.deserialize_any(V)
    }
}

/// `background`: `[r, g, b, a]` (straight alpha) or `[r, g, b]` (opaque).
struct WireBackground([f64; 4]);

impl<'de> Deserialize<'de> for WireFloor {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = WireFloor;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("true, false or an object { \"material\": ... }")
            }
            fn visit_bool<E: de::Error>(self, v: bool) -> Result<WireFloor, E> {
                Ok(WireFloor::Flag(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<WireFloor, A::Error> {
                WireFloorObject::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(WireFloor::Object)
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for WireLights {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = WireLights;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of lights, or a rig's name (\"studio\", ...)")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<WireLights, E> {
                Ok(WireLights::Rig(v.to_owned()))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<WireLights, A::Error> {
                Vec::<WireLight>::deserialize(de::value::SeqAccessDeserializer::new(seq))
                    .map(WireLights::List)
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for WireColour {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = WireColour;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a colour: [r, g, b] (linear), a number, \"#rrggbb\" / \"#rgb\" (sRGB), \
                     or { \"kelvin\": T, \"scale\": s }",
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<WireColour, E> {
                Ok(WireColour::Rgb([v; 3]))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<WireColour, E> {
                Ok(WireColour::Rgb([v as f64; 3]))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<WireColour, E> {
                Ok(WireColour::Rgb([v as f64; 3]))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<WireColour, E> {
                decode_hex(v).map(WireColour::Rgb).map_err(E::custom)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<WireColour, A::Error> {
                let values = <[f64; 3]>::deserialize(de::value::SeqAccessDeserializer::new(seq))?;
                Ok(WireColour::Rgb(values))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<WireColour, A::Error> {
                WireKelvin::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(WireColour::Kelvin)
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for WireSamples {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = WireSamples;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a positive integer or \"auto\"")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<WireSamples, E> {
                Ok(WireSamples::Count(WireWhole(i128::from(v))))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<WireSamples, E> {
                Ok(WireSamples::Count(WireWhole(i128::from(v))))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<WireSamples, E> {
                whole_from_f64(v, &self).map(WireSamples::Count)
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<WireSamples, E> {
                if v == "auto" {
                    Ok(WireSamples::Auto)
                } else {
                    Err(E::invalid_value(de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for WireBackground {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let values = Vec::<f64>::deserialize(d)?;
        match values[..] {
            [r, g, b, a] => Ok(WireBackground([r, g, b, a])),
            [r, g, b] => Ok(WireBackground([r, g, b, 1.0])),
            _ => Err(de::Error::invalid_length(
                values.len(),
                &"[r, g, b, a] (linear, straight alpha) or [r, g, b]",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Preset;

    fn error(body: &str) -> Error {
        match parse(body.as_bytes()) {
            Ok(_) => panic!("{body} must be refused"),
            Err(e) => e,
        }
    }

    #[test]
    fn an_empty_request_is_a_default_sphere() {
        let scene = parse(b"{}").expect("{} is valid");
        assert_eq!(scene.geometry, Preset::Sphere);
        assert_eq!((scene.width, scene.height), (512, 512));
        assert_eq!(scene.lights.len(), 2);
    }

    #[test]
    fn syntax_errors_give_line_and_column() {
        let e = error("{\n  \"width\": 12,,\n}");
        assert_eq!(e.kind, ErrorKind::Syntax);
        assert!(e.message.contains("line 2"), "{}", e.message);
        assert_eq!(error("").kind, ErrorKind::Syntax);
    }

    #[test]
    fn paths_name_the_offending_field() {
        let cases = [
            (
                r#"{"lights":[{}, {"kind":"spot","cutoff_deg":120}]}"#,
                "lights[1].cutoff_deg",
            ),
            (r#"{"material":{"kd":[0.5, 2, 0]}}"#, "material.kd[1]"),
            (r##"{"material":{"kd":"#12"}}"##, "material.kd"),
            (r#"{"camera":{"fov_deg":"wide"}}"#, "camera.fov_deg"),
            (r#"{"geometry":"teapot"}"#, "geometry"),
            (r#"{"width":-3}"#, "width"),
            (
                r#"{"lights":[{"kind":"directional","attenuation":[1,0,0]}]}"#,
                "lights[0].attenuation",
            ),
            (
                r#"{"lights":[{"attenuation":[0,0,0]}]}"#,
                "lights[0].attenuation",
            ),
            (r#"{"ambient":1e999}"#, "ambient"),
            (r#"{"floor":{"material":{"ns":-1}}}"#, "floor.material.ns"),
            (r#"{"output":{"bits":12}}"#, "output.bits"),
        ];
        for (body, path) in cases {
            let e = error(body);
            assert_eq!(e.kind, ErrorKind::Invalid, "{body}: {e}");
            assert_eq!(e.path.as_deref(), Some(path), "{body}: {e}");
        }
    }

    #[test]
    fn unknown_fields_are_refused_with_their_path() {
        let e = error(r#"{"camera":{"fov":30}}"#);
        assert_eq!(e.kind, ErrorKind::Invalid);
        assert!(e.message.contains("unknown field `fov`"), "{e}");
        assert_eq!(e.path.as_deref(), Some("camera.fov"));
    }

    #[test]
    fn the_pixel_budget_is_over_limit_not_invalid() {
        let limits = Limits {
            max_rays: 1000,
            ..Limits::default()
        };
        let e = parse_with_limits(br#"{"width":100,"height":100}"#, &limits).unwrap_err();
        assert_eq!(e.kind, ErrorKind::OverLimit);
    }
}
