//! The HTTP service: a thin axum layer over [`crate::job`].
//!
//! This is the only module that names axum, tokio, tower or http. Rendering runs
//! on rayon's pool behind a semaphore (one slot per core by default), never on
//! the async workers, so `/healthz` answers while renders run. Admission is
//! bounded: past `concurrency + queue_depth` requests in flight, a render request
//! is answered 503 at once rather than queued without bound.

mod access;
mod answer;
mod error;
mod jobs;
mod meta;
mod metrics;
mod negotiate;
mod openapi;
mod presets;
mod timers;

use std::future::Future;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use axum::routing::{get, post};
use axum::Router;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;

pub use access::{read_keys_file, sign_url, Access, KeysError, Refusal, SignError};
pub use error::AppError;
pub use openapi::{document as openapi_document, request_json_schema};
pub use presets::{Preset, PresetError, Presets};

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
    /// The keys the render routes (and private presets) need.
    access: Arc<Access>,
    /// `--presets`, read at start-up.
    presets: Arc<Presets>,
    /// `--presets-private`: presets need a key too.
    presets_private: bool,
    /// `--admin-addr` is set: health and metrics are served there only.
    admin_apart: bool,
}

/// Why the service could not start with its configuration.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The API keys file.
    #[error(transparent)]
    Keys(#[from] KeysError),
    /// A preset file.
    #[error(transparent)]
    Presets(#[from] PresetError),
}

impl AppState {
    /// State for `config`: its keys and presets read and checked.
    pub fn new(config: &ServeConfig) -> Result<Self, StartError> {
        let concurrency = config.concurrency();
        let budget = config.memory_budget().min(MAX_BUDGET);
        let limits = config.limits();
        let presets = match &config.presets {
            Some(dir) => presets::load(dir, &limits, budget)?,
            None => Presets::new(),
        };
        Ok(AppState {
            limits,
            max_body_bytes: config.max_body_bytes,
            slots: Arc::new(Semaphore::new(concurrency)),
            concurrency,
            admitted: Arc::new(AtomicUsize::new(0)),
            capacity: concurrency + config.queue_depth,
            timeout: config.timeout(),
            metrics: metrics::Metrics::new(),
            memory: Arc::new(Semaphore::new(kib(budget) as usize)),
            memory_budget: budget,
            access: Arc::new(Access::new(config)?),
            presets: Arc::new(presets),
            presets_private: config.presets_private,
            admin_apart: config.admin_addr.is_some(),
        })
    }

    /// Whether the render queue has room for one more request.
    fn has_room(&self) -> bool {
        self.admitted.load(Ordering::Relaxed) < self.capacity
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

/// The public router: every route (health and metrics too, unless
/// `--admin-addr` serves them), the key check on the keyed ones, the
/// fallbacks, the request log and the headers every answer carries.
pub fn app(state: AppState) -> Router {
    // The key check of contract 7.5, on the keyed routes only.
    let require_key = || axum::middleware::from_fn_with_state(state.clone(), meta::require_key);
    let keyed = Router::new()
        .route(
            "/v1/render",
            post(jobs::post::<jobs::Render>).get(jobs::get::<jobs::Render>),
        )
        .route(
            "/v1/sheet",
            post(jobs::post::<jobs::Sheet>).get(jobs::get::<jobs::Sheet>),
        )
        .route(
            "/v1/compare",
            post(jobs::post::<jobs::Compare>).get(jobs::get::<jobs::Compare>),
        )
        .route_layer(require_key());
    let mut presets = Router::new()
        .route("/v1/presets", get(meta::presets))
        .route("/v1/presets/{name}", get(meta::preset));
    if state.presets_private {
        presets = presets.route_layer(require_key());
    }
    let mut router = Router::new()
        .route("/", get(meta::playground))
        .route("/playground.js", get(meta::playground_script))
        .route("/playground.css", get(meta::playground_style))
        .route("/v1/geometry", get(meta::geometry))
        .route("/v1/rigs", get(meta::rigs))
        .route("/v1/openapi.json", get(meta::openapi))
        .route("/v1/schema/request.json", get(meta::request_schema))
        .merge(keyed)
        .merge(presets);
    if !state.admin_apart {
        router = router.merge(admin_routes());
    }
    finish(router, state)
}

/// The admin router (`--admin-addr`): health, readiness and metrics only.
pub fn admin_app(state: AppState) -> Router {
    finish(admin_routes(), state)
}

fn admin_routes() -> Router<AppState> {
    Router::new()
        .route("/healthz", get(meta::healthz))
        .route("/readyz", get(meta::readyz))
        .route("/metrics", get(meta::metrics))
}

/// The fallbacks, the request log and the common headers around `router`.
fn finish(router: Router<AppState>, state: AppState) -> Router {
    use axum::http::{header, HeaderValue};
    use tower_http::set_header::SetResponseHeaderLayer;
    router
        .fallback(meta::not_found)
        .method_not_allowed_fallback(meta::method_not_allowed)
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            meta::log_request,
        ))
        // Every answer: no content sniffing (an error's JSON is never run
        // as a script), and no referrer leaves a page of ours (a signed URL
        // in it would).
        .layer(SetResponseHeaderLayer::overriding(
            header::X_CONTENT_TYPE_OPTIONS,
            HeaderValue::from_static("nosniff"),
        ))
        .layer(SetResponseHeaderLayer::overriding(
            header::REFERRER_POLICY,
            HeaderValue::from_static("no-referrer"),
        ))
        .with_state(state)
}

/// The sockets the service serves: the public one, and the admin one when
/// `--admin-addr` is set.
#[derive(Debug)]
pub struct Listeners {
    /// Every route but the admin ones when `admin` is set.
    pub public: TcpListener,
    /// `/healthz`, `/readyz` and `/metrics`.
    pub admin: Option<TcpListener>,
}

impl From<TcpListener> for Listeners {
    fn from(public: TcpListener) -> Self {
        Listeners {
            public,
            admin: None,
        }
    }
}

/// Serves on already bound listeners until `shutdown` resolves, then stops
/// accepting and lets in-flight requests finish. Fails before serving when
/// the configuration's keys file or presets cannot be read.
///
/// Served with hyper's own connection builder rather than `axum::serve`,
/// which hides the knobs a slow client needs: each socket keeps the header
/// and idle timers apart (`timers::Timed`: headers complete within
/// `--header-timeout-ms` of a request's first byte, the next request started
/// within `--idle-timeout-ms` of an answer), and at most `--max-connections`
/// are served at once (past it the accept loop waits, and new connections
/// wait in the kernel's backlog). The admin listener has its own loop and
/// its own limit (`--admin-max-connections`), so a public listener full of
/// idle clients does not delay a health check.
pub async fn run(
    listeners: impl Into<Listeners>,
    config: &ServeConfig,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), StartError> {
    let listeners = listeners.into();
    let state = AppState::new(config)?;
    #[cfg(unix)]
    if config.api_keys_file.is_some() {
        reload_keys_on_sighup(state.access.clone())?;
    }
    let (stop, stopped) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        shutdown.await;
        let _ = stop.send(true);
    });
    let graceful = hyper_util::server::graceful::GracefulShutdown::new();
    let timers = (config.header_timeout(), config.idle_timeout());
    let public = accept_loop(
        listeners.public,
        app(state.clone()),
        config.max_connections,
        timers,
        &graceful,
        stopped.clone(),
    );
    let admin = async {
        if let Some(listener) = listeners.admin {
            let app = admin_app(state.clone());
            let limit = config.admin_max_connections;
            accept_loop(listener, app, limit, timers, &graceful, stopped.clone()).await;
        }
    };
    tokio::join!(public, admin);
    graceful.shutdown().await;
    Ok(())
}

