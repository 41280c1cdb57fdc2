//! `POST /v1/compare` and `GET /v1/compare?compare=` (contract 8.1): the
//! library's summary and heat map, the `Delta-E` header, ETags and 304,
//! Accept, errors that name the side, and the shared ray budget.

use crate::helpers::{config, send, spawn_app};

const PAIR: &str = r#"{"a": {"width": 48, "height": 32, "floor": true},
    "b": {"width": 48, "height": 32, "floor": true, "material": {"kd": [0.5, 0.2, 0.1]}},
    "threshold": 2, "allow": 0.1}"#;

fn library_summary(body: &str) -> serde_json::Value {
    let comparison =
        swatch::scene::parse_compare(body.as_bytes(), &config().limits()).expect("valid");
    let answer = swatch::job::compare::run_compare(
        &comparison,
        swatch::job::compare::CompareAnswer::Summary,
        &swatch::job::Options::default(),
    )
    .expect("compares");
    serde_json::from_slice(&answer.bytes).expect("JSON")
}

async fn post(
    addr: std::net::SocketAddr,
    body: &str,
    extra: &[(&str, &str)],
) -> crate::helpers::Reply {
    let mut headers = vec![("content-type", "application/json")];
    headers.extend_from_slice(extra);
    send(addr, "POST", "/v1/compare", &headers, body.to_owned()).await
}

#[tokio::test]
async fn the_summary_by_post_and_get_is_the_librarys() {
    let app = spawn_app(config()).await;
    let posted = post(app.addr, PAIR, &[]).await;
    assert_eq!(posted.status, 200, "{:?}", posted.body);
    assert_eq!(posted.header("content-type"), Some("application/json"));
    let summary = posted.json();
    assert_eq!(summary, library_summary(PAIR));
    assert_eq!(summary["metric"], "ciede2000");
    assert_eq!(
        (summary["threshold"].as_f64(), summary["allow"].as_f64()),
        (Some(2.0), Some(0.1))
    );
    assert!(summary["max"].as_f64().unwrap() > 0.0);
    let tag = posted.header("etag").expect("etag").to_owned();
    let query: String = form_urlencoded::byte_serialize(PAIR.as_bytes()).collect();
    let got = send(
        app.addr,
        "GET",
        &format!("/v1/compare?compare={query}"),
        &[],
        "",
    )
    .await;
    assert_eq!(got.status, 200);
    assert_eq!(got.body, posted.body);
    assert_eq!(got.header("etag"), Some(tag.as_str()));
    assert_eq!(got.header("cache-control"), Some("public, max-age=86400"));
    let again = post(app.addr, PAIR, &[("if-none-match", &tag)]).await;
    assert_eq!(again.status, 304);
}

#[tokio::test]
async fn the_heat_map_carries_the_summary_in_its_header() {
    let app = spawn_app(config()).await;
    let map = post(app.addr, PAIR, &[("accept", "image/png")]).await;
    assert_eq!(map.status, 200, "{:?}", map.body);
    assert_eq!(map.header("content-type"), Some("image/png"));
    let summary = library_summary(PAIR);
    let expected = format!(
        "metric=ciede2000; mean={}; p95={}; max={}; over={}; pass={}",
        summary["mean"], summary["p95"], summary["max"], summary["over"], summary["pass"]
    );
    assert_eq!(map.header("delta-e"), Some(expected.as_str()));
    let codes = swatch::encode::png::read_png(&map.body, 8192).expect("a PNG");
    assert_eq!((codes.width, codes.height), (48, 32));
    assert!(codes.rgba.iter().all(|p| p[3] == 255), "opaque");
    // The summary and the heat map are different answers: different tags.
    let json = post(app.addr, PAIR, &[]).await;
    assert_ne!(json.header("etag"), map.header("etag"));
    let refused = post(app.addr, PAIR, &[("accept", "image/x-exr")]).await;
    assert_eq!(refused.status, 406);
}

#[tokio::test]
async fn errors_name_the_side_and_the_budget_is_shared() {
    let app = spawn_app(config()).await;
    for (body, status, path) in [
        (
            r#"{"a": {"material": {"ns": -1}}, "b": {}}"#,
            422,
            "a.material.ns",
        ),
        (r#"{"a": {}, "b": {"width": 64}}"#, 422, "b.width"),
        (r#"{"a": {}, "b": {"height": 64}}"#, 422, "b.height"),
        (
            r#"{"a": {}, "b": {"output": {"space": "rec2100-pq"}}}"#,
            422,
            "b.output.space",
        ),
        (
            r#"{"a": {"output": {"format": "exr"}}, "b": {}}"#,
            422,
            "a.output.format",
        ),
        (
            r#"{"a": {}, "b": {"output": {"frames": 8}}}"#,
            422,
            "b.output.frames",
        ),
        (r#"{"a": {}, "b": {}, "threshold": -1}"#, 422, "threshold"),
        (r#"{"a": {}, "b": {}, "allow": 2}"#, 422, "allow"),
    ] {
        let reply = post(app.addr, body, &[]).await;
        assert_eq!(reply.status, status, "{body}: {:?}", reply.body);
        assert_eq!(reply.json()["path"], path, "{body}");
    }
    let broken = post(app.addr, r#"{"a": {"#, &[]).await;
    assert_eq!(broken.status, 400);
    // Each side alone fits the budget (3 x 4096² = 48 Mi of 64 Mi rays);
    // both together do not.
    assert_eq!(config().limits().max_rays, 64 << 20);
    let side = r#"{"width": 4096, "height": 4096, "samples": 3}"#;
    let body = format!(r#"{{"a": {side}, "b": {side}}}"#);
    let reply = post(app.addr, &body, &[]).await;
    assert_eq!(reply.status, 413, "{:?}", reply.body);
}
