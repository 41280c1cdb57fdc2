//! The cache key's text: a validated request and its encoding as canonical JSON.
//!
//! Every name in the text is written out here, never taken from `Debug`: the
//! text is hashed into the ETag and into what `render-many` records, so a
//! renamed Rust variant must not change it. The names are frozen as the key
//! first spelled them (`fixtures/keys.txt` holds every fixture's key to it).

use glam::DVec3;
use serde_json::{json, Value};

use super::{
    Attenuation, Camera, Comparison, Light, Material, Refinement, Samples, Scene, Sheet, Turntable,
};
use crate::colour::view::View;
use crate::encode::{
    Bits, Compression, Encoding, ExrOptions, ExrSpace, Layers, PngOptions, PngSpace, Precision,
};

/// The validated request and its resolved encoding as one canonical JSON text:
/// two requests that render to the same bytes (defaults written out or left
/// implicit, keys in any order, `#fff` or `[1, 1, 1]`) give the same text, so
/// it keys caches and ETags. Numbers print as the shortest text that reads back
/// as the same f64. Every struct is destructured without `..`, so a new field
/// cannot be left out of the key without a compile error.
pub fn canonical_json(scene: &Scene, encoding: &Encoding) -> String {
    canonical_value(scene, encoding).to_string()
}

/// A contact sheet's canonical text: its layout and background, each cell's
/// canonical request (as [`canonical_json`] writes it, without the encoding
/// every cell shares) in order, and the encoding once.
pub fn canonical_sheet_json(sheet: &Sheet, encoding: &Encoding) -> String {
    let Sheet {
        cells,
        columns,
        gap,
        background,
    } = sheet;
    let cells: Vec<Value> = cells
        .iter()
        .map(|cell| {
            let mut value = canonical_value(cell, encoding);
            if let Some(object) = value.as_object_mut() {
                object.remove("encoding");
            }
            value
        })
        .collect();
    json!({
        "sheet": { "columns": columns, "gap": gap, "background": background, "cells": cells },
        "encoding": encoding_json(encoding),
    })
    .to_string()
}

/// The canonical form of a comparison: both sides as [`canonical_json`]
/// has them (with their PNG encodings), the tolerance, and which answer
/// (`"summary"` or `"heat-map"`), since the two are different files.
pub fn canonical_compare_json(
    comparison: &Comparison,
    encodings: [&Encoding; 2],
    answer: &str,
) -> String {
    json!({
        "compare": {
            "a": canonical_value(&comparison.a, encodings[0]),
            "b": canonical_value(&comparison.b, encodings[1]),
            "threshold": comparison.threshold,
            "allow": comparison.allow,
        },
        "answer": answer,
    })
    .to_string()
}

fn canonical_value(scene: &Scene, encoding: &Encoding) -> Value {
    let Scene {
        geometry,
        floor,
        width,
        height,
        samples,
        camera,
        ambient,
        material: object,
        lights,
        background,
        shadows,
        // Resolved into `encoding`: the format the request named is one way
        // to reach the same answer as the one negotiation picked.
        output: _,
        turntable,
    } = scene;
    let mut canonical: Value = json!({
        "geometry": geometry.name(),
        "floor": floor.as_ref().map(material),
        "width": width,
        "height": height,
        "samples": samples_json(samples),
        "camera": camera_json(camera),
        "ambient": ambient,
        "material": material(object),
        "lights": lights.iter().map(light).collect::<Vec<_>>(),
        "background": background,
        "shadows": shadows,
        "encoding": encoding_json(encoding),
    });
    // Only a turntable has the key, so every still keeps the key (and the
    // ETag) it always had.
    if let (Some(t), Some(object)) = (turntable, canonical.as_object_mut()) {
        let Turntable {
            frames,
            fps,
            target,
            axis,
        } = t;
        object.insert(
            "turntable".to_owned(),
            json!({ "frames": frames, "fps": fps, "target": v3(*target), "axis": v3(*axis) }),
        );
    }
    canonical
}

fn v3(v: DVec3) -> Value {
    json!([v.x, v.y, v.z])
}

fn material(m: &Material) -> Value {
    let Material { ka, kd, ks, ns } = *m;
    json!({ "ka": ka, "kd": kd, "ks": ks, "ns": ns })
}

fn attenuation(a: Attenuation) -> Value {
    let Attenuation { a0, a1, a2 } = a;
    json!([a0, a1, a2])
}

