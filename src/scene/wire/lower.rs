//! Lowering: the wire form into validated domain types, every range of the
//! contract checked with the path of its field (degrees become radians here).

use glam::DVec3;

use super::checks::{colour_in, direction, join, non_negative, vector};
use super::defaults::*;
use super::rigs::{rig_lights, rig_names};
use super::Limits;
use super::{
    LightKind, WireBackground, WireCamera, WireColour, WireCompression, WireFloor, WireFormat,
    WireLayer, WireLight, WireLights, WireMaterial, WireOutput, WirePrecision, WirePreset,
    WireRequest, WireSamples, WireSpace, WireView, WireWhole,
};
use crate::colour::view::View;
use crate::encode::{Bits, Compression, ExrOptions, Format, Layers, PngOptions, Precision, Space};
use crate::geometry::Preset;
use crate::scene::{
    Attenuation, Camera, Error, ErrorKind, Light, Material, Output, Refinement, Rgb, Samples,
    Scene, Turntable,
};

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
    /// The camera, and the target and unit up it was built from (a
    /// turntable orbits about them).
    fn lower(&self) -> Result<(Camera, DVec3, DVec3), Error> {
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
        let tan_half_fov = (fov_deg.to_radians() / 2.0).tan();
        Ok((
            camera_at(position, target, up, tan_half_fov, "")?,
            target,
            up,
        ))
    }
}

/// [`Camera::looking_at`], its failures named at their fields (`at` says
/// which frame of a turntable, when it is one).
pub(super) fn camera_at(
    position: DVec3,
    target: DVec3,
    up: DVec3,
    tan_half_fov: f64,
    at: &str,
) -> Result<Camera, Error> {
    Camera::looking_at(position, target, up, tan_half_fov).ok_or_else(|| {
        if (target - position).length() < 1e-9 * position.length().max(1.0) {
            Error::invalid(
                "camera.target",
                format!("must differ from camera.position{at} (the camera has no view direction)"),
            )
        } else {
            Error::invalid(
                "camera.up",
                format!("must not be parallel to the view direction (target - position){at}"),
            )
        }
    })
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

impl LightKind {
    /// The request's name for the kind (`lights[i].kind`).
    fn name(self) -> &'static str {
        match self {
            LightKind::Point => "point",
            LightKind::Spot => "spot",
            LightKind::Directional => "directional",
        }
    }
}

