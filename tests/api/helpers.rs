//! Starting the real server on an ephemeral port, and a small HTTP client.

use std::net::SocketAddr;
use std::path::PathBuf;

use http_body_util::{BodyExt, Full};
use hyper::body::Bytes;
use hyper::{HeaderMap, Request, StatusCode};
use hyper_util::client::legacy::Client;
use hyper_util::rt::TokioExecutor;
use tokio::net::TcpListener;
use tokio::sync::oneshot;

use swatch::config::ServeConfig;

/// A server running in this process until dropped.
pub struct TestApp {
    pub addr: SocketAddr,
    shutdown: Option<oneshot::Sender<()>>,
}

impl Drop for TestApp {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
    }
}

/// The default configuration, as `swatch serve` would have it.
pub fn config() -> ServeConfig {
    ServeConfig::defaults()
}

pub async fn spawn_app(config: ServeConfig) -> TestApp {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind port 0");
    let addr = listener.local_addr().expect("addr");
    let (tx, rx) = oneshot::channel::<()>();
    tokio::spawn(async move {
        let shutdown = async {
            let _ = rx.await;
        };
        swatch::server::run(listener, &config, shutdown)
            .await
            .expect("server");
    });
    TestApp {
        addr,
        shutdown: Some(tx),
    }
}

pub struct Reply {
    pub status: StatusCode,
    pub headers: HeaderMap,
    pub body: Bytes,
}

impl Reply {
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("{}: body is not JSON ({e}): {:?}", self.status, self.body))
    }

    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).and_then(|v| v.to_str().ok())
    }
}

/// Sends one request; `headers` are `(name, value)` pairs.
pub async fn send(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: impl Into<Bytes>,
) -> Reply {
    let client = Client::builder(TokioExecutor::new()).build_http::<Full<Bytes>>();
    let mut request = Request::builder()
        .method(method)
        .uri(format!("http://{addr}{path}"));
    for (k, v) in headers {
        request = request.header(*k, *v);
    }
    let request = request.body(Full::new(body.into())).expect("request");
    let response = client.request(request).await.expect("response");
    let status = response.status();
    let headers = response.headers().clone();
    let body = response
        .into_body()
        .collect()
        .await
        .expect("body")
        .to_bytes();
    Reply {
        status,
        headers,
        body,
    }
}

/// POST /v1/render with a JSON content type.
pub async fn render(addr: SocketAddr, body: impl Into<Bytes>, extra: &[(&str, &str)]) -> Reply {
    let mut headers = vec![("content-type", "application/json")];
    headers.extend_from_slice(extra);
    send(addr, "POST", "/v1/render", &headers, body).await
}

pub use crate::support::valid_fixtures;

/// `fixtures/scenes`.
pub fn fixtures() -> PathBuf {
    crate::support::fixtures().join("scenes")
}

/// Tests that saturate the cores take this first, so their timing assertions
/// do not measure each other (tests in one binary run in parallel).
pub static HEAVY: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// A request that takes about a second of both cores here (the torus, 15
/// rays per pixel: 63 M rays, under the default budget of 67 M; it was 2
/// rays per pixel until the torus went onto lanes, 3.4 x faster).
pub const SLOW_RENDER: &str =
    r#"{"geometry": "torus", "width": 2048, "height": 2048, "samples": 15, "floor": true}"#;

/// A server with one render slot and one queue place, both taken by
/// [`SLOW_RENDER`]s still running when this returns (the next render request
/// is shed with 503): the app and the two requests in flight.
pub async fn saturated() -> (TestApp, Vec<tokio::task::JoinHandle<Reply>>) {
    let mut config = config();
    config.concurrency = 1;
    config.queue_depth = 1;
    let app = spawn_app(config).await;
    let addr = app.addr;
    let running = (0..2)
        .map(|_| tokio::spawn(async move { render(addr, SLOW_RENDER, &[]).await }))
        .collect();
    // Time for both to be admitted: one runs, one waits.
    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    (app, running)
}

/// `swatch serve` as a child process on ephemeral ports, its log kept.
pub struct ServeProcess {
    pub child: std::process::Child,
    pub addr: SocketAddr,
    /// The `--admin-addr`'s bound address, when given.
    pub admin: Option<SocketAddr>,
    /// Every log line so far.
    pub log: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl ServeProcess {
    /// Starts `swatch serve --addr 127.0.0.1:0 ARGS` with `env` and waits for
    /// its "listening" line.
    pub fn start(args: &[&str], env: &[(&str, &str)]) -> ServeProcess {
        use std::io::{BufRead, BufReader};
        let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_swatch"));
        command
            .args(["serve", "--addr", "127.0.0.1:0"])
            .args(args)
            .env("RUST_LOG", "info")
            .env("NO_COLOR", "1")
            .stderr(std::process::Stdio::piped());
        for (k, v) in env {
            command.env(k, v);
        }
        let mut child = command.spawn().expect("spawn swatch serve");
        let stderr = child.stderr.take().expect("stderr");
        let mut lines = BufReader::new(stderr).lines();
        let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let field = |line: &str, name: &str| -> Option<SocketAddr> {
            // Text (`addr=...`) or JSON (`"addr":"..."`) log lines.
            let text = line
                .split(&format!(" {name}="))
                .nth(1)
                .or_else(|| line.split(&format!("\"{name}\":\"")).nth(1))?;
            text.trim_start_matches('"')
                .split(|c: char| c.is_whitespace() || c == '"')
                .next()?
                .parse()
                .ok()
        };
        let (addr, admin) = loop {
            let line = lines
                .next()
                .expect("a log line before exit")
                .expect("utf-8");
            log.lock().expect("log").push(line.clone());
            if line.contains("swatch listening") {
                break (
                    field(&line, "addr").expect("addr"),
                    field(&line, "admin_addr"),
                );
            }
        };
        let sink = log.clone();
        std::thread::spawn(move || {
            for line in lines.map_while(Result::ok) {
                sink.lock().expect("log").push(line);
            }
        });
        ServeProcess {
            child,
            addr,
            admin,
            log,
        }
    }

    /// Sends `signal` (`"-HUP"`, `"-TERM"`) to the process.
    pub fn signal(&self, signal: &str) {
        let status = std::process::Command::new("kill")
            .args([signal, &self.child.id().to_string()])
            .status()
            .expect("kill");
        assert!(status.success());
    }

    /// Stops the process (SIGTERM), waits, and gives its whole log.
    pub fn stop(mut self) -> String {
        self.signal("-TERM");
        let _ = self.child.wait();
        std::thread::sleep(std::time::Duration::from_millis(100));
        self.log.lock().expect("log").join("\n")
    }
}

impl Drop for ServeProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The value of the series `name` (with its labels exactly as written), or
/// `None` when the exposition has no such line.
pub fn series(text: &str, name: &str) -> Option<f64> {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.trim().parse().ok())
}

/// `/metrics`, checked to be OpenMetrics text.
pub async fn scrape(addr: std::net::SocketAddr) -> String {
    let reply = send(addr, "GET", "/metrics", &[], "").await;
    assert_eq!(reply.status, 200);
    assert!(reply
        .header("content-type")
        .is_some_and(|c| c.starts_with("application/openmetrics-text")));
    String::from_utf8(reply.body.to_vec()).expect("utf-8")
}
