//! The lighting model in f32 with a forward error bound per sample: what
//! lets a PNG be shaded at f32 speed and still carry the f64 path's codes
//! (the rows that use it are in `tracer.rs`, `BoundedRow`).
//!
//! [`BoundedShader::shade_lanes`] performs the operations of
//! [`super::shading::Shader`]'s kernel in f32 (rounded from the f64
//! geometry), and beside each lane's colour gives
//!
//! - `bound`: an upper bound on `|I_f32 - I_f64|` for every channel, and
//! - `uncertain`: lanes where a discrete decision of the f64 kernel (the
//!   side of a light, the cone, `V.R > 0`, the cutoffs below which a power
//!   is taken as 0) is too close to its edge for the f32 lanes to know it.
//!   Such a lane's colour is not bounded; the caller redoes its pixel in f64.
//!
//! # The bound
//!
//! `u = 2^-24` is f32's unit roundoff. The inputs are the f64 geometry's
//! point `p`, unit normal `N` and unit `V`, each component rounded once
//! (relative error `u`). Every term of the model is `>= 0`, so relative
//! errors of the terms bound the relative error of their sums; what is not
//! relative is the error of the dot products of unit vectors, which is
//! absolute (a few `u`) and is carried as such.
//!
//! Per point or spot light at `P` (rounded: `u` per component):
//!
//! - `w = P - p`: `|dw_c| <= |P~_c - P_c| + u |p_c| + u |w_c|`, so in the
//!   2-norm `|dw| <= |P~ - P| + u (|p| + |w|) = u (M + d)` with
//!   `M = |P~ - P| / u + |p|` (`k = M / d` below; `|p|` taken as the
//!   largest component plus half the others, which is at least it). The light's own
//!   rounding `|P~ - P| <= u |P|` is known when the shader is made (0 where
//!   f32 holds the position).
//! - `d = |w|`: `||w~| - |w|| <= |dw|`, and the dot product of three
//!   squares and a square root add `2.5 u` relative, so
//!   `rel(d) <= 1.01 u k + 3.5 u`.
//! - `L = w / d`: the direction of `w~` is within the angle `|dw| / d` of
//!   `w`'s (the chord of two unit vectors is at most their angle, and
//!   `sin(angle) <= |dw| / d`); the length of `w~ / d~` is within `6.5 u`
//!   of 1 (`rel(d)`'s roundings and up to three more for `1 / d`, below),
//!   and the products round `u` per component (first order, `dL < 10^-3`
//!   held).
//! - The length and the direction: `d~` is the norm of `w~` itself, so
//!   `L~` is the direction of `w~` scaled by `1 + lambda`,
//!   `|lambda| <= 5.5 u` (`d~`'s `2.5 u`, `1 / d`'s `3 u` below; `3.5 u`
//!   in all without attenuation, one division), plus `u` per component:
//!   `L~ = (1 + lambda) L + a` with `|a| <= dLa := 1.01 u k + 2.1 u`. A scale
//!   is a relative error of everything linear in `L` (`N.L`, `R`, `V.R`,
//!   `cos(phi)`), which matters where those are small: the bound carries
//!   `lambda` relative and the rest absolute; `dL := 1.01 u k + 8.5 u`
//!   bounds the whole, and is what the decisions below use.
//! - `N.L` (as `(N.w) / d`, the same scale and one more rounding:
//!   `lambda + u`): `|N| = 1` with `|dN| <= u`, and three products and two
//!   sums add `gamma(3) sum_c |N_c w_c| <= 3.01 u |N| |w|`
//!   (Cauchy-Schwarz); the direction's error (an angle `theta`, from `w`
//!   to `w~`) moves `N.L` by at most `theta sqrt(1 - N.L^2) + theta^2 / 2`
//!   (only its part along `N` counts), and `sqrt(1 - x^2) <= 1 - x^2 / 2`
//!   with `x` the lane's `|N.L|` less `dNL`. So
//!   `N.L~ = (1 + lambda + u) (N.L + alpha)` with
//!   `|alpha| <= dNLa := 1.01 u (k + 1) (1 - x^2 / 2) + 4.2 u`, and
//!   `dNL := dL + 4.1 u` bounds the whole error. Diffuse `kd Is max(N.L, 0)`
//!   thus has the error `kd Is (dNLa + (lambda + u) N.L)` (times the
//!   attenuations); `max(., 0)` is
//!   continuous, but the f64 kernel adds no specular where `N.L <= 0`, so a
//!   lane with `|N.L| <= 2 dNL` is uncertain (twice: the f64 value itself
//!   may be on either side of a point where the f32 one is barely past).
//! - Radial `1 / (a0 + a1 d + a2 d^2)`: every term `>= 0`, so its relative
//!   error is at most `s rel(d) + 7.2 u`, where
//!   `s = (a1 d + 2 a2 d^2) / (a0 + a1 d + a2 d^2) <= 2` is the
//!   polynomial's sensitivity to `d` (computed per lane, rounded up by 1 %),
//!   and `7.2 u` the polynomial's own `4 u` (its `a2` term: the
//!   coefficient's rounding, two products and the one sum it goes through;
//!   `(a0 + a1 d) + (a2 d) d`) and `3 u` for `1 / (d den)` times `d`.
//! - Spot `cos(phi) = -L.A` (`A` the unit axis): relative `lambda`, and
//!   absolute `dcosa := dLa + 5 u` (`dcos := dL + 5 u` in all);
//!   `|cos - cos_cutoff| <= 2 dcos + u` is uncertain (the cone's edge is a
//!   step). `cos^e` has relative error `e (dcosa / cos + lambda)` from its
//!   input (`(1 + x)^e - 1 <= 1.006 e x` for `e x <= 0.01`; a lane past that
//!   is uncertain) plus the power's own (below).
//! - Specular, `R = 2 (N.L) N - L`: the same scale `1 + lambda` (to one
//!   more rounding of `N.L`), and absolutely `2 (alpha + u N.L) N`,
//!   `2 (N.L) dN`, `a`, and the product and the difference,
//!   `u |2 (N.L) N_c| + u |R_c|` per component (`3 u`); `V.R` adds
//!   `|dV| <= u` and `3.01 u |R|`, and the parts along `N` count `V.N`
//!   times: `V.R~ = (1 + lambda) V.R + beta`,
//!   `|beta| <= dVRa := (2 dNLa + 2 u) |V.N| + dLa + 9.2 u` (`|V.N|`
//!   computed per lane and rounded up by `5.1 u`), and in all
//!   `dVR := 2 dNL + dL + 9.2 u` (which is larger). The f64 kernel adds
//!   `(V.R)^ns` only where `V.R > 0` and `V.R` is not below the power's
//!   negligible cutoff: a lane within `2 dVR + u` of either is uncertain
//!   (for `ns = 0` the first is a step from 0 to `ks Is`). `(V.R)^ns` has
//!   relative error `1.006 ns (dVRa / V.R + lambda)` from its input.
//! - A power's own relative error: binary exponentiation of a whole `n`
//!   multiplies `n - 1` roundings together (squaring `x^(2^k)` doubles the
//!   error it has and adds one), so `gamma(n - 1) = (n - 1) u / (1 - (n - 1) u)`;
//!   `powf` (a real exponent) is within 1 ulp, `2 u`; `x^1` is exact. This is
//!   where the bound grows with the exponent (ns = 10^4: 6e-4 relative).
//! - Each light's sum `kd Is N.L + ks Is H`, its product with the
//!   attenuations and its addition to the total add `5 u` relative.
//!
//! Per light `i`, with `F` its attenuations' product, `D` and `S` the
//! largest channel of `kd Is` and `ks Is`:
//!
//! `e_i = F (D dNLa + D N.L (lambda + u) + (D N.L + S H) (rel(F) + 5 u) + S H rel(H)) + 2^-100 (D + S) F`,
//!
//! the last term covering results below f32's normal range (a power that
//! reaches 2^-64 of its light's scale, or less). The bound is
//! `(sum_i e_i + (2 n + 1) u max_c I_c) * 1.001`: the total's roundings (two
//! per light and channel), and the f64 kernel's own error (2^-29 times
//! these) and the bound's own rounding inside the factor 1.001. A lane
//! whose colour or bound is not finite is uncertain.
//!
//! Directional lights have `dL = dLa = 2 u` (their direction rounded),
//! `dNLa = dNL`, no scale (`lambda` and `lambda + u` are 0) and no radial
//! term. The derivation is first order where
//! stated: each first-order
//! quantity is held below 0.01 (or the lane is uncertain), which is what
//! the factors 1.006 and 1.01 cover.

