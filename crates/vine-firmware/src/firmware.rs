//! The core: [`Firmware`] takes decoded host frames ([`Firmware::handle`])
//! and runs the control step ([`Firmware::step`]); both return the device
//! frames to send as an [`Outbox`].

use crate::config::{BoardConfig, ConfigError, HOMING_STILL_M, Sign, StopMode};
use crate::control::{PositionLoop, ReelView, next_setpoints};
use crate::hw::{Channel, Hardware, ReelId};
use crate::safety::{Goal, check_goal_homed, setpoints_ok, settle, tendon_floor, tighten};
use heapless::Vec;
use vine_protocol::params::{DeviceParam, PARAMS_VERSION, ParamKey, ReelParam};
use vine_protocol::{
    Actuator, DeviceMsg, DeviceState, Frame, HelloAck, Home, HomeMode, HostMsg, Limits, MAX_REELS, MAX_RESENDS,
    NackReason, PROTOCOL_VERSION, Reel, SCHEMA_HASH, Stats, Telemetry, Toward, faults,
};

/// Most device frames one call returns: `handle` returns at most two
/// (`HelloAck` and `Ack`, `Param` and `Ack`, or one `Ack` / `Nack`), `step`
/// at most four (a `Fault` for faults found in the measurements, one for a
/// device that refused a command, the answer to a save, and `Telemetry`).
pub const OUTBOX: usize = 4;

/// Most parameters a device has: the device's and every reel's.
pub const MAX_PARAMS: usize = DeviceParam::ALL.len() + MAX_REELS * ReelParam::ALL.len();

/// Bytes of the stored parameters at most: magic, version, count, an
/// (id, value) pair per parameter, CRC-32C.
pub const PARAMS_BLOB_MAX: usize = 4 + 2 + 2 + MAX_PARAMS * 6 + 4;

/// The stored parameters' first bytes.
const PARAMS_MAGIC: [u8; 4] = *b"VCFG";

/// What [`Firmware::load_params`] found in the storage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamsLoaded {
    /// Every stored parameter applied (the count).
    Loaded(usize),
    /// The hardware has no storage, or nothing is stored: the defaults.
    Nothing,
    /// What is stored is damaged (CRC), of another version, or holds a
    /// value the device refuses: the defaults, untouched.
    Refused,
}

/// A reel seeking its home.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Seek {
    reel: usize,
    toward: Toward,
    position_m: f32,
    /// Where it started (m, as measured).
    start_m: f32,
    /// Where it was when it last moved [`HOMING_STILL_M`] (m).
    still_at_m: f32,
    /// When it last did (us).
    still_since_us: u64,
}

/// The device frames a call produced, in the order to send them, each with
/// its own device sequence number (1, 2, 3, ... over the core's life).
pub type Outbox = Vec<Frame<DeviceMsg>, OUTBOX>;

/// What a pressure channel was last told.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PressureCommand {
    /// Regulate to this (Pa).
    SetPa(f32),
    /// Vented.
    Vent,
}

/// The firmware core. See the crate docs for the state machine and the
/// safety rules.
#[derive(Clone, Debug)]
pub struct Firmware {
    board: BoardConfig,
    hard: Limits,
    limits: Limits,
    session: bool,
    configured: bool,
    last_applied: u32,
    state: DeviceState,
    faults: u16,
    /// Channels vented by an overpressure (main, locking).
    vented: [bool; 2],
    goal: Goal,
    setpoints: [f32; MAX_REELS],
    measured: [f32; MAX_REELS],
    valid: [bool; MAX_REELS],
    rates: [f32; MAX_REELS],
    loops: [PositionLoop; MAX_REELS],
    duties: [f32; MAX_REELS],
    pressures: [f32; 2],
    pressure_commands: [PressureCommand; 2],
    watchdog_armed: bool,
    /// The highest sequence number heard in this session.
    last_heard: u32,
    /// Copies of it that fed the watchdog.
    copies_fed: u32,
    /// The session's number (its Hello's `session`) and first sequence
    /// number.
    session_id: u32,
    session_seq: u32,
    last_valid_us: u64,
    last_step_us: Option<u64>,
    next_telemetry_us: Option<u64>,
    tx_seq: u32,
    /// Bit i: reel i has a position reference.
    homed: u16,
    /// Per reel: the position (m) at the reel's raw zero count, so that a
    /// position is `counts * sign / counts_per_m - offset`.
    offsets: [f32; MAX_REELS],
    seek: Option<Seek>,
    /// The limit parameters: the hard limits, tightened; `Configure`
    /// tightens these.
    ceiling: Limits,
    /// Per pressure channel: since when it has been off its set point.
    pressure_off_since: [Option<u64>; 2],
    /// The set point the timer above runs against.
    pressure_set: [f32; 2],
    stats: Stats,
    step_sum_us: u64,
    step_count: u32,
    /// A `SaveParams` (its number) the next step writes.
    pending_save: Option<u32>,
    /// The last step saved the parameters (the core may have stalled).
    saved_just_now: bool,
}

/// Filter constant of the measured reel rates (per step).
const RATE_ALPHA: f32 = 0.1;

impl Firmware {
    /// A core for `board` that enforces `hard` whatever the host says.
    /// `hard`'s counts must be the board's. Starts `Idle`, without a
    /// session, every set point 0 until the first step reads the encoders.
    pub fn new(board: BoardConfig, hard: Limits) -> Result<Firmware, ConfigError> {
        board.check(&hard)?;
        let homed = if board.homed_at_start { all_reels(board.reels()) } else { 0 };
        Ok(Firmware {
            board,
            hard,
            limits: hard,
            session: false,
            configured: false,
            last_applied: 0,
            state: DeviceState::Idle,
            faults: 0,
            vented: [false; 2],
            goal: Goal::ZERO,
            setpoints: [0.0; MAX_REELS],
            measured: [0.0; MAX_REELS],
            valid: [false; MAX_REELS],
            rates: [0.0; MAX_REELS],
            loops: [PositionLoop::default(); MAX_REELS],
            duties: [0.0; MAX_REELS],
            pressures: [0.0; 2],
            pressure_commands: [PressureCommand::SetPa(0.0); 2],
            watchdog_armed: false,
            last_heard: 0,
            copies_fed: 0,
            session_id: 0,
            session_seq: 0,
            last_valid_us: 0,
            last_step_us: None,
            next_telemetry_us: None,
            tx_seq: 0,
            homed,
            offsets: [0.0; MAX_REELS],
            seek: None,
            ceiling: hard,
            pressure_off_since: [None; 2],
            pressure_set: [0.0; 2],
            stats: Stats::default(),
            step_sum_us: 0,
            step_count: 0,
            pending_save: None,
            saved_just_now: false,
        })
    }

