//! The model document is in the repository and every reference to it names
//! a section it has: the code, README and ARCHITECTURE cite
//! "docs/MODEL.md section N", and a clone must be able to follow them.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            if name != "target" && !name.starts_with('.') {
                sources(&p, out);
            }
        } else if name.ends_with(".rs") || name.ends_with(".md") || name.ends_with(".toml") {
            out.push(p);
        }
    }
}

/// Section numbers cited after "MODEL.md" ("section 7a", "sections 7 and
/// 8", "MODEL.md 5").
fn cited(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, _) in text.match_indices("MODEL.md") {
        let rest = &text[i + "MODEL.md".len()..];
        let rest = rest.trim_start_matches(',').trim_start();
        let rest = rest.strip_prefix("sections").or_else(|| rest.strip_prefix("section")).unwrap_or(rest);
        let mut words = rest.split_whitespace();
        let mut take = |w: Option<&str>| {
            let w = w.unwrap_or("");
            let w = &w[..w.find(|c: char| !c.is_ascii_alphanumeric()).unwrap_or(w.len())];
            if w.starts_with(|c: char| c.is_ascii_digit()) {
                out.push(w.to_string());
                true
            } else {
                false
            }
        };
        if take(words.next()) && words.next() == Some("and") {
            take(words.next());
        }
    }
    out
}

#[test]
fn every_reference_names_a_section_of_the_model_document() {
    let root = root();
    let doc = std::fs::read_to_string(root.join("docs/MODEL.md")).expect("docs/MODEL.md is in the repository");
    let headings: Vec<String> = doc
        .lines()
        .filter(|l| l.starts_with("## ") || l.starts_with("### "))
        .filter_map(|l| l.split_whitespace().nth(1))
        .map(|n| n.trim_end_matches('.').to_string())
        .collect();
    for s in ["1", "2", "3", "4", "5", "6", "7", "7a", "7b", "8"] {
        assert!(headings.iter().any(|h| h == s), "docs/MODEL.md has no section {s}: {headings:?}");
    }
    let mut files = Vec::new();
    sources(&root.join("crates"), &mut files);
    for f in ["README.md", "ARCHITECTURE.md"] {
        files.push(root.join(f));
    }
    let mut refs = 0;
    // This file quotes references on purpose.
    files.retain(|f| !f.ends_with("tests/model_doc.rs"));
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (i, _) in text.match_indices("MODEL.md") {
            assert!(text[..i].ends_with("docs/"), "{}: a reference to MODEL.md that is not docs/MODEL.md", f.display());
        }
        for s in cited(&text) {
            refs += 1;
            assert!(headings.contains(&s), "{}: cites section {s}, which docs/MODEL.md does not have", f.display());
        }
        // Nothing may point above the repository (a clone has only itself).
        let outside = ["..", "shared"].join("/");
        assert!(!text.contains(&outside), "{}: points outside the repository", f.display());
    }
    assert!(refs >= 40, "only {refs} section references found");
}

#[test]
fn citations_are_read_as_written() {
    assert_eq!(cited("see docs/MODEL.md section 7a, and docs/MODEL.md sections 7 and 8."), ["7a", "7", "8"]);
    assert_eq!(cited("(docs/MODEL.md 5): calibrated"), ["5"]);
    assert_eq!(cited("docs/MODEL.md's grid"), Vec::<String>::new());
}
