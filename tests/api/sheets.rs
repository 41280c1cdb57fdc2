//! `POST /v1/sheet`, `GET /v1/sheet?sheet=` (contract 7.3) and turntables
//! over HTTP (7.4): the library's bytes, the Sheet-Layout header, ETags,
//! errors that name the cell, the budgets, and the render-time metric's
//! route label.

use crate::helpers::{config, render, send, spawn_app};

fn library_sheet(body: &str, format: swatch::encode::Format) -> Vec<u8> {
    let sheet = swatch::scene::parse_sheet(body.as_bytes(), &config().limits()).expect("valid");
    let encoding = sheet.first().output.encoding(format).expect("encoding");
    swatch::job::run_sheet(&sheet, &encoding, &swatch::job::Options::default())
        .expect("renders")
        .bytes
}

async fn post_sheet(
    addr: std::net::SocketAddr,
    body: &str,
    extra: &[(&str, &str)],
) -> crate::helpers::Reply {
    let mut headers = vec![("content-type", "application/json")];
    headers.extend_from_slice(extra);
    send(addr, "POST", "/v1/sheet", &headers, body.to_owned()).await
}

const SHEET: &str = r#"{"base": {"width": 32, "height": 24, "floor": true},
    "cells": [{}, {"geometry": "cube"}, {"lights": "studio"}, {"material": {"ns": 200}}, {"shadows": true}],
    "columns": 3, "gap": 2, "background": [0.5, 0.5, 0.5]}"#;

#[tokio::test]
async fn a_sheet_by_post_and_get_is_the_librarys_with_its_layout() {
    let app = spawn_app(config()).await;
    let posted = post_sheet(app.addr, SHEET, &[]).await;
    assert_eq!(posted.status, 200, "{:?}", posted.body);
    assert_eq!(posted.header("content-type"), Some("image/png"));
    assert_eq!(
        posted.header("sheet-layout"),
        Some("columns=3; rows=2; cell=32x24; gap=2")
    );
    assert_eq!(
        posted.body.as_ref(),
        library_sheet(SHEET, swatch::encode::Format::Png)
    );
    let tag = posted.header("etag").expect("etag").to_owned();
    // GET: the same bytes and tag, cacheable.
    let query: String = form_urlencoded::byte_serialize(SHEET.as_bytes()).collect();
    let got = send(
        app.addr,
        "GET",
        &format!("/v1/sheet?sheet={query}"),
        &[],
        "",
    )
    .await;
    assert_eq!(got.status, 200);
    assert_eq!(got.body, posted.body);
    assert_eq!(got.header("etag"), Some(tag.as_str()));
    assert_eq!(got.header("cache-control"), Some("public, max-age=86400"));
    // 304 on the tag, with the layout.
    let again = post_sheet(app.addr, SHEET, &[("if-none-match", &tag)]).await;
    assert_eq!(again.status, 304);
    assert_eq!(
        again.header("sheet-layout"),
        Some("columns=3; rows=2; cell=32x24; gap=2")
    );
    // An EXR by Accept: the library's EXR, another tag.
    let exr = post_sheet(app.addr, SHEET, &[("accept", "image/x-exr")]).await;
    assert_eq!(exr.status, 200);
    assert_eq!(exr.header("content-type"), Some("image/x-exr"));
    assert_eq!(
        exr.body.as_ref(),
        library_sheet(SHEET, swatch::encode::Format::Exr)
    );
    assert_ne!(exr.header("etag"), Some(tag.as_str()));
    // No sheet parameter: 400.
    let missing = send(app.addr, "GET", "/v1/sheet?scene=%7B%7D", &[], "").await;
    assert_eq!(missing.status, 400);
}

