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

pub use canonical::{canonical_compare_json, canonical_json, canonical_sheet_json};
pub use error::{Error, ErrorKind};

pub use wire::{
    compare_schema, parse, parse_compare, parse_compared_request, parse_sheet, parse_with_limits,
    request_schema, rig_names, rigs_json, sheet_schema, Limits, COMPARE_RULES, MAX_CELLS,
    RULES_BEYOND_THE_SCHEMA,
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
    /// `output.frames` is set: the answer is a turntable, an animated PNG
    /// (contract 7.4), and has no EXR form.
    pub animated: bool,
}

/// Why a request has no answer in a format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NoAnswer {
    /// The request's space has no form in that format.
    #[error("{} has no {} form", .space.name(), .format.name())]
    Space {
        /// The request's space.
        space: Space,
        /// The format it lacks.
        format: Format,
    },
    /// A turntable is an animated PNG: an EXR answer has no frames.
    #[error("a turntable is an animated PNG: an EXR answer has no frames")]
    Animated,
}

impl NoAnswer {
    /// The request's error: 422 at the field that rules the format out.
    pub fn error(self) -> Error {
        match self {
            NoAnswer::Space { .. } => Error::invalid("output.space", self.to_string()),
            NoAnswer::Animated => Error::invalid("output.frames", self.to_string()),
        }
    }
}

impl Output {
    /// The encoding of an answer in `format`: the one place a format the
    /// request cannot have is refused, where its space does not exist in
    /// that format or the request is a turntable and the format is EXR
    /// (negotiation and the CLI decide the format, see `server::negotiate`
    /// and `main.rs`; the parser already refused a named format either rules
    /// out). Every job takes an encoding resolved here.
    pub fn encoding(&self, format: Format) -> Result<Encoding, NoAnswer> {
        let lacks = NoAnswer::Space {
            space: self.space,
            format,
        };
        match format {
            Format::Png => self
                .space
                .png()
                .map(|space| Encoding::Png(PngOptions { space, ..self.png }))
                .ok_or(lacks),
            Format::Exr if self.animated => Err(NoAnswer::Animated),
            Format::Exr => self
                .space
                .exr()
                .map(|space| Encoding::Exr(ExrOptions { space, ..self.exr }))
                .ok_or(lacks),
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
    /// `output.frames`: the camera's orbit of an animated PNG (contract 7.4).
    pub turntable: Option<Turntable>,
}

/// An animated PNG whose frames orbit the camera (contract 7.4): frame `k`
/// is the still with `camera.position` rotated about the axis through
/// `camera.target` along `camera.up` by `k * 360 / frames` degrees,
/// counter-clockwise seen from the tip of `up`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Turntable {
    /// Frames, in [2, 360].
    pub frames: u32,
    /// Frames per second (each frame shows for `1 / fps` s), in [1, 60].
    pub fps: u32,
    /// The orbit's centre, `camera.target`, world units.
    pub target: DVec3,
    /// The orbit's unit axis: `camera.up`, normalised as the camera's
    /// lowering normalises it (so a frame's camera is the one the request
    /// with that frame's position would get, bit for bit).
    pub axis: DVec3,
}

impl Turntable {
    /// The camera position of frame `k` (`k < frames`) for the still's
    /// `position`: Rodrigues' rotation of `v = position - target` about the
    /// unit `axis` by `θ = k * 360 / frames` degrees,
    /// `v cos θ + (axis × v) sin θ + axis (axis · v)(1 − cos θ)`, plus
    /// `target`. Frame 0 is `position` itself (not `target + v`, which may
    /// differ in the last bit), and quarter turns use exact sines and
    /// cosines (f64's `cos(π/2)` is 6e-17, not 0).
    pub fn position(&self, position: DVec3, k: u32) -> DVec3 {
        if k.is_multiple_of(self.frames) {
            return position;
        }
        let (sin, cos) = sin_cos_degrees(f64::from(k) * 360.0 / f64::from(self.frames));
        let v = position - self.target;
        let axis = self.axis;
        self.target + v * cos + axis.cross(v) * sin + axis * (axis.dot(v) * (1.0 - cos))
    }
}

/// `(sin, cos)` of an angle in degrees, exact at multiples of 90.
fn sin_cos_degrees(degrees: f64) -> (f64, f64) {
    let turn = degrees.rem_euclid(360.0);
    if turn == 0.0 {
        (0.0, 1.0)
    } else if turn == 90.0 {
        (1.0, 0.0)
    } else if turn == 180.0 {
        (0.0, -1.0)
    } else if turn == 270.0 {
        (-1.0, 0.0)
    } else {
        turn.to_radians().sin_cos()
    }
}

impl Camera {
    /// The camera at `position` looking at `target` with `up` (unit) as
    /// contract section 3 builds it: `f = normalize(target − position)`,
    /// `r = normalize(f × up)`, `u = r × f`; `None` when there is no view
    /// direction or `up` is parallel to it (`|f × up| < 1e-6`: near 0 the
    /// right vector is noise).
    pub fn looking_at(
        position: DVec3,
        target: DVec3,
        up: DVec3,
        tan_half_fov: f64,
    ) -> Option<Camera> {
        let to_target = target - position;
        if to_target.length() < 1e-9 * position.length().max(1.0) {
            return None;
        }
        let forward = to_target.normalize();
        let side = forward.cross(up);
        if side.length() < 1e-6 {
            return None;
        }
        let right = side.normalize();
        Some(Camera {
            position,
            forward,
            right,
            up: right.cross(forward),
            tan_half_fov,
        })
    }
}

impl Scene {
    /// Frame `k` of a turntable: this scene with the camera at the frame's
    /// position and no turntable; the scene itself for a still. The parser
    /// checked every frame's camera, so the fallback to the still's camera
    /// is never taken.
    pub fn frame(&self, k: u32) -> Scene {
        let mut frame = self.clone();
        frame.turntable = None;
        if let Some(turntable) = &self.turntable {
            let position = turntable.position(self.camera.position, k);
            if let Some(camera) = Camera::looking_at(
                position,
                turntable.target,
                turntable.axis,
                self.camera.tan_half_fov,
            ) {
                frame.camera = camera;
            }
        }
        frame
    }

