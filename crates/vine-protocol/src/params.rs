//! Device parameters: the calibration and tuning a device keeps in its
//! persistent storage (flash on a board, a file for the simulated device),
//! read and written by number over the link (`GetParam`, `SetParam`,
//! `SaveParams`), and the reel layout that names them.
//!
//! A parameter is a [`ParamKey`]: one of a reel's ([`ReelParam`], for
//! each fitted reel) or one of the device's ([`DeviceParam`]). Its wire id
//! ([`ParamKey::id`]) is stable: `0x0100 | reel << 4 | param` for a reel's,
//! the parameter's number for the device's. Every value is an `f32` in the
//! parameter's [`Unit`] (SI), within its [`ParamKey::range`]; a device
//! refuses a value outside it (`BadParam`), and the device's limit
//! parameters can only tighten its compiled-in hard limits.
//!
//! ```
//! use vine_protocol::Layout;
//! use vine_protocol::params::{DeviceParam, ParamKey, ReelParam};
//!
//! let layout = Layout::PLANAR;
//! let kp = ParamKey::Reel { reel: layout.main() as u8, param: ReelParam::Kp };
//! assert_eq!(ParamKey::from_id(kp.id()), Some(kp));
//! assert_eq!(layout.param_name(kp).as_deref(), Some("main.kp"));
//! assert_eq!(layout.parse_param("main.kp"), Some(kp));
//! let p = ParamKey::Device(DeviceParam::PressureTrackingError);
//! assert_eq!(layout.param_name(p).as_deref(), Some("pressure_tracking_error"));
//! ```

use heapless::String;

use crate::layout::Layout;
use crate::msg::MAX_REELS;

/// The version of the parameter table; a stored set of another version is
/// not loaded (the device starts on its defaults and says so).
pub const PARAMS_VERSION: u16 = 1;

impl Layout {
    /// A parameter's name: "main.kp" for a reel's, the device parameter's
    /// own name otherwise; `None` for a reel the layout does not have.
    pub fn param_name(self, key: ParamKey) -> Option<String<40>> {
        let mut s = String::new();
        match key {
            ParamKey::Reel { reel, param } => {
                s.push_str(self.name(reel as usize)?).ok()?;
                s.push('.').ok()?;
                s.push_str(param.name()).ok()?;
            }
            ParamKey::Device(p) => s.push_str(p.name()).ok()?,
        }
        Some(s)
    }

    /// The parameter called `name` ([`Layout::param_name`]'s inverse).
    pub fn parse_param(self, name: &str) -> Option<ParamKey> {
        if let Some(p) = DeviceParam::ALL.iter().copied().find(|p| p.name() == name) {
            return Some(ParamKey::Device(p));
        }
        match name.split_once('.') {
            Some((reel, field)) => {
                let reel = self.index(reel)? as u8;
                let param = ReelParam::ALL.iter().copied().find(|p| p.name() == field)?;
                Some(ParamKey::Reel { reel, param })
            }
            None => None,
        }
    }

    /// Every parameter of this layout, device parameters first, then each
    /// reel's in reel order.
    pub fn params(self) -> impl Iterator<Item = ParamKey> {
        let reels = if self.is_valid() { self.reels() } else { 0 };
        DeviceParam::ALL.iter().map(|&p| ParamKey::Device(p)).chain(
            (0..reels).flat_map(|r| ReelParam::ALL.iter().map(move |&param| ParamKey::Reel { reel: r as u8, param })),
        )
    }
}

/// The unit of a parameter's value (all SI).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unit {
    /// Encoder counts per metre.
    CountsPerM,
    /// A sign: +1 or -1.
    Sign,
    /// A choice by number ([`ReelParam::StopMode`]: 0 coast, 1 brake).
    Choice,
    /// Motor duty per metre of position error.
    DutyPerM,
    /// Motor duty per metre-second of integrated error.
    DutyPerMS,
    /// Motor duty per metre per second of set-point rate.
    DutyPerMPerS,
    /// A motor duty, 0 to 1.
    Duty,
    /// Metres.
    M,
    /// Metres per second.
    MPerS,
    /// Pascals (gauge).
    Pa,
    /// Seconds.
    S,
}

/// One of a reel's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ReelParam {
    /// Encoder counts per metre of tendon displacement or payout (> 0).
    CountsPerM,
    /// Sign from counts to position (-1 when counts fall as the reel pays
    /// out).
    EncoderSign,
    /// Sign from the loop's duty to the motor's (-1 when a positive duty
    /// winds the position down: a motor wired the other way).
    MotorSign,
    /// Proportional gain of the position loop.
    Kp,
    /// Integral gain.
    Ki,
    /// Feed-forward of the set point's rate.
    Kff,
    /// Largest duty commanded.
    MaxDuty,
    /// What the motor does when it is not driven (idle, fault, after a
    /// goodbye): 0 coast (the H-bridge's outputs off; the load may back-drive
    /// it), 1 brake (both motor leads shorted, where the H-bridge can).
    StopMode,
}

