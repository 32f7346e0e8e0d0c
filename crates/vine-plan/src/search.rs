//! The search: no lock first, then the exact one-lock family, then lock
//! sequences over the workspace engine's propagated pose sets.

use serde::Serialize;
use vine_model::collision::{arc_distance, body_clearance};
use vine_model::kinematics::{advance, tip_pose};
use vine_model::math::wrap_radians;
use vine_model::selfcollision::{SelfRule, chain_self_collides_screened};
use vine_model::state::check_segment;
use vine_model::units::number_text;
use vine_model::{Arc, Point2, Pose, Region, RobotParams, Scene, Segment};
use vine_workspace::{CollisionMode, Method, Problem, Progress, RunOptions, WorkspaceSpec, dp};

use crate::ik::{TwoArcs, single_arcs, two_segment_family};
use crate::plan::{ExecError, Execution, HoldOut, PoseOut, Pressures, SCHEMA, SegmentOut, Step, execute};

/// What to plan for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanRequest {
    /// Target tip pose in the world (scene) frame; phi is the approach angle.
    pub target: Pose,
    /// Position tolerance (m).
    pub tol_position: f64,
    /// Heading tolerance (rad).
    pub tol_heading: f64,
    /// Most lock events to use.
    pub max_locks: u32,
}

/// How hard to search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanOptions {
    /// Samples of the first bend per branch of the one-lock family.
    pub samples: usize,
    /// Plans within this much of the shortest body count as equally short (m).
    pub length_slack: f64,
    /// Plans within this much of the largest clearance count as equally
    /// clear (m).
    pub clearance_slack: f64,
    /// Propagation grid for lock sequences: length steps and fractions.
    pub dp_nl: u32,
    /// Fractions of the propagation grid.
    pub dp_nc: u32,
    /// Cell of the propagation's intermediate pose grid (m); `None` sizes it
    /// to the robot (`WorkspaceSpec::dp_cell_for`).
    pub dp_cell: Option<f64>,
    /// Heading bin of the propagation's intermediate pose grid (deg).
    pub dp_bin_deg: f64,
    /// Most prefixes of a lock sequence to complete exactly.
    pub max_prefixes: usize,
    /// Most heap the workspace engines may hold (bytes); `None` is the
    /// engine's default (2 GiB).
    pub memory_limit: Option<u64>,
    /// The nearest-pose search of a refusal scores every sample instead of
    /// skipping the states that cannot beat the poses kept: the same
    /// answer, slower (the benchmark's baseline).
    pub nearest_full_scoring: bool,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            samples: 512,
            length_slack: 0.010,
            clearance_slack: 0.002,
            dp_nl: 40,
            dp_nc: 21,
            dp_cell: None,
            dp_bin_deg: 5.0,
            max_prefixes: 600,
            memory_limit: None,
            nearest_full_scoring: false,
        }
    }
}

/// Why there is no plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reason {
    /// Farther from the base than the robot's length.
    TooFar {
        /// Distance from the base (m).
        distance_m: f64,
        /// L_max (m).
        reach_m: f64,
    },
    /// The position is within reach but not at that approach angle within
    /// the curvature and length limits.
    HeadingOutOfRange,
    /// Every shape that reaches it collides.
    Blocked {
        /// Index of the obstacle in the scene (0-based).
        obstacle: usize,
    },
    /// The shapes that reach it need more locking pressure than allowed.
    CannotHold {
        /// Locking pressure needed (kPa).
        needed_kpa: f64,
        /// Allowed (kPa).
        max_kpa: f64,
    },
}

/// The reachable pose nearest the target.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Nearest {
    /// The pose (world).
    pub pose: PoseOut,
    /// Its distance from the target (m).
    pub distance_m: f64,
    /// Its heading difference (deg).
    pub heading_error_deg: f64,
    /// Locks it was searched with.
    pub locks: u32,
}

/// No plan: why, and what is close.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Failure {
    /// The reason.
    pub reason: Reason,
    /// One line for people.
    pub message: String,
    /// The nearest reachable pose, if any.
    pub nearest: Option<Nearest>,
    /// The shape that reaches it (segments, base first; empty without a
    /// nearest pose), for displays. Not part of the plan document.
    #[serde(skip)]
    pub nearest_segments: Vec<Segment>,
}

/// Tip error of a plan.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TipError {
    /// Position error (m).
    pub position_m: f64,
    /// Heading error (deg).
    pub heading_deg: f64,
}

/// Tolerances (people's units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Tolerance {
    /// Position (m).
    pub position_m: f64,
    /// Heading (deg).
    pub heading_deg: f64,
}

/// How the search went.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Default)]
pub struct SearchStats {
    /// Shapes that hit the target within the length and curvature limits.
    pub geometric: usize,
    /// Of those, the ones clear of obstacles and held by the locks.
    pub feasible: usize,
    /// Lock-sequence prefixes completed (k >= 2).
    pub prefixes: usize,
}