use crate::lanes::{Simd, VectorMask};
use crate::scene::{Light, Material, Rgb};

/// f32's unit roundoff, `2^-24`.
const U: f32 = f32::EPSILON * 0.5;

/// `2^-100`: the absolute slack for results below f32's normal range.
const TINY: f32 = 7.888_609e-31;

/// A power `x^e` of the f64 kernel, as f32 evaluates it.
#[derive(Clone, Copy, Debug)]
enum Power {
    One,
    Whole(i32),
    Real(f32),
}

/// An exponent with the f64 kernel's cutoff and the power's own error.
#[derive(Clone, Copy, Debug)]
struct Exponent {
    power: Power,
    /// `e` (for the input's error, `e dx / x`).
    e: f32,
    /// The f64 kernel's negligible cutoff, rounded (negative: none).
    negligible_below: f32,
    /// The power's own relative error.
    own: f32,
}

impl Exponent {
    /// As `shading::Exponent::of` without exact powers; `None` where the
    /// f32 power would be too inexact to help (`gamma(n - 1) > 0.01`).
    fn of(e: f64) -> Option<Exponent> {
        let (power, own) = if e == 1.0 {
            (Power::One, 0.0)
        } else if e.fract() == 0.0 && e <= f64::from(i32::MAX) {
            let m = (e - 1.0).max(0.0) * f64::from(U);
            if m > 0.01 {
                return None;
            }
            (Power::Whole(e as i32), (m / (1.0 - m)) as f32 * 1.01)
        } else {
            (Power::Real(e as f32), 2.0 * U * 1.01)
        };
        let negligible_below = if e <= 0.0 {
            -1.0
        } else {
            (1.0 - 64.0 * std::f64::consts::LN_2 / e) as f32
        };
        Some(Exponent {
            power,
            e: e as f32,
            negligible_below,
            own,
        })
    }

