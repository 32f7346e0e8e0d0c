//! Test doubles: a plant-like robot behind `Hardware` (reels that follow
//! their duty, regulators whose pressure follows the set point), a mock
//! clock, the limits and board the tests use, and a harness that numbers
//! host frames and collects device frames.

#![allow(dead_code)]

use vine_firmware::{BoardConfig, Channel, Clock, Firmware, Hardware, HwError, ReelId};
use vine_protocol::{DeviceMsg, Frame, HostMsg, Limits, MAX_REELS, PROTOCOL_VERSION, SCHEMA_HASH, Targets};

/// Tendons and locking bodies of the test robot.
pub const NT: u8 = 2;
/// Locking bodies.
pub const NL: u8 = 2;

/// The firmware's compiled-in limits in the tests.
pub fn hard_limits() -> Limits {
    Limits {
        tendons: NT,
        locking_bodies: NL,
        min_side_ratio: 0.5,
        tendon_min_m: -0.2,
        main_reel_max_m: 1.2,
        locking_reel_max_m: 1.2,
        tendon_rate_max_m_s: 0.02,
        main_rate_max_m_s: 0.05,
        locking_rate_max_m_s: 0.02,
        main_pressure_max_pa: 60_000.0,
        locking_pressure_max_pa: 34_500.0,
        growth_threshold_pa: 34_500.0,
    }
}

/// The board of the tests: [`BoardConfig::new`] for 2 + 2 reels.
/// The test board, its reels homed at start (the motion tests start from a
/// known zero; `unhomed_board` is the board as a real one boots).
pub fn board() -> BoardConfig {
    BoardConfig { homed_at_start: true, ..BoardConfig::new(NT, NL) }
}

/// The test board as a real board boots: no reel has a reference.
pub fn unhomed_board() -> BoardConfig {
    BoardConfig::new(NT, NL)
}

/// A clock the test moves by hand.
#[derive(Debug, Default, Clone, Copy)]
pub struct MockClock {
    /// Now (us).
    pub us: u64,
}

impl Clock for MockClock {
    fn now_us(&self) -> u64 {
        self.us
    }
}

/// A pressure channel's last command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reg {
    /// Nothing yet.
    None,
    /// Set point (Pa).
    Set(f32),
    /// Vented.
    Vent,
}

/// The simulated robot.
#[derive(Clone, Debug)]
pub struct Plant {
    /// Reels fitted.
    pub reels: usize,
    /// True reel positions (m).
    pub pos: [f32; MAX_REELS],
    /// Counts per metre (matches the board's calibration).
    pub counts_per_m: f32,
    /// Speed at full duty (m/s).
    pub vmax: f32,
    /// Sign from position to counts per reel (+1 or -1).
    pub encoder_sign: [f32; MAX_REELS],
    /// Sign from duty to motion per reel (+1 or -1).
    pub motor_sign: [f32; MAX_REELS],
    /// Last duty per reel.
    pub duty: [f32; MAX_REELS],
    /// Driver enabled per reel.
    pub enabled: [bool; MAX_REELS],
    /// Calls to `disable_motor` per reel.
    pub disables: [u32; MAX_REELS],
    /// True pressures (Pa).
    pub pressure: [f32; 2],
    /// Regulator commands.
    pub reg: [Reg; 2],
    /// Highest pressure ever commanded per channel (Pa).
    pub max_commanded: [f32; 2],
    /// A forced pressure reading per channel (replaces the true one).
    pub reading: [Option<Result<f32, HwError>>; 2],
    /// Encoders that fail.
    pub encoder_fail: [bool; MAX_REELS],
    /// Whether pressures follow their set points at once.
    pub pressure_follows: bool,
    /// Per reel: a hard stop below which it cannot go (m).
    pub stop_below: [Option<f32>; MAX_REELS],
    /// Per reel: a home switch closed at or below this position (m).
    pub switch_below: [Option<f32>; MAX_REELS],
    /// Calls to `brake_motor` per reel.
    pub brakes: [u32; MAX_REELS],
    /// Per reel: how fast the load back-drives it when it coasts (m/s).
    pub backdrive: [f32; MAX_REELS],
    /// The parameter storage (`None`: the hardware has none).
    pub storage: Option<std::vec::Vec<u8>>,
    /// Whether storing fails.
    pub storage_fails: bool,
}

