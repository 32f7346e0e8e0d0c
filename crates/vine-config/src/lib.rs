//! # vine-config
//!
//! Robot files (and, with the workspace engine, scene files): TOML whose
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
#![deny(missing_docs)]

mod error;
mod robot;
mod segments;

pub use error::ConfigError;
pub use robot::{load_robot, parse_robot, robot_to_toml};
pub use segments::{load_segments, parse_segments};

/// One line from a TOML parse error: `origin:line:col: message`.
pub(crate) fn toml_error_line(origin: &str, text: &str, err: &toml::de::Error) -> String {
    let msg = err.message().lines().next().unwrap_or("invalid TOML").trim().to_string();
    match err.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!("{origin}:{line}:{col}: malformed TOML: {msg}")
        }
        None => format!("{origin}: malformed TOML: {msg}"),
    }
}
