//! The routes around the renders: the request log, metrics, health and
//! readiness, the playground's files, the OpenAPI document and JSON Schema,
//! presets, geometry and rigs, and the fallbacks.

use std::time::Instant;

use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode, Uri};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::answer::{on_render_pool, RenderStats};
use super::error::AppError;
use super::jobs::{cacheable, respond, Render};
use super::metrics::RequestLabels;
use super::AppState;
use crate::scene;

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
    let response = respond::<Render>(&state, &headers, &preset.body, deadline).await?;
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