/// The plan document (schema [`SCHEMA`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plan {
    /// "vine-plan/1".
    pub schema: &'static str,
    /// Whether a plan was found.
    pub reachable: bool,
    /// Robot name.
    pub robot: String,
    /// Scene name.
    pub scene: String,
    /// The target (world).
    pub target: PoseOut,
    /// The tolerances asked for.
    pub tolerance: Tolerance,
    /// Lock events used.
    pub locks: usize,
    /// The final shape, base first.
    pub segments: Vec<SegmentOut>,
    /// Predicted tip (world); null when unreachable.
    pub tip: Option<PoseOut>,
    /// Predicted tip against the target; null when unreachable.
    pub tip_error: Option<TipError>,
    /// Smallest distance from the body to an obstacle less the half-width
    /// (m); null in a scene without obstacles.
    pub clearance_m: Option<f64>,
    /// Hold of each locked segment.
    pub hold: Vec<HoldOut>,
    /// Pressures used.
    pub pressures: Pressures,
    /// Sum of the step durations (s).
    pub total_time_s: f64,
    /// The steps, in the order the hardware does them.
    pub steps: Vec<Step>,
    /// Why not, when not reachable.
    pub failure: Option<Failure>,
    /// Search statistics.
    pub search: SearchStats,
}

/// Bad input.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A request, option, robot or scene value out of range.
    #[error(transparent)]
    Field(#[from] vine_model::FieldError),
    /// The workspace engine refused (a bug or a bad robot).
    #[error("{0}")]
    Engine(String),
}

/// A prefix of locked segments shared by many candidates.
#[derive(Clone, Debug, Default)]
struct Prefix {
    arcs: Vec<Arc>,
    segs: Vec<Segment>,
}

/// A candidate shape (robot frame): a shared prefix and one or two more
/// segments; small and `Copy`, so thousands cost no allocation.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    prefix: u32,
    tail: [Arc; 2],
    tail_segs: [Segment; 2],
    n: u8,
    length: f64,
}

impl Candidate {
    fn arcs(&self, prefixes: &[Prefix]) -> Vec<Arc> {
        let mut v = prefixes[self.prefix as usize].arcs.clone();
        v.extend_from_slice(&self.tail[..self.n as usize]);
        v
    }

    fn segments(&self, prefixes: &[Prefix]) -> Vec<Segment> {
        let mut v = prefixes[self.prefix as usize].segs.clone();
        v.extend_from_slice(&self.tail_segs[..self.n as usize]);
        v
    }

    /// The segments that get locked: all but the last.
    fn locked<'a>(&'a self, prefixes: &'a [Prefix]) -> impl Iterator<Item = &'a Segment> + Clone {
        prefixes[self.prefix as usize].segs.iter().chain(self.tail_segs[..self.n as usize - 1].iter())
    }
}

/// What failed for rejected candidates.
#[derive(Default)]
struct Rejections {
    blocked: Option<(f64, usize)>,
    cannot_hold: Option<f64>,
}

struct Chosen {
    arcs: Vec<Arc>,
    segments: Vec<Segment>,
    clearance: f64,
    exec: Execution,
}

struct Ctx<'a> {
    params: &'a RobotParams,
    /// The scene without the obstacles out of the robot's reach.
    scene: &'a Scene,
    /// For each obstacle of `scene`, its index in the scene given.
    obstacle_index: &'a [usize],
    opts: &'a PlanOptions,
    progress: Option<&'a dyn Progress>,
    w: f64,
    /// The self-collision rule: no plan's body passes through itself.
    self_rule: SelfRule,
    /// The target (robot frame) and tolerance (m, rad, epsilon included):
    /// every candidate's tip is checked against it.
    goal: (Pose, f64, f64),
    stats: SearchStats,
    rejections: Rejections,
    prefixes: Vec<Prefix>,
}

/// Sample spacing of the self-collision test of a plan's body: finer than
/// the workspace's reference 5 mm, since a plan is one real body.
const PLAN_SELF_SPACING: f64 = 0.001;

/// Whether a plan's body passes through itself (docs/MODEL.md section 7a, on
/// points every [`PLAN_SELF_SPACING`]), by the engines' self screens (each
/// arc against the body before it); bodies whose headings span less than
/// the rule's bound are clear without a look at their points.
fn self_collides(rule: &SelfRule, arcs: &[Arc]) -> bool {
    let (mut phi, mut lo, mut hi) = (0.0f64, 0.0f64, 0.0f64);
    for a in arcs {
        phi += a.bend;
        lo = lo.min(phi);
        hi = hi.max(phi);
    }
    rule.may_collide(hi - lo) && chain_self_collides_screened(rule, arcs, PLAN_SELF_SPACING)
}

/// Position and heading slack on top of a tolerance: what floating point
/// cannot tell from zero (1 nm, 1e-9 rad). A tolerance of 0 asks for the
/// exact pose up to this.
pub const TOLERANCE_EPSILON: (f64, f64) = (1e-9, 1e-9);

/// Most shapes one exact one-lock search may produce before any is
/// checked; the search estimates its count first and refuses beyond this.
pub const MAX_FAMILY_CANDIDATES: f64 = 4e6;

