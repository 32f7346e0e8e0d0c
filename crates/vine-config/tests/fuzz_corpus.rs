//! The fuzz targets' checks (`vine_config::fuzzing`) over a bounded corpus
//! generated here, deterministically, so that `cargo test` holds every
//! reader to its contract without a fuzzer: no panic; an error's `Display`
//! is one non-empty line; accepted values are finite.
//!
//! The corpus, per reader: the seed files under `fuzz/seeds/<target>/` and
//! the files the writers make (`robot_to_toml`, `scene_to_toml`); mutations
//! of them (truncation at every character, each line deleted or duplicated,
//! byte flips, inserted bytes, stacked random edits); extreme values spliced
//! into every value position (one at a time, every one at once, random mixes);
//! hand-written odd files; and random ASCII and token soup. A fixed-seed
//! xorshift drives the random parts, so every run checks the same inputs.
//!
//! Failures are collected, not stopped at: each test ends with one assertion
//! that lists every class of violation (reader, kind of failure, error
//! variants or field) with a count, the message, the shortest offending input
//! and a greedily minimised reproducer. `cargo test -p vine-config --test
//! fuzz_corpus -- --nocapture` also prints each corpus's size and run time.

use std::cell::Cell;
use std::collections::{BTreeMap, HashSet};
use std::panic::{self, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::Once;
use std::time::Instant;

use vine_config::fuzzing::{self, DIMENSIONS};
use vine_model::{RobotParams, Scene};

// ---------------------------------------------------------------------------
// Running checkers: panics caught, grouped by class, minimised.

thread_local! {
    /// Whether panics on this thread are expected (caught and reported).
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

/// Keep the default panic hook for real failures, silence it for the
/// checker panics that are caught and collected.
fn install_quiet_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                default(info);
            }
        }));
    });
}

/// Run `check` on `input`; the panic message if it panicked.
fn run_one(check: fn(&str), input: &str) -> Option<String> {
    QUIET.with(|q| q.set(true));
    let result = panic::catch_unwind(AssertUnwindSafe(|| check(input)));
    QUIET.with(|q| q.set(false));
    let payload = result.err()?;
    Some(if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else {
        "panic with a non-string payload".to_string()
    })
}

/// The class of a failure: `reader: kind [variants]` for the checkers'
/// assertions (digits in field paths made `N`), `panic: ...` for a panic
/// inside a reader.
fn class_of(message: &str) -> String {
    let known = ["robot_file: ", "scene_file: ", "segment_file: ", "quantity: "];
    let head = if known.iter().any(|k| message.starts_with(k)) {
        // "reader: kind [..]: detail" or "reader: non-finite value: field = v ..."
        let mut parts = message.splitn(3, ": ");
        let (reader, kind, rest) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""), parts.next().unwrap_or(""));
        if kind == "non-finite value" {
            format!("{reader}: {kind}: {}", rest.split(" = ").next().unwrap_or(""))
        } else {
            format!("{reader}: {kind}")
        }
    } else {
        format!("panic: {}", message.chars().take(60).collect::<String>())
    };
    let mut out = String::new();
    let mut last_digit = false;
    for c in head.chars() {
        if c.is_ascii_digit() {
            if !last_digit {
                out.push('N');
            }
            last_digit = true;
        } else {
            out.push(c);
            last_digit = false;
        }
    }
    out
}

struct Failure {
    count: usize,
    message: String,
    shortest: String,
}

/// A corpus run for one checker: deduplicated inputs, failures by class.
struct Harness {
    name: &'static str,
    check: fn(&str),
    seen: HashSet<String>,
    failures: BTreeMap<String, Failure>,
    started: Instant,
}

impl Harness {
    fn new(name: &'static str, check: fn(&str)) -> Self {
        install_quiet_hook();
        Harness { name, check, seen: HashSet::new(), failures: BTreeMap::new(), started: Instant::now() }
    }

    fn run(&mut self, input: &str) {
        if !self.seen.insert(input.to_string()) {
            return;
        }
        if let Some(message) = run_one(self.check, input) {
            let class = class_of(&message);
            let f = self.failures.entry(class).or_insert_with(|| Failure {
                count: 0,
                message: message.clone(),
                shortest: input.to_string(),
            });
            f.count += 1;
            if input.len() < f.shortest.len() {
                f.shortest = input.to_string();
                f.message = message;
            }
        }
    }

    /// Whether `input` still fails with `class`.
    fn fails_as(&self, input: &str, class: &str) -> bool {
        run_one(self.check, input).is_some_and(|m| class_of(&m) == class)
    }

