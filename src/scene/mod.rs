//! Validated scene description: the domain types every renderer function takes.
//!
//! Values here hold their invariants by construction (they are only built by
//! [`parse`] from the wire form in `json.rs`), so the renderer never re-checks a
//! range. Angles are radians, colours are linear Rec.709 RGB.

mod colour;
mod error;
mod json;

use glam::DVec3;

pub use colour::{srgb_decode, srgb_encode};
pub use error::{Error, ErrorKind};
pub use json::{parse, parse_with_limits, Limits};

/// A linear Rec.709 RGB triple, one value per channel (no transfer function).
pub type Rgb = [f64; 3];

/// The preview shapes of the contract (section 2), all centred at the origin.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Radius 1.
    Sphere,
    /// Axis-aligned box [-0.8, 0.8]^3.
    Cube,
    /// Axis y, radius 0.8, y in [-1, 1], flat caps.
    Cylinder,
    /// Axis y, major radius 0.75, minor radius 0.25.
    Torus,
    /// Square x, y in [-1, 1] at z = 0, two-sided.
    Plane,
}

impl Preset {
    /// Every preset, in the order the contract lists them.
    pub const ALL: [Preset; 5] = [
        Preset::Sphere,
        Preset::Cube,
        Preset::Cylinder,
        Preset::Torus,
        Preset::Plane,
    ];

    /// The contract's name for the preset.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Sphere => "sphere",
            Preset::Cube => "cube",
            Preset::Cylinder => "cylinder",
            Preset::Torus => "torus",
            Preset::Plane => "plane",
        }
    }

    /// The lowest y of the preset: where the optional floor sits (world units).
    pub fn y_min(self) -> f64 {
        match self {
            Preset::Sphere | Preset::Cylinder | Preset::Plane => -1.0,
            Preset::Cube => -0.8,
            Preset::Torus => -0.25,
        }
    }
}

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
    },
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

/// The encoded file format of the answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// sRGB-encoded PNG, straight alpha.
    Png,
    /// Scene-linear OpenEXR, premultiplied alpha.
    Exr,
}

/// PNG bit depth.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Bits {
    /// 8 bits per channel (the default).
    Eight,
    /// 16 bits per channel.
    Sixteen,
}

/// EXR sample type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// 32-bit float (the default).
    Float,
    /// 16-bit half float; values above 65504 are written as 65504.
    Half,
}

/// EXR compression method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Compression {
    /// Uncompressed (the default: the fastest to write and to read).
    None,
    /// Run-length encoding, lossless.
    Rle,
    /// Zlib per scan line, lossless.
    Zips,
    /// Zlib per 16 scan lines, lossless.
    Zip,
    /// Wavelet, lossless.
    Piz,
    /// 24-bit float, lossy for f32 channels, lossless for half.
    Pxr24,
}

/// What to encode and how; format-specific settings are kept even when the
/// other format is chosen, because they are harmless there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output {
    /// The format the request named, or `None` to let `Accept` decide.
    pub format: Option<Format>,
    /// PNG only: stops of exposure, the image is scaled by `2^exposure` before the OETF.
    pub exposure: f64,
    /// PNG only: bit depth.
    pub bits: Bits,
    /// EXR only: sample type.
    pub precision: Precision,
    /// EXR only: compression.
    pub compression: Compression,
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
    /// Encoding choices.
    pub output: Output,
}
