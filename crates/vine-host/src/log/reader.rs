//! The reader: [`LogReader`], a stream of messages with bounded memory.

use std::collections::BTreeMap;
use std::io::{Cursor, Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::Arc;

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Serialize;

use super::tail::{self, TAIL, TAIL_LEN};
use super::{LogError, reason};

/// Largest log read (bytes): 16 GiB, about three days of a run at the
/// 60 kB/s `vine run` logs (100 Hz telemetry, the commands and shapes).
/// Checked before reading; reading is streamed, so the limit bounds the
/// time a read takes, not its memory.
pub const LOG_FILE_LIMIT: u64 = 16 << 30;

/// Largest record read (bytes): 16 MiB. A chunk is read whole; vine's
/// chunks are about 1 MiB (its largest message, a body of 100 000 points,
/// is 6 MB). The reader holds at most about three records' worth (the MCAP
/// reader's buffer, the chunk's records, one message) plus its channel
/// table (at most 65 536 topics of [`TOPIC_LIMIT`] bytes, 64 MiB; twice that
/// for [`info_of`]'s counts): under 250 MiB whatever the file, a few MB
/// for vine's own logs.
pub const RECORD_LIMIT: usize = 16 << 20;

/// Longest channel topic read (bytes).
pub const TOPIC_LIMIT: usize = 1024;

/// Largest header record (its profile and library names).
const HEADER_LIMIT: u64 = 64 << 10;

/// Bytes asked of the file at a time.
const READ_SIZE: usize = 256 << 10;

/// A footer record (opcode, length, 20 bytes) and the end magic.
const FOOTER_TAIL: usize = 1 + 8 + 20 + 8;

/// One message, borrowed from the reader until the next is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Message<'a> {
    /// Its channel's topic.
    pub topic: &'a str,
    /// Its channel's id.
    pub channel: u16,
    /// Its sequence number (as the writer counted).
    pub sequence: u32,
    /// Log time (ns since the epoch).
    pub log_time: u64,
    /// Publish time (ns since the epoch).
    pub publish_time: u64,
    /// Its content (JSON in vine's logs).
    pub data: &'a [u8],
}

/// Reads an MCAP log message by message, in file order, from anything
/// `Read + Seek` (a file, a `Cursor` over bytes).
///
/// - Refused at once ([`LogError::NotMcap`]): an empty file, one that does
///   not begin with the MCAP magic bytes, one whose first record is not a
///   header that parses.
/// - A file that ends properly (footer and end magic) is *complete*: any
///   record that does not read is an error ([`LogError::Damaged`]), and
///   chunk and data CRCs are checked.
/// - An unfinished log (the tail vine's writer keeps at the end until it
///   finishes: a private "unfinished" record, a data end, a footer without
///   a summary) is not complete: it is read up to its unfinished record,
///   every message of its finished chunks.
/// - A file without its end (a writer of an older vine killed mid-run, a
///   file cut short) is read up to the first record that does not read:
///   the messages of its finished chunks. Why it stopped is
///   [`LogReader::cut`].
/// - Records larger than [`RECORD_LIMIT`], topics longer than
///   [`TOPIC_LIMIT`] and a channel redefined with another topic are
///   damage; compressed chunks are not read (vine writes none).
/// - A message on a channel never defined is skipped and counted
///   ([`LogReader::without_channel`]).
/// - Only the length measured when the reader was made is read, so a file
///   still being written reads as it was then.
pub struct LogReader<R> {
    source: R,
    path: String,
    len: u64,
    remaining: u64,
    complete: bool,
    reader: LinearReader,
    /// The records of the chunk being read, and where the next one starts.
    chunk: Vec<u8>,
    chunk_at: usize,
    state: State,
    messages: u64,
    done: bool,
    cut: Option<String>,
}

/// What the records read so far established.
#[derive(Default)]
struct State {
    channels: BTreeMap<u16, Arc<str>>,
    /// The last message's content.
    data: Vec<u8>,
    without_channel: u64,
    data_end: bool,
}

/// What one record means for the reader.
enum Step {
    /// A message (its content in `State::data`): channel, sequence, log
    /// and publish time.
    Message(u16, u32, u64, u64),
    /// Nothing to yield.
    Next,
    /// It does not read; why.
    Stop(String),
}

