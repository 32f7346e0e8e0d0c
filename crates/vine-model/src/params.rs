//! Robot parameters, the built-in `ucsb2021` preset, and their validation.
//!
//! Every parameter is SI inside. [`FIELDS`] is the one list of parameters: it
//! gives each its robot-file name (`body.tendon_offset`), its dimension, the
//! unit people read it in and accessors, so the file reader, `vine robot
//! show` and validation messages all speak of the same names.

use alloc::format;
use alloc::string::{String, ToString};

use crate::error::FieldError;
use crate::units::Dimension;

/// The physical and operating parameters of one vine robot (SI units).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RobotParams {
    /// A name for reports.
    pub name: String,
    /// Main body diameter (m).
    pub body_diameter: f64,
    /// Tendon offset r: neutral axis to the tendon / locking-body line (m).
    pub tendon_offset: f64,
    /// rho: each side arc must stay >= rho * L (catheter length : spacing).
    pub min_side_arc_ratio: f64,
    /// Collision half-width w (m); `None` derives it as body radius plus one
    /// locking-body diameter (guides on both sides of the bending plane).
    pub half_width: Option<f64>,
    /// Maximum everted length L_max (m).
    pub max_length: f64,
    /// Lock lengths must be multiples of this when set (m).
    pub lock_pitch: Option<f64>,
    /// Locking body diameter d_l (m).
    pub locking_body_diameter: f64,
    /// Locking friction coefficient mu.
    pub friction_mu: f64,
    /// Locking adhesion constant C (Pa).
    pub friction_c: f64,
    /// beta of the contact-loss factor g(kappa) = max(0, 1 - beta kappa) (m).
    pub friction_curvature_beta: f64,
    /// Highest locking pressure the robot may use (Pa).
    pub max_locking_pressure: f64,
    /// Lowest locking pressure at which a locking body is everted and stiff
    /// enough to lock (Pa): plans never lock below it.
    pub min_locking_pressure: f64,
    /// Wrinkle offset K (N).
    pub wrinkle_offset: f64,
    /// Growth threshold pressure P_g (Pa).
    pub growth_threshold: f64,
    /// Growth-law gain G: growth speed per pressure above P_g (m/s/Pa).
    pub growth_rate: f64,
    /// Tendon reel radius (m): reel angle * radius = tendon displacement.
    pub tendon_reel_radius: f64,
    /// Tendon capstan friction coefficient mu_t.
    pub tendon_friction_mu: f64,
    /// Main pressure while steering and holding (Pa), below P_g.
    pub hold_pressure: f64,
    /// Main pressure while growing (Pa), above P_g.
    pub grow_pressure: f64,
    /// Tendon reel speed at the tendon (m/s), for step durations.
    pub tendon_speed: f64,
    /// Locking body eversion speed (m/s), for step durations.
    pub locking_speed: f64,
}

impl RobotParams {
    /// The prototype of the paper (docs/MODEL.md section 2).
    ///
    /// ```
    /// let p = vine_model::RobotParams::ucsb2021();
    /// assert_eq!(p.tendon_offset, 0.016);
    /// assert!((p.half_width() - 0.0225).abs() < 1e-15);
    /// p.validate().unwrap();
    /// ```
    pub fn ucsb2021() -> Self {
        RobotParams {
            name: "ucsb2021".to_string(),
            body_diameter: 0.023,
            tendon_offset: 0.016,
            min_side_arc_ratio: 0.5,
            half_width: None,
            // ASSUMPTION (docs/MODEL.md 2): the paper does not give L_max.
            max_length: 0.6,
            // Unset: the paper treats the lock length as arbitrary (Sec. V-A),
            // as does the reference workspace sampling. The prototype's guide
            // tubes are 40 mm long; set `locking.lock_pitch = "40 mm"` to lock
            // only whole guide segments.
            lock_pitch: None,
            locking_body_diameter: 0.011,
            friction_mu: 0.594,
            friction_c: 3760.0,
            // ASSUMPTION (docs/MODEL.md 5): calibrated to the Discussion example.
            friction_curvature_beta: 0.0199,
            // ASSUMPTION: the highest locking pressure tested (Sec. V-C).
            max_locking_pressure: 34_500.0,
            // ASSUMPTION (docs/MODEL.md 5): the paper gives no eversion pressure
            // for the locking bodies; 14 kPa is the lowest body pressure of
            // its wrinkle tests (Sec. V-B), where the fabric tube stood
            // everted and stiff.
            min_locking_pressure: 14_000.0,
            wrinkle_offset: 3.0,
            growth_threshold: 34_500.0,
            // ASSUMPTION (docs/MODEL.md 6): 2 mm/s per kPa.
            growth_rate: 2e-6,
            // ASSUMPTION: not given in the paper.
            tendon_reel_radius: 0.010,
            // ASSUMPTION (docs/MODEL.md 5).
            tendon_friction_mu: 0.15,
            // ASSUMPTION: the Discussion's example pressure.
            hold_pressure: 28_000.0,
            // ASSUMPTION: the highest main pressure tested (Sec. V-B).
            grow_pressure: 41_000.0,
            // ASSUMPTION: not given in the paper (a slow, safe DC reel speed).
            tendon_speed: 0.010,
            // ASSUMPTION: not given in the paper.
            locking_speed: 0.010,
        }
    }

