//! The one error type of the core crate. The Python binding maps each variant to an
//! exception class in exactly one place (`deltahands-py/src/errors.rs`).

use std::fmt;

/// One problem found while validating a configuration, tied to the field it concerns.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Dotted path of the field, e.g. `fingers[2].actuators` or `geometry.link_length`.
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl Problem {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

fn join(problems: &[Problem]) -> String {
    problems
        .iter()
        .map(|p| p.to_string())
        .collect::<Vec<_>>()
        .join("; ")
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A hand spec, scene or task config failed validation; every problem is listed.
    #[error("invalid configuration: {}", join(.0))]
    Config(Vec<Problem>),
    /// TOML that does not parse or does not match the schema.
    #[error("invalid TOML: {0}")]
    Toml(String),
    /// A call argument with the wrong shape, a non-finite value or a value out of range.
    #[error("argument `{name}`: {message}")]
    Argument { name: String, message: String },
    /// A name (preset, synergy, task) that is not known; lists the allowed names.
    #[error("unknown {kind} `{name}`; allowed: {}", .allowed.join(", "))]
    UnknownName {
        kind: &'static str,
        name: String,
        allowed: Vec<String>,
    },
    /// Reading or writing a file.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

impl Error {
    pub fn argument(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Argument {
            name: name.into(),
            message: message.into(),
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