impl Plant {
    /// A robot at rest at zero with `reels` reels.
    pub fn new(reels: usize) -> Plant {
        Plant {
            reels,
            pos: [0.0; MAX_REELS],
            counts_per_m: 100_000.0,
            vmax: 0.1,
            encoder_sign: [1.0; MAX_REELS],
            motor_sign: [1.0; MAX_REELS],
            duty: [0.0; MAX_REELS],
            enabled: [false; MAX_REELS],
            disables: [0; MAX_REELS],
            pressure: [0.0; 2],
            reg: [Reg::None; 2],
            max_commanded: [0.0; 2],
            reading: [None, None],
            encoder_fail: [false; MAX_REELS],
            pressure_follows: true,
            stop_below: [None; MAX_REELS],
            switch_below: [None; MAX_REELS],
            brakes: [0; MAX_REELS],
            backdrive: [0.0; MAX_REELS],
            storage: None,
            storage_fails: false,
        }
    }

    fn idx(&self, reel: ReelId) -> Result<usize, HwError> {
        let nt = NT as usize;
        let i = match reel {
            ReelId::Tendon(i) if i < NT => i as usize,
            ReelId::Main => nt,
            ReelId::Locking(i) if i < NL => nt + 1 + i as usize,
            _ => return Err(HwError::NoSuchDevice),
        };
        Ok(i)
    }

    fn ch(channel: Channel) -> usize {
        match channel {
            Channel::Main => 0,
            Channel::Locking => 1,
        }
    }

    /// Let `dt` seconds pass: reels move at duty times vmax when enabled,
    /// pressures take their set points (or 0 when vented).
    pub fn advance(&mut self, dt: f32) {
        for i in 0..self.reels {
            if self.enabled[i] {
                self.pos[i] += self.duty[i] * self.motor_sign[i] * self.vmax * dt;
            } else {
                // Coasting: the load moves it.
                self.pos[i] += self.backdrive[i] * dt;
            }
            if let Some(stop) = self.stop_below[i] {
                self.pos[i] = self.pos[i].max(stop);
            }
        }
        if self.pressure_follows {
            for k in 0..2 {
                self.pressure[k] = match self.reg[k] {
                    Reg::Set(p) => p,
                    Reg::Vent => 0.0,
                    Reg::None => self.pressure[k],
                };
            }
        }
    }
}

impl Hardware for Plant {
    fn read_encoder(&mut self, reel: ReelId) -> Result<i32, HwError> {
        let i = self.idx(reel)?;
        if self.encoder_fail[i] {
            return Err(HwError::Device);
        }
        Ok((self.pos[i] * self.encoder_sign[i] * self.counts_per_m).round() as i32)
    }
    fn drive_motor(&mut self, reel: ReelId, duty: f32) -> Result<(), HwError> {
        let i = self.idx(reel)?;
        assert!(duty.is_finite() && (-1.0..=1.0).contains(&duty), "duty {duty}");
        self.duty[i] = duty;
        self.enabled[i] = true;
        Ok(())
    }
    fn disable_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        let i = self.idx(reel)?;
        self.duty[i] = 0.0;
        self.enabled[i] = false;
        self.disables[i] += 1;
        Ok(())
    }
    fn brake_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        let i = self.idx(reel)?;
        self.duty[i] = 0.0;
        // Braked: enabled, held (no back-driving).
        self.enabled[i] = true;
        self.brakes[i] += 1;
        Ok(())
    }
    fn home_switch(&mut self, reel: ReelId) -> Option<bool> {
        let i = self.idx(reel).ok()?;
        self.switch_below[i].map(|at| self.pos[i] <= at)
    }
    fn load_params(&mut self, buf: &mut [u8]) -> Result<usize, HwError> {
        let s = self.storage.as_ref().ok_or(HwError::NoSuchDevice)?;
        let n = s.len().min(buf.len());
        buf[..n].copy_from_slice(&s[..n]);
        Ok(n)
    }
    fn store_params(&mut self, bytes: &[u8]) -> Result<(), HwError> {
        if self.storage_fails {
            return Err(HwError::Device);
        }
        self.storage = Some(bytes.to_vec());
        Ok(())
    }
    fn read_pressure(&mut self, channel: Channel) -> Result<f32, HwError> {
        let k = Self::ch(channel);
        match self.reading[k] {
            Some(r) => r,
            None => Ok(self.pressure[k]),
        }
    }
    fn set_pressure(&mut self, channel: Channel, pa: f32) -> Result<(), HwError> {
        let k = Self::ch(channel);
        assert!(pa.is_finite() && pa >= 0.0, "pressure set point {pa}");
        self.reg[k] = Reg::Set(pa);
        self.max_commanded[k] = self.max_commanded[k].max(pa);
        Ok(())
    }
    fn vent(&mut self, channel: Channel) -> Result<(), HwError> {
        self.reg[Self::ch(channel)] = Reg::Vent;
        Ok(())
    }
}

