//! The ACES 2.0 output transform on vector lanes: [`Aces2::apply`]
//! rewritten with masks instead of branches, in one of two [`Precision`]s.
//!
//! The same f32 operations in the same order as the scalar code, so the
//! same roundings, with two differences in kind:
//!
//! - `powf`, `atan2f`, `sinf`/`cosf` and `log10f` are the precision's: for
//!   [`Precision::Exact`], `crate::lanes::math`'s f64 functions narrowed to
//!   f32 (the correctly rounded f32, as libm's almost always is too; where
//!   the two differ, by one f32 ulp), `V::Narrow` pixels at a time (4 on
//!   AVX2, 8 on AVX-512); for [`Precision::Fast`], `crate::lanes::math32`'s
//!   f32 functions (a few ulps), `V::Single` pixels at a time (8 on both).
//! - every branch is evaluated and selected by mask; lanes a branch does not
//!   select may compute NaN there, which the select drops.
//!
//! The hue-table searches (a binary search over a few entries) stay scalar
//! per lane, the very functions the scalar transform calls.
//!
//! So the exact lanes give the scalar transform's bits except where a
//! narrowed f64 function and libm round differently, and the fast lanes a
//! value whose encoding is within about 2e-5 of theirs (the tests of `batch.rs` measure both).

use std::marker::PhantomData;

use super::cam::JMhParams;
use super::chroma::{ChromaCompress, Resolved};
use super::gamut::{hue_params, reach_m_from_table, GamutCompress};
use super::tonescale::ToneScale;
use super::{
    Aces2, CAM_NL_OFFSET, COMPRESSION_THRESHOLD, HUE_LIMIT, J_SCALE, M33, PI, SMOOTH_CUSPS,
};

use crate::lanes::{math, math32, Simd, Single, Vector, MAX_LANES};

/// How the lanes evaluate `powf`, `atan2f`, `sinf`/`cosf` and `log10f`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// `crate::lanes::math`'s f64 functions narrowed to f32, on as many f32
    /// lanes as the ISA has f64 ones: the correctly rounded f32, so the
    /// scalar transform's bits almost everywhere (for 16-bit codes).
    Exact,
    /// `crate::lanes::math32`'s f32 functions, a few ulps each, on the
    /// ISA's widest f32 lanes (8 on AVX2): an encoded value within about
    /// 1e-5 of the exact lanes' (`tests`), for 8-bit codes (whose step is
    /// 3.9e-3).
    Fast,
}

/// The elementary functions of a lane transform, and its lane type.
pub(super) trait LaneMath {
    type S: Single;
    fn pow(x: Self::S, e: Self::S) -> Self::S;
    fn log10(x: Self::S) -> Self::S;
    fn atan2(y: Self::S, x: Self::S) -> Self::S;
    /// `(sin, cos)` of a hue in degrees.
    fn sin_cos_degrees(h: Self::S) -> (Self::S, Self::S);
}

/// [`Precision::Exact`] on `V`'s ISA.
pub(super) struct Exact<V>(PhantomData<V>);

impl<V: Vector> LaneMath for Exact<V> {
    type S = V::Narrow;
    #[inline(always)]
    fn pow(x: V::Narrow, e: V::Narrow) -> V::Narrow {
        math::pow(V::widen(x), V::widen(e)).narrow()
    }
    #[inline(always)]
    fn log10(x: V::Narrow) -> V::Narrow {
        math::log10(V::widen(x)).narrow()
    }
    #[inline(always)]
    fn atan2(y: V::Narrow, x: V::Narrow) -> V::Narrow {
        math::atan2(V::widen(y), V::widen(x)).narrow()
    }
    #[inline(always)]
    fn sin_cos_degrees(h: V::Narrow) -> (V::Narrow, V::Narrow) {
        // The scalar transform's radians (one f32 rounding), then sin, cos.
        let h_rad = sp::<V::Narrow>(PI) * h / sp(180.0);
        let (sin, cos) = math::sin_cos(V::widen(h_rad));
        (sin.narrow(), cos.narrow())
    }
}

/// [`Precision::Fast`] on lanes `S`.
pub(super) struct Fast<S>(PhantomData<S>);