    // ----- accessors -------------------------------------------------

    /// The board.
    pub fn board(&self) -> &BoardConfig {
        &self.board
    }
    /// The compiled-in hard limits.
    pub fn hard_limits(&self) -> &Limits {
        &self.hard
    }
    /// The limits in force (the hard limits, tightened by `Configure`).
    pub fn limits(&self) -> &Limits {
        &self.limits
    }
    /// The state machine's state.
    pub fn state(&self) -> DeviceState {
        self.state
    }
    /// Latched faults ([`vine_protocol::faults`]).
    pub fn faults(&self) -> u16 {
        self.faults
    }
    /// Whether a good `Hello` opened a session.
    pub fn in_session(&self) -> bool {
        self.session
    }
    /// Whether this session has been configured.
    pub fn configured(&self) -> bool {
        self.configured
    }
    /// Sequence number of the last host frame applied in this session.
    pub fn last_applied(&self) -> u32 {
        self.last_applied
    }
    /// Whether the watchdog is armed.
    pub fn watchdog_armed(&self) -> bool {
        self.watchdog_armed
    }
    /// The targets in force.
    pub fn goal(&self) -> &Goal {
        &self.goal
    }
    /// Every fitted reel's set point (m), telemetry order.
    pub fn setpoints(&self) -> &[f32] {
        &self.setpoints[..self.board.reels()]
    }
    /// Every fitted reel's last measured position (m).
    pub fn measured(&self) -> &[f32] {
        &self.measured[..self.board.reels()]
    }
    /// Every fitted reel's last duty, after the motor's sign (0 when off).
    pub fn duties(&self) -> &[f32] {
        &self.duties[..self.board.reels()]
    }
    /// The last good measured pressures (Pa): main, locking.
    pub fn pressures(&self) -> [f32; 2] {
        self.pressures
    }
    /// What the regulators were last told: main, locking.
    pub fn pressure_commands(&self) -> [PressureCommand; 2] {
        self.pressure_commands
    }
    /// Bit i: reel i has a position reference.
    pub fn homed(&self) -> u16 {
        self.homed
    }
    /// The loop's timing and the link's counts so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    // ----- what the board reports --------------------------------------

    /// The board timed a control step: `us` from its start to its end.
    pub fn note_step_time(&mut self, us: u32) {
        self.stats.step_max_us = self.stats.step_max_us.max(us);
        self.step_sum_us = self.step_sum_us.saturating_add(u64::from(us));
        self.step_count = self.step_count.saturating_add(1);
    }

    /// The framing dropped bytes that were not a frame (CRC, COBS,
    /// overflow): counted.
    pub fn note_bad_frame(&mut self) {
        self.stats.bad_frames = self.stats.bad_frames.saturating_add(1);
    }

    /// A frame the board could not send (its transmit buffer full):
    /// counted.
    pub fn note_dropped_frame(&mut self) {
        self.stats.dropped_frames = self.stats.dropped_frames.saturating_add(1);
    }

    /// A frame whose CRC is good but whose bytes are not a host message
    /// (a host built from other definitions): counted, and refused by its
    /// number (`Malformed`) when it has one, so the host need not wait for
    /// a timeout. Nothing of it is applied.
    pub fn undecodable(&mut self, seq: Option<u32>) -> Outbox {
        self.note_bad_frame();
        let mut out = Outbox::new();
        if let Some(seq) = seq {
            self.send(&mut out, DeviceMsg::Nack { seq, reason: NackReason::Malformed });
        }
        out
    }

    // ----- host frames -----------------------------------------------

    /// Take one decoded host frame received at `now_us` (the same clock as
    /// [`Firmware::step`]). Returns the answer: `HelloAck` then `Ack` for a
    /// good `Hello`; `Ack` for every other frame applied; `Nack` with the
    /// reason for every frame not applied (nothing of it is applied).
    /// Actuators change at the next step.
    pub fn handle(&mut self, frame: Frame<HostMsg>, now_us: u64) -> Outbox {
        let mut out = Outbox::new();
        let seq = frame.seq;
        match frame.msg {
            HostMsg::Hello { version, schema, session } => {
                if version != PROTOCOL_VERSION {
                    self.end_session();
                    self.send(&mut out, DeviceMsg::Nack { seq, reason: NackReason::BadVersion });
                } else if schema != SCHEMA_HASH {
                    self.end_session();
                    self.send(&mut out, DeviceMsg::Nack { seq, reason: NackReason::BadSchema });
                } else {
                    // A copy of the session's own Hello (resent before its
                    // answer arrived) is answered again; anything else
                    // starts a session.
                    if !(self.session && self.session_id == session && seq == self.session_seq) {
                        self.start_session(seq, session);
                    }
                    let ack = HelloAck {
                        version: PROTOCOL_VERSION,
                        schema: SCHEMA_HASH,
                        firmware: name_bytes(self.board.firmware),
                        limits: self.limits,
                    };
                    self.send(&mut out, DeviceMsg::HelloAck(ack));
                    self.send(&mut out, DeviceMsg::Ack { seq });
                }
            }
            msg => {
                let in_session = self.session;
                // A fresh frame (a number above any heard in the session)
                // shows the host alive, applied or refused: a host whose
                // commands are all refused (a reel at its travel) keeps the
                // watchdog fed. So do the host's resends of its latest frame
                // (its answer was lost), up to the protocol's resends; an
                // older number, or more copies (a link replaying a frame),
                // do not.
                if in_session && seq > self.last_heard {
                    self.last_heard = seq;
                    self.copies_fed = 0;
                    self.last_valid_us = now_us;
                } else if in_session && seq == self.last_heard && self.copies_fed < MAX_RESENDS {
                    self.copies_fed += 1;
                    self.last_valid_us = now_us;
                }
                if in_session && self.pending_save == Some(seq) {
                    // A copy of the save in progress: the step answers it.
                    return out;
                }
                match self.apply(seq, &msg, &mut out) {
                    Ok(Answer::Now) => {
                        if in_session {
                            self.last_applied = self.last_applied.max(seq);
                            // A goodbye ends the session: nothing is armed.
                            self.watchdog_armed = !matches!(msg, HostMsg::Goodbye);
                        }
                        self.send(&mut out, DeviceMsg::Ack { seq });
                    }
                    Ok(Answer::Later) => {}
                    Err(reason) => self.send(&mut out, DeviceMsg::Nack { seq, reason }),
                }
            }
        }
        out
    }

