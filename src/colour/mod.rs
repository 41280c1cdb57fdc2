//! Colour at ground level: transfer functions (the sRGB OETF and EOTF of IEC
//! 61966-2-1, SMPTE ST 2084's PQ), colour-space matrices derived from
//! primaries (`spaces`), and black-body colours from the CIE observer table
//! (`kelvin`). Pure data and functions: scene decodes hex and kelvin colours
//! with them, encode converts and quantises with them, the adaptive sampler
//! measures display-space error with them.
//!
//! Both directions go through palette's float-to-float transfer function in f64,
//! so a decoded hex colour or an encoded code value is as exact as f64 allows.
//! palette's f32 -> u8 lookup table is deliberately not used anywhere: it is off
//! by one code on about 1% of inputs relative to `floor(V * 255 + 0.5)`.

pub mod aces2;
pub mod delta_e;
mod kelvin;
pub mod spaces;
pub mod view;

use palette::encoding::{FromLinear, IntoLinear, Srgb};

pub use kelvin::{blackbody_xyz, kelvin_rgb, KELVIN_RANGE, KELVIN_SCALE_RANGE};

/// sRGB EOTF: encoded value `V` in [0, 1] to linear light.
pub fn srgb_decode(encoded: f64) -> f64 {
    <Srgb as IntoLinear<f64, f64>>::into_linear(encoded)
}

/// sRGB OETF: linear light `L` in [0, 1] to the encoded value.
pub fn srgb_encode(linear: f64) -> f64 {
    <Srgb as FromLinear<f64, f64>>::from_linear(linear)
}

/// SMPTE ST 2084 (PQ) constants, exact binary fractions as the standard gives them.
pub(crate) const PQ_M1: f64 = 2610.0 / 16384.0;
pub(crate) const PQ_M2: f64 = 2523.0 / 4096.0 * 128.0;
pub(crate) const PQ_C1: f64 = 3424.0 / 4096.0;
pub(crate) const PQ_C2: f64 = 2413.0 / 4096.0 * 32.0;
pub(crate) const PQ_C3: f64 = 2392.0 / 4096.0 * 32.0;

/// The PQ peak, cd/m²: an encoded 1.0.
pub const PQ_PEAK_NITS: f64 = 10000.0;

/// ITU-R BT.2408's HDR reference white, cd/m²: where scene-linear 1.0 goes.
pub const HDR_REFERENCE_WHITE_NITS: f64 = 203.0;

/// PQ inverse EOTF (SMPTE ST 2084): `y = L / 10000` in [0, 1] (L in cd/m²) to
/// the encoded value, written in colour-science's order of operations
/// (`eotf_inverse_ST2084`) so that both round alike.
pub fn pq_encode(y: f64) -> f64 {
    let yp = y.powf(PQ_M1);
    ((PQ_C1 + PQ_C2 * yp) / (PQ_C3 * yp + 1.0)).powf(PQ_M2)
}

/// PQ EOTF: an encoded value in [0, 1] to `y = L / 10000`.
pub fn pq_decode(encoded: f64) -> f64 {
    let e = encoded.powf(1.0 / PQ_M2);
    ((e - PQ_C1).max(0.0) / (PQ_C2 - PQ_C3 * e)).powf(1.0 / PQ_M1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_linear_segment_meets_the_power_segment() {
        // Hand derivation: 0.04045 / 12.92 = 0.003130804953560372.
        assert!((srgb_decode(0.04045) - 0.003_130_804_953_560_372).abs() < 1e-15);
        assert!((srgb_encode(0.0031308) - 0.040_449_936).abs() < 1e-9);
    }

    #[test]
    fn pq_meets_its_published_points() {
        // ST 2084: 0 and 10000 cd/m² are the ends; 100 cd/m² encodes to
        // 0.5080784 (colour-science's doctest), 203 cd/m² to about 0.58.
        // PQ(0) is c1^m2, about 7.3e-7: below half a 16-bit code.
        assert!(pq_encode(0.0) < 0.5 / 65535.0);
        assert!((pq_encode(1.0) - 1.0).abs() < 1e-15);
        assert!((pq_encode(0.01) - 0.508_078_4).abs() < 1e-7);
        assert!((pq_encode(0.0203) - 0.58).abs() < 0.01);
        for y in [1e-6, 0.01, 0.0203, 0.3, 1.0] {
            assert!(
                (pq_decode(pq_encode(y)) - y).abs() < 1e-12 * y.max(1e-3),
                "{y}"
            );
        }
    }
}
