//! Quadrature encoders counted by the PIO, with no CPU work per edge.
//!
//! # Why PIO, and not GPIO interrupts or embassy-rp's `PioEncoder`
//!
//! - GPIO interrupts (embassy-rp's `Input::wait_for_any_edge`) wake a task
//!   per edge: five encoders of a gearmotor at speed give tens of thousands
//!   of edges a second, each a task poll on a 125 MHz Cortex-M0+, competing
//!   with the 1 kHz loop and USB; a late wake-up loses a count for good.
//! - embassy-rp's `pio_programs::rotary_encoder` is for hand-turned knobs:
//!   it reports one step per full cycle at a 12.5 kHz PIO clock and needs a
//!   task to pop every step from the FIFO.
//! - This board's program ([`vine_board_rp2040_pico::encoder`], with the
//!   rule for reading a fresh count) keeps the count in the state machine's
//!   Y register and decodes every edge of both channels (x4) at up to
//!   sys_clk / 10 steps a second (12.5 M/s), so the CPU reads a position
//!   instead of counting edges. The RP2040 has two PIO blocks of four state
//!   machines: PIO0 counts four encoders, PIO1 the fifth.
//!
//! The program sits at address 0 (a computed jump) and takes 24 of the
//! block's 32 instruction words: one copy per PIO block, shared by its
//! state machines.
//!
//! Counting direction: the count rises when B leads A. The reel's
//! `encoder_sign` in [`vine_board_rp2040_pico::calib`] turns that into the
//! position's sign.

use embassy_rp::Peri;
use embassy_rp::gpio::Pull;
use embassy_rp::pio::{
    Common, Config, Direction, FifoJoin, Instance, LoadedProgram, PioPin, ShiftConfig, ShiftDirection, StateMachine,
    StateMachineRx,
};
use vine_board_rp2040_pico::encoder::{self, RxFifo};
use vine_firmware::{Encoder, HwError};

/// The quadrature program, loaded at address 0 of one PIO block.
pub struct QuadratureProgram<'d, PIO: Instance> {
    prg: LoadedProgram<'d, PIO>,
}

impl<'d, PIO: Instance> QuadratureProgram<'d, PIO> {
    /// Load the program at address 0 of `common`'s block (panics at start-up
    /// if anything else is loaded there: this crate loads nothing else).
    pub fn load(common: &mut Common<'d, PIO>) -> Self {
        QuadratureProgram { prg: common.load_program(&encoder::program()) }
    }
}

/// One encoder on one state machine. The count is the state machine's Y
/// register: it starts at 0 and wraps at 2^32, which [`Encoder::count`]
/// reads as an `i32` (over 80 km of tendon at the assumed calibration).
pub struct Quadrature<'d, PIO: Instance, const SM: usize> {
    sm: StateMachine<'d, PIO, SM>,
}

impl<'d, PIO: Instance, const SM: usize> Quadrature<'d, PIO, SM> {
    /// Count the encoder on `a` and `b` (consecutive GPIOs, `b` = `a` + 1;
    /// panics at start-up otherwise) with state machine `sm`, at the full
    /// system clock. Both inputs get the internal pull-up, for open-collector
    /// encoders.
    pub fn new(
        common: &mut Common<'d, PIO>,
        mut sm: StateMachine<'d, PIO, SM>,
        a: Peri<'d, impl PioPin>,
        b: Peri<'d, impl PioPin>,
        program: &QuadratureProgram<'d, PIO>,
    ) -> Self {
        let mut a = common.make_pio_pin(a);
        let mut b = common.make_pio_pin(b);
        a.set_pull(Pull::Up);
        b.set_pull(Pull::Up);
        sm.set_pin_dirs(Direction::In, &[&a, &b]);

        let mut cfg = Config::default();
        cfg.set_in_pins(&[&a, &b]);
        // Eight RX entries, no TX: the reader drains them all.
        cfg.fifo_join = FifoJoin::RxOnly;
        // `in` shifts left (new bits below the previous state), `out` takes
        // the low bits; no auto push or pull.
        cfg.shift_in = ShiftConfig { threshold: 32, direction: ShiftDirection::Left, auto_fill: false };
        cfg.shift_out = ShiftConfig { threshold: 32, direction: ShiftDirection::Right, auto_fill: false };
        // Clock divider 1 (the default): sample at the full system clock.
        cfg.use_program(&program.prg, &[]);
        sm.set_config(&cfg);
        sm.set_enable(true);
        Quadrature { sm }
    }
}

/// The state machine's RX FIFO as the encoder module reads it.
struct Rx<'a, 'd, PIO: Instance, const SM: usize>(&'a mut StateMachineRx<'d, PIO, SM>);

impl<PIO: Instance, const SM: usize> RxFifo for Rx<'_, '_, PIO, SM> {
    fn level(&mut self) -> usize {
        usize::from(self.0.level())
    }
    fn try_pull(&mut self) -> Option<u32> {
        self.0.try_pull()
    }
}

impl<PIO: Instance, const SM: usize> Encoder for Quadrature<'_, PIO, SM> {
    /// The current count: [`encoder::fresh_count`] on the state machine's
    /// FIFO.
    fn count(&mut self) -> Result<i32, HwError> {
        encoder::fresh_count(&mut Rx(self.sm.rx()))
    }
}