    fn start_session(&mut self, seq: u32, id: u32) {
        self.session = true;
        self.copies_fed = 0;
        self.session_id = id;
        self.session_seq = seq;
        self.configured = false;
        self.last_applied = seq;
        self.last_heard = seq;
        self.limits = self.ceiling;
        self.seek = None;
        self.watchdog_armed = false;
        if matches!(self.state, DeviceState::Running | DeviceState::Holding | DeviceState::Homing) {
            self.state = DeviceState::Idle;
        }
        self.hold_here(self.limits.growth_threshold_pa);
        self.goal.main_pa = self.goal.main_pa.min(self.limits.main_pressure_max_pa);
        self.goal.locking_pa = self.goal.locking_pa.min(self.limits.locking_pressure_max_pa);
    }

    fn end_session(&mut self) {
        // Motion (if any) goes on until the watchdog, armed by the last
        // session's commands, stops it: nothing new is applied.
        self.session = false;
        self.configured = false;
    }

    /// Reels held where their set points are, growth off, main pressure at
    /// most `main_max`.
    fn hold_here(&mut self, main_max: f32) {
        self.goal.reels = self.setpoints;
        self.goal.grow = false;
        self.goal.main_pa = self.goal.main_pa.min(main_max).max(0.0);
    }

    fn below_threshold(&self) -> f32 {
        (self.limits.growth_threshold_pa - self.board.threshold_margin_pa).max(0.0)
    }

    fn apply(&mut self, seq: u32, msg: &HostMsg, out: &mut Outbox) -> Result<Answer, NackReason> {
        if !self.session {
            // Safety before sessions: an emergency stop is always taken.
            return if matches!(msg, HostMsg::EStop) {
                self.estop();
                Ok(Answer::Now)
            } else {
                Err(NackReason::NotConfigured)
            };
        }
        // Reading a parameter changes nothing, so a copy of one (its answer
        // was lost) is answered again rather than refused as a duplicate.
        if seq <= self.last_applied && !matches!(msg, HostMsg::GetParam { .. }) {
            return Err(NackReason::Duplicate);
        }
        // What every state takes: proof of life, the end of the session,
        // reading a parameter.
        let always = matches!(msg, HostMsg::Heartbeat | HostMsg::Goodbye | HostMsg::GetParam { .. });
        match self.state {
            DeviceState::EStopped if !always && !matches!(msg, HostMsg::ClearFault) => {
                return Err(NackReason::EStopped);
            }
            DeviceState::Fault if !always && !matches!(msg, HostMsg::ClearFault | HostMsg::EStop) => {
                return Err(NackReason::Faulted);
            }
            DeviceState::Homing if !always && !matches!(msg, HostMsg::Stop | HostMsg::EStop) => {
                return Err(NackReason::Busy);
            }
            _ => {}
        }
        let now = |r: Result<(), NackReason>| r.map(|()| Answer::Now);
        match msg {
            HostMsg::Hello { .. } | HostMsg::Heartbeat => Ok(Answer::Now),
            HostMsg::Goodbye => {
                self.goodbye();
                Ok(Answer::Now)
            }
            HostMsg::GetParam { id } => {
                let value = self.param_by_id(*id).ok_or(NackReason::BadParam)?;
                self.send(out, DeviceMsg::Param { id: *id, value });
                Ok(Answer::Now)
            }
            HostMsg::SetParam { id, value } => now(self.set_param_by_id(*id, *value)),
            HostMsg::SaveParams => {
                if !self.at_rest() {
                    return Err(NackReason::Busy);
                }
                // Written at the next step, which has the hardware; it
                // answers then.
                self.pending_save = Some(seq);
                Ok(Answer::Later)
            }
            HostMsg::Home(h) => now(self.home(h)),
            HostMsg::EStop => {
                self.estop();
                Ok(Answer::Now)
            }
            HostMsg::ClearFault => {
                if matches!(self.state, DeviceState::Fault | DeviceState::EStopped) {
                    self.state = DeviceState::Idle;
                    self.hold_here(self.limits.growth_threshold_pa);
                }
                self.faults = 0;
                self.vented = [false; 2];
                self.pressure_off_since = [None; 2];
                Ok(Answer::Now)
            }
            HostMsg::Stop => {
                if self.state == DeviceState::Homing {
                    // The seek ends where the reel is, still unhomed.
                    self.seek = None;
                    self.state = DeviceState::Idle;
                }
                self.goal.reels = self.setpoints;
                if self.state == DeviceState::Holding {
                    self.state = DeviceState::Running;
                }
                Ok(Answer::Now)
            }
            HostMsg::Configure(host) => now(self.configure(host)),
            HostMsg::SetTargets(t) => {
                if !self.configured {
                    return Err(NackReason::NotConfigured);
                }
                if self.homed & self.fitted() != self.fitted() {
                    return Err(NackReason::Unhomed);
                }
                let g = Goal::from_targets(t, &self.limits)?;
                now(self.commit(g))
            }
            HostMsg::Jog(j) => {
                if !self.configured {
                    return Err(NackReason::NotConfigured);
                }
                if !j.delta.is_finite() {
                    return Err(NackReason::Malformed);
                }
                let (nt, nl) = (self.limits.tendons, self.limits.locking_bodies);
                let mut g = self.goal;
                let reel = match j.actuator {
                    Actuator::Tendon(i) if i < nt => Some(i as usize),
                    Actuator::Main => Some(nt as usize),
                    Actuator::Locking(i) if i < nl => Some((nt + 1 + i) as usize),
                    Actuator::MainPressure | Actuator::LockingPressure => None,
                    Actuator::Tendon(_) | Actuator::Locking(_) => return Err(NackReason::BadActuator),
                };
                match (reel, j.actuator) {
                    (Some(i), _) => {
                        if self.homed & (1 << i) == 0 && libm::fabsf(j.delta) > self.board.unhomed_jog_max_m {
                            return Err(NackReason::Unhomed);
                        }
                        g.reels[i] += j.delta;
                    }
                    (None, Actuator::MainPressure) => g.main_pa += j.delta,
                    (None, _) => g.locking_pa += j.delta,
                }
                now(self.commit(g))
            }
        }
    }

    /// Whether nothing moves (parameters and saving wait for it).
    fn at_rest(&self) -> bool {
        matches!(self.state, DeviceState::Idle | DeviceState::Fault | DeviceState::EStopped)
    }

    /// The bits of every fitted reel.
    fn fitted(&self) -> u16 {
        all_reels(self.board.reels())
    }

