//! Access (contract 7.5): API keys, signed URLs, presets, the admin
//! listener, and the headers every answer carries.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::helpers::{config, render, send, spawn_app, Reply, ServeProcess, HEAVY};
use swatch::config::{Secret, ServeConfig};

const API_KEY: &str = "api-key-3f9c2e71d0b84a56";
const SIGNING_KEY: &str = "signing-key-current";
const PREVIOUS_SIGNING_KEY: &str = "signing-key-previous";

/// A directory with the presets `red` and `glossy`, removed when dropped.
struct PresetDir(PathBuf);

impl PresetDir {
    fn new(tag: &str) -> PresetDir {
        let dir = std::env::temp_dir().join(format!("swatch-presets-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        std::fs::write(
            dir.join("red.json"),
            r#"{"width": 64, "height": 48, "material": {"kd": [0.8, 0.1, 0.1]}}"#,
        )
        .expect("write");
        std::fs::write(
            dir.join("glossy.json"),
            r#"{"width": 32, "height": 32, "material": {"ks": 0.9, "ns": 256}}"#,
        )
        .expect("write");
        PresetDir(dir)
    }
}

impl Drop for PresetDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn keyed_config(presets: &PresetDir, private: bool) -> ServeConfig {
    let mut config = config();
    config.api_key = vec![Secret::from(API_KEY.to_owned())];
    config.signing_key = vec![
        Secret::from(SIGNING_KEY.to_owned()),
        Secret::from(PREVIOUS_SIGNING_KEY.to_owned()),
    ];
    config.presets = Some(presets.0.clone());
    config.presets_private = private;
    config
}

/// The bearer header of `key`.
fn bearer(key: &str) -> String {
    format!("Bearer {key}")
}

/// A small contact sheet, for the sheet routes.
const SHEET: &str = r#"{"base": {"width": 8, "height": 8}, "cells": [{}, {}]}"#;

/// A small comparison, for the compare routes.
const COMPARE: &str =
    r#"{"a": {"width": 8, "height": 8}, "b": {"width": 8, "height": 8, "geometry": "cube"}}"#;

/// One request to an operation of the document, with `auth` headers.
async fn call(addr: SocketAddr, method: &str, path: &str, auth: &[(&str, &str)]) -> Reply {
    let path = path.replace("{name}", "red");
    let mut headers = auth.to_vec();
    match (method, path.as_str()) {
        ("POST", "/v1/sheet") => {
            headers.push(("content-type", "application/json"));
            send(addr, method, &path, &headers, SHEET).await
        }
        ("GET", "/v1/sheet") => {
            let query: String = form_urlencoded::byte_serialize(SHEET.as_bytes()).collect();
            let url = format!("/v1/sheet?sheet={query}");
            send(addr, method, &url, &headers, "").await
        }
        ("POST", "/v1/compare") => {
            headers.push(("content-type", "application/json"));
            send(addr, method, &path, &headers, COMPARE).await
        }
        ("GET", "/v1/compare") => {
            let query: String = form_urlencoded::byte_serialize(COMPARE.as_bytes()).collect();
            let url = format!("/v1/compare?compare={query}");
            send(addr, method, &url, &headers, "").await
        }
        ("POST", _) => {
            headers.push(("content-type", "application/json"));
            send(
                addr,
                method,
                &path,
                &headers,
                r#"{"width": 16, "height": 16}"#,
            )
            .await
        }
        ("GET", "/v1/render") => {
            let url = "/v1/render?scene=%7B%22width%22%3A16%2C%22height%22%3A16%7D";
            send(addr, method, url, &headers, "").await
        }
        _ => send(addr, method, &path, &headers, "").await,
    }
}

/// Every operation of the served OpenAPI document, with its declared
/// access rule (an operation without one fails: a new route must say).
async fn operations(addr: SocketAddr) -> Vec<(String, String, String)> {
    let document = send(addr, "GET", "/v1/openapi.json", &[], "").await.json();
    let mut found = Vec::new();
    for (path, item) in document["paths"].as_object().expect("paths") {
        for (method, operation) in item.as_object().expect("path item") {
            let access = operation["x-swatch-access"]
                .as_str()
                .unwrap_or_else(|| panic!("{method} {path} declares no x-swatch-access"));
            found.push((method.to_uppercase(), path.clone(), access.to_owned()));
        }
    }
    assert!(found.len() >= 12, "{found:?}");
    found
}

/// Table-driven over the document's routes: missing, wrong and right
/// bearer keys on every operation, with presets public and private.
#[tokio::test]
async fn every_documented_route_follows_its_access_rule() {
    let presets = PresetDir::new("rule");
    for private in [false, true] {
        let app = spawn_app(keyed_config(&presets, private)).await;
        let wrong = bearer("api-key-3f9c2e71d0b84a57");
        let right = bearer(API_KEY);
        for (method, path, access) in operations(app.addr).await {
            let needs_key = access == "keys" || (access == "presets" && private);
            assert!(
                ["public", "keys", "presets", "admin"].contains(&access.as_str()),
                "{method} {path}: unknown rule {access}"
            );
            let missing = call(app.addr, &method, &path, &[]).await;
            let wrong = call(app.addr, &method, &path, &[("authorization", &wrong)]).await;
            let right = call(app.addr, &method, &path, &[("authorization", &right)]).await;
            let what = format!("{method} {path} ({access}, private presets: {private})");
            assert_eq!(right.status, 200, "{what}, right key: {:?}", right.body);
            for reply in [&missing, &wrong, &right] {
                assert_eq!(
                    reply.header("x-content-type-options"),
                    Some("nosniff"),
                    "{what}"
                );
            }
            if needs_key {
                // A GET without a key is asked for a signature (signing keys are set).
                let expected = if method == "GET" { 403 } else { 401 };
                assert_eq!(missing.status, expected, "{what}, no key");
                assert_eq!(wrong.status, 401, "{what}, wrong key");
                assert_eq!(
                    wrong.header("www-authenticate"),
                    Some("Bearer realm=\"swatch\", error=\"invalid_token\""),
                    "{what}"
                );
                assert!(wrong.json()["error"].as_str().is_some(), "{what}");
                let body = String::from_utf8_lossy(&wrong.body);
                assert!(!body.contains("3f9c2e71"), "{what}: the key in the answer");
            } else {
                assert_eq!(missing.status, 200, "{what}, no key");
                assert_eq!(wrong.status, 200, "{what}, a key it does not need");
            }
        }
    }
}

#[tokio::test]
async fn without_signing_keys_a_get_needs_a_bearer_key() {
    let mut config = config();
    config.api_key = vec![Secret::from(API_KEY.to_owned())];
    let app = spawn_app(config).await;
    let reply = send(app.addr, "GET", "/v1/render?scene=%7B%7D", &[], "").await;
    assert_eq!(reply.status, 401);
    assert_eq!(
        reply.header("www-authenticate"),
        Some("Bearer realm=\"swatch\"")
    );
    let reply = render(app.addr, "{}", &[]).await;
    assert_eq!(reply.status, 401);
    // Presets are public by default, with keys set.
    let open = send(app.addr, "GET", "/v1/presets", &[], "").await;
    assert_eq!(open.status, 200);
    assert_eq!(open.json()["presets"], serde_json::json!([]));
}

/// One row of the attack table: what it is, the URL, its headers, the status.
type Attack<'a> = (&'a str, String, Vec<(&'a str, &'a str)>, u16);

