//! `vine scene show|check`.

use anyhow::Result;
use vine_model::scene::{Obstacle, Region};

use crate::args::SceneCommand;

pub fn run(c: SceneCommand) -> Result<()> {
    match c {
        SceneCommand::Check { scene } => {
            let (s, source) = super::load_scene(&scene)?;
            crate::outln!(
                "{scene}: ok (scene \"{}\", {}, {} obstacle(s))",
                s.name,
                source.describe(),
                s.obstacles.len()
            );
        }
        SceneCommand::Show { scene, toml } => {
            let (s, source) = super::load_scene(&scene)?;
            if toml {
                crate::out!("{}", vine_config::scene_to_toml(&s));
                return Ok(());
            }
            let mm = |v: f64| format!("{:.1}", v * 1e3);
            crate::outln!("scene {} ({})", s.name, source.describe());
            crate::outln!(
                "  base: x = {} mm, y = {} mm, heading = {:.1} deg",
                mm(s.base.x),
                mm(s.base.y),
                s.base.phi.to_degrees()
            );
            for (i, o) in s.obstacles.iter().enumerate() {
                match o {
                    Obstacle::Segment { a, b } => {
                        crate::outln!(
                            "  obstacle {i}: segment ({}, {}) - ({}, {}) mm",
                            mm(a.x),
                            mm(a.y),
                            mm(b.x),
                            mm(b.y)
                        )
                    }
                    Obstacle::Rectangle { min, max } => crate::outln!(
                        "  obstacle {i}: rectangle ({}, {}) - ({}, {}) mm",
                        mm(min.x),
                        mm(min.y),
                        mm(max.x),
                        mm(max.y)
                    ),
                    Obstacle::Polygon { vertices } => {
                        crate::outln!("  obstacle {i}: polygon of {} vertices", vertices.len())
                    }
                }
            }
            match &s.region {
                Region::All => crate::outln!("  region: every tip counts"),
                Region::Box { x_min, x_max, y_min, y_max } => {
                    let b = |v: f64| if v.is_finite() { format!("{} mm", mm(v)) } else { "unbounded".into() };
                    crate::outln!(
                        "  region: box x in ({}, {}), y in ({}, {})",
                        b(*x_min),
                        b(*x_max),
                        b(*y_min),
                        b(*y_max)
                    )
                }
                Region::Polygon { vertices } => crate::outln!("  region: polygon of {} vertices", vertices.len()),
            }
        }
    }
    Ok(())
}
