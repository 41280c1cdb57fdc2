//! Service configuration: addresses and limits, from flags or `SWATCH_*` variables.

use std::net::SocketAddr;
use std::time::Duration;

use crate::scene::Limits;

/// `swatch serve` settings. Every flag has an environment variable of the same
/// name in upper case with a `SWATCH_` prefix (`--queue-depth` is `SWATCH_QUEUE_DEPTH`).
#[derive(clap::Parser, Clone, Debug, PartialEq)]
#[command(name = "swatch serve")]
pub struct ServeConfig {
    /// Address to listen on.
    #[arg(long, env = "SWATCH_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// Largest request body, in bytes (a request is a few hundred bytes).
    #[arg(long, env = "SWATCH_MAX_BODY_BYTES", default_value_t = 64 * 1024)]
    pub max_body_bytes: usize,
    /// Largest width x height x samples of one request (64 Mi: 8192², or 1024² at
    /// 64 rays, which is what `samples: "auto"` counts per pixel).
    #[arg(long, env = "SWATCH_MAX_RAYS", default_value_t = 64 * 1024 * 1024)]
    pub max_rays: u64,
    /// Largest width or height, in pixels (4096² is a 512 MiB film at f64 RGBA).
    #[arg(long, env = "SWATCH_MAX_DIMENSION", default_value_t = 4096)]
    pub max_dimension: u32,
    /// Renders running at once (0: one per CPU core). Each render uses every core,
    /// so more than that only adds latency.
    #[arg(long, env = "SWATCH_CONCURRENCY", default_value_t = 0)]
    pub concurrency: usize,
    /// Requests allowed to wait for a render slot; past this, 503 with Retry-After.
    #[arg(long, env = "SWATCH_QUEUE_DEPTH", default_value_t = 64)]
    pub queue_depth: usize,
    /// Time limit of one request (queueing and rendering), in milliseconds; past it, 503.
    #[arg(long, env = "SWATCH_TIMEOUT_MS", default_value_t = 10_000)]
    pub timeout_ms: u64,
    /// Time a connection has to send complete request headers, in milliseconds
    /// (also between requests on a kept-alive connection); past it, closed.
    #[arg(long, env = "SWATCH_HEADER_TIMEOUT_MS", default_value_t = 10_000)]
    pub header_timeout_ms: u64,
    /// Connections served at once; past it, new ones wait in the kernel's
    /// listen queue (the backlog, `LISTEN_BACKLOG`) until one closes.
    #[arg(long, env = "SWATCH_MAX_CONNECTIONS", default_value_t = 1024)]
    pub max_connections: usize,
}

/// The listen backlog: connections the kernel queues before the service
/// accepts them. The usual 128 overflows when a thousand clients connect at
/// once, and an overflowing SYN queue stalls healthy clients for a second.
pub const LISTEN_BACKLOG: u32 = 1024;

impl ServeConfig {
    /// The defaults, as if no flag or variable were given.
    pub fn defaults() -> Self {
        <Self as clap::Parser>::parse_from(["swatch serve"])
    }

    /// The request limits the parser enforces.
    pub fn limits(&self) -> Limits {
        Limits {
            max_rays: self.max_rays,
            max_dimension: self.max_dimension,
            ..Limits::default()
        }
    }

    /// Renders running at once, with 0 resolved to the number of cores.
    pub fn concurrency(&self) -> usize {
        if self.concurrency > 0 {
            self.concurrency
        } else {
            std::thread::available_parallelism().map_or(2, |n| n.get())
        }
    }

    /// The per-request time limit.
    pub fn timeout(&self) -> Duration {
        Duration::from_millis(self.timeout_ms)
    }

    /// The time limit for a request's headers.
    pub fn header_timeout(&self) -> Duration {
        Duration::from_millis(self.header_timeout_ms)
    }
}
