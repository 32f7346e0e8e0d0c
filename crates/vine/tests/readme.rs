//! Every command in README.md runs, in order, as a user would type it, in a
//! fresh directory holding a copy of `examples/`: documented means tested.
//!
//! - `sh` blocks: each line that starts with `vine ` (or `cargo run
//!   --release -- `, which is `vine`) runs through `sh -c` with this build's
//!   `vine` first on PATH, and must exit 0. `vine bench` runs with `--quick`
//!   (every case on small grids; the full benchmark takes minutes). The
//!   `cargo test` and `cargo bench` lines are what CI itself runs, so they
//!   are not run again from here. A command shown twice runs once.
//! - `toml` blocks whose first line is `# NAME.toml` are the files the README
//!   shows; they are written first, before any command runs.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The README's fenced blocks in order: (language, lines).
fn blocks(text: &str) -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    let mut current: Option<(String, Vec<String>)> = None;
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("```") {
            match current.take() {
                Some(b) => out.push(b),
                None => current = Some((rest.trim().to_string(), Vec::new())),
            }
        } else if let Some((_, lines)) = current.as_mut() {
            lines.push(line.to_string());
        }
    }
    out
}

/// A command line without its trailing `# comment`.
fn command(line: &str) -> &str {
    match line.find(" #") {
        Some(i) => line[..i].trim_end(),
        None => line.trim_end(),
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

#[test]
fn every_readme_command_runs() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let dir = std::env::temp_dir().join(format!("vine-readme-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    copy_dir(&repo().join("examples"), &dir.join("examples"));
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_vine"));
    let path = format!("{}:{}", bin.parent().unwrap().display(), std::env::var("PATH").unwrap_or_default());
    let blocks = blocks(&readme);
    for (lang, lines) in &blocks {
        if lang == "toml"
            && let Some(name) = lines.first().and_then(|l| l.strip_prefix("# ")).filter(|n| n.ends_with(".toml"))
        {
            std::fs::write(dir.join(name.trim()), lines[1..].join("\n") + "\n").unwrap();
        }
    }
    let mut ran = 0;
    let mut seen = std::collections::HashSet::new();
    for (lang, lines) in &blocks {
        if lang != "sh" {
            continue;
        }
        for line in lines {
            let mut cmd = command(line).to_string();
            if let Some(rest) = cmd.strip_prefix("cargo run --release -- ") {
                cmd = format!("vine {rest}");
            }
            if !cmd.starts_with("vine ") {
                assert!(
                    cmd.is_empty()
                        || cmd.starts_with('#')
                        || cmd.starts_with("cargo test")
                        || cmd.starts_with("cargo bench"),
                    "README command not run by this test: {cmd}"
                );
                continue;
            }
            if cmd.starts_with("vine bench") && !cmd.contains("--quick") {
                cmd.push_str(" --quick");
            }
            // A command the README shows twice (or that becomes one already
            // run, `vine bench` and `vine bench --quick`) runs once.
            if !seen.insert(cmd.clone()) {
                continue;
            }
            let o = Command::new("sh").arg("-c").arg(&cmd).current_dir(&dir).env("PATH", &path).output().unwrap();
            assert!(
                o.status.success(),
                "README command failed: {cmd}\nstatus {:?}\nstderr: {}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
            );
            ran += 1;
        }
    }
    assert!(ran >= 20, "only {ran} README commands found");
    // What the two commands promise: the demo's files.
    for f in ["fig5a_positions_nolock.svg", "fig6_wall_gap.png", "metrics.md", "metrics.json"] {
        assert!(dir.join("out").join(f).is_file(), "demo did not write out/{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
