//! The contract's defaults: what an absent field of a request means.

use glam::DVec3;

use super::LightKind;
use crate::geometry::Preset;
use crate::scene::{Attenuation, Light, Material, Rgb};

/// The preset when `geometry` is absent.
pub(super) const DEFAULT_GEOMETRY: Preset = Preset::Sphere;
/// `width` and `height` when absent, pixels.
pub(super) const DEFAULT_DIMENSION: u32 = 512;
/// Rays per pixel when `samples` is absent: the pixel centre, as the contract's `samples: 1`.
pub(super) const DEFAULT_SAMPLES: u32 = 1;
/// Most rays one pixel may take with `samples: "auto"` (lower if the service's limit is).
pub(super) const AUTO_MAX_SAMPLES: u32 = 64;
/// `Ia` when `ambient` is absent, linear per channel.
pub(super) const DEFAULT_AMBIENT: Rgb = [0.05; 3];
/// `background` when absent: transparent black, linear straight RGBA.
pub(super) const DEFAULT_BACKGROUND: [f64; 4] = [0.0; 4];
/// A colour temperature's `scale` (its luminance Y) when absent.
pub(super) const DEFAULT_KELVIN_SCALE: f64 = 1.0;
/// `shadows` when absent: the lecture's local model, no visibility term.
pub(super) const DEFAULT_SHADOWS: bool = false;
/// `output.exposure` when absent, stops.
pub(super) const DEFAULT_EXPOSURE: f64 = 0.0;
/// `output.fps` when absent: a turntable's frames per second.
pub(super) const DEFAULT_FPS: u32 = 24;
/// `output.bits` when absent.
pub(super) const DEFAULT_BITS: u32 = 8;
/// `camera.target` when absent, world units.
pub(super) const DEFAULT_CAMERA_TARGET: [f64; 3] = [0.0; 3];
/// `camera.up` when absent.
pub(super) const DEFAULT_CAMERA_UP: [f64; 3] = [0.0, 1.0, 0.0];
/// A light's `kind` when absent.
pub(super) const DEFAULT_LIGHT_KIND: LightKind = LightKind::Point;
/// A light's `intensity` when absent, linear per channel.
pub(super) const DEFAULT_INTENSITY: Rgb = [1.0; 3];
/// A spot light's `exponent` when absent (OpenGL's is 0; the contract's is 1).
pub(super) const DEFAULT_SPOT_EXPONENT: f64 = 1.0;

/// The default camera frames the radius-1 sphere with a margin (it spans ~72% of the height).
pub(super) const DEFAULT_CAMERA_POSITION: [f64; 3] = [0.0, 0.0, 4.0];
pub(super) const DEFAULT_FOV_DEG: f64 = 40.0;
/// Default light position (point and spot): above, right of and in front of the object.
pub(super) const DEFAULT_LIGHT_POSITION: [f64; 3] = [3.0, 3.0, 4.0];
pub(super) const DEFAULT_SPOT_CUTOFF_DEG: f64 = 30.0;
pub(super) const DEFAULT_DIRECTIONAL_DIRECTION: [f64; 3] = [0.0, -1.0, -1.0];

/// Red plastic with a white highlight; ka = kd so the ambient keeps the hue.
pub(super) const DEFAULT_MATERIAL: Material = Material {
    ka: [0.8, 0.1, 0.1],
    kd: [0.8, 0.1, 0.1],
    ks: [0.5, 0.5, 0.5],
    ns: 64.0,
};

/// The contract's floor material: ka = kd = 0.5, ks = 0.
pub(super) const DEFAULT_FLOOR_MATERIAL: Material = Material {
    ka: [0.5, 0.5, 0.5],
    kd: [0.5, 0.5, 0.5],
    ks: [0.0, 0.0, 0.0],
    ns: 1.0,
};

/// Default lights when `lights` is absent: a white key light up and to the right,
/// and a dim fill from the upper left so the shadow side keeps its shape.
pub(super) fn default_lights() -> Vec<Light> {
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

/// Default adaptive tolerance: half an 8-bit code in display space.
pub(super) const DEFAULT_AUTO_TOLERANCE: f64 = 0.5 / 255.0;
