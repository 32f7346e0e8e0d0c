//! The vine firmware core on a Raspberry Pi Pico (RP2040).
//!
//! What runs:
//!
//! - **the control loop** (the main task): every 1 ms it takes the bytes the
//!   host sent ([`link::FROM_HOST`]) through a `FrameDecoder` into
//!   `Firmware::handle`, runs `Firmware::step` on the board
//!   ([`board::PicoBoard`]), encodes every outbox frame onto
//!   [`link::TO_HOST`] and feeds the hardware watchdog;
//! - **USB** (three tasks, [`link`]): the device, and a CDC-ACM serial port
//!   in each direction;
//! - **the encoders** count in the PIO with no CPU work ([`quadrature`]).
//!
//! Where everything is wired is [`pins`], what every count and duty means
//! in SI is [`calib`] (in the crate's library, `src/lib.rs`, with the
//! other logic that is tested on the host). A panic (a start-up `expect`, or a bug) stops the
//! loop; the hardware watchdog then resets the chip within
//! [`WATCHDOG_TIMEOUT`], which puts every output back to its reset state
//! (inputs with pull-downs: PWM low, vent valves closed). Logs go out over
//! the debug probe (defmt over RTT), never over the host link.
//!
//! No `unsafe` in this crate (`deny(unsafe_code)`): what the hardware
//! needs is inside embassy-rp and its macros.

#![no_std]
#![no_main]
#![warn(missing_docs)]
#![deny(unsafe_code)]

mod board;
mod link;
mod pins;
mod quadrature;

use defmt::{info, warn};
use embassy_executor::Spawner;
use embassy_rp::adc::{self, Adc};
use embassy_rp::flash::Flash;
use embassy_rp::gpio::{Level, Output, Pull};
use embassy_rp::peripherals::{PIO0, PIO1, USB};
use embassy_rp::pio::{self, Pio};
use embassy_rp::pwm::{self, Pwm};
use embassy_rp::watchdog::Watchdog;
use embassy_rp::{Peri, PeripheralType, bind_interrupts, usb};
use embassy_time::{Duration, Instant, Ticker};
use embassy_usb::class::cdc_acm::{CdcAcmClass, State};
use embassy_usb::{Builder, Config as UsbConfig};
use static_cell::StaticCell;
use vine_board_rp2040_pico::{calib, map};
use vine_firmware::{Clock, Firmware, HBridge, Outbox, ParamsLoaded};
use vine_protocol::{FrameDecoder, FrameError, HostMsg, MAX_DEVICE_FRAME, MAX_HOST_FRAME, encode};
use {defmt_rtt as _, panic_probe as _};

use board::{Bridge, Encoders, PicoBoard, Regulator, StrappedEnable};
use pins::ReelPins;
use quadrature::{Quadrature, QuadratureProgram};

bind_interrupts!(struct Irqs {
    USBCTRL_IRQ => usb::InterruptHandler<USB>;
    PIO0_IRQ_0 => pio::InterruptHandler<PIO0>;
    PIO1_IRQ_0 => pio::InterruptHandler<PIO1>;
});

/// The control period: `Firmware::step` at 1 kHz.
const STEP: Duration = Duration::from_micros(1_000);

/// Most host bytes taken in one step (512 kB/s, far above what a host
/// sends), so a flood cannot stretch a step.
const RX_BYTES_PER_STEP: usize = 512;

/// The hardware watchdog: a loop stalled this long resets the chip. Ten
/// control periods; paused while a debug probe halts the core.
const WATCHDOG_TIMEOUT: Duration = Duration::from_millis(10);

/// USB identity: the pid.codes test VID/PID (for development; a product
/// needs its own).
const USB_VID: u16 = 0x1209;
/// See [`USB_VID`].
const USB_PID: u16 = 0x0001;

/// The board's clock: embassy-time's 1 MHz tick from the RP2040 timer,
/// which is 64 bits wide and never wraps in practice.
struct BoardClock;

impl Clock for BoardClock {
    fn now_us(&self) -> u64 {
        Instant::now().as_micros()
    }
}

