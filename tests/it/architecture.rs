//! The code map in `src/lib.rs` is true: every `crate::…` path in a module's
//! code (and every `super::` path that leaves the module) names a module the
//! map lets it import, no module re-exports another's items, and each crate
//! of the map's external list is named only where the list says
//! (rust-analyzer's tidy tests are the model). Both lists are read from
//! lib.rs itself, so it is the one place they are written.

use crate::support;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// `left -> right, right` lines of the ```text block after `heading` in
/// lib.rs, a line's `(…)` comment dropped; a right side may continue on the
/// next line (a left side alone on its line).
fn arrows(heading: &str) -> Vec<(Vec<String>, Vec<String>)> {
    let lib = String::from_utf8(support::read(&support::root().join("src/lib.rs"))).expect("utf-8");
    let section = lib
        .split(heading)
        .nth(1)
        .expect("the heading in src/lib.rs");
    let block = section
        .split("//! ```text\n")
        .nth(1)
        .and_then(|rest| rest.split("//! ```\n").next())
        .expect("a ```text block under the heading");
    let list = |side: &str| -> Vec<String> {
        side.split(',')
            .map(|m| m.trim().to_owned())
            .filter(|m| !m.is_empty() && m != "nothing")
            .collect()
    };
    let mut out: Vec<(Vec<String>, Vec<String>)> = Vec::new();
    let mut pending_left: Option<Vec<String>> = None;
    for line in block.lines() {
        let line = line.trim_start_matches("//!").trim();
        let line = line.split('(').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        match line.split_once("->") {
            Some((left, right)) => {
                let left = match (left.trim().is_empty(), pending_left.take()) {
                    (true, Some(pending)) => pending,
                    _ => list(left),
                };
                out.push((left, list(right)));
            }
            None => pending_left = Some(list(line)),
        }
    }
    out
}

/// `module -> allowed imports`, from the `# Layout` block.
fn code_map() -> BTreeMap<String, BTreeSet<String>> {
    let mut map = BTreeMap::new();
    for (left, right) in arrows("# Layout") {
        for module in left {
            let module = module.trim_end_matches(".rs").to_owned();
            map.insert(module, right.iter().cloned().collect());
        }
    }
    map
}

/// `external crate -> where it may be named`, from `# External crates`.
fn crate_map() -> BTreeMap<String, Vec<String>> {
    let mut map = BTreeMap::new();
    for (left, right) in arrows("# External crates") {
        for name in left {
            map.insert(name, right.clone());
        }
    }
    map
}

/// A source file: its path under `src/` (with `/`) and its code.
pub(crate) struct Source {
    pub(crate) path: String,
    pub(crate) code: String,
}

impl Source {
    /// The top-level module (`main` for main.rs).
    fn module(&self) -> &str {
        let first = self.path.split('/').next().unwrap_or("");
        first.trim_end_matches(".rs")
    }

    /// How many modules deep the file is: `job.rs` and `render/mod.rs` are
    /// 1 (`crate::job`), `render/tracer.rs` 2, `scene/wire/lower.rs` 3.
    fn depth(&self) -> usize {
        let parts: Vec<&str> = self.path.split('/').collect();
        let last = parts.last().copied().unwrap_or("");
        parts.len() - usize::from(last == "mod.rs")
    }

    /// Whether `entry` of the crate list (a module, or a path under src/)
    /// covers this file.
    fn is_under(&self, entry: &str) -> bool {
        self.path == entry
            || self.path.starts_with(&format!("{entry}/"))
            || (!entry.contains('/') && self.module() == entry.trim_end_matches(".rs"))
    }
}

fn rust_files(dir: &Path, src: &Path, out: &mut Vec<Source>) {
    for entry in std::fs::read_dir(dir).expect("read src") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, src, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let relative = path.strip_prefix(src).expect("under src");
            out.push(Source {
                path: relative.to_string_lossy().replace('\\', "/"),
                code: String::from_utf8(support::read(&path)).expect("utf-8"),
            });
        }
    }
}

pub(crate) fn sources() -> Vec<Source> {
    let src = support::root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &src, &mut files);
    files.sort_by(|a, b| a.path.cmp(&b.path));
    files
}

/// The code lines of a file: comments and string-only lines left out.
pub(crate) fn code_lines(code: &str) -> impl Iterator<Item = &str> {
    code.lines()
        .map(str::trim_start)
        .filter(|line| !line.starts_with("//"))
}

/// The identifier that starts `piece`.
pub(crate) fn ident(piece: &str) -> String {
    piece
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
        .collect()
}

