//! The plan document: what the hardware does, in order, with actuator
//! targets (schema `vine-plan/1`, see the crate docs).

use serde::Serialize;
use vine_model::statics::hold_check;
use vine_model::{GrowthLaw, Pose, RobotParams, RobotState, Scene, Segment, StateError};

/// Locking pressure above the hold check's minimum (Pa).
pub const LOCKING_PRESSURE_MARGIN: f64 = 3_000.0;

/// The version of the plan document.
pub const SCHEMA: &str = "vine-plan/1";

/// A pose in people's units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PoseOut {
    /// x (m).
    pub x_m: f64,
    /// y (m).
    pub y_m: f64,
    /// Approach angle (deg).
    pub phi_deg: f64,
}

impl From<Pose> for PoseOut {
    fn from(p: Pose) -> Self {
        PoseOut { x_m: p.x, y_m: p.y, phi_deg: p.phi.to_degrees() }
    }
}

/// A segment as the hardware sets it (docs/MODEL.md section 3: L, dA, dB), with
/// its geometry for readers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SegmentOut {
    /// Material length L (m).
    pub material_length_m: f64,
    /// Tendon A displacement dA (m, <= 0).
    pub tendon_a_m: f64,
    /// Tendon B displacement dB (m, <= 0).
    pub tendon_b_m: f64,
    /// Bend (deg).
    pub bend_deg: f64,
    /// Neutral length (m).
    pub neutral_length_m: f64,
    /// Curvature (1/m).
    pub curvature_per_m: f64,
}

impl SegmentOut {
    /// Of a segment for tendon offset `r`.
    pub fn of(s: &Segment, r: f64) -> Self {
        let a = s.arc(r);
        SegmentOut {
            material_length_m: s.length,
            tendon_a_m: s.tendons.a,
            tendon_b_m: s.tendons.b,
            bend_deg: a.bend.to_degrees(),
            neutral_length_m: a.length,
            curvature_per_m: a.curvature(),
        }
    }
}

/// Every actuator's set point after a step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Targets {
    /// Tendon A reel displacement (m): the sum over all segments.
    pub tendon_a_m: f64,
    /// Tendon B reel displacement (m).
    pub tendon_b_m: f64,
    /// Tendon A reel angle (rad; negative winds in).
    pub tendon_a_reel_rad: f64,
    /// Tendon B reel angle (rad).
    pub tendon_b_reel_rad: f64,
    /// Main reel payout (m): twice the everted length.
    pub main_reel_m: f64,
    /// Locking reel A payout (m): twice the locked length.
    pub locking_reel_a_m: f64,
    /// Locking reel B payout (m).
    pub locking_reel_b_m: f64,
    /// Main body pressure (kPa).
    pub main_pressure_kpa: f64,
    /// Locking body pressure (kPa; 0 before the first lock).
    pub locking_pressure_kpa: f64,
}

/// What a step does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Set the free segment's tendons (after a lock: release the old bend
    /// and steer the new free segment).
    Steer,
    /// Evert the free segment to its length at the grow pressure, the
    /// active tendon following the length (constant curvature).
    Grow,
    /// Grow both locking bodies to the tip at the locking pressure.
    Lock,
}

/// One step of the plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Step {
    /// Position in the sequence.
    pub index: usize,
    /// What it does.
    pub action: Action,
    /// The segment it acts on (0 = base).
    pub segment: usize,
    /// Free segment length at the end (m) for grow; locked length for lock.
    pub length_m: f64,
    /// Estimated duration (s).
    pub duration_s: f64,
    /// Set points at the end of the step.
    pub targets: Targets,
    /// Tendon tension needed at the reel to hold the free segment's bend
    /// (N, capstan friction over the locked turning included).
    pub tendon_tension_n: f64,
    /// The body after the step, base first.
    pub shape: Vec<SegmentOut>,
    /// Its tip (world frame).
    pub tip: PoseOut,
    /// One line for people.
    pub note: String,
}

/// Hold of one locked segment at the plan's pressures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HoldOut {
    /// Locked segment (0 = base).
    pub segment: usize,
    /// Tension the lock must carry (N) at the grow pressure.
    pub required_tension_n: f64,
    /// Friction available at the locking pressure (N).
    pub available_friction_n: f64,
    /// available - required (N).
    pub margin_n: f64,
    /// Locking pressure this segment needs at least (kPa).
    pub min_locking_pressure_kpa: f64,
}

/// The pressures the plan uses (kPa).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pressures {
    /// Main pressure while steering and locking.
    pub hold_kpa: f64,
    /// Main pressure while growing.
    pub grow_kpa: f64,
    /// Locking pressure (0 without locks).
    pub locking_kpa: f64,
}