    /// Images this request renders: its frames, or 1.
    pub fn images(&self) -> u32 {
        self.turntable.map_or(1, |t| t.frames)
    }
}

/// A validated contact sheet (contract 7.3): cells of one size and output,
/// laid out row by row from the top-left, `gap` pixels apart.
#[derive(Clone, Debug, PartialEq)]
pub struct Sheet {
    /// The cells' requests, 1 to [`MAX_CELLS`], every one of the same width,
    /// height and output, none a turntable.
    pub cells: Vec<Scene>,
    /// Cells per row, in [1, 64].
    pub columns: u32,
    /// Pixels between neighbouring cells, in [0, 256].
    pub gap: u32,
    /// The gaps' linear RGBA, straight alpha in [0, 1].
    pub background: [f64; 4],
}

impl Sheet {
    /// Rows of cells: `ceil(cells / columns)`.
    pub fn rows(&self) -> u32 {
        (self.cells.len() as u32).div_ceil(self.columns)
    }

    /// The first cell, whose width, height and output every cell shares.
    pub fn first(&self) -> &Scene {
        &self.cells[0]
    }

    /// The sheet's width in pixels: `columns` cells and the gaps between them.
    pub fn width(&self) -> u64 {
        let columns = u64::from(self.columns);
        columns * u64::from(self.first().width) + (columns - 1) * u64::from(self.gap)
    }

    /// The sheet's height in pixels.
    pub fn height(&self) -> u64 {
        let rows = u64::from(self.rows());
        rows * u64::from(self.first().height) + (rows - 1) * u64::from(self.gap)
    }

    /// The `Sheet-Layout` header's value: `columns=C; rows=R; cell=WxH; gap=G`.
    pub fn layout(&self) -> String {
        format!(
            "columns={}; rows={}; cell={}x{}; gap={}",
            self.columns,
            self.rows(),
            self.first().width,
            self.first().height,
            self.gap
        )
    }
}

/// A validated comparison (contract 8.1): two stills of one width, height
/// and display class, each answered as its PNG, and the tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// The first image's request.
    pub a: Scene,
    /// The second's.
    pub b: Scene,
    /// Delta E above which a pixel is over: finite, > 0.
    pub threshold: f64,
    /// The fraction of pixels that may be over, in [0, 1].
    pub allow: f64,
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
