//! The messages. Host to device: [`HostMsg`]; device to host:
//! [`DeviceMsg`]; both travel inside a [`Frame`] with a sequence number.
//!
//! Sequence numbers: the host numbers its frames 1, 2, 3, ... from its
//! `Hello` on. The device applies a frame only if its sequence number is
//! greater than the last one it applied since that `Hello`; a repeated or
//! stale frame is acknowledged as [`NackReason::Duplicate`] and never
//! applied twice. A `Hello` starts a new session (its own number is the
//! session's first).
//!
//! Units: SI everywhere (m, m/s, Pa, s, us for device time).

use heapless::Vec;
use serde::{Deserialize, Serialize};

/// The version of these definitions; a change of meaning bumps it.
pub const PROTOCOL_VERSION: u16 = 2;

/// How many times a host sends a frame again when its answer does not come
/// (every 40 ms): a device takes up to this many copies of the latest
/// frame as signs of a live host (they feed its watchdog), and no more, so a
/// link that replays a frame forever still trips it.
pub const MAX_RESENDS: u32 = 9;

/// Most tendons a robot may have.
pub const MAX_TENDONS: usize = 4;

/// Most locking bodies a robot may have.
pub const MAX_LOCKING: usize = 4;

/// Most reels: every tendon, the main body, every locking body.
pub const MAX_REELS: usize = MAX_TENDONS + 1 + MAX_LOCKING;

/// The message definitions as text: the source of [`SCHEMA_HASH`]. Edit it
/// with every change to a message type (a golden-bytes test fails until
/// it is).
pub const SCHEMA: &str = "vine-protocol 2;\
Frame{seq:u32,msg:T};\
HostMsg{Hello{version:u16,schema:u32,session:u32},Configure(Limits),SetTargets(Targets),Jog(Jog),Stop,EStop,ClearFault,Heartbeat,\
Goodbye,Home(Home),GetParam{id:u16},SetParam{id:u16,value:f32},SaveParams};\
DeviceMsg{HelloAck(HelloAck),Telemetry(Telemetry),Ack{seq:u32},Nack{seq:u32,reason:NackReason},Fault{flags:u16},\
Param{id:u16,value:f32}};\
Home{reel:u8,mode:HomeMode};HomeMode{Here{position_m:f32},Seek{toward:Toward,position_m:f32}};Toward{Negative,Positive};\
Limits{tendons:u8,locking_bodies:u8,min_side_ratio:f32,tendon_min_m:f32,main_reel_max_m:f32,locking_reel_max_m:f32,\
tendon_rate_max_m_s:f32,main_rate_max_m_s:f32,locking_rate_max_m_s:f32,main_pressure_max_pa:f32,\
locking_pressure_max_pa:f32,growth_threshold_pa:f32};\
Targets{tendons_m:Vec<f32,4>,main_reel_m:f32,locking_reels_m:Vec<f32,4>,main_pressure_pa:f32,locking_pressure_pa:f32,grow:bool};\
Jog{actuator:Actuator,delta:f32};Actuator{Tendon(u8),Main,Locking(u8),MainPressure,LockingPressure};\
HelloAck{version:u16,schema:u32,firmware:Vec<u8,24>,limits:Limits};\
Telemetry{time_us:u64,reels:Vec<Reel,9>,main_pressure_pa:f32,locking_pressure_pa:f32,state:DeviceState,faults:u16,\
last_applied:u32,homed:u16,stats:Stats};\
Stats{step_max_us:u32,step_mean_us:u32,late_steps:u32,bad_frames:u32,dropped_frames:u32};\
Reel{position_m:f32,rate_m_s:f32};DeviceState{Idle,Running,Holding,Fault,EStopped,Homing};\
NackReason{Duplicate,NotConfigured,BadVersion,BadSchema,Unsafe,Faulted,EStopped,BadActuator,Malformed,Unhomed,BadParam,\
Storage,Busy};\
Faults{WATCHDOG,OVERPRESSURE,TRAVEL,SIDE_ARC,SENSOR,TRACKING,PRESSURE_TRACKING,HOMING};\
Params 1";