impl<S: Single> LaneMath for Fast<S> {
    type S = S;
    #[inline(always)]
    fn pow(x: S, e: S) -> S {
        math32::pow(x, e)
    }
    #[inline(always)]
    fn log10(x: S) -> S {
        math32::log10(x)
    }
    #[inline(always)]
    fn atan2(y: S, x: S) -> S {
        math32::atan2(y, x)
    }
    #[inline(always)]
    fn sin_cos_degrees(h: S) -> (S, S) {
        math32::sin_cos_degrees(h)
    }
}

pub(super) type L3<S> = [S; 3];

#[inline(always)]
pub(super) fn sp<S: Simd<Scalar = f32>>(x: f32) -> S {
    S::splat(x)
}

/// `x.powf(e)` for `e > 0`, by `M`'s function.
#[inline(always)]
fn powf<M: LaneMath>(x: M::S, e: M::S) -> M::S {
    M::pow(x, e)
}

#[inline(always)]
fn powf_c<M: LaneMath>(x: M::S, e: f32) -> M::S {
    powf::<M>(x, sp(e))
}

#[inline(always)]
fn mul_v<S: Simd<Scalar = f32>>(v: L3<S>, m: &M33) -> L3<S> {
    [
        v[0] * sp(m[0]) + v[1] * sp(m[1]) + v[2] * sp(m[2]),
        v[0] * sp(m[3]) + v[1] * sp(m[4]) + v[2] * sp(m[5]),
        v[0] * sp(m[6]) + v[1] * sp(m[7]) + v[2] * sp(m[8]),
    ]
}

/// OCIO's range op: NaN to `lo`.
#[inline(always)]
fn clamp<S: Simd<Scalar = f32>>(v: S, lo: f32, hi: f32) -> S {
    S::select(v.gt(sp(lo)), v.min(sp(hi)), sp(lo))
}

#[inline(always)]
fn compress_cone<M: LaneMath>(rc: M::S) -> M::S {
    let f_l_y = powf_c::<M>(rc, 0.42);
    f_l_y / (sp::<M::S>(CAM_NL_OFFSET) + f_l_y)
}

#[inline(always)]
fn decompress_cone<M: LaneMath>(ra: M::S) -> M::S {
    let ra_lim = ra.min(sp(0.99));
    let f_l_y = (sp::<M::S>(CAM_NL_OFFSET) * ra_lim) / (sp::<M::S>(1.0) - ra_lim);
    powf_c::<M>(f_l_y, 1.0 / 0.42)
}

#[inline(always)]
fn rgb_to_aab<M: LaneMath>(rgb: L3<M::S>, p: &JMhParams) -> L3<M::S> {
    let m = mul_v(rgb, &p.rgb_to_cam16_c);
    let a = [
        compress_cone::<M>(m[0].abs()).copysign(m[0]),
        compress_cone::<M>(m[1].abs()).copysign(m[1]),
        compress_cone::<M>(m[2].abs()).copysign(m[2]),
    ];
    mul_v(a, &p.cone_response_to_aab)
}

#[inline(always)]
fn aab_to_rgb<M: LaneMath>(aab: L3<M::S>, p: &JMhParams) -> L3<M::S> {
    let a = mul_v(aab, &p.aab_to_cone_response);
    let m = [
        decompress_cone::<M>(a[0].abs()).copysign(a[0]),
        decompress_cone::<M>(a[1].abs()).copysign(a[1]),
        decompress_cone::<M>(a[2].abs()).copysign(a[2]),
    ];
    mul_v(m, &p.cam16_c_to_rgb)
}

#[inline(always)]
fn achromatic_to_j<M: LaneMath>(a: M::S, cz: f32) -> M::S {
    sp::<M::S>(J_SCALE) * powf_c::<M>(a, cz)
}

#[inline(always)]
fn tonescale_a_to_j<M: LaneMath>(a: M::S, p: &JMhParams, t: &ToneScale) -> M::S {
    let y = decompress_cone::<M>(sp::<M::S>(p.a_w_j) * a) / sp(p.f_l_n);
    let f = sp::<M::S>(t.m_2) * powf_c::<M>(y / (y + sp(t.s_2)), t.g);
    let y_out = (f * f / (f + sp(t.t_1))).max(sp(0.0)) * sp(t.n_r);
    let ra = compress_cone::<M>(y_out * sp(p.f_l_n));
    achromatic_to_j::<M>(ra * sp(p.inv_a_w_j), p.cz).copysign(a)
}

