//! The control socket: how `vine estop` reaches a device that a running
//! host holds.
//!
//! A serial port is opened exclusively, so while `vine run` (or `vine
//! terminal`) drives a board no other process can talk to it. The running
//! host therefore listens on a Unix socket named for the port
//! ([`socket_path`]); `vine estop` first asks there ([`request_estop`]),
//! and the running host sends the device `EStop` at once and answers once
//! the device has acknowledged it. The socket lives in a directory only the
//! user can enter (`$XDG_RUNTIME_DIR/vine`, or `/tmp/vine-UID` made with
//! mode 0700 and checked to be the user's), so no other user can stop, or
//! pretend to stop, someone's robot.
//!
//! The protocol is one line each way: `estop\n`, answered `ok\n` when the
//! device acknowledged the emergency stop, or `error: TEXT\n`.

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::time::{Duration, Instant};

/// Why the control socket could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The socket's directory is not the user's own.
    #[error("control socket folder {}: {why}", .dir.display())]
    Folder {
        /// What is wrong.
        why: String,
        /// The folder.
        dir: PathBuf,
    },
    /// The socket could not be made or reached.
    #[error("control socket {}: {error}", .path.display())]
    Io {
        /// The socket or folder.
        path: PathBuf,
        /// What went wrong.
        error: std::io::Error,
    },
    /// The running host answered that it could not stop the device.
    #[error("the run holding the device could not send the emergency stop: {0}")]
    Refused(String),
}

/// The directory of the control sockets: `$XDG_RUNTIME_DIR/vine`, else
/// `/tmp/vine-UID`; made with mode 0700, and refused unless it is a
/// directory (not a link) of this user's that no one else may enter.
pub fn socket_dir() -> Result<PathBuf, ControlError> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    // SAFETY: getuid has no preconditions and cannot fail.
    let uid = unsafe { libc::getuid() };
    let dir = match std::env::var_os("XDG_RUNTIME_DIR").filter(|d| !d.is_empty()) {
        Some(d) => PathBuf::from(d).join("vine"),
        None => std::env::temp_dir().join(format!("vine-{uid}")),
    };
    let bad = |why: &str| ControlError::Folder { why: why.into(), dir: dir.clone() };
    match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(ControlError::Io { path: dir.clone(), error: e }),
    }
    let m = std::fs::symlink_metadata(&dir).map_err(|e| ControlError::Io { path: dir.clone(), error: e })?;
    if !m.is_dir() {
        return Err(bad("is not a folder"));
    }
    if m.uid() != uid {
        return Err(bad("belongs to another user"));
    }
    if m.permissions().mode() & 0o077 != 0 {
        return Err(bad("others may enter it (it must be mode 0700)"));
    }
    Ok(dir)
}

/// The control socket of the serial port at `port`: named for the port's
/// real path (a `/dev/serial/by-id/...` link and the `/dev/ttyACM0` it
/// points to share one), e.g. `ttyACM0.sock`, `pts-3.sock`.
pub fn socket_path(port: &str) -> Result<PathBuf, ControlError> {
    let real = std::fs::canonicalize(port).unwrap_or_else(|_| PathBuf::from(port));
    let text = real.to_string_lossy();
    let name: String = text
        .trim_start_matches("/dev/")
        .trim_start_matches('/')
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '_' { c } else { '-' })
        .take(80)
        .collect();
    Ok(socket_dir()?.join(format!("{name}.sock")))
}

/// What the listener asks of the running host.
const IDLE: u8 = 0;
const ASKED: u8 = 1;
const SENT: u8 = 2;
const FAILED: u8 = 3;

/// The running host's side: a listener on the port's control socket. An
/// `estop` request sets [`ControlSocket::estop_requested`]; the host sends
/// the device `EStop` and calls [`ControlSocket::estop_sent`] (or
/// [`ControlSocket::estop_failed`]), which answers the requester. The
/// socket file is removed when this is dropped.
pub struct ControlSocket {
    path: PathBuf,
    asked: Arc<AtomicBool>,
    state: Arc<AtomicU8>,
    closing: Arc<AtomicBool>,
}

