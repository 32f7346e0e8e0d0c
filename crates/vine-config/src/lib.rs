//! # vine-config
//!
//! Robot files and scene files: TOML whose
//! values carry units, read into the SI types of `vine-model`. Every error is
//! one line naming the file, the field, the value and what is allowed;
//! unknown fields are errors, not ignored.
//!
//! A robot file either starts from a built-in preset and overrides fields:
//!
//! ```
//! let robot = vine_config::parse_robot(r#"
//!     preset = "ucsb2021"
//!     name = "longer"
//!     [body]
//!     max_length = "1.2 m"
//! "#, "inline").unwrap();
//! assert_eq!(robot.max_length, 1.2);
//! assert_eq!(robot.tendon_offset, 0.016);
//! ```
//!
//! or gives every field (see `vine robot show ucsb2021 --toml` for a complete
//! file to start from).
//!
//! A scene file places `[[obstacle]]` tables (segments, axis-aligned
//! rectangles, closed simple polygons), an optional `[base]` pose and an
//! optional `[region]` of interest in the world frame; [`load_scene`] also
//! takes the built-in scene names, and [`scene_to_toml`] writes a complete
//! file to start from:
//!
//! ```
//! let scene = vine_config::parse_scene(r#"
//!     [[obstacle]]
//!     kind = "segment"
//!     from = ["-150 mm", "-100 mm"]
//!     to = ["-150 mm", "200 mm"]
//!     [region]
//!     kind = "box"
//!     x_max = "-150 mm"
//! "#, "wall.toml").unwrap();
//! assert_eq!(scene.name, "wall");
//! assert_eq!(scene.obstacles.len(), 1);
//! let text = vine_config::scene_to_toml(&vine_model::Scene::built_in("wall_gap").unwrap());
//! assert_eq!(vine_config::parse_scene(&text, "wall_gap.toml").unwrap().obstacles.len(), 2);
//! ```
#![deny(missing_docs)]

mod error;
pub mod files;
#[doc(hidden)]
pub mod fuzzing;
mod polygon;
mod robot;
mod scene;
mod segments;

pub use error::ConfigError;
pub use files::{Source, write_atomic};
pub use robot::{load_robot, parse_robot, robot_to_toml};
pub use scene::{load_scene, parse_scene, scene_to_toml};
pub use segments::{load_segments, parse_segments};

/// Longest robot or scene name, in characters.
pub const NAME_LIMIT: usize = 64;

/// A robot's or scene's name is a label that reports, figures, plans and
/// logs print: 1 to [`NAME_LIMIT`] characters, none of them a control
/// character (an escape sequence in a name would reach the terminal of
/// everyone who prints it).
pub(crate) fn check_name(origin: &str, name: &str) -> Result<(), ConfigError> {
    let n = name.chars().count();
    let control = name.chars().any(char::is_control);
    if n == 0 || n > NAME_LIMIT || control {
        let what = if control { "has a control character".to_string() } else { format!("has {n} characters") };
        return Err(ConfigError::Invalid {
            origin: origin.into(),
            field: "name".into(),
            message: format!(
                "{} {what}; allowed 1 to {NAME_LIMIT} characters, no control characters",
                vine_model::error::Quoted(name)
            ),
        });
    }
    Ok(())
}

/// One line from a TOML parse error: `origin:line:col: message`.
pub(crate) fn toml_error_line(origin: &str, text: &str, err: &toml::de::Error) -> String {
    let msg = err.message().lines().next().unwrap_or("invalid TOML").trim().to_string();
    match err.span() {
        Some(span) => {
            let before = text.get(..span.start).unwrap_or(text);
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!("{origin}:{line}:{col}: malformed TOML: {msg}")
        }
        None => format!("{origin}: malformed TOML: {msg}"),
    }
}
