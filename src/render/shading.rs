//! The simple lighting model of the contract (section 1), per RGB channel.
//!
//! `I = ka Ia + sum_i AFrad_i AFang_i (kd Is_i max(N.L_i, 0) + ks Is_i (V.R_i)^ns)`,
//! with Phong's `R = 2 (N.L) N - L` (not Blinn's half vector) and no specular
//! when `N.L <= 0` or `V.R <= 0`.
//!
//! Written once, as a lane kernel ([`Shader::shade_lanes`]) generic over the
//! float type and the vector: f64 on the run-time-picked vectors is the
//! renderer's default, f32 is a variant of the speed-accuracy chart, and the
//! scalar path ([`Shader::shade`]) is the one-lane case. Every lane performs
//! the same IEEE operations in the same order, so lane `i` is bit for bit the
//! one-lane result for point `i` on every instruction set (tested below).
//! Where a light does not reach a lane (below its horizon, outside its cone)
//! the lane is masked out and keeps its sum; a light that reaches no lane is
//! skipped for the whole packet, before its square root where the sign of
//! `N.w` already decides. Powers run on all lanes with the scalar algorithm
//! (`powi`'s binary exponentiation, multiply for multiply); lanes that do not
//! need one get the input 1 instead, so no lane pays for denormal arithmetic
//! it will discard.
//!
//! Per-light products that do not depend on the point (`kd Is`, `ks Is`, `ka Ia`)
//! are formed once. Terms a scene does not need are skipped only where skipping
//! is exact: a zero `ks Is` adds `+0`, attenuation `[1, 0, 0]` multiplies by 1,
//! a point light's angular factor is 1, and a light with `N.L <= 0` adds 0.

use glam::DVec3;

use crate::lanes::float::{UNIT_ROUNDOFF, UNIT_ROUNDOFF_F32};
use crate::lanes::{Lanes, Mask, Scalar, Simd, Vector, VectorMask};
use crate::scene::{Light, Material, Rgb};

/// The float types the shading runs in.
pub trait Real: Scalar {
    /// The unit roundoff, half an ulp of 1 (what one rounding may lose).
    const ROUNDOFF: f64;
    /// Converts from f64 (rounding to nearest).
    fn of(x: f64) -> Self;
    /// Converts to f64 for the film (exact).
    fn to_f64_exact(self) -> f64;
    /// [`Shader::shade_lanes`] of the f64 lanes of `active`, widened exactly to
    /// f64 lanes (other lanes unspecified).
    fn shade_lanes<V: Vector, O: Occluder<V> + Occluder<V::Narrow>>(
        shader: &Shader<Self>,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
        occluder: &O,
    ) -> [V; 3];
}

impl Real for f32 {
    const ROUNDOFF: f64 = UNIT_ROUNDOFF_F32;
    fn of(x: f64) -> Self {
        x as f32
    }
    fn to_f64_exact(self) -> f64 {
        f64::from(self)
    }
    /// Narrowed to as many f32 lanes of the same instruction set (rounded
    /// as `as f32` rounds), shaded, and widened back (exactly).
    #[inline(always)]
    fn shade_lanes<V: Vector, O: Occluder<V> + Occluder<V::Narrow>>(
        shader: &Shader<f32>,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
        occluder: &O,
    ) -> [V; 3] {
        // (No closures: see `crate::lanes`.)
        let [px, py, pz] = point;
        let [nx, ny, nz] = normal;
        let [ex, ey, ez] = to_eye;
        let [r, g, b] = shader.shade_lanes(
            V::narrow_mask(active),
            [px.narrow(), py.narrow(), pz.narrow()],
            [nx.narrow(), ny.narrow(), nz.narrow()],
            [ex.narrow(), ey.narrow(), ez.narrow()],
            occluder,
        );
        [V::widen(r), V::widen(g), V::widen(b)]
    }
}

