//! Reading a plan document (`vine plan --json`, schema `vine-plan/1`) for
//! execution, and what the host derives from it: the actuator targets of
//! every step in protocol units, and the body a step predicts.
//!
//! A plan is checked whole before anything moves ([`PlanFile::check`]):
//! every step's action, number, duration, predicted shape and set points,
//! the set points by the firmware's own rules
//! ([`vine_firmware::safety::goal_breach`]) under the limits in force. A
//! plan that cannot run is refused with one line naming the step, the
//! field, its value and what is allowed; nothing is clamped.

use std::path::Path;

use serde::Deserialize;
use vine_firmware::safety::{Breach, Goal, GoalItem, Rule, goal_breach};
use vine_model::error::{Clean, Quoted};
use vine_model::units::number_text;
use vine_model::{Arc, Pose, Segment, TendonDisplacement};
use vine_protocol::{Limits, MAX_LOCKING, MAX_TENDONS, Targets};

/// Largest plan file read (bytes): 16 MiB (a plan of ten locks is 20 kB).
pub const PLAN_FILE_LIMIT: u64 = 16 << 20;

/// Longest step a plan may ask for (s): a day. A step's time limit is a
/// multiple of its planned duration, so a plan cannot make a wait endless.
pub const MAX_STEP_S: f64 = 86_400.0;

/// The actions a host executes.
pub const ACTIONS: [&str; 3] = ["steer", "grow", "lock"];

/// The plan schema this host executes.
pub const PLAN_SCHEMA: &str = "vine-plan/1";

/// A plan, as far as execution needs it.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct PlanFile {
    /// `vine-plan/1`.
    pub schema: String,
    /// Whether the planner found a plan.
    pub reachable: bool,
    /// The robot's name.
    pub robot: String,
    /// The scene's name.
    pub scene: String,
    /// Lock events.
    pub locks: usize,
    /// The pressures it uses.
    pub pressures: PlanPressures,
    /// The steps, in order.
    pub steps: Vec<PlanStep>,
    /// Where it was read from, for messages (not in the file).
    #[serde(skip)]
    pub origin: String,
}

/// The plan's pressures (kPa).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct PlanPressures {
    /// Main pressure while steering and locking.
    pub hold_kpa: f64,
    /// Main pressure while growing.
    pub grow_kpa: f64,
    /// Locking pressure.
    pub locking_kpa: f64,
}

/// One step.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct PlanStep {
    /// Position in the sequence.
    pub index: usize,
    /// steer, grow or lock.
    pub action: String,
    /// Estimated duration (s).
    pub duration_s: f64,
    /// Set points at the end of the step.
    pub targets: PlanTargets,
    /// The body after the step, base first.
    pub shape: Vec<PlanSegment>,
    /// Its tip (world).
    pub tip: PlanPose,
    /// One line for people.
    pub note: String,
}

/// A step's set points, as the plan writes them.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct PlanTargets {
    /// Tendon A reel displacement (m).
    pub tendon_a_m: f64,
    /// Tendon B reel displacement (m).
    pub tendon_b_m: f64,
    /// Main reel payout (m).
    pub main_reel_m: f64,
    /// Locking reel A payout (m).
    pub locking_reel_a_m: f64,
    /// Locking reel B payout (m).
    pub locking_reel_b_m: f64,
    /// Main-body pressure (kPa).
    pub main_pressure_kpa: f64,
    /// Locking pressure (kPa).
    pub locking_pressure_kpa: f64,
}

/// A segment of a step's shape.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct PlanSegment {
    /// Material length L (m).
    pub material_length_m: f64,
    /// dA (m).
    pub tendon_a_m: f64,
    /// dB (m).
    pub tendon_b_m: f64,
}

/// A pose as the plan writes it.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct PlanPose {
    /// x (m).
    pub x_m: f64,
    /// y (m).
    pub y_m: f64,
    /// Approach angle (deg).
    pub phi_deg: f64,
}

