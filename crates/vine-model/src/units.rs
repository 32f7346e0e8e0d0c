//! Quantities with units: parse what people write ("16 mm", "28kPa",
//! "0.376 N/cm^2", "15 deg") into SI values, and name units for output.
//!
//! A dimensional value must carry its unit: a bare `16` for a length is
//! refused rather than guessed (16 m and 16 mm are both plausible typos).
//! Dimensionless values (friction coefficients, ratios) are bare numbers.

use crate::error::Quoted;
use core::fmt;

/// The physical dimension a value must have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dimension {
    /// metres.
    Length,
    /// radians.
    Angle,
    /// pascals.
    Pressure,
    /// newtons.
    Force,
    /// 1/m.
    Curvature,
    /// N/m (tension per length).
    ForcePerLength,
    /// seconds.
    Time,
    /// m/s.
    Speed,
    /// m/s per Pa (growth-law gain).
    GrowthRate,
    /// a pure number.
    Dimensionless,
}

impl Dimension {
    /// A human name ("a length").
    pub fn name(self) -> &'static str {
        match self {
            Dimension::Length => "a length",
            Dimension::Angle => "an angle",
            Dimension::Pressure => "a pressure",
            Dimension::Force => "a force",
            Dimension::Curvature => "a curvature",
            Dimension::ForcePerLength => "a force per length",
            Dimension::Time => "a time",
            Dimension::Speed => "a speed",
            Dimension::GrowthRate => "a growth rate",
            Dimension::Dimensionless => "a plain number",
        }
    }

    /// The units accepted for this dimension, for error messages.
    pub fn accepted(self) -> &'static str {
        match self {
            Dimension::Length => "m, cm, mm, um",
            Dimension::Angle => "deg, rad",
            Dimension::Pressure => "Pa, kPa, MPa, bar, psi, N/cm^2, N/mm^2, N/m^2",
            Dimension::Force => "N, mN, kN",
            Dimension::Curvature => "1/m, 1/cm, 1/mm",
            Dimension::ForcePerLength => "N/m, N/cm, N/mm",
            Dimension::Time => "s, ms, min",
            Dimension::Speed => "m/s, cm/s, mm/s",
            Dimension::GrowthRate => "m/s/Pa, mm/s/kPa",
            Dimension::Dimensionless => "no unit",
        }
    }

    /// The largest magnitude vine accepts for this dimension (SI) and how it
    /// reads. Anything larger is a typo or an attack, not a lab robot:
    /// lengths up to 1 km, angles up to ten turns, pressures up to 10 MPa
    /// (soft robots work at tens of kPa), and so on. [`parse_quantity`]
    /// refuses values beyond it, so no reader lets one in.
    pub fn max_magnitude(self) -> (f64, &'static str) {
        match self {
            Dimension::Length => (1e3, "1 km"),
            Dimension::Angle => (3600.0 * core::f64::consts::PI / 180.0, "3600 deg (ten turns)"),
            Dimension::Pressure => (10e6, "10 MPa"),
            Dimension::Force => (10e3, "10 kN"),
            Dimension::Curvature => (1e6, "1e6 1/m"),
            Dimension::ForcePerLength => (1e6, "1e6 N/m"),
            Dimension::Time => (1e6, "1e6 s"),
            Dimension::Speed => (10.0, "10 m/s"),
            Dimension::GrowthRate => (1e-3, "1000 mm/s/kPa"),
            Dimension::Dimensionless => (1e6, "1e6"),
        }
    }

    /// The smallest positive value that is still a plausible size of this
    /// dimension (SI) and how it reads: what a cell size, a spacing or a
    /// diameter may not go below (a coordinate may be any small number).
    pub fn min_size(self) -> (f64, &'static str) {
        match self {
            Dimension::Length => (1e-6, "1 um"),
            Dimension::Angle => (0.01 * core::f64::consts::PI / 180.0, "0.01 deg"),
            Dimension::Pressure => (1.0, "1 Pa"),
            Dimension::Force => (1e-6, "1 uN"),
            Dimension::Curvature => (1e-6, "1e-6 1/m"),
            Dimension::ForcePerLength => (1e-6, "1e-6 N/m"),
            Dimension::Time => (1e-6, "1 us"),
            Dimension::Speed => (1e-6, "1 um/s"),
            Dimension::GrowthRate => (1e-12, "1e-6 mm/s/kPa"),
            Dimension::Dimensionless => (1e-9, "1e-9"),
        }
    }
}