/// A reel's H-bridge on its PWM slice (20 kHz, duty 0) and direction pin
/// (low).
fn bridge<S, P, D, A, B>(pins: ReelPins<S, P, D, A, B>) -> (Bridge, Peri<'static, A>, Peri<'static, B>)
where
    S: pwm::Slice,
    P: pwm::ChannelAPin<S>,
    D: embassy_rp::gpio::Pin,
    A: PeripheralType + 'static,
    B: PeripheralType + 'static,
{
    let mut cfg = pwm::Config::default();
    cfg.top = calib::MOTOR_PWM_TOP;
    cfg.compare_a = 0;
    let (pwm, _) = Pwm::new_output_a(pins.slice, pins.pwm, cfg).split();
    let pwm = pwm.expect("a PWM slice made with channel A has an A output");
    let dir = Output::new(pins.dir, Level::Low);
    (HBridge::new(pwm, dir, StrappedEnable), pins.enc_a, pins.enc_b)
}

/// Encode `out` onto the host pipe, a frame at a time, whole or not at all,
/// each after a lone delimiter (a corrupted delimiter then costs one frame,
/// not two); a frame that does not fit is counted by the core (telemetry's
/// `dropped_frames`).
fn send(out: &Outbox, fw: &mut Firmware) {
    let mut buf = [0u8; MAX_DEVICE_FRAME + 1];
    for frame in out {
        let queued = match encode(frame, &mut buf[1..]) {
            Ok(bytes) => {
                let n = bytes.len();
                link::queue_whole(&buf[..n + 1])
            }
            // Never for the protocol's messages in a MAX_DEVICE_FRAME.
            Err(_) => false,
        };
        if !queued {
            // No room (no host reading), or a frame that cannot be encoded.
            fw.note_dropped_frame();
        }
    }
}

