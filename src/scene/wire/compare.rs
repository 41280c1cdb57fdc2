//! A comparison's wire form (contract 8.1) and its lowering into a
//! [`Comparison`]: two render requests, each parsed by the render parser
//! (so each renders exactly as `POST /v1/render` would), errors named by
//! side (`a.material.ns`), and the rules a pair must keep.

use schemars::JsonSchema;
use serde::Deserialize;
use serde_json::{json, Value};

use super::checks::thousands;
use super::sheet::{parse_cell, prefixed};
use super::{Limits, WireRequest};
use crate::encode::{Format, PngSpace};
use crate::scene::{Comparison, Error, ErrorKind, Scene};

#[derive(Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "CompareRequest")]
struct WireCompare {
    /// The first image: a render request, answered as its PNG.
    #[schemars(with = "WireRequest")]
    a: Value,
    /// The second image: a render request of a's width, height and display class.
    #[schemars(with = "WireRequest")]
    b: Value,
    /// Delta E above which a pixel is over (absent: 1).
    #[schemars(extend("exclusiveMinimum" = 0))]
    threshold: Option<f64>,
    /// The fraction of pixels that may be over and still pass (absent: 0).
    #[schemars(range(min = 0, max = 1))]
    allow: Option<f64>,
}

/// What a comparison's JSON Schema cannot say.
pub const COMPARE_RULES: &[&str] = &[
    "a and b are each a valid render request with every rule of RenderRequest; errors name a.<field> or b.<field>",
    "each is answered as its PNG: output.format exr is 422 at a.output.format (or b.), output.frames at a.output.frames, a space without a PNG form at a.output.space",
    "b has a's width and height (422 at b.width, b.height) and display class, SDR (srgb, display-p3) or HDR (rec2100-pq) (422 at b.output.space)",
    "threshold is finite and > 0; allow is in [0, 1]",
    "the rays of both renders together are within the ray budget (413)",
];

/// The JSON Schema of a compare request, its sides by `$ref` to `request_ref`.
pub fn compare_schema(request_ref: &str) -> Value {
    let settings = schemars::generate::SchemaSettings::draft2020_12();
    let mut root = settings
        .into_generator()
        .root_schema_for::<WireCompare>()
        .to_value();
    if let Value::Object(map) = &mut root {
        map.remove("$defs");
        map.remove("$schema");
        if let Some(properties) = map.get_mut("properties").and_then(Value::as_object_mut) {
            for (side, text) in [
                (
                    "a",
                    "The first image: a render request, answered as its PNG.",
                ),
                (
                    "b",
                    "The second image: a render request of a's width, height and display class.",
                ),
            ] {
                properties.insert(
                    side.into(),
                    json!({ "$ref": request_ref, "description": text }),
                );
            }
        }
        let rules = COMPARE_RULES
            .iter()
            .map(|r| format!("- {r}"))
            .collect::<Vec<_>>()
            .join("\n");
        map.insert(
            "description".into(),
            Value::String(format!(
                "Two previews compared in Delta E (contract 8.1): CIEDE2000 for SDR, Delta E ITP for HDR, from the codes a viewer sees. Unknown fields are refused. Rules JSON Schema cannot express (422 with the path, 413 for the budget):\n{rules}"
            )),
        );
    }
    root
}

/// Parses and validates a compare request against `limits`.
pub fn parse_compare(body: &[u8], limits: &Limits) -> Result<Comparison, Error> {
    let wire = super::read::<WireCompare>(body)?;
    // The two renders share the ray budget, checked on their sum below.
    let side_limits = &Limits {
        max_rays: u64::MAX,
        ..*limits
    };
    let a = side(&wire.a, side_limits).map_err(|e| prefixed(e, "a", ""))?;
    let b = side(&wire.b, side_limits).map_err(|e| prefixed(e, "b", ""))?;
    if b.width != a.width {
        return Err(Error::invalid(
            "b.width",
            format!("must be a's width, {}, to compare", a.width),
        ));
    }
    if b.height != a.height {
        return Err(Error::invalid(
            "b.height",
            format!("must be a's height, {}, to compare", a.height),
        ));
    }
    if hdr(&a) != hdr(&b) {
        let class = |s: &Scene| {
            if hdr(s) {
                "HDR (rec2100-pq)"
            } else {
                "SDR (srgb, display-p3)"
            }
        };
        return Err(Error::invalid(
            "b.output.space",
            format!(
                "must be of a's display class, {}, to compare (b is {})",
                class(&a),
                class(&b)
            ),
        ));
    }
    let threshold = wire.threshold.unwrap_or(1.0);
    if !(threshold.is_finite() && threshold > 0.0) {
        return Err(Error::invalid(
            "threshold",
            format!("must be finite and > 0, got {threshold}"),
        ));
    }
    let allow = wire.allow.unwrap_or(0.0);
    if !(0.0..=1.0).contains(&allow) {
        return Err(Error::invalid(
            "allow",
            format!("must be in [0, 1], got {allow}"),
        ));
    }
    let rays = [&a, &b]
        .map(|s| u64::from(s.width) * u64::from(s.height) * u64::from(s.samples.max_per_pixel()));
    if rays[0] + rays[1] > limits.max_rays {
        return Err(Error {
            kind: ErrorKind::OverLimit,
            path: None,
            message: format!(
                "the two renders would take {} rays (width x height x samples each), over the budget of {}",
                thousands(rays[0] + rays[1]),
                thousands(limits.max_rays)
            ),
        });
    }
    Ok(Comparison {
        a,
        b,
        threshold,
        allow,
    })
}

