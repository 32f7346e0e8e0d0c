//! Calibration and limits: every number that ties a count, a duty or a
//! voltage to SI, with what it assumes, in one place.
//!
//! **Every value here is an ASSUMPTION about parts this crate has not seen**
//! (named below so a builder can check them against their own rig); measure
//! and replace them before trusting a position or a pressure. What is not
//! an assumption is the RP2040 itself: 12-bit ADC, 125 MHz system clock.
//!
//! # Reels (counts per metre)
//!
//! counts per metre = encoder counts per motor revolution (quadrature,
//! every edge of both channels) x gear ratio / (2 pi x effective reel
//! radius). Assumed: a 12-line (48 counts per revolution, x4) motor encoder
//! behind a 34.014:1 gearbox (a common 25 mm gearmotor), tendon and locking
//! reels of 10 mm radius (the model's tendon reel radius, itself an
//! assumption of `ucsb2021`), the main reel 20 mm. The main reel winds the
//! fabric body, so its effective radius changes as it pays out; a constant
//! is used, which makes its position wrong by the ratio of the true to the
//! assumed radius (calibrate at the middle of the travel, or replace the
//! constant by a radius that depends on the payout).
//!
//! # Pressure transducers (Pa per ADC count)
//!
//! Assumed: a 0-100 kPa gauge transducer, 0.5-4.5 V output on a 5 V supply,
//! divided by 2/3 (10 kOhm over 20 kOhm) to 0.333-3.0 V at the ADC pin;
//! ADC reference 3.3 V (the Pico's filtered 3V3 on ADC_VREF), 12 bits.
//! Then p = (counts - 413.7) x 30.21 Pa. The transducer is ratiometric to
//! its 5 V supply and the ADC to 3.3 V, so a 1 % error of the 5 V rail is
//! about a 1.25 % error of the reading; the RP2040 ADC also has known
//! non-linearities near codes 512, 1536, 2560 and 3584 (a few counts, under
//! 0.2 kPa). An open or shorted-to-ground input reads 0 counts = -12.5 kPa,
//! below [`SENSOR_MIN_PA`], so the core latches `SENSOR` for it (fit a
//! 100 kOhm pull-down at the ADC pin to make an open input read 0).
//!
//! # Pressure regulators (duty per Pa)
//!
//! Assumed: proportional regulators of 0-100 kPa for a 0-10 V command,
//! driven by the PWM output through a two-pole RC low-pass (corner about
//! 100 Hz, far below the 30.5 kHz PWM) and a non-inverting amplifier of gain
//! 10 / 3.3. Duty = p / 100 kPa, 4096 steps (24 Pa each).

use core::f32::consts::PI;
use vine_firmware::{BoardConfig, ReelConfig, SensorRange, Sign, StopMode};
use vine_protocol::Limits;

/// System clock (Hz): embassy-rp's default, from the 12 MHz crystal.
pub const SYS_CLK_HZ: u32 = 125_000_000;

// ----- reels ---------------------------------------------------------

/// Encoder counts per motor revolution, every edge of both channels
/// (12 lines x 4). ASSUMPTION.
pub const ENCODER_COUNTS_PER_MOTOR_REV: f32 = 48.0;
/// Gearbox reduction, motor turns per reel turn. ASSUMPTION.
pub const GEAR_RATIO: f32 = 34.014;
/// Effective radius of a tendon reel (m). ASSUMPTION.
pub const TENDON_REEL_RADIUS_M: f32 = 0.010;
/// Effective radius of the main reel, fabric wound on it (m). ASSUMPTION.
pub const MAIN_REEL_RADIUS_M: f32 = 0.020;
/// Effective radius of a locking reel (m). ASSUMPTION.
pub const LOCKING_REEL_RADIUS_M: f32 = 0.010;

/// Counts per metre of tendon displacement or payout on a reel of `radius_m`.
pub const fn counts_per_m(radius_m: f32) -> f32 {
    ENCODER_COUNTS_PER_MOTOR_REV * GEAR_RATIO / (2.0 * PI * radius_m)
}

