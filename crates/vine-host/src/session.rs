//! A session with a device: the handshake, numbered commands acknowledged
//! or refused, heartbeats, telemetry, and the log of every frame.
//!
//! The host numbers its frames from 1 at `Hello`. A command is sent and
//! waited for (`Ack` or `Nack` of its number); with no answer it is sent
//! again under the same number, so the device applies it at most once
//! (a `Nack Duplicate` of a repeated frame means the first copy was
//! applied). Between commands, a heartbeat goes out whenever nothing was
//! sent for [`HEARTBEAT_EVERY`], well inside the device's 100 ms watchdog.

use std::time::Duration;

use vine_protocol::frame::{FrameDecoder, MAX_FRAME, encode};
use vine_protocol::{
    DeviceMsg, DeviceState, Frame, HelloAck, HostMsg, Limits, NackReason, PROTOCOL_VERSION, SCHEMA_HASH, Telemetry,
};

use crate::link::Link;
use crate::log::{Recorder, now_ns};

/// Send a heartbeat when nothing was sent for this long.
pub const HEARTBEAT_EVERY: Duration = Duration::from_millis(25);

/// Wait this long for an answer before sending a command again (an answer
/// takes a few milliseconds over USB). The copies keep the watchdog fed
/// meanwhile (the device takes the protocol's resends of the latest frame
/// as signs of life): no heartbeat goes out while a command waits, since a
/// heartbeat's higher number would make the device refuse a copy of the
/// waiting command as stale before it was ever applied. At 25 ms, three
/// copies fit in the 100 ms watchdog after a lost frame.
pub const RESEND_AFTER: Duration = Duration::from_millis(25);

/// Send a command at most this many times (250 ms in all): the first and
/// the protocol's resends.
pub const MAX_SENDS: u32 = 1 + vine_protocol::MAX_RESENDS;

/// How long a save of the device's parameters is waited for.
pub const SAVE_WAIT: Duration = Duration::from_secs(2);

/// Why a session stopped.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    /// The link failed.
    #[error("device link: {0}")]
    Io(#[from] std::io::Error),
    /// The log failed.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// No answer.
    #[error("the device did not answer {what} within {waited_ms} ms (is it connected and running vine firmware?)")]
    NoAnswer {
        /// What was asked.
        what: String,
        /// How long it was waited for.
        waited_ms: u64,
    },
    /// Different message definitions.
    #[error(
        "the device speaks protocol {device_version} (schema {device_schema:08x}) and this host protocol {PROTOCOL_VERSION} (schema {SCHEMA_HASH:08x}): build the firmware and the host from the same vine"
    )]
    Mismatch {
        /// The device's version.
        device_version: u16,
        /// The device's schema hash.
        device_schema: u32,
    },
    /// A command refused.
    #[error("the device refused {what}: {}", reason_text(*.reason))]
    Refused {
        /// The command.
        what: String,
        /// Why.
        reason: NackReason,
    },
    /// A fault latched on the device.
    #[error("the device latched a fault: {}", fault_text(*.0))]
    Fault(u16),
    /// The device restarted under the host.
    #[error(
        "the device restarted during the session (its clock went back from {before_us} us to {after_us} us); stopped"
    )]
    Reset {
        /// Device time before.
        before_us: u64,
        /// Device time after.
        after_us: u64,
    },
    /// Emergency-stopped.
    #[error("the device is emergency-stopped; clear it with `vine estop --clear` once it is safe")]
    EStopped,
    /// Stopped by the user.
    #[error("stopped by the user (Ctrl-C); the robot was told to stop")]
    Interrupted,
    /// Emergency-stopped from outside the run.
    #[error(
        "emergency stop asked by `vine estop`: every motor off, both pressures vented (clear with `vine estop --clear` once it is safe)"
    )]
    EStopRequested,
    /// The run diverged from the plan.
    #[error("{0}")]
    Diverged(String),
    /// Reels without a position reference: nothing can run.
    #[error("the device's reels {0} have no position reference: home them first (`vine home REEL --here` or `--seek`)")]
    Unhomed(String),
    /// The robot is not where the plan starts.
    #[error(
        "the {reel} reel is at {:.1} mm and the plan starts at {:.1} mm (within {:.1} mm): bring it there first \
         (`vine jog`), or pass --from-here to run the plan from where the robot is",
        .at_m * 1e3, .start_m * 1e3, .tolerance_m * 1e3
    )]
    NotAtStart {
        /// The reel's name.
        reel: String,
        /// Where it is (m).
        at_m: f64,
        /// Where the plan starts (m).
        start_m: f64,
        /// The tolerance (m).
        tolerance_m: f64,
    },
    /// A plan that cannot run here (checked before anything moves).
    #[error(transparent)]
    Plan(#[from] crate::plan_file::PlanFileError),
    /// The device and the robot file count different actuators.
    #[error(
        "the device has {} tendons and {} locking bodies, the robot {} and {}: give the robot file of this device",
        .device.0, .device.1, .robot.0, .robot.1
    )]
    Counts {
        /// The device's (tendons, locking bodies).
        device: (u8, u8),
        /// The robot's.
        robot: (u8, u8),
    },
}

