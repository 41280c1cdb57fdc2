//! Contact sheets (contract 7.3): every cell's pixels are exactly the single
//! render of its request (codes of the PNG read back by the `image` crate,
//! floats of the EXR read back by the `exr` crate), each cell's request made
//! here by this file's own RFC 7396 merge; gaps are the background, encoded
//! as the contract's formulas say, computed here.

use crate::support;

use serde_json::{json, Value};
use swatch::encode::Format;

/// RFC 7396's MergePatch, as its section 2 writes it in pseudocode.
fn merge_patch(target: &Value, patch: &Value) -> Value {
    let Value::Object(patch) = patch else {
        return patch.clone();
    };
    let mut target = match target {
        Value::Object(t) => t.clone(),
        _ => serde_json::Map::new(),
    };
    for (name, value) in patch {
        if value.is_null() {
            target.remove(name);
        } else {
            let merged = merge_patch(target.get(name).unwrap_or(&Value::Null), value);
            target.insert(name.clone(), merged);
        }
    }
    Value::Object(target)
}

/// Thirteen cells of one base: every shape, floors, shadows, rigs, adaptive
/// and fixed sampling, camera and colour changes, a list patch.
fn mixed_sheet(output: Value) -> Value {
    json!({
        "base": {
            "width": 40, "height": 30, "samples": 2, "floor": true,
            "material": { "kd": [0.6, 0.2, 0.1], "ns": 32 },
            "output": output
        },
        "cells": [
            {},
            { "geometry": "cube", "shadows": true },
            { "geometry": "torus", "lights": "studio" },
            { "geometry": "cylinder", "lights": "rim", "shadows": true },
            { "geometry": "plane", "floor": false },
            { "lights": "kelvin-studio", "material": { "ns": 400 } },
            { "samples": "auto", "geometry": "torus" },
            { "floor": { "material": { "kd": "#336699" } }, "shadows": true, "lights": "product" },
            { "camera": { "position": [2.5, 1.5, 3] }, "geometry": "cube" },
            { "background": [0.1, 0.4, 0.9, 0.5], "floor": null },
            { "lights": [{ "kind": "spot", "position": [0, 4, 0], "direction": [0, -1, 0], "intensity": 3 }] },
            { "material": { "kd": null, "ks": 0.9 }, "ambient": 0.3 },
            { "samples": 1, "lights": [] }
        ],
        "columns": 5, "gap": 3, "background": [0.3, 0.1, 0.05, 0.7]
    })
}

/// Each cell's own request, as this file merges it.
fn cell_requests(sheet: &Value) -> Vec<Value> {
    sheet["cells"]
        .as_array()
        .expect("cells")
        .iter()
        .map(|patch| merge_patch(&sheet["base"], patch))
        .collect()
}

fn single(request: &Value, format: Format) -> Vec<u8> {
    let scene = swatch::scene::parse(&serde_json::to_vec(request).expect("json")).expect("valid");
    let encoding = scene.output.encoding(format).expect("encoding");
    swatch::job::run(&scene, &encoding, &swatch::job::Options::default())
        .expect("renders")
        .bytes
}

fn whole_sheet(sheet: &Value, format: Format) -> (Vec<u8>, String) {
    let parsed = swatch::scene::parse_sheet(
        &serde_json::to_vec(sheet).expect("json"),
        &swatch::scene::Limits::default(),
    )
    .expect("a valid sheet");
    let encoding = parsed.first().output.encoding(format).expect("encoding");
    let rendered = swatch::job::run_sheet(&parsed, &encoding, &swatch::job::Options::default())
        .expect("renders");
    (rendered.bytes, parsed.layout())
}

/// The sRGB OETF (IEC 61966-2-1) and the contract's quantiser, in f64.
fn srgb_code(v: f64, max: f64) -> u16 {
    let v = v.clamp(0.0, 1.0);
    let e = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (e * max + 0.5).floor() as u16
}

/// The sheet's cell origins: row by row, left to right, from the top-left.
fn origin(i: usize, columns: usize, (w, h): (usize, usize), gap: usize) -> (usize, usize) {
    ((i % columns) * (w + gap), (i / columns) * (h + gap))
}