/// Tendon reels: about 25 985 counts per metre (38 um a count).
pub const TENDON_COUNTS_PER_M: f32 = counts_per_m(TENDON_REEL_RADIUS_M);
/// Main reel: about 12 992 counts per metre.
pub const MAIN_COUNTS_PER_M: f32 = counts_per_m(MAIN_REEL_RADIUS_M);
/// Locking reels: about 25 985 counts per metre.
pub const LOCKING_COUNTS_PER_M: f32 = counts_per_m(LOCKING_REEL_RADIUS_M);

/// Motor PWM frequency (Hz): above hearing, within what common H-bridges
/// (DRV887x, VNH5019, MD10C) switch.
pub const MOTOR_PWM_HZ: u32 = 20_000;
/// Motor PWM counter top: 125 MHz / 20 kHz - 1 = 6249 (6250 duty steps).
pub const MOTOR_PWM_TOP: u16 = (SYS_CLK_HZ / MOTOR_PWM_HZ - 1) as u16;

// ----- pressure --------------------------------------------------------

/// ADC full-scale counts (12 bits).
pub const ADC_COUNTS: f32 = 4096.0;
/// ADC reference (V).
pub const ADC_VREF_V: f32 = 3.3;
/// Divider from the transducer's output to the ADC pin (20k / (10k + 20k)).
pub const DIVIDER_GAIN: f32 = 2.0 / 3.0;
/// Transducer output at 0 Pa gauge (V). ASSUMPTION.
pub const SENSOR_ZERO_V: f32 = 0.5;
/// Transducer output span for its full scale (V). ASSUMPTION.
pub const SENSOR_SPAN_V: f32 = 4.0;
/// Transducer full scale (Pa gauge). ASSUMPTION.
pub const SENSOR_FULL_SCALE_PA: f32 = 100_000.0;

/// Pa per ADC count: 3.3 V / 4096 / (2/3) x 100 kPa / 4 V = 30.21 Pa.
pub const PA_PER_COUNT: f32 = ADC_VREF_V / ADC_COUNTS / DIVIDER_GAIN * SENSOR_FULL_SCALE_PA / SENSOR_SPAN_V;
/// ADC counts at 0 Pa: 0.5 V x 2/3 / 3.3 V x 4096 = 413.7.
pub const ZERO_COUNTS: f32 = SENSOR_ZERO_V * DIVIDER_GAIN / ADC_VREF_V * ADC_COUNTS;
/// Conversions averaged per pressure reading (2 us each).
pub const ADC_SAMPLES: u32 = 4;

/// Gauge pressure (Pa) of a mean ADC reading (counts).
pub fn counts_to_pa(counts: f32) -> f32 {
    (counts - ZERO_COUNTS) * PA_PER_COUNT
}

/// Gauge pressure (Pa) of `samples` conversions adding up to `sum`.
pub fn sum_to_pa(sum: u32, samples: u32) -> f32 {
    counts_to_pa(sum as f32 / samples.max(1) as f32)
}

/// Lowest plausible reading (Pa): 5 kPa of zero drift below ambient.
pub const SENSOR_MIN_PA: f32 = -5_000.0;
/// Highest plausible reading (Pa): 5 % over the transducer's full scale (a
/// saturated transducer is a fault, not a reading).
pub const SENSOR_MAX_PA: f32 = 1.05 * SENSOR_FULL_SCALE_PA;

/// Regulator command full scale: the pressure at 100 % duty (Pa gauge).
/// ASSUMPTION.
pub const REGULATOR_FULL_SCALE_PA: f32 = 100_000.0;
/// Regulator PWM counter top: 4096 steps, 125 MHz / 4096 = 30.5 kHz.
pub const REGULATOR_PWM_TOP: u16 = 4095;

