//! Route handlers and the request log.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use axum::body::{Body, Bytes};
use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode, Uri};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::error::AppError;
use super::metrics::{GaugeGuard, RenderLabels, RequestLabels};
use super::negotiate;
use super::AppState;
use crate::job;
use crate::scene;

/// Sets the render's cancel flag when dropped (harmless once it has finished).
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// What a render cost, attached to the response for the request log.
#[derive(Clone, Copy, Debug)]
struct RenderStats {
    pixels: u64,
    render_ms: f64,
    encode_ms: f64,
}

/// The longest `x-request-id` taken from a client; a longer or non-printable
/// one is replaced by a fresh id (it goes into every log line).
const MAX_REQUEST_ID: usize = 128;

/// The request's `x-request-id` if the client (or a proxy in front) sent a
/// usable one, else a fresh UUID.
fn request_id(headers: &HeaderMap) -> HeaderValue {
    headers
        .get(REQUEST_ID)
        .filter(|v| {
            let b = v.as_bytes();
            !b.is_empty() && b.len() <= MAX_REQUEST_ID && b.iter().all(|c| c.is_ascii_graphic())
        })
        .cloned()
        .unwrap_or_else(|| {
            HeaderValue::from_str(&uuid::Uuid::new_v4().to_string())
                .unwrap_or_else(|_| HeaderValue::from_static("unknown"))
        })
}

/// The request id header.
const REQUEST_ID: &str = "x-request-id";

/// Per request: a span carrying its id (so every log line of the request,
/// the render thread's included, names it), the id echoed in the response,
/// one log line at the end (method, path, status, pixels, render and encode
/// ms), and the request counted in `/metrics` by route template and status.
pub(super) async fn log_request(
    State(state): State<AppState>,
    request: Request,
    next: Next,
) -> Response {
    use tracing::Instrument;
    let method = request.method().clone();
    let path = request.uri().path().to_owned();
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or("unmatched", |m| m.as_str())
        .to_owned();
    let id = request_id(request.headers());
    let span = tracing::info_span!("request", id = id.to_str().unwrap_or_default());
    let start = Instant::now();
    let mut response = next.run(request).instrument(span.clone()).await;
    let status = response.status().as_u16();
    let total_ms = start.elapsed().as_secs_f64() * 1e3;
    span.in_scope(|| match response.extensions().get::<RenderStats>() {
        Some(s) => tracing::info!(
            %method, path, status, pixels = s.pixels,
            render_ms = format!("{:.2}", s.render_ms), encode_ms = format!("{:.2}", s.encode_ms),
            total_ms = format!("{total_ms:.2}"), "request"
        ),
        None => {
            tracing::info!(%method, path, status, total_ms = format!("{total_ms:.2}"), "request")
        }
    });
    state
        .metrics
        .requests
        .get_or_create(&RequestLabels { route, status })
        .inc();
    response.headers_mut().insert(REQUEST_ID, id);
    response
}

/// `GET /metrics`: the Prometheus (OpenMetrics) text exposition. Like
/// `/healthz` it never waits for a render slot.
pub(super) async fn metrics(State(state): State<AppState>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/openmetrics-text; version=1.0.0; charset=utf-8"),
        )],
        state.metrics.encode(),
    )
        .into_response()
}

/// The playground page (contract 6.5), its script and its style, embedded
/// at compile time: three files, so that the page's content security policy
/// can allow only this service's own script and style (no inline code).
const PLAYGROUND: &str = include_str!("playground/index.html");
const PLAYGROUND_SCRIPT: &str = include_str!("playground/playground.js");
const PLAYGROUND_STYLE: &str = include_str!("playground/playground.css");

/// The playground's content security policy: its script, style and
/// connections are this service's only (no other host, no CDN, nothing
/// inline), and its images this service's or the previews it fetched (as
/// `blob:` URLs of its own, which it may also read back).
const PLAYGROUND_POLICY: &str = "default-src 'none'; script-src 'self'; style-src 'self'; \
     connect-src 'self' blob:; img-src 'self' blob: data:; base-uri 'none'; form-action 'none'; \
     frame-ancestors 'none'";

