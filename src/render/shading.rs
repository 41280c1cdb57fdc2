//! The simple lighting model of the contract (section 1), per RGB channel.
//!
//! `I = ka Ia + sum_i AFrad_i AFang_i (kd Is_i max(N.L_i, 0) + ks Is_i (V.R_i)^ns)`,
//! with Phong's `R = 2 (N.L) N - L` (not Blinn's half vector) and no specular
//! when `N.L <= 0` or `V.R <= 0`. Generic over the float type so the f32 and f64
//! variants are the same code; the renderer uses f64 by default.
//!
//! Per-light products that do not depend on the point (`kd Is`, `ks Is`, `ka Ia`)
//! are formed once. Terms a scene does not need are skipped only where skipping
//! is exact: a zero `ks Is` adds `+0`, attenuation `[1, 0, 0]` multiplies by 1,
//! a point light's angular factor is 1, and a light with `N.L <= 0` adds 0.

use glam::DVec3;
use num_traits::Float;

use crate::lanes::{Vector, VectorMask, MAX_LANES};
use crate::scene::{Light, Material, Rgb};

/// The float types the shading runs in.
pub trait Real: Float + Send + Sync + std::fmt::Debug + 'static {
    /// Converts from f64 (rounding to nearest).
    fn of(x: f64) -> Self;
    /// Converts to f64 for the film (exact).
    fn to_f64_exact(self) -> f64;
    /// [`Shader::shade`] of the lanes of `active`, widened exactly to f64 lanes
    /// (other lanes unspecified): on vectors for f64, lane by lane for f32 (a
    /// variant of the speed-accuracy chart, not worth its own vector kernels).
    fn shade_lanes<V: Vector>(
        shader: &Shader<Self>,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
    ) -> [V; 3];
}

impl Real for f32 {
    fn of(x: f64) -> Self {
        x as f32
    }
    fn to_f64_exact(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn shade_lanes<V: Vector>(
        shader: &Shader<f32>,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
    ) -> [V; 3] {
        let mut out = [[0.0f32; 3]; MAX_LANES];
        for (i, o) in out.iter_mut().enumerate().take(V::N) {
            if active.lane(i) {
                let at = |v: [V; 3]| v.map(|c| c.lane(i) as f32);
                *o = shader.shade(at(point), at(normal), at(to_eye));
            }
        }
        [0, 1, 2].map(|c| V::from_fn(|i| f64::from(out[i][c])))
    }
}

impl Real for f64 {
    fn of(x: f64) -> Self {
        x
    }
    fn to_f64_exact(self) -> f64 {
        self
    }
    #[inline(always)]
    fn shade_lanes<V: Vector>(
        shader: &Shader<f64>,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
    ) -> [V; 3] {
        shader.shade_lanes(active, point, normal, to_eye)
    }
}

/// A 3-vector of `T`.
pub type V3<T> = [T; 3];

fn v3<T: Real>(v: DVec3) -> V3<T> {
    [T::of(v.x), T::of(v.y), T::of(v.z)]
}

fn rgb<T: Real>(c: Rgb) -> V3<T> {
    c.map(T::of)
}

fn dot<T: Real>(a: V3<T>, b: V3<T>) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn mul<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2]]
}

/// How a power is evaluated, sorted once so the per-point power is cheap.
#[derive(Clone, Copy, Debug)]
pub(super) enum PowerKind<T> {
    /// `x^1 = x`, exactly.
    One,
    /// A whole exponent: `powi` is binary exponentiation, a handful of multiplies
    /// instead of `exp(n ln x)`, with the same accuracy class (n ulps, which the
    /// rounding of `x` alone already costs `powf`).
    Whole(i32),
    /// Anything else.
    Real(T),
}

/// `x^e` for `x` in [0, 1], with a cheap test for a negligible result.
#[derive(Clone, Copy, Debug)]
pub(super) struct Exponent<T> {
    pub(super) kind: PowerKind<T>,
    /// Below this `x`, `x^e < 2^-64`: since `ln x <= x - 1`, `x^e <= exp(-e (1 - x))`,
    /// which is under `2^-64` once `1 - x > 64 ln 2 / e`. Such a term changes a
    /// result by at most 5.4e-20 of its light's scale, far below every accuracy
    /// bound, so the power is not evaluated (for ns = 500 that is every pixel
    /// outside the highlight). Negative (never) for `e <= 44.4`.
    pub(super) negligible_below: T,
}