impl WireLight {
    fn lower(&self, path: &str) -> Result<Light, Error> {
        let kind = self.kind.unwrap_or(DEFAULT_LIGHT_KIND);
        let intensity = match &self.intensity {
            Some(c) => colour_in(&join(path, "intensity"), c, 0.0, None)?,
            None => DEFAULT_INTENSITY,
        };
        match kind {
            LightKind::Point => {
                let fields = [
                    ("direction", self.direction.is_some()),
                    ("cutoff_deg", self.cutoff_deg.is_some()),
                    ("exponent", self.exponent.is_some()),
                ];
                refuse_fields(path, kind, &fields)?;
                Ok(Light::Point {
                    position: self.position(path)?,
                    intensity,
                    attenuation: self.attenuation(path)?,
                })
            }
            LightKind::Spot => self.lower_spot(path, intensity),
            LightKind::Directional => {
                let fields = [
                    ("position", self.position.is_some()),
                    ("attenuation", self.attenuation.is_some()),
                    ("cutoff_deg", self.cutoff_deg.is_some()),
                    ("exponent", self.exponent.is_some()),
                ];
                refuse_fields(path, kind, &fields)?;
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

    fn lower_spot(&self, path: &str, intensity: Rgb) -> Result<Light, Error> {
        let position = self.position(path)?;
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
            attenuation: self.attenuation(path)?,
            // Exactly 0 at 90 degrees, so the cone is the closed half-space.
            cos_cutoff: if cutoff_deg == 90.0 {
                0.0
            } else {
                cutoff_deg.to_radians().cos()
            },
            exponent,
        })
    }

    fn position(&self, path: &str) -> Result<DVec3, Error> {
        vector(
            &join(path, "position"),
            self.position.unwrap_or(DEFAULT_LIGHT_POSITION),
        )
    }

    fn attenuation(&self, path: &str) -> Result<Attenuation, Error> {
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
    }
}

impl WireSpace {
    fn lower(self) -> Space {
        match self {
            WireSpace::Srgb => Space::Srgb,
            WireSpace::DisplayP3 => Space::DisplayP3,
            WireSpace::Rec2020 => Space::Rec2020,
            WireSpace::Acescg => Space::Acescg,
            WireSpace::Rec2100Pq => Space::Rec2100Pq,
        }
    }
}

impl WireFormat {
    fn lower(self) -> Format {
        match self {
            WireFormat::Png => Format::Png,
            WireFormat::Exr => Format::Exr,
        }
    }
}

impl WirePrecision {
    fn lower(self) -> Precision {
        match self {
            WirePrecision::Float => Precision::Float,
            WirePrecision::Half => Precision::Half,
        }
    }
}

impl WireView {
    fn lower(self) -> View {
        match self {
            WireView::Standard => View::Standard,
            WireView::PbrNeutral => View::PbrNeutral,
            WireView::Aces2 => View::Aces2,
            WireView::FalseColour => View::FalseColour,
        }
    }
}

impl WireCompression {
    fn lower(self) -> Compression {
        match self {
            WireCompression::None => Compression::None,
            WireCompression::Rle => Compression::Rle,
            WireCompression::Zips => Compression::Zips,
            WireCompression::Zip => Compression::Zip,
            WireCompression::Piz => Compression::Piz,
            WireCompression::Pxr24 => Compression::Pxr24,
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
        let space = self.space.map_or_else(Space::default, WireSpace::lower);
        let format = self.format.map(WireFormat::lower);
        if let Some(format) = format.filter(|&f| !space.has(f)) {
            return Err(Error::invalid(
                "output.space",
                format!(
                    "{} exists only as {}, but output.format is {}",
                    space.name(),
                    space.first_format().name(),
                    format.name()
                ),
            ));
        }
        let view = self.view.map_or_else(View::default, WireView::lower);
        if view == View::FalseColour && space != Space::Srgb {
            return Err(Error::invalid(
                "output.view",
                format!(
                    "false-colour is written as sRGB codes: it needs output.space srgb, not {}",
                    space.name()
                ),
            ));
        }
        Ok(Output {
            animated: self.frames.is_some(),
            format,
            png: PngOptions {
                exposure,
                bits: self.bits(space)?,
                space: space.png().unwrap_or_default(),
                view,
            },
            exr: ExrOptions {
                precision: self
                    .precision
                    .map_or_else(Precision::default, WirePrecision::lower),
                compression: self
                    .compression
                    .map_or_else(Compression::default, WireCompression::lower),
                space: space.exr().unwrap_or_default(),
                layers: self.layers()?,
            },
            space,
        })
    }

    fn bits(&self, space: Space) -> Result<Bits, Error> {
        // PQ is 16 bits only, and 16 is its default.
        let default_bits = if space == Space::Rec2100Pq {
            16
        } else {
            DEFAULT_BITS
        };
        match self.bits.map_or(i128::from(default_bits), |w| w.0) {
            16 => Ok(Bits::Sixteen),
            8 if space == Space::Rec2100Pq => Err(Error::invalid(
                "output.bits",
                "rec2100-pq is 16 bits only (8 bits would band an HDR range)",
            )),
            8 => Ok(Bits::Eight),
            other => Err(Error::invalid(
                "output.bits",
                format!("must be 8 or 16, got {other}"),
            )),
        }
    }

    fn layers(&self) -> Result<Layers, Error> {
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
        Ok(layers)
    }
}

impl WireRequest {
    /// The validated scene; `limits` bound its size.
    pub(super) fn lower(&self, limits: &Limits) -> Result<Scene, Error> {
        let width = dimension("width", self.width, limits)?;
        let height = dimension("height", self.height, limits)?;
        let samples = self.samples(limits)?;
        let floor = self.floor()?;
        let (camera, target, up) = self
            .camera
            .as_ref()
            .map_or_else(|| WireCamera::default().lower(), WireCamera::lower)?;
        let ambient = match &self.ambient {
            Some(c) => colour_in("ambient", c, 0.0, None)?,
            None => DEFAULT_AMBIENT,
        };
        let material = match &self.material {
            Some(m) => m.lower("material", DEFAULT_MATERIAL)?,
            None => DEFAULT_MATERIAL,
        };
        let lights = self.lights(limits)?;
        let background = self.background()?;
        let output = self
            .output
            .as_ref()
            .map_or_else(|| WireOutput::default().lower(), WireOutput::lower)?;
        let turntable = self.turntable(&camera, target, up, &output)?;
        let images = turntable.map_or(1, |t| t.frames);
        within_ray_budget(width, height, &samples, images, limits)?;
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
            turntable,
        })
    }

