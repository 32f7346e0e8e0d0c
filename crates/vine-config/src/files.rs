//! The rules for the files vine reads and writes.
//!
//! - **Reading**: only regular files (not directories, devices, FIFOs or
//!   sockets: `/dev/zero` is refused before a byte is read), at most a
//!   documented size per kind ([`ROBOT_FILE_LIMIT`], [`SCENE_FILE_LIMIT`],
//!   [`SEGMENT_FILE_LIMIT`]), and UTF-8 text. The size is checked before
//!   reading and the read stops at the limit, so a file that grows while it
//!   is read cannot exhaust memory either.
//! - **Naming**: a robot or scene is either a built-in name (`ucsb2021`,
//!   `wall_gap`) or a file, and a file is named by a path that has a `/`
//!   or ends in `.toml` ([`Source::of`]). A file called `free` in the
//!   working directory therefore never shadows the built-in scene; write
//!   `./free` to read it.
//! - **Writing**: [`write_atomic`] writes a temporary file next to the
//!   target and renames it over the target, so a reader never sees a
//!   half-written file and a failed write (disk full, file-size limit)
//!   leaves the old file, or none, and no truncated one.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::ConfigError;

/// Largest robot file read (bytes): 1 MiB (a complete robot file is 2 kB).
pub const ROBOT_FILE_LIMIT: u64 = 1 << 20;
/// Largest scene file read (bytes): 64 MiB (about a million polygon vertices).
pub const SCENE_FILE_LIMIT: u64 = 64 << 20;
/// Largest segment file read (bytes): 16 MiB.
pub const SEGMENT_FILE_LIMIT: u64 = 16 << 20;

/// Where a robot or scene comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Source {
    /// A built-in preset or scene, by name.
    BuiltIn(String),
    /// A file.
    File(PathBuf),
}

impl Source {
    /// The rule: a path with a `/` (or `\`) or a name ending in `.toml` is
    /// a file; anything else is a built-in name.
    ///
    /// ```
    /// use vine_config::Source;
    /// assert_eq!(Source::of("free"), Source::BuiltIn("free".into()));
    /// assert!(matches!(Source::of("./free"), Source::File(_)));
    /// assert!(matches!(Source::of("lab.toml"), Source::File(_)));
    /// ```
    pub fn of(spec: &str) -> Source {
        let is_file = spec.contains('/') || spec.contains('\\') || spec.to_ascii_lowercase().ends_with(".toml");
        if is_file { Source::File(PathBuf::from(spec)) } else { Source::BuiltIn(spec.to_string()) }
    }

    /// "built-in" or "file PATH", for reports.
    pub fn describe(&self) -> String {
        match self {
            Source::BuiltIn(_) => "built-in".into(),
            Source::File(p) => format!("file {}", p.display()),
        }
    }

    /// The file, if this is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Source::BuiltIn(_) => None,
            Source::File(p) => Some(p),
        }
    }
}

