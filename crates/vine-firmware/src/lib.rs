//! The vine robot's firmware core: `no_std`, no allocator, no `unsafe`.
//!
//! # Architecture
//!
//! ```text
//!   bytes --(board / simulator: framing)--> Frame<HostMsg>
//!                                               |
//!                                     Firmware::handle(frame, now_us) --> Outbox (Ack / Nack / HelloAck)
//!                                               |
//!   Hardware (encoders, motors, pressure) <-- Firmware::step(hw, now_us) --> Outbox (Fault, Telemetry)
//! ```
//!
//! [`Firmware`] is one plain value. It takes already-decoded host frames
//! ([`Firmware::handle`]) and runs the control step ([`Firmware::step`],
//! meant for 1 kHz) against a [`Hardware`] (a real board, or a simulated
//! robot); it never touches a peripheral or the framing itself. Both calls
//! return an [`Outbox`], a `heapless::Vec` of at most [`OUTBOX`] device
//! frames in the order to send them, each already numbered with the
//! device's own increasing sequence number. There is no queue inside the
//! core, so nothing is ever dropped or delayed by it: the caller encodes
//! and sends (or buffers) what it gets. `handle` only changes targets; the
//! actuators follow at the next `step`, so a board calls `step` every
//! millisecond and `handle` for each frame as it arrives, with one clock
//! ([`Clock`]) for both.
//!
//! ```
//! use vine_firmware::{BoardConfig, Channel, Firmware, Hardware, HwError, ReelId};
//! use vine_protocol::{DeviceMsg, Frame, HostMsg, Limits, PROTOCOL_VERSION, SCHEMA_HASH};
//!
//! /// A robot that never moves (a real board reads its peripherals here).
//! struct Still;
//! impl Hardware for Still {
//!     fn read_encoder(&mut self, _: ReelId) -> Result<i32, HwError> { Ok(0) }
//!     fn drive_motor(&mut self, _: ReelId, _: f32) -> Result<(), HwError> { Ok(()) }
//!     fn disable_motor(&mut self, _: ReelId) -> Result<(), HwError> { Ok(()) }
//!     fn read_pressure(&mut self, _: Channel) -> Result<f32, HwError> { Ok(0.0) }
//!     fn set_pressure(&mut self, _: Channel, _: f32) -> Result<(), HwError> { Ok(()) }
//!     fn vent(&mut self, _: Channel) -> Result<(), HwError> { Ok(()) }
//! }
//!
//! let hard = Limits {
//!     tendons: 2, locking_bodies: 2, min_side_ratio: 0.5, tendon_min_m: -0.2,
//!     main_reel_max_m: 1.2, locking_reel_max_m: 1.2, tendon_rate_max_m_s: 0.02,
//!     main_rate_max_m_s: 0.05, locking_rate_max_m_s: 0.02, main_pressure_max_pa: 60e3,
//!     locking_pressure_max_pa: 34.5e3, growth_threshold_pa: 34.5e3,
//! };
//! let mut fw = Firmware::new(BoardConfig::new(2, 2), hard).unwrap();
//! let mut hw = Still;
//! let hello = Frame { seq: 1, msg: HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session: 1 } };
//! let answer = fw.handle(hello, 0);
//! assert!(matches!(answer[0].msg, DeviceMsg::HelloAck(_)));
//! let mut telemetry = 0;
//! for ms in 0..100u64 {
//!     for frame in fw.step(&mut hw, ms * 1000) {
//!         telemetry += matches!(frame.msg, DeviceMsg::Telemetry(_)) as u32;
//!     }
//! }
//! assert_eq!(telemetry, 10); // 100 Hz
//! ```
//!
//! - [`hw`]: the hardware traits. Motors through embedded-hal 1.0
//!   ([`HBridge`]: `SetDutyCycle` PWM, `OutputPin` direction and enable);
//!   [`Encoder`], [`PressureSensor`], [`PressureRegulator`], [`Clock`] of
//!   this crate; [`Hardware`] bundles every reel and both pressure channels
//!   ([`Rig`] builds one from parts).
//! - [`config`]: [`BoardConfig`], the board: reel calibration (counts per
//!   metre, encoder and motor signs) and gains, sensor ranges, timing,
//!   tolerances.
//! - [`safety`]: the limit and target rules as pure functions.
//! - [`control`]: set-point trajectories and the position loop.
//! - [`firmware`]: the session, the state machine, the step.
//!
//! # Units
//!
//! SI in `f32` everywhere, as on the wire: metres (tendon displacement,
//! reel payout), m/s, Pa (gauge), seconds inside the loops, microseconds
//! for time stamps. Reels are indexed tendons first, then the main reel,
//! then the locking reels (the telemetry order). Tendon displacements are
//! <= 0 (shortening); the main reel pays out twice the everted length and
//! a locking reel twice its body's length (docs/MODEL.md section 6), so
//! the everted length is the main reel's position / 2.
//!
//! # Session and at-most-once
//!
//! - `Hello` with another [`vine_protocol::PROTOCOL_VERSION`] is refused
//!   `BadVersion`, with another [`vine_protocol::SCHEMA_HASH`] `BadSchema`,
//!   and either ends the session in progress (nothing more is applied; the
//!   watchdog, if armed, then stops the robot). A good `Hello` answers
//!   `HelloAck` (with the hard limits) and `Ack`, starts a session whose
//!   first number is its own, drops the configuration, disarms the
//!   watchdog and stops any motion (state `Idle`, growth off).
//! - Without a session every frame is refused `NotConfigured`, except
//!   `EStop`, which is always applied.
//! - In a session a frame is applied only if its sequence number is above
//!   the last one applied; otherwise `Duplicate`, and it is never applied
//!   twice. A refused frame does not use up its number.
//! - `SetTargets` and `Jog` before `Configure` are refused `NotConfigured`.
//!   `Configure` keeps, per limit, the tighter of the host's and the hard
//!   limits given to [`Firmware::new`] ([`safety::tighten`]): the host can
//!   never loosen them. Its counts must be the board's (`BadActuator`); a
//!   value that is not finite or makes no sense is `Malformed`. While
//!   moving, a `Configure` under which the motion would be unsafe is
//!   refused `Unsafe`.
//! - Every frame applied is acknowledged `Ack`; every other gets one `Nack`
//!   with its reason, and nothing of it is applied. A frame whose CRC is
//!   good but whose bytes are not a message is refused `Malformed` by its
//!   number when it has one ([`Firmware::undecodable`]).
//! - `Goodbye` ends the session: the watchdog is disarmed, motion stops
//!   into `Idle` (a latched fault or e-stop stays); nothing moves again
//!   before the next `Hello` and `Configure`. Every host says it when done;
//!   a host that dies without it trips the watchdog.
//!
//! # State machine
//!
//! | state | reels | pressures | left by |
//! |---|---|---|---|
//! | `Idle` | not driven: each motor in its stop mode (brake or coast, [`StopMode`]), set points follow the measured positions | as targeted, main at most P_g | `SetTargets` / `Jog` -> `Running`; `Home` seek -> `Homing`; fault -> `Fault`; `EStop` -> `EStopped` |
//! | `Running` | moving toward the targets | as targeted | all reels within tolerance of their targets and pressures of their set points -> `Holding`; `Hello` / `Goodbye` -> `Idle`; fault; `EStop` |
//! | `Holding` | holding the targets | as targeted | a new target or a disturbance -> `Running`; `Hello` / `Goodbye` -> `Idle`; fault; `EStop` |
//! | `Homing` | the seeking reel driven slowly toward its stop (at most the homing duty), the others in their stop mode | as targeted, main at most P_g | its stop found -> `Idle` (homed); `Stop` / `Goodbye` / `Hello` -> `Idle` (unhomed); no stop within the homing travel -> `Fault` (`HOMING`); `EStop` |
//! | `Fault` | not driven: every motor in its stop mode, set points follow the measured positions | main below P_g (by `threshold_margin_pa`), locking kept; a channel over its cap, or a main pressure stuck above its set point, vented | `ClearFault` -> `Idle`; `EStop` -> `EStopped` |
//! | `EStopped` | every motor disabled (duty 0, enable low: coasting) | both vented | `ClearFault` -> `Idle` (pressure targets 0) |
//!
//! In `Fault` only `ClearFault`, `EStop`, `Hello`, `Goodbye`, `Heartbeat`
//! and `GetParam` are taken (others: `Faulted`); in `EStopped` only
//! `ClearFault`, `Hello`, `Goodbye`, `Heartbeat` and `GetParam` (others:
//! `EStopped`); in `Homing` only `Stop`, `EStop`, `Hello`, `Goodbye`,
//! `Heartbeat` and `GetParam` (others: `Busy`). A fault found while
//! emergency-stopped is latched but the state stays `EStopped`.
//!
//! # Position reference (homing)
//!
//! Incremental encoders count from wherever the reels are at power-up, so
//! a board starts with no reel homed (`BoardConfig::homed_at_start`; a
//! simulated plant starts at every reel's zero and is homed). An unhomed
//! reel has no travel: `SetTargets` is refused `Unhomed` until every reel
//! is homed, a jog of an unhomed reel is at most `unhomed_jog_max_m`
//! (20 mm), and no travel or side-arc check applies to it. `Home` gives a
//! reel its reference: `Here` (its position now is the given one) or
//! `Seek` (driven toward one end until a home switch closes or it stalls
//! against a hard stop, then that place is the given position). Changing a
//! reel's counts per metre or encoder sign takes its reference away.
//! Telemetry's `homed` says which reels have one.
//!
//! # Parameters
//!
//! The calibration, tuning and limit ceilings are parameters
//! ([`vine_protocol::params`]): `GetParam`, `SetParam` (only while nothing
//! moves: `Busy`; out of range or loosening a hard limit: `BadParam`) and
//! `SaveParams`, which the next step writes to the hardware's storage and
//! reads back (`Storage` when that fails). [`Firmware::load_params`] applies
//! the stored set at start, all or nothing.
//!
//! # Safety rules (no host message can override them)
//!
//! - **Targets are refused whole** (`Unsafe`, nothing applied; `Malformed`
//!   for NaN, infinities or lists of the wrong length): each reel within its
//!   travel (tendons in [tendon_min_m, 0], main and locking reels in
//!   [0, their travel]); each tendon at least -(1 - rho) L for the target's
//!   everted length L; each locking reel at most the main reel (a lock
//!   never passes the tip); pressures in [0, cap]; the main pressure at
//!   most the growth threshold P_g unless the targets have `grow`. A `Jog`
//!   is the targets plus its delta, checked the same way.
//! - **Trajectories** ([`control`]): every set point moves at most its rate
//!   limit per second toward its target, and a tendon never shortens past
//!   the side-arc limit of the *current* everted length (half the smaller
//!   of the main set point and the measured main reel): while the body
//!   grows, the tendon follows. The main reel never pays in below what
//!   the tendons and the locking reels need.
//! - **Pressure commands** never exceed the caps in force, and the main
//!   command exceeds P_g only while the targets in force have `grow` and
//!   the state is `Running` or `Holding`.
//! - **Measurements**: a pressure above its cap (plus
//!   `overpressure_margin_pa`) latches `OVERPRESSURE` and vents that
//!   channel; a reading that fails, is not finite or is outside the
//!   sensor's range latches `SENSOR` (and is never reported: telemetry
//!   keeps the last good value; a reel without a reading is not driven); a
//!   reel measured outside its travel latches `TRAVEL`, a tendon past its
//!   side-arc limit `SIDE_ARC` (both with `travel_margin_m`), a driven reel
//!   further than `tracking_error_max_m` from its set point `TRACKING`, as
//!   does a motor or regulator that refuses a command; a pressure further
//!   than `pressure_tracking_error_pa` from its set point for longer than
//!   `pressure_tracking_time_us` (a regulator stuck, a leak) latches
//!   `PRESSURE_TRACKING`, and a main pressure stuck above its set point is
//!   vented.
//! - **Faults stop the motors**: in `Fault` no motor is driven (each in its
//!   stop mode), so a motor or encoder wired backwards, which makes the
//!   loop push a reel away from its set point, stops at the fault instead
//!   of running away.
//! - **Watchdog**: armed by the first frame applied after `Hello`, fed by
//!   every fresh frame of the session (a number above every number heard
//!   since `Hello`), applied or refused: a host whose commands are refused
//!   is alive; and by up to [`vine_protocol::MAX_RESENDS`] copies of the
//!   latest frame (a host resending a command whose answer was lost), while
//!   an older number or more copies (a link replaying old bytes) prove
//!   nothing. A copy of the session's own `Hello` (same session number) is
//!   answered again without starting over; a copy of a `GetParam` is
//!   answered again (it changes nothing). No fresh frame for `watchdog_timeout_us`
//!   (100 ms): `Fault` with `WATCHDOG` (motors stopped, main pressure below
//!   P_g, locking pressure kept), latched until `ClearFault`. A `Goodbye`
//!   disarms it.
//! - **Timing** (telemetry's `stats`): the board reports each control
//!   step's duration ([`Firmware::note_step_time`]: longest and mean per
//!   telemetry period), the core counts steps more than half a period late,
//!   and the board's bad and dropped frames ([`Firmware::note_bad_frame`],
//!   [`Firmware::note_dropped_frame`]).
//! - **E-stop**: every motor disabled and both pressures vented at the next
//!   step, latched until `ClearFault`.
//!
//! Nothing panics on any input: lists are checked before they are read,
//! indices are bounded by the checked board, arithmetic on time saturates.

#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod config;
pub mod control;
pub mod firmware;
pub mod hw;
pub mod safety;

pub use config::{BoardConfig, ConfigError, Gains, HOMING_STILL_M, ReelConfig, SensorRange, Sign, StopMode};
pub use firmware::{Firmware, MAX_PARAMS, OUTBOX, Outbox, PARAMS_BLOB_MAX, ParamsLoaded, PressureCommand, SEEK_LEAD_M};
pub use hw::{
    Channel, Clock, Encoder, HBridge, Hardware, HwError, Motor, PressureHw, PressureRegulator, PressureSensor, ReelHw,
    ReelId, Rig,
};
pub use safety::Goal;