    /// Look up a built-in preset by name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "ucsb2021" => Some(Self::ucsb2021()),
            _ => None,
        }
    }

    /// Names of the built-in presets.
    pub const PRESETS: &'static [&'static str] = &["ucsb2021"];

    /// Collision half-width w (m), derived when not set.
    #[inline]
    pub fn half_width(&self) -> f64 {
        self.half_width.unwrap_or(self.body_diameter / 2.0 + self.locking_body_diameter)
    }

    /// Largest contraction fraction c_max = 1 - rho (docs/MODEL.md section 7).
    #[inline]
    pub fn max_contraction(&self) -> f64 {
        1.0 - self.min_side_arc_ratio
    }

    /// Largest curvature: one side shortened to rho * L,
    /// kappa_max = (1 - rho) / (2 r (1 - (1 - rho) / 2)).
    ///
    /// ```
    /// let p = vine_model::RobotParams::ucsb2021();
    /// assert!((p.max_curvature() - 1.0 / (3.0 * 0.016)).abs() < 1e-12);
    /// ```
    pub fn max_curvature(&self) -> f64 {
        let c = self.max_contraction();
        c / (2.0 * self.tendon_offset * (1.0 - c / 2.0))
    }

    /// Check every field against its allowed range, then the relations
    /// between fields; the first failure is returned with the field's file
    /// name, its value and what is allowed.
    pub fn validate(&self) -> Result<(), FieldError> {
        for field in FIELDS {
            if let Some(v) = (field.get)(self) {
                field.check(v, self)?;
            }
        }
        // The body must be able to take its tightest bend without folding
        // into itself: w < R_min (self-collision, docs/MODEL.md section 7a).
        crate::selfcollision::SelfRule::new(self)?;
        Ok(())
    }

    /// The preset's value of `field` when that value is an ASSUMPTION (the
    /// paper does not give it), for reports that mark assumptions.
    pub fn is_assumption(&self, field: &FieldSpec) -> bool {
        field.assumption && (field.get)(self) == (field.get)(&RobotParams::ucsb2021())
    }
}

/// A relation of a field to other fields, checked after its own range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relation {
    /// No relation.
    None,
    /// <= body.max_length.
    AtMostMaxLength,
    /// < growth.threshold_pressure.
    BelowGrowthThreshold,
    /// > growth.threshold_pressure.
    AboveGrowthThreshold,
    /// <= locking.max_pressure.
    AtMostMaxLockingPressure,
    /// <= the collision half-width w (the tendon line lies within the
    /// body's outline).
    AtMostHalfWidth,
}

/// One robot parameter: its file name, dimension, display unit, plausible
/// range, relation to other fields and accessors.
pub struct FieldSpec {
    /// Dotted robot-file name, e.g. `body.tendon_offset`.
    pub name: &'static str,
    /// Dimension of the value.
    pub dimension: Dimension,
    /// Unit used to show the value ("mm").
    pub unit: &'static str,
    /// SI value per display unit (0.001 for mm).
    pub unit_factor: f64,
    /// Whether a file without a preset may leave it out.
    pub optional: bool,
    /// Smallest allowed value (SI).
    pub min: f64,
    /// Whether `min` itself is excluded.
    pub min_exclusive: bool,
    /// Largest allowed value (SI), inclusive.
    pub max: f64,
    /// A relation to other fields.
    pub relation: Relation,
    /// Whether the preset's value is an ASSUMPTION (not given by the paper).
    pub assumption: bool,
    /// One line for `vine robot show` and the docs.
    pub doc: &'static str,
    /// Read the value (None when an optional field is unset).
    pub get: fn(&RobotParams) -> Option<f64>,
    /// Write the value.
    pub set: fn(&mut RobotParams, f64),
}

