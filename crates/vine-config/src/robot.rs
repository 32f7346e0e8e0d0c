//! Robot files.

use std::path::Path;

use toml::{Table, Value};
use vine_model::RobotParams;
use vine_model::error::Quoted;
use vine_model::params::{FIELDS, FieldSpec};
use vine_model::units::{Dimension, parse_quantity};

use crate::files::{ROBOT_FILE_LIMIT, Source, read_text};
use crate::{ConfigError, toml_error_line};

const TOP_LEVEL: &[&str] = &["preset", "name"];

/// A robot by preset name or file path ([`Source::of`] decides which), with
/// where it came from.
pub fn load_robot(spec: &str) -> Result<(RobotParams, Source), ConfigError> {
    let source = Source::of(spec);
    let robot = match &source {
        Source::BuiltIn(name) => RobotParams::preset(name).ok_or_else(|| ConfigError::NotBuiltIn {
            kind: "robot",
            name: name.clone(),
            built_in: format!("presets: {}", RobotParams::PRESETS.join(", ")),
        })?,
        Source::File(path) => parse_robot(&read_text(path, ROBOT_FILE_LIMIT, "robot")?, spec)?,
    };
    Ok((robot, source))
}

/// Parse robot-file text; `origin` names it in errors.
pub fn parse_robot(text: &str, origin: &str) -> Result<RobotParams, ConfigError> {
    let table: Table = text.parse().map_err(|e| ConfigError::Toml(toml_error_line(origin, text, &e)))?;
    let o = || origin.to_string();
    let preset = match table.get("preset") {
        None => None,
        Some(Value::String(name)) => Some(RobotParams::preset(name).ok_or_else(|| ConfigError::Invalid {
            origin: o(),
            field: "preset".into(),
            message: format!("{} is not a preset; presets: {}", Quoted(name), RobotParams::PRESETS.join(", ")),
        })?),
        Some(v) => return Err(wrong_type(origin, "preset", v, "a preset name string")),
    };
    let from_preset = preset.is_some();
    let mut params = preset.unwrap_or_else(RobotParams::ucsb2021);
    params.name = match table.get("name") {
        Some(Value::String(n)) => n.clone(),
        Some(v) => return Err(wrong_type(origin, "name", v, "a string")),
        None if from_preset => params.name,
        None => Path::new(origin).file_stem().map_or_else(|| origin.to_string(), |s| s.to_string_lossy().into()),
    };
    crate::check_name(origin, &params.name)?;
    if !from_preset {
        // Start from nothing: every required field must be in the file.
        params.half_width = None;
        params.lock_pitch = None;
    }

    let sections: Vec<&str> = section_names();
    for (key, value) in &table {
        if TOP_LEVEL.contains(&key.as_str()) {
            continue;
        }
        let Some(section) = sections.iter().find(|s| **s == key) else {
            let mut allowed: Vec<String> = TOP_LEVEL.iter().map(|s| s.to_string()).collect();
            allowed.extend(sections.iter().map(|s| format!("[{s}]")));
            return Err(ConfigError::UnknownField { origin: o(), field: key.clone(), allowed: allowed.join(", ") });
        };
        let Value::Table(fields) = value else {
            return Err(wrong_type(origin, key, value, "a table"));
        };
        for (name, v) in fields {
            let dotted = format!("{section}.{name}");
            let Some(spec) = FIELDS.iter().find(|f| f.name == dotted) else {
                let allowed: Vec<&str> = FIELDS
                    .iter()
                    .filter_map(|f| f.name.strip_prefix(section).and_then(|r| r.strip_prefix('.')))
                    .collect();
                return Err(ConfigError::UnknownField { origin: o(), field: dotted, allowed: allowed.join(", ") });
            };
            let si = read_value(origin, spec, v)?;
            (spec.set)(&mut params, si);
        }
    }
    if !from_preset {
        for spec in FIELDS.iter().filter(|f| !f.optional) {
            let present = table
                .get(spec.name.split('.').next().unwrap_or_default())
                .and_then(Value::as_table)
                .is_some_and(|t| t.contains_key(spec.name.split('.').nth(1).unwrap_or_default()));
            if !present {
                return Err(ConfigError::MissingField {
                    origin: o(),
                    field: spec.name.to_string(),
                    hint: "give it, or start from a preset with preset = \"ucsb2021\"".into(),
                });
            }
        }
    }
    params.validate().map_err(|error| ConfigError::Field { origin: o(), error })?;
    Ok(params)
}

