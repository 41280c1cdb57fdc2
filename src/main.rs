//! The `swatch` binary: `swatch serve` (the default) and `swatch render`.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use swatch::config::ServeConfig;
use swatch::encode::Format;
use swatch::render::RenderOptions;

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
    /// Exit 0 if the service at `--addr` answers GET /healthz with 200 (for
    /// container health checks: the runtime image has no curl).
    /// Print the OpenAPI 3.1 document the service serves with its default
    /// limits (`docs/openapi.json` is this output).
    Openapi,
    Healthcheck {
        /// The service's address; an unspecified IP (0.0.0.0) means this host.
        #[arg(long, env = "SWATCH_ADDR", default_value = "127.0.0.1:8080")]
        addr: std::net::SocketAddr,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        None => serve(ServeConfig::parse_from(["swatch"])),
        Some(Command::Serve(config)) => serve(config),
        Some(Command::Healthcheck { addr }) => match healthcheck(addr) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("swatch: unhealthy: {e:#}");
                ExitCode::FAILURE
            }
        },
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
        Some(Command::Render { request, output }) => match render(&request, &output) {
            Ok(()) => ExitCode::SUCCESS,
            Err(Failure::Invalid(message)) => {
                eprintln!("swatch: invalid request: {message}");
                ExitCode::from(2)
            }
            Err(Failure::Other(e)) => {
                eprintln!("swatch: {e:#}");
                ExitCode::FAILURE
            }
        },
    }
}

fn serve(config: ServeConfig) -> ExitCode {
    swatch::server::init_tracing(config.log_format);
    let runtime = match tokio::runtime::Runtime::new() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("swatch: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(swatch::server::serve(config)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("swatch: {e:#}");
            ExitCode::FAILURE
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

fn render(request: &Path, output: &Path) -> Result<(), Failure> {
    let body = if request == Path::new("-") {
        let mut body = Vec::new();
        std::io::stdin()
            .read_to_end(&mut body)
            .context("reading the request from stdin")?;
        body
    } else {
        std::fs::read(request).with_context(|| format!("reading {}", request.display()))?
    };
    let scene = swatch::scene::parse(&body).map_err(|e| Failure::Invalid(e.to_string()))?;
    let format = cli_format(scene.output.format, output)?;
    let encoding = scene.output.encoding(format).ok_or_else(|| {
        Failure::Invalid(format!(
            "output.space: {} has no {} form: name the file .{} or pick another space",
            scene.output.space.name(),
            format.name(),
            Format::ALL
                .into_iter()
                .find(|&f| scene.output.space.has(f))
                .map_or("png", Format::name)
        ))
    })?;
    let rendered = swatch::job::run(&scene, &encoding, &RenderOptions::default())
        .map_err(|e| Failure::Other(e.into()))?;
    write_atomically(output, &rendered.bytes)?;
    Ok(())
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

/// Writes through a temporary file in the same directory and renames it, so a
/// failure never leaves a partial file under the requested name.
///
/// No fsync: the rename already makes the result all-or-nothing for every
/// reader, and a render is reproducible from its request, so paying ~0.7 ms
/// per file (a tenth of a preview's budget) for durability across a power loss
/// buys nothing a caller needs.
fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .context("the output path has no file name")?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("writing {}", path.display()))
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