/// Every top-level module a file's paths reach: `crate::name` (`swatch::name`
/// in main.rs), and `super::…::name` where the `super`s climb to the root.
fn imports(file: &Source) -> BTreeSet<String> {
    let prefix = if file.module() == "main" {
        "swatch"
    } else {
        "crate"
    };
    let mut found = BTreeSet::new();
    // An inline `mod name {` (a file's tests, at its end) is one level deeper.
    let mut depth = file.depth();
    for line in code_lines(&file.code) {
        if line.starts_with("mod ") && line.ends_with('{') {
            depth += 1;
        }
        assert!(
            !line.contains(&format!("{prefix}::{{")),
            "name one module per `{prefix}::` path, so the map can be checked: {line}"
        );
        for piece in line.split(&format!("{prefix}::")).skip(1) {
            let name = ident(piece);
            if !name.is_empty() {
                found.insert(name);
            }
        }
        // `super::super::x` from `a/b.rs` (depth 2) is `crate::x`.
        for (at, _) in line.match_indices("super::") {
            if at > 0 && line[..at].ends_with("super::") {
                continue; // inside a chain already counted
            }
            let mut rest = &line[at..];
            let mut climbs = 0;
            while let Some(next) = rest.strip_prefix("super::") {
                climbs += 1;
                rest = next;
            }
            if climbs >= depth {
                let name = ident(rest);
                if !name.is_empty() && name != "super" {
                    found.insert(name);
                }
            }
        }
    }
    found
}

/// `pub use crate::other::…` (any `pub` visibility) in a file of a module
/// other than `other`: a re-export, which would let importers reach `other`
/// under this module's name.
fn re_exports(file: &Source) -> Vec<String> {
    let mut found = Vec::new();
    for line in code_lines(&file.code) {
        let Some(rest) = line.strip_prefix("pub") else {
            continue;
        };
        let rest = rest.trim_start();
        let rest = match rest.strip_prefix('(') {
            Some(r) => r
                .split_once(')')
                .map_or("", |(_, after)| after)
                .trim_start(),
            None => rest,
        };
        let Some(path) = rest.strip_prefix("use crate::") else {
            continue;
        };
        let target = ident(path);
        if target != file.module() {
            found.push(target);
        }
    }
    found
}

/// Every break of the code map and of the re-export rule in `files`.
fn map_violations(files: &[Source], map: &BTreeMap<String, BTreeSet<String>>) -> Vec<String> {
    let mut violations = Vec::new();
    for file in files.iter().filter(|f| f.module() != "lib") {
        let module = file.module();
        let Some(allowed) = map.get(module) else {
            violations.push(format!("src/lib.rs's code map has no line for `{module}`"));
            continue;
        };
        for import in imports(file) {
            // The tests' generator is compiled into test builds only, so no
            // release code can depend on it through this exception.
            let test_only = import == "test_rng";
            if import != module && !allowed.contains(&import) && !test_only {
                violations.push(format!("src/{}: {module} -> {import}", file.path));
            }
        }
        for target in re_exports(file) {
            violations.push(format!(
                "src/{}: {module} re-exports {target} (import from {target} itself)",
                file.path
            ));
        }
    }
    violations
}

/// Every file that names an external crate of the list outside its places.
fn crate_violations(files: &[Source], crates: &BTreeMap<String, Vec<String>>) -> Vec<String> {
    let mut violations = Vec::new();
    for file in files {
        for (name, places) in crates {
            let path = format!("{name}::");
            let named = code_lines(&file.code).any(|line| {
                line.match_indices(&path).any(|(at, _)| {
                    let before = line[..at].chars().next_back();
                    // `::png::` (an absolute path) counts; `encode::png::` does not.
                    let absolute = line[..at].ends_with("::")
                        && !line[..at - 2].ends_with(|c: char| c.is_alphanumeric() || c == '_');
                    absolute || !before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':')
                })
            });
            if named && !places.iter().any(|p| file.is_under(p)) {
                violations.push(format!(
                    "src/{}: names {name} (only in {places:?})",
                    file.path
                ));
            }
        }
    }
    violations
}

#[test]
fn every_module_imports_only_what_the_code_map_allows() {
    let files = sources();
    assert!(files.len() >= 50, "only {} files read", files.len());
    let violations = map_violations(&files, &code_map());
    assert!(
        violations.is_empty(),
        "imports the code map does not allow:\n{}",
        violations.join("\n")
    );
    // Every module of the crate has a line, and every line names a module.
    let modules: BTreeSet<String> = files
        .iter()
        .map(|f| f.module().to_owned())
        .filter(|m| m != "lib")
        .collect();
    let mapped: BTreeSet<String> = code_map().keys().cloned().collect();
    assert_eq!(modules, mapped, "the code map's modules are the crate's");
}