impl FieldSpec {
    /// Show an SI value in this field's unit ("16 mm"; "1e-17 mm" and
    /// "1e308 mm" for values far outside the range, never a 300-digit
    /// number).
    pub fn display(&self, si: f64) -> String {
        let v = crate::units::number_text(si / self.unit_factor);
        if self.unit.is_empty() { v } else { format!("{v} {}", self.unit) }
    }

    /// The plausible range in words ("from 1 mm to 100000 mm").
    pub fn range_text(&self) -> String {
        let lo = self.display(self.min);
        let hi = self.display(self.max);
        if self.min_exclusive { format!("above {lo}, up to {hi}") } else { format!("from {lo} to {hi}") }
    }

    /// Check one value of this field against its range and its relation.
    pub fn check(&self, v: f64, p: &RobotParams) -> Result<(), FieldError> {
        let in_range = v.is_finite() && v <= self.max && (v > self.min || (!self.min_exclusive && v == self.min));
        if !in_range {
            return Err(FieldError::new(self.name, self.display(v), self.range_text()));
        }
        let thr = p.growth_threshold;
        let (ok, allowed) = match self.relation {
            Relation::None => (true, String::new()),
            Relation::AtMostMaxLength => {
                (v <= p.max_length, format!("at most body.max_length ({})", self.display(p.max_length)))
            }
            Relation::BelowGrowthThreshold => {
                (v < thr, format!("below growth.threshold_pressure ({})", self.display(thr)))
            }
            Relation::AboveGrowthThreshold => {
                (v > thr, format!("above growth.threshold_pressure ({})", self.display(thr)))
            }
            Relation::AtMostMaxLockingPressure => (
                v <= p.max_locking_pressure,
                format!("at most locking.max_pressure ({})", self.display(p.max_locking_pressure)),
            ),
            Relation::AtMostHalfWidth => (
                v <= p.half_width(),
                format!(
                    "at most the collision half-width w = {} (body radius plus a locking body diameter unless \
                     body.half_width is set): the tendons run within the body's outline",
                    self.display(p.half_width())
                ),
            ),
        };
        if ok { Ok(()) } else { Err(FieldError::new(self.name, self.display(v), allowed)) }
    }
}

macro_rules! field {
    (@make $name:literal, $dim:ident, $unit:literal, $factor:expr, [$min:expr, $max:expr, $excl:expr], $rel:ident,
     $assume:expr, $optional:expr, $doc:literal, $get:expr, $set:expr) => {
        FieldSpec {
            name: $name,
            dimension: Dimension::$dim,
            unit: $unit,
            unit_factor: $factor,
            optional: $optional,
            min: $min,
            min_exclusive: $excl,
            max: $max,
            relation: Relation::$rel,
            assumption: $assume,
            doc: $doc,
            get: $get,
            set: $set,
        }
    };
    ($name:literal, $dim:ident, $unit:literal, $factor:expr, $range:tt, $rel:ident, $assume:expr, $doc:literal, $f:ident) => {
        field!(@make $name, $dim, $unit, $factor, $range, $rel, $assume, false, $doc, |p| Some(p.$f), |p, v| p.$f = v)
    };
    (optional $name:literal, $dim:ident, $unit:literal, $factor:expr, $range:tt, $rel:ident, $assume:expr, $doc:literal, $f:ident) => {
        field!(@make $name, $dim, $unit, $factor, $range, $rel, $assume, true, $doc, |p| p.$f, |p, v| p.$f = Some(v))
    };
}

/// Ten megapascals: the most pressure any field accepts.
const MAX_PRESSURE: f64 = 10e6;