/// Why a plan file cannot be executed.
#[derive(Debug, thiserror::Error)]
pub enum PlanFileError {
    /// Unreadable, or not a regular file within [`PLAN_FILE_LIMIT`].
    #[error("plan {0}")]
    File(vine_config::ConfigError),
    /// Not a plan document.
    #[error(
        "plan {}: not a plan document ({}); write one with `vine plan --json FILE`",
        Clean(.path),
        json_error_text(.error)
    )]
    Json {
        /// The file.
        path: String,
        /// Why.
        error: serde_json::Error,
    },
    /// Another schema.
    #[error("plan {}: schema is {}, this vine executes {PLAN_SCHEMA:?}", Clean(.path), Quoted(.found))]
    Schema {
        /// The file.
        path: String,
        /// What it says.
        found: String,
    },
    /// A refusal, not a plan.
    #[error(
        "plan {}: the planner found no plan for this target (reachable: false); nothing to execute",
        Clean(.path)
    )]
    Unreachable {
        /// The file.
        path: String,
    },
    /// A step that cannot run: its field, value and what is allowed.
    #[error("plan {}: {at}: {field} is {value}; allowed {allowed}", Clean(.path))]
    Step {
        /// The file.
        path: String,
        /// Which step ("step 3 (lock)", 1-based as runs count them).
        at: String,
        /// The field, as the file names it.
        field: String,
        /// Its value, in people's units.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A plan without steps.
    #[error("plan {}: has no steps; nothing to execute", Clean(.path))]
    Empty {
        /// The file.
        path: String,
    },
}

/// A JSON error as one bounded line: the parser's message with every piece
/// of the document it quotes (between `"` or backticks) escaped and cut
/// short, and its line and column.
fn json_error_text(e: &serde_json::Error) -> String {
    let msg = e.to_string();
    let msg = msg.rsplit_once(" at line ").map_or(msg.as_str(), |(m, _)| m);
    let mut out = String::new();
    let mut chars = msg.chars();
    while let Some(c) = chars.next() {
        if c == '"' || c == '`' {
            let quoted: String = chars.by_ref().take_while(|&q| q != c).collect();
            out.push(c);
            out.push_str(&Clean(&quoted).to_string());
            out.push(c);
        } else if !c.is_control() {
            out.push(c);
        }
        if out.chars().count() > 200 {
            out.push_str("...");
            break;
        }
    }
    if e.line() > 0 {
        out.push_str(&format!(" at line {} column {}", e.line(), e.column()));
    }
    out
}

/// A length in mm for a message (in m where mm would overflow: a plan's
/// 1e308 m is not "inf mm").
fn mm(v: f64) -> String {
    if (v * 1e3).is_finite() { format!("{} mm", number_text(v * 1e3)) } else { format!("{} m", number_text(v)) }
}

/// A pressure in kPa for a message (the plan's own unit).
fn kpa(v: f64) -> String {
    format!("{} kPa", number_text(v))
}