/// Signed URLs: the attack table. Prints it (the closing note quotes it).
#[tokio::test]
async fn signed_urls_refuse_every_tampering() {
    let presets = PresetDir::new("sign");
    let app = spawn_app(keyed_config(&presets, true)).await;
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("clock")
        .as_secs();
    let sign = |url: &str, key: &str| swatch::server::sign_url(url, key.as_bytes()).expect("sign");
    let scene = "/v1/render?scene=%7B%22width%22%3A16%2C%22height%22%3A16%7D";
    let later = format!("{scene}&exp={}", now + 3600);
    let past = format!("{scene}&exp={}", now - 1);
    let good = sign(&later, SIGNING_KEY);
    let flip = |url: &str, at: usize| {
        let mut bytes = url.as_bytes().to_vec();
        bytes[at] = if bytes[at] == b'1' { b'2' } else { b'1' };
        String::from_utf8(bytes).expect("ascii")
    };
    let scene_byte = good.find("16").expect("a digit of the scene");
    let exp_byte = good.find("exp=").expect("exp") + 5;
    let sig_byte = good.len() - 3;
    let mut sig_case = good.clone().into_bytes();
    sig_case[sig_byte] = if sig_case[sig_byte].is_ascii_uppercase() {
        sig_case[sig_byte].to_ascii_lowercase()
    } else {
        b'Q'
    };
    let sig_case = String::from_utf8(sig_case).expect("ascii");
    let right = bearer(API_KEY);
    let wrong = bearer("not-the-key");
    let preset = sign("/v1/presets/red?exp=9999999999", SIGNING_KEY);
    let rows: Vec<Attack> = vec![
        ("unsigned", scene.to_owned(), vec![], 403),
        (
            "signed, current key, exp in an hour",
            good.clone(),
            vec![],
            200,
        ),
        ("signed, no exp", sign(scene, SIGNING_KEY), vec![], 200),
        (
            "signed with the previous (rotated) key",
            sign(&later, PREVIOUS_SIGNING_KEY),
            vec![],
            200,
        ),
        (
            "signed with a retired key",
            sign(&later, "signing-key-retired"),
            vec![],
            403,
        ),
        (
            "one byte of scene changed",
            flip(&good, scene_byte),
            vec![],
            403,
        ),
        (
            "one byte of exp changed",
            flip(&good, exp_byte),
            vec![],
            403,
        ),
        ("one byte of sig changed", sig_case, vec![], 403),
        (
            "sig truncated",
            good[..good.len() - 1].to_owned(),
            vec![],
            403,
        ),
        ("sig padded with '='", format!("{good}="), vec![], 403),
        (
            "expired a second ago",
            sign(&past, SIGNING_KEY),
            vec![],
            403,
        ),
        (
            "exp not a number",
            sign(&format!("{scene}&exp=tomorrow"), SIGNING_KEY),
            vec![],
            403,
        ),
        ("sig not last", format!("{}&x=1", good), vec![], 403),
        (
            "a parameter added after signing",
            good.replacen("&exp=", "&samples=4&exp=", 1),
            vec![],
            403,
        ),
        (
            "valid signature, wrong bearer key",
            good.clone(),
            vec![("authorization", wrong.as_str())],
            401,
        ),
        (
            "unsigned, right bearer key",
            scene.to_owned(),
            vec![("authorization", right.as_str())],
            200,
        ),
        ("signed private preset", preset.clone(), vec![], 200),
        (
            "signed URL on POST",
            good.clone(),
            vec![("content-type", "application/json")],
            401,
        ),
    ];
    println!("{:<42} {:>6}", "attack", "status");
    for (name, url, headers, expected) in rows {
        let method = if name.contains("POST") { "POST" } else { "GET" };
        let body = if method == "POST" { "{}" } else { "" };
        let reply = send(app.addr, method, &url, &headers, body).await;
        println!("{name:<42} {:>6}", reply.status.as_u16());
        assert_eq!(reply.status, expected, "{name}: {url}");
        if expected == 403 {
            assert!(reply.json()["error"].as_str().is_some(), "{name}");
        }
        if expected == 200 {
            assert_eq!(&reply.body[1..4], b"PNG", "{name}");
        }
    }
}

