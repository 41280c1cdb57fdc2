//! Service configuration: addresses and limits, from flags or `SWATCH_*` variables.

use std::net::SocketAddr;
use std::path::PathBuf;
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
    /// Renders running at once (0: one per CPU core). A render alone uses every
    /// core, and beside others its share, so more than that only adds latency.
    #[arg(long, env = "SWATCH_CONCURRENCY", default_value_t = 0)]
    pub concurrency: usize,
    /// Threads of the async runtime that serve the connections (0: one per four
    /// CPU cores, at least one). Renders run on their own pool of one thread
    /// per core; the connections' work (parsing, the answer's bytes) is a
    /// small part of a request, and each more async thread competes with the
    /// renders for the cores.
    #[arg(long, env = "SWATCH_IO_THREADS", default_value_t = 0)]
    pub io_threads: usize,
    /// Requests allowed to wait for a render slot; past this, 503 with Retry-After.
    #[arg(long, env = "SWATCH_QUEUE_DEPTH", default_value_t = 64)]
    pub queue_depth: usize,
    /// Time limit of one request (queueing and rendering), in milliseconds; past it, 503.
    #[arg(long, env = "SWATCH_TIMEOUT_MS", default_value_t = 10_000)]
    pub timeout_ms: u64,
    /// Time a connection has to send a request's complete headers, in
    /// milliseconds, from its first byte (from the connection's start for its
    /// first request); past it, closed.
    #[arg(long, env = "SWATCH_HEADER_TIMEOUT_MS", default_value_t = 10_000)]
    pub header_timeout_ms: u64,
    /// Time a kept-alive connection may wait between requests, in
    /// milliseconds (from the end of an answer to the next request's first
    /// byte); past it, closed.
    #[arg(long, env = "SWATCH_IDLE_TIMEOUT_MS", default_value_t = 60_000)]
    pub idle_timeout_ms: u64,
    /// Connections served at once; past it, new ones wait in the kernel's
    /// listen queue (the backlog, `LISTEN_BACKLOG`) until one closes.
    #[arg(long, env = "SWATCH_MAX_CONNECTIONS", default_value_t = 1024)]
    pub max_connections: usize,
    /// Memory the renders in flight may hold together, bytes, with an optional
    /// suffix: K, M, G (powers of 1000) or Ki/KiB, Mi/MiB, Gi/GiB (of 1024).
    /// Each request reserves its estimated peak before it renders and waits
    /// for room (within its time limit, else 503); one that alone exceeds the
    /// budget is 413. Default: 75 % of the cgroup's memory limit when one is
    /// set, else 2 GiB.
    #[arg(long, env = "SWATCH_MAX_MEMORY", value_parser = parse_bytes)]
    pub max_memory: Option<u64>,
    /// Log lines as plain text or as JSON objects, one per line (for a log
    /// shipper); both carry the same fields and the request id.
    #[arg(long, env = "SWATCH_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// An API key (repeatable; the variable takes a comma-separated list).
    /// With any key (or signing key) set, the render and preset routes need
    /// `Authorization: Bearer <key>`; without, the service is open.
    #[arg(
        long = "api-key",
        env = "SWATCH_API_KEYS",
        value_delimiter = ',',
        hide_env_values = true,
        value_name = "KEY"
    )]
    pub api_key: Vec<Secret>,
    /// A file of API keys, one per line (blank lines and `#` lines skipped),
    /// besides `--api-key`; re-read on SIGHUP, connections kept.
    #[arg(long, env = "SWATCH_API_KEYS_FILE", value_name = "PATH")]
    pub api_keys_file: Option<PathBuf>,
    /// A key for signed GET URLs (repeatable, for rotation; the variable takes
    /// a comma-separated list): a GET without a bearer key is served when its
    /// query ends in `&sig=` with the HMAC-SHA256 of the query before it
    /// under one of these keys, and its `exp` (unix seconds), if any, is not
    /// past. `swatch sign` signs with the first.
    #[arg(
        long = "signing-key",
        env = "SWATCH_SIGNING_KEYS",
        value_delimiter = ',',
        hide_env_values = true,
        value_name = "KEY"
    )]
    pub signing_key: Vec<Secret>,
    /// A directory of named requests, one per `NAME.json`, served at
    /// `GET /v1/presets/NAME` (checked at start-up: a bad file stops it).
    #[arg(long, env = "SWATCH_PRESETS", value_name = "DIR")]
    pub presets: Option<PathBuf>,
    /// Presets need a key (or a signature) too; by default they are public
    /// even when keys are set.
    #[arg(long, env = "SWATCH_PRESETS_PRIVATE", value_parser = clap::builder::BoolishValueParser::new())]
    pub presets_private: bool,
    /// A second address for `/healthz`, `/readyz` and `/metrics`, which the
    /// public address then no longer serves: a saturated public listener
    /// cannot fail a health check there.
    #[arg(long, env = "SWATCH_ADMIN_ADDR", value_name = "ADDR")]
    pub admin_addr: Option<SocketAddr>,
    /// Connections the admin address serves at once (its own limit, apart
    /// from `--max-connections`).
    #[arg(long, env = "SWATCH_ADMIN_MAX_CONNECTIONS", default_value_t = 16)]
    pub admin_max_connections: usize,
}

