//! Gamut compression: M compressed towards the limiting gamut's hull along
//! lines aimed at a lightness-dependent focus.

use super::cam::lerpf;
use super::chroma::Resolved;
use super::{
    Table1, Table3, COMPRESSION_THRESHOLD, CUSP_MID_BLEND, F3, FIRST_NOMINAL_INDEX,
    FOCUS_GAIN_BLEND, LOWER_WRAP_INDEX, SMOOTH_CUSPS, UPPER_WRAP_INDEX,
};

#[derive(Clone, Debug)]
pub(super) struct GamutCompress {
    pub(super) mid_j: f32,
    pub(super) focus_dist: f32,
    pub(super) lower_hull_gamma_inv: f32,
    pub(super) search_range: [i32; 2],
    pub(super) hue_table: Table1,
    pub(super) cusp_table: Table3,
}

#[derive(Clone, Copy, Debug)]
pub(super) struct HueParams {
    pub(super) gamma_bottom_inv: f32,
    pub(super) jm_cusp: [f32; 2],
    pub(super) gamma_top_inv: f32,
    pub(super) focus_j: f32,
    pub(super) analytical_threshold: f32,
}

#[inline]
pub(super) fn hue_position(wrapped_hue: f32) -> usize {
    // hue_limit is the table's size: the position is the hue's integer part.
    wrapped_hue as u32 as usize
}

pub(super) fn lookup_hue_interval(h: f32, hues: &Table1, range: [i32; 2]) -> usize {
    let mut i = FIRST_NOMINAL_INDEX + hue_position(h);
    let mut lo = (LOWER_WRAP_INDEX as i32).max(i as i32 + range[0]) as usize;
    let mut hi = (UPPER_WRAP_INDEX as i32).min(i as i32 + range[1]) as usize;
    while lo + 1 < hi {
        if h > hues[i] {
            lo = i;
        } else {
            hi = i;
        }
        i = (lo + hi) / 2;
    }
    hi.max(1)
}

pub(super) fn reach_m_from_table(h: f32, table: &Table1) -> f32 {
    let base = hue_position(h);
    let t = h - base as f32;
    let lo = base + FIRST_NOMINAL_INDEX;
    lerpf(table[lo], table[lo + 1], t)
}

#[inline]
pub(super) fn get_focus_gain(
    j: f32,
    analytical_threshold: f32,
    limit_j_max: f32,
    focus_dist: f32,
) -> f32 {
    let mut gain = limit_j_max * focus_dist;
    if j > analytical_threshold {
        let mut adjustment =
            ((limit_j_max - analytical_threshold) / (limit_j_max - j).max(0.0001)).log10();
        adjustment = adjustment * adjustment + 1.0;
        gain *= adjustment;
    }
    gain
}

#[inline]
pub(super) fn solve_j_intersect(j: f32, m: f32, focus_j: f32, max_j: f32, slope_gain: f32) -> f32 {
    let m_scaled = m / slope_gain;
    let a = m_scaled / focus_j;
    if j < focus_j {
        let b = 1.0 - m_scaled;
        let c = -j;
        let det = b * b - 4.0 * a * c;
        -2.0 * c / (b + det.sqrt())
    } else {
        let b = -(1.0 + m_scaled + max_j * a);
        let c = max_j * m_scaled + j;
        let det = b * b - 4.0 * a * c;
        -2.0 * c / (b - det.sqrt())
    }
}

#[inline]
pub(super) fn smin_scaled(a: f32, b: f32, scale_reference: f32) -> f32 {
    let s = SMOOTH_CUSPS * scale_reference;
    let h = (s - (a - b).abs()).max(0.0) / s;
    a.min(b) - h * h * h * s * (1.0 / 6.0)
}

#[inline]
pub(super) fn compression_vector_slope(
    intersect_j: f32,
    focus_j: f32,
    limit_j_max: f32,
    slope_gain: f32,
) -> f32 {
    let direction = if intersect_j < focus_j {
        intersect_j
    } else {
        limit_j_max - intersect_j
    };
    direction * (intersect_j - focus_j) / (focus_j * slope_gain)
}

#[inline]
pub(super) fn line_boundary_intersection_m(
    j_axis_intersect: f32,
    slope: f32,
    inv_gamma: f32,
    j_max: f32,
    m_max: f32,
    j_reference: f32,
) -> f32 {
    let normalised = j_axis_intersect / j_reference;
    let shifted = j_reference * normalised.powf(inv_gamma);
    shifted * m_max / (j_max - slope * m_max)
}