/// FNV-1a (32 bit) of [`SCHEMA`]: exchanged by the handshake.
pub const SCHEMA_HASH: u32 = fnv1a(SCHEMA.as_bytes());

/// FNV-1a, 32 bit, usable in constants.
pub const fn fnv1a(bytes: &[u8]) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u32;
        h = h.wrapping_mul(0x0100_0193);
        i += 1;
    }
    h
}

/// A message with its sequence number.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame<T> {
    /// The sender's sequence number (see the module docs).
    pub seq: u32,
    /// The message.
    pub msg: T,
}

/// Host to device.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum HostMsg {
    /// Start a session: the device answers [`DeviceMsg::HelloAck`], or
    /// `Nack` with `BadVersion` / `BadSchema` when they differ from its own.
    Hello {
        /// The host's [`PROTOCOL_VERSION`].
        version: u16,
        /// The host's [`SCHEMA_HASH`].
        schema: u32,
        /// A number the host draws for this session (a new one for every
        /// handshake): a `Hello` of the session in progress is a copy (the
        /// host resent it before the answer came), answered again without
        /// starting the session over.
        session: u32,
    },
    /// The robot's limits for this session. The device keeps, for each, the
    /// tighter of these and its own hard limits; nothing moves before it.
    Configure(Limits),
    /// Set every actuator's target.
    SetTargets(Targets),
    /// Move one actuator by a delta from its current target.
    Jog(Jog),
    /// Stop every reel where it is (pressures held).
    Stop,
    /// Emergency stop: every motor disabled, both pressures vented; latched
    /// until `ClearFault`.
    EStop,
    /// Clear a latched fault or emergency stop (the device returns to idle).
    ClearFault,
    /// Nothing but proof of life for the watchdog.
    Heartbeat,
    /// End the session: the watchdog is disarmed and the device holds
    /// safely (state `Idle`: every motor in its stop mode, the main
    /// pressure below the growth threshold, the locking pressure kept). A
    /// latched fault stays latched. Every host says it when it is done.
    Goodbye,
    /// Give a reel its position reference ([`Home`]).
    Home(Home),
    /// Read a device parameter: answered [`DeviceMsg::Param`] then `Ack`
    /// (`Nack BadParam` for an id the device does not have).
    GetParam {
        /// The parameter ([`crate::params::ParamKey::id`]).
        id: u16,
    },
    /// Set a device parameter in memory (`Nack BadParam` for an unknown id
    /// or a value outside its range, `Busy` while anything moves). It lasts
    /// until the device restarts unless `SaveParams` follows.
    SetParam {
        /// The parameter.
        id: u16,
        /// Its value (the parameter's unit, SI).
        value: f32,
    },
    /// Store every parameter in the device's persistent storage (flash on a
    /// board, a file for the simulated device), read back and verified;
    /// `Nack Storage` when that fails, `Busy` while anything moves.
    SaveParams,
}

/// A reel's position reference.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Home {
    /// The reel, by flat index (tendons, main, locking reels).
    pub reel: u8,
    /// How.
    pub mode: HomeMode,
}

/// How a reel is homed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum HomeMode {
    /// The reel is where the operator says: its position now is
    /// `position_m` (m). Nothing moves.
    Here {
        /// The position now (m).
        position_m: f32,
    },
    /// Drive the reel slowly (the homing rate parameter) toward one end
    /// until it stops (a hard stop: the reel stalls; or the board's limit
    /// switch closes), then take that place as `position_m`. State
    /// `Homing` meanwhile; `Stop` or `EStop` ends it unhomed, and no stop
    /// within the homing travel parameter latches `HOMING`.
    Seek {
        /// Which end.
        toward: Toward,
        /// The position of that end (m).
        position_m: f32,
    },
}

/// A direction of travel of a reel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Toward {
    /// Toward lower positions (a tendon lengthening; the main reel winding
    /// in).
    Negative,
    /// Toward higher positions.
    Positive,
}

