//! The ACES 2.0 output transform on vector lanes: [`Aces2::apply`]
//! rewritten with masks instead of branches, in one of two [`Precision`]s.
//!
//! The same f32 operations in the same order as the scalar code, so the
//! same roundings, with two differences in kind:
//!
//! - `powf`, `atan2f` and `log10f` are the precision's: for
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
use super::chroma::ChromaCompress;
use super::gamut::GamutCompress;
use super::tonescale::ToneScale;
use super::{
    Aces2, Table1, CAM_NL_OFFSET, COMPRESSION_THRESHOLD, CUSP_MID_BLEND, FIRST_NOMINAL_INDEX,
    FOCUS_GAIN_BLEND, HUE_LIMIT, J_SCALE, LOWER_WRAP_INDEX, M33, PI, SMOOTH_CUSPS,
    UPPER_WRAP_INDEX,
};

use crate::lanes::{math, math32, Simd, Single, Vector, VectorMask};

/// How the lanes evaluate `powf`, `atan2f` and `log10f`.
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

/// `tonescale_a`: the tonescaled achromatic response's magnitude.
#[inline(always)]
fn tonescale_a<M: LaneMath>(a: M::S, p: &JMhParams, t: &ToneScale) -> M::S {
    let y = decompress_cone::<M>(sp::<M::S>(p.a_w_j) * a) / sp(p.f_l_n);
    let f = sp::<M::S>(t.m_2) * powf_c::<M>(y / (y + sp(t.s_2)), t.g);
    let y_out = (f * f / (f + sp(t.t_1))).max(sp(0.0)) * sp(t.n_r);
    compress_cone::<M>(y_out * sp(p.f_l_n)) * sp(p.inv_a_w_j)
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

/// `chroma_compress_fwd`'s M (its J is `j_ts`; the ratios are its).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn chroma_compress_m<S: Simd<Scalar = f32>>(
    m: S,
    j_ts: S,
    a_ratio: S,
    limit_ratio: S,
    m_norm: S,
    reach_max_m: S,
    limit_j_max: f32,
    c: &ChromaCompress,
) -> S {
    let nj = j_ts / sp(limit_j_max);
    let snj = (sp::<S>(1.0) - nj).max(sp(0.0));
    let limit = limit_ratio * reach_max_m / m_norm;
    let mut m_cp = m * a_ratio;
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
    S::select(m.equals(sp(0.0)), m, m_cp)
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

/// The per-hue parameters of `hue_params`, lane by lane.
pub(super) struct HueLanes<S> {
    pub(super) cusp_j: S,
    pub(super) cusp_m: S,
    pub(super) gamma_top_inv: S,
    pub(super) focus_j: S,
    pub(super) analytical_threshold: S,
}

/// `lookup_hue_interval` of each lane: the same probes in the same order,
/// as masks (every lane steps until the last one's interval is found),
/// indices held as integer-valued f32 (exact: the table has 363 entries).
#[inline(always)]
fn hue_interval<S: Single>(h: S, hues: &Table1, range: [i32; 2]) -> S {
    let mut i = sp::<S>(FIRST_NOMINAL_INDEX as f32) + math32::floor(h);
    let mut lo = (i + sp(range[0] as f32)).max(sp(LOWER_WRAP_INDEX as f32));
    let mut hi = (i + sp(range[1] as f32)).min(sp(UPPER_WRAP_INDEX as f32));
    loop {
        let searching = (lo + sp(1.0)).lt(hi);
        if !searching.any() {
            break;
        }
        let above = h.gt(S::gather(hues, i));
        lo = S::select(searching & above, i, lo);
        hi = S::select(searching & !above, i, hi);
        i = S::select(searching, math32::floor((lo + hi) * sp(0.5)), i);
    }
    hi.max(sp(1.0))
}

/// `reach_m_from_table` of each lane.
#[inline(always)]
pub(super) fn reach_m_lanes<S: Single>(h: S, table: &Table1) -> S {
    let base = math32::floor(h);
    let t = h - base;
    let lo = base + sp(FIRST_NOMINAL_INDEX as f32);
    lerp(S::gather(table, lo), S::gather(table, lo + sp(1.0)), t)
}

/// `lerpf`: `(b - a) z + a`.
#[inline(always)]
fn lerp<S: Simd<Scalar = f32>>(a: S, b: S, z: S) -> S {
    (b - a) * z + a
}

/// [`hue_params`] of each lane: the interval's cusp (J, M, upper gamma)
/// interpolated, the focus J and the analytical threshold.
#[inline(always)]
pub(super) fn hue_lanes<S: Single>(h: S, limit_j_max: f32, g: &GamutCompress) -> HueLanes<S> {
    let hi = hue_interval(h, &g.hue_table, g.search_range);
    let lo = hi - sp(1.0);
    let (h_lo, h_hi) = (S::gather(&g.hue_table, lo), S::gather(&g.hue_table, hi));
    let t = (h - h_lo) / (h_hi - h_lo);
    // The cusp table's rows are (J, M, gamma) in a row of f32.
    let cusps = g.cusp_table.as_flattened();
    let (row_lo, row_hi) = (lo * sp(3.0), hi * sp(3.0));
    let cusp_j = lerp(S::gather(cusps, row_lo), S::gather(cusps, row_hi), t);
    let cusp_m = lerp(
        S::gather(cusps, row_lo + sp(1.0)),
        S::gather(cusps, row_hi + sp(1.0)),
        t,
    );
    let gamma_top_inv = lerp(
        S::gather(cusps, row_lo + sp(2.0)),
        S::gather(cusps, row_hi + sp(2.0)),
        t,
    );
    let blend = (sp::<S>(CUSP_MID_BLEND) - cusp_j / sp(limit_j_max)).min(sp(1.0));
    HueLanes {
        cusp_j,
        cusp_m,
        gamma_top_inv,
        focus_j: lerp(cusp_j, sp(g.mid_j), blend),
        analytical_threshold: lerp(cusp_j, sp(limit_j_max), sp(FOCUS_GAIN_BLEND)),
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
    let hp = hue_lanes::<S<M>>(h, limit, g);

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

/// A colour in the model: its Aab, chroma M and hue h in degrees.
struct Front<S> {
    aab: L3<S>,
    m: S,
    h: S,
}

/// The tonescaled achromatic response's magnitude and J.
struct Toned<S> {
    a_ts: S,
    j_ts: S,
}

/// The compressed J and M, and the hue's cosine and sine.
struct Compressed<S> {
    j: S,
    m: S,
    cos_hr: S,
    sin_hr: S,
}

impl Aces2 {
    /// [`Aces2::apply`] of `M::S::N` colours at once.
    #[inline(always)]
    pub(super) fn apply_lanes<M: LaneMath>(&self, ap0: L3<M::S>) -> L3<M::S> {
        let front = self.front::<M>(ap0);
        let toned = self.toned::<M>(&front);
        let compressed = self.compressed::<M>(&front, &toned);
        self.back::<M>(&compressed)
    }

    /// [`Aces2::apply_lanes`] of two sets of colours, stage by stage in
    /// turn: each stage is a long chain of dependent operations (the
    /// tonescale is four powers in a row), and two independent chains side
    /// by side keep the vector units busy where one would wait on each
    /// result. The same operations on each lane as `apply_lanes`.
    #[inline(always)]
    pub(super) fn apply_lanes_pair<M: LaneMath>(&self, x: L3<M::S>, y: L3<M::S>) -> [L3<M::S>; 2] {
        let (fx, fy) = (self.front::<M>(x), self.front::<M>(y));
        let (tx, ty) = (self.toned::<M>(&fx), self.toned::<M>(&fy));
        let cx = self.compressed::<M>(&fx, &tx);
        let cy = self.compressed::<M>(&fy, &ty);
        [self.back::<M>(&cx), self.back::<M>(&cy)]
    }

    /// The input clamp, then JMh without J (see Aces2::apply): A <= 0 to
    /// M = h = 0.
    #[inline(always)]
    fn front<M: LaneMath>(&self, ap0: L3<M::S>) -> Front<M::S> {
        type S<M> = <M as LaneMath>::S;
        let ap1 = mul_v(ap0, &self.ap0_to_ap1);
        let ap1 = [
            clamp(ap1[0], 0.0, self.upper_bound),
            clamp(ap1[1], 0.0, self.upper_bound),
            clamp(ap1[2], 0.0, self.upper_bound),
        ];
        let rgb_in = mul_v(ap1, &self.ap1_to_ap0);
        let aab = rgb_to_aab::<M>(rgb_in, &self.p_in);
        let lit = aab[0].gt(sp(0.0));
        let zero = sp::<S<M>>(0.0);
        let m = S::<M>::select(lit, (aab[1] * aab[1] + aab[2] * aab[2]).sqrt(), zero);
        let radians = M::atan2(aab[2], aab[1]);
        let degrees = sp::<S<M>>(180.0) * radians / sp(PI);
        let degrees = S::<M>::select(degrees.lt(zero), degrees + sp(HUE_LIMIT), degrees);
        let h = S::<M>::select(lit, degrees, zero);
        Front { aab, m, h }
    }

    #[inline(always)]
    fn toned<M: LaneMath>(&self, front: &Front<M::S>) -> Toned<M::S> {
        let p = &self.p_in;
        let a_ts = tonescale_a::<M>(front.aab[0], p, &self.tonescale);
        let j_ts = achromatic_to_j::<M>(a_ts, p.cz).copysign(front.aab[0]);
        Toned { a_ts, j_ts }
    }

    /// Chroma compression, then gamut compression.
    #[inline(always)]
    fn compressed<M: LaneMath>(&self, f: &Front<M::S>, t: &Toned<M::S>) -> Compressed<M::S> {
        type S<M> = <M as LaneMath>::S;
        let zero = sp::<S<M>>(0.0);
        let reach_max_m = reach_m_lanes(f.h, &self.reach_m_table);
        let chromatic = f.m.gt(zero);
        let cos_hr = S::<M>::select(chromatic, f.aab[1] / f.m, sp(1.0));
        let sin_hr = S::<M>::select(chromatic, f.aab[2] / f.m, zero);
        let m_norm = chroma_compress_norm(cos_hr, sin_hr, self.chroma.scale);
        let m_cp = chroma_compress_m(
            f.m,
            t.j_ts,
            t.a_ts / f.aab[0],
            t.a_ts / sp(self.limit_a),
            m_norm,
            reach_max_m,
            self.limit_j_max,
            &self.chroma,
        );
        let (j, m) = gamut_compress::<M>(self, t.j_ts, m_cp, f.h, reach_max_m);
        Compressed {
            j,
            m,
            cos_hr,
            sin_hr,
        }
    }

    /// JMh back to display-linear RGB, and the output clamp.
    #[inline(always)]
    fn back<M: LaneMath>(&self, c: &Compressed<M::S>) -> L3<M::S> {
        let q = &self.p_out;
        let aab_out = [
            powf_c::<M>(c.j * sp(1.0 / J_SCALE), q.inv_cz),
            c.m * c.cos_hr,
            c.m * c.sin_hr,
        ];
        let rgb = aab_to_rgb::<M>(aab_out, q);
        [
            clamp(rgb[0], 0.0, self.peak_norm),
            clamp(rgb[1], 0.0, self.peak_norm),
            clamp(rgb[2], 0.0, self.peak_norm),
        ]
    }
}
