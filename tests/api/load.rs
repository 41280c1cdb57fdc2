//! Saturation and time limits: shed load with 503 + Retry-After, stay healthy.

use std::time::{Duration, Instant};

use crate::helpers::{
    config, render, saturated, scrape, send, series, spawn_app, HEAVY, SLOW_RENDER,
};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_queue_answers_503_with_retry_after_while_healthz_stays_fast() {
    let _serial = HEAVY.lock().await;
    // One render runs, one waits: the queue is full.
    let (app, running) = saturated().await;
    let addr = app.addr;

    let shed = render(addr, SLOW_RENDER, &[]).await;
    assert_eq!(shed.status, 503, "{:?}", shed.body);
    assert_eq!(shed.header("retry-after"), Some("1"));
    assert!(shed.json()["error"]
        .as_str()
        .unwrap_or("")
        .contains("queue"));

    for _ in 0..5 {
        let start = Instant::now();
        let health = send(addr, "GET", "/healthz", &[], "").await;
        let took = start.elapsed();
        assert_eq!(health.status, 200);
        assert!(
            took < Duration::from_millis(100),
            "/healthz took {took:?} under load"
        );
    }
    for r in running {
        let reply = r.await.expect("join");
        assert_eq!(reply.status, 200);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_render_over_its_time_limit_answers_503_and_frees_its_slot() {
    let _serial = HEAVY.lock().await;
    let mut config = config();
    config.concurrency = 1;
    config.timeout_ms = 150;
    let app = spawn_app(config).await;
    let start = Instant::now();
    let slow = render(app.addr, SLOW_RENDER, &[]).await;
    assert_eq!(slow.status, 503);
    assert_eq!(slow.header("retry-after"), Some("1"));
    assert!(slow.json()["error"]
        .as_str()
        .unwrap_or("")
        .contains("150 ms"));
    assert!(
        start.elapsed() < Duration::from_millis(1000),
        "answered at the limit, not at the end"
    );
    // The cancelled render gives its slot back within a row or two: the
    // gauge falls to 0 (polled, so that the next request does not race the
    // render's last row, which on a loaded machine can outlast that
    // request's own 150 ms), and the next render is served.
    while series(&scrape(app.addr).await, "swatch_renders_in_flight") != Some(0.0) {
        assert!(
            start.elapsed() < Duration::from_millis(1000),
            "slot still held after {:?}",
            start.elapsed()
        );
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    let quick = render(app.addr, r#"{"width": 16, "height": 16}"#, &[]).await;
    assert_eq!(quick.status, 200);
    assert!(
        start.elapsed() < Duration::from_millis(1000),
        "slot freed: {:?}",
        start.elapsed()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_hangs_up_stops_its_render() {
    use std::io::Write;
    let _serial = HEAVY.lock().await;
    let mut config = config();
    config.concurrency = 1;
    let app = spawn_app(config).await;
    let mut stream = std::net::TcpStream::connect(app.addr).expect("connect");
    let request = format!(
        "POST /v1/render HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{}",
        SLOW_RENDER.len(),
        SLOW_RENDER
    );
    stream.write_all(request.as_bytes()).expect("write");
    tokio::time::sleep(Duration::from_millis(100)).await;
    drop(stream);
    // With one render slot, this waits for the abandoned render unless it stopped.
    let start = Instant::now();
    let quick = render(app.addr, r#"{"width": 16, "height": 16}"#, &[]).await;
    assert_eq!(quick.status, 200);
    assert!(
        start.elapsed() < Duration::from_millis(500),
        "slot held for {:?}",
        start.elapsed()
    );
}