    /// `output.frames` and `output.fps` (contract 7.4): every frame's
    /// camera is checked here, so rendering a frame cannot fail.
    fn turntable(
        &self,
        camera: &Camera,
        target: DVec3,
        up: DVec3,
        output: &Output,
    ) -> Result<Option<Turntable>, Error> {
        let wire = self.output.as_ref();
        let fps = match wire.and_then(|o| o.fps) {
            None => DEFAULT_FPS,
            Some(WireWhole(v)) => match u32::try_from(v) {
                Ok(v) if (1..=60).contains(&v) => v,
                _ => {
                    return Err(Error::invalid(
                        "output.fps",
                        format!("must be in [1, 60] frames per second, got {v}"),
                    ))
                }
            },
        };
        let Some(WireWhole(frames)) = wire.and_then(|o| o.frames) else {
            return Ok(None);
        };
        let frames = match u32::try_from(frames) {
            Ok(v) if (2..=360).contains(&v) => v,
            _ => {
                return Err(Error::invalid(
                    "output.frames",
                    format!("must be in [2, 360], got {frames}"),
                ))
            }
        };
        if output.format == Some(Format::Exr) || output.space.png().is_none() {
            return Err(Error::invalid(
                "output.frames",
                "a turntable is an animated PNG: an EXR answer has no frames",
            ));
        }
        let turntable = Turntable {
            frames,
            fps,
            target,
            axis: up,
        };
        for k in 1..frames {
            let position = turntable.position(camera.position, k);
            let at = format!(" in frame {k} of output.frames");
            vector("camera.position", position.to_array())
                .map_err(|e| Error::invalid("camera.position", format!("{}{at}", e.message)))?;
            camera_at(position, target, up, camera.tan_half_fov, &at)?;
        }
        Ok(Some(turntable))
    }

    fn samples(&self, limits: &Limits) -> Result<Samples, Error> {
        let default_samples = WireSamples::Count(WireWhole(i128::from(DEFAULT_SAMPLES)));
        match self.samples.as_ref().unwrap_or(&default_samples) {
            &WireSamples::Count(WireWhole(n)) => {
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
                Ok(Samples::Fixed(n))
            }
            WireSamples::Auto => {
                let tolerance = self.tolerance.unwrap_or(DEFAULT_AUTO_TOLERANCE);
                if !(tolerance.is_finite() && tolerance > 0.0 && tolerance <= 1.0) {
                    return Err(Error::invalid(
                        "tolerance",
                        format!("must be in (0, 1] (display-space units), got {tolerance}"),
                    ));
                }
                Ok(Samples::Auto {
                    tolerance,
                    max: limits.max_samples.min(AUTO_MAX_SAMPLES),
                    // Graded refinement is a library variant, for the chart.
                    refinement: Refinement::Full,
                })
            }
        }
    }

    fn floor(&self) -> Result<Option<Material>, Error> {
        Ok(match &self.floor {
            None | Some(WireFloor::Flag(false)) => None,
            Some(WireFloor::Flag(true)) => Some(DEFAULT_FLOOR_MATERIAL),
            Some(WireFloor::Object(f)) => Some(match &f.material {
                Some(m) => m.lower("floor.material", DEFAULT_FLOOR_MATERIAL)?,
                None => DEFAULT_FLOOR_MATERIAL,
            }),
        })
    }

