//! Executing a plan: the steps' targets in order, each waited for until the
//! telemetry shows it reached, the body the telemetry implies compared with
//! the plan's prediction, and every lock checked against the measured
//! pressures.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use vine_model::statics::hold_check;
use vine_model::{Pose, RobotParams, RobotState, Segment, tip_pose};
use vine_protocol::{DeviceState, HostMsg, Limits, Telemetry};

use crate::link::Link;
use crate::log::ShapeKind;
use crate::plan_file::{PlanFile, PlanStep, arcs, implied_segments, payout};
use crate::session::{HostError, Session};

/// How close the run must follow the plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// A reel is at its target within this (m).
    pub reel_m: f64,
    /// A pressure is at its target within this (Pa).
    pub pressure_pa: f64,
    /// The implied tip stays this close to the predicted one (m).
    pub tip_m: f64,
    /// ... and its heading this close (rad).
    pub heading_rad: f64,
    /// A step may take this many times its planned duration, plus
    /// `slack_s`, before the run stops.
    pub time_factor: f64,
    /// Extra time per step (s).
    pub slack_s: f64,
    /// Before the first step every reel must be this close to where the
    /// plan starts (m) ...
    pub start_m: f64,
    /// ... unless the run is asked to start from wherever the robot is.
    pub from_here: bool,
}

impl Default for Tolerance {
    /// 0.5 mm on a reel, 2 kPa on a pressure, 5 mm and 3 deg on the tip,
    /// three times the planned duration plus 10 s; every reel within 2 mm
    /// of the plan's start before the first step.
    fn default() -> Self {
        Tolerance {
            reel_m: 0.5e-3,
            pressure_pa: 2_000.0,
            tip_m: 5e-3,
            heading_rad: 3f64.to_radians(),
            time_factor: 3.0,
            slack_s: 10.0,
            start_m: 2e-3,
            from_here: false,
        }
    }
}

/// Progress of a run, for a display.
#[derive(Clone, Debug, PartialEq)]
pub enum Progress {
    /// A step started.
    Step {
        /// Its index.
        index: usize,
        /// Steps in all.
        of: usize,
        /// What it does.
        note: String,
    },
    /// A step finished, with the implied tip's distance from the prediction.
    Reached {
        /// Its index.
        index: usize,
        /// Tip error (m).
        tip_error_m: f64,
        /// Heading error (rad).
        heading_error_rad: f64,
        /// How long it took (s).
        seconds: f64,
    },
    /// Held before a step ([`run_plan_paused`]).
    Paused {
        /// The step that waits.
        before: usize,
    },
    /// Going on.
    Resumed {
        /// The step that starts now.
        before: usize,
    },
}

/// What a finished run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct RunReport {
    /// Steps executed.
    pub steps: usize,
    /// Largest implied tip error over the steps (m).
    pub max_tip_error_m: f64,
    /// The final implied tip (world).
    pub final_tip: Pose,
    /// The plan's final tip (world).
    pub planned_tip: Pose,
    /// Wall time (s).
    pub seconds: f64,
    /// Telemetry frames received.
    pub telemetry_frames: u64,
}

/// The device limits of a robot: its geometry and pressures, and speeds
/// twice its planning speeds (the plan's durations assume those).
pub fn limits_of(params: &RobotParams) -> Limits {
    Limits {
        tendons: 2,
        locking_bodies: 2,
        min_side_ratio: params.min_side_arc_ratio as f32,
        tendon_min_m: (-(1.0 - params.min_side_arc_ratio) * params.max_length) as f32,
        main_reel_max_m: (2.0 * params.max_length) as f32,
        locking_reel_max_m: (2.0 * params.max_length) as f32,
        tendon_rate_max_m_s: (2.0 * params.tendon_speed) as f32,
        // The payout rate of eversion at the grow pressure: the reel keeps
        // pace with the body.
        main_rate_max_m_s: (2.0 * params.growth_rate * (params.grow_pressure - params.growth_threshold).max(1.0))
            as f32,
        locking_rate_max_m_s: (4.0 * params.locking_speed) as f32,
        main_pressure_max_pa: (params.grow_pressure * 1.2) as f32,
        locking_pressure_max_pa: params.max_locking_pressure as f32,
        growth_threshold_pa: params.growth_threshold as f32,
    }
}

