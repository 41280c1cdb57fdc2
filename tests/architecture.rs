//! The code map in `src/lib.rs` is true: every `crate::…` path in a module's
//! code names a module that the map lets it import (rust-analyzer's tidy tests
//! are the model). The map is read from lib.rs itself, so it is the one place
//! the allowed dependencies are written.

mod support;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// `module -> allowed imports`, from the ```text block of lib.rs's `# Layout`.
fn code_map() -> BTreeMap<String, BTreeSet<String>> {
    let lib = String::from_utf8(support::read(&support::root().join("src/lib.rs"))).expect("utf-8");
    let block = lib
        .split("//! ```text\n")
        .nth(1)
        .and_then(|rest| rest.split("//! ```\n").next())
        .expect("a code map block in src/lib.rs");
    let mut map = BTreeMap::new();
    for line in block.lines() {
        let line = line.trim_start_matches("//!").trim();
        let Some((left, right)) = line.split_once("->") else {
            continue;
        };
        let right = right.split('(').next().unwrap_or("");
        let allowed: BTreeSet<String> = right
            .split(',')
            .map(|m| m.trim().to_owned())
            .filter(|m| !m.is_empty() && m != "nothing")
            .collect();
        for module in left.split(',') {
            let module = module.trim().trim_end_matches(".rs").to_owned();
            map.insert(module, allowed.clone());
        }
    }
    map
}

/// The top-level module a source file belongs to (`main` for main.rs).
fn module_of(path: &Path, src: &Path) -> String {
    let relative = path.strip_prefix(src).expect("under src");
    let first = relative.components().next().expect("a component");
    let name = first.as_os_str().to_string_lossy();
    name.trim_end_matches(".rs").to_owned()
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read src") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Every module named by a `crate::name` or `swatch::name` path outside comments.
fn imports(code: &str, prefix: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    for line in code.lines() {
        let line = line.trim_start();
        if line.starts_with("//") {
            continue;
        }
        assert!(
            !line.contains(&format!("{prefix}::{{")),
            "name one module per `{prefix}::` path, so the map can be checked: {line}"
        );
        for piece in line.split(&format!("{prefix}::")).skip(1) {
            let name: String = piece
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                found.insert(name);
            }
        }
    }
    found
}

#[test]
fn every_module_imports_only_what_the_code_map_allows() {
    let map = code_map();
    let src = support::root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut checked = 0;
    let mut violations = Vec::new();
    for file in &files {
        let module = module_of(file, &src);
        if module == "lib" {
            continue;
        }
        let allowed = map
            .get(&module)
            .unwrap_or_else(|| panic!("src/lib.rs's code map has no line for `{module}`"));
        let code = String::from_utf8(support::read(file)).expect("utf-8");
        let prefix = if module == "main" { "swatch" } else { "crate" };
        for import in imports(&code, prefix) {
            if import != module && !allowed.contains(&import) {
                violations.push(format!("{}: {module} -> {import}", file.display()));
            }
        }
        checked += 1;
    }
    assert!(
        violations.is_empty(),
        "imports the code map does not allow:\n{}",
        violations.join("\n")
    );
    assert!(checked >= 30, "only {checked} files checked");
    // Every module of the crate has a line, and every line names a module.
    let modules: BTreeSet<String> = files
        .iter()
        .map(|f| module_of(f, &src))
        .filter(|m| m != "lib")
        .collect();
    let mapped: BTreeSet<String> = map.keys().cloned().collect();
    assert_eq!(modules, mapped, "the code map's modules are the crate's");
}

#[test]
fn the_checker_sees_a_forbidden_import() {
    let code =
        "use crate::film::Film;\n// crate::server in a comment\nlet x = crate::scene::parse(b);\n";
    let found = imports(code, "crate");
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
}
