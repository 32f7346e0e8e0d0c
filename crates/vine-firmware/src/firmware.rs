//! The core: [`Firmware`] takes decoded host frames ([`Firmware::handle`])
//! and runs the control step ([`Firmware::step`]); both return the device
//! frames to send as an [`Outbox`].

use crate::config::{BoardConfig, ConfigError};
use crate::control::{PositionLoop, ReelView, next_setpoints};
use crate::hw::{Channel, Hardware, ReelId};
use crate::safety::{Goal, check_goal, setpoints_ok, settle, tendon_floor, tighten};
use heapless::Vec;
use vine_protocol::{
    Actuator, DeviceMsg, DeviceState, Frame, HelloAck, HostMsg, Limits, MAX_REELS, NackReason, PROTOCOL_VERSION, Reel,
    SCHEMA_HASH, Telemetry, faults,
};

/// Most device frames one call returns: `handle` returns at most two
/// (`HelloAck` and `Ack`, or one `Ack` / `Nack`), `step` at most three (a
/// `Fault` for faults found in the measurements, one for a device that
/// refused a command, and `Telemetry`).
pub const OUTBOX: usize = 4;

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
    last_valid_us: u64,
    last_step_us: Option<u64>,
    next_telemetry_us: Option<u64>,
    tx_seq: u32,
}

/// Filter constant of the measured reel rates (per step).
const RATE_ALPHA: f32 = 0.1;

impl Firmware {
    /// A core for `board` that enforces `hard` whatever the host says.
    /// `hard`'s counts must be the board's. Starts `Idle`, without a
    /// session, every set point 0 until the first step reads the encoders.
    pub fn new(board: BoardConfig, hard: Limits) -> Result<Firmware, ConfigError> {
        board.check(&hard)?;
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
            last_valid_us: 0,
            last_step_us: None,
            next_telemetry_us: None,
            tx_seq: 0,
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
            HostMsg::Hello { version, schema } => {
                if version != PROTOCOL_VERSION {
                    self.end_session();
                    self.send(&mut out, DeviceMsg::Nack { seq, reason: NackReason::BadVersion });
                } else if schema != SCHEMA_HASH {
                    self.end_session();
                    self.send(&mut out, DeviceMsg::Nack { seq, reason: NackReason::BadSchema });
                } else {
                    self.start_session(seq);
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
                // watchdog fed. A repeated or stale number (a copy, a link
                // replaying old bytes) does not.
                if in_session && seq > self.last_heard {
                    self.last_heard = seq;
                    self.last_valid_us = now_us;
                }
                match self.apply(seq, &msg) {
                    Ok(()) => {
                        if in_session {
                            self.last_applied = seq;
                            self.watchdog_armed = true;
                        }
                        self.send(&mut out, DeviceMsg::Ack { seq });
                    }
                    Err(reason) => self.send(&mut out, DeviceMsg::Nack { seq, reason }),
                }
            }
        }
        out
    }