impl PlanFile {
    /// Read a plan document: a regular file within [`PLAN_FILE_LIMIT`]
    /// (a FIFO or a device is refused before it is opened, so a read never
    /// blocks), parsed and checked as [`PlanFile::parse`] does.
    pub fn read(path: &Path) -> Result<Self, PlanFileError> {
        let text = vine_config::files::read_text(path, PLAN_FILE_LIMIT, "plan").map_err(PlanFileError::File)?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse a plan document's text (`path` names it in errors) and check
    /// what needs no limits: the schema, that it is a plan, and every
    /// step's number, action, duration, shape and finite set points.
    pub fn parse(text: &str, path: &str) -> Result<Self, PlanFileError> {
        let mut plan: PlanFile =
            serde_json::from_str(text).map_err(|error| PlanFileError::Json { path: path.into(), error })?;
        plan.origin = path.into();
        if plan.schema != PLAN_SCHEMA {
            return Err(PlanFileError::Schema { path: path.into(), found: plan.schema });
        }
        if !plan.reachable {
            return Err(PlanFileError::Unreachable { path: path.into() });
        }
        if plan.steps.is_empty() {
            return Err(PlanFileError::Empty { path: path.into() });
        }
        let err = |at: String, field: &str, value: String, allowed: &str| PlanFileError::Step {
            path: path.into(),
            at,
            field: field.into(),
            value,
            allowed: allowed.into(),
        };
        let p = plan.pressures;
        for (field, v) in [
            ("pressures.hold_kpa", p.hold_kpa),
            ("pressures.grow_kpa", p.grow_kpa),
            ("pressures.locking_kpa", p.locking_kpa),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(err("the plan".into(), field, kpa(v), "a pressure of 0 kPa or more"));
            }
        }
        for (i, s) in plan.steps.iter().enumerate() {
            if s.index != i {
                return Err(err(
                    format!("the step at position {}", i + 1),
                    "index",
                    s.index.to_string(),
                    &format!("{i} (steps are numbered from 0, in order)"),
                ));
            }
            let at = s.describe();
            if !ACTIONS.contains(&s.action.as_str()) {
                return Err(err(at, "action", Quoted(&s.action).to_string(), "\"steer\", \"grow\" or \"lock\""));
            }
            if !(s.duration_s.is_finite() && (0.0..=MAX_STEP_S).contains(&s.duration_s)) {
                return Err(err(
                    at,
                    "duration_s",
                    format!("{} s", number_text(s.duration_s)),
                    &format!("0 to {} s (a day)", number_text(MAX_STEP_S)),
                ));
            }
            let t = s.targets;
            for (field, v) in [
                ("targets.tendon_a_m", t.tendon_a_m),
                ("targets.tendon_b_m", t.tendon_b_m),
                ("targets.main_reel_m", t.main_reel_m),
                ("targets.locking_reel_a_m", t.locking_reel_a_m),
                ("targets.locking_reel_b_m", t.locking_reel_b_m),
                ("targets.main_pressure_kpa", t.main_pressure_kpa),
                ("targets.locking_pressure_kpa", t.locking_pressure_kpa),
            ] {
                if !v.is_finite() {
                    return Err(err(at, field, number_text(v), "a finite number"));
                }
            }
            for (k, seg) in s.shape.iter().enumerate() {
                let field = |name: &str| format!("shape[{k}].{name}");
                if !(seg.material_length_m.is_finite() && seg.material_length_m >= 0.0) {
                    return Err(err(at, &field("material_length_m"), mm(seg.material_length_m), "0 mm or more"));
                }
                for (name, d) in [("tendon_a_m", seg.tendon_a_m), ("tendon_b_m", seg.tendon_b_m)] {
                    if !(d.is_finite() && d <= 0.0) {
                        return Err(err(at, &field(name), mm(d), "0 mm or less (a tendon shortens)"));
                    }
                }
            }
            for (field, v) in [("tip.x_m", s.tip.x_m), ("tip.y_m", s.tip.y_m), ("tip.phi_deg", s.tip.phi_deg)] {
                if !v.is_finite() {
                    return Err(err(at, field, number_text(v), "a finite number"));
                }
            }
        }
        Ok(plan)
    }

    /// Check every step's set points against `limits` (the limits in
    /// force on the device, or those a robot would configure) by the
    /// firmware's own rules: the end targets of every step, and a grow
    /// step's targets while it grows. The first that breaks a rule is
    /// refused with its step, field, value and the allowed range.
    pub fn check(&self, limits: &Limits) -> Result<(), PlanFileError> {
        let path = self.origin.as_str();
        for s in &self.steps {
            let mut goals = vec![(s.protocol_targets(), false)];
            if s.grows() {
                goals.push((s.growing_targets(self.pressures.grow_kpa), true));
            }
            for (targets, growing) in goals {
                let goal = Goal::from_targets(&targets, limits).map_err(|_| PlanFileError::Step {
                    path: path.into(),
                    at: s.describe(),
                    field: "targets".into(),
                    value: format!(
                        "{} tendons and {} locking reels",
                        targets.tendons_m.len(),
                        targets.locking_reels_m.len()
                    ),
                    allowed: format!(
                        "{} tendons and {} locking reels (the device's)",
                        limits.tendons, limits.locking_bodies
                    ),
                })?;
                if let Some(b) = goal_breach(&goal, limits) {
                    return Err(self.breach(s, &b, growing, path));
                }
            }
        }
        Ok(())
    }

