//! Route handlers and the request log.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use axum::body::{Body, Bytes};
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode, Uri};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Json;
use sha2::{Digest, Sha256};

use super::error::AppError;
use super::negotiate;
use super::AppState;
use crate::job::{self, JobError};
use crate::render::RenderOptions;
use crate::scene::{self, Format, Preset, Scene};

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

/// One log line per request: method, path, status, pixels, render and encode ms.
pub(super) async fn log_request(request: Request, next: Next) -> Response {
    let method = request.method().clone();
    let path = request.uri().path().to_owned();
    let start = Instant::now();
    let response = next.run(request).await;
    let status = response.status().as_u16();
    let total_ms = start.elapsed().as_secs_f64() * 1e3;
    match response.extensions().get::<RenderStats>() {
        Some(s) => tracing::info!(
            %method, path, status, pixels = s.pixels,
            render_ms = format!("{:.2}", s.render_ms), encode_ms = format!("{:.2}", s.encode_ms),
            total_ms = format!("{total_ms:.2}"), "request"
        ),
        None => {
            tracing::info!(%method, path, status, total_ms = format!("{total_ms:.2}"), "request")
        }
    }
    response
}

pub(super) async fn healthz() -> Json<serde_json::Value> {
    Json(serde_json::json!({ "status": "ok" }))
}

/// The presets of the contract's section 2, with the floor height of each.
pub(super) async fn geometry() -> Json<serde_json::Value> {
    let describe = |p: Preset| match p {
        Preset::Sphere => "sphere of radius 1",
        Preset::Cube => "axis-aligned box [-0.8, 0.8]^3",
        Preset::Cylinder => "cylinder, axis y, radius 0.8, y in [-1, 1], flat caps",
        Preset::Torus => "torus, axis y, major radius 0.75, minor radius 0.25",
        Preset::Plane => "square x, y in [-1, 1] at z = 0, two-sided",
    };
    let presets: Vec<_> = Preset::ALL
        .iter()
        .map(|&p| serde_json::json!({ "name": p.name(), "definition": describe(p), "floor_y": p.y_min() }))
        .collect();
    Json(
        serde_json::json!({ "presets": presets, "units": "world units, right-handed, y up, centred at the origin" }),
    )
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

/// A strong validator: the same canonical request (validated scene, resolved
/// format, renderer version) always renders to the same bytes.
fn etag(scene: &Scene, format: Format) -> String {
    let canonical = format!(
        "swatch {}\n{format:?}\n{scene:?}",
        env!("CARGO_PKG_VERSION")
    );
    let digest = Sha256::digest(canonical.as_bytes());
    let hex: String = digest[..16].iter().map(|b| format!("{b:02x}")).collect();
    format!("\"{hex}\"")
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
    let body = read_body(&headers, body, state.max_body_bytes).await?;
    let scene = scene::parse_with_limits(&body, &state.limits)?;
    let accept = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok());
    let format = negotiate::choose(scene.output.format, accept).map_err(AppError::NotAcceptable)?;
    let tag = etag(&scene, format);
    let etag_value = HeaderValue::from_str(&tag).map_err(|e| AppError::Internal(e.into()))?;
    if if_none_match(&headers, &tag) {
        return Ok((StatusCode::NOT_MODIFIED, [(header::ETAG, etag_value)]).into_response());
    }

    let admission = state.admit().ok_or(AppError::Busy)?;
    let deadline = tokio::time::Instant::now() + state.timeout;
    let cancel = Arc::new(AtomicBool::new(false));
    // If the client goes away, axum drops this future: the guard then stops the
    // render too, instead of letting it finish for nobody.
    let _stop_if_abandoned = CancelOnDrop(cancel.clone());
    let pixels = u64::from(scene.width) * u64::from(scene.height);
    let work = {
        let cancel = cancel.clone();
        let slots = state.slots.clone();
        async move {
            let permit = slots
                .acquire_owned()
                .await
                .map_err(|e| AppError::Internal(e.into()))?;
            let span = tracing::Span::current();
            let task = tokio::task::spawn_blocking(move || {
                let _in_span = span.enter();
                // Both are held until the render really stops, timed out or not,
                // so abandoned renders still count against the queue.
                let (_permit, _admission) = (permit, admission);
                let options = RenderOptions {
                    cancel: Some(&cancel),
                    ..RenderOptions::default()
                };
                job::run(&scene, format, &options)
            });
            task.await.map_err(|e| AppError::Internal(e.into()))
        }
    };
    let rendered = match tokio::time::timeout_at(deadline, work).await {
        Ok(result) => result?,
        Err(_elapsed) => {
            cancel.store(true, Ordering::Relaxed);
            return Err(AppError::Timeout {
                ms: state.timeout.as_millis() as u64,
            });
        }
    };
    let rendered = match rendered {
        Ok(r) => r,
        Err(JobError::Cancelled(_)) => {
            return Err(AppError::Timeout {
                ms: state.timeout.as_millis() as u64,
            })
        }
        Err(e @ JobError::Encode(_)) => return Err(AppError::Internal(e.into())),
    };
    let stats = RenderStats {
        pixels,
        render_ms: rendered.render_time.as_secs_f64() * 1e3,
        encode_ms: rendered.encode_time.as_secs_f64() * 1e3,
    };
    let timing = format!(
        "render;dur={:.3}, encode;dur={:.3}",
        stats.render_ms, stats.encode_ms
    );
    let mut response = (
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(rendered.content_type),
            ),
            (header::ETAG, etag_value),
        ],
        rendered.bytes,
    )
        .into_response();
    if let Ok(v) = HeaderValue::from_str(&timing) {
        response.headers_mut().insert("server-timing", v);
    }
    response.extensions_mut().insert(stats);
    Ok(response)
}
