//! What an operator scrapes at `GET /metrics` (Prometheus / OpenMetrics text).
//!
//! One registry per [`super::AppState`], not a process-global recorder: two
//! servers in one process (the tests) count apart, and nothing is counted
//! before a server exists.

use std::sync::atomic::AtomicI64;
use std::sync::Arc;

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{exponential_buckets, Histogram};
use prometheus_client::registry::Registry;

/// `swatch_http_requests_total`'s labels.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct RequestLabels {
    /// The route's template (`/v1/render`), or `unmatched` for a 404: a
    /// client's made-up paths must not each make a series.
    pub route: String,
    /// The HTTP status answered.
    pub status: u16,
}

/// `swatch_render_duration_seconds`'s labels.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct RenderLabels {
    /// `png` or `exr`.
    pub format: String,
    /// The route template that rendered (`/v1/render`, `/v1/sheet`).
    pub route: String,
}

type IntGauge = Gauge<i64, AtomicI64>;

/// Render times from 1 ms to ~33 s, doubling: a 64² preview to a 4096²
/// torus at the time limit.
fn render_buckets() -> Histogram {
    Histogram::new(exponential_buckets(0.001, 2.0, 16))
}

/// The service's counters and gauges, and the registry that encodes them.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    /// Requests answered, by route template and status.
    pub requests: Family<RequestLabels, Counter>,
    /// Render plus encode time of each render answered 200, seconds.
    pub render_seconds: Family<RenderLabels, Histogram, fn() -> Histogram>,
    /// Renders holding a render slot.
    pub in_flight: IntGauge,
    /// Render requests admitted and waiting for memory or a slot.
    pub waiting: IntGauge,
    /// Render requests answered 503 at once because the queue was full.
    pub shed: Counter,
    /// The estimated peak bytes of the renders in flight (see
    /// `job::estimated_peak_bytes`).
    pub memory_reserved: IntGauge,
}

impl Metrics {
    /// Every series registered, at zero.
    pub fn new() -> Arc<Metrics> {
        let mut registry = Registry::default();
        let requests = Family::<RequestLabels, Counter>::default();
        let render_seconds =
            Family::<RenderLabels, Histogram, fn() -> Histogram>::new_with_constructor(
                render_buckets,
            );
        let (in_flight, waiting, memory_reserved) = Default::default();
        let shed = Counter::default();
        // The registry appends `_total` to counters.
        registry.register(
            "swatch_http_requests",
            "HTTP requests answered, by route template and status",
            requests.clone(),
        );
        registry.register(
            "swatch_render_duration_seconds",
            "Render plus encode time of successful renders, seconds",
            render_seconds.clone(),
        );
        registry.register(
            "swatch_renders_in_flight",
            "Renders running (holding a render slot)",
            IntGauge::clone(&in_flight),
        );
        registry.register(
            "swatch_queue_waiting",
            "Render requests admitted and waiting for memory or a render slot",
            IntGauge::clone(&waiting),
        );
        registry.register(
            "swatch_shed",
            "Render requests refused with 503 because the queue was full",
            shed.clone(),
        );
        registry.register(
            "swatch_memory_reserved_bytes",
            "Estimated peak bytes reserved by renders (running, or holding memory while waiting for a slot)",
            IntGauge::clone(&memory_reserved),
        );
        Arc::new(Metrics {
            registry,
            requests,
            render_seconds,
            in_flight,
            waiting,
            shed,
            memory_reserved,
        })
    }

    /// The text exposition of every series.
    pub fn encode(&self) -> String {
        let mut text = String::new();
        // Writing to a String cannot fail.
        let _ = prometheus_client::encoding::text::encode(&mut text, &self.registry);
        text
    }
}

/// Adds `amount` to a gauge until dropped (a request cancelled at any await
/// point still gives its count back).
pub struct GaugeGuard {
    gauge: IntGauge,
    amount: i64,
}

impl GaugeGuard {
    /// `gauge += amount` now, `-= amount` on drop.
    pub fn add(gauge: &IntGauge, amount: i64) -> GaugeGuard {
        gauge.inc_by(amount);
        GaugeGuard {
            gauge: gauge.clone(),
            amount,
        }
    }
}

impl Drop for GaugeGuard {
    fn drop(&mut self) {
        self.gauge.dec_by(self.amount);
    }
}