#[inline(always)]
fn toe_fwd<S: Simd<Scalar = f32>>(x: S, limit: S, k1_in: S, k2_in: S) -> S {
    let k2 = k2_in.max(sp(0.001));
    let k1 = (k1_in * k1_in + k2 * k2).sqrt();
    let k3 = (limit + k1) / (limit + k2);
    let minus_b = k3 * x - k1;
    let minus_ac = k2 * k3 * x;
    let toe = sp::<S>(0.5) * (minus_b + (minus_b * minus_b + sp::<S>(4.0) * minus_ac).sqrt());
    S::select(x.gt(limit), x, toe)
}

#[inline(always)]
fn chroma_compress_norm<S: Simd<Scalar = f32>>(cos_hr1: S, sin_hr1: S, scale: f32) -> S {
    let cos_hr2 = sp::<S>(2.0) * cos_hr1 * cos_hr1 - sp(1.0);
    let sin_hr2 = sp::<S>(2.0) * cos_hr1 * sin_hr1;
    let cos_hr3 = sp::<S>(4.0) * cos_hr1 * cos_hr1 * cos_hr1 - sp::<S>(3.0) * cos_hr1;
    let sin_hr3 = sp::<S>(3.0) * sin_hr1 - sp::<S>(4.0) * sin_hr1 * sin_hr1 * sin_hr1;
    let m = sp::<S>(11.34072) * cos_hr1
        + sp::<S>(16.46899) * cos_hr2
        + sp::<S>(7.88380) * cos_hr3
        + sp::<S>(14.66441) * sin_hr1
        + sp::<S>(-6.37224) * sin_hr2
        + sp::<S>(9.19364) * sin_hr3
        + sp(77.12896);
    m * sp(scale)
}

/// `chroma_compress_fwd`'s M (its J is `j_ts`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn chroma_compress_m<M: LaneMath>(
    j: M::S,
    m: M::S,
    j_ts: M::S,
    m_norm: M::S,
    reach_max_m: M::S,
    limit_j_max: f32,
    model_gamma_inv: f32,
    c: &ChromaCompress,
) -> M::S {
    let nj = j_ts / sp(limit_j_max);
    let snj = (sp::<M::S>(1.0) - nj).max(sp(0.0));
    let limit = powf_c::<M>(nj, model_gamma_inv) * reach_max_m / m_norm;
    let mut m_cp = m * powf_c::<M>(j_ts / j, model_gamma_inv);
    m_cp = m_cp / m_norm;
    m_cp = limit
        - toe_fwd(
            limit - m_cp,
            limit - sp(0.001),
            snj * sp(c.sat),
            (nj * nj + sp(c.sat_thr)).sqrt(),
        );
    m_cp = toe_fwd(m_cp, limit, nj * sp(c.compr), snj);
    m_cp = m_cp * m_norm;
    M::S::select(m.equals(sp(0.0)), m, m_cp)
}

#[inline(always)]
fn solve_j_intersect<S: Simd<Scalar = f32>>(
    j: S,
    m: S,
    focus_j: S,
    max_j: f32,
    slope_gain: S,
) -> S {
    let m_scaled = m / slope_gain;
    let a = m_scaled / focus_j;
    let max_j = sp::<S>(max_j);
    // j < focus_j:
    let b = sp::<S>(1.0) - m_scaled;
    let c = -j;
    let det = b * b - sp::<S>(4.0) * a * c;
    let below = sp::<S>(-2.0) * c / (b + det.sqrt());
    // otherwise:
    let b = -(sp::<S>(1.0) + m_scaled + max_j * a);
    let c = max_j * m_scaled + j;
    let det = b * b - sp::<S>(4.0) * a * c;
    let above = sp::<S>(-2.0) * c / (b - det.sqrt());
    S::select(j.lt(focus_j), below, above)
}

#[inline(always)]
fn line_boundary_intersection_m<M: LaneMath>(
    j_axis_intersect: M::S,
    slope: M::S,
    inv_gamma: M::S,
    j_max: M::S,
    m_max: M::S,
    j_reference: M::S,
) -> M::S {
    let normalised = j_axis_intersect / j_reference;
    let shifted = j_reference * powf::<M>(normalised, inv_gamma);
    shifted * m_max / (j_max - slope * m_max)
}

