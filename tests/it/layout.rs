//! The shape of `src/` holds: no import circle between files, no file or
//! function past its size, no `#[path]`, no test that writes into `src/`,
//! and the lane `min`/`max`/`abs` written only in `src/lanes/` (the rules
//! of issue 43; `../shared/style.md` rules 11 – 13).

use std::collections::{BTreeMap, BTreeSet};

use crate::architecture::{code_lines, ident, sources, Source};

/// Most code lines (not blank, not comments) a file may have.
const FILE_CODE_LINES: usize = 600;
/// Most code lines a room of the ACES 2.0 folder may have.
const ACES_ROOM_CODE_LINES: usize = 400;
/// Most code lines a function may span, its signature and braces included.
const FUNCTION_CODE_LINES: usize = 80;
/// Files written by `cargo run -p bake`, which no size rule holds.
const GENERATED: [&str; 1] = ["colour/aces2/baked.rs"];

/// The module path of a file: `render/tracer.rs` is `[render, tracer]`,
/// `render/adaptive/mod.rs` `[render, adaptive]`, `lib.rs` and `main.rs` `[]`.
fn module_path(file: &str) -> Vec<String> {
    let mut parts: Vec<String> = file.split('/').map(str::to_owned).collect();
    let last = parts.pop().unwrap_or_default();
    if last != "mod.rs" && last != "lib.rs" && last != "main.rs" {
        parts.push(last.trim_end_matches(".rs").to_owned());
    }
    parts
}

/// The file of the deepest module along `path` that the tree has.
fn file_of(path: &[String], files: &BTreeSet<String>) -> Option<String> {
    let mut found = None;
    for depth in 1..=path.len() {
        let joined = path[..depth].join("/");
        let file = [format!("{joined}.rs"), format!("{joined}/mod.rs")]
            .into_iter()
            .find(|f| files.contains(f));
        match file {
            Some(f) => found = Some(f),
            None => break,
        }
    }
    found
}

/// Each file's imports of other files: every `crate::…` path, `super::…`
/// chain and child module path (`mod x;` then `x::…`), resolved to the
/// deepest file the tree has. A file's own enclosing modules (its `mod.rs`
/// parents, `lib.rs`) are scope, not imports: a child may use the traits
/// its parent defines while the parent dispatches to it.
fn file_imports(files: &[Source]) -> BTreeMap<String, BTreeSet<String>> {
    let names: BTreeSet<String> = files.iter().map(|f| f.path.clone()).collect();
    let mut graph = BTreeMap::new();
    for file in files.iter().filter(|f| f.path != "main.rs") {
        let own = module_path(&file.path);
        let children: Vec<String> = code_lines(&file.code)
            .filter_map(|l| l.trim_start_matches("pub ").strip_prefix("mod "))
            .filter_map(|rest| rest.strip_suffix(';').map(str::to_owned))
            .collect();
        let mut here = own.clone();
        let mut reached = BTreeSet::new();
        for line in code_lines(&file.code) {
            if line.starts_with("mod ") && line.ends_with('{') {
                here.push(ident(&line[4..]));
            }
            let mut targets: Vec<Vec<String>> = Vec::new();
            for piece in line.split("crate::").skip(1) {
                targets.push(segments(piece));
            }
            for (at, _) in line.match_indices("super::") {
                if at > 0 && line[..at].ends_with("super::") {
                    continue;
                }
                let mut rest = &line[at..];
                let mut base = here.clone();
                while let Some(next) = rest.strip_prefix("super::") {
                    base.pop();
                    rest = next;
                }
                base.extend(segments(rest));
                targets.push(base);
            }
            for child in &children {
                for (at, _) in line.match_indices(&format!("{child}::")) {
                    let before = line[..at].chars().next_back();
                    if !before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                        let mut path = own.clone();
                        path.extend(segments(&line[at..]));
                        targets.push(path);
                    }
                }
            }
            for target in targets {
                let Some(to) = file_of(&target, &names) else {
                    continue;
                };
                let enclosing = own.starts_with(&module_path(&to)) || to == "lib.rs";
                if to != file.path && !enclosing {
                    reached.insert(to);
                }
            }
        }
        graph.insert(file.path.clone(), reached);
    }
    graph
}

/// The identifiers of a path's segments: `a::b::{c, d}` gives `[a, b]`.
fn segments(piece: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = piece;
    loop {
        let name = ident(rest);
        if name.is_empty() || name == "super" || name == "self" {
            break;
        }
        rest = &rest[name.len()..];
        out.push(name);
        match rest.strip_prefix("::") {
            Some(next) => rest = next,
            None => break,
        }
    }
    out
}