    /// `x^e` on the lanes of `needed` (others give 1), as the f64 kernel
    /// computes it (binary exponentiation for a whole `e`).
    #[inline(always)]
    fn pow<S: Simd<Scalar = f32>>(self, needed: S::Mask, x: S) -> S {
        let x = S::select(needed, x, S::splat(1.0));
        match self.power {
            Power::One => x,
            Power::Whole(n) => powi(x, n),
            Power::Real(e) => x.map(|v| v.powf(e)),
        }
    }
}

/// `|x|` (no closure: see `crate::lanes`).
#[inline(always)]
fn abs<S: Simd<Scalar = f32>>(x: S) -> S {
    x.copysign(S::splat(1.0))
}

/// `x^n`, `n >= 0`, by the f64 kernel's binary exponentiation.
#[inline(always)]
fn powi<S: Simd<Scalar = f32>>(x: S, n: i32) -> S {
    let mut base = x;
    let mut bits = n.unsigned_abs();
    let mut product = S::splat(1.0);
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
    product
}

#[derive(Clone, Copy, Debug)]
enum Emitter {
    /// A point or spot light at `position`, `norm` at least its length,
    /// `error` at least `|position - P| / u` for the scene's f64 `P`.
    Positioned {
        position: [f32; 3],
        norm: f32,
        error: f32,
        spot: Option<Spot>,
    },
    Directional {
        to_light: [f32; 3],
    },
}

#[derive(Clone, Copy, Debug)]
struct Spot {
    axis: [f32; 3],
    cos_cutoff: f32,
    exponent: Exponent,
    /// `1 / floor` of the lit lanes' `cos phi` (see [`inverse_floor`]).
    inv_floor: f32,
}

/// An upper bound on `1 / x` for every `x >= floor` (`floor` rounded
/// down by 0.1 %), or 0 where `floor` is below 1/2 and the kernel divides
/// per lane instead.
fn inverse_floor(floor: f32) -> f32 {
    if floor >= 0.5 {
        1.001 / floor
    } else {
        0.0
    }
}

#[derive(Clone, Copy, Debug)]
struct Term {
    emitter: Emitter,
    diffuse: [f32; 3],
    diffuse_max: f32,
    specular: Option<[f32; 3]>,
    specular_max: f32,
    attenuation: Option<[f32; 3]>,
}

/// A material under a set of lights in f32, with the bound of the module
/// comment.
#[derive(Clone, Debug)]
pub(super) struct BoundedShader {
    ambient: [f32; 3],
    ns: Exponent,
    /// `1 / floor` of the shiny lanes' `V.R` (see [`inverse_floor`]).
    ns_inv_floor: f32,
    terms: Vec<Term>,
    /// `(2 n + 1) u` for `n` lights: the total's roundings.
    sum_roundoff: f32,
}