/// `GET /`: the playground.
pub(super) async fn playground() -> Response {
    (
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static("text/html; charset=utf-8"),
            ),
            (
                header::CONTENT_SECURITY_POLICY,
                HeaderValue::from_static(PLAYGROUND_POLICY),
            ),
        ],
        PLAYGROUND,
    )
        .into_response()
}

/// `GET /playground.js`.
pub(super) async fn playground_script() -> Response {
    let media = HeaderValue::from_static("text/javascript; charset=utf-8");
    ([(header::CONTENT_TYPE, media)], PLAYGROUND_SCRIPT).into_response()
}

/// `GET /playground.css`.
pub(super) async fn playground_style() -> Response {
    let media = HeaderValue::from_static("text/css; charset=utf-8");
    ([(header::CONTENT_TYPE, media)], PLAYGROUND_STYLE).into_response()
}

/// The key check of contract 7.5 in front of a keyed route: the request goes
/// on, or is answered 401 (no or a wrong key) or 403 (a GET whose signature
/// is missing, wrong or expired) before its body is read.
pub(super) async fn require_key(
    State(state): State<AppState>,
    request: Request,
    next: Next,
) -> Response {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let verdict = state.access.admit(
        request.method(),
        request.headers(),
        request.uri().query(),
        now,
    );
    match verdict {
        Ok(()) => next.run(request).await,
        Err(refusal) => AppError::Refused(refusal).into_response(),
    }
}

/// `GET /v1/openapi.json`.
pub(super) async fn openapi(State(state): State<AppState>) -> Json<serde_json::Value> {
    let mut document = super::openapi::document(&state.limits);
    super::openapi::name_presets(&mut document, state.presets.keys());
    Json(document)
}

/// `GET /v1/schema/request.json`.
pub(super) async fn request_schema(State(state): State<AppState>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/schema+json"),
        )],
        Json(super::openapi::request_json_schema(&state.limits)),
    )
        .into_response()
}

/// `GET /healthz`: the process serves (liveness).
pub(super) async fn healthz() -> Json<serde_json::Value> {
    Json(serde_json::json!({ "status": "ok" }))
}

/// How long `/readyz` waits for the render pool to run a no-op job.
const READY_WAIT: std::time::Duration = std::time::Duration::from_secs(1);

