//! Robot state and lock events (docs/MODEL.md section 4).
//!
//! The robot is a locked prefix of segments plus one free distal segment.
//! Grow, steer, lock, unlock and retract are transitions that refuse what the
//! hardware cannot do; a refusal is a [`StateError`] naming the quantity, its
//! value and its limit, and leaves the state unchanged.
//!
//! Modelling choices (not in the paper, written down here):
//! - growing keeps the free segment's tendon displacements, so its bend angle
//!   is kept and its curvature falls (tendons are held by their reels);
//! - locking part of the free segment splits it at constant curvature: the
//!   tendon displacements divide in proportion to length;
//! - unlocking merges the last locked segment into the free one, adding
//!   lengths and tendon displacements: the released part takes the free
//!   segment's single curvature, so the tip moves;
//! - retracting shortens only the free segment; retracting into a locked
//!   segment needs an unlock first.

use alloc::vec::Vec;
use core::fmt;

use crate::kinematics::{Arc, Segment, TendonDisplacement};
use crate::math::Pose;
use crate::params::RobotParams;

/// Relative tolerance for lock-pitch multiples and length limits.
const LENGTH_TOL: f64 = 1e-9;

/// Which tendon (or side arc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Side {
    /// Tendon A, -x side.
    A,
    /// Tendon B, +x side.
    B,
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Side::A => "A",
            Side::B => "B",
        })
    }
}

/// A transition the hardware cannot do. Lengths are metres.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum StateError {
    /// A requested quantity is NaN or infinite.
    NotFinite {
        /// The quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// A length that must be positive is not.
    NotPositive {
        /// The quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// A tendon displacement above zero (a tendon cannot push).
    TendonLengthened {
        /// The tendon.
        side: Side,
        /// Its displacement.
        value: f64,
    },
    /// A side arc shorter than rho times the segment length.
    SideArcTooShort {
        /// The side.
        side: Side,
        /// Side arc length L + d.
        arc: f64,
        /// rho * L.
        min: f64,
    },
    /// Growing past L_max.
    TooLong {
        /// Everted length requested.
        length: f64,
        /// L_max.
        max: f64,
    },
    /// Steering a segment that is locked.
    SegmentLocked {
        /// The segment asked for (0 = base).
        index: usize,
        /// Locked segments.
        locked: usize,
    },
    /// A segment index beyond the tip.
    NoSuchSegment {
        /// The segment asked for.
        index: usize,
        /// Segments there are.
        count: usize,
    },
    /// Locking beyond the everted tip.
    LockPastTip {
        /// Lock length requested, from the base.
        requested: f64,
        /// Everted length.
        tip: f64,
    },
    /// Locking to a length at or before the current lock point.
    LockNotBeyondLocked {
        /// Lock length requested.
        requested: f64,
        /// Current locked length.
        locked: f64,
    },
    /// A lock length that is not a multiple of the lock pitch.
    OffPitch {
        /// Lock length requested.
        requested: f64,
        /// Lock pitch.
        pitch: f64,
    },
    /// Unlocking with nothing locked.
    NothingLocked,
    /// Retracting more than the free segment holds.
    RetractIntoLock {
        /// Retraction requested.
        requested: f64,
        /// Free segment length.
        free: f64,
    },
}

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mm = |v: f64| v * 1e3;
        match *self {
            StateError::NotFinite { quantity, value } => write!(f, "{quantity} is {value}; a finite value is required"),
            StateError::NotPositive { quantity, value } => {
                write!(f, "{quantity} is {} mm; it must be > 0 mm", mm(value))
            }
            StateError::TendonLengthened { side, value } => {
                write!(f, "tendon {side} displacement is {} mm; tendons only shorten, so it must be <= 0 mm", mm(value))
            }
            StateError::SideArcTooShort { side, arc, min } => {
                write!(f, "side arc {side} would be {:.3} mm, shorter than rho x L = {:.3} mm", mm(arc), mm(min))
            }
            StateError::TooLong { length, max } => {
                write!(f, "everted length would be {:.3} mm, past L_max = {:.3} mm", mm(length), mm(max))
            }
            StateError::SegmentLocked { index, locked } => write!(
                f,
                "segment {index} is locked (segments 0..{locked} are); only segment {locked}, the free one, can be steered"
            ),
            StateError::NoSuchSegment { index, count } => {
                write!(f, "segment {index} does not exist; the robot has segments 0..{count}")
            }
            StateError::LockPastTip { requested, tip } => write!(
                f,
                "lock length {:.3} mm is past the tip at {:.3} mm; lock at most to the tip",
                mm(requested),
                mm(tip)
            ),
            StateError::LockNotBeyondLocked { requested, locked } => {
                write!(f, "lock length {:.3} mm is not beyond the locked length {:.3} mm", mm(requested), mm(locked))
            }
            StateError::OffPitch { requested, pitch } => {
                write!(f, "lock length {:.3} mm is not a multiple of the lock pitch {:.3} mm", mm(requested), mm(pitch))
            }
            StateError::NothingLocked => f.write_str("nothing is locked, so there is nothing to unlock"),
            StateError::RetractIntoLock { requested, free } => write!(
                f,
                "retracting {:.3} mm would reach into the locked part; the free segment is {:.3} mm (unlock first)",
                mm(requested),
                mm(free)
            ),
        }
    }
}