    /// Greedy minimisation of a failing input: drop lines, then chunks of
    /// characters, keeping each cut that still fails the same way.
    fn minimise(&self, input: &str, class: &str) -> String {
        let mut best = input.to_string();
        let mut budget = 3000usize;
        loop {
            let mut changed = false;
            // Whole lines.
            let mut i = 0;
            while budget > 0 {
                let lines: Vec<&str> = best.split_inclusive('\n').collect();
                if i >= lines.len() {
                    break;
                }
                let candidate: String = lines.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, l)| *l).collect();
                budget -= 1;
                if self.fails_as(&candidate, class) {
                    best = candidate;
                    changed = true;
                } else {
                    i += 1;
                }
            }
            // Chunks of characters, halving.
            let mut chunk = best.chars().count().div_ceil(2).max(1);
            loop {
                let mut start = 0;
                while budget > 0 {
                    let chars: Vec<char> = best.chars().collect();
                    if start >= chars.len() {
                        break;
                    }
                    let end = (start + chunk).min(chars.len());
                    let candidate: String = chars[..start].iter().chain(&chars[end..]).collect();
                    budget -= 1;
                    if self.fails_as(&candidate, class) {
                        best = candidate;
                        changed = true;
                    } else {
                        start += chunk;
                    }
                }
                if chunk == 1 || budget == 0 {
                    break;
                }
                chunk = chunk.div_ceil(2);
            }
            if !changed || budget == 0 {
                return best;
            }
        }
    }

    /// Print the corpus size and time; the report of every failure class.
    fn finish(self) -> Result<(), String> {
        let elapsed = self.started.elapsed();
        println!("{}: {} distinct inputs in {:.2} s", self.name, self.seen.len(), elapsed.as_secs_f64());
        if self.failures.is_empty() {
            return Ok(());
        }
        let mut report = format!(
            "{}: {} of {} inputs break the readers' contract, in {} classes:\n",
            self.name,
            self.failures.values().map(|f| f.count).sum::<usize>(),
            self.seen.len(),
            self.failures.len()
        );
        for (class, f) in &self.failures {
            let minimal = self.minimise(&f.shortest, class);
            let message = run_one(self.check, &minimal).unwrap_or_else(|| f.message.clone());
            report.push_str(&format!(
                "\n* {class} ({} inputs)\n  minimal input: {}\n  its message:   {}\n  shortest seen: {}\n",
                f.count,
                show(&minimal),
                message,
                show(&f.shortest)
            ));
        }
        Err(report)
    }
}

/// An input for the report: Rust-escaped, long ones elided in the middle.
fn show(input: &str) -> String {
    let chars: Vec<char> = input.chars().collect();
    if chars.len() <= 600 {
        return format!("{input:?}");
    }
    let head: String = chars[..300].iter().collect();
    let tail: String = chars[chars.len() - 200..].iter().collect();
    format!("{head:?} ... ({} chars in all) ... {tail:?}", chars.len())
}

// ---------------------------------------------------------------------------
// Deterministic randomness.

/// xorshift64*.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }

    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }
}

// ---------------------------------------------------------------------------
// Values to splice in.

