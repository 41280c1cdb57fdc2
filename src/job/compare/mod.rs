//! Comparing two previews in Delta E (contract 8.1): each side's codes (a
//! request rendered into the samples its PNG answer holds, or a PNG file
//! read back), the per-pixel difference (`pixels.rs`), and the summary or
//! heat map it answers (`summary.rs`).

mod pixels;
mod summary;

pub use pixels::{alpha_mismatches, comparable, delta_e, max_code, metric_of, Mismatch};
pub use summary::{band, heat_map, summarise, Summary, Tolerance, BANDS};

use std::time::Instant;

use super::{content_hash, render_options, stream_png_rows, JobError, Options, Rendered};
use crate::encode::png::{bytes_per_pixel, PngCodes};
use crate::encode::{Bits, Encoding, Format, PngOptions};
use crate::scene::{canonical_compare_json, Comparison, Scene};

/// Which file a comparison answers with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CompareAnswer {
    /// The summary as JSON (`application/json`).
    Summary,
    /// The heat map as an opaque sRGB PNG, the summary in a `Delta-E` header.
    HeatMap,
}

impl CompareAnswer {
    /// Its name in the cache key.
    fn name(self) -> &'static str {
        match self {
            CompareAnswer::Summary => "summary",
            CompareAnswer::HeatMap => "heat-map",
        }
    }
}

/// Two images' per-pixel Delta E and its summary.
#[derive(Clone, Debug, PartialEq)]
pub struct Compared {
    /// Row-major, one a pixel.
    pub delta_e: Vec<f64>,
    /// What they add up to.
    pub summary: Summary,
}

/// Compares the codes of two images: their Delta E, summarised by `tolerance`.
pub fn compare_codes(
    a: &PngCodes,
    b: &PngCodes,
    tolerance: Tolerance,
) -> Result<Compared, Mismatch> {
    // The same image twice (a regression test that passes): every pixel is
    // 0 without a look at any of them, and the summary follows (one compare
    // of the codes, a fifth of decoding the two files, instead of four
    // passes over them).
    if a.bits == b.bits && a.space == b.space && a.width == b.width && a.rgba == b.rgba {
        let delta_e = vec![0.0; a.rgba.len()];
        let summary = summarise(metric_of(a.space), a.width, &[], tolerance, 0);
        let pixels = a.rgba.len() as u64;
        let summary = Summary {
            width: a.width,
            height: a.height,
            pixels,
            pass: true,
            ..summary
        };
        return Ok(Compared { delta_e, summary });
    }
    let delta_e = delta_e(a, b)?;
    let summary = summarise(
        metric_of(a.space),
        a.width,
        &delta_e,
        tolerance,
        alpha_mismatches(a, b),
    );
    Ok(Compared { delta_e, summary })
}

/// The PNG answer's options of a side (the parser has held it to a still
/// with a PNG form).
fn png_options(scene: &Scene) -> Result<PngOptions, JobError> {
    match scene.output.encoding(Format::Png) {
        Ok(Encoding::Png(png)) => Ok(png),
        _ => Err(JobError::Unanswerable(
            "a compared request has no PNG answer",
        )),
    }
}

/// The codes `POST /v1/render` would answer `scene` with as a PNG: the same
/// sample rows its PNG deflates ([`stream_png_rows`]), taken before the
/// deflate instead of decoded from it.
pub fn render_codes(scene: &Scene, options: &Options) -> Result<PngCodes, JobError> {
    let png = png_options(scene)?;
    let encoding = Encoding::Png(png);
    let render = render_options(&encoding, options);
    // Each band of sample rows straight into the codes: no copy of the
    // samples is kept (at 512², a MiB less to fault in and copy per side).
    let mut rgba: Vec<[u16; 4]> = Vec::with_capacity(scene.width as usize * scene.height as usize);
    let sixteen = png.depth() == Bits::Sixteen;
    stream_png_rows(scene, &png, &render, |rows| {
        if sixteen {
            rgba.extend(
                rows.chunks_exact(8)
                    .map(|p| [0, 2, 4, 6].map(|i| u16::from_be_bytes([p[i], p[i + 1]]))),
            );
        } else {
            rgba.extend(
                rows.chunks_exact(4)
                    .map(|p| [p[0], p[1], p[2], p[3]].map(u16::from)),
            );
        }
        Ok(())
    })?;
    Ok(PngCodes {
        width: scene.width,
        height: scene.height,
        bits: png.depth(),
        space: png.space,
        rgba,
    })
}

