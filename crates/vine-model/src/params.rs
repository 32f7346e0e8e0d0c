//! Robot parameters, the built-in `ucsb2021` preset, and their validation.
//!
//! Every parameter is SI inside. [`FIELDS`] is the one list of parameters: it
//! gives each its robot-file name (`body.tendon_offset`), its dimension, the
//! unit people read it in and accessors, so the file reader, `vine robot
//! show` and validation messages all speak of the same names.

use alloc::format;
use alloc::string::{String, ToString};
use core::fmt;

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
    /// The prototype of the paper (MODEL.md section 2).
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
            // ASSUMPTION (MODEL.md 2): the paper does not give L_max.
            max_length: 0.6,
            // Unset: the paper treats the lock length as arbitrary (Sec. V-A),
            // as does the reference workspace sampling. The prototype's guide
            // tubes are 40 mm long; set `locking.lock_pitch = "40 mm"` to lock
            // only whole guide segments.
            lock_pitch: None,
            locking_body_diameter: 0.011,
            friction_mu: 0.594,
            friction_c: 3760.0,
            // ASSUMPTION (MODEL.md 5): calibrated to the Discussion example.
            friction_curvature_beta: 0.0199,
            // ASSUMPTION: the highest locking pressure tested (Sec. V-C).
            max_locking_pressure: 34_500.0,
            wrinkle_offset: 3.0,
            growth_threshold: 34_500.0,
            // ASSUMPTION (MODEL.md 6): 2 mm/s per kPa.
            growth_rate: 2e-6,
            // ASSUMPTION: not given in the paper.
            tendon_reel_radius: 0.010,
            // ASSUMPTION (MODEL.md 5).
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

    /// Largest contraction fraction c_max = 1 - rho (MODEL.md section 7).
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

    /// Check every field against its allowed range; the first failure is
    /// returned with the field's file name, its value and the allowed range.
    pub fn validate(&self) -> Result<(), ParamError> {
        for field in FIELDS {
            if let Some(v) = (field.get)(self) {
                field.check(v, self)?;
            }
        }
        Ok(())
    }
}

/// What a field accepts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Allowed {
    /// value > 0.
    Positive,
    /// value >= 0.
    NonNegative,
    /// 0 < value < 1.
    OpenUnit,
    /// 0 < value <= body.max_length.
    UpToMaxLength,
    /// 0 < value < growth.threshold_pressure.
    BelowGrowthThreshold,
    /// value > growth.threshold_pressure.
    AboveGrowthThreshold,
}

/// One robot parameter: its file name, dimension, display unit, accessors.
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
    /// Allowed values.
    pub allowed: Allowed,
    /// One line for `vine robot show` and the docs.
    pub doc: &'static str,
    /// Read the value (None when an optional field is unset).
    pub get: fn(&RobotParams) -> Option<f64>,
    /// Write the value.
    pub set: fn(&mut RobotParams, f64),
}

impl FieldSpec {
    /// Show an SI value in this field's unit ("16 mm").
    pub fn display(&self, si: f64) -> String {
        let v = si / self.unit_factor;
        let v = libm::round(v * 1e9) / 1e9;
        if self.unit.is_empty() { format!("{v}") } else { format!("{v} {}", self.unit) }
    }

    /// Check one value of this field.
    pub fn check(&self, v: f64, p: &RobotParams) -> Result<(), ParamError> {
        let thr = p.growth_threshold;
        let ok = v.is_finite()
            && match self.allowed {
                Allowed::Positive => v > 0.0,
                Allowed::NonNegative => v >= 0.0,
                Allowed::OpenUnit => v > 0.0 && v < 1.0,
                Allowed::UpToMaxLength => v > 0.0 && v <= p.max_length,
                Allowed::BelowGrowthThreshold => v > 0.0 && v < thr,
                Allowed::AboveGrowthThreshold => v > thr,
            };
        if ok {
            return Ok(());
        }
        let zero = self.display(0.0);
        let allowed = match self.allowed {
            Allowed::Positive => format!("a finite value > {zero}"),
            Allowed::NonNegative => format!("a finite value >= {zero}"),
            Allowed::OpenUnit => "a number strictly between 0 and 1".to_string(),
            Allowed::UpToMaxLength => {
                format!("> {zero} and <= body.max_length ({})", self.display(p.max_length))
            }
            Allowed::BelowGrowthThreshold => {
                format!("> {zero} and < growth.threshold_pressure ({})", self.display(thr))
            }
            Allowed::AboveGrowthThreshold => {
                format!("> growth.threshold_pressure ({})", self.display(thr))
            }
        };
        Err(ParamError { field: self.name, value: self.display(v), allowed })
    }
}

