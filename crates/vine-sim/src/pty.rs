//! The simulated device behind a pseudo-terminal: a host opens its path as
//! it would a board's USB serial port.
//!
//! [`Pty::open`] makes the pair (the terminal in raw mode, so every byte
//! passes unchanged); [`serve`] runs the device in real time (or `speed`
//! times faster) until told to stop, reading the host's bytes from the
//! master side and writing the device's back.

use std::fs::File;
use std::io::{self, Read, Write};
use std::os::fd::{FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::device::SimDevice;

/// The master side of a pseudo-terminal and the path of its terminal.
pub struct Pty {
    master: File,
    /// Kept open so the terminal stays valid while no host has it open.
    _slave: OwnedFd,
    path: String,
}

impl Pty {
    /// A new pseudo-terminal pair in raw mode, the master non-blocking.
    pub fn open() -> io::Result<Self> {
        let (mut master, mut slave) = (-1, -1);
        // SAFETY: openpty writes two descriptors into the two integers it is
        // given and reads nothing else (null name, termios and window size
        // are allowed); its result is checked before they are used.
        let rc =
            unsafe { libc::openpty(&mut master, &mut slave, std::ptr::null_mut(), std::ptr::null(), std::ptr::null()) };
        if rc != 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: openpty succeeded, so both are open descriptors that this
        // process owns and nothing else refers to.
        let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
        use std::os::fd::AsRawFd;
        let mut name = [0 as libc::c_char; 128];
        // SAFETY: the buffer is valid for its length, which is passed; the
        // descriptor is open (owned above).
        let rc = unsafe { libc::ttyname_r(slave.as_raw_fd(), name.as_mut_ptr(), name.len()) };
        if rc != 0 {
            return Err(io::Error::from_raw_os_error(rc));
        }
        // SAFETY: ttyname_r succeeded, so the buffer holds a NUL-terminated
        // string within its length.
        let path = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) }.to_string_lossy().into_owned();
        // Raw mode: no echo, no line discipline, every byte as it is.
        // SAFETY: termios is plain data; tcgetattr fills it from an open
        // descriptor and its result is checked before cfmakeraw and
        // tcsetattr use it.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(slave.as_raw_fd(), &mut t) != 0 {
                return Err(io::Error::last_os_error());
            }
            libc::cfmakeraw(&mut t);
            if libc::tcsetattr(slave.as_raw_fd(), libc::TCSANOW, &t) != 0 {
                return Err(io::Error::last_os_error());
            }
        }
        // SAFETY: fcntl on an open descriptor with F_GETFL / F_SETFL and
        // integer flags has no memory preconditions; failures are checked.
        unsafe {
            let flags = libc::fcntl(master.as_raw_fd(), libc::F_GETFL);
            if flags < 0 || libc::fcntl(master.as_raw_fd(), libc::F_SETFL, flags | libc::O_NONBLOCK) < 0 {
                return Err(io::Error::last_os_error());
            }
        }
        Ok(Pty { master: File::from(master), _slave: slave, path })
    }

    /// The terminal's path (what a host opens).
    pub fn path(&self) -> &str {
        &self.path
    }

    /// What a host has written to the terminal so far (non-blocking: 0
    /// when nothing waits), as a device would read it.
    pub fn read_from_host(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.master.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::WouldBlock || e.raw_os_error() == Some(libc::EIO) => Ok(0),
            r => r,
        }
    }
}

/// Serve `device` on `pty` until `stop`: device time follows the wall clock
/// times `speed` (1 = real time), stepped at 1 kHz.
pub fn serve(pty: &mut Pty, device: &mut SimDevice, speed: f64, stop: &AtomicBool) -> io::Result<()> {
    let start = Instant::now();
    let base = device.time_us();
    let mut buf = [0u8; 4096];
    while !stop.load(Ordering::Relaxed) {
        // What the host sent (none, or no host on the terminal: EIO).
        loop {
            match pty.master.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => device.receive(&buf[..n]),
                Err(e) if e.kind() == io::ErrorKind::WouldBlock || e.raw_os_error() == Some(libc::EIO) => break,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            }
        }
        let due = base + (start.elapsed().as_secs_f64() * speed * 1e6) as u64;
        if due > device.time_us() {
            device.advance(due - device.time_us());
        }
        let out = device.take_output();
        let mut sent = 0;
        while sent < out.len() {
            match pty.master.write(&out[sent..]) {
                Ok(n) => sent += n,
                // A full terminal buffer (no host reading): the rest is
                // dropped, as a serial line drops what nobody reads, and
                // counted as the device's dropped frames.
                Err(e) if e.kind() == io::ErrorKind::WouldBlock || e.raw_os_error() == Some(libc::EIO) => {
                    let frames = out[sent..].iter().filter(|&&b| b == vine_protocol::frame::DELIMITER).count();
                    device.note_dropped(frames as u32);
                    break;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            }
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    let _ = pty.master.flush();
    Ok(())
}