/// One light's incidence at a vector of points: `L`, `N.L` and their
/// errors (the module comment's names), its radial factor, and the lanes it
/// lights.
struct Incidence<S: Simd> {
    /// `L`, unit to within its errors.
    to_light: [S; 3],
    n_dot_l: S,
    /// `|L~ - L|` bound, all of it (for decisions).
    d_l: S,
    /// The absolute part of `L`'s error, once its scale is taken apart.
    d_l_abs: S,
    /// The absolute part of `N.L`'s error (only along `N`).
    d_nl_abs: S,
    /// `L`'s relative scale error `|lambda|`.
    lambda: S,
    /// `N.L`'s relative error: `lambda` and its own rounding.
    lambda_nl: S,
    /// `1 / (a0 + a1 d + a2 d^2)` (1 without attenuation).
    radial: S,
    /// `radial`'s relative error.
    rel_radial: S,
    lit: S::Mask,
}

/// What [`BoundedShader::shade_lanes`] gives.
#[derive(Clone, Copy, Debug)]
pub(super) struct Bounded<S: Simd> {
    pub(super) rgb: [S; 3],
    /// `>= |I_f32 - I_f64|` in every channel, where not `uncertain`.
    pub(super) bound: S,
    pub(super) uncertain: S::Mask,
}

/// `x` rounded to f32, where that rounding is relative (`u`): finite, and
/// zero or normal.
fn single(x: f64) -> Option<f32> {
    let y = x as f32;
    (y.is_finite() && (y == 0.0 || y.abs() >= f32::MIN_POSITIVE)).then_some(y)
}

/// `|v~ - v| / u` for `v` rounded to f32 per component, rounded up: the
/// 2-norm of what the rounding moved it by (0 where f32 holds `v`).
fn rounding_error(v: glam::DVec3) -> Option<f32> {
    let rounded = glam::DVec3::from_array(single3(v.to_array())?.map(f64::from));
    Some(((rounded - v).length() / f64::from(U) * 1.000_001) as f32)
}

fn single3(v: [f64; 3]) -> Option<[f32; 3]> {
    Some([single(v[0])?, single(v[1])?, single(v[2])?])
}

fn product(a: Rgb, b: Rgb) -> Option<[f32; 3]> {
    let a = single3(a)?;
    let b = single3(b)?;
    let p = [a[0] * b[0], a[1] * b[1], a[2] * b[2]];
    // The product too must stay in f32's normal range.
    single3(p.map(f64::from))
}