/// A parameter outside its allowed range.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// Dotted field name.
    pub field: &'static str,
    /// The value as written back with its unit.
    pub value: String,
    /// What is allowed.
    pub allowed: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {} is not allowed; allowed: {}", self.field, self.value, self.allowed)
    }
}

impl core::error::Error for ParamError {}

macro_rules! field {
    ($name:literal, $dim:ident, $unit:literal, $factor:expr, $allowed:ident, $doc:literal, $f:ident) => {
        FieldSpec {
            name: $name,
            dimension: Dimension::$dim,
            unit: $unit,
            unit_factor: $factor,
            optional: false,
            allowed: Allowed::$allowed,
            doc: $doc,
            get: |p| Some(p.$f),
            set: |p, v| p.$f = v,
        }
    };
    (optional $name:literal, $dim:ident, $unit:literal, $factor:expr, $allowed:ident, $doc:literal, $f:ident) => {
        FieldSpec {
            name: $name,
            dimension: Dimension::$dim,
            unit: $unit,
            unit_factor: $factor,
            optional: true,
            allowed: Allowed::$allowed,
            doc: $doc,
            get: |p| p.$f,
            set: |p, v| p.$f = Some(v),
        }
    };
}

/// Every robot parameter, in file order. Validation checks them in this
/// order, so `growth.threshold_pressure` is checked before the operating
/// pressures compared with it.
pub static FIELDS: &[FieldSpec] = &[
    field!("body.diameter", Length, "mm", 1e-3, Positive, "main body diameter", body_diameter),
    field!("body.tendon_offset", Length, "mm", 1e-3, Positive, "r: neutral axis to tendon line", tendon_offset),
    field!(
        "body.min_side_arc_ratio",
        Dimensionless,
        "",
        1.0,
        OpenUnit,
        "rho: side arcs stay >= rho * L",
        min_side_arc_ratio
    ),
    field!(optional "body.half_width", Length, "mm", 1e-3, NonNegative, "w: collision half-width (default diameter/2 + locking diameter)", half_width),
    field!("body.max_length", Length, "mm", 1e-3, Positive, "L_max: longest everted length", max_length),
    field!(optional "locking.lock_pitch", Length, "mm", 1e-3, UpToMaxLength, "lock lengths are multiples of this", lock_pitch),
    field!("locking.body_diameter", Length, "mm", 1e-3, Positive, "d_l: locking body diameter", locking_body_diameter),
    field!("locking.friction_mu", Dimensionless, "", 1.0, NonNegative, "mu: locking friction coefficient", friction_mu),
    field!("locking.friction_c", Pressure, "N/cm^2", 1e4, NonNegative, "C: locking adhesion constant", friction_c),
    field!(
        "locking.curvature_beta",
        Length,
        "mm",
        1e-3,
        NonNegative,
        "beta of g(kappa) = max(0, 1 - beta kappa)",
        friction_curvature_beta
    ),
    field!(
        "locking.max_pressure",
        Pressure,
        "kPa",
        1e3,
        Positive,
        "highest allowed locking pressure",
        max_locking_pressure
    ),
    field!("wrinkle.offset", Force, "N", 1.0, NonNegative, "K: wrinkle tension offset", wrinkle_offset),
    field!(
        "growth.threshold_pressure",
        Pressure,
        "kPa",
        1e3,
        NonNegative,
        "P_g: main body grows only above this",
        growth_threshold
    ),
    field!("growth.rate", GrowthRate, "mm/s/kPa", 1e-6, Positive, "G: growth speed per kPa above P_g", growth_rate),
    field!("tendons.reel_radius", Length, "mm", 1e-3, Positive, "tendon reel radius", tendon_reel_radius),
    field!(
        "tendons.friction_mu",
        Dimensionless,
        "",
        1.0,
        NonNegative,
        "mu_t: tendon capstan friction",
        tendon_friction_mu
    ),
    field!(
        "operation.hold_pressure",
        Pressure,
        "kPa",
        1e3,
        BelowGrowthThreshold,
        "main pressure while steering and holding",
        hold_pressure
    ),
    field!(
        "operation.grow_pressure",
        Pressure,
        "kPa",
        1e3,
        AboveGrowthThreshold,
        "main pressure while growing",
        grow_pressure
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
        assert_eq!(e.to_string(), "body.tendon_offset: -16 mm is not allowed; allowed: a finite value > 0 mm");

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