impl core::error::Error for StateError {}

/// Everted segments: a locked prefix and one free distal segment.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RobotState {
    locked: Vec<Segment>,
    free: Segment,
}

/// Check that one segment is physically possible: finite, L >= 0, tendon
/// displacements <= 0, side arcs >= rho L.
pub fn check_segment(seg: &Segment, rho: f64) -> Result<(), StateError> {
    for (quantity, value) in [
        ("segment length", seg.length),
        ("tendon A displacement", seg.tendons.a),
        ("tendon B displacement", seg.tendons.b),
    ] {
        if !value.is_finite() {
            return Err(StateError::NotFinite { quantity, value });
        }
    }
    if seg.length < 0.0 {
        return Err(StateError::NotPositive { quantity: "segment length", value: seg.length });
    }
    for (side, d) in [(Side::A, seg.tendons.a), (Side::B, seg.tendons.b)] {
        if d > 0.0 {
            return Err(StateError::TendonLengthened { side, value: d });
        }
        let arc = seg.length + d;
        let min = rho * seg.length;
        // Tolerate rounding at the limit itself (a side exactly at rho L).
        if arc < min - LENGTH_TOL * seg.length.max(1e-3) {
            return Err(StateError::SideArcTooShort { side, arc, min });
        }
    }
    Ok(())
}

impl RobotState {
    /// Nothing everted.
    pub fn new() -> Self {
        RobotState::default()
    }

    /// A state from locked segments and a free one, checked against `params`.
    pub fn from_segments(locked: Vec<Segment>, free: Segment, params: &RobotParams) -> Result<Self, StateError> {
        let state = RobotState { locked, free };
        state.check(params)?;
        Ok(state)
    }

    /// Locked segments, base first.
    pub fn locked(&self) -> &[Segment] {
        &self.locked
    }

    /// The free distal segment.
    pub fn free(&self) -> &Segment {
        &self.free
    }

    /// All segments, base first; the last is the free one.
    pub fn segments(&self) -> impl Iterator<Item = &Segment> {
        self.locked.iter().chain(core::iter::once(&self.free))
    }

    /// Arcs of all segments (including an empty free segment).
    pub fn arcs(&self, r: f64) -> Vec<Arc> {
        self.segments().map(|s| s.arc(r)).collect()
    }

    /// Tip pose.
    pub fn tip(&self, r: f64) -> Pose {
        crate::kinematics::tip_pose(&self.arcs(r))
    }

    /// Everted material length (m).
    pub fn everted_length(&self) -> f64 {
        self.locked_length() + self.free.length
    }

    /// Material length of the locked prefix (m).
    pub fn locked_length(&self) -> f64 {
        self.locked.iter().map(|s| s.length).sum()
    }

    /// Check every limit: each segment possible, total <= L_max.
    pub fn check(&self, params: &RobotParams) -> Result<(), StateError> {
        for seg in self.segments() {
            check_segment(seg, params.min_side_arc_ratio)?;
        }
        let length = self.everted_length();
        if length > params.max_length * (1.0 + LENGTH_TOL) {
            return Err(StateError::TooLong { length, max: params.max_length });
        }
        Ok(())
    }

    fn finite(quantity: &'static str, value: f64) -> Result<(), StateError> {
        if value.is_finite() { Ok(()) } else { Err(StateError::NotFinite { quantity, value }) }
    }

    /// Evert `dl` (m, > 0) more material into the free segment, keeping its
    /// tendon displacements.
    pub fn grow(&mut self, dl: f64, params: &RobotParams) -> Result<(), StateError> {
        self.grow_steered(dl, self.free.tendons, params)
    }

