//! The quadrature decoder's PIO program and the rule for reading a fresh
//! count from its FIFO, apart from the state machine that runs them
//! (`src/quadrature.rs`), so both are tested on the host.
//!
//! The program (the Raspberry Pi pico-examples' `quadrature_encoder`,
//! BSD-3-Clause, rewritten here) keeps the count in the state machine's Y
//! register and decodes every edge of both channels (x4) with a computed
//! jump (`mov pc, isr`) on the 4-bit (previous B A, new B A) state, so it
//! must sit at address 0 and takes 24 of the block's 32 instruction words.
//! Counting direction: the count rises when B leads A.

use vine_firmware::HwError;

/// Polls of the RX FIFO allowed for one fresh count. A running state
/// machine pushes one at least every 10 PIO cycles (80 ns at 125 MHz), far
/// less than this many polls take; a state machine that stopped gives
/// [`HwError::Device`] instead of a stale count.
pub const FRESH_SAMPLE_POLLS: u32 = 1_000;

/// The jump table's targets, by label, for the tests and the docs.
pub mod labels {
    /// `decrement:` (`jmp y--, update`), which is also the table entry of
    /// previous 11, new 10.
    pub const DECREMENT: u8 = 14;
    /// `update:` (publish the count and sample again), also the entry of
    /// previous 11, new 11; the wrap target.
    pub const UPDATE: u8 = 15;
    /// `increment:` (`mov y, ~y; jmp y--; mov y, ~y`: y + 1).
    pub const INCREMENT: u8 = 21;
    /// The last instruction (the wrap source).
    pub const LAST: u8 = 23;
}

/// The program, to be loaded at address 0 of a PIO block.
pub fn program() -> pio::Program<32> {
    pio::pio_asm!(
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
    )
    .program
}

/// A state machine's RX FIFO, as [`fresh_count`] reads it.
pub trait RxFifo {
    /// Entries waiting.
    fn level(&mut self) -> usize;
    /// The oldest entry, if any.
    fn try_pull(&mut self) -> Option<u32>;
}