    /// The end of a session: the watchdog disarmed (the caller does not arm
    /// it again), motion stopped into `Idle` (motors in their stop mode,
    /// growth off, the main pressure at most the threshold, the locking
    /// pressure kept); a latched fault or emergency stop stays.
    fn goodbye(&mut self) {
        if matches!(self.state, DeviceState::Running | DeviceState::Holding | DeviceState::Homing) {
            self.state = DeviceState::Idle;
        }
        self.seek = None;
        self.hold_here(self.below_threshold());
        self.session = false;
        self.configured = false;
        self.watchdog_armed = false;
    }

    /// Start homing reel `h.reel`.
    fn home(&mut self, h: &Home) -> Result<(), NackReason> {
        if !self.configured {
            return Err(NackReason::NotConfigured);
        }
        let i = usize::from(h.reel);
        if i >= self.board.reels() {
            return Err(NackReason::BadActuator);
        }
        if !matches!(self.state, DeviceState::Idle | DeviceState::Holding) {
            return Err(NackReason::Busy);
        }
        if !self.valid[i] {
            return Err(NackReason::Unsafe);
        }
        match h.mode {
            HomeMode::Here { position_m } => {
                if !position_m.is_finite() {
                    return Err(NackReason::Malformed);
                }
                self.set_reference(i, position_m);
                Ok(())
            }
            HomeMode::Seek { toward, position_m } => {
                if !position_m.is_finite() {
                    return Err(NackReason::Malformed);
                }
                // Seeking, it has no reference: no travel to keep.
                self.homed &= !(1 << i);
                let x = self.measured[i];
                self.seek = Some(Seek {
                    reel: i,
                    toward,
                    position_m,
                    start_m: x,
                    still_at_m: x,
                    still_since_us: self.last_step_us.unwrap_or(0),
                });
                // The other reels hold still where they are.
                self.goal.reels = self.setpoints;
                self.goal.grow = false;
                self.state = DeviceState::Homing;
                Ok(())
            }
        }
    }

    /// Reel `i` is at `position_m` now: its reference from here on.
    fn set_reference(&mut self, i: usize, position_m: f32) {
        let shift = self.measured[i] - position_m;
        self.offsets[i] += shift;
        self.measured[i] = position_m;
        self.setpoints[i] -= shift;
        self.goal.reels[i] -= shift;
        self.loops[i].reset();
        self.homed |= 1 << i;
    }

    /// Check a whole goal and make it the targets (state `Running`).
    fn commit(&mut self, g: Goal) -> Result<(), NackReason> {
        check_goal_homed(&g, &self.limits, self.homed)?;
        self.goal = settle(g, &self.limits, self.homed);
        self.state = DeviceState::Running;
        Ok(())
    }

    fn configure(&mut self, host: &Limits) -> Result<(), NackReason> {
        let new = tighten(&self.ceiling, host)?;
        match self.state {
            DeviceState::Running | DeviceState::Holding => {
                // The motion in progress must be legal under the new limits
                // (which only homed reels can show).
                if self.homed & self.fitted() != self.fitted() {
                    return Err(NackReason::Busy);
                }
                if !setpoints_ok(&self.setpoints, &new) || check_goal_homed(&self.goal, &new, self.homed).is_err() {
                    return Err(NackReason::Unsafe);
                }
            }
            _ => {
                // Idle (motors off): the held targets follow the new limits.
                self.limits = new;
                self.resync();
                self.goal.main_pa = self.goal.main_pa.min(new.main_pressure_max_pa).min(new.growth_threshold_pa);
                self.goal.locking_pa = self.goal.locking_pa.min(new.locking_pressure_max_pa);
            }
        }
        self.limits = new;
        self.configured = true;
        Ok(())
    }

    fn estop(&mut self) {
        self.state = DeviceState::EStopped;
        self.goal.reels = self.setpoints;
        self.goal.grow = false;
        self.goal.main_pa = 0.0;
        self.goal.locking_pa = 0.0;
    }

    /// Set points (and the held targets) from the measured positions,
    /// clamped into the limits: for the states whose motors are off.
    /// A reel without a reference is taken where it is, unclamped: its
    /// travel is unknown.
    fn resync(&mut self) {
        let l = &self.limits;
        let (nt, nl) = (l.tendons as usize, l.locking_bodies as usize);
        let homed = |i: usize| self.homed & (1 << i) != 0;
        let pick = |i: usize, sp: &[f32; MAX_REELS]| if self.valid[i] { self.measured[i] } else { sp[i] };
        let mut sp = self.setpoints;
        let main = if homed(nt) { pick(nt, &sp).clamp(0.0, l.main_reel_max_m) } else { pick(nt, &sp) };
        sp[nt] = main;
        for i in nt + 1..nt + 1 + nl {
            let top = if homed(nt) { l.locking_reel_max_m.min(main) } else { l.locking_reel_max_m };
            sp[i] = if homed(i) { pick(i, &sp).clamp(0.0, top.max(0.0)) } else { pick(i, &sp) };
        }
        let floor = if homed(nt) { tendon_floor(l, main) } else { l.tendon_min_m };
        for i in 0..nt {
            sp[i] = if homed(i) { pick(i, &sp).clamp(floor, 0.0) } else { pick(i, &sp) };
        }
        self.setpoints = sp;
        self.goal.reels = sp;
    }

    fn next_seq(&mut self) -> u32 {
        self.tx_seq = self.tx_seq.wrapping_add(1);
        if self.tx_seq == 0 {
            self.tx_seq = 1;
        }
        self.tx_seq
    }

    fn send(&mut self, out: &mut Outbox, msg: DeviceMsg) {
        let seq = self.next_seq();
        // Capacity is sized for the most any call sends (see OUTBOX).
        let _ = out.push(Frame { seq, msg });
    }

    /// Latch `flags`: the state becomes `Fault` (unless emergency-stopped)
    /// with every reel held at its set point, growth off and the main
    /// pressure brought below the growth threshold; a `Fault` frame is sent
    /// when a flag is new.
    fn latch(&mut self, flags: u16, out: &mut Outbox) {
        if flags == 0 {
            return;
        }
        let fresh = flags & !self.faults;
        self.faults |= flags;
        if self.state != DeviceState::EStopped && self.state != DeviceState::Fault {
            // Every motor stops (its stop mode) at this step; the set points
            // follow the reels from here, so a cleared fault starts still.
            self.state = DeviceState::Fault;
            self.seek = None;
            self.hold_here(self.below_threshold());
            for l in &mut self.loops {
                l.reset();
            }
        }
        if self.state == DeviceState::Fault {
            let below = self.below_threshold();
            self.goal.main_pa = self.goal.main_pa.min(below);
        }
        if fresh != 0 {
            let faults = self.faults;
            self.send(out, DeviceMsg::Fault { flags: faults });
        }
    }