/// `GET /readyz`: 200 when the service takes renders: the render pool runs
/// a job (its threads are alive and not all held past [`READY_WAIT`]) and the
/// queue has room; the presets were loaded before the first request. Else
/// 503, so that a balancer sends the work elsewhere.
pub(super) async fn readyz(State(state): State<AppState>) -> Response {
    let pool = tokio::time::timeout(READY_WAIT, on_render_pool(|| ()))
        .await
        .is_ok_and(|ran| ran.is_ok());
    let room = state.has_room();
    let ready = pool && room;
    let body = serde_json::json!({
        "status": if ready { "ready" } else { "not ready" },
        "render_pool": if pool { "runs jobs" } else { "did not run a job within 1 s" },
        "queue": if room { "has room" } else { "full" },
        "presets": state.presets.len(),
    });
    let status = if ready {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    (status, Json(body)).into_response()
}

/// `GET /v1/presets`: every preset's name, URL and request.
pub(super) async fn presets(State(state): State<AppState>) -> Json<serde_json::Value> {
    let list: Vec<serde_json::Value> = state
        .presets
        .iter()
        .map(|(name, preset)| {
            serde_json::json!({
                "name": name,
                "url": format!("/v1/presets/{name}"),
                "request": preset.request,
            })
        })
        .collect();
    Json(serde_json::json!({ "presets": list }))
}

/// How a cache may keep a preset's answer: a year, never revalidated while
/// fresh (a preset's request is fixed while the service runs; the ETag names
/// the request and the renderer's version).
const PRESET_CACHE_CONTROL: &str = "public, max-age=31536000, immutable";

/// `GET /v1/presets/NAME`: the POST of the preset's file (same bytes, ETag,
/// Accept handling), cacheable for a year.
pub(super) async fn preset(
    State(state): State<AppState>,
    axum::extract::Path(name): axum::extract::Path<String>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let deadline = tokio::time::Instant::now() + state.timeout;
    let preset = state
        .presets
        .get(&name)
        .ok_or_else(|| AppError::NoPreset(name.clone()))?;
    let response = render_request(&state, &headers, &preset.body, deadline).await?;
    Ok(cacheable(response, PRESET_CACHE_CONTROL))
}

/// The presets of the contract's section 2, with the floor height of each.
pub(super) async fn geometry() -> Json<serde_json::Value> {
    Json(scene::presets_json())
}

/// The lighting rigs of contract 7.2, each with its lights as request JSON.
pub(super) async fn rigs() -> Json<serde_json::Value> {
    Json(scene::rigs_json())
}

pub(super) async fn not_found(uri: Uri) -> AppError {
    AppError::NotFound(uri.path().to_owned())
}

pub(super) async fn method_not_allowed(method: Method) -> AppError {
    AppError::MethodNotAllowed(method.to_string())
}

fn require_json(headers: &HeaderMap) -> Result<(), AppError> {
    let content_type = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok());
    let essence = content_type.map(|c| {
        c.split(';')
            .next()
            .unwrap_or("")
            .trim()
            .to_ascii_lowercase()
    });
    if essence.as_deref() == Some("application/json") {
        return Ok(());
    }
    Err(AppError::UnsupportedMediaType(format!(
        "the body must be sent as Content-Type: application/json (got {}); with curl: -H 'Content-Type: application/json' --data-binary @request.json",
        content_type.unwrap_or("none")
    )))
}

/// The body, by `deadline`: one trickled past it is a 408, and the request
/// never reaches the render queue.
async fn read_body_by(
    headers: &HeaderMap,
    body: Body,
    state: &AppState,
    deadline: tokio::time::Instant,
) -> Result<Bytes, AppError> {
    let ms = state.timeout.as_millis() as u64;
    tokio::time::timeout_at(deadline, read_body(headers, body, state.max_body_bytes))
        .await
        .map_err(|_| AppError::BodyTimeout { ms })?
}

async fn read_body(headers: &HeaderMap, body: Body, limit: usize) -> Result<Bytes, AppError> {
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(AppError::BodyTooLarge { limit });
    }
    axum::body::to_bytes(body, limit).await.map_err(|e| {
        let over = std::error::Error::source(&e)
            .is_some_and(|s| s.is::<http_body_util::LengthLimitError>());
        if over {
            AppError::BodyTooLarge { limit }
        } else {
            AppError::BadBody(e.to_string())
        }
    })
}

fn if_none_match(headers: &HeaderMap, tag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(|t| t.trim())
        // If-None-Match compares weakly (RFC 9110 §13.1.2).
        .any(|t| t == "*" || t.strip_prefix("W/").unwrap_or(t) == tag)
}

pub(super) async fn render(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Body,
) -> Result<Response, AppError> {
    require_json(&headers)?;
    // The request's time limit starts now, with its headers complete.
    let deadline = tokio::time::Instant::now() + state.timeout;
    let body = read_body_by(&headers, body, &state, deadline).await?;
    render_request(&state, &headers, &body, deadline).await
}

/// The longest URL `GET /v1/render` takes, bytes: a preview scene is a few
/// hundred bytes URL-encoded; past this, clients and caches start to differ
/// in what they pass on, and the POST takes any body up to `--max-body-bytes`.
pub const MAX_URI_BYTES: usize = 16 * 1024;