    fn lights(&self, limits: &Limits) -> Result<Vec<Light>, Error> {
        let rig;
        let list = match &self.lights {
            None => return Ok(default_lights()),
            Some(WireLights::List(list)) => list,
            Some(WireLights::Rig(name)) if name == "default" => return Ok(default_lights()),
            Some(WireLights::Rig(name)) => {
                rig = rig_lights(name).ok_or_else(|| {
                    let names: Vec<&str> = rig_names().collect();
                    Error::invalid(
                        "lights",
                        format!(
                            "no rig {name:?}: one of {}, or a list of lights",
                            names.join(", ")
                        ),
                    )
                })?;
                &rig
            }
        };
        if list.len() > limits.max_lights {
            return Err(Error::invalid(
                "lights",
                format!("at most {} lights, got {}", limits.max_lights, list.len()),
            ));
        }
        list.iter()
            .enumerate()
            .map(|(i, l)| l.lower(&format!("lights[{i}]")))
            .collect()
    }

    fn background(&self) -> Result<[f64; 4], Error> {
        match self.background {
            Some(WireBackground(v)) => background_rgba("background", v),
            None => Ok(DEFAULT_BACKGROUND),
        }
    }
}

/// A background (a render's, or a sheet's gaps): linear RGBA, straight
/// alpha, each value finite and >= 0, alpha at most 1.
pub(super) fn background_rgba(path: &str, v: [f64; 4]) -> Result<[f64; 4], Error> {
    let mut out = [0.0f64; 4];
    for (i, (&x, o)) in v.iter().zip(&mut out).enumerate() {
        let p = format!("{path}[{i}]");
        *o = non_negative(&p, x)?;
        if i == 3 && x > 1.0 {
            return Err(Error::invalid(
                p,
                format!("alpha must be in [0, 1], got {x}"),
            ));
        }
    }
    Ok(out)
}

/// The first of `fields` (name, present in the request) that is present,
/// refused: it does not apply to a `kind` light.
fn refuse_fields(path: &str, kind: LightKind, fields: &[(&str, bool)]) -> Result<(), Error> {
    match fields.iter().find(|(_, present)| *present) {
        Some((field, _)) => Err(Error::invalid(
            join(path, field),
            format!("does not apply to a {} light", kind.name()),
        )),
        None => Ok(()),
    }
}

/// `width` or `height`: in [1, `limits.max_dimension`].
fn dimension(name: &str, v: Option<WireWhole>, limits: &Limits) -> Result<u32, Error> {
    let v = v.map_or(i128::from(DEFAULT_DIMENSION), |w| w.0);
    match u32::try_from(v) {
        Ok(v) if (1..=limits.max_dimension).contains(&v) => Ok(v),
        _ => Err(Error::invalid(
            name,
            format!("must be in [1, {}], got {v}", limits.max_dimension),
        )),
    }
}

/// The request's rays (`width x height x` the most samples a pixel takes)
/// within the budget: over it is [`ErrorKind::OverLimit`], not invalid.
fn within_ray_budget(
    width: u32,
    height: u32,
    samples: &Samples,
    images: u32,
    limits: &Limits,
) -> Result<(), Error> {
    let per_image = u64::from(width) * u64::from(height) * u64::from(samples.max_per_pixel());
    let rays = per_image * u64::from(images);
    if rays <= limits.max_rays {
        return Ok(());
    }
    let budget = super::checks::thousands(limits.max_rays);
    let message = if images > 1 {
        // A turntable: name the frames, and how many fit at this size.
        format!(
            "the turntable would take {} rays ({images} frames of width x height x samples = {}), over the budget of {budget}: at most {} output.frames at this size and sampling",
            super::checks::thousands(rays),
            super::checks::thousands(per_image),
            limits.max_rays / per_image.max(1)
        )
    } else {
        format!(
            "width x height x samples = {} is over the budget of {budget} rays",
            super::checks::thousands(rays)
        )
    };
    Err(Error {
        kind: ErrorKind::OverLimit,
        path: None,
        message,
    })
}
