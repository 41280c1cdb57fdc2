//! Choosing the response format from `output.format` and the `Accept` header.

use crate::encode::{Encoding, Format};
use crate::scene::Output;

/// The encoding of the answer to a request with `output` and `accept`: the
/// one place the service decides it (the CLI's rule is in `main.rs`).
pub fn encoding(output: &Output, accept: Option<&str>) -> Result<Encoding, String> {
    choose(output.format, accept).map(|format| output.encoding(format))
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
        } else if name == "image/*" {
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
/// An explicit `output.format` wins but must be acceptable; otherwise the
/// acceptable format with the highest quality, PNG on a tie; with neither, PNG.
pub fn choose(requested: Option<Format>, accept: Option<&str>) -> Result<Format, String> {
    let accept = accept.map(str::trim).filter(|a| !a.is_empty());
    let Some(accept) = accept else {
        return Ok(requested.unwrap_or(Format::Png));
    };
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
    let (png, exr) = (q(Format::Png), q(Format::Exr));
    if png <= 0.0 && exr <= 0.0 {
        return Err(format!(
            "the Accept header ({accept}) allows neither image/png nor image/x-exr \
             (curl --json sends Accept: application/json: add -H 'Accept: image/png')"
        ));
    }
    Ok(if exr > png { Format::Exr } else { Format::Png })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accept_picks_the_format() {
        assert_eq!(choose(None, None), Ok(Format::Png));
        assert_eq!(choose(None, Some("image/x-exr")), Ok(Format::Exr));
        assert_eq!(choose(None, Some("*/*")), Ok(Format::Png));
        assert_eq!(
            choose(None, Some("image/png;q=0.5, image/x-exr")),
            Ok(Format::Exr)
        );
        assert_eq!(
            choose(None, Some("image/*, image/png;q=0")),
            Ok(Format::Exr)
        );
        assert!(choose(None, Some("application/json")).is_err());
        assert!(choose(None, Some("image/*;q=0")).is_err());
    }

    #[test]
    fn an_explicit_format_must_be_acceptable() {
        assert_eq!(choose(Some(Format::Exr), None), Ok(Format::Exr));
        assert_eq!(choose(Some(Format::Exr), Some("*/*")), Ok(Format::Exr));
        assert!(choose(Some(Format::Exr), Some("image/png")).is_err());
    }
}
