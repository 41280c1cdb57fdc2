//! SIGTERM while a render runs: the render finishes, then the process exits 0.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::helpers::{render, HEAVY, SLOW_RENDER};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_during_a_render_lets_it_finish_and_exits_0() {
    let _serial = HEAVY.lock().await;
    let mut child = Command::new(env!("CARGO_BIN_EXE_swatch"))
        .args(["serve", "--addr", "127.0.0.1:0"])
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swatch serve");
    let stderr = child.stderr.take().expect("stderr");
    let mut lines = BufReader::new(stderr).lines();
    let addr: SocketAddr = loop {
        let line = lines.next().expect("a log line").expect("utf-8");
        if let Some(rest) = line.split("addr=").nth(1) {
            break rest
                .split_whitespace()
                .next()
                .expect("address")
                .parse()
                .expect("socket address");
        }
    };
    // Keep draining the log so the child never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});

    let request = tokio::spawn(async move { render(addr, SLOW_RENDER, &[]).await });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let pid = child.id().to_string();
    let kill = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill");
    assert!(kill.success());

    let reply = request.await.expect("join");
    assert_eq!(reply.status, 200, "the in-flight render completes");
    assert_eq!(&reply.body[1..4], b"PNG");
    let status = tokio::task::spawn_blocking(move || child.wait())
        .await
        .expect("join")
        .expect("wait");
    assert_eq!(status.code(), Some(0), "graceful exit");
}