/// Plan a steer / grow / lock sequence that brings the tip to `req.target`.
///
/// ```
/// use vine_model::{Pose, RobotParams, Scene};
/// use vine_plan::{PlanOptions, PlanRequest, plan};
/// let robot = RobotParams::ucsb2021();
/// let scene = Scene::built_in("free").unwrap();
/// let req = PlanRequest {
///     target: Pose::new(0.15, 0.30, 60f64.to_radians()),
///     tol_position: 0.002,
///     tol_heading: 2f64.to_radians(),
///     max_locks: 1,
/// };
/// let p = plan(&robot, &scene, &req, &PlanOptions::default())?;
/// assert!(p.reachable);
/// assert!(p.tip_error.unwrap().position_m < 1e-9);
/// # Ok::<(), vine_plan::PlanError>(())
/// ```
pub fn plan(params: &RobotParams, scene: &Scene, req: &PlanRequest, opts: &PlanOptions) -> Result<Plan, PlanError> {
    plan_observed(params, scene, req, opts, None)
}

/// [`plan`], reporting the progress of its long phases (propagation, lock
/// sequences, the nearest-pose search) to `progress`.
///
/// The search, in order: a single arc; the exact one-lock family; lock
/// sequences of 2..=`max_locks` (propagated prefixes completed exactly).
/// A target up to the position tolerance beyond the robot's reach is aimed
/// at the nearest point of the reach instead. When none of these gives a
/// feasible shape, the nearest reachable poses of the workspace engine
/// (the same limits, lock pitch, exact clearance and hold check as a plan)
/// are tried: one within the tolerance is the plan, else the nearest is
/// reported with the reason. So the planner never refuses a target while
/// reporting a reachable pose within its tolerance.
pub fn plan_observed(
    params: &RobotParams,
    scene: &Scene,
    req: &PlanRequest,
    opts: &PlanOptions,
    progress: Option<&dyn Progress>,
) -> Result<Plan, PlanError> {
    check_request(req)?;
    check_options(opts)?;
    params.validate()?;
    scene.check_plausible()?;
    check_work(params, opts)?;
    let w = params.half_width();
    let (near, obstacle_index) = scene.within(params.max_length + w);
    let mut ctx = Ctx {
        params,
        scene: &near,
        obstacle_index: &obstacle_index,
        opts,
        progress,
        w,
        self_rule: SelfRule::new(params)?,
        goal: (
            {
                let t = scene.base.inverse_transform_point(req.target.position());
                Pose::new(t.x, t.y, req.target.phi - scene.base.phi)
            },
            req.tol_position + TOLERANCE_EPSILON.0,
            req.tol_heading + TOLERANCE_EPSILON.1,
        ),
        stats: SearchStats::default(),
        rejections: Rejections::default(),
        prefixes: vec![Prefix::default()],
    };
    let (goal, _, _) = ctx.goal;
    let (t, phi) = (goal.position(), goal.phi);
    let dist = t.x.hypot(t.y);
    let reach = params.max_length;
    if dist > reach + req.tol_position + TOLERANCE_EPSILON.0 {
        let reason = Reason::TooFar { distance_m: dist, reach_m: reach };
        return failed(&mut ctx, req, reason);
    }
    // Beyond the reach but within the tolerance: aim at the reach.
    let aim = if dist > reach { Point2::new(t.x * reach / dist, t.y * reach / dist) } else { t };
    let mut chosen = None;
    let singles = zero_lock(&mut ctx, aim, phi, req.tol_heading);
    chosen = chosen.or_else(|| choose(&mut ctx, singles));
    if chosen.is_none() && req.max_locks >= 1 {
        let c = one_lock(&mut ctx, Pose::BASE, 0, aim, phi);
        chosen = choose(&mut ctx, c);
    }
    let mut k = 2;
    while chosen.is_none() && k <= req.max_locks {
        let c = more_locks(&mut ctx, k, aim, phi)?;
        chosen = choose(&mut ctx, c);
        k += 1;
    }
    match chosen {
        Some(best) => Ok(reachable(&ctx, req, best)),
        None => {
            let reason = if let Some(needed) = ctx.rejections.cannot_hold {
                Reason::CannotHold { needed_kpa: needed, max_kpa: params.max_locking_pressure / 1e3 }
            } else if let Some((_, obstacle)) = ctx.rejections.blocked {
                Reason::Blocked { obstacle }
            } else {
                Reason::HeadingOutOfRange
            };
            failed(&mut ctx, req, reason)
        }
    }
}

/// Whether a tip is within the request's tolerance (plus
/// [`TOLERANCE_EPSILON`]).
fn within_tolerance(req: &PlanRequest, tip: Pose) -> bool {
    tip.position().distance(req.target.position()) <= req.tol_position + TOLERANCE_EPSILON.0
        && wrap_radians(tip.phi - req.target.phi).abs() <= req.tol_heading + TOLERANCE_EPSILON.1
}