/// The robot's limits (SI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Tendons in use (at most [`MAX_TENDONS`]).
    pub tendons: u8,
    /// Locking bodies in use (at most [`MAX_LOCKING`]).
    pub locking_bodies: u8,
    /// rho: each side arc must stay at least rho times the everted length,
    /// so a tendon may shorten by at most (1 - rho) times that length.
    pub min_side_ratio: f32,
    /// The most a tendon may shorten, whatever the length (m, <= 0).
    pub tendon_min_m: f32,
    /// Main reel travel: payout from 0 to this (m).
    pub main_reel_max_m: f32,
    /// Locking reel travel: payout from 0 to this (m).
    pub locking_reel_max_m: f32,
    /// Fastest tendon reel (m/s).
    pub tendon_rate_max_m_s: f32,
    /// Fastest main reel (m/s).
    pub main_rate_max_m_s: f32,
    /// Fastest locking reel (m/s).
    pub locking_rate_max_m_s: f32,
    /// Highest main-body pressure (Pa).
    pub main_pressure_max_pa: f32,
    /// Highest locking pressure (Pa).
    pub locking_pressure_max_pa: f32,
    /// Growth threshold P_g (Pa): above it the main body grows, so the main
    /// pressure stays below it outside a grow step.
    pub growth_threshold_pa: f32,
}

/// Every actuator's target (SI).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Targets {
    /// Tendon displacement per tendon (m, <= 0 shortens).
    pub tendons_m: Vec<f32, MAX_TENDONS>,
    /// Main reel payout (m).
    pub main_reel_m: f32,
    /// Payout per locking reel (m).
    pub locking_reels_m: Vec<f32, MAX_LOCKING>,
    /// Main-body pressure (Pa).
    pub main_pressure_pa: f32,
    /// Locking pressure (Pa).
    pub locking_pressure_pa: f32,
    /// A grow step is active: only then may the main pressure exceed the
    /// growth threshold.
    pub grow: bool,
}

/// Move one actuator by `delta` (m, or Pa for a pressure) from its target.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Jog {
    /// Which.
    pub actuator: Actuator,
    /// How far (m or Pa).
    pub delta: f32,
}

/// One actuator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Actuator {
    /// Tendon reel i (0-based).
    Tendon(u8),
    /// The main body's reel.
    Main,
    /// Locking reel i (0-based).
    Locking(u8),
    /// The main-body pressure.
    MainPressure,
    /// The locking pressure.
    LockingPressure,
}

/// Device to host.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum DeviceMsg {
    /// The answer to a good `Hello`.
    HelloAck(HelloAck),
    /// The device's state, at a fixed rate.
    Telemetry(Telemetry),
    /// Host frame `seq` was applied.
    Ack {
        /// Its sequence number.
        seq: u32,
    },
    /// Host frame `seq` was not applied, and why.
    Nack {
        /// Its sequence number.
        seq: u32,
        /// Why.
        reason: NackReason,
    },
    /// A fault was latched (flags: [`faults`]).
    Fault {
        /// Every fault latched.
        flags: u16,
    },
    /// A parameter's value (the answer to `GetParam`, before its `Ack`).
    Param {
        /// The parameter.
        id: u16,
        /// Its value.
        value: f32,
    },
}

/// The handshake's answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HelloAck {
    /// The firmware's [`PROTOCOL_VERSION`].
    pub version: u16,
    /// The firmware's [`SCHEMA_HASH`].
    pub schema: u32,
    /// Firmware name and version (UTF-8).
    pub firmware: Vec<u8, 24>,
    /// The limits in force (the firmware's hard limits before `Configure`).
    pub limits: Limits,
}

/// The device's state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Device time (us since start).
    pub time_us: u64,
    /// Every reel: tendons first, then the main reel, then the locking
    /// reels.
    pub reels: Vec<Reel, MAX_REELS>,
    /// Measured main-body pressure (Pa).
    pub main_pressure_pa: f32,
    /// Measured locking pressure (Pa).
    pub locking_pressure_pa: f32,
    /// State machine.
    pub state: DeviceState,
    /// Faults latched ([`faults`]).
    pub faults: u16,
    /// Sequence number of the last host frame applied.
    pub last_applied: u32,
    /// Bit i set: reel i has a position reference (homed since the device
    /// started). An unhomed reel's position counts from wherever it was at
    /// power-up, so its travel limits mean nothing until it is homed.
    pub homed: u16,
    /// The control loop's timing and the link's health.
    pub stats: Stats,
}

