//! The error of parsing a name that is none of an enum's choices (a variant, scene, camera path
//! or benchmark given on a command line or in a config file).

use std::fmt;

/// A name that is none of the accepted ones; its message lists them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownChoice {
    /// What was being named ("variant", "scene", ...).
    pub what: &'static str,
    /// The name given.
    pub got: String,
    /// The accepted names, as a phrase ("simple, strengthen or super").
    pub expected: &'static str,
}

impl UnknownChoice {
    pub(crate) fn new(what: &'static str, got: &str, expected: &'static str) -> Self {
        UnknownChoice { what, got: got.to_string(), expected }
    }
}

impl fmt::Display for UnknownChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {} '{}' (expected {})", self.what, self.got, self.expected)
    }
}

impl std::error::Error for UnknownChoice {}