/// Reel positions of a telemetry frame (m).
pub fn reel_positions(t: &Telemetry) -> Vec<f64> {
    t.reels.iter().map(|r| r.position_m as f64).collect()
}

/// A lock whose hold margin at the measured pressures stays negative this
/// long is reported as slipping.
pub const SLIP_CONFIRM: Duration = Duration::from_millis(500);

/// After a grow step's reel has paid out, the pressure is held this long
/// before it comes back down (the body catches up with the payout).
pub const GROW_SETTLE: Duration = Duration::from_millis(500);

fn reels_at(step: &PlanStep, t: &Telemetry, tol: &Tolerance) -> bool {
    let g = step.targets;
    let want = [g.tendon_a_m, g.tendon_b_m, g.main_reel_m, payout(g.locking_reel_a_m), payout(g.locking_reel_b_m)];
    let reels = reel_positions(t);
    reels.len() >= want.len() && want.iter().zip(&reels).all(|(w, r)| (w - r).abs() <= tol.reel_m)
}

/// Someone outside the run who may ask for an emergency stop (`vine estop`
/// through the control socket, [`crate::control::ControlSocket`]).
pub trait EstopSource {
    /// Whether an emergency stop was asked for since the last call.
    fn requested(&self) -> bool;
    /// The device acknowledged it (`true`) or did not.
    fn answered(&self, sent: bool);
}

#[cfg(unix)]
impl EstopSource for crate::control::ControlSocket {
    fn requested(&self) -> bool {
        self.estop_requested()
    }
    fn answered(&self, sent: bool) {
        if sent { self.estop_sent() } else { self.estop_failed() }
    }
}

/// What may end or hold a run from outside it.
#[derive(Clone, Copy)]
pub struct Control<'a> {
    /// Set (Ctrl-C): the robot is told to stop (every reel where it is,
    /// pressures held) and the run ends.
    pub stop: &'a AtomicBool,
    /// Set: the run holds before its next step.
    pub pause: Option<&'a AtomicBool>,
    /// An emergency stop from outside: sent to the device at once.
    pub estop: Option<&'a dyn EstopSource>,
}

/// One turn of every wait: send an emergency stop asked for from outside,
/// stop the robot if asked to (Ctrl-C), read what arrives for 10 ms, and
/// error on a fault or an emergency stop.
fn tick<L: Link>(session: &mut Session<L>, ctl: &Control) -> Result<(), HostError> {
    if let Some(e) = ctl.estop
        && e.requested()
    {
        let sent = session.command(vine_protocol::HostMsg::EStop);
        e.answered(sent.is_ok());
        sent?;
        return Err(HostError::EStopRequested);
    }
    if ctl.stop.load(Ordering::Relaxed) {
        session.stop_now()?;
        return Err(HostError::Interrupted);
    }
    session.poll(Duration::from_millis(10))?;
    session.check_healthy()
}

/// Poll until `done` holds for the telemetry (or a fault, `stop`, or the
/// step's time limit).
fn wait_for<L: Link>(
    session: &mut Session<L>,
    step: &PlanStep,
    tol: &Tolerance,
    ctl: &Control,
    limit: Duration,
    t0: Duration,
    done: impl Fn(&Telemetry) -> bool,
) -> Result<(), HostError> {
    loop {
        tick(session, ctl)?;
        if session.telemetry().is_some_and(&done) {
            return Ok(());
        }
        if session.now() > t0 + limit {
            session.stop_now()?;
            return Err(too_long(step, limit, tol));
        }
    }
}

