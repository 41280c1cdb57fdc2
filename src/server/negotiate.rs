//! Choosing the response format from `output.format`, `output.space` and the
//! `Accept` header.

use super::error::AppError;
use crate::encode::{Encoding, Format, Space};
use crate::job::compare::CompareAnswer;
use crate::scene::{NoAnswer, Output};

/// The encoding of the answer to a request with `output` and `accept`: the
/// one place the service decides it (the CLI's rule is in `main.rs`). 406
/// for an Accept that excludes every format the space has; 422 at
/// `output.frames` for a turntable whose Accept asks for an EXR.
pub fn encoding(output: &Output, accept: Option<&str>) -> Result<Encoding, AppError> {
    let format = choose(output.format, output.space, accept).map_err(AppError::NotAcceptable)?;
    // `choose` picks only a format the space has (and the parser refused a
    // named format it lacks), so only a turntable's EXR is refused here.
    output.encoding(format).map_err(|no| match no {
        NoAnswer::Space { .. } => AppError::NotAcceptable(format!("output.space {no}")),
        NoAnswer::Animated => no.error().into(),
    })
}

/// The answer of a comparison for `accept` (contract 8.1): the summary's
/// JSON without one or on a tie, the heat map when `image/png` is
/// preferred; 406 when neither is acceptable.
pub fn compare_answer(accept: Option<&str>) -> Result<CompareAnswer, AppError> {
    let Some(accept) = accept.map(str::trim).filter(|a| !a.is_empty()) else {
        return Ok(CompareAnswer::Summary);
    };
    let (json, png) = (
        quality(accept, "application/json"),
        quality(accept, Format::Png.media_type()),
    );
    if json > 0.0 && json >= png {
        Ok(CompareAnswer::Summary)
    } else if png > 0.0 {
        Ok(CompareAnswer::HeatMap)
    } else {
        Err(AppError::NotAcceptable(format!(
            "a comparison answers application/json (the summary) or image/png (the heat map), which the Accept header ({accept}) excludes"
        )))
    }
}

/// The quality the `Accept` header gives `media` (RFC 9110 §12.5.1: the most
/// specific matching range decides; no match is 0).
fn quality(accept: &str, media: &str) -> f32 {
    let mut best: Option<(u8, f32)> = None;
    for range in accept.split(',') {
        let mut parts = range.split(';');
        let name = parts.next().unwrap_or("").trim().to_ascii_lowercase();
        let q = parts
            .filter_map(|p| p.trim().strip_prefix("q=").map(str::trim))
            .find_map(|q| q.parse::<f32>().ok())
            .unwrap_or(1.0)
            .clamp(0.0, 1.0);
        let specificity = if name == media {
            2
        } else if name.strip_suffix("/*") == media.split('/').next() {
            1
        } else if name == "*/*" {
            0
        } else {
            continue;
        };
        if best.is_none_or(|(s, _)| specificity > s) {
            best = Some((specificity, q));
        }
    }
    best.map_or(0.0, |(_, q)| q)
}

/// The format to answer with, or a message for a 406.
///
/// An explicit `output.format` wins but must be acceptable; otherwise, among
/// the formats `space` exists in, the acceptable one with the highest
/// quality, PNG on a tie; with no `Accept`, PNG if the space has it.
pub fn choose(
    requested: Option<Format>,
    space: Space,
    accept: Option<&str>,
) -> Result<Format, String> {
    let accept = accept.map(str::trim).filter(|a| !a.is_empty());
    let Some(accept) = accept else {
        return Ok(requested.unwrap_or_else(|| space.first_format()));
    };
    let candidates: Vec<Format> = Format::ALL.into_iter().filter(|&f| space.has(f)).collect();
    let q = |format: Format| quality(accept, format.media_type());
    if let Some(format) = requested {
        if q(format) > 0.0 {
            return Ok(format);
        }
        return Err(format!(
            "output.format asks for {}, which the Accept header ({accept}) excludes",
            format.media_type()
        ));
    }
    // The first of the best: PNG wins a tie.
    let mut best: Option<(Format, f32)> = None;
    for &format in &candidates {
        let quality = q(format);
        if quality > 0.0 && best.is_none_or(|(_, b)| quality > b) {
            best = Some((format, quality));
        }
    }
    if let Some((format, _)) = best {
        return Ok(format);
    }
    match candidates.as_slice() {
        [only] => Err(format!(
            "output.space {} exists only as {}, which the Accept header ({accept}) excludes",
            space.name(),
            only.media_type()
        )),
        _ => Err(format!(
            "the Accept header ({accept}) allows neither image/png nor image/x-exr \
             (curl --json sends Accept: application/json: add -H 'Accept: image/png')"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accept_picks_the_format() {
        assert_eq!(choose(None, Space::Srgb, None), Ok(Format::Png));
        assert_eq!(
            choose(None, Space::Srgb, Some("image/x-exr")),
            Ok(Format::Exr)
        );
        assert_eq!(choose(None, Space::Srgb, Some("*/*")), Ok(Format::Png));
        assert_eq!(
            choose(None, Space::Srgb, Some("image/png;q=0.5, image/x-exr")),
            Ok(Format::Exr)
        );
        assert_eq!(
            choose(None, Space::Srgb, Some("image/*, image/png;q=0")),
            Ok(Format::Exr)
        );
        assert!(choose(None, Space::Srgb, Some("application/json")).is_err());
        assert!(choose(None, Space::Srgb, Some("image/*;q=0")).is_err());
    }

    #[test]
    fn a_space_with_one_format_picks_it_or_is_not_acceptable() {
        assert_eq!(choose(None, Space::Acescg, None), Ok(Format::Exr));
        assert_eq!(choose(None, Space::Rec2020, Some("*/*")), Ok(Format::Exr));
        assert_eq!(
            choose(None, Space::Rec2100Pq, Some("image/*")),
            Ok(Format::Png)
        );
        assert!(choose(None, Space::Rec2020, Some("image/png")).is_err());
        assert!(choose(None, Space::Rec2100Pq, Some("image/x-exr")).is_err());
        assert_eq!(
            choose(None, Space::DisplayP3, Some("image/x-exr")),
            Ok(Format::Exr)
        );
    }

    #[test]
    fn an_explicit_format_must_be_acceptable() {
        assert_eq!(
            choose(Some(Format::Exr), Space::Srgb, None),
            Ok(Format::Exr)
        );
        assert_eq!(
            choose(Some(Format::Exr), Space::Srgb, Some("*/*")),
            Ok(Format::Exr)
        );
        assert!(choose(Some(Format::Exr), Space::Srgb, Some("image/png")).is_err());
    }
}