/// The plan document of a chosen shape.
fn reachable(ctx: &Ctx, req: &PlanRequest, best: Chosen) -> Plan {
    let params = ctx.params;
    let r = params.tendon_offset;
    let tip = ctx.scene.base.compose(tip_pose(&best.arcs));
    let err = TipError {
        position_m: tip.position().distance(req.target.position()),
        heading_deg: wrap_radians(tip.phi - req.target.phi).abs().to_degrees(),
    };
    Plan {
        schema: SCHEMA,
        reachable: true,
        robot: params.name.clone(),
        scene: ctx.scene.name.clone(),
        target: req.target.into(),
        tolerance: tolerance(req),
        locks: best.segments.len() - 1,
        segments: best.segments.iter().map(|s| SegmentOut::of(s, r)).collect(),
        tip: Some(tip.into()),
        tip_error: Some(err),
        clearance_m: best.clearance.is_finite().then_some(best.clearance),
        hold: best.exec.hold,
        pressures: best.exec.pressures,
        total_time_s: best.exec.total_time_s,
        steps: best.exec.steps,
        failure: None,
        search: ctx.stats,
    }
}

/// Options within their documented ranges.
fn check_options(opts: &PlanOptions) -> Result<(), PlanError> {
    use vine_model::FieldError;
    if !(2..=65536).contains(&opts.samples) {
        return Err(FieldError::new("samples", opts.samples.to_string(), "2 to 65536").into());
    }
    if !(1..=1023).contains(&opts.dp_nl) || !(2..=1023).contains(&opts.dp_nc) {
        return Err(FieldError::new(
            "dp grid",
            format!("{} x {}", opts.dp_nl, opts.dp_nc),
            "1 to 1023 length steps and 2 to 1023 fractions",
        )
        .into());
    }
    Ok(())
}

/// Refuse a robot whose exact one-lock search would produce more than
/// [`MAX_FAMILY_CANDIDATES`] shapes: it can coil so many turns that the
/// branches of the family (one per 2 pi of total bend) and the intervals
/// within each multiply past what a plan should cost.
fn check_work(params: &RobotParams, opts: &PlanOptions) -> Result<(), PlanError> {
    let estimate = family_estimate(params, opts);
    let kmax = params.max_curvature();
    let total_bend = kmax * params.max_length / (1.0 + kmax * params.tendon_offset);
    let pi = core::f64::consts::PI;
    if estimate > MAX_FAMILY_CANDIDATES {
        return Err(vine_model::FieldError::new(
            "body.max_length",
            format!("{} mm", number_text(params.max_length * 1e3)),
            format!(
                "a robot the planner can search: this one bends up to {:.0} turns over its length, and one exact \
                 one-lock search would produce about {estimate:.2e} shapes (the limit is {MAX_FAMILY_CANDIDATES:.0e})",
                total_bend / (2.0 * pi)
            ),
        )
        .into());
    }
    Ok(())
}

fn tolerance(req: &PlanRequest) -> Tolerance {
    Tolerance { position_m: req.tol_position, heading_deg: req.tol_heading.to_degrees() }
}

fn check_request(req: &PlanRequest) -> Result<(), PlanError> {
    use vine_model::FieldError;
    let t = req.target;
    if !(t.x.is_finite() && t.y.is_finite() && t.phi.is_finite() && t.x.abs() <= 1e3 && t.y.abs() <= 1e3) {
        return Err(FieldError::new(
            "target",
            format!("{} mm, {} mm, {} deg", t.x * 1e3, t.y * 1e3, t.phi.to_degrees()),
            "finite coordinates within 1 km and a finite heading",
        )
        .into());
    }
    if !(req.tol_position.is_finite() && (0.0..=1e3).contains(&req.tol_position)) {
        return Err(
            FieldError::new("tol", format!("{} mm", number_text(req.tol_position * 1e3)), "0 mm to 1 km").into()
        );
    }
    if !(req.tol_heading.is_finite() && (0.0..=core::f64::consts::PI).contains(&req.tol_heading)) {
        return Err(FieldError::new(
            "tol",
            format!("{} deg", number_text(req.tol_heading.to_degrees())),
            "0 deg to 180 deg",
        )
        .into());
    }
    if req.max_locks > 8 {
        return Err(FieldError::new("max-locks", req.max_locks.to_string(), "0 to 8").into());
    }
    Ok(())
}

/// Segments with material, for tendon offset r; `None` if one breaks a
/// limit.
fn segments_of(params: &RobotParams, arcs: &[Arc]) -> Option<Vec<Segment>> {
    let r = params.tendon_offset;
    let mut out = Vec::with_capacity(arcs.len());
    for a in arcs {
        let s = Segment::from_arc(*a, r);
        check_segment(&s, params.min_side_arc_ratio).ok()?;
        out.push(s);
    }
    Some(out)
}

fn on_pitch(params: &RobotParams, locked_lengths: impl Iterator<Item = f64>) -> bool {
    let Some(pitch) = params.lock_pitch else { return true };
    let mut total = 0.0;
    for l in locked_lengths {
        total += l;
        let n = (total / pitch).round();
        if (total - n * pitch).abs() > 1e-6 * pitch {
            return false;
        }
    }
    true
}

