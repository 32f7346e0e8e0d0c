//! How a log reaches its file: whole records at a time, behind a tail that
//! keeps the file a readable MCAP file whenever the writer stops.
//!
//! Between two appends the file is the MCAP writer's bytes so far and then
//! the *tail* ([`TAIL`]): an "unfinished" private record, a data end
//! record, a footer without a summary and the end magic. Every default
//! reader (the Python `mcap` package's `make_reader`, the `mcap` crate's
//! `MessageStream`, the viewers' unindexed path) reads such a file to its
//! end: it is an MCAP file without a summary. vine's own reader stops at
//! the unfinished record and says the log was cut short.
//!
//! New records (a finished chunk and its message indexes) go in by four
//! writes, so that the file reads at every moment as it did before them or
//! as it does after them, never as half of a chunk:
//!
//! 1. a new tail where the file will end;
//! 2. over the first 9 bytes of the old tail, the header of a padding
//!    record (a private opcode readers skip) that covers everything up to
//!    the new tail;
//! 3. the new records but their first 9 bytes, inside the padding;
//! 4. those 9 bytes (the first record's opcode and length) over the
//!    padding's header.
//!
//! A process killed during write 3 leaves the padding, which readers skip
//! whatever it holds; writes 1, 2 and 4 are at most [`TAIL_LEN`] bytes and
//! never cross a 4 KiB boundary (the writer pads its records to keep every
//! tail inside one page, [`padding`]), and Linux copies a write into the
//! page cache page by page, stopping only between pages when the process
//! is killed, so each lands whole or not at all. The last append (the
//! summary) puts its tail past the end and truncates it away afterwards.
//!
//! A failed write (a full disk) leaves the file as it was before the
//! append, as far as it can be undone, and the appender refuses further
//! writes.

use std::fs::File;
use std::io;

/// The padding record's opcode (a private one, 0x80 and above, which
/// readers skip).
pub(crate) const PAD: u8 = 0xF6;

/// The opcode of the record that marks where an unfinished log's data end.
pub(crate) const UNFINISHED: u8 = 0xF7;

/// The unfinished record's content.
pub(crate) const UNFINISHED_BODY: &[u8] = b"vine: log not finished";

/// The tail's length (bytes).
pub(crate) const TAIL_LEN: usize = 9 + UNFINISHED_BODY.len() + 13 + 29 + 8;

/// The page size whose boundaries the small writes never cross.
pub(crate) const PAGE: u64 = 4096;

/// The tail of an unfinished log.
pub(crate) const TAIL: [u8; TAIL_LEN] = {
    let mut t = [0u8; TAIL_LEN];
    let mut at = 0;
    // The unfinished record.
    t[at] = UNFINISHED;
    t[at + 1] = UNFINISHED_BODY.len() as u8;
    at += 9;
    let mut i = 0;
    while i < UNFINISHED_BODY.len() {
        t[at + i] = UNFINISHED_BODY[i];
        i += 1;
    }
    at += UNFINISHED_BODY.len();
    // A data end record: its data section CRC 0 (none).
    t[at] = 0x0F;
    t[at + 1] = 4;
    at += 9 + 4;
    // A footer: no summary, no summary offsets, no summary CRC.
    t[at] = 0x02;
    t[at + 1] = 20;
    at += 9 + 20;
    let magic = b"\x89MCAP0\r\n";
    let mut i = 0;
    while i < 8 {
        t[at + i] = magic[i];
        i += 1;
    }
    t
};

/// Whether a tail written at `at` stays inside one page.
pub(crate) fn fits(at: u64) -> bool {
    at % PAGE <= PAGE - TAIL_LEN as u64
}

/// The length of the padding record (0: none; else at least 9 bytes) to
/// put after `len` bytes of records appended at `end`, so that they are at
/// least [`TAIL_LEN`] bytes (the new tail must not overlap the old one)
/// and the tail after them [`fits`].
pub(crate) fn padding(end: u64, len: usize) -> usize {
    if len >= TAIL_LEN && fits(end + len as u64) {
        return 0;
    }
    let mut p = 9.max(TAIL_LEN.saturating_sub(len));
    let r = (end + (len + p) as u64) % PAGE;
    if r > PAGE - TAIL_LEN as u64 {
        p += (PAGE - r) as usize;
    }
    p
}