fn too_long(step: &PlanStep, limit: Duration, tol: &Tolerance) -> HostError {
    HostError::Diverged(format!(
        "step {} did not reach its targets within {:.1} s ({}x its planned {:.1} s + {:.0} s); stopped",
        step.index + 1,
        limit.as_secs_f64(),
        tol.time_factor,
        step.duration_s,
        tol.slack_s
    ))
}

/// [`too_long`], naming what is off.
fn too_long_at(step: &PlanStep, limit: Duration, tol: &Tolerance, t: &Telemetry) -> HostError {
    let g = step.targets;
    let mut off = Vec::new();
    let names = ["tendon A", "tendon B", "main reel", "locking reel A", "locking reel B"];
    let want = [g.tendon_a_m, g.tendon_b_m, g.main_reel_m, payout(g.locking_reel_a_m), payout(g.locking_reel_b_m)];
    for ((name, w), r) in names.iter().zip(want).zip(reel_positions(t)) {
        if (w - r).abs() > tol.reel_m {
            off.push(format!("the {name} is at {:.1} mm against {:.1} mm", r * 1e3, w * 1e3));
        }
    }
    for (name, m, w) in [
        ("main", t.main_pressure_pa as f64, g.main_pressure_kpa * 1e3),
        ("locking", t.locking_pressure_pa as f64, g.locking_pressure_kpa * 1e3),
    ] {
        if (m - w).abs() > tol.pressure_pa {
            off.push(format!("the {name} pressure measures {:.1} kPa against {:.1} kPa", m / 1e3, w / 1e3));
        }
    }
    match too_long(step, limit, tol) {
        HostError::Diverged(text) if !off.is_empty() => HostError::Diverged(format!("{text}: {}", off.join("; "))),
        e => e,
    }
}

fn reached(step: &PlanStep, t: &Telemetry, tol: &Tolerance) -> bool {
    let g = step.targets;
    let reels_ok = reels_at(step, t, tol);
    let pressures_ok = (t.main_pressure_pa as f64 - g.main_pressure_kpa * 1e3).abs() <= tol.pressure_pa
        && (t.locking_pressure_pa as f64 - g.locking_pressure_kpa * 1e3).abs() <= tol.pressure_pa;
    reels_ok && pressures_ok && matches!(t.state, DeviceState::Holding | DeviceState::Running)
}

/// Before the first step: the device reports every reel homed and, unless
/// the run starts from here, at the plan's start (every plan starts at the
/// base: nothing everted, nothing locked, the tendons slack, every reel at
/// 0), within `tol.start_m`; else refused, naming the reel and both
/// positions, before anything moves.
fn check_start<L: Link>(session: &mut Session<L>, tol: &Tolerance, ctl: &Control) -> Result<(), HostError> {
    let start = session.now();
    while session.telemetry().is_none() {
        tick(session, ctl)?;
        if session.now() > start + Duration::from_secs(2) {
            return Err(HostError::NoAnswer { what: "telemetry".into(), waited_ms: 2000 });
        }
    }
    let t = session.telemetry().cloned().unwrap_or_else(|| unreachable!("waited for above"));
    let layout = vine_protocol::Layout::PLANAR;
    let reels = reel_positions(&t);
    let unhomed: Vec<&str> =
        (0..reels.len()).filter(|&i| t.homed & (1 << i) == 0).filter_map(|i| layout.name(i)).collect();
    if !unhomed.is_empty() {
        return Err(HostError::Unhomed(unhomed.join(", ")));
    }
    if tol.from_here {
        return Ok(());
    }
    for (i, &x) in reels.iter().enumerate() {
        if x.abs() > tol.start_m {
            return Err(HostError::NotAtStart {
                reel: layout.name(i).unwrap_or("a reel").to_string(),
                at_m: x,
                start_m: 0.0,
                tolerance_m: tol.start_m,
            });
        }
    }
    Ok(())
}