fn section_names() -> Vec<&'static str> {
    let mut out: Vec<&'static str> = Vec::new();
    for f in FIELDS {
        let s = f.name.split('.').next().unwrap_or_default();
        if !out.contains(&s) {
            out.push(s);
        }
    }
    out
}

fn wrong_type(origin: &str, field: &str, v: &Value, expected: &str) -> ConfigError {
    ConfigError::WrongType {
        origin: origin.into(),
        field: field.into(),
        value: v.to_string(),
        expected: expected.into(),
    }
}

fn read_value(origin: &str, spec: &FieldSpec, v: &Value) -> Result<f64, ConfigError> {
    let unit_err = |error| ConfigError::Unit { origin: origin.into(), field: spec.name.into(), error };
    match v {
        Value::String(s) => parse_quantity(s, spec.dimension).map_err(unit_err),
        Value::Float(x) if spec.dimension == Dimension::Dimensionless => {
            parse_quantity(&format!("{x:?}"), Dimension::Dimensionless).map_err(unit_err)
        }
        Value::Integer(i) if spec.dimension == Dimension::Dimensionless => Ok(*i as f64),
        Value::Float(_) | Value::Integer(_) => Err(ConfigError::WrongType {
            origin: origin.into(),
            field: spec.name.into(),
            value: v.to_string(),
            expected: format!(
                "a string with a unit, e.g. \"{} {}\" ({} takes {})",
                v,
                spec.unit,
                spec.dimension.name(),
                spec.dimension.accepted()
            ),
        }),
        _ => Err(wrong_type(
            origin,
            spec.name,
            v,
            if spec.dimension == Dimension::Dimensionless { "a number" } else { "a string with a unit" },
        )),
    }
}

/// A complete robot file for `params` (every field, people's units).
pub fn robot_to_toml(params: &RobotParams) -> String {
    // A TOML string, quotes and backslashes in the name escaped.
    let mut out = format!("# vine robot file\nname = {}\n", toml::Value::String(params.name.clone()));
    let mut section = "";
    for f in FIELDS {
        let (sec, key) = f.name.split_once('.').unwrap_or(("", f.name));
        if sec != section {
            out.push_str(&format!("\n[{sec}]\n"));
            section = sec;
        }
        let value = match f.name {
            "body.half_width" => Some(params.half_width()),
            _ => (f.get)(params),
        };
        match value {
            Some(v) if f.unit.is_empty() => out.push_str(&format!("{key} = {}  # {}\n", f.display(v), f.doc)),
            Some(v) => out.push_str(&format!("{key} = \"{}\"  # {}\n", f.display(v), f.doc)),
            None => out.push_str(&format!("# {key} = (unset)  # {}\n", f.doc)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_file_round_trips() {
        let p = RobotParams::ucsb2021();
        let text = robot_to_toml(&p);
        let back = parse_robot(&text, "round.toml").unwrap();
        for f in FIELDS {
            let a = if f.name == "body.half_width" { Some(p.half_width()) } else { (f.get)(&p) };
            let b = if f.name == "body.half_width" { Some(back.half_width()) } else { (f.get)(&back) };
            match (a, b) {
                (Some(a), Some(b)) => assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "{}: {a} {b}", f.name),
                (a, b) => assert_eq!(a, b, "{}", f.name),
            }
        }
    }
}
