//! `vine device config show|set|save`: the device's parameters
//! (calibration, tuning, limit ceilings), in people's units.

use anyhow::{Result, bail};
use serde::Serialize;
use vine_model::error::Quoted;
use vine_model::units::{Dimension, number_text, parse_quantity};
use vine_protocol::Layout;
use vine_protocol::params::{ParamKey, Unit};

use super::device::with_session;
use crate::args::ConfigCommand;
use crate::output::{Table, emit};

/// How a unit is shown: its people's unit and the factor from SI.
fn shown(unit: Unit) -> (&'static str, f64) {
    match unit {
        Unit::Pa => ("kPa", 1e-3),
        Unit::M => ("mm", 1e3),
        Unit::MPerS => ("mm/s", 1e3),
        Unit::S => ("s", 1.0),
        Unit::CountsPerM => ("counts/m", 1.0),
        Unit::DutyPerM => ("duty/m", 1.0),
        Unit::DutyPerMS => ("duty/(m s)", 1.0),
        Unit::DutyPerMPerS => ("duty/(m/s)", 1.0),
        Unit::Duty => ("duty", 1.0),
        Unit::Sign => ("sign", 1.0),
        Unit::Choice => ("0 coast, 1 brake", 1.0),
    }
}

/// An `f32` as the decimal it stands for (0.005, not 0.004999999888).
fn dec(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(f64::from(v))
}

/// A value as the user writes it: with its unit for a dimension, a plain
/// number otherwise.
fn parse_value(key: ParamKey, text: &str) -> Result<f64> {
    let dim = match key.unit() {
        Unit::Pa => Some(Dimension::Pressure),
        Unit::M => Some(Dimension::Length),
        Unit::MPerS => Some(Dimension::Speed),
        Unit::S => Some(Dimension::Time),
        _ => None,
    };
    match dim {
        Some(d) => parse_quantity(text, d).map_err(|e| anyhow::anyhow!("value: {e}")),
        None => match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => bail!("value {}: a plain number is expected ({})", Quoted(text), shown(key.unit()).0),
        },
    }
}

#[derive(Serialize)]
struct ParamOut {
    name: String,
    value: f64,
    unit: &'static str,
    min: f64,
    max: f64,
}

#[derive(Serialize)]
struct ConfigOut {
    firmware: String,
    params: Vec<ParamOut>,
}

fn layout_of(hello: &vine_protocol::HelloAck) -> Layout {
    Layout { tendons: hello.limits.tendons, locking: hello.limits.locking_bodies }
}

pub fn run(c: ConfigCommand) -> Result<()> {
    match c {
        ConfigCommand::Show { device, json } => with_session(&device, |s, _, hello| {
            let layout = layout_of(hello);
            let mut params = Vec::new();
            for key in layout.params() {
                let value = s.get_param(key.id())?;
                let (unit, k) = shown(key.unit());
                let (lo, hi) = key.range();
                let name = layout.param_name(key).map(|n| n.to_string()).unwrap_or_default();
                params.push(ParamOut { name, value: dec(value) * k, unit, min: dec(lo) * k, max: dec(hi) * k });
            }
            let out = ConfigOut { firmware: String::from_utf8_lossy(&hello.firmware).into_owned(), params };
            emit(&json, &out, || {
                let mut t = Table::new(&["parameter", "value", "unit", "range"]).left(&[0, 2]);
                for p in &out.params {
                    t.row(vec![
                        p.name.clone(),
                        number_text(p.value),
                        p.unit.into(),
                        format!("{} to {}", number_text(p.min), number_text(p.max)),
                    ]);
                }
                format!(
                    "device parameters of {} (set: vine device config set NAME VALUE; keep: vine device config save)\n{}",
                    out.firmware,
                    t.render()
                )
            })
        }),
        ConfigCommand::Set { device, name, value } => with_session(&device, |s, _, hello| {
            let layout = layout_of(hello);
            let Some(key) = layout.parse_param(&name) else {
                bail!("parameter {}: not one of this device's (`vine device config show` lists them)", Quoted(&name));
            };
            let v = parse_value(key, &value)?;
            let (unit, k) = shown(key.unit());
            let (lo, hi) = key.range();
            if !key.accepts(v as f32) {
                bail!(
                    "{}: {} {unit} is not allowed; allowed {} to {} {unit}{}",
                    Quoted(&name),
                    number_text(v * k),
                    number_text(dec(lo) * k),
                    number_text(dec(hi) * k),
                    match key.unit() {
                        Unit::Sign => " (1 or -1)",
                        Unit::Choice => " (0 or 1)",
                        _ => "",
                    }
                );
            }
            s.set_param(key.id(), v as f32)?;
            let back = s.get_param(key.id())?;
            println!(
                "{name} = {} {unit} (in the device's memory until it restarts; `vine device config save` keeps it)",
                number_text(dec(back) * k)
            );
            Ok(())
        }),
        ConfigCommand::Save { device } => with_session(&device, |s, _, _| {
            s.save_params()?;
            println!("saved every parameter in the device, written and read back");
            Ok(())
        }),
    }
}