/// Whether a side's PNG is HDR.
fn hdr(scene: &Scene) -> bool {
    scene.output.space.png() == Some(PngSpace::Rec2100Pq)
}

/// One side of a comparison on its own (the CLI's request file): a render
/// request whose answer is a still PNG, its errors at the request's paths.
pub fn parse_compared_request(body: &[u8], limits: &Limits) -> Result<Scene, Error> {
    side(&super::read::<Value>(body)?, limits)
}

/// One side, parsed as a render request with a PNG answer; errors at the
/// request's own paths (the caller names the side).
fn side(request: &Value, limits: &Limits) -> Result<Scene, Error> {
    if !request.is_object() {
        return Err(Error::invalid("", "must be a render request (an object)"));
    }
    let scene = parse_cell(request, limits)?;
    if scene.output.format == Some(Format::Exr) {
        return Err(Error::invalid(
            "output.format",
            "a comparison is of PNG answers (the codes a viewer sees): leave it out or set png",
        ));
    }
    if scene.turntable.is_some() {
        return Err(Error::invalid(
            "output.frames",
            "a comparison is of still images: leave output.frames out",
        ));
    }
    if scene.output.space.png().is_none() {
        return Err(Error::invalid(
            "output.space",
            format!(
                "{} has no PNG answer to compare: use srgb, display-p3 or rec2100-pq",
                scene.output.space.name()
            ),
        ));
    }
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(body: &str) -> (ErrorKind, Option<String>) {
        let e = parse_compare(body.as_bytes(), &Limits::default()).unwrap_err();
        (e.kind, e.path)
    }

    #[test]
    fn errors_name_the_side() {
        let invalid = |p: &str| (ErrorKind::Invalid, Some(p.to_owned()));
        assert_eq!(
            path(r#"{"a":{"material":{"ns":-1}},"b":{}}"#),
            invalid("a.material.ns")
        );
        assert_eq!(path(r#"{"a":{},"b":{"width":8}}"#), invalid("b.width"));
        assert_eq!(path(r#"{"a":{},"b":{"height":8}}"#), invalid("b.height"));
        assert_eq!(
            path(r#"{"a":{},"b":{"output":{"space":"rec2100-pq"}}}"#),
            invalid("b.output.space")
        );
        assert_eq!(
            path(r#"{"a":{"output":{"format":"exr"}},"b":{}}"#),
            invalid("a.output.format")
        );
        assert_eq!(
            path(r#"{"a":{},"b":{"output":{"frames":4}}}"#),
            invalid("b.output.frames")
        );
        assert_eq!(
            path(r#"{"a":{"output":{"space":"acescg"}},"b":{}}"#),
            invalid("a.output.space")
        );
        assert_eq!(
            path(r#"{"a":{},"b":{},"threshold":0}"#),
            invalid("threshold")
        );
        assert_eq!(path(r#"{"a":{},"b":{},"allow":1.5}"#), invalid("allow"));
        assert_eq!(path(r#"{"a":{},"b":[]}"#), invalid("b"));
        assert_eq!(path(r#"{"b":{}}"#).0, ErrorKind::Invalid);
        assert_eq!(path(r#"{"a":{},"b":{},"c":1}"#).0, ErrorKind::Invalid);
    }

    #[test]
    fn the_two_renders_share_the_ray_budget() {
        let limits = Limits {
            max_rays: 512 * 512 * 4 * 2 - 1,
            ..Limits::default()
        };
        let body = br#"{"a":{"samples":4},"b":{"samples":4}}"#;
        let e = parse_compare(body, &limits).unwrap_err();
        assert_eq!((e.kind, e.path), (ErrorKind::OverLimit, None));
        let pair = parse_compare(
            br#"{"a":{},"b":{"output":{"space":"display-p3","bits":16}}}"#,
            &Limits::default(),
        )
        .unwrap();
        assert_eq!((pair.threshold, pair.allow), (1.0, 0.0));
    }
}
