//! The at-most-once rule of [`msg`](crate::msg), as a guard the device
//! keeps per link.
//!
//! A `Hello` starts a session: its sequence number is the session's first,
//! whatever the number was before. Within a session a frame is applied only
//! if its number is greater than the last one applied; anything else is a
//! repeat or a stale frame and is refused as [`NackReason::Duplicate`].
//! Before the first `Hello` (a device just reset) nothing but a `Hello` is
//! taken, refused as [`NackReason::NotConfigured`], which tells the host to
//! start over.
//!
//! Checking and recording are separate, because a frame that passes the
//! sequence check may still be refused for another reason (a target outside
//! the limits, a latched fault) and is then not applied:
//!
//! ```
//! use vine_protocol::{Frame, HostMsg, SeqGuard, PROTOCOL_VERSION, SCHEMA_HASH};
//!
//! let mut guard = SeqGuard::new();
//! let hello = Frame { seq: 1, msg: HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session: 1 } };
//! let stop = Frame { seq: 2, msg: HostMsg::Stop };
//!
//! assert!(guard.check(&stop).is_err()); // no session yet
//! guard.record(&hello).unwrap(); // the Hello was answered with HelloAck
//! guard.check(&stop).unwrap(); // in order: act on it, then
//! guard.record(&stop).unwrap(); // record it as applied
//! assert!(guard.check(&stop).is_err()); // a repeat is a Duplicate
//! assert_eq!(guard.last_applied(), Some(2));
//! ```
//!
//! A `Hello` the device refuses (`BadVersion`, `BadSchema`) is not
//! recorded, so the session before it goes on. Numbers do not wrap: after
//! `u32::MAX` every frame is a duplicate until the host's next `Hello`.

use crate::msg::{Frame, HostMsg, NackReason};

/// The last host frame applied in the current session (see the module
/// docs). Pure bookkeeping: it moves nothing and sends nothing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SeqGuard {
    /// The sequence number of the last frame applied, `None` before the
    /// first session.
    last: Option<u32>,
}

/// Why a frame may be applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Admit {
    /// A `Hello`: it starts a new session.
    NewSession,
    /// A frame of the current session, numbered after the last one applied.
    InOrder,
}

/// Why a frame must not be applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refuse {
    /// No `Hello` has been applied since the device started (or since
    /// [`SeqGuard::end_session`]).
    NoSession,
    /// Its number is not above the last one applied in this session: a
    /// repeat or a stale frame.
    Duplicate {
        /// The last number applied.
        last: u32,
    },
}

impl Refuse {
    /// The reason to send back in a `Nack`: `NotConfigured` without a
    /// session, `Duplicate` for a repeat.
    pub const fn nack_reason(self) -> NackReason {
        match self {
            Refuse::NoSession => NackReason::NotConfigured,
            Refuse::Duplicate { .. } => NackReason::Duplicate,
        }
    }
}

impl SeqGuard {
    /// A guard with no session (a device just started).
    pub const fn new() -> Self {
        SeqGuard { last: None }
    }

    /// Whether `frame` may be applied now. Changes nothing.
    pub fn check(&self, frame: &Frame<HostMsg>) -> Result<Admit, Refuse> {
        self.check_seq(frame.seq, matches!(frame.msg, HostMsg::Hello { .. }))
    }

    /// Record `frame` as applied: a `Hello` starts a new session at its
    /// number, any other frame advances the last number applied. Checks
    /// first, and changes nothing when the check refuses, so a misuse can
    /// never move the session backwards.
    pub fn record(&mut self, frame: &Frame<HostMsg>) -> Result<Admit, Refuse> {
        self.record_seq(frame.seq, matches!(frame.msg, HostMsg::Hello { .. }))
    }

    /// [`check`](Self::check) by number: `hello` says whether the frame is
    /// a `Hello`.
    pub const fn check_seq(&self, seq: u32, hello: bool) -> Result<Admit, Refuse> {
        if hello {
            return Ok(Admit::NewSession);
        }
        match self.last {
            None => Err(Refuse::NoSession),
            Some(last) if seq > last => Ok(Admit::InOrder),
            Some(last) => Err(Refuse::Duplicate { last }),
        }
    }

    /// [`record`](Self::record) by number: `hello` says whether the frame
    /// is a `Hello`.
    pub const fn record_seq(&mut self, seq: u32, hello: bool) -> Result<Admit, Refuse> {
        let admit = self.check_seq(seq, hello);
        if admit.is_ok() {
            self.last = Some(seq);
        }
        admit
    }

    /// The number of the last frame applied in this session (the `Hello`'s
    /// own until another is applied); `None` without a session. What
    /// `Telemetry::last_applied` reports.
    pub const fn last_applied(&self) -> Option<u32> {
        self.last
    }

    /// End the session (a link lost for good, a watchdog reset): until the
    /// next `Hello` every frame is refused.
    pub const fn end_session(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{PROTOCOL_VERSION, SCHEMA_HASH};

    fn hello(seq: u32) -> Frame<HostMsg> {
        Frame { seq, msg: HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session: 1 } }
    }

