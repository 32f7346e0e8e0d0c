//! # vine-plan
//!
//! From a target pose and a scene to the steer / grow / lock sequence that
//! brings a shape-locking vine robot's tip there, with every actuator's set
//! point. This is what shape locking is for (the paper's Fig. 1: one target
//! approached from several orientations).
//!
//! ## How it searches
//!
//! 1. **No lock** first: the single arcs through the target position whose
//!    heading is within the tolerance.
//! 2. **One lock, exactly**: for a target pose the two-segment solutions are
//!    a one-parameter family in the first bend (see [`ik`]); it is sampled
//!    densely (512 first bends per branch of the total bend), each member
//!    hits the target exactly, and members outside the limits (side-arc
//!    ratio, lengths, L_max, lock pitch if set: then the exact roots of
//!    L1 = n pitch are used) are dropped.
//! 3. **More locks**: prefixes of k - 1 segments from the workspace
//!    engine's pose-set propagation (a 40 x 21 grid), ranked by how much
//!    length they leave beyond the distance to the target, each completed by
//!    the exact one-lock family.
//!
//! Among the shapes that reach the target, those whose body comes closer
//! than w to an obstacle (exact arc-to-obstacle distance, not samples) or
//! whose locks cannot hold at the allowed locking pressure are dropped; the
//! rest are ranked by the documented cost: the shortest body, counting all
//! within 10 mm of the shortest as equal; then the largest clearance,
//! counting all within 2 mm as equal; then the largest hold margin.
//!
//! ## The plan (schema `vine-plan/1`)
//!
//! [`Plan`] serialises to JSON with, at top level: `schema`, `reachable`,
//! `robot`, `scene`, `target` {`x_m`, `y_m`, `phi_deg`}, `tolerance`,
//! `locks`, `segments` (base to tip: `material_length_m`, `tendon_a_m`,
//! `tendon_b_m` are docs/MODEL.md's L, dA, dB; bend, neutral length and curvature
//! are given for readers), `tip` (predicted), `tip_error`, `clearance_m`
//! (null without obstacles), `hold` (per locked segment: required tension at
//! the grow pressure, available friction, margin), `pressures` (hold, grow,
//! locking, kPa), `total_time_s`, `steps`, `failure` and `search`.
//!
//! Each step has `action` (`steer`, `grow`, `lock`), `segment`, `length_m`,
//! `duration_s`, `targets` (tendon A/B reel displacement and angle, main reel
//! payout, both locking reels' payout, main and locking pressure: the set
//! points at the end of the step), `tendon_tension_n`, `shape` (the body
//! after the step) and `tip`. The hardware does, per segment: steer (take up
//! the tendon command; after a lock this releases the locked bend), grow
//! (main pressure at the grow pressure for `duration_s` = length / growth
//! speed, the active tendon paying in with the growth so the segment keeps
//! one curvature, then back to the hold pressure), lock (locking reels pay
//! out twice the locked length, at the locking pressure: the hold check's
//! minimum at the grow pressure plus 3 kPa, capped at the robot's maximum
//! and never below its `locking.min_pressure`: [`plan::locking_pressure`]).
//! Replaying the steps through `vine_model::RobotState` is valid at every
//! step; the tests do it.
#![deny(missing_docs)]

pub mod ik;
pub mod plan;
mod search;

pub use plan::{
    Action, Execution, HoldOut, LOCKING_PRESSURE_MARGIN, PoseOut, Pressures, SCHEMA, SegmentOut, Step, Targets, execute,
};
/// A scene of ten obstacle segments around the workspace, used by the
/// planner benchmarks (`cargo bench -p vine-plan`, `vine bench plan`).
pub fn clutter_scene() -> vine_model::Scene {
    use vine_model::{Obstacle, Point2, Pose, Region, Scene};
    let seg = |ax, ay, bx, by| Obstacle::Segment { a: Point2::new(ax, ay), b: Point2::new(bx, by) };
    Scene {
        name: "clutter10".into(),
        base: Pose::BASE,
        obstacles: vec![
            seg(-0.15, -0.10, -0.15, 0.20),
            seg(-0.15, 0.30, -0.15, 0.80),
            seg(0.20, 0.05, 0.30, 0.15),
            seg(0.25, 0.30, 0.40, 0.30),
            seg(-0.35, 0.10, -0.45, 0.20),
            seg(0.05, 0.45, 0.15, 0.50),
            seg(-0.05, 0.55, 0.05, 0.60),
            seg(0.30, 0.45, 0.35, 0.55),
            seg(-0.30, 0.50, -0.20, 0.55),
            seg(0.40, 0.05, 0.45, -0.05),
        ],
        region: Region::All,
    }
}

pub use search::{
    Failure, MAX_FAMILY_CANDIDATES, Nearest, Plan, PlanError, PlanOptions, PlanRequest, Reason, SearchStats,
    TOLERANCE_EPSILON, TipError, Tolerance, plan, plan_observed,
};
