//! The `swatch` binary: `swatch serve` (the default), `swatch render`,
//! `swatch sheet` and the tools around them.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use swatch::config::ServeConfig;
use swatch::encode::Format;

#[derive(Parser)]
#[command(
    name = "swatch",
    version,
    about = "Colour-accurate HDR material previews"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run the HTTP service (the default when no command is given).
    Serve(ServeConfig),
    /// Render one request to a file.
    Render {
        /// The request JSON file, or `-` for standard input.
        request: PathBuf,
        /// The output file; its extension (.png or .exr) picks the format unless
        /// the request's `output.format` names one.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Render a contact sheet (contract 7.3) to a file: the cells of a
    /// sheet request (`base` and `cells` merge patches, or `sweep`) in one
    /// image.
    Sheet {
        /// The sheet request JSON file, or `-` for standard input.
        sheet: PathBuf,
        /// The output file; its extension (.png or .exr) picks the format
        /// unless the base's `output.format` names one.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Render a library of requests into a directory: several at once on
    /// every core, a progress bar, resumable (what is already there with the
    /// same request is skipped), shardable across machines.
    RenderMany {
        /// A JSON Lines manifest (one request object per line, each with a
        /// "name" for its file), or a directory of request files (*.json).
        library: PathBuf,
        /// The directory the files go to (made if missing).
        #[arg(long)]
        out_dir: PathBuf,
        /// Render again what is already there.
        #[arg(long)]
        force: bool,
        /// Render every N-th request from the K-th (0-based): `K/N`, e.g.
        /// `$(JOB_COMPLETION_INDEX)/4` in a Kubernetes Indexed Job.
        #[arg(long, env = "SWATCH_SHARD")]
        shard: Option<swatch::batch::Shard>,
        /// Compare each entry's PNG with `BASE/NAME.png` in Delta E
        /// (contract 8.1), one line each in `DIR/compare.jsonl`; a
        /// difference over the tolerance, or a missing baseline, fails.
        #[arg(long, value_name = "BASE")]
        baseline: Option<PathBuf>,
        /// With --baseline: Delta E above which a pixel is over.
        #[arg(long, default_value_t = 1.0, requires = "baseline")]
        threshold: f64,
        /// With --baseline: the fraction of pixels that may be over, in [0, 1].
        #[arg(long, default_value_t = 0.0, requires = "baseline")]
        allow: f64,
    },
    /// Compare two previews in Delta E (contract 8.1): CIEDE2000 for SDR,
    /// Delta E ITP for HDR, from the codes a viewer sees. Prints one line
    /// (or the summary as JSON); exit 0 on pass, 1 on fail, 2 on invalid
    /// input (naming the file), with nothing written.
    Compare {
        /// A request file (JSON, `-` for standard input) or a PNG file (its
        /// cICP chunk, or none, names its space).
        a: PathBuf,
        /// The other image, of A's width, height and display class.
        b: PathBuf,
        /// Delta E above which a pixel is over.
        #[arg(long, default_value_t = 1.0)]
        threshold: f64,
        /// The fraction of pixels that may be over and still pass, in [0, 1].
        #[arg(long, default_value_t = 0.0)]
        allow: f64,
        /// Write the heat map (an opaque 8-bit sRGB PNG of the bands) here.
        #[arg(long, value_name = "OUT.png")]
        heatmap: Option<PathBuf>,
        /// Print the summary as JSON instead of the line.
        #[arg(long)]
        json: bool,
    },
    /// Print the OpenAPI 3.1 document the service serves with its default
    /// limits (`docs/openapi.json` is this output).
    Openapi,
    /// Exit 0 if the service answers GET /healthz with 200 (for container
    /// health checks: the runtime image has no curl). Asks the admin address
    /// when one is set (`SWATCH_ADMIN_ADDR`), else `--addr`.
    Healthcheck {
        /// The service's address; an unspecified IP (0.0.0.0) means this host.
        #[arg(long, env = "SWATCH_ADDR", default_value = "127.0.0.1:8080")]
        addr: std::net::SocketAddr,
        /// The service's `--admin-addr`, which serves /healthz when set.
        #[arg(long, env = "SWATCH_ADMIN_ADDR")]
        admin_addr: Option<std::net::SocketAddr>,
    },
    /// Print URL signed for the service's signing keys (contract 7.5): the
    /// query gets `&sig=`, the base64url HMAC-SHA256 of the query before it.
    /// The key is read from `SWATCH_SIGNING_KEYS` (the first of the list),
    /// never from the command line, so it stays out of shell history and `ps`.
    Sign {
        /// The URL (or path and query) to sign, already URL-encoded.
        url: String,
        /// Add `exp=<now + SECONDS>` before signing: the URL stops working then.
        #[arg(long, value_name = "SECONDS")]
        expires_in: Option<u64>,
    },
}

/// Stack of each render thread, bytes. The lane kernels are inlined whole
/// into one dispatch function per instruction set (`#[inline(always)]`), and
/// without optimisation (`cargo run` without `--release`) that one frame is
/// past rayon's 2 MiB default: every `"samples": "auto"` render aborted with a
/// stack overflow (4 MiB sufficed). Optimised builds need far less; the rest
/// of 8 MiB is address space, not memory.
const RENDER_STACK_BYTES: usize = 8 << 20;

fn main() -> ExitCode {
    // Before anything renders; an error means the pool exists already.
    let _ = rayon::ThreadPoolBuilder::new()
        .stack_size(RENDER_STACK_BYTES)
        .build_global();
    let cli = Cli::parse();
    match cli.command {
        None => serve(ServeConfig::parse_from(["swatch"])),
        Some(Command::Serve(config)) => serve(config),
        Some(Command::Sign { url, expires_in }) => sign(&url, expires_in),
        Some(Command::Healthcheck { addr, admin_addr }) => {
            match healthcheck(admin_addr.unwrap_or(addr)) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("swatch: unhealthy: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Some(Command::RenderMany {
            library,
            out_dir,
            force,
            shard,
            baseline,
            threshold,
            allow,
        }) => match tolerance(threshold, allow) {
            Ok(tolerance) => {
                let baseline = baseline.map(|dir| swatch::batch::Baseline { dir, tolerance });
                render_many(&library, &out_dir, force, shard, baseline.as_ref())
            }
            Err(message) => {
                eprintln!("swatch: render-many: {message}");
                ExitCode::from(2)
            }
        },
        Some(Command::Compare {
            a,
            b,
            threshold,
            allow,
            heatmap,
            json,
        }) => compare(&a, &b, threshold, allow, heatmap.as_deref(), json),
        Some(Command::Openapi) => {
            let document = swatch::server::openapi_document(&ServeConfig::defaults().limits());
            match serde_json::to_string_pretty(&document) {
                Ok(text) => {
                    println!("{text}");
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("swatch: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Some(Command::Render { request, output }) => finish(render(&request, &output)),
        Some(Command::Sheet { sheet, output }) => finish(render_sheet(&sheet, &output)),
    }
}

fn serve(config: ServeConfig) -> ExitCode {
    match swatch::server::serve_blocking(config) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("swatch: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// `swatch sign`: exit 2 when the URL cannot be signed, 1 without a key.
fn sign(url: &str, expires_in: Option<u64>) -> ExitCode {
    let keys = std::env::var("SWATCH_SIGNING_KEYS").unwrap_or_default();
    let Some(key) = keys.split(',').map(str::trim).find(|k| !k.is_empty()) else {
        eprintln!("swatch: sign: set SWATCH_SIGNING_KEYS (the service's --signing-key values, the first signs)");
        return ExitCode::FAILURE;
    };
    let url = match expires_in {
        Some(seconds) => {
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            let separator = if url.contains('?') { '&' } else { '?' };
            format!("{url}{separator}exp={}", now.saturating_add(seconds))
        }
        None => url.to_owned(),
    };
    match swatch::server::sign_url(&url, key.as_bytes()) {
        Ok(signed) => {
            println!("{signed}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("swatch: sign: {e}");
            ExitCode::from(2)
        }
    }
}

enum Failure {
    /// The request itself is wrong: exit code 2.
    Invalid(String),
    /// Anything else (IO, encoding): exit code 1.
    Other(anyhow::Error),
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Other(e)
    }
}

/// The exit code of a render: 2 for an invalid request, 1 for any other
/// failure.
fn finish(result: Result<(), Failure>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Invalid(message)) => {
            eprintln!("swatch: invalid request: {message}");
            ExitCode::from(2)
        }
        Err(Failure::Other(e)) => {
            eprintln!("swatch: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A request file's bytes, or standard input's for `-`.
fn read_request(request: &Path) -> Result<Vec<u8>, Failure> {
    Ok(if request == Path::new("-") {
        let mut body = Vec::new();
        std::io::stdin()
            .read_to_end(&mut body)
            .context("reading the request from stdin")?;
        body
    } else {
        std::fs::read(request).with_context(|| format!("reading {}", request.display()))?
    })
}

/// The encoding of `output` for a request's `output`: the extension rule.
fn file_encoding(
    scene_output: &swatch::scene::Output,
    output: &Path,
) -> Result<swatch::encode::Encoding, Failure> {
    let format = cli_format(scene_output.format, output)?;
    scene_output.encoding(format).map_err(|no| match no {
        swatch::scene::NoAnswer::Space { space, format } => Failure::Invalid(format!(
            "output.space: {} has no {} form: name the file .{} or pick another space",
            space.name(),
            format.name(),
            space.first_format().name()
        )),
        swatch::scene::NoAnswer::Animated => Failure::Invalid(no.error().to_string()),
    })
}

fn render_sheet(request: &Path, output: &Path) -> Result<(), Failure> {
    let body = read_request(request)?;
    let sheet = swatch::scene::parse_sheet(&body, &swatch::scene::Limits::default())
        .map_err(|e| Failure::Invalid(e.to_string()))?;
    let encoding = file_encoding(&sheet.first().output, output)?;
    swatch::batch::replace_atomically(output, |file| {
        swatch::job::run_sheet_into_file(&sheet, &encoding, &swatch::job::Options::default(), file)
    })
    .with_context(|| format!("writing {}", output.display()))?;
    Ok(())
}

fn render(request: &Path, output: &Path) -> Result<(), Failure> {
    let body = read_request(request)?;
    let scene = swatch::scene::parse(&body).map_err(|e| Failure::Invalid(e.to_string()))?;
    let encoding = file_encoding(&scene.output, output)?;
    // Straight into the temporary that replaces `output`: an EXR's blocks
    // reach the file as they are encoded, never all held in memory.
    swatch::batch::replace_atomically(output, |file| {
        swatch::job::run_into_file(&scene, &encoding, &swatch::job::Options::default(), file)
    })
    .with_context(|| format!("writing {}", output.display()))?;
    Ok(())
}

/// `--threshold` and `--allow` as a tolerance, or what is wrong with them.
fn tolerance(threshold: f64, allow: f64) -> Result<swatch::job::compare::Tolerance, String> {
    if !(threshold.is_finite() && threshold > 0.0) {
        return Err(format!(
            "--threshold must be finite and > 0, got {threshold}"
        ));
    }
    if !(0.0..=1.0).contains(&allow) {
        return Err(format!("--allow must be in [0, 1], got {allow}"));
    }
    Ok(swatch::job::compare::Tolerance { threshold, allow })
}

/// The codes of a compare argument: a PNG file read back, or a request
/// file rendered as its PNG answer; an error names the file.
fn compared_codes(path: &Path) -> Result<swatch::encode::png::PngCodes, String> {
    let name = path.display();
    let bytes = match read_request(path) {
        Ok(bytes) => bytes,
        Err(Failure::Invalid(e)) => return Err(format!("{name}: {e}")),
        Err(Failure::Other(e)) => return Err(format!("{e:#}")),
    };
    let limits = swatch::scene::Limits::default();
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        return swatch::encode::png::read_png(&bytes, limits.max_dimension)
            .map_err(|e| format!("{name}: {e}"));
    }
    let scene = swatch::scene::parse_compared_request(&bytes, &limits)
        .map_err(|e| format!("{name}: invalid request: {e}"))?;
    swatch::job::compare::render_codes(&scene, &swatch::job::Options::default())
        .map_err(|e| format!("{name}: {e}"))
}

/// `swatch compare`: 0 on pass, 1 on fail, 2 when the comparison cannot be
/// made (and then nothing is written).
fn compare(
    a: &Path,
    b: &Path,
    threshold: f64,
    allow: f64,
    heatmap: Option<&Path>,
    json: bool,
) -> ExitCode {
    use swatch::job::compare;
    let result = (|| {
        let tolerance = tolerance(threshold, allow)?;
        // Side by side: each render's serial start and end overlap the other's rows.
        let (codes_a, codes_b) = rayon::join(|| compared_codes(a), || compared_codes(b));
        let (codes_a, codes_b) = (codes_a?, codes_b?);
        let compared = compare::compare_codes(&codes_a, &codes_b, tolerance).map_err(|m| {
            let why = match m {
                compare::Mismatch::Width => format!(
                    "its width, {}, is not {}'s, {}",
                    codes_b.width,
                    a.display(),
                    codes_a.width
                ),
                compare::Mismatch::Height => format!(
                    "its height, {}, is not {}'s, {}",
                    codes_b.height,
                    a.display(),
                    codes_a.height
                ),
                compare::Mismatch::DisplayClass => format!(
                    "it is not of {}'s display class (SDR: srgb, display-p3; HDR: rec2100-pq)",
                    a.display()
                ),
            };
            format!("{}: {why}", b.display())
        })?;
        if let Some(out) = heatmap {
            let file =
                compare::heat_map(codes_a.width, &compared.delta_e).map_err(|e| e.to_string())?;
            swatch::batch::write_atomically(out, &file)
                .map_err(|e| format!("writing {}: {e}", out.display()))?;
        }
        Ok::<_, String>(compared.summary)
    })();
    match result {
        Ok(summary) => {
            if json {
                println!("{}", summary.to_json());
            } else {
                println!("{}", summary.line());
            }
            if summary.pass {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(message) => {
            eprintln!("swatch: compare: {message}");
            ExitCode::from(2)
        }
    }
}

/// `swatch render-many`: exit 2 when any request is invalid, 1 when any
/// failed otherwise, 0 when all are there.
fn render_many(
    library: &Path,
    out_dir: &Path,
    force: bool,
    shard: Option<swatch::batch::Shard>,
    baseline: Option<&swatch::batch::Baseline>,
) -> ExitCode {
    use swatch::batch;
    let items = if library.is_dir() {
        batch::read_directory(library)
    } else {
        batch::read_manifest(library)
    };
    let items = match items {
        Ok(items) => batch::select(items, shard),
        Err(e) => {
            eprintln!("swatch: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = std::fs::create_dir_all(out_dir) {
        eprintln!("swatch: making {}: {e}", out_dir.display());
        return ExitCode::FAILURE;
    }
    let start = std::time::Instant::now();
    let summary = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        let bar = indicatif::ProgressBar::new(items.len() as u64).with_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} {msg}({per_sec}, {eta} left)",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        let summary = batch::render_many(&items, out_dir, force, baseline, &|_, _, failed| {
            if failed > 0 {
                bar.set_message(format!("{failed} failed "));
            }
            bar.inc(1);
        });
        bar.finish_and_clear();
        summary
    } else {
        // Not a terminal (a log, CI): a plain line every two seconds.
        let last = std::sync::Mutex::new(std::time::Instant::now());
        batch::render_many(&items, out_dir, force, baseline, &|done, total, failed| {
            if let Ok(mut last) = last.lock() {
                if last.elapsed().as_secs_f64() >= 2.0 && done < total {
                    eprintln!("swatch: render-many: {done}/{total}, {failed} failed");
                    *last = std::time::Instant::now();
                }
            }
        })
    };
    report_many(&summary, items.len(), start, out_dir, baseline)
}

/// What `render-many` did, on standard error, and its exit code.
fn report_many(
    summary: &swatch::batch::Summary,
    total: usize,
    start: std::time::Instant,
    out_dir: &Path,
    baseline: Option<&swatch::batch::Baseline>,
) -> ExitCode {
    eprintln!(
        "swatch: render-many: {} rendered, {} skipped (already there), {} invalid, {} failed, of {} in {:.2} s",
        summary.rendered,
        summary.skipped,
        summary.invalid.len(),
        summary.failed.len(),
        total,
        start.elapsed().as_secs_f64()
    );
    for (source, error) in summary.invalid.iter().chain(&summary.failed) {
        eprintln!("  {source}: {error}");
    }
    if baseline.is_some() {
        eprintln!(
            "swatch: render-many: {} of {} compared with the baseline did not pass ({})",
            summary.compare_failures(),
            summary.compared.len(),
            out_dir.join(swatch::batch::COMPARE_FILE).display()
        );
        for (name, result) in &summary.compared {
            match result {
                Ok(s) if s.pass => {}
                Ok(s) => eprintln!("  {name}: {}", s.line()),
                Err(e) => eprintln!("  {name}: {e}"),
            }
        }
    }
    if !summary.invalid.is_empty() {
        ExitCode::from(2)
    } else if !summary.failed.is_empty() || summary.compare_failures() > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

/// The CLI's rule for the format: the request's `output.format`, else the
/// output file's extension (the service's rule is `Accept` negotiation).
fn cli_format(requested: Option<Format>, output: &Path) -> Result<Format, Failure> {
    let named = output
        .extension()
        .and_then(|e| e.to_str())
        .and_then(Format::from_extension);
    match (requested, named) {
        (Some(format), Some(other)) if other != format => {
            eprintln!(
                "swatch: warning: the request's output.format is {}: writing {} data to {}",
                format.name(),
                format.name().to_ascii_uppercase(),
                output.display()
            );
            Ok(format)
        }
        (Some(format), _) | (None, Some(format)) => Ok(format),
        (None, None) => Err(Failure::Invalid(format!(
            "cannot tell the format of {}: name it .png or .exr, or set output.format",
            output.display()
        ))),
    }
}

/// One GET /healthz over a plain socket, with short timeouts.
fn healthcheck(mut addr: std::net::SocketAddr) -> anyhow::Result<()> {
    use std::io::Read as _;
    use std::time::Duration;
    if addr.ip().is_unspecified() {
        addr.set_ip(std::net::Ipv4Addr::LOCALHOST.into());
    }
    let timeout = Duration::from_secs(2);
    let mut stream = std::net::TcpStream::connect_timeout(&addr, timeout)?;
    stream.set_read_timeout(Some(timeout))?;
    stream.set_write_timeout(Some(timeout))?;
    write!(
        stream,
        "GET /healthz HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )?;
    let mut reply = String::new();
    stream.read_to_string(&mut reply)?;
    let status = reply.lines().next().unwrap_or("");
    anyhow::ensure!(
        status.starts_with("HTTP/1.1 200"),
        "GET /healthz answered {status:?}"
    );
    Ok(())
}
