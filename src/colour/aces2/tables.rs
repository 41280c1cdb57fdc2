//! The per-hue tables of a preset that the searches fill: the limiting
//! gamut's cusps, the reach gamut's M at the limit J, the upper hull's
//! gamma (by bisection), and the hue search's window.

use super::cam::{init_jmh_params, jmh_to_rgb, lerpf, rgb_to_jmh, JMhParams};
use super::gamut::{
    compression_vector_slope, compute_focus_j, gamut_boundary_intersection, get_focus_gain,
    hue_position, solve_j_intersect,
};
use super::hues::{build_hue_table, limiting_cusp_corners, reach_corners, sorted_cube_hues};
use super::tonescale::ToneScale;
use super::{Aces2, Aces2Preset};
use super::{
    Table1, Table3, BASE_INDEX, DISPLAY_CUSP_TOLERANCE, F3, FIRST_NOMINAL_INDEX, FOCUS_GAIN_BLEND,
    GAMMA_ACCURACY, GAMMA_MAXIMUM, GAMMA_MINIMUM, GAMMA_SEARCH_STEP, LAST_NOMINAL_INDEX,
    LOWER_WRAP_INDEX, NOMINAL_SIZE, REFERENCE_LUMINANCE, SMOOTH_CUSPS, SMOOTH_M,
    TOTAL_CORNER_COUNT, TOTAL_SIZE, UPPER_WRAP_INDEX,
};
use crate::colour::spaces;

pub(super) fn display_cusp_for_hue(
    hue: f32,
    rgb_corners: &[F3; TOTAL_CORNER_COUNT],
    jmh_corners: &[F3; TOTAL_CORNER_COUNT],
    p: &JMhParams,
    previous: &mut [f32; 2],
) -> [f32; 2] {
    let mut upper_corner = 1;
    for (i, corner) in jmh_corners.iter().enumerate().skip(1) {
        if corner[2] > hue {
            upper_corner = i;
            break;
        }
    }
    let lower_corner = upper_corner - 1;
    if jmh_corners[lower_corner][2] == hue {
        return [jmh_corners[lower_corner][0], jmh_corners[lower_corner][1]];
    }
    let (cusp_lower, cusp_upper) = (rgb_corners[lower_corner], rgb_corners[upper_corner]);
    let lerp3 = |t: f32| {
        [
            lerpf(cusp_lower[0], cusp_upper[0], t),
            lerpf(cusp_lower[1], cusp_upper[1], t),
            lerpf(cusp_lower[2], cusp_upper[2], t),
        ]
    };
    let mut lower_t = if upper_corner as f32 == previous[0] {
        previous[1]
    } else {
        0.0
    };
    let mut upper_t = 1.0f32;
    while upper_t - lower_t > DISPLAY_CUSP_TOLERANCE {
        let sample_t = (lower_t + upper_t) / 2.0;
        let jmh = rgb_to_jmh(lerp3(sample_t), p);
        if jmh[2] < jmh_corners[lower_corner][2] {
            upper_t = sample_t;
        } else if jmh[2] >= jmh_corners[upper_corner][2] {
            lower_t = sample_t;
        } else if jmh[2] > hue {
            upper_t = sample_t;
        } else {
            lower_t = sample_t;
        }
    }
    let sample_t = (lower_t + upper_t) / 2.0;
    let jmh = rgb_to_jmh(lerp3(sample_t), p);
    *previous = [upper_corner as f32, sample_t];
    [jmh[0], jmh[1]]
}

pub(super) fn build_cusp_table(
    hue_table: &Table1,
    rgb_corners: &[F3; TOTAL_CORNER_COUNT],
    jmh_corners: &[F3; TOTAL_CORNER_COUNT],
    p: &JMhParams,
) -> Table3 {
    let mut previous = [0.0f32; 2];
    let mut table = [[0.0; 3]; TOTAL_SIZE];
    for i in FIRST_NOMINAL_INDEX..UPPER_WRAP_INDEX {
        let hue = hue_table[i];
        let jm = display_cusp_for_hue(hue, rgb_corners, jmh_corners, p, &mut previous);
        table[i] = [jm[0], jm[1] * (1.0 + SMOOTH_M * SMOOTH_CUSPS), hue];
    }
    let wrap = |table: &mut Table3, to: usize, from: usize| {
        table[to][0] = table[from][0];
        table[to][1] = table[from][1];
        table[to][2] = hue_table[to];
    };
    wrap(&mut table, LOWER_WRAP_INDEX, LAST_NOMINAL_INDEX);
    wrap(&mut table, UPPER_WRAP_INDEX, FIRST_NOMINAL_INDEX);
    wrap(&mut table, UPPER_WRAP_INDEX + 1, FIRST_NOMINAL_INDEX + 1);
    table
}