#[tokio::test]
async fn a_preset_answers_as_the_post_of_its_file() {
    let presets = PresetDir::new("same");
    let app = spawn_app(keyed_config(&presets, false)).await;
    let list = send(app.addr, "GET", "/v1/presets", &[], "").await;
    assert_eq!(list.status, 200);
    let list = list.json();
    let names: Vec<&str> = list["presets"]
        .as_array()
        .expect("presets")
        .iter()
        .map(|p| p["name"].as_str().expect("name"))
        .collect();
    assert_eq!(names, ["glossy", "red"]);
    assert_eq!(list["presets"][1]["url"], "/v1/presets/red");
    assert_eq!(list["presets"][1]["request"]["material"]["kd"][1], 0.1);
    let file = std::fs::read(presets.0.join("red.json")).expect("read");
    let key = bearer(API_KEY);
    for accept in ["image/png", "image/x-exr"] {
        let posted = render(
            app.addr,
            file.clone(),
            &[("authorization", &key), ("accept", accept)],
        )
        .await;
        let got = send(
            app.addr,
            "GET",
            "/v1/presets/red",
            &[("accept", accept)],
            "",
        )
        .await;
        assert_eq!(got.status, 200, "{accept}");
        assert_eq!(got.body, posted.body, "{accept}: the bytes of the POST");
        assert_eq!(got.header("etag"), posted.header("etag"), "{accept}");
        assert_eq!(got.header("content-type"), Some(accept));
        assert_eq!(
            got.header("cache-control"),
            Some("public, max-age=31536000, immutable")
        );
        assert_eq!(got.header("vary"), Some("accept"));
        let tag = got.header("etag").expect("etag");
        let again = send(
            app.addr,
            "GET",
            "/v1/presets/red",
            &[("if-none-match", tag), ("accept", accept)],
            "",
        )
        .await;
        assert_eq!(again.status, 304);
    }
    // The served document names them (docs/openapi.json, without presets, does not).
    let document = send(app.addr, "GET", "/v1/openapi.json", &[], "")
        .await
        .json();
    let name = &document["paths"]["/v1/presets/{name}"]["get"]["parameters"][0];
    assert_eq!(name["schema"]["enum"], serde_json::json!(["glossy", "red"]));
    let missing = send(app.addr, "GET", "/v1/presets/blue", &[], "").await;
    assert_eq!(missing.status, 404);
    assert!(missing.json()["error"]
        .as_str()
        .expect("error")
        .contains("blue"));
    let refused = send(
        app.addr,
        "GET",
        "/v1/presets/red",
        &[("accept", "text/html")],
        "",
    )
    .await;
    assert_eq!(refused.status, 406);
}