/// A refusal in words.
pub fn reason_text(reason: NackReason) -> &'static str {
    match reason {
        NackReason::Duplicate => "a repeated frame (Duplicate)",
        NackReason::NotConfigured => "no session or no limits yet (NotConfigured)",
        NackReason::BadVersion => "another protocol version (BadVersion)",
        NackReason::BadSchema => "other message definitions (BadSchema)",
        NackReason::Unsafe => "outside the limits in force (Unsafe)",
        NackReason::Faulted => "a fault is latched; clear it with `vine estop --clear` once it is safe (Faulted)",
        NackReason::EStopped => "the device is emergency-stopped (EStopped)",
        NackReason::BadActuator => "an actuator the device does not have (BadActuator)",
        NackReason::Malformed => "a frame that makes no sense to it (Malformed)",
        NackReason::Unhomed => {
            "a reel has no position reference; home it first with `vine home` (Unhomed; jogs of an unhomed reel are at most its unhomed_jog_max)"
        }
        NackReason::BadParam => "a parameter it does not have or a value outside its range (BadParam)",
        NackReason::Storage => "its parameter storage failed to write or read back (Storage)",
        NackReason::Busy => "not while it moves or homes (Busy)",
    }
}

/// The fault flags in words.
pub fn fault_text(flags: u16) -> String {
    use vine_protocol::faults::*;
    let names = [
        (WATCHDOG, "watchdog (no frame from the host for 100 ms)"),
        (OVERPRESSURE, "overpressure"),
        (TRAVEL, "reel travel"),
        (SIDE_ARC, "side-arc limit"),
        (SENSOR, "sensor reading"),
        (TRACKING, "a reel not following its command"),
        (PRESSURE_TRACKING, "a pressure not following its set point (a regulator stuck or a leak)"),
        (HOMING, "homing found no stop"),
    ];
    let v: Vec<&str> = names.iter().filter(|(f, _)| flags & f != 0).map(|(_, n)| *n).collect();
    if v.is_empty() { format!("flags {flags:#06x}") } else { v.join(", ") }
}

/// A session over a link.
pub struct Session<L: Link> {
    link: L,
    decoder: FrameDecoder<MAX_FRAME>,
    seq: u32,
    last_sent: Duration,
    recorder: Option<Recorder>,
    telemetry: Option<Telemetry>,
    telemetry_frames: u64,
    answers: Vec<(u32, Result<(), NackReason>)>,
    hello: Option<HelloAck>,
    faults: u16,
    last_time_us: Option<u64>,
    reset: Option<(u64, u64)>,
    buf: Vec<u8>,
    epoch_ns: u64,
    waiting: bool,
    observer: Option<Observer>,
    params: Vec<(u16, f32)>,
    ended: bool,
}

/// Called with every telemetry frame as it arrives (see
/// [`Session::set_observer`]).
pub type Observer = Box<dyn FnMut(&Telemetry) + Send>;

impl<L: Link> Session<L> {
    /// A session over `link`, recording to `recorder` when given.
    pub fn new(link: L, recorder: Option<Recorder>) -> Self {
        let epoch_ns = now_ns().saturating_sub(link_now_ns(&link));
        Session {
            link,
            decoder: FrameDecoder::default(),
            seq: 0,
            last_sent: Duration::ZERO,
            recorder,
            telemetry: None,
            telemetry_frames: 0,
            answers: Vec::new(),
            hello: None,
            faults: 0,
            last_time_us: None,
            reset: None,
            buf: vec![0; 4096],
            epoch_ns,
            waiting: false,
            observer: None,
            params: Vec::new(),
            ended: false,
        }
    }

