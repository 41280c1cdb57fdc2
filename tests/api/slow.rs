//! Slow and hostile clients, over real TCP: half-sent headers are closed at the
//! header timeout while /healthz keeps answering, idle kept-alive connections
//! are closed, a trickled body ends at the request's time limit with 408, and
//! past --max-connections the server recovers once the holders go.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use crate::helpers::{config, spawn_app, HEAVY};

/// Whether the server has closed `stream` (EOF or reset) within `within`.
fn closed_within(stream: &mut TcpStream, within: Duration) -> bool {
    stream.set_read_timeout(Some(within)).expect("timeout");
    let mut buf = [0u8; 512];
    loop {
        match stream.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => continue, // a 408 or similar before the close
            Err(e)
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut =>
            {
                return false
            }
            Err(_) => return true,
        }
    }
}

/// GET /healthz on a fresh connection: the status line and how long it took.
fn healthz(addr: SocketAddr) -> (String, Duration) {
    let start = Instant::now();
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        .expect("write");
    let mut reply = String::new();
    let _ = s.read_to_string(&mut reply);
    (
        reply.lines().next().unwrap_or("").to_owned(),
        start.elapsed(),
    )
}

/// Connections of the half-sent-headers test (issue 11 asks for 1,000).
const HALF_SENT: usize = 1000;

/// Raises this process's soft limit on open descriptors to `wanted` (or the
/// hard limit, if lower); gives the soft limit now in force.
fn raise_descriptor_limit(wanted: u64) -> u64 {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: plain syscalls with a valid pointer to a POD struct.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) != 0 {
            return 0;
        }
        if limit.rlim_cur < wanted {
            limit.rlim_cur = wanted.min(limit.rlim_max);
            libc::setrlimit(libc::RLIMIT_NOFILE, &limit);
            libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit);
        }
    }
    limit.rlim_cur
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn half_sent_headers_are_closed_at_the_header_timeout_while_healthz_answers() {
    let _serial = HEAVY.lock().await;
    let mut config = config();
    config.header_timeout_ms = 500;
    let app = spawn_app(config).await;
    let addr = app.addr;
    // The test's client and server share one process: 1,000 half-sent
    // requests are 2,000 sockets, past the common soft limit of 1024.
    let limit = raise_descriptor_limit(4096);
    assert!(
        limit >= 2 * HALF_SENT as u64 + 200,
        "the descriptor limit ({limit}) is too low for {HALF_SENT} connections"
    );
    let result = tokio::task::spawn_blocking(move || {
        let mut held: Vec<TcpStream> = (0..HALF_SENT)
            .map(|_| {
                let mut s = TcpStream::connect(addr).expect("connect");
                s.write_all(b"POST /v1/render HTTP/1.1\r\nHost: x\r\nContent-Ty")
                    .expect("write");
                s
            })
            .collect();
        // Five probes, judged by their median: one probe can lose its core
        // to the other tests of this binary for longer than the bound.
        let mut probes: Vec<Duration> = (0..5)
            .map(|_| {
                let (status, took) = healthz(addr);
                assert!(status.starts_with("HTTP/1.1 200"), "{status}");
                took
            })
            .collect();
        probes.sort();
        let took = probes[2];
        assert!(took < Duration::from_millis(100), "healthz took {probes:?}");
        let start = Instant::now();
        let mut closed = 0;
        for s in held.iter_mut() {
            // Each wait ends at its connection's close, so the total is ~the timeout.
            let left = Duration::from_millis(2500).saturating_sub(start.elapsed());
            closed += usize::from(closed_within(s, left.max(Duration::from_millis(1))));
        }
        (closed, start.elapsed(), took)
    })
    .await
    .expect("join");
    let (closed, elapsed, took) = result;
    println!(
        "half-sent headers: {closed}/{HALF_SENT} closed within {elapsed:?}; healthz {took:?} meanwhile"
    );
    assert_eq!(closed, HALF_SENT);
    assert!(elapsed < Duration::from_millis(500 + 2000), "{elapsed:?}");
}

