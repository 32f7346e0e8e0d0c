//! Reading a plan document (`vine plan --json`, schema `vine-plan/1`) for
//! execution, and what the host derives from it: the actuator targets of
//! every step in protocol units, and the body a step predicts.

use std::path::Path;

use serde::Deserialize;
use vine_model::{Arc, Pose, Segment, TendonDisplacement};
use vine_protocol::{MAX_LOCKING, MAX_TENDONS, Targets};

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
    /// Unreadable.
    #[error("plan {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// Not a plan document.
    #[error("plan {path}: not a plan document ({source}); write one with `vine plan --json FILE`")]
    Json {
        /// The file.
        path: String,
        /// Why.
        source: serde_json::Error,
    },
    /// Another schema.
    #[error("plan {path}: schema is {found:?}, this vine executes {PLAN_SCHEMA:?}")]
    Schema {
        /// The file.
        path: String,
        /// What it says.
        found: String,
    },
    /// A refusal, not a plan.
    #[error("plan {path}: the planner found no plan for this target (reachable: false); nothing to execute")]
    Unreachable {
        /// The file.
        path: String,
    },
    /// A value that is not a finite number.
    #[error("plan {path}: step {step}: {field} is {value}, which is not a finite number")]
    NotFinite {
        /// The file.
        path: String,
        /// The step.
        step: usize,
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

impl PlanFile {
    /// Read and check a plan document.
    pub fn read(path: &Path) -> Result<Self, PlanFileError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| PlanFileError::Io { path: p.clone(), source })?;
        Self::parse(&text, &p)
    }

    /// Parse and check a plan document's text (`path` names it in errors).
    pub fn parse(text: &str, path: &str) -> Result<Self, PlanFileError> {
        let plan: PlanFile =
            serde_json::from_str(text).map_err(|source| PlanFileError::Json { path: path.into(), source })?;
        if plan.schema != PLAN_SCHEMA {
            return Err(PlanFileError::Schema { path: path.into(), found: plan.schema });
        }
        if !plan.reachable {
            return Err(PlanFileError::Unreachable { path: path.into() });
        }
        for s in &plan.steps {
            let t = s.targets;
            for (field, value) in [
                ("tendon_a_m", t.tendon_a_m),
                ("tendon_b_m", t.tendon_b_m),
                ("main_reel_m", t.main_reel_m),
                ("locking_reel_a_m", t.locking_reel_a_m),
                ("locking_reel_b_m", t.locking_reel_b_m),
                ("main_pressure_kpa", t.main_pressure_kpa),
                ("locking_pressure_kpa", t.locking_pressure_kpa),
                ("duration_s", s.duration_s),
            ] {
                if !value.is_finite() {
                    return Err(PlanFileError::NotFinite { path: path.into(), step: s.index, field, value });
                }
            }
        }
        Ok(plan)
    }
}

impl PlanStep {
    /// Whether the step grows the body (the main pressure may then exceed
    /// the growth threshold).
    pub fn grows(&self) -> bool {
        self.action == "grow"
    }

    /// The targets while a grow step grows: its end targets at the grow
    /// pressure `grow_kpa` with growth allowed (the end targets bring the
    /// pressure back to the hold pressure).
    pub fn growing_targets(&self, grow_kpa: f64) -> Targets {
        Targets { main_pressure_pa: (grow_kpa * 1e3) as f32, grow: true, ..self.protocol_targets() }
    }

    /// The step's end targets in protocol units (SI, `f32`); growth is
    /// never allowed at a step's end.
    pub fn protocol_targets(&self) -> Targets {
        let t = self.targets;
        let mut tendons = heapless::Vec::<f32, MAX_TENDONS>::new();
        let mut locking = heapless::Vec::<f32, MAX_LOCKING>::new();
        // Two of each: within the capacity.
        let _ = tendons.push(t.tendon_a_m as f32);
        let _ = tendons.push(t.tendon_b_m as f32);
        let _ = locking.push(t.locking_reel_a_m.max(0.0) as f32);
        let _ = locking.push(t.locking_reel_b_m.max(0.0) as f32);
        Targets {
            tendons_m: tendons,
            main_reel_m: t.main_reel_m as f32,
            locking_reels_m: locking,
            main_pressure_pa: (t.main_pressure_kpa * 1e3) as f32,
            locking_pressure_pa: (t.locking_pressure_kpa * 1e3) as f32,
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