fn zero_lock(ctx: &mut Ctx, t: Point2, phi: f64, tol_heading: f64) -> Vec<Candidate> {
    let p = ctx.params;
    let max_bend = p.max_curvature() * p.max_length;
    let mut out = Vec::new();
    for arc in single_arcs(t, max_bend) {
        if wrap_radians(arc.bend - phi).abs() > tol_heading {
            continue;
        }
        let Some(segments) = segments_of(p, &[arc]) else { continue };
        let length = segments[0].length;
        if length > p.max_length * (1.0 + 1e-9) {
            continue;
        }
        ctx.stats.geometric += 1;
        out.push(Candidate { prefix: 0, tail: [arc, arc], tail_segs: [segments[0], segments[0]], n: 1, length });
    }
    out
}

/// The exact two-segment completions from `start` (after `prefix` arcs and
/// segments) to `t` (robot frame) with approach angle `phi`.
fn one_lock(ctx: &mut Ctx, start: Pose, prefix: u32, t: Point2, phi: f64) -> Vec<Candidate> {
    let p = ctx.params;
    let prefix_segs = &ctx.prefixes[prefix as usize].segs;
    let used: f64 = prefix_segs.iter().map(|s| s.length).sum();
    let budget = p.max_length - used;
    if budget <= 0.0 {
        return Vec::new();
    }
    let local_t = start.inverse_transform_point(t);
    let local_phi = phi - start.phi;
    let kmax = p.max_curvature();
    // |theta1| + |theta2| <= kmax (ell1 + ell2) and ell + r |theta| <= budget.
    let total_bend = kmax * budget / (1.0 + kmax * p.tendon_offset);
    let tau = 2.0 * core::f64::consts::PI;
    let mut out = Vec::new();
    let n_lo = ((-total_bend - local_phi) / tau).ceil() as i64;
    let n_hi = ((total_bend - local_phi) / tau).floor() as i64;
    for n in n_lo..=n_hi {
        let phit = local_phi + tau * n as f64;
        let lo = 0.5 * (phit - total_bend);
        let hi = 0.5 * (phit + total_bend);
        let r = p.tendon_offset;
        let rho = p.min_side_arc_ratio;
        let accept = |s: TwoArcs, out: &mut Vec<Candidate>| {
            let two = [Segment::from_arc(s.first, r), Segment::from_arc(s.second, r)];
            if check_segment(&two[0], rho).is_err() || check_segment(&two[1], rho).is_err() {
                return;
            }
            let length = used + two[0].length + two[1].length;
            if length > p.max_length * (1.0 + 1e-9) {
                return;
            }
            let lengths = prefix_segs.iter().map(|s| s.length).chain(std::iter::once(two[0].length));
            if !on_pitch(p, lengths) {
                return;
            }
            out.push(Candidate { prefix, tail: [s.first, s.second], tail_segs: two, n: 2, length });
        };
        if p.lock_pitch.is_some() {
            pitch_roots(ctx, local_t, phit, lo, hi, used, &mut |s| accept(s, &mut out));
        } else {
            two_segment_family(local_t, phit, lo, hi, ctx.opts.samples, |s| accept(s, &mut out));
        }
    }
    ctx.stats.geometric += out.len();
    out
}

/// Members of the family whose first segment ends a lock on the pitch grid:
/// bisect L1(theta1) - n pitch between samples.
fn pitch_roots(ctx: &Ctx, t: Point2, phi: f64, lo: f64, hi: f64, used: f64, f: &mut impl FnMut(TwoArcs)) {
    let p = ctx.params;
    let pitch = p.lock_pitch.expect("pitch set");
    let r = p.tendon_offset;
    let half = vine_model::math::sin_cos(0.5 * phi);
    let l1 =
        |theta1: f64| crate::ik::solve_two(t, phi, theta1, half).map(|s| (s, Segment::from_arc(s.first, r).length));
    let mut prev: Option<(f64, f64)> = None;
    for th in crate::ik::family_bends(t, phi, lo, hi, ctx.opts.samples) {
        if th.is_nan() {
            prev = None; // a new interval: no crossing across the gap
            continue;
        }
        let cur = l1(th).map(|(_, l)| (th, used + l));
        if let (Some((ta, la)), Some((tb, lb))) = (prev, cur) {
            let (ka, kb) = ((la / pitch).floor(), (lb / pitch).floor());
            if ka != kb {
                let target = ka.max(kb) * pitch;
                let (mut a, mut b) = (ta, tb);
                let sa = la - target;
                for _ in 0..60 {
                    let m = 0.5 * (a + b);
                    match l1(m) {
                        Some((_, lm)) if (used + lm - target).signum() == sa.signum() => a = m,
                        Some(_) => b = m,
                        None => break,
                    }
                }
                if let Some(s) = crate::ik::solve_two(t, phi, 0.5 * (a + b), half) {
                    f(s);
                }
            }
        }
        prev = cur;
    }
}

/// The robot and length steps of a workspace grid for the planner: `nl`
/// steps of L_max / nl, or, with a lock pitch, steps that are whole
/// multiples of the pitch (the robot's length rounded down to a multiple of
/// them), so that every locked length of the grid is on the pitch.
fn grid_robot(params: &RobotParams, nl: u32) -> (RobotParams, u32) {
    let Some(pitch) = params.lock_pitch else { return (params.clone(), nl) };
    let pitches = (params.max_length / pitch * (1.0 + 1e-9)).floor().max(1.0);
    // Steps of m pitches, as many as fit within nl.
    let m = (pitches / nl as f64).ceil().max(1.0);
    let steps = (pitches / m).floor().max(1.0);
    let robot = RobotParams { max_length: (steps * m * pitch).min(params.max_length), ..params.clone() };
    (robot, steps as u32)
}

