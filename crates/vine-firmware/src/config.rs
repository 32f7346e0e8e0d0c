//! The board's description: reel calibration and gains, sensor ranges,
//! timing, tolerances. Fixed at build time (or read from flash by the
//! board); checked once by [`crate::Firmware::new`].

use vine_protocol::{Limits, MAX_LOCKING, MAX_TENDONS};

/// A direction sign.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sign {
    /// As wired.
    Positive,
    /// Reversed.
    Negative,
}

impl Sign {
    /// +1.0 or -1.0.
    pub fn factor(self) -> f32 {
        match self {
            Sign::Positive => 1.0,
            Sign::Negative => -1.0,
        }
    }
}

/// Position-loop gains of one reel: `duty = kp e + ki integral(e) + kff v`,
/// with e the set point minus the measured position (m) and v the set
/// point's rate (m/s); clamped to +/- `max_duty`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Proportional gain (duty per m).
    pub kp: f32,
    /// Integral gain (duty per m s).
    pub ki: f32,
    /// Feed-forward of the set point's rate (duty per m/s).
    pub kff: f32,
    /// Largest duty the integral term may contribute (anti-windup, 0 to 1).
    pub integral_limit: f32,
    /// Largest duty commanded (0 to 1).
    pub max_duty: f32,
}

impl Default for Gains {
    /// A stiff P loop with a little integral: full duty at 5 mm of error.
    fn default() -> Self {
        Gains { kp: 200.0, ki: 50.0, kff: 0.0, integral_limit: 0.2, max_duty: 1.0 }
    }
}

/// What a motor does when it is not driven (`Idle`, `Fault`, after a
/// goodbye, a reel without a reading).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopMode {
    /// The driver's outputs off: the load may back-drive the reel (a
    /// tendon's tension unwinds it, the main body's pressure pays it out).
    Coast,
    /// Both motor leads shorted through the driver (its outputs on at duty
    /// 0): the back-EMF resists back-driving. Only where the H-bridge does
    /// that ([`crate::hw::Motor::brake`]).
    Brake,
}

/// One reel's calibration and loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReelConfig {
    /// Encoder counts per metre of tendon displacement or payout (> 0).
    pub counts_per_m: f32,
    /// Sign from counts to position (Negative when counts fall as the reel
    /// pays out).
    pub encoder_sign: Sign,
    /// Sign from the loop's duty to the motor's (Negative when a positive
    /// duty winds the position down).
    pub motor_sign: Sign,
    /// Position-loop gains.
    pub gains: Gains,
    /// What the motor does when not driven.
    pub stop: StopMode,
}

impl Default for ReelConfig {
    /// 100 000 counts per metre, both signs as wired, [`Gains::default`],
    /// braking when not driven.
    fn default() -> Self {
        ReelConfig {
            counts_per_m: 100_000.0,
            encoder_sign: Sign::Positive,
            motor_sign: Sign::Positive,
            gains: Gains::default(),
            stop: StopMode::Brake,
        }
    }
}

/// The plausible range of a pressure transducer (Pa): a reading outside it
/// (or not finite) latches `SENSOR`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorRange {
    /// Lowest plausible reading (Pa, may be below 0 for a gauge sensor).
    pub min_pa: f32,
    /// Highest plausible reading (Pa).
    pub max_pa: f32,
}

