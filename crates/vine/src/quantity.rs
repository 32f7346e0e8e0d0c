//! clap value parsers for quantities with units.
//!
//! `parse_quantity` already refuses NaN, infinities and magnitudes beyond a
//! dimension's plausible range (lengths within 1 km, angles within ten
//! turns, pressures within 10 MPa); sizes (cells, spacings, spans, steps)
//! must also be at least 1 um, and headings are wrapped into
//! [-180 deg, 180 deg).

use vine_model::error::Quoted;

use vine_model::units::{Dimension, parse_quantity};

fn finite(s: &str, d: Dimension) -> Result<f64, String> {
    parse_quantity(s, d).map_err(|e| e.to_string())
}

fn non_negative(s: &str, d: Dimension, unit: &str) -> Result<f64, String> {
    let v = finite(s, d)?;
    if v < 0.0 { Err(format!("{} is negative; allowed: >= 0 {unit}", Quoted(s))) } else { Ok(v) }
}

fn positive(s: &str, d: Dimension, unit: &str) -> Result<f64, String> {
    let v = finite(s, d)?;
    let (min, min_text) = d.min_size();
    if v <= 0.0 {
        Err(format!("{} is not positive; allowed: > 0 {unit}", Quoted(s)))
    } else if v < min {
        Err(format!("{} is below the plausible range; allowed: at least {min_text}", Quoted(s)))
    } else {
        Ok(v)
    }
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
        return Err(format!("{} must be L,dA,dB (three lengths, e.g. 200mm,0mm,-20mm)", Quoted(s)));
    };
    Ok([finite(l, Dimension::Length)?, finite(a, Dimension::Length)?, finite(b, Dimension::Length)?])
}

/// An arc `BEND,LENGTH`: an angle and a neutral length.
pub fn arc(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [t, l] = parts.as_slice() else {
        return Err(format!("{} must be BEND,LENGTH (e.g. 90deg,300mm)", Quoted(s)));
    };
    let len = finite(l, Dimension::Length)?;
    if len < 0.0 {
        return Err(format!("{}: length {l} is negative; allowed: >= 0 mm", Quoted(s)));
    }
    Ok([finite(t, Dimension::Angle)?, len])
}

/// A target pose `X,Y,PHI`: two lengths and an angle (m, m, rad), the
/// heading wrapped into [-pi, pi).
pub fn target(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [x, y, phi] = parts.as_slice() else {
        return Err(format!("{} must be X,Y,PHI (e.g. -300mm,250mm,-90deg)", Quoted(s)));
    };
    let phi = vine_model::math::wrap_radians(finite(phi, Dimension::Angle)?);
    Ok([finite(x, Dimension::Length)?, finite(y, Dimension::Length)?, phi])
}

/// An amount of memory: a number with B, kB, MB, GB, KiB, MiB or GiB.
pub fn bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let factor: f64 = match unit.trim() {
        "B" => 1.0,
        "kB" | "KB" => 1e3,
        "MB" => 1e6,
        "GB" => 1e9,
        "KiB" => 1024.0,
        "MiB" => 1048576.0,
        "GiB" => 1073741824.0,
        _ => return Err(format!("{} needs a unit: B, kB, MB, GB, KiB, MiB or GiB (e.g. 4GB)", Quoted(s))),
    };
    let v: f64 = num.parse().map_err(|_| format!("{} is not an amount of memory (e.g. 4GB)", Quoted(s)))?;
    let b = v * factor;
    if !(b.is_finite() && (1e6..=1e15).contains(&b)) {
        return Err(format!("{} is not allowed; allowed: 1 MB to 1 PB", Quoted(s)));
    }
    Ok(b as u64)
}

/// A tolerance `POSITION,HEADING`: a length and an angle, both >= 0.
pub fn tolerance(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [p, h] = parts.as_slice() else {
        return Err(format!("{} must be POSITION,HEADING (e.g. 2mm,2deg)", Quoted(s)));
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
        assert!(positive_length("1e-300mm").unwrap_err().contains("at least 1 um"));
        assert!(positive_length("1e308mm").unwrap_err().contains("plausible range"));
        assert!(pressure("1e308kPa").unwrap_err().contains("plausible range"));
        assert!((target("0mm,0mm,370deg").unwrap()[2].to_degrees() - 10.0).abs() < 1e-9);
        assert!(target("0mm,0mm,1e23deg").unwrap_err().contains("plausible range"));
        assert_eq!(bytes("4GB").unwrap(), 4_000_000_000);
        assert_eq!(bytes("2GiB").unwrap(), 2 << 30);
        assert!(bytes("4").is_err() && bytes("1e400GB").is_err() && bytes("10B").is_err());
    }
}