    /// The refusal for a breach, naming the plan's own field and value.
    fn breach(&self, s: &PlanStep, b: &Breach, growing: bool, path: &str) -> PlanFileError {
        let t = s.targets;
        let (field, value, what) = match b.at {
            GoalItem::Reel(0) => ("targets.tendon_a_m", mm(t.tendon_a_m), "tendon A"),
            GoalItem::Reel(1) => ("targets.tendon_b_m", mm(t.tendon_b_m), "tendon B"),
            GoalItem::Reel(2) => ("targets.main_reel_m", mm(t.main_reel_m), "the main reel"),
            GoalItem::Reel(3) => ("targets.locking_reel_a_m", mm(t.locking_reel_a_m), "locking reel A"),
            GoalItem::Reel(4) => ("targets.locking_reel_b_m", mm(t.locking_reel_b_m), "locking reel B"),
            GoalItem::Reel(_) => ("targets", String::from("a reel past the device's"), "reels"),
            GoalItem::MainPressure if growing => {
                ("pressures.grow_kpa", kpa(self.pressures.grow_kpa), "the main pressure while growing")
            }
            GoalItem::MainPressure => ("targets.main_pressure_kpa", kpa(t.main_pressure_kpa), "the main pressure"),
            GoalItem::LockingPressure => {
                ("targets.locking_pressure_kpa", kpa(t.locking_pressure_kpa), "the locking pressure")
            }
        };
        // A limit as the decimal its `f32` stands for (1.2, not 1.2000000477).
        let dec = |v: f32| v.to_string().parse::<f64>().unwrap_or(v as f64);
        let range = |lo: f32, hi: f32| match b.at {
            GoalItem::MainPressure | GoalItem::LockingPressure => {
                format!("{} to {} kPa", number_text(dec(lo) / 1e3), number_text(dec(hi) / 1e3))
            }
            GoalItem::Reel(_) => format!("{} to {} mm", number_text(dec(lo) * 1e3), number_text(dec(hi) * 1e3)),
        };
        let allowed = match b.rule {
            Rule::NotFinite | Rule::Unfitted => "a finite number for every fitted reel".to_string(),
            Rule::Travel => format!("{} ({what}'s travel in the limits in force)", range(b.min, b.max)),
            Rule::PastTip => {
                format!("{} (a locking body never passes the tip: at most the main reel)", range(b.min, b.max))
            }
            Rule::SideArc => format!(
                "{} (the side-arc limit for the step's everted length, half the main reel)",
                range(b.min, b.max)
            ),
            Rule::PressureCap => format!("{} ({what}'s cap in force)", range(b.min, b.max)),
            Rule::GrowthThreshold => {
                format!("{} (at most the growth threshold outside a grow step)", range(b.min, b.max))
            }
        };
        PlanFileError::Step { path: path.into(), at: s.describe(), field: field.into(), value, allowed }
    }
}

/// A plan's payout as the protocol sends it: a negative zero is sent as
/// 0, anything else as it is (a negative payout is refused by the check,
/// never clamped).
pub(crate) fn payout(v: f64) -> f64 {
    if v == 0.0 { 0.0 } else { v }
}

/// An `f64` set point as the protocol's `f32`: beyond the `f32` range it
/// is the largest `f32` of its sign, so the check names it outside its
/// range (the message quotes the plan's own value) rather than as an
/// infinity.
fn wire(v: f64) -> f32 {
    if v.abs() > f32::MAX as f64 { (f32::MAX as f64).copysign(v) as f32 } else { v as f32 }
}

impl PlanStep {
    /// "step 3 (lock)": the step as runs count them, from 1.
    pub fn describe(&self) -> String {
        format!("step {} ({})", self.index + 1, Clean(&self.action))
    }

    /// Whether the step grows the body (the main pressure may then exceed
    /// the growth threshold).
    pub fn grows(&self) -> bool {
        self.action == "grow"
    }

    /// The targets while a grow step grows: its end targets at the grow
    /// pressure `grow_kpa` with growth allowed (the end targets bring the
    /// pressure back to the hold pressure).
    pub fn growing_targets(&self, grow_kpa: f64) -> Targets {
        Targets { main_pressure_pa: wire(grow_kpa * 1e3), grow: true, ..self.protocol_targets() }
    }

    /// The step's end targets in protocol units (SI, `f32`); growth is
    /// never allowed at a step's end.
    pub fn protocol_targets(&self) -> Targets {
        let t = self.targets;
        let mut tendons = heapless::Vec::<f32, MAX_TENDONS>::new();
        let mut locking = heapless::Vec::<f32, MAX_LOCKING>::new();
        // Two of each: within the capacity.
        let _ = tendons.push(wire(t.tendon_a_m));
        let _ = tendons.push(wire(t.tendon_b_m));
        let _ = locking.push(wire(payout(t.locking_reel_a_m)));
        let _ = locking.push(wire(payout(t.locking_reel_b_m)));
        Targets {
            tendons_m: tendons,
            main_reel_m: wire(t.main_reel_m),
            locking_reels_m: locking,
            main_pressure_pa: wire(t.main_pressure_kpa * 1e3),
            locking_pressure_pa: wire(t.locking_pressure_kpa * 1e3),
            grow: false,
        }
    }

    /// The body the step predicts, base first.
    pub fn segments(&self) -> Vec<Segment> {
        self.shape
            .iter()
            .map(|s| Segment::new(s.material_length_m, TendonDisplacement { a: s.tendon_a_m, b: s.tendon_b_m }))
            .collect()
    }

