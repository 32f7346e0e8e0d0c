//! The pin map: every GPIO the board uses, named, in one place (the same
//! table is in this crate's README.md).
//!
//! The types below *are* the map: [`Pins`] names each signal by its
//! embassy-rp pin type, and [`assign`] moves exactly those pins out of the
//! chip's peripherals. The compiler checks that each PWM pin is an output of
//! the slice it is paired with.
//!
//! | signal | GPIO | Pico pin | function |
//! |---|---|---|---|
//! | tendon A encoder A / B | GP0 / GP1 | 1 / 2 | PIO0 SM0 |
//! | tendon B encoder A / B | GP2 / GP3 | 4 / 5 | PIO0 SM1 |
//! | main reel encoder A / B | GP4 / GP5 | 6 / 7 | PIO0 SM2 |
//! | locking A encoder A / B | GP6 / GP7 | 9 / 10 | PIO0 SM3 |
//! | locking B encoder A / B | GP8 / GP9 | 11 / 12 | PIO1 SM0 |
//! | tendon A motor PWM / DIR | GP10 / GP11 | 14 / 15 | PWM5 A / GPIO out |
//! | tendon B motor PWM / DIR | GP12 / GP13 | 16 / 17 | PWM6 A / GPIO out |
//! | main reel motor PWM / DIR | GP14 / GP15 | 19 / 20 | PWM7 A / GPIO out |
//! | locking A motor PWM / DIR | GP16 / GP17 | 21 / 22 | PWM0 A / GPIO out |
//! | locking B motor PWM / DIR | GP18 / GP19 | 24 / 25 | PWM1 A / GPIO out |
//! | main regulator set point | GP20 | 26 | PWM2 A (RC-filtered) |
//! | locking regulator set point | GP21 | 27 | PWM2 B (RC-filtered) |
//! | main vent valve | GP22 | 29 | GPIO out, high = open |
//! | main pressure transducer | GP26 | 31 | ADC0 |
//! | locking pressure transducer | GP27 | 32 | ADC1 |
//! | locking vent valve | GP28 | 34 | GPIO out, high = open |
//!
//! Those are all 26 GPIOs the Pico brings out; USB uses its own pins, the
//! debug probe the SWD header. With none left, the H-bridges have no enable
//! line from the Pico (see [`crate::board::StrappedEnable`]).
//!
//! An encoder's A and B must be consecutive GPIOs, A first: the PIO
//! program samples both with one `in pins, 2`.

use embassy_rp::peripherals::FLASH;
use embassy_rp::peripherals::{
    ADC, PIN_0, PIN_1, PIN_2, PIN_3, PIN_4, PIN_5, PIN_6, PIN_7, PIN_8, PIN_9, PIN_10, PIN_11, PIN_12, PIN_13, PIN_14,
    PIN_15, PIN_16, PIN_17, PIN_18, PIN_19, PIN_20, PIN_21, PIN_22, PIN_26, PIN_27, PIN_28, PIO0, PIO1, PWM_SLICE0,
    PWM_SLICE1, PWM_SLICE2, PWM_SLICE5, PWM_SLICE6, PWM_SLICE7, USB, WATCHDOG,
};
use embassy_rp::{Peri, PeripheralType, Peripherals};

/// One reel's signals: its motor's PWM slice, PWM pin and direction pin,
/// and its encoder's A and B inputs.
pub struct ReelPins<S, P, D, A, B>
where
    S: PeripheralType + 'static,
    P: PeripheralType + 'static,
    D: PeripheralType + 'static,
    A: PeripheralType + 'static,
    B: PeripheralType + 'static,
{
    /// The PWM slice driving `pwm`.
    pub slice: Peri<'static, S>,
    /// The H-bridge's PWM input (speed).
    pub pwm: Peri<'static, P>,
    /// The H-bridge's direction input (high = forward).
    pub dir: Peri<'static, D>,
    /// Encoder channel A.
    pub enc_a: Peri<'static, A>,
    /// Encoder channel B (the GPIO after A).
    pub enc_b: Peri<'static, B>,
}

