//! The HTTP service: a thin axum layer over [`crate::job`].
//!
//! This is the only module that names axum, tokio, tower or http. Rendering runs
//! on rayon's pool behind a semaphore (one slot per core by default), never on
//! the async workers, so `/healthz` answers while renders run. Admission is
//! bounded: past `concurrency + queue_depth` requests in flight, a render request
//! is answered 503 at once rather than queued without bound.

mod error;
mod metrics;
mod negotiate;
mod openapi;
mod routes;
mod timers;

use std::future::Future;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use axum::routing::{get, post};
use axum::Router;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;

pub use error::AppError;
pub use openapi::{document as openapi_document, request_json_schema};

use crate::config::ServeConfig;
use crate::scene::Limits;

/// Shared state of the service.
#[derive(Clone, Debug)]
pub struct AppState {
    limits: Limits,
    max_body_bytes: usize,
    /// One permit per render that may run at once.
    slots: Arc<Semaphore>,
    /// Renders that may run at once (the slots' number).
    concurrency: usize,
    /// Render requests admitted and not yet finished (running or waiting).
    admitted: Arc<AtomicUsize>,
    /// Most render requests admitted at once.
    capacity: usize,
    timeout: Duration,
    /// What `/metrics` reports.
    metrics: Arc<metrics::Metrics>,
    /// The memory budget in KiB permits: a render holds its estimated peak
    /// (`job::estimated_peak_bytes`, rounded up to KiB) while it runs.
    memory: Arc<Semaphore>,
    /// The budget, bytes (`--max-memory`).
    memory_budget: u64,
}

impl AppState {
    /// State for `config`.
    pub fn new(config: &ServeConfig) -> Self {
        let concurrency = config.concurrency();
        let budget = config.memory_budget().min(MAX_BUDGET);
        AppState {
            limits: config.limits(),
            max_body_bytes: config.max_body_bytes,
            slots: Arc::new(Semaphore::new(concurrency)),
            concurrency,
            admitted: Arc::new(AtomicUsize::new(0)),
            capacity: concurrency + config.queue_depth,
            timeout: config.timeout(),
            metrics: metrics::Metrics::new(),
            memory: Arc::new(Semaphore::new(kib(budget) as usize)),
            memory_budget: budget,
        }
    }

    /// Takes a place in the render queue, or `None` when it is full.
    fn admit(&self) -> Option<Admission> {
        let mut current = self.admitted.load(Ordering::Relaxed);
        loop {
            if current >= self.capacity {
                return None;
            }
            match self.admitted.compare_exchange_weak(
                current,
                current + 1,
                Ordering::AcqRel,
                Ordering::Relaxed,
            ) {
                Ok(_) => return Some(Admission(self.admitted.clone())),
                Err(now) => current = now,
            }
        }
    }
}

/// The largest budget the KiB permits can count (tokio's semaphore takes at
/// most `u32::MAX` permits at once): 4 TiB.
const MAX_BUDGET: u64 = (u32::MAX as u64) << 10;

/// Bytes as KiB permits, rounded up.
fn kib(bytes: u64) -> u32 {
    u32::try_from(bytes.div_ceil(1024)).unwrap_or(u32::MAX)
}

/// A place in the render queue, given back when dropped.
#[derive(Debug)]
struct Admission(Arc<AtomicUsize>);

impl Drop for Admission {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The router with every route, fallback and the request log.
pub fn app(state: AppState) -> Router {
    Router::new()
        .route("/", get(routes::playground))
        .route("/v1/render", post(routes::render).get(routes::render_get))
        .route("/v1/geometry", get(routes::geometry))
        .route("/healthz", get(routes::healthz))
        .route("/metrics", get(routes::metrics))
        .route("/v1/openapi.json", get(routes::openapi))
        .route("/v1/schema/request.json", get(routes::request_schema))
        .fallback(routes::not_found)
        .method_not_allowed_fallback(routes::method_not_allowed)
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            routes::log_request,
        ))
        .with_state(state)
}

