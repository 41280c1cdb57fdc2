//! The one place errors become HTTP responses: `{ "error": ..., "path": ... }`.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use crate::job::JobError;
use crate::scene::{self, ErrorKind};

/// Everything a request can fail with.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// The request body was refused by the parser.
    #[error(transparent)]
    Scene(#[from] scene::Error),
    /// The body is larger than the configured limit.
    #[error("the body is larger than the limit of {limit} bytes")]
    BodyTooLarge {
        /// The limit, bytes.
        limit: usize,
    },
    /// The Content-Type is not JSON.
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// The Accept header excludes every format we can produce.
    #[error("{0}")]
    NotAcceptable(String),
    /// The request's estimated peak memory alone exceeds `--max-memory`.
    #[error(
        "this render would need about {} MiB at its peak, over the service's memory budget of {} MiB (--max-memory): make it smaller, or use PNG or half-precision EXR",
        .estimate.div_ceil(1 << 20),
        .budget >> 20
    )]
    OverMemory {
        /// The estimate, bytes.
        estimate: u64,
        /// The budget, bytes.
        budget: u64,
    },
    /// The render queue is full.
    #[error("the render queue is full; retry shortly")]
    Busy,
    /// The request's time limit (`--timeout-ms`) passed.
    #[error("the render did not finish within {}", limit_text(*.ms))]
    Timeout {
        /// The limit, milliseconds, where the error knows it.
        ms: Option<u64>,
    },
    /// The request body did not arrive within the request's time limit.
    #[error("the request body did not arrive within {ms} ms")]
    BodyTimeout {
        /// The limit, milliseconds.
        ms: u64,
    },
    /// `GET /v1/render` without a usable `scene` parameter.
    #[error("{0}")]
    BadQuery(String),
    /// The URL of a `GET /v1/render` is longer than the limit.
    #[error("the URL is longer than the limit of {limit} bytes; POST the request body to /v1/render instead")]
    UriTooLong {
        /// The limit, bytes.
        limit: usize,
    },
    /// No such route.
    #[error("no route {0}")]
    NotFound(String),
    /// No preset of that name.
    #[error("no preset {0:?}: GET /v1/presets lists them")]
    NoPreset(String),
    /// The key check refused the request (401 or 403).
    #[error(transparent)]
    Refused(#[from] super::access::Refusal),
    /// The route exists with other methods.
    #[error("method {0} is not allowed here")]
    MethodNotAllowed(String),
    /// Reading the body failed (client went away, bad chunking).
    #[error("could not read the request body: {0}")]
    BadBody(String),
    /// A bug or resource failure on our side.
    #[error("internal error")]
    Internal(#[source] anyhow::Error),
}

impl From<JobError> for AppError {
    /// A render is cancelled only once its time limit has passed (or its
    /// client left, and then no one reads the answer).
    fn from(e: JobError) -> Self {
        match e {
            JobError::Cancelled(_) => AppError::Timeout { ms: None },
            e @ (JobError::Encode(_) | JobError::Write(_) | JobError::Unanswerable(_)) => {
                AppError::Internal(e.into())
            }
        }
    }
}

fn limit_text(ms: Option<u64>) -> String {
    match ms {
        Some(ms) => format!("{ms} ms"),
        None => "its time limit".to_owned(),
    }
}

/// The body of every error answer.
#[derive(serde::Serialize, schemars::JsonSchema)]
#[schemars(rename = "Error")]
pub(super) struct Body<'a> {
    /// What is wrong, in words a user can act on.
    error: String,
    /// The offending field in the contract's notation (`lights[1].cutoff_deg`);
    /// absent where no field is at fault.
    #[serde(skip_serializing_if = "Option::is_none")]
    path: Option<&'a str>,
}

impl AppError {
    /// The HTTP status of this error.
    pub fn status(&self) -> StatusCode {
        match self {
            AppError::Scene(e) => match e.kind {
                ErrorKind::Syntax => StatusCode::BAD_REQUEST,
                ErrorKind::Invalid => StatusCode::UNPROCESSABLE_ENTITY,
                ErrorKind::OverLimit => StatusCode::PAYLOAD_TOO_LARGE,
            },
            AppError::BodyTooLarge { .. } | AppError::OverMemory { .. } => {
                StatusCode::PAYLOAD_TOO_LARGE
            }
            AppError::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            AppError::NotAcceptable(_) => StatusCode::NOT_ACCEPTABLE,
            AppError::Busy | AppError::Timeout { .. } => StatusCode::SERVICE_UNAVAILABLE,
            AppError::BodyTimeout { .. } => StatusCode::REQUEST_TIMEOUT,
            AppError::NotFound(_) | AppError::NoPreset(_) => StatusCode::NOT_FOUND,
            AppError::Refused(refusal) if refusal.is_unauthenticated() => StatusCode::UNAUTHORIZED,
            AppError::Refused(_) => StatusCode::FORBIDDEN,
            AppError::MethodNotAllowed(_) => StatusCode::METHOD_NOT_ALLOWED,
            AppError::BadBody(_) | AppError::BadQuery(_) => StatusCode::BAD_REQUEST,
            AppError::UriTooLong { .. } => StatusCode::URI_TOO_LONG,
            AppError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let status = self.status();
        let (message, path) = match &self {
            AppError::Scene(e) => (e.message.clone(), e.path.as_deref()),
            AppError::Internal(cause) => {
                // Server errors answer opaquely and are logged with their cause chain.
                tracing::error!(error = format!("{cause:#}"), "request failed");
                (self.to_string(), None)
            }
            other => (other.to_string(), None),
        };
        let mut response = (
            status,
            Json(Body {
                error: message,
                path,
            }),
        )
            .into_response();
        if status == StatusCode::SERVICE_UNAVAILABLE {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
        }
        if status == StatusCode::UNAUTHORIZED {
            // RFC 6750 §3: the scheme, and "invalid_token" for a key sent but wrong.
            let challenge = match self {
                AppError::Refused(super::access::Refusal::WrongKey) => {
                    "Bearer realm=\"swatch\", error=\"invalid_token\""
                }
                _ => "Bearer realm=\"swatch\"",
            };
            response.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static(challenge),
            );
        }
        response
    }
}
