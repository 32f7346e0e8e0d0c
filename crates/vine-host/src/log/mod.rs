//! The telemetry log: every command and every device frame, as it happens,
//! in an MCAP file with JSON-schema channels that Foxglove and other MCAP
//! viewers open.
//!
//! Channels (all `json` messages with a `jsonschema` schema):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/vine/command` | `vine.Command` | every frame the host sends |
//! | `/vine/telemetry` | `vine.Telemetry` | every telemetry frame, in people's units |
//! | `/vine/device` | `vine.DeviceMessage` | every other device frame (acks, nacks, faults, hello-ack) |
//! | `/vine/shape/predicted` | `foxglove.SceneUpdate` | the plan's body after each step, a line strip |
//! | `/vine/shape/measured` | `foxglove.SceneUpdate` | the body the telemetry implies, a line strip |
//! | `/vine/event` | `vine.Event` | progress and verdicts, one line each |
//!
//! Log time is nanoseconds since the Unix epoch on the host's clock (the
//! simulated device's own clock for a lockstep simulation).
//!
//! **Writing** ([`Recorder`]): a log for `run.mcap` is written as
//! `run.mcap.partial` beside it and renamed to `run.mcap` when the run
//! finishes, so a file under the log's name is always complete. Each chunk
//! is built in memory and reaches the file whole (its header, its records
//! and its message indexes), at least every second ([`FLUSH_EVERY`]), and
//! the file always ends as an MCAP file without a summary (a data end
//! record, a footer and the end magic, after a private record that marks
//! it unfinished; see `tail.rs`). So a host killed mid-run, even in the
//! middle of a write, leaves `run.mcap.partial` that opens in the default
//! readers of other tools (the Python `mcap` package's `make_reader`, the
//! `mcap` crate's `MessageStream`, Foxglove) with every message up to its
//! last finished chunk, under a second before the kill; `vine log` reads
//! the same and says it was cut short. An existing `run.mcap` or
//! `run.mcap.partial` is never truncated: it is refused unless the caller
//! allows replacing it, and even then it is replaced only by the rename at
//! the end. A directory, a symbolic link, a device or a FIFO is never
//! written to or replaced.
//!
//! **Reading** ([`LogReader`], [`open`]): a regular file only (the rule of
//! `vine_config::files::open_regular`), at most [`LOG_FILE_LIMIT`] bytes,
//! streamed record by record, so memory is bounded by [`RECORD_LIMIT`] and
//! the channel table, not by the file (see [`RECORD_LIMIT`], [`LogReader`]). A file that does
//! not begin with the MCAP magic bytes and a header record is refused as
//! not a log. An unfinished log (a killed writer's) reads up to its mark;
//! a file without its end (a writer of older versions killed, a file cut
//! short) reads up to where it stops making sense; a complete file that
//! does not read is an error.
//!
//! Reading back: [`CsvExport`] (CSV files), [`replay`] (the commands on the
//! simulated robot). Every number either writes is finite and short.

mod export;
mod newfile;
mod reader;
mod records;
pub mod replay;
mod tail;
mod writer;

use vine_model::error::{Clean, Quoted};

pub use export::{BadRecords, CsvExport, CsvTargets};
pub use reader::{
    LOG_FILE_LIMIT, LogInfo, LogReader, LoggedMessage, Message, RECORD_LIMIT, TOPIC_LIMIT, info, info_of, open,
    read_log,
};
pub use records::{COMMAND_TOPIC, DECODE_LIMIT, EVENT_TOPIC, TELEMETRY_TOPIC, TelemetryRecord, VineRecord, decode};
pub use writer::{FLUSH_EVERY, PARTIAL_SUFFIX, Recorder, ShapeKind, body_points, now_ns};

