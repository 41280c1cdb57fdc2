//! `GET /v1/rigs` and a rig named in a request (contract 7.2).

use crate::helpers::{config, render, send, spawn_app};

#[tokio::test]
async fn the_rigs_are_listed_and_a_named_rig_renders_as_its_lights() {
    let app = spawn_app(config()).await;
    let listing = send(app.addr, "GET", "/v1/rigs", &[], "").await;
    assert_eq!(listing.status, 200);
    let listing = listing.json();
    let rigs = listing["rigs"].as_array().expect("rigs");
    let names: Vec<&str> = rigs
        .iter()
        .map(|r| r["name"].as_str().expect("name"))
        .collect();
    assert_eq!(
        names,
        ["default", "studio", "product", "rim", "kelvin-studio"]
    );
    for rig in rigs {
        let named = serde_json::json!({ "width": 32, "height": 24, "lights": rig["name"] });
        let written = serde_json::json!({ "width": 32, "height": 24, "lights": rig["lights"] });
        let named = render(app.addr, named.to_string(), &[]).await;
        let written = render(app.addr, written.to_string(), &[]).await;
        assert_eq!(named.status, 200);
        assert_eq!(named.body, written.body, "{}", rig["name"]);
        assert_eq!(
            named.header("etag"),
            written.header("etag"),
            "{}",
            rig["name"]
        );
    }
    let unknown = render(app.addr, r#"{"lights": "disco"}"#, &[]).await;
    assert_eq!(unknown.status, 422);
    assert_eq!(unknown.json()["path"], "lights");
}