    /// Evert `dl` (m, > 0) more into the free segment while steering it, so
    /// that it ends with tendon displacements `tendons`. The displacements
    /// move in proportion to the growth, so a segment grown from nothing
    /// keeps one curvature throughout: docs/MODEL.md section 4's "each segment
    /// grows at its final curvature". The limits are linear in (length,
    /// displacement), so a valid start and end make every state between
    /// them valid.
    pub fn grow_steered(
        &mut self,
        dl: f64,
        tendons: TendonDisplacement,
        params: &RobotParams,
    ) -> Result<(), StateError> {
        Self::finite("growth", dl)?;
        if dl <= 0.0 {
            return Err(StateError::NotPositive { quantity: "growth", value: dl });
        }
        let length = self.everted_length() + dl;
        if length > params.max_length * (1.0 + LENGTH_TOL) {
            return Err(StateError::TooLong { length, max: params.max_length });
        }
        let free = Segment { length: self.free.length + dl, tendons };
        check_segment(&free, params.min_side_arc_ratio)?;
        self.free = free;
        Ok(())
    }

    /// Invert `dl` (m, > 0) of the free segment back into the base.
    pub fn retract(&mut self, dl: f64, params: &RobotParams) -> Result<(), StateError> {
        Self::finite("retraction", dl)?;
        if dl <= 0.0 {
            return Err(StateError::NotPositive { quantity: "retraction", value: dl });
        }
        if dl > self.free.length * (1.0 + LENGTH_TOL) {
            return Err(StateError::RetractIntoLock { requested: dl, free: self.free.length });
        }
        let mut free = self.free;
        free.length = (free.length - dl).max(0.0);
        check_segment(&free, params.min_side_arc_ratio)?;
        self.free = free;
        Ok(())
    }

    /// Set the free segment's tendon displacements.
    pub fn steer(&mut self, tendons: TendonDisplacement, params: &RobotParams) -> Result<(), StateError> {
        self.steer_segment(self.locked.len(), tendons, params)
    }

    /// Set segment `index`'s tendon displacements; refused unless it is the
    /// free segment.
    pub fn steer_segment(
        &mut self,
        index: usize,
        tendons: TendonDisplacement,
        params: &RobotParams,
    ) -> Result<(), StateError> {
        let count = self.locked.len() + 1;
        if index >= count {
            return Err(StateError::NoSuchSegment { index, count });
        }
        if index < self.locked.len() {
            return Err(StateError::SegmentLocked { index, locked: self.locked.len() });
        }
        let free = Segment { length: self.free.length, tendons };
        check_segment(&free, params.min_side_arc_ratio)?;
        self.free = free;
        Ok(())
    }

    /// Grow the locking bodies to the tip: the free segment becomes locked
    /// and a new, empty free segment starts.
    pub fn lock(&mut self, params: &RobotParams) -> Result<(), StateError> {
        self.lock_to(self.everted_length(), params)
    }

    /// Grow the locking bodies to `length` (m from the base, along the
    /// material), freezing everything before it.
    pub fn lock_to(&mut self, length: f64, params: &RobotParams) -> Result<(), StateError> {
        Self::finite("lock length", length)?;
        let tip = self.everted_length();
        let locked = self.locked_length();
        let tol = LENGTH_TOL * tip.max(1e-3);
        if length > tip + tol {
            return Err(StateError::LockPastTip { requested: length, tip });
        }
        if length <= locked + tol {
            return Err(StateError::LockNotBeyondLocked { requested: length, locked });
        }
        if let Some(pitch) = params.lock_pitch {
            let n = libm::round(length / pitch);
            if (length - n * pitch).abs() > 1e-6 * pitch {
                return Err(StateError::OffPitch { requested: length, pitch });
            }
        }
        let part = (length - locked).min(self.free.length);
        let free = self.free;
        if part >= free.length - tol {
            self.locked.push(free);
            self.free = Segment::default();
        } else {
            let f = part / free.length;
            let t = free.tendons;
            self.locked.push(Segment::new(part, TendonDisplacement::new(t.a * f, t.b * f)));
            self.free = Segment::new(free.length - part, TendonDisplacement::new(t.a * (1.0 - f), t.b * (1.0 - f)));
        }
        Ok(())
    }

    /// Retract the locking bodies past the last lock point: the last locked
    /// segment rejoins the free one (lengths and displacements add).
    pub fn unlock(&mut self, params: &RobotParams) -> Result<(), StateError> {
        let last = self.locked.pop().ok_or(StateError::NothingLocked)?;
        let free = self.free;
        let merged = Segment::new(
            last.length + free.length,
            TendonDisplacement::new(last.tendons.a + free.tendons.a, last.tendons.b + free.tendons.b),
        );
        if let Err(e) = check_segment(&merged, params.min_side_arc_ratio) {
            self.locked.push(last);
            return Err(e);
        }
        self.free = merged;
        Ok(())
    }