/// Quantity texts: extremes, malformed numbers, wrong or odd units, unicode,
/// line breaks.
fn extreme_texts() -> Vec<String> {
    let mut v: Vec<String> = [
        "1e308 m",
        "1e-300 mm",
        "-0 mm",
        "NaN mm",
        "nan",
        "inf kPa",
        "-inf mm",
        "infinity",
        "1e23 deg",
        "-1e23 deg",
        "9999999999999999999999 mm",
        "1.7976931348623157e308 m",
        "-1.7976931348623157e308 m",
        "1e309 m",
        "5e-324 m",
        "1e308 MPa",
        "1e308 kN",
        "1.7e308 min",
        "1e308 1/mm",
        "1e308 N/mm",
        "1e308 N/mm^2",
        "1e308 psi",
        "",
        " ",
        "mm",
        "1e",
        "1e mm",
        "1e+ mm",
        "e5 mm",
        ".",
        ". mm",
        "-",
        "+ mm",
        "--5 mm",
        "+-5 mm",
        "5- mm",
        "1.2.3 mm",
        "0x10 mm",
        "1_000 mm",
        "1,5 mm",
        "16",
        "16 ",
        "0.594",
        "16 furlong",
        "28 kPa",
        "16 MM",
        "16 m m",
        "16 mm mm",
        "16 mmper",
        "16 per",
        "2 mm/s per kPa",
        "µm",
        "16 µm",
        "°",
        "15°",
        "15 °",
        "１６ mm",
        "16 ｍｍ",
        "٣ mm",
        "16\u{a0}mm",
        "\u{feff}16 mm",
        "16 mm\u{200b}",
        "\u{202e}16 mm",
        "16 m\u{301}m",
        "16 🦀",
        "1.5 N/cm²",
        "16 mm\n",
        "\n16 mm",
        "16\nmm",
        "16 m\nm",
        "16 furlong\n",
        "\nnan",
        "nan\n",
        "\ninf mm",
        "16 furlong\nx",
        "16 kPa\n",
        "a\nb",
        "\n",
        "\r",
        "16 furlong\r",
        "x\r\ny",
        "16 mm\u{2028}",
        "16 mm # comment",
        "\"16 mm\"",
        "\\",
        "16 mm\0",
        "\0",
        "\u{7f}",
        "\u{1b}[31m16 mm",
        "\u{fffd}",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.push(format!("{} mm", "1".repeat(100_000)));
    v.push(format!("0.{}1 mm", "0".repeat(100_000)));
    v.push("x".repeat(100_000));
    v.push(format!("16 {}", "m".repeat(100_000)));
    v.push(format!("16 furlong{}", "\n".repeat(10)));
    v
}

/// TOML fragments that are not strings: numbers without units, booleans,
/// dates, arrays, tables, multi-line and literal strings.
const RAW_FRAGMENTS: &[&str] = &[
    "16",
    "-16",
    "0",
    "-0",
    "1.5",
    "-0.0",
    "0.594",
    "1e308",
    "1.7976931348623157e308",
    "-1.7976931348623157e308",
    "5e-324",
    "1e309",
    "nan",
    "+nan",
    "-nan",
    "inf",
    "+inf",
    "-inf",
    "9223372036854775807",
    "-9223372036854775808",
    "9223372036854775808",
    "0x10",
    "0o17",
    "0b101",
    "1_000",
    "true",
    "false",
    "1979-05-27T07:32:00Z",
    "1979-05-27",
    "07:32:00",
    "[]",
    "[16]",
    "[\"16 mm\"]",
    "[\"16 mm\", \"16 mm\"]",
    "[\"16 mm\", \"16 mm\", \"16 mm\"]",
    "[[\"1 mm\", \"2 mm\"]]",
    "[[], []]",
    "[true, 1.5]",
    "{}",
    "{ x = \"1 mm\" }",
    "{ a = { b = { c = [1, [2, [3]]] } } }",
    "\"\"\"16\nmm\"\"\"",
    "\"\"\"\n16 furlong\n\"\"\"",
    "'16 mm'",
    "'16 furlong\\n'",
    "'''16\nfurlong'''",
    "\"16 mm\\u0000\"",
    "\"\\U0001F980\"",
];

/// A TOML basic string holding `s`.
fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 || c == '\u{7f}' => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// Every replacement for a value position: each extreme as a string, each
/// raw fragment.
fn all_fragments() -> Vec<String> {
    let mut v: Vec<String> = extreme_texts().iter().map(|s| toml_string(s)).collect();
    v.extend(RAW_FRAGMENTS.iter().map(|s| s.to_string()));
    v
}

/// Replacements that keep the unit of the value they replace (`unit` is
/// `None` for a bare number), so that huge values reach the range checks.
fn fragments_in_unit(unit: Option<&str>) -> Vec<String> {
    const NUMBERS: &[&str] = &[
        "1.7976931348623157e308",
        "-1.7976931348623157e308",
        "1e308",
        "-1e308",
        "1e200",
        "1e23",
        "-1e23",
        "5e-324",
        "-5e-324",
        "1e-300",
        "0",
        "-0",
        "1e9",
    ];
    NUMBERS
        .iter()
        .map(|n| match unit {
            Some(u) => toml_string(&format!("{n} {u}")),
            None => n.to_string(),
        })
        .collect()
}

/// Where the values are in a TOML file: for each `key = value` line, the
/// whole value and each basic string in it (byte ranges), with the unit of
/// the value (`None` for a bare number).
fn value_positions(text: &str) -> Vec<(usize, usize, Option<String>)> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let start = offset;
        offset += line.len();
        let trimmed = line.trim_start();
        if trimmed.starts_with('#') || trimmed.starts_with('[') {
            continue;
        }
        let Some(eq) = line.find('=') else { continue };
        // Value: after '=', up to a comment outside strings, trimmed.
        let mut in_string = false;
        let mut end = line.len();
        let mut strings = Vec::new();
        let mut string_start = 0;
        for (i, c) in line.char_indices().skip_while(|(i, _)| *i <= eq) {
            match c {
                '"' if in_string => {
                    in_string = false;
                    strings.push((string_start, i + 1));
                }
                '"' => {
                    in_string = true;
                    string_start = i;
                }
                '#' if !in_string => {
                    end = i;
                    break;
                }
                _ => {}
            }
        }
        let value = &line[eq + 1..end];
        let lead = value.len() - value.trim_start().len();
        let (v_start, v_end) = (eq + 1 + lead, eq + 1 + value.trim_end().len());
        if v_start >= v_end {
            continue;
        }
        let unit_of = |s: &str| -> Option<String> {
            let inner = s.trim_matches('"');
            let unit = inner.trim_start_matches(|c: char| c.is_ascii_digit() || "+-.eE".contains(c)).trim();
            (!unit.is_empty()).then(|| unit.to_string())
        };
        let whole_unit = if line[v_start..v_end].starts_with('"') { unit_of(&line[v_start..v_end]) } else { None };
        out.push((start + v_start, start + v_end, whole_unit));
        if !(strings.len() == 1 && strings[0] == (v_start, v_end)) {
            for (a, b) in strings {
                out.push((start + a, start + b, unit_of(&line[a..b])));
            }
        }
    }
    out
}