#[test]
fn every_external_crate_of_the_list_is_named_only_where_it_says() {
    let files = sources();
    let crates = crate_map();
    assert!(crates.contains_key("axum") && crates.contains_key("serde"));
    let violations = crate_violations(&files, &crates);
    assert!(
        violations.is_empty(),
        "external crates named outside their places:\n{}",
        violations.join("\n")
    );
    // Each listed crate is named somewhere, so the list cannot go stale.
    for name in crates.keys() {
        let used = files.iter().any(|f| {
            crate_violations(
                std::slice::from_ref(f),
                &BTreeMap::from([(name.clone(), vec![])]),
            )
            .len()
                == 1
        });
        assert!(used, "{name} is listed but named nowhere in src/");
    }
}

fn source(path: &str, code: &str) -> Source {
    Source {
        path: path.to_owned(),
        code: code.to_owned(),
    }
}

#[test]
fn the_checker_sees_a_forbidden_import() {
    let code =
        "use crate::film::Film;\n// crate::server in a comment\nlet x = crate::scene::parse(b);\n";
    let found = imports(&source("encode/png/mod.rs", code));
    assert_eq!(
        found,
        BTreeSet::from(["film".to_owned(), "scene".to_owned()])
    );
    let map = code_map();
    assert!(
        !map["encode"].contains("scene"),
        "encode must not import scene"
    );
    assert!(
        !map["geometry"].contains("scene"),
        "geometry must not import scene"
    );
    let violations = map_violations(&[source("encode/png/mod.rs", code)], &map);
    assert_eq!(violations, ["src/encode/png/mod.rs: encode -> scene"]);
}

#[test]
fn the_checker_sees_an_import_through_super_that_leaves_the_module() {
    let map = code_map();
    // From render/tracer.rs (depth 2) `super::super::server` is crate::server.
    let file = source(
        "render/tracer.rs",
        "use super::super::server::app;\nuse super::shading::Real;\n",
    );
    assert_eq!(imports(&file), BTreeSet::from(["server".to_owned()]));
    assert_eq!(
        map_violations(&[file], &map),
        ["src/render/tracer.rs: render -> server"]
    );
    // From job.rs (depth 1) one `super` is the crate root.
    let file = source("job.rs", "use super::server::AppState;\n");
    assert_eq!(map_violations(&[file], &map), ["src/job.rs: job -> server"]);
    // In a file's tests module `super` is the file's own module.
    let file = source(
        "job.rs",
        "mod tests {\n    use super::run;\n    use super::super::render::x;\n",
    );
    assert_eq!(map_violations(&[file], &map), Vec::<String>::new());
}

#[test]
fn a_re_export_across_modules_is_refused() {
    let map = code_map();
    // scene may import geometry, but re-exporting it would let server (which
    // may not) reach geometry as `crate::scene::Preset`.
    let scene = source("scene/mod.rs", "pub use crate::geometry::Preset;\n");
    let server = source("server/routes.rs", "use crate::scene::Preset;\n");
    assert_eq!(
        map_violations(&[scene, server], &map),
        ["src/scene/mod.rs: scene re-exports geometry (import from geometry itself)"]
    );
    let restricted = source("render/mod.rs", "pub(crate) use crate::lanes::Isa;\n");
    assert_eq!(map_violations(&[restricted], &map).len(), 1);
    // Re-exporting a module's own items is its business.
    let own = source(
        "scene/mod.rs",
        "pub use crate::scene::wire::parse;\npub use wire::Limits;\n",
    );
    assert!(map_violations(&[own], &map).is_empty());
}

#[test]
fn the_checker_sees_an_external_crate_out_of_place() {
    let crates = crate_map();
    let render = source(
        "render/mod.rs",
        "let rt = tokio::runtime::Builder::new_multi_thread();\n",
    );
    let png = source("job.rs", "let e = ::png::Encoder::new(w, 1, 1);\n");
    let encode = source(
        "encode/png/frame.rs",
        "let e = ::png::Encoder::new(w, 1, 1);\n",
    );
    let nested = source("job.rs", "use crate::encode::png::PngOptions;\n");
    assert_eq!(
        crate_violations(&[render, png, encode, nested], &crates),
        [
            "src/render/mod.rs: names tokio (only in [\"server\"])",
            "src/job.rs: names png (only in [\"encode\"])",
        ]
    );
}
