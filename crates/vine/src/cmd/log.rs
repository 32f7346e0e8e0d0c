//! `vine log info|export|replay`: reading a run's MCAP log back.
//!
//! The log is read by `vine_host::log::LogReader`: a regular file only, at
//! most `LOG_FILE_LIMIT`, streamed (memory stays bounded whatever its
//! size); what is not an MCAP log is refused with one line. Export writes
//! its CSV files under temporary names and moves them into place when all
//! are written, never over an existing file without `--force` and never
//! through a link. Replay simulates at most the log's span, shortening its
//! gaps (see `vine_host::log::replay`).

use std::path::Path;

use anyhow::{Result, bail};
use vine_host::log::{BadRecords, CsvExport, CsvTargets, LogReader, replay};
use vine_model::error::{Clean, Quoted};
use vine_model::units::number_text;
use vine_sim::SimDevice;
use vine_workspace::Progress;

use crate::args::LogCommand;
use crate::{outln, progress};

pub fn run(c: LogCommand) -> Result<()> {
    match c {
        LogCommand::Info { file } => info(&file),
        LogCommand::Export { file, csv, force } => export(&file, &csv, force),
        LogCommand::Replay { file, device, robot } => replay(&file, &device, &robot),
    }
}

/// A path as messages and reports show it (escaped, cut short).
fn shown(p: &Path) -> String {
    Clean(&p.display().to_string()).to_string()
}

fn open(path: &Path) -> Result<LogReader<std::fs::File>> {
    crate::output::note_input(path);
    Ok(vine_host::log::open(path)?)
}

/// "1 message", "2 messages".
fn count(n: u64, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// An amount with two decimals, or in a short scientific form when it is
/// very large.
fn amount(v: f64) -> String {
    if v.abs() < 1e6 { format!("{v:.2}") } else { number_text(v) }
}

/// A warning for the records left out, if any.
fn warn_bad(file: &Path, bad: &BadRecords) {
    if bad.total() > 0 {
        super::warn(&format!(
            "{}: {bad} left out: not what vine writes there (a value missing, not a number or out of range)",
            shown(file)
        ));
    }
}

/// How a log was read: "complete", or how it was cut short.
fn state_text(complete: bool, data_whole: bool, cut: Option<&str>) -> String {
    if complete {
        "complete".into()
    } else if data_whole {
        "cut short in its summary (every message was read)".into()
    } else {
        match cut {
            Some(why) => format!("cut short (read up to its last finished chunk; after it {why})"),
            None => "cut short (read up to its last finished chunk)".into(),
        }
    }
}

/// The note for a report on a log that was cut short.
fn cut_note(reader: &LogReader<std::fs::File>) -> Option<String> {
    (!reader.complete()).then(|| state_text(false, reader.data_end(), reader.cut()))
}

fn info(file: &Path) -> Result<()> {
    let i = vine_host::log::info_of(open(file)?)?;
    let state = state_text(i.complete, i.data_whole, i.cut.as_deref());
    outln!("{}: {state}", shown(file));
    outln!("  {}, {}", vine_model::units::bytes_text(i.bytes as u128), count(i.messages, "message", "messages"));
    if let Some((a, b)) = i.span_ns {
        outln!("  span: {:.3} s", (b - a) as f64 * 1e-9);
    }
    for (topic, n) in &i.topics {
        outln!("  {}: {}", Clean(topic), count(*n, "message", "messages"));
    }
    if i.without_channel > 0 {
        outln!("  {} on no channel the log defines (skipped)", count(i.without_channel, "message", "messages"));
    }
    Ok(())
}

fn export(file: &Path, dir: &Path, force: bool) -> Result<()> {
    let mut reader = open(file)?;
    for name in CsvTargets::NAMES {
        crate::output::check_output(&dir.join(name))?;
    }
    let (targets, [t, c, e]) = CsvTargets::create(dir, force)?;
    let mut export = CsvExport::new(t, c, e).map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", shown(dir)))?;
    while let Some(m) = reader.next()? {
        export.message(&m).map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", shown(dir)))?;
    }
    let (rows, bad) = (export.rows, export.bad);
    let (t, c, e) = export.into_inner();
    targets.commit([t, c, e])?;
    outln!(
        "wrote telemetry.csv ({}), commands.csv ({}) and events.csv ({}) into {}",
        count(rows[0], "row", "rows"),
        count(rows[1], "row", "rows"),
        count(rows[2], "row", "rows"),
        shown(dir)
    );
    if let Some(note) = cut_note(&reader) {
        super::warn(&format!("{}: {note}", shown(file)));
    }
    warn_bad(file, &bad);
    Ok(())
}

fn replay(file: &Path, device: &str, robot: &str) -> Result<()> {
    if device != "sim" {
        bail!("replay device {}: only `sim` (the simulated robot) replays a log", Quoted(device));
    }
    let (robot, _) = super::load_robot(robot)?;
    // A first pass for the device time the replay will simulate.
    let clock = replay::span(&mut open(file)?)?;
    let limit = replay::REPLAY_LIMIT;
    if clock.device_ns() as u128 > limit.as_nanos() {
        bail!(
            "{}: replaying it would simulate {} h of device time (gaps over {} s shortened); the limit is {} h",
            shown(file),
            number_text((clock.device_ns() as f64 / 3.6e12 * 10.0).round() / 10.0),
            replay::GAP_CAP.as_secs(),
            limit.as_secs() / 3600
        );
    }
    let mut reader = open(file)?;
    let mut dev = SimDevice::new(&robot)?;
    let bar = progress::Bar::new(true);
    let total_ms = clock.device_ns() / 1_000_000;
    bar.start("replaying the log", total_ms);
    let mut done_ms = 0;
    let report = replay::replay(&mut reader, &mut dev, limit, &mut |ns| {
        let ms = ns / 1_000_000;
        if ms > done_ms {
            bar.advance(ms - done_ms);
            done_ms = ms;
        }
    })?;
    bar.finish();
    outln!(
        "replayed {} on the simulated robot over {:.1} s of device time; {} compared: reels differ by at most {} mm, \
         the main pressure by at most {} kPa",
        count(report.commands, "command", "commands"),
        report.device_s,
        count(report.compared, "telemetry frame", "telemetry frames"),
        amount(report.worst_reel_mm),
        amount(report.worst_main_kpa)
    );
    if report.gaps > 0 {
        outln!(
            "shortened {} of more than {} s between messages to {} s each ({} s of log time not simulated)",
            count(report.gaps, "gap", "gaps"),
            replay::GAP_CAP.as_secs(),
            replay::GAP_CAP.as_secs(),
            number_text((report.removed_s * 10.0).round() / 10.0)
        );
    }
    if let Some(note) = cut_note(&reader) {
        outln!("the log was {note}");
    }
    warn_bad(file, &report.bad);
    Ok(())
}