    fn stop(seq: u32) -> Frame<HostMsg> {
        Frame { seq, msg: HostMsg::Stop }
    }

    #[test]
    fn nothing_before_the_first_hello() {
        let mut g = SeqGuard::new();
        assert_eq!(g.check(&stop(1)), Err(Refuse::NoSession));
        assert_eq!(g.record(&stop(1)), Err(Refuse::NoSession));
        assert_eq!(g.last_applied(), None);
        assert_eq!(Refuse::NoSession.nack_reason(), NackReason::NotConfigured);
    }

    #[test]
    fn in_order_frames_apply_once() {
        let mut g = SeqGuard::new();
        assert_eq!(g.record(&hello(1)), Ok(Admit::NewSession));
        assert_eq!(g.last_applied(), Some(1));
        // The Hello's own number is taken: the next must be above it.
        assert_eq!(g.check(&stop(1)), Err(Refuse::Duplicate { last: 1 }));
        for seq in 2..10 {
            assert_eq!(g.record(&stop(seq)), Ok(Admit::InOrder));
            assert_eq!(g.record(&stop(seq)), Err(Refuse::Duplicate { last: seq }));
            assert_eq!(g.last_applied(), Some(seq));
        }
        assert_eq!(Refuse::Duplicate { last: 3 }.nack_reason(), NackReason::Duplicate);
    }

    #[test]
    fn stale_frames_are_refused_and_gaps_are_allowed() {
        let mut g = SeqGuard::new();
        g.record(&hello(1)).unwrap();
        assert_eq!(g.record(&stop(5)), Ok(Admit::InOrder));
        // A frame lost on the way (4) arriving late is stale.
        assert_eq!(g.check(&stop(4)), Err(Refuse::Duplicate { last: 5 }));
        assert_eq!(g.record(&stop(4)), Err(Refuse::Duplicate { last: 5 }));
        assert_eq!(g.last_applied(), Some(5));
        assert_eq!(g.record(&stop(100)), Ok(Admit::InOrder));
    }

    #[test]
    fn check_changes_nothing() {
        let mut g = SeqGuard::new();
        g.record(&hello(1)).unwrap();
        assert_eq!(g.check(&stop(2)), Ok(Admit::InOrder));
        assert_eq!(g.last_applied(), Some(1));
        // Passed the check but refused for another reason: never recorded,
        // so the host may send its next frame with any higher number.
        assert_eq!(g.record(&stop(3)), Ok(Admit::InOrder));
    }

    #[test]
    fn hello_starts_a_new_session_at_its_number() {
        let mut g = SeqGuard::new();
        g.record(&hello(1)).unwrap();
        g.record(&stop(50)).unwrap();
        // A new session may restart low...
        assert_eq!(g.record(&hello(1)), Ok(Admit::NewSession));
        assert_eq!(g.last_applied(), Some(1));
        assert_eq!(g.record(&stop(2)), Ok(Admit::InOrder));
        // ...or anywhere, and a Hello is taken whatever the number.
        assert_eq!(g.check(&hello(0)), Ok(Admit::NewSession));
        assert_eq!(g.record(&hello(700)), Ok(Admit::NewSession));
        assert_eq!(g.check(&stop(700)), Err(Refuse::Duplicate { last: 700 }));
        assert_eq!(g.check(&stop(701)), Ok(Admit::InOrder));
    }

    #[test]
    fn the_end_of_the_numbers_needs_a_new_hello() {
        let mut g = SeqGuard::new();
        g.record(&hello(u32::MAX - 1)).unwrap();
        assert_eq!(g.record(&stop(u32::MAX)), Ok(Admit::InOrder));
        assert_eq!(g.check(&stop(u32::MAX)), Err(Refuse::Duplicate { last: u32::MAX }));
        assert_eq!(g.check(&stop(0)), Err(Refuse::Duplicate { last: u32::MAX }));
        assert_eq!(g.record(&hello(1)), Ok(Admit::NewSession));
        assert_eq!(g.check(&stop(2)), Ok(Admit::InOrder));
    }

    #[test]
    fn end_session_refuses_until_hello() {
        let mut g = SeqGuard::new();
        g.record(&hello(1)).unwrap();
        g.end_session();
        assert_eq!(g.check(&stop(2)), Err(Refuse::NoSession));
        assert_eq!(g.last_applied(), None);
        assert_eq!(g.record(&hello(1)), Ok(Admit::NewSession));
    }

    #[test]
    fn by_number_matches_by_frame() {
        let mut a = SeqGuard::new();
        let mut b = SeqGuard::new();
        for (seq, is_hello) in [(3, false), (1, true), (1, false), (2, false), (9, true), (8, false), (10, false)] {
            let frame = if is_hello { hello(seq) } else { stop(seq) };
            assert_eq!(a.record(&frame), b.record_seq(seq, is_hello));
            assert_eq!(a, b);
        }
    }
}