    // ----- control step ----------------------------------------------

    /// The control step at `now_us` (meant for 1 kHz): read the encoders
    /// and pressure sensors, check the measurements and the watchdog
    /// (latching faults), move every reel's set point and close its loop,
    /// command both regulators, update the state, and emit `Telemetry`
    /// every telemetry period. Returns the frames to send (`Fault` for new
    /// faults, `Telemetry` when due).
    pub fn step<H: Hardware>(&mut self, hw: &mut H, now_us: u64) -> Outbox {
        let mut out = Outbox::new();
        let dt_us = match self.last_step_us {
            Some(t) => {
                let gap = now_us.saturating_sub(t);
                if gap > u64::from(self.board.step_period_us) * 3 / 2 {
                    self.stats.late_steps = self.stats.late_steps.saturating_add(1);
                }
                gap.min(self.board.max_dt_us as u64)
            }
            None => 0,
        };
        self.last_step_us = Some(self.last_step_us.map_or(now_us, |t| t.max(now_us)));
        let dt = dt_us as f32 * 1e-6;
        if core::mem::take(&mut self.saved_just_now) {
            self.last_valid_us = self.last_valid_us.max(now_us);
        }

        let found = self.read_reels(hw, dt)
            | self.read_pressures(hw)
            | self.check_measured()
            | self.check_pressure_tracking(now_us)
            | self.check_watchdog(now_us)
            | self.advance_seek(hw, now_us);
        self.latch(found, &mut out);

        let refused = self.drive_reels(hw, dt) | self.drive_pressures(hw);
        self.latch(refused, &mut out);

        self.update_state();

        if let Some(seq) = self.pending_save.take() {
            let result = self.save_params(hw);
            // A board's flash erase stalls the core (up to about 400 ms):
            // the host was not silent, the device was busy. The watchdog
            // counts again from the next step.
            self.saved_just_now = true;
            match result {
                Ok(()) => {
                    if self.session {
                        self.last_applied = self.last_applied.max(seq);
                    }
                    self.send(&mut out, DeviceMsg::Ack { seq });
                }
                Err(reason) => self.send(&mut out, DeviceMsg::Nack { seq, reason }),
            }
        }

        let due = self.next_telemetry_us.unwrap_or(now_us);
        if now_us >= due {
            let period = self.board.telemetry_period_us as u64;
            let mut next = due.saturating_add(period);
            if next <= now_us {
                next = now_us.saturating_add(period);
            }
            self.next_telemetry_us = Some(next);
            let t = self.telemetry(now_us);
            // The step times are per telemetry period.
            self.stats.step_max_us = 0;
            self.step_sum_us = 0;
            self.step_count = 0;
            self.send(&mut out, DeviceMsg::Telemetry(t));
        }
        out
    }

    fn read_reels<H: Hardware>(&mut self, hw: &mut H, dt: f32) -> u16 {
        let nt = self.board.tendons as usize;
        let mut flags = 0;
        for i in 0..self.board.reels() {
            let cfg = self.board.reel(i);
            let x = hw
                .read_encoder(ReelId::from_index(i, nt))
                .map(|c| c as f32 * cfg.encoder_sign.factor() / cfg.counts_per_m - self.offsets[i]);
            match x {
                Ok(x) if x.is_finite() => {
                    let raw = if dt > 0.0 && self.valid[i] { (x - self.measured[i]) / dt } else { 0.0 };
                    let r = self.rates[i] + RATE_ALPHA * (raw - self.rates[i]);
                    self.rates[i] = if r.is_finite() { r } else { 0.0 };
                    self.measured[i] = x;
                    self.valid[i] = true;
                }
                _ => {
                    self.valid[i] = false;
                    self.rates[i] = 0.0;
                    flags |= faults::SENSOR;
                }
            }
        }
        flags
    }

    /// A seek's progress: found (a closed switch, or a reel that stalled
    /// for the stall time) takes the reel's reference there; past the
    /// homing travel latches `HOMING`.
    fn advance_seek<H: Hardware>(&mut self, hw: &mut H, now_us: u64) -> u16 {
        let Some(mut seek) = self.seek.filter(|_| self.state == DeviceState::Homing) else {
            return 0;
        };
        let i = seek.reel;
        if !self.valid[i] {
            self.seek = None;
            return faults::HOMING;
        }
        let x = self.measured[i];
        if libm::fabsf(x - seek.still_at_m) >= HOMING_STILL_M {
            seek.still_at_m = x;
            seek.still_since_us = now_us;
        }
        let switch = hw.home_switch(ReelId::from_index(i, self.board.tendons as usize)) == Some(true);
        let stalled = now_us.saturating_sub(seek.still_since_us) >= u64::from(self.board.homing_stall_us);
        if switch || stalled {
            self.seek = None;
            self.set_reference(i, seek.position_m);
            self.state = DeviceState::Idle;
            self.resync();
            return 0;
        }
        if libm::fabsf(x - seek.start_m) > self.board.homing_travel_m {
            self.seek = None;
            return faults::HOMING;
        }
        self.seek = Some(seek);
        0
    }

    fn read_pressures<H: Hardware>(&mut self, hw: &mut H) -> u16 {
        let mut flags = 0;
        let chans = [
            (Channel::Main, self.board.main_sensor, self.limits.main_pressure_max_pa),
            (Channel::Locking, self.board.locking_sensor, self.limits.locking_pressure_max_pa),
        ];
        for (k, (ch, range, cap)) in chans.into_iter().enumerate() {
            match hw.read_pressure(ch) {
                Ok(p) if p.is_finite() => {
                    if p > cap + self.board.overpressure_margin_pa {
                        flags |= faults::OVERPRESSURE;
                        self.vented[k] = true;
                    }
                    if p >= range.min_pa && p <= range.max_pa {
                        self.pressures[k] = p;
                    } else {
                        flags |= faults::SENSOR;
                    }
                }
                _ => flags |= faults::SENSOR,
            }
        }
        flags
    }

    fn check_measured(&self) -> u16 {
        let l = &self.limits;
        let (nt, nl) = (l.tendons as usize, l.locking_bodies as usize);
        let m = self.board.travel_margin_m;
        let mut flags = 0;
        let homed = |i: usize| self.homed & (1 << i) != 0;
        let driven = |i: usize| match self.state {
            DeviceState::Running | DeviceState::Holding => true,
            DeviceState::Homing => self.seek.is_some_and(|s| s.reel == i),
            _ => false,
        };
        for i in 0..nt + 1 + nl {
            if !self.valid[i] {
                continue;
            }
            let x = self.measured[i];
            let (lo, hi) = if i < nt {
                (l.tendon_min_m, 0.0)
            } else if i == nt {
                (0.0, l.main_reel_max_m)
            } else {
                (0.0, l.locking_reel_max_m)
            };
            // A reel without a reference has no travel to leave.
            if homed(i) && (x < lo - m || x > hi + m) {
                flags |= faults::TRAVEL;
            }
            if i < nt && homed(i) && homed(nt) && self.valid[nt] && x < tendon_floor(l, self.measured[nt]) - m {
                flags |= faults::SIDE_ARC;
            }
            if driven(i) && libm::fabsf(self.setpoints[i] - x) > self.board.tracking_error_max_m {
                flags |= faults::TRACKING;
            }
        }
        flags
    }

