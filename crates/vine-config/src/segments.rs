//! Segment files for `vine fk`: a list of `[[segment]]` tables, base first.
//!
//! ```toml
//! [[segment]]            # as the hardware sets it
//! length = "200 mm"      # everted material length L
//! tendon_a = "0 mm"      # tendon A (-x side) displacement, <= 0
//! tendon_b = "-20 mm"    # tendon B (+x side) displacement, <= 0
//!
//! [[segment]]            # or geometrically
//! bend = "-30 deg"
//! neutral_length = "150 mm"
//! ```

use toml::{Table, Value};
use vine_model::units::{Dimension, parse_quantity};
use vine_model::{Arc, Segment, TendonDisplacement};

use crate::files::{SEGMENT_FILE_LIMIT, read_text};
use crate::{ConfigError, toml_error_line};

/// Read a segment file (a regular file of at most
/// [`SEGMENT_FILE_LIMIT`] bytes); `r` converts geometric entries to tendon
/// form.
pub fn load_segments(path: &std::path::Path, r: f64) -> Result<Vec<Segment>, ConfigError> {
    let text = read_text(path, SEGMENT_FILE_LIMIT, "segment")?;
    parse_segments(&text, &path.display().to_string(), r)
}

/// Parse segment-file text.
pub fn parse_segments(text: &str, origin: &str, r: f64) -> Result<Vec<Segment>, ConfigError> {
    let table: Table = text.parse().map_err(|e| ConfigError::Toml(toml_error_line(origin, text, &e)))?;
    let o = || origin.to_string();
    for key in table.keys() {
        if key != "segment" {
            return Err(ConfigError::UnknownField { origin: o(), field: key.clone(), allowed: "[[segment]]".into() });
        }
    }
    let Some(Value::Array(list)) = table.get("segment") else {
        return Err(ConfigError::MissingField {
            origin: o(),
            field: "segment".into(),
            hint: "add [[segment]] tables".into(),
        });
    };
    let mut out = Vec::with_capacity(list.len());
    for (i, item) in list.iter().enumerate() {
        let Value::Table(t) = item else {
            return Err(ConfigError::WrongType {
                origin: o(),
                field: format!("segment[{i}]"),
                value: item.to_string(),
                expected: "a table".into(),
            });
        };
        let get = |k: &str, d: Dimension| -> Result<Option<f64>, ConfigError> {
            let field = format!("segment[{i}].{k}");
            match t.get(k) {
                None => Ok(None),
                Some(Value::String(s)) => {
                    parse_quantity(s, d).map(Some).map_err(|error| ConfigError::Unit { origin: o(), field, error })
                }
                Some(v) => Err(ConfigError::WrongType {
                    origin: o(),
                    field,
                    value: v.to_string(),
                    expected: "a string with a unit".into(),
                }),
            }
        };
        const KEYS: &[&str] = &["length", "tendon_a", "tendon_b", "bend", "neutral_length"];
        if let Some(k) = t.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(ConfigError::UnknownField {
                origin: o(),
                field: format!("segment[{i}].{k}"),
                allowed: KEYS.join(", "),
            });
        }
        let seg = match (get("length", Dimension::Length)?, get("bend", Dimension::Angle)?) {
            (Some(l), None) => Segment::new(
                l,
                TendonDisplacement::new(
                    get("tendon_a", Dimension::Length)?.unwrap_or(0.0),
                    get("tendon_b", Dimension::Length)?.unwrap_or(0.0),
                ),
            ),
            (None, Some(bend)) => {
                let ell = get("neutral_length", Dimension::Length)?.ok_or_else(|| ConfigError::MissingField {
                    origin: o(),
                    field: format!("segment[{i}].neutral_length"),
                    hint: "a bend needs a neutral_length".into(),
                })?;
                Segment::from_arc(Arc::new(bend, ell), r)
            }
            _ => {
                return Err(ConfigError::Invalid {
                    origin: o(),
                    field: format!("segment[{i}]"),
                    message: "give either length (with tendon_a, tendon_b) or bend with neutral_length".into(),
                });
            }
        };
        out.push(seg);
    }
    Ok(out)
}