/// Engine options for the planner's workspace runs.
fn run_options<'a>(ctx: &Ctx<'a>) -> RunOptions<'a> {
    RunOptions { parallel: true, progress: ctx.progress, memory_limit: ctx.opts.memory_limit, ..Default::default() }
}

/// An engine error as the planner reports it: a refused value keeps its
/// field (the planner's flags have the engine's names); anything else is
/// internal.
fn engine_error(e: vine_workspace::EngineError) -> PlanError {
    match e {
        vine_workspace::EngineError::Field(f) => PlanError::Field(f),
        other => PlanError::Engine(other.to_string()),
    }
}

/// k >= 2 locks: complete propagated prefixes of k - 1 segments exactly.
fn more_locks(ctx: &mut Ctx, k: u32, t: Point2, phi: f64) -> Result<Vec<Candidate>, PlanError> {
    let p = ctx.params;
    let (grid_robot, nl) = grid_robot(p, ctx.opts.dp_nl);
    let spec = WorkspaceSpec {
        locks: k - 1,
        nl,
        nc: ctx.opts.dp_nc,
        method: Method::Propagate,
        collision: CollisionMode::Exact,
        dp_cell: ctx.opts.dp_cell,
        dp_bin_deg: ctx.opts.dp_bin_deg,
        ..Default::default()
    };
    let open = Scene { region: Region::All, ..ctx.scene.clone() };
    let problem = Problem::new(&grid_robot, &open, &spec)?;
    let layers = dp::layers(&problem, &run_options(ctx), k - 1).map_err(engine_error)?;
    let last = &layers.last;
    let step = grid_robot.max_length / spec.nl as f64;
    // Prefixes that can still reach the target, most slack first.
    let mut ranked: Vec<(f64, usize)> = last
        .iter()
        .enumerate()
        .filter_map(|(i, s)| {
            let remaining = p.max_length - s.used as f64 * step;
            let d = s.pose.position().distance(t);
            (s.used > 0 && d < remaining).then_some((remaining - d, i))
        })
        .collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    // Bound the shapes all completions may produce.
    let per_completion = family_estimate(p, ctx.opts).max(1.0);
    let take = ctx.opts.max_prefixes.min((MAX_FAMILY_CANDIDATES / per_completion).max(1.0) as usize);
    let n = ranked.len().min(take);
    if let Some(pr) = ctx.progress {
        pr.start(&format!("completing {k}-lock sequences"), n as u64);
    }
    let mut out = Vec::new();
    let mut path = Vec::new();
    for &(_, i) in ranked.iter().take(n) {
        if let Some(pr) = ctx.progress {
            pr.advance(1);
        }
        path.clear();
        layers.path_to(i, &mut path);
        if path.iter().any(|&(j, _)| j == 0) {
            continue; // fewer locks: already tried
        }
        let arcs: Vec<Arc> = path.iter().map(|&(j, m)| problem.grid.arc(j, m)).collect();
        let Some(segs) = segments_of(p, &arcs) else { continue };
        let start = arcs.iter().fold(Pose::BASE, advance);
        ctx.stats.prefixes += 1;
        ctx.prefixes.push(Prefix { arcs, segs });
        let id = (ctx.prefixes.len() - 1) as u32;
        out.extend(one_lock(ctx, start, id, t, phi));
    }
    Ok(out)
}

/// About how many shapes one exact one-lock search produces for this robot:
/// one branch per 2 pi of total bend, breakpoints every pi / 4 bases within
/// the half-bend range (see `ik::family_bends`), each valid interval
/// sampled at least 32 times, `samples` at least per branch.
fn family_estimate(params: &RobotParams, opts: &PlanOptions) -> f64 {
    let kmax = params.max_curvature();
    let total_bend = kmax * params.max_length / (1.0 + kmax * params.tendon_offset);
    let pi = core::f64::consts::PI;
    let branches = (2.0 * total_bend / (2.0 * pi)).floor() + 1.0;
    let intervals = 4.0 * (total_bend / pi).ceil() + 2.0;
    branches * (opts.samples as f64).max(32.0 * intervals)
}

/// The first obstacle closer than w to a body, if any (robot frame).
fn blocking(ctx: &Ctx, arcs: &[Arc]) -> Option<usize> {
    let mut start = Pose::BASE;
    let mut hit: Option<(f64, usize)> = None;
    for arc in arcs {
        let world = ctx.scene.base.compose(start);
        for (i, o) in ctx.scene.obstacles.iter().enumerate() {
            let d = arc_distance(world, arc, o);
            if d < ctx.w && hit.is_none_or(|(hd, _)| d < hd) {
                hit = Some((d, i));
            }
        }
        start = advance(start, arc);
    }
    hit.map(|(_, i)| i)
}

