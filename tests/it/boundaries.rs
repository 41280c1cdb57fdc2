//! Every numeric range of the contract at its boundary and one ulp either side
//! (contract section 4: numbers are read correctly rounded, so a check at a
//! boundary is exact), and integer fields written as whole floats.
//!
//! The expected verdicts come from the ranges as docs/api.md states them, not
//! from the parser: each row names the limit and whether it is included.

use swatch::scene::{parse, Error, ErrorKind};

/// One side of one range: `field` is a request with `@` where the number goes.
struct Bound {
    request: &'static str,
    /// The JSON path an out-of-range value is refused at.
    path: &'static str,
    limit: f64,
    /// Whether `limit` itself is in the range.
    inclusive: bool,
    /// Whether the range lies above `limit` (a lower bound) or below it.
    lower: bool,
}

const fn bound(
    request: &'static str,
    path: &'static str,
    limit: f64,
    inclusive: bool,
    lower: bool,
) -> Bound {
    Bound {
        request,
        path,
        limit,
        inclusive,
        lower,
    }
}

const F32_MAX: f64 = 3.4028234663852886e38;

const BOUNDS: &[Bound] = &[
    bound(
        r#"{"output":{"exposure":@}}"#,
        "output.exposure",
        -126.0,
        true,
        true,
    ),
    bound(
        r#"{"output":{"exposure":@}}"#,
        "output.exposure",
        126.0,
        true,
        false,
    ),
    bound(
        r#"{"camera":{"fov_deg":@}}"#,
        "camera.fov_deg",
        0.0,
        false,
        true,
    ),
    bound(
        r#"{"camera":{"fov_deg":@}}"#,
        "camera.fov_deg",
        180.0,
        false,
        false,
    ),
    bound(
        r#"{"samples":"auto","tolerance":@}"#,
        "tolerance",
        0.0,
        false,
        true,
    ),
    bound(
        r#"{"samples":"auto","tolerance":@}"#,
        "tolerance",
        1.0,
        true,
        false,
    ),
    bound(
        r#"{"lights":[{"kind":"spot","cutoff_deg":@}]}"#,
        "lights[0].cutoff_deg",
        0.0,
        false,
        true,
    ),
    bound(
        r#"{"lights":[{"kind":"spot","cutoff_deg":@}]}"#,
        "lights[0].cutoff_deg",
        90.0,
        true,
        false,
    ),
    bound(
        r#"{"lights":[{"kind":"spot","exponent":@}]}"#,
        "lights[0].exponent",
        0.0,
        true,
        true,
    ),
    bound(
        r#"{"lights":[{"kind":"spot","exponent":@}]}"#,
        "lights[0].exponent",
        F32_MAX,
        true,
        false,
    ),
    bound(
        r#"{"material":{"kd":[@,0,0]}}"#,
        "material.kd[0]",
        0.0,
        true,
        true,
    ),
    bound(
        r#"{"material":{"kd":[@,0,0]}}"#,
        "material.kd[0]",
        1.0,
        true,
        false,
    ),
    bound(r#"{"material":{"ns":@}}"#, "material.ns", 0.0, true, true),
    bound(
        r#"{"material":{"ns":@}}"#,
        "material.ns",
        F32_MAX,
        true,
        false,
    ),
    bound(
        r#"{"lights":[{"intensity":@}]}"#,
        "lights[0].intensity[0]",
        0.0,
        true,
        true,
    ),
    bound(
        r#"{"lights":[{"intensity":@}]}"#,
        "lights[0].intensity[0]",
        F32_MAX,
        true,
        false,
    ),
    bound(r#"{"ambient":[0,@,0]}"#, "ambient[1]", F32_MAX, true, false),
    bound(
        r#"{"lights":[{"attenuation":[1,@,0]}]}"#,
        "lights[0].attenuation[1]",
        0.0,
        true,
        true,
    ),
    bound(
        r#"{"background":[0,0,0,@]}"#,
        "background[3]",
        0.0,
        true,
        true,
    ),
    bound(
        r#"{"background":[0,0,0,@]}"#,
        "background[3]",
        1.0,
        true,
        false,
    ),
    bound(
        r#"{"camera":{"position":[0,0,@]}}"#,
        "camera.position[2]",
        1e12,
        true,
        false,
    ),
    bound(
        r#"{"camera":{"position":[0,0,@]}}"#,
        "camera.position[2]",
        -1e12,
        true,
        true,
    ),
    bound(
        r#"{"lights":[{"intensity":{"kelvin":@}}]}"#,
        "lights[0].intensity.kelvin",
        1000.0,
        true,
        true,
    ),
    bound(
        r#"{"lights":[{"intensity":{"kelvin":@}}]}"#,
        "lights[0].intensity.kelvin",
        40000.0,
        true,
        false,
    ),
    bound(
        r#"{"lights":[{"intensity":{"kelvin":1000,"scale":@}}]}"#,
        "lights[0].intensity.scale",
        0.0,
        true,
        true,
    ),
    bound(
        r#"{"lights":[{"intensity":{"kelvin":1000,"scale":@}}]}"#,
        "lights[0].intensity.scale",
        1e30,
        true,
        false,
    ),
];

/// The request of `b` with `value` in it, written as the shortest decimal that
/// reads back as exactly `value` (Rust's `{:?}` of an f64).
fn request(b: &Bound, value: f64) -> String {
    b.request.replace('@', &format!("{value:?}"))
}

fn next_up(v: f64) -> f64 {
    v.next_up()
}

fn next_down(v: f64) -> f64 {
    v.next_down()
}

#[test]
fn every_range_is_exact_at_its_boundary_to_one_ulp() {
    let mut checked = 0;
    for b in BOUNDS {
        let (inside, outside) = if b.lower {
            (next_up(b.limit), next_down(b.limit))
        } else {
            (next_down(b.limit), next_up(b.limit))
        };
        for (value, accepted) in [(inside, true), (b.limit, b.inclusive), (outside, false)] {
            let body = request(b, value);
            match (parse(body.as_bytes()), accepted) {
                (Ok(_), true) => {}
                (
                    Err(Error {
                        kind: ErrorKind::Invalid,
                        path,
                        ..
                    }),
                    false,
                ) => assert_eq!(path.as_deref(), Some(b.path), "{body}: refused at"),
                (result, _) => panic!(
                    "{body}: expected {}, got {:?}",
                    if accepted { "accepted" } else { "422" },
                    result.err()
                ),
            }
            checked += 1;
        }
    }
    println!(
        "{checked} boundary values checked over {} bounds",
        BOUNDS.len()
    );
}

/// The examples the contract gives: the double just above 126, and f32's
/// largest value written out as its nearest double.
#[test]
fn the_contracts_examples_are_read_correctly_rounded() {
    assert!(parse(br#"{"output":{"exposure":126.00000000000001}}"#).is_err());
    assert!(parse(br#"{"output":{"exposure":126.000000000000001}}"#).is_ok());
    assert!(parse(br#"{"lights":[{"intensity":3.4028234663852886e38}]}"#).is_ok());
    assert!(parse(br#"{"lights":[{"intensity":3.4028234663852890e38}]}"#).is_err());
}

#[test]
fn integer_fields_take_any_whole_number() {
    for (body, width, height) in [
        (r#"{"width":39.0,"height":3.9e1}"#, 39, 39),
        (r#"{"width":4096.0,"height":1e0}"#, 4096, 1),
        (r#"{"width":1E3,"height":2.0E2}"#, 1000, 200),
    ] {
        let scene = parse(body.as_bytes()).unwrap_or_else(|e| panic!("{body}: {e}"));
        assert_eq!((scene.width, scene.height), (width, height), "{body}");
    }
    for body in [
        r#"{"samples":4.0}"#,
        r#"{"output":{"bits":16.0}}"#,
        r#"{"output":{"bits":8e0}}"#,
    ] {
        assert!(parse(body.as_bytes()).is_ok(), "{body}");
    }
    for (body, path) in [
        (r#"{"width":39.5}"#, "width"),
        (r#"{"width":-0.5}"#, "width"),
        (r#"{"width":-1.0}"#, "width"),
        (r#"{"width":1e300}"#, "width"),
        (r#"{"height":0.0}"#, "height"),
        (r#"{"samples":2.5}"#, "samples"),
        (r#"{"samples":-3}"#, "samples"),
        (r#"{"output":{"bits":8.5}}"#, "output.bits"),
        (r#"{"output":{"bits":12.0}}"#, "output.bits"),
    ] {
        match parse(body.as_bytes()) {
            Err(Error {
                kind: ErrorKind::Invalid,
                path: p,
                ..
            }) => assert_eq!(p.as_deref(), Some(path), "{body}"),
            other => panic!("{body}: expected 422 at {path}, got {:?}", other.err()),
        }
    }
    // The library's dimension limit (8192) and one past it: whole floats are
    // checked as the integers they are.
    assert!(parse(br#"{"width":8192.0,"height":1}"#).is_ok());
    assert!(parse(br#"{"width":8193.0,"height":1}"#).is_err());
}