/// How a cache may keep a `GET /v1/render` answer: a day (the same URL
/// renders to the same bytes for as long as the renderer's version holds,
/// and the ETag names the version).
const GET_CACHE_CONTROL: &str = "public, max-age=86400";

/// `GET /v1/render?scene=<URL-encoded request JSON>` (contract 6.5): the POST
/// of that body, cacheable by URL.
pub(super) async fn render_get(
    State(state): State<AppState>,
    headers: HeaderMap,
    uri: Uri,
) -> Result<Response, AppError> {
    let deadline = tokio::time::Instant::now() + state.timeout;
    let scene = url_body(&uri, "scene", "/v1/render")?;
    let response = render_request(&state, &headers, scene.as_bytes(), deadline).await?;
    Ok(cacheable(response, GET_CACHE_CONTROL))
}

/// A GET render's answer as a shared cache may keep it: `cache_control`,
/// and `Vary: accept`, since without `output.format` the answer depends on
/// Accept and a cache must key on it too.
fn cacheable(mut response: Response, cache_control: &'static str) -> Response {
    let headers = response.headers_mut();
    headers.insert(
        header::CACHE_CONTROL,
        HeaderValue::from_static(cache_control),
    );
    headers.insert(header::VARY, HeaderValue::from_static("accept"));
    response
}

/// The request JSON a GET carries in its `name` parameter: 414 past
/// [`MAX_URI_BYTES`], 400 without exactly one.
fn url_body(uri: &Uri, name: &str, route: &str) -> Result<String, AppError> {
    let length = uri.path_and_query().map_or(0, |p| p.as_str().len());
    if length > MAX_URI_BYTES {
        return Err(AppError::UriTooLong {
            limit: MAX_URI_BYTES,
        });
    }
    query_parameter(uri.query().unwrap_or(""), name, route)
}

/// The one `name` parameter of a query string, decoded (`+` and `%20` are
/// both a space, as browsers and `URLSearchParams` write them); other
/// parameters (a cache-buster) are ignored.
fn query_parameter(query: &str, name: &str, route: &str) -> Result<String, AppError> {
    let mut values = form_urlencoded::parse(query.as_bytes())
        .filter(|(n, _)| n == name)
        .map(|(_, value)| value.into_owned());
    let usage = format!("GET {route} takes the request JSON, URL-encoded, as ?{name}=...");
    match (values.next(), values.next()) {
        (Some(value), None) => Ok(value),
        (None, _) => Err(AppError::BadQuery(format!("no {name} parameter: {usage}"))),
        (Some(_), Some(_)) => Err(AppError::BadQuery(format!(
            "more than one {name} parameter: {usage}"
        ))),
    }
}

/// A request body, read: validation, negotiation, the ETag and 304, the render.
async fn render_request(
    state: &AppState,
    headers: &HeaderMap,
    body: &[u8],
    deadline: tokio::time::Instant,
) -> Result<Response, AppError> {
    let scene = scene::parse_with_limits(body, &state.limits)?;
    let accept = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok());
    let encoding = negotiate::encoding(&scene.output, accept).map_err(AppError::NotAcceptable)?;
    scene.check_encoding(&encoding)?;
    let answer = Answer {
        tag: job::request_hash(&scene, &encoding),
        estimate: job::estimated_peak_bytes(&scene, &encoding),
        pixels: u64::from(scene.width) * u64::from(scene.height) * u64::from(scene.images()),
        format: encoding.format().name(),
        route: "/v1/render",
        layout: None,
    };
    answer
        .send(state, headers, deadline, move |options| {
            job::run(&scene, &encoding, options)
        })
        .await
}

/// `POST /v1/sheet` (contract 7.3): a contact sheet of the body's cells.
pub(super) async fn sheet(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Body,
) -> Result<Response, AppError> {
    require_json(&headers)?;
    let deadline = tokio::time::Instant::now() + state.timeout;
    let body = read_body_by(&headers, body, &state, deadline).await?;
    sheet_request(&state, &headers, &body, deadline).await
}