/// The board: how many reels, their calibration, the sensors' ranges, the
/// timing and the tolerances the core works with (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoardConfig {
    /// Tendon reels fitted (at most [`MAX_TENDONS`]).
    pub tendons: u8,
    /// Locking reels fitted (at most [`MAX_LOCKING`]).
    pub locking_bodies: u8,
    /// Per tendon reel; entries past `tendons` are unused.
    pub tendon_reels: [ReelConfig; MAX_TENDONS],
    /// The main reel.
    pub main_reel: ReelConfig,
    /// Per locking reel; entries past `locking_bodies` are unused.
    pub locking_reels: [ReelConfig; MAX_LOCKING],
    /// Main pressure transducer range.
    pub main_sensor: SensorRange,
    /// Locking pressure transducer range.
    pub locking_sensor: SensorRange,
    /// Longest time step the trajectories integrate (us): a late step moves
    /// the set points no further than this allows, so a stall never turns
    /// into a jump.
    pub max_dt_us: u32,
    /// Telemetry period (us; 10 000 = 100 Hz).
    pub telemetry_period_us: u32,
    /// Watchdog: longest time without a valid host frame once armed (us).
    pub watchdog_timeout_us: u32,
    /// A reel is at its target when within this (m).
    pub position_tolerance_m: f32,
    /// A pressure is at its set point when within this (Pa).
    pub pressure_tolerance_pa: f32,
    /// How far below the growth threshold a fault brings the main pressure
    /// (Pa, > 0: strictly below).
    pub threshold_margin_pa: f32,
    /// A measured pressure more than this above its cap latches
    /// `OVERPRESSURE` (Pa, >= 0; regulator overshoot allowance).
    pub overpressure_margin_pa: f32,
    /// A measured reel more than this outside its travel latches `TRAVEL`,
    /// a tendon more than this past its side-arc limit `SIDE_ARC` (m).
    pub travel_margin_m: f32,
    /// A reel further than this from its set point while driven latches
    /// `TRACKING` (m).
    pub tracking_error_max_m: f32,
    /// A pressure further than this from its set point ...
    pub pressure_tracking_error_pa: f32,
    /// ... for longer than this latches `PRESSURE_TRACKING` (us).
    pub pressure_tracking_time_us: u32,
    /// How fast a reel seeks its home (m/s).
    pub homing_rate_m_s: f32,
    /// The farthest a seek goes before `HOMING` (m).
    pub homing_travel_m: f32,
    /// A seeking reel that moves less than [`HOMING_STILL_M`] in this long
    /// has found its stop (us).
    pub homing_stall_us: u32,
    /// The largest duty a seeking reel is driven with (it pushes against
    /// its stop with no more).
    pub homing_max_duty: f32,
    /// The largest jog of a reel without a position reference (m).
    pub unhomed_jog_max_m: f32,
    /// Whether the reels have their reference at start: true for a
    /// simulated plant, which starts at every reel's zero; false for a board
    /// with incremental encoders, which count from wherever the reels are
    /// at power-up.
    pub homed_at_start: bool,
    /// The control step's period (us; 1000 = 1 kHz): a step more than half
    /// a period late is counted in `Stats::late_steps`.
    pub step_period_us: u32,
    /// Whether the motor drivers can coast (an enable pin the board drives);
    /// a board whose enables are strapped on always brakes at duty 0, and
    /// refuses stop mode coast.
    pub can_coast: bool,
    /// Firmware name and version for the handshake (cut to 24 bytes).
    pub firmware: &'static str,
}

/// A seeking reel has stalled when it moves less than this (m) in the
/// homing stall time.
pub const HOMING_STILL_M: f32 = 0.5e-3;

impl BoardConfig {
    /// A board of `tendons` tendon reels and `locking_bodies` locking reels,
    /// every reel [`ReelConfig::default`], sensors 0-500 kPa (with -5 kPa of
    /// zero drift allowed), 100 Hz telemetry, a 100 ms watchdog, 10 ms
    /// longest step, 1 mm and 500 Pa tolerances, 1 kPa below the threshold
    /// in a fault, 2 kPa of overshoot, 5 mm of travel margin, 20 mm of
    /// tracking error; a pressure 5 kPa off its set point for 2 s latches
    /// `PRESSURE_TRACKING`; homing at 5 mm/s over at most 2 m, a stall of
    /// 0.3 s, at most 0.3 duty; unhomed jogs of at most 20 mm; reels not
    /// homed at start; a 1 kHz step; drivers that can coast.
    pub fn new(tendons: u8, locking_bodies: u8) -> Self {
        let sensor = SensorRange { min_pa: -5_000.0, max_pa: 500_000.0 };
        BoardConfig {
            tendons,
            locking_bodies,
            tendon_reels: [ReelConfig::default(); MAX_TENDONS],
            main_reel: ReelConfig::default(),
            locking_reels: [ReelConfig::default(); MAX_LOCKING],
            main_sensor: sensor,
            locking_sensor: sensor,
            max_dt_us: 10_000,
            telemetry_period_us: 10_000,
            watchdog_timeout_us: 100_000,
            position_tolerance_m: 1e-3,
            pressure_tolerance_pa: 500.0,
            threshold_margin_pa: 1_000.0,
            overpressure_margin_pa: 2_000.0,
            travel_margin_m: 5e-3,
            tracking_error_max_m: 20e-3,
            pressure_tracking_error_pa: 5_000.0,
            pressure_tracking_time_us: 2_000_000,
            homing_rate_m_s: 5e-3,
            homing_travel_m: 2.0,
            homing_stall_us: 300_000,
            homing_max_duty: 0.3,
            unhomed_jog_max_m: 20e-3,
            homed_at_start: false,
            step_period_us: 1_000,
            can_coast: true,
            firmware: concat!("vine-fw ", env!("CARGO_PKG_VERSION")),
        }
    }

