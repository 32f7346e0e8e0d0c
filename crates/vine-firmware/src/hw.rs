//! The hardware the core drives, as traits.
//!
//! The core never touches a peripheral: it talks to one [`Hardware`]
//! value, which a board implements once (or builds from parts with
//! [`Rig`]) and a simulator implements over its plant. Motors go through
//! embedded-hal 1.0 ([`HBridge`]: a PWM channel, a direction pin and an
//! enable pin); what embedded-hal has no trait for gets a small one here:
//! [`Encoder`], [`PressureSensor`], [`PressureRegulator`] and [`Clock`].
//!
//! Units: duties are signed fractions in [-1, 1] (positive drives the
//! motor's forward direction, the direction pin high), pressures Pa (gauge),
//! time microseconds. Calibration (counts per metre, signs) is not the
//! hardware's business: it lives in [`crate::BoardConfig`] and the core
//! applies it.

use embedded_hal::digital::OutputPin;
use embedded_hal::pwm::SetDutyCycle;

/// What went wrong talking to a device. The core latches a fault for it
/// (an encoder or pressure sensor: `SENSOR`; a motor or regulator:
/// `TRACKING`) and never retries blindly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HwError {
    /// The device did not answer or reported an error.
    Device,
    /// No such reel or channel on this hardware.
    NoSuchDevice,
}

/// One reel: a tendon (0-based), the main body's reel, or a locking body's
/// reel (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReelId {
    /// Tendon reel i.
    Tendon(u8),
    /// The main body's reel.
    Main,
    /// Locking reel i.
    Locking(u8),
}

impl ReelId {
    /// The reel at flat index `i` for a robot with `tendons` tendons (the
    /// telemetry order: tendons, then the main reel, then the locking
    /// reels).
    pub fn from_index(i: usize, tendons: usize) -> ReelId {
        if i < tendons {
            ReelId::Tendon(i as u8)
        } else if i == tendons {
            ReelId::Main
        } else {
            ReelId::Locking((i - tendons - 1) as u8)
        }
    }
}

/// One pressure channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// The main body's pressure.
    Main,
    /// The locking bodies' pressure.
    Locking,
}

/// A quadrature (or other) position counter.
pub trait Encoder {
    /// The signed count since power-on (or the board's zero).
    fn count(&mut self) -> Result<i32, HwError>;
}

/// A pressure transducer.
pub trait PressureSensor {
    /// The measured gauge pressure (Pa). A value that is not finite or is
    /// outside the board's sensor range is a fault, as is an error.
    fn read_pa(&mut self) -> Result<f32, HwError>;
}

/// A proportional pressure regulator with a vent.
pub trait PressureRegulator {
    /// Regulate to this gauge pressure (Pa, finite, >= 0).
    fn set_pa(&mut self, pa: f32) -> Result<(), HwError>;
    /// Open the vent: let the channel down to ambient.
    fn vent(&mut self) -> Result<(), HwError>;
}

/// A monotonic microsecond clock (the board's timer; the simulator's time).
pub trait Clock {
    /// Microseconds since an arbitrary start, never decreasing.
    fn now_us(&self) -> u64;
}

/// One reel motor: what the core needs from a motor driver.
pub trait Motor {
    /// Enable the driver and drive at `duty` in [-1, 1] (sign is direction,
    /// positive = direction pin high).
    fn drive(&mut self, duty: f32) -> Result<(), HwError>;
    /// Duty 0 and the driver disabled (enable low): the motor coasts.
    fn disable(&mut self) -> Result<(), HwError>;
    /// Duty 0 with the driver enabled: a driver whose outputs are both
    /// low-side on at duty 0 (slow decay, as a PWM/direction driver such as
    /// the DRV8874 in PH/EN mode or a Pololu G2 is) shorts the motor, which
    /// brakes it. A driver that coasts there cannot brake: give its reels
    /// stop mode coast.
    fn brake(&mut self) -> Result<(), HwError> {
        self.drive(0.0)
    }
}

/// An H-bridge through embedded-hal 1.0: a PWM channel for the magnitude,
/// a direction pin (high = forward) and an enable pin (high = enabled).
#[derive(Debug)]
pub struct HBridge<P, D, E> {
    /// The PWM channel.
    pub pwm: P,
    /// The direction pin.
    pub dir: D,
    /// The enable pin.
    pub enable: E,
}

impl<P: SetDutyCycle, D: OutputPin, E: OutputPin> HBridge<P, D, E> {
    /// A bridge over its three signals (nothing is written until used).
    pub fn new(pwm: P, dir: D, enable: E) -> Self {
        HBridge { pwm, dir, enable }
    }
}

impl<P: SetDutyCycle, D: OutputPin, E: OutputPin> Motor for HBridge<P, D, E> {
    fn drive(&mut self, duty: f32) -> Result<(), HwError> {
        let d = if duty.is_finite() { duty.clamp(-1.0, 1.0) } else { 0.0 };
        let max = self.pwm.max_duty_cycle();
        // Rounded to the nearest PWM step; |d| <= 1 keeps it <= max.
        let steps = libm::roundf(libm::fabsf(d) * max as f32);
        let steps = if steps >= max as f32 { max } else { steps as u16 };
        let dir = if d >= 0.0 { self.dir.set_high() } else { self.dir.set_low() };
        dir.map_err(|_| HwError::Device)?;
        self.pwm.set_duty_cycle(steps).map_err(|_| HwError::Device)?;
        self.enable.set_high().map_err(|_| HwError::Device)
    }