impl Real for f64 {
    const ROUNDOFF: f64 = UNIT_ROUNDOFF;
    fn of(x: f64) -> Self {
        x
    }
    fn to_f64_exact(self) -> f64 {
        self
    }
    #[inline(always)]
    fn shade_lanes<V: Vector, O: Occluder<V> + Occluder<V::Narrow>>(
        shader: &Shader<f64>,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
        occluder: &O,
    ) -> [V; 3] {
        shader.shade_lanes(active, point, normal, to_eye, occluder)
    }
}

/// What may stand between a shaded point and a light (contract 6.1): asked,
/// per light, only for the lanes that light would otherwise reach.
pub trait Occluder<V: Simd> {
    /// False for the occluder that never blocks: the kernel then does no
    /// shadow work at all, and its arithmetic is the same as without shadows.
    const ACTIVE: bool;

    /// The lanes of `candidates` whose open segment from `point` (unit normal
    /// `normal`) along the unit `to_light`, `distance` long (infinite for a
    /// directional light), meets a surface, for light `light` (its index).
    fn blocked(
        &self,
        light: usize,
        candidates: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_light: [V; 3],
        distance: V,
    ) -> V::Mask;
}

/// What [`Shader::shade_terms_lanes`] gives per lane.
#[derive(Clone, Copy, Debug)]
pub struct Terms<V> {
    /// The whole intensity, as [`Shader::shade_lanes`] gives it.
    pub total: [V; 3],
    /// `ka Ia`.
    pub ambient: [V; 3],
    /// The sum of the lights' `vis AFrad AFang diff`.
    pub diffuse: [V; 3],
    /// The sum of the lights' `vis AFrad AFang spec`.
    pub specular: [V; 3],
}

/// No shadows: every light reaches every point it faces.
pub struct NoShadows;

impl<V: Simd> Occluder<V> for NoShadows {
    const ACTIVE: bool = false;
    #[inline(always)]
    fn blocked(&self, _: usize, _: V::Mask, _: [V; 3], _: [V; 3], _: [V; 3], _: V) -> V::Mask {
        V::Mask::splat(false)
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

fn mul<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2]]
}

/// How a power is evaluated, sorted once so the per-point power is cheap.
#[derive(Clone, Copy, Debug)]
enum PowerKind<T> {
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
struct Exponent<T> {
    kind: PowerKind<T>,
    /// Below this `x`, `x^e < 2^-64`: since `ln x <= x - 1`, `x^e <= exp(-e (1 - x))`,
    /// which is under `2^-64` once `1 - x > 64 ln 2 / e`. Such a term changes a
    /// result by at most 5.4e-20 of its light's scale, far below every accuracy
    /// bound, so the power is not evaluated (for ns = 500 that is every pixel
    /// outside the highlight). Negative (never) for `e <= 44.4`.
    negligible_below: T,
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

    /// Whether `x^e` is below `2^-64` and may be taken as zero, lane-wise.
    #[inline(always)]
    fn negligible_lanes<V: Simd<Scalar = T>>(self, x: V) -> V::Mask {
        x.lt(V::splat(self.negligible_below))
    }

    /// `x^e` for `x` in [0, 1] on the lanes of `needed`; the other lanes give 1.
    #[inline(always)]
    fn pow_lanes<V: Simd<Scalar = T>>(self, needed: V::Mask, x: V) -> V {
        let x = V::select(needed, x, V::splat(T::one()));
        match self.kind {
            PowerKind::One => x,
            PowerKind::Whole(n) => powi_lanes(x, n),
            PowerKind::Real(e) => x.map(|v| v.powf(e)),
        }
    }
}

/// `x^n` as `powi` computes it (compiler-builtins' and libgcc's `__powidf2`):
/// `r = 1; r *= x^(2^k)` for each set bit `k` of `|n|` in ascending order,
/// squaring `x` between bits; `1 / r` for negative `n`.
#[inline(always)]
fn powi_lanes<V: Simd>(x: V, n: i32) -> V {
    let one = V::splat(<V::Scalar as num_traits::One>::one());
    let mut base = x;
    let mut bits = n.unsigned_abs();
    let mut product = one;
    loop {
        if bits & 1 != 0 {
            product = product * base;
        }
        bits >>= 1;
        if bits == 0 {
            break;
        }
        base = base * base;
    }
    if n < 0 {
        one / product
    } else {
        product
    }
}

#[derive(Clone, Copy, Debug)]
enum Emitter<T> {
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
struct LightTerm<T> {
    emitter: Emitter<T>,
    /// `kd * Is`, per channel.
    diffuse: V3<T>,
    /// `ks * Is`, per channel; `None` when it is zero in every channel.
    specular: Option<V3<T>>,
    /// `[a0, a1, a2]`; `None` for `[1, 0, 0]`.
    attenuation: Option<V3<T>>,
}

/// A material lit by a set of lights, ready to shade points.
#[derive(Clone, Debug)]
pub struct Shader<T> {
    /// `ka * Ia`, per channel.
    ambient: V3<T>,
    ns: Exponent<T>,
    terms: Vec<LightTerm<T>>,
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

