//! `/metrics`, request ids and the memory budget (issue 11).

use std::time::{Duration, Instant};

use crate::helpers::{config, render, saturated, send, spawn_app, HEAVY, SLOW_RENDER};

/// The value of the series `name` (with its labels exactly as written), or
/// `None` when the exposition has no such line.
fn series(text: &str, name: &str) -> Option<f64> {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.trim().parse().ok())
}

async fn scrape(addr: std::net::SocketAddr) -> String {
    let reply = send(addr, "GET", "/metrics", &[], "").await;
    assert_eq!(reply.status, 200);
    assert!(reply
        .header("content-type")
        .is_some_and(|c| c.starts_with("application/openmetrics-text")));
    String::from_utf8(reply.body.to_vec()).expect("utf-8")
}

#[tokio::test]
async fn requests_and_renders_are_counted_by_route_status_and_format() {
    let app = spawn_app(config()).await;
    let small = r#"{"width": 16, "height": 16}"#;
    for _ in 0..3 {
        assert_eq!(render(app.addr, small, &[]).await.status, 200);
    }
    let exr = render(app.addr, small, &[("accept", "image/x-exr")]).await;
    assert_eq!(exr.status, 200);
    assert_eq!(render(app.addr, r#"{"width": 0}"#, &[]).await.status, 422);
    assert_eq!(
        send(app.addr, "GET", "/no/such/route", &[], "")
            .await
            .status,
        404
    );
    assert_eq!(
        send(app.addr, "GET", "/another/one", &[], "").await.status,
        404
    );
    assert_eq!(send(app.addr, "GET", "/healthz", &[], "").await.status, 200);
    let text = scrape(app.addr).await;
    let count = |labels: &str| series(&text, &format!("swatch_http_requests_total{{{labels}}}"));
    assert_eq!(
        count(r#"route="/v1/render",status="200""#),
        Some(4.0),
        "{text}"
    );
    assert_eq!(count(r#"route="/v1/render",status="422""#), Some(1.0));
    // Made-up paths share one series.
    assert_eq!(count(r#"route="unmatched",status="404""#), Some(2.0));
    assert_eq!(count(r#"route="/healthz",status="200""#), Some(1.0));
    let renders = |format: &str| {
        series(
            &text,
            &format!("swatch_render_duration_seconds_count{{format=\"{format}\"}}"),
        )
    };
    assert_eq!(renders("png"), Some(3.0));
    assert_eq!(renders("exr"), Some(1.0));
    // Every render is in the histogram's last bucket.
    assert_eq!(
        series(
            &text,
            r#"swatch_render_duration_seconds_bucket{le="+Inf",format="png"}"#
        ),
        Some(3.0),
        "{text}"
    );
    for idle in [
        "swatch_renders_in_flight",
        "swatch_queue_waiting",
        "swatch_shed_total",
        "swatch_memory_reserved_bytes",
    ] {
        assert_eq!(series(&text, idle), Some(0.0), "{idle}");
    }
    // The scrape itself is counted by the next one.
    let again = scrape(app.addr).await;
    assert_eq!(
        series(
            &again,
            r#"swatch_http_requests_total{route="/metrics",status="200"}"#
        ),
        Some(1.0)
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gauges_show_a_running_render_and_sheds_are_counted_while_scrapes_stay_fast() {
    let _serial = HEAVY.lock().await;
    // One render runs, one waits: the queue is full.
    let (app, running) = saturated().await;
    let addr = app.addr;
    assert_eq!(render(addr, SLOW_RENDER, &[]).await.status, 503);
    let start = Instant::now();
    let text = scrape(addr).await;
    let took = start.elapsed();
    assert!(
        took < Duration::from_millis(100),
        "/metrics took {took:?} under load"
    );
    assert_eq!(
        series(&text, "swatch_renders_in_flight"),
        Some(1.0),
        "{text}"
    );
    assert_eq!(series(&text, "swatch_queue_waiting"), Some(1.0));
    assert_eq!(series(&text, "swatch_shed_total"), Some(1.0));
    // Both admitted requests hold their estimate: 2048² PNG, 8 B/px.
    let scene = swatch::scene::parse(SLOW_RENDER.as_bytes()).expect("valid");
    let encoding = scene
        .output
        .encoding(swatch::encode::Format::Png)
        .expect("png");
    let one = swatch::job::estimated_peak_bytes(&scene, &encoding) as f64;
    assert_eq!(one, 2048.0 * 2048.0 * 8.0);
    assert_eq!(
        series(&text, "swatch_memory_reserved_bytes"),
        Some(2.0 * one)
    );
    for r in running {
        assert_eq!(r.await.expect("join").status, 200);
    }
    let after = scrape(addr).await;
    assert_eq!(series(&after, "swatch_renders_in_flight"), Some(0.0));
    assert_eq!(series(&after, "swatch_memory_reserved_bytes"), Some(0.0));
}

#[tokio::test]
async fn the_request_id_is_echoed_or_made() {
    let app = spawn_app(config()).await;
    let given = send(
        app.addr,
        "GET",
        "/healthz",
        &[("x-request-id", "trace-42")],
        "",
    )
    .await;
    assert_eq!(given.header("x-request-id"), Some("trace-42"));
    let made = send(app.addr, "GET", "/healthz", &[], "").await;
    let other = send(app.addr, "GET", "/healthz", &[], "").await;
    let (made, other) = (made.header("x-request-id"), other.header("x-request-id"));
    assert!(made.is_some_and(|id| id.len() == 36), "{made:?}");
    assert_ne!(made, other);
    // An id too long for a log line is replaced, also on an error answer.
    let long = "x".repeat(200);
    let replaced = render(app.addr, "{", &[("x-request-id", &long)]).await;
    assert_eq!(replaced.status, 400);
    assert!(replaced
        .header("x-request-id")
        .is_some_and(|id| id.len() == 36));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_memory_budget_refuses_what_cannot_fit_and_queues_what_can() {
    let _serial = HEAVY.lock().await;
    // Room for one 512² f32 EXR (512² x 64 B = 16 MiB) at a time.
    let mut config = config();
    config.max_memory = Some(16 << 20);
    let app = spawn_app(config).await;
    let addr = app.addr;
    let big = render(
        addr,
        r#"{"width": 1024, "height": 1024}"#,
        &[("accept", "image/x-exr")],
    )
    .await;
    assert_eq!(big.status, 413, "{:?}", big.body);
    let message = big.json()["error"].as_str().unwrap_or("").to_owned();
    assert!(
        message.contains("64 MiB") && message.contains("16 MiB"),
        "{message}"
    );
    // Two that fit one at a time both finish: the second waits for room.
    let fits = r#"{"width": 512, "height": 512, "geometry": "torus", "floor": true}"#;
    let both: Vec<_> = (0..2)
        .map(|_| {
            tokio::spawn(async move { render(addr, fits, &[("accept", "image/x-exr")]).await })
        })
        .collect();
    for r in both {
        let reply = r.await.expect("join");
        assert_eq!(reply.status, 200, "{:?}", reply.body);
    }
    // A PNG of the same size needs 2 MiB: fine.
    assert_eq!(
        render(addr, r#"{"width": 512, "height": 512}"#, &[])
            .await
            .status,
        200
    );
}
