//! Outputs that never replace or truncate a file by accident: a new file is
//! written under a temporary name beside its target (opened with
//! `create_new`, so never through a link and never over anything) and moved
//! to its name when complete.
//!
//! Unlike `vine_config::write_atomic` (which takes the whole content at once
//! and writes a device or FIFO in place), these are streamed, refuse a
//! target that is not a regular file, and, unless replacing is allowed,
//! move the file with a link that fails if the name was taken meanwhile.

use std::fs::{File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::LogError;

/// What an output is called in messages and what to choose instead.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Kind {
    pub noun: &'static str,
    pub instead: &'static str,
}

/// A telemetry log.
pub(crate) const LOG: Kind = Kind { noun: "telemetry log", instead: "another name" };
/// An exported CSV file.
pub(crate) const CSV: Kind = Kind { noun: "CSV file", instead: "another folder" };

fn shown(p: &Path) -> String {
    p.display().to_string()
}

fn refused(kind: Kind, path: &Path, message: impl Into<String>) -> LogError {
    LogError::Refused { kind: kind.noun, path: shown(path), message: message.into() }
}

fn io_error(kind: Kind, path: &Path, what: &'static str, error: io::Error) -> LogError {
    LogError::Io { kind: kind.noun, path: shown(path), what, error }
}

/// Whether `path` may be written: absent, or (with `overwrite`) a regular
/// file. A directory, a symbolic link (even to a file), a device, a FIFO or
/// a socket is refused either way: vine neither writes through a link nor
/// replaces one.
pub(crate) fn check_target(path: &Path, overwrite: bool, kind: Kind) -> Result<(), LogError> {
    if path.file_name().is_none() {
        return Err(refused(kind, path, "has no file name; give one"));
    }
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io_error(kind, path, "cannot write", e)),
        Ok(m) if m.file_type().is_symlink() => Err(refused(
            kind,
            path,
            format!("is a symbolic link; vine does not write through links or replace them: pick {}", kind.instead),
        )),
        Ok(m) if m.is_dir() => Err(refused(kind, path, format!("is a directory; pick {}", kind.instead))),
        Ok(m) if !m.is_file() => {
            Err(refused(kind, path, format!("is not a regular file (a device, FIFO or socket); pick {}", kind.instead)))
        }
        Ok(_) if !overwrite => {
            Err(refused(kind, path, format!("exists; pick {} or pass --force to replace it", kind.instead)))
        }
        Ok(_) => Ok(()),
    }
}

/// How the temporary file is named.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum TempName {
    /// `NAME.partial`, kept if the file is not finished (a log that a killed
    /// run leaves, for the user to find).
    Visible,
    /// `.NAME.PID-N.tmp`, removed if the file is not finished.
    Hidden,
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A file being written under a temporary name.
#[derive(Debug)]
pub(crate) struct NewFile {
    target: PathBuf,
    temp: PathBuf,
    naming: TempName,
    overwrite: bool,
    kind: Kind,
    done: bool,
}

/// `path` with `suffix` after its file name.
pub(crate) fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(suffix);
    path.with_file_name(name)
}

impl NewFile {
    /// Check `target` ([`check_target`]), make its folder, and create the
    /// temporary file (`create_new`: it fails rather than follow a link or
    /// open an existing file). A leftover `NAME.partial` is refused unless
    /// `overwrite`, and replaced only if it is a regular file.
    pub fn create(target: &Path, naming: TempName, overwrite: bool, kind: Kind) -> Result<(NewFile, File), LogError> {
        check_target(target, overwrite, kind)?;
        let name = target.file_name().unwrap_or_default().to_string_lossy().into_owned();
        let dir = target.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir).map_err(|e| io_error(kind, target, "cannot make its folder", e))?;
        let open = |p: &Path| OpenOptions::new().read(true).write(true).create_new(true).open(p);
        let (temp, file) = match naming {
            TempName::Visible => {
                let temp = with_suffix(target, super::PARTIAL_SUFFIX);
                match std::fs::symlink_metadata(&temp) {
                    Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                    Err(e) => return Err(io_error(kind, &temp, "cannot write", e)),
                    Ok(m) if !m.file_type().is_file() => {
                        return Err(refused(
                            kind,
                            &temp,
                            "exists and is not a regular file (a link, folder, device or FIFO); remove it or pick another name",
                        ));
                    }
                    Ok(_) if !overwrite => {
                        return Err(refused(
                            kind,
                            &temp,
                            "exists (the log of a run that did not finish?): read it with `vine log info`, move it \
                             away, or pass --force to replace it",
                        ));
                    }
                    Ok(_) => std::fs::remove_file(&temp).map_err(|e| io_error(kind, &temp, "cannot replace", e))?,
                }
                let file = open(&temp).map_err(|e| io_error(kind, &temp, "cannot create", e))?;
                (temp, file)
            }
            TempName::Hidden => {
                let mut tries = 0;
                loop {
                    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
                    let temp = dir.join(format!(".{name}.{}-{n}.tmp", std::process::id()));
                    match open(&temp) {
                        Ok(file) => break (temp, file),
                        Err(e) if e.kind() == io::ErrorKind::AlreadyExists && tries < 100 => tries += 1,
                        Err(e) => return Err(io_error(kind, &temp, "cannot create", e)),
                    }
                }
            }
        };
        Ok((NewFile { target: target.to_path_buf(), temp, naming, overwrite, kind, done: false }, file))
    }

    /// The temporary file.
    pub fn temp(&self) -> &Path {
        &self.temp
    }

    /// The target.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flush `file` to disk and move it to the target: over it if
    /// replacing is allowed (a rename, which replaces the name and never
    /// writes through it), else by a link that fails if the name was taken
    /// since the check (a rename where the file system has no links).
    pub fn commit(&mut self, file: File) -> Result<(), LogError> {
        let kind = self.kind;
        file.sync_all().map_err(|e| io_error(kind, &self.target, "cannot write", e))?;
        drop(file);
        let fail = |why: String| match self.naming {
            TempName::Visible => {
                LogError::NotMoved { kind: kind.noun, path: shown(&self.target), kept: shown(&self.temp), why }
            }
            TempName::Hidden => refused(kind, &self.target, why),
        };
        // The target may have changed since it was checked.
        match std::fs::symlink_metadata(&self.target) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Ok(m) if m.file_type().is_file() && self.overwrite => {}
            Ok(m) if self.overwrite || !m.file_type().is_file() => {
                return Err(fail("it is no longer a regular file; nothing was replaced".into()));
            }
            Ok(_) => return Err(fail("a file appeared under that name meanwhile; nothing was replaced".into())),
            Err(e) => return Err(fail(format!("cannot look at it: {e}"))),
        }
        let moved = if self.overwrite {
            std::fs::rename(&self.temp, &self.target)
        } else {
            match std::fs::hard_link(&self.temp, &self.target) {
                Ok(()) => {
                    // Both names hold the file now; the temporary one goes.
                    let _ = std::fs::remove_file(&self.temp);
                    Ok(())
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Err(e),
                // No hard links here (some file systems): the name was free
                // a moment ago.
                Err(_) => std::fs::rename(&self.temp, &self.target),
            }
        };
        match moved {
            Ok(()) => {
                self.done = true;
                Ok(())
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
                Err(fail("a file appeared under that name meanwhile; nothing was replaced".into()))
            }
            Err(e) => Err(fail(format!("cannot move it there: {e}"))),
        }
    }
}

impl Drop for NewFile {
    fn drop(&mut self) {
        if !self.done && self.naming == TempName::Hidden {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}