    /// [`Shader::shade_lanes`] of one point: the scalar definition the
    /// vector lanes are held to.
    pub fn shade(&self, point: V3<T>, normal: V3<T>, to_eye: V3<T>) -> V3<T> {
        let one = |v: V3<T>| v.map(|c| Lanes([c]));
        let [r, g, b] = self.shade_lanes(
            Mask([true]),
            one(point),
            one(normal),
            one(to_eye),
            &NoShadows,
        );
        [r.0[0], g.0[0], b.0[0]]
    }

    /// The intensity leaving each lane's `point` (unit normal `normal`)
    /// towards the unit direction `to_eye`, per channel, for the lanes of
    /// `active`; other lanes hold the ambient term or partial sums and are for
    /// the caller to discard. Finite for every finite input.
    #[inline(always)]
    pub fn shade_lanes<V: Simd<Scalar = T>, O: Occluder<V>>(
        &self,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
        occluder: &O,
    ) -> [V; 3] {
        self.kernel::<V, O, false>(active, point, normal, to_eye, occluder)
            .total
    }

    /// [`Shader::shade_lanes`] with the terms apart (contract 6.3's layers):
    /// the ambient term, and the sums of each light's diffuse and specular
    /// terms times its attenuations and visibility. `total` is what
    /// `shade_lanes` gives, bit for bit; the parts add up to it within rounding.
    #[inline(always)]
    pub fn shade_terms_lanes<V: Simd<Scalar = T>, O: Occluder<V>>(
        &self,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
        occluder: &O,
    ) -> Terms<V> {
        self.kernel::<V, O, true>(active, point, normal, to_eye, occluder)
    }