impl ReelParam {
    /// Every reel parameter, in id order.
    pub const ALL: [ReelParam; 8] = [
        ReelParam::CountsPerM,
        ReelParam::EncoderSign,
        ReelParam::MotorSign,
        ReelParam::Kp,
        ReelParam::Ki,
        ReelParam::Kff,
        ReelParam::MaxDuty,
        ReelParam::StopMode,
    ];

    /// Its name after the reel's ("main.kp").
    pub const fn name(self) -> &'static str {
        match self {
            ReelParam::CountsPerM => "counts_per_m",
            ReelParam::EncoderSign => "encoder_sign",
            ReelParam::MotorSign => "motor_sign",
            ReelParam::Kp => "kp",
            ReelParam::Ki => "ki",
            ReelParam::Kff => "kff",
            ReelParam::MaxDuty => "max_duty",
            ReelParam::StopMode => "stop_mode",
        }
    }
}

/// One of the device's own parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DeviceParam {
    /// A pressure further than this from its set point ...
    PressureTrackingError,
    /// ... for longer than this latches `PRESSURE_TRACKING` (s).
    PressureTrackingTime,
    /// How fast a reel seeks its home (m/s).
    HomingRate,
    /// The farthest a seek goes before it gives up with `HOMING` (m).
    HomingTravel,
    /// A seeking reel that moves less than a millimetre in this long has
    /// found its stop (s).
    HomingStallTime,
    /// The largest jog of an unhomed reel (m).
    UnhomedJogMax,
    /// The largest duty a seeking reel is driven with.
    HomingMaxDuty,
    /// A driven reel further than this from its set point latches
    /// `TRACKING` (m).
    TrackingErrorMax,
    /// Ceiling of the main pressure (Pa): tightens the hard limit.
    MainPressureMax,
    /// Ceiling of the locking pressure (Pa).
    LockingPressureMax,
    /// Ceiling of the main reel's travel (m).
    MainReelMax,
    /// Ceiling of a locking reel's travel (m).
    LockingReelMax,
    /// Floor of a tendon's displacement (m, <= 0).
    TendonMin,
}

impl DeviceParam {
    /// Every device parameter, in id order.
    pub const ALL: [DeviceParam; 13] = [
        DeviceParam::PressureTrackingError,
        DeviceParam::PressureTrackingTime,
        DeviceParam::HomingRate,
        DeviceParam::HomingTravel,
        DeviceParam::HomingStallTime,
        DeviceParam::UnhomedJogMax,
        DeviceParam::HomingMaxDuty,
        DeviceParam::TrackingErrorMax,
        DeviceParam::MainPressureMax,
        DeviceParam::LockingPressureMax,
        DeviceParam::MainReelMax,
        DeviceParam::LockingReelMax,
        DeviceParam::TendonMin,
    ];

    /// Its name.
    pub const fn name(self) -> &'static str {
        match self {
            DeviceParam::PressureTrackingError => "pressure_tracking_error",
            DeviceParam::PressureTrackingTime => "pressure_tracking_time",
            DeviceParam::HomingRate => "homing_rate",
            DeviceParam::HomingTravel => "homing_travel",
            DeviceParam::HomingStallTime => "homing_stall_time",
            DeviceParam::UnhomedJogMax => "unhomed_jog_max",
            DeviceParam::HomingMaxDuty => "homing_max_duty",
            DeviceParam::TrackingErrorMax => "tracking_error_max",
            DeviceParam::MainPressureMax => "limit.main_pressure_max",
            DeviceParam::LockingPressureMax => "limit.locking_pressure_max",
            DeviceParam::MainReelMax => "limit.main_reel_max",
            DeviceParam::LockingReelMax => "limit.locking_reel_max",
            DeviceParam::TendonMin => "limit.tendon_min",
        }
    }
}

/// A parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ParamKey {
    /// One of reel `reel`'s (flat index).
    Reel {
        /// The reel.
        reel: u8,
        /// Which.
        param: ReelParam,
    },
    /// One of the device's.
    Device(DeviceParam),
}

impl ParamKey {
    /// The wire id.
    pub const fn id(self) -> u16 {
        match self {
            ParamKey::Reel { reel, param } => 0x0100 | (reel as u16) << 4 | param as u16,
            ParamKey::Device(p) => p as u16,
        }
    }

    /// The parameter of a wire id (the reel may still be one a device does
    /// not have).
    pub fn from_id(id: u16) -> Option<ParamKey> {
        if id & 0xff00 == 0x0100 {
            let reel = ((id >> 4) & 0xf) as u8;
            let param = *ReelParam::ALL.get((id & 0xf) as usize)?;
            (usize::from(reel) < MAX_REELS).then_some(ParamKey::Reel { reel, param })
        } else {
            DeviceParam::ALL.get(usize::from(id)).copied().map(ParamKey::Device)
        }
    }