fn splice(text: &str, (a, b): (usize, usize), with: &str) -> String {
    format!("{}{with}{}", &text[..a], &text[b..])
}

// ---------------------------------------------------------------------------
// Corpus generation.

/// The committed seed files of a fuzz target.
fn seed_files(target: &str) -> Vec<String> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds").join(target);
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("seed dir entry").path())
        .filter(|p| p.is_file())
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no seed files in {}", dir.display());
    paths.iter().map(|p| std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).collect()
}

/// Mutations of one valid file.
fn mutate(h: &mut Harness, text: &str, rng: &mut Rng) {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    // Truncation at every character boundary (so also at every line boundary).
    for (i, _) in text.char_indices() {
        h.run(&text[..i]);
    }
    // Each line deleted, duplicated, or moved to the front.
    for i in 0..lines.len() {
        let without: String = lines.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, l)| *l).collect();
        h.run(&without);
        let doubled: String =
            lines.iter().enumerate().flat_map(|(j, l)| if j == i { vec![*l, *l] } else { vec![*l] }).collect();
        h.run(&doubled);
        let moved: String = std::iter::once(lines[i]).chain(without.split_inclusive('\n')).collect();
        h.run(&moved);
        // The line without its newline, glued to the next.
        h.run(
            &lines
                .iter()
                .enumerate()
                .map(|(j, l)| if j == i { l.trim_end_matches('\n') } else { l })
                .collect::<String>(),
        );
    }
    // Random byte edits, stacked 1 to 4 deep.
    #[rustfmt::skip]
    const INSERTS: &[&str] = &[
    "\"", "'", "[", "]", "{", "}", "=", ",", ".", "#", "\\", "\n", "\r", "\t", " ", "\0", "-", "+", "e", "0", "9",
    "µ", "°", "\u{feff}", "\u{2028}", "１", "[[", "]]", "\"\"\"", "'''", "\\n", "\\u00", "\\U0010FFFF",
];
    for _ in 0..150 {
        let mut bytes = text.as_bytes().to_vec();
        for _ in 0..1 + rng.below(4) {
            let at = rng.below(bytes.len() + 1);
            match rng.below(5) {
                0 if at < bytes.len() => bytes[at] = rng.next() as u8,
                1 if at < bytes.len() => bytes[at] ^= 1 << rng.below(8),
                2 if at < bytes.len() => {
                    let end = (at + 1 + rng.below(16)).min(bytes.len());
                    bytes.drain(at..end);
                }
                3 => {
                    let ins = rng.pick(INSERTS).as_bytes().to_vec();
                    bytes.splice(at..at, ins);
                }
                _ => {
                    let n = 1 + rng.below(8);
                    let ins: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                    bytes.splice(at..at, ins);
                }
            }
        }
        h.run(&String::from_utf8_lossy(&bytes));
        // The same bytes, kept only when UTF-8 (as the fuzz target does).
        if let Ok(s) = std::str::from_utf8(&bytes) {
            h.run(s);
        }
    }
}