/// The idle timer and the header timer are apart: a kept-alive connection
/// may pause between requests for longer than the header timeout (up to the
/// idle timeout) and is still served; silent past the idle timeout, it is
/// closed; a request started on it must still finish its headers in time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idle_kept_alive_connection_is_closed_at_the_idle_timeout() {
    let mut config = config();
    config.header_timeout_ms = 300;
    config.idle_timeout_ms = 1500;
    let app = spawn_app(config).await;
    let addr = app.addr;
    let (paused, idle, headers) = tokio::task::spawn_blocking(move || {
        let request = b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n";
        let answered = |s: &mut TcpStream| {
            let mut buf = [0u8; 1024];
            let n = s.read(&mut buf).unwrap_or(0);
            buf[..n].starts_with(b"HTTP/1.1 200")
        };
        let mut s = TcpStream::connect(addr).expect("connect");
        s.set_read_timeout(Some(Duration::from_secs(2)))
            .expect("timeout");
        s.write_all(request).expect("write");
        assert!(answered(&mut s), "the first request");
        // Paused for twice the header timeout, well within the idle one.
        std::thread::sleep(Duration::from_millis(600));
        s.write_all(request).expect("write");
        let paused = answered(&mut s);
        // Then silent: closed at the idle timeout (not the header timeout).
        let start = Instant::now();
        let closed = closed_within(&mut s, Duration::from_millis(1500 + 2000));
        let idle = closed.then(|| start.elapsed());
        // On a fresh kept-alive connection, a request begun after a pause
        // and left half-sent is closed at the header timeout.
        let mut t = TcpStream::connect(addr).expect("connect");
        t.write_all(request).expect("write");
        assert!(answered(&mut t), "the first request");
        std::thread::sleep(Duration::from_millis(400));
        t.write_all(b"GET /healthz HTTP/1.1\r\nHo").expect("write");
        let start = Instant::now();
        let closed = closed_within(&mut t, Duration::from_millis(300 + 2000));
        let headers = closed.then(|| start.elapsed());
        (paused, idle, headers)
    })
    .await
    .expect("join");
    println!("idle connection closed after {idle:?}; half-sent headers after {headers:?}");
    assert!(
        paused,
        "a pause longer than the header timeout closed the connection"
    );
    let idle = idle.expect("an idle kept-alive connection stayed open");
    assert!(
        idle >= Duration::from_millis(1400),
        "closed early: {idle:?}"
    );
    let headers = headers.expect("half-sent headers after an idle pause stayed open");
    assert!(headers < Duration::from_millis(1000), "{headers:?}");
}

/// An HTTP/2 connection (prior knowledge) that goes silent is closed at the
/// idle timeout too: it has no request headers to time, but it may not hold
/// its place for ever.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_http2_connection_is_closed_at_the_idle_timeout() {
    let mut config = config();
    config.idle_timeout_ms = 500;
    let app = spawn_app(config).await;
    let addr = app.addr;
    let (closed, took) = tokio::task::spawn_blocking(move || {
        let mut s = TcpStream::connect(addr).expect("connect");
        // The client preface and an empty SETTINGS frame, then nothing.
        s.write_all(b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n\0\0\0\x04\0\0\0\0\0")
            .expect("write");
        let start = Instant::now();
        let closed = closed_within(&mut s, Duration::from_millis(500 + 2000));
        (closed, start.elapsed())
    })
    .await
    .expect("join");
    assert!(closed, "a silent HTTP/2 connection stayed open");
    assert!(took >= Duration::from_millis(400), "closed early: {took:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_trickled_body_ends_at_the_time_limit_with_408() {
    let mut config = config();
    config.timeout_ms = 400;
    let app = spawn_app(config).await;
    let addr = app.addr;
    let (reply, took) = tokio::task::spawn_blocking(move || {
        let start = Instant::now();
        let mut s = TcpStream::connect(addr).expect("connect");
        s.write_all(
            b"POST /v1/render HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n{",
        )
        .expect("write");
        s.set_read_timeout(Some(Duration::from_millis(100))).expect("timeout");
        let mut reply = Vec::new();
        let mut buf = [0u8; 1024];
        // One byte every 100 ms, until the server answers.
        while start.elapsed() < Duration::from_secs(5) {
            if s.write_all(b" ").is_err() {
                break;
            }
            match s.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    reply.extend_from_slice(&buf[..n]);
                    break;
                }
                Err(_) => continue,
            }
        }
        (String::from_utf8_lossy(&reply).into_owned(), start.elapsed())
    })
    .await
    .expect("join");
    println!("trickled body: {:?} after {took:?}", reply.lines().next());
    assert!(reply.starts_with("HTTP/1.1 408"), "{reply}");
    assert!(took < Duration::from_millis(400 + 1000), "{took:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn past_max_connections_the_server_recovers() {
    let mut config = config();
    config.max_connections = 8;
    config.header_timeout_ms = 300;
    let app = spawn_app(config).await;
    let addr = app.addr;
    let (status, took) = tokio::task::spawn_blocking(move || {
        // 20 silent connections hold every place (the rest wait in the backlog).
        let held: Vec<TcpStream> = (0..20)
            .map(|_| TcpStream::connect(addr).expect("connect"))
            .collect();
        let start = Instant::now();
        // Once the header timeout frees the places, a client is served again.
        let (status, _) = healthz(addr);
        drop(held);
        (status, start.elapsed())
    })
    .await
    .expect("join");
    println!("past max-connections: {status} after {took:?}");
    assert!(status.starts_with("HTTP/1.1 200"), "{status}");
    assert!(took < Duration::from_secs(3), "{took:?}");
}
