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