impl State {
    /// Take one record (a top-level one or one inside a chunk).
    fn record(&mut self, opcode: u8, data: &[u8]) -> Step {
        match opcode {
            op::CHANNEL => {
                let Some((id, topic)) = parse_channel(data) else {
                    return Step::Stop("a channel record does not parse".into());
                };
                if topic.len() > TOPIC_LIMIT {
                    return Step::Stop(format!("a channel's topic is {} bytes (at most {TOPIC_LIMIT})", topic.len()));
                }
                match self.channels.get(&id) {
                    Some(known) if &**known != topic => {
                        Step::Stop(format!("channel {id} is defined twice, with different topics"))
                    }
                    Some(_) => Step::Next,
                    None => {
                        self.channels.insert(id, Arc::from(topic));
                        Step::Next
                    }
                }
            }
            op::MESSAGE => {
                let Some((channel, sequence, log_time, publish_time, body)) = parse_message(data) else {
                    return Step::Stop("a message record is too short".into());
                };
                if self.data_end {
                    return Step::Stop("a message follows the data section's end record".into());
                }
                if !self.channels.contains_key(&channel) {
                    self.without_channel += 1;
                    return Step::Next;
                }
                self.data.clear();
                self.data.extend_from_slice(body);
                Step::Message(channel, sequence, log_time, publish_time)
            }
            // The summary after it repeats what the data section said; it
            // is read through (to the end magic) but not used.
            op::DATA_END => {
                self.data_end = true;
                Step::Next
            }
            _ => Step::Next,
        }
    }
}

/// The records of a chunk record (which the MCAP reader yields whole),
/// checked: uncompressed, its sizes consistent, its CRC (when set) right.
fn chunk_records(body: &[u8]) -> Result<&[u8], String> {
    let short = || "a chunk's header does not parse".to_string();
    let uncompressed = u64::from_le_bytes(body.get(16..24).ok_or_else(short)?.try_into().map_err(|_| short())?);
    let crc = u32::from_le_bytes(body.get(24..28).ok_or_else(short)?.try_into().map_err(|_| short())?);
    let (compression, at) = string_at(body, 28).ok_or_else(short)?;
    if !compression.is_empty() {
        return Err(format!(
            "a chunk is compressed with {}; vine reads uncompressed logs (as it writes them)",
            vine_model::error::Quoted(compression)
        ));
    }
    let len = u64::from_le_bytes(body.get(at..at + 8).ok_or_else(short)?.try_into().map_err(|_| short())?);
    let records = usize::try_from(len)
        .ok()
        .and_then(|n| body.get(at + 8..(at + 8).checked_add(n)?))
        .ok_or_else(|| format!("a chunk's records claim {len} bytes, more than the chunk holds"))?;
    if uncompressed != len {
        return Err(format!("a chunk's sizes disagree ({uncompressed} and {len} bytes, uncompressed)"));
    }
    if crc != 0 && crc32(records) != crc {
        return Err("a chunk's CRC does not match its content (the file is damaged)".into());
    }
    Ok(records)
}

