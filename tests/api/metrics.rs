//! `/metrics`, request ids and the memory budget (issue 11).

use std::time::{Duration, Instant};

use crate::helpers::{
    config, render, saturated, scrape, send, series, spawn_app, HEAVY, SLOW_RENDER,
};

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
            &format!(
                "swatch_render_duration_seconds_count{{format=\"{format}\",route=\"/v1/render\"}}"
            ),
        )
    };
    assert_eq!(renders("png"), Some(3.0));
    assert_eq!(renders("exr"), Some(1.0));
    // Every render is in the histogram's last bucket.
    assert_eq!(
        series(
            &text,
            r#"swatch_render_duration_seconds_bucket{le="+Inf",format="png",route="/v1/render"}"#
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
    assert_eq!(reserved_once_freed(addr).await, 0.0);
}

/// `swatch_memory_reserved_bytes` once it stops falling (within a second): a
/// file's reservation ends when the server frees it, just after its last
/// byte is written, which a fast client can see before it happens.
async fn reserved_once_freed(addr: std::net::SocketAddr) -> f64 {
    let start = Instant::now();
    loop {
        let now = series(&scrape(addr).await, "swatch_memory_reserved_bytes").expect("series");
        if now == 0.0 || start.elapsed() > Duration::from_secs(1) {
            return now;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// Sends a POST for a 2048² EXR (67 MB, more than the socket buffers take)
/// and reads only the answer's headers: its Content-Length.
async fn request_and_stall(
    addr: std::net::SocketAddr,
) -> (tokio::io::BufReader<tokio::net::TcpStream>, f64) {
    use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
    let body = r#"{"width": 2048, "height": 2048, "output": {"format": "exr"}}"#;
    let stream = tokio::net::TcpStream::connect(addr).await.expect("connect");
    let mut stream = BufReader::new(stream);
    let request = format!(
        "POST /v1/render HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    );
    stream
        .get_mut()
        .write_all(request.as_bytes())
        .await
        .expect("send");
    let mut length = None;
    loop {
        let mut line = String::new();
        stream.read_line(&mut line).await.expect("header");
        let line = line.trim_end().to_ascii_lowercase();
        if line.is_empty() {
            break;
        }
        if let Some(v) = line.strip_prefix("content-length:") {
            length = v.trim().parse::<f64>().ok();
        }
    }
    let length = length.expect("a content-length");
    assert!(length > 2048.0 * 2048.0 * 16.0, "{length}");
    (stream, length)
}

/// A client that stops reading its answer is cut off at the idle timeout
/// (no byte of the answer went out for that long), which frees its file.
#[tokio::test]
async fn a_stalled_reader_is_dropped_at_the_idle_timeout() {
    let mut config = config();
    config.idle_timeout_ms = 400;
    let app = spawn_app(config).await;
    let (stream, length) = request_and_stall(app.addr).await;
    let held = series(&scrape(app.addr).await, "swatch_memory_reserved_bytes");
    assert_eq!(held, Some(length));
    tokio::time::sleep(Duration::from_millis(400 + 600)).await;
    let after = series(&scrape(app.addr).await, "swatch_memory_reserved_bytes");
    assert_eq!(after, Some(0.0), "the stalled answer is still held");
    drop(stream);
}

/// A rendered file keeps its bytes reserved until it is sent: a client that
/// reads only the headers of a 2048² EXR (67 MB, more than the socket
/// buffers take) holds exactly the file's length against the budget, and
/// closing the connection gives it back.
#[tokio::test]
async fn an_unread_file_holds_its_reservation_until_the_client_goes() {
    let app = spawn_app(config()).await;
    let (stream, length) = request_and_stall(app.addr).await;
    let held = series(&scrape(app.addr).await, "swatch_memory_reserved_bytes");
    assert_eq!(held, Some(length));
    drop(stream);
    assert_eq!(reserved_once_freed(app.addr).await, 0.0);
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
    // Room for one 512² f32 EXR at a time (two need 13 MiB): its file
    // (512² x 16 B = 4 MiB) and two 64-row bands (80 B/px: 2.5 MiB).
    let mut config = config();
    config.max_memory = Some(8 << 20);
    let app = spawn_app(config).await;
    let addr = app.addr;
    let estimate = |body: &str| {
        let scene = swatch::scene::parse(body.as_bytes()).expect("valid");
        let encoding = scene
            .output
            .encoding(swatch::encode::Format::Exr)
            .expect("exr");
        swatch::job::estimated_peak_bytes(&scene, &encoding)
    };
    let fits = r#"{"width": 512, "height": 512, "geometry": "torus", "floor": true}"#;
    assert_eq!(estimate(fits), 512 * 512 * 16 + 512 * 64 * 80);
    // 1024²: a 16 MiB file and two 32-row bands (2.5 MiB): 18.5 MiB.
    let too_big = r#"{"width": 1024, "height": 1024}"#;
    assert_eq!(estimate(too_big), (16 << 20) + 1024 * 32 * 80);
    let big = render(addr, too_big, &[("accept", "image/x-exr")]).await;
    assert_eq!(big.status, 413, "{:?}", big.body);
    let message = big.json()["error"].as_str().unwrap_or("").to_owned();
    assert!(
        message.contains("about 19 MiB") && message.contains("budget of 8 MiB"),
        "{message}"
    );
    // Two that fit one at a time both finish: the second waits for room.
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