#[test]
fn a_bad_preset_stops_the_service_naming_the_file_and_field() {
    let presets = PresetDir::new("bad");
    std::fs::write(
        presets.0.join("broken.json"),
        r#"{"lights": [{"kind": "spot", "cutoff_deg": 300}]}"#,
    )
    .expect("write");
    let dir = presets.0.to_str().expect("utf-8");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_swatch"))
        .args(["serve", "--addr", "127.0.0.1:0", "--presets", dir])
        .output()
        .expect("run");
    assert!(!output.status.success());
    let message = String::from_utf8_lossy(&output.stderr);
    assert!(
        message.contains("broken.json") && message.contains("lights[0].cutoff_deg"),
        "{message}"
    );
}

/// Opens `n` connections to `addr` that send nothing (each holds one of the
/// listener's connection places until its header timer ends them).
async fn idle_clients(addr: SocketAddr, n: usize) -> Vec<tokio::net::TcpStream> {
    let mut held = Vec::new();
    for _ in 0..n {
        held.push(tokio::net::TcpStream::connect(addr).await.expect("connect"));
    }
    held
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_admin_listener_answers_while_the_public_one_is_full() {
    let _serial = HEAVY.lock().await;
    let mut config = config();
    config.max_connections = 4;
    config.admin_addr = Some("127.0.0.1:0".parse().expect("addr"));
    let public = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let admin = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let (addr, admin_addr) = (
        public.local_addr().expect("a"),
        admin.local_addr().expect("a"),
    );
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let listeners = swatch::server::Listeners {
        public,
        admin: Some(admin),
    };
    tokio::spawn(async move {
        swatch::server::run(listeners, &config, async {
            let _ = stopped.await;
        })
        .await
        .expect("serve");
    });
    // The public address no longer serves the admin routes; the admin one
    // serves nothing else.
    for path in ["/healthz", "/readyz", "/metrics"] {
        assert_eq!(send(addr, "GET", path, &[], "").await.status, 404, "{path}");
        assert_eq!(
            send(admin_addr, "GET", path, &[], "").await.status,
            200,
            "{path}"
        );
    }
    assert_eq!(
        send(admin_addr, "POST", "/v1/render", &[], "{}")
            .await
            .status,
        404
    );
    let ready = send(admin_addr, "GET", "/readyz", &[], "").await.json();
    assert_eq!(ready["status"], "ready");

    let _held = idle_clients(addr, 4).await;
    // Saturated: a fifth client waits in the backlog, unanswered.
    let waiting = tokio::time::timeout(
        Duration::from_millis(500),
        send(addr, "GET", "/v1/geometry", &[], ""),
    )
    .await;
    assert!(waiting.is_err(), "the public listener still answered");
    let mut times = Vec::new();
    for _ in 0..5 {
        let start = Instant::now();
        let reply = send(admin_addr, "GET", "/healthz", &[], "").await;
        times.push(start.elapsed());
        assert_eq!(reply.status, 200);
    }
    println!("admin /healthz with the public listener full: {times:?}");
    assert!(
        times.iter().all(|t| *t < Duration::from_millis(100)),
        "{times:?}"
    );
    let _ = stop.send(());
}

/// No key, signature or bearer value in any log line or metric, at info
/// level and as JSON, for right, wrong and signed requests.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn keys_never_reach_the_log_or_the_metrics() {
    let server = ServeProcess::start(
        &[
            "--log-format",
            "json",
            "--api-key",
            API_KEY,
            "--admin-addr",
            "127.0.0.1:0",
        ],
        &[("SWATCH_SIGNING_KEYS", SIGNING_KEY)],
    );
    let addr = server.addr;
    let wrong = "api-key-wrong-0000000000";
    let signed =
        swatch::server::sign_url("/v1/render?scene=%7B%7D", SIGNING_KEY.as_bytes()).expect("sign");
    let signature = signed.rsplit_once("&sig=").expect("sig").1.to_owned();
    assert_eq!(
        render(addr, "{}", &[("authorization", &bearer(API_KEY))])
            .await
            .status,
        200
    );
    assert_eq!(
        render(addr, "{}", &[("authorization", &bearer(wrong))])
            .await
            .status,
        401
    );
    assert_eq!(send(addr, "GET", &signed, &[], "").await.status, 200);
    let admin = server.admin.expect("the admin address in the log");
    assert_eq!(send(addr, "GET", "/metrics", &[], "").await.status, 404);
    let metrics = send(admin, "GET", "/metrics", &[], "").await;
    assert_eq!(metrics.status, 200);
    let metrics = String::from_utf8_lossy(&metrics.body).into_owned();
    let log = server.stop();
    assert!(
        log.lines().filter(|l| l.contains("\"status\":401")).count() >= 1,
        "{log}"
    );
    for secret in [API_KEY, wrong, SIGNING_KEY, signature.as_str()] {
        assert!(!log.contains(secret), "{secret} in the log:\n{log}");
        assert!(!metrics.contains(secret), "{secret} in the metrics");
    }
}

