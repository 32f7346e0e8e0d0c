//! clap value parsers for quantities with units.

use vine_model::units::{Dimension, parse_quantity};

fn finite(s: &str, d: Dimension) -> Result<f64, String> {
    parse_quantity(s, d).map_err(|e| e.to_string())
}

fn non_negative(s: &str, d: Dimension, unit: &str) -> Result<f64, String> {
    let v = finite(s, d)?;
    if v < 0.0 { Err(format!("\"{s}\" is negative; allowed: >= 0 {unit}")) } else { Ok(v) }
}

fn positive(s: &str, d: Dimension, unit: &str) -> Result<f64, String> {
    let v = finite(s, d)?;
    if v <= 0.0 { Err(format!("\"{s}\" is not positive; allowed: > 0 {unit}")) } else { Ok(v) }
}

/// A pressure >= 0 (Pa).
pub fn pressure(s: &str) -> Result<f64, String> {
    non_negative(s, Dimension::Pressure, "kPa")
}

/// A length > 0 (m).
pub fn positive_length(s: &str) -> Result<f64, String> {
    positive(s, Dimension::Length, "mm")
}

/// Any finite angle (rad).
pub fn angle(s: &str) -> Result<f64, String> {
    finite(s, Dimension::Angle)
}

/// A tendon segment `L,dA,dB`, each a length (m).
pub fn segment(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [l, a, b] = parts.as_slice() else {
        return Err(format!("\"{s}\" must be L,dA,dB (three lengths, e.g. 200mm,0mm,-20mm)"));
    };
    Ok([finite(l, Dimension::Length)?, finite(a, Dimension::Length)?, finite(b, Dimension::Length)?])
}

/// An arc `BEND,LENGTH`: an angle and a neutral length.
pub fn arc(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [t, l] = parts.as_slice() else {
        return Err(format!("\"{s}\" must be BEND,LENGTH (e.g. 90deg,300mm)"));
    };
    let len = finite(l, Dimension::Length)?;
    if len < 0.0 {
        return Err(format!("\"{s}\": length {l} is negative; allowed: >= 0 mm"));
    }
    Ok([finite(t, Dimension::Angle)?, len])
}

/// A target pose `X,Y,PHI`: two lengths and an angle (m, m, rad).
pub fn target(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [x, y, phi] = parts.as_slice() else {
        return Err(format!("\"{s}\" must be X,Y,PHI (e.g. -300mm,250mm,-90deg)"));
    };
    Ok([finite(x, Dimension::Length)?, finite(y, Dimension::Length)?, finite(phi, Dimension::Angle)?])
}

/// A tolerance `POSITION,HEADING`: a length and an angle, both >= 0.
pub fn tolerance(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [p, h] = parts.as_slice() else {
        return Err(format!("\"{s}\" must be POSITION,HEADING (e.g. 2mm,2deg)"));
    };
    let p = non_negative(p, Dimension::Length, "mm")?;
    let h = non_negative(h, Dimension::Angle, "deg")?;
    Ok([p, h])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers() {
        assert_eq!(pressure("28kPa").unwrap(), 28e3);
        assert!(pressure("-1kPa").unwrap_err().contains(">= 0"));
        assert!(positive_length("0mm").is_err());
        assert_eq!(segment("200mm,0mm,-20mm").unwrap(), [0.2, 0.0, -0.02]);
        assert!(segment("200mm,0mm").is_err());
        assert!(arc("90deg,-1m").is_err());
        assert_eq!(target("-300mm,250mm,90deg").unwrap()[0], -0.3);
        assert!(target("1mm,2mm").is_err());
        assert!(tolerance("2mm,-1deg").is_err());
    }
}