/// Execute `plan` for `params` (robot frame at `base`) over `session`:
/// handshake and limits first, then every step. Stops, telling the device
/// to stop, on a fault, a divergence, a lock that cannot hold at the
/// measured pressures, a step that takes too long, or `stop`.
pub fn run_plan<L: Link>(
    session: &mut Session<L>,
    plan: &PlanFile,
    params: &RobotParams,
    base: Pose,
    tol: &Tolerance,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(&Progress),
) -> Result<RunReport, HostError> {
    run_plan_with(session, plan, params, base, tol, &Control { stop, pause: None, estop: None }, progress)
}

/// [`run_plan`], holding between steps while `pause` is set (the session
/// keeps polling and sending heartbeats; `stop` still ends the run).
#[allow(clippy::too_many_arguments)]
pub fn run_plan_paused<L: Link>(
    session: &mut Session<L>,
    plan: &PlanFile,
    params: &RobotParams,
    base: Pose,
    tol: &Tolerance,
    stop: &AtomicBool,
    pause: Option<&AtomicBool>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<RunReport, HostError> {
    run_plan_with(session, plan, params, base, tol, &Control { stop, pause, estop: None }, progress)
}

/// [`run_plan`] under `ctl`: Ctrl-C, a pause between steps, and an
/// emergency stop asked for from outside.
pub fn run_plan_with<L: Link>(
    session: &mut Session<L>,
    plan: &PlanFile,
    params: &RobotParams,
    base: Pose,
    tol: &Tolerance,
    ctl: &Control,
    progress: &mut dyn FnMut(&Progress),
) -> Result<RunReport, HostError> {
    let started = session.now();
    let hello = session.hello()?;
    // The whole plan is checked against the limits the device will have
    // in force (its hard limits tightened by this robot's) before the
    // first command that moves anything.
    let host = limits_of(params);
    let in_force = vine_firmware::safety::tighten(&hello.limits, &host).map_err(|_| HostError::Counts {
        device: (hello.limits.tendons, hello.limits.locking_bodies),
        robot: (host.tendons, host.locking_bodies),
    })?;
    plan.check(&in_force)?;
    session.configure(host)?;
    check_start(session, tol, ctl)?;
    let r = params.tendon_offset;
    let width = params.body_diameter;
    let mut locked: Vec<Segment> = Vec::new();
    let mut max_err = 0.0f64;
    let mut final_tip = base;
    let n = plan.steps.len();
    for step in &plan.steps {
        if let Some(pause) = ctl.pause
            && pause.load(Ordering::Relaxed)
        {
            progress(&Progress::Paused { before: step.index });
            while pause.load(Ordering::Relaxed) {
                tick(session, ctl)?;
            }
            progress(&Progress::Resumed { before: step.index });
        }
        progress(&Progress::Step { index: step.index, of: n, note: step.note.clone() });
        let at = session.log_time();
        if let Some(rec) = session.recorder() {
            rec.event(at, &format!("step {} of {}: {}", step.index + 1, n, step.note))?;
            rec.shape(at, ShapeKind::Predicted, base, &arcs(&step.segments(), r), width)?;
        }
        let t0 = session.now();
        // Within a day and a few times that: `check` bounds the duration.
        let limit = Duration::try_from_secs_f64(step.duration_s * tol.time_factor + tol.slack_s)
            .map_err(|_| HostError::Diverged(format!("{}: its time limit is not a duration", step.describe())))?;
        if step.grows() {
            // Grow at the grow pressure until the main reel has paid out
            // (its rate limit is the eversion rate), then settle.
            let growing = step.growing_targets(plan.pressures.grow_kpa);
            session.command(HostMsg::SetTargets(growing))?;
            wait_for(session, step, tol, ctl, limit, t0, |t| {
                reels_at(step, t, tol)
                    && (t.main_pressure_pa as f64 - plan.pressures.grow_kpa * 1e3).abs() <= tol.pressure_pa
            })?;
            let settle = session.now();
            while session.now() < settle + GROW_SETTLE {
                tick(session, ctl)?;
            }
        }
        session.command(HostMsg::SetTargets(step.protocol_targets()))?;
        let mut last_shape = session.now();
        let mut slip_since: Option<Duration> = None;
        loop {
            tick(session, ctl)?;
            let Some(t) = session.telemetry().cloned() else { continue };
            let segs = implied_segments(&reel_positions(&t), &locked);
            let draw = session.now() >= last_shape + Duration::from_millis(100);
            if draw {
                last_shape = session.now();
            }
            let at = session.log_time();
            if draw && let Some(rec) = session.recorder() {
                rec.shape(at, ShapeKind::Measured, base, &arcs(&segs, r), width)?;
            }
            // The locks must hold at what the pressures measure: those made
            // so far, and a lock step's own once its bodies are out.
            let mut holding = locked.clone();
            if step.action == "lock" && reels_at(step, &t, tol) {
                holding = step.segments();
            }
            if !holding.is_empty()
                && let Ok(state) = RobotState::from_segments(holding, Segment::default(), params)
            {
                let h = hold_check(params, &state, t.main_pressure_pa as f64, t.locking_pressure_pa as f64);
                let bad = h.min_margin().is_some_and(|m| m < 0.0);
                if !bad {
                    slip_since = None;
                }
                if bad && session.now() > *slip_since.get_or_insert(session.now()) + SLIP_CONFIRM {
                    session.stop_now()?;
                    return Err(HostError::Diverged(format!(
                        "step {}: the lock cannot hold at the measured pressures (main {:.1} kPa, locking {:.1} kPa; margin {:.2} N): the locked shape is slipping; stopped",
                        step.index + 1,
                        t.main_pressure_pa as f64 / 1e3,
                        t.locking_pressure_pa as f64 / 1e3,
                        h.min_margin().unwrap_or(0.0)
                    )));
                }
            }
            if reached(step, &t, tol) {
                let tip = base.compose(tip_pose(&arcs(&segs, r)));
                let want = step.tip();
                let err = tip.position().distance(want.position());
                let herr = vine_model::math::wrap_radians(tip.phi - want.phi).abs();
                max_err = max_err.max(err);
                final_tip = tip;
                let at = session.log_time();
                if let Some(rec) = session.recorder() {
                    rec.shape(at, ShapeKind::Measured, base, &arcs(&segs, r), width)?;
                }
                if err > tol.tip_m || herr > tol.heading_rad {
                    session.stop_now()?;
                    return Err(HostError::Diverged(format!(
                        "step {}: the body the telemetry implies ends {:.1} mm and {:.1} deg from the plan's tip (tolerance {:.1} mm, {:.1} deg); stopped",
                        step.index + 1,
                        err * 1e3,
                        herr.to_degrees(),
                        tol.tip_m * 1e3,
                        tol.heading_rad.to_degrees()
                    )));
                }
                progress(&Progress::Reached {
                    index: step.index,
                    tip_error_m: err,
                    heading_error_rad: herr,
                    seconds: (session.now() - t0).as_secs_f64(),
                });
                break;
            }
            if session.now() > t0 + limit {
                session.stop_now()?;
                return Err(too_long_at(step, limit, tol, &t));
            }
        }
        if step.action == "lock" {
            // What the plan locked is the record of the locked shape: all of
            // a lock step's body (its free segment is empty until the next
            // steer and grow).
            locked = step.segments();
        }
    }
    let planned_tip = plan.steps.last().map_or(base, PlanStep::tip);
    Ok(RunReport {
        steps: n,
        max_tip_error_m: max_err,
        final_tip,
        planned_tip,
        seconds: (session.now() - started).as_secs_f64(),
        telemetry_frames: session.telemetry_frames(),
    })
}