    /// A pressure off its set point by more than the tracking error for
    /// longer than the tracking time (a regulator stuck, a leak) latches
    /// `PRESSURE_TRACKING`; the timer starts again when the set point moves
    /// by more than the error (the regulator is given the time to follow).
    /// A main pressure stuck above its set point is vented: it could grow
    /// the body.
    fn check_pressure_tracking(&mut self, now_us: u64) -> u16 {
        let mut flags = 0;
        let err = self.board.pressure_tracking_error_pa;
        for k in 0..2 {
            let PressureCommand::SetPa(set) = self.pressure_commands[k] else {
                self.pressure_off_since[k] = None;
                continue;
            };
            if libm::fabsf(set - self.pressure_set[k]) > err {
                self.pressure_set[k] = set;
                self.pressure_off_since[k] = None;
            }
            let p = self.pressures[k];
            if libm::fabsf(p - set) <= err {
                self.pressure_off_since[k] = None;
                continue;
            }
            let since = *self.pressure_off_since[k].get_or_insert(now_us);
            if now_us.saturating_sub(since) >= u64::from(self.board.pressure_tracking_time_us) {
                flags |= faults::PRESSURE_TRACKING;
                if k == 0 && p > set {
                    self.vented[0] = true;
                }
            }
        }
        flags
    }

    fn check_watchdog(&mut self, now_us: u64) -> u16 {
        if self.watchdog_armed && now_us.saturating_sub(self.last_valid_us) >= self.board.watchdog_timeout_us as u64 {
            self.watchdog_armed = false;
            faults::WATCHDOG
        } else {
            0
        }
    }

    /// Every reel's motor for this step, by state:
    ///
    /// | state | motors |
    /// |---|---|
    /// | `Idle`, `Fault` | not driven: each in its stop mode (brake or coast), the set points following the reels |
    /// | `EStopped` | disabled (coast, enable low) |
    /// | `Running`, `Holding` | each reel's loop toward its set point; a reel without a reading in its stop mode |
    /// | `Homing` | the seeking reel's loop, its set point at most [`SEEK_LEAD_M`] ahead of it and its duty at most the homing duty; the others in their stop mode |
    fn drive_reels<H: Hardware>(&mut self, hw: &mut H, dt: f32) -> u16 {
        let n = self.board.reels();
        let nt = self.board.tendons as usize;
        let mut flags = 0;
        match self.state {
            DeviceState::Idle | DeviceState::Fault | DeviceState::EStopped => {
                self.resync();
                let disable = self.state == DeviceState::EStopped;
                for i in 0..n {
                    flags |= self.stop_motor(hw, i, disable);
                }
            }
            DeviceState::Homing => {
                let Some(seek) = self.seek else {
                    return flags;
                };
                for i in (0..n).filter(|&i| i != seek.reel) {
                    self.setpoints[i] = if self.valid[i] { self.measured[i] } else { self.setpoints[i] };
                    self.goal.reels[i] = self.setpoints[i];
                    flags |= self.stop_motor(hw, i, false);
                }
                let i = seek.reel;
                let dir = if seek.toward == Toward::Positive { 1.0 } else { -1.0 };
                let x = self.measured[i];
                let mut sp = self.setpoints[i] + dir * self.board.homing_rate_m_s * dt;
                if dir * (sp - x) > SEEK_LEAD_M {
                    sp = x + dir * SEEK_LEAD_M;
                }
                let v = if dt > 0.0 { (sp - self.setpoints[i]) / dt } else { 0.0 };
                self.setpoints[i] = sp;
                self.goal.reels[i] = sp;
                let cfg = *self.board.reel(i);
                let cap = self.board.homing_max_duty;
                let duty = self.loops[i].duty(&cfg, sp, x, v, dt).clamp(-cap, cap) * cfg.motor_sign.factor();
                self.duties[i] = duty;
                if hw.drive_motor(ReelId::from_index(i, nt), duty).is_err() {
                    flags |= faults::TRACKING;
                }
            }
            DeviceState::Running | DeviceState::Holding => {
                let view = ReelView {
                    setpoints: &self.setpoints,
                    targets: &self.goal.reels,
                    measured: &self.measured,
                    valid: &self.valid,
                    homed: self.homed,
                };
                let next = next_setpoints(view, &self.limits, dt);
                for (i, &sp) in next.iter().enumerate().take(n) {
                    let v = if dt > 0.0 { (sp - self.setpoints[i]) / dt } else { 0.0 };
                    self.setpoints[i] = sp;
                    if !self.valid[i] {
                        // No reading, no loop: the motor stops.
                        flags |= self.stop_motor(hw, i, false);
                        continue;
                    }
                    let cfg = *self.board.reel(i);
                    let duty = self.loops[i].duty(&cfg, sp, self.measured[i], v, dt) * cfg.motor_sign.factor();
                    self.duties[i] = duty;
                    if hw.drive_motor(ReelId::from_index(i, nt), duty).is_err() {
                        flags |= faults::TRACKING;
                    }
                }
            }
        }
        flags
    }

    /// Reel `i`'s motor not driven: disabled (coast) when `disable` or its
    /// stop mode is coast, else braked. `TRACKING` if the driver refuses.
    fn stop_motor<H: Hardware>(&mut self, hw: &mut H, i: usize, disable: bool) -> u16 {
        self.loops[i].reset();
        self.duties[i] = 0.0;
        let id = ReelId::from_index(i, self.board.tendons as usize);
        let r = if disable || self.board.reel(i).stop == StopMode::Coast {
            hw.disable_motor(id)
        } else {
            hw.brake_motor(id)
        };
        if r.is_err() { faults::TRACKING } else { 0 }
    }

