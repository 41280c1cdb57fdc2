//! Chroma compression: M pulled towards the tonescaled lightness, with a
//! hue-dependent norm.

use super::tonescale::ToneScale;
use super::{
    CHROMA_COMPRESS, CHROMA_COMPRESS_FACT, CHROMA_EXPAND, CHROMA_EXPAND_FACT, CHROMA_EXPAND_THR,
};

#[derive(Clone, Copy, Debug)]
pub(super) struct ChromaCompress {
    pub(super) sat: f32,
    pub(super) sat_thr: f32,
    pub(super) compr: f32,
    pub(super) scale: f32,
}

pub(super) fn init_chroma_compress(peak: f32, t: &ToneScale) -> ChromaCompress {
    ChromaCompress {
        compr: CHROMA_COMPRESS + (CHROMA_COMPRESS * CHROMA_COMPRESS_FACT) * t.log_peak,
        sat: (CHROMA_EXPAND - (CHROMA_EXPAND * CHROMA_EXPAND_FACT) * t.log_peak).max(0.2),
        sat_thr: CHROMA_EXPAND_THR / t.n,
        scale: (0.03379 * peak).powf(0.30596) - 0.45135,
    }
}

#[inline]
pub(super) fn chroma_compress_norm(cos_hr1: f32, sin_hr1: f32, scale: f32) -> f32 {
    let cos_hr2 = 2.0 * cos_hr1 * cos_hr1 - 1.0;
    let sin_hr2 = 2.0 * cos_hr1 * sin_hr1;
    let cos_hr3 = 4.0 * cos_hr1 * cos_hr1 * cos_hr1 - 3.0 * cos_hr1;
    let sin_hr3 = 3.0 * sin_hr1 - 4.0 * sin_hr1 * sin_hr1 * sin_hr1;
    let m = 11.34072 * cos_hr1
        + 16.46899 * cos_hr2
        + 7.88380 * cos_hr3
        + 14.66441 * sin_hr1
        + -6.37224 * sin_hr2
        + 9.19364 * sin_hr3
        + 77.12896;
    m * scale
}

#[inline]
pub(super) fn toe_fwd(x: f32, limit: f32, k1_in: f32, k2_in: f32) -> f32 {
    if x > limit {
        return x;
    }
    let k2 = k2_in.max(0.001);
    let k1 = (k1_in * k1_in + k2 * k2).sqrt();
    let k3 = (limit + k1) / (limit + k2);
    let minus_b = k3 * x - k1;
    let minus_ac = k2 * k3 * x;
    0.5 * (minus_b + (minus_b * minus_b + 4.0 * minus_ac).sqrt())
}

#[derive(Clone, Copy, Debug)]
pub(super) struct Resolved {
    pub(super) limit_j_max: f32,
    pub(super) model_gamma_inv: f32,
    pub(super) reach_max_m: f32,
}

/// Chroma compression's M of a colour of chroma `m` whose tonescaled J is
/// `j_ts`. OCIO raises `J_ts / J` and `J_ts / J_limit` to `1 / model_gamma`;
/// `model_gamma` is the CAM's `cz` and `J = J_SCALE A^cz`, so those powers
/// are ratios of achromatic responses: `a_ratio = A_ts / A` and
/// `limit_ratio = A_ts / A_limit` (equal in exact arithmetic, apart by the
/// roundings of a division instead of a power's).
#[inline]
#[allow(clippy::too_many_arguments)]
pub(super) fn chroma_compress_fwd(
    m: f32,
    j_ts: f32,
    a_ratio: f32,
    limit_ratio: f32,
    m_norm: f32,
    r: &Resolved,
    c: &ChromaCompress,
) -> f32 {
    if m == 0.0 {
        return m;
    }
    let nj = j_ts / r.limit_j_max;
    let snj = (1.0 - nj).max(0.0);
    let limit = limit_ratio * r.reach_max_m / m_norm;
    let mut m_cp = m * a_ratio;
    m_cp /= m_norm;
    m_cp = limit
        - toe_fwd(
            limit - m_cp,
            limit - 0.001,
            snj * c.sat,
            (nj * nj + c.sat_thr).sqrt(),
        );
    m_cp = toe_fwd(m_cp, limit, nj * c.compr, snj);
    m_cp * m_norm
}
