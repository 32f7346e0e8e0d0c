//! The Pico as the core's [`Hardware`]: five H-bridge reels with PIO
//! encoders, two ADC transducers, two PWM-commanded regulators with vent
//! valves.
//!
//! The core's [`vine_firmware::Rig`] needs one encoder type for every reel
//! and a sensor that owns its input; here the encoders are five state
//! machine types and both transducers share the one ADC, so [`PicoBoard`]
//! implements [`Hardware`] itself (as `Rig`'s docs allow), dispatching on
//! [`ReelId`] the way `Rig` does. The motors still go through the core's
//! [`HBridge`].

use core::convert::Infallible;

use embassy_rp::adc::{self, Adc, Blocking};
use embassy_rp::flash::{self, Flash};
use embassy_rp::gpio::Output;
use embassy_rp::peripherals::{FLASH, PIO0, PIO1};
use embassy_rp::pwm::PwmOutput;
use embassy_rp::watchdog::Watchdog;
use embassy_time::Duration;
use embedded_hal::digital::{ErrorType, OutputPin};
use embedded_hal::pwm::SetDutyCycle;
use vine_board_rp2040_pico::calib;
use vine_board_rp2040_pico::map::{REELS, channel_index, reel_index};
use vine_board_rp2040_pico::params::{self, Header};
use vine_firmware::{Channel, Encoder, HBridge, Hardware, HwError, Motor, PressureRegulator, ReelId};

use crate::quadrature::Quadrature;

/// The H-bridges' enable, which is not wired to the Pico: all 26 GPIOs are
/// taken (see [`crate::pins`]), so each bridge's enable (or nSLEEP) is
/// strapped on, or better, wired through the rig's hardware e-stop chain.
/// Driving it does nothing and cannot fail. With it, "disabled" on this
/// board means PWM duty 0 into an enabled bridge, which a PWM/direction
/// bridge (DRV887x in PH/EN mode, MD10C, VNH5019) answers with both
/// low-side switches on: the motor brakes. This board cannot coast; its
/// reels' stop mode is brake ([`calib::board_config`]).
#[derive(Debug, Default, Clone, Copy)]
pub struct StrappedEnable;

impl ErrorType for StrappedEnable {
    type Error = Infallible;
}

impl OutputPin for StrappedEnable {
    fn set_low(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Infallible> {
        Ok(())
    }
}

/// One reel motor: PWM for speed, a GPIO for direction.
pub type Bridge = HBridge<PwmOutput<'static>, Output<'static>, StrappedEnable>;

/// The five encoders, one field per state machine type.
pub struct Encoders {
    /// Tendon A: PIO0 SM0.
    pub tendon_a: Quadrature<'static, PIO0, 0>,
    /// Tendon B: PIO0 SM1.
    pub tendon_b: Quadrature<'static, PIO0, 1>,
    /// Main reel: PIO0 SM2.
    pub main: Quadrature<'static, PIO0, 2>,
    /// Locking A: PIO0 SM3.
    pub locking_a: Quadrature<'static, PIO0, 3>,
    /// Locking B: PIO1 SM0.
    pub locking_b: Quadrature<'static, PIO1, 0>,
}

impl Encoders {
    fn count(&mut self, index: usize) -> Result<i32, HwError> {
        match index {
            0 => self.tendon_a.count(),
            1 => self.tendon_b.count(),
            2 => self.main.count(),
            3 => self.locking_a.count(),
            4 => self.locking_b.count(),
            _ => Err(HwError::NoSuchDevice),
        }
    }
}

/// A proportional regulator commanded by a filtered PWM duty, with a vent
/// valve.
pub struct Regulator {
    /// The set point's PWM output.
    pub setpoint: PwmOutput<'static>,
    /// The vent valve (high = open).
    pub vent: Output<'static>,
}

impl PressureRegulator for Regulator {
    /// Close the vent and command `pa` ([`calib::regulator_steps`]: clamped
    /// to the regulator's range; the core never asks for more than its
    /// caps, which are below it).
    fn set_pa(&mut self, pa: f32) -> Result<(), HwError> {
        let steps = calib::regulator_steps(pa, self.setpoint.max_duty_cycle());
        self.vent.set_low();
        self.setpoint.set_duty_cycle(steps).map_err(|_| HwError::Device)
    }