/// The result of replaying a chain of segments as hardware steps.
#[derive(Clone, Debug, PartialEq)]
pub struct Execution {
    /// The steps.
    pub steps: Vec<Step>,
    /// Hold of each locked segment.
    pub hold: Vec<HoldOut>,
    /// Pressures.
    pub pressures: Pressures,
    /// Sum of the step durations (s).
    pub total_time_s: f64,
}

/// Why a chain cannot be executed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExecError {
    /// A transition the state machine refuses.
    #[error("{0}")]
    State(#[from] StateError),
    /// The locks need more pressure than allowed.
    #[error("the locks need {needed_kpa:.1} kPa of locking pressure, above the allowed {max_kpa:.1} kPa")]
    CannotHold {
        /// Needed (kPa).
        needed_kpa: f64,
        /// Allowed (kPa).
        max_kpa: f64,
    },
}

/// The locking pressure a plan uses when the hold check needs `min` (Pa,
/// at most the robot's maximum): the minimum plus
/// [`LOCKING_PRESSURE_MARGIN`], capped at `locking.max_pressure`, and never
/// below `locking.min_pressure` (a locking body is not everted and stiff
/// below it). Validation keeps the minimum at or below the maximum.
pub fn locking_pressure(params: &RobotParams, min: f64) -> f64 {
    (min + LOCKING_PRESSURE_MARGIN).min(params.max_locking_pressure).max(params.min_locking_pressure)
}

/// The locking pressure (Pa) and the smallest hold margin (N) of locked
/// segments, without building a state: what [`locking_for`] gives, for
/// ranking many candidates.
pub fn hold_margin<'a>(
    params: &RobotParams,
    locked: impl Iterator<Item = &'a Segment> + Clone,
) -> Result<(f64, f64), ExecError> {
    use vine_model::statics::span_hold;
    let r = params.tendon_offset;
    let span = |s: &Segment| {
        let (a, b) = s.side_arcs();
        span_hold(params, params.grow_pressure, s.bend(r), a.min(b), None)
    };
    let mut min = 0.0f64;
    let mut any = false;
    for s in locked.clone() {
        any = true;
        match span(s).min_locking_pressure {
            Some(p) => min = min.max(p),
            None => {
                return Err(ExecError::CannotHold {
                    needed_kpa: f64::INFINITY,
                    max_kpa: params.max_locking_pressure / 1e3,
                });
            }
        }
    }
    if !any {
        return Ok((0.0, f64::INFINITY));
    }
    if min > params.max_locking_pressure {
        return Err(ExecError::CannotHold { needed_kpa: min / 1e3, max_kpa: params.max_locking_pressure / 1e3 });
    }
    let pl = locking_pressure(params, min);
    let margin = locked
        .map(|s| {
            let (a, b) = s.side_arcs();
            let h = span_hold(params, params.grow_pressure, s.bend(r), a.min(b), Some(pl));
            h.margin.unwrap_or(f64::INFINITY)
        })
        .fold(f64::INFINITY, f64::min);
    Ok((pl, margin))
}

/// The locking pressure for a chain (Pa) and each locked segment's hold, at
/// main pressure `grow_pressure` (the highest the locks see: the next
/// segment grows at it). `Err` when no allowed pressure holds.
pub fn locking_for(params: &RobotParams, segments: &[Segment]) -> Result<(f64, Vec<HoldOut>), ExecError> {
    let Some((free, locked)) = segments.split_last() else { return Ok((0.0, Vec::new())) };
    if locked.is_empty() {
        return Ok((0.0, Vec::new()));
    }
    let state = RobotState::from_segments(locked.to_vec(), *free, params)?;
    let probe = hold_check(params, &state, params.grow_pressure, 0.0);
    let Some(min) = probe.min_locking_pressure else {
        return Err(ExecError::CannotHold { needed_kpa: f64::INFINITY, max_kpa: params.max_locking_pressure / 1e3 });
    };
    if min > params.max_locking_pressure {
        return Err(ExecError::CannotHold { needed_kpa: min / 1e3, max_kpa: params.max_locking_pressure / 1e3 });
    }
    let pl = locking_pressure(params, min);
    let check = hold_check(params, &state, params.grow_pressure, pl);
    let hold = check
        .segments
        .iter()
        .enumerate()
        .map(|(i, s)| HoldOut {
            segment: i,
            required_tension_n: s.required_tension,
            available_friction_n: s.available_friction.unwrap_or(0.0),
            margin_n: s.margin.unwrap_or(0.0),
            min_locking_pressure_kpa: s.min_locking_pressure.unwrap_or(f64::INFINITY) / 1e3,
        })
        .collect();
    Ok((pl, hold))
}