#[inline(always)]
fn smin_scaled<S: Simd<Scalar = f32>>(a: S, b: S, scale_reference: S) -> S {
    let s = sp::<S>(SMOOTH_CUSPS) * scale_reference;
    let h = (s - (a - b).abs()).max(sp(0.0)) / s;
    a.min(b) - h * h * h * s * sp(1.0 / 6.0)
}

#[inline(always)]
fn remap_m<S: Simd<Scalar = f32>>(m: S, gamut_boundary_m: S, reach_boundary_m: S) -> S {
    let proportion = (gamut_boundary_m / reach_boundary_m).max(sp(COMPRESSION_THRESHOLD));
    let threshold = proportion * gamut_boundary_m;
    let m_offset = m - threshold;
    let gamut_offset = gamut_boundary_m - threshold;
    let reach_offset = reach_boundary_m - threshold;
    let scale = reach_offset / ((reach_offset / gamut_offset) - sp(1.0));
    let nd = m_offset / scale;
    let remapped = threshold + scale * nd / (sp::<S>(1.0) + nd);
    S::select(m.le(threshold) | proportion.ge(sp(1.0)), m, remapped)
}

/// The per-hue parameters of [`hue_params`], lane by lane.
struct HueLanes<S> {
    cusp_j: S,
    cusp_m: S,
    gamma_top_inv: S,
    focus_j: S,
    analytical_threshold: S,
}

#[inline(always)]
fn hue_lanes<S: Simd<Scalar = f32>>(
    h: S,
    limit_j_max: f32,
    model_gamma_inv: f32,
    g: &GamutCompress,
) -> HueLanes<S> {
    let hs = h.to_array();
    let mut out = [[0.0f32; MAX_LANES]; 5];
    let r = Resolved {
        limit_j_max,
        model_gamma_inv,
        reach_max_m: 0.0, // not read by hue_params
    };
    for i in 0..S::N {
        let p = hue_params(hs[i], &r, g);
        out[0][i] = p.jm_cusp[0];
        out[1][i] = p.jm_cusp[1];
        out[2][i] = p.gamma_top_inv;
        out[3][i] = p.focus_j;
        out[4][i] = p.analytical_threshold;
    }
    HueLanes {
        cusp_j: S::from_fn(|i| out[0][i]),
        cusp_m: S::from_fn(|i| out[1][i]),
        gamma_top_inv: S::from_fn(|i| out[2][i]),
        focus_j: S::from_fn(|i| out[3][i]),
        analytical_threshold: S::from_fn(|i| out[4][i]),
    }
}

/// `gamut_compress_fwd` of `(j, m, h)`: the new (J, M).
#[inline(always)]
fn gamut_compress<M: LaneMath>(
    t: &Aces2,
    j: M::S,
    m: M::S,
    h: M::S,
    reach_max_m: M::S,
) -> (M::S, M::S) {
    type S<M> = <M as LaneMath>::S;
    let g = &t.gamut;
    let limit = t.limit_j_max;
    let zero = sp::<S<M>>(0.0);
    let hp = hue_lanes::<S<M>>(h, limit, t.model_gamma_inv, g);

    let mut slope_gain = sp::<S<M>>(limit * g.focus_dist);
    let ratio = sp::<S<M>>(limit) - hp.analytical_threshold;
    let ratio = ratio / (sp::<S<M>>(limit) - j).max(sp(0.0001));
    let adjustment = M::log10(ratio);
    let adjustment = adjustment * adjustment + sp(1.0);
    slope_gain = S::<M>::select(
        j.gt(hp.analytical_threshold),
        slope_gain * adjustment,
        slope_gain,
    );

    let j_intersect_source = solve_j_intersect(j, m, hp.focus_j, limit, slope_gain);
    let direction = S::<M>::select(
        j_intersect_source.lt(hp.focus_j),
        j_intersect_source,
        sp::<S<M>>(limit) - j_intersect_source,
    );
    let gamut_slope = direction * (j_intersect_source - hp.focus_j) / (hp.focus_j * slope_gain);
    let j_intersect_cusp = solve_j_intersect(hp.cusp_j, hp.cusp_m, hp.focus_j, limit, slope_gain);
    let limit_v = sp::<S<M>>(limit);
    let lower = line_boundary_intersection_m::<M>(
        j_intersect_source,
        gamut_slope,
        sp(g.lower_hull_gamma_inv),
        hp.cusp_j,
        hp.cusp_m,
        j_intersect_cusp,
    );
    let upper = line_boundary_intersection_m::<M>(
        limit_v - j_intersect_source,
        -gamut_slope,
        hp.gamma_top_inv,
        limit_v - hp.cusp_j,
        hp.cusp_m,
        limit_v - j_intersect_cusp,
    );
    let gamut_boundary_m = smin_scaled(lower, upper, hp.cusp_m);
    let reach_boundary_m = line_boundary_intersection_m::<M>(
        j_intersect_source,
        gamut_slope,
        sp(t.model_gamma_inv),
        limit_v,
        reach_max_m,
        limit_v,
    );
    let remapped = remap_m(m, gamut_boundary_m, reach_boundary_m);
    let compressed_j = j_intersect_source + remapped * gamut_slope;

    // The guards, innermost first: no boundary (M to 0), no chroma or above
    // the limit (M to 0), no lightness (both to 0).
    let no_boundary = gamut_boundary_m.le(zero);
    let (mut out_j, mut out_m) = (
        S::<M>::select(no_boundary, j, compressed_j),
        S::<M>::select(no_boundary, zero, remapped),
    );
    let pass = m.le(zero) | j.gt(limit_v);
    out_j = S::<M>::select(pass, j, out_j);
    out_m = S::<M>::select(pass, zero, out_m);
    let dark = j.le(zero);
    (
        S::<M>::select(dark, zero, out_j),
        S::<M>::select(dark, zero, out_m),
    )
}