impl fmt::Display for Dimension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Every unit vine reads: spelling, dimension, factor to SI.
const UNITS: &[(&str, Dimension, f64)] = {
    use Dimension::*;
    const DEG: f64 = core::f64::consts::PI / 180.0;
    &[
        ("m", Length, 1.0),
        ("cm", Length, 1e-2),
        ("mm", Length, 1e-3),
        ("um", Length, 1e-6),
        ("µm", Length, 1e-6),
        ("rad", Angle, 1.0),
        ("deg", Angle, DEG),
        ("°", Angle, DEG),
        ("Pa", Pressure, 1.0),
        ("kPa", Pressure, 1e3),
        ("MPa", Pressure, 1e6),
        ("bar", Pressure, 1e5),
        ("mbar", Pressure, 1e2),
        ("psi", Pressure, 6894.757293168361),
        ("N/m^2", Pressure, 1.0),
        ("N/m²", Pressure, 1.0),
        ("N/cm^2", Pressure, 1e4),
        ("N/cm²", Pressure, 1e4),
        ("N/mm^2", Pressure, 1e6),
        ("N/mm²", Pressure, 1e6),
        ("N", Force, 1.0),
        ("mN", Force, 1e-3),
        ("kN", Force, 1e3),
        ("1/m", Curvature, 1.0),
        ("m^-1", Curvature, 1.0),
        ("1/cm", Curvature, 1e2),
        ("1/mm", Curvature, 1e3),
        ("N/m", ForcePerLength, 1.0),
        ("N/cm", ForcePerLength, 1e2),
        ("N/mm", ForcePerLength, 1e3),
        ("s", Time, 1.0),
        ("ms", Time, 1e-3),
        ("min", Time, 60.0),
        ("m/s", Speed, 1.0),
        ("cm/s", Speed, 1e-2),
        ("mm/s", Speed, 1e-3),
        ("m/s/Pa", GrowthRate, 1.0),
        ("mm/s/kPa", GrowthRate, 1e-6),
        ("mm/s/Pa", GrowthRate, 1e-3),
    ]
};

/// Why a quantity could not be read. Display gives a one-line message
/// naming the text and what is allowed; callers prefix the field name.
#[derive(Clone, Debug, PartialEq)]
pub enum UnitError {
    /// The number part is not a number.
    NotANumber {
        /// What was written.
        text: alloc::string::String,
    },
    /// NaN or infinity.
    NotFinite {
        /// What was written.
        text: alloc::string::String,
    },
    /// A dimensional quantity written without a unit.
    MissingUnit {
        /// What was written.
        text: alloc::string::String,
        /// The dimension the field needs.
        expected: Dimension,
    },
    /// A unit vine does not know.
    UnknownUnit {
        /// What was written.
        text: alloc::string::String,
        /// The dimension the field needs.
        expected: Dimension,
    },
    /// A value beyond [`Dimension::max_magnitude`].
    Implausible {
        /// What was written.
        text: alloc::string::String,
        /// The dimension the field needs.
        expected: Dimension,
    },
    /// A known unit of the wrong dimension ("28 kPa" for a length).
    WrongDimension {
        /// What was written.
        text: alloc::string::String,
        /// The dimension the field needs.
        expected: Dimension,
        /// The dimension of the unit written.
        found: Dimension,
    },
}

impl fmt::Display for UnitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UnitError::NotANumber { text } => write!(f, "{} is not a number", Quoted(text)),
            UnitError::NotFinite { text } => write!(f, "{} is not finite; a finite number is required", Quoted(text)),
            UnitError::MissingUnit { text, expected } => {
                write!(f, "{} has no unit; {} needs one of: {}", Quoted(text), expected.name(), expected.accepted())
            }
            UnitError::UnknownUnit { text, expected } => {
                write!(
                    f,
                    "{} has an unknown unit; {} takes one of: {}",
                    Quoted(text),
                    expected.name(),
                    expected.accepted()
                )
            }
            UnitError::Implausible { text, expected } => write!(
                f,
                "{} is outside the plausible range of {} (magnitude at most {})",
                Quoted(text),
                expected.name(),
                expected.max_magnitude().1
            ),
            UnitError::WrongDimension { text, expected, found } => {
                write!(
                    f,
                    "{} is {} but {} is needed ({})",
                    Quoted(text),
                    found.name(),
                    expected.name(),
                    expected.accepted()
                )
            }
        }
    }
}

