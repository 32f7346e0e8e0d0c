//! The MCAP log reader's contract, as the check shared by the `mcap_log`
//! fuzz target (`fuzz/` at the workspace root) and the generated-corpus
//! test (`tests/mcap_corpus.rs`). Not part of the API.
//!
//! On any bytes, [`mcap_log`] reads them as a log the ways `vine log` does
//! (info, CSV export, replay on the simulated robot) and asserts: no panic;
//! an error's `Display` is one non-empty line of at most [`ERROR_LIMIT`]
//! characters without control characters; at most one message per 31 bytes
//! (the smallest message record); the CSV files are UTF-8, their numbers
//! finite and short ([`NUMBER_LIMIT`] characters), their size bounded by the
//! input's; a replay of at most [`REPLAY_LIMIT`] of device time (longer ones
//! are counted by [`crate::log::replay::span`] and skipped, as `vine log
//! replay` refuses them) reports finite numbers and no more device time
//! than the span said. Time and memory are bounded by the reader's limits;
//! the corpus test measures both. Panic messages start `mcap_log: class:`
//! so the corpus test can group them.

use std::io::Cursor;
use std::time::Duration;

use crate::log::{CsvExport, LogError, LogReader, info_of, replay};

/// Longest error message allowed (characters).
pub const ERROR_LIMIT: usize = 300;

/// Longest number written in a CSV cell (characters).
pub const NUMBER_LIMIT: usize = 24;

/// Most device time a checked replay simulates (a fuzz input is small;
/// longer spans are checked through [`replay::span`] only).
pub const REPLAY_LIMIT: Duration = Duration::from_secs(5);

fn check_error(what: &str, e: &LogError) {
    let msg = e.to_string();
    assert!(!msg.is_empty(), "mcap_log: empty error: {what}: {e:?}");
    assert!(!msg.contains('\n'), "mcap_log: multi-line error: {what}: {msg:?}");
    assert!(!msg.chars().any(char::is_control), "mcap_log: control character in error: {what}: {msg:?}");
    assert!(msg.chars().count() <= ERROR_LIMIT, "mcap_log: long error: {what}: {} characters: {msg}", msg.len());
}

fn check_number(file: &str, cell: &str) {
    let v: f64 = cell.parse().unwrap_or_else(|_| panic!("mcap_log: not a number in {file}: {cell:?}"));
    assert!(v.is_finite(), "mcap_log: non-finite number in {file}: {cell}");
    assert!(cell.len() <= NUMBER_LIMIT, "mcap_log: long number in {file}: {cell}");
}

fn check_csv(telemetry: &[u8], commands: &[u8], events: &[u8]) {
    let text = |name: &str, b: &[u8]| -> String {
        String::from_utf8(b.to_vec()).unwrap_or_else(|_| panic!("mcap_log: CSV not UTF-8: {name}"))
    };
    let states = ["Idle", "Running", "Holding", "Fault", "EStopped", "Homing"];
    let reels = ["tendon-a", "tendon-b", "main", "locking-a", "locking-b", "reel"];
    for line in text("telemetry.csv", telemetry).lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), 10, "mcap_log: telemetry row of {} cells: {line}", cells.len());
        assert!(states.contains(&cells[3]), "mcap_log: unknown state in telemetry.csv: {line}");
        for (i, cell) in cells.iter().enumerate() {
            match i {
                3 => {}
                6 => cell.split(';').filter(|c| !c.is_empty()).for_each(|c| check_number("telemetry.csv", c)),
                9 => {
                    for name in cell.split(';').filter(|c| !c.is_empty()) {
                        assert!(reels.contains(&name), "mcap_log: unknown reel in telemetry.csv: {line}");
                    }
                }
                _ => check_number("telemetry.csv", cell),
            }
        }
    }
    for line in text("commands.csv", commands).lines().skip(1) {
        let mut cells = line.splitn(3, ',');
        check_number("commands.csv", cells.next().unwrap_or(""));
        check_number("commands.csv", cells.next().unwrap_or(""));
        let msg = cells.next().unwrap_or("");
        assert!(!msg.contains("null"), "mcap_log: a non-finite number in commands.csv: {line}");
    }
    // Event texts are the log's own (any text, quoted); their times are ours.
    let events = text("events.csv", events);
    let mut rest = events.lines().skip(1);
    while let Some(line) = rest.next() {
        check_number("events.csv", line.split(',').next().unwrap_or(""));
        // A quoted text with line breaks continues on the next lines.
        let mut quotes = line.matches('"').count();
        while quotes % 2 == 1 {
            let Some(next) = rest.next() else { break };
            quotes += next.matches('"').count();
        }
    }
}