impl<T: Real> Exponent<T> {
    fn of(e: f64, exact_powers: bool) -> Self {
        let kind = if exact_powers {
            PowerKind::Real(T::of(e))
        } else if e == 1.0 {
            PowerKind::One
        } else if e.fract() == 0.0 && e <= f64::from(i32::MAX) {
            PowerKind::Whole(e as i32)
        } else {
            PowerKind::Real(T::of(e))
        };
        let negligible_below = if exact_powers || e <= 0.0 {
            T::of(-1.0)
        } else {
            T::of(1.0 - 64.0 * std::f64::consts::LN_2 / e)
        };
        Exponent {
            kind,
            negligible_below,
        }
    }

    /// Whether `x^e` is below `2^-64` and may be taken as zero.
    #[inline]
    pub(super) fn negligible(self, x: T) -> bool {
        x < self.negligible_below
    }

    /// `x^e` for `x` in [0, 1].
    #[inline]
    pub(super) fn pow(self, x: T) -> T {
        match self.kind {
            PowerKind::One => x,
            PowerKind::Whole(n) => x.powi(n),
            PowerKind::Real(e) => x.powf(e),
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub(super) enum Emitter<T> {
    Point {
        position: V3<T>,
    },
    Spot {
        position: V3<T>,
        axis: V3<T>,
        cos_cutoff: T,
        exponent: Exponent<T>,
    },
    /// `to_light = normalize(-direction)`.
    Directional {
        to_light: V3<T>,
    },
}

/// One light as seen by one material.
#[derive(Clone, Copy, Debug)]
pub(super) struct LightTerm<T> {
    pub(super) emitter: Emitter<T>,
    /// `kd * Is`, per channel.
    pub(super) diffuse: V3<T>,
    /// `ks * Is`, per channel; `None` when it is zero in every channel.
    pub(super) specular: Option<V3<T>>,
    /// `[a0, a1, a2]`; `None` for `[1, 0, 0]`.
    pub(super) attenuation: Option<V3<T>>,
}

/// A material lit by a set of lights, ready to shade points.
#[derive(Clone, Debug)]
pub struct Shader<T> {
    /// `ka * Ia`, per channel.
    pub(super) ambient: V3<T>,
    pub(super) ns: Exponent<T>,
    pub(super) terms: Vec<LightTerm<T>>,
}

impl<T: Real> Shader<T> {
    /// Precomputes the point-independent products for `material` under `lights`.
    pub fn new(material: &Material, ambient: Rgb, lights: &[Light]) -> Self {
        Self::with_powers(material, ambient, lights, false)
    }

    /// As [`Shader::new`]; with `exact_powers` every power goes through `powf`
    /// (the slower reference variant of the speed-accuracy chart).
    pub fn with_powers(
        material: &Material,
        ambient: Rgb,
        lights: &[Light],
        exact_powers: bool,
    ) -> Self {
        let terms = lights
            .iter()
            .map(|light| {
                let is = rgb::<T>(light.intensity());
                let specular = mul(rgb(material.ks), is);
                let (emitter, attenuation) = match *light {
                    Light::Point {
                        position,
                        attenuation,
                        ..
                    } => (
                        Emitter::Point {
                            position: v3(position),
                        },
                        Some(attenuation),
                    ),
                    Light::Spot {
                        position,
                        direction,
                        attenuation,
                        cos_cutoff,
                        exponent,
                        ..
                    } => (
                        Emitter::Spot {
                            position: v3(position),
                            axis: v3(direction),
                            cos_cutoff: T::of(cos_cutoff),
                            exponent: Exponent::of(exponent, exact_powers),
                        },
                        Some(attenuation),
                    ),
                    Light::Directional { direction, .. } => (
                        Emitter::Directional {
                            to_light: v3(-direction),
                        },
                        None,
                    ),
                };
                LightTerm {
                    emitter,
                    diffuse: mul(rgb(material.kd), is),
                    specular: (specular != [T::zero(); 3]).then_some(specular),
                    attenuation: attenuation
                        .filter(|a| !a.is_none())
                        .map(|a| [T::of(a.a0), T::of(a.a1), T::of(a.a2)]),
                }
            })
            .collect();
        Shader {
            ambient: mul(rgb(material.ka), rgb(ambient)),
            ns: Exponent::of(material.ns, exact_powers),
            terms,
        }
    }

    /// The intensity leaving `point` (unit normal `normal`) towards the unit
    /// direction `to_eye`, per channel. Finite for every finite input.
    pub fn shade(&self, point: V3<T>, normal: V3<T>, to_eye: V3<T>) -> V3<T> {
        let mut sum = self.ambient;
        for term in &self.terms {
            // Point and spot lights: w = position - P, L = w / |w|. The sign of N.L is
            // the sign of N.w, so an unlit light is skipped before any division, and
            // the attenuation shares one division with the normalisation.
            let (to_light, n_dot_l, mut factor) = match term.emitter {
                Emitter::Point { position } | Emitter::Spot { position, .. } => {
                    let w = sub(position, point);
                    let d = dot(w, w).sqrt();
                    let n_dot_w = dot(normal, w);
                    // A light exactly at the point has no direction: it lights nothing.
                    // (Inputs are finite and bounded, so d is never NaN.)
                    if d <= T::zero() || n_dot_w <= T::zero() {
                        continue;
                    }
                    let (inv_d, radial) = match term.attenuation {
                        None => (T::one() / d, T::one()),
                        Some([a0, a1, a2]) => {
                            let denominator = a0 + a1 * d + a2 * d * d;
                            let q = T::one() / (d * denominator);
                            if q.is_finite() {
                                (q * denominator, q * d)
                            } else {
                                // a0 = 0 with a light on the surface gives 1/0: cap it, so
                                // the sum stays finite and a zero angular factor still
                                // gives zero, not NaN.
                                (T::one() / d, T::max_value())
                            }
                        }
                    };
                    (
                        [w[0] * inv_d, w[1] * inv_d, w[2] * inv_d],
                        n_dot_w * inv_d,
                        radial,
                    )
                }
                Emitter::Directional { to_light } => {
                    let n_dot_l = dot(normal, to_light);
                    if n_dot_l <= T::zero() {
                        // Below the horizon both diffuse and specular are zero.
                        continue;
                    }
                    (to_light, n_dot_l, T::one())
                }
            };
            if let Emitter::Spot {
                axis,
                cos_cutoff,
                exponent,
                ..
            } = term.emitter
            {
                // cos(phi) = (-L) . axis; phi <= cutoff  <=>  cos(phi) >= cos(cutoff).
                let cos_phi = -dot(to_light, axis);
                if cos_phi < cos_cutoff || exponent.negligible(cos_phi) {
                    continue;
                }
                factor = factor * exponent.pow(cos_phi);
            }
            let mut light = [
                term.diffuse[0] * n_dot_l,
                term.diffuse[1] * n_dot_l,
                term.diffuse[2] * n_dot_l,
            ];
            if let Some(ks_is) = term.specular {
                let two_nl = n_dot_l + n_dot_l;
                let reflected = [
                    two_nl * normal[0] - to_light[0],
                    two_nl * normal[1] - to_light[1],
                    two_nl * normal[2] - to_light[2],
                ];
                let v_dot_r = dot(to_eye, reflected);
                if v_dot_r > T::zero() && !self.ns.negligible(v_dot_r) {
                    let highlight = self.ns.pow(v_dot_r);
                    for c in 0..3 {
                        light[c] = light[c] + ks_is[c] * highlight;
                    }
                }
            }
            for c in 0..3 {
                sum[c] = sum[c] + factor * light[c];
            }
        }
        sum
    }
}

/// Converts a shaded value to the film's f64, finite, >= 0 and at most f32::MAX
/// whatever the input (so an f32 EXR can hold it): only intensities near
/// f32::MAX reach the cap, and they saturate.
pub fn to_film<T: Real>(v: T) -> f64 {
    let x = v.to_f64_exact();
    if x.is_nan() {
        0.0
    } else {
        x.clamp(0.0, f64::from(f32::MAX))
    }
}

/// Shading inputs from the f64 geometry. The eye is the ray's origin, so
/// `V = normalize(eye - P)` is the reversed unit ray direction: no square root.
pub fn inputs<T: Real>(point: DVec3, normal: DVec3, ray_direction: DVec3) -> (V3<T>, V3<T>, V3<T>) {
    (v3(point), v3(normal), v3(-ray_direction))
}
