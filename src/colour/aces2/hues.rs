//! The hue samples of a preset's tables: the corners of the limiting and
//! reach gamuts' cubes in JMh, sorted, and the samples between them.

use super::cam::{j_to_achromatic, rgb_to_aab, rgb_to_jmh, JMhParams};
use super::{
    Table1, CUSP_CORNER_COUNT, F3, FIRST_NOMINAL_INDEX, HUE_LIMIT, LAST_NOMINAL_INDEX,
    LOWER_WRAP_INDEX, MAX_SORTED_CORNERS, NOMINAL_SIZE, REACH_CUSP_TOLERANCE, REFERENCE_LUMINANCE,
    TOTAL_CORNER_COUNT, TOTAL_SIZE, UPPER_WRAP_INDEX,
};

pub(super) fn unit_cube_corner(corner: usize) -> F3 {
    // R, Y, G, C, B, M: hues rotate in order.
    let on = |k: usize| {
        if (corner + k) % CUSP_CORNER_COUNT < 3 {
            1.0
        } else {
            0.0
        }
    };
    [on(1), on(5), on(3)]
}

/// Rotates six corners so the lowest hue is at [1], copies the ends to make
/// a cycle, and wraps the end hues out of [0, 360) to keep them monotone.
pub(super) fn cycle(temp: &[F3; CUSP_CORNER_COUNT], min_index: usize) -> [F3; TOTAL_CORNER_COUNT] {
    let mut out = [[0.0; 3]; TOTAL_CORNER_COUNT];
    for i in 0..CUSP_CORNER_COUNT {
        out[i + 1] = temp[(i + min_index) % CUSP_CORNER_COUNT];
    }
    out[0] = out[CUSP_CORNER_COUNT];
    out[CUSP_CORNER_COUNT + 1] = out[1];
    out[0][2] -= HUE_LIMIT;
    out[CUSP_CORNER_COUNT + 1][2] += HUE_LIMIT;
    out
}

pub(super) fn limiting_cusp_corners(
    p: &JMhParams,
    peak: f32,
) -> ([F3; TOTAL_CORNER_COUNT], [F3; TOTAL_CORNER_COUNT]) {
    let mut rgb = [[0.0; 3]; CUSP_CORNER_COUNT];
    let mut jmh = [[0.0; 3]; CUSP_CORNER_COUNT];
    let mut min_index = 0;
    for i in 0..CUSP_CORNER_COUNT {
        rgb[i] = unit_cube_corner(i).map(|v| peak / REFERENCE_LUMINANCE * v);
        jmh[i] = rgb_to_jmh(rgb[i], p);
        if jmh[i][2] < jmh[min_index][2] {
            min_index = i;
        }
    }
    let mut rgb_cycle = [[0.0; 3]; TOTAL_CORNER_COUNT];
    for i in 0..CUSP_CORNER_COUNT {
        rgb_cycle[i + 1] = rgb[(i + min_index) % CUSP_CORNER_COUNT];
    }
    rgb_cycle[0] = rgb_cycle[CUSP_CORNER_COUNT];
    rgb_cycle[CUSP_CORNER_COUNT + 1] = rgb_cycle[1];
    (rgb_cycle, cycle(&jmh, min_index))
}

pub(super) fn reach_corners(
    p: &JMhParams,
    limit_j: f32,
    maximum_source: f32,
) -> [F3; TOTAL_CORNER_COUNT] {
    let mut jmh = [[0.0; 3]; CUSP_CORNER_COUNT];
    let limit_a = j_to_achromatic(limit_j, p.inv_cz);
    let mut min_index = 0;
    for i in 0..CUSP_CORNER_COUNT {
        let v = unit_cube_corner(i);
        let (mut lower, mut upper) = (0.0f32, maximum_source);
        while upper - lower > REACH_CUSP_TOLERANCE {
            let test = (lower + upper) / 2.0;
            let a = rgb_to_aab(v.map(|c| test * c), p)[0];
            if a < limit_a {
                lower = test;
            } else {
                upper = test;
            }
            if a == limit_a {
                break;
            }
        }
        jmh[i] = rgb_to_jmh(v.map(|c| upper * c), p);
        if jmh[i][2] < jmh[min_index][2] {
            min_index = i;
        }
    }
    cycle(&jmh, min_index)
}

pub(super) fn sorted_cube_hues(
    reach: &[F3; TOTAL_CORNER_COUNT],
    display: &[F3; TOTAL_CORNER_COUNT],
) -> ([f32; MAX_SORTED_CORNERS], usize) {
    let mut sorted = [0.0; MAX_SORTED_CORNERS];
    let (mut idx, mut ri, mut di) = (0, 1, 1);
    while ri < CUSP_CORNER_COUNT + 1 || di < CUSP_CORNER_COUNT + 1 {
        let (rh, dh) = (reach[ri][2], display[di][2]);
        if rh == dh {
            sorted[idx] = rh;
            ri += 1;
            di += 1;
        } else if rh < dh {
            sorted[idx] = rh;
            ri += 1;
        } else {
            sorted[idx] = dh;
            di += 1;
        }
        idx += 1;
    }
    (sorted, idx)
}

pub(super) fn hue_sample_interval(
    samples: usize,
    lower: f32,
    upper: f32,
    table: &mut Table1,
    base: usize,
) {
    let delta = (upper - lower) / samples as f32;
    for i in 0..samples {
        table[base + i] = lower + i as f32 * delta;
    }
}

pub(super) fn build_hue_table(sorted: &[f32; MAX_SORTED_CORNERS], unique: usize) -> Table1 {
    let mut table = [0.0; TOTAL_SIZE];
    let ideal_spacing = NOMINAL_SIZE as f32 / HUE_LIMIT;
    let mut samples_count = [0usize; 2 * CUSP_CORNER_COUNT + 2];
    let mut last_idx = usize::MAX;
    let mut min_index = if sorted[0] == 0.0 { 0 } else { 1 };
    for hue_idx in 0..unique {
        let mut nominal = ((sorted[hue_idx] * ideal_spacing).round() as u32 as usize)
            .max(min_index)
            .min(NOMINAL_SIZE - 1);
        if last_idx == nominal {
            // Unsigned arithmetic, as OCIO's.
            if hue_idx > 1
                && samples_count[hue_idx - 2] != samples_count[hue_idx - 1].wrapping_sub(1)
            {
                samples_count[hue_idx - 1] = samples_count[hue_idx - 1].wrapping_sub(1);
            } else {
                nominal += 1;
            }
        }
        samples_count[hue_idx] = nominal.min(NOMINAL_SIZE - 1);
        last_idx = nominal;
        min_index = nominal;
    }
    let mut total = 0;
    let mut i = 0;
    hue_sample_interval(samples_count[0], 0.0, sorted[0], &mut table, total + 1);
    total += samples_count[0];
    i += 1;
    while i != unique {
        let samples = samples_count[i] - samples_count[i - 1];
        hue_sample_interval(samples, sorted[i - 1], sorted[i], &mut table, total + 1);
        total += samples;
        i += 1;
    }
    hue_sample_interval(
        NOMINAL_SIZE - total,
        sorted[i - 1],
        HUE_LIMIT,
        &mut table,
        total + 1,
    );
    table[LOWER_WRAP_INDEX] = table[LAST_NOMINAL_INDEX] - HUE_LIMIT;
    table[UPPER_WRAP_INDEX] = table[FIRST_NOMINAL_INDEX] + HUE_LIMIT;
    table[UPPER_WRAP_INDEX + 1] = table[FIRST_NOMINAL_INDEX + 1] + HUE_LIMIT;
    table
}
