//! Successful renders: same bytes as the library, negotiation, caching.

use swatch::encode::Format;

use crate::helpers::{config, render, send, spawn_app, valid_fixtures, HEAVY};

#[tokio::test]
async fn every_fixture_renders_over_http_to_the_same_bytes_as_the_library() {
    // Heavy: every fixture, and the first PQ and 16-bit quantiser tables are
    // built on the shared rayon pool, which the timing tests must have alone.
    let _serial = HEAVY.lock().await;
    let app = spawn_app(config()).await;
    for (name, body) in valid_fixtures() {
        let scene = swatch::scene::parse(&body).expect("valid");
        let formats: Vec<Format> = match scene.output.format {
            Some(format) => vec![format],
            None => Format::ALL
                .into_iter()
                .filter(|&f| scene.output.space.has(f))
                .collect(),
        };
        for format in formats {
            let media = format.media_type();
            let reply = render(app.addr, body.clone(), &[("accept", media)]).await;
            assert_eq!(reply.status, 200, "{name}: {:?}", reply.body);
            assert_eq!(reply.header("content-type"), Some(media), "{name}");
            assert_eq!(
                reply.header("content-length"),
                Some(reply.body.len().to_string().as_str())
            );
            let library = swatch::job::run(
                &scene,
                &scene.output.encoding(format).expect("the space has it"),
                &swatch::job::Options::default(),
            )
            .expect("render");
            assert!(
                reply.body == library.bytes,
                "{name} as {media}: HTTP bytes differ from the library's"
            );
        }
    }
}

#[tokio::test]
async fn the_format_comes_from_output_then_accept_then_png() {
    let app = spawn_app(config()).await;
    let small = r#"{"width": 8, "height": 8}"#;
    let exr_named = r#"{"width": 8, "height": 8, "output": {"format": "exr"}}"#;
    let cases = [
        (small, vec![], "image/png"),
        (small, vec![("accept", "*/*")], "image/png"),
        (small, vec![("accept", "image/x-exr")], "image/x-exr"),
        (
            small,
            vec![("accept", "image/png;q=0.4, image/x-exr;q=0.9")],
            "image/x-exr",
        ),
        (exr_named, vec![], "image/x-exr"),
        (exr_named, vec![("accept", "image/*")], "image/x-exr"),
    ];
    for (body, headers, media) in cases {
        let reply = render(app.addr, body, &headers).await;
        assert_eq!(reply.status, 200, "{headers:?}");
        assert_eq!(
            reply.header("content-type"),
            Some(media),
            "{body} {headers:?}"
        );
    }
}

#[tokio::test]
async fn a_space_with_one_format_is_negotiated_to_it_or_answers_406_or_422() {
    let _serial = HEAVY.lock().await;
    let app = spawn_app(config()).await;
    let acescg = r#"{"width": 8, "height": 8, "output": {"space": "acescg"}}"#;
    let pq = r#"{"width": 8, "height": 8, "output": {"space": "rec2100-pq"}}"#;
    let p3 = r#"{"width": 8, "height": 8, "output": {"space": "display-p3"}}"#;
    // Contract 6.4: with the format left to Accept, negotiation picks the one
    // format the space has, and 406 if Accept excludes it.
    /// (body, headers, status, content type of a 200).
    type Case<'a> = (&'a str, &'a [(&'a str, &'a str)], u16, Option<&'a str>);
    let cases: [Case; 8] = [
        (acescg, &[], 200, Some("image/x-exr")),
        (acescg, &[("accept", "image/*")], 200, Some("image/x-exr")),
        (acescg, &[("accept", "image/png")], 406, None),
        (pq, &[], 200, Some("image/png")),
        (
            pq,
            &[("accept", "image/png;q=0.1, image/x-exr")],
            200,
            Some("image/png"),
        ),
        (pq, &[("accept", "image/x-exr")], 406, None),
        (p3, &[("accept", "image/x-exr")], 200, Some("image/x-exr")),
        (p3, &[], 200, Some("image/png")),
    ];
    for (body, headers, status, media) in cases {
        let reply = render(app.addr, body, headers).await;
        assert_eq!(reply.status, status, "{body} {headers:?}: {:?}", reply.body);
        if let Some(media) = media {
            assert_eq!(
                reply.header("content-type"),
                Some(media),
                "{body} {headers:?}"
            );
        } else {
            assert!(reply.json()["error"]
                .as_str()
                .unwrap_or("")
                .contains("output.space"));
        }
    }
    // A named format the space lacks is the request's fault: 422 at output.space.
    let named = r#"{"output": {"format": "png", "space": "rec2020"}}"#;
    let reply = render(app.addr, named, &[]).await;
    assert_eq!(reply.status, 422);
    assert_eq!(reply.json()["path"], "output.space");
    // The same request in two spaces has two ETags.
    let srgb = render(app.addr, r#"{"width": 8, "height": 8}"#, &[]).await;
    let p3 = render(app.addr, p3, &[]).await;
    assert_ne!(srgb.header("etag"), p3.header("etag"));
}