/// The core, the plant, the clock and the frames seen.
pub struct Rigged {
    /// The core.
    pub fw: Firmware,
    /// The robot.
    pub hw: Plant,
    /// The clock.
    pub clock: MockClock,
    /// The host's next sequence number.
    pub seq: u32,
    /// Every device frame, in order.
    pub seen: Vec<Frame<DeviceMsg>>,
}

impl Rigged {
    /// A core with the test board and limits, at t = 0, one step taken.
    pub fn new() -> Rigged {
        Rigged::with_board(board())
    }

    /// A core on `board` with the test limits, at t = 0, one step taken.
    pub fn with_board(board: BoardConfig) -> Rigged {
        let fw = Firmware::new(board, hard_limits()).expect("valid test config");
        let mut r = Rigged { fw, hw: Plant::new(board.reels()), clock: MockClock::default(), seq: 1, seen: Vec::new() };
        r.step();
        r
    }

    /// Send `msg` with the next sequence number; its answers.
    pub fn send(&mut self, msg: HostMsg) -> Vec<DeviceMsg> {
        let seq = self.seq;
        self.seq += 1;
        self.send_seq(seq, msg)
    }

    /// Send `msg` with sequence number `seq`.
    pub fn send_seq(&mut self, seq: u32, msg: HostMsg) -> Vec<DeviceMsg> {
        let out = self.fw.handle(Frame { seq, msg }, self.clock.now_us());
        self.seen.extend(out.iter().cloned());
        out.into_iter().map(|f| f.msg).collect()
    }

    /// One 1 ms control step (the plant moves first).
    pub fn step(&mut self) -> Vec<DeviceMsg> {
        let out = self.fw.step(&mut self.hw, self.clock.now_us());
        self.seen.extend(out.iter().cloned());
        self.clock.us += 1000;
        self.hw.advance(1e-3);
        out.into_iter().map(|f| f.msg).collect()
    }

    /// `n` steps; every frame they produced.
    pub fn steps(&mut self, n: usize) -> Vec<DeviceMsg> {
        (0..n).flat_map(|_| self.step()).collect()
    }

    /// `n` steps with a `Heartbeat` every 50 ms (a live host); every
    /// frame the steps produced.
    pub fn live(&mut self, n: usize) -> Vec<DeviceMsg> {
        let mut out = Vec::new();
        for i in 0..n {
            if i % 50 == 49 {
                let a = self.send(HostMsg::Heartbeat);
                assert!(is_ack(&a), "{a:?}");
            }
            out.extend(self.step());
        }
        out
    }

    /// `Hello` and `Configure` with the hard limits, both acknowledged.
    pub fn session(&mut self) {
        let a = self.send(hello());
        assert!(matches!(a.as_slice(), [DeviceMsg::HelloAck(_), DeviceMsg::Ack { .. }]), "{a:?}");
        let a = self.send(HostMsg::Configure(hard_limits()));
        assert!(is_ack(&a), "{a:?}");
    }
}

/// A good `Hello`.
pub fn hello() -> HostMsg {
    // A new session each time, as a host draws one per handshake.
    static SESSION: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(1);
    let session = SESSION.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session }
}

/// Targets of the test robot.
pub fn targets(tendons: [f32; 2], main: f32, locking: [f32; 2], main_pa: f32, locking_pa: f32, grow: bool) -> Targets {
    Targets {
        tendons_m: heapless::Vec::from_slice(&tendons).unwrap(),
        main_reel_m: main,
        locking_reels_m: heapless::Vec::from_slice(&locking).unwrap(),
        main_pressure_pa: main_pa,
        locking_pressure_pa: locking_pa,
        grow,
    }
}

/// Whether the answers are exactly one `Ack`.
pub fn is_ack(a: &[DeviceMsg]) -> bool {
    matches!(a, [DeviceMsg::Ack { .. }])
}

/// The reason of a single `Nack`.
pub fn nack(a: &[DeviceMsg]) -> Option<vine_protocol::NackReason> {
    match a {
        [DeviceMsg::Nack { reason, .. }] => Some(*reason),
        _ => None,
    }
}