/// Every robot parameter, in file order, with its plausible range: the
/// values a lab robot can have (a body of 1 mm to 1 m diameter, up to 100 m
/// long, pressures up to 10 MPa, ...). Validation checks them in this order,
/// each against its range and then its relation, which reads the other
/// field's value: `growth.threshold_pressure` comes before the operating
/// pressures compared with it.
pub static FIELDS: &[FieldSpec] = &[
    field!("body.diameter", Length, "mm", 1e-3, [1e-3, 1.0, false], None, false, "main body diameter", body_diameter),
    field!(
        "body.tendon_offset",
        Length,
        "mm",
        1e-3,
        [1e-4, 1.0, false],
        AtMostHalfWidth,
        false,
        "r: neutral axis to tendon line",
        tendon_offset
    ),
    field!(
        "body.min_side_arc_ratio",
        Dimensionless,
        "",
        1.0,
        [0.01, 0.99, false],
        None,
        false,
        "rho: side arcs stay >= rho * L",
        min_side_arc_ratio
    ),
    field!(optional "body.half_width", Length, "mm", 1e-3, [0.0, 1.0, false], None, false,
        "w: collision half-width (default diameter/2 + locking diameter)", half_width),
    field!(
        "body.max_length",
        Length,
        "mm",
        1e-3,
        [1e-3, 100.0, false],
        None,
        true,
        "L_max: longest everted length",
        max_length
    ),
    field!(optional "locking.lock_pitch", Length, "mm", 1e-3, [1e-3, 100.0, false], AtMostMaxLength, false,
        "lock lengths are multiples of this", lock_pitch),
    field!(
        "locking.body_diameter",
        Length,
        "mm",
        1e-3,
        [1e-4, 1.0, false],
        None,
        false,
        "d_l: locking body diameter",
        locking_body_diameter
    ),
    field!(
        "locking.friction_mu",
        Dimensionless,
        "",
        1.0,
        [0.0, 10.0, false],
        None,
        false,
        "mu: locking friction coefficient",
        friction_mu
    ),
    field!(
        "locking.friction_c",
        Pressure,
        "N/cm^2",
        1e4,
        [0.0, 1e6, false],
        None,
        false,
        "C: locking adhesion constant",
        friction_c
    ),
    field!(
        "locking.curvature_beta",
        Length,
        "mm",
        1e-3,
        [0.0, 1.0, false],
        None,
        true,
        "beta of g(kappa) = max(0, 1 - beta kappa)",
        friction_curvature_beta
    ),
    field!(
        "locking.max_pressure",
        Pressure,
        "kPa",
        1e3,
        [0.0, MAX_PRESSURE, true],
        None,
        true,
        "highest allowed locking pressure",
        max_locking_pressure
    ),
    field!(
        "locking.min_pressure",
        Pressure,
        "kPa",
        1e3,
        [0.0, MAX_PRESSURE, false],
        AtMostMaxLockingPressure,
        true,
        "lowest locking pressure at which a locking body is everted and stiff; plans never lock below it",
        min_locking_pressure
    ),
    field!(
        "wrinkle.offset",
        Force,
        "N",
        1.0,
        [0.0, 1e4, false],
        None,
        false,
        "K: wrinkle tension offset",
        wrinkle_offset
    ),
    field!(
        "growth.threshold_pressure",
        Pressure,
        "kPa",
        1e3,
        [0.0, MAX_PRESSURE, false],
        None,
        false,
        "P_g: main body grows only above this",
        growth_threshold
    ),
    field!(
        "growth.rate",
        GrowthRate,
        "mm/s/kPa",
        1e-6,
        [0.0, 1e-3, true],
        None,
        true,
        "G: growth speed per kPa above P_g",
        growth_rate
    ),
    field!(
        "tendons.reel_radius",
        Length,
        "mm",
        1e-3,
        [1e-4, 1.0, false],
        None,
        true,
        "tendon reel radius",
        tendon_reel_radius
    ),
    field!(
        "tendons.friction_mu",
        Dimensionless,
        "",
        1.0,
        [0.0, 10.0, false],
        None,
        true,
        "mu_t: tendon capstan friction",
        tendon_friction_mu
    ),
    field!(
        "operation.hold_pressure",
        Pressure,
        "kPa",
        1e3,
        [0.0, MAX_PRESSURE, true],
        BelowGrowthThreshold,
        true,
        "main pressure while steering and holding",
        hold_pressure
    ),
    field!(
        "operation.grow_pressure",
        Pressure,
        "kPa",
        1e3,
        [0.0, MAX_PRESSURE, true],
        AboveGrowthThreshold,
        true,
        "main pressure while growing",
        grow_pressure
    ),
    field!(
        "operation.tendon_speed",
        Speed,
        "mm/s",
        1e-3,
        [1e-6, 10.0, false],
        None,
        true,
        "tendon reel speed at the tendon, for step durations",
        tendon_speed
    ),
    field!(
        "operation.locking_speed",
        Speed,
        "mm/s",
        1e-3,
        [1e-6, 10.0, false],
        None,
        true,
        "locking body eversion speed, for step durations",
        locking_speed
    ),
];