/// The contract, on `data` read as a log.
pub fn mcap_log(data: &[u8]) {
    let open = || LogReader::new(Cursor::new(data), "fuzz.mcap");
    let reader = match open() {
        Ok(r) => r,
        Err(e) => return check_error("open", &e),
    };
    match info_of(reader) {
        Ok(i) => {
            assert_eq!(i.topics.values().sum::<u64>(), i.messages, "mcap_log: topic counts do not add up");
            assert!(i.messages * 31 <= data.len() as u64, "mcap_log: more messages than records fit: {}", i.messages);
            if let Some((a, b)) = i.span_ns {
                assert!(a <= b, "mcap_log: span backwards");
            }
        }
        Err(e) => check_error("info", &e),
    }

    // Export, into memory.
    let Ok(mut reader) = open() else { panic!("mcap_log: opens once, not twice") };
    let Ok(mut export) = CsvExport::new(Vec::new(), Vec::new(), Vec::new()) else { unreachable!() };
    loop {
        match reader.next() {
            Ok(Some(m)) => export.message(&m).unwrap_or_else(|e| panic!("mcap_log: writing to memory failed: {e}")),
            Ok(None) => break,
            Err(e) => {
                check_error("export", &e);
                break;
            }
        }
    }
    let bad = export.bad;
    let rows = export.rows;
    let (t, c, e) = export.into_inner();
    check_csv(&t, &c, &e);
    let written = t.len() + c.len() + e.len();
    assert!(written <= 4 * data.len() + 256, "mcap_log: {written} bytes of CSV from {} bytes of log", data.len());
    assert!(rows.iter().sum::<u64>() + bad.total() <= data.len() as u64 / 31, "mcap_log: more rows than messages");

    // Replay, when short enough.
    let Ok(mut reader) = open() else { panic!("mcap_log: opens once, not twice") };
    let clock = match replay::span(&mut reader) {
        Ok(c) => c,
        Err(e) => return check_error("replay span", &e),
    };
    if clock.device_ns() > REPLAY_LIMIT.as_nanos() as u64 {
        return;
    }
    let Ok(mut reader) = open() else { panic!("mcap_log: opens once, not twice") };
    let Ok(mut dev) = vine_sim::SimDevice::new(&vine_model::RobotParams::ucsb2021()) else {
        panic!("mcap_log: the simulated robot does not start")
    };
    match replay::replay(&mut reader, &mut dev, REPLAY_LIMIT, &mut |_| {}) {
        Ok(r) => {
            for (what, v) in
                [("worst reel", r.worst_reel_mm), ("worst pressure", r.worst_main_kpa), ("device time", r.device_s)]
            {
                assert!(v.is_finite() && v >= 0.0, "mcap_log: replay {what} = {v}");
            }
            assert!(r.device_s <= clock.device_ns() as f64 * 1e-9 + 1e-9, "mcap_log: replay longer than its span");
            assert_eq!(r.gaps, clock.gaps, "mcap_log: replay and span disagree on the gaps");
        }
        Err(e) => check_error("replay", &e),
    }
}

/// The plan reader's contract, shared by the `plan_file` fuzz target and
/// `tests/plan_corpus.rs`: on any bytes, [`crate::plan_file::PlanFile::parse`]
/// of their text either refuses with one non-empty line of at most
/// [`ERROR_LIMIT`] characters and no control character, or gives a plan
/// whose check against the `ucsb2021` robot's limits does the same, and
/// whose every step that passes converts into protocol targets of finite
/// numbers within the limits the check used.
pub fn plan_file(data: &[u8]) {
    use crate::plan_file::{PlanFile, PlanFileError};
    let one_line = |what: &str, e: &PlanFileError| {
        let msg = e.to_string();
        assert!(!msg.is_empty(), "plan_file: empty error: {what}");
        assert!(!msg.contains('\n'), "plan_file: multi-line error: {what}: {msg:?}");
        assert!(!msg.chars().any(char::is_control), "plan_file: control character: {what}: {msg:?}");
        assert!(msg.chars().count() <= ERROR_LIMIT, "plan_file: long error: {what}: {} characters", msg.len());
    };
    let text = String::from_utf8_lossy(data);
    let plan = match PlanFile::parse(&text, "fuzz.json") {
        Ok(p) => p,
        Err(e) => return one_line("parse", &e),
    };
    let limits = crate::run::limits_of(&vine_model::RobotParams::ucsb2021());
    if let Err(e) = plan.check(&limits) {
        return one_line("check", &e);
    }
    for s in &plan.steps {
        let t = s.protocol_targets();
        let all = t.tendons_m.iter().chain(t.locking_reels_m.iter()).chain([&t.main_reel_m, &t.main_pressure_pa]);
        assert!(all.clone().all(|v| v.is_finite()), "plan_file: a passed step sends a non-finite number: {t:?}");
        assert!(t.main_reel_m <= limits.main_reel_max_m, "plan_file: a passed step exceeds the main travel: {t:?}");
        assert!(s.duration_s.is_finite() && s.duration_s >= 0.0, "plan_file: a passed duration: {}", s.duration_s);
    }
}