#[inline]
pub(super) fn gamut_boundary_intersection(
    jm_cusp: [f32; 2],
    j_max: f32,
    gamma_top_inv: f32,
    gamma_bottom_inv: f32,
    j_intersect_source: f32,
    slope: f32,
    j_intersect_cusp: f32,
) -> f32 {
    let lower = line_boundary_intersection_m(
        j_intersect_source,
        slope,
        gamma_bottom_inv,
        jm_cusp[0],
        jm_cusp[1],
        j_intersect_cusp,
    );
    let upper = line_boundary_intersection_m(
        j_max - j_intersect_source,
        -slope,
        gamma_top_inv,
        j_max - jm_cusp[0],
        jm_cusp[1],
        j_max - j_intersect_cusp,
    );
    smin_scaled(lower, upper, jm_cusp[1])
}

#[inline]
pub(super) fn remap_m(m: f32, gamut_boundary_m: f32, reach_boundary_m: f32) -> f32 {
    let proportion = (gamut_boundary_m / reach_boundary_m).max(COMPRESSION_THRESHOLD);
    let threshold = proportion * gamut_boundary_m;
    if m <= threshold || proportion >= 1.0 {
        return m;
    }
    let m_offset = m - threshold;
    let gamut_offset = gamut_boundary_m - threshold;
    let reach_offset = reach_boundary_m - threshold;
    let scale = reach_offset / ((reach_offset / gamut_offset) - 1.0);
    let nd = m_offset / scale;
    threshold + scale * nd / (1.0 + nd)
}

#[inline]
pub(super) fn compute_focus_j(cusp_j: f32, mid_j: f32, limit_j_max: f32) -> f32 {
    lerpf(
        cusp_j,
        mid_j,
        (CUSP_MID_BLEND - cusp_j / limit_j_max).min(1.0),
    )
}

#[inline]
pub(super) fn hue_params(hue: f32, r: &Resolved, g: &GamutCompress) -> HueParams {
    let hi = lookup_hue_interval(hue, &g.hue_table, g.search_range);
    let t = (hue - g.hue_table[hi - 1]) / (g.hue_table[hi] - g.hue_table[hi - 1]);
    let (lo_c, hi_c) = (g.cusp_table[hi - 1], g.cusp_table[hi]);
    let cusp = [
        lerpf(lo_c[0], hi_c[0], t),
        lerpf(lo_c[1], hi_c[1], t),
        lerpf(lo_c[2], hi_c[2], t),
    ];
    HueParams {
        gamma_bottom_inv: g.lower_hull_gamma_inv,
        jm_cusp: [cusp[0], cusp[1]],
        gamma_top_inv: cusp[2],
        focus_j: compute_focus_j(cusp[0], g.mid_j, r.limit_j_max),
        analytical_threshold: lerpf(cusp[0], r.limit_j_max, FOCUS_GAIN_BLEND),
    }
}

#[inline]
pub(super) fn compress_gamut(
    jmh: F3,
    jx: f32,
    r: &Resolved,
    g: &GamutCompress,
    hp: &HueParams,
) -> F3 {
    let [j, m, h] = jmh;
    let slope_gain = get_focus_gain(jx, hp.analytical_threshold, r.limit_j_max, g.focus_dist);
    let j_intersect_source = solve_j_intersect(j, m, hp.focus_j, r.limit_j_max, slope_gain);
    let gamut_slope =
        compression_vector_slope(j_intersect_source, hp.focus_j, r.limit_j_max, slope_gain);
    let j_intersect_cusp = solve_j_intersect(
        hp.jm_cusp[0],
        hp.jm_cusp[1],
        hp.focus_j,
        r.limit_j_max,
        slope_gain,
    );
    let gamut_boundary_m = gamut_boundary_intersection(
        hp.jm_cusp,
        r.limit_j_max,
        hp.gamma_top_inv,
        hp.gamma_bottom_inv,
        j_intersect_source,
        gamut_slope,
        j_intersect_cusp,
    );
    if gamut_boundary_m <= 0.0 {
        return [j, 0.0, h];
    }
    let reach_boundary_m = line_boundary_intersection_m(
        j_intersect_source,
        gamut_slope,
        r.model_gamma_inv,
        r.limit_j_max,
        r.reach_max_m,
        r.limit_j_max,
    );
    let remapped = remap_m(m, gamut_boundary_m, reach_boundary_m);
    [j_intersect_source + remapped * gamut_slope, remapped, h]
}

#[inline]
pub(super) fn gamut_compress_fwd(jmh: F3, r: &Resolved, g: &GamutCompress) -> F3 {
    let [j, m, h] = jmh;
    // Guards of the reference: no negative lightness, and M only compressed
    // where there is chroma below the limit's lightness (0 maps to itself).
    if j <= 0.0 {
        return [0.0, 0.0, h];
    }
    if m <= 0.0 || j > r.limit_j_max {
        return [j, 0.0, h];
    }
    let hp = hue_params(h, r, g);
    compress_gamut(jmh, j, r, g, &hp)
}