/// A key's text: never written by `Debug` (so a logged configuration or a
/// panic message cannot show it).
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl Secret {
    /// The key's text, for the one place that needs it.
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl From<String> for Secret {
    fn from(text: String) -> Self {
        Secret(text)
    }
}

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(..)")
    }
}

/// How log lines are written (`--log-format`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// `2026-12-14T02:00:00Z INFO request{id=...}: request method=POST ...`.
    #[default]
    Text,
    /// `{"timestamp":...,"level":"INFO","fields":{...},"span":{"id":...}}`.
    Json,
}

/// What `--max-memory` is without a cgroup limit.
pub const DEFAULT_MAX_MEMORY: u64 = 2 << 30;

/// The share of a cgroup's memory limit the renders may reserve: the rest is
/// the process (~10 MiB), the responses being written, and the estimate's
/// error (tests/it/memory.rs: within 1.5x above the measured peaks).
const CGROUP_SHARE: f64 = 0.75;

/// Bytes from `"1073741824"`, `"512Mi"`, `"1GiB"`, `"2G"`: K/M/G are powers of
/// 1000 and Ki/Mi/Gi (or KiB/MiB/GiB) of 1024, as Kubernetes writes them.
pub fn parse_bytes(text: &str) -> Result<u64, String> {
    let text = text.trim();
    let split = text
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(text.len());
    let (number, suffix) = text.split_at(split);
    let scale: u64 = match suffix.trim() {
        "" | "B" => 1,
        "K" | "KB" => 1_000,
        "M" | "MB" => 1_000_000,
        "G" | "GB" => 1_000_000_000,
        "Ki" | "KiB" => 1 << 10,
        "Mi" | "MiB" => 1 << 20,
        "Gi" | "GiB" => 1 << 30,
        other => {
            return Err(format!(
                "unknown unit {other:?} (use K, M, G, Ki, Mi, Gi, KiB, MiB or GiB)"
            ))
        }
    };
    let value: f64 = number
        .parse()
        .map_err(|_| format!("{text:?} is not a number of bytes"))?;
    let bytes = value * scale as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("{text:?} is not a positive number of bytes"));
    }
    Ok(bytes.round() as u64)
}

/// `--max-memory` when not given, for a cgroup memory limit (bytes) or none.
fn default_budget(cgroup_limit: Option<u64>) -> u64 {
    cgroup_limit.map_or(DEFAULT_MAX_MEMORY, |limit| {
        (limit as f64 * CGROUP_SHARE) as u64
    })
}

/// The memory limit of this process's cgroup (v2 `memory.max`, else v1
/// `memory.limit_in_bytes`), if one is set.
fn cgroup_memory_limit() -> Option<u64> {
    let v2 = std::fs::read_to_string("/sys/fs/cgroup/memory.max").ok();
    let v1 = || std::fs::read_to_string("/sys/fs/cgroup/memory/memory.limit_in_bytes").ok();
    let text = v2.or_else(v1)?;
    // "max" (v2) or a page-rounded i64::MAX (v1) mean no limit.
    text.trim().parse::<u64>().ok().filter(|&b| b < 1 << 60)
}

/// The listen backlog: connections the kernel queues before the service
/// accepts them. The usual 128 overflows when a thousand clients connect at
/// once, and an overflowing SYN queue stalls healthy clients for a second.
pub const LISTEN_BACKLOG: u32 = 1024;