/// Every import circle of `graph`: for each file that reaches, through
/// others, a file that imports it, the shortest such loop.
fn circles(graph: &BTreeMap<String, BTreeSet<String>>) -> BTreeSet<Vec<String>> {
    let mut found = BTreeSet::new();
    for start in graph.keys() {
        // Breadth-first from `start`'s imports back to `start`.
        let mut previous: BTreeMap<String, String> = BTreeMap::new();
        let mut queue: std::collections::VecDeque<String> = graph[start].iter().cloned().collect();
        for next in &graph[start] {
            previous.insert(next.clone(), start.clone());
        }
        while let Some(at) = queue.pop_front() {
            if at == *start {
                let mut lap = vec![start.clone()];
                let mut back = previous[start].clone();
                while back != *start {
                    lap.push(back.clone());
                    back = previous[&back].clone();
                }
                lap.reverse();
                // One rotation per circle: the smallest file first.
                let first = lap
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, f)| *f)
                    .map_or(0, |(i, _)| i);
                lap.rotate_left(first);
                found.insert(lap);
                break;
            }
            for next in graph.get(&at).into_iter().flatten() {
                if !previous.contains_key(next) {
                    previous.insert(next.clone(), at.clone());
                    queue.push_back(next.clone());
                }
            }
        }
    }
    found
}

#[test]
fn no_file_reaches_a_file_that_imports_it() {
    let graph = file_imports(&sources());
    assert!(graph.len() >= 50, "only {} files read", graph.len());
    let edges: usize = graph.values().map(BTreeSet::len).sum();
    assert!(edges >= 100, "only {edges} imports seen");
    let found: Vec<String> = circles(&graph)
        .into_iter()
        .map(|c| c.join(" -> "))
        .collect();
    assert!(found.is_empty(), "import circles:\n{}", found.join("\n"));
}

#[test]
fn the_circle_check_sees_a_circle_through_super_and_a_child_module() {
    let source = |path: &str, code: &str| Source {
        path: path.to_owned(),
        code: code.to_owned(),
    };
    let files = [
        source(
            "render/mod.rs",
            "mod adaptive;\nmod tracer;\nuse tracer::Tracer;\n",
        ),
        source(
            "render/tracer.rs",
            "use super::adaptive::run;\nuse super::Cancelled;\n",
        ),
        source("render/adaptive/mod.rs", "mod rows;\nuse rows::Row;\n"),
        source(
            "render/adaptive/rows.rs",
            "use crate::render::tracer::Tracer;\n",
        ),
    ];
    let graph = file_imports(&files);
    // A parent is scope, not an import: render/tracer.rs -> render/mod.rs is
    // no edge, render/mod.rs -> render/tracer.rs is.
    assert_eq!(
        graph["render/tracer.rs"],
        BTreeSet::from(["render/adaptive/mod.rs".to_owned()])
    );
    assert!(graph["render/mod.rs"].contains("render/tracer.rs"));
    let found = circles(&graph);
    assert_eq!(
        found,
        BTreeSet::from([vec![
            "render/adaptive/mod.rs".to_owned(),
            "render/adaptive/rows.rs".to_owned(),
            "render/tracer.rs".to_owned(),
        ]])
    );
}

/// `(start line, code lines, name)` of each `fn` in `code` whose body spans
/// more than `limit` code lines, braces matched outside strings and comments.
fn long_functions(code: &str, limit: usize) -> Vec<(usize, usize, String)> {
    let bare = skeleton(code);
    let lines: Vec<&str> = bare.lines().collect();
    let originals: Vec<&str> = code.lines().collect();
    let mut found = Vec::new();
    for (start, line) in lines.iter().enumerate() {
        let trimmed = line.trim_start();
        let Some(at) = trimmed.find("fn ") else {
            continue;
        };
        let qualifiers = [
            "pub",
            "pub(crate)",
            "pub(super)",
            "const",
            "unsafe",
            "async",
        ];
        if !trimmed[..at]
            .split_whitespace()
            .all(|w| qualifiers.contains(&w))
        {
            continue;
        }
        let name = ident(&trimmed[at + 3..]);
        let (mut depth, mut opened, mut counted) = (0i64, false, 0);
        for (body_line, original) in lines[start..].iter().zip(&originals[start..]) {
            if !opened && body_line.trim_end().ends_with(';') {
                break; // a declaration without a body
            }
            let text = original.trim();
            if !text.is_empty() && !text.starts_with("//") {
                counted += 1;
            }
            for c in body_line.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        opened = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if opened && depth == 0 {
                break;
            }
        }
        if counted > limit {
            found.push((start + 1, counted, name));
        }
    }
    found
}

