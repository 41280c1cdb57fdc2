//! The checks every field's value goes through: finite, in range, within
//! f32 (the f32 shading variant and the f32 EXR hold every input), each
//! failure with the path of its field.

use glam::DVec3;

use super::defaults::DEFAULT_KELVIN_SCALE;
use super::{WireColour, WireKelvin};
use crate::colour::{kelvin_rgb, KELVIN_RANGE, KELVIN_SCALE_RANGE};
use crate::scene::{Error, Rgb};

pub(super) fn join(parent: &str, field: &str) -> String {
    if parent.is_empty() {
        field.to_owned()
    } else {
        format!("{parent}.{field}")
    }
}

/// A finite f64 that also fits f32, so the f32 shading variant and the f32 EXR
/// can hold every input.
pub(super) fn finite_f32(path: &str, v: f64) -> Result<f64, Error> {
    if !v.is_finite() || v.abs() > f64::from(f32::MAX) {
        return Err(Error::invalid(
            path,
            format!("must be a finite number, got {v}"),
        ));
    }
    Ok(v)
}

pub(super) fn colour_in(
    path: &str,
    c: &WireColour,
    lo: f64,
    hi: Option<f64>,
) -> Result<Rgb, Error> {
    let rgb = match c {
        WireColour::Rgb(rgb) => rgb,
        WireColour::Kelvin(k) => return kelvin_colour(path, k, hi.is_some()),
    };
    let mut out = [0.0f64; 3];
    for (i, (&v, o)) in rgb.iter().zip(&mut out).enumerate() {
        let p = format!("{path}[{i}]");
        let value = finite_f32(&p, v)?;
        let ok = v >= lo && hi.is_none_or(|hi| v <= hi);
        if !ok {
            let range = match hi {
                Some(hi) => format!("in [{lo}, {hi}]"),
                None => format!(">= {lo}"),
            };
            return Err(Error::invalid(p, format!("must be {range}, got {v}")));
        }
        *o = value;
    }
    Ok(out)
}

/// A colour temperature (section 6.2) where a colour may exceed 1; a
/// reflectance (`bounded`) refuses it.
pub(super) fn kelvin_colour(path: &str, k: &WireKelvin, bounded: bool) -> Result<Rgb, Error> {
    if bounded {
        return Err(Error::invalid(
            path,
            "a reflectance is [r, g, b], a number or a hex colour: a colour temperature \
             ({\"kelvin\": T}) is for light intensities and ambient only",
        ));
    }
    let (lo, hi) = KELVIN_RANGE;
    if !(k.kelvin >= lo && k.kelvin <= hi) {
        return Err(Error::invalid(
            join(path, "kelvin"),
            format!("must be in [{lo}, {hi}] kelvin, got {}", k.kelvin),
        ));
    }
    let scale = k.scale.unwrap_or(DEFAULT_KELVIN_SCALE);
    let (lo, hi) = KELVIN_SCALE_RANGE;
    if !(scale >= lo && scale <= hi) {
        return Err(Error::invalid(
            join(path, "scale"),
            format!("must be in [{lo}, {hi:e}] (the luminance Y), got {scale:e}"),
        ));
    }
    let rgb = kelvin_rgb(k.kelvin, scale);
    Ok(rgb)
}

pub(super) fn vector(path: &str, v: [f64; 3]) -> Result<DVec3, Error> {
    for (i, &x) in v.iter().enumerate() {
        if !x.is_finite() || x.abs() > 1e12 {
            return Err(Error::invalid(
                format!("{path}[{i}]"),
                format!("must be a finite number of magnitude at most 1e12, got {x}"),
            ));
        }
    }
    Ok(DVec3::from(v))
}

pub(super) fn direction(path: &str, v: [f64; 3]) -> Result<DVec3, Error> {
    let d = vector(path, v)?;
    // Below this length normalisation loses all precision; such a vector has no direction.
    if d.length() < 1e-12 {
        return Err(Error::invalid(
            path,
            format!("must be a non-zero vector, got {v:?}"),
        ));
    }
    Ok(d.normalize())
}

pub(super) fn non_negative(path: &str, v: f64) -> Result<f64, Error> {
    if !v.is_finite() || v < 0.0 || v > f64::from(f32::MAX) {
        return Err(Error::invalid(
            path,
            format!("must be finite and >= 0, got {v}"),
        ));
    }
    Ok(v)
}

/// `n` with a comma between each group of three digits: `20,808`.
pub(super) fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}