pub(super) fn make_reach_m_table(p: &JMhParams, limit_j_max: f32) -> Table1 {
    let mut table = [0.0; TOTAL_SIZE];
    let below_zero = |rgb: F3| rgb[0] < 0.0 || rgb[1] < 0.0 || rgb[2] < 0.0;
    for i in 0..NOMINAL_SIZE {
        let hue = i as f32;
        let search_range = 50.0f32;
        let search_maximum = 1300.0f32;
        let mut low = 0.0f32;
        let mut high = low + search_range;
        let mut outside = false;
        while !outside && high < search_maximum {
            outside = below_zero(jmh_to_rgb([limit_j_max, high, hue], p));
            if !outside {
                low = high;
                high += search_range;
            }
        }
        while high - low > 1e-2 {
            let sample = (high + low) / 2.0;
            if below_zero(jmh_to_rgb([limit_j_max, sample, hue], p)) {
                high = sample;
            } else {
                low = sample;
            }
        }
        table[i + BASE_INDEX] = high;
    }
    table[LOWER_WRAP_INDEX] = table[LAST_NOMINAL_INDEX];
    table[UPPER_WRAP_INDEX] = table[FIRST_NOMINAL_INDEX];
    table[UPPER_WRAP_INDEX + 1] = table[FIRST_NOMINAL_INDEX + 1];
    table
}

pub(super) fn hue_search_range(cusp_table: &Table3) -> [i32; 2] {
    let mut range = [0i32, 1i32];
    for (i, entry) in cusp_table
        .iter()
        .enumerate()
        .take(UPPER_WRAP_INDEX)
        .skip(FIRST_NOMINAL_INDEX)
    {
        let pos = FIRST_NOMINAL_INDEX + hue_position(entry[2]);
        let delta = i as i32 - pos as i32;
        range[0] = range[0].min(delta);
        range[1] = range[1].max(delta + 1);
    }
    range
}

#[allow(clippy::too_many_arguments)]
pub(super) fn make_upper_hull_gamma(
    hue_table: &Table1,
    cusp_table: &mut Table3,
    peak: f32,
    limit_j_max: f32,
    mid_j: f32,
    focus_dist: f32,
    lower_hull_gamma_inv: f32,
    limit: &JMhParams,
) {
    const TEST_POSITIONS: [f32; 5] = [0.01, 0.1, 0.5, 0.8, 0.99];
    let luminance_limit = peak / REFERENCE_LUMINANCE;
    for i in FIRST_NOMINAL_INDEX..UPPER_WRAP_INDEX {
        let hue = hue_table[i];
        let jm_cusp = [cusp_table[i][0], cusp_table[i][1]];
        let analytical_threshold = lerpf(jm_cusp[0], limit_j_max, FOCUS_GAIN_BLEND);
        let focus_j = compute_focus_j(jm_cusp[0], mid_j, limit_j_max);
        // (J, J_intersect_source, slope, J_intersect_cusp) per test position.
        let data = TEST_POSITIONS.map(|position| {
            let test_j = lerpf(jm_cusp[0], limit_j_max, position);
            let gain = get_focus_gain(test_j, analytical_threshold, limit_j_max, focus_dist);
            let source = solve_j_intersect(test_j, jm_cusp[1], focus_j, limit_j_max, gain);
            (
                source,
                compression_vector_slope(source, focus_j, limit_j_max, gain),
                solve_j_intersect(jm_cusp[0], jm_cusp[1], focus_j, limit_j_max, gain),
            )
        });
        let fits = |gamma: f32| {
            let top_inv = 1.0 / gamma;
            data.iter().all(|&(source, slope, cusp_j)| {
                let m = gamut_boundary_intersection(
                    jm_cusp,
                    limit_j_max,
                    top_inv,
                    lower_hull_gamma_inv,
                    source,
                    slope,
                    cusp_j,
                );
                let j = source + slope * m;
                let rgb = jmh_to_rgb([j, m, hue], limit);
                rgb[0] > luminance_limit || rgb[1] > luminance_limit || rgb[2] > luminance_limit
            })
        };
        let mut low = GAMMA_MINIMUM;
        let mut high = low + GAMMA_SEARCH_STEP;
        let mut outside = false;
        while !outside && high < GAMMA_MAXIMUM {
            if fits(high) {
                outside = true;
            } else {
                low = high;
                high += GAMMA_SEARCH_STEP;
            }
        }
        while high - low > GAMMA_ACCURACY {
            let test = (high + low) / 2.0;
            if fits(test) {
                high = test;
            } else {
                low = test;
            }
        }
        cusp_table[i][2] = 1.0 / high;
    }
    cusp_table[LOWER_WRAP_INDEX][2] = cusp_table[LAST_NOMINAL_INDEX][2];
    cusp_table[UPPER_WRAP_INDEX][2] = cusp_table[FIRST_NOMINAL_INDEX][2];
    cusp_table[UPPER_WRAP_INDEX + 1][2] = cusp_table[FIRST_NOMINAL_INDEX + 1][2];
}

