//! `swatch render-many`: a library of requests rendered into a directory, all
//! cores busy, resumable, shardable across machines, never a partial file.
//!
//! A request's output is `DIR/<name>.<png|exr>` and beside it, in
//! `DIR/.swatch/<name>.<ext>.sum`, the request's content hash (the service's
//! ETag: the canonical validated request, its encoding and the renderer's
//! version) and the SHA-256 of the file written. A later run skips a request
//! whose file still has that SHA-256 and whose request still has that hash,
//! so an edited request, a new renderer version or a damaged file renders
//! again, and an interrupted run resumes where it stopped.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use sha2::{Digest, Sha256};

use crate::encode::png::read_png;
use crate::job::{self, compare};
use crate::scene;

/// One request of the library.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Item {
    /// The output's file stem (`[A-Za-z0-9][A-Za-z0-9._-]*`, at most 128).
    pub name: String,
    /// The request JSON, without its `name`.
    pub body: Vec<u8>,
    /// Where it came from, for messages: `manifest.jsonl:12` or a file path.
    pub source: String,
    /// Why it cannot be rendered at all (a manifest line that is not an
    /// object with a usable name), found while reading.
    pub defect: Option<String>,
}

/// What can stop a batch before it starts.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// The manifest or directory could not be read.
    #[error("reading {path}: {source}")]
    Read {
        /// What was being read.
        path: String,
        /// Why it failed.
        source: std::io::Error,
    },
    /// `--shard` is not `K/N` with `K < N`.
    #[error("--shard must be K/N with 0 <= K < N, got {0:?}")]
    Shard(String),
}

/// Which part of the library this run renders: every `n`-th request from the
/// `k`-th (0-based, as Kubernetes' `JOB_COMPLETION_INDEX` counts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0..n`.
    pub k: usize,
    /// How many shards.
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = BatchError;
    fn from_str(text: &str) -> Result<Shard, BatchError> {
        let bad = || BatchError::Shard(text.to_owned());
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || k >= n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

/// How one request ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Rendered and written.
    Rendered,
    /// Its file is already there with the content of this request.
    Skipped,
    /// The request is not valid: `swatch render-many` exits 2.
    Invalid(String),
    /// Rendering or writing failed: exit 1.
    Failed(String),
}

/// What a batch did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Requests rendered.
    pub rendered: usize,
    /// Requests skipped (already rendered).
    pub skipped: usize,
    /// Invalid requests: source and message.
    pub invalid: Vec<(String, String)>,
    /// Failed requests: source and message.
    pub failed: Vec<(String, String)>,
    /// With a baseline: each entry's comparison (its name, and the summary
    /// or why there is none), in library order.
    pub compared: Vec<(String, Result<compare::Summary, String>)>,
}

impl Summary {
    /// Entries whose comparison did not pass (no summary, or over the
    /// tolerance).
    pub fn compare_failures(&self) -> usize {
        self.compared
            .iter()
            .filter(|(_, c)| !c.as_ref().is_ok_and(|s| s.pass))
            .count()
    }
}

/// The regression test of `render-many --baseline` (contract 8.1): each
/// entry's PNG against `dir/NAME.png`.
#[derive(Clone, Debug, PartialEq)]
pub struct Baseline {
    /// The directory of the baseline PNGs.
    pub dir: PathBuf,
    /// What passes.
    pub tolerance: compare::Tolerance,
}

/// The file of each entry's comparison, in the output directory.
pub const COMPARE_FILE: &str = "compare.jsonl";

/// An entry's output PNG against its baseline: the summary, or why there
/// is none (`"missing"` without a baseline file).
fn compare_with(
    name: &str,
    out_dir: &Path,
    baseline: &Baseline,
) -> Result<compare::Summary, String> {
    let file = format!("{name}.png");
    let base = match std::fs::read(baseline.dir.join(&file)) {
        Ok(bytes) => bytes,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err("missing".to_owned()),
        Err(e) => return Err(format!("reading the baseline: {e}")),
    };
    let output = std::fs::read(out_dir.join(&file))
        .map_err(|_| "no PNG output to compare (an EXR entry, or none rendered)".to_owned())?;
    let limit = scene::Limits::default().max_dimension;
    let base = read_png(&base, limit).map_err(|e| format!("the baseline: {e}"))?;
    let output = read_png(&output, limit).map_err(|e| format!("the output: {e}"))?;
    compare::compare_codes(&output, &base, baseline.tolerance)
        .map(|c| c.summary)
        .map_err(|m| {
            format!(
                "not comparable with the baseline: a different {}",
                match m {
                    compare::Mismatch::Width => "width",
                    compare::Mismatch::Height => "height",
                    compare::Mismatch::DisplayClass => "display class",
                }
            )
        })
}