impl ControlSocket {
    /// Listen on `port`'s control socket. A socket file left by a host that
    /// died is replaced; one that answers belongs to a live host, which
    /// holds the port: refused.
    pub fn bind(port: &str) -> Result<ControlSocket, ControlError> {
        let path = socket_path(port)?;
        if UnixStream::connect(&path).is_ok() {
            let error = std::io::Error::new(std::io::ErrorKind::AddrInUse, "another vine host is running on this port");
            return Err(ControlError::Io { path, error });
        }
        let _ = std::fs::remove_file(&path);
        let io = |error| ControlError::Io { path: path.clone(), error };
        let listener = UnixListener::bind(&path).map_err(io)?;
        listener.set_nonblocking(true).map_err(io)?;
        let asked = Arc::new(AtomicBool::new(false));
        let state = Arc::new(AtomicU8::new(IDLE));
        let closing = Arc::new(AtomicBool::new(false));
        let (a, s, c) = (asked.clone(), state.clone(), closing.clone());
        std::thread::Builder::new()
            .name("vine-control".into())
            .spawn(move || serve(listener, &a, &s, &c))
            .map_err(io)?;
        Ok(ControlSocket { path, asked, state, closing })
    }

    /// Where it listens.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether an emergency stop was asked for (cleared by reading).
    pub fn estop_requested(&self) -> bool {
        self.asked.swap(false, Ordering::AcqRel)
    }

    /// The device acknowledged the emergency stop.
    pub fn estop_sent(&self) {
        self.state.store(SENT, Ordering::Release);
    }

    /// The emergency stop could not be sent.
    pub fn estop_failed(&self) {
        self.state.store(FAILED, Ordering::Release);
    }
}

impl Drop for ControlSocket {
    fn drop(&mut self) {
        self.closing.store(true, Ordering::Release);
        let _ = std::fs::remove_file(&self.path);
    }
}

fn serve(listener: UnixListener, asked: &AtomicBool, state: &AtomicU8, closing: &AtomicBool) {
    while !closing.load(Ordering::Acquire) {
        match listener.accept() {
            Ok((stream, _)) => answer(stream, asked, state),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::thread::sleep(Duration::from_millis(5)),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

fn answer(stream: UnixStream, asked: &AtomicBool, state: &AtomicU8) {
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_read_timeout(Some(Duration::from_secs(1)));
    let mut line = String::new();
    if BufReader::new(&stream).take(64).read_line(&mut line).is_err() || line.trim() != "estop" {
        let _ = (&stream).write_all(b"error: the control socket takes `estop` only\n");
        return;
    }
    state.store(ASKED, Ordering::Release);
    asked.store(true, Ordering::Release);
    let start = Instant::now();
    let reply: &[u8] = loop {
        match state.load(Ordering::Acquire) {
            SENT => break b"ok\n",
            FAILED => break b"error: the device did not acknowledge the emergency stop\n",
            _ if start.elapsed() > Duration::from_secs(2) => {
                break b"error: the running host did not send it within 2 s\n";
            }
            _ => std::thread::sleep(Duration::from_millis(2)),
        }
    };
    state.store(IDLE, Ordering::Release);
    let _ = (&stream).write_all(reply);
}

/// The requester's side: ask the host running on `port` to emergency-stop
/// its device. `Ok(false)` when no host listens there (no socket, or one
/// that a dead host left); `Ok(true)` once the device acknowledged it.
pub fn request_estop(port: &str) -> Result<bool, ControlError> {
    let path = socket_path(port)?;
    let Ok(mut stream) = UnixStream::connect(&path) else {
        return Ok(false);
    };
    let io = |error| ControlError::Io { path: path.clone(), error };
    stream.set_read_timeout(Some(Duration::from_secs(3))).map_err(io)?;
    stream.write_all(b"estop\n").map_err(io)?;
    let mut line = String::new();
    BufReader::new(&stream).take(256).read_line(&mut line).map_err(io)?;
    match line.trim() {
        "ok" => Ok(true),
        other => Err(ControlError::Refused(
            vine_model::error::Clean(other.strip_prefix("error: ").unwrap_or(other)).to_string(),
        )),
    }
}