/// `GET /v1/sheet?sheet=<URL-encoded sheet JSON>`: the POST of that body,
/// cacheable by URL.
pub(super) async fn sheet_get(
    State(state): State<AppState>,
    headers: HeaderMap,
    uri: Uri,
) -> Result<Response, AppError> {
    let deadline = tokio::time::Instant::now() + state.timeout;
    let body = url_body(&uri, "sheet", "/v1/sheet")?;
    let response = sheet_request(&state, &headers, body.as_bytes(), deadline).await?;
    Ok(cacheable(response, GET_CACHE_CONTROL))
}

/// A sheet's body, read: as [`render_request`], with the first cell's
/// output negotiated for every cell and a `Sheet-Layout` header.
async fn sheet_request(
    state: &AppState,
    headers: &HeaderMap,
    body: &[u8],
    deadline: tokio::time::Instant,
) -> Result<Response, AppError> {
    let sheet = scene::parse_sheet(body, &state.limits)?;
    let accept = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok());
    let encoding =
        negotiate::encoding(&sheet.first().output, accept).map_err(AppError::NotAcceptable)?;
    let answer = Answer {
        tag: job::sheet_hash(&sheet, &encoding),
        estimate: job::estimated_sheet_peak_bytes(&sheet, &encoding),
        pixels: sheet.width() * sheet.height(),
        format: encoding.format().name(),
        route: "/v1/sheet",
        layout: Some(sheet.layout()),
    };
    answer
        .send(state, headers, deadline, move |options| {
            job::run_sheet(&sheet, &encoding, options)
        })
        .await
}

/// What an answer is, known before its render: its ETag, memory estimate,
/// size and labels.
struct Answer {
    /// The content hash (the ETag without quotes).
    tag: String,
    /// [`job::estimated_peak_bytes`] or the sheet's.
    estimate: u64,
    /// Pixels rendered (every frame's), for the request log.
    pixels: u64,
    /// `png` or `exr`.
    format: &'static str,
    /// The route template, for the render-time metric.
    route: &'static str,
    /// A sheet's `Sheet-Layout` header.
    layout: Option<String>,
}

impl Answer {
    /// 304 when the client has the tag (a strong validator: the same canonical
    /// request always renders to the same bytes); else the job's file with its
    /// headers (the ETag, Server-Timing, Sheet-Layout), timed in the metrics.
    async fn send(
        self,
        state: &AppState,
        headers: &HeaderMap,
        deadline: tokio::time::Instant,
        work: impl FnOnce(&job::Options) -> Result<job::Rendered, job::JobError> + Send + 'static,
    ) -> Result<Response, AppError> {
        let tag = HeaderValue::from_str(&format!("\"{}\"", self.tag))
            .map_err(|e| AppError::Internal(e.into()))?;
        let layout = self
            .layout
            .map(|l| HeaderValue::from_str(&l).map_err(|e| AppError::Internal(e.into())))
            .transpose()?;
        if if_none_match(headers, tag.to_str().unwrap_or_default()) {
            let mut response = (StatusCode::NOT_MODIFIED, [(header::ETAG, tag)]).into_response();
            if let Some(layout) = layout {
                response.headers_mut().insert(SHEET_LAYOUT, layout);
            }
            return Ok(response);
        }
        let (rendered, file) = run_job(state, self.estimate, work, deadline).await?;
        state
            .metrics
            .render_seconds
            .get_or_create(&RenderLabels {
                format: self.format.to_owned(),
                route: self.route.to_owned(),
            })
            .observe((rendered.render_time + rendered.encode_time).as_secs_f64());
        let stats = RenderStats {
            pixels: self.pixels,
            render_ms: rendered.render_time.as_secs_f64() * 1e3,
            encode_ms: rendered.encode_time.as_secs_f64() * 1e3,
        };
        let timing = format!(
            "render;dur={:.3}, encode;dur={:.3}",
            stats.render_ms, stats.encode_ms
        );
        let content_type = HeaderValue::from_static(rendered.content_type);
        let mut response = (
            [(header::CONTENT_TYPE, content_type), (header::ETAG, tag)],
            file,
        )
            .into_response();
        if let Ok(v) = HeaderValue::from_str(&timing) {
            response.headers_mut().insert("server-timing", v);
        }
        if let Some(layout) = layout {
            response.headers_mut().insert(SHEET_LAYOUT, layout);
        }
        response.extensions_mut().insert(stats);
        Ok(response)
    }
}