impl core::error::Error for UnitError {}

/// Parse `text` as a quantity of dimension `expected`, returning SI.
///
/// Whitespace between number and unit is optional. A dimensionless field takes
/// a bare number only.
///
/// ```
/// use vine_model::units::{parse_quantity, Dimension};
/// assert_eq!(parse_quantity("16 mm", Dimension::Length).unwrap(), 0.016);
/// assert_eq!(parse_quantity("28kPa", Dimension::Pressure).unwrap(), 28_000.0);
/// assert!((parse_quantity("0.376 N/cm^2", Dimension::Pressure).unwrap() - 3760.0).abs() < 1e-9);
/// assert!(parse_quantity("28 kPa", Dimension::Length).is_err());
/// assert!(parse_quantity("16", Dimension::Length).is_err());
/// ```
pub fn parse_quantity(text: &str, expected: Dimension) -> Result<f64, UnitError> {
    let owned = || alloc::string::String::from(text);
    let t = text.trim();
    // Split at the end of the numeric prefix: digits, sign, point, exponent.
    let mut split = t.len();
    let bytes = t.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        let exp_sign = (b == b'+' || b == b'-') && i > 0 && matches!(bytes[i - 1], b'e' | b'E');
        let exp = (b == b'e' || b == b'E')
            && i > 0
            && bytes[i - 1].is_ascii_digit()
            && bytes.get(i + 1).is_some_and(|n| n.is_ascii_digit() || *n == b'-' || *n == b'+');
        if b.is_ascii_digit() || b == b'.' || (i == 0 && (b == b'-' || b == b'+')) || exp || exp_sign {
            i += 1;
        } else {
            split = i;
            break;
        }
    }
    let (num, unit) = t.split_at(split);
    let unit = unit.trim();
    let lower = unit.to_ascii_lowercase();
    if matches!(lower.as_str(), "nan" | "inf" | "infinity" | "-inf") || (num.is_empty() && lower.contains("nan")) {
        return Err(UnitError::NotFinite { text: owned() });
    }
    let value: f64 = num.parse().map_err(|_| UnitError::NotANumber { text: owned() })?;
    if !value.is_finite() {
        return Err(UnitError::NotFinite { text: owned() });
    }
    if unit.is_empty() {
        return if expected == Dimension::Dimensionless {
            plausible(value, expected).map_err(|_| UnitError::Implausible { text: owned(), expected })
        } else {
            Err(UnitError::MissingUnit { text: owned(), expected })
        };
    }
    let compact: alloc::string::String = unit.chars().filter(|c| !c.is_whitespace()).collect();
    let compact = compact.replace("per", "/");
    let si = match UNITS.iter().find(|(name, _, _)| *name == compact) {
        Some((_, dim, factor)) if *dim == expected => value * factor,
        Some((_, dim, _)) => return Err(UnitError::WrongDimension { text: owned(), expected, found: *dim }),
        None => return Err(UnitError::UnknownUnit { text: owned(), expected }),
    };
    plausible(si, expected).map_err(|_| UnitError::Implausible { text: owned(), expected })
}

/// `si` if its magnitude is within [`Dimension::max_magnitude`] (and it is
/// finite), else the bound it breaks.
#[inline]
pub fn plausible(si: f64, dim: Dimension) -> Result<f64, f64> {
    let (max, _) = dim.max_magnitude();
    if si.is_finite() && si.abs() <= max * (1.0 + 1e-12) { Ok(si) } else { Err(max) }
}

/// A number for messages: rounded to 9 decimals in the usual range, in
/// exponent form below 1e-4 and from 1e9 (so 1e308 is "1e308", not 309
/// digits, and 1e-20 is "1e-20", not "0").
///
/// ```
/// use vine_model::units::number_text;
/// assert_eq!(number_text(16.0), "16");
/// assert_eq!(number_text(0.1234567891234), "0.123456789");
/// assert_eq!(number_text(1e-20), "1e-20");
/// assert_eq!(number_text(-1e308), "-1e308");
/// assert_eq!(number_text(f64::NAN), "NaN");
/// ```
pub fn number_text(v: f64) -> alloc::string::String {
    use alloc::format;
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if v.abs() < 1e-4 || v.abs() >= 1e9 {
        return format!("{v:e}");
    }
    format!("{}", libm::round(v * 1e9) / 1e9)
}