    /// Tendon displacement each reel holds (m): tendons run the whole body,
    /// so a reel's displacement is the sum over every segment.
    pub fn reel_tendon_displacement(&self) -> TendonDisplacement {
        self.segments()
            .fold(TendonDisplacement::ZERO, |acc, s| TendonDisplacement::new(acc.a + s.tendons.a, acc.b + s.tendons.b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::string::ToString;

    fn p() -> RobotParams {
        RobotParams::ucsb2021()
    }

    #[test]
    fn grow_steer_lock_grow() {
        let p = p();
        let mut s = RobotState::new();
        s.grow(0.2, &p).unwrap();
        s.steer(TendonDisplacement::new(0.0, -0.02), &p).unwrap();
        let theta = s.free().bend(p.tendon_offset);
        s.lock(&p).unwrap();
        assert_eq!(s.locked().len(), 1);
        s.grow(0.1, &p).unwrap();
        s.steer(TendonDisplacement::new(-0.01, 0.0), &p).unwrap();
        let tip = s.tip(p.tendon_offset);
        assert!((tip.phi - (theta - 0.01 / (2.0 * p.tendon_offset))).abs() < 1e-12);
        assert_eq!(
            s.steer_segment(0, TendonDisplacement::ZERO, &p),
            Err(StateError::SegmentLocked { index: 0, locked: 1 })
        );
    }

    #[test]
    fn refusals_name_the_limit() {
        let p = p();
        let mut s = RobotState::new();
        assert!(matches!(s.grow(0.7, &p), Err(StateError::TooLong { .. })));
        s.grow(0.1, &p).unwrap();
        let e = s.steer(TendonDisplacement::new(0.0, -0.06), &p).unwrap_err();
        assert!(matches!(e, StateError::SideArcTooShort { side: Side::B, .. }), "{e:?}");
        assert!(e.to_string().contains("40.000 mm") && e.to_string().contains("50.000 mm"), "{e}");
        assert!(matches!(s.steer(TendonDisplacement::new(0.001, 0.0), &p), Err(StateError::TendonLengthened { .. })));
        assert!(matches!(s.lock_to(0.2, &p), Err(StateError::LockPastTip { .. })));
        assert!(matches!(s.unlock(&p), Err(StateError::NothingLocked)));
        assert!(matches!(s.retract(0.2, &p), Err(StateError::RetractIntoLock { .. })));
        assert!(matches!(s.grow(f64::NAN, &p), Err(StateError::NotFinite { .. })));
        assert!(matches!(s.grow(-0.01, &p), Err(StateError::NotPositive { .. })));
        // Nothing changed.
        assert_eq!(s.everted_length(), 0.1);
    }

    #[test]
    fn partial_lock_keeps_shape_and_unlock_merges() {
        let p = p();
        let mut s = RobotState::new();
        s.grow(0.3, &p).unwrap();
        s.steer(TendonDisplacement::new(0.0, -0.03), &p).unwrap();
        let before = s.tip(p.tendon_offset);
        s.lock_to(0.1, &p).unwrap();
        let after = s.tip(p.tendon_offset);
        assert!((before.x - after.x).abs() < 1e-12 && (before.y - after.y).abs() < 1e-12);
        assert!((before.phi - after.phi).abs() < 1e-12);
        s.unlock(&p).unwrap();
        assert_eq!(s.locked().len(), 0);
        assert!((s.free().tendons.b + 0.03).abs() < 1e-15);
    }

    #[test]
    fn grow_steered_keeps_the_final_curvature() {
        let p = p();
        let mut s = RobotState::new();
        s.grow_steered(0.2, TendonDisplacement::new(0.0, -0.05), &p).unwrap();
        assert!((s.free().curvature(p.tendon_offset) - (0.05 / 0.032) / 0.175).abs() < 1e-12);
        assert!(matches!(
            s.grow_steered(0.1, TendonDisplacement::new(0.0, -0.2), &p),
            Err(StateError::SideArcTooShort { .. })
        ));
        assert_eq!(s.everted_length(), 0.2);
    }

    #[test]
    fn lock_pitch_is_enforced() {
        let mut p = p();
        p.lock_pitch = Some(0.04);
        let mut s = RobotState::new();
        s.grow(0.1, &p).unwrap();
        assert!(matches!(s.lock(&p), Err(StateError::OffPitch { .. })));
        s.lock_to(0.08, &p).unwrap();
        assert!((s.free().length - 0.02).abs() < 1e-15);
    }

    #[test]
    fn reel_displacement_sums_segments() {
        let p = p();
        let mut s = RobotState::new();
        s.grow(0.2, &p).unwrap();
        s.steer(TendonDisplacement::new(-0.01, 0.0), &p).unwrap();
        s.lock(&p).unwrap();
        s.grow(0.2, &p).unwrap();
        s.steer(TendonDisplacement::new(0.0, -0.02), &p).unwrap();
        assert_eq!(s.reel_tendon_displacement(), TendonDisplacement::new(-0.01, -0.02));
    }
}