/// `compare.jsonl`'s text: a line per entry, `name` and the summary's
/// fields, or `name` and `error`.
fn compare_lines(compared: &[(String, Result<compare::Summary, String>)]) -> String {
    let mut text = String::new();
    for (name, result) in compared {
        let mut line = match result {
            Ok(summary) => summary.to_json(),
            Err(e) => serde_json::json!({ "error": e }),
        };
        let mut object = serde_json::Map::new();
        object.insert("name".into(), name.clone().into());
        if let Some(fields) = line.as_object_mut() {
            object.append(fields);
        }
        text.push_str(&serde_json::Value::Object(object).to_string());
        text.push('\n');
    }
    text
}

/// The longest file stem a request may name.
const MAX_NAME: usize = 128;

fn name_defect(name: &str) -> Option<String> {
    let mut chars = name.chars();
    let first_ok = chars.next().is_some_and(|c| c.is_ascii_alphanumeric());
    let rest_ok = chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if first_ok && rest_ok && name.len() <= MAX_NAME {
        None
    } else {
        Some(format!(
            "name {name:?} must be 1 to {MAX_NAME} of A-Z a-z 0-9 . _ - starting with a letter or digit (it names the output file)"
        ))
    }
}

/// The requests of a JSON Lines manifest: one request object per line with a
/// `"name"` (blank lines are skipped). A line that is not such an object is
/// an item with a defect, so that it is reported, not silently dropped; a
/// name used twice is a defect of its second use.
pub fn read_manifest(path: &Path) -> Result<Vec<Item>, BatchError> {
    let text = std::fs::read_to_string(path).map_err(|source| BatchError::Read {
        path: path.display().to_string(),
        source,
    })?;
    let mut items = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (index, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let source = format!("{}:{}", path.display(), index + 1);
        let mut item = Item {
            name: format!("line-{}", index + 1),
            body: Vec::new(),
            source,
            defect: None,
        };
        match serde_json::from_str::<serde_json::Value>(line) {
            Ok(serde_json::Value::Object(mut object)) => match object.remove("name") {
                Some(serde_json::Value::String(name)) => {
                    item.defect = name_defect(&name).or_else(|| {
                        (!seen.insert(name.clone()))
                            .then(|| format!("name {name:?} is used by an earlier line"))
                    });
                    item.name = name;
                    item.body = serde_json::to_vec(&object).unwrap_or_default();
                }
                _ => {
                    item.defect =
                        Some("each line needs a string \"name\" (the output's file stem)".into())
                }
            },
            Ok(_) => {
                item.defect =
                    Some("each line must be a JSON object (a request with a \"name\")".into())
            }
            Err(e) => item.defect = Some(format!("not JSON: {e}")),
        }
        items.push(item);
    }
    Ok(items)
}

/// The requests of a directory: every `*.json` file, named by its stem, in
/// name order.
pub fn read_directory(dir: &Path) -> Result<Vec<Item>, BatchError> {
    let read_error = |source| BatchError::Read {
        path: dir.display().to_string(),
        source,
    };
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(read_error)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json") && p.is_file())
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|path| {
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let body = std::fs::read(&path).map_err(|source| BatchError::Read {
                path: path.display().to_string(),
                source,
            })?;
            Ok(Item {
                defect: name_defect(&name),
                name,
                body,
                source: path.display().to_string(),
            })
        })
        .collect()
}

/// The items of shard `shard` (all with `None`), in library order.
pub fn select(items: Vec<Item>, shard: Option<Shard>) -> Vec<Item> {
    match shard {
        None => items,
        Some(Shard { k, n }) => items
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % n == k)
            .map(|(_, item)| item)
            .collect(),
    }
}