    fn drive_pressures<H: Hardware>(&mut self, hw: &mut H) -> u16 {
        let l = &self.limits;
        let estopped = self.state == DeviceState::EStopped;
        let growing = self.goal.grow && matches!(self.state, DeviceState::Running | DeviceState::Holding);
        let mut main = self.goal.main_pa.clamp(0.0, l.main_pressure_max_pa);
        if !growing {
            main = main.min(l.growth_threshold_pa);
        }
        if self.state == DeviceState::Fault {
            main = main.min(self.below_threshold());
        }
        let locking = self.goal.locking_pa.clamp(0.0, l.locking_pressure_max_pa);
        let cmds = [
            if estopped || self.vented[0] { PressureCommand::Vent } else { PressureCommand::SetPa(main) },
            if estopped || self.vented[1] { PressureCommand::Vent } else { PressureCommand::SetPa(locking) },
        ];
        let mut flags = 0;
        for (ch, cmd) in [Channel::Main, Channel::Locking].into_iter().zip(cmds) {
            let r = match cmd {
                PressureCommand::Vent => hw.vent(ch),
                PressureCommand::SetPa(p) => hw.set_pressure(ch, p),
            };
            if r.is_err() {
                flags |= faults::TRACKING;
            }
        }
        self.pressure_commands = cmds;
        flags
    }

    fn update_state(&mut self) {
        if !matches!(self.state, DeviceState::Running | DeviceState::Holding) {
            return;
        }
        let tol = self.board.position_tolerance_m;
        let reels_there = (0..self.board.reels()).all(|i| {
            self.valid[i] && crate::control::held(self.goal.reels[i], self.setpoints[i], self.measured[i], tol)
        });
        let ptol = self.board.pressure_tolerance_pa;
        let pressures_there = self.pressure_commands.iter().zip(self.pressures).all(|(c, p)| match c {
            PressureCommand::SetPa(set) => libm::fabsf(p - set) <= ptol,
            PressureCommand::Vent => true,
        });
        self.state = if reels_there && pressures_there { DeviceState::Holding } else { DeviceState::Running };
    }

    fn telemetry(&self, now_us: u64) -> Telemetry {
        let mut reels = Vec::new();
        for i in 0..self.board.reels() {
            let _ = reels.push(Reel { position_m: self.measured[i], rate_m_s: self.rates[i] });
        }
        Telemetry {
            time_us: now_us,
            reels,
            main_pressure_pa: self.pressures[0],
            locking_pressure_pa: self.pressures[1],
            state: self.state,
            faults: self.faults,
            last_applied: self.last_applied,
            homed: self.homed,
            stats: Stats {
                step_mean_us: if self.step_count == 0 {
                    0
                } else {
                    (self.step_sum_us / u64::from(self.step_count)) as u32
                },
                ..self.stats
            },
        }
    }

    // ----- parameters --------------------------------------------------

    /// A parameter's value, if this device has it.
    pub fn param(&self, key: ParamKey) -> Option<f32> {
        let b = &self.board;
        let c = &self.ceiling;
        Some(match key {
            ParamKey::Reel { reel, param } => {
                if usize::from(reel) >= b.reels() {
                    return None;
                }
                let r = b.reel(usize::from(reel));
                match param {
                    ReelParam::CountsPerM => r.counts_per_m,
                    ReelParam::EncoderSign => r.encoder_sign.factor(),
                    ReelParam::MotorSign => r.motor_sign.factor(),
                    ReelParam::Kp => r.gains.kp,
                    ReelParam::Ki => r.gains.ki,
                    ReelParam::Kff => r.gains.kff,
                    ReelParam::MaxDuty => r.gains.max_duty,
                    ReelParam::StopMode => match r.stop {
                        StopMode::Coast => 0.0,
                        StopMode::Brake => 1.0,
                    },
                }
            }
            ParamKey::Device(p) => match p {
                DeviceParam::PressureTrackingError => b.pressure_tracking_error_pa,
                DeviceParam::PressureTrackingTime => b.pressure_tracking_time_us as f32 * 1e-6,
                DeviceParam::HomingRate => b.homing_rate_m_s,
                DeviceParam::HomingTravel => b.homing_travel_m,
                DeviceParam::HomingStallTime => b.homing_stall_us as f32 * 1e-6,
                DeviceParam::UnhomedJogMax => b.unhomed_jog_max_m,
                DeviceParam::HomingMaxDuty => b.homing_max_duty,
                DeviceParam::TrackingErrorMax => b.tracking_error_max_m,
                DeviceParam::MainPressureMax => c.main_pressure_max_pa,
                DeviceParam::LockingPressureMax => c.locking_pressure_max_pa,
                DeviceParam::MainReelMax => c.main_reel_max_m,
                DeviceParam::LockingReelMax => c.locking_reel_max_m,
                DeviceParam::TendonMin => c.tendon_min_m,
            },
        })
    }

    fn param_by_id(&self, id: u16) -> Option<f32> {
        ParamKey::from_id(id).and_then(|k| self.param(k))
    }

    fn set_param_by_id(&mut self, id: u16, value: f32) -> Result<(), NackReason> {
        let key = ParamKey::from_id(id).ok_or(NackReason::BadParam)?;
        self.set_param(key, value)
    }