/// The field spec of a dotted name.
pub fn field(name: &str) -> Option<&'static FieldSpec> {
    FIELDS.iter().find(|f| f.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preset_is_valid_and_matches_model_md() {
        let p = RobotParams::ucsb2021();
        p.validate().unwrap();
        assert_eq!(p.body_diameter, 0.023);
        assert_eq!(p.min_side_arc_ratio, 0.5);
        assert_eq!(p.locking_body_diameter, 0.011);
        assert_eq!(p.growth_threshold, 34_500.0);
        assert_eq!(p.wrinkle_offset, 3.0);
        assert_eq!(p.friction_mu, 0.594);
        assert!((p.friction_c - 0.376e4).abs() < 1e-9);
        assert_eq!(p.max_length, 0.6);
        assert!((p.max_curvature() - 20.833333333333332).abs() < 1e-9);
    }

    #[test]
    fn errors_name_field_value_and_range() {
        let mut p = RobotParams::ucsb2021();
        p.tendon_offset = -0.016;
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "body.tendon_offset");
        assert_eq!(e.to_string(), "body.tendon_offset: -16 mm is not allowed; allowed: from 0.1 mm to 1000 mm");

        // Physically impossible: the tendon line outside the body's outline.
        let mut p = RobotParams::ucsb2021();
        p.tendon_offset = 0.050;
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "body.tendon_offset");
        assert!(e.allowed.contains("22.5 mm"), "{e}");

        // Implausible magnitudes.
        for (f, v) in [("body.max_length", 1e308), ("body.tendon_offset", 1e-23), ("locking.friction_mu", 1e308)] {
            let mut p = RobotParams::ucsb2021();
            (field(f).unwrap().set)(&mut p, v);
            assert_eq!(p.validate().unwrap_err().field, f);
        }

        let mut p = RobotParams::ucsb2021();
        p.min_side_arc_ratio = 1.0;
        assert_eq!(p.validate().unwrap_err().field, "body.min_side_arc_ratio");
        p.min_side_arc_ratio = f64::NAN;
        assert!(p.validate().unwrap_err().to_string().contains("NaN"));

        let mut p = RobotParams::ucsb2021();
        p.hold_pressure = 40_000.0;
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "operation.hold_pressure");
        assert!(e.allowed.contains("34.5 kPa"), "{e}");

        let mut p = RobotParams::ucsb2021();
        p.lock_pitch = Some(0.7);
        assert_eq!(p.validate().unwrap_err().field, "locking.lock_pitch");
    }

    /// The top-level `name: value` pairs of a Debug rendering.
    fn debug_fields(p: &RobotParams) -> alloc::vec::Vec<(String, String)> {
        let text = format!("{p:?}");
        let inner = text.trim_start_matches("RobotParams {").trim_end_matches('}');
        inner
            .split(", ")
            .filter_map(|kv| kv.split_once(": ").map(|(k, v)| (k.trim().to_string(), v.trim().to_string())))
            .collect()
    }

    /// FIELDS and the struct agree: each spec writes exactly one struct
    /// field, and every struct field but the name is written by one spec.
    #[test]
    fn the_field_table_covers_the_struct() {
        let base = debug_fields(&RobotParams::ucsb2021());
        let mut covered: alloc::vec::Vec<String> = alloc::vec::Vec::new();
        for f in FIELDS {
            let mut p = RobotParams::ucsb2021();
            (f.set)(&mut p, 0.123456789);
            let changed: alloc::vec::Vec<String> =
                debug_fields(&p).into_iter().zip(&base).filter(|(a, b)| a != *b).map(|(a, _)| a.0).collect();
            assert_eq!(changed.len(), 1, "{} writes {changed:?}", f.name);
            assert!(!covered.contains(&changed[0]), "{} writes {} twice", f.name, changed[0]);
            covered.push(changed[0].clone());
        }
        let all: alloc::vec::Vec<String> = base.into_iter().map(|(k, _)| k).filter(|k| k != "name").collect();
        let missing: alloc::vec::Vec<&String> = all.iter().filter(|k| !covered.contains(k)).collect();
        assert!(missing.is_empty(), "struct fields without a robot-file field: {missing:?}");
    }

    #[test]
    fn assumptions_are_marked() {
        let p = RobotParams::ucsb2021();
        assert!(p.is_assumption(field("body.max_length").unwrap()));
        assert!(!p.is_assumption(field("body.tendon_offset").unwrap()));
        let mut q = p.clone();
        q.max_length = 1.2;
        assert!(!q.is_assumption(field("body.max_length").unwrap()), "a measured override is no assumption");
    }

    #[test]
    fn field_names_are_unique_and_round_trip() {
        for (i, f) in FIELDS.iter().enumerate() {
            assert!(FIELDS[i + 1..].iter().all(|g| g.name != f.name), "{}", f.name);
            let mut p = RobotParams::ucsb2021();
            (f.set)(&mut p, 0.123);
            assert_eq!((f.get)(&p), Some(0.123), "{}", f.name);
        }
    }
}