/// The current count. The FIFO holds up to eight values, possibly old (the
/// program pushes without blocking, so a full FIFO keeps its oldest):
/// drain what is there, then take one more, which the state machine pushed
/// after the drain began. [`HwError::Device`] when a value does not come
/// within [`FRESH_SAMPLE_POLLS`] polls (a stopped state machine).
pub fn fresh_count(rx: &mut impl RxFifo) -> Result<i32, HwError> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;

    /// What a table entry does to the count.
    #[derive(Clone, Copy, Debug, PartialEq)]
    enum Action {
        Up,
        Down,
        Keep,
    }

    /// The action of the jump table's entry for (previous BA, new BA),
    /// decoded from the assembled instruction words.
    fn action(code: &[u16], index: usize) -> Action {
        let op = code[index];
        if index == usize::from(labels::UPDATE) {
            // The entry of previous 11, new 11 is `update:` itself.
            assert_eq!(op, 0xa0c2, "entry 15 is not `mov isr, y`");
            return Action::Keep;
        }
        // JMP: opcode 000, condition in bits 7-5, address in bits 4-0.
        assert_eq!(op >> 13, 0, "entry {index} is not a jmp: {op:#06x}");
        let (condition, target) = ((op >> 5) & 7, (op & 0x1f) as u8);
        match (index as u8, condition, target) {
            // The two entries that are code themselves.
            (labels::DECREMENT, 4, labels::UPDATE) => Action::Down,
            (_, 0, labels::UPDATE) => Action::Keep,
            (_, 0, labels::DECREMENT) => Action::Down,
            (_, 0, labels::INCREMENT) => Action::Up,
            _ => panic!("entry {index}: jmp condition {condition} to {target}"),
        }
    }

    /// A quadrature encoder's truth table: counting up the (B, A) states
    /// go 00, 10, 11, 01 (B leads A); one step back is down; no change or
    /// both channels changing (a lost state) leaves the count.
    fn expected(previous: u8, new: u8) -> Action {
        const UP: [u8; 4] = [0b00, 0b10, 0b11, 0b01];
        let pos = |s: u8| UP.iter().position(|&u| u == s).unwrap();
        match (pos(new) + 4 - pos(previous)) % 4 {
            1 => Action::Up,
            3 => Action::Down,
            _ => Action::Keep,
        }
    }

    #[test]
    fn the_jump_table_decodes_every_transition_as_a_quadrature_encoder_does() {
        let p = program();
        assert_eq!(p.origin, Some(0), "a computed jump needs the program at address 0");
        assert_eq!(p.code.len(), 24);
        for previous in 0..4u8 {
            for new in 0..4u8 {
                let index = usize::from(previous << 2 | new);
                assert_eq!(action(&p.code, index), expected(previous, new), "previous {previous:02b}, new {new:02b}");
            }
        }
        // Every valid step is counted, in both directions.
        let ups = (0..16).filter(|&i| action(&p.code, i) == Action::Up).count();
        let downs = (0..16).filter(|&i| action(&p.code, i) == Action::Down).count();
        assert_eq!((ups, downs), (4, 4));
    }

    #[test]
    fn the_code_after_the_table_publishes_samples_and_increments() {
        let p = program();
        let c = &p.code;
        // mov isr, y; push noblock; out isr, 2; in pins, 2; mov osr, isr;
        // mov pc, isr (the RP2040 datasheet's encodings, 3.4).
        assert_eq!(c[15..21], [0xa0c2, 0x8000, 0x60c2, 0x4002, 0xa0e6, 0xa0a6]);
        // increment: mov y, ~y; jmp y--, 23 (the next address either way: a
        // pure decrement); mov y, ~y. ~(~y - 1) = y + 1.
        assert_eq!(c[21..24], [0xa04a, 0x0097, 0xa04a]);
        assert_eq!((p.wrap.source, p.wrap.target), (labels::LAST, labels::UPDATE));
        // The increment's algebra at the edges of the register.
        for y in [0u32, 1, 0x7fff_ffff, 0xffff_ffff] {
            assert_eq!(!((!y).wrapping_sub(1)), y.wrapping_add(1));
        }
    }

    /// A FIFO that holds `stale` values and receives `fresh` ones from the
    /// state machine one poll after each pull (or never).
    struct Fifo {
        held: VecDeque<u32>,
        fresh: VecDeque<u32>,
        polls: u32,
        delay: Option<u32>,
    }

    impl RxFifo for Fifo {
        fn level(&mut self) -> usize {
            self.held.len()
        }
        fn try_pull(&mut self) -> Option<u32> {
            self.polls += 1;
            if let Some(v) = self.held.pop_front() {
                return Some(v);
            }
            // The state machine pushes `delay` polls after the FIFO ran dry.
            match self.delay {
                Some(0) => self.fresh.pop_front(),
                Some(d) => {
                    self.delay = Some(d - 1);
                    None
                }
                None => None,
            }
        }
    }

    #[test]
    fn a_read_takes_a_value_pushed_after_it_began_not_a_stale_one() {
        let mut f = Fifo { held: (1..=8).collect(), fresh: [42].into(), polls: 0, delay: Some(3) };
        assert_eq!(fresh_count(&mut f), Ok(42));
        assert!(f.held.is_empty());
        // An empty FIFO: the next value pushed.
        let mut f = Fifo { held: VecDeque::new(), fresh: [7].into(), polls: 0, delay: Some(0) };
        assert_eq!(fresh_count(&mut f), Ok(7));
        // The Y register's 0xffff_ffff is -1, not a huge count.
        let mut f = Fifo { held: [5].into(), fresh: [u32::MAX].into(), polls: 0, delay: Some(0) };
        assert_eq!(fresh_count(&mut f), Ok(-1));
    }

    #[test]
    fn a_state_machine_that_stopped_is_a_device_error_after_the_poll_budget() {
        let mut f = Fifo { held: (1..=8).collect(), fresh: VecDeque::new(), polls: 0, delay: None };
        assert_eq!(fresh_count(&mut f), Err(HwError::Device));
        // The eight stale values, then the budget.
        assert_eq!(f.polls, 8 + FRESH_SAMPLE_POLLS);
        // One poll short of the budget still answers.
        let mut f = Fifo { held: VecDeque::new(), fresh: [9].into(), polls: 0, delay: Some(FRESH_SAMPLE_POLLS - 1) };
        assert_eq!(fresh_count(&mut f), Ok(9));
    }
}