/// The CRC-32 (IEEE 802.3, reflected) MCAP uses.
pub(crate) fn crc32(data: &[u8]) -> u32 {
    const TABLE: [[u32; 256]; 4] = {
        let mut t = [[0u32; 256]; 4];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
                k += 1;
            }
            t[0][i] = c;
            i += 1;
        }
        let mut i = 0;
        while i < 256 {
            let mut j = 1;
            while j < 4 {
                t[j][i] = (t[j - 1][i] >> 8) ^ t[0][(t[j - 1][i] & 0xFF) as usize];
                j += 1;
            }
            i += 1;
        }
        t
    };
    let mut c = !0u32;
    let mut words = data.chunks_exact(4);
    for w in &mut words {
        let x = c ^ u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
        c = TABLE[3][(x & 0xFF) as usize]
            ^ TABLE[2][((x >> 8) & 0xFF) as usize]
            ^ TABLE[1][((x >> 16) & 0xFF) as usize]
            ^ TABLE[0][(x >> 24) as usize];
    }
    for &b in words.remainder() {
        c = TABLE[0][((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    !c
}

fn read_up_to<R: Read>(source: &mut R, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match source.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// A string field (u32 length, UTF-8) at `at`; the string and the offset
/// after it.
fn string_at(data: &[u8], at: usize) -> Option<(&str, usize)> {
    let len = u32::from_le_bytes(data.get(at..at + 4)?.try_into().ok()?) as usize;
    let end = (at + 4).checked_add(len)?;
    let s = std::str::from_utf8(data.get(at + 4..end)?).ok()?;
    Some((s, end))
}

/// A channel record's id and topic.
fn parse_channel(data: &[u8]) -> Option<(u16, &str)> {
    let id = u16::from_le_bytes(data.get(0..2)?.try_into().ok()?);
    let (topic, _) = string_at(data, 4)?;
    Some((id, topic))
}

/// A message record: channel, sequence, log time, publish time, content.
fn parse_message(data: &[u8]) -> Option<(u16, u32, u64, u64, &[u8])> {
    let channel = u16::from_le_bytes(data.get(0..2)?.try_into().ok()?);
    let sequence = u32::from_le_bytes(data.get(2..6)?.try_into().ok()?);
    let log_time = u64::from_le_bytes(data.get(6..14)?.try_into().ok()?);
    let publish_time = u64::from_le_bytes(data.get(14..22)?.try_into().ok()?);
    Some((channel, sequence, log_time, publish_time, &data[22..]))
}

impl<R: Read + Seek> LogReader<R> {
    /// Check the start of the log (`path` names it in messages) and whether
    /// it ends properly.
    pub fn new(mut source: R, path: impl Into<String>) -> Result<Self, LogError> {
        let path = path.into();
        let io = |error| LogError::Io { kind: "telemetry log", path: path.clone(), what: "cannot read", error };
        let not = |why: String| LogError::NotMcap { path: path.clone(), why };
        let len = source.seek(SeekFrom::End(0)).map_err(io)?;
        if len == 0 {
            return Err(not("the file is empty".into()));
        }
        // The tail of a log whose writer was killed (an unfinished record,
        // a data end and a footer without a summary) is not an end.
        let unfinished = if len >= (mcap::MAGIC.len() + TAIL_LEN) as u64 {
            let mut end = [0u8; TAIL_LEN];
            source.seek(SeekFrom::End(-(TAIL_LEN as i64))).map_err(io)?;
            read_up_to(&mut source, &mut end).map_err(io)? == TAIL_LEN && end == TAIL
        } else {
            false
        };
        let complete = if !unfinished && len >= (mcap::MAGIC.len() + FOOTER_TAIL) as u64 {
            let mut tail = [0u8; FOOTER_TAIL];
            source.seek(SeekFrom::End(-(FOOTER_TAIL as i64))).map_err(io)?;
            let n = read_up_to(&mut source, &mut tail).map_err(io)?;
            n == FOOTER_TAIL && tail[0] == op::FOOTER && tail[1..9] == 20u64.to_le_bytes() && &tail[29..] == mcap::MAGIC
        } else {
            false
        };
        source.seek(SeekFrom::Start(0)).map_err(io)?;
        let mut head = [0u8; 8 + 9];
        let n = read_up_to(&mut source, &mut head).map_err(io)?;
        if n < 8 || &head[..8] != mcap::MAGIC {
            // A plan or a robot file given by mistake: say so.
            let start = &head[..n];
            let text = match std::str::from_utf8(start) {
                Ok(t) => t,
                Err(e) => std::str::from_utf8(&start[..e.valid_up_to()]).unwrap_or(""),
            };
            let is_text = n > 0 && text.len() + 3 >= n && text.chars().all(|c| !c.is_control() || c.is_whitespace());
            return Err(not(if is_text {
                "it begins with text, not the MCAP magic bytes".into()
            } else {
                "it does not begin with the MCAP magic bytes".into()
            }));
        }
        if n < head.len() {
            return Err(not("it ends after the MCAP magic bytes, before its header record".into()));
        }
        if head[8] != op::HEADER {
            return Err(not(format!("its first record (opcode {:#04x}) is not an MCAP header", head[8])));
        }
        let header_len = u64::from_le_bytes(head[9..17].try_into().unwrap_or_default());
        if header_len > HEADER_LIMIT || header_len > len - head.len() as u64 {
            return Err(not(format!(
                "its header record claims {header_len} bytes (the file has {} after it)",
                len - head.len() as u64
            )));
        }
        let mut header = vec![0u8; header_len as usize];
        source.read_exact(&mut header).map_err(io)?;
        let parsed = string_at(&header, 0).and_then(|(_, at)| string_at(&header, at));
        if parsed.is_none() {
            return Err(not("its header record does not parse".into()));
        }
        // The whole file goes through the MCAP reader, so the data
        // section's CRC covers what it should.
        source.seek(SeekFrom::Start(0)).map_err(io)?;
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(!complete)
            .with_check_finishes_after_end_magic(complete)
            // Chunks come whole and are read here ([`chunk_records`]): the
            // MCAP crate's own chunk reading trusts an inner record's length
            // (it underflows its count of the chunk's bytes).
            .with_emit_chunks(true)
            .with_validate_data_section_crc(true)
            .with_record_length_limit(RECORD_LIMIT);
        Ok(LogReader {
            source,
            path,
            len,
            remaining: len,
            complete,
            reader: LinearReader::new_with_options(options),
            chunk: Vec::new(),
            chunk_at: 0,
            state: State::default(),
            messages: 0,
            done: false,
            cut: None,
        })
    }

    /// Whether the file ends properly (its footer and end magic are there).
    pub fn complete(&self) -> bool {
        self.complete
    }

    /// The file's length when the reader was made.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the file was empty (never: an empty file is refused).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The name it was given.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Messages read so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Messages skipped because their channel was never defined.
    pub fn without_channel(&self) -> u64 {
        self.state.without_channel
    }

    /// Whether the data section was read to its end record (all messages
    /// read, even if the summary after it is missing).
    pub fn data_end(&self) -> bool {
        self.state.data_end
    }

    /// For a file without its end: why reading stopped before the file's
    /// end (`None`: it stopped at a record boundary or at its data end).
    pub fn cut(&self) -> Option<&str> {
        self.cut.as_deref()
    }

    /// The topic of a channel seen so far.
    pub fn topic(&self, channel: u16) -> Option<&str> {
        self.state.channels.get(&channel).map(|t| &**t)
    }

    fn stop(&mut self, why: String) -> Result<Option<Message<'_>>, LogError> {
        self.done = true;
        if self.complete {
            Err(LogError::Damaged { path: self.path.clone(), messages: self.messages, why })
        } else {
            self.cut = Some(why);
            Ok(None)
        }
    }

    /// The next message, `None` at the end (or, in a file without its end,
    /// where it stops reading).
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> Result<Option<Message<'_>>, LogError> {
        if self.done {
            return Ok(None);
        }
        let (channel, sequence, log_time, publish_time) = loop {
            // The records of the current chunk first.
            if self.chunk_at < self.chunk.len() {
                let rest = &self.chunk[self.chunk_at..];
                let Some(head) = rest.get(..9) else {
                    return self.stop("a chunk ends in the middle of a record".into());
                };
                let opcode = head[0];
                let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or_default());
                let Some(body) = usize::try_from(len).ok().and_then(|n| rest.get(9..9usize.checked_add(n)?)) else {
                    let why = format!("a record in a chunk claims {len} bytes, more than the chunk holds");
                    return self.stop(why);
                };
                self.chunk_at += 9 + body.len();
                match self.state.record(opcode, body) {
                    Step::Message(c, s, l, p) => break (c, s, l, p),
                    Step::Next => continue,
                    Step::Stop(why) => return self.stop(why),
                }
            }
            let event = match self.reader.next_event() {
                None => {
                    self.done = true;
                    return Ok(None);
                }
                Some(Err(e)) => {
                    let why = reason(&e);
                    return self.stop(why);
                }
                Some(Ok(event)) => event,
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let want = need.max(READ_SIZE).min(usize::try_from(self.remaining).unwrap_or(usize::MAX));
                    let buf = self.reader.insert(want);
                    let n = loop {
                        match self.source.read(buf) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(error) => {
                                self.done = true;
                                return Err(LogError::Io {
                                    kind: "telemetry log",
                                    path: self.path.clone(),
                                    what: "cannot read",
                                    error,
                                });
                            }
                        }
                    };
                    self.remaining -= n as u64;
                    self.reader.notify_read(n);
                }
                // Where the data of a log whose writer was killed end (what
                // follows it, if anything, is a chunk being added then).
                LinearReadEvent::Record { opcode: tail::UNFINISHED, data }
                    if !self.complete && data == tail::UNFINISHED_BODY =>
                {
                    self.done = true;
                    return Ok(None);
                }
                LinearReadEvent::Record { opcode: op::CHUNK, data } => match chunk_records(data) {
                    Ok(records) => {
                        self.chunk.clear();
                        self.chunk.extend_from_slice(records);
                        self.chunk_at = 0;
                    }
                    Err(why) => return self.stop(why),
                },
                LinearReadEvent::Record { opcode, data } => match self.state.record(opcode, data) {
                    Step::Message(c, s, l, p) => break (c, s, l, p),
                    Step::Next => {}
                    Step::Stop(why) => return self.stop(why),
                },
            }
        };
        self.messages += 1;
        let topic = self.state.channels.get(&channel).map_or("", |t| &**t);
        Ok(Some(Message { topic, channel, sequence, log_time, publish_time, data: &self.state.data }))
    }
}