    /// The predicted tip (world).
    pub fn tip(&self) -> Pose {
        Pose::new(self.tip.x_m, self.tip.y_m, self.tip.phi_deg.to_radians())
    }
}

/// The body implied by reel positions (m: tendon A, tendon B, main,
/// locking A, locking B), the way the robot is built (docs/MODEL.md
/// sections 4 and 6): everted length half the main payout, locked up to
/// half the shorter locking payout, the locked part at the curvature it had
/// when it was locked (`locked`, the host's record of the segments locked
/// so far), the free part carrying what the tendon reels hold beyond the
/// locked segments' share.
pub fn implied_segments(reels: &[f64], locked: &[Segment]) -> Vec<Segment> {
    let get = |i: usize| reels.get(i).copied().unwrap_or(0.0);
    let everted = (get(2) / 2.0).max(0.0);
    let locked_len: f64 = locked.iter().map(|s| s.length).sum();
    let (la, lb) = locked.iter().fold((0.0, 0.0), |(a, b), s| (a + s.tendons.a, b + s.tendons.b));
    let mut out = locked.to_vec();
    let free = (everted - locked_len).max(0.0);
    out.push(Segment::new(free, TendonDisplacement { a: (get(0) - la).min(0.0), b: (get(1) - lb).min(0.0) }));
    out
}

/// Arcs of segments for tendon offset `r`.
pub fn arcs(segments: &[Segment], r: f64) -> Vec<Arc> {
    segments.iter().map(|s| s.arc(r)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLAN: &str = r#"{"schema":"vine-plan/1","reachable":true,"robot":"ucsb2021","scene":"free","locks":0,
      "pressures":{"hold_kpa":28.0,"grow_kpa":41.0,"locking_kpa":0.0},
      "steps":[{"index":0,"action":"grow","segment":0,"length_m":0.1,"duration_s":3.0,
        "targets":{"tendon_a_m":-0.01,"tendon_b_m":0.0,"tendon_a_reel_rad":-1.0,"tendon_b_reel_rad":0.0,
          "main_reel_m":0.2,"locking_reel_a_m":-0.0,"locking_reel_b_m":-0.0,"main_pressure_kpa":41.0,"locking_pressure_kpa":0.0},
        "tendon_tension_n":0.0,"shape":[{"material_length_m":0.1,"tendon_a_m":-0.01,"tendon_b_m":0.0,"bend_deg":0,"neutral_length_m":0,"curvature_per_m":0}],
        "tip":{"x_m":0.01,"y_m":0.09,"phi_deg":-17.9},"note":"grow"}]}"#;

    #[test]
    fn a_plan_reads_into_protocol_targets() {
        let p = PlanFile::parse(PLAN, "p.json").unwrap();
        let t = p.steps[0].protocol_targets();
        assert_eq!(t.tendons_m.as_slice(), &[-0.01f32, 0.0]);
        assert_eq!(t.main_reel_m, 0.2);
        assert_eq!(t.main_pressure_pa, 41_000.0);
        assert!(!t.grow, "a step ends without growth");
        let g = p.steps[0].growing_targets(p.pressures.grow_kpa);
        assert!(g.grow && g.main_pressure_pa == 41_000.0 && g.main_reel_m == 0.2);
        // -0.0 payouts are sent as 0.
        assert!(t.locking_reels_m.iter().all(|v| v.to_bits() == 0));
    }

    #[test]
    fn bad_plans_are_refused_with_the_reason() {
        let e = PlanFile::parse(&PLAN.replace("vine-plan/1", "vine-plan/9"), "p.json").unwrap_err().to_string();
        assert!(e.contains("vine-plan/9") && e.contains("p.json"), "{e}");
        let e = PlanFile::parse(&PLAN.replace("\"reachable\":true", "\"reachable\":false"), "p.json").unwrap_err();
        assert!(e.to_string().contains("no plan"), "{e}");
        let e = PlanFile::parse("{", "p.json").unwrap_err().to_string();
        assert!(e.contains("not a plan document"), "{e}");
    }

    #[test]
    fn reels_imply_the_body() {
        let locked = [Segment::new(0.1, TendonDisplacement { a: -0.01, b: 0.0 })];
        let s = implied_segments(&[-0.015, -0.002, 0.4, 0.2, 0.2], &locked);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0], locked[0]);
        assert!((s[1].length - 0.1).abs() < 1e-12);
        assert!((s[1].tendons.a + 0.005).abs() < 1e-12 && (s[1].tendons.b + 0.002).abs() < 1e-12);
    }
}
