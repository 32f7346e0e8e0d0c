//! Byte links to a device: a serial port (a USB CDC board or a
//! pseudo-terminal of `vine sim-device --pty`), or anything else that moves
//! bytes both ways.

use std::io::{self, Read, Write};
use std::time::Duration;

use vine_model::error::Quoted;

/// A byte link to a device.
pub trait Link: Send {
    /// Send all of `bytes`.
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Receive what arrives within `timeout` into `buf`: the count, 0 when
    /// nothing came.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// The session's clock: time since the link opened. Wall time for a real
    /// link; the device's own time for a simulated device stepped in
    /// lockstep (so a host's timers and the device's watchdog agree however
    /// fast the simulation runs).
    fn now(&self) -> Duration;
}

/// A boxed link is a link, so a front can choose one at run time.
impl<L: Link + ?Sized> Link for Box<L> {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        (**self).send(bytes)
    }
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        (**self).recv(buf, timeout)
    }
    fn now(&self) -> Duration {
        (**self).now()
    }
}

/// Where a device is: `sim` (in-process) or `serial:PATH[@BAUD]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DeviceSpec {
    /// The simulated robot, in this process.
    Sim,
    /// A serial port (or pseudo-terminal) at a baud rate.
    Serial {
        /// Its path, e.g. /dev/ttyACM0 or /dev/pts/3.
        path: String,
        /// Baud (a USB CDC port ignores it).
        baud: u32,
    },
}

/// The default baud rate.
pub const DEFAULT_BAUD: u32 = 115_200;

impl std::str::FromStr for DeviceSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "sim" {
            return Ok(DeviceSpec::Sim);
        }
        let Some(rest) = s.strip_prefix("serial:") else {
            return Err(format!(
                "device {}: expected `sim` or `serial:PATH[@BAUD]`, e.g. serial:/dev/ttyACM0@115200",
                Quoted(s)
            ));
        };
        let (path, baud) = match rest.rsplit_once('@') {
            Some((p, b)) => {
                let baud = b.parse::<u32>().ok().filter(|&b| (300..=4_000_000).contains(&b)).ok_or_else(|| {
                    format!("device {}: baud {} is not a whole number from 300 to 4000000", Quoted(s), Quoted(b))
                })?;
                (p, baud)
            }
            None => (rest, DEFAULT_BAUD),
        };
        if path.is_empty() {
            return Err(format!("device {}: the serial path is empty; expected serial:PATH[@BAUD]", Quoted(s)));
        }
        Ok(DeviceSpec::Serial { path: path.to_string(), baud })
    }
}

/// A serial port.
pub struct SerialLink {
    port: Box<dyn serialport::SerialPort>,
    opened: std::time::Instant,
}

impl SerialLink {
    /// Open `path` at `baud` (8N1, no flow control) and send one lone
    /// delimiter: whatever the line carried before (a host that died
    /// mid-frame) ends there, so the first frame decodes (the framing's
    /// rule for a sender that cannot know what came before it).
    pub fn open(path: &str, baud: u32) -> io::Result<Self> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|e| io::Error::other(format!("serial port {path}: {e}")))?;
        let mut link = SerialLink { port, opened: std::time::Instant::now() };
        link.send(&[vine_protocol::frame::DELIMITER])
            .map_err(|e| io::Error::other(format!("serial port {path}: {e}")))?;
        Ok(link)
    }
}

impl Link for SerialLink {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)?;
        // A signal may interrupt the drain; the bytes are written by then.
        match self.port.flush() {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => self.port.flush(),
            r => r,
        }
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.port.set_timeout(timeout.max(Duration::from_millis(1))).map_err(io::Error::other)?;
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            // A signal (Ctrl-C) interrupting the wait is nothing received:
            // the caller looks at its stop flag and sends the stop.
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }

    fn now(&self) -> Duration {
        self.opened.elapsed()
    }
}

/// The device's output since the last call, and what `buf` could not take
/// before: as much as fits into `buf` (its length), or `None` if nothing.
fn deliver_output(device: &mut vine_sim::SimDevice, pending: &mut Vec<u8>, buf: &mut [u8]) -> Option<usize> {
    pending.extend(device.take_output());
    if pending.is_empty() {
        return None;
    }
    let n = pending.len().min(buf.len());
    buf[..n].copy_from_slice(&pending[..n]);
    pending.drain(..n);
    Some(n)
}

/// The simulated robot in this process, stepped in lockstep with the host:
/// waiting for bytes advances the device's time, so a run takes only the
/// computer's time, and the device's clock is the session's.
pub struct SimLink {
    device: vine_sim::SimDevice,
    pending: Vec<u8>,
    /// Device time lost on the way: frames from the host are delivered this
    /// long after they are sent (us).
    pub latency_us: u64,
    queue: Vec<(u64, Vec<u8>)>,
}

impl SimLink {
    /// A link to `device`.
    pub fn new(device: vine_sim::SimDevice) -> Self {
        SimLink { device, pending: Vec::new(), latency_us: 0, queue: Vec::new() }
    }

    /// The device.
    pub fn device(&self) -> &vine_sim::SimDevice {
        &self.device
    }