#[tokio::test]
async fn sheet_errors_name_the_cell_and_the_budgets_are_413() {
    let app = spawn_app(config()).await;
    for (body, status, path) in [
        (
            r#"{"cells": [{}, {}, {}, {"material": {"ns": -1}}]}"#,
            422,
            Some("cells[3].material.ns"),
        ),
        (
            r#"{"base": {"width": 10}, "cells": [{"width": 12}]}"#,
            422,
            Some("cells[0].width"),
        ),
        (
            r#"{"sweep": {"field": "material.ns", "values": [1, "x"]}}"#,
            422,
            Some("sweep.values[1]"),
        ),
        (r#"{"cells": [{}], "columns": 0}"#, 422, Some("columns")),
        (r#"{"cells": "#, 400, None),
        // 64 columns of 512-wide cells: over the 8192-pixel side.
        (
            r#"{"base": {"width": 512, "height": 8}, "sweep": {"field": "material.ns", "values": [1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17]}, "columns": 17}"#,
            413,
            None,
        ),
    ] {
        let reply = post_sheet(app.addr, body, &[]).await;
        assert_eq!(reply.status, status, "{body}: {:?}", reply.body);
        assert_eq!(reply.json()["path"].as_str(), path, "{body}");
    }
    // Every cell within the ray budget, all of them over it: 413.
    let mut limited = config();
    limited.max_rays = 100_000;
    let app = spawn_app(limited).await;
    let each = r#"{"base": {"width": 200, "height": 200}, "cells": [{}, {}, {}]}"#;
    let reply = post_sheet(app.addr, each, &[]).await;
    assert_eq!(reply.status, 413, "{:?}", reply.body);
    assert!(reply.json()["error"]
        .as_str()
        .expect("error")
        .contains("rays"));
    let one = render(app.addr, r#"{"width": 200, "height": 200}"#, &[]).await;
    assert_eq!(one.status, 200);
    // A turntable counts every frame.
    let frames = render(
        app.addr,
        r#"{"width": 200, "height": 200, "output": {"frames": 3}}"#,
        &[],
    )
    .await;
    assert_eq!(frames.status, 413);
}

#[tokio::test]
async fn a_turntable_is_an_apng_and_never_an_exr() {
    let app = spawn_app(config()).await;
    let body = r#"{"width": 32, "height": 24, "output": {"frames": 6, "fps": 30}}"#;
    let reply = render(app.addr, body, &[]).await;
    assert_eq!(reply.status, 200);
    assert_eq!(reply.header("content-type"), Some("image/png"));
    let scene = swatch::scene::parse(body.as_bytes()).expect("valid");
    let encoding = scene
        .output
        .encoding(swatch::encode::Format::Png)
        .expect("png");
    let library =
        swatch::job::run(&scene, &encoding, &swatch::job::Options::default()).expect("renders");
    assert_eq!(reply.body.as_ref(), library.bytes);
    assert!(reply.body.windows(4).any(|w| w == b"acTL"), "no acTL chunk");
    // Accept picks EXR: refused at output.frames, not rendered as a still.
    let exr = render(app.addr, body, &[("accept", "image/x-exr")]).await;
    assert_eq!(exr.status, 422);
    assert_eq!(exr.json()["path"], "output.frames");
    let named = render(
        app.addr,
        r#"{"output": {"frames": 6, "format": "exr"}}"#,
        &[],
    )
    .await;
    assert_eq!(named.status, 422);
    assert_eq!(named.json()["path"], "output.frames");
}

#[tokio::test]
async fn render_times_are_counted_by_route() {
    let app = spawn_app(config()).await;
    assert_eq!(post_sheet(app.addr, SHEET, &[]).await.status, 200);
    assert_eq!(
        render(app.addr, r#"{"width": 8, "height": 8}"#, &[])
            .await
            .status,
        200
    );
    let metrics = send(app.addr, "GET", "/metrics", &[], "").await;
    let text = String::from_utf8_lossy(&metrics.body);
    for route in ["/v1/sheet", "/v1/render"] {
        let series =
            format!("swatch_render_duration_seconds_count{{format=\"png\",route=\"{route}\"}} 1");
        assert!(text.contains(&series), "no {series} in\n{text}");
    }
    assert!(
        text.contains(r#"swatch_http_requests_total{route="/v1/sheet",status="200"} 1"#),
        "{text}"
    );
}