    /// The device was restarted on purpose (a simulated robot reset by its
    /// operator): its clock starting again from zero is not a fault. Shake
    /// hands again after this.
    pub fn device_restarted(&mut self) {
        self.last_time_us = None;
        self.reset = None;
        self.hello = None;
        self.telemetry = None;
    }

    /// Have `f` see every telemetry frame as it arrives, whatever is
    /// driving the session (a plan run included): a display's feed.
    pub fn set_observer(&mut self, f: Option<Observer>) {
        self.observer = f;
    }

    /// Log time now (ns since the Unix epoch): the session's clock from the
    /// wall time the session started, so a simulated device stepped faster
    /// than real time logs at its own pace.
    pub fn log_time(&self) -> u64 {
        self.epoch_ns + link_now_ns(&self.link)
    }

    /// The session's clock ([`Link::now`]).
    pub fn now(&self) -> Duration {
        self.link.now()
    }

    /// The link.
    pub fn link(&self) -> &L {
        &self.link
    }

    /// The link, mutable (to disturb a simulated one).
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }

    /// The sequence number of the last frame sent.
    pub fn last_seq(&self) -> u32 {
        self.seq
    }

    /// The last telemetry received.
    pub fn telemetry(&self) -> Option<&Telemetry> {
        self.telemetry.as_ref()
    }

    /// Telemetry frames received so far.
    pub fn telemetry_frames(&self) -> u64 {
        self.telemetry_frames
    }

    /// The recorder, to add shapes and events.
    pub fn recorder(&mut self) -> Option<&mut Recorder> {
        self.recorder.as_mut()
    }

    /// Close the log (the summary is written).
    pub fn finish(self) -> Result<(), HostError> {
        if let Some(r) = self.recorder {
            r.finish()?;
        }
        Ok(())
    }

    /// Every frame goes out after a lone delimiter: a corrupted byte that
    /// was the previous frame's delimiter would otherwise join the two into
    /// one bad frame and lose this one too (an empty frame between two
    /// delimiters is skipped).
    fn send_frame(&mut self, frame: &Frame<HostMsg>) -> Result<(), HostError> {
        let mut out = [0u8; MAX_FRAME + 1];
        let n =
            encode(frame, &mut out[1..]).map_err(|e| std::io::Error::other(format!("encoding a frame: {e}")))?.len();
        self.link.send(&out[..n + 1])?;
        self.last_sent = self.link.now();
        if let Some(r) = &mut self.recorder {
            r.command(self.epoch_ns + link_now_ns(&self.link), frame)?;
        }
        Ok(())
    }

    /// Read and handle what arrives within `timeout`; heartbeats go out
    /// meanwhile. Errors on a device fault, restart or e-stop.
    pub fn poll(&mut self, timeout: Duration) -> Result<(), HostError> {
        let end = self.link.now() + timeout;
        loop {
            self.heartbeat_if_due()?;
            let now = self.link.now();
            let wait = end.saturating_sub(now).min(HEARTBEAT_EVERY / 2);
            let mut buf = std::mem::take(&mut self.buf);
            let n = self.link.recv(&mut buf, wait);
            let n = match n {
                Ok(n) => n,
                Err(e) => {
                    self.buf = buf;
                    return Err(e.into());
                }
            };
            let frames: Vec<_> = self.decoder.push::<DeviceMsg>(&buf[..n]).collect();
            self.buf = buf;
            // A corrupted frame is dropped; the decoder resynchronises.
            for f in frames.into_iter().flatten() {
                self.handle(f)?;
            }
            if let Some((before_us, after_us)) = self.reset {
                return Err(HostError::Reset { before_us, after_us });
            }
            if self.link.now() >= end {
                return Ok(());
            }
        }
    }

    fn handle(&mut self, f: Frame<DeviceMsg>) -> Result<(), HostError> {
        let at = self.log_time();
        if let Some(r) = &mut self.recorder {
            r.device(at, &f)?;
        }
        match f.msg {
            DeviceMsg::Telemetry(t) => {
                if let Some(before) = self.last_time_us
                    && t.time_us < before
                {
                    self.reset = Some((before, t.time_us));
                }
                self.last_time_us = Some(t.time_us);
                self.faults = t.faults;
                if let Some(f) = &mut self.observer {
                    f(&t);
                }
                self.telemetry = Some(t);
                self.telemetry_frames += 1;
            }
            DeviceMsg::Ack { seq } => self.answers.push((seq, Ok(()))),
            DeviceMsg::Nack { seq, reason } => self.answers.push((seq, Err(reason))),
            // Only `hello` sends a Hello; a HelloAck after it returned
            // answers a copy it sent before the first answer came (the
            // device answers a copy again without starting over). A device
            // that restarts is seen by its clock going back.
            DeviceMsg::HelloAck(h) => {
                if self.hello.is_none() {
                    self.hello = Some(h);
                }
            }
            DeviceMsg::Fault { flags } => self.faults |= flags,
            DeviceMsg::Param { id, value } => self.params.push((id, value)),
        }
        Ok(())
    }

    fn heartbeat_if_due(&mut self) -> Result<(), HostError> {
        if !self.waiting
            && !self.ended
            && self.hello.is_some()
            && self.seq >= 1
            && self.link.now() >= self.last_sent + HEARTBEAT_EVERY
        {
            self.seq += 1;
            let f = Frame { seq: self.seq, msg: HostMsg::Heartbeat };
            self.send_frame(&f)?;
        }
        Ok(())
    }

    /// The handshake: the device's firmware and limits, or why not.
    pub fn hello(&mut self) -> Result<HelloAck, HostError> {
        self.seq = 1;
        self.hello = None;
        self.ended = false;
        let frame = Frame {
            seq: 1,
            msg: HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session: session_id() },
        };
        let start = self.link.now();
        for _ in 0..MAX_SENDS {
            self.answers.clear();
            self.send_frame(&frame)?;
            let t = self.link.now();
            while self.link.now() < t + RESEND_AFTER * 2 {
                self.poll(Duration::from_millis(5))?;
                if let Some(h) = self.hello.clone() {
                    if h.version != PROTOCOL_VERSION || h.schema != SCHEMA_HASH {
                        return Err(HostError::Mismatch { device_version: h.version, device_schema: h.schema });
                    }
                    self.reset = None;
                    return Ok(h);
                }
                if let Some(&(_, Err(reason))) = self.answers.iter().find(|a| a.0 == 1) {
                    let what = match reason {
                        NackReason::BadVersion | NackReason::BadSchema => {
                            "the handshake: its protocol or schema differs from this host's; build the firmware and the host from the same vine"
                        }
                        _ => "the handshake",
                    };
                    return Err(HostError::Refused { what: what.into(), reason });
                }
            }
        }
        Err(HostError::NoAnswer {
            what: "the handshake".into(),
            waited_ms: (self.link.now() - start).as_millis() as u64,
        })
    }

    /// Send `msg` and wait for its answer: `Ok` when applied.
    pub fn command(&mut self, msg: HostMsg) -> Result<(), HostError> {
        self.command_sending(msg, MAX_SENDS)
    }

    /// [`Session::command`], sending it at most `sends` times.
    fn command_sending(&mut self, msg: HostMsg, sends: u32) -> Result<(), HostError> {
        self.waiting = true;
        let r = self.command_inner(msg, sends);
        self.waiting = false;
        r
    }

    fn command_inner(&mut self, msg: HostMsg, sends: u32) -> Result<(), HostError> {
        self.seq += 1;
        let seq = self.seq;
        let what = command_name(&msg);
        let frame = Frame { seq, msg };
        let start = self.link.now();
        for attempt in 0..sends {
            self.send_frame(&frame)?;
            let t = self.link.now();
            while self.link.now() < t + RESEND_AFTER {
                self.poll(Duration::from_millis(2))?;
                if let Some(pos) = self.answers.iter().position(|a| a.0 == seq) {
                    let (_, answer) = self.answers.remove(pos);
                    self.answers.retain(|a| a.0 > seq);
                    return match answer {
                        Ok(()) => Ok(()),
                        // A copy of a frame already applied.
                        Err(NackReason::Duplicate) if attempt > 0 => Ok(()),
                        Err(NackReason::EStopped) => Err(HostError::EStopped),
                        Err(reason) => Err(HostError::Refused { what: what.into(), reason }),
                    };
                }
            }
        }
        Err(HostError::NoAnswer { what: what.into(), waited_ms: (self.link.now() - start).as_millis() as u64 })
    }

    /// Configure the device's limits.
    pub fn configure(&mut self, limits: Limits) -> Result<(), HostError> {
        self.command(HostMsg::Configure(limits))
    }

    /// Faults latched, per the last telemetry and fault frames.
    pub fn faults(&self) -> u16 {
        self.faults
    }

    /// Error if a fault or an emergency stop is latched.
    pub fn check_healthy(&self) -> Result<(), HostError> {
        if let Some(t) = &self.telemetry
            && t.state == DeviceState::EStopped
        {
            return Err(HostError::EStopped);
        }
        if self.faults != 0 {
            return Err(HostError::Fault(self.faults));
        }
        Ok(())
    }

    /// Read a device parameter (by its wire id).
    /// (A copy of a read whose answer was lost is answered again by the
    /// device, so a lossy link costs a resend, not the read.)
    pub fn get_param(&mut self, id: u16) -> Result<f32, HostError> {
        self.params.clear();
        let start = self.link.now();
        self.command(HostMsg::GetParam { id })?;
        self.params.iter().rev().find(|(i, _)| *i == id).map(|&(_, v)| v).ok_or_else(|| HostError::NoAnswer {
            what: "the parameter's value".into(),
            waited_ms: (self.link.now() - start).as_millis() as u64,
        })
    }

    /// Set a device parameter in its memory.
    pub fn set_param(&mut self, id: u16, value: f32) -> Result<(), HostError> {
        self.command(HostMsg::SetParam { id, value })
    }

    /// Store every parameter in the device's persistent storage (it answers
    /// once it has written and read them back).
    ///
    /// A board's flash erase stalls it for up to about 400 ms, so this waits
    /// up to [`SAVE_WAIT`] (its copies feed the watchdog meanwhile).
    pub fn save_params(&mut self) -> Result<(), HostError> {
        let sends = (SAVE_WAIT.as_millis() / RESEND_AFTER.as_millis()) as u32;
        self.command_sending(HostMsg::SaveParams, sends)
    }

    /// Give reel `reel` its position reference.
    pub fn home(&mut self, reel: u8, mode: vine_protocol::HomeMode) -> Result<(), HostError> {
        self.command(HostMsg::Home(vine_protocol::Home { reel, mode }))
    }

    /// End the session: the device disarms its watchdog and holds safely
    /// (its motors stopped, the main pressure below the threshold, the
    /// locking pressure kept). Said once; a session never shaken hands with
    /// says nothing. Every front calls it when it is done, on errors and on
    /// Ctrl-C too, so the next host finds the device unlatched.
    pub fn goodbye(&mut self) -> Result<(), HostError> {
        if self.ended || self.hello.is_none() {
            return Ok(());
        }
        self.ended = true;
        self.command(HostMsg::Goodbye)
    }

    /// Whether the session was ended with [`Session::goodbye`].
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// Tell the device to stop every reel (best effort: one frame, no wait).
    pub fn stop_now(&mut self) -> Result<(), HostError> {
        self.seq += 1;
        let f = Frame { seq: self.seq, msg: HostMsg::Stop };
        self.send_frame(&f)
    }
}

