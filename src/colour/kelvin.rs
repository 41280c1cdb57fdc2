//! Colour temperature: the linear Rec.709 colour of a black body (contract
//! section 6.2), exactly as colour-science 0.4.7 computes it.
//!
//! Planck's law sampled every 1 nm from 360 to 830 nm, summed against the CIE
//! 1931 2° standard observer, scaled to Y = 1, converted with the derived
//! Rec.709 XYZ-to-RGB matrix (no chromatic adaptation), negatives set to 0.
//! The observer is data, not a fit: `cie_1931_2deg.f64` holds the 471 x 3
//! tabulated values (x̄, ȳ, z̄ per nm, little-endian f64), written by
//! `fixtures/generate.py` from colour-science's `MSDS_CMFS["CIE 1931 2 Degree
//! Standard Observer"]` (CIE 018:2019 / CIE 015:2018) and checked against a
//! fresh run in CI. Fits such as Kang 2002 or Krystek 1985 are off by up to a
//! few 1e-3 in xy; the table is exact.

use std::sync::OnceLock;

use super::spaces::{apply, REC709};

/// The first and last wavelengths of the table, nm.
const FIRST_NM: u32 = 360;
const LAST_NM: u32 = 830;
const SAMPLES: usize = (LAST_NM - FIRST_NM + 1) as usize;

/// The observer's x̄, ȳ, z̄ at 360, 361, ..., 830 nm.
static TABLE: &[u8; SAMPLES * 3 * 8] = include_bytes!("cie_1931_2deg.f64");

/// First radiation constant `2 pi h c^2`, W m^2 (CODATA, as the contract states).
const C1: f64 = 3.741771852e-16;
/// Second radiation constant `h c / k`, m K.
const C2: f64 = 1.438776877e-2;

/// Lowest and highest temperatures a request may name, kelvin.
pub const KELVIN_RANGE: (f64, f64) = (1000.0, 40000.0);

/// Lowest and highest `scale` (luminance Y) of a colour temperature (contract
/// 6.2). A bound a schema can state: the largest channel of a unit-luminance
/// black body in [`KELVIN_RANGE`] is about 4.6 (red at 1000 K), so every colour
/// stays below 1e31, far inside f32's range (3.4e38), whatever the temperature.
pub const KELVIN_SCALE_RANGE: (f64, f64) = (0.0, 1e30);

/// The colour matching functions, decoded once.
pub fn observer() -> &'static [[f64; 3]] {
    static CMFS: OnceLock<Vec<[f64; 3]>> = OnceLock::new();
    CMFS.get_or_init(|| {
        let value = |i: usize| {
            let mut bytes = [0u8; 8];
            bytes.copy_from_slice(&TABLE[8 * i..8 * i + 8]);
            f64::from_le_bytes(bytes)
        };
        (0..SAMPLES)
            .map(|k| [value(3 * k), value(3 * k + 1), value(3 * k + 2)])
            .collect()
    })
}

/// Planck's spectral radiance at `wavelength` metres and `kelvin` (n = 1), as
/// colour-science's `planck_law` writes it: `c1 l^-5 / pi / expm1(c2 / (l T))`.
/// (The constant factor cancels when Y is normalised; it is kept so the
/// values are the reference's.)
fn planck(wavelength: f64, kelvin: f64) -> f64 {
    C1 * wavelength.powi(-5) / std::f64::consts::PI / (C2 / (wavelength * kelvin)).exp_m1()
}

/// CIE XYZ of a black body at `kelvin`, scaled to Y = 1.
pub fn blackbody_xyz(kelvin: f64) -> [f64; 3] {
    let mut xyz = [0.0; 3];
    for (k, cmf) in observer().iter().enumerate() {
        let nm = f64::from(FIRST_NM) + k as f64;
        let p = planck(nm * 1e-9, kelvin);
        for c in 0..3 {
            xyz[c] += p * cmf[c];
        }
    }
    let y = xyz[1];
    xyz.map(|v| v / y)
}

/// The linear Rec.709 colour of a black body at `kelvin` (in [`KELVIN_RANGE`])
/// with luminance `scale` (finite, >= 0): components below 0 (below about
/// 1900 K the locus leaves the Rec.709 gamut) are set to 0.
pub fn kelvin_rgb(kelvin: f64, scale: f64) -> [f64; 3] {
    let rgb = apply(&REC709.from_xyz(), blackbody_xyz(kelvin));
    rgb.map(|v| v.max(0.0) * scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_scale_keeps_every_colour_far_inside_f32() {
        let (lo, hi) = KELVIN_RANGE;
        let mut largest = 0.0f64;
        let mut t = lo;
        while t <= hi {
            let rgb = kelvin_rgb(t, 1.0);
            largest = rgb.iter().copied().fold(largest, f64::max);
            t += 10.0;
        }
        // The bound KELVIN_SCALE_RANGE's doc comment states.
        assert!(largest < 5.0, "{largest}");
        assert!(largest * KELVIN_SCALE_RANGE.1 < 1e31);
        assert!(kelvin_rgb(lo, KELVIN_SCALE_RANGE.1)
            .iter()
            .all(|v| v.is_finite() && *v < f64::from(f32::MAX)));
    }

    #[test]
    fn the_table_is_the_1931_observer() {
        let cmfs = observer();
        assert_eq!(cmfs.len(), 471);
        // CIE 015:2018 table values at 555 nm and 600 nm.
        let at = |nm: usize| cmfs[nm - 360];
        assert_eq!(at(555), [0.5120501, 1.0, 0.005749999]);
        assert_eq!(at(600), [1.0622, 0.631, 0.0008]);
    }

    #[test]
    fn the_contracts_examples() {
        // Contract 6.2: 6500 K is about [1.043, 0.984, 1.035], 2700 K about
        // [1.935, 0.804, 0.192]; Y is the scale.
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-3);
        assert!(
            close(kelvin_rgb(6500.0, 1.0), [1.043, 0.984, 1.035]),
            "{:?}",
            kelvin_rgb(6500.0, 1.0)
        );
        assert!(
            close(kelvin_rgb(2700.0, 1.0), [1.935, 0.804, 0.192]),
            "{:?}",
            kelvin_rgb(2700.0, 1.0)
        );
        let y = REC709.to_xyz()[1];
        let rgb = kelvin_rgb(5000.0, 2.5);
        let luminance = y[0] * rgb[0] + y[1] * rgb[1] + y[2] * rgb[2];
        assert!((luminance - 2.5).abs() < 1e-12);
        assert!(kelvin_rgb(1000.0, 1.0).iter().all(|&v| v >= 0.0));
    }
}