    /// Set a parameter in memory: refused `BadParam` for one this device
    /// does not have, a value outside its range or one that would loosen a
    /// hard limit, `Busy` unless nothing moves. Changing a reel's counts per
    /// metre or encoder sign takes its position reference away.
    pub fn set_param(&mut self, key: ParamKey, value: f32) -> Result<(), NackReason> {
        if self.param(key).is_none() || !key.accepts(value) {
            return Err(NackReason::BadParam);
        }
        if matches!(key, ParamKey::Reel { param: ReelParam::StopMode, .. }) && value == 0.0 && !self.board.can_coast {
            // Its drivers' enables are strapped on: duty 0 always brakes.
            return Err(NackReason::BadParam);
        }
        if !self.at_rest() {
            return Err(NackReason::Busy);
        }
        let (board, ceiling) = (self.board, self.ceiling);
        let sign = |v: f32| if v < 0.0 { Sign::Negative } else { Sign::Positive };
        let us = |v: f32| libm::roundf(v * 1e6) as u32;
        let h = &self.hard;
        let loosens = match key {
            ParamKey::Device(DeviceParam::MainPressureMax) => value > h.main_pressure_max_pa,
            ParamKey::Device(DeviceParam::LockingPressureMax) => value > h.locking_pressure_max_pa,
            ParamKey::Device(DeviceParam::MainReelMax) => value > h.main_reel_max_m,
            ParamKey::Device(DeviceParam::LockingReelMax) => value > h.locking_reel_max_m,
            ParamKey::Device(DeviceParam::TendonMin) => value < h.tendon_min_m,
            _ => false,
        };
        if loosens {
            return Err(NackReason::BadParam);
        }
        match key {
            ParamKey::Reel { reel, param } => {
                let r = self.board.reel_mut(usize::from(reel));
                match param {
                    ReelParam::CountsPerM => r.counts_per_m = value,
                    ReelParam::EncoderSign => r.encoder_sign = sign(value),
                    ReelParam::MotorSign => r.motor_sign = sign(value),
                    ReelParam::Kp => r.gains.kp = value,
                    ReelParam::Ki => r.gains.ki = value,
                    ReelParam::Kff => r.gains.kff = value,
                    ReelParam::MaxDuty => r.gains.max_duty = value,
                    ReelParam::StopMode => r.stop = if value == 0.0 { StopMode::Coast } else { StopMode::Brake },
                }
            }
            ParamKey::Device(p) => {
                let b = &mut self.board;
                let c = &mut self.ceiling;
                match p {
                    DeviceParam::PressureTrackingError => b.pressure_tracking_error_pa = value,
                    DeviceParam::PressureTrackingTime => b.pressure_tracking_time_us = us(value),
                    DeviceParam::HomingRate => b.homing_rate_m_s = value,
                    DeviceParam::HomingTravel => b.homing_travel_m = value,
                    DeviceParam::HomingStallTime => b.homing_stall_us = us(value),
                    DeviceParam::UnhomedJogMax => b.unhomed_jog_max_m = value,
                    DeviceParam::HomingMaxDuty => b.homing_max_duty = value,
                    DeviceParam::TrackingErrorMax => b.tracking_error_max_m = value,
                    DeviceParam::MainPressureMax => c.main_pressure_max_pa = value,
                    DeviceParam::LockingPressureMax => c.locking_pressure_max_pa = value,
                    DeviceParam::MainReelMax => c.main_reel_max_m = value,
                    DeviceParam::LockingReelMax => c.locking_reel_max_m = value,
                    DeviceParam::TendonMin => c.tendon_min_m = value,
                }
            }
        }
        let limits = tighten(&self.ceiling, &self.limits);
        match (self.board.check(&self.hard), limits) {
            (Ok(()), Ok(limits)) => self.limits = limits,
            _ => {
                self.board = board;
                self.ceiling = ceiling;
                return Err(NackReason::BadParam);
            }
        }
        if let ParamKey::Reel { reel, .. } = key
            && key.calibrates()
        {
            // Its counts mean something else now: no reference.
            let i = usize::from(reel);
            self.homed &= !(1 << i);
            self.offsets[i] = 0.0;
            self.valid[i] = false;
        }
        Ok(())
    }

    /// The parameters as stored: magic, version, count, every (id, value)
    /// little-endian, CRC-32C of all that.
    pub fn params_blob(&self) -> Vec<u8, PARAMS_BLOB_MAX> {
        let mut blob = Vec::new();
        let layout = self.board.layout();
        let count = layout.params().count() as u16;
        let _ = blob.extend_from_slice(&PARAMS_MAGIC);
        let _ = blob.extend_from_slice(&PARAMS_VERSION.to_le_bytes());
        let _ = blob.extend_from_slice(&count.to_le_bytes());
        for key in layout.params() {
            let value = self.param(key).unwrap_or(0.0);
            let _ = blob.extend_from_slice(&key.id().to_le_bytes());
            let _ = blob.extend_from_slice(&value.to_le_bytes());
        }
        let crc = vine_protocol::frame::crc32c(&blob);
        let _ = blob.extend_from_slice(&crc.to_le_bytes());
        blob
    }

    /// Write the parameters to the hardware's storage and read them back.
    fn save_params<H: Hardware>(&mut self, hw: &mut H) -> Result<(), NackReason> {
        if !self.at_rest() {
            return Err(NackReason::Busy);
        }
        let blob = self.params_blob();
        hw.store_params(&blob).map_err(|_| NackReason::Storage)?;
        let mut back = [0u8; PARAMS_BLOB_MAX];
        let n = hw.load_params(&mut back).map_err(|_| NackReason::Storage)?;
        if back.get(..n) == Some(&blob[..]) { Ok(()) } else { Err(NackReason::Storage) }
    }

    /// Apply the parameters the hardware stores (a board calls this once
    /// after [`Firmware::new`], before the first step). All or nothing: a
    /// damaged set, one of another version or one holding a value this
    /// device refuses leaves the defaults.
    pub fn load_params<H: Hardware>(&mut self, hw: &mut H) -> ParamsLoaded {
        let mut buf = [0u8; PARAMS_BLOB_MAX];
        let n = match hw.load_params(&mut buf) {
            Ok(n) if n > 0 => n.min(PARAMS_BLOB_MAX),
            _ => return ParamsLoaded::Nothing,
        };
        let blob = &buf[..n];
        let Some((body, crc)) = blob.split_last_chunk::<4>() else {
            return ParamsLoaded::Refused;
        };
        let le16 = |b: &[u8]| u16::from_le_bytes([b[0], b[1]]);
        if body.len() < 8
            || body[..4] != PARAMS_MAGIC
            || le16(&body[4..6]) != PARAMS_VERSION
            || vine_protocol::frame::crc32c(body) != u32::from_le_bytes(*crc)
        {
            return ParamsLoaded::Refused;
        }
        let count = usize::from(le16(&body[6..8]));
        let pairs = &body[8..];
        if pairs.len() != count * 6 {
            return ParamsLoaded::Refused;
        }
        let before = self.clone();
        for pair in pairs.chunks_exact(6) {
            let id = le16(&pair[..2]);
            let value = f32::from_le_bytes([pair[2], pair[3], pair[4], pair[5]]);
            if self.set_param_by_id(id, value).is_err() {
                *self = before;
                return ParamsLoaded::Refused;
            }
        }
        ParamsLoaded::Loaded(count)
    }
}

/// A seeking reel's set point leads it by at most this (m): against its
/// stop it pushes with the loop's duty for this error, capped by the
/// homing duty.
pub const SEEK_LEAD_M: f32 = 2e-3;

/// How `apply` answers a frame it takes.
enum Answer {
    /// `Ack` now.
    Now,
    /// The step answers it (a save, which needs the hardware).
    Later,
}

/// The bits of the first `n` reels.
fn all_reels(n: usize) -> u16 {
    if n >= 16 { u16::MAX } else { (1u16 << n) - 1 }
}

/// The firmware name cut to 24 bytes at a character boundary.
fn name_bytes(name: &str) -> Vec<u8, 24> {
    let mut end = name.len().min(24);
    while !name.is_char_boundary(end) {
        end -= 1;
    }
    let mut v = Vec::new();
    let _ = v.extend_from_slice(&name.as_bytes()[..end]);
    v
}