/// Extreme values spliced into every value position of one valid file, one
/// at a time; then every position at once; then random mixes.
fn splice_values(h: &mut Harness, text: &str, fragments: &[String], rng: &mut Rng) {
    let positions = value_positions(text);
    for (a, b, unit) in &positions {
        for f in fragments.iter().chain(&fragments_in_unit(unit.as_deref())) {
            h.run(&splice(text, (*a, *b), f));
        }
    }
    // Every value at once: at the extreme of its own unit, and at random.
    // Splice from the end so that earlier byte ranges stay valid; skip a
    // string inside a whole value already replaced.
    let disjoint = |positions: &[(usize, usize, Option<String>)],
                    choose: &mut dyn FnMut(&Option<String>) -> Option<String>| {
        let mut out = text.to_string();
        let mut floor = usize::MAX;
        for (a, b, unit) in positions.iter().rev() {
            if *b > floor {
                continue;
            }
            if let Some(with) = choose(unit) {
                out = splice(&out, (*a, *b), &with);
                floor = *a;
            }
        }
        out
    };
    let strings_only: Vec<_> = positions.iter().filter(|(a, _, _)| text.as_bytes()[*a] == b'"').cloned().collect();
    for k in 0..fragments_in_unit(None).len() {
        h.run(&disjoint(&strings_only, &mut |u| fragments_in_unit(u.as_deref()).get(k).cloned()));
        h.run(&disjoint(&positions, &mut |u| fragments_in_unit(u.as_deref()).get(k).cloned()));
    }
    for _ in 0..200 {
        let strings = rng.chance(2);
        let mut choose = |u: &Option<String>| -> Option<String> {
            match rng.below(4) {
                0 => None,
                1 => Some(rng.pick(fragments).clone()),
                _ => Some(rng.pick(&fragments_in_unit(u.as_deref())).clone()),
            }
        };
        let input = if strings { disjoint(&strings_only, &mut choose) } else { disjoint(&positions, &mut choose) };
        h.run(&input);
    }
}

/// Random text: ASCII soup, and soup of TOML-ish tokens drawn from `vocab`.
fn soup(h: &mut Harness, vocab: &[&str], rng: &mut Rng, count: usize) {
    const ALPHABET: &[u8] = b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 \t\n\r=[]{}\"'.,#-+_\\/^:";
    for _ in 0..count {
        let n = rng.below(200);
        let s: String = (0..n).map(|_| *rng.pick(ALPHABET) as char).collect();
        h.run(&s);
        let n = 1 + rng.below(40);
        let s: String = (0..n).map(|_| *rng.pick(vocab)).collect();
        h.run(&s);
    }
}

/// The token vocabulary shared by all file readers.
#[rustfmt::skip]
const COMMON_TOKENS: &[&str] = &[
    "\n", "\n", "\n", " = ", " = ", "=", " ", "[", "]", "[[", "]]", "{", "}", ",", ".", "#", "\"", "'", "\"\"\"",
    "\"16 mm\"", "\"-150 mm\"", "\"0 deg\"", "\"30 deg\"", "\"28 kPa\"", "\"1e308 m\"", "\"NaN mm\"", "\"inf kPa\"",
    "\"16 furlong\\n\"", "\"a\\nb\"", "\"\"", "16", "0.5", "1e308", "nan", "inf", "true", "[]", "{}", "name",
    "\"name\"", "\"a\\nb\"", "kind", "x", "y",
];

fn run_file_corpus(
    name: &'static str,
    check: fn(&str),
    generated: Vec<String>,
    odd: &[String],
    vocab: &[&str],
    seed: u64,
) -> Result<(), String> {
    let mut h = Harness::new(name, check);
    let mut rng = Rng::new(seed);
    let mut valid = seed_files(name);
    for g in generated {
        if !valid.contains(&g) {
            valid.push(g);
        }
    }
    let fragments = all_fragments();
    for text in &valid {
        h.run(text);
        mutate(&mut h, text, &mut rng);
        splice_values(&mut h, text, &fragments, &mut rng);
    }
    for text in odd {
        h.run(text);
    }
    let vocab: Vec<&str> = COMMON_TOKENS.iter().chain(vocab).copied().collect();
    soup(&mut h, &vocab, &mut rng, 500);
    h.finish()
}

