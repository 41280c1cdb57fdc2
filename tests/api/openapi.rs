//! The served contract documents (contract 6.5).

use crate::helpers::{config, send, spawn_app};

#[tokio::test]
async fn the_served_openapi_document_is_the_committed_one() {
    let app = spawn_app(config()).await;
    let reply = send(app.addr, "GET", "/v1/openapi.json", &[], "").await;
    assert_eq!(reply.status, 200);
    assert_eq!(reply.header("content-type"), Some("application/json"));
    let served = reply.json();
    let committed: serde_json::Value = serde_json::from_slice(
        &std::fs::read(crate::support::root().join("docs/openapi.json"))
            .expect("docs/openapi.json"),
    )
    .expect("json");
    assert!(
        served == committed,
        "docs/openapi.json is stale: regenerate it with `cargo run -- openapi > docs/openapi.json`"
    );
    assert_eq!(served["openapi"], "3.1.0");
    for route in [
        "/v1/render",
        "/v1/geometry",
        "/healthz",
        "/readyz",
        "/metrics",
        "/v1/presets",
        "/v1/presets/{name}",
        "/playground.js",
        "/playground.css",
        "/v1/openapi.json",
        "/v1/schema/request.json",
    ] {
        assert!(served["paths"][route].is_object(), "{route} undocumented");
    }

    let schema = send(app.addr, "GET", "/v1/schema/request.json", &[], "").await;
    assert_eq!(schema.status, 200);
    assert_eq!(
        schema.header("content-type"),
        Some("application/schema+json")
    );
    let schema = schema.json();
    assert_eq!(
        schema["$schema"],
        "https://json-schema.org/draft/2020-12/schema"
    );
    assert_eq!(schema["additionalProperties"], false);
    // The server's own limits are in it.
    assert_eq!(schema["$defs"]["Dimension"]["maximum"], 4096);
}

#[tokio::test]
async fn the_schema_states_the_limits_of_the_server_serving_it() {
    let mut config = config();
    config.max_dimension = 1000;
    let app = spawn_app(config).await;
    let schema = send(app.addr, "GET", "/v1/schema/request.json", &[], "")
        .await
        .json();
    assert_eq!(schema["$defs"]["Dimension"]["maximum"], 1000);
    let document = send(app.addr, "GET", "/v1/openapi.json", &[], "")
        .await
        .json();
    assert_eq!(
        document["components"]["schemas"]["Dimension"]["maximum"],
        1000
    );
}

#[tokio::test]
async fn the_playground_is_served_by_the_binary_with_its_hooks() {
    let app = spawn_app(config()).await;
    let page = send(app.addr, "GET", "/", &[], "").await;
    assert_eq!(page.status, 200);
    assert_eq!(
        page.header("content-type"),
        Some("text/html; charset=utf-8")
    );
    let csp = page.header("content-security-policy").unwrap_or("");
    assert!(
        csp.contains("default-src 'none'") && csp.contains("connect-src 'self'"),
        "{csp}"
    );
    let html = String::from_utf8(page.body.to_vec()).expect("utf-8");
    let script = send(app.addr, "GET", "/playground.js", &[], "").await;
    let script = String::from_utf8(script.body.to_vec()).expect("utf-8");
    let page_and_script = format!("{html}{script}");
    for hook in [
        r#"<img id="preview""#,
        r#"<textarea id="request""#,
        r#"id="error""#,
        r#"id="curl""#,
        r#"name="geometry""#,
        r#"name="floor""#,
        r#"name="shadows""#,
        r#"name="samples""#,
        r#"name="material.ns""#,
        r#"name="material.kd""#,
        "name=\"lights[${i}].intensity\"",
    ] {
        assert!(page_and_script.contains(hook), "no {hook}");
    }
    // Nothing from another host: no absolute URL in a src or href.
    for attribute in ["src=\"http", "href=\"http", "src=\"//", "href=\"//"] {
        assert!(!page_and_script.contains(attribute), "{attribute}");
    }
}