fn light(l: &Light) -> Value {
    match *l {
        Light::Point {
            position,
            intensity,
            attenuation: a,
        } => json!({
            "kind": "point", "position": v3(position), "intensity": intensity,
            "attenuation": attenuation(a),
        }),
        Light::Spot {
            position,
            direction,
            intensity,
            attenuation: a,
            cos_cutoff,
            exponent,
        } => json!({
            "kind": "spot", "position": v3(position), "direction": v3(direction),
            "intensity": intensity, "attenuation": attenuation(a),
            "cos_cutoff": cos_cutoff, "exponent": exponent,
        }),
        Light::Directional {
            direction,
            intensity,
        } => json!({
            "kind": "directional", "direction": v3(direction), "intensity": intensity,
        }),
    }
}

fn camera_json(camera: &Camera) -> Value {
    let Camera {
        position,
        forward,
        right,
        up,
        tan_half_fov,
    } = *camera;
    json!({
        "position": v3(position), "forward": v3(forward), "right": v3(right),
        "up": v3(up), "tan_half_fov": tan_half_fov,
    })
}

fn samples_json(samples: &Samples) -> Value {
    match *samples {
        Samples::Fixed(n) => json!(n),
        // What the parser gives leaves the refinement out.
        Samples::Auto {
            tolerance,
            max,
            refinement: Refinement::Full,
        } => json!({ "auto": { "tolerance": tolerance, "max": max } }),
        Samples::Auto {
            tolerance,
            max,
            refinement: Refinement::Graded,
        } => {
            json!({ "auto": { "tolerance": tolerance, "max": max, "refinement": "graded" } })
        }
    }
}

fn encoding_json(encoding: &Encoding) -> Value {
    match *encoding {
        Encoding::Png(PngOptions {
            exposure,
            bits,
            space,
            view,
        }) => {
            let mut png = json!({
                "exposure": exposure, "bits": bits_key(bits), "space": png_space_key(space)
            });
            // Only a view other than the default enters the key, so that a
            // request without one keeps its ETag (fixtures/keys.txt).
            if view != View::Standard {
                png["view"] = json!(view.name());
            }
            json!({ "png": png })
        }
        Encoding::Exr(ExrOptions {
            precision,
            compression,
            space,
            layers,
        }) => json!({ "exr": {
            "precision": precision_key(precision),
            "compression": compression_key(compression),
            "space": exr_space_key(space), "layers": layers_key(layers)
        } }),
    }
}

fn bits_key(bits: Bits) -> &'static str {
    match bits {
        Bits::Eight => "Eight",
        Bits::Sixteen => "Sixteen",
    }
}

fn png_space_key(space: PngSpace) -> &'static str {
    match space {
        PngSpace::Srgb => "Srgb",
        PngSpace::DisplayP3 => "DisplayP3",
        PngSpace::Rec2100Pq => "Rec2100Pq",
    }
}

fn precision_key(precision: Precision) -> &'static str {
    match precision {
        Precision::Float => "Float",
        Precision::Half => "Half",
    }
}

fn compression_key(compression: Compression) -> &'static str {
    match compression {
        Compression::None => "None",
        Compression::Rle => "Rle",
        Compression::Zips => "Zips",
        Compression::Zip => "Zip",
        Compression::Piz => "Piz",
        Compression::Pxr24 => "Pxr24",
    }
}

fn exr_space_key(space: ExrSpace) -> &'static str {
    match space {
        ExrSpace::Rec709 => "Rec709",
        ExrSpace::DisplayP3 => "DisplayP3",
        ExrSpace::Rec2020 => "Rec2020",
        ExrSpace::Acescg => "Acescg",
    }
}

/// The layer set as the key has always spelled it: each layer's flag, in a
/// fixed order.
fn layers_key(layers: Layers) -> String {
    let Layers {
        ambient,
        diffuse,
        specular,
        normal,
        depth,
    } = layers;
    format!(
        "Layers {{ ambient: {ambient}, diffuse: {diffuse}, specular: {specular}, \
         normal: {normal}, depth: {depth} }}"
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_key_names_no_debug_text() {
        // The key's names are literals: none comes from a `{:?}` of a type
        // whose variants might be renamed (the fixtures' keys pin the rest).
        let source = include_str!("canonical.rs");
        let code = source.split("#[cfg(test)]").next().unwrap_or("");
        assert!(!code.contains(":?}"), "a Debug format in the cache key");
    }
}