/// Odd files every reader must refuse in one line (or accept finitely):
/// keys with line breaks, deep nesting, huge files, wrong shapes.
fn odd_files(sections: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = [
        "",
        "\n",
        "# just a comment",
        "\u{feff}",
        "=",
        "a",
        "a =",
        "\"a\nb\" = 1",
        "\"a\\nb\" = 1",
        "'a\\nb' = 1",
        "\"\" = 1",
        "\"\\u0000\" = 1",
        "[\"a\\nb\"]",
        "[[\"a\\nb\"]]",
        "a.\"b\\nc\" = 1",
        "[a]\n[a]",
        "a = 1\na = 2",
        "x = \"\"\"\n\n\n\"\"\"",
        "x = '''\n'''",
        "\"\\u00e9\" = 1",
        "é = 1",
        "µ = 1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for s in sections {
        for body in [
            "",
            " = 1",
            " = \"a\\nb\"",
            " = []",
            " = [[]]",
            " = {}",
            " = { \"a\\nb\" = 1 }",
            " = \"\"\"\nline one\nline two\n\"\"\"",
            " = [\"1 mm\", \"2 mm\"]",
            " = [{ a = 1 }, { b = \"x\\ny\" }]",
        ] {
            v.push(format!("{s}{body}"));
            v.push(format!("[{s}]\n\"a\\nb\"{body}"));
            v.push(format!("[{s}]\nx{body}"));
            v.push(format!("[[{s}]]\nx{body}"));
            v.push(format!("[{s}.\"a\\nb\"]\nx{body}"));
        }
    }
    // Deep nesting (the TOML parser has a recursion limit).
    v.push(format!("a = {}{}", "[".repeat(10_000), "]".repeat(10_000)));
    v.push(format!("a = {}", "[".repeat(10_000)));
    v.push(format!("a = {}1{}", "{ b = ".repeat(2_000), " }".repeat(2_000)));
    v.push(format!("{} = 1", vec!["a"; 5_000].join(".")));
    // Big files.
    v.push(format!("# {}", "x".repeat(100_000)));
    v.push("\n".repeat(100_000));
    v.push(format!("x = \"{}\"", "a".repeat(100_000)));
    v.push(format!("\"{}\" = 1", "k".repeat(100_000)));
    v
}

// ---------------------------------------------------------------------------
// The tests.

/// Tokens of robot files, for the soup.
#[rustfmt::skip]
const ROBOT_TOKENS: &[&str] = &[
    "preset", "\"ucsb2021\"", "[body]", "[locking]", "[growth]", "[operation]", "[tendons]", "[wrinkle]",
    "diameter", "tendon_offset", "min_side_arc_ratio", "half_width", "max_length", "lock_pitch", "body_diameter",
    "friction_mu", "friction_c", "curvature_beta", "max_pressure", "min_pressure", "offset", "threshold_pressure", "rate",
    "reel_radius", "hold_pressure", "grow_pressure", "\"2 mm/s/kPa\"", "\"0.376 N/cm^2\"", "body.", "locking.",
];

/// Tokens of scene files, for the soup.
#[rustfmt::skip]
const SCENE_TOKENS: &[&str] = &[
    "[base]", "[[obstacle]]", "[region]", "heading", "kind", "\"segment\"", "\"rectangle\"", "\"polygon\"",
    "\"box\"", "\"all\"", "from", "to", "min", "max", "points", "x_min", "x_max", "y_min", "y_max",
    "[\"0 mm\", \"0 mm\"]", "[\"100 mm\", \"0 mm\"]", "[\"0 mm\", \"100 mm\"]", "[\"1e308 m\", \"-1e308 m\"]",
    "[[\"0 mm\", \"0 mm\"], [\"1 mm\", \"0 mm\"], [\"0 mm\", \"1 mm\"], [\"0 mm\", \"0 mm\"]]",
];

/// Tokens of segment files, for the soup.
#[rustfmt::skip]
const SEGMENT_TOKENS: &[&str] = &[
    "[[segment]]", "length", "tendon_a", "tendon_b", "bend", "neutral_length", "\"-20 mm\"", "\"0.5 rad\"",
    "\"1.7976931348623157e308 m\"", "\"1.7976931348623157e308 rad\"",
];

#[test]
fn seed_files_are_valid() {
    for text in seed_files("robot_file") {
        vine_config::parse_robot(&text, "seed.toml").unwrap_or_else(|e| panic!("{e}\n{text}"));
    }
    for text in seed_files("scene_file") {
        vine_config::parse_scene(&text, "seed.toml").unwrap_or_else(|e| panic!("{e}\n{text}"));
    }
    for text in seed_files("segment_file") {
        vine_config::parse_segments(&text, "seed.toml", fuzzing::SEGMENT_R).unwrap_or_else(|e| panic!("{e}\n{text}"));
    }
    for text in seed_files("quantity") {
        let c = text.as_bytes()[0];
        assert!(c.is_ascii_digit(), "{text:?}: the first byte selects the dimension, '0' to '9'");
        let dim = DIMENSIONS[(c - b'0') as usize];
        vine_model::units::parse_quantity(&text[1..], dim).unwrap_or_else(|e| panic!("{text:?}: {e}"));
    }
}