/// An amount of memory in decimal units, three significant figures:
/// `B`, `kB`, `MB`, `GB`, `TB`.
///
/// ```
/// use vine_model::units::bytes_text;
/// assert_eq!(bytes_text(512), "512 B");
/// assert_eq!(bytes_text(1_500_000), "1.50 MB");
/// assert_eq!(bytes_text(2_147_483_648), "2.15 GB");
/// assert_eq!(bytes_text(16_210_000_000), "16.2 GB");
/// ```
pub fn bytes_text(b: u128) -> alloc::string::String {
    use alloc::format;
    const UNITS: [&str; 5] = ["B", "kB", "MB", "GB", "TB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 999.5 && u + 1 < UNITS.len() {
        v /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else if v >= 99.95 {
        format!("{v:.0} {}", UNITS[u])
    } else if v >= 9.995 {
        format!("{v:.1} {}", UNITS[u])
    } else {
        format!("{v:.2} {}", UNITS[u])
    }
}

/// Parse a dimensionless number (no unit allowed), refusing NaN and infinity.
pub fn parse_number(text: &str) -> Result<f64, UnitError> {
    parse_quantity(text, Dimension::Dimensionless)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_each_dimension() {
        use Dimension::*;
        let cases: &[(&str, Dimension, f64)] = &[
            ("16 mm", Length, 0.016),
            ("2cm", Length, 0.02),
            ("-3 mm", Length, -0.003),
            ("1.5e-2 m", Length, 0.015),
            ("15 deg", Angle, 15.0 * core::f64::consts::PI / 180.0),
            ("34.5 kPa", Pressure, 34_500.0),
            ("3 N", Force, 3.0),
            ("13.1 1/m", Curvature, 13.1),
            ("4 N/cm", ForcePerLength, 400.0),
            ("2 mm/s/kPa", GrowthRate, 2e-6),
            ("2 mm/s per kPa", GrowthRate, 2e-6),
            ("0.594", Dimensionless, 0.594),
        ];
        for (text, dim, want) in cases {
            let got = parse_quantity(text, *dim).unwrap();
            assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0), "{text}: {got} != {want}");
        }
    }

    #[test]
    fn refuses_what_does_not_fit() {
        use Dimension::*;
        assert!(matches!(parse_quantity("16", Length), Err(UnitError::MissingUnit { .. })));
        assert!(matches!(parse_quantity("16 furlong", Length), Err(UnitError::UnknownUnit { .. })));
        assert!(matches!(parse_quantity("16 kPa", Length), Err(UnitError::WrongDimension { .. })));
        assert!(matches!(parse_quantity("NaN mm", Length), Err(UnitError::NotFinite { .. })));
        assert!(matches!(parse_quantity("nan", Dimensionless), Err(UnitError::NotFinite { .. })));
        assert!(matches!(parse_quantity("inf", Dimensionless), Err(UnitError::NotFinite { .. })));
        assert!(matches!(parse_quantity("abc", Dimensionless), Err(UnitError::NotANumber { .. })));
        assert!(matches!(parse_quantity("1e999 m", Length), Err(UnitError::NotFinite { .. })));
        assert!(matches!(parse_quantity("0.5 mm", Dimensionless), Err(UnitError::WrongDimension { .. })));
        assert!(matches!(parse_quantity("1e308 m", Length), Err(UnitError::Implausible { .. })));
        assert!(matches!(parse_quantity("1e23 deg", Angle), Err(UnitError::Implausible { .. })));
        assert!(matches!(parse_quantity("1e308kPa", Pressure), Err(UnitError::Implausible { .. })));
        assert!(matches!(parse_quantity("1e308", Dimensionless), Err(UnitError::Implausible { .. })));
        assert_eq!(parse_quantity("1000 m", Length).unwrap(), 1000.0);
        assert_eq!(parse_quantity("-3600 deg", Angle).unwrap(), -3600f64.to_radians());
        assert_eq!(parse_quantity("1e-300 mm", Length).unwrap(), 1e-300 * 1e-3);
    }
}
