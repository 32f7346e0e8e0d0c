//! A log as CSV files: `telemetry.csv`, `commands.csv`, `events.csv`.

use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use serde::Serialize;
use vine_model::units::number_text;

use super::newfile::{CSV, NewFile, TempName, check_target};
use super::records::{COMMAND_TOPIC, EVENT_TOPIC, TELEMETRY_TOPIC, VineRecord, decode};
use super::{LogError, Message};

/// Messages of vine's topics that were not what vine writes there (see
/// [`VineRecord::Bad`]), per topic; left out of every output.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct BadRecords {
    /// On `/vine/telemetry`.
    pub telemetry: u64,
    /// On `/vine/command`.
    pub commands: u64,
    /// On `/vine/event`.
    pub events: u64,
}

impl BadRecords {
    /// Count one on `topic`.
    pub fn count(&mut self, topic: &str) {
        match topic {
            TELEMETRY_TOPIC => self.telemetry += 1,
            COMMAND_TOPIC => self.commands += 1,
            EVENT_TOPIC => self.events += 1,
            _ => {}
        }
    }

    /// All of them.
    pub fn total(&self) -> u64 {
        self.telemetry + self.commands + self.events
    }
}

/// "1 telemetry record, 2 commands and 1 event" (the non-zero counts).
impl fmt::Display for BadRecords {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let plural = |n: u64, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
        let parts: Vec<String> = [
            (self.telemetry, "telemetry record", "telemetry records"),
            (self.commands, "command", "commands"),
            (self.events, "event", "events"),
        ]
        .iter()
        .filter(|(n, ..)| *n > 0)
        .map(|&(n, one, many)| plural(n, one, many))
        .collect();
        match parts.as_slice() {
            [] => f.write_str("no records"),
            [one] => f.write_str(one),
            [init @ .., last] => write!(f, "{} and {last}", init.join(", ")),
        }
    }
}

/// A CSV cell: quoted when it holds a comma, quote or line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// Seconds from `t0` to `t` (negative if the host's clock stepped back).
fn seconds_since(t0: u64, t: u64) -> String {
    let ns = t as i128 - t0 as i128;
    format!("{:.6}", ns as f64 * 1e-9)
}

/// Writes the rows of the three CSV files as messages come.
pub struct CsvExport<W: Write> {
    telemetry: W,
    commands: W,
    events: W,
    t0: Option<u64>,
    /// Rows written: telemetry, commands, events.
    pub rows: [u64; 3],
    /// Messages left out.
    pub bad: BadRecords,
}

impl<W: Write> CsvExport<W> {
    /// The telemetry file's header.
    pub const TELEMETRY_HEADER: &'static str = "time_s,seq,device_time_s,state,faults,last_applied,reel_positions_mm,main_pressure_kpa,locking_pressure_kpa,unhomed\n";
    /// The commands file's header.
    pub const COMMANDS_HEADER: &'static str = "time_s,seq,message\n";
    /// The events file's header.
    pub const EVENTS_HEADER: &'static str = "time_s,text\n";

    /// Start the three files (their headers). Times are seconds from the
    /// first message's log time.
    pub fn new(mut telemetry: W, mut commands: W, mut events: W) -> io::Result<Self> {
        telemetry.write_all(Self::TELEMETRY_HEADER.as_bytes())?;
        commands.write_all(Self::COMMANDS_HEADER.as_bytes())?;
        events.write_all(Self::EVENTS_HEADER.as_bytes())?;
        Ok(CsvExport { telemetry, commands, events, t0: None, rows: [0; 3], bad: BadRecords::default() })
    }

    /// The row of one message, if it is on one of vine's three topics.
    /// Every number is written by `number_text` (finite, at most about a
    /// dozen digits); a message that does not decode is counted in
    /// [`CsvExport::bad`] instead.
    pub fn message(&mut self, m: &Message<'_>) -> io::Result<()> {
        let t0 = *self.t0.get_or_insert(m.log_time);
        let t = seconds_since(t0, m.log_time);
        match decode(m.topic, m.data) {
            VineRecord::Telemetry(r) => {
                let reels: Vec<String> = r.reel_position_mm.iter().map(|v| number_text(*v)).collect();
                writeln!(
                    self.telemetry,
                    "{t},{},{},{},{},{},{},{},{},{}",
                    r.seq,
                    number_text(r.device_time_s),
                    r.state,
                    r.faults,
                    r.last_applied,
                    reels.join(";"),
                    number_text(r.main_pressure_kpa),
                    number_text(r.locking_pressure_kpa),
                    r.unhomed()
                )?;
                self.rows[0] += 1;
            }
            VineRecord::Command { seq, msg } => {
                let text = serde_json::to_string(&msg).map_err(io::Error::other)?;
                writeln!(self.commands, "{t},{seq},{}", csv_field(&text))?;
                self.rows[1] += 1;
            }
            VineRecord::Event(text) => {
                writeln!(self.events, "{t},{}", csv_field(&text))?;
                self.rows[2] += 1;
            }
            VineRecord::Bad(topic) => self.bad.count(topic),
            VineRecord::Other => {}
        }
        Ok(())
    }

    /// The three writers back: telemetry, commands, events.
    pub fn into_inner(self) -> (W, W, W) {
        (self.telemetry, self.commands, self.events)
    }
}

/// The three CSV files of an export, each written under a hidden temporary
/// name in the folder and moved to its name only when all are written.
pub struct CsvTargets {
    files: Vec<NewFile>,
}

impl CsvTargets {
    /// The files' names, in the order of [`CsvExport::into_inner`].
    pub const NAMES: [&'static str; 3] = ["telemetry.csv", "commands.csv", "events.csv"];

    /// Check the three files in `dir` before anything is written: a file
    /// that exists is refused unless `overwrite`; a link, folder, device or
    /// FIFO under one of the names is refused either way. Then make the
    /// folder and the three temporary files.
    pub fn create(dir: &Path, overwrite: bool) -> Result<(CsvTargets, [BufWriter<File>; 3]), LogError> {
        if let Ok(m) = std::fs::metadata(dir)
            && !m.is_dir()
        {
            return Err(LogError::Refused {
                kind: "CSV folder",
                path: dir.display().to_string(),
                message: "exists and is not a folder; give a folder".into(),
            });
        }
        for name in Self::NAMES {
            check_target(&dir.join(name), overwrite, CSV)?;
        }
        let mut files = Vec::new();
        let mut writers = Vec::new();
        for name in Self::NAMES {
            let (f, handle) = NewFile::create(&dir.join(name), TempName::Hidden, overwrite, CSV)?;
            files.push(f);
            writers.push(BufWriter::new(handle));
        }
        let writers: [BufWriter<File>; 3] = writers.try_into().map_err(|_| LogError::Refused {
            kind: "CSV folder",
            path: dir.display().to_string(),
            message: "internal error: not three files".into(),
        })?;
        Ok((CsvTargets { files }, writers))
    }

    /// Flush the three files, then move each to its name (so a full disk
    /// stops the export before any file is moved). On an error every
    /// temporary file not yet moved is removed.
    pub fn commit(mut self, writers: [BufWriter<File>; 3]) -> Result<(), LogError> {
        let mut handles = Vec::new();
        for (file, writer) in self.files.iter().zip(writers) {
            let handle = writer.into_inner().map_err(|e| LogError::Io {
                kind: CSV.noun,
                path: file.target().display().to_string(),
                what: "cannot write",
                error: e.into_error(),
            })?;
            handles.push(handle);
        }
        for (file, handle) in self.files.iter_mut().zip(handles) {
            file.commit(handle)?;
        }
        Ok(())
    }
}
