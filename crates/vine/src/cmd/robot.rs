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
    doc: &'static str,
}

#[derive(Serialize)]
struct Show {
    name: String,
    max_curvature_per_m: f64,
    fields: Vec<Field>,
}

pub fn run(c: RobotCommand) -> Result<()> {
    match c {
        RobotCommand::Check { robot } => {
            let p = super::load_robot(&robot)?;
            crate::outln!("{robot}: ok (robot \"{}\", {} parameters valid)", p.name, FIELDS.len());
            Ok(())
        }
        RobotCommand::Show { robot, toml, json } => {
            let p = super::load_robot(&robot)?;
            if toml {
                crate::out!("{}", vine_config::robot_to_toml(&p));
                return Ok(());
            }
            let fields: Vec<Field> = FIELDS
                .iter()
                .map(|f| {
                    let v = if f.name == "body.half_width" { Some(p.half_width()) } else { (f.get)(&p) };
                    Field { name: f.name, value: v.map(|v| f.display(v)), si: v, doc: f.doc }
                })
                .collect();
            let show = Show { name: p.name.clone(), max_curvature_per_m: p.max_curvature(), fields };
            emit(&json, &show, || {
                let mut t = Table::new(&["field", "value", "meaning"]).left(&[0, 1, 2]);
                for f in &show.fields {
                    t.row(vec![f.name.into(), f.value.clone().unwrap_or_else(|| "unset".into()), f.doc.into()]);
                }
                format!("robot {} (max curvature {:.1} 1/m)\n{}", show.name, show.max_curvature_per_m, t.render())
            })
        }
    }
}
