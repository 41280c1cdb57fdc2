//! Colour at ground level: the sRGB transfer functions (IEC 61966-2-1).
//!
//! The one home of transfer functions (and, next, colour-space matrices and
//! observer tables): scene decodes hex colours with them, encode quantises
//! with them, the adaptive sampler measures display-space error with them.
//!
//! Both directions go through palette's float-to-float transfer function in f64,
//! so a decoded hex colour or an encoded code value is as exact as f64 allows.
//! palette's f32 -> u8 lookup table is deliberately not used anywhere: it is off
//! by one code on about 1% of inputs relative to `floor(V * 255 + 0.5)`.

use palette::encoding::{FromLinear, IntoLinear, Srgb};

/// sRGB EOTF: encoded value `V` in [0, 1] to linear light.
pub fn srgb_decode(encoded: f64) -> f64 {
    <Srgb as IntoLinear<f64, f64>>::into_linear(encoded)
}

/// sRGB OETF: linear light `L` in [0, 1] to the encoded value.
pub fn srgb_encode(linear: f64) -> f64 {
    <Srgb as FromLinear<f64, f64>>::from_linear(linear)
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
}