/// Timing of the control step and counts of the link's troubles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stats {
    /// Longest control step since the last telemetry frame (us).
    pub step_max_us: u32,
    /// Mean control step since the last telemetry frame (us).
    pub step_mean_us: u32,
    /// Steps that started late (more than half a period after their due
    /// time) since the device started.
    pub late_steps: u32,
    /// Frames from the host that did not decode (CRC, COBS, shape) since
    /// the device started.
    pub bad_frames: u32,
    /// Frames the device could not send (its transmit buffer was full)
    /// since it started.
    pub dropped_frames: u32,
}

/// One reel as measured.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reel {
    /// Position (m of tendon displacement or payout).
    pub position_m: f32,
    /// Rate (m/s).
    pub rate_m_s: f32,
}

/// The device's state machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DeviceState {
    /// Not configured or nothing to do; motors off.
    Idle,
    /// Moving toward targets.
    Running,
    /// At the targets, holding them.
    Holding,
    /// A fault is latched: reels stopped, main pressure below the growth
    /// threshold, locking pressure kept.
    Fault,
    /// Emergency stop latched: motors disabled, pressures vented.
    EStopped,
    /// A reel is seeking its home ([`HomeMode::Seek`]); only `Stop`,
    /// `EStop`, `Heartbeat`, `GetParam` and `Goodbye` are taken.
    Homing,
}

/// Why a host frame was not applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum NackReason {
    /// Its sequence number was not above the last applied (repeated or
    /// stale).
    Duplicate,
    /// Motion before `Configure`.
    NotConfigured,
    /// `Hello` with another protocol version.
    BadVersion,
    /// `Hello` with another schema hash.
    BadSchema,
    /// A target outside the limits in force (nothing of it was applied).
    Unsafe,
    /// A fault is latched: only `ClearFault`, `EStop`, `Hello` and
    /// `Heartbeat` are taken.
    Faulted,
    /// Emergency-stopped: only `ClearFault`, `Hello` and `Heartbeat` are
    /// taken.
    EStopped,
    /// An actuator index the robot does not have.
    BadActuator,
    /// A frame that makes no sense (lists of the wrong length), or whose
    /// CRC is good but whose bytes are not a message (a host built from
    /// other definitions).
    Malformed,
    /// A target for a reel that has no position reference (home it first);
    /// a jog of an unhomed reel beyond the unhomed jog parameter.
    Unhomed,
    /// A parameter id the device does not have, or a value outside its
    /// range.
    BadParam,
    /// The persistent storage failed to write or to read back.
    Storage,
    /// Not while something moves (parameters, saving) or while homing.
    Busy,
}

/// Fault flags of [`Telemetry::faults`] and [`DeviceMsg::Fault`].
pub mod faults {
    /// No valid frame for the watchdog's timeout after the first command.
    pub const WATCHDOG: u16 = 1 << 0;
    /// A measured pressure above its cap.
    pub const OVERPRESSURE: u16 = 1 << 1;
    /// A reel outside its travel.
    pub const TRAVEL: u16 = 1 << 2;
    /// A tendon past the side-arc limit for the current length.
    pub const SIDE_ARC: u16 = 1 << 3;
    /// A sensor reading that is not a number or out of its range.
    pub const SENSOR: u16 = 1 << 4;
    /// A reel that does not follow its command (stalled or slipping).
    pub const TRACKING: u16 = 1 << 5;
    /// A pressure that does not follow its set point (a regulator stuck, a
    /// leak) for longer than the pressure tracking time parameter.
    pub const PRESSURE_TRACKING: u16 = 1 << 6;
    /// Homing found no stop within the homing travel.
    pub const HOMING: u16 = 1 << 7;
}