/// Serves on an already bound listener until `shutdown` resolves, then stops
/// accepting and lets in-flight requests finish.
///
/// Served with hyper's own connection builder rather than `axum::serve`,
/// which hides the knobs a slow client needs: each socket keeps the header
/// and idle timers apart (`timers::Timed`: headers complete within
/// `--header-timeout-ms` of a request's first byte, the next request started
/// within `--idle-timeout-ms` of an answer), and at most `--max-connections`
/// are served at once (past it the accept loop waits, and new connections
/// wait in the kernel's backlog).
pub async fn run(
    listener: TcpListener,
    config: &ServeConfig,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
    use hyper_util::server::conn::auto::Builder;
    use hyper_util::server::graceful::GracefulShutdown;
    use hyper_util::service::TowerToHyperService;

    let app = app(AppState::new(config));
    let graceful = GracefulShutdown::new();
    let connections = Arc::new(Semaphore::new(config.max_connections.max(1)));
    let (header_timeout, idle_timeout) = (config.header_timeout(), config.idle_timeout());
    tokio::pin!(shutdown);
    loop {
        let permit = tokio::select! {
            permit = connections.clone().acquire_owned() => match permit {
                Ok(permit) => permit,
                Err(_) => break,
            },
            () = &mut shutdown => break,
        };
        let stream = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => stream,
                Err(e) => {
                    // Out of file descriptors and the like: back off, keep serving.
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let mut builder = Builder::new(TokioExecutor::new());
        // hyper's own header timer (30 s by default once a timer is set)
        // would also end idle connections: `Timed` keeps both clocks.
        builder
            .http1()
            .timer(TokioTimer::new())
            .header_read_timeout(None);
        let service = TowerToHyperService::new(app.clone());
        let stream = timers::Timed::new(stream, header_timeout, idle_timeout);
        let connection = builder
            .serve_connection_with_upgrades(TokioIo::new(stream), service)
            .into_owned();
        let connection = graceful.watch(connection);
        tokio::spawn(async move {
            // The permit is the connection's place: given back when it closes.
            let _permit = permit;
            let _ = connection.await;
        });
    }
    drop(listener);
    graceful.shutdown().await;
    Ok(())
}

/// Binds `addr` with the service's listen backlog ([`crate::config::LISTEN_BACKLOG`]).
pub fn bind(addr: std::net::SocketAddr) -> std::io::Result<TcpListener> {
    let socket = if addr.is_ipv4() {
        tokio::net::TcpSocket::new_v4()?
    } else {
        tokio::net::TcpSocket::new_v6()?
    };
    socket.set_reuseaddr(true)?;
    socket.bind(addr)?;
    socket.listen(crate::config::LISTEN_BACKLOG)
}

/// Binds `config.addr` and serves until SIGINT or SIGTERM.
pub async fn serve(config: ServeConfig) -> anyhow::Result<()> {
    use anyhow::Context;
    let listener = bind(config.addr).with_context(|| format!("binding {}", config.addr))?;
    tracing::info!(addr = %listener.local_addr()?, "swatch listening");
    run(listener, &config, shutdown_signal()).await?;
    tracing::info!("swatch stopped");
    Ok(())
}

/// The service as a process runs it: logging set up, an async runtime of
/// `config.io_threads()` threads, [`serve`] on it until SIGINT or SIGTERM.
pub fn serve_blocking(config: ServeConfig) -> anyhow::Result<()> {
    use anyhow::Context;
    init_tracing(config.log_format);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(config.io_threads())
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(serve(config))
}

/// Resolves on Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = terminate => {},
    }
    tracing::info!("shutdown signal received: finishing in-flight requests");
}

/// Logs to stderr, filtered by `RUST_LOG` (default `info`), as text (colours
/// only on a terminal, so files, pipes and container logs get plain text) or
/// as JSON lines with the current span's fields (the request id) on each.
pub fn init_tracing(format: crate::config::LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    let _ = match format {
        crate::config::LogFormat::Text => builder
            .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
            .try_init(),
        crate::config::LogFormat::Json => builder
            .json()
            .with_current_span(true)
            .with_span_list(false)
            .try_init(),
    };
}