#[test]
fn robot_file_corpus() {
    let generated = vec![vine_config::robot_to_toml(&RobotParams::ucsb2021())];
    let mut odd = odd_files(&["preset", "name", "body", "locking", "growth", "operation", "tendons", "wrinkle"]);
    for p in ["\"a\\nb\"", "\"ucsb2021\\n\"", "\"\"", "1", "[\"ucsb2021\"]", "\"UCSB2021\""] {
        odd.push(format!("preset = {p}"));
    }
    odd.push("name = \"a\\nb\"\npreset = \"ucsb2021\"".into());
    // THE ASSERTION TO LOOK AT: it fails listing every class of contract
    // violation found, each with a minimal reproducer. Known failing at
    // b6fa8ba: multi-line errors from a string value or key holding '\n'
    // (`preset = "\n"`, `[body] max_length = "1g\n"`, `["\n"]`, `body = "\n"`).
    if let Err(report) = run_file_corpus("robot_file", fuzzing::robot_file, generated, &odd, ROBOT_TOKENS, 0x5eed_0001)
    {
        panic!("{report}");
    }
}

#[test]
fn scene_file_corpus() {
    let generated: Vec<String> =
        Scene::BUILT_IN.iter().map(|n| vine_config::scene_to_toml(&Scene::built_in(n).expect("built-in"))).collect();
    let mut odd = odd_files(&["name", "base", "obstacle", "region"]);
    for kind in ["\"a\\nb\"", "\"segment\\n\"", "\"\"", "1", "[\"box\"]", "\"Box\""] {
        odd.push(format!("[[obstacle]]\nkind = {kind}"));
        odd.push(format!("[region]\nkind = {kind}"));
    }
    // Polygons: huge, tiny, degenerate, many-vertex.
    for (a, b) in [
        ("1e308 m", "-1e308 m"),
        ("1.7976931348623157e308 m", "-1.7976931348623157e308 m"),
        ("5e-324 m", "0 m"),
        ("1e-300 m", "-1e-300 m"),
    ] {
        let pts = format!("[[\"{a}\", \"{a}\"], [\"{b}\", \"{a}\"], [\"{b}\", \"{b}\"], [\"{a}\", \"{a}\"]]");
        odd.push(format!("[[obstacle]]\nkind = \"polygon\"\npoints = {pts}"));
        odd.push(format!("[region]\nkind = \"polygon\"\npoints = {pts}"));
        odd.push(format!("[[obstacle]]\nkind = \"rectangle\"\nmin = [\"{b}\", \"{b}\"]\nmax = [\"{a}\", \"{a}\"]"));
        odd.push(format!("[[obstacle]]\nkind = \"segment\"\nfrom = [\"{b}\", \"{b}\"]\nto = [\"{a}\", \"{a}\"]"));
        odd.push(format!("[region]\nkind = \"box\"\nx_min = \"{b}\"\nx_max = \"{a}\""));
    }
    let ring: Vec<String> = (0..=300)
        .map(|i| {
            let t = (i % 300) as f64 * std::f64::consts::TAU / 300.0;
            format!("[\"{} mm\", \"{} mm\"]", (100.0 * t.cos()).round(), (100.0 * t.sin()).round())
        })
        .collect();
    odd.push(format!("[[obstacle]]\nkind = \"polygon\"\npoints = [{}]", ring.join(", ")));
    // THE ASSERTION TO LOOK AT (see robot_file_corpus). Known failing at
    // b6fa8ba: multi-line errors from '\n' in a value or key
    // (`[region] kind = "\n"`, `[base] heading = "6g\n"`, `["\n"]`).
    if let Err(report) = run_file_corpus("scene_file", fuzzing::scene_file, generated, &odd, SCENE_TOKENS, 0x5eed_0002)
    {
        panic!("{report}");
    }
}