/// Renders both sides of `comparison` and compares them, answering as
/// `answer` asks: the summary's JSON, or the heat map with the `Delta-E`
/// header.
pub fn run_compare(
    comparison: &Comparison,
    answer: CompareAnswer,
    options: &Options,
) -> Result<Rendered, JobError> {
    let start = Instant::now();
    // Side by side: each render's serial start and end overlap the other's rows.
    let (a, b) = rayon::join(
        || render_codes(&comparison.a, options),
        || render_codes(&comparison.b, options),
    );
    let (a, b) = (a?, b?);
    let tolerance = Tolerance {
        threshold: comparison.threshold,
        allow: comparison.allow,
    };
    let compared = compare_codes(&a, &b, tolerance)
        .map_err(|_| JobError::Unanswerable("the compared requests differ in size or class"))?;
    let rendered = Instant::now();
    let (bytes, format_type, header) = match answer {
        CompareAnswer::Summary => {
            let mut text = compared.summary.to_json().to_string();
            text.push('\n');
            (text.into_bytes(), "application/json", None)
        }
        CompareAnswer::HeatMap => (
            heat_map(a.width, &compared.delta_e)?,
            Format::Png.media_type(),
            Some(("delta-e", compared.summary.header())),
        ),
    };
    Ok(Rendered {
        bytes,
        content_type: format_type,
        render_time: rendered - start,
        encode_time: rendered.elapsed(),
        header,
    })
}

/// The comparison's content hash (its ETag): both sides' canonical
/// requests, the tolerance and the answer.
pub fn compare_hash(comparison: &Comparison, answer: CompareAnswer) -> String {
    let encoding = |s: &Scene| s.output.encoding(Format::Png).ok();
    match (encoding(&comparison.a), encoding(&comparison.b)) {
        (Some(a), Some(b)) => {
            content_hash(&canonical_compare_json(comparison, [&a, &b], answer.name()))
        }
        _ => content_hash("a comparison without PNG answers"),
    }
}

/// An upper estimate of a comparison's peak memory, bytes: both sides'
/// samples and codes (8 B/px each), the Delta E (8 B/px) and the members
/// of a percentile's bucket (at most 8, all of them for a flat image), the
/// heat map's RGB and its file (3 + 3), and the larger render's own state
/// beside them (`png_render_bytes`). The samples are no longer held (rows
/// go straight into the codes), so this is high by their share.
pub fn estimated_compare_peak_bytes(comparison: &Comparison) -> u64 {
    let (a, b) = (&comparison.a, &comparison.b);
    let pixels = u64::from(a.width) * u64::from(a.height);
    let samples = |s: &Scene| png_options(s).map_or(8, |p| bytes_per_pixel(&p) as u64);
    let render = super::png_render_bytes(a).max(super::png_render_bytes(b));
    pixels * (samples(a) + samples(b) + 2 * 8 + 8 + 8 + 6) + render
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encode::png::read_png;

    #[test]
    fn a_sides_codes_are_its_png_answers() {
        for body in [
            r#"{"width":48,"height":32,"floor":true}"#,
            r#"{"width":40,"height":24,"output":{"space":"rec2100-pq"}}"#,
            r#"{"width":40,"height":24,"output":{"space":"display-p3","bits":16,"view":"aces-2.0"}}"#,
        ] {
            let scene = crate::scene::parse(body.as_bytes()).unwrap();
            let encoding = scene.output.encoding(Format::Png).unwrap();
            let file = super::super::run(&scene, &encoding, &Options::default()).unwrap();
            let from_file = read_png(&file.bytes, 8192).unwrap();
            assert_eq!(
                render_codes(&scene, &Options::default()).unwrap(),
                from_file,
                "{body}"
            );
        }
    }

    #[test]
    fn a_request_compared_with_itself_is_zero_and_passes() {
        let comparison = crate::scene::parse_compare(
            br#"{"a":{"width":32,"height":32},"b":{"width":32,"height":32}}"#,
            &crate::scene::Limits::default(),
        )
        .unwrap();
        let json = run_compare(&comparison, CompareAnswer::Summary, &Options::default()).unwrap();
        let summary: serde_json::Value = serde_json::from_slice(&json.bytes).unwrap();
        assert_eq!(summary["max"], 0.0);
        assert_eq!(summary["pass"], true);
        assert_eq!(summary["pixels"], 1024);
        let map = run_compare(&comparison, CompareAnswer::HeatMap, &Options::default()).unwrap();
        assert_eq!(map.content_type, "image/png");
        assert!(map.header.unwrap().1.ends_with("over=0; pass=true"));
        assert_ne!(
            compare_hash(&comparison, CompareAnswer::Summary),
            compare_hash(&comparison, CompareAnswer::HeatMap)
        );
    }
}