    /// Reels fitted: tendons, the main reel, locking reels.
    pub fn reels(&self) -> usize {
        self.tendons as usize + 1 + self.locking_bodies as usize
    }

    /// The calibration of the reel at flat index `i` (telemetry order).
    pub fn reel(&self, i: usize) -> &ReelConfig {
        let nt = self.tendons as usize;
        if i < nt {
            &self.tendon_reels[i.min(MAX_TENDONS - 1)]
        } else if i == nt {
            &self.main_reel
        } else {
            &self.locking_reels[(i - nt - 1).min(MAX_LOCKING - 1)]
        }
    }

    /// The calibration of the reel at flat index `i`, to change it.
    pub fn reel_mut(&mut self, i: usize) -> &mut ReelConfig {
        let nt = self.tendons as usize;
        if i < nt {
            &mut self.tendon_reels[i.min(MAX_TENDONS - 1)]
        } else if i == nt {
            &mut self.main_reel
        } else {
            &mut self.locking_reels[(i - nt - 1).min(MAX_LOCKING - 1)]
        }
    }

    /// The reels' layout.
    pub fn layout(&self) -> vine_protocol::Layout {
        vine_protocol::Layout { tendons: self.tendons, locking: self.locking_bodies }
    }
}

/// Why [`crate::Firmware::new`] refused a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConfigError {
    /// More tendons or locking bodies than the protocol carries, or hard
    /// limits for another count than the board's.
    Counts,
    /// A reel's calibration or gains: counts per metre not finite and > 0,
    /// a gain not finite and >= 0, a duty limit outside [0, 1].
    Reel,
    /// A sensor range that is not finite or empty.
    Sensor,
    /// A period, timeout or tolerance that is zero, negative or not finite.
    Timing,
    /// Hard limits that are not finite or make no sense (see
    /// [`crate::safety::check_limits`]).
    Limits,
}

fn gains_ok(g: &Gains) -> bool {
    let nonneg = |x: f32| x.is_finite() && x >= 0.0;
    nonneg(g.kp)
        && nonneg(g.ki)
        && nonneg(g.kff)
        && nonneg(g.integral_limit)
        && g.integral_limit <= 1.0
        && nonneg(g.max_duty)
        && g.max_duty <= 1.0
}

impl BoardConfig {
    /// Check the board against the hard limits it will enforce.
    pub fn check(&self, hard: &Limits) -> Result<(), ConfigError> {
        let (nt, nl) = (self.tendons as usize, self.locking_bodies as usize);
        if nt > MAX_TENDONS
            || nl > MAX_LOCKING
            || hard.tendons != self.tendons
            || hard.locking_bodies != self.locking_bodies
        {
            return Err(ConfigError::Counts);
        }
        for i in 0..self.reels() {
            let r = self.reel(i);
            let counts_ok = r.counts_per_m.is_finite() && r.counts_per_m > 0.0;
            if !counts_ok || !gains_ok(&r.gains) {
                return Err(ConfigError::Reel);
            }
        }
        for s in [&self.main_sensor, &self.locking_sensor] {
            if !(s.min_pa.is_finite() && s.max_pa.is_finite() && s.min_pa < s.max_pa) {
                return Err(ConfigError::Sensor);
            }
        }
        let pos = |x: f32| x.is_finite() && x > 0.0;
        if self.max_dt_us == 0
            || self.telemetry_period_us == 0
            || self.watchdog_timeout_us == 0
            || !pos(self.position_tolerance_m)
            || !pos(self.pressure_tolerance_pa)
            || !pos(self.threshold_margin_pa)
            || !(self.overpressure_margin_pa.is_finite() && self.overpressure_margin_pa >= 0.0)
            || !pos(self.travel_margin_m)
            || !pos(self.tracking_error_max_m)
            || !pos(self.pressure_tracking_error_pa)
            || self.pressure_tracking_time_us == 0
            || !pos(self.homing_rate_m_s)
            || !pos(self.homing_travel_m)
            || self.homing_stall_us == 0
            || !(pos(self.homing_max_duty) && self.homing_max_duty <= 1.0)
            || !(self.unhomed_jog_max_m.is_finite() && self.unhomed_jog_max_m >= 0.0)
            || self.step_period_us == 0
        {
            return Err(ConfigError::Timing);
        }
        crate::safety::check_limits(hard).map_err(|_| ConfigError::Limits)
    }
}