/// Replay `segments` (base first; all but the last get locked) through the
/// robot state machine as steer / grow / lock steps, with actuator targets,
/// predicted shapes and durations. Every step is a transition the model
/// accepts, so the plan respects every limit.
pub fn execute(params: &RobotParams, scene: &Scene, segments: &[Segment]) -> Result<Execution, ExecError> {
    let r = params.tendon_offset;
    let (pl, hold) = locking_for(params, segments)?;
    let law = GrowthLaw::of(params);
    let mut state = RobotState::new();
    let mut steps = Vec::new();
    let mut total = 0.0;
    let mut locking_now = 0.0;
    let k = segments.len().saturating_sub(1);
    let mut push = |state: &RobotState,
                    action: Action,
                    segment: usize,
                    length: f64,
                    duration: f64,
                    main: f64,
                    lp: f64,
                    note: String| {
        let reel = state.reel_tendon_displacement();
        let locked = state.locked_length();
        let check = hold_check(params, state, params.hold_pressure, lp);
        let tendon = if state.free().bend(r) == 0.0 { 0.0 } else { check.free_tendon_tension };
        let targets = Targets {
            tendon_a_m: reel.a,
            tendon_b_m: reel.b,
            tendon_a_reel_rad: vine_model::growth::tendon_reel_angle(reel.a, params.tendon_reel_radius),
            tendon_b_reel_rad: vine_model::growth::tendon_reel_angle(reel.b, params.tendon_reel_radius),
            main_reel_m: vine_model::growth::reel_payout(state.everted_length()),
            locking_reel_a_m: vine_model::growth::reel_payout(locked),
            locking_reel_b_m: vine_model::growth::reel_payout(locked),
            main_pressure_kpa: main / 1e3,
            locking_pressure_kpa: lp / 1e3,
        };
        total += duration;
        let shape: Vec<SegmentOut> =
            state.segments().filter(|s| s.length > 0.0).map(|s| SegmentOut::of(s, r)).collect();
        steps.push(Step {
            index: steps.len(),
            action,
            segment,
            length_m: length,
            duration_s: duration,
            targets,
            tendon_tension_n: tendon,
            shape,
            tip: scene.base.compose(state.tip(r)).into(),
            note,
        });
    };
    for (i, seg) in segments.iter().enumerate() {
        if seg.length <= 0.0 {
            continue;
        }
        // Steer: at zero free length the tendons only take up their
        // command; the displacement follows the growth.
        let before = state.reel_tendon_displacement();
        let arc = seg.arc(r);
        push(
            &state,
            Action::Steer,
            i,
            0.0,
            0.0,
            params.hold_pressure,
            locking_now,
            if i == 0 {
                format!("set segment {i} to bend {:.1} deg over its length", arc.bend.to_degrees())
            } else {
                format!("release the locked bend and steer segment {i} to {:.1} deg", arc.bend.to_degrees())
            },
        );
        state.grow_steered(seg.length, seg.tendons, params)?;
        let after = state.reel_tendon_displacement();
        let tendon_move = (after.a - before.a).abs().max((after.b - before.b).abs());
        let grow_time = law.time_to_grow(seg.length, params.grow_pressure).unwrap_or(f64::INFINITY);
        let duration = grow_time.max(tendon_move / params.tendon_speed);
        push(
            &state,
            Action::Grow,
            i,
            state.free().length,
            duration,
            params.hold_pressure,
            locking_now,
            format!(
                "grow {:.1} mm at {:.1} kPa ({:.1} mm/s), tendons following, then back to {:.1} kPa",
                seg.length * 1e3,
                params.grow_pressure / 1e3,
                law.speed(params.grow_pressure) * 1e3,
                params.hold_pressure / 1e3
            ),
        );
        if i < k {
            let advance = seg.length;
            state.lock(params)?;
            locking_now = pl;
            push(
                &state,
                Action::Lock,
                i,
                state.locked_length(),
                advance / params.locking_speed,
                params.hold_pressure,
                locking_now,
                format!(
                    "grow the locking bodies {:.1} mm to the tip at {:.1} kPa (reels pay out {:.1} mm each)",
                    advance * 1e3,
                    pl / 1e3,
                    2.0 * advance * 1e3
                ),
            );
        }
    }
    Ok(Execution {
        steps,
        hold,
        pressures: Pressures {
            hold_kpa: params.hold_pressure / 1e3,
            grow_kpa: params.grow_pressure / 1e3,
            locking_kpa: pl / 1e3,
        },
        total_time_s: total,
    })
}