/// Choose among candidates: shortest body (within the slack), then largest
/// clearance (within the slack), then largest hold margin; infeasible ones
/// (colliding, or not held) are dropped and remembered for the failure
/// message. Only the winner's steps are built.
fn choose(ctx: &mut Ctx, mut cands: Vec<Candidate>) -> Option<Chosen> {
    if cands.is_empty() {
        return None;
    }
    cands.sort_unstable_by(|a, b| a.length.total_cmp(&b.length));
    // (candidate, clearance, smallest hold margin)
    let mut feasible: Vec<(Candidate, f64, f64)> = Vec::new();
    let mut limit = f64::INFINITY;
    let free = ctx.scene.obstacles.is_empty();
    for cand in cands {
        if cand.length > limit {
            break;
        }
        let arcs = cand.arcs(&ctx.prefixes);
        let clearance = if free { f64::INFINITY } else { body_clearance(ctx.scene, &arcs, ctx.w) };
        if clearance < 0.0 {
            if ctx.rejections.blocked.is_none_or(|(l, _)| cand.length < l)
                && let Some(o) = blocking(ctx, &arcs)
            {
                ctx.rejections.blocked = Some((cand.length, o));
            }
            continue;
        }
        if self_collides(&ctx.self_rule, &arcs) {
            continue;
        }
        // A shape the solver produced must reach the target: recomputed from
        // its arcs, so no solver branch can return a wrong plan.
        let tip = tip_pose(&arcs);
        let (goal, tol_p, tol_h) = ctx.goal;
        if tip.position().distance(goal.position()) > tol_p || wrap_radians(tip.phi - goal.phi).abs() > tol_h {
            continue;
        }
        match crate::plan::hold_margin(ctx.params, cand.locked(&ctx.prefixes)) {
            Ok((_, margin)) => {
                if feasible.is_empty() {
                    limit = cand.length + ctx.opts.length_slack;
                }
                feasible.push((cand, clearance, margin));
            }
            Err(ExecError::CannotHold { needed_kpa, .. }) => {
                ctx.rejections.cannot_hold =
                    Some(ctx.rejections.cannot_hold.map_or(needed_kpa, |n: f64| n.min(needed_kpa)));
            }
            Err(ExecError::State(_)) => {}
        }
    }
    ctx.stats.feasible += feasible.len();
    let best_clear = feasible.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
    let mut ranked: Vec<(Candidate, f64, f64)> =
        feasible.into_iter().filter(|c| c.1 >= best_clear - ctx.opts.clearance_slack || c.1.is_infinite()).collect();
    // Largest margin first; ties keep the shorter body.
    ranked.sort_by(|a, b| b.2.total_cmp(&a.2).then(a.0.length.total_cmp(&b.0.length)));
    ranked.into_iter().find_map(|(cand, clearance, _)| {
        let segments = cand.segments(&ctx.prefixes);
        let arcs = cand.arcs(&ctx.prefixes);
        execute(ctx.params, ctx.scene, &segments).ok().map(|exec| Chosen { arcs, segments, clearance, exec })
    })
}

/// No exact shape: search the nearest reachable poses; one within the
/// tolerance is the plan, else the failure names the reason and the nearest.
fn failed(ctx: &mut Ctx, req: &PlanRequest, reason: Reason) -> Result<Plan, PlanError> {
    let (nearest, nearest_segments) = match nearest(ctx, req)? {
        Some((chosen, tip)) if within_tolerance(req, tip) => return Ok(reachable(ctx, req, chosen)),
        Some((chosen, tip)) => (
            Some(Nearest {
                pose: tip.into(),
                distance_m: tip.position().distance(req.target.position()),
                heading_error_deg: wrap_radians(tip.phi - req.target.phi).abs().to_degrees(),
                locks: req.max_locks.min(NEAREST_LOCKS),
            }),
            chosen.segments,
        ),
        None => (None, Vec::new()),
    };
    let reason = match reason {
        Reason::Blocked { obstacle } => Reason::Blocked { obstacle: ctx.obstacle_index[obstacle] },
        r => r,
    };
    let message = match &reason {
        Reason::TooFar { distance_m, reach_m } => format!(
            "unreachable: the target is {:.1} mm from the base and the robot is {:.1} mm long",
            distance_m * 1e3,
            reach_m * 1e3
        ),
        Reason::HeadingOutOfRange => format!(
            "unreachable: the position is within reach but not at {:.1} deg with up to {} lock(s) within the curvature and length limits",
            req.target.phi.to_degrees(),
            req.max_locks
        ),
        Reason::Blocked { obstacle } => {
            format!(
                "unreachable: every shape that reaches the target with up to {} lock(s) hits obstacle {obstacle}",
                req.max_locks
            )
        }
        Reason::CannotHold { needed_kpa, max_kpa } => {
            if needed_kpa.is_finite() {
                format!(
                    "unreachable: the locks would need {needed_kpa:.1} kPa of locking pressure, above the allowed {max_kpa:.1} kPa"
                )
            } else {
                "unreachable: the locks cannot hold the shapes that reach the target at any locking pressure (too little contact on the curved guides)".to_string()
            }
        }
    };
    let message = match &nearest {
        Some(n) => format!(
            "{message}; nearest reachable pose: x = {:.1} mm, y = {:.1} mm, phi = {:.1} deg ({:.1} mm and {:.1} deg away)",
            n.pose.x_m * 1e3,
            n.pose.y_m * 1e3,
            n.pose.phi_deg,
            n.distance_m * 1e3,
            n.heading_error_deg
        ),
        None => format!("{message}; no reachable pose was found near it"),
    };
    Ok(Plan {
        schema: SCHEMA,
        reachable: false,
        robot: ctx.params.name.clone(),
        scene: ctx.scene.name.clone(),
        target: req.target.into(),
        tolerance: tolerance(req),
        locks: 0,
        segments: Vec::new(),
        tip: None,
        tip_error: None,
        clearance_m: None,
        hold: Vec::new(),
        pressures: Pressures {
            hold_kpa: ctx.params.hold_pressure / 1e3,
            grow_kpa: ctx.params.grow_pressure / 1e3,
            locking_kpa: 0.0,
        },
        total_time_s: 0.0,
        steps: Vec::new(),
        failure: Some(Failure { reason, message, nearest, nearest_segments }),
        search: ctx.stats,
    })
}

