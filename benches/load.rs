//! HTTP load on loopback: `cargo bench --bench load [-- SECONDS]`.
//!
//! Starts the real service in-process on an ephemeral port, then drives
//! `POST /v1/render` (a 256² PNG preview of a sphere on a floor) at concurrency
//! 1, 8 and 64 for a bounded time each, and prints requests/s, p50 and p99
//! latency, and failures (any status but 200; deliberate 503s are counted apart).
//! The load generator shares the machine's cores with the server.

use std::sync::Arc;
use std::time::{Duration, Instant};

use http_body_util::{BodyExt, Full};
use hyper::body::Bytes;
use hyper::Request;
use hyper_util::client::legacy::Client;
use hyper_util::rt::TokioExecutor;
use tokio::sync::Mutex;

/// The request at `size`² (a sphere on a floor, default lights).
fn body(size: u32) -> Bytes {
    Bytes::from(format!(
        r#"{{"width": {size}, "height": {size}, "floor": true,
  "camera": {{"position": [0, 1, 4.5], "target": [0, -0.2, 0]}}}}"#
    ))
}

#[derive(Default)]
struct Tally {
    latencies: Vec<Duration>,
    shed: usize,
    failed: usize,
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i]
}

fn main() {
    // `-- SECONDS [SIZE]`: seconds per level (3), image size (256).
    let numbers: Vec<u64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let seconds = numbers.first().copied().unwrap_or(3);
    let size = numbers.get(1).copied().unwrap_or(256) as u32;
    let payload = body(size);
    let runtime = tokio::runtime::Runtime::new().expect("runtime");
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        let addr = listener.local_addr().expect("addr");
        let config = swatch::config::ServeConfig::defaults();
        tokio::spawn(async move {
            swatch::server::run(listener, &config, std::future::pending())
                .await
                .expect("serve");
        });
        let uri: hyper::Uri = format!("http://{addr}/v1/render").parse().expect("uri");
        let client = Client::builder(TokioExecutor::new()).build_http::<Full<Bytes>>();

        println!("POST /v1/render, {size}x{size} PNG, {seconds} s per level, keep-alive");
        println!(
            "{:>11} {:>9} {:>10} {:>8} {:>8} {:>6} {:>7}",
            "concurrency", "requests", "req/s", "p50 ms", "p99 ms", "503s", "failed"
        );
        for concurrency in [1usize, 8, 64] {
            let tally = Arc::new(Mutex::new(Tally::default()));
            let deadline = Instant::now() + Duration::from_secs(seconds);
            let start = Instant::now();
            let workers: Vec<_> = (0..concurrency)
                .map(|_| {
                    let (client, uri, tally) = (client.clone(), uri.clone(), tally.clone());
                    let payload = payload.clone();
                    tokio::spawn(async move {
                        while Instant::now() < deadline {
                            let request = Request::post(uri.clone())
                                .header("content-type", "application/json")
                                .body(Full::new(payload.clone()))
                                .expect("request");
                            let t = Instant::now();
                            let result = client.request(request).await;
                            let outcome = match result {
                                Ok(response) => {
                                    let status = response.status().as_u16();
                                    let ok = response.into_body().collect().await.is_ok();
                                    (status, ok)
                                }
                                Err(_) => (0, false),
                            };
                            let elapsed = t.elapsed();
                            let mut tally = tally.lock().await;
                            match outcome {
                                (200, true) => tally.latencies.push(elapsed),
                                (503, _) => tally.shed += 1,
                                _ => tally.failed += 1,
                            }
                        }
                    })
                })
                .collect();
            for w in workers {
                w.await.expect("worker");
            }
            let wall = start.elapsed();
            let mut tally = tally.lock().await;
            tally.latencies.sort();
            let n = tally.latencies.len();
            println!(
                "{:>11} {:>9} {:>10.1} {:>8.2} {:>8.2} {:>6} {:>7}",
                concurrency,
                n,
                n as f64 / wall.as_secs_f64(),
                percentile(&tally.latencies, 0.5).as_secs_f64() * 1e3,
                percentile(&tally.latencies, 0.99).as_secs_f64() * 1e3,
                tally.shed,
                tally.failed,
            );
        }
    });
}