/// Re-reads the API keys file on every SIGHUP; connections stay open, and a
/// file that cannot be read leaves the keys as they were.
#[cfg(unix)]
fn reload_keys_on_sighup(access: Arc<Access>) -> Result<(), StartError> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut hangups = signal(SignalKind::hangup()).map_err(|source| {
        StartError::Keys(KeysError::Read {
            path: "(SIGHUP handler)".into(),
            source,
        })
    })?;
    tokio::spawn(async move {
        while hangups.recv().await.is_some() {
            match access.reload() {
                Ok(keys) => tracing::info!(keys, "SIGHUP: API keys re-read"),
                Err(e) => {
                    tracing::error!(error = %e, "SIGHUP: API keys not re-read, the old ones stay")
                }
            }
        }
    });
    Ok(())
}

/// Accepts and serves connections on `listener`, at most `limit` at once,
/// until `stopped` turns true.
async fn accept_loop(
    listener: TcpListener,
    app: Router,
    limit: usize,
    (header_timeout, idle_timeout): (Duration, Duration),
    graceful: &hyper_util::server::graceful::GracefulShutdown,
    mut stopped: tokio::sync::watch::Receiver<bool>,
) {
    use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
    use hyper_util::server::conn::auto::Builder;
    use hyper_util::service::TowerToHyperService;

    let connections = Arc::new(Semaphore::new(limit.max(1)));
    // The sender sends `true` once, then is dropped: any change is the stop.
    let shutdown = async move {
        let _ = stopped.changed().await;
    };
    tokio::pin!(shutdown);
    loop {
        let permit = tokio::select! {
            permit = connections.clone().acquire_owned() => match permit {
                Ok(permit) => permit,
                Err(_) => break,
            },
            _ = &mut shutdown => break,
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
            _ = &mut shutdown => break,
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

/// Binds `config.addr` (and `--admin-addr`) and serves until SIGINT or SIGTERM.
pub async fn serve(config: ServeConfig) -> anyhow::Result<()> {
    use anyhow::Context;
    let public = bind(config.addr).with_context(|| format!("binding {}", config.addr))?;
    let admin = match config.admin_addr {
        Some(addr) => Some(bind(addr).with_context(|| format!("binding --admin-addr {addr}"))?),
        None => None,
    };
    let admin_addr = admin.as_ref().map(TcpListener::local_addr).transpose()?;
    tracing::info!(
        addr = %public.local_addr()?,
        admin_addr = admin_addr.map(tracing::field::display),
        "swatch listening"
    );
    run(Listeners { public, admin }, &config, shutdown_signal()).await?;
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
