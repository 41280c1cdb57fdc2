//! The routes that render: `POST` and `GET` of `/v1/render` and
//! `/v1/sheet`, one generic pair that every [`JobRoute`] shares (the body
//! read or taken from the URL, then parsed, negotiated and answered through
//! [`Answer::send`]).

use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, Uri};
use axum::response::Response;

use super::answer::{Answer, Work};
use super::error::AppError;
use super::negotiate;
use super::AppState;
use crate::job;
use crate::scene;

/// A route whose answer is a rendered file.
pub(super) trait JobRoute {
    /// The route's path, for its errors and its render-time metric.
    const PATH: &'static str;
    /// The query parameter that carries the body of its GET.
    const PARAMETER: &'static str;
    /// The body, parsed against the service's limits, its output negotiated
    /// against `accept`: what the answer is and the work that makes it.
    fn prepare(
        state: &AppState,
        accept: Option<&str>,
        body: &[u8],
    ) -> Result<(Answer, Work), AppError>;
}

/// `POST`: the body, read by the request's deadline, answered.
pub(super) async fn post<R: JobRoute>(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Body,
) -> Result<Response, AppError> {
    require_json(&headers)?;
    // The request's time limit starts now, with its headers complete.
    let deadline = tokio::time::Instant::now() + state.timeout;
    let body = read_body_by(&headers, body, &state, deadline).await?;
    respond::<R>(&state, &headers, &body, deadline).await
}

/// `GET ?PARAMETER=<URL-encoded body>` (contract 6.5): the POST of that
/// body, cacheable by URL.
pub(super) async fn get<R: JobRoute>(
    State(state): State<AppState>,
    headers: HeaderMap,
    uri: Uri,
) -> Result<Response, AppError> {
    let deadline = tokio::time::Instant::now() + state.timeout;
    let body = url_body(&uri, R::PARAMETER, R::PATH)?;
    let response = respond::<R>(&state, &headers, body.as_bytes(), deadline).await?;
    Ok(cacheable(response, GET_CACHE_CONTROL))
}

/// A body, read: validation, negotiation, the ETag and 304, the render.
pub(super) async fn respond<R: JobRoute>(
    state: &AppState,
    headers: &HeaderMap,
    body: &[u8],
    deadline: tokio::time::Instant,
) -> Result<Response, AppError> {
    let accept = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok());
    let (answer, work) = R::prepare(state, accept, body)?;
    answer.send(state, headers, deadline, work).await
}

/// `/v1/render`: one scene.
pub(super) struct Render;

impl JobRoute for Render {
    const PATH: &'static str = "/v1/render";
    const PARAMETER: &'static str = "scene";

    fn prepare(
        state: &AppState,
        accept: Option<&str>,
        body: &[u8],
    ) -> Result<(Answer, Work), AppError> {
        let scene = scene::parse_with_limits(body, &state.limits)?;
        let encoding = negotiate::encoding(&scene.output, accept)?;
        let answer = Answer {
            tag: job::request_hash(&scene, &encoding),
            estimate: job::estimated_peak_bytes(&scene, &encoding),
            pixels: u64::from(scene.width) * u64::from(scene.height) * u64::from(scene.images()),
            format: encoding.format().name(),
            route: Self::PATH,
            layout: None,
        };
        Ok((
            answer,
            Box::new(move |options| job::run(&scene, &encoding, options)),
        ))
    }
}

/// `/v1/sheet` (contract 7.3): a contact sheet of the body's cells, the
/// first cell's output negotiated for every cell, with a `Sheet-Layout`.
pub(super) struct Sheet;

impl JobRoute for Sheet {
    const PATH: &'static str = "/v1/sheet";
    const PARAMETER: &'static str = "sheet";

    fn prepare(
        state: &AppState,
        accept: Option<&str>,
        body: &[u8],
    ) -> Result<(Answer, Work), AppError> {
        let sheet = scene::parse_sheet(body, &state.limits)?;
        let encoding = negotiate::encoding(&sheet.first().output, accept)?;
        let answer = Answer {
            tag: job::sheet_hash(&sheet, &encoding),
            estimate: job::estimated_sheet_peak_bytes(&sheet, &encoding),
            pixels: sheet.width() * sheet.height(),
            format: encoding.format().name(),
            route: Self::PATH,
            layout: Some(sheet.layout()),
        };
        Ok((
            answer,
            Box::new(move |options| job::run_sheet(&sheet, &encoding, options)),
        ))
    }
}

/// `/v1/compare` (contract 8.1): two render requests compared in Delta E,
/// answered with the summary (JSON) or the heat map (PNG, `Delta-E` header).
pub(super) struct Compare;

impl JobRoute for Compare {
    const PATH: &'static str = "/v1/compare";
    const PARAMETER: &'static str = "compare";

    fn prepare(
        state: &AppState,
        accept: Option<&str>,
        body: &[u8],
    ) -> Result<(Answer, Work), AppError> {
        let comparison = scene::parse_compare(body, &state.limits)?;
        let answer = negotiate::compare_answer(accept)?;
        let pixels = u64::from(comparison.a.width) * u64::from(comparison.a.height);
        let prepared = Answer {
            tag: job::compare::compare_hash(&comparison, answer),
            estimate: job::compare::estimated_compare_peak_bytes(&comparison),
            pixels: 2 * pixels,
            format: match answer {
                job::compare::CompareAnswer::Summary => "json",
                job::compare::CompareAnswer::HeatMap => "png",
            },
            route: Self::PATH,
            layout: None,
        };
        Ok((
            prepared,
            Box::new(move |options| job::compare::run_compare(&comparison, answer, options)),
        ))
    }
}

/// The longest URL `GET /v1/render` takes, bytes: a preview scene is a few
/// hundred bytes URL-encoded; past this, clients and caches start to differ
/// in what they pass on, and the POST takes any body up to `--max-body-bytes`.
pub const MAX_URI_BYTES: usize = 16 * 1024;

/// How a cache may keep a `GET /v1/render` answer: a day (the same URL
/// renders to the same bytes for as long as the renderer's version holds,
/// and the ETag names the version).
const GET_CACHE_CONTROL: &str = "public, max-age=86400";

/// A GET render's answer as a shared cache may keep it: `cache_control`,
/// and `Vary: accept`, since without `output.format` the answer depends on
/// Accept and a cache must key on it too.
pub(super) fn cacheable(mut response: Response, cache_control: &'static str) -> Response {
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