#[test]
fn segment_file_corpus() {
    let mut odd = odd_files(&["segment"]);
    for (l, b) in [
        ("1.7976931348623157e308 m", "1.7976931348623157e308 rad"),
        ("1e308 m", "1e308 rad"),
        ("-1e308 m", "-1e308 rad"),
    ] {
        odd.push(format!("[[segment]]\nneutral_length = \"{l}\"\nbend = \"{b}\""));
        odd.push(format!("[[segment]]\nlength = \"{l}\"\ntendon_a = \"{l}\"\ntendon_b = \"{l}\""));
    }
    // THE ASSERTION TO LOOK AT (see robot_file_corpus). Known failing at
    // b6fa8ba: multi-line errors from '\n' in a value or key
    // (`[[segment]] length = "6g\n"`, `["\n"]`), and an infinite length accepted
    // (`neutral_length = "1.79e308 m"` with `bend = "0.7e308 rad"`; gone with
    // the magnitude limits of the working tree).
    if let Err(report) =
        run_file_corpus("segment_file", fuzzing::segment_file, Vec::new(), &odd, SEGMENT_TOKENS, 0x5eed_0003)
    {
        panic!("{report}");
    }
}

/// Every unit spelling the parser knows (and near misses).
#[rustfmt::skip]
const UNITS: &[&str] = &[
    "m", "cm", "mm", "um", "µm", "rad", "deg", "°", "Pa", "kPa", "MPa", "bar", "mbar", "psi", "N/m^2", "N/m²",
    "N/cm^2", "N/cm²", "N/mm^2", "N/mm²", "N", "mN", "kN", "1/m", "m^-1", "1/cm", "1/mm", "N/m", "N/cm", "N/mm", "s",
    "ms", "min", "m/s", "cm/s", "mm/s", "m/s/Pa", "mm/s/kPa", "mm/s/Pa", "N per m", "mm/s per kPa", "km", "nm",
    "in", "ft", "grad", "atm", "Torr", "lbf", "h", "Hz", "MM", "Kpa", "N/m^3", "1/s", "%", "",
];

/// Number parts: ordinary, extreme, malformed.
#[rustfmt::skip]
const NUMBERS: &[&str] = &[
    "16", "-16", "0", "-0", "+0", "0.0", "1.5e-2", "1.7976931348623157e308", "-1.7976931348623157e308", "1e308",
    "-1e308", "1e307", "1e306", "1e305", "5e-324", "1e-320", "1e23", "1e999", "1e-999", "1E5", "1e+5", "1e-5",
    "00016", ".5", "5.", "1e", "1e+", "--1", "+-1", "0x10", "1_0", "١٦", "１６", "NaN", "inf",
];

/// Pieces of random quantity texts.
#[rustfmt::skip]
const QUANTITY_PIECES: &[&str] = &[
    "0", "1", "5", "9", ".", "e", "E", "-", "+", " ", "m", "c", "k", "M", "P", "a", "N", "/", "^", "2", "s", "d",
    "g", "r", "i", "n", "p", "µ", "°", "²", "\n", "\t", "\u{a0}", "x", "f",
];

#[test]
fn quantity_corpus() {
    // Inputs go through the fuzz target's checker, `fuzzing::quantity`:
    // the first character selects the dimension ('0' length ... '9'
    // dimensionless, see `fuzzing::DIMENSIONS`), so a reported input
    // "21e308 kPa" is "1e308 kPa" read as a pressure. Every text below is
    // checked in every dimension.
    let mut texts: Vec<String> = extreme_texts();
    for n in NUMBERS {
        for u in UNITS {
            texts.push(format!("{n} {u}"));
            texts.push(format!("{n}{u}"));
        }
    }
    let mut rng = Rng::new(0x5eed_0004);
    for _ in 0..800 {
        let n = rng.below(14);
        texts.push((0..n).map(|_| *rng.pick(QUANTITY_PIECES)).collect());
    }
    // Every string in every seed file.
    for target in ["robot_file", "scene_file", "segment_file"] {
        for file in seed_files(target) {
            for part in file.split('"').skip(1).step_by(2) {
                texts.push(part.to_string());
            }
        }
    }
    let mut h = Harness::new("quantity", fuzzing::quantity);
    for t in &texts {
        for d in 0..DIMENSIONS.len() {
            h.run(&format!("{d}{t}"));
        }
    }
    for s in seed_files("quantity") {
        h.run(&s);
        mutate(&mut h, &s, &mut rng);
    }
    soup(&mut h, QUANTITY_PIECES, &mut rng, 300);
    // THE ASSERTION TO LOOK AT (see robot_file_corpus). Known failing at
    // b6fa8ba: multi-line errors for text holding '\n' ("0\n", "0\n2^", "05\ns"),
    // and inf accepted when a finite number overflows in its unit's factor
    // ("21e308 kPa", "31e308 kN", "41e308 1/mm", "51e308 N/cm", "61e308 min";
    // gone with the magnitude limits of the working tree).
    if let Err(report) = h.finish() {
        panic!("{report}");
    }
}