/// Open a file of `kind` ("robot", "scene", "telemetry log") for reading,
/// refusing anything that is not a regular file (checked before it is
/// opened, so a FIFO never blocks and `/dev/zero` is never read) or that is
/// larger than `limit` bytes. Returns the file and its size; a reader that
/// stops at the size (`Read::take`) never reads more than was checked,
/// even from a file that grows meanwhile.
pub fn open_regular(path: &Path, limit: u64, kind: &str) -> Result<(std::fs::File, u64), ConfigError> {
    let shown = || path.display().to_string();
    let io = |error| ConfigError::Io { path: shown(), what: "cannot read", error };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.is_dir() {
        return Err(ConfigError::NotAFile {
            path: shown(),
            message: format!("is a directory; a {kind} file is a regular file"),
        });
    }
    if !meta.is_file() {
        return Err(ConfigError::NotAFile {
            path: shown(),
            message: format!("is not a regular file (a device, FIFO or socket); a {kind} file is a regular file"),
        });
    }
    if meta.len() > limit {
        return Err(too_big(path, meta.len(), limit, kind));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    Ok((file, meta.len()))
}

fn too_big(path: &Path, len: u64, limit: u64, kind: &str) -> ConfigError {
    ConfigError::NotAFile {
        path: path.display().to_string(),
        message: format!("is {len} bytes; a {kind} file may be at most {limit} bytes ({} MiB)", limit >> 20),
    }
}

/// Read a text file of `kind` ("robot", "scene", "segment") under `limit`
/// bytes, refusing anything that is not a regular file ([`open_regular`]).
pub fn read_text(path: &Path, limit: u64, kind: &str) -> Result<String, ConfigError> {
    let shown = || path.display().to_string();
    let io = |error| ConfigError::Io { path: shown(), what: "cannot read", error };
    let (file, len) = open_regular(path, limit, kind)?;
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_big(path, bytes.len() as u64, limit, kind));
    }
    String::from_utf8(bytes).map_err(|e| ConfigError::NotAFile {
        path: shown(),
        message: format!("is not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()),
    })
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Write `bytes` to `path` atomically: into a temporary file in the same
/// directory (created if needed), flushed to disk, then renamed over `path`.
/// On any failure the temporary file is removed and the target is left as
/// it was; the error names `path`.
///
/// A target that exists and is neither a file nor a directory (a device
/// such as `/dev/null` or `/dev/stdout`, a named pipe, a socket) is written
/// in place: renaming a file over it would replace the node itself.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ConfigError> {
    let shown = || path.display().to_string();
    let io = |error| ConfigError::Io { path: shown(), what: "cannot write", error };
    let existing = std::fs::metadata(path).ok();
    if existing.as_ref().is_some_and(|m| m.is_dir()) {
        return Err(ConfigError::NotAFile { path: shown(), message: "is a directory; give a file name".into() });
    }
    if existing.is_some_and(|m| !m.is_file()) {
        let mut f = std::fs::OpenOptions::new().write(true).open(path).map_err(io)?;
        return f.write_all(bytes).and_then(|()| f.flush()).map_err(io);
    }
    let Some(name) = path.file_name() else {
        return Err(ConfigError::NotAFile { path: shown(), message: "has no file name".into() });
    };
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(".{}.{}-{n}.tmp", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_data()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

/// Whether `a` and `b` name the same existing file (same device and inode
/// on Unix, same canonical path elsewhere).
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    /// A named pipe stays a pipe and gets the bytes (renaming over it would
    /// replace it by a file, as it once replaced `/dev/null`).
    #[cfg(unix)]
    #[test]
    fn a_named_pipe_is_written_in_place() {
        use std::os::unix::fs::FileTypeExt;
        let dir = std::env::temp_dir().join(format!("vine-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("out.json");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if !made.is_ok_and(|s| s.success()) {
            eprintln!("no mkfifo here; skipped");
            return;
        }
        let path = fifo.clone();
        let reader = std::thread::spawn(move || std::fs::read(path).unwrap());
        super::write_atomic(&fifo, b"{\"x\": 1}\n").unwrap();
        // (Before the reader is joined: a replaced pipe leaves it waiting.)
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo(), "the pipe was replaced");
        assert_eq!(reader.join().unwrap(), b"{\"x\": 1}\n");
        let _ = std::fs::remove_dir_all(&dir);
    }

    use super::*;

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("vine-files-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn refuses_devices_directories_and_big_files() {
        #[cfg(unix)]
        {
            let e = read_text(Path::new("/dev/zero"), ROBOT_FILE_LIMIT, "robot").unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
        let d = temp_dir("read");
        let e = read_text(&d, ROBOT_FILE_LIMIT, "robot").unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        let big = d.join("big.toml");
        std::fs::write(&big, vec![b'#'; 2000]).unwrap();
        let e = read_text(&big, 1000, "robot").unwrap_err().to_string();
        assert!(e.contains("2000 bytes") && e.contains("at most 1000"), "{e}");
        std::fs::write(&big, [0xff, 0xfe]).unwrap();
        assert!(read_text(&big, 1000, "robot").unwrap_err().to_string().contains("not UTF-8"));
        let e = read_text(&d.join("none.toml"), 1000, "robot").unwrap_err().to_string();
        assert!(e.contains("none.toml: cannot read"), "{e}");
        assert_eq!(e.matches("No such file").count(), 1, "{e}");
    }

    #[test]
    fn writes_atomically() {
        let d = temp_dir("write");
        let p = d.join("sub").join("out.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let leftovers: Vec<_> =
            std::fs::read_dir(p.parent().unwrap()).unwrap().filter(|e| e.as_ref().unwrap().path() != p).collect();
        assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
        assert!(write_atomic(&d, b"x").unwrap_err().to_string().contains("is a directory"));
        assert!(same_file(&p, &d.join("sub/../sub/out.json")));
        assert!(!same_file(&p, &d));
    }

    #[test]
    fn names_and_paths() {
        assert_eq!(Source::of("ucsb2021"), Source::BuiltIn("ucsb2021".into()));
        assert_eq!(Source::of("x/free"), Source::File("x/free".into()));
        assert_eq!(Source::of("My.TOML"), Source::File("My.TOML".into()));
        assert_eq!(Source::of("free").describe(), "built-in");
    }
}