#[test]
fn every_cell_of_a_png_sheet_has_the_codes_of_its_own_render() {
    for (output, max) in [
        (json!({}), 255.0),
        (json!({ "bits": 16, "exposure": 1.5 }), 65535.0),
    ] {
        let sheet = mixed_sheet(output.clone());
        let (bytes, layout) = whole_sheet(&sheet, Format::Png);
        assert_eq!(layout, "columns=5; rows=3; cell=40x30; gap=3");
        let image = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
            .expect("a PNG")
            .into_rgba16();
        // 5 x 40 + 4 x 3 by 3 x 30 + 2 x 3.
        assert_eq!(image.dimensions(), (212, 96));
        let mut covered = vec![false; 212 * 96];
        let requests = cell_requests(&sheet);
        assert_eq!(requests.len(), 13);
        for (i, request) in requests.iter().enumerate() {
            let cell = image::load_from_memory_with_format(
                &single(request, Format::Png),
                image::ImageFormat::Png,
            )
            .expect("a PNG")
            .into_rgba16();
            let (x0, y0) = origin(i, 5, (40, 30), 3);
            for (x, y, pixel) in cell.enumerate_pixels() {
                let (sx, sy) = (x0 + x as usize, y0 + y as usize);
                assert_eq!(
                    image.get_pixel(sx as u32, sy as u32),
                    pixel,
                    "{output}: cell {i} at ({x}, {y})"
                );
                covered[sy * 212 + sx] = true;
            }
        }
        // Everything else (the gaps, the two empty cells) is the background:
        // linear [0.3, 0.1, 0.05] at alpha 0.7, straight in the file,
        // exposure applied as to every pixel.
        // The decoder widens 8-bit codes to 16 bits by x 257.
        let scale = 2f64.powf(output["exposure"].as_f64().unwrap_or(0.0));
        let widen = if max == 255.0 { 257 } else { 1 };
        let expected = image::Rgba([
            srgb_code(0.3 * scale, max) * widen,
            srgb_code(0.1 * scale, max) * widen,
            srgb_code(0.05 * scale, max) * widen,
            (0.7 * max + 0.5).floor() as u16 * widen,
        ]);
        let mut gaps = 0;
        for (x, y, pixel) in image.enumerate_pixels() {
            if !covered[y as usize * 212 + x as usize] {
                assert_eq!(*pixel, expected, "{output}: background at ({x}, {y})");
                gaps += 1;
            }
        }
        // Four 3-wide columns over 96 rows, two 3-high rows, two empty cells.
        assert_eq!(gaps, 212 * 96 - 13 * 40 * 30);
    }
}

#[test]
fn every_cell_of_an_exr_sheet_has_the_floats_of_its_own_render() {
    let output = json!({ "layers": ["diffuse", "depth"], "compression": "zip" });
    let sheet = mixed_sheet(output);
    let (bytes, _) = whole_sheet(&sheet, Format::Exr);
    let image = support::read_exr(bytes);
    let size = image.layer_data.size;
    assert_eq!((size.0, size.1), (212, 96));
    let channels = &image.layer_data.channel_data.list;
    let value = |list: &[exr::image::AnyChannel<exr::image::FlatSamples>], c: usize, i: usize| {
        list[c].sample_data.value_by_flat_index(i).to_f32()
    };
    let mut covered = vec![false; 212 * 96];
    for (i, request) in cell_requests(&sheet).iter().enumerate() {
        let cell = support::read_exr(single(request, Format::Exr));
        let cell_channels = &cell.layer_data.channel_data.list;
        assert_eq!(cell_channels.len(), channels.len());
        let (x0, y0) = origin(i, 5, (40, 30), 3);
        for y in 0..30 {
            for x in 0..40 {
                let at = (y0 + y) * 212 + x0 + x;
                covered[at] = true;
                for c in 0..channels.len() {
                    let (a, b) = (value(channels, c, at), value(cell_channels, c, y * 40 + x));
                    assert!(
                        a.to_bits() == b.to_bits(),
                        "cell {i} ({x}, {y}) channel {}: {a} vs {b}",
                        channels[c].name
                    );
                }
            }
        }
    }
    // A gap is the premultiplied background (f32 of the f64 product) and
    // the layers of a pixel nothing hits: zero diffuse, and the depth of no
    // hit (contract 6.3: the largest f32).
    for (at, _) in covered.iter().enumerate().filter(|(_, c)| !**c) {
        for channel in channels {
            let v = channel.sample_data.value_by_flat_index(at).to_f32();
            let expected = match channel.name.to_string().as_str() {
                "R" => (0.3f64 * 0.7) as f32,
                "G" => (0.1f64 * 0.7) as f32,
                "B" => (0.05f64 * 0.7) as f32,
                "A" => 0.7,
                "Z" => f32::MAX,
                _ => 0.0,
            };
            assert_eq!(v.to_bits(), expected.to_bits(), "{} at {at}", channel.name);
        }
    }
}

