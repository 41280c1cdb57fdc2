//! The wire form of a render request and its lowering into a validated [`Scene`].
//!
//! Parsing happens in three passes so each failure gets the right kind:
//! 1. syntax only (`IgnoredAny`): a body that is not JSON is [`ErrorKind::Syntax`]
//!    with line and column; numbers are scanned, not converted, so `1e999` passes;
//! 2. typed deserialisation with path tracking: wrong types, unknown fields and
//!    numbers outside f64 (`1e999`) are [`ErrorKind::Invalid`] with their path;
//! 3. lowering: every range of the contract, with the path of the field.

use glam::DVec3;
use schemars::JsonSchema;
use serde::de::{self, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

use super::hex::decode_hex;
use crate::colour::{kelvin_rgb, KELVIN_RANGE};
use crate::encode::{Bits, Compression, Layers, Precision, Space};

use super::{
    Attenuation, Camera, Encoding, Error, ErrorKind, ExrOptions, Format, Light, Material, Output,
    PngOptions, Preset, Refinement, Rgb, Samples, Scene,
};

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
    if let Err(e) = serde_json::from_slice::<IgnoredAny>(body) {
        return Err(Error {
            kind: ErrorKind::Syntax,
            path: None,
            message: format!("the body is not valid JSON: {e}"),
        });
    }
    let mut deserializer = serde_json::Deserializer::from_slice(body);
    let wire: WireRequest = serde_path_to_error::deserialize(&mut deserializer).map_err(|e| {
        let path = e.path().to_string();
        let path = if path == "." { String::new() } else { path };
        Error::invalid(path, e.into_inner().to_string())
    })?;
    wire.lower(limits)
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
    /// `[]` is valid: ambient only.
    #[schemars(extend("x-swatch-limit" = "max_lights"))]
    lights: Option<Vec<WireLight>>,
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
    /// EXR only: each layer at most once.
    #[schemars(with = "Option<schema::LayerList>")]
    layers: Option<Vec<WireLayer>>,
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

impl WirePreset {
    fn lower(self) -> Preset {
        match self {
            WirePreset::Sphere => Preset::Sphere,
            WirePreset::Cube => Preset::Cube,
            WirePreset::Cylinder => Preset::Cylinder,
            WirePreset::Torus => Preset::Torus,
            WirePreset::Plane => Preset::Plane,
        }
    }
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
    /// The colour's luminance Y (the colour must stay within f32's range).
    #[schemars(range(min = 0.0))]
    scale: Option<f64>,
}

/// An integer field (contract section 4): any JSON number whose value is a
/// whole number, so `39` and `39.0` (and `3.9e1`) are both 39, as JSON Schema
/// counts integers; the field's own range is checked where it is lowered, so
/// `-1` gets the same message as `0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct WireWhole(i128);

#[path = "schema.rs"]
mod schema;
pub use schema::{request_schema, RULES_BEYOND_THE_SCHEMA};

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

// ---------------------------------------------------------------------------
// Lowering: defaults and ranges.

/// The preset when `geometry` is absent.
const DEFAULT_GEOMETRY: Preset = Preset::Sphere;
/// `width` and `height` when absent, pixels.
const DEFAULT_DIMENSION: u32 = 512;
/// Rays per pixel when `samples` is absent: the pixel centre, as the contract's `samples: 1`.
const DEFAULT_SAMPLES: u32 = 1;
/// Most rays one pixel may take with `samples: "auto"` (lower if the service's limit is).
const AUTO_MAX_SAMPLES: u32 = 64;
/// `Ia` when `ambient` is absent, linear per channel.
const DEFAULT_AMBIENT: Rgb = [0.05; 3];
/// `background` when absent: transparent black, linear straight RGBA.
const DEFAULT_BACKGROUND: [f64; 4] = [0.0; 4];
/// A colour temperature's `scale` (its luminance Y) when absent.
const DEFAULT_KELVIN_SCALE: f64 = 1.0;
/// `shadows` when absent: the lecture's local model, no visibility term.
const DEFAULT_SHADOWS: bool = false;
/// `output.exposure` when absent, stops.
const DEFAULT_EXPOSURE: f64 = 0.0;
/// `output.bits` when absent.
const DEFAULT_BITS: u32 = 8;
/// `camera.target` when absent, world units.
const DEFAULT_CAMERA_TARGET: [f64; 3] = [0.0; 3];
/// `camera.up` when absent.
const DEFAULT_CAMERA_UP: [f64; 3] = [0.0, 1.0, 0.0];
/// A light's `kind` when absent.
const DEFAULT_LIGHT_KIND: LightKind = LightKind::Point;
/// A light's `intensity` when absent, linear per channel.
const DEFAULT_INTENSITY: Rgb = [1.0; 3];
/// A spot light's `exponent` when absent (OpenGL's is 0; the contract's is 1).
const DEFAULT_SPOT_EXPONENT: f64 = 1.0;

/// The default camera frames the radius-1 sphere with a margin (it spans ~72% of the height).
const DEFAULT_CAMERA_POSITION: [f64; 3] = [0.0, 0.0, 4.0];
const DEFAULT_FOV_DEG: f64 = 40.0;
/// Default light position (point and spot): above, right of and in front of the object.
const DEFAULT_LIGHT_POSITION: [f64; 3] = [3.0, 3.0, 4.0];
const DEFAULT_SPOT_CUTOFF_DEG: f64 = 30.0;
const DEFAULT_DIRECTIONAL_DIRECTION: [f64; 3] = [0.0, -1.0, -1.0];

/// Red plastic with a white highlight; ka = kd so the ambient keeps the hue.
const DEFAULT_MATERIAL: Material = Material {
    ka: [0.8, 0.1, 0.1],
    kd: [0.8, 0.1, 0.1],
    ks: [0.5, 0.5, 0.5],
    ns: 64.0,
};

/// The contract's floor material: ka = kd = 0.5, ks = 0.
const DEFAULT_FLOOR_MATERIAL: Material = Material {
    ka: [0.5, 0.5, 0.5],
    kd: [0.5, 0.5, 0.5],
    ks: [0.0, 0.0, 0.0],
    ns: 1.0,
};

/// Default lights when `lights` is absent: a white key light up and to the right,
/// and a dim fill from the upper left so the shadow side keeps its shape.
fn default_lights() -> Vec<Light> {
    vec![
        Light::Point {
            position: DVec3::from(DEFAULT_LIGHT_POSITION),
            intensity: [1.0; 3],
            attenuation: Attenuation::NONE,
        },
        Light::Directional {
            direction: DVec3::new(1.0, -0.5, -1.0).normalize(),
            intensity: [0.2; 3],
        },
    ]
}

fn join(parent: &str, field: &str) -> String {
    if parent.is_empty() {
        field.to_owned()
    } else {
        format!("{parent}.{field}")
    }
}

/// A finite f64 that also fits f32, so the f32 shading variant and the f32 EXR
/// can hold every input.
fn finite_f32(path: &str, v: f64) -> Result<f64, Error> {
    if !v.is_finite() || v.abs() > f64::from(f32::MAX) {
        return Err(Error::invalid(
            path,
            format!("must be a finite number, got {v}"),
        ));
    }
    Ok(v)
}

fn colour_in(path: &str, c: &WireColour, lo: f64, hi: Option<f64>) -> Result<Rgb, Error> {
    let rgb = match c {
        WireColour::Rgb(rgb) => rgb,
        WireColour::Kelvin(k) => return kelvin_colour(path, k, hi.is_some()),
    };
    let mut out = [0.0f64; 3];
    for (i, (&v, o)) in rgb.iter().zip(&mut out).enumerate() {
        let p = format!("{path}[{i}]");
        let value = finite_f32(&p, v)?;
        let ok = v >= lo && hi.is_none_or(|hi| v <= hi);
        if !ok {
            let range = match hi {
                Some(hi) => format!("in [{lo}, {hi}]"),
                None => format!(">= {lo}"),
            };
            return Err(Error::invalid(p, format!("must be {range}, got {v}")));
        }
        *o = value;
    }
    Ok(out)
}

/// A colour temperature (section 6.2) where a colour may exceed 1; a
/// reflectance (`bounded`) refuses it.
fn kelvin_colour(path: &str, k: &WireKelvin, bounded: bool) -> Result<Rgb, Error> {
    if bounded {
        return Err(Error::invalid(
            path,
            "a reflectance is [r, g, b], a number or a hex colour: a colour temperature \
             ({\"kelvin\": T}) is for light intensities and ambient only",
        ));
    }
    let (lo, hi) = KELVIN_RANGE;
    if !(k.kelvin >= lo && k.kelvin <= hi) {
        return Err(Error::invalid(
            join(path, "kelvin"),
            format!("must be in [{lo}, {hi}] kelvin, got {}", k.kelvin),
        ));
    }
    let scale = k.scale.unwrap_or(DEFAULT_KELVIN_SCALE);
    let rgb = kelvin_rgb(k.kelvin, scale);
    // A huge scale must not make a channel past f32's range (the EXR's type).
    let limit = f64::from(f32::MAX);
    if !(scale >= 0.0 && rgb.iter().all(|v| v.is_finite() && *v <= limit)) {
        return Err(Error::invalid(
            join(path, "scale"),
            format!("must be finite, >= 0 and keep the colour within f32's range, got {scale:e}"),
        ));
    }
    Ok(rgb)
}

fn vector(path: &str, v: [f64; 3]) -> Result<DVec3, Error> {
    for (i, &x) in v.iter().enumerate() {
        if !x.is_finite() || x.abs() > 1e12 {
            return Err(Error::invalid(
                format!("{path}[{i}]"),
                format!("must be a finite number of magnitude at most 1e12, got {x}"),
            ));
        }
    }
    Ok(DVec3::from(v))
}

fn direction(path: &str, v: [f64; 3]) -> Result<DVec3, Error> {
    let d = vector(path, v)?;
    // Below this length normalisation loses all precision; such a vector has no direction.
    if d.length() < 1e-12 {
        return Err(Error::invalid(
            path,
            format!("must be a non-zero vector, got {v:?}"),
        ));
    }
    Ok(d.normalize())
}

fn non_negative(path: &str, v: f64) -> Result<f64, Error> {
    if !v.is_finite() || v < 0.0 || v > f64::from(f32::MAX) {
        return Err(Error::invalid(
            path,
            format!("must be finite and >= 0, got {v}"),
        ));
    }
    Ok(v)
}

impl WireMaterial {
    fn lower(&self, path: &str, default: Material) -> Result<Material, Error> {
        let coefficient = |field: &str, c: &Option<WireColour>, d: Rgb| -> Result<Rgb, Error> {
            c.as_ref()
                .map_or(Ok(d), |c| colour_in(&join(path, field), c, 0.0, Some(1.0)))
        };
        Ok(Material {
            ka: coefficient("ka", &self.ka, default.ka)?,
            kd: coefficient("kd", &self.kd, default.kd)?,
            ks: coefficient("ks", &self.ks, default.ks)?,
            ns: match self.ns {
                Some(ns) => non_negative(&join(path, "ns"), ns)?,
                None => default.ns,
            },
        })
    }
}

impl WireCamera {
    fn lower(&self) -> Result<Camera, Error> {
        let position = vector(
            "camera.position",
            self.position.unwrap_or(DEFAULT_CAMERA_POSITION),
        )?;
        let target = vector(
            "camera.target",
            self.target.unwrap_or(DEFAULT_CAMERA_TARGET),
        )?;
        let up = direction("camera.up", self.up.unwrap_or(DEFAULT_CAMERA_UP))?;
        let fov_deg = self.fov_deg.unwrap_or(DEFAULT_FOV_DEG);
        if !(fov_deg > 0.0 && fov_deg < 180.0) {
            return Err(Error::invalid(
                "camera.fov_deg",
                format!("must be in (0, 180), got {fov_deg}"),
            ));
        }
        let to_target = target - position;
        if to_target.length() < 1e-9 * position.length().max(1.0) {
            return Err(Error::invalid(
                "camera.target",
                "must differ from camera.position (the camera has no view direction)",
            ));
        }
        let forward = to_target.normalize();
        let side = forward.cross(up);
        // |f x up| is the sine of the angle between them; near 0 the right vector is noise.
        if side.length() < 1e-6 {
            return Err(Error::invalid(
                "camera.up",
                "must not be parallel to the view direction (target - position)",
            ));
        }
        let right = side.normalize();
        Ok(Camera {
            position,
            forward,
            right,
            up: right.cross(forward),
            tan_half_fov: (fov_deg.to_radians() / 2.0).tan(),
        })
    }
}

impl WireLight {
    fn lower(&self, path: &str) -> Result<Light, Error> {
        let kind = self.kind.unwrap_or(DEFAULT_LIGHT_KIND);
        let kind_name = match kind {
            LightKind::Point => "point",
            LightKind::Spot => "spot",
            LightKind::Directional => "directional",
        };
        let not_for = |field: &str, present: bool| -> Result<(), Error> {
            if present {
                return Err(Error::invalid(
                    join(path, field),
                    format!("does not apply to a {kind_name} light"),
                ));
            }
            Ok(())
        };
        let intensity = match &self.intensity {
            Some(c) => colour_in(&join(path, "intensity"), c, 0.0, None)?,
            None => DEFAULT_INTENSITY,
        };
        let attenuation = || -> Result<Attenuation, Error> {
            let Some(a) = self.attenuation else {
                return Ok(Attenuation::NONE);
            };
            let p = join(path, "attenuation");
            for (i, &x) in a.iter().enumerate() {
                non_negative(&format!("{p}[{i}]"), x)?;
            }
            if a == [0.0; 3] {
                return Err(Error::invalid(
                    p,
                    "must not be all zero (the light would be infinite)",
                ));
            }
            Ok(Attenuation {
                a0: a[0],
                a1: a[1],
                a2: a[2],
            })
        };
        let position = || {
            vector(
                &join(path, "position"),
                self.position.unwrap_or(DEFAULT_LIGHT_POSITION),
            )
        };
        match kind {
            LightKind::Point => {
                not_for("direction", self.direction.is_some())?;
                not_for("cutoff_deg", self.cutoff_deg.is_some())?;
                not_for("exponent", self.exponent.is_some())?;
                Ok(Light::Point {
                    position: position()?,
                    intensity,
                    attenuation: attenuation()?,
                })
            }
            LightKind::Spot => {
                let position = position()?;
                // By default a spot aims at the object at the origin.
                let aim = self.direction.unwrap_or((-position).to_array());
                let direction = direction(&join(path, "direction"), aim)?;
                let cutoff_deg = self.cutoff_deg.unwrap_or(DEFAULT_SPOT_CUTOFF_DEG);
                if !(cutoff_deg > 0.0 && cutoff_deg <= 90.0) {
                    return Err(Error::invalid(
                        join(path, "cutoff_deg"),
                        format!("must be in (0, 90], got {cutoff_deg}"),
                    ));
                }
                let exponent = non_negative(
                    &join(path, "exponent"),
                    self.exponent.unwrap_or(DEFAULT_SPOT_EXPONENT),
                )?;
                Ok(Light::Spot {
                    position,
                    direction,
                    intensity,
                    attenuation: attenuation()?,
                    // Exactly 0 at 90 degrees, so the cone is the closed half-space.
                    cos_cutoff: if cutoff_deg == 90.0 {
                        0.0
                    } else {
                        cutoff_deg.to_radians().cos()
                    },
                    exponent,
                })
            }
            LightKind::Directional => {
                not_for("position", self.position.is_some())?;
                not_for("attenuation", self.attenuation.is_some())?;
                not_for("cutoff_deg", self.cutoff_deg.is_some())?;
                not_for("exponent", self.exponent.is_some())?;
                let direction = direction(
                    &join(path, "direction"),
                    self.direction.unwrap_or(DEFAULT_DIRECTIONAL_DIRECTION),
                )?;
                Ok(Light::Directional {
                    direction,
                    intensity,
                })
            }
        }
    }
}

impl WireOutput {
    fn lower(&self) -> Result<Output, Error> {
        let exposure = self.exposure.unwrap_or(DEFAULT_EXPOSURE);
        // 2^±126 keeps the scale factor a normal f32.
        if !(exposure.is_finite() && exposure.abs() <= 126.0) {
            return Err(Error::invalid(
                "output.exposure",
                format!("must be in [-126, 126] stops, got {exposure}"),
            ));
        }
        let space = match self.space {
            None => Space::default(),
            Some(WireSpace::Srgb) => Space::Srgb,
            Some(WireSpace::DisplayP3) => Space::DisplayP3,
            Some(WireSpace::Rec2020) => Space::Rec2020,
            Some(WireSpace::Acescg) => Space::Acescg,
            Some(WireSpace::Rec2100Pq) => Space::Rec2100Pq,
        };
        let format = self.format.map(|f| match f {
            WireFormat::Png => Format::Png,
            WireFormat::Exr => Format::Exr,
        });
        if let Some(format) = format.filter(|&f| !space.has(f)) {
            let other = Format::ALL
                .into_iter()
                .find(|&f| space.has(f))
                .unwrap_or(format);
            return Err(Error::invalid(
                "output.space",
                format!(
                    "{} exists only as {}, but output.format is {}",
                    space.name(),
                    other.name(),
                    format.name()
                ),
            ));
        }
        // PQ is 16 bits only, and 16 is its default.
        let default_bits = if space == Space::Rec2100Pq {
            16
        } else {
            DEFAULT_BITS
        };
        let bits = match self.bits.map_or(i128::from(default_bits), |w| w.0) {
            16 => Bits::Sixteen,
            8 if space == Space::Rec2100Pq => {
                return Err(Error::invalid(
                    "output.bits",
                    "rec2100-pq is 16 bits only (8 bits would band an HDR range)",
                ))
            }
            8 => Bits::Eight,
            other => {
                return Err(Error::invalid(
                    "output.bits",
                    format!("must be 8 or 16, got {other}"),
                ))
            }
        };
        let precision = match self.precision {
            None => Precision::default(),
            Some(WirePrecision::Float) => Precision::Float,
            Some(WirePrecision::Half) => Precision::Half,
        };
        let compression = match self.compression {
            None => Compression::default(),
            Some(WireCompression::None) => Compression::None,
            Some(WireCompression::Rle) => Compression::Rle,
            Some(WireCompression::Zips) => Compression::Zips,
            Some(WireCompression::Zip) => Compression::Zip,
            Some(WireCompression::Piz) => Compression::Piz,
            Some(WireCompression::Pxr24) => Compression::Pxr24,
        };
        let mut layers = Layers::default();
        for (i, &layer) in self.layers.iter().flatten().enumerate() {
            let slot = match layer {
                WireLayer::Ambient => &mut layers.ambient,
                WireLayer::Diffuse => &mut layers.diffuse,
                WireLayer::Specular => &mut layers.specular,
                WireLayer::Normal => &mut layers.normal,
                WireLayer::Depth => &mut layers.depth,
            };
            if *slot {
                return Err(Error::invalid(
                    format!("output.layers[{i}]"),
                    "names a layer already in the list",
                ));
            }
            *slot = true;
        }
        Ok(Output {
            format,
            png: PngOptions {
                exposure,
                bits,
                space: space.png().unwrap_or_default(),
            },
            exr: ExrOptions {
                precision,
                compression,
                space: space.exr().unwrap_or_default(),
                layers,
            },
            space,
        })
    }
}

/// Default adaptive tolerance: half an 8-bit code in display space.
const DEFAULT_AUTO_TOLERANCE: f64 = 0.5 / 255.0;

impl WireRequest {
    fn lower(self, limits: &Limits) -> Result<Scene, Error> {
        let dimension = |name: &str, v: Option<WireWhole>| -> Result<u32, Error> {
            let v = v.map_or(i128::from(DEFAULT_DIMENSION), |w| w.0);
            match u32::try_from(v) {
                Ok(v) if (1..=limits.max_dimension).contains(&v) => Ok(v),
                _ => Err(Error::invalid(
                    name,
                    format!("must be in [1, {}], got {v}", limits.max_dimension),
                )),
            }
        };
        let width = dimension("width", self.width)?;
        let height = dimension("height", self.height)?;
        let default_samples = WireSamples::Count(WireWhole(i128::from(DEFAULT_SAMPLES)));
        let samples = match self.samples.unwrap_or(default_samples) {
            WireSamples::Count(WireWhole(n)) => {
                let Some(n) = u32::try_from(n)
                    .ok()
                    .filter(|n| (1..=limits.max_samples).contains(n))
                else {
                    return Err(Error::invalid(
                        "samples",
                        format!(
                            "must be in [1, {}] or \"auto\", got {n}",
                            limits.max_samples
                        ),
                    ));
                };
                if self.tolerance.is_some() {
                    return Err(Error::invalid(
                        "tolerance",
                        "only applies to samples: \"auto\"",
                    ));
                }
                Samples::Fixed(n)
            }
            WireSamples::Auto => {
                let tolerance = self.tolerance.unwrap_or(DEFAULT_AUTO_TOLERANCE);
                if !(tolerance.is_finite() && tolerance > 0.0 && tolerance <= 1.0) {
                    return Err(Error::invalid(
                        "tolerance",
                        format!("must be in (0, 1] (display-space units), got {tolerance}"),
                    ));
                }
                Samples::Auto {
                    tolerance,
                    max: limits.max_samples.min(AUTO_MAX_SAMPLES),
                    // Graded refinement is a library variant, for the chart.
                    refinement: Refinement::Full,
                }
            }
        };
        let floor = match self.floor {
            None | Some(WireFloor::Flag(false)) => None,
            Some(WireFloor::Flag(true)) => Some(DEFAULT_FLOOR_MATERIAL),
            Some(WireFloor::Object(f)) => Some(match f.material {
                Some(m) => m.lower("floor.material", DEFAULT_FLOOR_MATERIAL)?,
                None => DEFAULT_FLOOR_MATERIAL,
            }),
        };
        let camera = self.camera.unwrap_or_default().lower()?;
        let ambient = match &self.ambient {
            Some(c) => colour_in("ambient", c, 0.0, None)?,
            None => DEFAULT_AMBIENT,
        };
        let material = match &self.material {
            Some(m) => m.lower("material", DEFAULT_MATERIAL)?,
            None => DEFAULT_MATERIAL,
        };
        let lights = match &self.lights {
            None => default_lights(),
            Some(list) => {
                if list.len() > limits.max_lights {
                    return Err(Error::invalid(
                        "lights",
                        format!("at most {} lights, got {}", limits.max_lights, list.len()),
                    ));
                }
                list.iter()
                    .enumerate()
                    .map(|(i, l)| l.lower(&format!("lights[{i}]")))
                    .collect::<Result<_, _>>()?
            }
        };
        let background = match self.background {
            None => DEFAULT_BACKGROUND,
            Some(WireBackground(v)) => {
                let mut out = [0.0f64; 4];
                for (i, (&x, o)) in v.iter().zip(&mut out).enumerate() {
                    let p = format!("background[{i}]");
                    *o = non_negative(&p, x)?;
                    if i == 3 && x > 1.0 {
                        return Err(Error::invalid(
                            p,
                            format!("alpha must be in [0, 1], got {x}"),
                        ));
                    }
                }
                out
            }
        };
        let output = self.output.unwrap_or_default().lower()?;

        let rays = u64::from(width) * u64::from(height) * u64::from(samples.max_per_pixel());
        if rays > limits.max_rays {
            return Err(Error {
                kind: ErrorKind::OverLimit,
                path: None,
                message: format!(
                    "width x height x samples = {rays} is over the budget of {} rays",
                    limits.max_rays
                ),
            });
        }
        Ok(Scene {
            geometry: self.geometry.map_or(DEFAULT_GEOMETRY, WirePreset::lower),
            floor,
            width,
            height,
            samples,
            camera,
            ambient,
            material,
            lights,
            background,
            shadows: self.shadows.unwrap_or(DEFAULT_SHADOWS),
            output,
        })
    }
}

// ---------------------------------------------------------------------------
// Canonical form: what a validated request renders, as JSON.

/// The validated request and its resolved encoding as one canonical JSON text:
/// two requests that render to the same bytes (defaults written out or left
/// implicit, keys in any order, `#fff` or `[1, 1, 1]`) give the same text, so
/// it keys caches and ETags. Numbers print as the shortest text that reads back
/// as the same f64. Every struct is destructured without `..`, so a new field
/// cannot be left out of the key without a compile error.
pub fn canonical_json(scene: &Scene, encoding: &Encoding) -> String {
    use serde_json::{json, Value};
    let v3 = |v: DVec3| json!([v.x, v.y, v.z]);
    let material = |m: &Material| {
        let Material { ka, kd, ks, ns } = *m;
        json!({ "ka": ka, "kd": kd, "ks": ks, "ns": ns })
    };
    let attenuation = |a: Attenuation| {
        let Attenuation { a0, a1, a2 } = a;
        json!([a0, a1, a2])
    };
    let light = |l: &Light| match *l {
        Light::Point {
            position,
            intensity,
            attenuation: a,
        } => json!({
            "kind": "point", "position": v3(position), "intensity": intensity,
            "attenuation": attenuation(a),
        }),
        Light::Spot {
            position,
            direction,
            intensity,
            attenuation: a,
            cos_cutoff,
            exponent,
        } => {
            json!({
                "kind": "spot", "position": v3(position), "direction": v3(direction),
                "intensity": intensity, "attenuation": attenuation(a),
                "cos_cutoff": cos_cutoff, "exponent": exponent,
            })
        }
        Light::Directional {
            direction,
            intensity,
        } => json!({
            "kind": "directional", "direction": v3(direction), "intensity": intensity,
        }),
    };
    let Scene {
        geometry,
        floor,
        width,
        height,
        samples,
        camera,
        ambient,
        material: object,
        lights,
        background,
        shadows,
        // Resolved into `encoding`: the format the request named is one way
        // to reach the same answer as the one negotiation picked.
        output: _,
    } = scene;
    let Camera {
        position,
        forward,
        right,
        up,
        tan_half_fov,
    } = *camera;
    let samples = match *samples {
        Samples::Fixed(n) => json!(n),
        // What the parser gives leaves the refinement out, as before.
        Samples::Auto {
            tolerance,
            max,
            refinement: Refinement::Full,
        } => {
            json!({ "auto": { "tolerance": tolerance, "max": max } })
        }
        Samples::Auto {
            tolerance,
            max,
            refinement: Refinement::Graded,
        } => {
            json!({ "auto": { "tolerance": tolerance, "max": max, "refinement": "graded" } })
        }
    };
    let encoding = match *encoding {
        Encoding::Png(PngOptions {
            exposure,
            bits,
            space,
        }) => json!({ "png": {
            "exposure": exposure, "bits": format!("{bits:?}"), "space": format!("{space:?}")
        } }),
        Encoding::Exr(ExrOptions {
            precision,
            compression,
            space,
            layers,
        }) => json!({ "exr": {
            "precision": format!("{precision:?}"), "compression": format!("{compression:?}"),
            "space": format!("{space:?}"), "layers": format!("{layers:?}")
        } }),
    };
    let canonical: Value = json!({
        "geometry": geometry.name(),
        "floor": floor.as_ref().map(material),
        "width": width,
        "height": height,
        "samples": samples,
        "camera": {
            "position": v3(position), "forward": v3(forward), "right": v3(right),
            "up": v3(up), "tan_half_fov": tan_half_fov,
        },
        "ambient": ambient,
        "material": material(object),
        "lights": lights.iter().map(light).collect::<Vec<_>>(),
        "background": background,
        "shadows": shadows,
        "encoding": encoding,
    });
    canonical.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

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
