//! The display encodings after the transform, as OpenColorIO's CPU
//! processor evaluates them: the sRGB inverse moncurve and the PQ table.

use std::sync::OnceLock;

/// OpenColorIO's `ssePower` (SSE.h): `exp2(e * log2(x))` with its degree-5
/// log2 and degree-4 exp2 minimax polynomials (about 15 bits of mantissa),
/// 0 for `x <= 0`. OCIO's default CPU processor (OPTIMIZATION_DEFAULT
/// includes FAST_LOG_EXP_POW) evaluates the display curves with it, so the
/// answer reproduces it operation for operation, in f32, rather than the
/// exact curve that it approximates to ~1e-5.
pub(super) fn ocio_power(x: f32, e: f32) -> f32 {
    if x.is_nan() || x <= 0.0 {
        return 0.0;
    }
    e_exp2(e * e_log2(x))
}

// OCIO's coefficients verbatim (doubles rounded to f32, as `(float)` does).
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
pub(super) fn e_log2(x: f32) -> f32 {
    let bits = x.to_bits();
    let mantissa = f32::from_bits((bits & !0x7F80_0000) | 0x3F80_0000);
    let mut l =
        4.487361286440374006195e-2_f64 as f32 * mantissa + (-4.165637071209677112635e-1_f64 as f32);
    l = l * mantissa + 1.631148826119436277100_f64 as f32;
    l = l * mantissa + (-3.550793018041176193407_f64 as f32);
    l = l * mantissa + 5.091710879305474367557_f64 as f32;
    l = l * mantissa + (-2.800364054395965731506_f64 as f32);
    let exponent = ((bits & 0x7F80_0000) >> 23) as i32 - 127;
    l + exponent as f32
}

#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
pub(super) fn e_exp2(x: f32) -> f32 {
    if x < -126.0 {
        return 0.0;
    }
    if x >= 128.0 {
        return f32::INFINITY;
    }
    // floor by truncation, one lower for negatives (as cvttps and the mask).
    let floor = x as i32 - i32::from(x < 0.0);
    let zf = f32::from_bits(((floor + 127) as u32) << 23);
    let fraction = x - floor as f32;
    let mut m =
        1.353416792833547468620e-2_f64 as f32 * fraction + 5.201146058412685018921e-2_f64 as f32;
    m = m * fraction + 2.414427569091865207710e-1_f64 as f32;
    m = m * fraction + 6.930038344665415134202e-1_f64 as f32;
    m = m * fraction + 1.000002593370603213644_f64 as f32;
    zf * m
}

/// `DISPLAY - CIE-XYZ-D65_to_sRGB` and `…_to_DisplayP3`'s curve: the inverse
/// moncurve of gamma 2.4, offset 0.055, with OCIO's f32 parameters.
pub fn ocio_srgb_encode(v: f32) -> f32 {
    let (break_point, slope) = srgb_parameters();
    if v > break_point {
        ocio_power(v, SRGB_INVERSE_GAMMA) * SRGB_SCALE - SRGB_OFFSET
    } else {
        v * slope
    }
}

/// The sRGB curve's constants as OCIO's f32 code holds them.
pub(super) const SRGB_INVERSE_GAMMA: f32 = (1.0 / 2.4f64) as f32;
pub(super) const SRGB_SCALE: f32 = (1.0 + 0.055f64) as f32;
pub(super) const SRGB_OFFSET: f32 = 0.055f64 as f32;

/// The inverse moncurve's break point and slope (ComputeParamsRev, in f64
/// then f32), once per process rather than two `pow`s each per channel.
pub(super) fn srgb_parameters() -> (f32, f32) {
    const GAMMA: f64 = 2.4;
    const OFFSET: f64 = 0.055;
    static PARAMETERS: OnceLock<(f32, f32)> = OnceLock::new();
    *PARAMETERS.get_or_init(|| {
        (
            (OFFSET * GAMMA / ((GAMMA - 1.0) * (1.0 + OFFSET))).powf(GAMMA) as f32,
            (((GAMMA - 1.0) / OFFSET).powf(GAMMA - 1.0) * ((1.0 + OFFSET) / GAMMA).powf(GAMMA))
                as f32,
        )
    })
}

/// `DISPLAY - CIE-XYZ-D65_to_REC.2100-PQ`'s curve as OCIO's packages build
/// it (with OCIO_LUT_SUPPORT): ST 2084 of `v` in units of 100 cd/m²,
/// tabulated in f64 at every half-float input and interpolated linearly
/// between the two halves around `v` (Lut1DRendererHalfCode), for `v >= 0`.
pub fn ocio_pq_encode(v: f32) -> f32 {
    static LUT: OnceLock<Vec<f32>> = OnceLock::new();
    let lut = LUT.get_or_init(|| {
        (0..=HALF_MAX_BITS + 1)
            .map(|bits| pq_of(half_to_f32(bits)))
            .collect()
    });
    let v = if v.is_nan() || v < 0.0 {
        0.0
    } else {
        v.min(half_to_f32(HALF_MAX_BITS))
    };
    let a = half_floor_bits(v);
    let b = if a == HALF_MAX_BITS { a } else { a + 1 };
    let (fa, fb) = (half_to_f32(a), half_to_f32(b));
    let mut fraction = (v - fa) / (fb - fa);
    if fraction.is_nan() {
        fraction = 0.0;
    }
    let (la, lb) = (lut[a as usize], lut[b as usize]);
    // OCIO's lerpf(lut[b], lut[a], 1 - fraction).
    (la - lb) * (1.0 - fraction) + lb
}

pub(super) const HALF_MAX_BITS: u32 = 0x7BFF;

/// The half float of `bits` (non-negative, finite) as f32.
pub(super) fn half_to_f32(bits: u32) -> f32 {
    let (exponent, mantissa) = (bits >> 10, bits & 0x3FF);
    if exponent == 0 {
        // Subnormal: mantissa * 2^-24, exact in f32.
        mantissa as f32 * f32::from_bits((127 - 24) << 23)
    } else {
        f32::from_bits(((exponent + 127 - 15) << 23) | (mantissa << 13))
    }
}

/// The bits of the largest half float <= `v` (`v` in [0, 65504]).
pub(super) fn half_floor_bits(v: f32) -> u32 {
    if v < f32::from_bits((127 - 14) << 23) {
        // Below the smallest normal half: steps of 2^-24 (the scaling is exact).
        (v * f32::from_bits((127 + 24) << 23)) as u32
    } else {
        let bits = v.to_bits();
        let exponent = (bits >> 23) as i32 - 127;
        (((exponent + 15) as u32) << 10) | ((bits >> 13) & 0x3FF)
    }
}

/// OCIO's LIN_TO_PQ table entry (ST_2084::GenerateLinearToPQOps), in f64.
pub(super) fn pq_of(input: f32) -> f32 {
    const M1: f64 = 0.25 * 2610.0 / 4096.0;
    const M2: f64 = 128.0 * 2523.0 / 4096.0;
    const C2: f64 = 32.0 * 2413.0 / 4096.0;
    const C3: f64 = 32.0 * 2392.0 / 4096.0;
    const C1: f64 = C3 - C2 + 1.0;
    let l = (f64::from(input) * 0.01).abs();
    let y = l.powf(M1);
    let ratpoly = (C1 + C2 * y) / (1.0 + C3 * y);
    ratpoly.max(0.0).powf(M2) as f32
}

/// OCIO's range op: NaN to the lower bound.
#[inline]
pub(super) fn clamp(v: f32, lo: f32, hi: f32) -> f32 {
    if v > lo {
        v.min(hi)
    } else {
        lo
    }
}
