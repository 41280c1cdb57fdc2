//! The repository's documents: the contract's copy is the contract, links
//! between the front page and docs/ resolve, and the docs speak of the
//! project only (no commit hashes, no history of who measured what when).

use crate::support;

fn text(path: &str) -> String {
    String::from_utf8(support::read(&support::root().join(path))).expect("utf-8")
}

/// README.md and every Markdown page of docs/.
fn pages() -> Vec<std::path::PathBuf> {
    let root = support::root();
    let mut pages = vec![root.join("README.md")];
    for entry in std::fs::read_dir(root.join("docs")).expect("docs/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "md") {
            pages.push(path);
        }
    }
    pages.sort();
    pages
}

/// `docs/contract.md` is byte for byte the contract it copies, wherever the
/// original (`../shared/spec/render-api.md` beside the repository) is
/// present; a clone without it still has the copy, which must be the whole
/// contract (its title and every section through the v1.3 additions).
#[test]
fn the_contract_copy_is_the_contract() {
    let copy = text("docs/contract.md");
    assert!(
        copy.starts_with("# swatch render contract"),
        "not the contract"
    );
    for section in ["\n## 1.", "\n## 4.", "\n## 6.", "\n## 7.", "\n## 8."] {
        assert!(copy.contains(section), "the copy lacks section {section:?}");
    }
    let path = support::root().join("../shared/spec/render-api.md");
    match std::fs::read_to_string(&path) {
        Ok(original) => assert!(
            copy == original,
            "docs/contract.md differs from {}: copy it again",
            path.display()
        ),
        Err(_) => eprintln!("{} not here: the copy is checked alone", path.display()),
    }
}

/// Every relative link of README.md and of docs/*.md names a file that exists.
#[test]
fn every_relative_link_resolves() {
    let mut checked = 0;
    for page in &pages() {
        let body = String::from_utf8(support::read(page)).expect("utf-8");
        for link in body.split("](").skip(1) {
            let target = link.split(')').next().unwrap_or("");
            let file = target.split('#').next().unwrap_or("");
            if file.is_empty() || file.contains("://") {
                continue;
            }
            let path = page.parent().expect("a directory").join(file);
            assert!(path.exists(), "{}: broken link {target}", page.display());
            checked += 1;
        }
    }
    assert!(checked >= 10, "only {checked} links checked");
}

/// The docs carry current figures and how to reproduce them; history is git's.
#[test]
fn the_docs_name_no_session_and_no_commit() {
    // The contract is the project's as given, not ours to reword.
    for page in pages().iter().filter(|p| !p.ends_with("contract.md")) {
        let body = String::from_utf8(support::read(page)).expect("utf-8");
        // The browser's `sessionStorage` (where the playground keeps a key) is
        // the one technical use of the word.
        let words = body.to_lowercase().replace("sessionstorage", "");
        assert!(
            !words.contains("session"),
            "{} speaks of a session",
            page.display()
        );
        // A word of 7 to 40 lowercase hex digits with a digit and two letters
        // (one letter is a number's exponent: `741771852e`).
        for word in body.split(|c: char| !c.is_ascii_alphanumeric()) {
            let hex = (7..=40).contains(&word.len())
                && word
                    .chars()
                    .all(|c| c.is_ascii_digit() || ('a'..='f').contains(&c))
                && word.chars().any(|c| c.is_ascii_digit())
                && word.chars().filter(|c| c.is_ascii_alphabetic()).count() >= 2;
            assert!(!hex, "{} names a commit: {word}", page.display());
        }
    }
}

/// The rows of the Markdown table under the header line `header` in `page`.
fn table_rows<'a>(page: &'a str, header: &str) -> Vec<&'a str> {
    page.split(header)
        .nth(1)
        .unwrap_or_else(|| panic!("no table headed {header}"))
        .lines()
        .skip(2)
        .take_while(|line| line.starts_with('|'))
        .collect()
}

/// The backticked items of a table row's first cell.
fn first_cell_items(row: &str) -> Vec<&str> {
    let cell = row.trim_start_matches('|').split('|').next().unwrap_or("");
    cell.split('`').skip(1).step_by(2).collect()
}

/// The README's route table lists each `METHOD /path` of docs/openapi.json
/// and nothing else, and the router serves exactly those paths: a route
/// added, moved or dropped in one place fails here until all three agree.
#[test]
fn the_readme_route_table_the_router_and_the_openapi_document_agree() {
    use std::collections::BTreeSet;
    let readme = text("README.md");
    let named: BTreeSet<(String, String)> = table_rows(&readme, "| route | what |")
        .into_iter()
        .flat_map(first_cell_items)
        .map(|item| {
            let (method, target) = item.split_once(' ').expect("METHOD /path");
            let path = target.split('?').next().unwrap_or(target);
            (method.to_ascii_lowercase(), path.to_owned())
        })
        .collect();
    let openapi: serde_json::Value =
        serde_json::from_str(&text("docs/openapi.json")).expect("docs/openapi.json");
    let documented: BTreeSet<(String, String)> = openapi["paths"]
        .as_object()
        .expect("paths")
        .iter()
        .flat_map(|(path, item)| {
            let methods = item.as_object().expect("a path item");
            methods.keys().map(move |m| (m.clone(), path.clone()))
        })
        .collect();
    assert!(documented.len() >= 14, "{documented:?}");
    assert_eq!(
        named, documented,
        "README.md's route table against docs/openapi.json"
    );
    // The router's paths: the first string after each `.route(` of server/mod.rs.
    let router = text("src/server/mod.rs");
    let routed: BTreeSet<String> = router
        .split(".route(")
        .skip(1)
        .filter_map(|rest| rest.split('"').nth(1).map(str::to_owned))
        .collect();
    let paths: BTreeSet<String> = documented.into_iter().map(|(_, p)| p).collect();
    assert_eq!(
        routed, paths,
        "src/server/mod.rs's routes against docs/openapi.json"
    );
}

/// The README's layout table names each top-level entry of `src/` (a
/// folder as `src/name/`), and only those.
#[test]
fn the_readme_layout_table_is_the_top_level_of_src() {
    use std::collections::BTreeSet;
    let readme = text("README.md");
    let named: BTreeSet<String> = table_rows(&readme, "| path | what |")
        .into_iter()
        .flat_map(first_cell_items)
        .filter_map(|item| item.strip_prefix("src/"))
        .map(str::to_owned)
        .collect();
    let present: BTreeSet<String> = std::fs::read_dir(support::root().join("src"))
        .expect("src/")
        .map(|entry| {
            let entry = entry.expect("entry");
            let name = entry.file_name().to_string_lossy().into_owned();
            if entry.path().is_dir() {
                format!("{name}/")
            } else {
                name
            }
        })
        .collect();
    assert_eq!(named, present, "README.md's layout table against src/");
}
