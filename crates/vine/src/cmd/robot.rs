//! `vine robot show|check`.

use anyhow::Result;
use serde::Serialize;
use vine_model::params::FIELDS;

use crate::args::RobotCommand;
use crate::output::{Table, emit};

#[derive(Serialize)]
struct Field {
    name: &'static str,
    value: Option<String>,
    si: Option<f64>,
    /// Whether the value is one of the preset's ASSUMPTIONS (the paper does
    /// not give it).
    assumption: bool,
    /// The plausible range.
    allowed: String,
    doc: &'static str,
}

#[derive(Serialize)]
struct Show {
    name: String,
    source: String,
    max_curvature_per_m: f64,
    fields: Vec<Field>,
}

pub fn run(c: RobotCommand) -> Result<()> {
    match c {
        RobotCommand::Check { robot } => {
            let (p, source) = super::load_robot(&robot)?;
            crate::outln!(
                "{robot}: ok (robot \"{}\", {}, {} parameters valid)",
                p.name,
                source.describe(),
                FIELDS.len()
            );
            Ok(())
        }
        RobotCommand::Show { robot, toml, json } => {
            let (p, source) = super::load_robot(&robot)?;
            if toml {
                crate::out!("{}", vine_config::robot_to_toml(&p));
                return Ok(());
            }
            let fields: Vec<Field> = FIELDS
                .iter()
                .map(|f| {
                    let v = if f.name == "body.half_width" { Some(p.half_width()) } else { (f.get)(&p) };
                    Field {
                        name: f.name,
                        value: v.map(|v| f.display(v)),
                        si: v,
                        assumption: p.is_assumption(f),
                        allowed: f.range_text(),
                        doc: f.doc,
                    }
                })
                .collect();
            let show = Show {
                name: p.name.clone(),
                source: source.describe(),
                max_curvature_per_m: p.max_curvature(),
                fields,
            };
            emit(&json, &show, || {
                let mut t = Table::new(&["field", "value", "", "allowed", "meaning"]).left(&[0, 1, 2, 3, 4]);
                for f in &show.fields {
                    t.row(vec![
                        f.name.into(),
                        f.value.clone().unwrap_or_else(|| "unset".into()),
                        if f.assumption { "ASSUMPTION".into() } else { String::new() },
                        f.allowed.clone(),
                        f.doc.into(),
                    ]);
                }
                format!(
                    "robot {} ({}, max curvature {:.1} 1/m); ASSUMPTION marks values the paper does not give\n{}",
                    show.name,
                    show.source,
                    show.max_curvature_per_m,
                    t.render()
                )
            })
        }
    }
}