#[test]
fn a_sweep_is_base_with_the_field_set_per_cell_and_the_cli_writes_it() {
    let sheet = json!({
        "base": { "width": 24, "height": 24, "floor": true },
        "sweep": { "field": "material.ns", "values": [1, 8, 64, 512] },
        "gap": 0
    });
    let (bytes, layout) = whole_sheet(&sheet, Format::Png);
    // Four cells: two columns by default (ceil(sqrt(4))).
    assert_eq!(layout, "columns=2; rows=2; cell=24x24; gap=0");
    let image = image::load_from_memory(&bytes).expect("png").into_rgba8();
    for (i, ns) in [1, 8, 64, 512].into_iter().enumerate() {
        let request = json!({ "width": 24, "height": 24, "floor": true, "material": { "ns": ns } });
        let cell = image::load_from_memory(&single(&request, Format::Png))
            .expect("png")
            .into_rgba8();
        let (x0, y0) = origin(i, 2, (24, 24), 0);
        for (x, y, pixel) in cell.enumerate_pixels() {
            assert_eq!(
                image.get_pixel(x0 as u32 + x, y0 as u32 + y),
                pixel,
                "ns {ns}"
            );
        }
    }
    // `swatch sheet` writes the same file.
    let dir = std::env::temp_dir().join(format!("swatch-sheet-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let request = dir.join("sweep.json");
    std::fs::write(&request, sheet.to_string()).expect("write");
    let out = dir.join("sweep.png");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_swatch"))
        .arg("sheet")
        .arg(&request)
        .arg("-o")
        .arg(&out)
        .status()
        .expect("run");
    assert!(status.success());
    assert_eq!(support::read(&out), bytes);
    // An invalid cell: exit 2, the path named, no file.
    std::fs::write(
        &request,
        r#"{"cells":[{},{"material":{"ns":-1}}],"base":{"width":8,"height":8}}"#,
    )
    .expect("write");
    let bad = dir.join("bad.png");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_swatch"))
        .arg("sheet")
        .arg(&request)
        .arg("-o")
        .arg(&bad)
        .output()
        .expect("run");
    assert_eq!(output.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&output.stderr).contains("cells[1].material.ns"),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(!bad.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_sheet_key_follows_every_cell_and_the_layout() {
    let key = |sheet: &Value| {
        let parsed = swatch::scene::parse_sheet(
            &serde_json::to_vec(sheet).expect("json"),
            &swatch::scene::Limits::default(),
        )
        .expect("valid");
        let encoding = parsed.first().output.encoding(Format::Png).expect("png");
        swatch::job::sheet_hash(&parsed, &encoding)
    };
    let base =
        json!({ "base": { "width": 8, "height": 8 }, "cells": [{}, { "material": { "ns": 8 } }] });
    let same = json!({ "base": { "height": 8, "width": 8.0 }, "cells": [{}, { "material": { "ns": 8.0 } }], "gap": 8 });
    assert_eq!(key(&base), key(&same));
    let mut changed = Vec::new();
    for (field, value) in [
        ("gap", json!(2)),
        ("columns", json!(1)),
        ("background", json!([1, 1, 1])),
        ("cells", json!([{ "material": { "ns": 8 } }, {}])),
    ] {
        let mut other = base.clone();
        other[field] = value;
        changed.push(key(&other));
    }
    for k in &changed {
        assert_ne!(*k, key(&base));
    }
}