/// A number for a new session's Hello: never 0, and different for every
/// handshake of this process and (by the clock and the process id) of any
/// other host.
fn session_id() -> u32 {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNT: AtomicU32 = AtomicU32::new(0);
    let n = COUNT.fetch_add(1, Ordering::Relaxed);
    let t = now_ns();
    let id = (t as u32) ^ ((t >> 32) as u32) ^ std::process::id().rotate_left(16) ^ n.wrapping_mul(0x9e37_79b9);
    if id == 0 { 1 } else { id }
}

fn link_now_ns<L: Link>(link: &L) -> u64 {
    link.now().as_nanos() as u64
}

fn command_name(msg: &HostMsg) -> &'static str {
    match msg {
        HostMsg::Hello { .. } => "the handshake",
        HostMsg::Configure(_) => "the limits (configure)",
        HostMsg::SetTargets(_) => "the targets",
        HostMsg::Jog(_) => "the jog",
        HostMsg::Stop => "stop",
        HostMsg::EStop => "the emergency stop",
        HostMsg::ClearFault => "clearing the fault",
        HostMsg::Heartbeat => "the heartbeat",
        HostMsg::Goodbye => "the goodbye",
        HostMsg::Home(_) => "homing",
        HostMsg::GetParam { .. } => "reading a parameter",
        HostMsg::SetParam { .. } => "setting a parameter",
        HostMsg::SaveParams => "saving the parameters",
    }
}