impl Aces2 {
    /// [`Aces2::apply`] of `M::S::N` colours at once.
    #[inline(always)]
    pub(super) fn apply_lanes<M: LaneMath>(&self, ap0: L3<M::S>) -> L3<M::S> {
        type S<M> = <M as LaneMath>::S;
        let ap1 = mul_v(ap0, &self.ap0_to_ap1);
        let ap1 = [
            clamp(ap1[0], 0.0, self.upper_bound),
            clamp(ap1[1], 0.0, self.upper_bound),
            clamp(ap1[2], 0.0, self.upper_bound),
        ];
        let rgb_in = mul_v(ap1, &self.ap1_to_ap0);
        let p = &self.p_in;
        let aab = rgb_to_aab::<M>(rgb_in, p);

        // aab_to_jmh, A <= 0 to (0, 0, 0).
        let lit = aab[0].gt(sp(0.0));
        let zero = sp::<S<M>>(0.0);
        let j = S::<M>::select(lit, achromatic_to_j::<M>(aab[0], p.cz), zero);
        let m = S::<M>::select(lit, (aab[1] * aab[1] + aab[2] * aab[2]).sqrt(), zero);
        let radians = M::atan2(aab[2], aab[1]);
        let degrees = sp::<S<M>>(180.0) * radians / sp(PI);
        let degrees = S::<M>::select(degrees.lt(zero), degrees + sp(HUE_LIMIT), degrees);
        let h = S::<M>::select(lit, degrees, zero);

        let hs = h.to_array();
        let reach_max_m = S::<M>::from_fn(|i| reach_m_from_table(hs[i], &self.reach_m_table));
        let (sin_hr, cos_hr) = M::sin_cos_degrees(h);
        let m_norm = chroma_compress_norm(cos_hr, sin_hr, self.chroma.scale);
        let j_ts = tonescale_a_to_j::<M>(aab[0], p, &self.tonescale);
        let m_cp = chroma_compress_m::<M>(
            j,
            m,
            j_ts,
            m_norm,
            reach_max_m,
            self.limit_j_max,
            self.model_gamma_inv,
            &self.chroma,
        );
        let (j_out, m_out) = gamut_compress::<M>(self, j_ts, m_cp, h, reach_max_m);

        let q = &self.p_out;
        let aab_out = [
            powf_c::<M>(j_out * sp(1.0 / J_SCALE), q.inv_cz),
            m_out * cos_hr,
            m_out * sin_hr,
        ];
        let rgb = aab_to_rgb::<M>(aab_out, q);
        [
            clamp(rgb[0], 0.0, self.peak_norm),
            clamp(rgb[1], 0.0, self.peak_norm),
            clamp(rgb[2], 0.0, self.peak_norm),
        ]
    }
}