/// SIGHUP re-reads `--api-keys-file`: the new key works and the old one no
/// longer does, on a connection that stays open throughout.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sighup_rereads_the_keys_file_on_open_connections() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let dir = std::env::temp_dir().join(format!("swatch-keyfile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("keys");
    std::fs::write(&file, "# keys\nfirst-key-aaaaaaaa\n").expect("write");
    let server = ServeProcess::start(&["--api-keys-file", file.to_str().expect("utf-8")], &[]);
    let mut stream = tokio::net::TcpStream::connect(server.addr)
        .await
        .expect("connect");
    // One request on the open connection: its status.
    async fn status_of(stream: &mut tokio::net::TcpStream, key: &str) -> u16 {
        let body = r#"{"width": 8, "height": 8}"#;
        let request = format!(
            "POST /v1/render HTTP/1.1\r\nHost: t\r\nContent-Type: application/json\r\n\
             Authorization: Bearer {key}\r\nContent-Length: {}\r\n\r\n{body}",
            body.len()
        );
        stream.write_all(request.as_bytes()).await.expect("write");
        let mut head = Vec::new();
        let mut byte = [0u8; 1];
        while !head.ends_with(b"\r\n\r\n") {
            stream.read_exact(&mut byte).await.expect("read");
            head.push(byte[0]);
        }
        let head = String::from_utf8(head).expect("ascii");
        let length: usize = head
            .lines()
            .find_map(|l| {
                l.to_ascii_lowercase()
                    .strip_prefix("content-length: ")
                    .map(str::to_owned)
            })
            .and_then(|v| v.trim().parse().ok())
            .expect("content-length");
        let mut body = vec![0; length];
        stream.read_exact(&mut body).await.expect("body");
        head[9..12].parse().expect("status")
    }
    assert_eq!(status_of(&mut stream, "first-key-aaaaaaaa").await, 200);
    assert_eq!(status_of(&mut stream, "second-key-bbbbbbb").await, 401);
    std::fs::write(&file, "second-key-bbbbbbb\n").expect("rewrite");
    server.signal("-HUP");
    let mut reloaded = false;
    for _ in 0..100 {
        if status_of(&mut stream, "second-key-bbbbbbb").await == 200 {
            reloaded = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(reloaded, "the new key was not taken");
    assert_eq!(status_of(&mut stream, "first-key-aaaaaaaa").await, 401);
    // A file that cannot be read keeps the keys in force.
    std::fs::remove_file(&file).expect("remove");
    server.signal("-HUP");
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(status_of(&mut stream, "second-key-bbbbbbb").await, 200);
    let log = server.stop();
    assert!(log.contains("API keys re-read"), "{log}");
    assert!(log.contains("not re-read"), "{log}");
    assert!(!log.contains("second-key-bbbbbbb"), "{log}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test]
async fn the_playground_allows_only_its_own_script_and_style() {
    let app = spawn_app(config()).await;
    let page = send(app.addr, "GET", "/", &[], "").await;
    let csp = page.header("content-security-policy").expect("csp");
    for directive in [
        "default-src 'none'",
        "script-src 'self'",
        "style-src 'self'",
        "connect-src 'self'",
        "frame-ancestors 'none'",
    ] {
        assert!(csp.contains(directive), "{directive}: {csp}");
    }
    assert!(
        !csp.contains("unsafe-inline") && !csp.contains("unsafe-eval"),
        "{csp}"
    );
    assert_eq!(page.header("referrer-policy"), Some("no-referrer"));
    assert_eq!(page.header("x-content-type-options"), Some("nosniff"));
    let html = String::from_utf8(page.body.to_vec()).expect("utf-8");
    // No inline script, handler or style for the policy to refuse.
    assert!(
        !html.contains("<script>") && !html.contains("<style"),
        "inline code"
    );
    assert!(
        !html.contains(" style=") && !html.contains(" onsubmit=") && !html.contains(" onclick=")
    );
    for (path, media) in [
        ("/playground.js", "text/javascript; charset=utf-8"),
        ("/playground.css", "text/css; charset=utf-8"),
    ] {
        let file = send(app.addr, "GET", path, &[], "").await;
        assert_eq!(file.status, 200, "{path}");
        assert_eq!(file.header("content-type"), Some(media), "{path}");
        assert!(
            html.contains(&format!("\"{path}\"")),
            "the page does not load {path}"
        );
    }
    let script = send(app.addr, "GET", "/playground.js", &[], "").await;
    let script = String::from_utf8(script.body.to_vec()).expect("utf-8");
    assert!(script.contains("sessionStorage") && script.contains("Authorization"));
}
