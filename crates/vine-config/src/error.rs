use vine_model::FieldError;
use vine_model::error::{Clean, Quoted};
use vine_model::units::UnitError;

/// Why a robot, scene or segment file could not be used, or an output file
/// not written. Display is one line that says everything; no variant has a
/// `source()`, so a caller that prints the chain of causes prints it once.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read or written.
    #[error("{}: {what}: {error}", Clean(.path))]
    Io {
        /// The path given.
        path: String,
        /// What was being done ("cannot read", "cannot write").
        what: &'static str,
        /// The OS error.
        error: std::io::Error,
    },
    /// Not a file vine reads: a directory, a device, a FIFO, or larger than
    /// the limit for its kind.
    #[error("{}: {message}", Clean(.path))]
    NotAFile {
        /// The path given.
        path: String,
        /// What it is and what is allowed.
        message: String,
    },
    /// Neither a built-in name nor a file path.
    #[error(
        "{kind} {} is not a built-in {kind} ({built_in}); a file is named by a path with a `/` or a \
         `.toml` extension (for a file called {} here, write ./{})",
        Quoted(.name),
        Clean(.name),
        Clean(.name)
    )]
    NotBuiltIn {
        /// "robot" or "scene".
        kind: &'static str,
        /// What was given.
        name: String,
        /// The built-in names.
        built_in: String,
    },
    /// The TOML does not parse (one line with line:column).
    #[error("{0}")]
    Toml(String),
    /// A field the format does not have.
    #[error("{}: unknown field `{}`; allowed here: {allowed}", Clean(.origin), Clean(.field))]
    UnknownField {
        /// File or source name.
        origin: String,
        /// The dotted field.
        field: String,
        /// Fields allowed at that place.
        allowed: String,
    },
    /// A required field is absent.
    #[error("{}: missing field `{field}` ({hint})", Clean(.origin))]
    MissingField {
        /// File or source name.
        origin: String,
        /// The dotted field.
        field: String,
        /// How to fix it.
        hint: String,
    },
    /// A value of the wrong TOML type.
    #[error("{}: `{}` = {} must be {expected}", Clean(.origin), Clean(.field), Clean(.value))]
    WrongType {
        /// File or source name.
        origin: String,
        /// The dotted field.
        field: String,
        /// The value as written.
        value: String,
        /// What it must be.
        expected: String,
    },
    /// A value whose unit does not fit.
    #[error("{}: `{}`: {error}", Clean(.origin), Clean(.field))]
    Unit {
        /// File or source name.
        origin: String,
        /// The dotted field.
        field: String,
        /// The unit problem.
        error: UnitError,
    },
    /// A value outside its range.
    #[error("{}: {error}", Clean(.origin))]
    Field {
        /// File or source name.
        origin: String,
        /// The field, its value and what is allowed.
        error: FieldError,
    },
    /// A value that is invalid for a reason of its own (scenes).
    #[error("{}: `{}`: {message}", Clean(.origin), Clean(.field))]
    Invalid {
        /// File or source name.
        origin: String,
        /// The dotted field.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
}
