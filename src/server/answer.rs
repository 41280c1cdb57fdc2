//! The answer path of a rendered file: the ETag and 304, the job run on the
//! render pool once the queue, the memory budget and a slot admit it, and
//! the file held against the budget until it is sent.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use axum::body::Bytes;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};

use super::error::AppError;
use super::metrics::{GaugeGuard, RenderLabels};
use super::AppState;
use crate::job;

/// A route's job: the render and encode of its file, with the options the
/// answer path gives it (the cancel flag, the workers).
pub(super) type Work =
    Box<dyn FnOnce(&job::Options) -> Result<job::Rendered, job::JobError> + Send + 'static>;

/// Sets the render's cancel flag when dropped (harmless once it has finished).
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// What a render cost, attached to the response for the request log.
#[derive(Clone, Copy, Debug)]
pub(super) struct RenderStats {
    pub(super) pixels: u64,
    pub(super) render_ms: f64,
    pub(super) encode_ms: f64,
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

/// What an answer is, known before its render: its ETag, memory estimate,
/// size and labels.
pub(super) struct Answer {
    /// The content hash (the ETag without quotes).
    pub(super) tag: String,
    /// [`job::estimated_peak_bytes`] or the sheet's.
    pub(super) estimate: u64,
    /// Pixels rendered (every frame's), for the request log.
    pub(super) pixels: u64,
    /// `png` or `exr`.
    pub(super) format: &'static str,
    /// The route template, for the render-time metric.
    pub(super) route: &'static str,
    /// A sheet's `Sheet-Layout` header.
    pub(super) layout: Option<String>,
}

impl Answer {
    /// 304 when the client has the tag (a strong validator: the same canonical
    /// request always renders to the same bytes); else the job's file with its
    /// headers (the ETag, Server-Timing, Sheet-Layout), timed in the metrics.
    pub(super) async fn send(
        self,
        state: &AppState,
        headers: &HeaderMap,
        deadline: tokio::time::Instant,
        work: Work,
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
        if let Some((name, value)) = &rendered.header {
            if let Ok(value) = HeaderValue::from_str(value) {
                response.headers_mut().insert(*name, value);
            }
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
    work: Work,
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
pub(super) async fn on_render_pool<T: Send + 'static>(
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