    /// The one lighting model; `SPLIT` also keeps the diffuse and specular sums.
    #[inline(always)]
    fn kernel<V: Simd<Scalar = T>, O: Occluder<V>, const SPLIT: bool>(
        &self,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
        to_eye: [V; 3],
        occluder: &O,
    ) -> Terms<V> {
        let s = V::splat;
        let zero = s(T::zero());
        let mut sum = V::splat3(self.ambient);
        let (mut diffuse_sum, mut specular_sum) = ([s(T::zero()); 3], [s(T::zero()); 3]);
        for (index, term) in self.terms.iter().enumerate() {
            let Some(Incidence {
                to_light,
                n_dot_l,
                factor,
                mut lit,
                distance,
            }) = term.incidence(active, point, normal)
            else {
                continue;
            };
            if O::ACTIVE {
                // Contract 6.1: a shadow ray only where the light would add
                // something (facing it, inside its cone, not attenuated to 0).
                let candidates = lit & factor.gt(zero);
                if candidates.any() {
                    let blocked =
                        occluder.blocked(index, candidates, point, normal, to_light, distance);
                    lit = lit & !blocked;
                    if !lit.any() {
                        continue;
                    }
                }
            }
            let mut light = V::scale3(V::splat3(term.diffuse), n_dot_l);
            if SPLIT {
                for c in 0..3 {
                    diffuse_sum[c] =
                        V::select(lit, diffuse_sum[c] + factor * light[c], diffuse_sum[c]);
                }
            }
            if let Some(ks_is) = term.specular {
                let two_nl = n_dot_l + n_dot_l;
                let reflected = V::scaled_sub3(two_nl, normal, to_light);
                let v_dot_r = V::dot(to_eye, reflected);
                let shiny = lit & v_dot_r.gt(zero) & !self.ns.negligible_lanes(v_dot_r);
                if shiny.any() {
                    let highlight = self.ns.pow_lanes(shiny, v_dot_r);
                    for c in 0..3 {
                        light[c] = V::select(shiny, light[c] + s(ks_is[c]) * highlight, light[c]);
                        if SPLIT {
                            let spec = factor * (s(ks_is[c]) * highlight);
                            specular_sum[c] =
                                V::select(shiny & lit, specular_sum[c] + spec, specular_sum[c]);
                        }
                    }
                }
            }
            for c in 0..3 {
                sum[c] = V::select(lit, sum[c] + factor * light[c], sum[c]);
            }
        }
        Terms {
            total: sum,
            ambient: V::splat3(self.ambient),
            diffuse: diffuse_sum,
            specular: specular_sum,
        }
    }
}

/// Where one light meets the lanes' points: the unit direction to it, N·L,
/// its attenuation (radial, then the spot's cone), the lanes it lights and
/// its distance (infinite for a directional light).
struct Incidence<V: Simd> {
    to_light: [V; 3],
    n_dot_l: V,
    factor: V,
    lit: V::Mask,
    distance: V,
}

impl<T: Real> LightTerm<T> {
    /// The light's [`Incidence`] at the lanes of `active`; `None` where it
    /// lights none of them (facing away, outside the cone, negligible), so
    /// the kernel skips the rest of the light.
    #[inline(always)]
    fn incidence<V: Simd<Scalar = T>>(
        &self,
        active: V::Mask,
        point: [V; 3],
        normal: [V; 3],
    ) -> Option<Incidence<V>> {
        let s = V::splat;
        let (zero, one) = (s(T::zero()), s(T::one()));
        let (to_light, n_dot_l, mut factor, mut lit, distance) = match self.emitter {
            Emitter::Point { position } | Emitter::Spot { position, .. } => {
                let w = V::sub3(V::splat3(position), point);
                let n_dot_w = V::dot(normal, w);
                let mut lit = active & n_dot_w.gt(zero);
                if !lit.any() {
                    return None;
                }
                let d = V::dot(w, w).sqrt();
                lit = lit & d.gt(zero);
                let (inv_d, radial) = match self.attenuation {
                    None => (one / d, one),
                    Some([a0, a1, a2]) => {
                        let denominator = s(a0) + s(a1) * d + s(a2) * d * d;
                        let q = one / (d * denominator);
                        let finite = q.is_finite();
                        let (mut inv_d, mut radial) = (q * denominator, q * d);
                        if !(finite | !lit).all() {
                            // A light on the surface with a0 = 0: as the scalar code.
                            inv_d = V::select(finite, inv_d, one / d);
                            radial = V::select(finite, radial, s(T::max_value()));
                        }
                        (inv_d, radial)
                    }
                };
                (V::scale3(w, inv_d), n_dot_w * inv_d, radial, lit, d)
            }
            Emitter::Directional { to_light } => {
                let l = V::splat3(to_light);
                let n_dot_l = V::dot(normal, l);
                let lit = active & n_dot_l.gt(zero);
                if !lit.any() {
                    return None;
                }
                (l, n_dot_l, one, lit, s(T::infinity()))
            }
        };
        if let Emitter::Spot {
            axis,
            cos_cutoff,
            exponent,
            ..
        } = self.emitter
        {
            let cos_phi = -V::dot(to_light, V::splat3(axis));
            lit = lit & !(cos_phi.lt(s(cos_cutoff)) | exponent.negligible_lanes(cos_phi));
            if !lit.any() {
                return None;
            }
            factor = factor * exponent.pow_lanes(lit, cos_phi);
        }
        Some(Incidence {
            to_light,
            n_dot_l,
            factor,
            lit,
            distance,
        })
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{dispatch, LaneKernel};

    type Case = ([f64; 3], [f64; 3], [f64; 3], bool);

    /// Random shading inputs compared lane by lane with the scalar shader.
    struct Compare<'a> {
        shader: &'a Shader<f64>,
        cases: &'a [Case],
    }