impl BoundedShader {
    /// The f32 shader of `material` under `lights`, or `None` where f32
    /// cannot carry the scene with a relative error (a constant outside
    /// f32's normal range, an exponent whose power would lose more than 1 %).
    pub(super) fn new(material: &Material, ambient: Rgb, lights: &[Light]) -> Option<Self> {
        let mut terms = Vec::with_capacity(lights.len());
        for light in lights {
            let is = light.intensity();
            let diffuse = product(material.kd, is)?;
            let specular = product(material.ks, is)?;
            let (emitter, attenuation) = match *light {
                Light::Point {
                    position,
                    attenuation,
                    ..
                } => (
                    Emitter::Positioned {
                        position: single3(position.to_array())?,
                        norm: (position.length() * 1.000_001) as f32,
                        error: rounding_error(position)?,
                        spot: None,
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
                    Emitter::Positioned {
                        position: single3(position.to_array())?,
                        norm: (position.length() * 1.000_001) as f32,
                        error: rounding_error(position)?,
                        spot: Some({
                            let exponent = Exponent::of(exponent)?;
                            let cos_cutoff = cos_cutoff as f32;
                            Spot {
                                axis: single3(direction.to_array())?,
                                cos_cutoff,
                                exponent,
                                inv_floor: inverse_floor(cos_cutoff.max(exponent.negligible_below)),
                            }
                        }),
                    },
                    Some(attenuation),
                ),
                Light::Directional { direction, .. } => (
                    Emitter::Directional {
                        to_light: single3((-direction).to_array())?,
                    },
                    None,
                ),
            };
            let attenuation = match attenuation.filter(|a| !a.is_none()) {
                None => None,
                Some(a) => Some(single3([a.a0, a.a1, a.a2])?),
            };
            let max = |c: [f32; 3]| c[0].max(c[1]).max(c[2]);
            terms.push(Term {
                emitter,
                diffuse,
                diffuse_max: max(diffuse),
                specular: (specular != [0.0; 3]).then_some(specular),
                specular_max: max(specular),
                attenuation,
            });
        }
        let ns = Exponent::of(material.ns)?;
        Some(BoundedShader {
            ambient: product(material.ka, ambient)?,
            ns,
            ns_inv_floor: inverse_floor(ns.negligible_below),
            sum_roundoff: (2 * lights.len() + 1) as f32 * U,
            terms,
        })
    }

    /// The intensity at each lane of `active` (as `Shader::shade_lanes`
    /// gives it, in f32) with its bound; see the module comment.
    #[inline(always)]
    pub(super) fn shade_lanes<S: Simd<Scalar = f32>>(
        &self,
        active: S::Mask,
        point: [S; 3],
        normal: [S; 3],
        to_eye: [S; 3],
    ) -> Bounded<S> {
        let s = S::splat;
        let (zero, one) = (s(0.0), s(1.0));
        let mut sum = S::splat3(self.ambient);
        let mut bound = zero;
        let mut uncertain = S::Mask::splat(false);
        // At least |p|_2, for the error of w = P - p: the largest component
        // and half the others (squared, a^2 + a (b + c) + ... >= a^2 + b^2
        // + c^2 where a is the largest); the 1e-30: p's components below
        // f32's normal range, rounded absolutely.
        let (px, py, pz) = (abs::<S>(point[0]), abs::<S>(point[1]), abs::<S>(point[2]));
        let largest = S::select(px.gt(py), px, py);
        let largest = S::select(largest.gt(pz), largest, pz);
        let point_norm = (px + py + pz + largest) * s(0.5) + s(1e-30);
        // |V.N|, for the first highlight (a matte material never needs it).
        let mut v_dot_n = None;
        for term in &self.terms {
            let Incidence {
                to_light,
                n_dot_l,
                d_l,
                d_l_abs,
                d_nl_abs,
                lambda,
                lambda_nl,
                radial,
                rel_radial,
                lit,
            } = match term.emitter {
                Emitter::Positioned {
                    position,
                    norm,
                    error,
                    ..
                } => {
                    let w = S::sub3(S::splat3(position), point);
                    let n_dot_w = S::dot(normal, w);
                    // M for the skip below (>= d), and for the errors.
                    let m = s(norm) + point_norm;
                    let m_error = s(error) + point_norm;
                    // A light clearly behind every lane is skipped before its
                    // square root, as the f64 kernel skips it. "Clearly": a
                    // lane is near its edge below |N.w| = 2 dNL d = 2.02 u M
                    // + 29 u d <= 31.1 u M (d <= M), so
                    // 48 u M leaves every near lane to the test below.
                    if !(active & n_dot_w.gt(-(m * s(48.0 * U)))).any() {
                        continue;
                    }
                    let d = S::dot(w, w).sqrt();
                    // One division, as the f64 kernel: q = 1 / (d den),
                    // 1 / d = q den and the radial factor q d = 1 / den
                    // (2 and 3 more roundings than a division each).
                    // lambda: L's scale, d's 2.5 u and 1 / d's (1 or 3 u).
                    let (inv_d, radial, rel_radial, k, lambda) = match term.attenuation {
                        None => {
                            let inv_d = one / d;
                            (inv_d, one, zero, m_error * inv_d, s(3.5 * U))
                        }
                        Some([a0, a1, a2]) => {
                            let denominator = s(a0) + s(a1) * d + s(a2) * d * d;
                            let q = one / (d * denominator);
                            let inv_d = q * denominator;
                            let k = m_error * inv_d;
                            let rel_d = s(1.01 * U) * k + s(3.5 * U);
                            let radial = q * d;
                            // The polynomial's sensitivity to d, at most 2
                            // (every term >= 0), rounded up by 1 %: its own
                            // roundings and d's error move it by far less.
                            let sensitivity = (s(a1) + s(2.0 * a2) * d) * d * radial * s(1.01);
                            let sensitivity =
                                S::select(sensitivity.lt(s(2.0)), sensitivity, s(2.0));
                            // 4 u for the polynomial (its a2 term: the
                            // coefficient, two products, one sum), 3 u
                            // for q d.
                            (
                                inv_d,
                                radial,
                                sensitivity * rel_d + s(7.2 * U),
                                k,
                                s(5.5 * U),
                            )
                        }
                    };
                    let d_l = s(1.01 * U) * k + s(8.5 * U);
                    // Beyond first order (a light closer than 1/4000 of the
                    // scene's scale): uncertain.
                    uncertain = uncertain | (active & !d_l.lt(s(1e-3)));
                    let n_dot_l = n_dot_w * inv_d;
                    let d_nl = d_l + s(4.1 * U);
                    let near = active & !abs::<S>(n_dot_l).gt(d_nl + d_nl);
                    uncertain = uncertain | near;
                    let lit = active & !near & n_dot_l.gt(zero);
                    if !lit.any() {
                        continue;
                    }
                    // The direction's share of d_l (the rest is the length's,
                    // a scale of L by 1 + lambda: see the module comment).
                    let d_l_abs = s(1.01 * U) * k + s(2.1 * U);
                    // N.L's: the direction's error counts sqrt(1 - N.L^2)
                    // times (its part along N), which is at most
                    // 1 - x^2 / 2 for x <= |N.L|.
                    let x = abs::<S>(n_dot_l) - d_nl;
                    let x = S::select(x.gt(zero), x, zero);
                    let across = one - x * x * s(0.5);
                    let d_nl_abs = s(1.01 * U) * (k + one) * across + s(4.2 * U);
                    Incidence {
                        to_light: S::scale3(w, inv_d),
                        n_dot_l,
                        d_l,
                        d_l_abs,
                        d_nl_abs,
                        lambda,
                        // N.L = (N.w) (1 / d): one more rounding.
                        lambda_nl: lambda + s(U),
                        radial,
                        rel_radial,
                        lit,
                    }
                }
                Emitter::Directional { to_light } => {
                    let l = S::splat3(to_light);
                    let n_dot_l = S::dot(normal, l);
                    let d_l = s(2.0 * U);
                    let d_nl = d_l + s(4.1 * U);
                    let near = active & abs::<S>(n_dot_l).le(d_nl + d_nl);
                    uncertain = uncertain | near;
                    let lit = active & !near & n_dot_l.gt(zero);
                    if !lit.any() {
                        continue;
                    }
                    // A unit direction known to 2 u: no scale, no
                    // attenuation.
                    Incidence {
                        to_light: l,
                        n_dot_l,
                        d_l,
                        d_l_abs: d_l,
                        d_nl_abs: d_nl,
                        lambda: zero,
                        lambda_nl: zero,
                        radial: one,
                        rel_radial: zero,
                        lit,
                    }
                }
            };
            let d_nl = d_l + s(4.1 * U);
            let mut lit = lit;
            let mut factor = radial;
            let mut rel_factor = rel_radial;
            if let Emitter::Positioned {
                spot: Some(spot), ..
            } = term.emitter
            {
                let cos_phi = -S::dot(to_light, S::splat3(spot.axis));
                let d_cos = d_l + s(5.0 * U);
                let margin = d_cos + d_cos + s(U);
                let e = spot.exponent;
                let near = lit
                    & (abs::<S>(cos_phi - s(spot.cos_cutoff)).le(margin)
                        | abs::<S>(cos_phi - s(e.negligible_below)).le(margin));
                uncertain = uncertain | near;
                lit = lit
                    & !near
                    & !(cos_phi.lt(s(spot.cos_cutoff)) | cos_phi.lt(s(e.negligible_below)));
                if !lit.any() {
                    continue;
                }
                // The input's share, e dcos / cos (held below 0.01): lit
                // lanes have cos >= the cone's floor, so where that is not
                // small its inverse bounds 1 / cos without a division.
                // Relative: lambda, and the absolute part over cos.
                let d_cos_abs = d_l_abs + s(5.0 * U);
                let input = if spot.inv_floor > 0.0 {
                    s(e.e) * (s(spot.inv_floor) * d_cos_abs + lambda)
                } else {
                    s(e.e) * (d_cos_abs / cos_phi + lambda)
                };
                let inexact = lit & input.gt(s(0.01));
                uncertain = uncertain | inexact;
                factor = factor * e.pow(lit, cos_phi);
                rel_factor = rel_factor + s(1.006) * input + s(e.own) + s(U);
            }
            let mut light = S::scale3(S::splat3(term.diffuse), n_dot_l);
            let mut highlight = zero;
            let mut rel_highlight = zero;
            if let Some(ks_is) = term.specular {
                let two_nl = n_dot_l + n_dot_l;
                let reflected = S::scaled_sub3(two_nl, normal, to_light);
                let v_dot_r = S::dot(to_eye, reflected);
                let d_vr = d_nl + d_nl + d_l + s(9.2 * U);
                let margin = d_vr + d_vr + s(U);
                let near = lit
                    & (abs::<S>(v_dot_r).le(margin)
                        | abs::<S>(v_dot_r - s(self.ns.negligible_below)).le(margin));
                uncertain = uncertain | near;
                let shiny =
                    lit & !near & v_dot_r.gt(zero) & !v_dot_r.lt(s(self.ns.negligible_below));
                if shiny.any() {
                    // |V.N| rounded up (three products, two sums and the
                    // inputs' roundings: 5.1 u), at most 1: what the errors
                    // along N count for in V.R.
                    let v_dot_n = *v_dot_n.get_or_insert_with(|| {
                        let v_dot_n = abs::<S>(S::dot(to_eye, normal)) + s(5.1 * U);
                        S::select(v_dot_n.lt(one), v_dot_n, one)
                    });
                    // Relative: lambda, and the absolute part over V.R.
                    let d_vr_abs =
                        (d_nl_abs + d_nl_abs + s(2.0 * U)) * v_dot_n + d_l_abs + s(9.2 * U);
                    let input = if self.ns_inv_floor > 0.0 {
                        s(self.ns.e) * (s(self.ns_inv_floor) * d_vr_abs + lambda)
                    } else {
                        s(self.ns.e) * (d_vr_abs / v_dot_r + lambda)
                    };
                    uncertain = uncertain | (shiny & input.gt(s(0.01)));
                    let h = self.ns.pow(shiny, v_dot_r);
                    highlight = S::select(shiny, h, zero);
                    rel_highlight = s(1.006) * input + s(self.ns.own);
                    for c in 0..3 {
                        light[c] = S::select(shiny, light[c] + s(ks_is[c]) * h, light[c]);
                    }
                }
            }
            for c in 0..3 {
                sum[c] = S::select(lit, sum[c] + factor * light[c], sum[c]);
            }
            let (dmax, smax) = (s(term.diffuse_max), s(term.specular_max));
            let spec = smax * highlight;
            let e = factor
                * (dmax * d_nl_abs
                    + dmax * n_dot_l * lambda_nl
                    + (dmax * n_dot_l + spec) * (rel_factor * s(1.01) + s(5.0 * U))
                    + spec * rel_highlight * s(1.01)
                    + s(TINY) * (dmax + smax));
            bound = S::select(lit, bound + e, bound);
        }
        let largest = S::select(sum[0].gt(sum[1]), sum[0], sum[1]);
        let largest = S::select(largest.gt(sum[2]), largest, sum[2]);
        let bound = (bound + s(self.sum_roundoff) * largest) * s(1.001);
        let finite =
            sum[0].is_finite() & sum[1].is_finite() & sum[2].is_finite() & bound.is_finite();
        Bounded {
            rgb: sum,
            bound,
            uncertain: uncertain | (active & !finite),
        }
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;
    use crate::lanes::{Lanes, Mask};
    use crate::render::shading::Shader;
    use crate::scene::Attenuation;
    use crate::test_rng::XorShift;

    fn unit(rng: &mut XorShift) -> DVec3 {
        loop {
            let v = DVec3::new(rng.signed_unit(), rng.signed_unit(), rng.signed_unit());
            if v.length_squared() > 1e-4 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }

    fn uniform(rng: &mut XorShift, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (rng.signed_unit() * 0.5 + 0.5)
    }

    fn pick<T: Copy>(rng: &mut XorShift, items: &[T]) -> T {
        items[(rng.next_u64() % items.len() as u64) as usize]
    }

    fn colour(rng: &mut XorShift, hi: f64) -> Rgb {
        [0; 3].map(|_| uniform(rng, 0.0, hi))
    }

    fn light(rng: &mut XorShift) -> Light {
        let scale = pick(rng, &[1.0, 10.0, 1e3, 1e6]);
        let intensity = colour(rng, scale);
        let attenuation = match rng.next_u64() % 3 {
            0 => Attenuation::NONE,
            1 => Attenuation {
                a0: uniform(rng, 0.0, 1.0),
                a1: uniform(rng, 0.0, 1.0),
                a2: uniform(rng, 0.0, 1.0),
            },
            // a0 near 0: the attenuation's pole at the light.
            _ => Attenuation {
                a0: 1e-7,
                a1: 0.0,
                a2: uniform(rng, 1e-3, 1.0),
            },
        };
        let position = unit(rng) * uniform(rng, 0.3, 8.0);
        match rng.next_u64() % 3 {
            0 => Light::Point {
                position,
                intensity,
                attenuation,
            },
            1 => Light::Spot {
                position,
                direction: unit(rng),
                intensity,
                attenuation,
                cos_cutoff: uniform(rng, 0.0, 90.0).to_radians().cos(),
                exponent: pick(rng, &[0.0, 1.0, 2.0, 2.5, 8.0, 100.0]),
            },
            _ => Light::Directional {
                direction: unit(rng),
                intensity,
            },
        }
    }

    /// On 10^6 random samples (random materials and lights, ns up to 10^4,
    /// intensities up to 10^6, a0 near 0, points near and far, grazing
    /// normals), `|I_f32 - I_f64|` never exceeds the bound where the lane
    /// is certain, few lanes are uncertain, and the bound is not vacuous:
    /// its geometric mean ratio to the error is within 19 (measured 17.0).
    #[test]
    fn the_bound_holds_and_is_not_vacuous() {
        let mut rng = XorShift::new(0xB0_0D);
        let (mut samples, mut uncertain, mut unscenes) = (0u64, 0u64, 0u64);
        let (mut bound_sum, mut error_sum) = (0.0f64, 0.0f64);
        let mut worst = 0.0f64;
        let mut ratios = Vec::new();
        while samples < 1_000_000 {
            let material = Material {
                ka: colour(&mut rng, 1.0),
                kd: colour(&mut rng, 1.0),
                ks: colour(&mut rng, 1.0),
                ns: pick(&mut rng, &[0.0, 1.0, 3.0, 30.0, 500.0, 1e4, 77.7]),
            };
            let ambient = colour(&mut rng, 0.2);
            let lights: Vec<Light> = (0..1 + rng.next_u64() % 4)
                .map(|_| light(&mut rng))
                .collect();
            let Some(single) = BoundedShader::new(&material, ambient, &lights) else {
                unscenes += 1;
                continue;
            };
            let double = Shader::<f64>::new(&material, ambient, &lights);
            for _ in 0..200 {
                let point = unit(&mut rng) * uniform(&mut rng, 0.0, 3.0);
                let normal = unit(&mut rng);
                // Half the eyes graze the surface.
                let mut to_eye = unit(&mut rng);
                if rng.next_u64().is_multiple_of(2) {
                    let t = to_eye - normal * to_eye.dot(normal);
                    if t.length() > 1e-3 {
                        to_eye = (t.normalize() + normal * 1e-3 * rng.signed_unit()).normalize();
                    }
                }
                let exact = double.shade(point.to_array(), normal.to_array(), to_eye.to_array());
                let one = |v: DVec3| v.to_array().map(|c| Lanes([c as f32]));
                let b = single.shade_lanes(Mask([true]), one(point), one(normal), one(to_eye));
                samples += 1;
                if b.uncertain.lane(0) {
                    uncertain += 1;
                    continue;
                }
                let bound = f64::from(b.bound.lane(0));
                let mut error = 0.0f64;
                for (c, exact) in exact.iter().enumerate() {
                    let single = b.rgb[c].lane(0);
                    let e = (f64::from(single) - exact).abs();
                    assert!(
                        e <= bound,
                        "channel {c}: |{single} - {exact}| = {e:e} > bound {bound:e} \
                         ({material:?}, {lights:?}, p {point}, n {normal}, v {to_eye})"
                    );
                    error = error.max(e);
                    worst = worst.max(e / bound.max(f64::MIN_POSITIVE));
                }
                bound_sum += bound;
                error_sum += error;
                if error > 0.0 {
                    ratios.push(bound / error);
                }
            }
        }
        let ratio = bound_sum / error_sum;
        ratios.sort_by(f64::total_cmp);
        let geometric = (ratios.iter().map(|r| r.ln()).sum::<f64>() / ratios.len() as f64).exp();
        eprintln!(
            "{samples} samples: {uncertain} uncertain ({:.3} %), {unscenes} scenes f32 cannot carry, \
             bound / error: sum over sum {ratio:.2}, geometric mean {geometric:.2}, median {:.2}, \
             90th percentile {:.2} ({} samples without error); worst error / bound {worst:.3}",
            100.0 * uncertain as f64 / samples as f64,
            ratios[ratios.len() / 2],
            ratios[ratios.len() * 9 / 10],
            samples - uncertain - ratios.len() as u64,
        );
        // Worst-case constants against errors that mostly cancel: the
        // geometric mean is 17.0, the ratio of sums 22.3 (the issue's
        // target of 16 is not reached); these guard against a looser bound.
        assert!(
            geometric <= 19.0,
            "the bound is {geometric:.1} times the error (geometric mean)"
        );
        assert!(
            ratio <= 26.0,
            "the bound is {ratio:.1} times the error (sum over sum)"
        );
        assert!(
            uncertain * 100 < samples,
            "{uncertain} of {samples} uncertain"
        );
    }
}
