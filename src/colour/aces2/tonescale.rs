//! The Daniele tonescale of ACES 2.0 on the achromatic response.

use super::cam::{a_to_y, compress_cone, JMhParams};
use super::REFERENCE_LUMINANCE;

#[derive(Clone, Copy, Debug)]
pub(super) struct ToneScale {
    pub(super) n: f32,
    pub(super) n_r: f32,
    pub(super) g: f32,
    pub(super) t_1: f32,
    pub(super) c_t: f32,
    pub(super) s_2: f32,
    pub(super) m_2: f32,
    pub(super) forward_limit: f32,
    pub(super) log_peak: f32,
}

pub(super) fn init_tonescale(peak: f32) -> ToneScale {
    let n = peak;
    let n_r = 100.0f32;
    let g = 1.15f32;
    let c = 0.18f32;
    let c_d = 10.013f32;
    let w_g = 0.14f32;
    let t_1 = 0.04f32;
    let r_hit_min = 128.0f32;
    let r_hit_max = 896.0f32;

    let r_hit = r_hit_min + (r_hit_max - r_hit_min) * ((n / n_r).ln() / (10000.0f32 / 100.0).ln());
    let m_0 = n / n_r;
    let m_1 = 0.5 * (m_0 + (m_0 * (m_0 + 4.0 * t_1)).sqrt());
    let u = ((r_hit / m_1) / ((r_hit / m_1) + 1.0)).powf(g);
    let m = m_1 / u;
    let w_i = (n / 100.0).ln() / 2.0f32.ln();
    let c_t = c_d / n_r * (1.0 + w_i * w_g);
    let g_ip = 0.5 * (c_t + (c_t * (c_t + 4.0 * t_1)).sqrt());
    let g_ipp2 = -(m_1 * (g_ip / m).powf(1.0 / g)) / ((g_ip / m).powf(1.0 / g) - 1.0);
    let w_2 = c / g_ipp2;
    let s_2 = w_2 * m_1 * REFERENCE_LUMINANCE;
    let u_2 = ((r_hit / m_1) / ((r_hit / m_1) + w_2)).powf(g);
    let m_2 = m_1 / u_2;
    ToneScale {
        n,
        n_r,
        g,
        t_1,
        c_t,
        s_2,
        m_2,
        forward_limit: 8.0 * r_hit,
        log_peak: (n / n_r).log10(),
    }
}

#[inline]
pub(super) fn aces_tonescale(y_in: f32, t: &ToneScale) -> f32 {
    let f = t.m_2 * (y_in / (y_in + t.s_2)).powf(t.g);
    // max: no negative output, and 0 where f + t_1 would divide 0 by 0.
    (f * f / (f + t.t_1)).max(0.0) * t.n_r
}

/// The tonescaled achromatic response of `a`, its magnitude (`a`'s sign is
/// the tonescaled J's): `J_ts = J_SCALE A_ts^cz`, so chroma compression's
/// `(J_ts / J)^(1 / cz)` is `A_ts / A`, a division instead of two powers.
#[inline]
pub(super) fn tonescale_a(a: f32, p: &JMhParams, t: &ToneScale) -> f32 {
    let y_out = aces_tonescale(a_to_y(a, p), t);
    compress_cone(y_out * p.f_l_n) * p.inv_a_w_j
}