    /// Set point 0 and the vent open.
    fn vent(&mut self) -> Result<(), HwError> {
        let r = self.setpoint.set_duty_cycle_fully_off();
        self.vent.set_high();
        r.map_err(|_| HwError::Device)
    }
}

/// The board.
pub struct PicoBoard {
    /// The reel motors, flat order (tendon A, tendon B, main, locking A,
    /// locking B).
    pub motors: [Bridge; REELS],
    /// The reel encoders.
    pub encoders: Encoders,
    /// The ADC both transducers share.
    pub adc: Adc<'static, Blocking>,
    /// The transducers' ADC inputs: main, locking.
    pub sensors: [adc::Channel<'static>; 2],
    /// The regulators: main, locking.
    pub regulators: [Regulator; 2],
    /// The flash, for the parameters' sector ([`params`]).
    pub flash: Flash<'static, FLASH, flash::Blocking, { params::FLASH_SIZE }>,
    /// The hardware watchdog, fed by the control loop and given longer
    /// while the flash is written (the core stalls meanwhile).
    pub watchdog: Watchdog,
}

/// The hardware watchdog's time while the parameters' sector is erased and
/// written: the W25Q16JV erases a sector in 45 ms typically, 400 ms at
/// most, and programs a page in 0.4 ms (3 ms at most), with the core
/// stalled (it runs from that flash).
pub const FLASH_WRITE_WATCHDOG: Duration = Duration::from_millis(1_000);

impl PicoBoard {
    /// Every motor off and both channels vented: the state to start in,
    /// before the core's first step.
    pub fn safe_state(&mut self) {
        for m in self.motors.iter_mut() {
            // Infallible on this board (PWM duty 0 never fails).
            let _ = m.disable();
        }
        for r in self.regulators.iter_mut() {
            let _ = r.vent();
        }
    }
}

impl Hardware for PicoBoard {
    fn read_encoder(&mut self, reel: ReelId) -> Result<i32, HwError> {
        self.encoders.count(reel_index(reel)?)
    }

    fn drive_motor(&mut self, reel: ReelId, duty: f32) -> Result<(), HwError> {
        let i = reel_index(reel)?;
        self.motors.get_mut(i).ok_or(HwError::NoSuchDevice)?.drive(duty)
    }

    /// Duty 0: on this board's strapped-on bridges that brakes (see
    /// [`StrappedEnable`]); there is no coasting.
    fn disable_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        let i = reel_index(reel)?;
        self.motors.get_mut(i).ok_or(HwError::NoSuchDevice)?.disable()
    }

    /// Duty 0 with the bridge enabled (it is always): both low sides on.
    fn brake_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        let i = reel_index(reel)?;
        self.motors.get_mut(i).ok_or(HwError::NoSuchDevice)?.brake()
    }

    // No home switches: every GPIO is taken (see [`crate::pins`]), so
    // `home_switch` is the trait's `None` and homing finds a hard stop.

    /// The bytes the parameters' sector holds: none when it is erased, a
    /// device error when its header is damaged or holds more than `buf`.
    fn load_params(&mut self, buf: &mut [u8]) -> Result<usize, HwError> {
        let mut h = [0u8; params::HEADER_SIZE];
        self.flash.blocking_read(params::OFFSET, &mut h).map_err(|_| HwError::Device)?;
        match params::header(h) {
            Header::Empty => Ok(0),
            Header::Damaged => Err(HwError::Device),
            Header::Holds(n) => {
                let dst = buf.get_mut(..n).ok_or(HwError::Device)?;
                let at = params::OFFSET + params::HEADER_SIZE as u32;
                self.flash.blocking_read(at, dst).map_err(|_| HwError::Device)?;
                Ok(n)
            }
        }
    }

    /// Erase the parameters' sector and write `bytes` behind their header.
    /// The core stalls meanwhile (up to 400 ms; the core saves only at
    /// rest), so the hardware watchdog is given [`FLASH_WRITE_WATCHDOG`];
    /// the control loop feeds it its own time again at the next step. The
    /// core reads the bytes back to check them.
    fn store_params(&mut self, bytes: &[u8]) -> Result<(), HwError> {
        let header = params::header_for(bytes.len()).ok_or(HwError::Device)?;
        let mut image = [0xffu8; params::SECTOR_SIZE];
        image[..params::HEADER_SIZE].copy_from_slice(&header);
        image[params::HEADER_SIZE..params::HEADER_SIZE + bytes.len()].copy_from_slice(bytes);
        let end = params::OFFSET + params::SECTOR_SIZE as u32;
        self.watchdog.feed(FLASH_WRITE_WATCHDOG);
        self.flash.blocking_erase(params::OFFSET, end).map_err(|_| HwError::Device)?;
        let written = params::HEADER_SIZE + bytes.len();
        self.flash.blocking_write(params::OFFSET, &image[..written]).map_err(|_| HwError::Device)
    }

    /// The mean of [`calib::ADC_SAMPLES`] conversions, in Pa. A conversion
    /// the ADC flags as an error is [`HwError::Device`]; range checks are
    /// the core's (`SENSOR`).
    fn read_pressure(&mut self, channel: Channel) -> Result<f32, HwError> {
        let ch = &mut self.sensors[channel_index(channel)];
        let mut sum = 0u32;
        for _ in 0..calib::ADC_SAMPLES {
            sum += u32::from(self.adc.blocking_read(ch).map_err(|_| HwError::Device)?);
        }
        Ok(calib::sum_to_pa(sum, calib::ADC_SAMPLES))
    }

    fn set_pressure(&mut self, channel: Channel, pa: f32) -> Result<(), HwError> {
        self.regulators[channel_index(channel)].set_pa(pa)
    }

    fn vent(&mut self, channel: Channel) -> Result<(), HwError> {
        self.regulators[channel_index(channel)].vent()
    }
}