    /// The unit of its value.
    pub const fn unit(self) -> Unit {
        match self {
            ParamKey::Reel { param, .. } => match param {
                ReelParam::CountsPerM => Unit::CountsPerM,
                ReelParam::EncoderSign | ReelParam::MotorSign => Unit::Sign,
                ReelParam::Kp => Unit::DutyPerM,
                ReelParam::Ki => Unit::DutyPerMS,
                ReelParam::Kff => Unit::DutyPerMPerS,
                ReelParam::MaxDuty => Unit::Duty,
                ReelParam::StopMode => Unit::Choice,
            },
            ParamKey::Device(p) => match p {
                DeviceParam::PressureTrackingError | DeviceParam::MainPressureMax | DeviceParam::LockingPressureMax => {
                    Unit::Pa
                }
                DeviceParam::PressureTrackingTime | DeviceParam::HomingStallTime => Unit::S,
                DeviceParam::HomingRate => Unit::MPerS,
                DeviceParam::HomingMaxDuty => Unit::Duty,
                DeviceParam::HomingTravel
                | DeviceParam::TrackingErrorMax
                | DeviceParam::UnhomedJogMax
                | DeviceParam::MainReelMax
                | DeviceParam::LockingReelMax
                | DeviceParam::TendonMin => Unit::M,
            },
        }
    }

    /// The values a device takes, inclusive (the device may tighten a limit
    /// parameter further: it never exceeds the hard limit).
    pub const fn range(self) -> (f32, f32) {
        match self {
            ParamKey::Reel { param, .. } => match param {
                ReelParam::CountsPerM => (1.0, 1e9),
                ReelParam::EncoderSign | ReelParam::MotorSign => (-1.0, 1.0),
                ReelParam::Kp | ReelParam::Ki => (0.0, 1e6),
                ReelParam::Kff => (0.0, 1e4),
                ReelParam::MaxDuty => (0.0, 1.0),
                ReelParam::StopMode => (0.0, 1.0),
            },
            ParamKey::Device(p) => match p {
                DeviceParam::PressureTrackingError => (500.0, 100e3),
                DeviceParam::PressureTrackingTime => (0.05, 60.0),
                DeviceParam::HomingRate => (1e-4, 0.1),
                DeviceParam::HomingTravel => (1e-3, 10.0),
                DeviceParam::HomingStallTime => (0.02, 5.0),
                DeviceParam::UnhomedJogMax => (0.0, 0.1),
                DeviceParam::HomingMaxDuty => (0.01, 1.0),
                DeviceParam::TrackingErrorMax => (1e-4, 1.0),
                DeviceParam::MainPressureMax | DeviceParam::LockingPressureMax => (0.0, 10e6),
                DeviceParam::MainReelMax | DeviceParam::LockingReelMax => (0.0, 100.0),
                DeviceParam::TendonMin => (-100.0, 0.0),
            },
        }
    }

    /// Whether `value` is one the parameter takes: finite, within its
    /// range, and a whole choice or sign where it is one.
    pub fn accepts(self, value: f32) -> bool {
        let (lo, hi) = self.range();
        let whole = match self.unit() {
            Unit::Sign => value == 1.0 || value == -1.0,
            Unit::Choice => value == 0.0 || value == 1.0,
            _ => true,
        };
        value.is_finite() && value >= lo && value <= hi && whole
    }

    /// Whether it is part of a reel's calibration, so that changing it
    /// takes the reel's position reference away (its counts mean something
    /// else afterwards).
    pub const fn calibrates(self) -> bool {
        matches!(self, ParamKey::Reel { param: ReelParam::CountsPerM | ReelParam::EncoderSign, .. })
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn every_parameter_has_one_id_and_one_name() {
        for layout in [Layout::PLANAR, Layout { tendons: 3, locking: 3 }, Layout { tendons: 4, locking: 4 }] {
            let keys: std::vec::Vec<ParamKey> = layout.params().collect();
            assert_eq!(keys.len(), DeviceParam::ALL.len() + layout.reels() * ReelParam::ALL.len());
            let ids: std::collections::BTreeSet<u16> = keys.iter().map(|k| k.id()).collect();
            assert_eq!(ids.len(), keys.len(), "ids collide");
            for k in keys {
                assert_eq!(ParamKey::from_id(k.id()), Some(k));
                let name = layout.param_name(k).unwrap();
                assert_eq!(layout.parse_param(&name), Some(k), "{name}");
                let (lo, hi) = k.range();
                assert!(lo <= hi && lo.is_finite() && hi.is_finite());
            }
        }
        assert_eq!(ParamKey::from_id(0x0100 | 0xf), None);
        assert_eq!(ParamKey::from_id(0x00ff), None);
        assert_eq!(Layout::PLANAR.parse_param("tendon-c.kp"), None, "a reel the layout lacks");
    }

    #[test]
    fn values_outside_a_range_or_choice_are_refused() {
        let sign = ParamKey::Reel { reel: 0, param: ReelParam::MotorSign };
        assert!(sign.accepts(-1.0) && sign.accepts(1.0) && !sign.accepts(0.0) && !sign.accepts(0.5));
        let mode = ParamKey::Reel { reel: 0, param: ReelParam::StopMode };
        assert!(mode.accepts(0.0) && mode.accepts(1.0) && !mode.accepts(2.0));
        let err = ParamKey::Device(DeviceParam::PressureTrackingError);
        assert!(err.accepts(5e3) && !err.accepts(f32::NAN) && !err.accepts(1e6) && !err.accepts(-1.0));
    }
}