impl ServeConfig {
    /// The defaults, as if no flag or variable were given: the `SWATCH_*`
    /// variables of this process's environment are ignored (clap would read
    /// them), so `swatch openapi` prints the same document wherever it runs.
    pub fn defaults() -> Self {
        use clap::{CommandFactory, FromArgMatches};
        let command = Self::command().mut_args(|arg| arg.env(None::<&str>));
        let matches = command.get_matches_from(["swatch serve"]);
        Self::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
    }

    /// The API keys of `--api-key` / `SWATCH_API_KEYS`, without empty ones
    /// (`SWATCH_API_KEYS=""` or `a,,b` name no empty key) and trimmed.
    pub fn api_keys(&self) -> impl Iterator<Item = &str> {
        non_empty(&self.api_key)
    }

    /// The signing keys, without empty ones, the first the one `swatch sign` uses.
    pub fn signing_keys(&self) -> impl Iterator<Item = &str> {
        non_empty(&self.signing_key)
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

    /// Async runtime threads, with 0 resolved to one per four cores (at least
    /// one): on 2 cores, one async thread beside the two render threads served
    /// 4.3 % more 256² requests per second at c = 8 than two (18 of 20
    /// alternated runs), 2.5 % at c = 64, and the same at c = 1.
    pub fn io_threads(&self) -> usize {
        if self.io_threads > 0 {
            self.io_threads
        } else {
            std::thread::available_parallelism().map_or(1, |n| (n.get() / 4).max(1))
        }
    }

    /// The memory budget of the renders in flight, bytes (`--max-memory`, or
    /// its default).
    pub fn memory_budget(&self) -> u64 {
        self.max_memory
            .unwrap_or_else(|| default_budget(cgroup_memory_limit()))
    }

    /// The per-request time limit.
    pub fn timeout(&self) -> Duration {
        Duration::from_millis(self.timeout_ms)
    }

    /// The time limit for a request's headers.
    pub fn header_timeout(&self) -> Duration {
        Duration::from_millis(self.header_timeout_ms)
    }

    /// The time limit between requests on a kept-alive connection.
    pub fn idle_timeout(&self) -> Duration {
        Duration::from_millis(self.idle_timeout_ms)
    }
}

fn non_empty(keys: &[Secret]) -> impl Iterator<Item = &str> {
    keys.iter()
        .map(|k| k.expose().trim())
        .filter(|k| !k.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_sizes_read_as_kubernetes_writes_them() {
        for (text, bytes) in [
            ("1073741824", 1 << 30),
            ("1GiB", 1 << 30),
            ("1Gi", 1 << 30),
            ("512MiB", 512 << 20),
            ("1.5Gi", 3 << 29),
            ("64KiB", 64 << 10),
            ("2G", 2_000_000_000),
            ("750M", 750_000_000),
            ("10K", 10_000),
            (" 3 MiB ", 3 << 20),
        ] {
            assert_eq!(parse_bytes(text), Ok(bytes), "{text}");
        }
        for text in ["", "GiB", "-1", "0", "1TiB", "1 gigabyte", "1e3", "0.1"] {
            assert!(parse_bytes(text).is_err(), "{text} accepted");
        }
    }

    #[test]
    fn the_flag_wins_over_the_default() {
        let config = <ServeConfig as clap::Parser>::parse_from(["swatch", "--max-memory", "1GiB"]);
        assert_eq!(config.memory_budget(), 1 << 30);
        assert_eq!(default_budget(None), 2 << 30);
        assert_eq!(default_budget(Some(4 << 30)), 3 << 30);
        assert_eq!(default_budget(Some(1 << 30)), 805_306_368);
    }

    #[test]
    fn keys_are_lists_and_never_debug_printed() {
        let config = <ServeConfig as clap::Parser>::parse_from([
            "swatch",
            "--api-key",
            "alpha-key,beta-key",
            "--api-key",
            " gamma-key ",
            "--signing-key",
            ",sign-key,",
        ]);
        let keys: Vec<&str> = config.api_keys().collect();
        assert_eq!(keys, ["alpha-key", "beta-key", "gamma-key"]);
        assert_eq!(config.signing_keys().collect::<Vec<_>>(), ["sign-key"]);
        let printed = format!("{config:?}");
        for key in ["alpha-key", "beta-key", "gamma-key", "sign-key"] {
            assert!(!printed.contains(key), "{printed}");
        }
    }
}