/// `code` with its comments, strings (raw ones too) and character literals
/// removed but for their line breaks: what is left of a brace is code.
fn skeleton(code: &str) -> String {
    let chars: Vec<char> = code.chars().collect();
    let mut out = String::with_capacity(code.len());
    let mut i = 0;
    while i < chars.len() {
        let rest = &chars[i..];
        let starts = |s: &str| rest.iter().take(s.chars().count()).copied().eq(s.chars());
        let end = if starts("//") {
            rest.iter().position(|c| *c == '\n').unwrap_or(rest.len())
        } else if starts("/*") {
            (2..=rest.len())
                .find(|&k| rest[k - 2..k] == ['*', '/'])
                .unwrap_or(rest.len())
        } else if starts("r#\"") || starts("r\"") {
            let hashes = rest[1..].iter().take_while(|c| **c == '#').count();
            let close: Vec<char> = std::iter::once('"')
                .chain(std::iter::repeat_n('#', hashes))
                .collect();
            (hashes + 2..rest.len())
                .find(|&k| rest[k..].starts_with(&close))
                .map_or(rest.len(), |k| k + close.len())
        } else if rest[0] == '"' {
            let mut k = 1;
            while k < rest.len() && rest[k] != '"' {
                k += if rest[k] == '\\' { 2 } else { 1 };
            }
            (k + 1).min(rest.len())
        } else if rest[0] == '\'' && rest.len() > 2 && (rest[2] == '\'' || rest[1] == '\\') {
            // A character literal ('{', '\n'); a lifetime has no closing quote.
            (2..rest.len().min(12))
                .find(|&k| rest[k] == '\'')
                .map_or(1, |k| k + 1)
        } else {
            out.push(rest[0]);
            i += 1;
            continue;
        };
        out.extend(rest[..end].iter().filter(|c| **c == '\n'));
        i += end.max(1);
    }
    out
}

#[test]
fn no_file_or_function_is_over_its_size() {
    let mut over = Vec::new();
    for file in sources() {
        if GENERATED.contains(&file.path.as_str()) {
            continue;
        }
        let lines = code_lines(&file.code)
            .filter(|l| !l.trim().is_empty())
            .count();
        let limit =
            if file.path.starts_with("colour/aces2/") && file.path != "colour/aces2/lanes.rs" {
                ACES_ROOM_CODE_LINES
            } else {
                FILE_CODE_LINES
            };
        if lines > limit {
            over.push(format!(
                "src/{}: {lines} code lines (at most {limit})",
                file.path
            ));
        }
        for (line, length, name) in long_functions(&file.code, FUNCTION_CODE_LINES) {
            over.push(format!(
                "src/{}:{line}: fn {name} spans {length} code lines (at most {FUNCTION_CODE_LINES})",
                file.path
            ));
        }
    }
    assert!(over.is_empty(), "too long:\n{}", over.join("\n"));
}

#[test]
fn the_size_check_counts_a_function_to_its_closing_brace() {
    let body: String = (0..81)
        .map(|i| format!("    let x{i} = \"{{\";\n"))
        .collect();
    let code = format!("fn short() {{}}\n\n/// doc\npub fn long() {{\n{body}}}\nfn after() {{}}\n");
    assert_eq!(long_functions(&code, 80), [(4, 83, "long".to_owned())]);
    assert!(long_functions(&code, 83).is_empty());
}

#[test]
fn no_path_attribute_no_test_writing_into_src_no_lane_min_max_abs_outside_lanes() {
    let mut broken = Vec::new();
    for file in sources() {
        for line in code_lines(&file.code) {
            if line.trim_start().starts_with("#[path") {
                broken.push(format!("src/{}: a #[path] attribute", file.path));
            }
            let writes = ["fs::write(", "File::create("]
                .iter()
                .any(|w| line.contains(w));
            if writes && line.contains("CARGO_MANIFEST_DIR") {
                broken.push(format!("src/{}: writes into the crate: {line}", file.path));
            }
            let lanes = file.path.starts_with("lanes/");
            for helper in ["fn min<", "fn max<", "fn abs<"] {
                if !lanes && line.contains(helper) {
                    broken.push(format!(
                        "src/{}: a lane helper `{helper}` outside src/lanes/",
                        file.path
                    ));
                }
            }
        }
    }
    // And none in the tests, benches and tools.
    let root = crate::support::root();
    let mut others = Vec::new();
    for dir in ["tests", "benches", "tools"] {
        rust_files_below(&root.join(dir), &mut others);
    }
    assert!(others.len() >= 30, "only {} files read", others.len());
    for path in others {
        let code = String::from_utf8(crate::support::read(&path)).expect("utf-8");
        if code_lines(&code).any(|l| l.trim_start().starts_with("#[path")) {
            broken.push(format!("{}: a #[path] attribute", path.display()));
        }
    }
    assert!(broken.is_empty(), "{}", broken.join("\n"));
}

/// Every `.rs` file below `dir` (build output left out).
fn rust_files_below(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries {
        let path = entry.expect("entry").path();
        if path.is_dir() && !path.ends_with("target") {
            rust_files_below(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}