/// The PWM steps (of `max`, the channel's full duty) that command `pa` on
/// a regulator: the fraction of [`REGULATOR_FULL_SCALE_PA`], clamped to
/// 0..=1 (the core never asks for more than its caps, which are below the
/// full scale), rounded to the nearest step; 0 for a value that is not
/// finite.
pub fn regulator_steps(pa: f32, max: u16) -> u16 {
    let frac = if pa.is_finite() { (pa / REGULATOR_FULL_SCALE_PA).clamp(0.0, 1.0) } else { 0.0 };
    let steps = libm::roundf(frac * max as f32);
    if steps >= max as f32 { max } else { steps as u16 }
}

// ----- the core --------------------------------------------------------

/// Tendons fitted.
pub const TENDONS: u8 = 2;
/// Locking bodies fitted.
pub const LOCKING_BODIES: u8 = 2;

/// The board as the core sees it: [`BoardConfig::new`]'s timing and
/// tolerances, the reel calibration above (every sign as wired, default
/// gains: neither is tuned on a real rig), every reel braking when not
/// driven (the bridges' enables are strapped on, so duty 0 brakes and
/// there is no coasting: see `src/board.rs`) and the transducers' range.
pub fn board_config() -> BoardConfig {
    let mut board = BoardConfig::new(TENDONS, LOCKING_BODIES);
    let reel = |counts_per_m| ReelConfig {
        counts_per_m,
        encoder_sign: Sign::Positive,
        motor_sign: Sign::Positive,
        stop: StopMode::Brake,
        ..ReelConfig::default()
    };
    for r in board.tendon_reels.iter_mut() {
        *r = reel(TENDON_COUNTS_PER_M);
    }
    board.main_reel = reel(MAIN_COUNTS_PER_M);
    for r in board.locking_reels.iter_mut() {
        *r = reel(LOCKING_COUNTS_PER_M);
    }
    let sensor = SensorRange { min_pa: SENSOR_MIN_PA, max_pa: SENSOR_MAX_PA };
    board.main_sensor = sensor;
    board.locking_sensor = sensor;
    board.firmware = concat!("vine-pico ", env!("CARGO_PKG_VERSION"));
    // The enables are strapped on: no reel can coast.
    board.can_coast = false;
    board
}

/// The hard limits compiled in, which no host message can loosen: those
/// the simulated device derives from the `ucsb2021` robot (rho 0.5,
/// L_max 0.6 m, P_g 34.5 kPa, grow at 41 kPa, planning speeds 10 mm/s),
/// so a host talks to this board as to the simulator. Both are below the
/// transducers' and regulators' 100 kPa full scale.
pub const HARD_LIMITS: Limits = Limits {
    tendons: TENDONS,
    locking_bodies: LOCKING_BODIES,
    min_side_ratio: 0.5,
    // -(1 - rho) L_max.
    tendon_min_m: -0.3,
    // Twice L_max: the main reel pays out twice the everted length.
    main_reel_max_m: 1.2,
    locking_reel_max_m: 1.2,
    // Four times the 10 mm/s planning speed.
    tendon_rate_max_m_s: 0.04,
    // Eight times G (P_grow - P_g) = 2 mm/s/kPa x 6.5 kPa.
    main_rate_max_m_s: 0.104,
    locking_rate_max_m_s: 0.08,
    // 1.5 times the grow pressure.
    main_pressure_max_pa: 61_500.0,
    locking_pressure_max_pa: 34_500.0,
    growth_threshold_pa: 34_500.0,
};

#[cfg(test)]
mod tests {
    use super::*;
    use vine_firmware::Firmware;

    fn close(a: f32, b: f32, tol: f32) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn the_core_accepts_the_board_and_its_hard_limits() {
        // main.rs `expect`s this at start-up: a mistake here would only show
        // on a board, as a panic and a watchdog reset loop.
        let fw = Firmware::new(board_config(), HARD_LIMITS).expect("the compiled-in board and limits");
        assert_eq!(fw.board().reels(), crate::map::REELS);
        assert!(board_config().firmware.len() <= 24, "the handshake carries 24 bytes of name");
        assert!(board_config().firmware.starts_with("vine-pico "));
        // The bridges' enables are strapped on: duty 0 brakes, and every
        // reel says so.
        let board = board_config();
        assert!((0..board.reels()).all(|i| board.reel(i).stop == vine_firmware::StopMode::Brake));
    }