    fn start_session(&mut self, seq: u32) {
        self.session = true;
        self.configured = false;
        self.last_applied = seq;
        self.last_heard = seq;
        self.limits = self.hard;
        self.watchdog_armed = false;
        if matches!(self.state, DeviceState::Running | DeviceState::Holding) {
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

    fn apply(&mut self, seq: u32, msg: &HostMsg) -> Result<(), NackReason> {
        if !self.session {
            // Safety before sessions: an emergency stop is always taken.
            return if matches!(msg, HostMsg::EStop) {
                self.estop();
                Ok(())
            } else {
                Err(NackReason::NotConfigured)
            };
        }
        if seq <= self.last_applied {
            return Err(NackReason::Duplicate);
        }
        match self.state {
            DeviceState::EStopped if !matches!(msg, HostMsg::ClearFault | HostMsg::Heartbeat) => {
                return Err(NackReason::EStopped);
            }
            DeviceState::Fault if !matches!(msg, HostMsg::ClearFault | HostMsg::EStop | HostMsg::Heartbeat) => {
                return Err(NackReason::Faulted);
            }
            _ => {}
        }
        match msg {
            HostMsg::Hello { .. } | HostMsg::Heartbeat => Ok(()),
            HostMsg::EStop => {
                self.estop();
                Ok(())
            }
            HostMsg::ClearFault => {
                if matches!(self.state, DeviceState::Fault | DeviceState::EStopped) {
                    self.state = DeviceState::Idle;
                    self.hold_here(self.limits.growth_threshold_pa);
                }
                self.faults = 0;
                self.vented = [false; 2];
                Ok(())
            }
            HostMsg::Stop => {
                self.goal.reels = self.setpoints;
                if self.state == DeviceState::Holding {
                    self.state = DeviceState::Running;
                }
                Ok(())
            }
            HostMsg::Configure(host) => self.configure(host),
            HostMsg::SetTargets(t) => {
                if !self.configured {
                    return Err(NackReason::NotConfigured);
                }
                let g = Goal::from_targets(t, &self.limits)?;
                self.commit(g)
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
                match j.actuator {
                    Actuator::Tendon(i) if i < nt => g.reels[i as usize] += j.delta,
                    Actuator::Main => g.reels[nt as usize] += j.delta,
                    Actuator::Locking(i) if i < nl => g.reels[(nt + 1 + i) as usize] += j.delta,
                    Actuator::MainPressure => g.main_pa += j.delta,
                    Actuator::LockingPressure => g.locking_pa += j.delta,
                    Actuator::Tendon(_) | Actuator::Locking(_) => return Err(NackReason::BadActuator),
                }
                self.commit(g)
            }
        }
    }

    /// Check a whole goal and make it the targets (state `Running`).
    fn commit(&mut self, g: Goal) -> Result<(), NackReason> {
        check_goal(&g, &self.limits)?;
        self.goal = settle(g, &self.limits);
        self.state = DeviceState::Running;
        Ok(())
    }

    fn configure(&mut self, host: &Limits) -> Result<(), NackReason> {
        let new = tighten(&self.hard, host)?;
        match self.state {
            DeviceState::Running | DeviceState::Holding => {
                // The motion in progress must be legal under the new limits.
                if !setpoints_ok(&self.setpoints, &new) || check_goal(&self.goal, &new).is_err() {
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
    fn resync(&mut self) {
        let l = &self.limits;
        let (nt, nl) = (l.tendons as usize, l.locking_bodies as usize);
        let pick = |i: usize, sp: &[f32; MAX_REELS]| if self.valid[i] { self.measured[i] } else { sp[i] };
        let mut sp = self.setpoints;
        let main = pick(nt, &sp).clamp(0.0, l.main_reel_max_m);
        sp[nt] = main;
        for i in nt + 1..nt + 1 + nl {
            sp[i] = pick(i, &sp).clamp(0.0, l.locking_reel_max_m.min(main));
        }
        let floor = tendon_floor(l, main);
        for i in 0..nt {
            sp[i] = pick(i, &sp).clamp(floor, 0.0);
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
            self.state = DeviceState::Fault;
            self.hold_here(self.below_threshold());
            // Every loop starts holding from here.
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
            Some(t) => now_us.saturating_sub(t).min(self.board.max_dt_us as u64),
            None => 0,
        };
        self.last_step_us = Some(self.last_step_us.map_or(now_us, |t| t.max(now_us)));
        let dt = dt_us as f32 * 1e-6;

        let found =
            self.read_reels(hw, dt) | self.read_pressures(hw) | self.check_measured() | self.check_watchdog(now_us);
        self.latch(found, &mut out);

        let refused = self.drive_reels(hw, dt) | self.drive_pressures(hw);
        self.latch(refused, &mut out);

        self.update_state();

        let due = self.next_telemetry_us.unwrap_or(now_us);
        if now_us >= due {
            let period = self.board.telemetry_period_us as u64;
            let mut next = due.saturating_add(period);
            if next <= now_us {
                next = now_us.saturating_add(period);
            }
            self.next_telemetry_us = Some(next);
            let t = self.telemetry(now_us);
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
                .map(|c| c as f32 * cfg.encoder_sign.factor() / cfg.counts_per_m);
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
        let driven = matches!(self.state, DeviceState::Running | DeviceState::Holding | DeviceState::Fault);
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
            if x < lo - m || x > hi + m {
                flags |= faults::TRAVEL;
            }
            if i < nt && self.valid[nt] && x < tendon_floor(l, self.measured[nt]) - m {
                flags |= faults::SIDE_ARC;
            }
            if driven && libm::fabsf(self.setpoints[i] - x) > self.board.tracking_error_max_m {
                flags |= faults::TRACKING;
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

    fn drive_reels<H: Hardware>(&mut self, hw: &mut H, dt: f32) -> u16 {
        let n = self.board.reels();
        let nt = self.board.tendons as usize;
        let mut flags = 0;
        match self.state {
            DeviceState::Idle | DeviceState::EStopped => {
                self.resync();
                for i in 0..n {
                    self.loops[i].reset();
                    self.duties[i] = 0.0;
                    let id = ReelId::from_index(i, nt);
                    let r = if self.state == DeviceState::EStopped {
                        hw.disable_motor(id)
                    } else {
                        hw.drive_motor(id, 0.0)
                    };
                    if r.is_err() {
                        flags |= faults::TRACKING;
                    }
                }
            }
            DeviceState::Running | DeviceState::Holding | DeviceState::Fault => {
                let view = ReelView {
                    setpoints: &self.setpoints,
                    targets: &self.goal.reels,
                    measured: &self.measured,
                    valid: &self.valid,
                };
                let next = next_setpoints(view, &self.limits, dt);
                for (i, &sp) in next.iter().enumerate().take(n) {
                    let v = if dt > 0.0 { (sp - self.setpoints[i]) / dt } else { 0.0 };
                    self.setpoints[i] = sp;
                    let cfg = self.board.reel(i);
                    let duty = if self.valid[i] {
                        self.loops[i].duty(cfg, sp, self.measured[i], v, dt) * cfg.motor_sign.factor()
                    } else {
                        // No reading, no loop: the motor stops.
                        self.loops[i].reset();
                        0.0
                    };
                    self.duties[i] = duty;
                    if hw.drive_motor(ReelId::from_index(i, nt), duty).is_err() {
                        flags |= faults::TRACKING;
                    }
                }
            }
        }
        flags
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
            self.valid[i]
                && libm::fabsf(self.goal.reels[i] - self.setpoints[i]) <= tol
                && libm::fabsf(self.measured[i] - self.setpoints[i]) <= tol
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
        }
    }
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