/// Most locks the nearest-pose search uses.
const NEAREST_LOCKS: u32 = 2;

/// Witnesses the nearest-pose search checks, nearest first: the first
/// few, and only when none of them is a plan, up to the most.
const NEAREST_WITNESSES: [usize; 2] = [4, 64];

/// The nearest reachable pose that is a plan: the workspace engine's kept
/// samples nearest the target (distance plus 1 mm per degree), on a grid
/// with the planner's rules (exact clearance, lengths on the lock pitch;
/// one lock enumerated on 60 x 41, two locks propagated on the planner's
/// grid), each checked as a plan (limits, hold, execution) until one
/// passes. Returns that plan and its tip (world).
fn nearest(ctx: &mut Ctx, req: &PlanRequest) -> Result<Option<(Chosen, Pose)>, PlanError> {
    let locks = req.max_locks.min(NEAREST_LOCKS);
    let (nl, nc) = if locks <= 1 { (60, 41) } else { (ctx.opts.dp_nl, ctx.opts.dp_nc) };
    let (grid_robot, nl) = grid_robot(ctx.params, nl);
    let spec = WorkspaceSpec {
        locks,
        nl,
        nc,
        method: if locks <= 1 { Method::Enumerate } else { Method::Propagate },
        collision: CollisionMode::Exact,
        dp_cell: ctx.opts.dp_cell,
        dp_bin_deg: ctx.opts.dp_bin_deg,
        ..Default::default()
    };
    let open = Scene { region: Region::All, ..ctx.scene.clone() };
    let problem = Problem::new(&grid_robot, &open, &spec)?;
    // The witnesses of a run are its best samples in one total order
    // (score, then steps; distinct tips), so the first few of a run that
    // keeps many are exactly a run that keeps few: the search asks for few
    // first (a tighter bar prunes more), and for many only when none of
    // the few is a plan, checking just those it has not seen.
    // (The baseline that scores every sample asks for all at once.)
    let (mut seen, most) = (0, NEAREST_WITNESSES[NEAREST_WITNESSES.len() - 1]);
    let keeps = if ctx.opts.nearest_full_scoring { &[most][..] } else { &NEAREST_WITNESSES[..] };
    for &keep in keeps {
        let opts = RunOptions {
            representative: true,
            target: Some(req.target),
            witnesses: keep,
            nearest_only: !ctx.opts.nearest_full_scoring,
            ..run_options(ctx)
        };
        let out = vine_workspace::compute(&problem, &opts).map_err(engine_error)?;
        let found = out.outcome.witnesses.len();
        for wit in out.outcome.witnesses.into_iter().skip(seen) {
            if let Some(plan) = nearest_plan(ctx, wit.arcs) {
                return Ok(Some((plan, wit.tip)));
            }
        }
        if found < keep {
            break; // no more samples to ask for
        }
        seen = found;
    }
    Ok(None)
}

/// A witness of the nearest-pose search as a plan: lengths on the lock
/// pitch, locks that hold, clear of obstacles and of itself, executable.
fn nearest_plan(ctx: &Ctx, arcs: Vec<Arc>) -> Option<Chosen> {
    let arcs: Vec<Arc> = arcs.into_iter().filter(|a| a.length > 0.0).collect();
    if arcs.is_empty() {
        return None;
    }
    let segments = segments_of(ctx.params, &arcs)?;
    if !on_pitch(ctx.params, segments[..segments.len() - 1].iter().map(|s| s.length)) {
        return None;
    }
    if crate::plan::hold_margin(ctx.params, segments[..segments.len() - 1].iter()).is_err() {
        return None;
    }
    let clearance =
        if ctx.scene.obstacles.is_empty() { f64::INFINITY } else { body_clearance(ctx.scene, &arcs, ctx.w) };
    if clearance < 0.0 || self_collides(&ctx.self_rule, &arcs) {
        return None;
    }
    let exec = execute(ctx.params, ctx.scene, &segments).ok()?;
    Some(Chosen { arcs, segments, clearance, exec })
}
