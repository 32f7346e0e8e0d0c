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
//! - This program (the Raspberry Pi pico-examples' `quadrature_encoder`,
//!   BSD-3-Clause, rewritten here for embassy-rp) keeps the count in the
//!   state machine's Y register and decodes every edge of both channels
//!   (x4) at up to sys_clk / 10 steps a second (12.5 M/s), so the CPU reads
//!   a position instead of counting edges. The RP2040 has two PIO blocks of
//!   four state machines: PIO0 counts four encoders, PIO1 the fifth.
//!
//! The program uses a computed jump (`mov pc, isr`) on the 4-bit (previous
//! B A, new B A) state, so it must sit at address 0 (`.origin 0`) and takes
//! 24 of the block's 32 instruction words: one copy per PIO block, shared
//! by its state machines.
//!
//! Counting direction: the count rises when B leads A. The reel's
//! `encoder_sign` in [`crate::calib`] turns that into the position's sign.

use embassy_rp::Peri;
use embassy_rp::gpio::Pull;
use embassy_rp::pio::{
    Common, Config, Direction, FifoJoin, Instance, LoadedProgram, PioPin, ShiftConfig, ShiftDirection, StateMachine,
};
use vine_firmware::{Encoder, HwError};

/// Polls of the RX FIFO allowed for one fresh count. A running state
/// machine pushes one at least every 10 PIO cycles (80 ns at 125 MHz), far
/// less than this many polls take; a state machine that stopped gives
/// [`HwError::Device`] instead of a stale count.
const FRESH_SAMPLE_POLLS: u32 = 1_000;

/// The quadrature program, loaded at address 0 of one PIO block.
pub struct QuadratureProgram<'d, PIO: Instance> {
    prg: LoadedProgram<'d, PIO>,
}

impl<'d, PIO: Instance> QuadratureProgram<'d, PIO> {
    /// Load the program at address 0 of `common`'s block (panics at start-up
    /// if anything else is loaded there: this crate loads nothing else).
    pub fn load(common: &mut Common<'d, PIO>) -> Self {
        let prg = pio::pio_asm!(
            ".origin 0",
            // Addresses 0-15: the action for each (previous BA, new BA).
            // Previous 00.
            "    jmp update",    // new 00
            "    jmp decrement", // new 01
            "    jmp increment", // new 10
            "    jmp update",    // new 11 (invalid: both changed)
            // Previous 01.
            "    jmp increment", // new 00
            "    jmp update",    // new 01
            "    jmp update",    // new 10 (invalid)
            "    jmp decrement", // new 11
            // Previous 10.
            "    jmp decrement", // new 00
            "    jmp update",    // new 01 (invalid)
            "    jmp update",    // new 10
            "    jmp increment", // new 11
            // Previous 11; its last two entries are code.
            "    jmp update",    // new 00 (invalid)
            "    jmp increment", // new 01
            "decrement:",
            // new 10. `jmp y--` to the next address: a pure decrement.
            "    jmp y--, update",
            ".wrap_target",
            "update:",
            // new 11 (address 15): publish the count, never blocking (the
            // FIFO holds the latest values; a reader drains it).
            "    mov isr, y",
            "    push noblock",
            // ISR = previous BA (the low bits of the last state), then the
            // new BA shifted in after it: the 4-bit jump target.
            "    out isr, 2",
            "    in pins, 2",
            "    mov osr, isr",
            "    mov pc, isr",
            "increment:",
            // No increment instruction: negate, decrement, negate.
            "    mov y, ~y",
            "    jmp y--, increment_cont",
            "increment_cont:",
            "    mov y, ~y",
            ".wrap",
        );
        QuadratureProgram { prg: common.load_program(&prg.program) }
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

impl<PIO: Instance, const SM: usize> Encoder for Quadrature<'_, PIO, SM> {
    /// The current count. The FIFO holds up to eight values, possibly old
    /// (the program pushes without blocking, so a full FIFO keeps its
    /// oldest): drain what is there, then take one more, which the state
    /// machine pushed after the drain began.
    fn count(&mut self) -> Result<i32, HwError> {
        let rx = self.sm.rx();
        let mut value = 0u32;
        for _ in 0..=rx.level() {
            let mut polls = 0;
            value = loop {
                if let Some(v) = rx.try_pull() {
                    break v;
                }
                polls += 1;
                if polls >= FRESH_SAMPLE_POLLS {
                    return Err(HwError::Device);
                }
            };
        }
        // The Y register is two's complement: reinterpret, do not convert.
        Ok(value as i32)
    }
}
