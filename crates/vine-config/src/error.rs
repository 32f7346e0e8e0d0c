use vine_model::ParamError;
use vine_model::units::UnitError;

/// Why a robot or scene file could not be used. Display is one line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The path given.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// Neither a preset name nor an existing file.
    #[error("robot \"{name}\": no such file and not a preset (presets: {presets})")]
    NoSuchRobot {
        /// What was given.
        name: String,
        /// The presets there are.
        presets: String,
    },
    /// Neither a built-in scene name nor an existing file.
    #[error("scene \"{name}\": no such file and not a built-in scene (built-in scenes: {built_in})")]
    NoSuchScene {
        /// What was given.
        name: String,
        /// The built-in scene names.
        built_in: String,
    },
    /// The TOML does not parse (one line with line:column).
    #[error("{0}")]
    Toml(String),
    /// A field the format does not have.
    #[error("{origin}: unknown field `{field}`; allowed here: {allowed}")]
    UnknownField {
        /// File or source name.
        origin: String,
        /// The dotted field.
        field: String,
        /// Fields allowed at that place.
        allowed: String,
    },
    /// A required field is absent.
    #[error("{origin}: missing field `{field}` ({hint})")]
    MissingField {
        /// File or source name.
        origin: String,
        /// The dotted field.
        field: String,
        /// How to fix it.
        hint: String,
    },
    /// A value of the wrong TOML type.
    #[error("{origin}: `{field}` = {value} must be {expected}")]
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
    #[error("{origin}: `{field}`: {source}")]
    Unit {
        /// File or source name.
        origin: String,
        /// The dotted field.
        field: String,
        /// The unit problem.
        source: UnitError,
    },
    /// A value outside its range.
    #[error("{origin}: {source}")]
    Param {
        /// File or source name.
        origin: String,
        /// The range problem.
        source: ParamError,
    },
    /// A value that is invalid for a reason of its own (scenes).
    #[error("{origin}: `{field}`: {message}")]
    Invalid {
        /// File or source name.
        origin: String,
        /// The dotted field.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
}