    impl LaneKernel for Compare<'_> {
        type Output = usize;
        #[inline(always)]
        fn run<V: Vector>(self) -> usize {
            let mut compared = 0;
            for chunk in self.cases.chunks_exact(V::N) {
                let lane = |f: &dyn Fn(&Case) -> f64| V::from_fn(|i| f(&chunk[i]));
                let p = [0, 1, 2].map(|a| lane(&|c| c.0[a]));
                let n = [0, 1, 2].map(|a| lane(&|c| c.1[a]));
                let v = [0, 1, 2].map(|a| lane(&|c| c.2[a]));
                let active = lane(&|c| f64::from(u8::from(c.3))).gt(V::splat(0.0));
                let out = self.shader.shade_lanes(active, p, n, v, &NoShadows);
                for (i, &(p, n, v, on)) in chunk.iter().enumerate() {
                    if on {
                        let lanes = [out[0].lane(i), out[1].lane(i), out[2].lane(i)];
                        assert_eq!(lanes, self.shader.shade(p, n, v), "lane {i} of {}", V::N);
                        compared += 1;
                    }
                }
            }
            compared
        }
    }

    fn cases() -> Vec<Case> {
        let mut rng = crate::test_rng::XorShift::new(0x2545_f491_4f6c_dd1d);
        let mut next = || rng.signed_unit();
        (0..4000)
            .map(|k| {
                let n = glam::DVec3::new(next(), next(), next()).normalize();
                let v = (n + 0.8 * glam::DVec3::new(next(), next(), next())).normalize();
                // Some points exactly on the attenuated light (the a0 = 0 guard).
                let p = if k % 97 == 0 {
                    glam::DVec3::new(-3.0, 1.0, 2.0)
                } else {
                    n
                };
                (p.to_array(), n.to_array(), v.to_array(), k % 5 != 2)
            })
            .collect()
    }

    #[test]
    fn lanes_equal_scalar_shades_bit_for_bit_on_every_isa() {
        let scene = crate::scene::parse(
            br#"{"material": {"ka": 0.3, "kd": [0.7, 0.4, 0.2], "ks": 0.6, "ns": 37},
            "ambient": 0.05,
            "lights": [
              {"kind": "point", "position": [2, 3, 4], "intensity": 1.5},
              {"kind": "point", "position": [-3, 1, 2], "attenuation": [0, 0.2, 0.1]},
              {"kind": "spot", "position": [0, 4, 1], "direction": [0, -1, -0.2], "cutoff_deg": 40, "exponent": 7.5},
              {"kind": "spot", "position": [1, 0, 3], "direction": [-0.3, 0, -1], "cutoff_deg": 70, "exponent": 3},
              {"kind": "directional", "direction": [1, -1, -1], "intensity": [0.2, 0.3, 0.4]}
            ]}"#,
        )
        .expect("valid");
        let cases = cases();
        for ns in [37.0, 500.0, 2.5, 0.0] {
            let mut material = scene.material;
            material.ns = ns;
            let shader = Shader::<f64>::new(&material, scene.ambient, &scene.lights);
            let compared = crate::lanes::for_each_isa(|isa| {
                dispatch(
                    isa,
                    Compare {
                        shader: &shader,
                        cases: &cases,
                    },
                )
            });
            for (isa, compared) in compared {
                assert!(compared > 3000, "{isa:?}: {compared} cases compared");
            }
        }
    }

    #[test]
    fn powi_lanes_is_powi() {
        for n in [0, 1, 2, 3, 7, 64, 500, 1023, -3] {
            for x in [0.0, 0.3, 0.999_999, 1.0, 0.5f64.powi(9)] {
                assert_eq!(powi_lanes(Lanes([x; 4]), n).0[0], x.powi(n), "{x}^{n}");
                let y = x as f32;
                assert_eq!(powi_lanes(Lanes([y; 4]), n).0[0], y.powi(n), "{y}^{n}");
            }
        }
    }
}