    /// The device, to disturb it.
    pub fn device_mut(&mut self) -> &mut vine_sim::SimDevice {
        &mut self.device
    }

    fn deliver(&mut self) {
        let now = self.device.time_us();
        let mut i = 0;
        while i < self.queue.len() {
            if self.queue[i].0 <= now {
                let (_, bytes) = self.queue.remove(i);
                self.device.receive(&bytes);
            } else {
                i += 1;
            }
        }
    }
}

impl Link for SimLink {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        if self.latency_us == 0 {
            self.device.receive(bytes);
        } else {
            self.queue.push((self.device.time_us() + self.latency_us, bytes.to_vec()));
        }
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let end = self.device.time_us() + timeout.as_micros() as u64;
        loop {
            if let Some(n) = deliver_output(&mut self.device, &mut self.pending, buf) {
                return Ok(n);
            }
            if self.device.time_us() >= end {
                return Ok(0);
            }
            self.device.advance(vine_sim::device::STEP_US);
            self.deliver();
        }
    }

    fn now(&self) -> Duration {
        Duration::from_micros(self.device.time_us())
    }
}

/// The simulated robot in this process at `speed` times real time (1: real
/// time), for people driving it (the control terminal): the device is
/// stepped at 1 kHz to keep up with the wall clock, and its clock is the
/// session's, so the host's timers and the device's watchdog agree at any
/// speed.
pub struct PacedSimLink {
    device: vine_sim::SimDevice,
    pending: Vec<u8>,
    speed: f64,
    start: std::time::Instant,
    /// Device time at `start` (us).
    offset_us: u64,
}

/// The fastest a [`PacedSimLink`] runs: a host polling every few
/// milliseconds of wall time must keep ahead of the 100 ms watchdog.
pub const MAX_PACED_SPEED: f64 = 4.0;

impl PacedSimLink {
    /// A link to `device` at `speed` (0 < speed <= [`MAX_PACED_SPEED`]).
    pub fn new(device: vine_sim::SimDevice, speed: f64) -> Result<Self, String> {
        if !(speed > 0.0 && speed <= MAX_PACED_SPEED) {
            return Err(format!(
                "sim speed {speed}: expected more than 0 and at most {MAX_PACED_SPEED} (times real time)"
            ));
        }
        let offset_us = device.time_us();
        Ok(PacedSimLink { device, pending: Vec::new(), speed, start: std::time::Instant::now(), offset_us })
    }

    /// The device.
    pub fn device(&self) -> &vine_sim::SimDevice {
        &self.device
    }

    /// The device, to disturb it.
    pub fn device_mut(&mut self) -> &mut vine_sim::SimDevice {
        &mut self.device
    }

    /// A new simulated robot at the base in place of this one (the plant
    /// too, not only the firmware: nothing everted, nothing locked), its
    /// clock from zero, paced from now; what the old one had sent and not
    /// yet delivered is dropped.
    pub fn reset(&mut self, params: &vine_model::RobotParams) -> Result<(), vine_sim::SimError> {
        self.device = vine_sim::SimDevice::new(params)?;
        self.pending.clear();
        self.start = std::time::Instant::now();
        self.offset_us = self.device.time_us();
        Ok(())
    }

    /// Step the device up to the wall clock.
    fn catch_up(&mut self) {
        let due = self.offset_us + (self.start.elapsed().as_secs_f64() * self.speed * 1e6) as u64;
        while self.device.time_us() + vine_sim::device::STEP_US <= due {
            self.device.advance(vine_sim::device::STEP_US);
            self.pending.extend(self.device.take_output());
        }
    }
}

impl Link for PacedSimLink {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.catch_up();
        self.device.receive(bytes);
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let wall_end = std::time::Instant::now() + timeout.div_f64(self.speed);
        loop {
            self.catch_up();
            if let Some(n) = deliver_output(&mut self.device, &mut self.pending, buf) {
                return Ok(n);
            }
            let now = std::time::Instant::now();
            if now >= wall_end {
                return Ok(0);
            }
            std::thread::sleep((wall_end - now).min(Duration::from_micros(500)));
        }
    }

    fn now(&self) -> Duration {
        Duration::from_micros(self.device.time_us())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_specs_parse_or_say_what_is_allowed() {
        assert_eq!("sim".parse::<DeviceSpec>(), Ok(DeviceSpec::Sim));
        assert_eq!(
            "serial:/dev/pts/3".parse::<DeviceSpec>(),
            Ok(DeviceSpec::Serial { path: "/dev/pts/3".into(), baud: DEFAULT_BAUD })
        );
        assert_eq!(
            "serial:/dev/ttyACM0@921600".parse::<DeviceSpec>(),
            Ok(DeviceSpec::Serial { path: "/dev/ttyACM0".into(), baud: 921_600 })
        );
        let e = "usb".parse::<DeviceSpec>().unwrap_err();
        assert!(e.contains("serial:PATH[@BAUD]"), "{e}");
        let e = "serial:/dev/x@fast".parse::<DeviceSpec>().unwrap_err();
        assert!(e.contains("\"fast\"") && e.contains("300 to 4000000"), "{e}");
        assert!("serial:".parse::<DeviceSpec>().unwrap_err().contains("empty"));
    }
}