/// One pressure channel's signals.
pub struct PressurePins<S: PeripheralType + 'static, V: PeripheralType + 'static> {
    /// The transducer's (divided) output, an ADC input.
    pub sensor: Peri<'static, S>,
    /// The vent valve (high = open).
    pub vent: Peri<'static, V>,
}

/// Every GPIO the board uses, by what it is for.
pub struct Pins {
    /// Tendon reel A (tendon 0, the -x side).
    pub tendon_a: ReelPins<PWM_SLICE5, PIN_10, PIN_11, PIN_0, PIN_1>,
    /// Tendon reel B (tendon 1, the +x side).
    pub tendon_b: ReelPins<PWM_SLICE6, PIN_12, PIN_13, PIN_2, PIN_3>,
    /// The main body's reel.
    pub main: ReelPins<PWM_SLICE7, PIN_14, PIN_15, PIN_4, PIN_5>,
    /// Locking reel A (locking body 0).
    pub locking_a: ReelPins<PWM_SLICE0, PIN_16, PIN_17, PIN_6, PIN_7>,
    /// Locking reel B (locking body 1).
    pub locking_b: ReelPins<PWM_SLICE1, PIN_18, PIN_19, PIN_8, PIN_9>,
    /// The regulators' set points share one PWM slice (same frequency,
    /// separate duties).
    pub regulator_slice: Peri<'static, PWM_SLICE2>,
    /// The main regulator's set point (PWM2 A).
    pub main_setpoint: Peri<'static, PIN_20>,
    /// The locking regulator's set point (PWM2 B).
    pub locking_setpoint: Peri<'static, PIN_21>,
    /// The main pressure channel.
    pub main_pressure: PressurePins<PIN_26, PIN_22>,
    /// The locking pressure channel.
    pub locking_pressure: PressurePins<PIN_27, PIN_28>,
}

/// The pins and the peripheral blocks the board uses.
pub struct Board {
    /// The GPIOs.
    pub pins: Pins,
    /// Encoders of the tendons, the main reel and locking reel A.
    pub pio0: Peri<'static, PIO0>,
    /// Encoder of locking reel B.
    pub pio1: Peri<'static, PIO1>,
    /// The pressure transducers.
    pub adc: Peri<'static, ADC>,
    /// The host link.
    pub usb: Peri<'static, USB>,
    /// The hardware watchdog (resets the chip if the control loop stops).
    pub watchdog: Peri<'static, WATCHDOG>,
    /// The flash (the persistent parameters' sector).
    pub flash: Peri<'static, FLASH>,
}

/// Take the board's pins and blocks out of the chip's peripherals.
pub fn assign(p: Peripherals) -> Board {
    Board {
        pins: Pins {
            tendon_a: ReelPins { slice: p.PWM_SLICE5, pwm: p.PIN_10, dir: p.PIN_11, enc_a: p.PIN_0, enc_b: p.PIN_1 },
            tendon_b: ReelPins { slice: p.PWM_SLICE6, pwm: p.PIN_12, dir: p.PIN_13, enc_a: p.PIN_2, enc_b: p.PIN_3 },
            main: ReelPins { slice: p.PWM_SLICE7, pwm: p.PIN_14, dir: p.PIN_15, enc_a: p.PIN_4, enc_b: p.PIN_5 },
            locking_a: ReelPins { slice: p.PWM_SLICE0, pwm: p.PIN_16, dir: p.PIN_17, enc_a: p.PIN_6, enc_b: p.PIN_7 },
            locking_b: ReelPins { slice: p.PWM_SLICE1, pwm: p.PIN_18, dir: p.PIN_19, enc_a: p.PIN_8, enc_b: p.PIN_9 },
            regulator_slice: p.PWM_SLICE2,
            main_setpoint: p.PIN_20,
            locking_setpoint: p.PIN_21,
            main_pressure: PressurePins { sensor: p.PIN_26, vent: p.PIN_22 },
            locking_pressure: PressurePins { sensor: p.PIN_27, vent: p.PIN_28 },
        },
        pio0: p.PIO0,
        pio1: p.PIO1,
        adc: p.ADC,
        usb: p.USB,
        watchdog: p.WATCHDOG,
        flash: p.FLASH,
    }
}