/// Renders `items` into `out_dir`, several at once (each render also uses
/// every core), calling `progress(done, total, failed)` after each; with
/// a `baseline`, compares each PNG with it and writes [`COMPARE_FILE`]
/// (`failed` then counts comparisons that did not pass too).
pub fn render_many(
    items: &[Item],
    out_dir: &Path,
    force: bool,
    baseline: Option<&Baseline>,
    progress: &(dyn Fn(usize, usize, usize) + Sync),
) -> Summary {
    let (done, failed) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let outcomes: Vec<(Outcome, Option<Result<compare::Summary, String>>)> = items
        .par_iter()
        .map(|item| {
            let outcome = render_one(item, out_dir, force);
            let compared = baseline.map(|baseline| match &outcome {
                Outcome::Rendered | Outcome::Skipped => compare_with(&item.name, out_dir, baseline),
                Outcome::Invalid(e) | Outcome::Failed(e) => Err(e.clone()),
            });
            let bad = matches!(outcome, Outcome::Invalid(_) | Outcome::Failed(_))
                || compared
                    .as_ref()
                    .is_some_and(|c| !c.as_ref().is_ok_and(|s| s.pass));
            let failed = failed.fetch_add(usize::from(bad), Ordering::Relaxed) + usize::from(bad);
            progress(
                done.fetch_add(1, Ordering::Relaxed) + 1,
                items.len(),
                failed,
            );
            (outcome, compared)
        })
        .collect();
    let mut summary = Summary::default();
    for (item, (outcome, compared)) in items.iter().zip(outcomes) {
        match outcome {
            Outcome::Rendered => summary.rendered += 1,
            Outcome::Skipped => summary.skipped += 1,
            Outcome::Invalid(e) => summary.invalid.push((item.source.clone(), e)),
            Outcome::Failed(e) => summary.failed.push((item.source.clone(), e)),
        }
        if let Some(compared) = compared {
            summary.compared.push((item.name.clone(), compared));
        }
    }
    if baseline.is_some() {
        let path = out_dir.join(COMPARE_FILE);
        if let Err(e) = write_atomically(&path, compare_lines(&summary.compared).as_bytes()) {
            summary
                .failed
                .push((path.display().to_string(), format!("writing: {e}")));
        }
    }
    summary
}

/// The SHA-256 of `bytes`, hex.
fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Renders one request, unless its file is already there.
pub fn render_one(item: &Item, out_dir: &Path, force: bool) -> Outcome {
    if let Some(defect) = &item.defect {
        return Outcome::Invalid(defect.clone());
    }
    let request = match Request::parse(&item.body) {
        Ok(request) => request,
        Err(e) => return Outcome::Invalid(e.to_string()),
    };
    let output = request.output();
    // The request's format, else the one its space has (PNG first), as the
    // service's negotiation picks without an Accept.
    let format = output.format.unwrap_or_else(|| output.space.first_format());
    let encoding = match output.encoding(format) {
        Ok(encoding) => encoding,
        Err(no) => return Outcome::Invalid(no.error().to_string()),
    };
    let file = format!("{}.{}", item.name, format.name());
    let output = out_dir.join(&file);
    let sum = out_dir.join(".swatch").join(format!("{file}.sum"));
    let hash = request.hash(&encoding);
    if !force && up_to_date(&output, &sum, &hash) {
        return Outcome::Skipped;
    }
    // Straight into the temporary that replaces `output` (an EXR's blocks as
    // they are encoded), hashed from the temporary before the rename.
    let mut file_sum = String::new();
    let written = replace_atomically(&output, |file| {
        request.run_into_file(&encoding, file)?;
        file_sum = sha256_of_file(file)?;
        Ok::<_, job::JobError>(())
    });
    match written {
        Ok(()) => {}
        Err(job::JobError::Write(e)) => {
            return Outcome::Failed(format!("writing {}: {e}", output.display()))
        }
        Err(e) => return Outcome::Failed(e.to_string()),
    }
    let record = format!("request {hash}\nfile {file_sum}\n");
    let recorded = std::fs::create_dir_all(out_dir.join(".swatch"))
        .and_then(|()| write_atomically(&sum, record.as_bytes()));
    match recorded {
        Ok(()) => Outcome::Rendered,
        Err(e) => Outcome::Failed(format!("writing {}: {e}", sum.display())),
    }
}