#[tokio::test]
async fn a_repeat_with_if_none_match_gets_304_without_a_body() {
    let app = spawn_app(config()).await;
    let body = r#"{"width": 32, "height": 32, "floor": true}"#;
    let first = render(app.addr, body, &[]).await;
    assert_eq!(first.status, 200);
    let etag = first.header("etag").expect("an ETag").to_owned();
    assert!(
        etag.starts_with('"') && !etag.starts_with("W/"),
        "strong ETag: {etag}"
    );

    let again = render(app.addr, body, &[]).await;
    assert_eq!(
        again.header("etag"),
        Some(etag.as_str()),
        "identical requests, identical tag"
    );
    assert_eq!(
        again.body, first.body,
        "identical requests, identical bytes"
    );

    let cached = render(app.addr, body, &[("if-none-match", &etag)]).await;
    assert_eq!(cached.status, 304);
    assert!(cached.body.is_empty());
    assert_eq!(cached.header("etag"), Some(etag.as_str()));

    // Whitespace and key order do not change the canonical request.
    let reordered = "{ \"floor\" : true, \"height\": 32, \"width\": 32 }";
    let cached = render(app.addr, reordered, &[("if-none-match", &etag)]).await;
    assert_eq!(cached.status, 304);

    // A different request or format is a different tag.
    let other = render(
        app.addr,
        r#"{"width": 33, "height": 32, "floor": true}"#,
        &[("if-none-match", &etag)],
    )
    .await;
    assert_eq!(other.status, 200);
    let exr = render(
        app.addr,
        body,
        &[("if-none-match", &etag), ("accept", "image/x-exr")],
    )
    .await;
    assert_eq!(exr.status, 200);
}

#[tokio::test]
async fn geometry_and_health_answer() {
    let app = spawn_app(config()).await;
    let health = send(app.addr, "GET", "/healthz", &[], "").await;
    assert_eq!(health.status, 200);
    let geometry = send(app.addr, "GET", "/v1/geometry", &[], "").await;
    assert_eq!(geometry.status, 200);
    let names: Vec<String> = geometry.json()["presets"]
        .as_array()
        .expect("list")
        .iter()
        .map(|p| p["name"].as_str().expect("name").to_owned())
        .collect();
    assert_eq!(names, ["sphere", "cube", "cylinder", "torus", "plane"]);
}

#[tokio::test]
async fn samples_auto_is_accepted_and_renders() {
    let app = spawn_app(config()).await;
    let reply = render(
        app.addr,
        r#"{"width": 32, "height": 32, "samples": "auto", "tolerance": 0.004, "floor": true}"#,
        &[],
    )
    .await;
    assert_eq!(reply.status, 200, "{:?}", reply.body);
    assert_eq!(reply.header("content-type"), Some("image/png"));
}