/// A sheet's layout header (contract 7.3).
const SHEET_LAYOUT: &str = "sheet-layout";

/// Runs the job on the render pool ([`on_render_pool`]) once the queue
/// admits it and a render slot is free, within the request's time limit
/// (503 past either). Gives the job's timings and its file, which keeps its
/// part of the memory reservation until the file's last byte is sent or the
/// client is gone (see [`HeldFile`]).
async fn run_job(
    state: &AppState,
    estimate: u64,
    work: impl FnOnce(&job::Options) -> Result<job::Rendered, job::JobError> + Send + 'static,
    deadline: tokio::time::Instant,
) -> Result<(job::Rendered, Bytes), AppError> {
    if estimate > state.memory_budget {
        return Err(AppError::OverMemory {
            estimate,
            budget: state.memory_budget,
        });
    }
    let Some(admission) = state.admit() else {
        state.metrics.shed.inc();
        return Err(AppError::Busy);
    };
    let metrics = state.metrics.clone();
    let memory = state.memory.clone();
    let reserved = i64::try_from(estimate).unwrap_or(i64::MAX);
    let cancel = Arc::new(AtomicBool::new(false));
    // Set when this future ends or is dropped (the client went away, or the
    // time limit passed): the render then stops instead of finishing for nobody.
    let _stop = CancelOnDrop(cancel.clone());
    let slots = state.slots.clone();
    let concurrency = state.concurrency;
    let work = async move {
        let waiting = GaugeGuard::add(&metrics.waiting, 1);
        // Memory first, then a slot: a slot is only taken by a render that
        // can start (the estimate fits the budget, checked above).
        let room = memory
            .acquire_many_owned(super::kib(estimate))
            .await
            .map_err(|e| AppError::Internal(e.into()))?;
        let reserved = GaugeGuard::add(&metrics.memory_reserved, reserved);
        let permit = Arc::clone(&slots)
            .acquire_owned()
            .await
            .map_err(|e| AppError::Internal(e.into()))?;
        drop(waiting);
        // Renders holding a slot now, this one included.
        let workers = job::pool_share(concurrency.saturating_sub(slots.available_permits()));
        let running = GaugeGuard::add(&metrics.in_flight, 1);
        let span = tracing::Span::current();
        let task = on_render_pool(move || {
            let _in_span = span.enter();
            // All are held until the render really stops, timed out or not,
            // so abandoned renders still count against the queue; the
            // memory comes back with the result, to be split below.
            let (_permit, _admission, _running) = (permit, admission, running);
            let options = job::Options {
                cancel: Some(&cancel),
                workers: Some(workers),
            };
            (work(&options), room, reserved)
        });
        let (rendered, room, reserved) = task.await?;
        let mut rendered = rendered?;
        let file = HeldFile::keep(std::mem::take(&mut rendered.bytes), room, &metrics);
        drop(reserved);
        Ok::<_, AppError>((rendered, Bytes::from_owner(file)))
    };
    let ms = Some(state.timeout.as_millis() as u64);
    tokio::time::timeout_at(deadline, work)
        .await
        .map_err(|_elapsed| AppError::Timeout { ms })?
}