/// The SHA-256 of a file's bytes from its start, hex, read in pieces.
fn sha256_of_file(file: &mut std::fs::File) -> std::io::Result<String> {
    use std::io::{Read, Seek};
    file.rewind()?;
    let mut hasher = Sha256::new();
    let mut buffer = vec![0; 1 << 20];
    loop {
        match file.read(&mut buffer)? {
            0 => break,
            n => hasher.update(&buffer[..n]),
        }
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

/// A library entry: a render request (a still or a turntable) or a contact
/// sheet, told apart by the sheet's own fields (a render request refuses
/// them as unknown).
enum Request {
    Render(Box<scene::Scene>),
    Sheet(scene::Sheet),
}

impl Request {
    fn parse(body: &[u8]) -> Result<Request, scene::Error> {
        let sheet = serde_json::from_slice::<serde_json::Value>(body)
            .ok()
            .and_then(|v| {
                v.as_object().map(|o| {
                    ["base", "cells", "sweep"]
                        .iter()
                        .any(|k| o.contains_key(*k))
                })
            })
            .unwrap_or(false);
        if sheet {
            scene::parse_sheet(body, &scene::Limits::default()).map(Request::Sheet)
        } else {
            scene::parse(body).map(|s| Request::Render(Box::new(s)))
        }
    }

    /// The output every image of the request has.
    fn output(&self) -> &scene::Output {
        match self {
            Request::Render(scene) => &scene.output,
            Request::Sheet(sheet) => &sheet.first().output,
        }
    }

    fn hash(&self, encoding: &crate::encode::Encoding) -> String {
        match self {
            Request::Render(scene) => job::request_hash(scene, encoding),
            Request::Sheet(sheet) => job::sheet_hash(sheet, encoding),
        }
    }

    /// The request's file into `file` ([`job::run_into_file`], [`job::run_sheet_into_file`]).
    fn run_into_file(
        &self,
        encoding: &crate::encode::Encoding,
        file: &mut std::fs::File,
    ) -> Result<(), job::JobError> {
        let options = job::Options::default();
        match self {
            Request::Render(scene) => job::run_into_file(scene, encoding, &options, file),
            Request::Sheet(sheet) => job::run_sheet_into_file(sheet, encoding, &options, file),
        }
    }
}

/// Whether `output` holds what `sum` recorded for a request hashing to `request`.
fn up_to_date(output: &Path, sum: &Path, request: &str) -> bool {
    let Ok(record) = std::fs::read_to_string(sum) else {
        return false;
    };
    let field = |key: &str| {
        record
            .lines()
            .find_map(|l| l.strip_prefix(key)?.strip_prefix(' '))
            .map(str::to_owned)
    };
    if field("request").as_deref() != Some(request) {
        return false;
    }
    std::fs::read(output).is_ok_and(|bytes| field("file") == Some(sha256_hex(&bytes)))
}

/// Writes through a temporary file in the same directory and renames it, so a
/// failure never leaves a partial file under the requested name.
///
/// No fsync: the rename already makes the result all-or-nothing for every
/// reader, and a render is reproducible from its request, so paying ~0.7 ms
/// per file (a tenth of a preview's budget) for durability across a power loss
/// buys nothing a caller needs.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    replace_atomically(path, |file| file.write_all(bytes))
}

/// [`write_atomically`] for a file that `write` writes itself, from its
/// start (it may seek, and read back what it wrote): `path` is replaced by it
/// only when `write` succeeds, and the temporary is removed otherwise,
/// whatever `write` left in it.
pub fn replace_atomically<E: From<std::io::Error>>(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> Result<(), E>,
) -> Result<(), E> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "the output path has no file name",
        )
    })?;
    // Unique per process and thread: parallel jobs never share a temporary.
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let tmp = dir.join(format!(
        ".{}.{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        // Readable too: a writer may read back what it wrote (a hash).
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)?;
        write(&mut file)?;
        drop(file);
        std::fs::rename(&tmp, path).map_err(E::from)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