/// Open the log at `path`: a regular file of at most [`LOG_FILE_LIMIT`]
/// bytes (`vine_config::files::open_regular`), then [`LogReader::new`].
pub fn open(path: &Path) -> Result<LogReader<std::fs::File>, LogError> {
    let (file, _) = vine_config::files::open_regular(path, LOG_FILE_LIMIT, "telemetry log").map_err(LogError::File)?;
    LogReader::new(file, path.display().to_string())
}

/// What a log holds: messages per topic and the time span.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LogInfo {
    /// Messages per topic.
    pub topics: BTreeMap<String, u64>,
    /// First and last log time (ns since the epoch; the smallest and the
    /// largest, whatever their order in the file).
    pub span_ns: Option<(u64, u64)>,
    /// Whether the file ended properly (false: the writer was killed; the
    /// messages up to its last finished chunk are still read).
    pub complete: bool,
    /// Messages read.
    pub messages: u64,
    /// Messages skipped because their channel was never defined.
    pub without_channel: u64,
    /// For a file without its end, whether every message was read anyway
    /// (its data section is whole; only the summary is missing).
    pub data_whole: bool,
    /// For a file without its end, why reading stopped before the end
    /// (`None`: at a record boundary).
    pub cut: Option<String>,
    /// The file's size (bytes).
    pub bytes: u64,
}