/// Runs `work` on rayon's pool, whose workers render the rows anyway, and
/// gives its result to the awaiting task. Handing the job to a blocking
/// thread that then waits on the pool for every row cost two more thread
/// switches per request (a wake-up and a sleep on each side); here the
/// worker that takes the job renders its rows, and an idle worker steals
/// some. A panic comes back as an error, as a blocking task's would (in a
/// rayon job it would otherwise abort the process). When the task is
/// dropped, the job still runs to its end (its cancel flag stops a render
/// early) and its result is dropped.
async fn on_render_pool<T: Send + 'static>(
    work: impl FnOnce() -> T + Send + 'static,
) -> Result<T, AppError> {
    let (sender, result) = tokio::sync::oneshot::channel();
    rayon::spawn(move || {
        let _ = sender.send(std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)));
    });
    match result.await {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(panic)) => {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".to_owned());
            Err(AppError::Internal(anyhow::anyhow!(
                "the render stopped: {message}"
            )))
        }
        Err(_) => Err(AppError::Internal(anyhow::anyhow!(
            "the render pool dropped the job"
        ))),
    }
}

/// A rendered file and its share of the memory budget: the body's bytes are
/// this owner's, so the reservation ends exactly when the allocation is
/// freed (the body fully written, or dropped with its connection), not when
/// the render ends; a slow reader of a 268 MB EXR holds its 268 MB against
/// the budget for as long as it reads.
struct HeldFile {
    bytes: Vec<u8>,
    _memory: tokio::sync::OwnedSemaphorePermit,
    _gauge: GaugeGuard,
}

impl HeldFile {
    /// The file, keeping the KiB of its length out of the job's reservation
    /// `room` (at most the estimate, which counts it) until it is sent; the
    /// rest of the reservation is given back now.
    fn keep(
        bytes: Vec<u8>,
        mut room: tokio::sync::OwnedSemaphorePermit,
        metrics: &super::metrics::Metrics,
    ) -> HeldFile {
        let held = match room.split(super::kib(bytes.len() as u64) as usize) {
            Some(part) => {
                drop(room);
                part
            }
            // A file over its estimate (never seen; the tests bound it)
            // keeps the whole reservation.
            None => room,
        };
        let length = i64::try_from(bytes.len()).unwrap_or(i64::MAX);
        HeldFile {
            bytes,
            _memory: held,
            _gauge: GaugeGuard::add(&metrics.memory_reserved, length),
        }
    }
}

impl AsRef<[u8]> for HeldFile {
    fn as_ref(&self) -> &[u8] {
        &self.bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runtime() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .expect("runtime")
    }

    #[test]
    fn a_job_on_the_render_pool_gives_its_value() {
        let value = runtime().block_on(on_render_pool(|| {
            // Rows run on the same pool: a nested parallel loop from the job.
            use rayon::prelude::*;
            (0..1000u64).into_par_iter().sum::<u64>()
        }));
        assert_eq!(value.expect("ran"), 499_500);
    }

    #[test]
    fn a_job_that_panics_is_an_internal_error_not_an_abort() {
        let result = runtime().block_on(on_render_pool(|| -> u32 { panic!("row 7 went wrong") }));
        match result {
            Err(AppError::Internal(e)) => {
                assert!(e.to_string().contains("row 7 went wrong"), "{e}")
            }
            other => panic!("expected an internal error, got {:?}", other.map(|_| ())),
        }
        // And the pool still runs jobs.
        let again = runtime().block_on(on_render_pool(|| 5));
        assert_eq!(again.expect("ran"), 5);
    }

    #[test]
    fn a_dropped_waiter_leaves_the_job_to_finish() {
        let (done, finished) = std::sync::mpsc::channel();
        let rt = runtime();
        rt.block_on(async {
            let job = on_render_pool(move || {
                std::thread::sleep(std::time::Duration::from_millis(50));
                let _ = done.send(());
            });
            // The waiter gives up first (as a timed-out request's does).
            let _ = tokio::time::timeout(std::time::Duration::from_millis(1), job).await;
        });
        finished
            .recv_timeout(std::time::Duration::from_secs(20))
            .expect("the job ran to its end");
    }
}