/// The tables a preset's searches find: the hue samples, the limiting
/// gamut's cusp (J, M) and upper-hull gamma per hue, the reach gamut's M at
/// the limit J per degree, the hue search's window.
#[derive(Clone, Debug)]
pub(super) struct Tables {
    pub(super) hue_table: Table1,
    pub(super) cusp_table: Table3,
    pub(super) reach_m_table: Table1,
    pub(super) search_range: [i32; 2],
}

impl Tables {
    /// Every value's bits, in a fixed order (what `baked.rs` stores).
    pub(super) fn to_bits(&self) -> (Vec<u32>, [i32; 2]) {
        let mut bits: Vec<u32> = self.hue_table.iter().map(|v| v.to_bits()).collect();
        bits.extend(self.cusp_table.iter().flatten().map(|v| v.to_bits()));
        bits.extend(self.reach_m_table.iter().map(|v| v.to_bits()));
        (bits, self.search_range)
    }

    /// [`Tables::to_bits`] undone.
    pub(super) fn from_bits(bits: &[u32; BAKED_LEN], search_range: [i32; 2]) -> Tables {
        let f = |i: usize| f32::from_bits(bits[i]);
        Tables {
            hue_table: std::array::from_fn(f),
            cusp_table: std::array::from_fn(|i| std::array::from_fn(|c| f(TOTAL_SIZE + 3 * i + c))),
            reach_m_table: std::array::from_fn(|i| f(4 * TOTAL_SIZE + i)),
            search_range,
        }
    }
}

/// How many f32 a preset's [`Tables`] hold.
pub(super) const BAKED_LEN: usize = 5 * TOTAL_SIZE;

/// What the searches of a preset's tables take.
pub(super) struct TableSetup<'a> {
    pub(super) peak: f32,
    pub(super) p_out: &'a JMhParams,
    pub(super) tonescale: &'a ToneScale,
    pub(super) limit_j_max: f32,
    pub(super) mid_j: f32,
    pub(super) focus_dist: f32,
    pub(super) lower_hull_gamma_inv: f32,
}

impl TableSetup<'_> {
    /// The searches, as OCIO runs them when it builds the processor.
    pub(super) fn search(&self) -> Tables {
        let reach = init_jmh_params(&spaces::ACES_AP1);
        let reach_m_table = make_reach_m_table(&reach, self.limit_j_max);
        let reach_jmh = reach_corners(&reach, self.limit_j_max, self.tonescale.forward_limit);
        let (limiting_rgb, limiting_jmh) = limiting_cusp_corners(self.p_out, self.peak);
        let (sorted, unique) = sorted_cube_hues(&reach_jmh, &limiting_jmh);
        let hue_table = build_hue_table(&sorted, unique);
        let mut cusp_table = build_cusp_table(&hue_table, &limiting_rgb, &limiting_jmh, self.p_out);
        let search_range = hue_search_range(&cusp_table);
        make_upper_hull_gamma(
            &hue_table,
            &mut cusp_table,
            self.peak,
            self.limit_j_max,
            self.mid_j,
            self.focus_dist,
            self.lower_hull_gamma_inv,
            self.p_out,
        );
        Tables {
            hue_table,
            cusp_table,
            reach_m_table,
            search_range,
        }
    }
}

/// Every table value of `preset` as its searches find them ([`Aces2::build`]),
/// as bits in `baked.rs`'s order, and its hue search window: what `cargo
/// run -p bake` writes into `baked.rs`.
pub fn searched_tables(preset: Aces2Preset) -> (Vec<u32>, [i32; 2]) {
    Aces2::build(preset).tables().to_bits()
}