/// The header of a padding record of `len` bytes of content.
fn pad_header(len: u64) -> [u8; 9] {
    let mut h = [0u8; 9];
    h[0] = PAD;
    h[1..].copy_from_slice(&len.to_le_bytes());
    h
}

/// Where a log's bytes go: a file, or (in tests) a record of the writes.
pub(crate) trait Storage {
    /// Write all of `data` at `at`.
    fn write_at(&mut self, at: u64, data: &[u8]) -> io::Result<()>;
    /// Cut or extend the file to `len` bytes.
    fn set_len(&mut self, len: u64) -> io::Result<()>;
}

impl Storage for File {
    #[cfg(unix)]
    fn write_at(&mut self, at: u64, data: &[u8]) -> io::Result<()> {
        std::os::unix::fs::FileExt::write_all_at(self, data, at)
    }

    #[cfg(not(unix))]
    fn write_at(&mut self, at: u64, data: &[u8]) -> io::Result<()> {
        use std::io::{Seek, SeekFrom, Write};
        self.seek(SeekFrom::Start(at))?;
        self.write_all(data)
    }

    fn set_len(&mut self, len: u64) -> io::Result<()> {
        File::set_len(self, len)
    }
}

/// Appends whole records to a log behind its tail (see the module's
/// documentation).
pub(crate) struct Appender<S> {
    storage: S,
    /// Where the tail starts: the MCAP writer's bytes so far.
    end: u64,
    failed: bool,
}

fn invalid(what: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, format!("the log writer's records are not aligned: {what}"))
}

impl<S: Storage> Appender<S> {
    /// Start a log in the empty `storage` with `records` (the magic, the
    /// header and the first records, [`padding`] included) and the tail,
    /// in one write.
    pub fn start(mut storage: S, records: &[u8]) -> io::Result<Self> {
        if !fits(records.len() as u64) {
            return Err(invalid("the first tail crosses a page"));
        }
        let mut first = Vec::with_capacity(records.len() + TAIL_LEN);
        first.extend_from_slice(records);
        first.extend_from_slice(&TAIL);
        storage.write_at(0, &first)?;
        Ok(Appender { storage, end: records.len() as u64, failed: false })
    }

    /// The MCAP writer's bytes on the file so far (where the tail starts).
    pub fn end(&self) -> u64 {
        self.end
    }

    /// Append whole records (at least [`TAIL_LEN`] bytes, [`padding`]
    /// included) before the tail.
    pub fn append(&mut self, records: &[u8]) -> io::Result<()> {
        let end = self.end + records.len() as u64;
        if records.len() < TAIL_LEN || !fits(end) {
            return Err(invalid("a tail would overlap the last one or cross a page"));
        }
        self.put(records, end)?;
        self.end = end;
        Ok(())
    }

    /// Write the log's last records (the data end, the summary, the footer
    /// and the end magic) in place of the tail, and cut the file after
    /// them.
    pub fn finish(&mut self, records: &[u8]) -> io::Result<()> {
        let end = self.end + records.len() as u64;
        // The passing tail goes where it fits, past the end if need be.
        let mut at = end.max(self.end + TAIL_LEN as u64);
        if !fits(at) {
            at = at.next_multiple_of(PAGE);
        }
        if records.len() < 9 {
            return Err(invalid("the last records are shorter than a record header"));
        }
        self.put(records, at)?;
        self.storage.set_len(end).inspect_err(|_| self.failed = true)?;
        self.end = end;
        Ok(())
    }

    /// Put `records` at the end behind a new tail at `tail_at` (writes 1 to
    /// 4 of the module's documentation).
    fn put(&mut self, records: &[u8], tail_at: u64) -> io::Result<()> {
        if self.failed {
            return Err(io::Error::other("an earlier write to the log failed"));
        }
        let end = self.end;
        if let Err(e) = self.storage.write_at(tail_at, &TAIL) {
            // Undo what the file grew by, if anything.
            let _ = self.storage.set_len(end + TAIL_LEN as u64);
            self.failed = true;
            return Err(e);
        }
        let steps = |s: &mut S| -> io::Result<()> {
            s.write_at(end, &pad_header(tail_at - end - 9))?;
            s.write_at(end + 9, &records[9..])?;
            s.write_at(end, &records[..9])
        };
        steps(&mut self.storage).inspect_err(|_| self.failed = true)
    }

    /// The storage, for closing.
    pub fn into_inner(self) -> S {
        self.storage
    }
}