    fn disable(&mut self) -> Result<(), HwError> {
        // Both are attempted whatever the first returns.
        let a = self.pwm.set_duty_cycle_fully_off();
        let b = self.enable.set_low();
        a.map_err(|_| HwError::Device)?;
        b.map_err(|_| HwError::Device)
    }
}

/// Everything the core drives. A board implements it once; the simulator
/// implements it over its plant. Reels are named by [`ReelId`]; the core
/// only asks for the reels its [`crate::BoardConfig`] declares.
pub trait Hardware {
    /// The raw signed count of a reel's encoder.
    fn read_encoder(&mut self, reel: ReelId) -> Result<i32, HwError>;
    /// Drive a reel's motor at `duty` in [-1, 1] (the core has applied the
    /// motor's sign from the calibration; positive = direction pin high).
    fn drive_motor(&mut self, reel: ReelId, duty: f32) -> Result<(), HwError>;
    /// Duty 0 and enable low: the motor coasts.
    fn disable_motor(&mut self, reel: ReelId) -> Result<(), HwError>;
    /// Duty 0 with the motor braked ([`Motor::brake`]); by default duty 0
    /// with the driver enabled.
    fn brake_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        self.drive_motor(reel, 0.0)
    }
    /// A reel's home switch: `Some(true)` closed, `Some(false)` open,
    /// `None` when the reel has none (homing then finds a hard stop by the
    /// reel stalling).
    fn home_switch(&mut self, reel: ReelId) -> Option<bool> {
        let _ = reel;
        None
    }
    /// Read the stored parameters into `buf` (the bytes last given to
    /// [`Hardware::store_params`]); the count read. `NoSuchDevice` when the
    /// hardware has no storage.
    fn load_params(&mut self, buf: &mut [u8]) -> Result<usize, HwError> {
        let _ = buf;
        Err(HwError::NoSuchDevice)
    }
    /// Store `bytes` as the parameters, replacing the last.
    fn store_params(&mut self, bytes: &[u8]) -> Result<(), HwError> {
        let _ = bytes;
        Err(HwError::NoSuchDevice)
    }
    /// A channel's measured pressure (Pa).
    fn read_pressure(&mut self, channel: Channel) -> Result<f32, HwError>;
    /// A channel's pressure set point (Pa).
    fn set_pressure(&mut self, channel: Channel, pa: f32) -> Result<(), HwError>;
    /// Vent a channel.
    fn vent(&mut self, channel: Channel) -> Result<(), HwError>;
}

/// One reel's motor and encoder.
#[derive(Debug)]
pub struct ReelHw<M, E> {
    /// The motor.
    pub motor: M,
    /// Its encoder.
    pub encoder: E,
}

/// One pressure channel's sensor and regulator.
#[derive(Debug)]
pub struct PressureHw<S, R> {
    /// The transducer.
    pub sensor: S,
    /// The regulator.
    pub regulator: R,
}

/// [`Hardware`] from parts: `NT` tendon reels, the main reel, `NL` locking
/// reels, two pressure channels. All reels share one motor and one encoder
/// type (a board whose channels have distinct types wraps them in an enum,
/// or implements [`Hardware`] itself).
#[derive(Debug)]
pub struct Rig<M, E, S, R, const NT: usize, const NL: usize> {
    /// The tendon reels, tendon 0 first.
    pub tendons: [ReelHw<M, E>; NT],
    /// The main body's reel.
    pub main: ReelHw<M, E>,
    /// The locking reels.
    pub locking: [ReelHw<M, E>; NL],
    /// The main body's pressure.
    pub main_pressure: PressureHw<S, R>,
    /// The locking pressure.
    pub locking_pressure: PressureHw<S, R>,
}

impl<M, E, S, R, const NT: usize, const NL: usize> Rig<M, E, S, R, NT, NL> {
    fn reel(&mut self, reel: ReelId) -> Result<&mut ReelHw<M, E>, HwError> {
        match reel {
            ReelId::Tendon(i) => self.tendons.get_mut(i as usize).ok_or(HwError::NoSuchDevice),
            ReelId::Main => Ok(&mut self.main),
            ReelId::Locking(i) => self.locking.get_mut(i as usize).ok_or(HwError::NoSuchDevice),
        }
    }

    fn channel(&mut self, channel: Channel) -> &mut PressureHw<S, R> {
        match channel {
            Channel::Main => &mut self.main_pressure,
            Channel::Locking => &mut self.locking_pressure,
        }
    }
}

impl<M, E, S, R, const NT: usize, const NL: usize> Hardware for Rig<M, E, S, R, NT, NL>
where
    M: Motor,
    E: Encoder,
    S: PressureSensor,
    R: PressureRegulator,
{
    fn read_encoder(&mut self, reel: ReelId) -> Result<i32, HwError> {
        self.reel(reel)?.encoder.count()
    }
    fn drive_motor(&mut self, reel: ReelId, duty: f32) -> Result<(), HwError> {
        self.reel(reel)?.motor.drive(duty)
    }
    fn disable_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        self.reel(reel)?.motor.disable()
    }
    fn brake_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        self.reel(reel)?.motor.brake()
    }
    fn read_pressure(&mut self, channel: Channel) -> Result<f32, HwError> {
        self.channel(channel).sensor.read_pa()
    }
    fn set_pressure(&mut self, channel: Channel, pa: f32) -> Result<(), HwError> {
        self.channel(channel).regulator.set_pa(pa)
    }
    fn vent(&mut self, channel: Channel) -> Result<(), HwError> {
        self.channel(channel).regulator.vent()
    }
}
