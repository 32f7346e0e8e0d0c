//! The one error type for "this field has a value it may not have".
//!
//! Every layer of vine reports a bad value the same way: the field (a
//! robot-file name like `body.max_length`, a command-line flag like `h`, a
//! scene path like `obstacle[2].to`), the value as the user wrote it or as
//! it reads back in people's units, and what is allowed. One type means one
//! format and no message that repeats itself on the way up.

use alloc::string::String;
use core::fmt;

/// A value outside what its field allows. Display:
/// `field: value is not allowed; allowed: what`.
///
/// ```
/// let e = vine_model::FieldError::new("body.max_length", "0 mm", "1 mm to 100000 mm");
/// assert_eq!(e.to_string(), "body.max_length: 0 mm is not allowed; allowed: 1 mm to 100000 mm");
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldError {
    /// The field: a dotted file name, a flag name or a path into a file.
    pub field: String,
    /// The offending value, with its unit.
    pub value: String,
    /// What is allowed.
    pub allowed: String,
}

impl FieldError {
    /// A field error from its three parts.
    pub fn new(field: impl Into<String>, value: impl Into<String>, allowed: impl Into<String>) -> Self {
        FieldError { field: field.into(), value: value.into(), allowed: allowed.into() }
    }
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {} is not allowed; allowed: {}", Clean(&self.field), Clean(&self.value), self.allowed)
    }
}

impl core::error::Error for FieldError {}

/// Longest piece of user text an error message echoes, in characters.
pub const ECHO_LIMIT: usize = 60;

/// User text as an error message echoes it: control characters escaped
/// (`\n`, `\t`, `\u{1b}`), so a message stays one line, and cut to
/// [`ECHO_LIMIT`] characters with `...` after, so a message stays short.
///
/// ```
/// use vine_model::error::Clean;
/// assert_eq!(Clean("5\nmm").to_string(), "5\\nmm");
/// assert_eq!(Clean(&"x".repeat(100)).to_string().len(), 63);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Clean<'a>(pub &'a str);

impl fmt::Display for Clean<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, c) in self.0.chars().enumerate() {
            if i == ECHO_LIMIT {
                return f.write_str("...");
            }
            if c.is_control() {
                write!(f, "{}", c.escape_default())?;
            } else {
                fmt::Write::write_char(f, c)?;
            }
        }
        Ok(())
    }
}

/// [`Clean`] text in double quotes (a `"` inside is escaped).
///
/// ```
/// use vine_model::error::Quoted;
/// assert_eq!(Quoted("1g\n").to_string(), "\"1g\\n\"");
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Quoted<'a>(pub &'a str);

impl fmt::Display for Quoted<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("\"")?;
        for (i, c) in self.0.chars().enumerate() {
            if i == ECHO_LIMIT {
                f.write_str("...")?;
                break;
            }
            if c.is_control() || c == '"' {
                write!(f, "{}", c.escape_default())?;
            } else {
                fmt::Write::write_char(f, c)?;
            }
        }
        f.write_str("\"")
    }
}