/// Read a whole log for its [`LogInfo`].
pub fn info_of<R: Read + Seek>(mut reader: LogReader<R>) -> Result<LogInfo, LogError> {
    let mut per_channel: BTreeMap<u16, u64> = BTreeMap::new();
    let mut span: Option<(u64, u64)> = None;
    while let Some(m) = reader.next()? {
        *per_channel.entry(m.channel).or_insert(0) += 1;
        let t = m.log_time;
        span = Some(span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
    }
    let mut topics = BTreeMap::new();
    for (channel, n) in per_channel {
        *topics.entry(reader.topic(channel).unwrap_or("").to_string()).or_insert(0) += n;
    }
    Ok(LogInfo {
        topics,
        span_ns: span,
        complete: reader.complete(),
        messages: reader.messages(),
        without_channel: reader.without_channel(),
        data_whole: reader.data_end(),
        cut: reader.cut().map(str::to_string),
        bytes: reader.len(),
    })
}

/// Messages per topic and the span of a log in memory.
pub fn info(bytes: &[u8]) -> Result<LogInfo, LogError> {
    info_of(LogReader::new(Cursor::new(bytes), "(in memory)")?)
}

/// One message read back from a log.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedMessage {
    /// Its topic.
    pub topic: String,
    /// Log time (ns since the epoch).
    pub time_ns: u64,
    /// Its JSON (`null` if it is not JSON).
    pub json: serde_json::Value,
}

/// Every message of a small log in memory, in file order, and whether the
/// file ended properly (a file without its end reads up to its last
/// finished chunk). For tests and small logs: it holds every message; use
/// [`LogReader`] for a file.
pub fn read_log(bytes: &[u8]) -> Result<(Vec<LoggedMessage>, bool), LogError> {
    let mut reader = LogReader::new(Cursor::new(bytes), "(in memory)")?;
    let mut out = Vec::new();
    while let Some(m) = reader.next()? {
        let json = serde_json::from_slice(m.data).unwrap_or(serde_json::Value::Null);
        out.push(LoggedMessage { topic: m.topic.to_string(), time_ns: m.log_time, json });
    }
    Ok((out, reader.complete()))
}
