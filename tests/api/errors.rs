//! Every error status from a real bad request, with its JSON body and path.

use crate::helpers::{config, fixtures, render, send, spawn_app};

#[tokio::test]
async fn the_bad_input_sweep_gets_its_4xx_and_the_server_keeps_serving() {
    let app = spawn_app(config()).await;
    let index: serde_json::Value = serde_json::from_slice(
        &std::fs::read(fixtures().join("invalid-index.json")).expect("index"),
    )
    .expect("json");
    let mut kinds = 0;
    for (file, expected) in index.as_object().expect("map") {
        let body = std::fs::read(fixtures().join("invalid").join(file)).expect("fixture");
        let reply = render(app.addr, body, &[]).await;
        let status = crate::support::status_of_kind(expected["kind"].as_str().expect("kind"));
        assert_eq!(reply.status.as_u16(), status, "{file}: {:?}", reply.body);
        let json = reply.json();
        assert!(
            json["error"].as_str().is_some_and(|e| !e.is_empty()),
            "{file}: {json}"
        );
        assert_eq!(
            json["path"].as_str(),
            expected["path"].as_str(),
            "{file}: {json}"
        );
        if status == 400 {
            assert!(
                json["error"].as_str().unwrap_or("").contains("line"),
                "{file}: line and column: {json}"
            );
        }
        kinds += 1;
    }
    assert!(kinds >= 50, "{kinds} kinds of bad request");
    let health = send(app.addr, "GET", "/healthz", &[], "").await;
    assert_eq!(health.status, 200);
    let ok = render(app.addr, r#"{"width": 8, "height": 8}"#, &[]).await;
    assert_eq!(ok.status, 200, "still rendering after the sweep");
}

#[tokio::test]
async fn protocol_errors_have_json_bodies() {
    let mut config = config();
    config.max_rays = 100_000;
    let app = spawn_app(config).await;
    let small = r#"{"width": 8, "height": 8}"#;

    let wrong_type = send(
        app.addr,
        "POST",
        "/v1/render",
        &[("content-type", "text/plain")],
        small,
    )
    .await;
    assert_eq!(wrong_type.status, 415);
    assert!(wrong_type.json()["error"]
        .as_str()
        .unwrap_or("")
        .contains("application/json"));
    let no_type = send(app.addr, "POST", "/v1/render", &[], small).await;
    assert_eq!(no_type.status, 415);
    let with_charset = send(
        app.addr,
        "POST",
        "/v1/render",
        &[("content-type", "application/json; charset=utf-8")],
        small,
    )
    .await;
    assert_eq!(with_charset.status, 200);

    let not_acceptable = render(app.addr, small, &[("accept", "image/jpeg")]).await;
    assert_eq!(not_acceptable.status, 406);
    assert!(not_acceptable.json()["error"].is_string());
    let excluded = render(
        app.addr,
        r#"{"output": {"format": "exr"}, "width": 8, "height": 8}"#,
        &[("accept", "image/png")],
    )
    .await;
    assert_eq!(excluded.status, 406);

    let budget = render(app.addr, r#"{"width": 400, "height": 400}"#, &[]).await;
    assert_eq!(budget.status, 413);
    assert!(budget.json()["error"]
        .as_str()
        .unwrap_or("")
        .contains("budget"));

    let big = vec![b' '; 10 * 1024 * 1024];
    let too_large = render(app.addr, big, &[]).await;
    assert_eq!(too_large.status, 413);
    assert!(too_large.json()["error"].is_string());

    let missing = send(app.addr, "GET", "/v2/render", &[], "").await;
    assert_eq!(missing.status, 404);
    assert!(missing.json()["error"].is_string());

    let method = send(app.addr, "PUT", "/v1/render", &[], "").await;
    assert_eq!(method.status, 405);
    assert!(method.json()["error"].is_string());
    let method = send(app.addr, "DELETE", "/healthz", &[], "").await;
    assert_eq!(method.status, 405);

    let health = send(app.addr, "GET", "/healthz", &[], "").await;
    assert_eq!(health.status, 200);
}