#[embassy_executor::main]
async fn main(spawner: Spawner) {
    let p = embassy_rp::init(Default::default());
    let b = pins::assign(p);
    let pins = b.pins;

    // ----- reels: H-bridges and encoders -------------------------------
    let (m_ta, ta_a, ta_b) = bridge(pins.tendon_a);
    let (m_tb, tb_a, tb_b) = bridge(pins.tendon_b);
    let (m_main, main_a, main_b) = bridge(pins.main);
    let (m_la, la_a, la_b) = bridge(pins.locking_a);
    let (m_lb, lb_a, lb_b) = bridge(pins.locking_b);

    // Kept for the life of the program: the PIO blocks hold their pins
    // while their `Common` lives.
    let Pio { common: mut pio0, sm0, sm1, sm2, sm3, .. } = Pio::new(b.pio0, Irqs);
    let Pio { common: mut pio1, sm0: pio1_sm0, .. } = Pio::new(b.pio1, Irqs);
    let prog0 = QuadratureProgram::load(&mut pio0);
    let prog1 = QuadratureProgram::load(&mut pio1);
    let encoders = Encoders {
        tendon_a: Quadrature::new(&mut pio0, sm0, ta_a, ta_b, &prog0),
        tendon_b: Quadrature::new(&mut pio0, sm1, tb_a, tb_b, &prog0),
        main: Quadrature::new(&mut pio0, sm2, main_a, main_b, &prog0),
        locking_a: Quadrature::new(&mut pio0, sm3, la_a, la_b, &prog0),
        locking_b: Quadrature::new(&mut pio1, pio1_sm0, lb_a, lb_b, &prog1),
    };

    // ----- pressure: transducers, regulators, vents ---------------------
    let adc = Adc::new_blocking(b.adc, adc::Config::default());
    let sensors = [
        adc::Channel::new_pin(pins.main_pressure.sensor, Pull::None),
        adc::Channel::new_pin(pins.locking_pressure.sensor, Pull::None),
    ];
    let mut reg_cfg = pwm::Config::default();
    reg_cfg.top = calib::REGULATOR_PWM_TOP;
    let (main_sp, locking_sp) =
        Pwm::new_output_ab(pins.regulator_slice, pins.main_setpoint, pins.locking_setpoint, reg_cfg).split();
    let regulators = [
        Regulator {
            setpoint: main_sp.expect("a PWM slice made with A and B has an A output"),
            vent: Output::new(pins.main_pressure.vent, Level::High),
        },
        Regulator {
            setpoint: locking_sp.expect("a PWM slice made with A and B has a B output"),
            vent: Output::new(pins.locking_pressure.vent, Level::High),
        },
    ];

    let mut board = PicoBoard {
        motors: [m_ta, m_tb, m_main, m_la, m_lb],
        encoders,
        adc,
        sensors,
        regulators,
        flash: Flash::new_blocking(b.flash),
        watchdog: Watchdog::new(b.watchdog),
    };
    board.safe_state();

    // ----- the core -------------------------------------------------------
    let mut fw = Firmware::new(calib::board_config(), calib::HARD_LIMITS)
        .expect("the compiled-in board configuration and hard limits are consistent");
    // The parameters saved in flash, all or nothing (src/board.rs reads
    // them; the core checks them).
    match fw.load_params(&mut board) {
        ParamsLoaded::Loaded(n) => info!("vine-pico: {} stored parameters applied", n),
        ParamsLoaded::Nothing => info!("vine-pico: no stored parameters: the compiled-in ones"),
        ParamsLoaded::Refused => warn!("vine-pico: the stored parameters are damaged or refused: the compiled-in ones"),
    }

    // ----- USB CDC-ACM ----------------------------------------------------
    let mut usb_config = UsbConfig::new(USB_VID, USB_PID);
    usb_config.manufacturer = Some("vine");
    usb_config.product = Some("vine robot (RP2040 Pico)");
    usb_config.serial_number = Some("vine-pico");
    usb_config.max_power = 100;
    usb_config.max_packet_size_0 = 64;

    static CONFIG_DESCRIPTOR: StaticCell<[u8; 256]> = StaticCell::new();
    static BOS_DESCRIPTOR: StaticCell<[u8; 256]> = StaticCell::new();
    static CONTROL_BUF: StaticCell<[u8; 64]> = StaticCell::new();
    static CDC_STATE: StaticCell<State<'static>> = StaticCell::new();
    let mut builder = Builder::new(
        usb::Driver::new(b.usb, Irqs),
        usb_config,
        CONFIG_DESCRIPTOR.init([0; 256]),
        BOS_DESCRIPTOR.init([0; 256]),
        &mut [], // no Microsoft OS descriptors
        CONTROL_BUF.init([0; 64]),
    );
    let class = CdcAcmClass::new(&mut builder, CDC_STATE.init(State::new()), link::PACKET as u16);
    let usb_device = builder.build();
    let (tx, rx, control) = class.split_with_control();
    spawner.spawn(link::usb_device(usb_device).expect("the USB device task is spawned once"));
    spawner.spawn(link::usb_rx(rx).expect("the USB receive task is spawned once"));
    spawner.spawn(link::usb_tx(tx, control).expect("the USB transmit task is spawned once"));

    // ----- the watchdog, then the loop ----------------------------------------
    board.watchdog.pause_on_debug(true);
    board.watchdog.start(WATCHDOG_TIMEOUT);

    info!("vine-pico: {} reels, control loop at 1 kHz", map::REELS);
    let clock = BoardClock;
    let mut decoder = FrameDecoder::<MAX_HOST_FRAME>::new();
    let mut rx_buf = [0u8; link::PACKET];
    let mut ticker = Ticker::every(STEP);
    let mut next_report_us = clock.now_us() + 1_000_000;
    loop {
        ticker.next().await;
        board.watchdog.feed(WATCHDOG_TIMEOUT);
        // The core counts a step that starts late (from the times it is
        // given) and reports it, with the times noted below, in telemetry.
        let start_us = clock.now_us();

        // Host frames first, so a command acts at this step.
        let mut taken = 0;
        while taken < RX_BYTES_PER_STEP {
            let Ok(n) = link::FROM_HOST.try_read(&mut rx_buf) else { break };
            taken += n;
            for frame in decoder.push::<HostMsg>(&rx_buf[..n]) {
                let out = match frame {
                    Ok(frame) => fw.handle(frame, start_us),
                    // A good CRC over bytes that are no host message: refused
                    // by its number, so the host need not wait.
                    Err(FrameError::Decode { seq }) => fw.undecodable(seq),
                    Err(_) => {
                        fw.note_bad_frame();
                        continue;
                    }
                };
                send(&out, &mut fw);
            }
        }

        let out = fw.step(&mut board, start_us);
        send(&out, &mut fw);

        let took = clock.now_us().saturating_sub(start_us);
        fw.note_step_time(u32::try_from(took).unwrap_or(u32::MAX));
        if start_us >= next_report_us {
            next_report_us = start_us + 1_000_000;
            let s = fw.stats();
            info!(
                "state {} faults {=u16:#x}: last period's step {} us longest, {} us mean; late steps {}, bad frames {}, dropped {}",
                defmt::Debug2Format(&fw.state()),
                fw.faults(),
                s.step_max_us,
                s.step_mean_us,
                s.late_steps,
                s.bad_frames,
                s.dropped_frames
            );
        }
    }
}