    #[test]
    fn the_reel_calibration_is_the_documented_arithmetic() {
        // 48 counts x 34.014 / (2 pi r).
        assert!(close(TENDON_COUNTS_PER_M, 25_984.6, 0.5), "{TENDON_COUNTS_PER_M}");
        assert!(close(MAIN_COUNTS_PER_M, 12_992.3, 0.5), "{MAIN_COUNTS_PER_M}");
        assert_eq!(LOCKING_COUNTS_PER_M, TENDON_COUNTS_PER_M);
        // 20 kHz motor PWM: 6250 steps of the 125 MHz clock.
        assert_eq!(MOTOR_PWM_TOP, 6249);
        assert_eq!(SYS_CLK_HZ / (u32::from(MOTOR_PWM_TOP) + 1), MOTOR_PWM_HZ);
    }

    #[test]
    fn adc_codes_map_to_the_transducer_range_and_bad_inputs_fault() {
        assert!(close(PA_PER_COUNT, 30.212, 0.001), "{PA_PER_COUNT}");
        assert!(close(ZERO_COUNTS, 413.7, 0.05), "{ZERO_COUNTS}");
        // 0.5 V and 4.5 V at the transducer, 2/3 of them at the pin.
        let code = |v: f32| v * DIVIDER_GAIN / ADC_VREF_V * ADC_COUNTS;
        assert!(close(counts_to_pa(code(0.5)), 0.0, 0.01));
        assert!(close(counts_to_pa(code(4.5)), 100_000.0, 1.0));
        // The mean of the samples: four codes of 1000 and 1001.
        assert!(close(sum_to_pa(2 * 1000 + 2 * 1001, ADC_SAMPLES), (1000.5 - ZERO_COUNTS) * PA_PER_COUNT, 0.01));
        // An open or grounded input (code 0) reads -12.5 kPa, below the range
        // the core accepts, so it latches SENSOR; a saturated ADC (4095)
        // reads 111 kPa, above it.
        assert!(close(counts_to_pa(0.0), -12_499.0, 5.0), "{}", counts_to_pa(0.0));
        assert!(counts_to_pa(0.0) < SENSOR_MIN_PA);
        assert!(counts_to_pa(4095.0) > SENSOR_MAX_PA);
        // The hard limits sit inside what the parts measure and command.
        for cap in [HARD_LIMITS.main_pressure_max_pa, HARD_LIMITS.locking_pressure_max_pa] {
            assert!(cap < SENSOR_FULL_SCALE_PA && cap < REGULATOR_FULL_SCALE_PA, "{cap}");
        }
    }

    #[test]
    fn regulator_set_points_round_to_the_nearest_step_within_the_duty() {
        let max = REGULATOR_PWM_TOP + 1;
        assert_eq!(regulator_steps(0.0, max), 0);
        assert_eq!(regulator_steps(50_000.0, max), 2048);
        assert_eq!(regulator_steps(REGULATOR_FULL_SCALE_PA, max), max);
        // 24.4 Pa a step: 12 Pa rounds down, 13 Pa up.
        assert_eq!(regulator_steps(12.0, max), 0);
        assert_eq!(regulator_steps(13.0, max), 1);
        assert_eq!(regulator_steps(HARD_LIMITS.main_pressure_max_pa, max), 2519);
        // Out of the regulator's range, or not a number: the nearest end, or 0.
        assert_eq!(regulator_steps(150_000.0, max), max);
        assert_eq!(regulator_steps(-1.0, max), 0);
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            assert_eq!(regulator_steps(bad, max), 0, "{bad}");
        }
    }
}
