//! Validated scene description: the domain types every renderer function takes.
//!
//! Values here hold their invariants by construction (they are only built by
//! [`parse`] from the wire form in `wire/`), so the renderer never re-checks a
//! range. Angles are radians, colours are linear Rec.709 RGB.

mod canonical;
mod error;
mod hex;
mod wire;

use glam::DVec3;

use crate::encode::{Encoding, ExrOptions, Format, PngOptions, Space};
use crate::geometry::Preset;

pub use canonical::canonical_json;
pub use error::{Error, ErrorKind};
pub use wire::{
    parse, parse_with_limits, request_schema, rig_names, rigs_json, Limits, RULES_BEYOND_THE_SCHEMA,
};

/// A linear Rec.709 RGB triple, one value per channel (no transfer function).
pub type Rgb = [f64; 3];

/// Reflection coefficients of the simple lighting model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Ambient reflection coefficient, each channel in [0, 1].
    pub ka: Rgb,
    /// Diffuse reflection coefficient, each channel in [0, 1].
    pub kd: Rgb,
    /// Specular reflection coefficient, each channel in [0, 1].
    pub ks: Rgb,
    /// Phong specular exponent, finite and >= 0.
    pub ns: f64,
}

/// Radial attenuation `1 / (a0 + a1 d + a2 d^2)`: finite, >= 0, not all zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attenuation {
    /// Constant term.
    pub a0: f64,
    /// Linear term (per world unit).
    pub a1: f64,
    /// Quadratic term (per world unit squared).
    pub a2: f64,
}

impl Attenuation {
    /// `[1, 0, 0]`: no attenuation.
    pub const NONE: Attenuation = Attenuation {
        a0: 1.0,
        a1: 0.0,
        a2: 0.0,
    };

    /// True when the factor is 1 at every distance, so the renderer may skip it.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }
}

/// One light source; intensities are linear RGB, may exceed 1 (HDR).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// An isotropic point light.
    Point {
        /// World position.
        position: DVec3,
        /// Linear RGB intensity, each channel finite and >= 0.
        intensity: Rgb,
        /// Radial attenuation.
        attenuation: Attenuation,
    },
    /// A point light restricted to a cone, with `cos^exponent` falloff inside it.
    Spot {
        /// World position.
        position: DVec3,
        /// Unit axis of the cone, pointing away from the light.
        direction: DVec3,
        /// Linear RGB intensity.
        intensity: Rgb,
        /// Radial attenuation.
        attenuation: Attenuation,
        /// `cos(cutoff)`, cutoff in (0, 90] degrees; a point is lit when `cos phi >= cos_cutoff`.
        cos_cutoff: f64,
        /// Falloff exponent, finite and >= 0.
        exponent: f64,
    },
    /// A light at infinity: constant direction, no attenuation.
    Directional {
        /// Unit direction the light travels in.
        direction: DVec3,
        /// Linear RGB intensity.
        intensity: Rgb,
    },
}

impl Light {
    /// The light's RGB intensity.
    pub fn intensity(&self) -> Rgb {
        match *self {
            Light::Point { intensity, .. }
            | Light::Spot { intensity, .. }
            | Light::Directional { intensity, .. } => intensity,
        }
    }
}

/// A pinhole camera as the contract's section 3 defines it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position in world units.
    pub position: DVec3,
    /// Unit forward vector `f`.
    pub forward: DVec3,
    /// Unit right vector `r = normalize(f x up)`.
    pub right: DVec3,
    /// Unit up vector `u = r x f`.
    pub up: DVec3,
    /// `tan(fov / 2)`, the half-height of the image plane at distance 1.
    pub tan_half_fov: f64,
}

/// How many rays each pixel gets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Samples {
    /// A fixed count per pixel, >= 1.
    Fixed(u32),
    /// Adaptive: at most `max` rays, stop when the estimate is within `tolerance`.
    Auto {
        /// Target half-width of the display-space error, in 8-bit code units / 255.
        tolerance: f64,
        /// Upper bound on rays per pixel.
        max: u32,
        /// How a pixel its first four rays leave uncertain is refined.
        refinement: Refinement,
    },
}

/// How `samples: "auto"` refines a pixel whose 2 x 2 first pass is uncertain.
/// Either way a refined pixel's value is a fixed pattern's value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Refinement {
    /// Straight to the full `max`-ray pattern (the v1.0 rule, the default:
    /// its bytes are those of every earlier `"auto"` answer).
    #[default]
    Full,
    /// Through the 4 x 4 grid first, except pixels that hold an edge: a
    /// pixel that 16 rays settle keeps the 16-ray value; the rest take the
    /// full pattern. A library variant for the speed-accuracy chart (no
    /// request field: measured, it saves almost nothing at the same accuracy).
    Graded,
}

impl Samples {
    /// The largest number of rays one pixel can take (the pixel-budget factor).
    pub fn max_per_pixel(&self) -> u32 {
        match *self {
            Samples::Fixed(n) => n,
            Samples::Auto { max, .. } => max,
        }
    }
}

/// The output a request asks for: its format, if it names one, and the
/// settings of either format. [`Output::encoding`] resolves it, once the format
/// is decided, into what the encoder consumes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output {
    /// The format the request named, or `None` to let `Accept` (or the CLI's
    /// file extension) decide.
    pub format: Option<Format>,
    /// The PNG settings (exposure, bits), used when the answer is a PNG.
    pub png: PngOptions,
    /// The EXR settings (precision, compression), used when it is an EXR.
    pub exr: ExrOptions,
    /// The colour space asked for (its PNG and EXR forms are in `png.space`
    /// and `exr.space` where it has them).
    pub space: Space,
}

impl Output {
    /// The encoding of an answer in `format`, or `None` where the request's
    /// space does not exist in that format (negotiation and the CLI decide
    /// the format, see `server::negotiate` and `main.rs`; the parser already
    /// refused a named format the space lacks).
    pub fn encoding(&self, format: Format) -> Option<Encoding> {
        match format {
            Format::Png => self
                .space
                .png()
                .map(|space| Encoding::Png(PngOptions { space, ..self.png })),
            Format::Exr => self
                .space
                .exr()
                .map(|space| Encoding::Exr(ExrOptions { space, ..self.exr })),
        }
    }
}

/// A complete validated render request.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The preview shape.
    pub geometry: Preset,
    /// The floor's material, when the request asks for one.
    pub floor: Option<Material>,
    /// Image width in pixels, >= 1.
    pub width: u32,
    /// Image height in pixels, >= 1.
    pub height: u32,
    /// Rays per pixel.
    pub samples: Samples,
    /// The pinhole camera.
    pub camera: Camera,
    /// Ambient intensity `Ia`, linear RGB.
    pub ambient: Rgb,
    /// The shape's material.
    pub material: Material,
    /// The lights, possibly none.
    pub lights: Vec<Light>,
    /// Linear RGBA for rays that miss, straight alpha in [0, 1].
    pub background: [f64; 4],
    /// Whether each light's term is multiplied by its visibility (contract 6.1).
    pub shadows: bool,
    /// Encoding choices.
    pub output: Output,
}

/// The presets a request's `geometry` may name, each with its definition and
/// floor height, as `GET /v1/geometry` lists them.
pub fn presets_json() -> serde_json::Value {
    let presets: Vec<_> = Preset::ALL
        .iter()
        .map(|&p| {
            serde_json::json!({
                "name": p.name(), "definition": p.description(), "floor_y": p.floor_height()
            })
        })
        .collect();
    serde_json::json!({
        "presets": presets, "units": "world units, right-handed, y up, centred at the origin"
    })
}