/// Why a log could not be written or read. Display is one line that names
/// the file and says the cause once; no variant has a `source()`, so a
/// caller that prints the chain of causes prints it once.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file could not be opened for reading: missing, not a regular
    /// file, or over [`LOG_FILE_LIMIT`] (the message names the file).
    #[error("{0}")]
    File(vine_config::ConfigError),
    /// Reading or writing failed.
    #[error("{kind} {}: {what}: {error}", Clean(.path))]
    Io {
        /// "telemetry log", "CSV file".
        kind: &'static str,
        /// The path given.
        path: String,
        /// What was being done ("cannot write").
        what: &'static str,
        /// The OS error.
        error: std::io::Error,
    },
    /// An output refused before anything was written to it.
    #[error("{kind} {} {message}", Clean(.path))]
    Refused {
        /// "telemetry log", "CSV file".
        kind: &'static str,
        /// The path given.
        path: String,
        /// What it is and what to do instead.
        message: String,
    },
    /// A finished file that could not be moved to its name; its content is
    /// kept under the temporary name.
    #[error("{kind} {}: {why}; what was written is kept as {}", Clean(.path), Clean(.kept))]
    NotMoved {
        /// "telemetry log".
        kind: &'static str,
        /// The target.
        path: String,
        /// The temporary file, which holds everything.
        kept: String,
        /// Why.
        why: String,
    },
    /// The file is not an MCAP log at all.
    #[error("{} is not an MCAP log: {why}", Clean(.path))]
    NotMcap {
        /// The path given.
        path: String,
        /// What it is instead.
        why: String,
    },
    /// An MCAP log that does not read (damaged, or not written as vine
    /// writes its logs).
    #[error("telemetry log {}: after {messages} messages, {why}", Clean(.path))]
    Damaged {
        /// The path given.
        path: String,
        /// Messages read before.
        messages: u64,
        /// What is wrong.
        why: String,
    },
    /// The MCAP writer failed.
    #[error("telemetry log {}: cannot write: {}", Clean(.path), reason(.error))]
    Write {
        /// The target.
        path: String,
        /// What went wrong.
        error: mcap::McapError,
    },
    /// A replay refused before it starts.
    #[error("telemetry log {}: {why}", Clean(.path))]
    Replay {
        /// The path given.
        path: String,
        /// Why.
        why: String,
    },
}

/// An MCAP error in one line, said once, user text escaped.
pub(crate) fn reason(e: &mcap::McapError) -> String {
    use mcap::McapError as E;
    match e {
        E::UnexpectedEof => "the file ends in the middle of a record".into(),
        E::UnexpectedEoc => "a chunk ends in the middle of a record".into(),
        E::BadChunkCrc { .. } => "a chunk's CRC does not match its content (the file is damaged)".into(),
        E::BadDataCrc { .. } => "the data section's CRC does not match its content (the file is damaged)".into(),
        E::BadMagic => "its end magic bytes are wrong".into(),
        E::BytesAfterEndMagic => "bytes follow its end magic".into(),
        // The writer's placeholder length of the chunk it has not finished.
        E::RecordTooLarge { opcode: 0x06, len: u64::MAX } => {
            "an unfinished chunk, the one being written when the writer stopped".into()
        }
        E::RecordTooLarge { opcode, len } => format!(
            "a record (opcode {opcode:#04x}) claims {len} bytes; vine reads records of at most {} MiB",
            RECORD_LIMIT >> 20
        ),
        E::ChunkTooLarge(len) => format!("a chunk claims {len} bytes, more than vine reads or the chunk holds"),
        E::BadChunkLength { header, available } => {
            format!("a chunk's header claims {header} bytes where the chunk holds {available}")
        }
        E::UnsupportedCompression(name) => {
            format!("a chunk is compressed with {}; vine reads uncompressed logs (as it writes them)", Quoted(name))
        }
        E::Parse(_) => "a record does not parse".into(),
        E::Io(e) => e.to_string(),
        other => Clean(&other.to_string()).to_string(),
    }
}

#[cfg(test)]
mod tests;
